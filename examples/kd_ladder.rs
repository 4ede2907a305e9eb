//! kd-tree build settings against `embree` on the bench ladder's scenes (`testkit::ladder`), one
//! thread, CPU time (`bench`'s timings: passes of at least 0.25 s), best of `REPEATS` (default
//! 3) rounds with the two backends alternated:
//! `cargo run --release --example kd_ladder [scene names]` (default every scene). Settings from
//! the environment: `KD_TRAV`, `KD_ISECT`, `KD_EMPTY`, `KD_BLOCK_FROM`, `KD_BLOCK_COST` (0 =
//! the classic SAH), `KD_DEPTH` (the maximum depth), `KD_BUDGET`
//! (references per primitive, 0 = unbounded); `WIDTH` (camera rays, default 200 × ¾). With `PROFILE=p|s|i` only the
//! kd-tree traces its camera, shadow or incoherent rays `LOOPS` times (for `perf`, `valgrind`);
//! `P` and `S` the camera and shadow rays in packets.
use turboray::accel::backend::Backend;
use turboray::accel::kdtree::{KdTree, KdTreeOptions};
use turboray::accel::{Accelerator, AcceleratorKind};
use turboray::tools::bench::{time_closest, time_occluded};

fn env(name: &str) -> Option<f32> {
    std::env::var(name).ok().and_then(|v| v.parse().ok())
}

fn main() {
    let names: Vec<String> = std::env::args().skip(1).collect();
    let d = KdTreeOptions::default();
    let options = KdTreeOptions {
        traversal_cost: env("KD_TRAV").unwrap_or(d.traversal_cost),
        intersection_cost: env("KD_ISECT").unwrap_or(d.intersection_cost),
        empty_bonus: env("KD_EMPTY").unwrap_or(d.empty_bonus),
        block_leaves_from: env("KD_BLOCK_FROM").map_or(d.block_leaves_from, |x| x as usize),
        block_intersection_cost: env("KD_BLOCK_COST").map_or(d.block_intersection_cost, |c| (c > 0.0).then_some(c)),
        max_depth: env("KD_DEPTH").map(|depth| depth as usize).or(d.max_depth),
        reference_budget: env("KD_BUDGET").map_or(d.reference_budget, |b| (b > 0.0).then_some(b)),
        ..d
    };
    let repeats = env("REPEATS").unwrap_or(3.0) as usize;
    let width = env("WIDTH").unwrap_or(200.0) as u32;
    let bunny = turboray::scene::obj::load_obj(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/bunny.obj"))).unwrap().0;
    for entry in turboray::testkit::ladder::ladder(bunny) {
        if !names.is_empty() && !names.iter().any(|n| n == entry.name) {
            continue;
        }
        let scene = turboray::tools::bench::ladder_scene(&entry, width, width * 3 / 4).unwrap();
        let primary = turboray::tools::camera_rays(&scene, 1);
        let random = turboray::tools::bench::incoherent_rays(&scene, 100_000, 1);
        let kd = KdTree::build(&scene.geometry, &options);
        let em = Backend::build(AcceleratorKind::Embree, &scene.geometry, &options).unwrap();
        let shadow = turboray::tools::shadow_rays(&scene, &em, &primary);
        let s = kd.stats();
        if let Ok(which) = std::env::var("PROFILE") {
            let set = match which.as_str() {
                "p" | "P" => &primary,
                "s" | "S" => &shadow,
                _ => &random,
            };
            let mut n = 0;
            let mut hits = vec![None; set.len()];
            let mut occluded = vec![false; set.len()];
            for _ in 0..env("LOOPS").unwrap_or(30.0) as usize {
                n += match which.as_str() {
                    "s" => set.iter().filter(|r| kd.occluded(r)).count(),
                    "S" => {
                        kd.occluded_packet(set, &mut occluded);
                        occluded.iter().filter(|&&o| o).count()
                    }
                    "P" => {
                        kd.intersect_packet(set, &mut hits);
                        hits.iter().filter(|h| h.is_some()).count()
                    }
                    _ => set.iter().filter(|r| kd.intersect(r).is_some()).count(),
                };
            }
            println!("{n}");
            continue;
        }
        let mut best = [[f64::INFINITY; 3]; 2];
        for _ in 0..repeats {
            for (i, backend) in [&kd as &dyn Accelerator, &em].into_iter().enumerate() {
                best[i][0] = best[i][0].min(time_closest(backend, &primary).seconds);
                best[i][1] = best[i][1].min(time_occluded(backend, &shadow).seconds);
                best[i][2] = best[i][2].min(time_closest(backend, &random).seconds);
            }
        }
        println!(
            "{:10} nodes {:8} leaves {:8} refs/tri {:5.2} stored {:6} B/tri {:5.1}  kd s {:.3} {:.3} {:.3}  kd/em {:.2} {:.2} {:.2}",
            entry.name,
            s.nodes,
            s.leaves,
            s.references as f64 / s.primitives as f64,
            s.stored_triangles,
            s.memory_bytes as f64 / scene.geometry.primitive_count() as f64,
            best[0][0],
            best[0][1],
            best[0][2],
            best[1][0] / best[0][0],
            best[1][1] / best[0][1],
            best[1][2] / best[0][2]
        );
    }
}
