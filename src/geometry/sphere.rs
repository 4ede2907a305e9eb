//! The ray–sphere test shared by every backend (Embree calls it from its user geometry).

use glam::{Vec2, Vec3};

use crate::math::Ray;

/// The smallest root `t` in (`ray.t_min`, `ray.t_max`) of `|o + t·d − center| = radius`.
///
/// Uses the numerically robust form of Haines et al. (Ray Tracing Gems, ch. 7): the
/// discriminant is computed from the distance of the centre to the ray's line, and the two
/// roots from `q` without cancellation. A ray from inside returns the far root. A radius of 0
/// never hits.
#[must_use]
#[inline]
pub fn intersect(ray: &Ray, center: Vec3, radius: f32) -> Option<f32> {
    let d = ray.direction;
    let f = ray.origin - center;
    let a = d.dot(d);
    // Also refuses NaN.
    if !(a > 0.0 && radius > 0.0) {
        return None;
    }
    let b = -f.dot(d);
    let c = f.dot(f) - radius * radius;
    let l = f + (b / a) * d;
    let discriminant = a * (radius * radius - l.dot(l));
    if discriminant < 0.0 {
        return None;
    }
    let q = b + b.signum() * discriminant.sqrt();
    let (mut t0, mut t1) = if q == 0.0 { (0.0, 0.0) } else { (c / q, q / a) };
    if t0 > t1 {
        std::mem::swap(&mut t0, &mut t1);
    }
    if t0 > ray.t_min && t0 < ray.t_max {
        Some(t0)
    } else if t1 > ray.t_min && t1 < ray.t_max {
        Some(t1)
    } else {
        None
    }
}

/// Texture coordinates of a point on the unit sphere given by its object-space normal:
/// u = longitude / 2π in [0, 1) (0 on +z, growing toward +x), v = latitude mapped to [0, 1]
/// (0 at the south pole −y, 1 at the north pole +y).
#[must_use]
pub fn longitude_latitude(n: Vec3) -> Vec2 {
    let longitude = n.x.atan2(n.z);
    let u = (longitude / std::f32::consts::TAU).rem_euclid(1.0);
    let v = 0.5 + n.y.clamp(-1.0, 1.0).asin() / std::f32::consts::PI;
    Vec2::new(u, v)
}
