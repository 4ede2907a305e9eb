//! Triangle clipping: the box of the part of a primitive inside a cell (Sutherland–Hodgman
//! for triangles, box intersection otherwise), and the two parts of a primitive that
//! straddles a split plane (perfect splits).

use glam::{Vec3, Vec3A};

use super::{BuildPrimitive, Plane};
use crate::math::Aabb;

/// Bounds of `corners`' triangle clipped to `cell` (see [`BuildPrimitive::clipped_bounds`]).
pub(in crate::accel::kdtree) fn clip_triangle_bounds(corners: &[Vec3; 3], cell: &Aabb) -> Option<Aabb> {
    let own = Aabb::from_points(*corners);
    let limit = own.intersection(*cell);
    if limit.is_empty() {
        return None;
    }
    // Entirely inside the cell: the exact box.
    if own.min.cmpge(cell.min).all() && own.max.cmple(cell.max).all() {
        return Some(own);
    }
    // Sutherland–Hodgman, one cell plane at a time, between two buffers. Each edge runs from
    // `polygon[i]` to the next vertex, so every clip point is computed the same way whichever
    // buffer holds the polygon. Points in SIMD vectors: a clip point's three coordinates are
    // computed together by the same operations as one by one.
    let mut buffers = [[Vec3A::ZERO; 9]; 2];
    for (slot, &c) in buffers[0].iter_mut().zip(corners) {
        *slot = Vec3A::from(c);
    }
    let mut count = 3;
    let mut current = 0;
    let (own_min, own_max) = (own.min.to_array(), own.max.to_array());
    let (cell_min, cell_max) = (cell.min.to_array(), cell.max.to_array());
    for axis in 0..3 {
        for upper in [false, true] {
            // A plane the triangle does not reach out of cuts nothing off.
            if (upper && own_max[axis] <= cell_max[axis]) || (!upper && own_min[axis] >= cell_min[axis]) {
                continue;
            }
            let plane = if upper { cell_max[axis] } else { cell_min[axis] };
            let inside = |x: f32| if upper { x <= plane } else { x >= plane };
            let [from, to] = &mut buffers;
            let (polygon, out_polygon) = if current == 0 { (&*from, to) } else { (&*to, from) };
            let mut out = 0;
            let mut a = polygon[0];
            let mut a_x = a[axis];
            let mut ia = inside(a_x);
            for i in 0..count {
                let b = if i + 1 < count { polygon[i + 1] } else { polygon[0] };
                let b_x = b[axis];
                let ib = inside(b_x);
                if ia {
                    out_polygon[out] = a;
                    out += 1;
                }
                if ia != ib {
                    let s = (plane - a_x) / (b_x - a_x);
                    let mut p = a + s * (b - a);
                    p[axis] = plane;
                    out_polygon[out] = p;
                    out += 1;
                }
                (a, a_x, ia) = (b, b_x, ib);
            }
            count = out;
            current = 1 - current;
            if count == 0 {
                return None;
            }
        }
    }
    polygon_bounds(&buffers[current][..count], corners, limit)
}

/// The box of a clipped `polygon` (not empty) of the triangle `corners`, widened by a few
/// ulps of the triangle's coordinates where they were interpolated, then kept within
/// `limit` (the cell and the triangle's own box, which keeps exact planar bounds).
fn polygon_bounds(polygon: &[Vec3A], corners: &[Vec3; 3], limit: Aabb) -> Option<Aabb> {
    let (low, high) = polygon.iter().fold((polygon[0], polygon[0]), |(low, high), &p| (low.min(p), high.max(p)));
    let mut bounds = Aabb::new(low.into(), high.into());
    let magnitude = corners[0].abs().max(corners[1].abs()).max(corners[2].abs());
    let margin = magnitude * (8.0 * f32::EPSILON);
    bounds.min -= margin;
    bounds.max += margin;
    let bounds = bounds.intersection(limit);
    (!bounds.is_empty()).then_some(bounds)
}

/// [`clip_triangle_bounds`] of `corners` for both children of `cell` split by `plane`, in
/// one pass over the edges, when the triangle lies inside `cell` and crosses the plane:
/// then each child clips it by the plane alone, and both clips meet the same edges in the
/// same order, so one clip point serves both and the boxes are bit-identical to the two
/// clips'. `None` otherwise.
fn split_triangle_bounds(corners: &[Vec3; 3], cell: &Aabb, plane: &Plane) -> Option<[Option<Aabb>; 2]> {
    let own = Aabb::from_points(*corners);
    let (axis, p) = (plane.axis, plane.position);
    if !(own.min.cmpge(cell.min).all() && own.max.cmple(cell.max).all() && own.min[axis] < p && own.max[axis] > p) {
        return None;
    }
    let mut polygons = [[Vec3A::ZERO; 4]; 2];
    let mut counts = [0; 2];
    let mut a = Vec3A::from(corners[0]);
    for i in 0..3 {
        let b = Vec3A::from(corners[(i + 1) % 3]);
        let (a_x, b_x) = (a[axis], b[axis]);
        // Inside the left child: at or below the plane; the right: at or above.
        let (left_a, left_b, right_a, right_b) = (a_x <= p, b_x <= p, a_x >= p, b_x >= p);
        if left_a {
            polygons[0][counts[0]] = a;
            counts[0] += 1;
        }
        if right_a {
            polygons[1][counts[1]] = a;
            counts[1] += 1;
        }
        if left_a != left_b || right_a != right_b {
            let s = (p - a_x) / (b_x - a_x);
            let mut q = a + s * (b - a);
            q[axis] = p;
            if left_a != left_b {
                polygons[0][counts[0]] = q;
                counts[0] += 1;
            }
            if right_a != right_b {
                polygons[1][counts[1]] = q;
                counts[1] += 1;
            }
        }
        a = b;
    }
    let (left_cell, right_cell) = plane.children(cell);
    Some([(0, left_cell), (1, right_cell)].map(|(side, child)| {
        let limit = own.intersection(child);
        if limit.is_empty() || counts[side] == 0 {
            None
        } else {
            polygon_bounds(&polygons[side][..counts[side]], corners, limit)
        }
    }))
}

