//! Shadow bundles ([`Accelerator::occluded_bundle`](crate::accel::Accelerator::occluded_bundle)):
//! the rays of a soft shadow all run from (nearly) one point to one light, so they all lie in
//! the convex hull of a small ball around their origins and the light's ball. One walk down
//! the tree collects the few primitives that may meet that hull; each ray is then tested
//! against those alone, with the exact tests the traversal uses. Most bundles meet no
//! primitive at all; when the hull holds too many (a light seen through a dense mesh) the
//! rays are traced through the tree, eight at a time by its packet walk (each answer the
//! ray's own).
//!
//! The culls by distance are conservative by a relative margin of 1e-4 of the numbers
//! involved, far above the rounding of the exact tests. The cull by a triangle's plane is
//! exact (up to double-precision rounding and the rounding of the rays' end points): a
//! segment that stays on one side of the plane cannot meet the triangle, so the hits a
//! single-precision test reports there (a ray re-hitting, through rounding, the surface it
//! leaves) are refused. Apart from those, the answers are [`KdTree::occluded`]'s, ray for
//! ray (`tests/suite/shadow_bundles.rs`).
//!
//! [`KdTree::occluded`]: crate::accel::Accelerator::occluded

use arrayvec::ArrayVec;
use glam::{DVec3, Vec3};

use super::{KdTree, MovingRayCache, TriangleTest, MAX_DEPTH};
use crate::accel::{BundleShape, Prediction, BUNDLE_RAYS};
use crate::geometry::plane::{Plane, Segment};
use crate::geometry::triangle::{self, WatertightRay};
use crate::math::{Aabb, Ray};

/// Bundles smaller than this are traced without the walk: it would cost more than it saves.
const MINIMUM_RAYS: usize = 4;
/// At most this many candidate primitives; a bundle that meets more is traced without them.
const MAXIMUM_CANDIDATES: usize = 12;
/// At most this many rejected primitives remembered by the walk, so as not to test them again
/// in the next leaf that holds them.
const MAXIMUM_REJECTED: usize = 16;
/// At most this many nodes visited by the walk before giving up on the bundle.
const MAXIMUM_NODES: usize = 96;
/// Relative margin of the culls by distance.
const MARGIN: f64 = 1e-4;
/// Relative margin of the cull by a triangle's plane (see [`Hull::triangle_plane`]): the
/// rounding of a ray's end point (`origin + t·direction` with `direction` rounded), a few
/// units of single-precision rounding of the coordinates.
const ENDPOINT_MARGIN: f64 = 1e-6;

/// The convex hull of the balls (`a`, `radius_a`) and (`b`, `radius_b`), in double precision:
/// the union of the balls whose centres and radii interpolate linearly between the two.
struct Hull {
    a: DVec3,
    radius_a: f64,
    /// Unit vector from `a` to `b`.
    axis: DVec3,
    /// `1 / axis`, componentwise (infinite where `axis` is 0; not used there).
    inverse_axis: DVec3,
    length: f64,
    /// (radius_b − radius_a) / length, in (−1, 1).
    slope: f64,
    /// `1 / √(1 − slope²)`.
    secant: f64,
    /// The far ball as the hull interpolates it: `a + axis·length` and `radius_a + slope·length`.
    b: DVec3,
    radius_b: f64,
    /// Absolute margin of the culls by distance.
    margin: f64,
    /// Absolute margin of the cull by a plane.
    endpoint_margin: f64,
    /// The box of both balls, which holds the hull: a ball farther from it than the margin
    /// is farther from the hull too, found without a square root.
    box_min: DVec3,
    box_max: DVec3,
    /// `box_min − margin` and `box_max + margin`: the box culls' bounds.
    reach_min: DVec3,
    reach_max: DVec3,
    /// The hull's largest radius plus the margin: how far [`Hull::axis_interval`] widens a box.
    axis_widening: f64,
}

