//! The Embree device and the errors of the whole backend: [`Device`] owns an Embree device
//! (released when the last clone, scene builder and accelerator made from it are gone) and
//! routes the errors Embree reports through its error callback into [`EmbreeError`]s.

use std::ffi::{CStr, CString};
use std::os::raw::{c_char, c_void};
use std::sync::atomic::{AtomicIsize, Ordering};
use std::sync::{Arc, Mutex};

use super::ffi;

/// An error code Embree reported (`RTCError`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ErrorCode {
    /// `RTC_ERROR_UNKNOWN`
    Unknown,
    /// `RTC_ERROR_INVALID_ARGUMENT`
    InvalidArgument,
    /// `RTC_ERROR_INVALID_OPERATION`
    InvalidOperation,
    /// `RTC_ERROR_OUT_OF_MEMORY`
    OutOfMemory,
    /// `RTC_ERROR_UNSUPPORTED_CPU`
    UnsupportedCpu,
    /// `RTC_ERROR_CANCELLED`
    Cancelled,
    /// A code this version of turboray does not know.
    Other(u32),
}

impl ErrorCode {
    /// The code for Embree's numeric value, `None` for `RTC_ERROR_NONE` (0).
    #[must_use]
    pub fn from_raw(code: u32) -> Option<Self> {
        Some(match code {
            0 => return None,
            1 => Self::Unknown,
            2 => Self::InvalidArgument,
            3 => Self::InvalidOperation,
            4 => Self::OutOfMemory,
            5 => Self::UnsupportedCpu,
            6 => Self::Cancelled,
            other => Self::Other(other),
        })
    }
}

impl std::fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Unknown => f.write_str("unknown error"),
            Self::InvalidArgument => f.write_str("invalid argument"),
            Self::InvalidOperation => f.write_str("invalid operation"),
            Self::OutOfMemory => f.write_str("out of memory"),
            Self::UnsupportedCpu => f.write_str("unsupported CPU"),
            Self::Cancelled => f.write_str("cancelled"),
            Self::Other(code) => write!(f, "error code {code}"),
        }
    }
}

/// Why an Embree device, scene or accelerator could not be made.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum EmbreeError {
    /// Embree reported an error (through the device's error callback, or as the device's
    /// pending error code when no message came with it).
    #[error("Embree reported {code}: {message}")]
    Device {
        /// What kind of error.
        code: ErrorCode,
        /// Embree's own message (empty if it gave none).
        message: String,
    },
    /// `rtcNewDevice` refused the configuration (or the machine).
    #[error("Embree could not create a device with configuration \"{config}\": {code}")]
    DeviceCreation {
        /// The configuration string that was passed.
        config: String,
        /// The error Embree gave (`Unknown` if it gave none).
        code: ErrorCode,
    },
    /// The device configuration string contains a NUL byte.
    #[error("the Embree device configuration contains a NUL byte")]
    ConfigContainsNul,
    /// Embree returned no handle (and no error) where it should have created something.
    #[error("Embree returned no {what}")]
    NullHandle {
        /// What was being created.
        what: &'static str,
    },
    /// A mesh triangle refers to a vertex the mesh does not have.
    #[error("object {object}: triangle {triangle} refers to vertex {vertex}, but the mesh has {vertex_count} vertices")]
    VertexIndexOutOfRange {
        /// Object index of the mesh.
        object: u32,
        /// Index of the offending triangle.
        triangle: usize,
        /// The vertex index it names.
        vertex: u32,
        /// How many vertices the mesh has.
        vertex_count: usize,
    },
    /// More primitives than Embree's 32-bit ids (or turboray's) can name.
    #[error("object {object} has {count} {what}, more than Embree can hold in one geometry")]
    TooMany {
        /// Object index (or the first sphere's for the sphere geometry).
        object: u32,
        /// How many there are.
        count: usize,
        /// Of what.
        what: &'static str,
    },
}

