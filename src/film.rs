//! The image being rendered (linear RGB) and its output as PNG or OpenEXR, written
//! atomically (a temporary file in the same directory, then a rename).

use std::io::Write;
use std::path::{Path, PathBuf};

use glam::Vec3;

use crate::material::linear_to_srgb;

/// Linear RGB pixels, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Vec3>,
}

/// How far an image is from a reference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageError {
    pub rmse: f64,
    pub relative_mse: f64,
}

/// The image formats turboray writes, chosen by the output's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageFormat {
    /// 8-bit sRGB PNG.
    Png,
    /// Linear 32-bit float OpenEXR.
    Exr,
}

impl ImageFormat {
    /// The format for a path's extension (case-insensitive `.png` or `.exr`).
    #[must_use]
    pub fn from_path(path: &Path) -> Option<Self> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "png" => Some(Self::Png),
            "exr" => Some(Self::Exr),
            _ => None,
        }
    }
}

/// A failure to write an image.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error("{}: unknown image format (expected a .png or .exr file name)", .0.display())]
    UnknownFormat(PathBuf),
    #[error("cannot write {}: {message}", path.display())]
    Io { path: PathBuf, message: String },
}

impl Film {
    /// A black film.
    #[must_use]
    pub fn new(width: u32, height: u32) -> Self {
        Self { width, height, pixels: vec![Vec3::ZERO; width as usize * height as usize] }
    }

    #[must_use]
    #[inline]
    pub fn pixel(&self, x: u32, y: u32) -> Vec3 {
        self.pixels[y as usize * self.width as usize + x as usize]
    }

    /// The 8-bit sRGB encoding of the image, RGB interleaved, rows top to bottom.
    #[must_use]
    pub fn to_srgb8(&self) -> Vec<u8> {
        self.pixels.iter().flat_map(|p| p.to_array().map(|c| (linear_to_srgb(c) * 255.0 + 0.5) as u8)).collect()
    }

    /// Writes the image to `path` in the format its extension names. The file appears
    /// whole or not at all: the image goes to a temporary file beside it, then is renamed.
    ///
    /// # Errors
    /// An unknown extension, or an I/O failure (the temporary file is removed).
    pub fn write(&self, path: &Path) -> Result<(), WriteError> {
        let format = ImageFormat::from_path(path).ok_or_else(|| WriteError::UnknownFormat(path.to_path_buf()))?;
        let io = |e: &dyn std::fmt::Display| WriteError::Io { path: path.to_path_buf(), message: e.to_string() };
        let bytes = match format {
            ImageFormat::Png => self.encode_png().map_err(|e| io(&e))?,
            ImageFormat::Exr => self.encode_exr().map_err(|e| io(&e))?,
        };
        write_atomically(path, &bytes)
    }

    fn encode_png(&self) -> Result<Vec<u8>, image::ImageError> {
        encode_png_rgb8(&self.to_srgb8(), self.width, self.height)
    }

    fn encode_exr(&self) -> Result<Vec<u8>, exr::error::Error> {
        use exr::prelude::*;
        let width = self.width as usize;
        let channels = SpecificChannels::rgb(|position: Vec2<usize>| {
            let p = self.pixels[position.y() * width + position.x()];
            (p.x, p.y, p.z)
        });
        let image = Image::from_channels((width, self.height as usize), channels);
        let mut bytes = std::io::Cursor::new(Vec::new());
        image.write().non_parallel().to_buffered(&mut bytes)?;
        Ok(bytes.into_inner())
    }

    /// Writes the image to `path` as a linear 32-bit float OpenEXR whose one layer holds `R`,
    /// `G`, `B` and the `extra` channels (name, then one value per pixel row by row), such as
    /// `depth.Z` or `normal.X`: the `LAYER.CHANNEL` names compositing tools group into layers.
    /// Atomic like [`Self::write`].
    ///
    /// # Errors
    /// A path without the `.exr` extension, an extra channel of the wrong length or with the
    /// name of another channel, or an I/O failure.
    pub fn write_exr_with_channels(&self, path: &Path, extra: &[(String, Vec<f32>)]) -> Result<(), WriteError> {
        use exr::prelude::*;
        let io = |e: &dyn std::fmt::Display| WriteError::Io { path: path.to_path_buf(), message: e.to_string() };
        if ImageFormat::from_path(path) != Some(ImageFormat::Exr) {
            return Err(io(&"extra channels need an .exr file"));
        }
        let pixel_count = self.pixels.len();
        let mut channels: Vec<AnyChannel<FlatSamples>> =
            (0..3).map(|c| AnyChannel::new(["R", "G", "B"][c], FlatSamples::F32(self.pixels.iter().map(|p| p[c]).collect()))).collect();
        for (name, values) in extra {
            if values.len() != pixel_count {
                return Err(io(&format!("channel {name} has {} values for {pixel_count} pixels", values.len())));
            }
            if channels.iter().any(|c| c.name.to_string() == *name) {
                return Err(io(&format!("channel {name} is given twice")));
            }
            channels.push(AnyChannel::new(name.as_str(), FlatSamples::F32(values.clone())));
        }
        let layer = Layer::new(
            (self.width as usize, self.height as usize),
            LayerAttributes::default(),
            Encoding::FAST_LOSSLESS,
            AnyChannels::sort(channels.into_iter().collect()),
        );
        let mut bytes = std::io::Cursor::new(Vec::new());
        Image::from_layer(layer).write().non_parallel().to_buffered(&mut bytes).map_err(|e| io(&e))?;
        write_atomically(path, &bytes.into_inner())
    }