impl Hull {
    /// The hull, or `None` when one ball is not clearly outside the other (a surface point
    /// inside or against the light: no narrow hull to exploit).
    fn new(a: Vec3, radius_a: f32, b: Vec3, radius_b: f32) -> Option<Self> {
        let (a, b) = (a.as_dvec3(), b.as_dvec3());
        let (radius_a, radius_b) = (f64::from(radius_a), f64::from(radius_b));
        let length = (b - a).length();
        let slope = (radius_b - radius_a) / length;
        if !(length.is_finite() && slope.abs() < 0.999) {
            return None;
        }
        let scale = a.abs().max_element().max(b.abs().max_element()) + length + radius_a + radius_b;
        let margin = MARGIN * scale;
        let box_min = (a - DVec3::splat(radius_a)).min(b - DVec3::splat(radius_b));
        let box_max = (a + DVec3::splat(radius_a)).max(b + DVec3::splat(radius_b));
        Some(Self {
            a,
            radius_a,
            axis: (b - a) / length,
            inverse_axis: DVec3::ONE / ((b - a) / length),
            length,
            slope,
            secant: 1.0 / (1.0 - slope * slope).sqrt(),
            b: a + (b - a) / length * length,
            radius_b: radius_a + slope * length,
            margin,
            endpoint_margin: ENDPOINT_MARGIN * scale,
            box_min,
            box_max,
            reach_min: box_min - DVec3::splat(margin),
            reach_max: box_max + DVec3::splat(margin),
            axis_widening: radius_a.max(radius_a + slope * length) + margin,
        })
    }

    /// Whether the ball (`center`, `radius`) may come within the margin of the hull.
    ///
    /// The distance from `center` to the interpolated ball at `x` along the axis,
    /// `f(x) = √(h² + (x − s)²) − radius_a − slope·x` (with `s`, `h` the axial and radial
    /// coordinates of `center`), is convex; its minimum over [0, length] is at the clamped
    /// stationary point `x = s + slope·h / √(1 − slope²)`.
    fn may_touch_ball(&self, center: DVec3, radius: f64) -> bool {
        let reach = radius + self.margin * (1.0 + radius / self.length);
        // First the box of the hull: the distance to it is at most the distance to the hull.
        let outside = (self.box_min - center).max(center - self.box_max).max(DVec3::ZERO);
        if outside.length_squared() > reach * reach {
            return false;
        }
        let v = center - self.a;
        let s = v.dot(self.axis);
        let h = (v.length_squared() - s * s).max(0.0).sqrt();
        let x = (s + self.slope * h * self.secant).clamp(0.0, self.length);
        // √(h² + (x − s)²) − radius_a − slope·x ≤ reach, squared (the interpolated radius
        // plus the reach is positive: the hull's radii are not negative).
        let within = reach + self.radius_a + self.slope * x;
        h * h + (x - s) * (x - s) <= within * within
    }

    /// Whether the triangle may meet the hull: its bounding ball comes within the margin of
    /// the hull, and the hull is not wholly on one side of its plane (a convex hull of two
    /// balls is on one side exactly when both balls are). The plane test is exact up to the
    /// double-precision rounding of the plane and the rounding of the rays' directions (a
    /// relative [`ENDPOINT_MARGIN`]): a segment that does not cross the plane cannot meet the
    /// triangle, whatever a single-precision test computes for it (the hits it reports there
    /// are its own rounding, such as a ray re-hitting the surface it leaves). Returns the
    /// plane when the triangle stays a candidate.
    fn triangle_plane(&self, corners: [Vec3; 3]) -> Option<Plane> {
        let [a, b, c] = corners.map(|p| p.as_dvec3());
        let centroid = (a + b + c) / 3.0;
        // One square root: √ is monotonic and correctly rounded, so √max = max √ exactly.
        let radius = (a - centroid).length_squared().max((b - centroid).length_squared()).max((c - centroid).length_squared()).sqrt();
        if !self.may_touch_ball(centroid, radius) {
            return None;
        }
        let plane = Plane::of_triangle(corners);
        if plane == Plane::NONE {
            return Some(Plane::NONE);
        }
        let (b_center, radius_b) = (self.b, self.radius_b);
        let (da, db) = (plane.distance(self.a), plane.distance(b_center));
        let margin = self.endpoint_margin;
        let above = da - self.radius_a > margin && db - radius_b > margin;
        let below = da + self.radius_a < -margin && db + radius_b < -margin;
        if above || below || self.leaves_plane(&plane, da, db - radius_b, db + radius_b) {
            return None;
        }
        Some(plane)
    }

