//! Arbitrary output variables (AOVs): what each pixel's primary rays first meet, gathered
//! beside the colour when asked for (`--aov`, and `--denoise`, which needs albedo and normal).
//!
//! Per pixel, over its primary samples (every sample of the pixel, adaptive batches included):
//!
//! - `depth` (`depth.Z`): the smallest distance, along the ray from its origin (the eye, or the
//!   lens point with depth of field), to the first surface any primary sample hits; `+∞` when
//!   none hits. The nearest, not the mean: a mean of the two sides of a silhouette is a depth
//!   where nothing is.
//! - `normal` (`normal.X/Y/Z`): the mean world-space shading normal at the first hit, turned to
//!   face the ray (as shading uses it); a sample that misses counts as zero. Unit inside a
//!   surface, shorter across an edge or a silhouette (the convention of OIDN's normal input).
//! - `albedo` (`albedo.R/G/B`): the mean diffuse colour at the first hit (the material's
//!   `diffuse` × its texture); a sample that misses counts as the background clamped to [0, 1].
//! - `position` (`position.X/Y/Z`): the mean world-space first-hit point over the samples that
//!   hit; zero when none hits.
//! - `samples` (`samples.Y`): the pixel's primary samples (adaptive sampling's count).
//! - `variance` (`variance.Y`): the estimated variance of the pixel's mean luminance, `s² / n`
//!   (the square of [`PixelEstimate::standard_error`]); 0 with fewer than 2 samples, where there
//!   is no estimate.
//! - `motion` (`motion.X/Y`): the mean screen-space motion of the first-hit point over the open
//!   shutter, in pixels (x right, y down): where the pinhole camera sees the object's point at
//!   the shutter's close minus where it sees it at its open; zero for static objects and misses.

use arrayvec::ArrayVec;
use glam::{Vec2, Vec3};

use crate::camera::Camera;
use crate::geometry::{Hit, SurfacePoint};
use crate::math::Ray;
use crate::render::PixelEstimate;
use crate::scene::Scene;

/// One AOV, as `--aov` names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Aov {
    Depth,
    Normal,
    Albedo,
    Position,
    Samples,
    Variance,
    Motion,
}

impl Aov {
    /// Every AOV, in the order of the documentation (and of the EXR's layers).
    pub const ALL: [Aov; 7] = [Aov::Depth, Aov::Normal, Aov::Albedo, Aov::Position, Aov::Samples, Aov::Variance, Aov::Motion];

    /// The name on the command line, and the layer's name in the EXR.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Aov::Depth => "depth",
            Aov::Normal => "normal",
            Aov::Albedo => "albedo",
            Aov::Position => "position",
            Aov::Samples => "samples",
            Aov::Variance => "variance",
            Aov::Motion => "motion",
        }
    }

    /// The layer's channels (the EXR names them `LAYER.CHANNEL`).
    #[must_use]
    pub fn channels(self) -> &'static [&'static str] {
        match self {
            Aov::Depth => &["Z"],
            Aov::Normal | Aov::Position => &["X", "Y", "Z"],
            Aov::Albedo => &["R", "G", "B"],
            Aov::Samples | Aov::Variance => &["Y"],
            Aov::Motion => &["X", "Y"],
        }
    }

    /// Parses `--aov a,b,c`: each name once, in the order given (a repeated name is kept once).
    ///
    /// # Errors
    /// An unknown or empty name, with the list of the valid ones.
    pub fn parse_list(text: &str) -> Result<Vec<Aov>, String> {
        let mut out = Vec::new();
        for name in text.split(',').map(str::trim) {
            let aov = Self::ALL.into_iter().find(|a| a.name() == name).ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|a| a.name()).collect();
                format!("--aov {text}: unknown AOV \"{name}\" (expected one or more of: {}, comma-separated)", names.join(", "))
            })?;
            if !out.contains(&aov) {
                out.push(aov);
            }
        }
        Ok(out)
    }

    /// The values of this AOV at `pixel`, one per channel.
    #[must_use]
    pub fn values(self, pixel: &AovPixel) -> ArrayVec<f32, 3> {
        match self {
            Aov::Depth => [pixel.depth].into_iter().collect(),
            Aov::Normal => pixel.normal.to_array().into(),
            Aov::Albedo => pixel.albedo.to_array().into(),
            Aov::Position => pixel.position.to_array().into(),
            Aov::Samples => [pixel.samples as f32].into_iter().collect(),
            Aov::Variance => [pixel.variance].into_iter().collect(),
            Aov::Motion => pixel.motion.to_array().into_iter().collect(),
        }
    }
}

/// The AOVs of one pixel (see the module's documentation for each).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AovPixel {
    pub depth: f32,
    pub normal: Vec3,
    pub albedo: Vec3,
    pub position: Vec3,
    pub samples: u32,
    pub variance: f32,
    pub motion: Vec2,
}

