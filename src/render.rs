//! Rendering an image: 32 × 32 tiles on rayon's threads, each pixel a pure function of
//! (seed, pixel, sample), so the thread count never changes the image.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use arrayvec::ArrayVec;

use crate::accel::{Accelerator, PACKET_LANES};
use crate::aov::{AovAccumulator, AovImages, AovPixel};
use crate::camera::LENS_RAY_LANES;
use crate::film::Film;
use crate::geometry::Hit;
use crate::integrator::{Integrator, RayCounts};
use crate::math::Ray;
use crate::sampling::digital_net::{self, Generator, ScrambledNet};
use crate::sampling::dimensions::{
    LENS, LENS_PERMUTATION, PIXEL_JITTER, PIXEL_KEY_SAMPLE, PMJ02_LENS, PMJ02_PIXEL, PMJ02_TIME, SHUTTER_REJECTION, SOBOL_5D, SOBOL_LENS,
    SOBOL_PIXEL, SOBOL_TIME, STREAM_PRIMARY, TIME, TIME_PERMUTATION,
};
use crate::sampling::pmj02::{Pmj02Stream, ShuffledPmj02};
use crate::sampling::warp::{jittered_grid, permute, JitteredGrid, Sobol02};
use crate::sampling::{SampleKey, Sampler5d};
use crate::scene::Scene;

mod motion_mask;
pub use motion_mask::{motion_mask, motion_mask_of, MAX_SWEEP_PIECES};

/// Edge of a render tile, pixels.
pub const TILE_SIZE: u32 = 32;

/// What a render produced besides the image.
#[derive(Clone, Debug, Default)]
pub struct RenderStatistics {
    pub rays: RayCounts,
    /// Primary samples of the image (the rays of the motion mask's pre-pass not counted).
    pub samples: u64,
    pub seconds: f64,
    pub threads: usize,
    /// Tiles rendered; below `tiles_total` when the render was cancelled.
    pub tiles_done: usize,
    /// Tiles the render was asked for.
    pub tiles_total: usize,
    /// Indices into [`tiles`] of the finished tiles, in increasing order.
    pub finished_tiles: Vec<usize>,
    /// Pixels of the finished tiles by the primary samples each took (one key without
    /// adaptive sampling): the histogram of adaptive sampling.
    pub pixels_by_samples: BTreeMap<u32, u64>,
}

impl RenderStatistics {
    /// Whether every tile was rendered.
    #[must_use]
    pub fn is_complete(&self) -> bool {
        self.tiles_done == self.tiles_total
    }

    /// The mean primary samples per pixel of a `width` × `height` image (0 for no pixels).
    #[must_use]
    pub fn samples_per_pixel(&self, width: u32, height: u32) -> f64 {
        let pixels = u64::from(width) * u64::from(height);
        if pixels == 0 {
            0.0
        } else {
            self.samples as f64 / pixels as f64
        }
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
/// centre, or `antialiasing_samples` cell centres or jittered cell points of a grid, 4 × 4 by
/// default), for each of those the time bundle (with motion blur, drawn by the shutter's
/// rejection sampler), for each of those the lens bundle (with depth of field, stratified over
/// the lens). 5-D mode: `samples` rays, each with its own pixel offset (a jittered grid), lens
/// point and time (strata of the same size, paired with the pixel strata by independent
/// permutations). Sample `i` of a pixel takes its random numbers from
/// `SampleKey::new(seed, x, y, i)` ([`crate::sampling::dimensions`] gives the layout).
pub fn render_pixel<A: Accelerator>(integrator: &Integrator<'_, A>, x: u32, y: u32, counts: &mut RayCounts) -> Vec3 {
    let times = integrator.scene.settings.motion_blur.map_or(1, |(n, _)| n);
    render_pixel_with_times(integrator, x, y, times, counts)
}

/// [`render_pixel`] with `times` time rays per antialiasing ray in nested mode (the motion
/// mask gives 1 to pixels that see no motion).
pub fn render_pixel_with_times<A: Accelerator>(integrator: &Integrator<'_, A>, x: u32, y: u32, times: u32, counts: &mut RayCounts) -> Vec3 {
    let mut estimate = PixelEstimate::default();
    sample_uniform(integrator, x, y, times, counts, &mut estimate);
    estimate.mean()
}

/// The uniform samples of a pixel: the 5-D set, or the nested bundle with `times` time rays.
fn sample_uniform<A: Accelerator>(
    integrator: &Integrator<'_, A>,
    x: u32,
    y: u32,
    times: u32,
    counts: &mut RayCounts,
    estimate: &mut impl PrimarySink,
) {
    let settings = &integrator.scene.settings;
    if settings.raytrace5d {
        match settings.sampler_5d {
            Sampler5d::Net => {
                let generator =
                    Generator::for_effects(integrator.scene.camera.has_lens(), settings.motion_blur.is_some(), settings.samples_5d);
                sample_batch_5d_net(integrator, x, y, settings.samples_5d, generator, counts, estimate);
            }
            Sampler5d::Sobol => sample_batch_5d_net(integrator, x, y, settings.samples_5d, Generator::Sobol, counts, estimate),
            Sampler5d::Padded => sample_batch_5d_progressive(integrator, x, y, settings.samples_5d, 0, counts, estimate),
            Sampler5d::Pmj02 => sample_batch_5d_pmj02(integrator, x, y, settings.samples_5d, counts, estimate),
            Sampler5d::Permuted => sample_batch_5d(integrator, x, y, settings.samples_5d, counts, estimate),
        }
    } else {
        sample_bundle_nested(integrator, x, y, times, 0, counts, estimate);
    }
}

/// Samples of one batch in 5-D mode under adaptive sampling (a whole jittered 4 × 4 set).
pub const ADAPTIVE_BATCH_5D: u32 = 16;
/// The first batch of an adaptive pixel has at least this many primary rays, so that its
/// variance estimate means something.
pub const ADAPTIVE_FIRST_SAMPLES: u32 = 16;
/// The absolute floor added to a pixel's luminance in the noise criterion, so that dark
/// pixels do not ask for an exact zero: 0.1, the floor of the relative MSE
/// ([`crate::film::Film::error_against`] divides by r² + 0.01 = r² + 0.1²).
pub const NOISE_FLOOR: f64 = 0.1;

/// Running statistics of one pixel's primary samples: the radiance sum, and Welford's running
/// mean and sum of squared deviations of their luminance (Rec. 709 weights).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PixelEstimate {
    sum: Vec3,
    count: u32,
    mean_luminance: f64,
    squared_deviations: f64,
}

impl PixelEstimate {
    /// Adds one primary sample.
    #[inline]
    pub fn add(&mut self, radiance: Vec3) {
        self.sum += radiance;
        self.count += 1;
        let y = luminance(radiance);
        let delta = y - self.mean_luminance;
        self.mean_luminance += delta / f64::from(self.count);
        self.squared_deviations += delta * (y - self.mean_luminance);
    }