    /// Whether every ray of a bundle from the single origin `a` (`radius_a` 0) is refused by
    /// [`Plane::misses_segment`] for `plane`, which `a` lies on or just off (a bundle leaving
    /// the triangle it starts on): `a` is farther from the plane than that test's rounding, and
    /// the light's ball, whose near and far distances are `near` and `far`, is on the same
    /// side by more than the rounding plus the margin of a ray's end point. Then each ray's
    /// segment starts at `a` and ends at 0.9999 of the way to a target in the ball, on the
    /// same side: the triangle need not be a candidate.
    fn leaves_plane(&self, plane: &Plane, da: f64, near: f64, far: f64) -> bool {
        if self.radius_a != 0.0 {
            return false;
        }
        let (b, radius_b) = (self.b, self.radius_b);
        // At least `misses_segment`'s rounding: its scale is a segment's largest start and end
        // coordinates, the end within the ball (and the end-point margin) of `b`.
        let rounding = 2e-9 * (plane.offset.abs() + self.a.abs().max_element() + b.abs().max_element() + radius_b + self.endpoint_margin);
        // A ray's end is at t = 1 − 1e-4 (in single precision) of its way to the target.
        let reach = 0.999;
        (da > rounding && reach * near - self.endpoint_margin > rounding)
            || (da < -rounding && reach * far + self.endpoint_margin < -rounding)
    }

    /// Whether the sphere (`center`, `radius`) lies wholly on the far side of a plane from a
    /// bundle from the single origin `a` (`radius_a` 0) outside it: the plane at `radius` from
    /// `center` facing `a`, with the light's ball beyond it by more than both margins. Every
    /// ray's segment (from `a` to 0.9999 of the way to a target in the ball) then stays beyond
    /// the plane and cannot meet the sphere: a bundle leaving a sphere toward a light above its
    /// horizon there has no need of that sphere.
    fn leaves_sphere(&self, center: DVec3, radius: f64) -> bool {
        if self.radius_a != 0.0 {
            return false;
        }
        let outward = self.a - center;
        let distance = outward.length();
        if !(distance > radius) {
            return false;
        }
        (outward / distance).dot(self.b - center) - self.radius_b - radius > self.margin + self.endpoint_margin
    }

    /// Whether the box may come within the margin of the hull: it overlaps the hull's box
    /// widened by the margin (comparisons only; the hull lies in its box, so a box apart from
    /// it by more than the margin is apart from the hull), the hull's axis meets it widened by
    /// the hull's radius ([`Hull::axis_interval`]), and its bounding ball comes within the
    /// margin of the hull.
    fn may_touch_box(&self, cell: &Aabb) -> bool {
        self.box_intervals(cell).is_some()
    }

    /// [`Hull::may_touch_box`], with the box's [`CellIntervals`] when it may touch.
    fn box_intervals(&self, cell: &Aabb) -> Option<CellIntervals> {
        let (min, max) = (cell.min.as_dvec3(), cell.max.as_dvec3());
        if min.cmpgt(self.reach_max).any() || max.cmplt(self.reach_min).any() {
            return None;
        }
        let widened = self.axis_interval(min, max, self.axis_widening)?;
        let inside = self.axis_interval(min, max, 0.0);
        self.ball_test(cell, inside).then_some(CellIntervals { widened, inside })
    }

    /// [`Hull::box_intervals`] for `child`, a cell split from one with the intervals `parent`
    /// along `axis` (its other bounds are the parent's): only `axis` is tested again. The
    /// answer is [`Hull::box_intervals`]'s and the intervals are its intervals, bit for bit:
    /// the parent passed the other axes' box culls with the same bounds, and a slab's
    /// parametric interval shrinks with the slab (each end point's `(x − o)·(1/d)` is
    /// monotonic in `x` under rounding), so the parent's interval clipped by the child's slab
    /// on `axis` is the child's.
    fn child_intervals(&self, child: &Aabb, axis: usize, parent: CellIntervals) -> Option<CellIntervals> {
        let (low, high) = (f64::from(child.min[axis]), f64::from(child.max[axis]));
        if low > self.reach_max[axis] || high < self.reach_min[axis] {
            return None;
        }
        let widened = self.slab(axis, low, high, self.axis_widening, parent.widened)?;
        let inside = parent.inside.and_then(|interval| self.slab(axis, low, high, 0.0, interval));
        self.ball_test(child, inside).then_some(CellIntervals { widened, inside })
    }

    /// The bounding-ball cull of `cell`, given whether the hull's axis meets the cell itself
    /// (`inside`). A cell that holds a point of the axis holds a point of the hull, so its
    /// bounding ball meets the hull and [`Hull::may_touch_ball`] keeps it: its computed
    /// distance is within rounding of the exact one, far inside the margin (at least 1e-4 of
    /// the hull's scale and of the ball's radius; the rounding is about 1e-16 of those), and
    /// an axis point found in the cell by rounding is as far inside it. So that test is only
    /// made for the other cells, with the same answers (a debug assertion checks it).
    fn ball_test(&self, cell: &Aabb, inside: Option<(f64, f64)>) -> bool {
        let (min, max) = (cell.min.as_dvec3(), cell.max.as_dvec3());
        let ball = || self.may_touch_ball((min + max) * 0.5, (max - min).length() * 0.5);
        if inside.is_some() {
            debug_assert!(ball(), "{cell:?} holds a point of the axis but its ball is culled");
            return true;
        }
        ball()
    }