impl Default for AovPixel {
    fn default() -> Self {
        Self {
            depth: f32::INFINITY,
            normal: Vec3::ZERO,
            albedo: Vec3::ZERO,
            position: Vec3::ZERO,
            samples: 0,
            variance: 0.0,
            motion: Vec2::ZERO,
        }
    }
}

/// The AOVs of an image, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct AovImages {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<AovPixel>,
}

impl AovImages {
    /// An image of [`AovPixel::default`] (what a pixel that was not rendered holds).
    #[must_use]
    pub fn new(width: u32, height: u32) -> Self {
        Self { width, height, pixels: vec![AovPixel::default(); width as usize * height as usize] }
    }

    /// The albedo image (for the denoiser).
    #[must_use]
    pub fn albedo(&self) -> Vec<Vec3> {
        self.pixels.iter().map(|p| p.albedo).collect()
    }

    /// The normal image (for the denoiser).
    #[must_use]
    pub fn normal(&self) -> Vec<Vec3> {
        self.pixels.iter().map(|p| p.normal).collect()
    }
}

/// A pixel's running sums while its samples are traced.
#[derive(Clone, Copy, Debug, Default)]
pub struct AovAccumulator {
    samples: u32,
    hits: u32,
    nearest: Option<f32>,
    normal: Vec3,
    albedo: Vec3,
    position: Vec3,
    motion: Vec2,
}

impl AovAccumulator {
    /// A primary ray that meets nothing.
    #[inline]
    pub fn add_miss(&mut self, background: Vec3) {
        self.samples += 1;
        self.albedo += background.clamp(Vec3::ZERO, Vec3::ONE);
    }

    /// A primary ray `ray` whose first hit is `hit`, with the shading data `surface`.
    #[inline]
    pub fn add_hit(&mut self, scene: &Scene, ray: &Ray, hit: &Hit, surface: &SurfacePoint) {
        self.samples += 1;
        self.hits += 1;
        let distance = hit.t * ray.direction.length();
        self.nearest = Some(self.nearest.map_or(distance, |d| d.min(distance)));
        let d = ray.direction.normalize();
        // As shading turns it: toward the incoming ray, the geometric normal when the
        // interpolated one faces away.
        let outside = surface.geometric_normal.dot(d) < 0.0;
        let geometric_normal = if outside { surface.geometric_normal } else { -surface.geometric_normal };
        let mut normal = if outside { surface.shading_normal } else { -surface.shading_normal };
        if normal.dot(-d) < 0.0 {
            normal = geometric_normal;
        }
        self.normal += normal;
        let material = &scene.materials[surface.material as usize];
        let texture = material.texture.as_ref().map_or(Vec3::ONE, |t| t.color(surface.uv, surface.object_point));
        self.albedo += material.diffuse * texture;
        self.position += surface.point;
        if let Some(motion) = &scene.geometry.objects[hit.primitive.object as usize].motion {
            let (open, close) = scene.geometry.time_range;
            let local = motion.at(ray.time).inverse().transform_point(surface.point);
            let from = project(&scene.camera, motion.at(open).transform_point(local));
            let to = project(&scene.camera, motion.at(close).transform_point(local));
            if let (Some(from), Some(to)) = (from, to) {
                self.motion += to - from;
            }
        }
    }

    /// The pixel's AOVs, with `estimate` (the same samples' colour statistics) for `samples`
    /// and `variance`.
    #[must_use]
    pub fn finish(&self, estimate: &PixelEstimate) -> AovPixel {
        let per_sample = if self.samples == 0 { 0.0 } else { 1.0 / self.samples as f32 };
        let standard_error = estimate.standard_error();
        AovPixel {
            depth: self.nearest.unwrap_or(f32::INFINITY),
            normal: self.normal * per_sample,
            albedo: self.albedo * per_sample,
            position: if self.hits == 0 { Vec3::ZERO } else { self.position / self.hits as f32 },
            samples: estimate.count(),
            variance: if standard_error.is_finite() { (standard_error * standard_error) as f32 } else { 0.0 },
            motion: self.motion * per_sample,
        }
    }
}

/// Where the pinhole camera sees the world point `point`, in film pixels (x right, y down);
/// `None` behind the camera.
#[must_use]
pub fn project(camera: &Camera, point: Vec3) -> Option<Vec2> {
    let d = point - camera.position;
    let z = d.dot(camera.forward);
    if z <= 0.0 {
        return None;
    }
    let sx = d.dot(camera.right) / z / camera.half_width;
    let sy = d.dot(camera.up) / z / camera.half_height;
    Some(Vec2::new((sx + 1.0) * 0.5 * camera.width as f32, (1.0 - sy) * 0.5 * camera.height as f32))
}

