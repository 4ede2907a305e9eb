//! The window (feature `gui`): the play window of `turboray` / `turboray play` (the billiard
//! game, the camera-and-time mode, the render dialog and the render refining in the window)
//! and the `--preview` window of the command-line render.
//!
//! - [`app`]: the play window (the game, the camera-and-time mode, the render of a moment).
//! - [`dialog`]: the render dialog.
//! - [`view`]: the play view's real-time image, turboray's own integrator over the room's
//!   kd-tree and the balls tested directly, refining while nothing moves.
//! - [`controls`]: the modes and what the keys, the mouse and the clock do, without a window.
//! - [`canvas`]: a render's image as its tiles finish, shared with the window.
//! - [`preview`]: the `--preview` window.
//! - [`widgets`]: what both windows draw (the image fitted to the window, the progress bar).
//!
//! Nothing here is needed to render: `--no-default-features` builds the renderer without it.

pub mod app;
pub mod canvas;
pub mod controls;
pub mod dialog;
pub mod preview;
pub mod view;
pub mod widgets;

/// What `turboray` says when a window is asked for and there is no display.
pub const NO_DISPLAY_MESSAGE: &str = "the interactive mode needs a display (no DISPLAY or WAYLAND_DISPLAY is set, or none could be \
                                      opened); to render a scene file without a window: turboray scene.ray [output.png]";

/// Whether a display is named by the environment (`DISPLAY` for X11, `WAYLAND_DISPLAY` for
/// Wayland, non-empty). Opening it can still fail; [`preview::show`] reports that.
#[must_use]
pub fn display_named() -> bool {
    ["DISPLAY", "WAYLAND_DISPLAY"].iter().any(|name| std::env::var_os(name).is_some_and(|v| !v.is_empty()))
}

/// The options of every turboray window: OpenGL through glow, a title, an inner size.
#[must_use]
pub fn native_options(title: &str, width: f32, height: f32) -> eframe::NativeOptions {
    eframe::NativeOptions {
        viewport: eframe::egui::ViewportBuilder::default().with_title(title).with_inner_size([width, height]),
        renderer: eframe::Renderer::Glow,
        ..Default::default()
    }
}