    /// The interval (within [0, `length`]) where the hull's axis is inside the box (`min`,
    /// `max`) widened on every side by `widening`, or `None` when it misses (a slab test;
    /// comparisons and products only). Widened by the hull's largest radius and the margin:
    /// the hull lies within that radius of its axis, so when the axis misses the widened box
    /// (every axis point is farther from the box than the radius in some coordinate) the hull
    /// is apart from the box by more than the margin. Tight for the long cells whose bounding
    /// ball is loose.
    fn axis_interval(&self, min: DVec3, max: DVec3, widening: f64) -> Option<(f64, f64)> {
        (0..3).try_fold((0.0f64, self.length), |interval, axis| self.slab(axis, min[axis], max[axis], widening, interval))
    }

    /// `interval` clipped to the axis' slab between `low` and `high` along `axis`, widened by
    /// `widening`, or `None` when nothing is left.
    #[inline]
    fn slab(&self, axis: usize, low: f64, high: f64, widening: f64, (t0, t1): (f64, f64)) -> Option<(f64, f64)> {
        let (low, high) = (low - widening, high + widening);
        let (origin, direction) = (self.a[axis], self.axis[axis]);
        if direction == 0.0 {
            return (!(origin < low || origin > high)).then_some((t0, t1));
        }
        let inverse = self.inverse_axis[axis];
        let (near, far) = ((low - origin) * inverse, (high - origin) * inverse);
        let (near, far) = if near <= far { (near, far) } else { (far, near) };
        let (t0, t1) = (t0.max(near), t1.min(far));
        (t0 <= t1).then_some((t0, t1))
    }
}

/// What the walk keeps of a cell that may touch the hull: the interval of the hull's axis in
/// the cell widened by the hull's radius and the margin ([`Hull::axis_interval`]), and in the
/// cell itself (`None`: the axis misses it).
#[derive(Clone, Copy)]
struct CellIntervals {
    widened: (f64, f64),
    inside: Option<(f64, f64)>,
}

impl KdTree {
    /// The slots of the primitives that may touch `hull`, or `None` when there are more than
    /// [`MAXIMUM_CANDIDATES`] or the walk visits more than [`MAXIMUM_NODES`] nodes.
    fn bundle_candidates(&self, hull: &Hull) -> Option<ArrayVec<(u32, Plane), MAXIMUM_CANDIDATES>> {
        let mut candidates = ArrayVec::new();
        let Some(root) = hull.box_intervals(&self.bounds).filter(|_| !self.nodes.is_empty()) else {
            return Some(candidates);
        };
        let mut stack: ArrayVec<(u32, Aabb, CellIntervals), { MAX_DEPTH + 4 }> = ArrayVec::new();
        stack.push((0, self.bounds, root));
        let mut visited = 0usize;
        let triangle_count = self.corners.len();
        let mut rejected: ArrayVec<u32, MAXIMUM_REJECTED> = ArrayVec::new();
        while let Some((index, cell, intervals)) = stack.pop() {
            visited += 1;
            if visited > MAXIMUM_NODES {
                return None;
            }
            let node = self.nodes[index as usize];
            if !node.is_leaf() {
                let (axis, split) = (node.axis(), node.split());
                let (mut below, mut above) = (cell, cell);
                below.max[axis] = split;
                above.min[axis] = split;
                for (child, child_cell) in [(node.right_child(), above), (index as usize + 1, below)] {
                    if let Some(child_intervals) = hull.child_intervals(&child_cell, axis, intervals) {
                        stack.push((child as u32, child_cell, child_intervals));
                    }
                }
                continue;
            }
            let offset = node.primitive_offset();
            for &slot in &self.references[offset..offset + node.primitive_count()] {
                if candidates.iter().any(|&(c, _)| c == slot) || rejected.contains(&slot) {
                    continue;
                }
                let s = slot as usize;
                let candidate = if s < triangle_count {
                    hull.triangle_plane(self.corners[s])
                } else if s - triangle_count < self.spheres.len() {
                    let (center, radius) = self.spheres[s - triangle_count];
                    let (center, radius) = (center.as_dvec3(), f64::from(radius));
                    (hull.may_touch_ball(center, radius) && !hull.leaves_sphere(center, radius)).then_some(Plane::NONE)
                } else {
                    // A moving primitive: its box over the shutter interval.
                    let (_, _, bounds) = self.moving[s - triangle_count - self.spheres.len()];
                    hull.may_touch_box(&bounds).then_some(Plane::NONE)
                };
                match candidate {
                    Some(plane) => {
                        if candidates.try_push((slot, plane)).is_err() {
                            return None;
                        }
                    }
                    // A primitive in many leaves (a floor under the bundle) is tested once;
                    // past the list's capacity a rejected one may be tested again.
                    None => {
                        let _ = rejected.try_push(slot);
                    }
                }
            }
        }
        Some(candidates)
    }