    /// Samples so far.
    #[must_use]
    pub fn count(&self) -> u32 {
        self.count
    }

    /// The mean radiance (black before the first sample).
    #[must_use]
    pub fn mean(&self) -> Vec3 {
        if self.count == 0 {
            Vec3::ZERO
        } else {
            self.sum / self.count as f32
        }
    }

    /// The mean luminance of the samples.
    #[must_use]
    pub fn mean_luminance(&self) -> f64 {
        self.mean_luminance
    }

    /// The estimated standard error of the mean luminance, `√(s² / n)` with `s²` the unbiased
    /// sample variance; infinite with fewer than 2 samples. The samples are treated as
    /// independent, which overestimates the error of stratified sets (a conservative stop).
    #[must_use]
    pub fn standard_error(&self) -> f64 {
        if self.count < 2 {
            return f64::INFINITY;
        }
        let n = f64::from(self.count);
        (self.squared_deviations.max(0.0) / (n - 1.0) / n).sqrt()
    }

    /// Whether the noise criterion holds: `standard_error ≤ target · (|mean luminance| +
    /// NOISE_FLOOR)`.
    #[must_use]
    pub fn meets(&self, noise_target: f32) -> bool {
        self.standard_error() <= f64::from(noise_target) * (self.mean_luminance.abs() + NOISE_FLOOR)
    }
}

/// Where a pixel's primary samples go: its [`PixelEstimate`] alone, or with the AOVs
/// ([`AovSamples`]). The sampling code is generic over it, so a render without AOVs runs
/// exactly the code it ran before they existed.
pub trait PrimarySink: Default {
    /// Shades the primary ray `ray`, whose closest hit is `hit` (random numbers from `key`),
    /// and adds its sample.
    fn add_traced<A: Accelerator>(
        &mut self,
        integrator: &Integrator<'_, A>,
        ray: &Ray,
        hit: Option<Hit>,
        key: &SampleKey,
        counts: &mut RayCounts,
    );
    /// The colour statistics of the samples so far.
    fn estimate(&self) -> &PixelEstimate;
}

impl PrimarySink for PixelEstimate {
    #[inline]
    fn add_traced<A: Accelerator>(
        &mut self,
        integrator: &Integrator<'_, A>,
        ray: &Ray,
        hit: Option<Hit>,
        key: &SampleKey,
        counts: &mut RayCounts,
    ) {
        self.add(integrator.shade_primary(ray, hit, key, counts));
    }

    fn estimate(&self) -> &PixelEstimate {
        self
    }
}

/// A pixel's colour statistics and its AOVs' running sums, from the same samples.
#[derive(Clone, Copy, Debug, Default)]
pub struct AovSamples {
    pub estimate: PixelEstimate,
    pub aov: AovAccumulator,
}

impl PrimarySink for AovSamples {
    #[inline]
    fn add_traced<A: Accelerator>(
        &mut self,
        integrator: &Integrator<'_, A>,
        ray: &Ray,
        hit: Option<Hit>,
        key: &SampleKey,
        counts: &mut RayCounts,
    ) {
        self.estimate.add(integrator.shade_primary_recording(ray, hit, key, counts, &mut self.aov));
    }

