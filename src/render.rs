//! Rendering an image: 32 × 32 tiles on rayon's threads, each pixel a pure function of
//! (seed, pixel, sample), so the thread count never changes the image.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use glam::Vec3;
use rayon::prelude::*;

use crate::accel::Accelerator;
use crate::film::Film;
use crate::integrator::{Integrator, RayCounts};
use crate::sampling::SampleKey;
use crate::scene::Scene;

/// Edge of a render tile, pixels.
pub const TILE_SIZE: u32 = 32;

/// What a render produced besides the image.
#[derive(Clone, Copy, Debug, Default)]
pub struct RenderStatistics {
    pub rays: RayCounts,
    pub seconds: f64,
    pub threads: usize,
}

/// A rectangle of pixels `[x0, x1) × [y0, y1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tile {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

/// The tiles of a `width` × `height` image, row by row.
#[must_use]
pub fn tiles(width: u32, height: u32) -> Vec<Tile> {
    let mut out = Vec::new();
    for y0 in (0..height).step_by(TILE_SIZE as usize) {
        for x0 in (0..width).step_by(TILE_SIZE as usize) {
            out.push(Tile { x0, y0, x1: (x0 + TILE_SIZE).min(width), y1: (y0 + TILE_SIZE).min(height) });
        }
    }
    out
}

/// The radiance of pixel (`x`, `y`): one ray through its centre, or the mean of a 4 × 4
/// grid (each cell's centre, or a random point in it with jitter).
pub fn render_pixel<A: Accelerator>(integrator: &Integrator<'_, A>, x: u32, y: u32, counts: &mut RayCounts) -> Vec3 {
    let scene = integrator.scene;
    let settings = &scene.settings;
    if !settings.antialiasing {
        let ray = scene.camera.primary_ray(x as f32 + 0.5, y as f32 + 0.5);
        return integrator.trace_primary(&ray, counts);
    }
    const GRID: u32 = 4;
    let mut sum = Vec3::ZERO;
    for cell in 0..GRID * GRID {
        let (cx, cy) = (cell % GRID, cell / GRID);
        let (jx, jy) = if settings.jitter {
            let key = SampleKey::new(settings.seed, x, y, cell);
            (key.get(0), key.get(1))
        } else {
            (0.5, 0.5)
        };
        let fx = x as f32 + (cx as f32 + jx) / GRID as f32;
        let fy = y as f32 + (cy as f32 + jy) / GRID as f32;
        sum += integrator.trace_primary(&scene.camera.primary_ray(fx, fy), counts);
    }
    sum / (GRID * GRID) as f32
}

/// Renders the scene on `threads` threads (0 = all cores). `progress` is called with the
/// number of finished tiles and the total after each tile (from any thread).
///
/// # Errors
/// When the thread pool cannot be created.
pub fn render<A: Accelerator>(
    scene: &Scene,
    accelerator: &A,
    threads: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(Film, RenderStatistics), rayon::ThreadPoolBuildError> {
    let started = Instant::now();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let (width, height) = (scene.settings.width, scene.settings.height);
    let integrator = Integrator::new(scene, accelerator);
    let all = tiles(width, height);
    let done = AtomicUsize::new(0);
    let film = Mutex::new(Film::new(width, height));
    let total_counts = Mutex::new(RayCounts::default());
    pool.install(|| {
        all.par_iter().for_each(|tile| {
            let mut counts = RayCounts::default();
            let mut block = Vec::with_capacity(((tile.x1 - tile.x0) * (tile.y1 - tile.y0)) as usize);
            for y in tile.y0..tile.y1 {
                for x in tile.x0..tile.x1 {
                    block.push(render_pixel(&integrator, x, y, &mut counts));
                }
            }
            {
                let mut film = film.lock().expect("no panics while holding the film");
                let w = (tile.x1 - tile.x0) as usize;
                for (row, y) in (tile.y0..tile.y1).enumerate() {
                    let start = y as usize * width as usize + tile.x0 as usize;
                    film.pixels[start..start + w].copy_from_slice(&block[row * w..(row + 1) * w]);
                }
            }
            total_counts.lock().expect("no panics while holding the counts").add(&counts);
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, all.len());
        });
    });
    let statistics = RenderStatistics {
        rays: total_counts.into_inner().expect("not poisoned"),
        seconds: started.elapsed().as_secs_f64(),
        threads: pool.current_num_threads(),
    };
    Ok((film.into_inner().expect("not poisoned"), statistics))
}