    /// Whether one of the primitives in `candidates` blocks `ray`, by the tests of
    /// [`KdTree::search`]; a triangle whose plane the ray's segment does not cross is not
    /// tested (see [`Hull::triangle_plane`]).
    fn occluded_among(&self, ray: &Ray, candidates: &[(u32, Plane)]) -> bool {
        if !(ray.t_min < ray.t_max) {
            return false;
        }
        let watertight = WatertightRay::new(ray.direction);
        let segment = Segment::of_ray(ray);
        let mut moving_cache = MovingRayCache::EMPTY;
        candidates.iter().any(|&(slot, plane)| {
            let s = slot as usize;
            if s < self.corners.len() {
                if plane.misses_segment(&segment) {
                    return false;
                }
                match self.options.triangle_test {
                    TriangleTest::Watertight => {
                        let [a, b, c] = self.corners[s];
                        triangle::intersect_watertight_prepared(ray, &watertight, a, b, c).is_some()
                    }
                    TriangleTest::Projection => triangle::intersect_projection(ray, &self.projection[s]).is_some(),
                }
            } else {
                self.intersect_other(s, ray, &mut moving_cache).0.is_some()
            }
        })
    }

    /// The candidates of the hull of `rays` (their origins' ball and `light`), or `None` when
    /// the bundle is to be traced without the walk: fewer than [`MINIMUM_RAYS`] rays, no narrow
    /// hull, or too many candidates or nodes.
    fn candidates_of(&self, rays: &[Ray], light: (Vec3, f32)) -> Option<ArrayVec<(u32, Plane), MAXIMUM_CANDIDATES>> {
        if rays.len() < MINIMUM_RAYS {
            return None;
        }
        self.candidates_of_shape(&shape_of(rays, light))
    }

    /// [`KdTree::candidates_of`] for the rays `shape` describes, before they are made.
    fn candidates_of_shape(&self, shape: &BundleShape) -> Option<ArrayVec<(u32, Plane), MAXIMUM_CANDIDATES>> {
        if shape.rays < MINIMUM_RAYS {
            return None;
        }
        Hull::new(shape.origin, shape.spread, shape.light.0, shape.light.1).and_then(|hull| self.bundle_candidates(&hull))
    }

    /// Whether each ray of `rays` is occluded, into `occluded`: among `candidates` when the
    /// bundle has them, else by [`KdTree::occluded_packet`] (the rays walk the tree together,
    /// eight at a time; each answer is [`KdTree::occluded`]'s).
    ///
    /// [`KdTree::occluded_packet`]: crate::accel::Accelerator::occluded_packet
    /// [`KdTree::occluded`]: crate::accel::Accelerator::occluded
    #[inline]
    fn bundle_answers(&self, rays: &[Ray], candidates: Option<&[(u32, Plane)]>, occluded: &mut [bool]) {
        match candidates {
            Some(candidates) => {
                for (ray, out) in rays.iter().zip(&mut occluded[..rays.len()]) {
                    *out = !candidates.is_empty() && self.occluded_among(ray, candidates);
                }
            }
            None => crate::accel::Accelerator::occluded_packet(self, rays, occluded),
        }
    }

    /// [`Accelerator::occluded_bundle`](crate::accel::Accelerator::occluded_bundle) for the
    /// kd-tree: see the module documentation.
    pub(super) fn occluded_bundle_impl(&self, rays: &[Ray], light: (Vec3, f32), occluded: &mut [bool]) {
        let candidates = self.candidates_of(rays, light);
        self.bundle_answers(rays, candidates.as_deref(), occluded);
    }

    /// [`Accelerator::occluded_bundle_predicted`](crate::accel::Accelerator::occluded_bundle_predicted)
    /// for the kd-tree: one walk finds the candidates of the whole bundle's hull; the probes
    /// are tested against them, and the other rays against the same candidates only when the
    /// probes disagree. Each answer is [`KdTree::occluded_bundle_impl`]'s for the whole bundle.
    pub(super) fn occluded_bundle_predicted_impl(
        &self,
        rays: &[Ray],
        probes: usize,
        light: (Vec3, f32),
        occluded: &mut [bool],
    ) -> Prediction {
        let candidates = self.candidates_of(rays, light);
        self.predicted_among(rays, probes, candidates.as_deref(), occluded)
    }

