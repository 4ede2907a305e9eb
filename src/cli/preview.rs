//! `turboray --preview SCENE`: the render of `cli/render.rs` on a thread of its own, painting
//! its tiles into a canvas that a window shows (`turboray::gui::preview`). Without a display
//! (none named, or none that opens) it says so on standard error and renders without the
//! window.

use std::sync::atomic::AtomicBool;
use std::time::Duration;

use turboray::gui::canvas::TileCanvas;

use super::args::RenderArgs;
use super::Failure;

/// Renders as [`super::render::run`] does, with the preview window when there is a display.
pub fn run(args: &RenderArgs, interrupted: &AtomicBool) -> Result<(), Failure> {
    if !turboray::gui::display_named() {
        eprintln!("--preview: no display (DISPLAY and WAYLAND_DISPLAY are unset): rendering without the window");
        return super::render::run(args, interrupted);
    }
    let canvas = TileCanvas::shared(0, 0);
    std::thread::scope(|scope| {
        let render = scope.spawn(|| super::render::run_with_canvas(args, interrupted, Some(&canvas)));
        // The window opens once the scene is loaded and the image's size is known; a scene
        // that fails to load ends the thread first.
        while canvas.lock().expect("no panics while holding the canvas").width == 0 && !render.is_finished() {
            std::thread::sleep(Duration::from_millis(10));
        }
        if !render.is_finished() || canvas.lock().expect("no panics while holding the canvas").width > 0 {
            let title = format!("turboray: {}", args.scene.as_ref().map_or_else(String::new, |p| p.display().to_string()));
            if let Err(e) = turboray::gui::preview::show(&title, canvas.clone(), interrupted) {
                eprintln!("--preview: cannot open a window ({e}): rendering without it");
            }
        }
        render.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic))
    })
}
