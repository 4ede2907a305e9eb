//! The C callbacks of the two user geometries and the data they read: spheres (always user
//! geometry) and, with [`TriangleTest::Watertight`](super::TriangleTest::Watertight), mesh
//! triangles. Each geometry has a bounds callback (Embree's BVH build), an intersect
//! callback (closest-hit queries) and an occluded callback (any-hit queries); the last two
//! run turboray's own tests, the ones every backend shares.
//!
//! Embree hands the intersect and occluded callbacks packets of `N` rays in its SOA layout
//! ([`ffi::soa_index`]), some lanes inactive. Each active ray is read as a turboray [`Ray`]
//! ([`read_ray`]); a hit is written back by [`write_hit`] (intersect) or [`mark_occluded`]
//! (occluded).

use std::os::raw::c_int;

use glam::Vec3;

use super::ffi;
use crate::geometry::{sphere, triangle};
use crate::math::{next_down, next_up, Ray};

/// A mesh of the watertight user geometry, as its callbacks see it.
#[derive(Debug)]
pub(super) struct WatertightMesh {
    pub(super) positions: Vec<Vec3>,
    pub(super) triangles: Vec<[u32; 3]>,
}

impl WatertightMesh {
    #[inline]
    fn corners(&self, index: u32) -> [Vec3; 3] {
        let [a, b, c] = self.triangles[index as usize];
        [self.positions[a as usize], self.positions[b as usize], self.positions[c as usize]]
    }
}

/// One sphere of the user geometry, as its callbacks see it.
#[derive(Clone, Copy, Debug)]
pub(super) struct SpherePrimitive {
    pub(super) center: Vec3,
    pub(super) radius: f32,
    /// The turboray object the sphere is.
    pub(super) object: u32,
}

/// A hit an intersect callback reports for one ray.
struct LaneHit {
    t: f32,
    /// Embree's geometric normal `Ng` (unnormalised).
    normal: Vec3,
    /// Barycentric weights of the second and third vertex (0 for spheres).
    u: f32,
    v: f32,
}

/// Writes `bounds_o` of a bounds callback: the box [`lower`, `upper`].
///
/// # Safety
/// `bounds` points to the live `RTCBounds` Embree passed to the callback.
#[inline]
unsafe fn write_bounds(bounds: *mut ffi::RTCBounds, lower: Vec3, upper: Vec3) {
    // SAFETY: guaranteed by the caller.
    let bounds = unsafe { &mut *bounds };
    bounds.lower_x = lower.x;
    bounds.lower_y = lower.y;
    bounds.lower_z = lower.z;
    bounds.upper_x = upper.x;
    bounds.upper_y = upper.y;
    bounds.upper_z = upper.z;
}

/// Reads ray `lane` of an SOA packet of width `n` as a turboray ray over Embree's closed
/// interval [tnear, tfar] (the open interval of its neighbouring floats).
///
/// # Safety
/// `base` points to a live `RTCRayN`/`RTCRayHitN` of width `n` and `lane < n`.
#[inline]
unsafe fn read_ray(base: *const f32, n: usize, lane: usize) -> Ray {
    use ffi::field::{DIR_X, DIR_Y, DIR_Z, ORG_X, ORG_Y, ORG_Z, TFAR, TIME, TNEAR};
    // SAFETY: guaranteed by the caller.
    let get = |field| unsafe { *base.add(ffi::soa_index(field, n, lane)) };
    Ray {
        origin: Vec3::new(get(ORG_X), get(ORG_Y), get(ORG_Z)),
        direction: Vec3::new(get(DIR_X), get(DIR_Y), get(DIR_Z)),
        t_min: next_down(get(TNEAR)),
        t_max: next_up(get(TFAR)),
        time: get(TIME),
    }
}

