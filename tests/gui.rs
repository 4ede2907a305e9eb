//! The windows end to end: the play window under a virtual X display (`xvfb-run`, driven by
//! `xdotool`, screenshotted by ImageMagick's `import`; `scripts/install-deps` installs all
//! three), and what `turboray` does without a display.
//!
//! The window test runs this test binary again inside `xvfb-run -a` (the ignored test
//! `window_session`), so that it gets a display of its own. Xvfb runs no window manager:
//! the window is focused with `xdotool windowfocus --sync`, keys are sent to the focused
//! window (winit ignores `key --window`), and the window is found by polling `xdotool search`.
//! With `TURBORAY_GUI_SCREENSHOTS=DIR` the session also copies its three screenshots (play
//! view, dialog, finished render) into DIR (how docs/images got them).
#![cfg(feature = "gui")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use glam::Vec3;
use turboray::billiard::{CameraView, Layout, Room};
use turboray::gui::app::{play_scene, PLAY_RESOLUTION};
use turboray::gui::controls::FlyCamera;
use turboray::gui::view::PlayView;

const BIN: &str = env!("CARGO_BIN_EXE_turboray");
/// The session's directory, set by the outer test.
const SESSION_DIR: &str = "TURBORAY_GUI_SESSION_DIR";

/// A command without any display in its environment.
fn without_display(command: &mut Command) -> &mut Command {
    command.env_remove("DISPLAY").env_remove("WAYLAND_DISPLAY").env_remove("WAYLAND_SOCKET")
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn without_a_display_the_play_window_says_how_to_render_a_file_and_exits_with_2() {
    for args in [&[][..], &["play"][..]] {
        let output = without_display(&mut Command::new(BIN)).args(args).output().expect("turboray runs");
        assert_eq!(output.status.code(), Some(2), "turboray {args:?}: {}", stderr(&output));
        assert_eq!(stderr(&output), format!("{}\n", turboray::gui::NO_DISPLAY_MESSAGE), "turboray {args:?}");
        assert!(output.stdout.is_empty());
    }
    assert!(turboray::gui::NO_DISPLAY_MESSAGE.contains("turboray scene.ray"));
}

#[test]
fn preview_without_a_display_says_so_and_writes_the_same_image() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let (plain, preview) = (dir.path().join("plain.png"), dir.path().join("preview.png"));
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/billiard.ray");
    let run = |extra: &[&str], out: &Path| {
        without_display(&mut Command::new(BIN))
            .arg(&scene)
            .args(["--width", "96", "-q", "-o"])
            .arg(out)
            .args(extra)
            .output()
            .expect("turboray runs")
    };
    let output = run(&[], &plain);
    assert!(output.status.success(), "{}", stderr(&output));
    let output = run(&["--preview"], &preview);
    assert!(output.status.success(), "{}", stderr(&output));
    assert_eq!(stderr(&output), "--preview: no display (DISPLAY and WAYLAND_DISPLAY are unset): rendering without the window\n");
    assert_eq!(std::fs::read(&plain).expect("plain"), std::fs::read(&preview).expect("preview"));
}

#[test]
fn the_play_window_under_xvfb() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let status = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1280x800x24"])
        .arg(std::env::current_exe().expect("this test binary"))
        .args(["--exact", "window_session", "--ignored", "--nocapture", "--test-threads=1"])
        .env(SESSION_DIR, dir.path())
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("WAYLAND_SOCKET")
        .status()
        .expect("xvfb-run (scripts/install-deps installs xvfb)");
    assert!(status.success(), "the window session failed (its output is above)");
    assert!(dir.path().join("output.png").exists(), "the session did not run");
}

