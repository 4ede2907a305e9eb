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

/// The per-triangle coefficients of the original's projection test (after Badouel 1990 and
/// Wald's "TriAccel"): the plane, normalised so that its dominant axis `k` has coefficient
/// 1, and the 2D barycentric solve in the coordinate plane that drops `k`, folded into two
/// affine functions so that a test costs one division (for `t`) and no other.
///
/// Built by [`ProjectionTriangle::new`]; tested by [`intersect_projection`]. Unlike the
/// watertight test it is not watertight: a ray through a shared edge may miss both
/// triangles by rounding.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProjectionTriangle {
    /// Plane: `p[k] + n_u·p[u] + n_v·p[v] = n_d` (with `u = (k+1) % 3`, `v = (k+2) % 3`).
    pub n_u: f32,
    pub n_v: f32,
    pub n_d: f32,
    /// Weight of the second vertex: `β = b_u·h_u + b_v·h_v + b_d` at the hit point `h`.
    pub b_u: f32,
    pub b_v: f32,
    pub b_d: f32,
    /// Weight of the third vertex: `γ = c_u·h_u + c_v·h_v + c_d`.
    pub c_u: f32,
    pub c_v: f32,
    pub c_d: f32,
    /// The dropped (dominant normal) axis 0, 1 or 2; 3 marks a degenerate triangle that is
    /// never hit.
    pub k: u32,
}

impl ProjectionTriangle {
    /// Precomputes the coefficients of triangle (`a`, `b`, `c`). The computation is done in
    /// double precision and rounded once. A triangle whose projected area is zero (or whose
    /// coordinates are not finite) gets `k = 3` and is never hit.
    #[must_use]
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN-rejecting on purpose
    pub fn new(a: Vec3, b: Vec3, c: Vec3) -> Self {
        let degenerate = Self { n_u: 0.0, n_v: 0.0, n_d: 0.0, b_u: 0.0, b_v: 0.0, b_d: 0.0, c_u: 0.0, c_v: 0.0, c_d: 0.0, k: 3 };
        let a = a.as_dvec3();
        let b = b.as_dvec3();
        let c = c.as_dvec3();
        let e1 = b - a;
        let e2 = c - a;
        let n = e1.cross(e2);
        let abs = n.abs();
        let k = if abs.x >= abs.y && abs.x >= abs.z {
            0
        } else if abs.y >= abs.z {
            1
        } else {
            2
        };
        if !(abs[k] > 0.0) || !n.is_finite() || !a.is_finite() {
            return degenerate;
        }
        let u = (k + 1) % 3;
        let v = (k + 2) % 3;
        let n_u = n[u] / n[k];
        let n_v = n[v] / n[k];
        let n_d = a[k] + n_u * a[u] + n_v * a[v];
        // β·e1 + γ·e2 = h − a in the (u, v) plane.
        let det = e1[u] * e2[v] - e1[v] * e2[u];
        if det == 0.0 || !det.is_finite() {
            return degenerate;
        }
        let b_u = e2[v] / det;
        let b_v = -e2[u] / det;
        let b_d = -(b_u * a[u] + b_v * a[v]);
        let c_u = -e1[v] / det;
        let c_v = e1[u] / det;
        let c_d = -(c_u * a[u] + c_v * a[v]);
        Self {
            n_u: n_u as f32,
            n_v: n_v as f32,
            n_d: n_d as f32,
            b_u: b_u as f32,
            b_v: b_v as f32,
            b_d: b_d as f32,
            c_u: c_u as f32,
            c_v: c_v as f32,
            c_d: c_d as f32,
            k: k as u32,
        }
    }
}

/// The original's projection test against precomputed coefficients: intersect the plane,
/// project the hit onto the coordinate plane that drops the normal's dominant axis and
/// accept when `β ≥ 0`, `γ ≥ 0`, `β + γ ≤ 1`. Returns `(t, u, v)` with `t` in
/// (`ray.t_min`, `ray.t_max`), `u = β` the weight of the second vertex and `v = γ` that of
/// the third, the convention of [`intersect_watertight`]. Back faces are hit; a ray parallel
/// to the plane never hits.
#[must_use]
#[inline]
#[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN-rejecting on purpose
pub fn intersect_projection(ray: &Ray, tri: &ProjectionTriangle) -> Option<(f32, f32, f32)> {
    let (k, u, v) = match tri.k {
        0 => (0, 1, 2),
        1 => (1, 2, 0),
        2 => (2, 0, 1),
        _ => return None,
    };
    let o = ray.origin;
    let d = ray.direction;
    let denominator = d[k] + tri.n_u * d[u] + tri.n_v * d[v];
    let numerator = tri.n_d - o[k] - tri.n_u * o[u] - tri.n_v * o[v];
    let t = numerator / denominator;
    // Also rejects NaN (a ray in the plane, or parallel to it).
    if !(t > ray.t_min && t < ray.t_max) {
        return None;
    }
    let h_u = o[u] + t * d[u];
    let h_v = o[v] + t * d[v];
    let beta = tri.b_u * h_u + tri.b_v * h_v + tri.b_d;
    if !(beta >= 0.0) {
        return None;
    }
    let gamma = tri.c_u * h_u + tri.c_v * h_v + tri.c_d;
    if !(gamma >= 0.0) || beta + gamma > 1.0 {
        return None;
    }
    Some((t, beta, gamma))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_and_watertight_agree_inside_a_triangle() {
        let (a, b, c) = (Vec3::new(0.0, 0.0, 1.0), Vec3::new(2.0, 0.0, 1.5), Vec3::new(0.0, 3.0, 0.5));
        let p = ProjectionTriangle::new(a, b, c);
        let mut checked = 0;
        for i in 0..20 {
            for j in 0..20 {
                let target = Vec3::new(0.1 * i as f32, 0.15 * j as f32, 0.0);
                let ray = Ray::new(target + Vec3::new(0.3, -0.2, 5.0), Vec3::new(-0.3, 0.2, -5.0));
                let w = intersect_watertight(&ray, a, b, c);
                let q = intersect_projection(&ray, &p);
                match (w, q) {
                    (Some(w), Some(q)) => {
                        assert!((w.0 - q.0).abs() <= 1e-5 * w.0, "{w:?} {q:?}");
                        assert!((w.1 - q.1).abs() <= 1e-5 && (w.2 - q.2).abs() <= 1e-5, "{w:?} {q:?}");
                        checked += 1;
                    }
                    (None, None) => {}
                    (w, q) => {
                        // Only allowed on an edge.
                        let (_, u, v) = w.or(q).unwrap();
                        assert!(u.min(v).min(1.0 - u - v) < 1e-5, "{w:?} {q:?}");
                    }
                }
            }
        }
        assert!(checked > 50);
    }

    #[test]
    fn degenerate_triangle_is_never_hit_by_the_projection_test() {
        let a = Vec3::new(1.0, 1.0, 1.0);
        let p = ProjectionTriangle::new(a, a, Vec3::new(2.0, 2.0, 2.0));
        assert_eq!(p.k, 3);
        assert!(intersect_projection(&Ray::new(Vec3::ZERO, Vec3::ONE), &p).is_none());
    }
}
