//! Materials (Phong + mirror + transmission) and their textures.

use std::sync::Arc;

use glam::{Vec2, Vec3};

/// A Phong surface with a reflected and a transmitted part (algorithms.md §1).
#[derive(Clone, Debug)]
pub struct Material {
    pub name: String,
    pub ambient: Vec3,
    pub diffuse: Vec3,
    pub specular: Vec3,
    pub exponent: f32,
    /// Mirror weight.
    pub reflection: Vec3,
    /// Gain on light sources seen in the mirror direction.
    pub reflection_highlight: f32,
    /// Rays of the blurry-reflection bundle (≤ 1: one exact ray).
    pub reflection_samples: u32,
    /// Edge of the square the reflection bundle is spread over (0: exact).
    pub reflection_dispersion: f32,
    /// Transmission weight.
    pub refraction: Vec3,
    /// Gain on light sources seen through the surface.
    pub refraction_highlight: f32,
    /// Rays of the translucency bundle (≤ 1: one exact ray).
    pub refraction_samples: u32,
    /// Edge of the square the refraction bundle is spread over, on entry (0: exact).
    pub refraction_dispersion: f32,
    /// Index of refraction of the material (the outside is vacuum, index 1).
    pub index: f32,
    /// Multiplies ambient and diffuse.
    pub texture: Option<Texture>,
}

/// A colour that varies over a surface.
#[derive(Clone, Debug)]
pub enum Texture {
    /// Two colours alternating on a 3-D grid of cubes of edge `scale`, in object space.
    Checker { scale: f32, colors: [Vec3; 2] },
    /// An image, sampled bilinearly at the texture coordinates, repeating.
    Bitmap(Arc<Bitmap>),
}

impl Texture {
    /// The texture's linear colour at a surface point with texture coordinates `uv` and
    /// object-space position `object_point`.
    #[must_use]
    pub fn color(&self, uv: Vec2, object_point: Vec3) -> Vec3 {
        match self {
            Texture::Checker { scale, colors } => {
                // A relative bias of 1e-3 cell keeps surfaces that lie exactly on a cell
                // boundary (a floor at y = 0) on one side instead of speckling between two.
                let cell = (object_point / *scale + Vec3::splat(1e-3)).floor();
                let parity = (cell.x as i64 + cell.y as i64 + cell.z as i64).rem_euclid(2);
                colors[parity as usize]
            }
            Texture::Bitmap(b) => b.sample(uv),
        }
    }
}

/// A decoded image in linear RGB; row 0 is the top of the image.
#[derive(Debug)]
pub struct Bitmap {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<Vec3>,
}

impl Bitmap {
    /// Bilinear lookup at `uv` (u to the right, v up: (0, 0) is the bottom-left corner, as in
    /// OBJ files), repeating outside [0, 1).
    #[must_use]
    pub fn sample(&self, uv: Vec2) -> Vec3 {
        let x = uv.x.rem_euclid(1.0) * self.width as f32 - 0.5;
        let y = (1.0 - uv.y).rem_euclid(1.0) * self.height as f32 - 0.5;
        let x0 = x.floor();
        let y0 = y.floor();
        let fx = x - x0;
        let fy = y - y0;
        let at = |xi: f32, yi: f32| {
            let xi = (xi as i64).rem_euclid(self.width as i64) as usize;
            let yi = (yi as i64).rem_euclid(self.height as i64) as usize;
            self.pixels[yi * self.width + xi]
        };
        let top = at(x0, y0).lerp(at(x0 + 1.0, y0), fx);
        let bottom = at(x0, y0 + 1.0).lerp(at(x0 + 1.0, y0 + 1.0), fx);
        top.lerp(bottom, fy)
    }
}

/// The sRGB transfer function, decoding: an 8-bit-style value in [0, 1] → linear.
#[must_use]
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The sRGB transfer function, encoding: linear in [0, 1] → sRGB value in [0, 1].
#[must_use]
pub fn linear_to_srgb(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.003_130_8 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}
