//! [`EmbreeAccelerator`]: a committed Embree scene answering the [`Accelerator`] queries,
//! with Embree's closed ray interval made the trait's open one (the rules are in the docs
//! of [`crate::accel::embree`], "Ray interval").

use glam::Vec3;

use super::callbacks::{SpherePrimitive, WatertightMesh};
use super::device::{Device, EmbreeError};
use super::ffi;
use super::scene::{GeometryKind, SceneBuilder, SceneHandle, TriangleTest};
use crate::accel::{Accelerator, PACKET_LANES};
use crate::geometry::{Geometry, Hit, PrimitiveId, Shape};
use crate::math::{next_down, next_up, Ray};

/// How many times [`EmbreeAccelerator::intersect`] re-asks Embree when the closest hit it
/// reports lies exactly at (or, should Embree round, before) `t_min` (see "Ray interval" in
/// [`crate::accel::embree`]).
/// Each retry moves tnear strictly past the reported hit; after the last one the ray counts
/// as a miss (it would take more than this many primitives hit exactly at `t_min`).
pub const RETRIES: usize = 8;

/// A committed Embree scene over a turboray [`Geometry`]: answers ray queries from any
/// number of threads and reports the same [`PrimitiveId`]s as the list backend.
pub struct EmbreeAccelerator {
    // Field order is drop order: the scene (whose callbacks read `spheres` and
    // `watertight_meshes`) goes first, the device last.
    pub(super) scene: SceneHandle,
    pub(super) spheres: Box<[SpherePrimitive]>,
    // Boxed on purpose (see `SceneBuilder`).
    #[allow(clippy::vec_box)]
    pub(super) watertight_meshes: Vec<Box<WatertightMesh>>,
    pub(super) geometries: Vec<Option<GeometryKind>>,
    pub(super) triangle_test: TriangleTest,
    pub(super) device: Device,
}

// SAFETY: after rtcCommitScene an Embree scene may be queried (rtcIntersect1/rtcOccluded1)
// from any number of threads at once; this type offers nothing but queries and drop. Each
// query builds its own ray and context on its own stack. The sphere and mesh data the
// callbacks read is immutable, and `Device` is Send + Sync.
unsafe impl Send for EmbreeAccelerator {}
// SAFETY: see `Send`.
unsafe impl Sync for EmbreeAccelerator {}

impl std::fmt::Debug for EmbreeAccelerator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EmbreeAccelerator")
            .field("geometries", &self.geometries.len())
            .field("spheres", &self.spheres.len())
            .field("watertight_meshes", &self.watertight_meshes.len())
            .field("device", &self.device)
            .finish_non_exhaustive()
    }
}

impl EmbreeAccelerator {
    /// How this scene's mesh triangles are intersected.
    #[must_use]
    pub fn triangle_test(&self) -> TriangleTest {
        self.triangle_test
    }

    /// Builds the accelerator for `geometry` on a new default device: object `i` of
    /// `geometry.objects` is reported as `PrimitiveId { object: i, .. }`.
    ///
    /// # Errors
    /// Any [`EmbreeError`] from creating the device or building the scene (e.g. a triangle
    /// naming a missing vertex).
    pub fn build(geometry: &Geometry) -> Result<Self, EmbreeError> {
        Self::build_on(&Device::new()?, geometry)
    }

    /// [`build`](Self::build) on an existing device, with Embree's own triangle test.
    ///
    /// # Errors
    /// As for [`build`](Self::build).
    pub fn build_on(device: &Device, geometry: &Geometry) -> Result<Self, EmbreeError> {
        Self::build_with(device, geometry, TriangleTest::Embree)
    }

    /// [`build`](Self::build) on an existing device, meshes intersected by `triangle_test`.
    ///
    /// # Errors
    /// As for [`build`](Self::build).
    pub fn build_with(device: &Device, geometry: &Geometry, triangle_test: TriangleTest) -> Result<Self, EmbreeError> {
        let mut builder = SceneBuilder::new(device)?.with_triangle_test(triangle_test);
        for (index, object) in geometry.objects.iter().enumerate() {
            let object_index = u32::try_from(index).map_err(|_| EmbreeError::TooMany {
                object: u32::MAX,
                count: geometry.objects.len(),
                what: "objects",
            })?;
            match &object.shape {
                Shape::Mesh(mesh) => builder.add_mesh(object_index, mesh)?,
                Shape::Sphere(s) => builder.add_sphere(object_index, s.center, s.radius),
            }
        }
        builder.commit()
    }

    /// The device the scene lives on.
    #[must_use]
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The raw committed scene, for the `embree_wrapper` benchmark's baseline that calls
    /// `rtcIntersect1` itself. Valid as long as `self` is.
    #[doc(hidden)]
    #[must_use]
    pub fn raw_scene(&self) -> ffi::RTCScene {
        self.scene.0
    }

