//! The command line's tools besides rendering: `compare` (the same rays through several
//! backends, every difference classified), `bench` (build and trace speed per backend),
//! `tradeoff` (error against time per value of a sampling setting, with its `plot`) and
//! `speed_chapter` (the thesis' speed chapter measured on turboray), the last two keeping their
//! converged references in a `reference_cache`; `timing` (a thread's CPU time, for the
//! measuring examples).

pub mod bench;
pub mod compare;
pub mod plot;
pub mod reference_cache;
pub mod speed_chapter;
pub mod timing;
pub mod tradeoff;

use crate::accel::{Accelerator, PACKET_LANES};
use crate::math::{spawn_ray_to, Ray};
use crate::sampling::SampleKey;
use crate::scene::Scene;

/// Pixels per packet tile of [`camera_rays`]: 4 × 2 ([`PACKET_LANES`] = 8).
pub const PACKET_TILE: (u32, u32) = (4, PACKET_LANES as u32 / 4);

/// The scene camera's pinhole rays through every pixel centre, at times spread over the
/// shutter when something moves, in tiles of [`PACKET_TILE`] pixels (row by row within a tile,
/// tiles row by row; cut at the image's edges): every [`PACKET_LANES`] consecutive rays are a
/// packet of neighbouring pixels.
#[must_use]
pub fn camera_rays(scene: &Scene, seed: u64) -> Vec<Ray> {
    let (w, h) = (scene.settings.width, scene.settings.height);
    let (tile_width, tile_height) = PACKET_TILE;
    let mut rays = Vec::with_capacity(w as usize * h as usize);
    for tile_y in (0..h).step_by(tile_height as usize) {
        for tile_x in (0..w).step_by(tile_width as usize) {
            for y in tile_y..(tile_y + tile_height).min(h) {
                for x in tile_x..(tile_x + tile_width).min(w) {
                    let ray = scene.camera.primary_ray(x as f32 + 0.5, y as f32 + 0.5);
                    rays.push(ray.at_time(ray_time(scene, seed, x, y)));
                }
            }
        }
    }
    rays
}

/// A time in the open shutter (uniform) when the scene moves, else 0.
#[must_use]
pub fn ray_time(scene: &Scene, seed: u64, a: u32, b: u32) -> f32 {
    let (t0, t1) = scene.geometry.time_range;
    if t1 > t0 && (scene.geometry.has_motion() || scene.lights.iter().any(|l| l.motion.is_some())) {
        t0 + (t1 - t0) * SampleKey::new(seed ^ 0x7115, a, b, 0).get(0)
    } else {
        0.0
    }
}

/// Gives each ray its own time in the shutter when the scene moves (ray `i` gets the time
/// of key (seed, i)).
pub fn assign_times(scene: &Scene, seed: u64, rays: &mut [Ray]) {
    for (i, ray) in rays.iter_mut().enumerate() {
        ray.time = ray_time(scene, seed, i as u32, (i >> 32) as u32);
    }
}

/// Shadow rays from the closest hits of `rays` (as `backend` finds them) to every light's
/// centre, leaving the surface as the renderer's do.
#[must_use]
pub fn shadow_rays(scene: &Scene, backend: &dyn Accelerator, rays: &[Ray]) -> Vec<Ray> {
    let mut out = Vec::new();
    for ray in rays {
        if let Some(hit) = backend.intersect(ray) {
            let s = scene.geometry.surface(ray, &hit);
            for light in &scene.lights {
                out.push(spawn_ray_to(s.point, s.geometric_normal, s.magnitude, light.center(ray.time), ray.time));
            }
        }
    }
    out
}
