//! The render's extra outputs: `--aov` (AOV layers in the EXR, or one PNG each) and
//! `--denoise` (Open Image Denoise on the finished image).

use std::path::Path;
use std::time::Instant;

use turboray::aov::{self, Aov, AovImages};
use turboray::denoise::{self, DenoiseError};
use turboray::film::{encode_png_rgb8, write_atomically, Film, ImageFormat};
use turboray::scene::Scene;

use super::args::AovDenoiseArgs;
use super::Failure;

/// What the command line asked for besides the image.
pub struct ExtraOutputs {
    /// The AOVs to write, in the order given.
    pub aovs: Vec<Aov>,
    pub denoise: bool,
}

impl ExtraOutputs {
    /// Checks `--aov` and `--denoise` before anything is rendered.
    ///
    /// # Errors
    /// An unknown AOV name (with the valid ones), or `--denoise` in a build without the
    /// `denoise` feature (with how to get it).
    pub fn from_args(args: &AovDenoiseArgs) -> Result<Self, Failure> {
        let aovs = match &args.aov {
            None => Vec::new(),
            Some(text) => Aov::parse_list(text).map_err(Failure)?,
        };
        if args.denoise && !denoise::AVAILABLE {
            return Err(Failure(DenoiseError::NotBuilt.to_string()));
        }
        Ok(Self { aovs, denoise: args.denoise })
    }

    /// Whether the render must gather the AOVs (asked for, or needed by the denoiser).
    #[must_use]
    pub fn gathers_aovs(&self) -> bool {
        !self.aovs.is_empty() || self.denoise
    }

    /// Denoises `film` when asked (saying how long it took unless `quiet`), then writes it to
    /// `output` with the AOVs: as layers of the EXR, or as `OUT.NAME.png` beside a PNG.
    /// Returns the image written.
    ///
    /// # Errors
    /// A denoiser failure or a write failure.
    pub fn write(&self, scene: &Scene, film: Film, aovs: Option<&AovImages>, output: &Path, quiet: bool) -> Result<Film, Failure> {
        let film = match (self.denoise, aovs) {
            (true, Some(images)) => {
                let started = Instant::now();
                let clean = denoise::auxiliary_images_are_clean(scene);
                let denoised = denoise::denoise(&film, images, clean)?;
                if !quiet {
                    eprintln!(
                        "denoised {}×{} with Open Image Denoise in {:.2} s (albedo and normal {})",
                        film.width,
                        film.height,
                        started.elapsed().as_secs_f64(),
                        if clean { "as clean auxiliary images" } else { "denoised first: depth of field or motion blur makes them noisy" }
                    );
                }
                denoised
            }
            _ => film,
        };
        match (aovs, self.aovs.is_empty()) {
            (Some(images), false) => match ImageFormat::from_path(output) {
                Some(ImageFormat::Exr) => film.write_exr_with_channels(output, &aov::exr_channels(images, &self.aovs))?,
                _ => {
                    film.write(output)?;
                    for &a in &self.aovs {
                        let path = aov::png_path(output, a);
                        let png = encode_png_rgb8(&aov::to_png_rgb8(images, a), images.width, images.height)
                            .map_err(|e| Failure(format!("cannot encode {}: {e}", path.display())))?;
                        write_atomically(&path, &png)?;
                    }
                }
            },
            _ => film.write(output)?,
        }
        Ok(film)
    }
}
