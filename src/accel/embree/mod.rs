//! Intel Embree as an [`Accelerator`]: the only `unsafe` code of turboray, behind safe types.
//!
//! * [`Device`] owns an Embree device (released on drop) and turns the errors Embree reports
//!   through its error callback into [`EmbreeError`]s.
//! * [`SceneBuilder`] owns a scene that is being built; [`SceneBuilder::commit`] turns it
//!   into an [`EmbreeAccelerator`], a committed scene that can only be queried. The two are
//!   different types, so a scene is never queried before it is committed nor changed after.
//! * Triangle meshes become Embree triangle geometry over copies of their buffers (or, with
//!   [`TriangleTest::Watertight`], user geometry running the list backend's watertight test);
//!   spheres become one user geometry whose callbacks run
//!   [`crate::geometry::sphere::intersect`], the sphere test every backend shares.
//! * Hits come back as turboray [`PrimitiveId`]s (`geomID`/`primID` are mapped back to
//!   object and triangle index), so they can be compared with the list backend directly.
//!
//! # Ray interval
//!
//! The trait promises hits with `t` in the open interval (`t_min`, `t_max`); Embree tests a
//! closed interval `[tnear, tfar]`. Embree 3's robust triangle test (the Plücker test the
//! robust scene flag selects) compares the very float t it reports with tnear and tfar, and
//! the user-geometry callbacks here implement the closed interval exactly. So:
//! * [`Accelerator::intersect`] asks for the closed `[t_min, t_max]` and post-checks the
//!   closest hit: at (or, should Embree ever round, beyond) `t_max` means no hit; at or
//!   before `t_min` repeats the query with tnear just past that hit (at most [`RETRIES`]
//!   times), so a valid hit behind it is still found. The result is exact.
//! * [`Accelerator::occluded`] cannot post-check (Embree returns no distance), so it asks
//!   for the float-exact closed equivalent of the open interval, `[next_up(t_min),
//!   next_down(t_max)]` (no float lies strictly between `t_min` and `next_up(t_min)`), which
//!   is exact for the same reason.
//! * Embree accepts no interval that starts behind the origin: a negative `t_min` is
//!   treated as 0 (hits at t ≤ 0 are not reported).
//! * A ray with a non-finite or zero direction, a non-finite origin, or an empty interval
//!   hits nothing.
//! * Embree's geometry here is static: `ray.time` is ignored.

#[doc(hidden)]
pub mod ffi;

use std::ffi::{CStr, CString};
use std::os::raw::{c_char, c_void};
use std::sync::{Arc, Mutex};

use glam::Vec3;

use crate::accel::Accelerator;
use crate::geometry::{sphere, triangle, Geometry, Hit, Mesh, PrimitiveId, Shape};
use crate::math::Ray;

/// How many times [`EmbreeAccelerator::intersect`] re-asks Embree when the closest hit it
/// reports lies exactly at (or, should Embree round, before) `t_min` (see the module docs).
/// Each retry moves tnear strictly past the reported hit; after the last one the ray counts
/// as a miss (it would take more than this many primitives hit exactly at `t_min`).
pub const RETRIES: usize = 8;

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

struct DeviceInner {
    raw: ffi::RTCDevice,
    errors: Box<ErrorSlot>,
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
        Ok(Self { inner: Arc::new(DeviceInner { raw, errors }) })
    }

    /// The Embree version that is running (e.g. 31305 for 3.13.5).
    #[must_use]
    pub fn version(&self) -> u32 {
        // SAFETY: a live device and a property every version has.
        let version = unsafe { ffi::rtcGetDeviceProperty(self.inner.raw, ffi::RTCDeviceProperty::VERSION) };
        u32::try_from(version).unwrap_or(0)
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

    fn raw(&self) -> ffi::RTCDevice {
        self.inner.raw
    }
}

/// An owned scene handle, released on drop.
struct SceneHandle(ffi::RTCScene);

impl Drop for SceneHandle {
    fn drop(&mut self) {
        // SAFETY: we own one reference to this live scene.
        unsafe { ffi::rtcReleaseScene(self.0) };
    }
}

/// An owned geometry handle, released on drop (after attaching, the scene holds its own
/// reference).
struct GeometryHandle(ffi::RTCGeometry);

impl Drop for GeometryHandle {
    fn drop(&mut self) {
        // SAFETY: we own one reference to this live geometry.
        unsafe { ffi::rtcReleaseGeometry(self.0) };
    }
}

