//! Rendering an image: 32 × 32 tiles on rayon's threads, each pixel a pure function of
//! (seed, pixel, sample), so the thread count never changes the image.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use crate::accel::Accelerator;
use crate::film::Film;
use crate::integrator::{Integrator, RayCounts};
use crate::sampling::warp::{jittered_grid, permute};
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
    /// Tiles rendered; below `tiles_total` when the render was cancelled.
    pub tiles_done: usize,
    pub tiles_total: usize,
}

impl RenderStatistics {
    /// Whether every tile was rendered.
    #[must_use]
    pub fn is_complete(&self) -> bool {
        self.tiles_done == self.tiles_total
    }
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

/// The radiance of pixel (`x`, `y`): the mean over its primary rays.
///
/// Nested mode (the original's default): the antialiasing bundle (one ray through the
/// centre, or a 4 × 4 grid of cell centres or jittered cell points), for each of those the
/// time bundle (with motion blur, drawn by the shutter's rejection sampler), for each of
/// those the lens bundle (with depth of field, stratified over the lens). 5-D mode:
/// `samples` rays, each with its own pixel offset (a jittered grid), lens point and time
/// (strata of the same size, paired with the pixel strata by independent permutations).
/// Sample `i` of a pixel takes its random numbers from `SampleKey::new(seed, x, y, i)`.
pub fn render_pixel<A: Accelerator>(integrator: &Integrator<'_, A>, x: u32, y: u32, counts: &mut RayCounts) -> Vec3 {
    let times = integrator.scene.settings.motion_blur.map_or(1, |(n, _)| n);
    render_pixel_with_times(integrator, x, y, times, counts)
}

/// [`render_pixel`] with `times` time rays per antialiasing ray in nested mode (the motion
/// mask gives 1 to pixels that see no motion).
pub fn render_pixel_with_times<A: Accelerator>(
    integrator: &Integrator<'_, A>,
    x: u32,
    y: u32,
    times: u32,
    counts: &mut RayCounts,
) -> Vec3 {
    let scene = integrator.scene;
    let settings = &scene.settings;
    let camera = &scene.camera;
    let has_lens = camera.lens.is_some_and(|l| l.radius > 0.0);
    let seed = settings.seed;
    if settings.raytrace5d {
        let n = settings.samples_5d;
        let pixel_key = SampleKey::new(seed, x, y, u32::MAX);
        let (lens_permutation, time_permutation) = (pixel_key.bits(0), pixel_key.bits(1));
        let mut sum = Vec3::ZERO;
        for i in 0..n {
            let key = SampleKey::new(seed, x, y, i);
            let offset = jittered_grid(i, n, Vec2::new(key.get(0), key.get(1)));
            let lens = if has_lens {
                jittered_grid(permute(i, n, lens_permutation), n, Vec2::new(key.get(2), key.get(3)))
            } else {
                Vec2::ZERO
            };
            let time = match settings.motion_blur {
                Some((_, shutter)) => shutter.sample_inverse((permute(i, n, time_permutation) as f32 + key.get(4)) / n as f32),
                None => 0.0,
            };
            let ray = camera.lens_ray(x as f32 + offset.x, y as f32 + offset.y, lens).at_time(time);
            sum += integrator.trace_primary(&ray, &key.child(0, 0), counts);
        }
        return sum / n as f32;
    }
    const GRID: u32 = 4;
    let aa = if settings.antialiasing { GRID * GRID } else { 1 };
    let lenses = if has_lens { settings.lens_samples } else { 1 };
    let mut sum = Vec3::ZERO;
    for cell in 0..aa {
        let (fx, fy) = if settings.antialiasing {
            let (cx, cy) = (cell % GRID, cell / GRID);
            let (jx, jy) = if settings.jitter {
                let key = SampleKey::new(seed, x, y, cell);
                (key.get(0), key.get(1))
            } else {
                (0.5, 0.5)
            };
            (x as f32 + (cx as f32 + jx) / GRID as f32, y as f32 + (cy as f32 + jy) / GRID as f32)
        } else {
            (x as f32 + 0.5, y as f32 + 0.5)
        };
        for time_index in 0..times {
            let time = match settings.motion_blur {
                Some((_, shutter)) => {
                    let key = SampleKey::new(seed, x, y, cell * times + time_index);
                    shutter.sample_rejection(|k| key.get(8 + k))
                }
                None => 0.0,
            };
            for lens_index in 0..lenses {
                let index = (cell * times + time_index) * lenses + lens_index;
                let key = SampleKey::new(seed, x, y, index);
                let ray = if has_lens {
                    let lens = jittered_grid(lens_index, lenses, Vec2::new(key.get(2), key.get(3)));
                    camera.lens_ray(fx, fy, lens)
                } else {
                    camera.primary_ray(fx, fy)
                };
                sum += integrator.trace_primary(&ray.at_time(time), &key.child(0, 0), counts);
            }
        }
    }
    sum / (aa * times * lenses) as f32
}

/// Time rays per pixel in the motion mask's pre-pass.
pub const MASK_TIME_SAMPLES: u32 = 4;
/// How far the motion mask is dilated, pixels.
pub const MASK_DILATION: i64 = 4;

/// The motion mask (algorithms.md §5): `true` for pixels that may see a moving object or its
/// shadow. Each pixel sends [`MASK_TIME_SAMPLES`] rays through its centre at times spread over
/// the shutter; it is marked when a ray hits a moving object, or when a shadow ray from the
/// visible point toward a light (its centre and four points of its area) meets a moving
/// object. A moving light marks every pixel. The mask is then dilated by
/// [`MASK_DILATION`] pixels. Glossy and transparent surfaces are not followed (the thesis'
/// limitation: they may show moving objects in unmarked pixels).
pub fn motion_mask<A: Accelerator>(scene: &Scene, accelerator: &A, counts: &mut RayCounts) -> Vec<bool> {
    let (width, height) = (scene.settings.width as usize, scene.settings.height as usize);
    let Some((_, shutter)) = scene.settings.motion_blur else { return vec![false; width * height] };
    if scene.lights.iter().any(|l| l.motion.is_some()) {
        return vec![true; width * height];
    }
    let moving = |hit: &crate::geometry::Hit| scene.geometry.objects[hit.primitive.object as usize].motion.is_some();
    let light_points = [Vec2::new(0.5, 0.5), Vec2::new(0.05, 0.05), Vec2::new(0.95, 0.05), Vec2::new(0.05, 0.95), Vec2::new(0.95, 0.95)];
    let pixel_is_marked = |i: usize, local: &mut RayCounts| -> bool {
        let (x, y) = ((i % width) as f32 + 0.5, (i / width) as f32 + 0.5);
        for k in 0..MASK_TIME_SAMPLES {
            let time = shutter.sample_inverse((k as f32 + 0.5) / MASK_TIME_SAMPLES as f32);
            let ray = scene.camera.primary_ray(x, y).at_time(time);
            local.primary += 1;
            let Some(hit) = accelerator.intersect(&ray) else { continue };
            if moving(&hit) {
                return true;
            }
            let surface = scene.geometry.surface(&ray, &hit);
            for light in &scene.lights {
                let points: &[Vec2] = if light.is_area() { &light_points } else { &light_points[..1] };
                for &u in points {
                    let target = light.sample_point(surface.point, time, u);
                    let shadow = crate::math::spawn_ray_to(surface.point, surface.geometric_normal, surface.magnitude, target, time);
                    local.shadow += 1;
                    if accelerator.intersect(&shadow).is_some_and(|h| moving(&h)) {
                        return true;
                    }
                }
            }
        }
        false
    };
    let results: Vec<(bool, RayCounts)> = (0..width * height)
        .into_par_iter()
        .map(|i| {
            let mut local = RayCounts::default();
            (pixel_is_marked(i, &mut local), local)
        })
        .collect();
    let marked: Vec<bool> = results.iter().map(|(m, _)| *m).collect();
    for (_, c) in &results {
        counts.add(c);
    }
    let mut dilated = vec![false; width * height];
    for y in 0..height as i64 {
        for x in 0..width as i64 {
            let near = (-MASK_DILATION..=MASK_DILATION).any(|dy| {
                (-MASK_DILATION..=MASK_DILATION).any(|dx| {
                    let (nx, ny) = (x + dx, y + dy);
                    nx >= 0 && ny >= 0 && nx < width as i64 && ny < height as i64 && marked[ny as usize * width + nx as usize]
                })
            });
            dilated[y as usize * width + x as usize] = near;
        }
    }
    dilated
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
    render_until(scene, accelerator, threads, progress, &AtomicBool::new(false))
}

/// [`render`] that stops starting new tiles once `cancel` is set: tiles already started
/// finish, the others stay black, and the statistics say how many were done.
///
/// # Errors
/// When the thread pool cannot be created.
pub fn render_until<A: Accelerator>(
    scene: &Scene,
    accelerator: &A,
    threads: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
    cancel: &AtomicBool,
) -> Result<(Film, RenderStatistics), rayon::ThreadPoolBuildError> {
    let started = Instant::now();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let (width, height) = (scene.settings.width, scene.settings.height);
    let integrator = Integrator::new(scene, accelerator);
    let all = tiles(width, height);
    let mut mask_counts = RayCounts::default();
    let mask = if scene.settings.motion_mask && !scene.settings.raytrace5d {
        Some(pool.install(|| motion_mask(scene, accelerator, &mut mask_counts)))
    } else {
        None
    };
    let full_times = scene.settings.motion_blur.map_or(1, |(n, _)| n);
    let done = AtomicUsize::new(0);
    let film = Mutex::new(Film::new(width, height));
    let total_counts = Mutex::new(RayCounts::default());
    pool.install(|| {
        all.par_iter().for_each(|tile| {
            if cancel.load(Ordering::Relaxed) {
                return;
            }
            let mut counts = RayCounts::default();
            let mut block = Vec::with_capacity(((tile.x1 - tile.x0) * (tile.y1 - tile.y0)) as usize);
            for y in tile.y0..tile.y1 {
                for x in tile.x0..tile.x1 {
                    let times = match &mask {
                        Some(mask) if !mask[y as usize * width as usize + x as usize] => 1,
                        _ => full_times,
                    };
                    block.push(render_pixel_with_times(&integrator, x, y, times, &mut counts));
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
    let mut rays = total_counts.into_inner().expect("not poisoned");
    rays.add(&mask_counts);
    let statistics = RenderStatistics {
        rays,
        seconds: started.elapsed().as_secs_f64(),
        threads: pool.current_num_threads(),
        tiles_done: done.load(Ordering::Relaxed),
        tiles_total: all.len(),
    };
    Ok((film.into_inner().expect("not poisoned"), statistics))
}
