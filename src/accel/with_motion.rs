//! Moving objects inside any accelerator, in two levels.
//!
//! [`WithMotion`] holds the backend built over the static objects and, for each moving object,
//! the box that contains it over the whole shutter and the same backend built over the object
//! in its own frame. A ray is clipped against a moving object's box first; only when it
//! crosses the box is it moved into the object's frame at the ray's time (the exact rigid
//! placement, interpolated between motion keys) and traced there. Rigid motion keeps ray
//! parameters, so `t` is the same in both frames and the hits compare directly with the
//! `list` backend's. A scene where nothing moves pays one empty-list check per ray.

use arrayvec::ArrayVec;

use crate::accel::{predict_in_two_bundles, predict_made_rays, Accelerator, BundleShape, Prediction, BUNDLE_RAYS};
use crate::geometry::{Geometry, Hit, Mesh, Motion, PrimitiveId, Shape};
use crate::math::{Aabb, Ray, Vec3};

/// One moving object: its index in the scene, its motion, its bounds over the shutter, and a
/// backend over its shape in object space.
struct MovingObject<A> {
    object: u32,
    /// The instants `bounds` holds for; rays at other times skip the box test.
    time_range: (f32, f32),
    motion: Motion,
    bounds: Aabb,
    inner: A,
}

/// A backend `A` over the static objects plus one `A` per moving object.
pub struct WithMotion<A> {
    static_part: A,
    moving: Vec<MovingObject<A>>,
}

impl<A: Accelerator> WithMotion<A> {
    /// Builds `A` with `build` over the static objects and over each moving object alone.
    /// Object indices in hits are those of `geometry`.
    ///
    /// # Errors
    /// The first error of `build`.
    pub fn build<E>(geometry: &Geometry, mut build: impl FnMut(&Geometry) -> Result<A, E>) -> Result<Self, E> {
        if !geometry.has_motion() {
            return Ok(Self { static_part: build(geometry)?, moving: Vec::new() });
        }
        // Moving objects are left as empty meshes so that static object indices stay put.
        let mut static_geometry = Geometry { objects: Vec::with_capacity(geometry.objects.len()), time_range: geometry.time_range };
        let mut moving = Vec::new();
        for (index, object) in geometry.objects.iter().enumerate() {
            match &object.motion {
                None => static_geometry.objects.push(object.clone()),
                Some(motion) => {
                    let mut empty = object.clone();
                    empty.shape = Shape::Mesh(Mesh::default());
                    empty.motion = None;
                    static_geometry.objects.push(empty);
                    let mut alone = object.clone();
                    alone.motion = None;
                    let local = Geometry { objects: vec![alone], time_range: geometry.time_range };
                    let bounds = geometry
                        .primitives()
                        .filter(|id| id.object == index as u32)
                        .fold(Aabb::EMPTY, |b, id| b.union(geometry.primitive_bounds(id)));
                    moving.push(MovingObject {
                        object: index as u32,
                        time_range: geometry.time_range,
                        motion: motion.clone(),
                        bounds,
                        inner: build(&local)?,
                    });
                }
            }
        }
        Ok(Self { static_part: build(&static_geometry)?, moving })
    }

    /// The backend over the static objects.
    #[must_use]
    pub fn static_part(&self) -> &A {
        &self.static_part
    }

    /// The backends of the moving objects, one each.
    pub fn moving_parts(&self) -> impl Iterator<Item = &A> {
        self.moving.iter().map(|m| &m.inner)
    }

    /// Number of moving objects.
    #[must_use]
    pub fn moving_objects(&self) -> usize {
        self.moving.len()
    }

    /// Whether `ray` may meet the moving object: it crosses the object's box, or its time lies
    /// outside the interval the box was made for.
    fn may_hit(moving: &MovingObject<A>, ray: &Ray) -> bool {
        let (t0, t1) = moving.time_range;
        !(ray.time >= t0 && ray.time <= t1) || moving.bounds.clip_ray(ray).is_some()
    }

    fn local_ray(moving: &MovingObject<A>, ray: &Ray) -> Ray {
        let object_from_world = moving.motion.at(ray.time).inverse();
        Ray { origin: object_from_world.transform_point(ray.origin), direction: object_from_world.transform_vector(ray.direction), ..*ray }
    }
}

impl<A: Accelerator> WithMotion<A> {
    /// The closest hit of `ray` given the static part's, `closest`: the moving objects'
    /// nearer hit, if any.
    fn closest_with_moving(&self, ray: &Ray, mut closest: Option<Hit>) -> Option<Hit> {
        for m in &self.moving {
            let limit = closest.map_or(ray.t_max, |h| h.t);
            let bounded = ray.with_t_max(limit);
            if !Self::may_hit(m, &bounded) {
                continue;
            }
            if let Some(hit) = m.inner.intersect(&Self::local_ray(m, &bounded)) {
                closest = Some(Hit { primitive: PrimitiveId { object: m.object, index: hit.primitive.index }, ..hit });
            }
        }
        closest
    }

    /// Whether a moving object occludes `ray`.
    fn occluded_by_moving(&self, ray: &Ray) -> bool {
        self.moving.iter().any(|m| Self::may_hit(m, ray) && m.inner.occluded(&Self::local_ray(m, ray)))
    }
}

impl<A: Accelerator> Accelerator for WithMotion<A> {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.closest_with_moving(ray, self.static_part.intersect(ray))
    }

    /// The static part's packets, then each ray against the moving objects.
    fn intersect_packet(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
        self.static_part.intersect_packet(rays, hits);
        for (ray, hit) in rays.iter().zip(hits.iter_mut()) {
            *hit = self.closest_with_moving(ray, *hit);
        }
    }

    /// The static part's packets, then each unoccluded ray against the moving objects.
    fn occluded_packet(&self, rays: &[Ray], occluded: &mut [bool]) {
        self.static_part.occluded_packet(rays, occluded);
        for (ray, out) in rays.iter().zip(occluded.iter_mut()) {
            *out = *out || self.occluded_by_moving(ray);
        }
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.static_part.occluded(ray) || self.occluded_by_moving(ray)
    }

    fn occluded_bundle(&self, rays: &[Ray], light: (Vec3, f32), occluded: &mut [bool]) {
        self.static_part.occluded_bundle(rays, light, occluded);
        for (ray, out) in rays.iter().zip(occluded.iter_mut()) {
            *out = *out || self.occluded_by_moving(ray);
        }
    }

    /// The static part's prediction when nothing moves; otherwise the probes and then, if they
    /// disagree, the others through [`Accelerator::occluded_bundle`] (the trait's default).
    fn occluded_bundle_predicted(&self, rays: &[Ray], probes: usize, light: (Vec3, f32), occluded: &mut [bool]) -> Prediction {
        if self.moving.is_empty() {
            return self.static_part.occluded_bundle_predicted(rays, probes, light, occluded);
        }
        predict_in_two_bundles(self, rays, probes, light, occluded)
    }

    /// The static part's when nothing moves; otherwise the rays are made and predicted
    /// ([`predict_made_rays`]).
    fn occluded_bundle_deferred(
        &self,
        shape: BundleShape,
        probes: usize,
        make_rays: &mut dyn FnMut(&mut ArrayVec<Ray, BUNDLE_RAYS>),
        occluded: &mut [bool],
    ) -> Option<Prediction> {
        if self.moving.is_empty() {
            return self.static_part.occluded_bundle_deferred(shape, probes, make_rays, occluded);
        }
        Some(predict_made_rays(self, shape, probes, make_rays, occluded))
    }
}
