//! The play view's frame loop, without a window: renders frames of the billiard room as the
//! play window does (one sample per pixel per frame, the camera turning every frame so that
//! no frame refines an earlier one, the balls moved every frame) and finds the largest 16:9
//! resolution that holds 25 frames per second.
//!
//! ```sh
//! CARGO_PROFILE_RELEASE_LTO=off CARGO_PROFILE_RELEASE_CODEGEN_UNITS=16 \
//!     cargo run --release --example play_frames -- [--threads N] [--frames F] [--repeats R] [--rack]
//! ```
//!
//! The scene is the play window's: the standard billiard room with its four balls (with
//! `--rack`: all 16 racked), from the room file's camera. Prints one line per resolution
//! (best of R runs of F frames) and the largest one at or above the target.

use std::time::Instant;

use glam::{Quat, Vec2, Vec3};
use turboray::billiard::{CameraView, Layout, Room};
use turboray::gui::app::play_scene;
use turboray::gui::controls::FlyCamera;
use turboray::gui::view::PlayView;

/// The frame rate the play view must hold.
const TARGET_FPS: f64 = 25.0;
/// The widths tried (16:9).
const WIDTHS: [u32; 9] = [320, 480, 560, 640, 720, 800, 960, 1120, 1280];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut threads = 2usize;
    let mut frames = 40u32;
    let mut repeats = 3u32;
    let mut rack = false;
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--threads" => threads = args.next().ok_or("--threads N")?.parse()?,
            "--frames" => frames = args.next().ok_or("--frames F")?.parse()?,
            "--repeats" => repeats = args.next().ok_or("--repeats R")?.parse()?,
            "--rack" => rack = true,
            other => return Err(format!("unknown argument {other} (expected --threads, --frames, --repeats or --rack)").into()),
        }
    }
    let room = Room::standard();
    let layout = if rack { Layout::rack(room) } else { Layout::of_room(room) };
    let (scene, balls) = play_scene(room, &layout)?;
    let up = Vec3::from_array(CameraView::of_room(room).up);
    let shown: Vec<bool> = layout.balls.iter().map(|b| b.visible).collect();
    println!("{} balls on the table, {} threads, best of {repeats} runs of {frames} frames", shown.iter().filter(|&&s| s).count(), threads);
    println!("| resolution | ms per frame | frames/s | Mrays/s |");
    println!("|---|---|---|---|");
    let mut best = None;
    for width in WIDTHS {
        let height = width * 9 / 16;
        let mut view = PlayView::new(&scene, &balls, width, height, threads)?;
        let start_centres: Vec<Vec3> = (0..view.ball_count()).map(|i| view.ball_center(i)).collect();
        let mut fly = FlyCamera::from_camera(&scene.camera, up);
        let mut fastest = f64::INFINITY;
        let mut rays = 0;
        for _ in 0..repeats {
            let started = Instant::now();
            let mut run_rays = 0;
            for frame in 0..frames {
                fly.look(Vec2::new(1.0, 0.0));
                for (i, centre) in start_centres.iter().enumerate() {
                    let shift = Vec3::new((frame as f32 * 0.7 + i as f32).sin(), 0.0, (frame as f32 * 0.5).cos()) * 0.5;
                    view.set_ball(i, *centre + shift, Quat::from_rotation_y(frame as f32 * 0.1), shown[i]);
                }
                run_rays += view.render_frame(&fly.camera(width, height), None).total();
            }
            let seconds = started.elapsed().as_secs_f64();
            if seconds < fastest {
                fastest = seconds;
                rays = run_rays;
            }
        }
        let fps = f64::from(frames) / fastest;
        println!("| {width} × {height} | {:.2} | {fps:.1} | {:.2} |", 1000.0 / fps, rays as f64 / fastest / 1e6);
        if fps >= TARGET_FPS {
            best = Some((width, height, fps));
        } else {
            break;
        }
    }
    match best {
        Some((w, h, fps)) => println!("largest resolution at {TARGET_FPS} frames/s or more: {w} × {h} ({fps:.1} frames/s)"),
        None => println!("no resolution holds {TARGET_FPS} frames/s"),
    }
    Ok(())
}
