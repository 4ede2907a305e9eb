//! Deterministic test scenes for accelerator tests and benchmarks: the cases that break
//! kd-trees (faces on likely split planes, everything in one plane, long thin crossing
//! triangles, closed meshes for leak tests) and a size ladder for speed measurements.
//!
//! Every generator is a pure function of its arguments (a seed where random).

use glam::Vec3;

use crate::geometry::{Geometry, Mesh, Motion, Object, Shape, Sphere};
use crate::math::RigidTransform;
use crate::sampling::mix64;

/// A small deterministic random number generator (SplitMix64) for test data.
#[derive(Clone, Debug)]
pub struct TestRng {
    state: u64,
}

impl TestRng {
    /// A generator whose sequence depends only on `seed`.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self { state: mix64(seed ^ 0x5DEE_CE66_D1CE_4E5B) }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix64(self.state)
    }

    /// Uniform in [0, 1).
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// Uniform in [`lo`, `hi`).
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.next_f32()
    }

    /// Uniform integer in [0, `n`) (`n` > 0).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() >> 11) % n as u64) as usize
    }

    /// Uniform in the box [`lo`, `hi`).
    pub fn point_in(&mut self, lo: Vec3, hi: Vec3) -> Vec3 {
        Vec3::new(self.range(lo.x, hi.x), self.range(lo.y, hi.y), self.range(lo.z, hi.z))
    }

    /// Uniform in the cube [−`half`, `half`)³ (`point_in` with those corners).
    pub fn point_in_cube(&mut self, half: f32) -> Vec3 {
        self.point_in(Vec3::splat(-half), Vec3::splat(half))
    }

    /// Uniform on the unit sphere.
    pub fn unit_vector(&mut self) -> Vec3 {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f32::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(r * phi.cos(), r * phi.sin(), z)
    }
}

/// A static object holding `shape` with material 0 and the identity texture space.
#[must_use]
pub fn object(shape: Shape) -> Object {
    Object { shape, material: 0, object_from_world: RigidTransform::IDENTITY, motion: None }
}

/// A geometry of one object per mesh.
#[must_use]
pub fn geometry_from_meshes(meshes: Vec<Mesh>) -> Geometry {
    Geometry { objects: meshes.into_iter().map(|m| object(Shape::Mesh(m))).collect(), ..Geometry::default() }
}

/// A mesh without normals or texture coordinates.
#[must_use]
pub fn mesh(positions: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Mesh {
    Mesh { positions, normals: None, uvs: None, triangles }
}

/// `count` random triangles with corners in the cube [−1, 1]³ and edges up to about
/// `size` long (in one mesh, every triangle its own three vertices).
#[must_use]
pub fn random_soup(count: usize, size: f32, seed: u64) -> Geometry {
    let mut rng = TestRng::new(seed);
    let mut positions = Vec::with_capacity(3 * count);
    let mut triangles = Vec::with_capacity(count);
    for i in 0..count {
        let a = rng.point_in(Vec3::splat(-1.0), Vec3::splat(1.0));
        positions.push(a);
        positions.push(a + size * rng.unit_vector());
        positions.push(a + size * rng.unit_vector());
        let base = 3 * i as u32;
        triangles.push([base, base + 1, base + 2]);
    }
    geometry_from_meshes(vec![mesh(positions, triangles)])
}

/// Appends the 12 triangles of the axis-aligned box [`lo`, `hi`] (outward winding).
pub fn push_box(m: &mut Mesh, lo: Vec3, hi: Vec3) {
    let base = m.positions.len() as u32;
    for i in 0..8 {
        m.positions.push(Vec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        ));
    }
    const FACES: [[u32; 4]; 6] = [[0, 2, 6, 4], [1, 5, 7, 3], [0, 4, 5, 1], [2, 3, 7, 6], [0, 1, 3, 2], [4, 6, 7, 5]];
    for [a, b, c, d] in FACES {
        m.triangles.push([base + a, base + b, base + c]);
        m.triangles.push([base + a, base + c, base + d]);
    }
}