/// How the triangles of meshes are intersected.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum TriangleTest {
    /// Embree's own triangle geometry in robust mode: the fast path. Watertight across
    /// shared edges; a ray aimed exactly at a shared vertex can slip through (Embree 3.13.5:
    /// 19 of 41 088 such rays from inside a closed icosphere, 0 of over a million aimed at
    /// its edges). Hits agree with the list backend to rounding.
    #[default]
    Embree,
    /// User geometry whose callbacks run [`crate::geometry::triangle::intersect_watertight`],
    /// the list backend's test: the same t and barycentrics as the list backend, watertight
    /// at vertices too, but slower (Embree's BVH, Rust's per-triangle test: about 1.25× the
    /// time of `Embree` on the bunny's primary rays, `benches/embree_wrapper.rs`).
    Watertight,
}

/// A mesh of the watertight user geometry, as its callbacks see it.
#[derive(Debug)]
struct WatertightMesh {
    positions: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
}

impl WatertightMesh {
    #[inline]
    fn corners(&self, index: u32) -> [Vec3; 3] {
        let [a, b, c] = self.triangles[index as usize];
        [self.positions[a as usize], self.positions[b as usize], self.positions[c as usize]]
    }
}

/// One sphere of the user geometry, as its callbacks see it.
#[derive(Clone, Copy, Debug)]
struct SpherePrimitive {
    center: Vec3,
    radius: f32,
    object: u32,
}

/// What an Embree geometry id stands for.
#[derive(Clone, Copy, Debug)]
enum GeometryKind {
    /// A mesh: `primID` is the triangle index of object `object`.
    Mesh { object: u32 },
    /// The sphere user geometry: `primID` indexes `EmbreeAccelerator::spheres`.
    Spheres,
}

/// A scene being built: add meshes and spheres, then [`commit`](Self::commit). Dropping it
/// releases the scene.
pub struct SceneBuilder {
    // Field order is drop order: the scene goes before the device it belongs to.
    scene: SceneHandle,
    geometries: Vec<Option<GeometryKind>>,
    spheres: Vec<SpherePrimitive>,
    // Boxed on purpose: Embree holds pointers to each mesh, which must not move when the
    // vector grows.
    #[allow(clippy::vec_box)]
    watertight_meshes: Vec<Box<WatertightMesh>>,
    triangle_test: TriangleTest,
    device: Device,
}

impl std::fmt::Debug for SceneBuilder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SceneBuilder")
            .field("geometries", &self.geometries.len())
            .field("spheres", &self.spheres.len())
            .field("triangle_test", &self.triangle_test)
            .finish_non_exhaustive()
    }
}

impl SceneBuilder {
    /// An empty scene on `device`, with the robust flag (Embree's Plücker triangle test,
    /// watertight along shared edges, and conservative traversal; see [`TriangleTest`] for
    /// rays through shared vertices), meshes intersected by [`TriangleTest::Embree`].
    ///
    /// # Errors
    /// Any error Embree reports while creating the scene.
    pub fn new(device: &Device) -> Result<Self, EmbreeError> {
        // SAFETY: a live device.
        let raw = unsafe { ffi::rtcNewScene(device.raw()) };
        device.check()?;
        if raw.is_null() {
            return Err(EmbreeError::NullHandle { what: "scene" });
        }
        let scene = SceneHandle(raw);
        // SAFETY: a live scene that is not being committed.
        unsafe { ffi::rtcSetSceneFlags(scene.0, ffi::RTCSceneFlags::ROBUST) };
        device.check()?;
        Ok(Self {
            scene,
            geometries: Vec::new(),
            spheres: Vec::new(),
            watertight_meshes: Vec::new(),
            triangle_test: TriangleTest::default(),
            device: device.clone(),
        })
    }

    /// Sets how the meshes added from now on are intersected (default
    /// [`TriangleTest::Embree`]).
    #[must_use]
    pub fn with_triangle_test(mut self, test: TriangleTest) -> Self {
        self.triangle_test = test;
        self
    }