/// Calls `f(lane, ray)` for each active lane (valid = −1) of an SOA packet of width `n`, in
/// lane order, with the lane's ray as [`read_ray`] reads it.
///
/// # Safety
/// `valid` points to `n` entries and `packet` to a live `RTCRayN`/`RTCRayHitN` of width `n`.
#[inline]
unsafe fn for_each_active_ray(valid: *const c_int, packet: *const f32, n: usize, mut f: impl FnMut(usize, &Ray)) {
    for lane in 0..n {
        // SAFETY: lane < n, and the caller guarantees both pointers for n lanes.
        unsafe {
            if *valid.add(lane) == -1 {
                f(lane, &read_ray(packet, n, lane));
            }
        }
    }
}

/// The write-back of an intersect callback that found `hit` on its primitive: lane `lane`
/// of the ray-hit packet gets tfar = t, Ng, u, v, primID and geomID from `args`, and instID
/// from the query's context.
///
/// # Safety
/// `args` are the live arguments Embree passed to the intersect callback and `lane < args.N`.
#[inline]
unsafe fn write_hit(args: &ffi::RTCIntersectFunctionNArguments, lane: usize, hit: LaneHit) {
    use ffi::field::{GEOM_ID, INST_ID, NG_X, NG_Y, NG_Z, PRIM_ID, TFAR, U, V};
    let n = args.N as usize;
    let floats = args.rayhit.cast::<f32>();
    let words = args.rayhit.cast::<u32>();
    // SAFETY: `rayhit` is an SOA ray-hit packet of width N and lane < N; `context` is the
    // query's live context (guaranteed by the caller).
    unsafe {
        *floats.add(ffi::soa_index(TFAR, n, lane)) = hit.t;
        *floats.add(ffi::soa_index(NG_X, n, lane)) = hit.normal.x;
        *floats.add(ffi::soa_index(NG_Y, n, lane)) = hit.normal.y;
        *floats.add(ffi::soa_index(NG_Z, n, lane)) = hit.normal.z;
        *floats.add(ffi::soa_index(U, n, lane)) = hit.u;
        *floats.add(ffi::soa_index(V, n, lane)) = hit.v;
        *words.add(ffi::soa_index(PRIM_ID, n, lane)) = args.primID;
        *words.add(ffi::soa_index(GEOM_ID, n, lane)) = args.geomID;
        *words.add(ffi::soa_index(INST_ID, n, lane)) = (*args.context).instID[0];
    }
}

/// The write-back of an occluded callback that found a hit: tfar = −∞ in lane `lane`
/// (Embree's "occluded" mark).
///
/// # Safety
/// `args` are the live arguments Embree passed to the occluded callback and `lane < args.N`.
#[inline]
unsafe fn mark_occluded(args: &ffi::RTCOccludedFunctionNArguments, lane: usize) {
    // SAFETY: `ray` is an SOA ray packet of width N and lane < N (guaranteed by the caller).
    unsafe { *args.ray.cast::<f32>().add(ffi::soa_index(ffi::field::TFAR, args.N as usize, lane)) = f32::NEG_INFINITY };
}

/// Bounds callback of the sphere user geometry: the sphere's box, grown by a few ulps so
/// that rounding in Embree's box test never culls a hit the sphere test would find.
pub(super) unsafe extern "C" fn sphere_bounds(args: *const ffi::RTCBoundsFunctionArguments) {
    // SAFETY: Embree passes valid arguments; the user pointer is the sphere slice (see
    // `SceneBuilder::commit`) and primID is below its length (the primitive count).
    unsafe {
        let args = &*args;
        let sphere = &*args.geometryUserPtr.cast::<SpherePrimitive>().add(args.primID as usize);
        let pad = sphere.radius.abs() * 4.0 * f32::EPSILON + sphere.center.abs().max_element() * 4.0 * f32::EPSILON;
        let r = sphere.radius.abs() + pad;
        write_bounds(args.bounds_o, sphere.center - Vec3::splat(r), sphere.center + Vec3::splat(r));
    }
}

