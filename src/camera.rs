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

/// The number of lanes of [`Camera::lens_rays`].
pub const LENS_RAY_LANES: usize = 8;

/// [`LENS_RAY_LANES`] rays through a thin lens as structure-of-arrays lanes: lane `i`'s origin
/// is `(origin[0][i], origin[1][i], origin[2][i])`, its direction likewise.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LensRays {
    pub origin: [[f32; LENS_RAY_LANES]; 3],
    pub direction: [[f32; LENS_RAY_LANES]; 3],
}

impl LensRays {
    /// Lane `lane` as a ray (unbounded, at time 0, as [`Camera::lens_ray`] makes it).
    #[must_use]
    #[inline]
    pub fn ray(&self, lane: usize) -> Ray {
        let [ox, oy, oz] = self.origin;
        let [dx, dy, dz] = self.direction;
        Ray::new(Vec3::new(ox[lane], oy[lane], oz[lane]), Vec3::new(dx[lane], dy[lane], dz[lane]))
    }
}

impl Camera {
    /// [`Camera::lens_ray`] for [`LENS_RAY_LANES`] film positions (`x[i]`, `y[i]`) and lens
    /// samples (`u[i]`, `v[i]`) at once, the same rays bit for bit: one loop over the lanes
    /// without calls or branches, compiled for AVX2 as well and chosen at run time. The camera
    /// must have a lens ([`Camera::has_lens`]); without one it returns `None`.
    #[must_use]
    #[inline]
    pub fn lens_rays(
        &self,
        x: &[f32; LENS_RAY_LANES],
        y: &[f32; LENS_RAY_LANES],
        u: &[f32; LENS_RAY_LANES],
        v: &[f32; LENS_RAY_LANES],
    ) -> Option<LensRays> {
        let lens = self.lens.filter(|lens| lens.radius > 0.0)?;
        Some(lens_ray_lanes(self, lens, [x, y, u, v]))
    }
}

/// [`Camera::lens_rays`]: each lane the single-precision operations of [`Camera::lens_ray`]
/// in glam's order (`a + s·b` component by component; `normalize` as × 1/√((x·x + y·y) +
/// z·z)), so every version gives the same bits.
#[multiversion::multiversion(targets("x86_64+avx2"))]
fn lens_ray_lanes(camera: &Camera, lens: Lens, samples: [&[f32; LENS_RAY_LANES]; 4]) -> LensRays {
    let [x, y, u, v] = samples;
    let Camera { position: p, right: r, up, forward: f, half_width, half_height, .. } = *camera;
    let (width, height) = (camera.width as f32, camera.height as f32);
    let mut out = LensRays::default();
    for lane in 0..LENS_RAY_LANES {
        // `direction`: the film point, normalised.
        let sx = (2.0 * x[lane] / width - 1.0) * half_width;
        let sy = (1.0 - 2.0 * y[lane] / height) * half_height;
        let (fx, fy, fz) = (f.x + sx * r.x + sy * up.x, f.y + sx * r.y + sy * up.y, f.z + sx * r.z + sy * up.z);
        let reciprocal = 1.0 / (fx * fx + fy * fy + fz * fz).sqrt();
        let (dx, dy, dz) = (fx * reciprocal, fy * reciprocal, fz * reciprocal);
        // The focus point.
        let scale = lens.focus_distance / (dx * f.x + dy * f.y + dz * f.z);
        let (cx, cy, cz) = (p.x + dx * scale, p.y + dy * scale, p.z + dz * scale);
        // The lens point.
        let (sin, cos) = crate::sampling::warp::sin_cos_turns(u[lane]);
        let d = lens.radius * v[lane].sqrt();
        let (along_right, along_up) = (d * sin, d * cos);
        let (ox, oy, oz) = (
            p.x + along_right * r.x + along_up * up.x,
            p.y + along_right * r.y + along_up * up.y,
            p.z + along_right * r.z + along_up * up.z,
        );
        let (ex, ey, ez) = (cx - ox, cy - oy, cz - oz);
        let reciprocal = 1.0 / (ex * ex + ey * ey + ez * ez).sqrt();
        (out.origin[0][lane], out.origin[1][lane], out.origin[2][lane]) = (ox, oy, oz);
        (out.direction[0][lane], out.direction[1][lane], out.direction[2][lane]) = (ex * reciprocal, ey * reciprocal, ez * reciprocal);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::format::CameraDescription;

    /// [`Camera::lens_rays`] (in the version the processor runs, AVX2 where it has it) gives
    /// [`Camera::lens_ray`]'s rays bit for bit: cameras looking along and across the axes,
    /// narrow and wide, film positions over and beyond the image, lens samples at 0, 1 and
    /// the quarter turns; a pinhole gives `None`.
    #[test]
    fn lens_ray_lanes_are_the_lens_rays_one_by_one() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut random = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        let views = [
            (Vec3::new(0.0, 2.0, -10.0), Vec3::ZERO, 40.0),
            (Vec3::new(34.0, 5.0, -38.0), Vec3::new(0.0, 3.0, 2.0), 90.0),
            (Vec3::new(-3.0, 80.0, 1.0), Vec3::new(0.5, 0.0, 0.2), 8.0),
        ];
        let mut checked = 0;
        for (position, look_at, fov) in views {
            let description = CameraDescription { position, look_at, up: Vec3::Y, fov, ..CameraDescription::default() };
            let pinhole = Camera::new(&description, 320, 240);
            let lanes = [0.0f32; LENS_RAY_LANES];
            assert_eq!(pinhole.lens_rays(&lanes, &lanes, &lanes, &lanes), None);
            for (radius, focus_distance) in [(0.9, 41.0), (0.05, 3.0), (12.0, 300.0)] {
                let camera = Camera { lens: Some(Lens { radius, focus_distance }), ..pinhole };
                for round in 0..200 {
                    let edges = [0.0, 1.0, 0.25, 0.5, 0.75, 1.0 - f32::EPSILON / 2.0];
                    let x: [f32; LENS_RAY_LANES] = std::array::from_fn(|_| random() * 340.0 - 10.0);
                    let y: [f32; LENS_RAY_LANES] = std::array::from_fn(|_| random() * 260.0 - 10.0);
                    let u: [f32; LENS_RAY_LANES] =
                        std::array::from_fn(|lane| if round % 4 == 0 { edges[lane % edges.len()] } else { random() });
                    let v: [f32; LENS_RAY_LANES] =
                        std::array::from_fn(|lane| if round % 4 == 1 { edges[(lane + 1) % edges.len()] } else { random() });
                    let rays = camera.lens_rays(&x, &y, &u, &v).expect("a lens");
                    for lane in 0..LENS_RAY_LANES {
                        let one = camera.lens_ray(x[lane], y[lane], glam::Vec2::new(u[lane], v[lane]));
                        let lanes = rays.ray(lane);
                        let bits = |r: &Ray| {
                            (r.origin.to_array().map(f32::to_bits), r.direction.to_array().map(f32::to_bits), r.t_min, r.t_max, r.time)
                        };
                        assert_eq!(
                            bits(&lanes),
                            bits(&one),
                            "fov {fov}, lens {radius}, film ({}, {}), lens sample ({}, {})",
                            x[lane],
                            y[lane],
                            u[lane],
                            v[lane]
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert_eq!(checked, 3 * 3 * 200 * LENS_RAY_LANES);
    }
}
