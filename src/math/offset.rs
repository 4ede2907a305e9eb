use glam::Vec3;

use super::Ray;

/// Moves a point computed on a surface off that surface along the geometric normal `n`
/// (pointing to the side the new ray leaves toward), by a few ulps of its coordinates, so
/// that a ray leaving it cannot hit the same surface again through rounding. This is the
/// method of Wächter & Binder ("A Fast and Robust Method for Avoiding Self-Intersection",
/// Ray Tracing Gems, ch. 6): each coordinate moves by a number of ulps proportional to the
/// normal's component. Their 256 ulps move a point 1e5 from the origin by 2 units, which
/// detaches shadows and reflections from objects of unit size there; 16 ulps is the smallest
/// power of two with no self-hit in `tests/suite/stability.rs` at scales 1e-4, 1 and 1e4 and 1e5 from
/// the origin (8 re-hits at scale 1e4), so turboray uses 16.
///
/// `magnitude` is the size of the numbers the point was computed from (the largest absolute
/// coordinate of the primitive's vertices): the rounding error of a coordinate near zero
/// follows those numbers, not the coordinate itself. Wächter & Binder switch to a fixed offset
/// of 1/65536 for coordinates below 1/32, which assumes magnitudes near 1; both constants are
/// scaled here by `magnitude`, so the method is the same at any scale (with `magnitude` 1 it is
/// exactly theirs) and no scene-dependent epsilon is needed.
#[must_use]
pub fn offset_ray_origin(p: Vec3, n: Vec3, magnitude: f32) -> Vec3 {
    const ORIGIN: f32 = 1.0 / 32.0;
    const FLOAT_SCALE: f32 = 1.0 / 65536.0;
    const INT_SCALE: f32 = 16.0;
    let magnitude = if magnitude.is_finite() && magnitude > f32::MIN_POSITIVE { magnitude } else { 1.0 };
    let mut out = [0.0f32; 3];
    for axis in 0..3 {
        let of_i = (INT_SCALE * n[axis]) as i32;
        let bits = p[axis].to_bits() as i32;
        let moved = f32::from_bits((bits + if p[axis] < 0.0 { -of_i } else { of_i }) as u32);
        out[axis] = if p[axis].abs() < ORIGIN * magnitude { p[axis] + FLOAT_SCALE * magnitude * n[axis] } else { moved };
    }
    Vec3::from_array(out)
}

/// A ray leaving the surface point `p` (geometric normal `geometric_normal`, coordinates of
/// size `magnitude`, see [`offset_ray_origin`]) in `direction`: the origin is offset to the
/// side `direction` goes to.
#[must_use]
pub fn spawn_ray(p: Vec3, geometric_normal: Vec3, magnitude: f32, direction: Vec3, time: f32) -> Ray {
    let n = if direction.dot(geometric_normal) < 0.0 { -geometric_normal } else { geometric_normal };
    Ray { origin: offset_ray_origin(p, n, magnitude), direction, t_min: 0.0, t_max: f32::INFINITY, time }
}

/// A shadow ray from the surface point `p` (as in [`spawn_ray`]) toward `target`, with `t` in
/// (0, 1) scaled so that `t = 1` is at the target, shortened by a relative 1e-4 so it stops
/// before the target.
#[must_use]
pub fn spawn_ray_to(p: Vec3, geometric_normal: Vec3, magnitude: f32, target: Vec3, time: f32) -> Ray {
    let n = if (target - p).dot(geometric_normal) < 0.0 { -geometric_normal } else { geometric_normal };
    let origin = offset_ray_origin(p, n, magnitude);
    shadow_ray(origin, target, time)
}

/// The shadow ray from an offset `origin` to `target` ([`spawn_ray_to`]).
#[inline]
fn shadow_ray(origin: Vec3, target: Vec3, time: f32) -> Ray {
    Ray { origin, direction: target - origin, t_min: 0.0, t_max: 1.0 - 1e-4, time }
}

/// The shadow rays of a whole bundle leaving one surface point: both offset origins (one per
/// side of the surface) computed once, so that [`ShadowRayOrigins::ray_to`] equals
/// [`spawn_ray_to`] bit for bit at a fraction of its cost.
#[derive(Clone, Copy, Debug)]
pub struct ShadowRayOrigins {
    point: Vec3,
    geometric_normal: Vec3,
    front: Vec3,
    back: Vec3,
    time: f32,
}

impl ShadowRayOrigins {
    #[must_use]
    #[inline]
    pub fn new(p: Vec3, geometric_normal: Vec3, magnitude: f32, time: f32) -> Self {
        Self {
            point: p,
            geometric_normal,
            front: offset_ray_origin(p, geometric_normal, magnitude),
            back: offset_ray_origin(p, -geometric_normal, magnitude),
            time,
        }
    }

    /// `spawn_ray_to(p, geometric_normal, magnitude, target, time)`.
    #[must_use]
    #[inline]
    pub fn ray_to(&self, target: Vec3) -> Ray {
        shadow_ray(self.origin_toward(target), target, self.time)
    }

    /// The origin of [`ShadowRayOrigins::ray_to`]'s ray: the point offset to the side of the
    /// surface `target` is on.
    #[must_use]
    #[inline]
    pub fn origin_toward(&self, target: Vec3) -> Vec3 {
        self.origin(self.is_behind(target))
    }

    /// Whether `target` is behind the surface (against its geometric normal), where
    /// [`ShadowRayOrigins::ray_to`]'s ray leaves from the back origin.
    #[must_use]
    #[inline]
    pub fn is_behind(&self, target: Vec3) -> bool {
        (target - self.point).dot(self.geometric_normal) < 0.0
    }

    /// The origin offset behind the surface (`behind`) or in front of it.
    #[must_use]
    #[inline]
    pub fn origin(&self, behind: bool) -> Vec3 {
        if behind {
            self.back
        } else {
            self.front
        }
    }
}
