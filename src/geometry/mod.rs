//! The scene's shapes in world space, with the exact ray tests every accelerator shares.
//!
//! A primitive is named by a [`PrimitiveId`]: the index of its object in [`Geometry::objects`]
//! and, for meshes, the index of the triangle. Every backend reports hits with these ids, so
//! the hits of different backends can be compared directly.

pub mod motion;
pub mod plane;
pub mod sphere;
pub mod triangle;

pub use motion::Motion;

use glam::{Vec2, Vec3};

use crate::math::{Aabb, Ray, RigidTransform};

/// Names one primitive: a triangle of a mesh or a whole sphere (`index` 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PrimitiveId {
    pub object: u32,
    pub index: u32,
}

/// What an accelerator reports: the distance and which primitive was hit, nothing more.
/// Shading data is computed afterwards from these by [`Geometry::surface`].
///
/// For triangles `u`, `v` are the barycentric weights of the second and third vertex
/// (the hit point is `(1 − u − v)·A + u·B + v·C`); for spheres both are 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub primitive: PrimitiveId,
    pub u: f32,
    pub v: f32,
}

/// A triangle mesh in world space. `normals` and `uvs`, when present, are indexed like
/// `positions`.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub positions: Vec<Vec3>,
    pub normals: Option<Vec<Vec3>>,
    pub uvs: Option<Vec<Vec2>>,
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// The three corners of triangle `index`.
    #[must_use]
    #[inline]
    pub fn corners(&self, index: u32) -> [Vec3; 3] {
        let [a, b, c] = self.triangles[index as usize];
        [self.positions[a as usize], self.positions[b as usize], self.positions[c as usize]]
    }
}

/// A sphere of `radius` around `center`; `world_from_object` is the placement of the
/// file's sphere (centred at the origin), kept for its texture coordinates.
#[derive(Clone, Copy, Debug)]
pub struct Sphere {
    pub center: Vec3,
    pub radius: f32,
    pub world_from_object: RigidTransform,
}

/// The shape of one scene object.
#[derive(Clone, Debug)]
pub enum Shape {
    Mesh(Mesh),
    Sphere(Sphere),
}

/// One scene object: a shape and the index of its material.
///
/// A static object's shape is in world space. A moving object's shape is in its own object
/// space and `motion` places it at each instant; rigid motion keeps ray parameters, so a
/// ray is tested by moving it into object space at its time.
#[derive(Clone, Debug)]
pub struct Object {
    pub shape: Shape,
    pub material: u32,
    /// Object space of the checker texture: `object_from_world` of the file's object
    /// (identity for a moving object, whose shape is already in object space).
    pub object_from_world: RigidTransform,
    pub motion: Option<Motion>,
}

impl Object {
    /// `ray` in the frame the shape is stored in: itself for a static object, the object
    /// space at `ray.time` for a moving one. `t` means the same point in both.
    #[must_use]
    #[inline]
    pub fn local_ray(&self, ray: &Ray) -> Ray {
        match &self.motion {
            None => *ray,
            Some(m) => {
                let object_from_world = m.at(ray.time).inverse();
                Ray {
                    origin: object_from_world.transform_point(ray.origin),
                    direction: object_from_world.transform_vector(ray.direction),
                    ..*ray
                }
            }
        }
    }

    /// Bounds of the primitive `index` in the stored frame (see [`Object::local_ray`]).
    #[must_use]
    pub fn local_primitive_bounds(&self, index: u32) -> Aabb {
        match &self.shape {
            Shape::Mesh(m) => Aabb::from_points(m.corners(index)),
            Shape::Sphere(s) => Aabb::new(s.center - Vec3::splat(s.radius), s.center + Vec3::splat(s.radius)),
        }
    }
}

/// Local shading data at a hit, computed once from a [`Hit`].
#[derive(Clone, Copy, Debug)]
pub struct SurfacePoint {
    /// The point on the surface (from barycentrics, not `origin + t·direction`).
    pub point: Vec3,
    /// Unit geometric normal, as the shape defines it (outward for spheres, by winding for
    /// triangles): not flipped toward the ray.
    pub geometric_normal: Vec3,
    /// Unit interpolated normal (the geometric one without vertex normals), on the same side
    /// as `geometric_normal`.
    pub shading_normal: Vec3,
    /// Texture coordinates ((0, 0) when the shape has none).
    pub uv: Vec2,
    /// The point in the object's own frame (for solid textures).
    pub object_point: Vec3,
    pub material: u32,
    /// The size of the numbers `point` was computed from (largest absolute vertex or centre
    /// coordinate, plus the radius): the scale of its rounding error, for
    /// [`crate::math::offset_ray_origin`].
    pub magnitude: f32,
}

/// All shapes of a scene.
#[derive(Clone, Debug, Default)]
pub struct Geometry {
    pub objects: Vec<Object>,
    /// The instants rays may have (the open shutter); moving objects are bounded over it.
    pub time_range: (f32, f32),
}

impl Geometry {
    /// Number of primitives (triangles + spheres).
    #[must_use]
    pub fn primitive_count(&self) -> usize {
        self.objects
            .iter()
            .map(|o| match &o.shape {
                Shape::Mesh(m) => m.triangles.len(),
                Shape::Sphere(_) => 1,
            })
            .sum()
    }