    /// Adds the triangles of `mesh` as object `object`: hits on triangle `i` are reported as
    /// `PrimitiveId { object, index: i }` with Embree's (= turboray's) barycentrics, by the
    /// builder's [`TriangleTest`]. The vertex and index data are copied; a mesh without
    /// triangles adds nothing.
    ///
    /// # Errors
    /// [`EmbreeError::VertexIndexOutOfRange`] if a triangle names a missing vertex,
    /// [`EmbreeError::TooMany`] beyond 2³² − 1 vertices or triangles, or any error Embree
    /// reports.
    pub fn add_mesh(&mut self, object: u32, mesh: &Mesh) -> Result<(), EmbreeError> {
        if mesh.triangles.is_empty() {
            return Ok(());
        }
        let vertex_count = mesh.positions.len();
        for (triangle, corners) in mesh.triangles.iter().enumerate() {
            if let Some(&vertex) = corners.iter().find(|&&v| v as usize >= vertex_count) {
                return Err(EmbreeError::VertexIndexOutOfRange { object, triangle, vertex, vertex_count });
            }
        }
        if u32::try_from(vertex_count).is_err() {
            return Err(EmbreeError::TooMany { object, count: vertex_count, what: "vertices" });
        }
        if u32::try_from(mesh.triangles.len()).is_err() {
            return Err(EmbreeError::TooMany { object, count: mesh.triangles.len(), what: "triangles" });
        }
        if self.triangle_test == TriangleTest::Watertight {
            return self.add_watertight_mesh(object, mesh);
        }
        let device = self.device.clone();
        // SAFETY: a live device; the geometry type exists in every version.
        let raw = unsafe { ffi::rtcNewGeometry(device.raw(), ffi::RTCGeometryType::TRIANGLE) };
        device.check()?;
        if raw.is_null() {
            return Err(EmbreeError::NullHandle { what: "triangle geometry" });
        }
        let geometry = GeometryHandle(raw);
        // Embree allocates these buffers itself, padded so that the last vertex can be read
        // with a 16-byte load (rtcSetNewGeometryBuffer(3)), and frees them with the geometry.
        let vertices = new_buffer(&device, &geometry, ffi::RTCBufferType::VERTEX, ffi::RTCFormat::FLOAT3, 12, vertex_count)?;
        let flat_positions = mesh.positions.iter().flat_map(|p| p.to_array());
        // SAFETY: `vertices` is a fresh, 4-byte aligned buffer of vertex_count · 3 floats.
        let vertex_slice = unsafe { std::slice::from_raw_parts_mut(vertices.cast::<f32>(), vertex_count * 3) };
        for (dst, src) in vertex_slice.iter_mut().zip(flat_positions) {
            *dst = src;
        }
        let triangle_count = mesh.triangles.len();
        let indices = new_buffer(&device, &geometry, ffi::RTCBufferType::INDEX, ffi::RTCFormat::UINT3, 12, triangle_count)?;
        // SAFETY: `indices` is a fresh, 4-byte aligned buffer of triangle_count · 3 u32s.
        let index_slice = unsafe { std::slice::from_raw_parts_mut(indices.cast::<u32>(), triangle_count * 3) };
        for (dst, src) in index_slice.iter_mut().zip(mesh.triangles.iter().flatten()) {
            *dst = *src;
        }
        self.attach(geometry, GeometryKind::Mesh { object })
    }

    /// A mesh as user geometry over a copy of its data (validated by `add_mesh`).
    fn add_watertight_mesh(&mut self, object: u32, mesh: &Mesh) -> Result<(), EmbreeError> {
        let data = Box::new(WatertightMesh { positions: mesh.positions.clone(), triangles: mesh.triangles.clone() });
        let count = data.triangles.len() as u32; // checked to fit by `add_mesh`
        let user = std::ptr::from_ref::<WatertightMesh>(&data).cast_mut().cast::<c_void>();
        let geometry = self.new_user_geometry(count, user, Some(triangle_bounds), Some(triangle_intersect), Some(triangle_occluded))?;
        // The box moves into the list; its heap data, which `user` points to, does not.
        self.watertight_meshes.push(data);
        self.attach(geometry, GeometryKind::Mesh { object })
    }

    /// A user geometry of `count` primitives with the three callbacks and `user` as their
    /// data.
    fn new_user_geometry(
        &self,
        count: u32,
        user: *mut c_void,
        bounds: ffi::RTCBoundsFunction,
        intersect: ffi::RTCIntersectFunctionN,
        occluded: ffi::RTCOccludedFunctionN,
    ) -> Result<GeometryHandle, EmbreeError> {
        let device = &self.device;
        // SAFETY: a live device.
        let raw = unsafe { ffi::rtcNewGeometry(device.raw(), ffi::RTCGeometryType::USER) };
        device.check()?;
        if raw.is_null() {
            return Err(EmbreeError::NullHandle { what: "user geometry" });
        }
        let geometry = GeometryHandle(raw);
        // SAFETY: a live geometry. The caller guarantees that `user` points to data that
        // the accelerator keeps alive (and unchanged) for as long as the scene exists; the
        // callbacks only read it. Bounds, intersect and occluded callbacks are all set (a
        // user geometry without a bounds callback crashes Embree's build).
        unsafe {
            ffi::rtcSetGeometryUserPrimitiveCount(geometry.0, count);
            ffi::rtcSetGeometryUserData(geometry.0, user);
            ffi::rtcSetGeometryBoundsFunction(geometry.0, bounds, user);
            ffi::rtcSetGeometryIntersectFunction(geometry.0, intersect);
            ffi::rtcSetGeometryOccludedFunction(geometry.0, occluded);
        }
        device.check()?;
        Ok(geometry)
    }

