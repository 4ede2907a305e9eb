//! The play window (`turboray`, `turboray play`): the billiard room in the real-time
//! [`PlayView`], the camera-and-time mode, the render dialog and the render of the chosen
//! moment refining in the window.
//!
//! A moment is rendered exactly as `turboray shot.ray` renders it: the moment is exported as
//! `.ray` text ([`crate::billiard::export::scene_text`]), the text is parsed by the normal
//! parser, and that scene is rendered with [`crate::render::render_backend_with`]. The text
//! is also written beside the image (`output.png` → `output.ray`), so the image can be
//! rendered again from the command line, bit for bit.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use eframe::egui;
use glam::{Quat, Vec2, Vec3};

use super::canvas::{SharedCanvas, TileCanvas};
use super::controls::{strike_direction, Action, FlyCamera, Mode, ModeKey, MoveKeys, PowerMeter};
use super::dialog::{self, DialogChoice, DialogState};
use super::view::{same_view, PlayView, PlayViewError};
use super::widgets;
use crate::billiard::export::scene_text;
use crate::billiard::{BallState, CameraView, History, Layout, Room, ShotSettings, Simulation, Strike};
use crate::camera::Camera;
use crate::scene::Scene;

/// The play view's resolution while the camera and the balls are still (refining): 16:9.
pub const PLAY_RESOLUTION: (u32, u32) = (480, 270);
/// The play view's resolution while the camera or a ball moves: 16:9, the largest that holds
/// 25 frames per second on this project's 2-core machine when it is idle
/// (`examples/play_frames.rs`; README, "The interactive mode").
pub const MOVING_RESOLUTION: (u32, u32) = (480, 270);
/// Frames without a change of the camera or of a ball after which the play view goes from
/// [`MOVING_RESOLUTION`] to [`PLAY_RESOLUTION`] (so that a pause between two key presses does
/// not cost a slow frame).
pub const STILL_FRAMES: u32 = 5;
/// Walking speed, cm per second (with Shift: 4×).
pub const WALK_SPEED: f32 = 120.0;
/// The longest game time one frame may simulate, seconds (a slow frame slows the game rather
/// than stepping for ever).
pub const MAX_FRAME_SECONDS: f64 = 0.05;

/// The scene the play view traces: the room with every ball as a sphere (hidden ones too, so
/// that showing a ball needs no new kd-tree), and the object of each ball.
///
/// # Errors
/// When the exported room does not parse or a ball has no sphere (never for a valid room).
pub fn play_scene(room: &Room, layout: &Layout) -> Result<(Scene, Vec<u32>), String> {
    let all: Vec<BallState> = layout
        .balls
        .iter()
        .map(|b| BallState { position: room.table.ball_centre(b.position), rotation: Quat::IDENTITY, visible: true })
        .collect();
    let history = History::new(Simulation::STEP, 0, &all);
    let text = scene_text(room, &history, 0.0, &CameraView::of_room(room), &ShotSettings::of_room(room))?;
    let scene = Scene::from_text(&text, room.file()).map_err(|e| e.to_string())?;
    let balls = (0..all.len())
        .map(|i| {
            let name = format!("{}{i}", Room::BALL_PREFIX);
            let material = scene.materials.iter().position(|m| m.name == name).ok_or(format!("no material {name}"))? as u32;
            scene
                .geometry
                .objects
                .iter()
                .position(|o| o.material == material && matches!(o.shape, crate::geometry::Shape::Sphere(_)))
                .map(|o| o as u32)
                .ok_or(format!("ball {i} has no sphere in the play scene"))
        })
        .collect::<Result<Vec<u32>, String>>()?;
    Ok((scene, balls))
}

/// The exported camera of a fly camera: its position, a point 100 units ahead, its up axis
/// and field of view.
#[must_use]
pub fn camera_view(fly: &FlyCamera) -> CameraView {
    CameraView {
        position: fly.position.to_array(),
        look_at: (fly.position + fly.forward() * 100.0).to_array(),
        up: fly.world_up.to_array(),
        fov: fly.fov,
    }
}

