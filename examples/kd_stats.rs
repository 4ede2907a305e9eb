//! Prints the statistics of kd-trees over the bunny for a few settings:
//! `cargo run --release --example kd_stats [traversal_cost] [empty_bonus] [min_leaf]`.

use turboray::accel::kdtree::{KdTree, KdTreeOptions};
use turboray::testkit::scenes;

fn main() {
    let a: Vec<f32> = std::env::args().skip(1).filter_map(|x| x.parse().ok()).collect();
    let g = scenes::load_mesh_geometry(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/bunny.obj"))).expect("bunny");
    let options = KdTreeOptions {
        traversal_cost: *a.first().unwrap_or(&15.0),
        empty_bonus: *a.get(1).unwrap_or(&0.8),
        min_leaf_primitives: *a.get(2).unwrap_or(&1.0) as usize,
        ..KdTreeOptions::default()
    };
    let t = KdTree::build(&g, &options);
    println!("{options:?}\n{:#?}", t.stats());
}
