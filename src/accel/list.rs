//! Brute force: every ray against every primitive. Slow, simple and the reference the
//! other backends are tested against.

use crate::accel::Accelerator;
use crate::geometry::{sphere, triangle, Geometry, Hit, PrimitiveId, Shape};
use crate::math::Ray;

/// The brute-force backend: borrows the geometry, builds nothing.
pub struct ListAccelerator<'g> {
    geometry: &'g Geometry,
}

impl<'g> ListAccelerator<'g> {
    #[must_use]
    pub fn new(geometry: &'g Geometry) -> Self {
        Self { geometry }
    }

    fn search(&self, ray: &Ray, any: bool) -> Option<Hit> {
        let k = triangle::WatertightRay::new(ray.direction);
        let mut closest: Option<Hit> = None;
        let mut ray = *ray;
        for (object_index, object) in self.geometry.objects.iter().enumerate() {
            let mut local = object.local_ray(&ray);
            let k = if object.motion.is_some() { triangle::WatertightRay::new(local.direction) } else { k };
            match &object.shape {
                Shape::Mesh(mesh) => {
                    for (index, &[a, b, c]) in mesh.triangles.iter().enumerate() {
                        let (pa, pb, pc) = (mesh.positions[a as usize], mesh.positions[b as usize], mesh.positions[c as usize]);
                        if let Some((t, u, v)) = triangle::intersect_watertight_prepared(&local, &k, pa, pb, pc) {
                            let primitive = PrimitiveId { object: object_index as u32, index: index as u32 };
                            closest = Some(Hit { t, primitive, u, v });
                            if any {
                                return closest;
                            }
                            ray.t_max = t;
                            local.t_max = t;
                        }
                    }
                }
                Shape::Sphere(s) => {
                    if let Some(t) = sphere::intersect(&local, s.center, s.radius) {
                        let primitive = PrimitiveId { object: object_index as u32, index: 0 };
                        closest = Some(Hit { t, primitive, u: 0.0, v: 0.0 });
                        if any {
                            return closest;
                        }
                        ray.t_max = t;
                        local.t_max = t;
                    }
                }
            }
        }
        closest
    }
}

impl Accelerator for ListAccelerator<'_> {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.search(ray, false)
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.search(ray, true).is_some()
    }
}