/// The scene file written beside an image: the same path with `.ray`.
#[must_use]
pub fn moment_path_beside(image: &Path) -> PathBuf {
    image.with_extension("ray")
}

/// A render of a moment running on its own thread.
struct RunningRender {
    canvas: SharedCanvas,
    cancel: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<String, String>>>,
}

/// Renders `text` (a moment's scene) to `output`, painting tiles into `canvas`, and writes
/// the text beside the image; returns what to tell the user.
fn render_moment(text: &str, output: &Path, canvas: &SharedCanvas, cancel: &AtomicBool) -> Result<String, String> {
    let scene_path = moment_path_beside(output);
    let scene = Scene::from_text(text, &scene_path).map_err(|e| e.to_string())?;
    crate::film::write_atomically(&scene_path, text.as_bytes()).map_err(|e| format!("{}: {e}", scene_path.display()))?;
    let kind = scene.settings.accelerator.unwrap_or(crate::accel::AcceleratorKind::KdTree);
    let backend = crate::accel::backend::Backend::build(kind, &scene.geometry, &crate::accel::kdtree::KdTreeOptions::default())?;
    canvas.lock().expect("no panics while holding the canvas").restart(scene.settings.width, scene.settings.height);
    let on_tile = |update: &crate::render::TileUpdate<'_>| canvas.lock().expect("no panics while holding the canvas").paint(update);
    let options = crate::render::RenderOptions {
        threads: scene.settings.threads as usize,
        tiles: None,
        cancel: Some(cancel),
        on_tile: Some(&on_tile),
    };
    let result = crate::render::render_backend_with(&scene, &backend, &options).map_err(|e| e.to_string());
    canvas.lock().expect("no panics while holding the canvas").end();
    let (film, statistics) = result?;
    if !statistics.is_complete() {
        return Ok(format!("stopped: {} of {} tiles kept (not saved)", statistics.tiles_done, statistics.tiles_total));
    }
    film.write(output).map_err(|e| format!("{}: {e}", output.display()))?;
    Ok(format!("saved {} in {:.1} s (its scene: {})", output.display(), statistics.seconds, scene_path.display()))
}

/// The play window's state.
pub struct PlayApp {
    room: Room,
    layout: Layout,
    simulation: Simulation,
    view: PlayView,
    fly: FlyCamera,
    previous_camera: Option<Camera>,
    /// Frames in a row in which neither the camera nor a ball changed.
    still_frames: u32,
    mode: Mode,
    power: PowerMeter,
    /// Camera-and-time mode: the moment shown, seconds of game time.
    moment: f64,
    balls_panel: bool,
    dialog: DialogState,
    render: Option<RunningRender>,
    /// The last render's result, or an error to show.
    status: Option<String>,
    clock: Instant,
    last_frame: f64,
    view_texture: Option<egui::TextureHandle>,
    render_texture: Option<egui::TextureHandle>,
    render_seen: Option<u64>,
    /// Whether the pointer was over the play view (not over a panel or window) last frame.
    view_hovered: bool,
}

