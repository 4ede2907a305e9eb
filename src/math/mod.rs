//! Small geometric types: rays, boxes, rigid transforms and the robust ray-origin offset.

mod aabb;
mod offset;
mod ray;
mod transform;

pub use aabb::Aabb;
pub use offset::{offset_ray_origin, spawn_ray, spawn_ray_to, ShadowRayOrigins};
pub use ray::Ray;
pub use transform::RigidTransform;

pub use glam::{Vec2, Vec3};

/// Builds two unit vectors that, with the unit vector `n`, form a right-handed orthonormal
/// frame (Duff et al. 2017, "Building an orthonormal basis, revisited").
#[must_use]
pub fn orthonormal_basis(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0_f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x), Vec3::new(b, sign + n.y * n.y * a, -n.y))
}

/// The next `f32` above `x` (`x` itself for +∞ and NaN; the smallest positive subnormal for ±0).
#[must_use]
#[inline]
pub fn next_up(x: f32) -> f32 {
    if x.is_nan() || x == f32::INFINITY {
        return x;
    }
    if x == 0.0 {
        return f32::from_bits(1);
    }
    let bits = x.to_bits();
    f32::from_bits(if x > 0.0 { bits + 1 } else { bits - 1 })
}

/// The next `f32` below `x` (`x` itself for −∞ and NaN).
#[must_use]
#[inline]
pub fn next_down(x: f32) -> f32 {
    -next_up(-x)
}

/// The indices of the bits set in `mask`, lowest first.
#[inline]
pub fn set_bits(mut mask: u64) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (mask != 0).then(|| {
            let bit = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            bit
        })
    })
}

#[cfg(test)]
mod tests {
    use super::{next_down, next_up};

    #[test]
    fn next_up_and_down_step_one_float() {
        assert_eq!(next_up(1.0), 1.0 + f32::EPSILON);
        assert_eq!(next_down(1.0), 1.0 - f32::EPSILON / 2.0);
        assert_eq!(next_up(0.0), f32::from_bits(1));
        assert_eq!(next_up(-0.0), f32::from_bits(1));
        assert_eq!(next_down(0.0), -f32::from_bits(1));
        assert_eq!(next_up(-1.0), -(1.0 - f32::EPSILON / 2.0));
        assert_eq!(next_up(f32::INFINITY), f32::INFINITY);
        assert_eq!(next_down(f32::INFINITY), f32::MAX);
        assert_eq!(next_up(f32::MAX), f32::INFINITY);
        assert!(next_up(f32::NAN).is_nan());
    }
}
