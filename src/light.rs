//! Light sources and where their shadow rays go (algorithms.md §3, "Soft shadows").

use glam::{Vec2, Vec3};

use crate::geometry::Motion;
use crate::math::orthonormal_basis;
use crate::sampling::warp::uniform_disc;

/// The shape of a light, which decides where its shadow rays aim.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LightShape {
    /// A point: one shadow ray.
    Point,
    /// A point light turned into a square of edge `size` by `<SoftShadows>`, facing the
    /// shaded point.
    Square { size: f32 },
    /// A sphere of `radius`: its disc that faces the shaded point is sampled uniformly.
    Sphere { radius: f32 },
    /// The parallelogram `corner + α·edge_x + β·edge_y`, α, β ∈ [0, 1).
    Rectangle { corner: Vec3, edge_x: Vec3, edge_y: Vec3 },
}

/// A light source. Lights do not fall off with distance (algorithms.md §1).
#[derive(Clone, Debug)]
pub struct Light {
    pub shape: LightShape,
    pub color: Vec3,
    /// The centre (for a rectangle, the centre of the parallelogram) when static, or the
    /// centre in the light's own frame (the origin) when `motion` is set.
    pub position: Vec3,
    /// Shadow rays per shaded point (1 for point lights).
    pub samples: u32,
    pub motion: Option<Motion>,
}

impl Light {
    /// A static point light.
    #[must_use]
    pub fn point(position: Vec3, color: Vec3) -> Self {
        Self { shape: LightShape::Point, color, position, samples: 1, motion: None }
    }

    /// The centre of the light at `time`.
    #[must_use]
    #[inline]
    pub fn center(&self, time: f32) -> Vec3 {
        match &self.motion {
            None => self.position,
            Some(m) => m.at(time).transform_point(self.position),
        }
    }

    /// Whether the light has an area to sample (and so more than one shadow ray).
    #[must_use]
    pub fn is_area(&self) -> bool {
        self.samples > 1 && self.has_area()
    }

    /// Whether the light's shape has an area (whatever its sample count).
    #[must_use]
    pub fn has_area(&self) -> bool {
        match self.shape {
            LightShape::Point => false,
            LightShape::Square { size } => size > 0.0,
            LightShape::Sphere { radius } => radius > 0.0,
            LightShape::Rectangle { .. } => true,
        }
    }

    /// The point a shadow ray from `from` aims at, for the sample `u` ∈ [0, 1)² of the
    /// light's area (the centre for a point light).
    ///
    /// - Sphere of centre C, radius r: with P = C − `from` and unit Lx, Ly ⊥ P,
    ///   `C + r·(x·Lx + y·Ly)` for (x, y) uniform on the unit disc (d = √ρ, α = 2π·u.x).
    /// - Square of edge s: `C + s·((u.x − ½)·Lx + (u.y − ½)·Ly)`, Lx, Ly ⊥ P.
    /// - Rectangle: `A + u.x·(B − A) + u.y·(D − A)`.
    #[must_use]
    #[inline]
    pub fn sample_point(&self, from: Vec3, time: f32, u: Vec2) -> Vec3 {
        self.sampler(from, time).point(u)
    }

    /// What [`Light::sample_point`] needs for every sample seen from `from` at `time` (the
    /// centre and the axes Lx, Ly ⊥ P), computed once for a whole shadow bundle.
    #[must_use]
    #[inline]
    pub fn sampler(&self, from: Vec3, time: f32) -> LightSampler {
        let center = self.center(time);
        let axes = match self.shape {
            LightShape::Sphere { .. } | LightShape::Square { .. } => orthonormal_basis((center - from).normalize_or(Vec3::Z)),
            LightShape::Point | LightShape::Rectangle { .. } => (Vec3::ZERO, Vec3::ZERO),
        };
        LightSampler { shape: self.shape, center, axes }
    }
}

/// A light as seen from one shaded point ([`Light::sampler`]).
#[derive(Clone, Copy, Debug)]
pub struct LightSampler {
    shape: LightShape,
    center: Vec3,
    axes: (Vec3, Vec3),
}