    /// Adds a sphere as object `object` (hits reported as `PrimitiveId { object, index: 0 }`,
    /// u = v = 0), intersected by [`crate::geometry::sphere::intersect`].
    pub fn add_sphere(&mut self, object: u32, center: Vec3, radius: f32) {
        self.spheres.push(SpherePrimitive { center, radius, object });
    }

    /// Commits the scene (builds Embree's BVH) and returns the accelerator that queries it.
    ///
    /// # Errors
    /// Any error Embree reports while creating the sphere geometry or building.
    pub fn commit(mut self) -> Result<EmbreeAccelerator, EmbreeError> {
        let spheres: Box<[SpherePrimitive]> = std::mem::take(&mut self.spheres).into_boxed_slice();
        if !spheres.is_empty() {
            let count = u32::try_from(spheres.len()).map_err(|_| EmbreeError::TooMany {
                object: spheres[0].object,
                count: spheres.len(),
                what: "spheres",
            })?;
            // The boxed slice is kept by the accelerator, unchanged, as long as the scene.
            let user = spheres.as_ptr().cast_mut().cast::<c_void>();
            let geometry = self.new_user_geometry(count, user, Some(sphere_bounds), Some(sphere_intersect), Some(sphere_occluded))?;
            self.attach(geometry, GeometryKind::Spheres)?;
        }
        // SAFETY: a live scene with committed geometries, committed from one thread.
        unsafe { ffi::rtcCommitScene(self.scene.0) };
        self.device.check()?;
        let geometries = std::mem::take(&mut self.geometries);
        let watertight_meshes = std::mem::take(&mut self.watertight_meshes);
        Ok(EmbreeAccelerator {
            scene: self.scene,
            spheres,
            watertight_meshes,
            geometries,
            triangle_test: self.triangle_test,
            device: self.device,
        })
    }

    /// Commits `geometry`, attaches it to the scene and records what its id stands for.
    fn attach(&mut self, geometry: GeometryHandle, kind: GeometryKind) -> Result<(), EmbreeError> {
        // SAFETY: a live geometry and scene; the scene takes its own reference on attach and
        // `geometry` releases ours when dropped at the end of this function.
        let id = unsafe {
            ffi::rtcCommitGeometry(geometry.0);
            ffi::rtcAttachGeometry(self.scene.0, geometry.0)
        };
        self.device.check()?;
        let index = id as usize;
        if id == ffi::INVALID_GEOMETRY_ID {
            return Err(EmbreeError::NullHandle { what: "geometry id" });
        }
        if self.geometries.len() <= index {
            self.geometries.resize(index + 1, None);
        }
        self.geometries[index] = Some(kind);
        Ok(())
    }
}

/// `rtcSetNewGeometryBuffer` with the error check; the buffer belongs to the geometry.
fn new_buffer(
    device: &Device,
    geometry: &GeometryHandle,
    kind: ffi::RTCBufferType,
    format: ffi::RTCFormat,
    byte_stride: usize,
    count: usize,
) -> Result<*mut c_void, EmbreeError> {
    // SAFETY: a live geometry; Embree validates the stride and count and reports errors.
    let buffer = unsafe { ffi::rtcSetNewGeometryBuffer(geometry.0, kind, 0, format, byte_stride, count) };
    device.check()?;
    if buffer.is_null() {
        return Err(EmbreeError::NullHandle { what: "buffer" });
    }
    Ok(buffer)
}

/// Bounds callback of the sphere user geometry: the sphere's box, grown by a few ulps so
/// that rounding in Embree's box test never culls a hit the sphere test would find.
unsafe extern "C" fn sphere_bounds(args: *const ffi::RTCBoundsFunctionArguments) {
    // SAFETY: Embree passes valid arguments; the user pointer is the sphere slice (see
    // `SceneBuilder::commit`) and primID is below its length (the primitive count).
    unsafe {
        let args = &*args;
        let sphere = &*args.geometryUserPtr.cast::<SpherePrimitive>().add(args.primID as usize);
        let pad = sphere.radius.abs() * 4.0 * f32::EPSILON + sphere.center.abs().max_element() * 4.0 * f32::EPSILON;
        let r = sphere.radius.abs() + pad;
        let bounds = &mut *args.bounds_o;
        bounds.lower_x = sphere.center.x - r;
        bounds.lower_y = sphere.center.y - r;
        bounds.lower_z = sphere.center.z - r;
        bounds.upper_x = sphere.center.x + r;
        bounds.upper_y = sphere.center.y + r;
        bounds.upper_z = sphere.center.z + r;
    }
}