    /// [`Accelerator::occluded_bundle_deferred`](crate::accel::Accelerator::occluded_bundle_deferred)
    /// for the kd-tree: the walk of the hull `shape` describes comes first, and when it finds
    /// no primitive the rays are not made; otherwise
    /// [`KdTree::occluded_bundle_predicted_impl`] with the candidates found.
    pub(super) fn occluded_bundle_deferred_impl(
        &self,
        shape: BundleShape,
        probes: usize,
        make_rays: &mut dyn FnMut(&mut ArrayVec<Ray, BUNDLE_RAYS>),
        occluded: &mut [bool],
    ) -> Option<Prediction> {
        let candidates = self.candidates_of_shape(&shape);
        if candidates.as_ref().is_some_and(ArrayVec::is_empty) {
            return None;
        }
        let mut rays = ArrayVec::new();
        make_rays(&mut rays);
        debug_assert!(
            rays.len() == shape.rays && (rays.is_empty() || same_bits(&shape_of(&rays, shape.light), &shape)),
            "{shape:?} is not the shape of its rays"
        );
        Some(self.predicted_among(&rays, probes, candidates.as_deref(), occluded))
    }

    /// The probes `rays[..probes]`, then if they disagree the others, among `candidates` (see
    /// [`KdTree::bundle_answers`]).
    fn predicted_among(&self, rays: &[Ray], probes: usize, candidates: Option<&[(u32, Plane)]>, occluded: &mut [bool]) -> Prediction {
        let (probe_rays, others) = rays.split_at(probes);
        let (probe_answers, other_answers) = occluded[..rays.len()].split_at_mut(probes);
        self.bundle_answers(probe_rays, candidates, probe_answers);
        if let Some(agreed) = Prediction::agreement(probe_answers, others.len()) {
            return agreed;
        }
        self.bundle_answers(others, candidates, other_answers);
        Prediction::Traced
    }
}

/// Whether two shapes are the same bits (NaN origins included).
fn same_bits(a: &BundleShape, b: &BundleShape) -> bool {
    let bits = |s: &BundleShape| {
        (s.origin.to_array().map(f32::to_bits), s.spread.to_bits(), s.rays, s.light.0.to_array().map(f32::to_bits), s.light.1.to_bits())
    };
    bits(a) == bits(b)
}

