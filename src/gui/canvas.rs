//! A render's image as it refines, shared between the render's threads (which paint finished
//! tiles into it through [`crate::render::RenderOptions::on_tile`]) and the window (which
//! shows it with a progress bar and an ETA).

use std::sync::{Arc, Mutex};
use std::time::Instant;

use crate::material::linear_to_srgb;
use crate::render::TileUpdate;

/// The image of a running or finished render: 8-bit sRGB RGBA, black where no tile has
/// finished yet, and the render's progress.
#[derive(Clone, Debug)]
pub struct TileCanvas {
    pub width: u32,
    pub height: u32,
    /// Row by row, 4 bytes per pixel.
    pub rgba: Vec<u8>,
    /// Tiles finished and tiles to render.
    pub done: usize,
    pub total: usize,
    started: Instant,
    /// Seconds the render took, once it has ended (finished or stopped).
    pub ended_after: Option<f64>,
    /// Counts every change, so a viewer re-uploads the image only when it changed.
    pub generation: u64,
}

/// A canvas shared between threads.
pub type SharedCanvas = Arc<Mutex<TileCanvas>>;

impl TileCanvas {
    /// A black `width` × `height` canvas of a render that starts now.
    #[must_use]
    pub fn new(width: u32, height: u32) -> Self {
        let mut rgba = vec![0u8; width as usize * height as usize * 4];
        rgba.chunks_exact_mut(4).for_each(|p| p[3] = 255);
        Self { width, height, rgba, done: 0, total: 0, started: Instant::now(), ended_after: None, generation: 0 }
    }

    /// Starts over for a new render of `width` × `height` pixels (black, no tiles, the clock
    /// restarted); the generation keeps counting.
    pub fn restart(&mut self, width: u32, height: u32) {
        let generation = self.generation + 1;
        *self = Self { generation, ..Self::new(width, height) };
    }

    /// A new canvas behind a mutex.
    #[must_use]
    pub fn shared(width: u32, height: u32) -> SharedCanvas {
        Arc::new(Mutex::new(Self::new(width, height)))
    }

    /// Paints a finished tile (linear radiance, clamped and sRGB-encoded as the PNG writer
    /// does) and takes its progress. A tile outside the canvas is clipped.
    pub fn paint(&mut self, update: &TileUpdate<'_>) {
        let tile = update.tile;
        let tile_width = (tile.x1 - tile.x0) as usize;
        for (row, y) in (tile.y0..tile.y1.min(self.height)).enumerate() {
            for (column, x) in (tile.x0..tile.x1.min(self.width)).enumerate() {
                let c = update.pixels[row * tile_width + column];
                let at = (y as usize * self.width as usize + x as usize) * 4;
                for (channel, v) in [c.x, c.y, c.z].into_iter().enumerate() {
                    self.rgba[at + channel] = srgb8(v);
                }
            }
        }
        self.done = self.done.max(update.done);
        self.total = update.total;
        self.generation += 1;
    }

    /// Marks the render as ended (finished or stopped).
    pub fn end(&mut self) {
        self.ended_after = Some(self.started.elapsed().as_secs_f64());
        self.generation += 1;
    }

    /// Seconds since the render started (until it ended).
    #[must_use]
    pub fn elapsed(&self) -> f64 {
        self.ended_after.unwrap_or_else(|| self.started.elapsed().as_secs_f64())
    }

    /// The fraction of the tiles done, in [0, 1].
    #[must_use]
    pub fn fraction(&self) -> f32 {
        if self.total == 0 {
            0.0
        } else {
            self.done as f32 / self.total as f32
        }
    }
}

/// The 8-bit sRGB value of a linear value, as [`crate::film::Film::to_srgb8`] encodes it.
#[must_use]
pub fn srgb8(v: f32) -> u8 {
    (linear_to_srgb(v) * 255.0 + 0.5) as u8
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;
    use crate::film::Film;
    use crate::render::Tile;

    #[test]
    fn a_painted_tile_has_the_png_writers_bytes_and_the_rest_stays_black() {
        let mut film = Film::new(3, 2);
        film.pixels = vec![Vec3::new(0.0, 0.5, 1.0), Vec3::splat(0.2), Vec3::splat(2.0), Vec3::splat(-1.0), Vec3::splat(0.01), Vec3::ONE];
        let mut canvas = TileCanvas::new(3, 2);
        // The right column as a tile of its own.
        let pixels = [film.pixels[2], film.pixels[5]];
        canvas.paint(&TileUpdate { index: 1, tile: Tile { x0: 2, y0: 0, x1: 3, y1: 2 }, pixels: &pixels, done: 1, total: 2 });
        let srgb = film.to_srgb8();
        for (i, pixel) in canvas.rgba.chunks_exact(4).enumerate() {
            let expected = if i % 3 == 2 { [srgb[i * 3], srgb[i * 3 + 1], srgb[i * 3 + 2], 255] } else { [0, 0, 0, 255] };
            assert_eq!(pixel, expected, "pixel {i}");
        }
        assert_eq!((canvas.done, canvas.total, canvas.fraction()), (1, 2, 0.5));
        assert_eq!(canvas.generation, 1);
        // Every value the writer encodes.
        for v in [-1.0f32, 0.0, 0.001, 0.2, 0.5, 0.9999, 1.0, 3.0] {
            let mut one = Film::new(1, 1);
            one.pixels[0] = Vec3::splat(v);
            assert_eq!(one.to_srgb8()[0], srgb8(v), "{v}");
        }
    }
}
