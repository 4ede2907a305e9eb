//! What the safe Embree wrapper costs: `EmbreeAccelerator::intersect` against calling
//! `rtcIntersect1` directly through the raw bindings, on the same primary-like rays at the
//! Stanford bunny (256 × 256 rays from one camera point).
//!
//! The raw baseline is the least a caller can do: one context filled once for all rays, a
//! ray-hit struct per ray, and only `tfar`/`geomID`/`primID` read back (no id mapping, no
//! interval post-check). After criterion's two benchmarks, `main` also times both loops
//! alternately (median of 15 rounds) and prints the ratio wrapper / raw.
//!
//! A third benchmark shows what `TriangleTest::Watertight` (Embree's BVH, turboray's own
//! triangle test in user-geometry callbacks) costs against Embree's native triangles.
//!
//! Run: `cargo bench --bench embree_wrapper`.

use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, Criterion, Throughput};
use turboray::accel::embree::{ffi, Device, EmbreeAccelerator, TriangleTest};
use turboray::accel::Accelerator;
use turboray::geometry::{Geometry, Object, Shape};
use turboray::math::{Ray, RigidTransform, Vec3};

const SIDE: usize = 256;

struct Setup {
    accelerator: EmbreeAccelerator,
    geometry: Geometry,
    rays: Vec<Ray>,
}

fn setup() -> Setup {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/bunny.obj");
    let (mesh, _) = turboray::scene::obj::load_obj(&path).expect("scenes/bunny.obj loads");
    let geometry = Geometry {
        objects: vec![Object { shape: Shape::Mesh(mesh), material: 0, object_from_world: RigidTransform::IDENTITY, motion: None }],
        ..Geometry::default()
    };
    let accelerator = EmbreeAccelerator::build(&geometry).expect("Embree builds the bunny");
    let bounds = geometry.bounds();
    let (center, size) = (bounds.center(), bounds.extent().max_element());
    let eye = center + Vec3::new(0.0, 0.1, 2.0) * size;
    let (right, up) = (Vec3::X * 0.6 * size, Vec3::Y * 0.6 * size);
    let mut rays = Vec::with_capacity(SIDE * SIDE);
    for j in 0..SIDE {
        for i in 0..SIDE {
            let sx = (i as f32 + 0.5) / SIDE as f32 * 2.0 - 1.0;
            let sy = (j as f32 + 0.5) / SIDE as f32 * 2.0 - 1.0;
            rays.push(Ray::new(eye, center + sx * right + sy * up - eye));
        }
    }
    Setup { accelerator, geometry, rays }
}

/// The safe path: returns the number of hits and the sum of their t (so nothing is elided).
fn wrapper(accelerator: &EmbreeAccelerator, rays: &[Ray]) -> (usize, f32) {
    let mut hits = 0;
    let mut sum = 0.0;
    for ray in rays {
        if let Some(hit) = accelerator.intersect(black_box(ray)) {
            hits += 1;
            sum += hit.t + hit.primitive.index as f32 * 1e-9;
        }
    }
    (hits, sum)
}

/// The raw path: `rtcIntersect1` on the committed scene with a hand-filled context.
fn raw(scene: ffi::RTCScene, rays: &[Ray]) -> (usize, f32) {
    let mut hits = 0;
    let mut sum = 0.0;
    #[cfg(not(feature = "embree4"))]
    let mut context = ffi::incoherent_context();
    for ray in rays {
        let ray = black_box(ray);
        let mut rayhit = ffi::RTCRayHit {
            ray: ffi::RTCRay {
                org_x: ray.origin.x,
                org_y: ray.origin.y,
                org_z: ray.origin.z,
                tnear: ray.t_min,
                dir_x: ray.direction.x,
                dir_y: ray.direction.y,
                dir_z: ray.direction.z,
                time: 0.0,
                tfar: ray.t_max,
                mask: u32::MAX,
                id: 0,
                flags: 0,
            },
            hit: ffi::RTCHit { geomID: ffi::INVALID_GEOMETRY_ID, instID: [ffi::INVALID_GEOMETRY_ID; 1], ..Default::default() },
        };
        // SAFETY: `scene` is the committed scene of an accelerator that outlives this call;
        // the ray-hit is fully initialised, aligned, with finite values and 0 ≤ tnear ≤ tfar.
        unsafe {
            #[cfg(not(feature = "embree4"))]
            ffi::rtcIntersect1(scene, &mut context, &mut rayhit);
            #[cfg(feature = "embree4")]
            ffi::intersect1(scene, &mut rayhit);
        }
        if rayhit.hit.geomID != ffi::INVALID_GEOMETRY_ID {
            hits += 1;
            sum += rayhit.ray.tfar + rayhit.hit.primID as f32 * 1e-9;
        }
    }
    (hits, sum)
}

fn bench(c: &mut Criterion) {
    let Setup { accelerator, geometry, rays } = setup();
    let watertight = EmbreeAccelerator::build_with(&Device::new().expect("device"), &geometry, TriangleTest::Watertight)
        .expect("Embree builds the bunny as user geometry");
    let scene = accelerator.raw_scene();
    let (w, r) = (wrapper(&accelerator, &rays), raw(scene, &rays));
    assert_eq!(w.0, r.0, "both paths must hit the same rays");
    assert!(w.0 > rays.len() / 10, "the camera must see the bunny ({} hits)", w.0);
    let mut group = c.benchmark_group("bunny_primary_256x256");
    group.throughput(Throughput::Elements(rays.len() as u64));
    group.bench_function("wrapper_intersect", |b| b.iter(|| wrapper(&accelerator, &rays)));
    group.bench_function("raw_rtcIntersect1", |b| b.iter(|| raw(scene, &rays)));
    group.bench_function("wrapper_intersect_watertight_user_geometry", |b| b.iter(|| wrapper(&watertight, &rays)));
    group.finish();
}

/// Times both loops in adjacent pairs (alternating which runs first, so that load from
/// other processes hits both alike) and prints the ratio wrapper / raw: of the fastest
/// runs, and the median of the per-pair ratios.
fn ratio() {
    let Setup { accelerator, rays, .. } = setup();
    let scene = accelerator.raw_scene();
    let time = |f: &dyn Fn() -> (usize, f32)| {
        let start = Instant::now();
        black_box(f());
        start.elapsed().as_secs_f64()
    };
    let (mut wrapper_times, mut raw_times, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    for round in 0..60 {
        let (w, r) = if round % 2 == 0 {
            let w = time(&|| wrapper(&accelerator, &rays));
            (w, time(&|| raw(scene, &rays)))
        } else {
            let r = time(&|| raw(scene, &rays));
            (time(&|| wrapper(&accelerator, &rays)), r)
        };
        wrapper_times.push(w);
        raw_times.push(r);
        ratios.push(w / r);
    }
    let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    ratios.sort_by(f64::total_cmp);
    let per_ray = |s: f64| s * 1e9 / rays.len() as f64;
    let (w, r) = (min(&wrapper_times), min(&raw_times));
    println!(
        "embree_wrapper: fastest of 60: wrapper {:.1} ns/ray, raw rtcIntersect1 {:.1} ns/ray, ratio {:.4}; \
         median of 60 adjacent-pair ratios wrapper/raw = {:.4}",
        per_ray(w),
        per_ray(r),
        w / r,
        ratios[ratios.len() / 2]
    );
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    ratio();
}
