//! The kd-tree's bench ladder (`turboray bench --ladder`): meshes the kd-tree was not tuned
//! on, each with a camera and a light, generated here (the bunny excepted, which is read
//! from `scenes/bunny.obj` and seen from another camera than `scenes/bunny.ray`'s).
//!
//! Every generator is a pure function of its arguments. The scenes, in ladder order:
//!
//! | name | triangles | what |
//! |---|---|---|
//! | `displaced` | 81,920 | an icosphere (6 subdivisions) displaced along its radii; closed |
//! | `terrain` | 131,072 | a 256 × 256 height field of smooth hills |
//! | `cubes` | 120,000 | 10,000 unit cubes in cells of a 28³ lattice: neighbours' faces coincide |
//! | `bunny` | 27,864 (+2 floor) | the Stanford bunny, from behind and above |
//! | `sphere1m` | 1,310,720 | an icosphere of 8 subdivisions; closed |
//! | `slivers` | 20,000 | long thin triangles along the cube's diagonals |

use glam::Vec3;

use super::scenes::{self, TestRng};
use crate::geometry::{Geometry, Mesh};

/// One scene of the ladder: geometry (one material, index 0), a pinhole camera and one point
/// light.
#[derive(Clone, Debug)]
pub struct LadderScene {
    pub name: &'static str,
    pub geometry: Geometry,
    pub eye: Vec3,
    pub look_at: Vec3,
    /// Vertical field of view, degrees.
    pub fov: f32,
    pub light: Vec3,
}

/// An icosphere of `subdivisions` (20·4^`subdivisions` triangles) of radius about 1 around
/// the origin, each vertex moved along its radius by a smooth sum of waves (radii 0.5–1.5): closed,
/// with shared vertices (displacing a vertex moves it in every triangle that uses it).
#[must_use]
pub fn displaced_icosphere(subdivisions: u32, seed: u64) -> Mesh {
    let mut m = scenes::icosphere(subdivisions, Vec3::ZERO, 1.0);
    let waves = waves(seed, 6);
    for p in &mut m.positions {
        let d = p.normalize();
        let h: f32 = waves.iter().map(|&(k, phase, a)| a * (k.dot(d) + phase).sin()).sum();
        *p = d * (1.0 + h);
    }
    m
}

/// A height field over [−1, 1]² in x, z: an `n` × `n` grid of quads (2n² triangles), heights
/// y a smooth sum of waves (about ±0.25) with a seeded phase.
#[must_use]
pub fn terrain(n: u32, seed: u64) -> Mesh {
    let waves = waves(seed, 8);
    let mut positions = Vec::with_capacity(((n + 1) * (n + 1)) as usize);
    for j in 0..=n {
        for i in 0..=n {
            let x = 2.0 * i as f32 / n as f32 - 1.0;
            let z = 2.0 * j as f32 / n as f32 - 1.0;
            let p = Vec3::new(x, 0.0, z);
            let y: f32 = waves.iter().map(|&(k, phase, a)| a * (k.dot(p) + phase).sin()).sum();
            positions.push(Vec3::new(x, y, z));
        }
    }
    let mut triangles = Vec::with_capacity(2 * (n * n) as usize);
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i;
            triangles.push([a, a + n + 2, a + 1]);
            triangles.push([a, a + n + 1, a + n + 2]);
        }
    }
    scenes::mesh(positions, triangles)
}

/// `count` unit cubes (12 triangles each) in distinct cells of a `side`³ lattice of unit
/// cells (`count` ≤ `side`³): cubes in neighbouring cells have coincident faces (the same
/// corners, opposite winding). Each cube is closed.
///
/// # Panics
/// When `count` exceeds `side`³.
#[must_use]
pub fn lattice_cubes(count: usize, side: u32, seed: u64) -> Mesh {
    let cells = (side as usize).pow(3);
    assert!(count <= cells, "{count} cubes do not fit in {side}³ cells");
    // A seeded partial Fisher–Yates shuffle picks `count` distinct cells.
    let mut order: Vec<u32> = (0..cells as u32).collect();
    let mut rng = TestRng::new(seed);
    for i in 0..count {
        let j = i + rng.below(cells - i);
        order.swap(i, j);
    }
    let mut m = Mesh::default();
    let half = side as f32 / 2.0;
    for &cell in &order[..count] {
        let (x, y, z) = (cell % side, cell / side % side, cell / (side * side));
        let lo = Vec3::new(x as f32, y as f32, z as f32) - Vec3::splat(half);
        scenes::push_box(&mut m, lo, lo + Vec3::ONE);
    }
    m
}

/// `count` seeded waves (wave vector, phase, amplitude) with amplitudes falling as 1/k.
fn waves(seed: u64, count: usize) -> Vec<(Vec3, f32, f32)> {
    let mut rng = TestRng::new(seed);
    (0..count)
        .map(|i| {
            let frequency = 2.0 + 2.5 * i as f32;
            let k = rng.unit_vector() * frequency;
            (k, rng.range(0.0, std::f32::consts::TAU), 0.5 / frequency)
        })
        .collect()
}