    fn estimate(&self) -> &PixelEstimate {
        &self.estimate
    }
}

/// A pixel's primary rays gathered into packets of [`PACKET_LANES`], traced together
/// ([`Accelerator::intersect_packet`]: the same hits as one by one), then shaded and added to
/// the sink in the order they came: the same samples, in the same order, as tracing each ray
/// alone. [`PrimaryPacket::finish`] traces what is left.
struct PrimaryPacket<'s, S> {
    sink: &'s mut S,
    rays: ArrayVec<Ray, PACKET_LANES>,
    keys: ArrayVec<SampleKey, PACKET_LANES>,
}

impl<'s, S: PrimarySink> PrimaryPacket<'s, S> {
    fn new(sink: &'s mut S) -> Self {
        Self { sink, rays: ArrayVec::new(), keys: ArrayVec::new() }
    }

    /// Adds the primary ray `ray` (random numbers from `key`), tracing the packet when it is
    /// full.
    #[inline]
    fn push<A: Accelerator>(&mut self, integrator: &Integrator<'_, A>, ray: Ray, key: SampleKey, counts: &mut RayCounts) {
        self.rays.push(ray);
        self.keys.push(key);
        if self.rays.is_full() {
            self.trace(integrator, counts);
        }
    }

    /// Traces the rays gathered so far.
    fn finish<A: Accelerator>(mut self, integrator: &Integrator<'_, A>, counts: &mut RayCounts) {
        self.trace(integrator, counts);
    }

    fn trace<A: Accelerator>(&mut self, integrator: &Integrator<'_, A>, counts: &mut RayCounts) {
        let mut hits = [None; PACKET_LANES];
        integrator.accelerator.intersect_packet(&self.rays, &mut hits);
        for ((ray, key), hit) in self.rays.iter().zip(&self.keys).zip(hits) {
            self.sink.add_traced(integrator, ray, hit, key, counts);
        }
        self.rays.clear();
        self.keys.clear();
    }
}

/// Rec. 709 luminance of a linear RGB colour.
#[must_use]
#[inline]
pub fn luminance(c: Vec3) -> f64 {
    0.2126 * f64::from(c.x) + 0.7152 * f64::from(c.y) + 0.0722 * f64::from(c.z)
}

/// The uniform 5-D pixel: `n` samples, a jittered grid of pixel offsets, lens strata and
/// time strata paired by permutations keyed by the pixel's own key
/// (`SampleKey::new(seed, x, y, PIXEL_KEY_SAMPLE)`).
fn sample_batch_5d<A: Accelerator>(
    integrator: &Integrator<'_, A>,
    x: u32,
    y: u32,
    n: u32,
    counts: &mut RayCounts,
    estimate: &mut impl PrimarySink,
) {
    let settings = &integrator.scene.settings;
    let pixel_key = SampleKey::new(settings.seed, x, y, PIXEL_KEY_SAMPLE);
    let (lens_permutation, time_permutation) = (pixel_key.bits(LENS_PERMUTATION), pixel_key.bits(TIME_PERMUTATION));
    let mut packet = PrimaryPacket::new(estimate);
    for i in 0..n {
        let key = SampleKey::new(settings.seed, x, y, i);
        let offset = jittered_grid(i, n, Vec2::new(key.get(PIXEL_JITTER), key.get(PIXEL_JITTER + 1)));
        let lens = jittered_grid(permute(i, n, lens_permutation), n, Vec2::new(key.get(LENS), key.get(LENS + 1)));
        let time = (permute(i, n, time_permutation) as f32 + key.get(TIME)) / n as f32;
        trace_5d(integrator, x, y, [offset, lens], time, &key, counts, &mut packet);
    }
    packet.finish(integrator, counts);
}