/// Where the error callback leaves errors until the next check. Boxed inside [`DeviceInner`]
/// so its address, handed to Embree as the callback's user pointer, never changes.
type ErrorSlot = Mutex<Vec<(ErrorCode, String)>>;

/// Embree's error callback: records the error for the next [`Device::check`].
///
/// Embree may call it from any thread (e.g. its build threads during a commit): the slot is
/// a mutex. It never panics (a poisoned lock is still used), so no unwinding crosses into C.
unsafe extern "C" fn record_error(user: *mut c_void, code: u32, message: *const c_char) {
    let Some(code) = ErrorCode::from_raw(code) else { return };
    let message = if message.is_null() {
        String::new()
    } else {
        // SAFETY: Embree passes a NUL-terminated string valid for the duration of the call.
        unsafe { CStr::from_ptr(message) }.to_string_lossy().into_owned()
    };
    // SAFETY: `user` is the `ErrorSlot` registered in `Device::with_config`, which lives as
    // long as the device (it is dropped only after `rtcReleaseDevice`).
    let slot = unsafe { &*(user as *const ErrorSlot) };
    slot.lock().unwrap_or_else(std::sync::PoisonError::into_inner).push((code, message));
}

/// Embree's memory monitor (Embree 3): adds each allocation's bytes (freed ones negative) to
/// the device's count and allows it. Embree calls it from any thread; it never panics.
#[cfg(not(feature = "embree4"))]
unsafe extern "C" fn count_memory(user: *mut c_void, bytes: isize, _post: bool) -> bool {
    // SAFETY: `user` is the counter registered in `Device::with_config`, which lives as long
    // as the device (it is dropped only after `rtcReleaseDevice`).
    let allocated = unsafe { &*(user as *const AtomicIsize) };
    allocated.fetch_add(bytes, Ordering::Relaxed);
    true
}

struct DeviceInner {
    raw: ffi::RTCDevice,
    errors: Box<ErrorSlot>,
    /// Bytes Embree holds on this device, from its memory monitor (boxed: a stable address).
    allocated: Box<AtomicIsize>,
}

// SAFETY: an Embree device handle may be used from any thread (Embree's API is thread-safe
// for distinct objects and reference counting is atomic); the error slot is a mutex.
unsafe impl Send for DeviceInner {}
// SAFETY: see `Send`.
unsafe impl Sync for DeviceInner {}

impl Drop for DeviceInner {
    fn drop(&mut self) {
        // SAFETY: `raw` is a live device we own one reference to. Scenes hold their own
        // references (and every scene of ours holds an `Arc` of this device anyway).
        unsafe { ffi::rtcReleaseDevice(self.raw) };
        // `errors` is dropped after this, so a callback during release still finds its slot.
    }
}

/// An Embree device: the library's context for building and querying scenes. Cheap to
/// clone (shared, reference counted); released when the last clone, scene builder and
/// accelerator made from it are gone.
#[derive(Clone)]
pub struct Device {
    inner: Arc<DeviceInner>,
}

impl std::fmt::Debug for Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Device").field("version", &self.version()).finish()
    }
}

impl Device {
    /// A device with Embree's default configuration.
    ///
    /// # Errors
    /// [`EmbreeError::DeviceCreation`] if Embree cannot create one (e.g. an unsupported CPU).
    pub fn new() -> Result<Self, EmbreeError> {
        Self::with_config("")
    }