/// `count` axis-aligned boxes with integer corners in [−8, 8]³, some touching or sharing
/// faces: their faces lie on the planes a kd-tree is likely to split on.
#[must_use]
pub fn integer_boxes(count: usize, seed: u64) -> Geometry {
    let mut rng = TestRng::new(seed);
    let mut m = Mesh::default();
    for _ in 0..count {
        let lo = Vec3::new(rng.below(14) as f32 - 8.0, rng.below(14) as f32 - 8.0, rng.below(14) as f32 - 8.0);
        let size = Vec3::new(1.0 + rng.below(3) as f32, 1.0 + rng.below(3) as f32, 1.0 + rng.below(3) as f32);
        push_box(&mut m, lo, lo + size);
    }
    geometry_from_meshes(vec![m])
}

/// A flat `n` × `n` grid of unit squares (2n² triangles) in the plane z = `z`, corners at
/// integer x, y in [0, n].
#[must_use]
pub fn flat_grid(n: u32, z: f32) -> Geometry {
    let mut positions = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            positions.push(Vec3::new(i as f32, j as f32, z));
        }
    }
    let mut triangles = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i;
            triangles.push([a, a + 1, a + n + 2]);
            triangles.push([a, a + n + 2, a + n + 1]);
        }
    }
    geometry_from_meshes(vec![mesh(positions, triangles)])
}

/// `count` spheres (one object each) with centres in [−1, 1]³ and radii in [0.01, `max_radius`].
#[must_use]
pub fn random_spheres(count: usize, max_radius: f32, seed: u64) -> Geometry {
    let mut rng = TestRng::new(seed);
    let objects = (0..count)
        .map(|_| {
            let center = rng.point_in(Vec3::splat(-1.0), Vec3::splat(1.0));
            let radius = rng.range(0.01, max_radius.max(0.011));
            object(Shape::Sphere(Sphere { center, radius, world_from_object: RigidTransform::translation(center) }))
        })
        .collect();
    Geometry { objects, ..Geometry::default() }
}

/// `count` long, thin triangles crossing the cube [−1, 1]³ in random directions (each
/// spans the cube, about 1e-3 wide): the case where perfect splits matter.
#[must_use]
pub fn thin_crossing_triangles(count: usize, seed: u64) -> Geometry {
    let mut rng = TestRng::new(seed);
    let mut m = mesh(Vec::new(), Vec::new());
    for _ in 0..count {
        let c = rng.point_in(Vec3::splat(-0.5), Vec3::splat(0.5));
        let d = rng.unit_vector();
        push_sliver(&mut m, c, d, rng.unit_vector());
    }
    geometry_from_meshes(vec![m])
}

/// `count` long, thin triangles (length 3, about 1e-3 wide), each along one of the four
/// diagonals of the cube, their centres spread through [−2, 2]³: every box is a cube of
/// side 1.7 that overlaps those of hundreds of others, while the triangles themselves
/// rarely come close (the case where bounding boxes are worst and clipped cells tight).
#[must_use]
pub fn thin_diagonal_triangles(count: usize, seed: u64) -> Geometry {
    let diagonals = [Vec3::new(1.0, 1.0, 1.0), Vec3::new(-1.0, 1.0, 1.0), Vec3::new(1.0, -1.0, 1.0), Vec3::new(1.0, 1.0, -1.0)];
    let mut rng = TestRng::new(seed);
    let mut m = mesh(Vec::new(), Vec::new());
    for _ in 0..count {
        let c = rng.point_in(Vec3::splat(-2.0), Vec3::splat(2.0));
        let d = diagonals[rng.below(4)].normalize();
        push_sliver(&mut m, c, d, rng.unit_vector());
    }
    geometry_from_meshes(vec![m])
}

/// Adds a triangle 3 long along the unit `direction` through `center`, 1e-3 wide towards
/// `across` (made perpendicular; any vector not parallel to `direction`).
fn push_sliver(m: &mut Mesh, center: Vec3, direction: Vec3, across: Vec3) {
    let w = across.cross(direction).normalize_or(Vec3::X) * 1e-3;
    let base = m.positions.len() as u32;
    m.positions.extend([center - 1.5 * direction, center + 1.5 * direction, center - 1.5 * direction + w]);
    m.triangles.push([base, base + 1, base + 2]);
}

