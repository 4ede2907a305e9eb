//! What `--stats` reports about one render, gathered here and printed by the command line:
//! the time of each phase, the accelerator's build time, memory and shape, and the peak memory
//! of the process. Rays by kind and the samples-per-pixel histogram are in
//! [`RenderStatistics`](crate::render::RenderStatistics).

use crate::accel::backend::Backend;
use crate::accel::kdtree::KdTreeStats;
use crate::accel::AcceleratorKind;
use crate::geometry::Geometry;

/// Wall-clock seconds of each phase of a render from the command line.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhaseSeconds {
    /// Reading and checking the scene file and loading what it names (OBJ files, bitmaps).
    pub parse: f64,
    /// Building the accelerator.
    pub build: f64,
    /// Rendering (the motion mask's pre-pass included).
    pub render: f64,
    /// Writing the image.
    pub write: f64,
}

impl PhaseSeconds {
    /// The sum of the phases.
    #[must_use]
    pub fn total(&self) -> f64 {
        self.parse + self.build + self.render + self.write
    }
}

/// What is known of a built accelerator.
#[derive(Clone, Debug, PartialEq)]
pub struct AcceleratorStatistics {
    pub kind: AcceleratorKind,
    /// Wall-clock seconds of [`Backend::build`] (every part of it: the static objects' and
    /// each moving object's).
    pub build_seconds: f64,
    /// Primitives (triangles and spheres) of the geometry it was built over.
    pub primitives: usize,
    /// Moving objects, each with its own accelerator besides the static objects' one.
    pub moving_objects: usize,
    /// Heap bytes of the accelerator's own structures (all its parts): the kd-tree's own
    /// count, Embree's memory monitor on the device of all its parts (Embree 3); `None` when
    /// the backend does not say (Embree 4: no monitor is installed).
    pub memory_bytes: Option<usize>,
    /// The kd-tree's shape over the static objects (the kd-tree backends only).
    pub kd_tree: Option<KdTreeStats>,
    /// The running Embree's version, e.g. 31305 for 3.13.5 (the Embree backends only). Its API
    /// reports no tree shape (nodes, depth, leaves): besides the memory, this is all it says.
    pub embree_version: Option<u32>,
}

impl AcceleratorStatistics {
    /// The statistics of `backend`, built over `geometry` in `build_seconds`.
    #[must_use]
    pub fn of(backend: &Backend<'_>, geometry: &Geometry, build_seconds: f64) -> Self {
        let mut statistics = Self {
            kind: backend.kind(),
            build_seconds,
            primitives: geometry.primitives().count(),
            moving_objects: 0,
            memory_bytes: None,
            kd_tree: None,
            embree_version: None,
        };
        match backend {
            // The list backend owns nothing but a reference to the geometry.
            Backend::List(_) => statistics.memory_bytes = Some(0),
            Backend::KdTree(a) => {
                let tree = a.static_part().stats();
                statistics.memory_bytes = Some(tree.memory_bytes + a.moving_parts().map(|t| t.stats().memory_bytes).sum::<usize>());
                statistics.moving_objects = a.moving_objects();
                statistics.kd_tree = Some(tree);
            }
            #[cfg(any(feature = "embree", feature = "embree4"))]
            Backend::Embree(a) => {
                statistics.moving_objects = a.moving_objects();
                let device = a.static_part().device();
                statistics.embree_version = Some(device.version());
                statistics.memory_bytes = device.allocated_bytes();
            }
        }
        statistics
    }
}

/// The peak resident memory of this process in bytes (`VmHWM` of `/proc/self/status`); `None`
/// where there is no such file (not Linux) or it cannot be read.
#[must_use]
pub fn peak_memory_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    parse_peak_memory(&status)
}

/// The `VmHWM:   1234 kB` line of a `/proc/PID/status` text, in bytes.
fn parse_peak_memory(status: &str) -> Option<u64> {
    let line = status.lines().find_map(|l| l.strip_prefix("VmHWM:"))?;
    let kilobytes: u64 = line.trim().strip_suffix("kB")?.trim().parse().ok()?;
    kilobytes.checked_mul(1024)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_peak_is_read_from_the_vmhwm_line() {
        assert_eq!(parse_peak_memory("Name:\tx\nVmPeak:\t  9000 kB\nVmHWM:\t    4321 kB\nVmRSS:\t 100 kB\n"), Some(4321 * 1024));
        assert_eq!(parse_peak_memory("Name:\tx\n"), None);
        assert_eq!(parse_peak_memory("VmHWM:\t12 MB\n"), None);
    }

    #[test]
    fn this_process_has_a_peak_on_linux() {
        if cfg!(target_os = "linux") {
            let peak = peak_memory_bytes().expect("Linux has /proc/self/status");
            // A test binary has at least a megabyte resident and far less than a terabyte.
            assert!(peak > 1 << 20 && peak < 1 << 40, "{peak}");
        }
    }
}