/// Reads ray `lane` of an SOA packet of width `n` as a turboray ray over Embree's closed
/// interval [tnear, tfar] (the open interval of its neighbouring floats).
///
/// # Safety
/// `base` points to a live `RTCRayN`/`RTCRayHitN` of width `n` and `lane < n`.
#[inline]
unsafe fn read_ray(base: *const f32, n: usize, lane: usize) -> Ray {
    use ffi::field::{DIR_X, DIR_Y, DIR_Z, ORG_X, ORG_Y, ORG_Z, TFAR, TIME, TNEAR};
    // SAFETY: guaranteed by the caller.
    let get = |field| unsafe { *base.add(ffi::soa_index(field, n, lane)) };
    Ray {
        origin: Vec3::new(get(ORG_X), get(ORG_Y), get(ORG_Z)),
        direction: Vec3::new(get(DIR_X), get(DIR_Y), get(DIR_Z)),
        t_min: next_down(get(TNEAR)),
        t_max: next_up(get(TFAR)),
        time: get(TIME),
    }
}

/// Intersect callback of the sphere user geometry: for each active ray (valid = −1), the
/// shared sphere test; a hit updates tfar, Ng (outward, unnormalised), u = v = 0, primID,
/// geomID and instID.
unsafe extern "C" fn sphere_intersect(args: *const ffi::RTCIntersectFunctionNArguments) {
    use ffi::field::{GEOM_ID, INST_ID, NG_X, NG_Y, NG_Z, PRIM_ID, TFAR, U, V};
    // SAFETY: Embree passes valid arguments: `valid` has N entries, `rayhit` is an SOA
    // packet of width N, the user pointer is the sphere slice and primID indexes it,
    // `context` is the query's live context.
    unsafe {
        let args = &*args;
        let n = args.N as usize;
        let sphere = &*args.geometryUserPtr.cast::<SpherePrimitive>().add(args.primID as usize);
        let inst_id = (*args.context).instID[0];
        let floats = args.rayhit.cast::<f32>();
        let words = args.rayhit.cast::<u32>();
        for lane in 0..n {
            if *args.valid.add(lane) != -1 {
                continue;
            }
            let ray = read_ray(floats, n, lane);
            if let Some(t) = sphere::intersect(&ray, sphere.center, sphere.radius) {
                let normal = ray.point_at(t) - sphere.center;
                *floats.add(ffi::soa_index(TFAR, n, lane)) = t;
                *floats.add(ffi::soa_index(NG_X, n, lane)) = normal.x;
                *floats.add(ffi::soa_index(NG_Y, n, lane)) = normal.y;
                *floats.add(ffi::soa_index(NG_Z, n, lane)) = normal.z;
                *floats.add(ffi::soa_index(U, n, lane)) = 0.0;
                *floats.add(ffi::soa_index(V, n, lane)) = 0.0;
                *words.add(ffi::soa_index(PRIM_ID, n, lane)) = args.primID;
                *words.add(ffi::soa_index(GEOM_ID, n, lane)) = args.geomID;
                *words.add(ffi::soa_index(INST_ID, n, lane)) = inst_id;
            }
        }
    }
}

/// Occluded callback of the sphere user geometry: for each active ray that the shared
/// sphere test hits, tfar = −∞ (Embree's "occluded" mark).
unsafe extern "C" fn sphere_occluded(args: *const ffi::RTCOccludedFunctionNArguments) {
    use ffi::field::TFAR;
    // SAFETY: as in `sphere_intersect`, with `ray` an SOA ray packet of width N.
    unsafe {
        let args = &*args;
        let n = args.N as usize;
        let sphere = &*args.geometryUserPtr.cast::<SpherePrimitive>().add(args.primID as usize);
        let floats = args.ray.cast::<f32>();
        for lane in 0..n {
            if *args.valid.add(lane) != -1 {
                continue;
            }
            let ray = read_ray(floats, n, lane);
            if sphere::intersect(&ray, sphere.center, sphere.radius).is_some() {
                *floats.add(ffi::soa_index(TFAR, n, lane)) = f32::NEG_INFINITY;
            }
        }
    }
}

/// Bounds callback of the watertight triangle user geometry: the triangle's box, grown by a
/// few ulps (as for spheres).
unsafe extern "C" fn triangle_bounds(args: *const ffi::RTCBoundsFunctionArguments) {
    // SAFETY: Embree passes valid arguments; the user pointer is a `WatertightMesh` (see
    // `SceneBuilder::add_watertight_mesh`) and primID is below its triangle count.
    unsafe {
        let args = &*args;
        let mesh = &*args.geometryUserPtr.cast::<WatertightMesh>();
        let [a, b, c] = mesh.corners(args.primID);
        let (lower, upper) = (a.min(b).min(c), a.max(b).max(c));
        let pad = (upper - lower).max_element() * 4.0 * f32::EPSILON + lower.abs().max(upper.abs()).max_element() * 4.0 * f32::EPSILON;
        let bounds = &mut *args.bounds_o;
        bounds.lower_x = lower.x - pad;
        bounds.lower_y = lower.y - pad;
        bounds.lower_z = lower.z - pad;
        bounds.upper_x = upper.x + pad;
        bounds.upper_y = upper.y + pad;
        bounds.upper_z = upper.z + pad;
    }
}

