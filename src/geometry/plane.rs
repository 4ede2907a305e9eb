//! A triangle's plane in double precision, for culls that refuse a single-precision test's
//! rounding: a segment that stays on one side of a triangle's plane cannot meet the triangle.

use glam::{DVec3, Vec3};

use crate::math::Ray;

/// A plane `normal · x = offset` with a unit normal, or [`Plane::NONE`] (zero normal: a
/// degenerate triangle's, which no segment is said to miss).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    pub normal: DVec3,
    pub offset: f64,
}

impl Plane {
    /// The plane no segment misses.
    pub const NONE: Plane = Plane { normal: DVec3::ZERO, offset: 0.0 };

    /// The plane of the triangle `corners`, computed in double precision; [`Plane::NONE`] when
    /// the triangle is degenerate (or its corners are not finite).
    #[must_use]
    pub fn of_triangle(corners: [Vec3; 3]) -> Plane {
        let [a, b, c] = corners.map(|p| p.as_dvec3());
        let normal = (b - a).cross(c - a);
        let length = normal.length();
        if !(length > 0.0 && length.is_finite()) {
            return Plane::NONE;
        }
        let normal = normal / length;
        Plane { normal, offset: normal.dot(a) }
    }

    /// The signed distance of `p` from the plane (zero everywhere for [`Plane::NONE`]).
    #[must_use]
    pub fn distance(&self, p: DVec3) -> f64 {
        self.normal.dot(p) - self.offset
    }

    /// Whether the segment of `ray` (t in [t_min, t_max], its end points computed in double
    /// precision) stays strictly on one side of the plane, by more than the double-precision
    /// rounding of the test. Never true for [`Plane::NONE`].
    #[must_use]
    pub fn misses(&self, ray: &Ray) -> bool {
        self.misses_segment(&Segment::of_ray(ray))
    }

    /// [`Plane::misses`] for a segment whose end points are already computed.
    #[must_use]
    #[inline]
    pub fn misses_segment(&self, segment: &Segment) -> bool {
        let (d0, d1) = (self.distance(segment.start), self.distance(segment.end));
        let rounding = 1e-9 * (self.offset.abs() + segment.scale);
        (d0 > rounding && d1 > rounding) || (d0 < -rounding && d1 < -rounding)
    }
}

/// A ray's segment in double precision, for [`Plane::misses_segment`]: its end points and the
/// sum of their largest coordinates (the scale of their rounding).
#[derive(Clone, Copy, Debug)]
pub struct Segment {
    pub start: DVec3,
    pub end: DVec3,
    pub scale: f64,
}

impl Segment {
    /// The points of `ray` at `t_min` and `t_max` (`t_max` at most `f32::MAX`).
    #[must_use]
    #[inline]
    pub fn of_ray(ray: &Ray) -> Segment {
        let (origin, direction) = (ray.origin.as_dvec3(), ray.direction.as_dvec3());
        let start = origin + direction * f64::from(ray.t_min);
        let end = origin + direction * f64::from(ray.t_max.min(f32::MAX));
        Segment { start, end, scale: start.abs().max_element() + end.abs().max_element() }
    }
}