impl PlayApp {
    /// The game of `room` from its start, the camera where the room file puts it.
    ///
    /// # Errors
    /// When the room's layout cannot be played or the play view cannot be built.
    pub fn new(room: Room, threads: usize) -> Result<Self, String> {
        let layout = Layout::of_room(&room);
        let simulation = Simulation::new(&room, &layout).map_err(|e| e.to_string())?;
        let (scene, balls) = play_scene(&room, &layout)?;
        let (width, height) = PLAY_RESOLUTION;
        let mut view = PlayView::new(&scene, &balls, width, height, threads).map_err(|e: PlayViewError| e.to_string())?;
        let up = Vec3::from_array(CameraView::of_room(&room).up);
        let fly = FlyCamera::from_camera(&scene.camera, up);
        for (i, b) in simulation.balls().iter().enumerate() {
            view.set_ball(i, b.position, b.rotation, b.visible);
        }
        let dialog = DialogState::new(ShotSettings::of_room(&room));
        Ok(Self {
            room,
            layout,
            simulation,
            view,
            fly,
            previous_camera: None,
            still_frames: 0,
            mode: Mode::Play,
            power: PowerMeter::default(),
            moment: 0.0,
            balls_panel: false,
            dialog,
            render: None,
            status: None,
            clock: Instant::now(),
            last_frame: 0.0,
            view_texture: None,
            render_texture: None,
            render_seen: None,
            view_hovered: false,
        })
    }

    /// The balls as the view should show them now: the game's, or in camera-and-time mode
    /// the recorded moment's.
    fn shown_balls(&self) -> Vec<BallState> {
        match self.mode {
            Mode::Play => self.simulation.balls().to_vec(),
            _ => self.simulation.history().state_at(self.moment),
        }
    }

    /// The moment's scene text with the dialog's settings.
    fn moment_text(&self) -> Result<String, String> {
        let time = if self.mode == Mode::Play { self.simulation.time() } else { self.moment };
        scene_text(&self.room, self.simulation.history(), time, &camera_view(&self.fly), &self.dialog.settings)
    }

    fn start_render(&mut self) {
        let text = match self.moment_text() {
            Ok(text) => text,
            Err(e) => {
                self.dialog.message = Some(e);
                self.mode = Mode::Dialog;
                return;
            }
        };
        let settings = &self.dialog.settings;
        let canvas = TileCanvas::shared(settings.width, settings.height);
        let cancel = Arc::new(AtomicBool::new(false));
        let output = PathBuf::from(self.dialog.output.trim());
        let (thread_canvas, thread_cancel) = (canvas.clone(), cancel.clone());
        let thread = std::thread::spawn(move || render_moment(&text, &output, &thread_canvas, &thread_cancel));
        self.render = Some(RunningRender { canvas, cancel, thread: Some(thread) });
        self.render_seen = None;
        self.status = None;
    }

    /// Collects a finished render thread's result into the status line.
    fn poll_render(&mut self) {
        let Some(render) = &mut self.render else { return };
        if render.thread.as_ref().is_some_and(JoinHandle::is_finished) {
            let result = render.thread.take().expect("checked").join();
            self.status = Some(match result {
                Ok(Ok(message)) => message,
                Ok(Err(e)) => format!("render failed: {e}"),
                Err(_) => "render failed: its thread panicked".to_owned(),
            });
            if self.mode == Mode::Rendering {
                self.mode = Mode::Finished;
            }
        }
    }

    fn apply(&mut self, key: ModeKey) {
        let (mode, action) = self.mode.after(key);
        if self.mode == Mode::Play && mode == Mode::CameraAndTime {
            self.moment = self.simulation.time().min(self.simulation.history().end_time());
        }
        if mode == Mode::Rendering && self.render.as_ref().is_some_and(|r| r.thread.is_some()) {
            return; // one render at a time
        }
        self.power.cancel();
        self.mode = mode;
        match action {
            Action::None => {}
            Action::StartRender => self.start_render(),
            Action::StopRender => {
                if let Some(render) = &self.render {
                    render.cancel.store(true, Ordering::SeqCst);
                }
            }
        }
    }

    /// The ball under the crosshair, if any.
    fn aimed_ball(&self) -> Option<usize> {
        let (width, height) = self.view.resolution();
        self.view.ball_at(&self.fly.camera(width, height), width as f32 / 2.0, height as f32 / 2.0)
    }

    fn strike(&mut self, power: f32) {
        let (Some(ball), Some(direction)) = (self.aimed_ball(), strike_direction(self.fly.forward(), self.fly.world_up)) else {
            return;
        };
        if let Err(e) = self.simulation.strike(Strike { ball, direction, power }) {
            self.status = Some(format!("no strike: {e}"));
        }
    }