/// The parts of a primitive that straddles `plane` inside the two children of `cell`. A
/// straddling primitive crosses the plane, so both parts are non-empty; if rounding lost
/// one, the primitive's box clipped to that cell stands in for it (conservative).
pub(super) fn straddler_parts(primitive: &BuildPrimitive, cell: &Aabb, plane: &Plane) -> [Option<Aabb>; 2] {
    let (left_cell, right_cell) = plane.children(cell);
    let parts = match primitive {
        BuildPrimitive::Triangle(corners) => split_triangle_bounds(corners, cell, plane),
        BuildPrimitive::Box(_) => None,
    }
    .unwrap_or_else(|| [left_cell, right_cell].map(|child| primitive.clipped_bounds(&child)));
    [(parts[0], left_cell), (parts[1], right_cell)].map(|(part, child)| {
        part.or_else(|| {
            let b = primitive.bounds().intersection(child);
            (!b.is_empty()).then_some(b)
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::scenes::TestRng;

    /// The one-pass clip of a triangle inside its cell gives both children the boxes of
    /// two separate clips, bit for bit, including vertices on the plane.
    #[test]
    fn splitting_a_triangle_in_one_pass_matches_two_clips() {
        let mut rng = TestRng::new(0x1234_5678_9abc_def1);
        let cell = Aabb::new(Vec3::new(-1.0, 2.0, -3.0), Vec3::new(1.5, 2.5, 0.0));
        let (mut fast, mut other) = (0, 0);
        for round in 0..20_000 {
            // Corners on a coarse grid in (or, one time in four, around) the cell, so that
            // corners on the plane occur.
            let grow = if round % 4 == 0 { 0.3 } else { 0.0 };
            let corner = |rng: &mut TestRng| {
                let t = Vec3::new(rng.below(9) as f32, rng.below(9) as f32, rng.below(9) as f32) / 8.0;
                cell.min - Vec3::splat(grow) + t * (cell.extent() + Vec3::splat(2.0 * grow))
            };
            let corners = [corner(&mut rng), corner(&mut rng), corner(&mut rng)];
            let axis = rng.below(3);
            let position = cell.min[axis] + cell.extent()[axis] * ((1 + rng.below(7)) as f32 / 8.0);
            let plane = Plane { axis, position, planar_left: true };
            let (left_cell, right_cell) = plane.children(&cell);
            let separate = [clip_triangle_bounds(&corners, &left_cell), clip_triangle_bounds(&corners, &right_cell)];
            match split_triangle_bounds(&corners, &cell, &plane) {
                Some(parts) => {
                    fast += 1;
                    let bits = |b: Option<Aabb>| b.map(|b| (b.min.to_array().map(f32::to_bits), b.max.to_array().map(f32::to_bits)));
                    assert_eq!(parts.map(bits), separate.map(bits), "{corners:?} split at {position} on {axis}");
                }
                None => other += 1,
            }
        }
        assert!(fast > 2_000 && other > 2_000, "{fast} one-pass, {other} not");
    }

    #[test]
    fn clipping_a_triangle_to_a_cell_bounds_only_the_part_inside() {
        let tri = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(4.0, 0.0, 0.0), Vec3::new(0.0, 4.0, 0.0)];
        let cell = Aabb::new(Vec3::new(2.0, -1.0, -1.0), Vec3::new(5.0, 5.0, 1.0));
        let b = clip_triangle_bounds(&tri, &cell).unwrap();
        assert_eq!(b.min.x, 2.0);
        assert_eq!(b.max.x, 4.0);
        assert_eq!(b.min.z, 0.0);
        assert_eq!(b.max.z, 0.0, "planar bounds stay exact");
        assert!(b.max.y >= 2.0 && b.max.y < 2.0001, "{b:?}");
        let away = Aabb::new(Vec3::new(3.0, 3.0, -1.0), Vec3::new(5.0, 5.0, 1.0));
        assert!(clip_triangle_bounds(&tri, &away).is_none());
    }
}
