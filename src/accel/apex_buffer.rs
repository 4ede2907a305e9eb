//! The apex buffer: an accelerator for rays through one point, the apex. The directions
//! around the apex are divided into cells, the cells of the six faces of a cube around it;
//! each cell lists the primitives that meet its cone of directions (widened by a margin),
//! nearest first, so a ray through the apex is tested only against the primitives of the one
//! cell its direction falls in, with the tests every backend shares. At a point light it is
//! Haines and Greenberg's light buffer (1986), for the shadow rays toward the light; at a
//! pinhole camera, an accelerator for its primary rays, rebuilt when the camera moves
//! ([`ApexBuffer::move_apex`]).
//!
//! A shadow ray toward the apex ([`crate::math::spawn_ray_to`]) has the direction
//! `apex − origin` and ends short of it (`t_max ≤` [`MAXIMUM_T`]); every point of its segment
//! then lies in the cone of the cell of `−direction`, within the cone's margin: the rounding
//! of the direction turns the segment by at most a relative `2⁻²⁴ / (1 − t_max)`, about
//! 6·10⁻⁴, against a margin of [`CONE_MARGIN`]. So the cell's list holds every primitive the
//! segment can meet. As in a kd-tree's shadow bundle
//! ([`crate::accel::Accelerator::occluded_bundle`]), a triangle whose plane the segment does
//! not cross is not tested ([`Plane::misses`]): it cannot meet the segment, and the hits a
//! single-precision test reports there are rounding (a ray re-hitting the surface it leaves).
//! Otherwise the answers are the brute-force backend's, ray for ray. A ray from the apex lies
//! in the cone of its direction's cell exactly; its closest hit is the brute-force backend's
//! (the smallest `t`, then the smallest [`PrimitiveId`]).

// The comparisons `!(x > 0.0)` refuse NaN on purpose.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::{DVec3, Vec3};

use crate::geometry::plane::{Plane, Segment};
use crate::geometry::triangle::{self, WatertightRay};
use crate::geometry::{sphere, Geometry, Hit, PrimitiveId, Shape};
use crate::math::Ray;

/// How far every cell's cone is widened, in the face's coordinates (where a face spans
/// [−1, 1] and a cell 2 / resolution): far more than a shadow ray's turn by rounding.
pub const CONE_MARGIN: f64 = 0.01;
/// The largest `t_max` of the shadow rays answered: the end of
/// [`crate::math::spawn_ray_to`]'s shadow rays, short of the apex.
pub const MAXIMUM_T: f32 = 1.0 - 1e-4;

/// A static primitive of the apex buffer.
#[derive(Clone, Copy, Debug)]
enum Occluder {
    Triangle { corners: [Vec3; 3], plane: Plane },
    Sphere { center: Vec3, radius: f32 },
}

impl Occluder {
    /// Points whose convex hull holds the primitive, relative to `apex`.
    fn hull_points(&self, apex: DVec3) -> ([DVec3; 8], usize) {
        let mut points = [DVec3::ZERO; 8];
        match *self {
            Occluder::Triangle { corners, .. } => {
                for (point, corner) in points.iter_mut().zip(corners) {
                    *point = corner.as_dvec3() - apex;
                }
                (points, 3)
            }
            Occluder::Sphere { center, radius } => {
                let (c, r) = (center.as_dvec3() - apex, f64::from(radius));
                for (i, point) in points.iter_mut().enumerate() {
                    let sign = |bit: usize| if i & bit == 0 { -r } else { r };
                    *point = c + DVec3::new(sign(1), sign(2), sign(4));
                }
                (points, 8)
            }
        }
    }
}

/// The accelerator of the rays through one point over a static geometry.
#[derive(Clone, Debug)]
pub struct ApexBuffer {
    apex: Vec3,
    /// Cells per side of each face.
    resolution: usize,
    occluders: Vec<Occluder>,
    ids: Vec<PrimitiveId>,
    /// Cell `c`'s entries are `entries[starts[c]..starts[c + 1]]`; cells are numbered face by
    /// face ([`face_of`]), then by row and column.
    starts: Vec<u32>,
    entries: Vec<Entry>,
}

/// An occluder of a cell and a lower bound of the distance from the apex, along the cell's
/// face axis, of every point of it in the cell's cone.
#[derive(Clone, Copy, Debug)]
struct Entry {
    near: f32,
    occluder: u32,
}