/// Runs a helper program and returns its standard output.
fn run(program: &str, args: &[&str]) -> String {
    let output = Command::new(program).args(args).output().unwrap_or_else(|e| panic!("{program}: {e}"));
    assert!(output.status.success(), "{program} {args:?}: {}", stderr(&output));
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// Polls `condition` every 100 ms for up to `seconds`.
fn wait_for<T>(seconds: u64, what: &str, mut condition: impl FnMut() -> Option<T>) -> T {
    let start = Instant::now();
    loop {
        if let Some(value) = condition() {
            return value;
        }
        assert!(start.elapsed() < Duration::from_secs(seconds), "waited {seconds} s for {what}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// A screenshot of the whole screen, RGB.
fn screenshot(path: &Path) -> image::RgbImage {
    run("import", &["-window", "root", path.to_str().expect("a UTF-8 path")]);
    image::open(path).expect("the screenshot").to_rgb8()
}

/// The window's position and size on the screen.
fn geometry(window: &str) -> (u32, u32, u32, u32) {
    let text = run("xdotool", &["getwindowgeometry", "--shell", window]);
    let value = |key: &str| -> u32 {
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("{key}=")))
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("{key} in {text}"))
    };
    (value("X"), value("Y"), value("WIDTH"), value("HEIGHT"))
}

fn distance(a: [u8; 3], b: [u8; 3]) -> u8 {
    a.iter().zip(b).map(|(&x, y)| x.abs_diff(y)).max().expect("three channels")
}

#[test]
#[ignore = "run inside xvfb-run by the_play_window_under_xvfb"]
fn window_session() {
    let dir = PathBuf::from(std::env::var_os(SESSION_DIR).expect("started by the_play_window_under_xvfb"));
    assert!(std::env::var_os("DISPLAY").is_some(), "no DISPLAY: run by the_play_window_under_xvfb");
    let mut child = Command::new(BIN)
        .arg("play")
        .current_dir(&dir)
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("WAYLAND_SOCKET")
        .stdout(Stdio::inherit())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("turboray play starts");
    let window = wait_for(60, "the play window", || {
        let out = Command::new("xdotool").args(["search", "--onlyvisible", "--name", "turboray play"]).output().ok()?;
        String::from_utf8_lossy(&out.stdout).lines().next().map(str::to_owned)
    });
    let (x, y, width, height) = geometry(&window);

    // What the play view shows at the start: the standard room from its camera, the balls
    // where the room file puts them (the same scene and camera as the window's).
    let room = Room::standard().clone();
    let layout = Layout::of_room(&room);
    let (scene, balls) = play_scene(&room, &layout).expect("the play scene");
    let (w, h) = PLAY_RESOLUTION;
    let mut view = PlayView::new(&scene, &balls, w, h, 0).expect("the play view");
    let fly = FlyCamera::from_camera(&scene.camera, Vec3::from_array(CameraView::of_room(&room).up));
    let camera = fly.camera(w, h);
    // Refined as the window's is after a few seconds (the window has about as many samples).
    for _ in 0..32 {
        view.render_frame(&camera, Some(&camera));
    }
    let expected = view.rgba8();
    let expected_at = |u: f32, v: f32| {
        let i = (v as usize * w as usize + u as usize) * 4;
        [expected[i], expected[i + 1], expected[i + 2]]
    };
    // The film position of a world point.
    let project = |p: Vec3| {
        let d = p - camera.position;
        let z = d.dot(camera.forward);
        let sx = d.dot(camera.right) / z / camera.half_width;
        let sy = d.dot(camera.up) / z / camera.half_height;
        ((sx + 1.0) / 2.0 * w as f32, (1.0 - sy) / 2.0 * h as f32)
    };

    // Let the view refine, then find the image in the window: it fills the window's width
    // (the view area is taller than 16:9) and is centred in the area above the status panel;
    // the window's background is darker than anything in the room.
    std::thread::sleep(Duration::from_secs(3));
    let shot = screenshot(&dir.join("play.png"));
    let column = x + width / 3;
    let top = (y..y + height).find(|&row| shot.get_pixel(column, row).0.iter().any(|&c| c > 20)).expect("the image in the window") - y;
    let scale = width as f32 / w as f32;
    let on_screen = |(u, v): (f32, f32)| (x + (u * scale) as u32, y + top + (v * scale) as u32);
    let mut checked = 0;
    for (i, placement) in layout.balls.iter().enumerate() {
        if !placement.visible {
            continue;
        }
        let (u, v) = project(room.table.ball_centre(placement.position));
        assert!(u > 0.0 && v > 0.0 && u < w as f32 && v < h as f32, "ball {i} is in view");
        let want = expected_at(u, v);
        let (sx, sy) = on_screen((u, v));
        let got = shot.get_pixel(sx, sy).0;
        assert!(distance(got, want) <= 24, "ball {i} at ({sx}, {sy}): the window shows {got:?}, the play view renders {want:?}");
        checked += 1;
    }
    assert_eq!(checked, 4, "the standard room starts with four balls");
    // The felt between the balls: green in the play view and in the window.
    let felt = project(Vec3::new(0.0, room.table.felt_height, 30.0));
    let want = expected_at(felt.0, felt.1);
    assert!(want[1] > want[0] + 20 && want[1] > want[2] + 20, "the felt is green in the play view: {want:?}");
    let (sx, sy) = on_screen(felt);
    let got = shot.get_pixel(sx, sy).0;
    assert!(distance(got, want) <= 24, "felt at ({sx}, {sy}): the window shows {got:?}, the play view renders {want:?}");

    // Enter, Enter: the camera-and-time mode, then the dialog; Enter: OK.
    run("xdotool", &["windowfocus", "--sync", &window]);
    run("xdotool", &["key", "Return"]);
    std::thread::sleep(Duration::from_millis(500));
    run("xdotool", &["key", "Return"]);
    std::thread::sleep(Duration::from_millis(1000));
    let dialog = screenshot(&dir.join("dialog.png"));
    assert_ne!(dialog.as_raw(), shot.as_raw(), "the dialog is shown");
    run("xdotool", &["key", "Return"]);
    let output = dir.join("output.png");
    wait_for(300, "output.png", || output.exists().then_some(()));
    std::thread::sleep(Duration::from_millis(1000));
    screenshot(&dir.join("finished.png"));
    child.kill().expect("the window closes");
    let _ = child.wait();

    // The window's image is the command line's render of the moment it wrote beside it.
    let moment = dir.join("output.ray");
    let cli = dir.join("cli.png");
    let out = Command::new(BIN).arg(&moment).arg("-q").arg("-o").arg(&cli).output().expect("turboray renders");
    assert!(out.status.success(), "{}", stderr(&out));
    let (a, b) = (image::open(&output).expect("output.png").to_rgb8(), image::open(&cli).expect("cli.png").to_rgb8());
    assert_eq!(a.dimensions(), b.dimensions());
    assert!(a.as_raw() == b.as_raw(), "the window's render differs from turboray output.ray");

    if let Some(target) = std::env::var_os("TURBORAY_GUI_SCREENSHOTS") {
        let target = PathBuf::from(target);
        for (name, crop) in [("play.png", "play_window.png"), ("dialog.png", "play_dialog.png"), ("finished.png", "play_render.png")] {
            let full = image::open(dir.join(name)).expect("a screenshot").to_rgb8();
            let window_only = image::imageops::crop_imm(&full, x, y, width, height).to_image();
            window_only.save(target.join(crop)).expect("the screenshot is copied");
        }
    }
}