/// Intersect callback of the watertight triangle user geometry: for each active ray, the
/// list backend's watertight test; a hit updates tfar, Ng (by winding, unnormalised), u, v
/// (weights of the second and third vertex), primID, geomID and instID.
unsafe extern "C" fn triangle_intersect(args: *const ffi::RTCIntersectFunctionNArguments) {
    use ffi::field::{GEOM_ID, INST_ID, NG_X, NG_Y, NG_Z, PRIM_ID, TFAR, U, V};
    // SAFETY: as in `sphere_intersect`, with the user pointer a `WatertightMesh`.
    unsafe {
        let args = &*args;
        let n = args.N as usize;
        let mesh = &*args.geometryUserPtr.cast::<WatertightMesh>();
        let [a, b, c] = mesh.corners(args.primID);
        let inst_id = (*args.context).instID[0];
        let floats = args.rayhit.cast::<f32>();
        let words = args.rayhit.cast::<u32>();
        for lane in 0..n {
            if *args.valid.add(lane) != -1 {
                continue;
            }
            let ray = read_ray(floats, n, lane);
            if let Some((t, u, v)) = triangle::intersect_watertight(&ray, a, b, c) {
                let normal = (b - a).cross(c - a);
                *floats.add(ffi::soa_index(TFAR, n, lane)) = t;
                *floats.add(ffi::soa_index(NG_X, n, lane)) = normal.x;
                *floats.add(ffi::soa_index(NG_Y, n, lane)) = normal.y;
                *floats.add(ffi::soa_index(NG_Z, n, lane)) = normal.z;
                *floats.add(ffi::soa_index(U, n, lane)) = u;
                *floats.add(ffi::soa_index(V, n, lane)) = v;
                *words.add(ffi::soa_index(PRIM_ID, n, lane)) = args.primID;
                *words.add(ffi::soa_index(GEOM_ID, n, lane)) = args.geomID;
                *words.add(ffi::soa_index(INST_ID, n, lane)) = inst_id;
            }
        }
    }
}

/// Occluded callback of the watertight triangle user geometry: tfar = −∞ on a hit.
unsafe extern "C" fn triangle_occluded(args: *const ffi::RTCOccludedFunctionNArguments) {
    use ffi::field::TFAR;
    // SAFETY: as in `sphere_occluded`, with the user pointer a `WatertightMesh`.
    unsafe {
        let args = &*args;
        let n = args.N as usize;
        let mesh = &*args.geometryUserPtr.cast::<WatertightMesh>();
        let [a, b, c] = mesh.corners(args.primID);
        let floats = args.ray.cast::<f32>();
        for lane in 0..n {
            if *args.valid.add(lane) != -1 {
                continue;
            }
            let ray = read_ray(floats, n, lane);
            if triangle::intersect_watertight(&ray, a, b, c).is_some() {
                *floats.add(ffi::soa_index(TFAR, n, lane)) = f32::NEG_INFINITY;
            }
        }
    }
}

use crate::math::{next_down, next_up};

/// A committed Embree scene over a turboray [`Geometry`]: answers ray queries from any
/// number of threads and reports the same [`PrimitiveId`]s as the list backend.
pub struct EmbreeAccelerator {
    // Field order is drop order: the scene (whose callbacks read `spheres` and
    // `watertight_meshes`) goes first, the device last.
    scene: SceneHandle,
    spheres: Box<[SpherePrimitive]>,
    // Boxed on purpose (see `SceneBuilder`).
    #[allow(clippy::vec_box)]
    watertight_meshes: Vec<Box<WatertightMesh>>,
    geometries: Vec<Option<GeometryKind>>,
    triangle_test: TriangleTest,
    device: Device,
}

// SAFETY: after rtcCommitScene an Embree scene may be queried (rtcIntersect1/rtcOccluded1)
// from any number of threads at once; this type offers nothing but queries and drop. Each
// query builds its own ray and context on its own stack. The sphere and mesh data the
// callbacks read is immutable, and `Device` is Send + Sync.
unsafe impl Send for EmbreeAccelerator {}
// SAFETY: see `Send`.
unsafe impl Sync for EmbreeAccelerator {}

