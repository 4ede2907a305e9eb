//! What the windows draw besides egui's own widgets: an image fitted into the window, and a
//! render's progress line.

use eframe::egui;

use super::canvas::TileCanvas;
use super::controls::{eta_seconds, minutes_seconds};

/// The largest rectangle of the aspect of a `width` × `height` image inside `available`,
/// centred: (left, top, width, height). An empty image or area gives an empty rectangle at
/// the area's corner.
#[must_use]
pub fn fit(width: u32, height: u32, available: (f32, f32, f32, f32)) -> (f32, f32, f32, f32) {
    let (left, top, area_width, area_height) = available;
    if width == 0 || height == 0 || area_width <= 0.0 || area_height <= 0.0 {
        return (left, top, 0.0, 0.0);
    }
    let scale = (area_width / width as f32).min(area_height / height as f32);
    let (w, h) = (width as f32 * scale, height as f32 * scale);
    (left + (area_width - w) / 2.0, top + (area_height - h) / 2.0, w, h)
}

/// Paints `texture` (of a `width` × `height` image) fitted into `rect`; returns where it went.
pub fn paint_fitted(painter: &egui::Painter, texture: &egui::TextureHandle, width: u32, height: u32, rect: egui::Rect) -> egui::Rect {
    let (x, y, w, h) = fit(width, height, (rect.min.x, rect.min.y, rect.width(), rect.height()));
    let target = egui::Rect::from_min_size(egui::pos2(x, y), egui::vec2(w, h));
    let uv = egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0));
    painter.image(texture.id(), target, uv, egui::Color32::WHITE);
    target
}

/// Uploads the canvas' image into `texture` when it changed since `seen` (nearest
/// filtering: the pixels as rendered).
pub fn upload(ctx: &egui::Context, texture: &mut Option<egui::TextureHandle>, seen: &mut Option<u64>, canvas: &TileCanvas) {
    if *seen == Some(canvas.generation) && texture.is_some() {
        return;
    }
    let image = egui::ColorImage::from_rgba_unmultiplied([canvas.width as usize, canvas.height as usize], &canvas.rgba);
    match texture {
        Some(t) => t.set(image, egui::TextureOptions::NEAREST),
        None => *texture = Some(ctx.load_texture("render", image, egui::TextureOptions::NEAREST)),
    }
    *seen = Some(canvas.generation);
}

/// The progress line of a render: `done/total tiles, ETA m:ss` while it runs, the time when it
/// has ended.
#[must_use]
pub fn progress_text(canvas: &TileCanvas, stopped: bool) -> String {
    let elapsed = canvas.elapsed();
    match canvas.ended_after {
        Some(seconds) if canvas.done >= canvas.total && canvas.total > 0 => {
            format!("finished: {} tiles in {}", canvas.total, minutes_seconds(seconds))
        }
        Some(_) if stopped => format!("stopped: {} of {} tiles kept", canvas.done, canvas.total),
        Some(_) => format!("{} of {} tiles", canvas.done, canvas.total),
        None => match eta_seconds(canvas.done, canvas.total, elapsed) {
            Some(eta) => format!("{}/{} tiles, ETA {}", canvas.done, canvas.total, minutes_seconds(eta)),
            None => format!("0/{} tiles, {} elapsed", canvas.total, minutes_seconds(elapsed)),
        },
    }
}

/// The progress bar of a render, full width.
pub fn progress_bar(ui: &mut egui::Ui, canvas: &TileCanvas, stopped: bool) {
    ui.add(egui::ProgressBar::new(canvas.fraction()).text(progress_text(canvas, stopped)));
}

#[cfg(test)]
mod tests {
    use super::fit;

    #[test]
    fn an_image_fits_centred_at_its_aspect() {
        // 480 × 270 into 960 × 700: twice its size, centred vertically.
        assert_eq!(fit(480, 270, (0.0, 0.0, 960.0, 700.0)), (0.0, 80.0, 960.0, 540.0));
        // Into a tall area: full height.
        assert_eq!(fit(100, 100, (10.0, 20.0, 300.0, 200.0)), (60.0, 20.0, 200.0, 200.0));
        assert_eq!(fit(0, 100, (10.0, 20.0, 300.0, 200.0)), (10.0, 20.0, 0.0, 0.0));
        assert_eq!(fit(100, 100, (10.0, 20.0, 0.0, 200.0)), (10.0, 20.0, 0.0, 0.0));
    }
}
