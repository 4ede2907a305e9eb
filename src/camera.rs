//! The camera of the RAY format: pinhole or thin lens, horizontal field of view on 36 mm film.

use glam::Vec3;

use crate::math::Ray;
use crate::scene::format::CameraDescription;

/// Half the width of the film, millimetres: the format's lens is a lens on 36 mm film, so a
/// horizontal field of view `fov` and a focal length `focal` (mm) are related by
/// `focal = FILM_HALF_WIDTH_MM / tan(fov / 2)` ([`focal_from_fov`], [`fov_from_focal`]).
pub const FILM_HALF_WIDTH_MM: f32 = 18.0;

/// The focal length (mm) that frames a horizontal field of view of `fov` degrees on the film;
/// `fov` in (0, 180) gives a focal length in (0, ∞).
#[must_use]
pub fn focal_from_fov(fov: f32) -> f32 {
    FILM_HALF_WIDTH_MM / (fov.to_radians() / 2.0).tan()
}

/// The horizontal field of view (degrees) of a lens of focal length `focal` mm on the film;
/// `focal` > 0 gives a field of view in (0, 180).
#[must_use]
pub fn fov_from_focal(focal: f32) -> f32 {
    2.0 * (FILM_HALF_WIDTH_MM / focal).atan().to_degrees()
}

/// Maps film positions (in pixels, (0, 0) the top-left corner of the image) to primary rays.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    pub position: Vec3,
    /// Unit vectors of the camera frame in world space.
    pub right: Vec3,
    pub up: Vec3,
    pub forward: Vec3,
    /// Half-extent of the image plane at distance 1: horizontal, vertical.
    pub half_width: f32,
    pub half_height: f32,
    pub width: u32,
    pub height: u32,
    /// The thin lens for depth of field; `None` is a pinhole.
    pub lens: Option<Lens>,
}

/// A thin lens: rays start on a disc of `radius` (scene units) around the camera position and
/// pass through the point where the pinhole ray meets the plane of focus.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lens {
    pub radius: f32,
    /// Distance of the plane of focus along the viewing direction, scene units.
    pub focus_distance: f32,
}

impl Camera {
    /// Whether the camera has a lens of non-zero aperture (depth of field is sampled).
    #[must_use]
    pub fn has_lens(&self) -> bool {
        self.lens.is_some_and(|l| l.radius > 0.0)
    }

    /// A camera for an image of `width` × `height` pixels. The description must have been
    /// checked by the parser (non-degenerate view, fov in (0, 180)).
    #[must_use]
    pub fn new(description: &CameraDescription, width: u32, height: u32) -> Self {
        let forward = (description.look_at - description.position).normalize();
        let right = forward.cross(description.up).normalize();
        let up = right.cross(forward);
        let half_width = (description.fov.to_radians() / 2.0).tan();
        let half_height = half_width * height as f32 / width as f32;
        Self { position: description.position, right, up, forward, half_width, half_height, width, height, lens: None }
    }

    /// The direction (unit length) through the film position (`x`, `y`) in pixels.
    #[must_use]
    #[inline]
    pub fn direction(&self, x: f32, y: f32) -> Vec3 {
        let sx = (2.0 * x / self.width as f32 - 1.0) * self.half_width;
        let sy = (1.0 - 2.0 * y / self.height as f32) * self.half_height;
        (self.forward + sx * self.right + sy * self.up).normalize()
    }

    /// The pinhole ray through the film position (`x`, `y`) in pixels.
    #[must_use]
    #[inline]
    pub fn primary_ray(&self, x: f32, y: f32) -> Ray {
        Ray::new(self.position, self.direction(x, y))
    }

    /// The ray through (`x`, `y`) from the lens point `lens_sample` ∈ [0, 1)² (ignored for a
    /// pinhole): with α = 2π·u.x, d = R·√u.y, the origin is moved by (d·sin α, d·cos α) in
    /// the camera's right/up plane and the ray aims at the pinhole ray's point on the plane
    /// of focus, so that plane stays sharp.
    #[must_use]
    #[inline]
    pub fn lens_ray(&self, x: f32, y: f32, lens_sample: glam::Vec2) -> Ray {
        let direction = self.direction(x, y);
        match self.lens {
            Some(lens) if lens.radius > 0.0 => {
                let focus = self.position + direction * (lens.focus_distance / direction.dot(self.forward));
                let (sin, cos) = crate::sampling::warp::sin_cos_turns(lens_sample.x);
                let d = lens.radius * lens_sample.y.sqrt();
                let origin = self.position + d * sin * self.right + d * cos * self.up;
                Ray::new(origin, (focus - origin).normalize())
            }
            _ => Ray::new(self.position, direction),
        }
    }
}
