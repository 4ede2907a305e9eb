//! Accelerator benchmarks: build and trace on the size ladder (lumpy spheres of about 1k,
//! 10k, 100k and 1M triangles) and on the Stanford bunny, for every backend in
//! [`backends`] — add a backend (e.g. Embree) as one more entry there.
//!
//! `cargo bench --bench accel`. The 1M-triangle rung is skipped unless
//! `TURBORAY_BENCH_MAX_TRIANGLES=1000000` (its build alone takes seconds per sample).

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use turboray::accel::kdtree::{KdTree, KdTreeOptions, SplitMethod, TriangleTest};
use turboray::accel::list::ListAccelerator;
use turboray::accel::Accelerator;
use turboray::geometry::Geometry;
use turboray::math::Ray;
use turboray::testkit::conformance;
use turboray::testkit::scenes;

/// One backend under test.
struct Backend {
    name: &'static str,
    /// Benchmark building it (false for backends that build nothing).
    bench_build: bool,
    /// Trace only scenes up to this many primitives.
    max_trace_primitives: usize,
    /// Trace at most this many rays per scene (the slow reference gets a subset).
    max_rays: usize,
    build: for<'g> fn(&'g Geometry) -> Box<dyn Accelerator + 'g>,
}

fn kd(g: &Geometry, options: KdTreeOptions) -> Box<dyn Accelerator + '_> {
    Box::new(KdTree::build(g, &options))
}

fn backends() -> Vec<Backend> {
    vec![
        Backend {
            name: "kdtree",
            bench_build: true,
            max_trace_primitives: usize::MAX,
            max_rays: usize::MAX,
            build: |g| kd(g, KdTreeOptions::default()),
        },
        Backend {
            name: "kdtree-binned",
            bench_build: true,
            max_trace_primitives: usize::MAX,
            max_rays: usize::MAX,
            build: |g| kd(g, KdTreeOptions { binned_to_leaves: true, ..KdTreeOptions::default() }),
        },
        Backend {
            name: "kdtree-projection",
            bench_build: false,
            max_trace_primitives: usize::MAX,
            max_rays: usize::MAX,
            build: |g| kd(g, KdTreeOptions { triangle_test: TriangleTest::Projection, ..KdTreeOptions::default() }),
        },
        Backend {
            name: "kdtree-median",
            bench_build: true,
            max_trace_primitives: 30_000,
            max_rays: usize::MAX,
            build: |g| kd(g, KdTreeOptions { split: SplitMethod::SpatialMedian, ..KdTreeOptions::default() }),
        },
        Backend {
            name: "list",
            bench_build: false,
            max_trace_primitives: 30_000,
            max_rays: 1024,
            build: |g| Box::new(ListAccelerator::new(g)),
        },
    ]
}

fn scenes_to_run() -> Vec<(String, Geometry)> {
    let max: usize = std::env::var("TURBORAY_BENCH_MAX_TRIANGLES").ok().and_then(|v| v.parse().ok()).unwrap_or(100_000);
    let mut list = scenes::size_ladder(max);
    let bunny = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/bunny.obj");
    match scenes::load_mesh_geometry(&bunny) {
        Ok(g) => list.push(("bunny".into(), g)),
        Err(e) => eprintln!("skipping the bunny: {e}"),
    }
    list
}

/// Every `n`-th ray so that at most `max` remain, spread over the image.
fn subset(rays: &[Ray], max: usize) -> Vec<Ray> {
    let step = rays.len().div_ceil(max.max(1)).max(1);
    rays.iter().step_by(step).copied().collect()
}

fn bench(c: &mut Criterion) {
    let scenes = scenes_to_run();
    let backends = backends();
    {
        let mut group = c.benchmark_group("build");
        group.sample_size(10).warm_up_time(Duration::from_millis(200)).measurement_time(Duration::from_secs(2));
        for (name, g) in &scenes {
            group.throughput(Throughput::Elements(g.primitive_count() as u64));
            for b in backends.iter().filter(|b| b.bench_build && g.primitive_count() <= b.max_trace_primitives) {
                group.bench_with_input(BenchmarkId::new(b.name, name), g, |bencher, g| bencher.iter(|| black_box((b.build)(g))));
            }
        }
        group.finish();
    }
    let mut group = c.benchmark_group("trace-camera");
    group.sample_size(10).warm_up_time(Duration::from_millis(200)).measurement_time(Duration::from_secs(2));
    for (name, g) in &scenes {
        let rays = conformance::camera_rays_at(&g.bounds(), 128, 128);
        for b in backends.iter().filter(|b| g.primitive_count() <= b.max_trace_primitives) {
            let rays = subset(&rays, b.max_rays);
            let backend = (b.build)(g);
            group.throughput(Throughput::Elements(rays.len() as u64));
            group.bench_with_input(BenchmarkId::new(b.name, name), &rays, |bencher, rays| {
                bencher.iter(|| rays.iter().filter(|r| backend.intersect(r).is_some()).count());
            });
        }
    }
    group.finish();
    let mut group = c.benchmark_group("occlusion-random");
    group.sample_size(10).warm_up_time(Duration::from_millis(200)).measurement_time(Duration::from_secs(2));
    for (name, g) in &scenes {
        let rays = conformance::random_rays(&g.bounds(), 16_384, 3);
        for b in backends.iter().filter(|b| g.primitive_count() <= b.max_trace_primitives) {
            let rays = subset(&rays, b.max_rays);
            let backend = (b.build)(g);
            group.throughput(Throughput::Elements(rays.len() as u64));
            group.bench_with_input(BenchmarkId::new(b.name, name), &rays, |bencher, rays| {
                bencher.iter(|| rays.iter().filter(|r| backend.occluded(r)).count());
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
