//! The `--preview` window: the command-line render refining tile by tile. The render runs on
//! its own threads and paints into a [`SharedCanvas`]; this window shows it with a progress
//! bar and the ETA. `Escape` or closing the window while it runs sets the cancel flag (as
//! Ctrl-C does: the render stops at the next tile); after the render the window stays until
//! it is closed.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use eframe::egui;

use super::canvas::SharedCanvas;
use super::widgets;

/// The preview window's app.
struct Preview<'a> {
    canvas: SharedCanvas,
    cancel: &'a AtomicBool,
    texture: Option<egui::TextureHandle>,
    seen: Option<u64>,
}

impl eframe::App for Preview<'_> {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        let canvas = self.canvas.lock().expect("no panics while holding the canvas").clone();
        let running = canvas.ended_after.is_none();
        if running && ctx.input(|i| i.key_pressed(egui::Key::Escape) || i.viewport().close_requested()) {
            self.cancel.store(true, Ordering::SeqCst);
        }
        widgets::upload(&ctx, &mut self.texture, &mut self.seen, &canvas);
        let stopped = self.cancel.load(Ordering::SeqCst);
        egui::Panel::bottom("progress").show(ui, |ui| widgets::progress_bar(ui, &canvas, stopped));
        egui::CentralPanel::no_frame().show(ui, |ui| {
            if let Some(texture) = &self.texture {
                widgets::paint_fitted(ui.painter(), texture, canvas.width, canvas.height, ui.max_rect());
            }
        });
        ctx.request_repaint_after(Duration::from_millis(if running { 50 } else { 250 }));
    }
}

/// Shows `canvas` in a window titled `title` until the window is closed; `Escape` or closing
/// it while the render runs sets `cancel`.
///
/// # Errors
/// When no window can be opened (no display, no OpenGL): eframe's message.
pub fn show(title: &str, canvas: SharedCanvas, cancel: &AtomicBool) -> Result<(), String> {
    let (width, height) = {
        let c = canvas.lock().expect("no panics while holding the canvas");
        (c.width, c.height)
    };
    // The image at its size, but within a window that fits on a screen.
    let scale = (1200.0 / width as f32).min(800.0 / height as f32).min(1.0);
    let options = super::native_options(title, (width as f32 * scale).max(320.0), height as f32 * scale + 30.0);
    eframe::run_native(title, options, Box::new(|_| Ok(Box::new(Preview { canvas, cancel, texture: None, seen: None }))))
        .map_err(|e| e.to_string())
}