/// The cube face of direction `w` (from the apex) as `2·axis + negative`, with the face's
/// axis and two other axes. `None` for a zero or non-finite direction.
#[inline]
fn face_of(w: Vec3) -> Option<(usize, usize, usize, usize)> {
    let a = w.abs();
    if !(a.max_element() > 0.0 && a.is_finite()) {
        return None;
    }
    let axis = if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    };
    Some((2 * axis + usize::from(w[axis] < 0.0), axis, (axis + 1) % 3, (axis + 2) % 3))
}

/// The cell of a face coordinate `x ∈ [−1, 1]` among `resolution`.
#[inline]
fn cell_index(x: f32, resolution: usize) -> usize {
    (((x + 1.0) * 0.5 * resolution as f32) as usize).min(resolution - 1)
}

/// The widened range of cell `i` of `resolution` on a face coordinate.
fn widened(i: usize, resolution: usize) -> (f64, f64) {
    let step = 2.0 / resolution as f64;
    (-1.0 + step * i as f64 - CONE_MARGIN, -1.0 + step * (i + 1) as f64 + CONE_MARGIN)
}

/// The cells (rows or columns) of `resolution` whose widened range meets [lo, hi].
fn cell_range(lo: f64, hi: f64, resolution: usize) -> std::ops::Range<usize> {
    let step = 2.0 / resolution as f64;
    let first = ((lo + 1.0 - CONE_MARGIN) / step - 1.0).floor().max(0.0);
    let last = ((hi + 1.0 + CONE_MARGIN) / step).floor().min((resolution - 1) as f64);
    if first > last {
        0..0
    } else {
        first as usize..last as usize + 1
    }
}

/// The outward edge lines of a 2-D triangle, `nx·x + ny·y = offset` with the triangle on the
/// side `≤ offset`; `None` for an edge of a degenerate triangle (which separates nothing).
fn triangle_edges(points: &[(f64, f64)]) -> [Option<(f64, f64, f64)>; 3] {
    let mut edges = [None; 3];
    for (i, edge) in edges.iter_mut().enumerate() {
        let (a, b, c) = (points[i], points[(i + 1) % 3], points[(i + 2) % 3]);
        let (nx, ny) = (b.1 - a.1, a.0 - b.0);
        let offset = nx * a.0 + ny * a.1;
        let third = nx * c.0 + ny * c.1 - offset;
        // The margin keeps the cull conservative by the projection's rounding.
        let slack = 1e-9 * (nx.abs() + ny.abs()) * (1.0 + a.0.abs() + a.1.abs());
        if third < -slack {
            *edge = Some((nx, ny, offset + slack));
        } else if third > slack {
            *edge = Some((-nx, -ny, -offset + slack));
        }
    }
    edges
}