/// The uniform 5-D pixel by [`Sampler5d::Net`] and [`Sampler5d::Sobol`]: the first `n`
/// points of the pixel's Owen-scrambled digital sequence from `generator` (seeded by the
/// pixel's own key), dimensions 0–1 the pixel offset, 2–3 the lens point, 4 the time.
fn sample_batch_5d_net<A: Accelerator>(
    integrator: &Integrator<'_, A>,
    x: u32,
    y: u32,
    n: u32,
    generator: Generator,
    counts: &mut RayCounts,
    estimate: &mut impl PrimarySink,
) {
    let settings = &integrator.scene.settings;
    let pixel_key = SampleKey::new(settings.seed, x, y, PIXEL_KEY_SAMPLE);
    let sequence = ScrambledNet {
        generator,
        shuffle: pixel_key.bits(SOBOL_5D),
        scrambles: std::array::from_fn(|d| pixel_key.bits(SOBOL_5D + 1 + d as u32)),
    };
    let has_lens = integrator.scene.camera.has_lens();
    // Pixel offset only, + lens point, + time: trace_5d ignores the coordinates of effects the
    // scene does not use.
    let time_dimension = digital_net::DIMENSIONS - 1;
    let used = if settings.motion_blur.is_some() {
        digital_net::DIMENSIONS
    } else if has_lens {
        4
    } else {
        2
    };
    debug_assert!(used <= generator.dimensions(), "{generator:?} has fewer than the {used} dimensions the scene uses");
    let camera = &integrator.scene.camera;
    let mut packet = PrimaryPacket::new(estimate);
    // A chunk of points at a time, and with a lens their rays too ([`Camera::lens_rays`]): the
    // same rays as `trace_5d`'s, in the same order.
    for first in (0..n).step_by(LENS_RAY_LANES) {
        let lanes = (n - first).min(LENS_RAY_LANES as u32) as usize;
        let p = sequence.leading_coordinates_of::<LENS_RAY_LANES>(first, used);
        let key = |lane: usize| SampleKey::new(settings.seed, x, y, first + lane as u32);
        if has_lens {
            let film = |axis: usize, pixel: u32| std::array::from_fn(|lane| pixel as f32 + p[axis][lane]);
            let rays = camera.lens_rays(&film(0, x), &film(1, y), &p[2], &p[3]).expect("the camera has a lens");
            for (lane, &u) in p[time_dimension].iter().enumerate().take(lanes) {
                let time = settings.motion_blur.map_or(0.0, |(_, shutter)| shutter.sample_inverse(u));
                packet.push(integrator, rays.ray(lane).at_time(time), key(lane).child(STREAM_PRIMARY, 0), counts);
            }
        } else {
            for (lane, ((&offset_x, &offset_y), &u)) in p[0].iter().zip(&p[1]).zip(&p[time_dimension]).enumerate().take(lanes) {
                trace_5d(integrator, x, y, [Vec2::new(offset_x, offset_y), Vec2::ZERO], u, &key(lane), counts, &mut packet);
            }
        }
    }
    packet.finish(integrator, counts);
}

/// Batch `batch` of an adaptive 5-D pixel: the samples `batch·n .. (batch+1)·n` of three
/// shuffled, Owen-scrambled (0, 2)-sequences (pixel offset, lens point, and time from the
/// first coordinate of a third), each seeded by the pixel. With `n` a power of two every batch
/// is a stratified set on its own, and the batches together stay stratified (every 2^m
/// prefix is a (0, m, 2)-net): a pixel that takes 4 batches of 16 is as well stratified as one
/// 64-sample set.
fn sample_batch_5d_progressive<A: Accelerator>(
    integrator: &Integrator<'_, A>,
    x: u32,
    y: u32,
    n: u32,
    batch: u32,
    counts: &mut RayCounts,
    estimate: &mut impl PrimarySink,
) {
    let settings = &integrator.scene.settings;
    let pixel_key = SampleKey::new(settings.seed, x, y, PIXEL_KEY_SAMPLE);
    let stream = |d: u32| Sobol02 { shuffle: pixel_key.bits(d), scramble_x: pixel_key.bits(d + 1), scramble_y: pixel_key.bits(d + 2) };
    let (area, lens, time) = (stream(SOBOL_PIXEL), stream(SOBOL_LENS), stream(SOBOL_TIME));
    let indices = batch * n..(batch + 1) * n;
    sample_batch_5d_pairs(integrator, x, y, indices, |i| area.point(i), |i| lens.point(i), |i| time.first(i), counts, estimate);
}

/// The uniform 5-D pixel by [`Sampler5d::Pmj02`]: the first `n` points of three pmj02
/// sequences ([`Pmj02Stream`]: a precomputed set chosen and digitally shifted by the pixel's
/// own key), each visited in its own order ([`ShuffledPmj02`]), the pixel offsets from one,
/// the lens points from another, the times from the first coordinate of a third. For `n` =
/// 2^m ≤ 4096 each pair has one point in each elementary interval of area 2^−m (beyond, each
/// block of 4096 on its own).
fn sample_batch_5d_pmj02<A: Accelerator>(
    integrator: &Integrator<'_, A>,
    x: u32,
    y: u32,
    n: u32,
    counts: &mut RayCounts,
    estimate: &mut impl PrimarySink,
) {
    let settings = &integrator.scene.settings;
    let pixel_key = SampleKey::new(settings.seed, x, y, PIXEL_KEY_SAMPLE);
    let sequence = |d: u32| ShuffledPmj02 {
        stream: Pmj02Stream { set: pixel_key.bits(d), shift_x: pixel_key.bits(d + 1), shift_y: pixel_key.bits(d + 2) },
        shuffle: pixel_key.bits(d + 3),
        n,
    };
    let (area, lens, time) = (sequence(PMJ02_PIXEL), sequence(PMJ02_LENS), sequence(PMJ02_TIME));
    sample_batch_5d_pairs(integrator, x, y, 0..n, |i| area.point(i), |i| lens.point(i), |i| time.first(i), counts, estimate);
}

