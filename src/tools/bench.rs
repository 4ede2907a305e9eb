//! `turboray bench`: build each backend, then trace identical ray sets on one thread.

use std::time::Instant;

use crate::accel::backend::Backend;
use crate::accel::kdtree::{KdTreeOptions, KdTreeStats};
use crate::accel::{Accelerator, AcceleratorKind};
use crate::math::Ray;
use crate::scene::Scene;
use crate::testkit::scenes::TestRng;

/// Rays per second of one backend on one ray set.
#[derive(Clone, Copy, Debug, Default)]
pub struct Throughput {
    pub rays: usize,
    pub seconds: f64,
}

impl Throughput {
    /// Millions of rays per second.
    #[must_use]
    pub fn mrays_per_second(&self) -> f64 {
        self.rays as f64 / self.seconds.max(1e-12) / 1e6
    }
}

/// The measurements of one backend.
#[derive(Clone, Debug)]
pub struct BenchRow {
    pub kind: AcceleratorKind,
    pub primitives: usize,
    pub build_seconds: f64,
    /// The kd-tree's statistics (of its static part), for the kd-tree.
    pub kdtree: Option<KdTreeStats>,
    pub primary: Throughput,
    pub shadow: Throughput,
    pub incoherent: Throughput,
}

/// Incoherent rays: origins uniform inside `bounds`, directions uniform on the sphere.
#[must_use]
pub fn incoherent_rays(scene: &Scene, count: usize, seed: u64) -> Vec<Ray> {
    let bounds = scene.geometry.bounds();
    if bounds.is_empty() {
        return Vec::new();
    }
    let mut rng = TestRng::new(seed);
    let mut rays: Vec<Ray> = (0..count)
        .map(|_| {
            let u = glam::Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            let origin = bounds.min + u * bounds.extent();
            let z = 2.0 * rng.next_f32() - 1.0;
            let phi = std::f32::consts::TAU * rng.next_f32();
            let r = (1.0 - z * z).max(0.0).sqrt();
            Ray::new(origin, glam::Vec3::new(r * phi.cos(), r * phi.sin(), z))
        })
        .collect();
    super::assign_times(scene, seed, &mut rays);
    rays
}

fn time_closest(backend: &dyn Accelerator, rays: &[Ray]) -> Throughput {
    let start = Instant::now();
    let mut hits = 0usize;
    for ray in rays {
        hits += usize::from(backend.intersect(ray).is_some());
    }
    std::hint::black_box(hits);
    Throughput { rays: rays.len(), seconds: start.elapsed().as_secs_f64() }
}

fn time_occluded(backend: &dyn Accelerator, rays: &[Ray]) -> Throughput {
    let start = Instant::now();
    let mut blocked = 0usize;
    for ray in rays {
        blocked += usize::from(backend.occluded(ray));
    }
    std::hint::black_box(blocked);
    Throughput { rays: rays.len(), seconds: start.elapsed().as_secs_f64() }
}

/// Builds every backend of `kinds` and traces, on the calling thread, the scene camera's
/// primary rays (closest hit), the shadow rays from the first backend's hits to every light
/// (occlusion) and `incoherent` random rays inside the scene's bounds (closest hit). Each
/// ray set is traced `repeats` times and the fastest run kept.
///
/// # Errors
/// A message when a backend cannot be built.
pub fn bench(scene: &Scene, kinds: &[AcceleratorKind], incoherent: usize, repeats: usize, seed: u64) -> Result<Vec<BenchRow>, String> {
    let options = KdTreeOptions::default();
    let primary = super::camera_rays(scene, seed);
    let random = incoherent_rays(scene, incoherent, seed);
    let mut shadow: Option<Vec<Ray>> = None;
    let mut rows = Vec::new();
    for &kind in kinds {
        let start = Instant::now();
        let backend = Backend::build(kind, &scene.geometry, &options)?;
        let build_seconds = start.elapsed().as_secs_f64();
        let kdtree = match &backend {
            Backend::KdTree(t) => Some(t.static_part().stats()),
            _ => None,
        };
        let shadow = shadow.get_or_insert_with(|| super::shadow_rays(scene, &backend, &primary));
        let best = |f: &dyn Fn() -> Throughput| {
            (0..repeats.max(1)).map(|_| f()).min_by(|a, b| a.seconds.total_cmp(&b.seconds)).unwrap_or_default()
        };
        rows.push(BenchRow {
            kind,
            primitives: scene.geometry.primitive_count(),
            build_seconds,
            kdtree,
            primary: best(&|| time_closest(&backend, &primary)),
            shadow: best(&|| time_occluded(&backend, shadow)),
            incoherent: best(&|| time_closest(&backend, &random)),
        });
    }
    Ok(rows)
}
