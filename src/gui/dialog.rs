//! The render dialog: every setting of a [`ShotSettings`], each effect behind its check box,
//! the output image's path and the path to export the moment to.

use eframe::egui;

use crate::accel::AcceleratorKind;
use crate::billiard::ShotSettings;

/// The resolutions offered besides a custom one.
pub const RESOLUTION_PRESETS: [(u32, u32); 6] = [(320, 240), (640, 480), (800, 600), (1024, 768), (1280, 720), (1920, 1080)];

/// The backends the dialog offers: the list, the kd-tree and Embree, when built.
#[must_use]
pub fn offered_accelerators() -> Vec<AcceleratorKind> {
    [AcceleratorKind::List, AcceleratorKind::KdTree, AcceleratorKind::Embree].into_iter().filter(|k| k.is_built()).collect()
}

/// What the dialog edits besides the settings.
#[derive(Clone, Debug, PartialEq)]
pub struct DialogState {
    pub settings: ShotSettings,
    /// The image to write (`output.png` by default, as the original).
    pub output: String,
    /// Where the "Export .ray" button writes the moment.
    pub export_path: String,
    /// The last message (an error, or what was exported).
    pub message: Option<String>,
}

impl DialogState {
    /// The dialog for `settings`, writing `output.png` and exporting to `shot.ray`.
    #[must_use]
    pub fn new(settings: ShotSettings) -> Self {
        Self { settings, output: "output.png".to_owned(), export_path: "shot.ray".to_owned(), message: None }
    }
}

/// What the user chose in the dialog this frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DialogChoice {
    None,
    Ok,
    Cancel,
    Export,
}

/// A labelled number field.
fn number<N: egui::emath::Numeric>(ui: &mut egui::Ui, label: &str, value: &mut N, range: std::ops::RangeInclusive<N>, speed: f64) {
    ui.label(label);
    ui.add(egui::DragValue::new(value).range(range).speed(speed));
}

/// Draws the dialog's contents into `ui`; returns the button pressed.
pub fn show(ui: &mut egui::Ui, state: &mut DialogState) -> DialogChoice {
    let s = &mut state.settings;
    egui::Grid::new("render settings").num_columns(2).spacing([12.0, 6.0]).show(ui, |ui| {
        ui.label("Resolution");
        ui.horizontal(|ui| {
            let current = (s.width, s.height);
            let label = if RESOLUTION_PRESETS.contains(&current) { format!("{} × {}", s.width, s.height) } else { "custom".to_owned() };
            egui::ComboBox::from_id_salt("resolution").selected_text(label).show_ui(ui, |ui| {
                for (w, h) in RESOLUTION_PRESETS {
                    if ui.selectable_label(current == (w, h), format!("{w} × {h}")).clicked() {
                        (s.width, s.height) = (w, h);
                    }
                }
            });
            ui.add(egui::DragValue::new(&mut s.width).range(1..=16384).prefix("w "));
            ui.add(egui::DragValue::new(&mut s.height).range(1..=16384).prefix("h "));
        });
        ui.end_row();
        ui.label("Accelerator");
        egui::ComboBox::from_id_salt("accelerator").selected_text(s.accelerator.name()).show_ui(ui, |ui| {
            for kind in offered_accelerators() {
                ui.selectable_value(&mut s.accelerator, kind, kind.name());
            }
        });
        ui.end_row();
        ui.label("Antialiasing");
        ui.checkbox(&mut s.antialiasing, "4 × 4");
        ui.end_row();
        ui.label("5D sampling");
        ui.horizontal(|ui| {
            ui.checkbox(&mut s.sampling_5d.enabled, "");
            ui.add_enabled_ui(s.sampling_5d.enabled, |ui| number(ui, "samples", &mut s.sampling_5d.samples, 1..=4096, 1.0));
        });
        ui.end_row();
        number(ui, "Threads (0 = all)", &mut s.threads, 0..=1024, 0.1);
        ui.end_row();
        number(ui, "Seed", &mut s.seed, 0..=u64::from(u32::MAX), 1.0);
        ui.end_row();
        number(ui, "Depth", &mut s.depth, 0..=32, 0.1);
        ui.end_row();
        ui.label("Motion blur");
        ui.horizontal(|ui| {
            let m = &mut s.motion_blur;
            ui.checkbox(&mut m.enabled, "");
            ui.add_enabled_ui(m.enabled, |ui| {
                number(ui, "samples", &mut m.samples, 1..=1024, 0.5);
                number(ui, "shutter ms", &mut m.shutter_ms, 0.0..=1000.0, 1.0);
                ui.checkbox(&mut m.mask, "fast (motion mask)");
            });
        });
        ui.end_row();
        ui.label("Depth of field");
        ui.horizontal(|ui| {
            let d = &mut s.depth_of_field;
            ui.checkbox(&mut d.enabled, "");
            ui.add_enabled_ui(d.enabled, |ui| {
                number(ui, "samples", &mut d.samples, 1..=1024, 0.5);
                number(ui, "focus cm", &mut d.focus_distance, 1.0..=100_000.0, 1.0);
                number(ui, "f-number", &mut d.fnumber, 0.5..=64.0, 0.1);
            });
        });
        ui.end_row();
        ui.label("Soft shadows");
        ui.horizontal(|ui| {
            let x = &mut s.soft_shadows;
            ui.checkbox(&mut x.enabled, "");
            ui.add_enabled_ui(x.enabled, |ui| {
                number(ui, "samples", &mut x.samples, 1..=1024, 0.5);
                number(ui, "size cm", &mut x.size, 0.0..=1000.0, 0.5);
                ui.checkbox(&mut x.prediction, "fast (prediction)");
            });
        });
        ui.end_row();
        ui.label("Blurry reflection");
        ui.horizontal(|ui| {
            let b = &mut s.blurry_reflection;
            ui.checkbox(&mut b.enabled, "");
            ui.add_enabled_ui(b.enabled, |ui| {
                number(ui, "samples", &mut b.samples, 1..=1024, 0.5);
                number(ui, "dispersion", &mut b.dispersion, 0.0..=2.0, 0.005);
            });
        });
        ui.end_row();
        ui.label("Save image as");
        ui.text_edit_singleline(&mut state.output);
        ui.end_row();
        ui.label("Export moment as");
        ui.text_edit_singleline(&mut state.export_path);
        ui.end_row();
    });
    if let Some(message) = &state.message {
        ui.label(message);
    }
    let mut choice = DialogChoice::None;
    ui.horizontal(|ui| {
        if ui.button("OK").clicked() {
            choice = DialogChoice::Ok;
        }
        if ui.button("Cancel").clicked() {
            choice = DialogChoice::Cancel;
        }
        if ui.button("Export .ray").clicked() {
            choice = DialogChoice::Export;
        }
    });
    choice
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dialog_offers_the_built_backends_of_the_original_and_writes_output_png() {
        let offered = offered_accelerators();
        assert!(offered.contains(&AcceleratorKind::List) && offered.contains(&AcceleratorKind::KdTree));
        assert_eq!(offered.contains(&AcceleratorKind::Embree), AcceleratorKind::Embree.is_built());
        let state = DialogState::new(ShotSettings::default());
        assert_eq!(state.output, "output.png");
    }
}