/// The ladder, in the order of the module's table; `bunny` is the bunny's mesh (from
/// `scenes/bunny.obj`), placed as `scenes/bunny.ray` places it (turned 180° about y, on a
/// floor of two triangles at y = 0.0335).
#[must_use]
pub fn ladder(bunny: Mesh) -> Vec<LadderScene> {
    let one = |m: Mesh| scenes::geometry_from_meshes(vec![m]);
    let mut bunny = bunny;
    for p in &mut bunny.positions {
        *p = Vec3::new(-p.x, p.y, -p.z);
    }
    let floor = scenes::mesh(
        vec![Vec3::new(-2.0, 0.0335, -2.0), Vec3::new(-2.0, 0.0335, 2.0), Vec3::new(2.0, 0.0335, 2.0), Vec3::new(2.0, 0.0335, -2.0)],
        vec![[0, 1, 2], [0, 2, 3]],
    );
    vec![
        LadderScene {
            name: "displaced",
            geometry: one(displaced_icosphere(6, 1)),
            eye: Vec3::new(0.6, 0.9, 3.2),
            look_at: Vec3::ZERO,
            fov: 45.0,
            light: Vec3::new(3.0, 4.0, 2.0),
        },
        LadderScene {
            name: "terrain",
            geometry: one(terrain(256, 2)),
            eye: Vec3::new(0.0, 0.9, 1.9),
            look_at: Vec3::new(0.0, -0.1, -0.2),
            fov: 50.0,
            light: Vec3::new(-2.0, 3.0, 1.0),
        },
        LadderScene {
            name: "cubes",
            geometry: one(lattice_cubes(10_000, 28, 3)),
            eye: Vec3::new(30.0, 22.0, 38.0),
            look_at: Vec3::ZERO,
            fov: 45.0,
            light: Vec3::new(40.0, 60.0, 20.0),
        },
        LadderScene {
            name: "bunny",
            geometry: scenes::geometry_from_meshes(vec![bunny, floor]),
            eye: Vec3::new(0.25, 0.3, 0.3),
            look_at: Vec3::new(-0.02, 0.1, 0.0),
            fov: 40.0,
            light: Vec3::new(0.6, 1.2, 0.8),
        },
        LadderScene {
            name: "sphere1m",
            geometry: one(scenes::icosphere(8, Vec3::ZERO, 1.0)),
            eye: Vec3::new(0.0, 0.5, 2.6),
            look_at: Vec3::ZERO,
            fov: 45.0,
            light: Vec3::new(2.0, 3.0, 3.0),
        },
        LadderScene {
            name: "slivers",
            geometry: scenes::thin_diagonal_triangles(20_000, 4),
            eye: Vec3::new(1.0, 2.0, 8.0),
            look_at: Vec3::ZERO,
            fov: 45.0,
            light: Vec3::new(5.0, 8.0, 6.0),
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn every_edge_twice(m: &Mesh) -> bool {
        let mut edges = std::collections::HashMap::new();
        for &[a, b, c] in &m.triangles {
            for (x, y) in [(a, b), (b, c), (c, a)] {
                *edges.entry((x.min(y), x.max(y))).or_insert(0u32) += 1;
            }
        }
        edges.values().all(|&n| n == 2)
    }

    fn no_degenerate(m: &Mesh) -> bool {
        m.triangles.iter().all(|&[a, b, c]| {
            let [a, b, c] = [a, b, c].map(|i| m.positions[i as usize]);
            (b - a).cross(c - a).length() > 0.0
        })
    }

    #[test]
    fn generators_have_the_claimed_sizes_and_closed_meshes_are_closed() {
        let d = displaced_icosphere(6, 1);
        assert_eq!(d.triangles.len(), 81_920);
        assert!(every_edge_twice(&d) && no_degenerate(&d));
        let radii: Vec<f32> = d.positions.iter().map(|p| p.length()).collect();
        let (lo, hi) = radii.iter().fold((f32::MAX, 0.0f32), |(lo, hi), &r| (lo.min(r), hi.max(r)));
        assert!(lo > 0.4 && hi < 1.6 && hi - lo > 0.5, "displacement {lo}..{hi}");
        let t = terrain(256, 2);
        assert_eq!((t.triangles.len(), t.positions.len()), (131_072, 257 * 257));
        assert!(no_degenerate(&t));
        let heights = t.positions.iter().map(|p| p.y);
        assert!(heights.clone().fold(0.0f32, f32::max) - heights.fold(0.0f32, f32::min) > 0.2);
    }

    #[test]
    fn lattice_cubes_are_closed_distinct_and_share_faces() {
        let m = lattice_cubes(10_000, 28, 3);
        assert_eq!(m.triangles.len(), 120_000);
        assert!(every_edge_twice(&m), "every cube is closed (its own 8 vertices)");
        let corners: std::collections::HashSet<[u32; 3]> =
            (0..10_000).map(|c| m.positions[8 * c].to_array().map(|x| (x + 14.0) as u32)).collect();
        assert_eq!(corners.len(), 10_000, "distinct cells");
        // Coincident faces: a quad's corner set appearing in two cubes.
        let mut faces = std::collections::HashMap::new();
        for quad in m.triangles.chunks(2) {
            let mut key: Vec<[i32; 3]> = quad.iter().flatten().map(|&i| m.positions[i as usize].to_array().map(|x| x as i32)).collect();
            key.sort_unstable();
            key.dedup();
            *faces.entry(key).or_insert(0u32) += 1;
        }
        let shared = faces.values().filter(|&&n| n == 2).count();
        assert!(shared > 10_000, "{shared} coincident faces");
    }
}