/// The 5-D samples `indices` of a pixel whose pixel offset, lens point and time come from
/// separate sequences (`area`, `lens`, `time` of the sample index): the lens point only with a
/// lens and the time only with motion blur are evaluated (the others would be ignored).
#[allow(clippy::too_many_arguments)]
#[inline]
fn sample_batch_5d_pairs<A: Accelerator>(
    integrator: &Integrator<'_, A>,
    x: u32,
    y: u32,
    indices: std::ops::Range<u32>,
    area: impl Fn(u32) -> Vec2,
    lens: impl Fn(u32) -> Vec2,
    time: impl Fn(u32) -> f32,
    counts: &mut RayCounts,
    estimate: &mut impl PrimarySink,
) {
    let settings = &integrator.scene.settings;
    let (has_lens, has_time) = (integrator.scene.camera.has_lens(), settings.motion_blur.is_some());
    let mut packet = PrimaryPacket::new(estimate);
    for i in indices {
        let key = SampleKey::new(settings.seed, x, y, i);
        let uv = [area(i), if has_lens { lens(i) } else { Vec2::ZERO }];
        let u = if has_time { time(i) } else { 0.0 };
        trace_5d(integrator, x, y, uv, u, &key, counts, &mut packet);
    }
    packet.finish(integrator, counts);
}

/// One 5-D sample: the primary ray through pixel offset `uv[0]` ∈ [0, 1)², lens point `uv[1]`
/// (ignored without a lens) and shutter position `u` ∈ [0, 1) (ignored without motion blur),
/// added to `packet`.
#[allow(clippy::too_many_arguments)]
#[inline]
fn trace_5d<A: Accelerator>(
    integrator: &Integrator<'_, A>,
    x: u32,
    y: u32,
    uv: [Vec2; 2],
    u: f32,
    key: &SampleKey,
    counts: &mut RayCounts,
    packet: &mut PrimaryPacket<'_, impl PrimarySink>,
) {
    let scene = integrator.scene;
    let lens = if scene.camera.has_lens() { uv[1] } else { Vec2::ZERO };
    let time = scene.settings.motion_blur.map_or(0.0, |(_, shutter)| shutter.sample_inverse(u));
    let ray = scene.camera.lens_ray(x as f32 + uv[0].x, y as f32 + uv[0].y, lens).at_time(time);
    packet.push(integrator, ray, key.child(STREAM_PRIMARY, 0), counts);
}

/// Bundle `bundle` of a pixel in nested mode: the whole antialiasing bundle with, for each of
/// its rays, `times` time rays and for each of those the lens bundle; its sample indices are
/// `bundle·size .. (bundle+1)·size` (size = the rays of the bundle). Bundle 0 is the uniform
/// nested pixel.
fn sample_bundle_nested<A: Accelerator>(
    integrator: &Integrator<'_, A>,
    x: u32,
    y: u32,
    times: u32,
    bundle: u32,
    counts: &mut RayCounts,
    estimate: &mut impl PrimarySink,
) {
    let scene = integrator.scene;
    let settings = &scene.settings;
    let camera = &scene.camera;
    let has_lens = camera.has_lens();
    let seed = settings.seed;
    let aa = if settings.antialiasing { settings.antialiasing_samples.max(1) } else { 1 };
    let lenses = if has_lens { settings.lens_samples } else { 1 };
    let first = bundle * aa * times * lenses;
    let mut packet = PrimaryPacket::new(estimate);
    for cell in 0..aa {
        let (fx, fy) = if settings.antialiasing {
            let jitter = if settings.jitter {
                let key = SampleKey::new(seed, x, y, first + cell);
                Vec2::new(key.get(PIXEL_JITTER), key.get(PIXEL_JITTER + 1))
            } else {
                Vec2::splat(0.5)
            };
            let offset = jittered_grid(cell, aa, jitter);
            (x as f32 + offset.x, y as f32 + offset.y)
        } else {
            (x as f32 + 0.5, y as f32 + 0.5)
        };
        for time_index in 0..times {
            let time = match settings.motion_blur {
                Some((_, shutter)) => {
                    let key = SampleKey::new(seed, x, y, first + cell * times + time_index);
                    shutter.sample_rejection(|k| key.get(SHUTTER_REJECTION + k))
                }
                None => 0.0,
            };
            let bundle_first = first + (cell * times + time_index) * lenses;
            if has_lens {
                // The lens bundle a chunk at a time ([`Camera::lens_rays`]; the rays of
                // `Camera::lens_ray`, in the same order).
                let grid = JitteredGrid::new(lenses);
                for chunk in (0..lenses).step_by(LENS_RAY_LANES) {
                    let lanes = (lenses - chunk).min(LENS_RAY_LANES as u32) as usize;
                    let key = |lane: usize| SampleKey::new(seed, x, y, bundle_first + chunk + lane as u32);
                    let (mut u, mut v) = ([0.0; LENS_RAY_LANES], [0.0; LENS_RAY_LANES]);
                    for lane in 0..lanes {
                        let key = key(lane);
                        let point = grid.sample(chunk + lane as u32, Vec2::new(key.get(LENS), key.get(LENS + 1)));
                        (u[lane], v[lane]) = (point.x, point.y);
                    }
                    let rays = camera.lens_rays(&[fx; LENS_RAY_LANES], &[fy; LENS_RAY_LANES], &u, &v).expect("the camera has a lens");
                    for lane in 0..lanes {
                        packet.push(integrator, rays.ray(lane).at_time(time), key(lane).child(STREAM_PRIMARY, 0), counts);
                    }
                }
            } else {
                let key = SampleKey::new(seed, x, y, bundle_first);
                packet.push(integrator, camera.primary_ray(fx, fy).at_time(time), key.child(STREAM_PRIMARY, 0), counts);
            }
        }
    }
    packet.finish(integrator, counts);
}

