//! Builds the 100k-triangle ladder scene a few times (a target for `perf record`):
//! `cargo run --release --example kd_build_profile [triangles] [repeats]`; `KD_BINNED_ABOVE=n`
//! sets [`KdTreeOptions::binned_above`], `KD_BINS=n` [`KdTreeOptions::sah_bins`], and
//! `KD_BINNED_TO_LEAVES=1` [`KdTreeOptions::binned_to_leaves`].

use turboray::accel::kdtree::{KdTree, KdTreeOptions};
use turboray::testkit::scenes;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(100_000);
    let repeats: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(3);
    let g = scenes::geometry_from_meshes(vec![scenes::lumpy_sphere(n)]);
    let mut options = KdTreeOptions::default();
    if let Some(n) = std::env::var("KD_BINNED_ABOVE").ok().and_then(|v| v.parse().ok()) {
        options.binned_above = n;
    }
    if let Some(n) = std::env::var("KD_BINS").ok().and_then(|v| v.parse().ok()) {
        options.sah_bins = n;
    }
    options.binned_to_leaves = std::env::var("KD_BINNED_TO_LEAVES").is_ok_and(|v| v == "1");
    for _ in 0..repeats {
        let t = KdTree::build(&g, &options);
        let s = t.stats();
        println!("{} triangles: {:.3} s, {} nodes", g.primitive_count(), s.build_seconds, s.nodes);
    }
}