impl std::fmt::Debug for EmbreeAccelerator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EmbreeAccelerator")
            .field("geometries", &self.geometries.len())
            .field("spheres", &self.spheres.len())
            .field("watertight_meshes", &self.watertight_meshes.len())
            .field("device", &self.device)
            .finish_non_exhaustive()
    }
}

impl EmbreeAccelerator {
    /// How this scene's mesh triangles are intersected.
    #[must_use]
    pub fn triangle_test(&self) -> TriangleTest {
        self.triangle_test
    }

    /// Builds the accelerator for `geometry` on a new default device: object `i` of
    /// `geometry.objects` is reported as `PrimitiveId { object: i, .. }`.
    ///
    /// # Errors
    /// Any [`EmbreeError`] from creating the device or building the scene (e.g. a triangle
    /// naming a missing vertex).
    pub fn build(geometry: &Geometry) -> Result<Self, EmbreeError> {
        Self::build_on(&Device::new()?, geometry)
    }

    /// [`build`](Self::build) on an existing device, with Embree's own triangle test.
    ///
    /// # Errors
    /// As for [`build`](Self::build).
    pub fn build_on(device: &Device, geometry: &Geometry) -> Result<Self, EmbreeError> {
        Self::build_with(device, geometry, TriangleTest::Embree)
    }

    /// [`build`](Self::build) on an existing device, meshes intersected by `triangle_test`.
    ///
    /// # Errors
    /// As for [`build`](Self::build).
    pub fn build_with(device: &Device, geometry: &Geometry, triangle_test: TriangleTest) -> Result<Self, EmbreeError> {
        let mut builder = SceneBuilder::new(device)?.with_triangle_test(triangle_test);
        for (index, object) in geometry.objects.iter().enumerate() {
            let object_index = u32::try_from(index).map_err(|_| EmbreeError::TooMany {
                object: u32::MAX,
                count: geometry.objects.len(),
                what: "objects",
            })?;
            match &object.shape {
                Shape::Mesh(mesh) => builder.add_mesh(object_index, mesh)?,
                Shape::Sphere(s) => builder.add_sphere(object_index, s.center, s.radius),
            }
        }
        builder.commit()
    }

    /// The device the scene lives on.
    #[must_use]
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The raw committed scene, for the `embree_wrapper` benchmark's baseline that calls
    /// `rtcIntersect1` itself. Valid as long as `self` is.
    #[doc(hidden)]
    #[must_use]
    pub fn raw_scene(&self) -> ffi::RTCScene {
        self.scene.0
    }

    /// The interval Embree may be asked about, `None` if the ray cannot hit anything.
    #[inline]
    fn segment(ray: &Ray) -> Option<(f32, f32)> {
        let valid =
            ray.origin.is_finite() && ray.direction.is_finite() && ray.direction != Vec3::ZERO && ray.t_min < ray.t_max && ray.t_max > 0.0;
        valid.then(|| (ray.t_min.max(0.0), ray.t_max))
    }

    /// An Embree ray with the given interval, mask all ones, no hit yet.
    #[inline]
    fn embree_ray(ray: &Ray, tnear: f32, tfar: f32) -> ffi::RTCRay {
        ffi::RTCRay {
            org_x: ray.origin.x,
            org_y: ray.origin.y,
            org_z: ray.origin.z,
            tnear,
            dir_x: ray.direction.x,
            dir_y: ray.direction.y,
            dir_z: ray.direction.z,
            time: 0.0,
            tfar,
            mask: ffi::RAY_MASK_ALL,
            id: 0,
            flags: 0,
        }
    }

    /// The turboray hit for Embree's hit record (`None` for an id we never handed out).
    #[inline]
    fn hit_from(&self, t: f32, hit: &ffi::RTCHit) -> Option<Hit> {
        match self.geometries.get(hit.geomID as usize).copied().flatten()? {
            GeometryKind::Mesh { object } => Some(Hit { t, primitive: PrimitiveId { object, index: hit.primID }, u: hit.u, v: hit.v }),
            GeometryKind::Spheres => {
                let sphere = self.spheres.get(hit.primID as usize)?;
                Some(Hit { t, primitive: PrimitiveId { object: sphere.object, index: 0 }, u: 0.0, v: 0.0 })
            }
        }
    }
}