/// A closed icosphere of `radius` around `center` (20·4^`subdivisions` triangles), with
/// shared vertices so neighbouring triangles have bit-identical edges.
#[must_use]
pub fn icosphere(subdivisions: u32, center: Vec3, radius: f32) -> Mesh {
    let t = (1.0 + 5.0f32.sqrt()) / 2.0;
    let mut positions: Vec<Vec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|&p| Vec3::from_array(p).normalize())
    .collect();
    let mut triangles: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut midpoints = std::collections::HashMap::new();
        let mut midpoint = |a: u32, b: u32, positions: &mut Vec<Vec3>| {
            *midpoints.entry((a.min(b), a.max(b))).or_insert_with(|| {
                positions.push((positions[a as usize] + positions[b as usize]).normalize());
                positions.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(triangles.len() * 4);
        for [a, b, c] in triangles {
            let ab = midpoint(a, b, &mut positions);
            let bc = midpoint(b, c, &mut positions);
            let ca = midpoint(c, a, &mut positions);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        triangles = next;
    }
    for p in &mut positions {
        *p = center + radius * *p;
    }
    mesh(positions, triangles)
}

/// A closed cube [`lo`, `hi`] whose faces are `n` × `n` grids of quads (12n² triangles),
/// with shared vertices along every edge and corner of the cube.
#[must_use]
pub fn subdivided_cube(n: u32, lo: Vec3, hi: Vec3) -> Mesh {
    let n = n.max(1);
    let mut index = std::collections::HashMap::new();
    let mut positions = Vec::new();
    let mut vertex = |i: u32, j: u32, k: u32, positions: &mut Vec<Vec3>| -> u32 {
        *index.entry((i, j, k)).or_insert_with(|| {
            let s = Vec3::new(i as f32, j as f32, k as f32) / n as f32;
            positions.push(lo + (hi - lo) * s);
            positions.len() as u32 - 1
        })
    };
    let mut triangles = Vec::new();
    for axis in 0..3 {
        for side in [0, n] {
            for a in 0..n {
                for b in 0..n {
                    let grid = |da: u32, db: u32| -> [u32; 3] {
                        let mut c = [0; 3];
                        c[axis] = side;
                        c[(axis + 1) % 3] = a + da;
                        c[(axis + 2) % 3] = b + db;
                        c
                    };
                    let q = [grid(0, 0), grid(1, 0), grid(1, 1), grid(0, 1)].map(|[i, j, k]| vertex(i, j, k, &mut positions));
                    triangles.push([q[0], q[1], q[2]]);
                    triangles.push([q[0], q[2], q[3]]);
                }
            }
        }
    }
    mesh(positions, triangles)
}

/// A closed, lumpy (displaced) sphere of about `triangles` triangles: a latitude–longitude
/// grid whose radius varies smoothly by ±20 %. The size ladder of the benchmarks
/// (1k, 10k, 100k, 1M) uses it: a connected, realistic mesh of any size.
#[must_use]
pub fn lumpy_sphere(triangles: usize) -> Mesh {
    // 2·segments·(rings − 1) triangles with rings = segments / 2.
    let segments = ((triangles as f64).sqrt().round() as u32).max(4);
    let rings = (segments / 2).max(2);
    let radius = |theta: f32, phi: f32| 1.0 + 0.2 * (5.0 * phi).sin() * (4.0 * theta).cos() + 0.05 * (17.0 * phi + 3.0 * theta).sin();
    let mut positions = vec![Vec3::new(0.0, radius(0.0, 0.0), 0.0)];
    for r in 1..rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            let d = Vec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin());
            positions.push(radius(theta, phi) * d);
        }
    }
    positions.push(Vec3::new(0.0, -radius(std::f32::consts::PI, 0.0), 0.0));
    let south = positions.len() as u32 - 1;
    let ring = |r: u32, s: u32| 1 + (r - 1) * segments + s % segments;
    let mut tris = Vec::new();
    for s in 0..segments {
        tris.push([0, ring(1, s + 1), ring(1, s)]);
        tris.push([south, ring(rings - 1, s), ring(rings - 1, s + 1)]);
    }
    for r in 1..rings - 1 {
        for s in 0..segments {
            let (a, b, c, d) = (ring(r, s), ring(r, s + 1), ring(r + 1, s + 1), ring(r + 1, s));
            tris.push([a, b, c]);
            tris.push([a, c, d]);
        }
    }
    mesh(positions, tris)
}