    /// Keyboard, mouse and clock for the modes that show the play view.
    fn handle_play_input(&mut self, ctx: &egui::Context, now: f64, seconds: f32, pointer_over_ui: bool) {
        let (keys, motion, shift, pressed, released, secondary) = ctx.input(|i| {
            let keys = MoveKeys {
                forward: i.key_down(egui::Key::W) || i.key_down(egui::Key::ArrowUp),
                back: i.key_down(egui::Key::S) || i.key_down(egui::Key::ArrowDown),
                left: i.key_down(egui::Key::A) || i.key_down(egui::Key::ArrowLeft),
                right: i.key_down(egui::Key::D) || i.key_down(egui::Key::ArrowRight),
                up: i.key_down(egui::Key::E) || i.key_down(egui::Key::PageUp),
                down: i.key_down(egui::Key::Q) || i.key_down(egui::Key::PageDown),
            };
            (
                keys,
                i.pointer.motion().unwrap_or(i.pointer.delta()),
                i.modifiers.shift,
                i.pointer.button_pressed(egui::PointerButton::Primary),
                i.pointer.button_released(egui::PointerButton::Primary),
                i.pointer.button_down(egui::PointerButton::Secondary),
            )
        });
        let typing = ctx.egui_wants_keyboard_input();
        if !typing {
            let speed = if shift { 4.0 * WALK_SPEED } else { WALK_SPEED };
            let (f, r, u) = keys.steps(speed, seconds);
            self.fly.walk(f, r, u);
        }
        // Play: the mouse looks; camera-and-time (which has a slider): the right button drags.
        let looks = match self.mode {
            Mode::Play => !pointer_over_ui && !self.balls_panel,
            _ => secondary,
        };
        if looks && motion != egui::Vec2::ZERO {
            self.fly.look(Vec2::new(motion.x, motion.y));
        }
        if self.mode == Mode::Play && !pointer_over_ui {
            if pressed {
                self.power.press(now);
            }
            if released {
                if let Some(power) = self.power.release(now) {
                    self.strike(power);
                }
            }
        }
        if self.mode.simulates() && !self.simulation.at_rest() {
            let target = self.simulation.time() + f64::from(seconds).min(MAX_FRAME_SECONDS);
            self.simulation.advance_to(target);
        }
    }

    fn balls_panel(&mut self, ctx: &egui::Context) {
        let mut open = self.balls_panel;
        let mut changed = false;
        let mut layout = self.layout.clone();
        egui::Window::new("Balls (P)").open(&mut open).show(ctx, |ui| {
            ui.label("Shown balls and their places on the felt (x, z in cm); changing them starts a new game.");
            egui::Grid::new("balls").num_columns(4).show(ui, |ui| {
                for (i, b) in layout.balls.iter_mut().enumerate() {
                    changed |= ui.checkbox(&mut b.visible, format!("ball {i}")).changed();
                    changed |= ui.add(egui::DragValue::new(&mut b.position.x).speed(0.5).prefix("x ")).changed();
                    changed |= ui.add(egui::DragValue::new(&mut b.position.y).speed(0.5).prefix("z ")).changed();
                    ui.end_row();
                }
            });
        });
        self.balls_panel = open;
        if changed {
            match Simulation::new(&self.room, &layout) {
                Ok(simulation) => {
                    self.simulation = simulation;
                    self.layout = layout;
                    self.status = None;
                }
                Err(e) => self.status = Some(format!("balls: {e}")),
            }
        }
    }