    /// Every primitive id, objects in order, triangles in order.
    pub fn primitives(&self) -> impl Iterator<Item = PrimitiveId> + '_ {
        self.objects.iter().enumerate().flat_map(|(object, o)| {
            let count = match &o.shape {
                Shape::Mesh(m) => m.triangles.len() as u32,
                Shape::Sphere(_) => 1,
            };
            (0..count).map(move |index| PrimitiveId { object: object as u32, index })
        })
    }

    /// Whether any object moves.
    #[must_use]
    pub fn has_motion(&self) -> bool {
        self.objects.iter().any(|o| o.motion.is_some())
    }

    /// World-space bounding box of one primitive; for a moving object, a box that contains
    /// it at every instant of [`Geometry::time_range`].
    #[must_use]
    pub fn primitive_bounds(&self, id: PrimitiveId) -> Aabb {
        let object = &self.objects[id.object as usize];
        let local = object.local_primitive_bounds(id.index);
        match &object.motion {
            None => local,
            Some(m) => {
                let center = local.center();
                let radius = 0.5 * local.extent().length();
                m.bounds(center, radius, self.time_range.0, self.time_range.1)
            }
        }
    }

    /// Bounding box of the whole scene.
    #[must_use]
    pub fn bounds(&self) -> Aabb {
        self.primitives().fold(Aabb::EMPTY, |b, id| b.union(self.primitive_bounds(id)))
    }

    /// Exact test of one primitive (the watertight triangle test, the robust sphere test):
    /// the hit with `t` in (`ray.t_min`, `ray.t_max`), if any.
    #[must_use]
    #[inline]
    pub fn intersect_primitive(&self, id: PrimitiveId, ray: &Ray) -> Option<Hit> {
        let object = &self.objects[id.object as usize];
        let local = object.local_ray(ray);
        let ray = &local;
        match &object.shape {
            Shape::Mesh(m) => {
                let [a, b, c] = m.corners(id.index);
                triangle::intersect_watertight(ray, a, b, c).map(|(t, u, v)| Hit { t, primitive: id, u, v })
            }
            Shape::Sphere(s) => sphere::intersect(ray, s.center, s.radius).map(|t| Hit { t, primitive: id, u: 0.0, v: 0.0 }),
        }
    }

    /// Shading data for a hit of `ray` reported by any backend.
    #[must_use]
    pub fn surface(&self, ray: &Ray, hit: &Hit) -> SurfacePoint {
        let object = &self.objects[hit.primitive.object as usize];
        let local = self.local_surface(&object.local_ray(ray), hit);
        match &object.motion {
            None => local,
            Some(m) => {
                let world_from_object = m.at(ray.time);
                let point = world_from_object.transform_point(local.point);
                SurfacePoint {
                    point,
                    geometric_normal: world_from_object.transform_vector(local.geometric_normal),
                    shading_normal: world_from_object.transform_vector(local.shading_normal),
                    magnitude: local.magnitude.max(point.abs().max_element()),
                    ..local
                }
            }
        }
    }

    /// [`Geometry::surface`] in the frame the object's shape is stored in.
    fn local_surface(&self, ray: &Ray, hit: &Hit) -> SurfacePoint {
        let object = &self.objects[hit.primitive.object as usize];
        match &object.shape {
            Shape::Mesh(m) => {
                let [ia, ib, ic] = m.triangles[hit.primitive.index as usize];
                let (a, b, c) = (m.positions[ia as usize], m.positions[ib as usize], m.positions[ic as usize]);
                let w = 1.0 - hit.u - hit.v;
                let point = w * a + hit.u * b + hit.v * c;
                let geometric_normal = (b - a).cross(c - a).normalize_or(Vec3::Y);
                let shading_normal = match &m.normals {
                    Some(n) => {
                        let s = (w * n[ia as usize] + hit.u * n[ib as usize] + hit.v * n[ic as usize]).normalize_or(geometric_normal);
                        if s.dot(geometric_normal) < 0.0 {
                            -s
                        } else {
                            s
                        }
                    }
                    None => geometric_normal,
                };
                let uv = match &m.uvs {
                    Some(t) => w * t[ia as usize] + hit.u * t[ib as usize] + hit.v * t[ic as usize],
                    None => Vec2::ZERO,
                };
                SurfacePoint {
                    point,
                    geometric_normal,
                    shading_normal,
                    uv,
                    object_point: object.object_from_world.transform_point(point),
                    material: object.material,
                    magnitude: a.abs().max(b.abs()).max(c.abs()).max_element(),
                }
            }
            Shape::Sphere(s) => {
                // The ray parameter only locates the point; it is then projected onto the sphere.
                let normal = (ray.point_at(hit.t) - s.center).normalize_or(Vec3::Y);
                let point = s.center + s.radius * normal;
                let object_normal = s.world_from_object.inverse().transform_vector(normal);
                SurfacePoint {
                    point,
                    geometric_normal: normal,
                    shading_normal: normal,
                    uv: sphere::longitude_latitude(object_normal),
                    object_point: object.object_from_world.transform_point(point),
                    material: object.material,
                    magnitude: s.center.abs().max_element() + s.radius,
                }
            }
        }
    }
}
