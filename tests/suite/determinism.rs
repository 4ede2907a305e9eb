//! The image is a pure function of the scene and the seed.

use crate::common;

use std::path::Path;

use turboray::scene::Scene;

fn billiard(width: u32, jitter: bool, seed: u64) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/billiard.ray");
    let mut scene = Scene::load(&path).unwrap();
    scene.set_resolution(width, width * 3 / 4);
    scene.settings.jitter = jitter;
    scene.settings.seed = seed;
    scene
}

#[test]
fn one_thread_and_two_threads_give_bit_identical_images() {
    let scene = billiard(96, true, 7);
    let (one, _) = common::render_list(&scene, 1);
    let (two, _) = common::render_list(&scene, 2);
    assert!(one.pixels.iter().zip(&two.pixels).all(|(a, b)| a.to_array().map(f32::to_bits) == b.to_array().map(f32::to_bits)));
}

#[test]
fn the_same_seed_twice_gives_the_same_image_and_another_seed_another() {
    let (a, _) = common::render_list(&billiard(64, true, 1), 2);
    let (b, _) = common::render_list(&billiard(64, true, 1), 2);
    let (c, _) = common::render_list(&billiard(64, true, 2), 2);
    assert_eq!(a, b);
    assert_ne!(a, c, "jittered antialiasing must depend on the seed");
}

#[test]
fn a_subset_of_tiles_renders_those_tiles_bit_for_bit_and_reports_each_one() {
    use std::sync::Mutex;
    use turboray::accel::list::ListAccelerator;
    use turboray::render::{render_with, tiles, RenderOptions, TileUpdate};
    let scene = billiard(100, true, 3);
    let (full, _) = common::render_list(&scene, 2);
    let accelerator = ListAccelerator::new(&scene.geometry);
    let all = tiles(scene.settings.width, scene.settings.height);
    let chosen = [4, 0, 2, 4, 999];
    let heard = Mutex::new(Vec::new());
    let on_tile = |update: &TileUpdate<'_>| {
        let w = (update.tile.x1 - update.tile.x0) as usize;
        for (i, pixel) in update.pixels.iter().enumerate() {
            let (x, y) = (update.tile.x0 as usize + i % w, update.tile.y0 as usize + i / w);
            assert_eq!(*pixel, full.pixels[y * scene.settings.width as usize + x], "tile {} pixel ({x}, {y})", update.index);
        }
        heard.lock().unwrap().push((update.index, update.done, update.total));
    };
    let options = RenderOptions { threads: 2, tiles: Some(&chosen), cancel: None, on_tile: Some(&on_tile) };
    let (part, statistics) = render_with(&scene, &accelerator, &options).unwrap();
    assert_eq!(statistics.finished_tiles, vec![0, 2, 4]);
    assert_eq!((statistics.tiles_done, statistics.tiles_total), (3, 3));
    let mut heard = heard.into_inner().unwrap();
    heard.sort_unstable();
    assert_eq!(heard.iter().map(|h| h.0).collect::<Vec<_>>(), vec![0, 2, 4]);
    assert!(heard.iter().all(|h| h.2 == 3) && heard.iter().map(|h| h.1).max() == Some(3));
    for (index, tile) in all.iter().enumerate() {
        for y in tile.y0..tile.y1 {
            for x in tile.x0..tile.x1 {
                let at = y as usize * scene.settings.width as usize + x as usize;
                let expected = if [0, 2, 4].contains(&index) { full.pixels[at] } else { glam::Vec3::ZERO };
                assert_eq!(part.pixels[at].to_array().map(f32::to_bits), expected.to_array().map(f32::to_bits), "({x}, {y})");
            }
        }
    }
}

#[test]
fn every_5d_sampler_gives_the_same_image_on_one_and_two_threads_and_differs_from_the_others() {
    use turboray::sampling::Sampler5d;
    let mut images = Vec::new();
    for sampler in Sampler5d::ALL {
        // A lens and 64 samples: where the default sampler leaves Sobol's sequence.
        let scene = billiard_5d(sampler, 64, true);
        let (one, _) = common::render_list(&scene, 1);
        let (two, _) = common::render_list(&scene, 2);
        assert_eq!(one, two, "{sampler:?}");
        images.push(one);
    }
    for (i, a) in images.iter().enumerate() {
        for b in &images[i + 1..] {
            assert_ne!(a, b, "the samplers place their samples differently");
        }
    }
}

/// `net` is `sobol` without a lens, and below 64 samples (Niederreiter and Xing's sequences
/// only from there on).
#[test]
fn the_default_5d_sampler_is_sobols_without_a_lens_and_below_64_samples() {
    use turboray::sampling::Sampler5d;
    for (samples, lens) in [(64, false), (63, true), (16, true)] {
        let (net, _) = common::render_list(&billiard_5d(Sampler5d::Net, samples, lens), 2);
        let (sobol, _) = common::render_list(&billiard_5d(Sampler5d::Sobol, samples, lens), 2);
        assert_eq!(net, sobol, "{samples} samples, lens {lens}");
    }
}