/// Intersect callback of the sphere user geometry: for each active ray (valid = −1), the
/// shared sphere test; a hit is written back with Ng outward (unnormalised) and u = v = 0.
pub(super) unsafe extern "C" fn sphere_intersect(args: *const ffi::RTCIntersectFunctionNArguments) {
    // SAFETY: Embree passes valid arguments: `valid` has N entries, `rayhit` is an SOA
    // packet of width N, the user pointer is the sphere slice and primID indexes it,
    // `context` is the query's live context.
    unsafe {
        let args = &*args;
        let sphere = &*args.geometryUserPtr.cast::<SpherePrimitive>().add(args.primID as usize);
        for_each_active_ray(args.valid, args.rayhit.cast::<f32>(), args.N as usize, |lane, ray| {
            if let Some(t) = sphere::intersect(ray, sphere.center, sphere.radius) {
                write_hit(args, lane, LaneHit { t, normal: ray.point_at(t) - sphere.center, u: 0.0, v: 0.0 });
            }
        });
    }
}

/// Occluded callback of the sphere user geometry: every active ray that the shared sphere
/// test hits is marked occluded.
pub(super) unsafe extern "C" fn sphere_occluded(args: *const ffi::RTCOccludedFunctionNArguments) {
    // SAFETY: as in `sphere_intersect`, with `ray` an SOA ray packet of width N.
    unsafe {
        let args = &*args;
        let sphere = &*args.geometryUserPtr.cast::<SpherePrimitive>().add(args.primID as usize);
        for_each_active_ray(args.valid, args.ray.cast::<f32>(), args.N as usize, |lane, ray| {
            if sphere::intersect(ray, sphere.center, sphere.radius).is_some() {
                mark_occluded(args, lane);
            }
        });
    }
}

/// Bounds callback of the watertight triangle user geometry: the triangle's box, grown by a
/// few ulps (as for spheres).
pub(super) unsafe extern "C" fn triangle_bounds(args: *const ffi::RTCBoundsFunctionArguments) {
    // SAFETY: Embree passes valid arguments; the user pointer is a `WatertightMesh` (see
    // `SceneBuilder::add_watertight_mesh`) and primID is below its triangle count.
    unsafe {
        let args = &*args;
        let mesh = &*args.geometryUserPtr.cast::<WatertightMesh>();
        let [a, b, c] = mesh.corners(args.primID);
        let (lower, upper) = (a.min(b).min(c), a.max(b).max(c));
        let pad = (upper - lower).max_element() * 4.0 * f32::EPSILON + lower.abs().max(upper.abs()).max_element() * 4.0 * f32::EPSILON;
        write_bounds(args.bounds_o, lower - Vec3::splat(pad), upper + Vec3::splat(pad));
    }
}

/// Intersect callback of the watertight triangle user geometry: for each active ray, the
/// list backend's watertight test; a hit is written back with Ng by winding (unnormalised)
/// and u, v the weights of the second and third vertex.
pub(super) unsafe extern "C" fn triangle_intersect(args: *const ffi::RTCIntersectFunctionNArguments) {
    // SAFETY: as in `sphere_intersect`, with the user pointer a `WatertightMesh`.
    unsafe {
        let args = &*args;
        let mesh = &*args.geometryUserPtr.cast::<WatertightMesh>();
        let [a, b, c] = mesh.corners(args.primID);
        for_each_active_ray(args.valid, args.rayhit.cast::<f32>(), args.N as usize, |lane, ray| {
            if let Some((t, u, v)) = triangle::intersect_watertight(ray, a, b, c) {
                write_hit(args, lane, LaneHit { t, normal: (b - a).cross(c - a), u, v });
            }
        });
    }
}

/// Occluded callback of the watertight triangle user geometry: every active ray that the
/// watertight test hits is marked occluded.
pub(super) unsafe extern "C" fn triangle_occluded(args: *const ffi::RTCOccludedFunctionNArguments) {
    // SAFETY: as in `sphere_occluded`, with the user pointer a `WatertightMesh`.
    unsafe {
        let args = &*args;
        let mesh = &*args.geometryUserPtr.cast::<WatertightMesh>();
        let [a, b, c] = mesh.corners(args.primID);
        for_each_active_ray(args.valid, args.ray.cast::<f32>(), args.N as usize, |lane, ray| {
            if triangle::intersect_watertight(ray, a, b, c).is_some() {
                mark_occluded(args, lane);
            }
        });
    }
}