impl Accelerator for EmbreeAccelerator {
    /// The closest hit with t in (t_min, t_max) (see the module docs for how Embree's
    /// closed interval is made open, and for negative `t_min`).
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let (t_min, t_max) = Self::segment(ray)?;
        // Embree gets the closed [t_min, t_max]; a hit exactly at an end is then excluded
        // by the checks below (at t_max: the closest hit is no hit; at t_min: ask again past
        // it).
        let mut tnear = t_min;
        for _ in 0..=RETRIES {
            let mut rayhit = ffi::RTCRayHit {
                ray: Self::embree_ray(ray, tnear, t_max),
                hit: ffi::RTCHit {
                    geomID: ffi::INVALID_GEOMETRY_ID,
                    primID: ffi::INVALID_GEOMETRY_ID,
                    instID: [ffi::INVALID_GEOMETRY_ID; 1],
                    ..Default::default()
                },
            };
            // SAFETY: a committed scene, kept alive by `self`; a fully initialised, 16-byte
            // aligned ray-hit with finite origin and direction and 0 ≤ tnear < tfar.
            unsafe { ffi::intersect1(self.scene.0, &mut rayhit) };
            if rayhit.hit.geomID == ffi::INVALID_GEOMETRY_ID {
                return None;
            }
            // Not NaN: Embree only reports t with tnear ≤ t ≤ tfar.
            let t = rayhit.ray.tfar;
            if t >= t_max {
                return None;
            }
            if t > t_min {
                return self.hit_from(t, &rayhit.hit);
            }
            tnear = next_up(t.max(tnear));
            if tnear >= t_max {
                return None;
            }
        }
        None
    }

    /// Whether anything is hit with t in (t_min, t_max) (see the module docs for how
    /// Embree's closed interval is made open, and for negative `t_min`).
    fn occluded(&self, ray: &Ray) -> bool {
        let Some((t_min, t_max)) = Self::segment(ray) else { return false };
        let (tnear, tfar) = (next_up(t_min), next_down(t_max));
        // Neither is NaN (`segment` checked the interval).
        if tnear > tfar {
            return false;
        }
        let mut embree_ray = Self::embree_ray(ray, tnear, tfar);
        // SAFETY: as in `intersect`.
        unsafe { ffi::occluded1(self.scene.0, &mut embree_ray) };
        embree_ray.tfar == f32::NEG_INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn next_up_and_down_step_one_float() {
        assert_eq!(next_up(1.0), 1.0 + f32::EPSILON);
        assert_eq!(next_down(1.0), 1.0 - f32::EPSILON / 2.0);
        assert_eq!(next_up(0.0), f32::from_bits(1));
        assert_eq!(next_up(-0.0), f32::from_bits(1));
        assert_eq!(next_down(0.0), -f32::from_bits(1));
        assert_eq!(next_up(-1.0), -(1.0 - f32::EPSILON / 2.0));
        assert_eq!(next_up(f32::INFINITY), f32::INFINITY);
        assert_eq!(next_down(f32::INFINITY), f32::MAX);
        assert_eq!(next_up(f32::MAX), f32::INFINITY);
        assert!(next_up(f32::NAN).is_nan());
    }

    /// A misaligned buffer stride is an error Embree reports through the error callback
    /// (`RTC_ERROR_INVALID_OPERATION`, "data must be 4 bytes aligned"): it must come back
    /// as an `EmbreeError::Device` with Embree's message, and the device must be clean after.
    #[test]
    fn callback_errors_become_rust_errors() {
        let device = Device::new().expect("device");
        let builder = SceneBuilder::new(&device).expect("scene");
        // SAFETY: a live device; the geometry type exists.
        let geometry = GeometryHandle(unsafe { ffi::rtcNewGeometry(device.raw(), ffi::RTCGeometryType::TRIANGLE) });
        device.check().expect("no error yet");
        let result = new_buffer(&device, &geometry, ffi::RTCBufferType::VERTEX, ffi::RTCFormat::FLOAT3, 6, 3);
        match result {
            Err(EmbreeError::Device { code, message }) => {
                assert_eq!(code, ErrorCode::InvalidOperation);
                assert!(message.contains("aligned"), "message: {message}");
            }
            other => panic!("expected a device error, got {other:?}"),
        }
        assert_eq!(device.check(), Ok(()), "the error must be taken, not left behind");
        drop(geometry);
        drop(builder);
    }

    #[test]
    fn an_empty_scene_commits_and_hits_nothing() {
        let device = Device::new().expect("device");
        let accelerator = SceneBuilder::new(&device).and_then(SceneBuilder::commit).expect("empty scene");
        assert_eq!(accelerator.intersect(&Ray::new(Vec3::ZERO, Vec3::X)), None);
        assert!(!accelerator.occluded(&Ray::new(Vec3::ZERO, Vec3::X)));
        assert_eq!(device.check(), Ok(()));
    }

    #[test]
    fn a_rejected_configuration_is_a_rust_error() {
        assert!(matches!(Device::with_config("threads=abc"), Err(EmbreeError::DeviceCreation { .. })));
        assert_eq!(Device::with_config("a\0b").unwrap_err(), EmbreeError::ConfigContainsNul);
    }
}