/// Calls `visit(cell, near)` for every cell of `resolution` around `origin` whose widened cone
/// `occluder` may meet, with a lower bound of the distance along the cell's face axis of every
/// point of it there.
fn for_each_cell(occluder: &Occluder, origin: DVec3, resolution: usize, mut visit: impl FnMut(u32, f32)) {
    let (points, count) = occluder.hull_points(origin);
    let points = &points[..count];
    // The triangle's plane relative to the apex, `normal · x = offset`.
    let plane = match occluder {
        Occluder::Triangle { plane, .. } if *plane != Plane::NONE => Some((plane.normal, -plane.distance(origin))),
        _ => None,
    };
    for face in 0..6 {
        let (axis, negative) = (face / 2, face % 2 == 1);
        let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
        // (z, x, y): the distance along the face's axis and the two other coordinates.
        let local_of = |p: DVec3| (if negative { -p[axis] } else { p[axis] }, p[b], p[c]);
        let mut local = [(0.0, 0.0, 0.0); 8];
        for (l, &p) in local.iter_mut().zip(points) {
            *l = local_of(p);
        }
        let local = &local[..count];
        if local.iter().all(|&(z, _, _)| z < 0.0) {
            continue;
        }
        let hull_near = local.iter().fold(f64::INFINITY, |m, p| m.min(p.0)).max(0.0);
        let face_plane = plane.map(|(normal, offset)| (local_of(normal), offset));
        let face_base = face * resolution * resolution;
        let mut push = |row: usize, column: usize| {
            let mut near = hull_near;
            if let Some(((nz, nx, ny), offset)) = face_plane {
                if offset != 0.0 {
                    // Along direction (1, u, v) the plane is at z = offset / (n · (1, u, v)):
                    // in front where that is positive, nearest where n·(1, u, v) / offset
                    // is largest, at a corner of the (widened) cell.
                    let ((u0, u1), (v0, v1)) = (widened(column, resolution), widened(row, resolution));
                    let largest = [(u0, v0), (u0, v1), (u1, v0), (u1, v1)]
                        .iter()
                        .map(|&(u, v)| (nz + nx * u + ny * v) / offset)
                        .fold(f64::NEG_INFINITY, f64::max);
                    if !(largest > 0.0) {
                        // The plane is behind the apex for every direction of the cell.
                        return;
                    }
                    near = near.max(1.0 / largest);
                }
            }
            // Rounded down to single precision: still a lower bound.
            let rounded = near as f32;
            let near = if f64::from(rounded) > near { crate::math::next_down(rounded) } else { rounded };
            visit((face_base + row * resolution + column) as u32, near);
        };
        if local.iter().all(|&(z, _, _)| z > 0.0) {
            // Seen from the apex (projected on the face's plane z = 1) the hull is the
            // hull of the points' projections; a triangle's meets a cell's rectangle
            // unless one of its edges' lines separates them.
            let mut projected = [(0.0, 0.0); 8];
            for (q, &(z, x, y)) in projected.iter_mut().zip(local) {
                *q = (x / z, y / z);
            }
            let projected = &projected[..count];
            let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
            for &(x, y) in projected {
                (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
            }
            let edges = if count == 3 { triangle_edges(projected) } else { [None; 3] };
            for row in cell_range(y0, y1, resolution) {
                let (v0, v1) = widened(row, resolution);
                for column in cell_range(x0, x1, resolution) {
                    let (u0, u1) = widened(column, resolution);
                    let corners = [(u0, v0), (u0, v1), (u1, v0), (u1, v1)];
                    let separated = edges.iter().flatten().any(|&(nx, ny, offset)| corners.iter().all(|&(u, v)| nx * u + ny * v > offset));
                    if !separated {
                        push(row, column);
                    }
                }
            }
            continue;
        }
        // Across the apex's plane: the cone of [lo, hi] on one coordinate is
        // lo·z ≤ x ≤ hi·z; a primitive whose points all lie outside one of its
        // half-spaces cannot meet it.
        let outside = |(lo, hi): (f64, f64), coordinate: fn(&(f64, f64, f64)) -> f64| {
            local.iter().all(|p| coordinate(p) < lo * p.0) || local.iter().all(|p| coordinate(p) > hi * p.0)
        };
        for row in 0..resolution {
            if outside(widened(row, resolution), |p| p.2) {
                continue;
            }
            for column in 0..resolution {
                if !outside(widened(column, resolution), |p| p.1) {
                    push(row, column);
                }
            }
        }
    }
}

impl ApexBuffer {
    /// The apex buffer of `apex` over the static primitives of `geometry` (objects with
    /// `<Motion>` are left out: rays must also be tested against those by the caller, as
    /// against anything not in `geometry`), with `resolution` × `resolution` cells on each
    /// face of the cube.
    ///
    /// # Panics
    /// When `resolution` is 0.
    #[must_use]
    pub fn new(geometry: &Geometry, apex: Vec3, resolution: usize) -> Self {
        assert!(resolution > 0, "at least one cell per face");
        let mut occluders = Vec::new();
        let mut ids = Vec::new();
        for (object_index, object) in geometry.objects.iter().enumerate().filter(|(_, o)| o.motion.is_none()) {
            match &object.shape {
                Shape::Mesh(mesh) => {
                    for index in 0..mesh.triangles.len() as u32 {
                        let corners = mesh.corners(index);
                        if corners.iter().all(|p| p.is_finite()) {
                            occluders.push(Occluder::Triangle { corners, plane: Plane::of_triangle(corners) });
                            ids.push(PrimitiveId { object: object_index as u32, index });
                        }
                    }
                }
                Shape::Sphere(s) => {
                    if s.center.is_finite() && s.radius.is_finite() && s.radius > 0.0 {
                        occluders.push(Occluder::Sphere { center: s.center, radius: s.radius });
                        ids.push(PrimitiveId { object: object_index as u32, index: 0 });
                    }
                }
            }
        }
        let mut buffer = Self { apex, resolution, occluders, ids, starts: Vec::new(), entries: Vec::new() };
        buffer.move_apex(apex);
        buffer
    }

    /// Rebuilds the cells around a new apex (the primitives stay).
    pub fn move_apex(&mut self, apex: Vec3) {
        self.apex = apex;
        let resolution = self.resolution;
        let mut pairs: Vec<(u32, Entry)> = Vec::with_capacity(self.entries.len());
        for (index, occluder) in self.occluders.iter().enumerate() {
            for_each_cell(occluder, apex.as_dvec3(), resolution, |cell, near| pairs.push((cell, Entry { near, occluder: index as u32 })));
        }
        // By cell, nearest first.
        pairs.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.near.total_cmp(&b.1.near)));
        let cells = 6 * resolution * resolution;
        self.starts.clear();
        self.starts.reserve(cells + 1);
        self.entries.clear();
        let mut pair = 0;
        for cell in 0..cells as u32 {
            self.starts.push(self.entries.len() as u32);
            while pair < pairs.len() && pairs[pair].0 == cell {
                self.entries.push(pairs[pair].1);
                pair += 1;
            }
        }
        self.starts.push(self.entries.len() as u32);
    }

    /// The apex.
    #[must_use]
    pub fn apex(&self) -> Vec3 {
        self.apex
    }

    /// The number of cells (`6 · resolution²`).
    #[must_use]
    pub fn cell_count(&self) -> usize {
        self.starts.len() - 1
    }

    /// The cell of direction `w` (from the apex) and the length of `w` along the cell's face
    /// axis.
    #[inline]
    fn cell(&self, w: Vec3) -> Option<(u32, f32)> {
        let (face, axis, b, c) = face_of(w)?;
        let (z, resolution) = (w[axis].abs(), self.resolution);
        // One division: the cells' margin is far wider than the rounding of the reciprocal.
        let inverse = 1.0 / z;
        let cell = (face * resolution + cell_index(w[c] * inverse, resolution)) * resolution + cell_index(w[b] * inverse, resolution);
        Some((cell as u32, z))
    }

    #[inline]
    fn entries_of(&self, cell: u32) -> &[Entry] {
        &self.entries[self.starts[cell as usize] as usize..self.starts[cell as usize + 1] as usize]
    }

    /// The cells a ball may meet: every cell whose cone holds a point of the ball, and a few
    /// more (the cells of its bounding box), into `cells` (cleared first). A shadow ray toward
    /// the apex ([`ApexBuffer::cell_toward_apex`]) can meet the ball only if its cell is one of
    /// them.
    pub fn cells_of_ball(&self, center: Vec3, radius: f32, cells: &mut Vec<u32>) {
        cells.clear();
        let ball = Occluder::Sphere { center, radius };
        for_each_cell(&ball, self.apex.as_dvec3(), self.resolution, |cell, _| cells.push(cell));
    }

    /// The cell of `ray` when it is a shadow ray toward the apex: its direction exactly
    /// `apex − origin`, its segment within t ∈ [0, [`MAXIMUM_T`]] and not empty. `None`
    /// otherwise, for the caller to trace the ray otherwise.
    #[must_use]
    #[inline]
    pub fn cell_toward_apex(&self, ray: &Ray) -> Option<u32> {
        if ray.direction != self.apex - ray.origin || !(ray.t_min >= 0.0 && ray.t_max <= MAXIMUM_T && ray.t_min < ray.t_max) {
            return None;
        }
        self.cell(-ray.direction).map(|(cell, _)| cell)
    }

    /// Whether a static primitive blocks `ray`, a shadow ray toward the apex whose cell is
    /// `cell` ([`ApexBuffer::cell_toward_apex`]).
    #[must_use]
    #[inline]
    pub fn occluded_in_cell(&self, ray: &Ray, cell: u32) -> bool {
        let entries = self.entries_of(cell);
        if entries.is_empty() {
            return false;
        }
        let axis = cell as usize / (self.resolution * self.resolution) / 2;
        // The segment is within `z` of the apex along the face axis (with room for the
        // direction's rounding): primitives farther away cannot block it.
        let reach = ray.direction[axis].abs() * (1.0 + 1e-3);
        // Made for the first primitive that needs them.
        let (mut segment, mut watertight) = (None, None);
        for entry in entries.iter().take_while(|entry| entry.near <= reach) {
            let blocks = match self.occluders[entry.occluder as usize] {
                Occluder::Triangle { corners: [a, b, c], plane } => {
                    !plane.misses_segment(segment.get_or_insert_with(|| Segment::of_ray(ray)))
                        && triangle::intersect_watertight_prepared(
                            ray,
                            watertight.get_or_insert_with(|| WatertightRay::new(ray.direction)),
                            a,
                            b,
                            c,
                        )
                        .is_some()
                }
                Occluder::Sphere { center, radius } => sphere::intersect(ray, center, radius).is_some(),
            };
            if blocks {
                return true;
            }
        }
        false
    }

    /// Whether a static primitive blocks `ray`, a shadow ray toward the apex: `None` when the
    /// ray is not one ([`ApexBuffer::cell_toward_apex`]), for the caller to trace it
    /// otherwise.
    #[must_use]
    #[inline]
    pub fn occluded_toward_apex(&self, ray: &Ray) -> Option<bool> {
        self.cell_toward_apex(ray).map(|cell| self.occluded_in_cell(ray, cell))
    }

    /// The cell of `ray` when it is a ray from the apex (its origin exactly the apex,
    /// `t_min ≥ 0`, a direction not zero). `None` otherwise, for the caller to trace the ray
    /// otherwise. Every ray from the apex that meets a ball has its cell among the ball's
    /// ([`ApexBuffer::cells_of_ball`]).
    #[must_use]
    #[inline]
    pub fn cell_from_apex(&self, ray: &Ray) -> Option<u32> {
        if ray.origin != self.apex || !(ray.t_min >= 0.0) {
            return None;
        }
        self.cell(ray.direction).map(|(cell, _)| cell)
    }

    /// The closest static hit of `ray`, a ray from the apex whose cell is `cell`
    /// ([`ApexBuffer::cell_from_apex`]).
    #[must_use]
    #[inline]
    pub fn intersect_in_cell(&self, ray: &Ray, cell: u32) -> Option<Hit> {
        let entries = self.entries_of(cell);
        let axis = cell as usize / (self.resolution * self.resolution) / 2;
        let z = ray.direction[axis].abs();
        let watertight = WatertightRay::new(ray.direction);
        let mut best: Option<Hit> = None;
        for entry in entries {
            // Every point of the primitive is at least `near` from the apex along the face
            // axis, so at t ≥ near / z (with room for the tests' rounding).
            if best.is_some_and(|b| entry.near > b.t * z * (1.0 + 1e-4)) {
                break;
            }
            let index = entry.occluder as usize;
            let found = match self.occluders[index] {
                Occluder::Triangle { corners: [a, b, c], .. } => triangle::intersect_watertight_prepared(ray, &watertight, a, b, c),
                Occluder::Sphere { center, radius } => sphere::intersect(ray, center, radius).map(|t| (t, 0.0, 0.0)),
            };
            if let Some((t, u, v)) = found {
                let primitive = self.ids[index];
                if best.is_none_or(|b| t < b.t || (t == b.t && primitive < b.primitive)) {
                    best = Some(Hit { t, primitive, u, v });
                }
            }
        }
        best
    }

    /// The closest static hit of `ray`, a ray from the apex: `None` when the ray is not one
    /// ([`ApexBuffer::cell_from_apex`]), for the caller to trace it otherwise.
    #[must_use]
    #[inline]
    pub fn intersect_from_apex(&self, ray: &Ray) -> Option<Option<Hit>> {
        self.cell_from_apex(ray).map(|cell| self.intersect_in_cell(ray, cell))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::list::ListAccelerator;
    use crate::accel::Accelerator;
    use crate::geometry::{Mesh, Object, Sphere};
    use crate::math::{spawn_ray_to, RigidTransform};

    /// A small deterministic generator (xorshift).
    struct Random(u64);

    impl Random {
        fn next(&mut self) -> f32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 40) as f32 / (1u64 << 24) as f32
        }

        fn point(&mut self, scale: f32) -> Vec3 {
            Vec3::new(self.next() - 0.5, self.next() - 0.5, self.next() - 0.5) * 2.0 * scale
        }
    }

    /// Random triangles (some large, some tiny, some through or next to the light) and
    /// spheres around a light at `light`, at scale `scale`.
    fn scene(random: &mut Random, light: Vec3, scale: f32) -> Geometry {
        let mut mesh = Mesh::default();
        for i in 0..120 {
            let size = [0.02, 0.1, 0.4][i % 3] * scale;
            let centre = if i % 10 == 0 { light + random.point(0.01 * scale) } else { light + random.point(scale) };
            for _ in 0..3 {
                mesh.positions.push(centre + random.point(size));
            }
            let n = mesh.positions.len() as u32;
            mesh.triangles.push([n - 3, n - 2, n - 1]);
        }
        let object = |shape| Object { shape, material: 0, object_from_world: RigidTransform::IDENTITY, motion: None };
        let mut objects = vec![object(Shape::Mesh(mesh))];
        for _ in 0..20 {
            objects.push(object(Shape::Sphere(Sphere {
                center: light + random.point(scale),
                radius: 0.05 * scale,
                world_from_object: RigidTransform::IDENTITY,
            })));
        }
        Geometry { objects, time_range: (0.0, 0.0) }
    }

    /// Against the brute-force backend, over shadow rays from random surface points (of the
    /// scene's triangles, as the integrator spawns them) and free points, at scales from 1e-3
    /// to 1e3 and far from the origin: the same answers, except where the light buffer refuses
    /// a hit on a triangle whose plane the ray's segment does not cross.
    #[test]
    fn agrees_with_brute_force() {
        let mut random = Random(0x9e37_79b9_7f4a_7c15);
        let (mut rays, mut blocked, mut refused) = (0, 0, 0);
        for (scale, offset) in [(1.0, Vec3::ZERO), (1e-3, Vec3::ZERO), (1e3, Vec3::ZERO), (1.0, Vec3::splat(1e4))] {
            let light = offset + random.point(scale);
            let geometry = scene(&mut random, light, scale);
            let buffer = ApexBuffer::new(&geometry, light, [32, 1, 7, 128][(scale.log10() as i32 + 3) as usize % 4]);
            let list = ListAccelerator::new(&geometry);
            let Shape::Mesh(mesh) = &geometry.objects[0].shape else { unreachable!() };
            for i in 0..4000 {
                let ray = if i % 2 == 0 {
                    let [a, b, c] = mesh.corners((random.next() * 119.0) as u32);
                    let (u, v) = (random.next(), random.next());
                    let (u, v) = if u + v > 1.0 { (1.0 - u, 1.0 - v) } else { (u, v) };
                    let p = a + (b - a) * u + (c - a) * v;
                    let n = (b - a).cross(c - a).normalize_or_zero();
                    spawn_ray_to(p, n, p.abs().max_element().max(scale), light, 0.0)
                } else {
                    spawn_ray_to(light + random.point(2.0 * scale), Vec3::Y, 0.0, light, 0.0)
                };
                let answer = buffer.occluded_toward_apex(&ray).expect("a shadow ray toward the light");
                let expected = list.occluded(&ray);
                rays += 1;
                blocked += usize::from(expected);
                if answer != expected {
                    assert!(expected && !answer, "the apex buffer found an occluder the list did not: {ray:?}");
                    let refusable = (0..mesh.triangles.len() as u32).any(|t| {
                        let [a, b, c] = mesh.corners(t);
                        Plane::of_triangle([a, b, c]).misses(&ray) && triangle::intersect_watertight(&ray, a, b, c).is_some()
                    });
                    assert!(refusable, "a hit missed that is not a refused rounding hit: {ray:?}");
                    refused += 1;
                }
            }
        }
        assert!(blocked > rays / 10 && blocked < rays * 9 / 10, "{blocked} of {rays} blocked: the test scenes test little");
        assert!(refused < rays / 100, "{refused} of {rays} refused");
    }

    /// Rays from the apex, at the scales above and after the apex moved: the brute-force
    /// backend's closest hits exactly (same primitive, `t` and barycentrics).
    #[test]
    fn rays_from_the_apex_agree_with_brute_force() {
        let mut random = Random(0x2545_f491_4f6c_dd1d);
        let (mut rays, mut hits) = (0, 0);
        for (scale, offset) in [(1.0, Vec3::ZERO), (1e-3, Vec3::ZERO), (1e3, Vec3::ZERO), (1.0, Vec3::splat(1e4))] {
            let centre = offset + random.point(scale);
            let geometry = scene(&mut random, centre, scale);
            let list = ListAccelerator::new(&geometry);
            let mut buffer = ApexBuffer::new(&geometry, centre, [32, 1, 7, 128][(scale.log10() as i32 + 3) as usize % 4]);
            for apex in [centre, centre + random.point(scale), centre + random.point(0.01 * scale)] {
                buffer.move_apex(apex);
                for _ in 0..3000 {
                    let ray = Ray::new(apex, random.point(1.0));
                    let answer = buffer.intersect_from_apex(&ray).expect("a ray from the apex");
                    assert_eq!(answer, list.intersect(&ray), "{ray:?}");
                    rays += 1;
                    hits += usize::from(answer.is_some());
                }
                let elsewhere = Ray::new(apex + Vec3::X * scale, Vec3::Y);
                assert_eq!(buffer.intersect_from_apex(&elsewhere), None, "a ray from another point");
            }
        }
        assert!(hits > rays / 10 && hits < rays * 9 / 10, "{hits} of {rays} hit: the test scenes test little");
    }

    /// Every shadow ray toward the apex and every ray from it that meets a ball has its cell
    /// among the ball's cells, for balls near and far, large and tiny, and around the apex.
    #[test]
    fn a_ball_meets_only_rays_of_its_cells() {
        let mut random = Random(0x6a09_e667_f3bc_c908);
        let empty = Geometry { objects: Vec::new(), time_range: (0.0, 0.0) };
        let mut cells = Vec::new();
        let mut met = 0;
        for resolution in [1, 5, 32, 96] {
            let apex = random.point(10.0);
            let buffer = ApexBuffer::new(&empty, apex, resolution);
            for ball in 0..60 {
                let radius = [0.001, 0.1, 1.0, 5.0][ball % 4];
                let center = apex + random.point([0.5, 3.0, 30.0][ball % 3]);
                buffer.cells_of_ball(center, radius, &mut cells);
                for _ in 0..200 {
                    let target = center + random.point(1.0).normalize_or_zero() * radius * random.next();
                    let origin = apex + (target - apex) * (1.0 + 4.0 * random.next());
                    let ray = spawn_ray_to(origin, Vec3::Y, 0.0, apex, 0.0);
                    if sphere::intersect(&ray, center, radius).is_some() {
                        met += 1;
                        let cell = buffer.cell_toward_apex(&ray).expect("a shadow ray toward the apex");
                        assert!(cells.contains(&cell), "ball {center} r {radius}, apex {apex}, {resolution} cells: {ray:?}");
                    }
                    let from = Ray::new(apex, target - apex);
                    if sphere::intersect(&from, center, radius).is_some() {
                        met += 1;
                        let cell = buffer.cell_from_apex(&from).expect("a ray from the apex");
                        assert!(cells.contains(&cell), "ball {center} r {radius}, apex {apex}, {resolution} cells: {from:?}");
                    }
                }
            }
        }
        assert!(met > 20_000, "only {met} rays met a ball");
    }

    /// Rays that are not shadow rays toward the light are left to the caller.
    #[test]
    fn other_rays_are_not_answered() {
        let geometry = Geometry { objects: Vec::new(), time_range: (0.0, 0.0) };
        let light = Vec3::new(1.0, 2.0, 3.0);
        let buffer = ApexBuffer::new(&geometry, light, 8);
        let toward = spawn_ray_to(Vec3::ZERO, Vec3::Y, 1.0, light, 0.0);
        assert_eq!(buffer.occluded_toward_apex(&toward), Some(false));
        assert_eq!(buffer.occluded_toward_apex(&Ray { t_max: 1.0, ..toward }), None, "a segment that reaches the light");
        assert_eq!(buffer.occluded_toward_apex(&Ray { direction: toward.direction * 2.0, ..toward }), None, "past the light");
        assert_eq!(buffer.occluded_toward_apex(&spawn_ray_to(Vec3::ZERO, Vec3::Y, 1.0, light + Vec3::X, 0.0)), None, "another point");
        assert_eq!(
            buffer.occluded_toward_apex(&Ray { origin: light, direction: Vec3::ZERO, t_min: 0.0, t_max: MAXIMUM_T, time: 0.0 }),
            None
        );
    }
}