    /// The interval Embree may be asked about, `None` if the ray cannot hit anything.
    #[inline]
    fn segment(ray: &Ray) -> Option<(f32, f32)> {
        let valid =
            ray.origin.is_finite() && ray.direction.is_finite() && ray.direction != Vec3::ZERO && ray.t_min < ray.t_max && ray.t_max > 0.0;
        valid.then(|| (ray.t_min.max(0.0), ray.t_max))
    }

    /// An Embree ray with the given interval, mask all ones, no hit yet.
    #[inline]
    fn embree_ray(ray: &Ray, tnear: f32, tfar: f32) -> ffi::RTCRay {
        ffi::RTCRay {
            org_x: ray.origin.x,
            org_y: ray.origin.y,
            org_z: ray.origin.z,
            tnear,
            dir_x: ray.direction.x,
            dir_y: ray.direction.y,
            dir_z: ray.direction.z,
            time: 0.0,
            tfar,
            mask: ffi::RAY_MASK_ALL,
            id: 0,
            flags: 0,
        }
    }

    /// The turboray hit for Embree's hit record (`None` for an id we never handed out).
    #[inline]
    fn hit_from(&self, t: f32, hit: &ffi::RTCHit) -> Option<Hit> {
        match self.geometries.get(hit.geomID as usize).copied().flatten()? {
            GeometryKind::Mesh { object } => Some(Hit { t, primitive: PrimitiveId { object, index: hit.primID }, u: hit.u, v: hit.v }),
            GeometryKind::Spheres => {
                let sphere = self.spheres.get(hit.primID as usize)?;
                Some(Hit { t, primitive: PrimitiveId { object: sphere.object, index: 0 }, u: 0.0, v: 0.0 })
            }
        }
    }
}

// Packets go to Embree as `RTCRayHit8` / `RTCRay8` with a `ValidMask8`.
const _: () = assert!(PACKET_LANES == 8);

impl EmbreeAccelerator {
    /// Writes `ray` with interval [`tnear`, `tfar`] into lane `lane` of an SOA packet.
    #[inline]
    fn set_lane(packet: &mut ffi::RTCRay8, lane: usize, ray: &Ray, tnear: f32, tfar: f32) {
        packet.org_x[lane] = ray.origin.x;
        packet.org_y[lane] = ray.origin.y;
        packet.org_z[lane] = ray.origin.z;
        packet.tnear[lane] = tnear;
        packet.dir_x[lane] = ray.direction.x;
        packet.dir_y[lane] = ray.direction.y;
        packet.dir_z[lane] = ray.direction.z;
        packet.time[lane] = 0.0;
        packet.tfar[lane] = tfar;
        packet.mask[lane] = ffi::RAY_MASK_ALL;
        packet.id[lane] = lane as u32;
        packet.flags[lane] = 0;
    }

    /// Up to [`PACKET_LANES`] rays by one `rtcIntersect8`, into `hits`; a lane whose closest
    /// hit lies at `t_min` is asked again alone ([`Accelerator::intersect`]).
    fn intersect8(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
        let mut valid = ffi::ValidMask8::default();
        let mut rayhit = ffi::empty_ray_hit8();
        for (lane, ray) in rays.iter().enumerate() {
            if let Some((t_min, t_max)) = Self::segment(ray) {
                Self::set_lane(&mut rayhit.ray, lane, ray, t_min, t_max);
                valid.0[lane] = -1;
            }
        }
        if valid.0.iter().any(|&v| v != 0) {
            // SAFETY: a committed scene, kept alive by `self`; a 32-byte aligned packet whose
            // valid lanes are fully initialised with finite origin and direction and
            // 0 ≤ tnear < tfar, hit ids invalid.
            unsafe { ffi::intersect8(&valid, self.scene.0, &mut rayhit) };
        }
        for (lane, (ray, out)) in rays.iter().zip(hits.iter_mut()).enumerate() {
            *out = None;
            if valid.0[lane] == 0 || rayhit.hit.geomID[lane] == ffi::INVALID_GEOMETRY_ID {
                continue;
            }
            let Some((t_min, t_max)) = Self::segment(ray) else { continue };
            let t = rayhit.ray.tfar[lane];
            if t >= t_max {
                continue;
            }
            if t > t_min {
                let hit = ffi::RTCHit {
                    Ng_x: 0.0,
                    Ng_y: 0.0,
                    Ng_z: 0.0,
                    u: rayhit.hit.u[lane],
                    v: rayhit.hit.v[lane],
                    primID: rayhit.hit.primID[lane],
                    geomID: rayhit.hit.geomID[lane],
                    instID: [ffi::INVALID_GEOMETRY_ID; 1],
                };
                *out = self.hit_from(t, &hit);
            } else {
                *out = self.intersect(ray);
            }
        }
    }