    /// Draws the play view, the crosshair and the power meter into `rect`.
    fn paint_view(&mut self, ui: &egui::Ui, rect: egui::Rect, now: f64) {
        let (width, height) = self.view.resolution();
        let image = egui::ColorImage::from_rgba_unmultiplied([width as usize, height as usize], &self.view.rgba8());
        match &mut self.view_texture {
            Some(t) => t.set(image, egui::TextureOptions::LINEAR),
            None => self.view_texture = Some(ui.ctx().load_texture("play view", image, egui::TextureOptions::LINEAR)),
        }
        let painter = ui.painter();
        let target = widgets::paint_fitted(painter, self.view_texture.as_ref().expect("just set"), width, height, rect);
        let centre = target.center();
        let stroke = egui::Stroke::new(1.5, egui::Color32::from_white_alpha(200));
        painter.line_segment([centre - egui::vec2(10.0, 0.0), centre + egui::vec2(10.0, 0.0)], stroke);
        painter.line_segment([centre - egui::vec2(0.0, 10.0), centre + egui::vec2(0.0, 10.0)], stroke);
        if self.mode == Mode::Play {
            let power = self.power.power(now);
            let meter = egui::Rect::from_min_size(target.right_bottom() - egui::vec2(180.0, 30.0), egui::vec2(160.0, 14.0));
            painter.rect_filled(meter, 2.0, egui::Color32::from_black_alpha(160));
            let fill = egui::Rect::from_min_size(meter.min, egui::vec2(meter.width() * power, meter.height()));
            painter.rect_filled(fill, 2.0, egui::Color32::from_rgb(230, 60 + (140.0 * (1.0 - power)) as u8, 40));
            painter.text(
                meter.left_top() - egui::vec2(0.0, 2.0),
                egui::Align2::LEFT_BOTTOM,
                "power",
                egui::FontId::proportional(12.0),
                egui::Color32::WHITE,
            );
        }
    }
}