/// The shape of a bundle of at least one ray ([`BundleShape`]).
fn shape_of(rays: &[Ray], light: (Vec3, f32)) -> BundleShape {
    let origin = rays[0].origin;
    let spread = rays.iter().map(|r| (r.origin - origin).length()).fold(0.0f32, f32::max);
    BundleShape { origin, spread, rays: rays.len(), light }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::kdtree::KdTreeOptions;
    use crate::accel::Accelerator;
    use crate::geometry::{Shape, Sphere};
    use crate::math::{RigidTransform, ShadowRayOrigins};
    use crate::sampling::mix64;
    use crate::testkit::scenes;

    /// A bundle leaving the floor, or a sphere, toward a light above that surface's horizon has
    /// no candidate (its own surface is culled by its plane or tangent plane), so
    /// [`Accelerator::occluded_bundle_deferred`] never makes its rays; a bundle under the
    /// sphere, or toward a light below the horizon, keeps its candidates and answers as ray
    /// by ray. At scales 1e-3 to 1e4 and far from the origin, under a near light and a far
    /// one.
    #[test]
    fn bundles_leaving_a_surface_toward_the_open_sky_make_no_rays() {
        for (scale, offset) in [
            (1.0f32, Vec3::ZERO),
            (1e-3, Vec3::ZERO),
            (1e4, Vec3::ZERO),
            (1.0, Vec3::new(3e4, -2e4, 1e4)),
            (100.0, Vec3::new(1e5, -1e5, 5e4)),
        ] {
            let at = |p: Vec3| p * scale + offset;
            let corners =
                [Vec3::new(-50.0, 0.0, -50.0), Vec3::new(-50.0, 0.0, 50.0), Vec3::new(50.0, 0.0, 50.0), Vec3::new(50.0, 0.0, -50.0)];
            let mut geometry = scenes::geometry_from_meshes(vec![scenes::mesh(corners.map(at).to_vec(), vec![[0, 1, 2], [0, 2, 3]])]);
            let (center, radius) = (at(Vec3::new(0.0, 3.0, 0.0)), 3.0 * scale);
            let sphere = Sphere { center, radius, world_from_object: RigidTransform::IDENTITY };
            geometry.objects.push(scenes::object(Shape::Sphere(sphere)));
            let tree = KdTree::build(&geometry, &KdTreeOptions::default());
            let magnitude = (offset.abs().max_element() + 50.0 * scale).max(f32::MIN_POSITIVE);
            // A near light, and a far one (a sun), where the distance culls' margin outgrows
            // the floor's offset origins.
            for light in [(at(Vec3::new(-20.0, 40.0, -15.0)), 4.0 * scale), (at(Vec3::new(-400.0, 1500.0, -300.0)), 60.0 * scale)] {
                // (surface point, geometric normal, whether the walk must find nothing).
                let floor_point = at(Vec3::new(20.0, 0.0, 7.0));
                let top = center + Vec3::new(0.0, radius, 0.0);
                let side = center + Vec3::new(-radius, 0.0, 0.0) * 0.6 + Vec3::new(0.0, 0.0, -radius) * 0.8;
                let under = at(Vec3::new(1.0, 0.0, 1.0));
                let cases = [
                    (floor_point, Vec3::Y, true),
                    (top, Vec3::Y, true),
                    (side, (side - center).normalize(), true),
                    (under, Vec3::Y, false),
                ];
                for (point, normal, open) in cases {
                    let origins = ShadowRayOrigins::new(point, normal, magnitude, 0.0);
                    let mut state = 5u64;
                    let rays: Vec<Ray> = (0..36)
                        .map(|_| {
                            let u = DVec3::new(unit(&mut state), unit(&mut state), unit(&mut state)) * 2.0 - DVec3::ONE;
                            origins.ray_to(light.0 + (u.normalize_or_zero() * f64::from(light.1) * 0.99).as_vec3())
                        })
                        .collect();
                    let shape = shape_of(&rays, light);
                    let mut made = false;
                    let mut make_rays = |out: &mut ArrayVec<Ray, BUNDLE_RAYS>| {
                        made = true;
                        out.extend(rays.iter().copied());
                    };
                    let mut occluded = [false; BUNDLE_RAYS];
                    let answer = tree.occluded_bundle_deferred(shape, rays.len(), &mut make_rays, &mut occluded);
                    let one_by_one: Vec<bool> = rays.iter().map(|ray| tree.occluded(ray)).collect();
                    let case = format!("scale {scale}, offset {offset}, light {light:?}, point {point}");
                    if open {
                        assert_eq!(answer, None, "{case}: the walk found candidates");
                        assert!(!made, "{case}");
                        assert!(one_by_one.iter().all(|&o| !o), "{case}: a ray is occluded");
                    } else {
                        assert_eq!(answer, Some(Prediction::Traced), "{case}");
                        assert_eq!(&occluded[..rays.len()], &one_by_one[..], "{case}");
                        assert!(one_by_one.iter().any(|&o| o), "{case}: the sphere shadows no ray");
                    }
                }
            }
        }
    }

    /// The scale (1e-3, 1 or 1e3 by `case`) and a random hull at that scale: its ends within
    /// 10 scales of the origin, every fourth along the z axis (two direction components exactly
    /// zero), the near radius up to `near_radius` scales and the far one up to 3.
    fn random_hull(case: usize, near_radius: f64, state: &mut u64) -> (f64, Option<Hull>) {
        let scale = [1e-3, 1.0, 1e3][case % 3];
        let random_point = |s: &mut u64| DVec3::new(unit(s) - 0.5, unit(s) - 0.5, unit(s) - 0.5) * 20.0 * scale;
        let a = random_point(state);
        let mut b = random_point(state);
        if case % 4 == 0 {
            b = DVec3::new(a.x, a.y, b.z);
        }
        let (radius_a, radius_b) = (unit(state) * near_radius * scale, unit(state) * 3.0 * scale);
        (scale, Hull::new(a.as_vec3(), radius_a as f32, b.as_vec3(), radius_b as f32))
    }

    fn unit(state: &mut u64) -> f64 {
        *state = mix64(*state);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A child cell's culls made from its parent's intervals (`Hull::child_intervals`) give
    /// the answer and the intervals of making them from scratch (`Hull::box_intervals`), bit
    /// for bit; and every cell the hull's axis meets keeps its bounding ball (so the walk may
    /// skip that test for them). Hulls along the axes and skew, at scales 1e-3 to 1e3, cells
    /// around the axis and off it, split two levels deep.
    #[test]
    fn child_culls_from_the_parent_are_the_culls_from_scratch() {
        let mut state = 11u64;
        let (mut kept, mut inside, mut split) = (0, 0, 0);
        let bits = |i: Option<CellIntervals>| {
            i.map(|i| (i.widened.0.to_bits(), i.widened.1.to_bits(), i.inside.map(|(a, b)| (a.to_bits(), b.to_bits()))))
        };
        for case in 0..3000 {
            let (scale, hull) = random_hull(case, 0.1, &mut state);
            let Some(hull) = hull else {
                continue;
            };
            // A box around a point near the axis (half of them far off it).
            let along = hull.a + hull.axis * (unit(&mut state) * hull.length);
            let off = if case % 2 == 0 { 1.0 } else { 6.0 };
            let center = along + DVec3::new(unit(&mut state) - 0.5, unit(&mut state) - 0.5, unit(&mut state) - 0.5) * off * scale;
            let extent = DVec3::new(unit(&mut state), unit(&mut state), unit(&mut state)) * 8.0 * scale;
            let mut cell = Aabb { min: (center - extent * 0.5).as_vec3(), max: (center + extent * 0.5).as_vec3() };
            let mut parent = hull.box_intervals(&cell);
            for _ in 0..2 {
                let Some(intervals) = parent else { break };
                kept += 1;
                if intervals.inside.is_some() {
                    inside += 1;
                    let (min, max) = (cell.min.as_dvec3(), cell.max.as_dvec3());
                    assert!(hull.may_touch_ball((min + max) * 0.5, (max - min).length() * 0.5), "case {case}");
                }
                let axis = (mix64(state) % 3) as usize;
                let t = unit(&mut state) as f32;
                let plane = cell.min[axis] + (cell.max[axis] - cell.min[axis]) * t;
                let (mut below, mut above) = (cell, cell);
                below.max[axis] = plane;
                above.min[axis] = plane;
                for child in [below, above] {
                    split += 1;
                    assert_eq!(
                        bits(hull.child_intervals(&child, axis, intervals)),
                        bits(hull.box_intervals(&child)),
                        "case {case}: {child:?}"
                    );
                }
                cell = if unit(&mut state) < 0.5 { below } else { above };
                parent = hull.box_intervals(&cell);
            }
        }
        assert!(kept > 1000 && inside > 500 && kept - inside > 300 && split > 2000, "{kept} kept, {inside} on the axis, {split} children");
    }

    /// Every box that holds a point of the hull is kept by the box culls, at scales from 1e-3
    /// to 1e3, for hulls along the axes (zero direction components) and skew ones, cones
    /// widening and narrowing; and they cull most boxes far from the hull.
    #[test]
    fn the_box_culls_keep_every_box_that_meets_the_hull() {
        let mut state = 7u64;
        let mut culled = 0;
        let mut far_boxes = 0;
        for case in 0..4000 {
            let (scale, hull) = random_hull(case, 1.0, &mut state);
            let Some(hull) = hull else {
                continue;
            };
            // A point of the hull: on the axis, then within the interpolated radius.
            let x = unit(&mut state) * hull.length;
            let radius = hull.radius_a + hull.slope * x;
            let offset = DVec3::new(unit(&mut state) - 0.5, unit(&mut state) - 0.5, unit(&mut state) - 0.5).normalize_or_zero()
                * radius
                * unit(&mut state);
            let inside = hull.a + hull.axis * x + offset;
            // A long thin box holding it, as kd-tree cells are.
            let extent = DVec3::new(unit(&mut state), unit(&mut state) * 0.01, unit(&mut state) * 5.0) * scale;
            let low = inside - extent * DVec3::new(unit(&mut state), unit(&mut state), unit(&mut state));
            let cell = Aabb { min: low.as_vec3(), max: (low + extent).as_vec3() };
            let cell = Aabb { min: cell.min.min(inside.as_vec3()), max: cell.max.max(inside.as_vec3()) };
            assert!(hull.may_touch_box(&cell), "case {case}: a box holding {inside:?} culled");
            // The same box moved far off the axis, sideways.
            let side = hull.axis.any_orthonormal_vector() * (hull.radius_a.max(hull.radius_b) + extent.length()) * 3.0;
            let far = Aabb { min: cell.min + side.as_vec3(), max: cell.max + side.as_vec3() };
            far_boxes += 1;
            if !hull.may_touch_box(&far) {
                culled += 1;
            }
        }
        assert!(culled * 10 > far_boxes * 9, "only {culled} of {far_boxes} far boxes culled");
    }
}
