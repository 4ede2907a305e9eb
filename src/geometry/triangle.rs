//! Ray–triangle tests.
//!
//! [`intersect_watertight`] is the test of Woop, Benthin & Wald ("Watertight Ray/Triangle
//! Intersection", JCGT 2013): a ray through a shared edge or vertex of two triangles hits at
//! least one of them, so closed meshes do not leak. It is the reference every backend agrees
//! with.

use glam::Vec3;

use crate::math::Ray;

/// The per-ray part of the watertight test: the axis permutation that makes the
/// direction's largest component z, and the shear that maps the direction onto +z.
#[derive(Clone, Copy, Debug)]
pub struct WatertightRay {
    pub kx: usize,
    pub ky: usize,
    pub kz: usize,
    pub sx: f32,
    pub sy: f32,
    pub sz: f32,
}

impl WatertightRay {
    /// Precomputes the permutation and shear of `direction` (which must not be zero).
    #[must_use]
    #[inline]
    pub fn new(direction: Vec3) -> Self {
        let abs = direction.abs();
        let kz = if abs.x > abs.y && abs.x > abs.z {
            0
        } else if abs.y > abs.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if direction[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let dz = direction[kz];
        Self { kx, ky, kz, sx: direction[kx] / dz, sy: direction[ky] / dz, sz: 1.0 / dz }
    }
}

/// Watertight ray–triangle test: `(t, u, v)` with `t` in (`ray.t_min`, `ray.t_max`) and
/// barycentrics `u` (weight of `b`) and `v` (weight of `c`), or `None`. Back faces are hit
/// too. A degenerate (zero-area) triangle is never hit.
#[must_use]
#[inline]
pub fn intersect_watertight(ray: &Ray, a: Vec3, b: Vec3, c: Vec3) -> Option<(f32, f32, f32)> {
    intersect_watertight_prepared(ray, &WatertightRay::new(ray.direction), a, b, c)
}

/// [`intersect_watertight`] with the per-ray precomputation done once by the caller.
#[must_use]
#[inline]
pub fn intersect_watertight_prepared(
    ray: &Ray,
    k: &WatertightRay,
    a: Vec3,
    b: Vec3,
    c: Vec3,
) -> Option<(f32, f32, f32)> {
    let a = a - ray.origin;
    let b = b - ray.origin;
    let c = c - ray.origin;
    let ax = a[k.kx] - k.sx * a[k.kz];
    let ay = a[k.ky] - k.sy * a[k.kz];
    let bx = b[k.kx] - k.sx * b[k.kz];
    let by = b[k.ky] - k.sy * b[k.kz];
    let cx = c[k.kx] - k.sx * c[k.kz];
    let cy = c[k.ky] - k.sy * c[k.kz];
    let mut u = cx * by - cy * bx;
    let mut v = ax * cy - ay * cx;
    let mut w = bx * ay - by * ax;
    if u == 0.0 || v == 0.0 || w == 0.0 {
        // Exactly on an edge in single precision: decide in double precision.
        u = (f64::from(cx) * f64::from(by) - f64::from(cy) * f64::from(bx)) as f32;
        v = (f64::from(ax) * f64::from(cy) - f64::from(ay) * f64::from(cx)) as f32;
        w = (f64::from(bx) * f64::from(ay) - f64::from(by) * f64::from(ax)) as f32;
    }
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 {
        return None;
    }
    let az = k.sz * a[k.kz];
    let bz = k.sz * b[k.kz];
    let cz = k.sz * c[k.kz];
    let t_scaled = u * az + v * bz + w * cz;
    let inv_det = 1.0 / det;
    let t = t_scaled * inv_det;
    if !(t > ray.t_min && t < ray.t_max) {
        return None;
    }
    // u, v, w are the weights of a, b, c: return those of b and c.
    Some((t, v * inv_det, w * inv_det))
}