/// Renders batch `b` of a pixel into the sink.
type Batch<'f, S> = &'f dyn Fn(u32, &mut RayCounts, &mut S);

/// The samples of pixel (`x`, `y`) as the scene's settings ask: uniform ([`render_pixel`]'s
/// samples) or, with [`RenderSettings::adaptive`](crate::scene::RenderSettings::adaptive),
/// adaptive in batches:
///
/// - a batch is, in 5-D mode, [`ADAPTIVE_BATCH_5D`] samples (or `max_samples` when fewer)
///   with their own sample-index range, drawn from progressive (0, 2)-sequences so that each
///   batch is a stratified set and all batches together are one (see
///   `sample_batch_5d_progressive`); in nested mode one whole pixel bundle
///   (antialiasing × `times` × lens rays) with its own index range;
/// - the first batches hold at least [`ADAPTIVE_FIRST_SAMPLES`] rays (one 5-D batch, or as
///   many nested bundles as needed);
/// - after that the pixel stops as soon as [`PixelEstimate::meets`] the noise target, or
///   when another batch would pass `max_samples` (at least one batch is always taken).
///
/// Every sample is a pure function of (seed, pixel, sample index), so the result does not
/// depend on threads or tile order.
pub fn render_pixel_estimate<A: Accelerator>(
    integrator: &Integrator<'_, A>,
    x: u32,
    y: u32,
    times: u32,
    counts: &mut RayCounts,
) -> PixelEstimate {
    render_pixel_samples(integrator, x, y, times, counts)
}

/// [`render_pixel_estimate`] into any [`PrimarySink`]: the same samples, in the same order
/// (the adaptive stop reads the sink's [`PrimarySink::estimate`]).
pub fn render_pixel_samples<A: Accelerator, S: PrimarySink>(
    integrator: &Integrator<'_, A>,
    x: u32,
    y: u32,
    times: u32,
    counts: &mut RayCounts,
) -> S {
    let settings = &integrator.scene.settings;
    let mut estimate = S::default();
    let Some(adaptive) = settings.adaptive else {
        sample_uniform(integrator, x, y, times, counts, &mut estimate);
        return estimate;
    };
    let max_samples = adaptive.max_samples.max(1);
    let (batch_size, run): (u32, Batch<'_, S>) = if settings.raytrace5d {
        let n = ADAPTIVE_BATCH_5D.min(max_samples);
        (n, &move |batch, counts, estimate| sample_batch_5d_progressive(integrator, x, y, n, batch, counts, estimate))
    } else {
        let aa = if settings.antialiasing { settings.antialiasing_samples.max(1) } else { 1 };
        let lenses = if integrator.scene.camera.has_lens() { settings.lens_samples } else { 1 };
        (aa * times * lenses, &move |batch, counts, estimate| sample_bundle_nested(integrator, x, y, times, batch, counts, estimate))
    };
    let max_batches = (max_samples / batch_size).max(1);
    let first_batches = ADAPTIVE_FIRST_SAMPLES.div_ceil(batch_size).clamp(1, max_batches);
    for batch in 0..max_batches {
        run(batch, counts, &mut estimate);
        if batch + 1 >= first_batches && estimate.estimate().meets(adaptive.noise_target) {
            break;
        }
    }
    estimate
}

/// How a render runs: its threads, which of its tiles, when it stops and who hears of each
/// finished tile. `RenderOptions::default()` renders every tile on all cores.
#[derive(Clone, Copy, Default)]
pub struct RenderOptions<'a> {
    /// Worker threads (0 = all cores).
    pub threads: usize,
    /// Indices into [`tiles`] of the tiles to render (the others stay black); `None` = all.
    /// Indices out of range are ignored; a repeated index is rendered once.
    pub tiles: Option<&'a [usize]>,
    /// Once set, no new tile starts: tiles already started finish.
    pub cancel: Option<&'a AtomicBool>,
    /// Called after each tile (from any thread, tiles in any order) with its pixels.
    pub on_tile: Option<&'a (dyn Fn(&TileUpdate<'_>) + Sync)>,
}