impl LightSampler {
    /// A ball (centre, radius) holding every point [`LightSampler::point`] returns (up to
    /// rounding).
    #[must_use]
    #[inline]
    pub fn bounding_ball(&self) -> (Vec3, f32) {
        match self.shape {
            LightShape::Point => (self.center, 0.0),
            LightShape::Sphere { radius } => (self.center, radius),
            LightShape::Square { size } => (self.center, size * std::f32::consts::FRAC_1_SQRT_2),
            LightShape::Rectangle { corner, edge_x, edge_y } => {
                (corner + 0.5 * (edge_x + edge_y), 0.5 * (edge_x + edge_y).length().max((edge_x - edge_y).length()))
            }
        }
    }

    /// The point of the light's area for the sample `u` ∈ [0, 1)² (see [`Light::sample_point`]).
    #[must_use]
    #[inline]
    pub fn point(&self, u: Vec2) -> Vec3 {
        let (center, (lx, ly)) = (self.center, self.axes);
        match self.shape {
            LightShape::Point => center,
            LightShape::Sphere { radius } => sphere_point(center, lx, ly, radius, u),
            LightShape::Square { size } => square_point(center, lx, ly, size, u),
            LightShape::Rectangle { corner, edge_x, edge_y } => rectangle_point(corner, edge_x, edge_y, u),
        }
    }

    /// [`LightSampler::point`] for every sample `(u_x[i], u_y[i])`, into `(x[i], y[i], z[i])`
    /// (the same values bit for bit), as structure-of-arrays lanes: the shape is matched once
    /// and each shape's loop has no branch, so the compiler vectorises it over samples.
    ///
    /// # Panics
    /// When the slices differ in length.
    #[inline(always)]
    pub fn points(&self, u_x: &[f32], u_y: &[f32], x: &mut [f32], y: &mut [f32], z: &mut [f32]) {
        let n = u_x.len();
        assert!(u_y.len() == n && x.len() == n && y.len() == n && z.len() == n, "points: lanes of different lengths");
        let (center, (lx, ly)) = (self.center, self.axes);
        match self.shape {
            LightShape::Point => fill(u_x, u_y, x, y, z, |_| center),
            LightShape::Sphere { radius } => fill(u_x, u_y, x, y, z, |u| sphere_point(center, lx, ly, radius, u)),
            LightShape::Square { size } => fill(u_x, u_y, x, y, z, |u| square_point(center, lx, ly, size, u)),
            LightShape::Rectangle { corner, edge_x, edge_y } => fill(u_x, u_y, x, y, z, |u| rectangle_point(corner, edge_x, edge_y, u)),
        }
    }
}

/// `(x[i], y[i], z[i]) = point((u_x[i], u_y[i]))` for every lane (all of equal length).
#[inline(always)]
fn fill(u_x: &[f32], u_y: &[f32], x: &mut [f32], y: &mut [f32], z: &mut [f32], point: impl Fn(Vec2) -> Vec3) {
    for ((((&ux, &uy), x), y), z) in u_x.iter().zip(u_y).zip(x.iter_mut()).zip(y.iter_mut()).zip(z.iter_mut()) {
        let p = point(Vec2::new(ux, uy));
        (*x, *y, *z) = (p.x, p.y, p.z);
    }
}

/// A sphere light's point: `center + radius·(x·lx + y·ly)` for (x, y) the disc point of `u`.
#[inline(always)]
fn sphere_point(center: Vec3, lx: Vec3, ly: Vec3, radius: f32, u: Vec2) -> Vec3 {
    let d = uniform_disc(u);
    center + radius * (d.x * lx + d.y * ly)
}

/// A square light's point: `center + size·((u.x − ½)·lx + (u.y − ½)·ly)`.
#[inline(always)]
fn square_point(center: Vec3, lx: Vec3, ly: Vec3, size: f32, u: Vec2) -> Vec3 {
    center + size * ((u.x - 0.5) * lx + (u.y - 0.5) * ly)
}

/// A rectangle light's point: `corner + u.x·edge_x + u.y·edge_y`.
#[inline(always)]
fn rectangle_point(corner: Vec3, edge_x: Vec3, edge_y: Vec3, u: Vec2) -> Vec3 {
    corner + u.x * edge_x + u.y * edge_y
}