    /// A device with an Embree configuration string (e.g. `"threads=1"`; see
    /// `rtcNewDevice(3)`), its errors routed into [`EmbreeError`]s.
    ///
    /// # Errors
    /// [`EmbreeError::ConfigContainsNul`] for a string with a NUL byte,
    /// [`EmbreeError::DeviceCreation`] if Embree rejects the configuration.
    pub fn with_config(config: &str) -> Result<Self, EmbreeError> {
        let c_config = CString::new(config).map_err(|_| EmbreeError::ConfigContainsNul)?;
        // SAFETY: a valid NUL-terminated string that outlives the call.
        let raw = unsafe { ffi::rtcNewDevice(c_config.as_ptr()) };
        if raw.is_null() {
            // Without a device the error is in Embree's thread-local slot.
            // SAFETY: rtcGetDeviceError accepts NULL for exactly this case.
            let code = ffi::error_code(unsafe { ffi::rtcGetDeviceError(std::ptr::null_mut()) });
            return Err(EmbreeError::DeviceCreation {
                config: config.to_owned(),
                code: ErrorCode::from_raw(code).unwrap_or(ErrorCode::Unknown),
            });
        }
        let errors: Box<ErrorSlot> = Box::default();
        let user = std::ptr::from_ref::<ErrorSlot>(&errors).cast_mut().cast::<c_void>();
        // SAFETY: `raw` is live; `user` points to the boxed slot, which lives as long as the
        // device (see `DeviceInner::drop`); `record_error` has the callback's ABI.
        unsafe { ffi::rtcSetDeviceErrorFunction(raw, ffi::error_function(record_error), user) };
        let allocated: Box<AtomicIsize> = Box::default();
        #[cfg(not(feature = "embree4"))]
        {
            let counter = std::ptr::from_ref::<AtomicIsize>(&allocated).cast_mut().cast::<c_void>();
            // SAFETY: `raw` is live; `counter` points to the boxed counter, which lives as long
            // as the device (see `DeviceInner::drop`); `count_memory` has the callback's ABI.
            unsafe { ffi::rtcSetDeviceMemoryMonitorFunction(raw, Some(count_memory), counter) };
        }
        Ok(Self { inner: Arc::new(DeviceInner { raw, errors, allocated }) })
    }

    /// The Embree version that is running (e.g. 31305 for 3.13.5).
    #[must_use]
    pub fn version(&self) -> u32 {
        // SAFETY: a live device and a property every version has.
        let version = unsafe { ffi::rtcGetDeviceProperty(self.inner.raw, ffi::RTCDeviceProperty::VERSION) };
        u32::try_from(version).unwrap_or(0)
    }

    /// The bytes Embree holds on this device now (its BVHs, and the geometry buffers it
    /// allocated), counted by its memory monitor since the device was created; `None` with
    /// Embree 4 (feature `embree4`), where turboray installs no monitor.
    #[must_use]
    pub fn allocated_bytes(&self) -> Option<usize> {
        if cfg!(feature = "embree4") {
            return None;
        }
        usize::try_from(self.inner.allocated.load(Ordering::Relaxed)).ok()
    }

    /// Takes the errors Embree reported since the last check: `Ok` if there were none,
    /// otherwise the first one (later ones are usually its consequences and are dropped).
    /// The record is per device: when several scenes are built on one device at the same
    /// time, an error of one may surface in the other's check.
    ///
    /// # Errors
    /// [`EmbreeError::Device`] with Embree's code and message.
    pub fn check(&self) -> Result<(), EmbreeError> {
        let reported = std::mem::take(&mut *self.inner.errors.lock().unwrap_or_else(std::sync::PoisonError::into_inner));
        // Also clear (and use, if the callback said nothing) this thread's pending code.
        // SAFETY: a live device.
        let pending = ffi::error_code(unsafe { ffi::rtcGetDeviceError(self.inner.raw) });
        if let Some((code, message)) = reported.into_iter().next() {
            return Err(EmbreeError::Device { code, message });
        }
        match ErrorCode::from_raw(pending) {
            None => Ok(()),
            Some(code) => Err(EmbreeError::Device { code, message: String::new() }),
        }
    }

    /// The raw device handle, for the scene builder (valid as long as `self` is).
    pub(super) fn raw(&self) -> ffi::RTCDevice {
        self.inner.raw
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rejected_configuration_is_a_rust_error() {
        assert!(matches!(Device::with_config("threads=abc"), Err(EmbreeError::DeviceCreation { .. })));
        assert_eq!(Device::with_config("a\0b").unwrap_err(), EmbreeError::ConfigContainsNul);
    }
}