    /// Up to [`PACKET_LANES`] rays by one `rtcOccluded8`, into `occluded`.
    fn occluded8(&self, rays: &[Ray], occluded: &mut [bool]) {
        let mut valid = ffi::ValidMask8::default();
        let mut packet = ffi::empty_ray8();
        for (lane, ray) in rays.iter().enumerate() {
            let Some((t_min, t_max)) = Self::segment(ray) else { continue };
            let (tnear, tfar) = (next_up(t_min), next_down(t_max));
            if tnear <= tfar {
                Self::set_lane(&mut packet, lane, ray, tnear, tfar);
                valid.0[lane] = -1;
            }
        }
        if valid.0.iter().any(|&v| v != 0) {
            // SAFETY: as in `intersect8`.
            unsafe { ffi::occluded8(&valid, self.scene.0, &mut packet) };
        }
        for (lane, out) in occluded[..rays.len()].iter_mut().enumerate() {
            *out = valid.0[lane] != 0 && packet.tfar[lane] == f32::NEG_INFINITY;
        }
    }
}

impl Accelerator for EmbreeAccelerator {
    /// By `rtcIntersect8`, [`PACKET_LANES`] rays at a time.
    fn intersect_packet(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
        for (rays, hits) in rays.chunks(PACKET_LANES).zip(hits[..rays.len()].chunks_mut(PACKET_LANES)) {
            self.intersect8(rays, hits);
        }
    }

    /// By `rtcOccluded8`, [`PACKET_LANES`] rays at a time.
    fn occluded_packet(&self, rays: &[Ray], occluded: &mut [bool]) {
        for (rays, occluded) in rays.chunks(PACKET_LANES).zip(occluded[..rays.len()].chunks_mut(PACKET_LANES)) {
            self.occluded8(rays, occluded);
        }
    }

    /// The closest hit with t in (t_min, t_max) (see "Ray interval" in
    /// [`crate::accel::embree`] for how Embree's closed interval is made open, and for
    /// negative `t_min`).
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let (t_min, t_max) = Self::segment(ray)?;
        // Embree gets the closed [t_min, t_max]; a hit exactly at an end is then excluded
        // by the checks below (at t_max: the closest hit is no hit; at t_min: ask again past
        // it).
        let mut tnear = t_min;
        for _ in 0..=RETRIES {
            let mut rayhit = ffi::RTCRayHit {
                ray: Self::embree_ray(ray, tnear, t_max),
                hit: ffi::RTCHit {
                    geomID: ffi::INVALID_GEOMETRY_ID,
                    primID: ffi::INVALID_GEOMETRY_ID,
                    instID: [ffi::INVALID_GEOMETRY_ID; 1],
                    ..Default::default()
                },
            };
            // SAFETY: a committed scene, kept alive by `self`; a fully initialised, 16-byte
            // aligned ray-hit with finite origin and direction and 0 ≤ tnear < tfar.
            unsafe { ffi::intersect1(self.scene.0, &mut rayhit) };
            if rayhit.hit.geomID == ffi::INVALID_GEOMETRY_ID {
                return None;
            }
            // Not NaN: Embree only reports t with tnear ≤ t ≤ tfar.
            let t = rayhit.ray.tfar;
            if t >= t_max {
                return None;
            }
            if t > t_min {
                return self.hit_from(t, &rayhit.hit);
            }
            tnear = next_up(t.max(tnear));
            if tnear >= t_max {
                return None;
            }
        }
        None
    }

    /// Whether anything is hit with t in (t_min, t_max) (see "Ray interval" in
    /// [`crate::accel::embree`] for how Embree's closed interval is made open, and for
    /// negative `t_min`).
    fn occluded(&self, ray: &Ray) -> bool {
        let Some((t_min, t_max)) = Self::segment(ray) else { return false };
        let (tnear, tfar) = (next_up(t_min), next_down(t_max));
        // Neither is NaN (`segment` checked the interval).
        if tnear > tfar {
            return false;
        }
        let mut embree_ray = Self::embree_ray(ray, tnear, tfar);
        // SAFETY: as in `intersect`.
        unsafe { ffi::occluded1(self.scene.0, &mut embree_ray) };
        embree_ray.tfar == f32::NEG_INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_scene_commits_and_hits_nothing() {
        let device = Device::new().expect("device");
        let accelerator = SceneBuilder::new(&device).and_then(SceneBuilder::commit).expect("empty scene");
        assert_eq!(accelerator.intersect(&Ray::new(Vec3::ZERO, Vec3::X)), None);
        assert!(!accelerator.occluded(&Ray::new(Vec3::ZERO, Vec3::X)));
        assert_eq!(device.check(), Ok(()));
    }
}