/// `billiard.ray` at 40 × 30 in 5-D mode with `samples` rays a pixel placed by `sampler`,
/// through a lens when `lens`.
fn billiard_5d(sampler: turboray::sampling::Sampler5d, samples: u32, lens: bool) -> Scene {
    let mut scene = billiard(40, false, 5);
    scene.settings.raytrace5d = true;
    scene.settings.samples_5d = samples;
    scene.settings.sampler_5d = sampler;
    if lens {
        scene.camera.lens = Some(turboray::camera::Lens { radius: 2.0, focus_distance: 100.0 });
    }
    scene
}

#[test]
fn a_subset_of_tiles_with_the_motion_mask_renders_those_tiles_bit_for_bit() {
    use turboray::accel::list::ListAccelerator;
    use turboray::render::{render_with, tiles, RenderOptions};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/motion_blur.ray");
    let text = std::fs::read_to_string(&path).unwrap().replace(r#"ramp="0.1"/>"#, r#"ramp="0.1" mask="1"/>"#);
    let mut scene = Scene::from_text(&text, &path).unwrap();
    scene.set_resolution(80, 60);
    assert!(scene.settings.motion_mask);
    let (full, _) = common::render_list(&scene, 2);
    let accelerator = ListAccelerator::new(&scene.geometry);
    let all = tiles(scene.settings.width, scene.settings.height);
    let chosen = [1, 3, 4];
    let (part, _) =
        render_with(&scene, &accelerator, &RenderOptions { threads: 2, tiles: Some(&chosen), ..RenderOptions::default() }).unwrap();
    for &index in &chosen {
        let tile = all[index];
        for y in tile.y0..tile.y1 {
            for x in tile.x0..tile.x1 {
                let at = (y * scene.settings.width + x) as usize;
                assert_eq!(part.pixels[at].to_array().map(f32::to_bits), full.pixels[at].to_array().map(f32::to_bits), "({x}, {y})");
            }
        }
    }
}

/// Answers packets one by one through its own single-ray methods (the trait's defaults) when
/// `packets` is false, else by the inner accelerator's packets; counts the rays that came in
/// packets.
struct Packets<'a, A> {
    inner: &'a A,
    packets: bool,
    packet_rays: std::sync::atomic::AtomicUsize,
}

impl<A: turboray::accel::Accelerator> turboray::accel::Accelerator for Packets<'_, A> {
    fn intersect(&self, ray: &turboray::math::Ray) -> Option<turboray::geometry::Hit> {
        self.inner.intersect(ray)
    }
    fn occluded(&self, ray: &turboray::math::Ray) -> bool {
        self.inner.occluded(ray)
    }
    fn occluded_toward_light(&self, ray: &turboray::math::Ray, light: usize) -> bool {
        self.inner.occluded_toward_light(ray, light)
    }
    fn occluded_bundle(&self, rays: &[turboray::math::Ray], light: (glam::Vec3, f32), occluded: &mut [bool]) {
        self.inner.occluded_bundle(rays, light, occluded);
    }
    fn occluded_bundle_predicted(
        &self,
        rays: &[turboray::math::Ray],
        probes: usize,
        light: (glam::Vec3, f32),
        occluded: &mut [bool],
    ) -> turboray::accel::Prediction {
        self.inner.occluded_bundle_predicted(rays, probes, light, occluded)
    }
    fn intersect_packet(&self, rays: &[turboray::math::Ray], hits: &mut [Option<turboray::geometry::Hit>]) {
        self.packet_rays.fetch_add(rays.len(), std::sync::atomic::Ordering::Relaxed);
        if self.packets {
            self.inner.intersect_packet(rays, hits);
        } else {
            for (ray, hit) in rays.iter().zip(hits.iter_mut()) {
                *hit = self.inner.intersect(ray);
            }
        }
    }
}

#[test]
fn primary_rays_in_packets_give_the_image_of_rays_traced_one_by_one() {
    use turboray::accel::kdtree::{KdTree, KdTreeOptions};
    use turboray::accel::with_motion::WithMotion;
    use turboray::render::{render_with, RenderOptions};
    let scene_at = |name: &str| {
        let mut scene = Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name)).unwrap();
        scene.set_resolution(40, 30);
        scene
    };
    let mut five_d = billiard(40, false, 3);
    five_d.settings.raytrace5d = true;
    five_d.settings.samples_5d = 16;
    let scenes = [
        ("billiard", billiard(40, true, 3)),
        ("billiard 5D", five_d),
        ("bunny", scene_at("bunny.ray")),
        ("depth of field", scene_at("depth_of_field.ray")),
        ("motion blur", scene_at("motion_blur.ray")),
    ];
    for (name, scene) in &scenes {
        let accelerator = WithMotion::build(&scene.geometry, |g| Ok::<_, ()>(KdTree::build(g, &KdTreeOptions::default()))).unwrap();
        let mut images = Vec::new();
        for packets in [false, true] {
            let wrapper = Packets { inner: &accelerator, packets, packet_rays: 0.into() };
            let (film, statistics) = render_with(scene, &wrapper, &RenderOptions { threads: 2, ..RenderOptions::default() }).unwrap();
            let rays = wrapper.packet_rays.into_inner();
            assert!(
                rays > 0 && rays as u64 == statistics.rays.primary,
                "{name}: every primary ray comes in a packet ({rays} of {})",
                statistics.rays.primary
            );
            images.push(film.pixels.iter().map(|p| p.to_array().map(f32::to_bits)).collect::<Vec<_>>());
        }
        assert!(images[0] == images[1], "{name}: the packets' image differs from the one-by-one image");
    }
}