/// The benchmark size ladder: (name, geometry) for lumpy spheres of about 1k, 10k, 100k
/// and 1M triangles, those with at most `max_triangles`.
#[must_use]
pub fn size_ladder(max_triangles: usize) -> Vec<(String, Geometry)> {
    [1_000usize, 10_000, 100_000, 1_000_000]
        .into_iter()
        .filter(|&n| n <= max_triangles)
        .map(|n| {
            let m = lumpy_sphere(n);
            (format!("lumpy{}", m.triangles.len()), geometry_from_meshes(vec![m]))
        })
        .collect()
}

/// A mixed scene: spheres, integer boxes and a soup together (several objects).
#[must_use]
pub fn mixed(seed: u64) -> Geometry {
    let mut g = integer_boxes(20, seed);
    g.objects.extend(random_spheres(30, 0.5, seed + 1).objects.into_iter().map(|mut o| {
        if let Shape::Sphere(s) = &mut o.shape {
            s.center *= 8.0;
            s.radius *= 4.0;
        }
        o
    }));
    let mut soup = random_soup(150, 0.5, seed + 2);
    for o in &mut soup.objects {
        if let Shape::Mesh(m) = &mut o.shape {
            for p in &mut m.positions {
                *p *= 8.0;
            }
        }
    }
    g.objects.extend(soup.objects);
    g.objects.push(object(Shape::Mesh(icosphere(1, Vec3::new(2.0, 1.0, -3.0), 2.5))));
    g
}

/// Moving objects over the shutter interval [0, 10] ms among static ones: spheres and
/// icospheres (shape in object space) translating and rotating through 2–4 keys, a few
/// with a single key (a "motion" that does not move), beside static integer boxes.
#[must_use]
pub fn moving_objects(seed: u64) -> Geometry {
    let mut rng = TestRng::new(seed);
    let mut g = integer_boxes(10, seed);
    for i in 0..24 {
        let keys: Vec<RigidTransform> = (0..1 + (i % 4))
            .map(|_| {
                let rotation = RigidTransform::rotation_about_axis(rng.below(3), rng.range(-90.0, 90.0));
                RigidTransform::translation(rng.point_in(Vec3::splat(-6.0), Vec3::splat(6.0))).after(&rotation)
            })
            .collect();
        let shape = if i % 2 == 0 {
            Shape::Sphere(Sphere {
                center: Vec3::new(0.3, 0.0, 0.0),
                radius: rng.range(0.3, 1.2),
                world_from_object: RigidTransform::IDENTITY,
            })
        } else {
            Shape::Mesh(icosphere(1, Vec3::new(0.0, 0.5, 0.0), rng.range(0.5, 1.5)))
        };
        g.objects.push(Object {
            shape,
            material: 0,
            object_from_world: RigidTransform::IDENTITY,
            motion: Some(Motion { start: 0.0, end: 10.0, keys }),
        });
    }
    g.time_range = (0.0, 10.0);
    g
}

/// Loads the Stanford bunny (or any OBJ) as a one-object geometry.
///
/// # Errors
/// The loader's message when the file cannot be read or parsed.
pub fn load_mesh_geometry(path: &std::path::Path) -> Result<Geometry, String> {
    let (m, _degenerate) = crate::scene::obj::load_obj(path)?;
    Ok(geometry_from_meshes(vec![m]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_meshes_have_every_edge_twice() {
        for m in [icosphere(2, Vec3::ZERO, 1.0), subdivided_cube(3, Vec3::ZERO, Vec3::ONE), lumpy_sphere(1000)] {
            let mut edges = std::collections::HashMap::new();
            for &[a, b, c] in &m.triangles {
                for (x, y) in [(a, b), (b, c), (c, a)] {
                    *edges.entry((x.min(y), x.max(y))).or_insert(0) += 1;
                }
            }
            assert!(edges.values().all(|&n| n == 2), "open mesh");
        }
        assert_eq!(icosphere(2, Vec3::ZERO, 1.0).triangles.len(), 320);
        assert_eq!(subdivided_cube(3, Vec3::ZERO, Vec3::ONE).triangles.len(), 108);
        let n = lumpy_sphere(1_000_000).triangles.len();
        assert!((900_000..1_100_000).contains(&n), "{n}");
    }
}