/// A tile just finished, as [`RenderOptions::on_tile`] hears of it.
#[derive(Clone, Copy, Debug)]
pub struct TileUpdate<'a> {
    /// The tile's index in [`tiles`] and its rectangle.
    pub index: usize,
    pub tile: Tile,
    /// Its pixels, row by row (`tile.x1 - tile.x0` per row), linear RGB.
    pub pixels: &'a [Vec3],
    /// Tiles finished so far (this one included) and tiles to render in all.
    pub done: usize,
    pub total: usize,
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
    let on_tile = |update: &TileUpdate<'_>| progress(update.done, update.total);
    render_with(scene, accelerator, &RenderOptions { threads, tiles: None, cancel: Some(cancel), on_tile: Some(&on_tile) })
}

/// Renders the tiles `options` selects. Every pixel is a pure function of the scene and its
/// position, so a tile is the same whichever tiles, threads or order rendered it.
///
/// # Errors
/// When the thread pool cannot be created.
pub fn render_with<A: Accelerator>(
    scene: &Scene,
    accelerator: &A,
    options: &RenderOptions<'_>,
) -> Result<(Film, RenderStatistics), rayon::ThreadPoolBuildError> {
    render_tiles(scene, accelerator, options, false).map(|(film, _, statistics)| (film, statistics))
}

/// [`render_with`] that also gathers the AOVs ([`crate::aov`]) of every rendered pixel (the
/// others keep [`AovPixel::default`]). The colour is bit for bit that of [`render_with`]: the
/// same samples, only their first hits are also recorded.
///
/// # Errors
/// When the thread pool cannot be created.
pub fn render_with_aovs<A: Accelerator>(
    scene: &Scene,
    accelerator: &A,
    options: &RenderOptions<'_>,
) -> Result<(Film, AovImages, RenderStatistics), rayon::ThreadPoolBuildError> {
    let (film, aovs, statistics) = render_tiles(scene, accelerator, options, true)?;
    Ok((film, aovs.expect("asked for the AOVs"), statistics))
}

