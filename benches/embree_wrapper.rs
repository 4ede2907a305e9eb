//! What the safe Embree wrapper costs: `EmbreeAccelerator::intersect` against calling
//! `rtcIntersect1` directly through the raw bindings, on the same primary-like rays at the
//! Stanford bunny (256 × 256 rays from one camera point).
//!
//! The raw baseline is the least a caller can do: one context filled once for all rays, a
//! ray-hit struct per ray, and only `tfar`/`geomID`/`primID` read back (no id mapping, no
//! interval post-check). After criterion's benchmarks, `main` also times both paths chunk
//! by chunk, back to back, and prints the ratio wrapper / raw (see `ratio`): on a shared
//! machine criterion's separate runs can differ by tens of percent from load alone.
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

/// Robust ratio on a loaded machine: the rays are cut into chunks of 1024; each chunk is
/// traced by both paths back to back (which one first alternates) in every one of 40
/// rounds. Per chunk and path the fastest round counts (interference from other processes
/// only ever adds time); the ratio is the sum over chunks, wrapper / raw: the cost of the
/// wrapper over the whole image. The median of all back-to-back pair ratios is printed as a
/// second opinion; it weighs every chunk alike, so chunks of background rays (cheap for
/// Embree, same fixed cost for the wrapper) pull it up.
fn ratio() {
    const CHUNK: usize = 1024;
    const ROUNDS: usize = 40;
    let Setup { accelerator, rays, .. } = setup();
    let scene = accelerator.raw_scene();
    let chunks = rays.len() / CHUNK;
    let mut best = vec![[f64::INFINITY; 2]; chunks];
    let mut pair_ratios = Vec::with_capacity(chunks * ROUNDS);
    for round in 0..ROUNDS {
        for (c, best) in best.iter_mut().enumerate() {
            let chunk = &rays[c * CHUNK..(c + 1) * CHUNK];
            let mut times = [0.0; 2];
            for k in 0..2 {
                let which = (k + round + c) % 2;
                let start = Instant::now();
                if which == 0 {
                    black_box(wrapper(&accelerator, chunk));
                } else {
                    black_box(raw(scene, chunk));
                }
                times[which] = start.elapsed().as_secs_f64();
            }
            best[0] = best[0].min(times[0]);
            best[1] = best[1].min(times[1]);
            pair_ratios.push(times[0] / times[1]);
        }
    }
    let (w, r) = (best.iter().map(|b| b[0]).sum::<f64>(), best.iter().map(|b| b[1]).sum::<f64>());
    pair_ratios.sort_by(f64::total_cmp);
    let per_ray = |t: f64| t * 1e9 / (chunks * CHUNK) as f64;
    println!(
        "embree_wrapper: best of {ROUNDS} per 1024-ray chunk: wrapper {:.1} ns/ray, raw rtcIntersect1 {:.1} ns/ray, \
         wrapper/raw = {:.4}; median of {} back-to-back pair ratios wrapper/raw = {:.4}",
        per_ray(w),
        per_ray(r),
        w / r,
        pair_ratios.len(),
        pair_ratios[pair_ratios.len() / 2]
    );
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    ratio();
}
