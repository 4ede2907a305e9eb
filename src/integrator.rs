//! Whitted ray tracing (algorithms.md §1), written once, generic over the accelerator.

use glam::Vec3;

use crate::accel::Accelerator;
use crate::geometry::SurfacePoint;
use crate::light::Light;
use crate::math::{spawn_ray, spawn_ray_to, Ray};
use crate::scene::Scene;

/// Paths whose weight falls below this stop (algorithms.md §1).
pub const MINIMUM_WEIGHT: f32 = 1.0 / 256.0;

/// Rays traced, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayCounts {
    pub primary: u64,
    pub shadow: u64,
    /// Reflected and refracted rays.
    pub secondary: u64,
}

impl RayCounts {
    #[must_use]
    pub fn total(&self) -> u64 {
        self.primary + self.shadow + self.secondary
    }

    pub fn add(&mut self, other: &Self) {
        self.primary += other.primary;
        self.shadow += other.shadow;
        self.secondary += other.secondary;
    }
}

/// Traces rays through a scene with one accelerator.
pub struct Integrator<'a, A: Accelerator> {
    pub scene: &'a Scene,
    pub accelerator: &'a A,
}

/// The direction of `d` reflected about the unit normal `n`.
#[must_use]
#[inline]
pub fn reflect(d: Vec3, n: Vec3) -> Vec3 {
    d - 2.0 * d.dot(n) * n
}

/// Refracts the unit direction `d` through a surface with unit normal `n` facing against
/// `d` (`d·n ≤ 0`), for the ratio `eta = n1 / n2` of the indices on the incoming and the
/// outgoing side (Snell: sin θ2 = eta · sin θ1). Returns `None` when total internal
/// reflection occurs (sin θ2 > 1); otherwise a unit direction.
#[must_use]
#[inline]
pub fn refract(d: Vec3, n: Vec3, eta: f32) -> Option<Vec3> {
    let cos_i = -d.dot(n);
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i).max(0.0);
    if sin2_t > 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    Some((eta * d + (eta * cos_i - cos_t) * n).normalize())
}

impl<'a, A: Accelerator> Integrator<'a, A> {
    #[must_use]
    pub fn new(scene: &'a Scene, accelerator: &'a A) -> Self {
        Self { scene, accelerator }
    }

    /// The radiance arriving along a primary ray.
    pub fn trace_primary(&self, ray: &Ray, counts: &mut RayCounts) -> Vec3 {
        counts.primary += 1;
        self.trace(ray, 0, 1.0, counts)
    }

    /// The radiance along `ray` at recursion `depth`; `weight` is the path's weight so far.
    fn trace(&self, ray: &Ray, depth: u32, weight: f32, counts: &mut RayCounts) -> Vec3 {
        match self.accelerator.intersect(ray) {
            None => self.scene.settings.background,
            Some(hit) => {
                let surface = self.scene.geometry.surface(ray, &hit);
                self.shade(ray, &surface, depth, weight, counts)
            }
        }
    }

    fn shade(&self, ray: &Ray, s: &SurfacePoint, depth: u32, weight: f32, counts: &mut RayCounts) -> Vec3 {
        let material = &self.scene.materials[s.material as usize];
        let d = ray.direction.normalize();
        let view = -d;
        // Normals facing the incoming ray.
        let outside = s.geometric_normal.dot(d) < 0.0;
        let geometric_normal = if outside { s.geometric_normal } else { -s.geometric_normal };
        let mut normal = if outside { s.shading_normal } else { -s.shading_normal };
        if normal.dot(view) < 0.0 {
            // An interpolated normal that faces away from the viewer: use the true one.
            normal = geometric_normal;
        }
        let texture = material.texture.as_ref().map_or(Vec3::ONE, |t| t.color(s.uv, s.object_point));
        let mut color = material.ambient * texture;
        let diffuse = material.diffuse * texture;
        let has_specular = material.specular != Vec3::ZERO;
        if diffuse != Vec3::ZERO || has_specular {
            for light in &self.scene.lights {
                let Light::Point { position, color: light_color } = *light;
                let to_light = position - s.point;
                let l = to_light.normalize_or_zero();
                let n_dot_l = normal.dot(l);
                // A light behind the surface contributes nothing; skip its shadow ray.
                if n_dot_l <= 0.0 {
                    continue;
                }
                counts.shadow += 1;
                if self.accelerator.occluded(&spawn_ray_to(s.point, geometric_normal, position, ray.time)) {
                    continue;
                }
                color += light_color * diffuse * n_dot_l;
                if has_specular {
                    let r = reflect(-l, normal);
                    color += light_color * material.specular * r.dot(view).max(0.0).powf(material.exponent);
                }
            }
        }
        if depth >= self.scene.settings.depth {
            return color;
        }
        let mut reflected_weight = material.reflection;
        let mut refracted = Vec3::ZERO;
        if material.refraction != Vec3::ZERO {
            // Entering when the ray meets the outside of the surface.
            let eta = if outside { 1.0 / material.index } else { material.index };
            match refract(d, normal, eta) {
                Some(t) => {
                    let w = weight * material.refraction.max_element();
                    if w >= MINIMUM_WEIGHT {
                        let child = spawn_ray(s.point, geometric_normal, t, ray.time);
                        counts.secondary += 1;
                        refracted =
                            material.refraction * self.trace_with_highlight(&child, material.refraction_highlight, material.exponent, depth, w, counts);
                    }
                }
                // Total internal reflection: the transmitted energy goes into the mirror ray.
                None => reflected_weight += material.refraction,
            }
        }
        let mut reflected = Vec3::ZERO;
        if reflected_weight != Vec3::ZERO {
            let w = weight * reflected_weight.max_element();
            if w >= MINIMUM_WEIGHT {
                let child = spawn_ray(s.point, geometric_normal, reflect(d, normal), ray.time);
                counts.secondary += 1;
                reflected = reflected_weight
                    * self.trace_with_highlight(&child, material.reflection_highlight, material.exponent, depth, w, counts);
            }
        }
        color + reflected + refracted
    }

    /// Traces a secondary ray and adds `highlight` × the light sources it passes before its
    /// hit: each light whose projection on the ray lies before the hit adds
    /// `highlight · color · max(0, d·L)^exponent` (the Phong lobe of the material around the
    /// ray, so a lamp shows as a bright spot in a mirror ball).
    fn trace_with_highlight(&self, ray: &Ray, highlight: f32, exponent: f32, depth: u32, weight: f32, counts: &mut RayCounts) -> Vec3 {
        let hit = self.accelerator.intersect(ray);
        let mut color = match &hit {
            None => self.scene.settings.background,
            Some(h) => {
                let surface = self.scene.geometry.surface(ray, h);
                self.shade(ray, &surface, depth + 1, weight, counts)
            }
        };
        if highlight > 0.0 {
            let d = ray.direction.normalize();
            let hit_distance = hit.map_or(f32::INFINITY, |h| h.t * ray.direction.length());
            for light in &self.scene.lights {
                let to_light = light.position() - ray.origin;
                let along = to_light.dot(d);
                if along <= 0.0 || along >= hit_distance {
                    continue;
                }
                let cosine = along / to_light.length();
                color += highlight * light.color() * cosine.powf(exponent);
            }
        }
        color
    }
}