/// The render of [`render_with`], with the AOVs when `aovs` (checked once per pixel).
fn render_tiles<A: Accelerator>(
    scene: &Scene,
    accelerator: &A,
    options: &RenderOptions<'_>,
    aovs: bool,
) -> Result<(Film, Option<AovImages>, RenderStatistics), rayon::ThreadPoolBuildError> {
    let started = Instant::now();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(options.threads).build()?;
    let (width, height) = (scene.settings.width, scene.settings.height);
    let integrator = Integrator::new(scene, accelerator);
    let all = tiles(width, height);
    let selected: Vec<usize> = match options.tiles {
        None => (0..all.len()).collect(),
        Some(indices) => {
            let mut indices: Vec<usize> = indices.iter().copied().filter(|&i| i < all.len()).collect();
            indices.sort_unstable();
            indices.dedup();
            indices
        }
    };
    let mut mask_counts = RayCounts::default();
    let mask = if scene.settings.motion_mask && !scene.settings.raytrace5d && !selected.is_empty() {
        // Only the selected tiles' pixels (a part of a split render probes its own).
        let needed = (selected.len() < all.len()).then(|| {
            let mut needed = vec![false; width as usize * height as usize];
            for tile in selected.iter().map(|&i| all[i]) {
                for y in tile.y0..tile.y1 {
                    needed[(y * width + tile.x0) as usize..(y * width + tile.x1) as usize].fill(true);
                }
            }
            needed
        });
        Some(pool.install(|| motion_mask_of(scene, accelerator, needed.as_deref(), &mut mask_counts)))
    } else {
        None
    };
    let full_times = scene.settings.motion_blur.map_or(1, |(n, _)| n);
    let never = AtomicBool::new(false);
    let cancel = options.cancel.unwrap_or(&never);
    let done = AtomicUsize::new(0);
    let film = Mutex::new(Film::new(width, height));
    let aov_images = aovs.then(|| Mutex::new(AovImages::new(width, height)));
    let finished = Mutex::new(Vec::with_capacity(selected.len()));
    let total_counts = Mutex::new(RayCounts::default());
    let total_samples = AtomicU64::new(0);
    let pixels_by_samples = Mutex::new(BTreeMap::new());
    pool.install(|| {
        selected.par_iter().for_each(|&index| {
            if cancel.load(Ordering::Relaxed) {
                return;
            }
            let tile = all[index];
            let mut counts = RayCounts::default();
            let mut samples = 0u64;
            let mut histogram = BTreeMap::<u32, u64>::new();
            let mut block = Vec::with_capacity(((tile.x1 - tile.x0) * (tile.y1 - tile.y0)) as usize);
            let mut aov_block: Vec<AovPixel> = Vec::with_capacity(if aovs { block.capacity() } else { 0 });
            for y in tile.y0..tile.y1 {
                for x in tile.x0..tile.x1 {
                    let times = match &mask {
                        Some(mask) if !mask[y as usize * width as usize + x as usize] => 1,
                        _ => full_times,
                    };
                    let estimate = if aovs {
                        let samples: AovSamples = render_pixel_samples(&integrator, x, y, times, &mut counts);
                        aov_block.push(samples.aov.finish(&samples.estimate));
                        samples.estimate
                    } else {
                        render_pixel_estimate(&integrator, x, y, times, &mut counts)
                    };
                    samples += u64::from(estimate.count());
                    *histogram.entry(estimate.count()).or_default() += 1;
                    block.push(estimate.mean());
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
            if let Some(images) = &aov_images {
                let mut images = images.lock().expect("no panics while holding the AOVs");
                let w = (tile.x1 - tile.x0) as usize;
                for (row, y) in (tile.y0..tile.y1).enumerate() {
                    let start = y as usize * width as usize + tile.x0 as usize;
                    images.pixels[start..start + w].copy_from_slice(&aov_block[row * w..(row + 1) * w]);
                }
            }
            finished.lock().expect("no panics while holding the list").push(index);
            total_counts.lock().expect("no panics while holding the counts").add(&counts);
            total_samples.fetch_add(samples, Ordering::Relaxed);
            let mut all_pixels = pixels_by_samples.lock().expect("no panics while holding the histogram");
            for (count, pixels) in histogram {
                *all_pixels.entry(count).or_default() += pixels;
            }
            drop(all_pixels);
            let done = done.fetch_add(1, Ordering::Relaxed) + 1;
            if let Some(on_tile) = options.on_tile {
                on_tile(&TileUpdate { index, tile, pixels: &block, done, total: selected.len() });
            }
        });
    });
    let mut rays = total_counts.into_inner().expect("not poisoned");
    rays.add(&mask_counts);
    let mut finished_tiles = finished.into_inner().expect("not poisoned");
    finished_tiles.sort_unstable();
    let statistics = RenderStatistics {
        rays,
        samples: total_samples.into_inner(),
        seconds: started.elapsed().as_secs_f64(),
        threads: pool.current_num_threads(),
        tiles_done: done.load(Ordering::Relaxed),
        tiles_total: selected.len(),
        finished_tiles,
        pixels_by_samples: pixels_by_samples.into_inner().expect("not poisoned"),
    };
    let aov_images = aov_images.map(|images| images.into_inner().expect("not poisoned"));
    Ok((film.into_inner().expect("not poisoned"), aov_images, statistics))
}

/// [`render_until`] on any built backend, each kind through its own monomorphised renderer
/// (no dynamic dispatch per ray).
///
/// # Errors
/// When the thread pool cannot be created.
pub fn render_backend(
    scene: &Scene,
    backend: &crate::accel::backend::Backend<'_>,
    threads: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
    cancel: &AtomicBool,
) -> Result<(Film, RenderStatistics), rayon::ThreadPoolBuildError> {
    let on_tile = |update: &TileUpdate<'_>| progress(update.done, update.total);
    render_backend_with(scene, backend, &RenderOptions { threads, tiles: None, cancel: Some(cancel), on_tile: Some(&on_tile) })
}

/// [`render_with_aovs`] on any built backend, each kind through its own monomorphised renderer.
///
/// # Errors
/// When the thread pool cannot be created.
pub fn render_backend_with_aovs(
    scene: &Scene,
    backend: &crate::accel::backend::Backend<'_>,
    options: &RenderOptions<'_>,
) -> Result<(Film, AovImages, RenderStatistics), rayon::ThreadPoolBuildError> {
    use crate::accel::backend::Backend;
    match backend {
        Backend::List(a) => render_with_aovs(scene, a, options),
        Backend::KdTree(a) => render_with_aovs(scene, a, options),
        #[cfg(any(feature = "embree", feature = "embree4"))]
        Backend::Embree(a) => render_with_aovs(scene, a, options),
    }
}

/// [`render_with`] on any built backend, each kind through its own monomorphised renderer.
///
/// # Errors
/// When the thread pool cannot be created.
pub fn render_backend_with(
    scene: &Scene,
    backend: &crate::accel::backend::Backend<'_>,
    options: &RenderOptions<'_>,
) -> Result<(Film, RenderStatistics), rayon::ThreadPoolBuildError> {
    use crate::accel::backend::Backend;
    match backend {
        Backend::List(a) => render_with(scene, a, options),
        Backend::KdTree(a) => render_with(scene, a, options),
        #[cfg(any(feature = "embree", feature = "embree4"))]
        Backend::Embree(a) => render_with(scene, a, options),
    }
}
