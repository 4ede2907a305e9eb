//! The kd-tree against Embree on kinds of mesh outside the bench ladder (whose scenes are
//! closed or height-field meshes of near-equilateral triangles): a triangle fan (every
//! triangle long and thin, all sharing one vertex), tall and short cylinders of one band of
//! long thin quads, and a UV sphere (fans of thin triangles at its poles). One thread, the same
//! 50,000 random rays through the scene's bounds for every backend, best of 3 rounds with the
//! backends alternated: `cargo run --release --example mesh_kinds`. Prints the kd-tree's
//! bytes per triangle, its seconds, and `embree`'s and `embree-native`'s times over the
//! kd-tree's (above 1: the kd-tree is faster).
use glam::Vec3;
use turboray::accel::backend::Backend;
use turboray::accel::kdtree::KdTreeOptions;
use turboray::accel::{Accelerator, AcceleratorKind};
use turboray::geometry::Mesh;
use turboray::testkit::conformance::random_rays;
use turboray::testkit::scenes::{geometry_from_meshes, mesh};
use turboray::tools::timing::timed;

/// `n` triangles around the origin in the unit disc, the rim a little wavy in z.
fn fan(n: usize) -> Mesh {
    let mut p = vec![Vec3::ZERO];
    let mut t = vec![];
    for i in 0..n {
        let a = i as f32 / n as f32 * std::f32::consts::TAU;
        p.push(Vec3::new(a.cos(), a.sin(), 0.01 * (i as f32 * 0.37).sin()));
        t.push([0, 1 + i as u32, 1 + ((i + 1) % n) as u32]);
    }
    mesh(p, t)
}
/// The side of a unit-radius cylinder of height `h` along y: `n` quads (2`n` triangles).
fn cylinder(n: usize, h: f32) -> Mesh {
    let mut p = vec![];
    let mut t = vec![];
    for i in 0..n {
        let a = i as f32 / n as f32 * std::f32::consts::TAU;
        p.push(Vec3::new(a.cos(), 0.0, a.sin()));
        p.push(Vec3::new(a.cos(), h, a.sin()));
    }
    for i in 0..n {
        let j = (i + 1) % n;
        let (a, b, c, d) = (2 * i as u32, 2 * i as u32 + 1, 2 * j as u32, 2 * j as u32 + 1);
        t.push([a, c, b]);
        t.push([b, c, d]);
    }
    mesh(p, t)
}
/// A unit sphere of `nu` meridians and `nv` parallels (one triangle per cell at the poles).
fn uv_sphere(nu: usize, nv: usize) -> Mesh {
    let mut p = vec![];
    let mut t = vec![];
    for j in 0..=nv {
        let th = j as f32 / nv as f32 * std::f32::consts::PI;
        for i in 0..nu {
            let ph = i as f32 / nu as f32 * std::f32::consts::TAU;
            p.push(Vec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin()));
        }
    }
    for j in 0..nv {
        for i in 0..nu {
            let a = (j * nu + i) as u32;
            let b = (j * nu + (i + 1) % nu) as u32;
            let c = a + nu as u32;
            let d = b + nu as u32;
            if j > 0 {
                t.push([a, b, c]);
            }
            if j + 1 < nv {
                t.push([b, d, c]);
            }
        }
    }
    mesh(p, t)
}
fn main() {
    let cases: Vec<(&str, Mesh)> = vec![
        ("fan 20k", fan(20_000)),
        ("cylinder 10k h10", cylinder(5_000, 10.0)),
        ("cylinder 40k h1", cylinder(20_000, 1.0)),
        ("uv sphere 512x256", uv_sphere(512, 256)),
    ];
    let kinds = [AcceleratorKind::KdTree, AcceleratorKind::Embree, AcceleratorKind::EmbreeNative];
    for (name, m) in cases {
        let triangles = m.triangles.len();
        let geometry = geometry_from_meshes(vec![m]);
        let rays = random_rays(&geometry.bounds(), 50_000, 3);
        let backends: Vec<(AcceleratorKind, Backend)> = kinds
            .into_iter()
            .filter(|k| k.is_built())
            .map(|k| (k, Backend::build(k, &geometry, &KdTreeOptions::default()).expect("builds")))
            .collect();
        let mut best = vec![f64::INFINITY; backends.len()];
        for _ in 0..3 {
            for (i, (_, backend)) in backends.iter().enumerate() {
                let (seconds, ()) = timed(|| {
                    std::hint::black_box(rays.iter().filter(|r| backend.intersect(r).is_some()).count());
                });
                best[i] = best[i].min(seconds);
            }
        }
        let Backend::KdTree(tree) = &backends[0].1 else { unreachable!("the kd-tree comes first") };
        let bytes = tree.static_part().stats().memory_bytes as f64 / triangles as f64;
        let mut line = format!("{name:20} {triangles:7} triangles  kd-tree {bytes:5.1} B/tri {:.3} s", best[0]);
        for (i, (kind, _)) in backends.iter().enumerate().skip(1) {
            line += &format!("  kd ÷ {kind} {:.2}", best[i] / best[0]);
        }
        println!("{line}");
    }
}
