//! Long thin crossing triangles, where perfect splits pay off and BVHs suffer: kd-tree
//! against Embree on one thread, the same rays. `cargo run --release --example thin_triangles`.

use std::time::Instant;

use turboray::accel::backend::Backend;
use turboray::accel::conformance::random_rays;
use turboray::accel::kdtree::KdTreeOptions;
use turboray::accel::testscenes::thin_crossing_triangles;
use turboray::accel::{Accelerator, AcceleratorKind};

fn main() {
    for count in [1_000usize, 10_000, 50_000] {
        let geometry = thin_crossing_triangles(count, 7);
        let rays = random_rays(&geometry.bounds(), 200_000, 3);
        let mut line = format!("{count:>6} thin triangles, {} random rays:", rays.len());
        let mut first = None;
        for kind in [AcceleratorKind::KdTree, AcceleratorKind::Embree].into_iter().filter(|k| k.is_built()) {
            let backend = Backend::build(kind, &geometry, &KdTreeOptions::default()).expect("builds");
            if let Backend::KdTree(tree) = &backend {
                let s = tree.static_part().stats();
                eprintln!(
                    "{count} thin triangles: kd-tree {} leaves ({} empty), depth max {} mean {:.1}, {:.1} primitives per leaf",
                    s.leaves, s.empty_leaves, s.max_depth, s.mean_depth, s.mean_primitives_per_leaf
                );
            }
            let mut best = f64::INFINITY;
            for _ in 0..3 {
                let start = Instant::now();
                let hits = rays.iter().filter(|r| backend.intersect(r).is_some()).count();
                std::hint::black_box(hits);
                best = best.min(start.elapsed().as_secs_f64());
            }
            let rate = rays.len() as f64 / best / 1e6;
            let ratio = first.map_or(String::new(), |f: f64| format!(" ({:.2}× the kd-tree)", rate / f));
            first.get_or_insert(rate);
            line += &format!("  {kind} {rate:.3} Mrays/s{ratio}");
        }
        println!("{line}");
    }
}
