//! Long thin triangles, where perfect splits pay off and BVHs suffer: kd-tree against Embree
//! on one thread, the same random rays through the scene's bounds.
//! `cargo run --release --example thin_triangles [rays] [rounds]` (default 20,000 rays, 5 rounds);
//! `KD_BUDGET=B` builds the kd-trees with a reference budget of B (`KdTreeOptions::reference_budget`; 0 = none, unset = the default, as `kd_ladder`).
//!
//! Four backends: `kdtree`, `kdtree-binned`, `embree` (Embree's BVH with turboray's watertight test in
//! user-geometry callbacks) and `embree-native` (Embree's own triangles: Embree's real speed).
//! The backends are timed in turn, round after round, by the CPU time of the measuring thread,
//! and each keeps its best round, so that a shared machine's load falls on all of them alike;
//! rates are relative to the kd-tree's.
//!
//! Two scenes: `crossing` ([`thin_crossing_triangles`]: random directions, every triangle
//! through the central unit cube, so that every structure faces a dense knot of overlapping
//! slivers there) and `diagonal` ([`thin_diagonal_triangles`]: slivers along the cube's
//! diagonals spread through a larger cube, whose boxes overlap but whose triangles rarely
//! meet).

use turboray::accel::backend::Backend;
use turboray::accel::kdtree::KdTreeOptions;
use turboray::accel::{Accelerator, AcceleratorKind};
use turboray::geometry::Geometry;
use turboray::testkit::conformance::random_rays;
use turboray::testkit::scenes::{thin_crossing_triangles, thin_diagonal_triangles};
use turboray::tools::timing::timed;

/// Makes a scene of `count` triangles from a seed.
type SceneMaker = fn(usize, u64) -> Geometry;

fn main() {
    let ray_count: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(20_000);
    let rounds: usize = std::env::args().nth(2).and_then(|a| a.parse().ok()).unwrap_or(5).max(1);
    let scenes: [(&str, SceneMaker); 2] = [("crossing", thin_crossing_triangles), ("diagonal", thin_diagonal_triangles)];
    let options = KdTreeOptions {
        reference_budget: std::env::var("KD_BUDGET")
            .ok()
            .map_or(KdTreeOptions::DEFAULT.reference_budget, |b| Some(b.parse::<f32>().expect("KD_BUDGET: a number")).filter(|&b| b > 0.0)),
        ..KdTreeOptions::default()
    };
    let kinds = [AcceleratorKind::KdTree, AcceleratorKind::KdTreeBinned, AcceleratorKind::Embree, AcceleratorKind::EmbreeNative];
    for (scene, make) in scenes {
        for count in [1_000usize, 10_000, 50_000] {
            let geometry = make(count, 7);
            let rays = random_rays(&geometry.bounds(), ray_count, 3);
            let backends: Vec<(AcceleratorKind, Backend)> =
                kinds.into_iter().filter(|k| k.is_built()).map(|k| (k, Backend::build(k, &geometry, &options).expect("builds"))).collect();
            for (_, backend) in &backends {
                if let Backend::KdTree(tree) = backend {
                    let s = tree.static_part().stats();
                    eprintln!(
                        "{scene} {count}: {} built in {:.2} s, {} leaves ({} empty), depth max {} mean {:.1}, \
                         {:.1} primitives per leaf (at most {}), {:.0} bytes per triangle",
                        backend.kind(),
                        s.build_seconds,
                        s.leaves,
                        s.empty_leaves,
                        s.max_depth,
                        s.mean_depth,
                        s.mean_primitives_per_leaf,
                        s.max_primitives_per_leaf,
                        s.memory_bytes as f64 / count as f64
                    );
                }
            }
            let mut best = vec![f64::INFINITY; backends.len()];
            for _ in 0..rounds {
                for (i, (_, backend)) in backends.iter().enumerate() {
                    let (seconds, ()) = timed(|| {
                        std::hint::black_box(rays.iter().filter(|r| backend.intersect(r).is_some()).count());
                    });
                    best[i] = best[i].min(seconds);
                }
            }
            let mut line = format!("{scene} {count:>6} thin triangles, {} random rays:", rays.len());
            let first = rays.len() as f64 / best[0] / 1e6;
            for (i, (kind, _)) in backends.iter().enumerate() {
                let rate = rays.len() as f64 / best[i] / 1e6;
                let ratio = if i == 0 { String::new() } else { format!(" ({:.2}× the kd-tree)", rate / first) };
                line += &format!("  {kind} {rate:.3} Mrays/s{ratio}");
            }
            println!("{line}");
        }
    }
}