    /// The error of this image against `reference` (same size): the root mean square error
    /// over all pixels and channels, and the relative mean square error
    /// `mean((x − r)² / (r² + 0.01))` (which weighs dark pixels fairly). `None` when the sizes
    /// differ.
    #[must_use]
    pub fn error_against(&self, reference: &Film) -> Option<ImageError> {
        if (self.width, self.height) != (reference.width, reference.height) {
            return None;
        }
        let (mut squared, mut relative) = (0.0f64, 0.0f64);
        for (p, r) in self.pixels.iter().zip(&reference.pixels) {
            for c in 0..3 {
                let d = f64::from(p[c]) - f64::from(r[c]);
                squared += d * d;
                relative += d * d / (f64::from(r[c]).powi(2) + 0.01);
            }
        }
        let n = (3 * self.pixels.len()).max(1) as f64;
        Some(ImageError { rmse: (squared / n).sqrt(), relative_mse: relative / n })
    }

    /// Reads a linear RGB OpenEXR file (for references and tests).
    ///
    /// # Errors
    /// When the file cannot be read or has no RGB channels.
    pub fn read_exr(path: &Path) -> Result<Self, String> {
        use exr::prelude::*;
        let image = read_first_rgba_layer_from_file(
            path,
            |resolution, _| Film::new(resolution.width() as u32, resolution.height() as u32),
            |film: &mut Film, position, (r, g, b, _a): (f32, f32, f32, f32)| {
                let w = film.width as usize;
                film.pixels[position.y() * w + position.x()] = Vec3::new(r, g, b);
            },
        )
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        Ok(image.layer_data.channel_data.pixels)
    }
}

/// Image channels by name, each one value per pixel row by row.
pub type NamedChannels = Vec<(String, Vec<f32>)>;

/// Every channel of the first layer of an OpenEXR file, by name (sorted), each as `f32` values
/// row by row; with the image's width and height. For tests and tools that read AOV layers.
///
/// # Errors
/// When the file cannot be read.
pub fn read_exr_channels(path: &Path) -> Result<(u32, u32, NamedChannels), String> {
    use exr::prelude::*;
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let size = image.layer_data.size;
    let channels =
        image.layer_data.channel_data.list.iter().map(|c| (c.name.to_string(), c.sample_data.values_as_f32().collect())).collect();
    Ok((size.width() as u32, size.height() as u32, channels))
}

/// Writes `bytes` to `path` so that the file appears whole or not at all: they go to a
/// temporary file beside it (synced), which is then renamed over `path`.
///
/// # Errors
/// An I/O failure (the temporary file is removed).
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let io = |e: &dyn std::fmt::Display| WriteError::Io { path: path.to_path_buf(), message: e.to_string() };
    let directory = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().ok_or_else(|| io(&"the path names no file"))?.to_string_lossy().into_owned();
    let temporary = directory.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| -> Result<(), WriteError> {
        let mut file = std::fs::File::create(&temporary).map_err(|e| io(&e))?;
        file.write_all(bytes).map_err(|e| io(&e))?;
        file.sync_all().map_err(|e| io(&e))?;
        std::fs::rename(&temporary, path).map_err(|e| io(&e))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&temporary);
    }
    result
}

/// The PNG encoding of an 8-bit RGB image (`rgb`: rows top to bottom, interleaved).
///
/// # Errors
/// When the buffer does not match the size or the encoder fails.
pub fn encode_png_rgb8(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, image::ImageError> {
    let mut bytes = Vec::new();
    let encoder = image::codecs::png::PngEncoder::new(&mut bytes);
    image::ImageEncoder::write_image(encoder, rgb, width, height, image::ExtendedColorType::Rgb8)?;
    Ok(bytes)
}
