//! The image is a pure function of the scene and the seed.

mod common;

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
