//! Denoising a finished render with Intel Open Image Denoise 2 (OIDN, the `oidn` crate, the
//! CPU device), its `RT` filter on the HDR colour with the albedo and normal AOVs
//! ([`crate::aov`]) as auxiliary images.
//!
//! Behind the cargo feature `denoise` (on by default). Without it [`denoise`] returns
//! [`DenoiseError::NotBuilt`], whose message says how to get it: never a silent copy of the
//! input.

use glam::Vec3;

use crate::aov::AovImages;
use crate::film::Film;

/// Whether this build has the denoiser (the `denoise` feature).
pub const AVAILABLE: bool = cfg!(feature = "denoise");

/// Whether OIDN may take the auxiliary images as noise-free (`cleanAux`). They are the mean
/// over each pixel's primary samples of its first hit, so they are noisy only where those
/// samples see different surfaces for a reason other than the pixel's own area: through the
/// lens (depth of field) or over the shutter (motion blur). Elsewhere they are exact up to
/// the antialiasing of edges, which is what OIDN's clean auxiliary images look like.
#[must_use]
pub fn auxiliary_images_are_clean(scene: &crate::scene::Scene) -> bool {
    !scene.camera.has_lens() && scene.settings.motion_blur.is_none()
}

/// Why denoising did not happen.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum DenoiseError {
    /// This build has no OIDN.
    #[error(
        "--denoise: this turboray was built without the `denoise` feature; build it with the default features \
         (`scripts/install-deps` fetches Intel Open Image Denoise 2.5.1 into .deps/oidn, then `cargo build --release`)"
    )]
    NotBuilt,
    /// The image and the auxiliary images differ in size.
    #[error("--denoise: the image is {0}×{1} but the auxiliary images are {2}×{3}")]
    SizeMismatch(u32, u32, u32, u32),
    /// OIDN refused or failed.
    #[error("--denoise: Open Image Denoise failed: {0}")]
    Oidn(String),
}

/// The denoised image of `film` (linear HDR RGB), guided by the albedo and normal of `aovs`:
/// as they are when `clean_aux` (see [`auxiliary_images_are_clean`]), otherwise each denoised
/// first; OIDN takes them as noise-free (`cleanAux`) either way.
/// Non-finite input values are passed to OIDN as 0, albedos clamped to [0, 1].
///
/// # Errors
/// [`DenoiseError::NotBuilt`] without the `denoise` feature; a size mismatch; an OIDN failure
/// (for example a processor it does not support).
pub fn denoise(film: &Film, aovs: &AovImages, clean_aux: bool) -> Result<Film, DenoiseError> {
    if (film.width, film.height) != (aovs.width, aovs.height) {
        return Err(DenoiseError::SizeMismatch(film.width, film.height, aovs.width, aovs.height));
    }
    let flatten =
        |pixels: &[Vec3]| -> Vec<f32> { pixels.iter().flat_map(|p| p.to_array().map(|c| if c.is_finite() { c } else { 0.0 })).collect() };
    let color = flatten(&film.pixels);
    // OIDN takes albedos in [0, 1] (a material's diffuse may be brighter).
    let albedo: Vec<f32> = flatten(&aovs.albedo()).into_iter().map(|c| c.clamp(0.0, 1.0)).collect();
    let normal = flatten(&aovs.normal());
    let output = run_oidn(film.width as usize, film.height as usize, &color, &albedo, &normal, clean_aux)?;
    let pixels = output.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
    Ok(Film { width: film.width, height: film.height, pixels })
}

#[cfg(feature = "denoise")]
fn run_oidn(width: usize, height: usize, color: &[f32], albedo: &[f32], normal: &[f32], clean_aux: bool) -> Result<Vec<f32>, DenoiseError> {
    let failed = |e: oidn::Error| DenoiseError::Oidn(e.to_string());
    let device = oidn::Device::cpu().map_err(failed)?;
    // Noisy auxiliary images are denoised first, each on its own as an LDR image (normals mapped
    // to [0, 1] and back), then given to the colour's filter as clean: OIDN's own advice for
    // noisy auxiliary images is to prefilter them (the crate has no call for its auxiliary-only
    // prefilter mode, so the LDR colour filter does it). Otherwise a noisy albedo, such as the
    // streak of a motion-blurred ball, makes its noise look like texture and keeps it.
    let prefilter = |image: &[f32]| -> Result<Vec<f32>, oidn::Error> {
        let mut filter = oidn::RayTracing::try_new(&device)?;
        filter.srgb(false).hdr(false).image_dimensions(width, height);
        let mut output = vec![0.0f32; image.len()];
        filter.filter(image, &mut output)?;
        Ok(output)
    };
    let (albedo, normal) = if clean_aux {
        (albedo.to_vec(), normal.to_vec())
    } else {
        let normal01: Vec<f32> = normal.iter().map(|n| 0.5 * (n + 1.0)).collect();
        (prefilter(albedo).map_err(failed)?, prefilter(&normal01).map_err(failed)?.iter().map(|n| 2.0 * n - 1.0).collect())
    };
    let mut filter = oidn::RayTracing::try_new(&device).map_err(failed)?;
    filter.srgb(false).hdr(true).image_dimensions(width, height).albedo_normal(&albedo, &normal).clean_aux(true);
    let mut output = vec![0.0f32; color.len()];
    filter.filter(color, &mut output).map_err(failed)?;
    device.get_error().map_err(failed)?;
    Ok(output)
}

#[cfg(not(feature = "denoise"))]
fn run_oidn(_: usize, _: usize, _: &[f32], _: &[f32], _: &[f32], _: bool) -> Result<Vec<f32>, DenoiseError> {
    Err(DenoiseError::NotBuilt)
}