impl eframe::App for PlayApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        let now = self.clock.elapsed().as_secs_f64();
        let seconds = (now - self.last_frame).min(0.25) as f32;
        self.last_frame = now;
        self.poll_render();
        let typing = ctx.egui_wants_keyboard_input();
        let (enter, escape, p) =
            ctx.input(|i| (i.key_pressed(egui::Key::Enter), i.key_pressed(egui::Key::Escape), i.key_pressed(egui::Key::P)));
        if !typing {
            if enter {
                self.apply(ModeKey::Enter);
            } else if escape {
                self.apply(ModeKey::Escape);
            }
            if p && self.mode.moves_camera() {
                self.balls_panel = !self.balls_panel;
            }
        }
        if self.mode.moves_camera() {
            self.handle_play_input(&ctx, now, seconds, !self.view_hovered);
        }
        egui::Panel::bottom("status").show(ui, |ui| {
            ui.horizontal(|ui| {
                let help = match self.mode {
                    Mode::Play => "mouse: look · W/A/S/D, arrows: move · hold the left button on a ball: power, release: strike · P: balls · Enter: camera and time",
                    Mode::CameraAndTime => "the game is stopped · drag the slider: time · right button: look · W/A/S/D: move · Enter: render · Escape: play",
                    Mode::Dialog => "render settings · Enter or OK: render · Escape or Cancel: back",
                    Mode::Rendering => "rendering · Escape: stop (finished tiles are kept)",
                    Mode::Finished => "Enter: render dialog · Escape: camera and time",
                };
                ui.label(help);
                if let Some(status) = &self.status {
                    ui.separator();
                    ui.label(status);
                }
            });
            if self.mode == Mode::CameraAndTime {
                let history = self.simulation.history();
                let (start, end) = (history.start_time(), history.end_time().max(history.start_time()));
                ui.add(egui::Slider::new(&mut self.moment, start..=end).text("time since the start (s)").fixed_decimals(3));
            }
            if let Some(render) = &self.render {
                if matches!(self.mode, Mode::Rendering | Mode::Finished) {
                    let canvas = render.canvas.lock().expect("no panics while holding the canvas").clone();
                    widgets::progress_bar(ui, &canvas, render.cancel.load(Ordering::SeqCst));
                }
            }
        });
        if self.mode.moves_camera() && self.balls_panel {
            self.balls_panel(&ctx);
        }
        if self.mode == Mode::Dialog {
            let mut choice = DialogChoice::None;
            egui::Window::new("Render").collapsible(false).resizable(false).anchor(egui::Align2::CENTER_CENTER, [0.0, 0.0]).show(
                &ctx,
                |ui| {
                    choice = dialog::show(ui, &mut self.dialog);
                },
            );
            match choice {
                DialogChoice::None => {}
                DialogChoice::Ok => self.apply(ModeKey::Enter),
                DialogChoice::Cancel => self.apply(ModeKey::Escape),
                DialogChoice::Export => {
                    let path = PathBuf::from(self.dialog.export_path.trim());
                    self.dialog.message = Some(match self.moment_text() {
                        Ok(text) => match crate::film::write_atomically(&path, text.as_bytes()) {
                            Ok(()) => format!("exported the moment to {}", path.display()),
                            Err(e) => format!("{}: {e}", path.display()),
                        },
                        Err(e) => e,
                    });
                }
            }
        }
        egui::CentralPanel::no_frame().show(ui, |ui| {
            let rect = ui.max_rect();
            self.view_hovered = ui.allocate_rect(rect, egui::Sense::click_and_drag()).hovered();
            match (&self.render, self.mode) {
                (Some(render), Mode::Rendering | Mode::Finished) => {
                    let canvas = render.canvas.lock().expect("no panics while holding the canvas").clone();
                    widgets::upload(&ctx, &mut self.render_texture, &mut self.render_seen, &canvas);
                    if let Some(texture) = &self.render_texture {
                        widgets::paint_fitted(ui.painter(), texture, canvas.width, canvas.height, rect);
                    }
                }
                _ => {
                    for (i, b) in self.shown_balls().iter().enumerate() {
                        self.view.set_ball(i, b.position, b.rotation, b.visible);
                    }
                    // `set_ball` restarts the refinement when a ball changed.
                    let camera = self.fly.camera(PLAY_RESOLUTION.0, PLAY_RESOLUTION.1);
                    let moving = self.view.samples() == 0 || self.previous_camera.as_ref().is_some_and(|p| !same_view(p, &camera));
                    self.still_frames = if moving { 0 } else { self.still_frames.saturating_add(1) };
                    let (width, height) = if self.still_frames >= STILL_FRAMES { PLAY_RESOLUTION } else { MOVING_RESOLUTION };
                    if self.view.resolution() != (width, height) {
                        self.view.set_resolution(width, height);
                    }
                    let camera = self.fly.camera(width, height);
                    self.view.render_frame(&camera, self.previous_camera.as_ref());
                    self.previous_camera = Some(camera);
                    self.paint_view(ui, rect, now);
                }
            }
        });
        // A render in the window needs the processors more than the window does.
        let still = matches!(self.mode, Mode::Rendering | Mode::Finished) || self.mode == Mode::Dialog && self.view.samples() >= 64;
        ctx.request_repaint_after(Duration::from_millis(if still { 50 } else { 1 }));
    }
}

/// Why the play window did not run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The game could not start (a room whose layout cannot be played).
    #[error("{0}")]
    Game(String),
    /// No window could be opened (no display, no OpenGL): eframe's message.
    #[error("{0}")]
    Window(String),
}

/// Opens the play window on `room` (the play view on `threads` threads, 0 = all cores) and
/// returns when it is closed.
///
/// # Errors
/// When the game cannot start or the window cannot be opened.
pub fn run(room: Room, threads: usize) -> Result<(), RunError> {
    let app = PlayApp::new(room, threads).map_err(RunError::Game)?;
    let options = super::native_options("turboray play", 960.0, 600.0);
    eframe::run_native("turboray play", options, Box::new(|_| Ok(Box::new(app)))).map_err(|e| RunError::Window(e.to_string()))
}