/// The EXR channels of `aovs` from `images`: `LAYER.CHANNEL` names ([`Aov::name`],
/// [`Aov::channels`]), each one value per pixel row by row, for
/// [`crate::film::Film::write_exr_with_channels`].
#[must_use]
pub fn exr_channels(images: &AovImages, aovs: &[Aov]) -> Vec<(String, Vec<f32>)> {
    let mut out = Vec::new();
    for &aov in aovs {
        for (c, channel) in aov.channels().iter().enumerate() {
            out.push((format!("{}.{channel}", aov.name()), images.pixels.iter().map(|p| aov.values(p)[c]).collect()));
        }
    }
    out
}

/// Where the PNG of `aov` goes beside the PNG `output`: `out.png` → `out.depth.png`.
#[must_use]
pub fn png_path(output: &std::path::Path, aov: Aov) -> std::path::PathBuf {
    let stem = output.file_stem().map_or_else(|| "out".into(), |s| s.to_string_lossy().into_owned());
    let extension = output.extension().map_or_else(|| "png".into(), |e| e.to_string_lossy().into_owned());
    output.with_file_name(format!("{stem}.{}.{extension}", aov.name()))
}

/// How one AOV's PNG maps its values to 8 bits (see [`to_png_rgb8`]).
#[must_use]
pub fn png_normalisation(aov: Aov) -> &'static str {
    match aov {
        Aov::Depth => "depth: white at the nearest hit to black at the farthest, linearly; pixels that hit nothing are black",
        Aov::Normal => "normal: each component from [-1, 1] to [0, 255] (x → red, y → green, z → blue)",
        Aov::Albedo => "albedo: the colour, sRGB-encoded like the image",
        Aov::Position => "position: each component from the image's smallest to its largest value, to [0, 255]",
        Aov::Samples | Aov::Variance => "samples / variance: grey, black at 0 to white at the image's largest value",
        Aov::Motion => "motion: x → red and y → green, 128 = still, ±the largest magnitude of the image to 0 / 255",
    }
}

/// The 8-bit RGB image of one AOV (rows top to bottom, interleaved), normalised as
/// [`png_normalisation`] says, so that its structure is visible whatever its range.
#[must_use]
pub fn to_png_rgb8(images: &AovImages, aov: Aov) -> Vec<u8> {
    let byte = |v: f32| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
    let pixels = &images.pixels;
    let mut out = Vec::with_capacity(pixels.len() * 3);
    match aov {
        Aov::Depth => {
            let finite = || pixels.iter().map(|p| p.depth).filter(|d| d.is_finite());
            let (near, far) = (finite().fold(f32::INFINITY, f32::min), finite().fold(f32::NEG_INFINITY, f32::max));
            let span = (far - near).max(f32::MIN_POSITIVE);
            for p in pixels {
                let v = if p.depth.is_finite() { byte(1.0 - (p.depth - near) / span) } else { 0 };
                out.extend([v; 3]);
            }
        }
        Aov::Normal => {
            for p in pixels {
                out.extend(p.normal.to_array().map(|c| byte(0.5 * (c + 1.0))));
            }
        }
        Aov::Albedo => {
            for p in pixels {
                out.extend(p.albedo.to_array().map(|c| byte(crate::material::linear_to_srgb(c))));
            }
        }
        Aov::Position => {
            let (low, high) = pixels.iter().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(l, h), p| (l.min(p.position), h.max(p.position)));
            let span = (high - low).max(Vec3::splat(f32::MIN_POSITIVE));
            for p in pixels {
                out.extend(((p.position - low) / span).to_array().map(byte));
            }
        }
        Aov::Samples | Aov::Variance => {
            let value = |p: &AovPixel| if aov == Aov::Samples { p.samples as f32 } else { p.variance };
            let high = pixels.iter().map(value).fold(0.0f32, f32::max).max(f32::MIN_POSITIVE);
            for p in pixels {
                out.extend([byte(value(p) / high); 3]);
            }
        }
        Aov::Motion => {
            let high = pixels.iter().map(|p| p.motion.abs().max_element()).fold(0.0f32, f32::max).max(f32::MIN_POSITIVE);
            for p in pixels {
                out.extend([byte(0.5 + 0.5 * p.motion.x / high), byte(0.5 + 0.5 * p.motion.y / high), 128]);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_list_the_valid_ones() {
        assert_eq!(Aov::parse_list("depth, normal,depth"), Ok(vec![Aov::Depth, Aov::Normal]));
        let all: Vec<&str> = Aov::ALL.iter().map(|a| a.name()).collect();
        assert_eq!(Aov::parse_list(&all.join(",")), Ok(Aov::ALL.to_vec()));
        assert_eq!(
            Aov::parse_list("depth,z"),
            Err("--aov depth,z: unknown AOV \"z\" (expected one or more of: depth, normal, albedo, position, samples, variance, motion, comma-separated)"
                .to_owned())
        );
        assert!(Aov::parse_list("").is_err());
    }

    #[test]
    fn every_layer_has_as_many_values_as_channels() {
        for aov in Aov::ALL {
            assert_eq!(aov.values(&AovPixel::default()).len(), aov.channels().len(), "{}", aov.name());
        }
    }
}
