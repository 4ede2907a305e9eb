//! The SIMD leaf blocks' threshold (`KdTreeOptions::block_leaves_from`) on a scene's camera,
//! shadow and incoherent rays (as `turboray bench`), one thread, the settings timed in turn
//! round after round by the thread's CPU time, best round kept; rates relative to the first setting.
//! `cargo run --release --example kd_blocks [scene.ray] [rounds]` (default the bunny, 5 rounds);
//! `crossing:N` or `diagonal:N` for the thin-triangle scenes of `thin_triangles` (N triangles,
//! 5,000 random rays through the bounds, closest hit only).

use std::path::Path;

use turboray::accel::kdtree::{KdTree, KdTreeOptions};
use turboray::accel::Accelerator;
use turboray::geometry::Geometry;
use turboray::math::Ray;
use turboray::scene::Scene;
use turboray::testkit::conformance::random_rays;
use turboray::testkit::scenes::{thin_crossing_triangles, thin_diagonal_triangles};
use turboray::tools::timing::timed;
use turboray::tools::{bench, camera_rays, shadow_rays};

/// Passes over a ray set per timing.
const PASSES: usize = 5;

/// A named ray set and whether it asks the occlusion query.
type RaySet = (&'static str, Vec<Ray>, bool);

fn main() {
    let path = std::env::args().nth(1).unwrap_or_else(|| "scenes/bunny.ray".into());
    let rounds: usize = std::env::args().nth(2).and_then(|a| a.parse().ok()).unwrap_or(5).max(1);
    let thin = path.split_once(':').and_then(|(name, n)| Some((name, n.parse::<usize>().ok()?)));
    let (geometry, sets): (Geometry, Vec<RaySet>) = match thin {
        Some((name, count)) => {
            let geometry = match name {
                "crossing" => thin_crossing_triangles(count, 7),
                "diagonal" => thin_diagonal_triangles(count, 7),
                _ => panic!("crossing:N or diagonal:N"),
            };
            let rays = random_rays(&geometry.bounds(), 5_000, 3);
            (geometry, vec![("random", rays, false)])
        }
        None => {
            let scene = Scene::load(Path::new(&path)).expect("scene");
            let primary = camera_rays(&scene, 0);
            let tree = KdTree::build(&scene.geometry, &KdTreeOptions::default());
            let shadow = shadow_rays(&scene, &tree, &primary);
            let incoherent = bench::incoherent_rays(&scene, 200_000, 0);
            let sets = vec![("primary", primary, false), ("shadow", shadow, true), ("incoherent", incoherent, false)];
            (scene.geometry, sets)
        }
    };
    let settings: Vec<usize> = match std::env::args().nth(3) {
        Some(list) => list.split(',').map(|s| s.parse().expect("thresholds")).collect(),
        None => vec![usize::MAX, 32, 16, 8, 6, 4, 3, 2, 1],
    };
    // KD_SAH="Cblock,binned_above;…" compares SAH settings instead (Cblock 0: one price per
    // primitive), every tree with blocks from 8.
    let sah: Option<Vec<(f32, usize)>> = std::env::var("KD_SAH").ok().map(|v| {
        v.split(';')
            .map(|c| {
                let (b, t) = c.split_once(',').expect("Cblock,binned_above");
                (b.parse().expect("Cblock"), t.parse().expect("binned_above"))
            })
            .collect()
    });
    let options: Vec<KdTreeOptions> = match &sah {
        Some(list) => list
            .iter()
            .map(|&(block, binned_above)| KdTreeOptions {
                block_intersection_cost: (block > 0.0).then_some(block),
                binned_above,
                ..KdTreeOptions::default()
            })
            .collect(),
        None => settings.iter().map(|&block_leaves_from| KdTreeOptions { block_leaves_from, ..KdTreeOptions::default() }).collect(),
    };
    let settings: Vec<String> = match &sah {
        Some(list) => list.iter().map(|(b, t)| format!("block {b} binned above {t}")).collect(),
        None => settings.iter().map(|from| format!("blocks from {from}")).collect(),
    };
    let trees: Vec<KdTree> = options.iter().map(|options| KdTree::build(&geometry, options)).collect();
    let mut best = vec![vec![f64::INFINITY; sets.len()]; trees.len()];
    for _ in 0..rounds {
        for (s, (_, rays, occlusion)) in sets.iter().enumerate() {
            for (i, tree) in trees.iter().enumerate() {
                // Five passes per timing: a pass of the scene sets takes a few tens of ms.
                let (seconds, ()) = timed(|| {
                    for _ in 0..PASSES {
                        let n = if *occlusion {
                            rays.iter().filter(|r| tree.occluded(r)).count()
                        } else {
                            rays.iter().filter(|r| tree.intersect(r).is_some()).count()
                        };
                        std::hint::black_box(n);
                    }
                });
                best[i][s] = best[i][s].min(seconds / PASSES as f64);
            }
        }
    }
    let counts: Vec<String> = sets.iter().map(|(name, rays, _)| format!("{} {name}", rays.len())).collect();
    println!("{path}: {} rays, best of {rounds}", counts.join(", "));
    for (i, label) in settings.iter().enumerate() {
        let s = trees[i].stats();
        let mut line = format!(
            "{label:>32}: {:>6.1} MiB, {} nodes, {:.1} refs/leaf (max {})",
            s.memory_bytes as f64 / (1 << 20) as f64,
            s.nodes,
            s.mean_primitives_per_leaf,
            s.max_primitives_per_leaf
        );
        for (j, (name, rays, _)) in sets.iter().enumerate() {
            let rate = rays.len() as f64 / best[i][j] / 1e6;
            line += &format!("  {name} {rate:.3} Mrays/s ({:.3}×)", best[0][j] / best[i][j]);
        }
        println!("{line}");
    }
}
