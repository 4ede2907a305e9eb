//! What the keys, the mouse and the clock do to the window's state, without a window: the
//! modes and their transitions, the fly camera and the power meter. Everything here is plain
//! data, so it is tested without a display.

use glam::{Vec2, Vec3};

use crate::camera::Camera;

/// What the window is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Playing: the simulation runs, the mouse looks, the left button strikes.
    Play,
    /// Camera and time: the simulation is stopped, a slider scrubs the shot since the last
    /// strike, the camera still moves.
    CameraAndTime,
    /// The render dialog.
    Dialog,
    /// The moment is being rendered into the window, tile by tile.
    Rendering,
    /// The render has finished or was stopped; its image is shown.
    Finished,
}

/// A key the window reacts to outside text fields.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModeKey {
    Enter,
    Escape,
}

/// What a mode change asks the window to do besides changing its mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    None,
    /// Start the render of the chosen moment with the dialog's settings.
    StartRender,
    /// Stop the running render (its finished tiles are kept).
    StopRender,
}

impl Mode {
    /// The mode after `key`, and what else to do:
    ///
    /// | mode | Enter | Escape |
    /// |---|---|---|
    /// | play | camera and time | (nothing) |
    /// | camera and time | dialog | play |
    /// | dialog | rendering (OK) | camera and time (Cancel) |
    /// | rendering | (nothing) | finished, the render stopped |
    /// | finished | dialog | camera and time |
    #[must_use]
    pub fn after(self, key: ModeKey) -> (Mode, Action) {
        match (self, key) {
            (Mode::Play, ModeKey::Enter) => (Mode::CameraAndTime, Action::None),
            (Mode::Play, ModeKey::Escape) => (Mode::Play, Action::None),
            (Mode::CameraAndTime, ModeKey::Enter) | (Mode::Finished, ModeKey::Enter) => (Mode::Dialog, Action::None),
            (Mode::CameraAndTime, ModeKey::Escape) => (Mode::Play, Action::None),
            (Mode::Dialog, ModeKey::Enter) => (Mode::Rendering, Action::StartRender),
            (Mode::Dialog, ModeKey::Escape) | (Mode::Finished, ModeKey::Escape) => (Mode::CameraAndTime, Action::None),
            (Mode::Rendering, ModeKey::Enter) => (Mode::Rendering, Action::None),
            (Mode::Rendering, ModeKey::Escape) => (Mode::Finished, Action::StopRender),
        }
    }

    /// Whether the simulation advances in this mode.
    #[must_use]
    pub fn simulates(self) -> bool {
        self == Mode::Play
    }

    /// Whether the camera can be moved in this mode.
    #[must_use]
    pub fn moves_camera(self) -> bool {
        matches!(self, Mode::Play | Mode::CameraAndTime)
    }
}

/// A first-person camera: a position and a viewing direction by yaw and pitch about the
/// scene's up axis, with the scene camera's field of view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlyCamera {
    pub position: Vec3,
    /// Radians about `world_up`, 0 looking along `reference`.
    pub yaw: f32,
    /// Radians above the horizontal plane, within ±[`FlyCamera::MAX_PITCH`].
    pub pitch: f32,
    /// The scene's up direction (unit).
    pub world_up: Vec3,
    /// A horizontal unit direction: where yaw 0 looks.
    pub reference: Vec3,
    /// The horizontal field of view, degrees.
    pub fov: f32,
}

impl FlyCamera {
    /// The pitch stops short of straight up or down (where yaw would be undefined).
    pub const MAX_PITCH: f32 = 1.55;
    /// Radians of turn per pixel of mouse motion.
    pub const LOOK_PER_PIXEL: f32 = 0.003;

    /// The fly camera that sees what `camera` (a scene's) sees, with its field of view. `up`
    /// is the scene's up direction; a camera looking straight along it gets pitch
    /// ±[`FlyCamera::MAX_PITCH`].
    #[must_use]
    pub fn from_camera(camera: &Camera, up: Vec3) -> Self {
        let fov = 2.0 * camera.half_width.atan().to_degrees();
        let world_up = up.normalize();
        let forward = camera.forward.normalize();
        let horizontal = forward - forward.dot(world_up) * world_up;
        let reference =
            if horizontal.length_squared() > 1e-12 { horizontal.normalize() } else { crate::math::orthonormal_basis(world_up).0 };
        let pitch = forward.dot(world_up).clamp(-1.0, 1.0).asin().clamp(-Self::MAX_PITCH, Self::MAX_PITCH);
        Self { position: camera.position, yaw: 0.0, pitch, world_up, reference, fov }
    }

    /// The horizontal unit direction the camera faces.
    #[must_use]
    pub fn heading(&self) -> Vec3 {
        let side = self.reference.cross(self.world_up);
        (self.reference * self.yaw.cos() + side * self.yaw.sin()).normalize()
    }

    /// The unit viewing direction.
    #[must_use]
    pub fn forward(&self) -> Vec3 {
        (self.heading() * self.pitch.cos() + self.world_up * self.pitch.sin()).normalize()
    }

    /// Turns the view by a mouse motion of `delta` pixels (right and down positive).
    pub fn look(&mut self, delta: Vec2) {
        self.yaw += delta.x * Self::LOOK_PER_PIXEL;
        self.pitch = (self.pitch - delta.y * Self::LOOK_PER_PIXEL).clamp(-Self::MAX_PITCH, Self::MAX_PITCH);
    }

    /// Moves by `forward` along the heading and `right` to its right (scene units; the
    /// height stays: walking, not flying), and `up` along the up axis.
    pub fn walk(&mut self, forward: f32, right: f32, up: f32) {
        let heading = self.heading();
        let side = heading.cross(self.world_up).normalize();
        self.position += heading * forward + side * right + self.world_up * up;
    }

    /// The pinhole camera for a `width` × `height` image.
    #[must_use]
    pub fn camera(&self, width: u32, height: u32) -> Camera {
        let forward = self.forward();
        let right = forward.cross(self.world_up).normalize();
        let up = right.cross(forward);
        let half_width = (self.fov.to_radians() / 2.0).tan();
        let half_height = half_width * height as f32 / width as f32;
        Camera { position: self.position, right, up, forward, half_width, half_height, width, height, lens: None }
    }
}

/// Which movement keys are held.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MoveKeys {
    pub forward: bool,
    pub back: bool,
    pub left: bool,
    pub right: bool,
    pub up: bool,
    pub down: bool,
}

impl MoveKeys {
    /// (forward, right, up) steps of `speed` units per second over `seconds`; a key and its
    /// opposite cancel.
    #[must_use]
    pub fn steps(&self, speed: f32, seconds: f32) -> (f32, f32, f32) {
        let axis = |plus: bool, minus: bool| (f32::from(u8::from(plus)) - f32::from(u8::from(minus))) * speed * seconds;
        (axis(self.forward, self.back), axis(self.right, self.left), axis(self.up, self.down))
    }

    /// Whether any movement key is held.
    #[must_use]
    pub fn any(&self) -> bool {
        self.forward || self.back || self.left || self.right || self.up || self.down
    }
}

/// The power meter: held from a press of the left button, it rises linearly from 0 to 1 over
/// [`PowerMeter::RISE_SECONDS`] and stays full.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PowerMeter {
    pressed_at: Option<f64>,
}

impl PowerMeter {
    /// Seconds from empty to full.
    pub const RISE_SECONDS: f64 = 1.5;

    /// The button went down at `now` (seconds).
    pub fn press(&mut self, now: f64) {
        self.pressed_at = Some(now);
    }

    /// Whether the button is held.
    #[must_use]
    pub fn is_held(&self) -> bool {
        self.pressed_at.is_some()
    }

    /// The power at `now`, in [0, 1] (0 when not held).
    #[must_use]
    pub fn power(&self, now: f64) -> f32 {
        self.pressed_at.map_or(0.0, |at| ((now - at) / Self::RISE_SECONDS).clamp(0.0, 1.0) as f32)
    }

    /// The button went up at `now`: the power of the strike, or `None` when it was not held.
    pub fn release(&mut self, now: f64) -> Option<f32> {
        let power = self.is_held().then(|| self.power(now));
        self.pressed_at = None;
        power
    }

    /// Forgets a press (the mode changed while the button was held).
    pub fn cancel(&mut self) {
        self.pressed_at = None;
    }
}

/// The direction of a strike aimed along `forward`: its part in the table's plane (normal
/// `up`), unit; `None` when the view is (nearly) straight up or down.
#[must_use]
pub fn strike_direction(forward: Vec3, up: Vec3) -> Option<Vec3> {
    let up = up.normalize();
    let flat = forward - forward.dot(up) * up;
    (flat.length_squared() > 1e-6).then(|| flat.normalize())
}

/// Seconds as `M:SS` for the ETA (`0:00` for negative or non-finite values).
#[must_use]
pub fn minutes_seconds(seconds: f64) -> String {
    let s = if seconds.is_finite() && seconds > 0.0 { seconds.round() as u64 } else { 0 };
    format!("{}:{:02}", s / 60, s % 60)
}

/// The estimated seconds left of a render that finished `done` of `total` tiles in `elapsed`
/// seconds (tiles cost about the same on average); `None` before the first tile.
#[must_use]
pub fn eta_seconds(done: usize, total: usize, elapsed: f64) -> Option<f64> {
    (done > 0).then(|| elapsed / done as f64 * total.saturating_sub(done) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn enter_walks_from_play_to_the_render_and_escape_walks_back() {
        let (mode, action) = Mode::Play.after(ModeKey::Enter);
        assert_eq!((mode, action), (Mode::CameraAndTime, Action::None));
        let (mode, action) = mode.after(ModeKey::Enter);
        assert_eq!((mode, action), (Mode::Dialog, Action::None));
        let (mode, action) = mode.after(ModeKey::Enter);
        assert_eq!((mode, action), (Mode::Rendering, Action::StartRender));
        assert_eq!(mode.after(ModeKey::Enter), (Mode::Rendering, Action::None));
        let (mode, action) = mode.after(ModeKey::Escape);
        assert_eq!((mode, action), (Mode::Finished, Action::StopRender));
        assert_eq!(mode.after(ModeKey::Enter), (Mode::Dialog, Action::None));
        assert_eq!(mode.after(ModeKey::Escape), (Mode::CameraAndTime, Action::None));
        assert_eq!(Mode::Dialog.after(ModeKey::Escape), (Mode::CameraAndTime, Action::None));
        assert_eq!(Mode::CameraAndTime.after(ModeKey::Escape), (Mode::Play, Action::None));
        assert_eq!(Mode::Play.after(ModeKey::Escape), (Mode::Play, Action::None));
    }

    #[test]
    fn only_play_simulates_and_the_camera_moves_in_play_and_camera_and_time() {
        let all = [Mode::Play, Mode::CameraAndTime, Mode::Dialog, Mode::Rendering, Mode::Finished];
        assert_eq!(all.iter().filter(|m| m.simulates()).collect::<Vec<_>>(), [&Mode::Play]);
        assert_eq!(all.iter().filter(|m| m.moves_camera()).collect::<Vec<_>>(), [&Mode::Play, &Mode::CameraAndTime]);
    }

    fn scene_camera(position: Vec3, look_at: Vec3) -> Camera {
        let description = crate::scene::format::CameraDescription { position, look_at, up: Vec3::Y, ..Default::default() };
        Camera::new(&description, 480, 270)
    }

    #[test]
    fn the_fly_camera_starts_with_the_scene_cameras_view() {
        let scene = scene_camera(Vec3::new(100.0, 150.0, 200.0), Vec3::new(0.0, 80.0, 0.0));
        let fly = FlyCamera::from_camera(&scene, Vec3::Y);
        let camera = fly.camera(480, 270);
        assert!((camera.forward - scene.forward).length() < 1e-5, "{:?} {:?}", camera.forward, scene.forward);
        assert!((camera.right - scene.right).length() < 1e-5);
        assert!((camera.up - scene.up).length() < 1e-5);
        assert!((camera.half_width - scene.half_width).abs() < 1e-6);
        assert!((camera.half_height - scene.half_height).abs() < 1e-6);
        assert_eq!(camera.position, scene.position);
    }

    #[test]
    fn looking_turns_about_up_and_pitch_stops_short_of_the_pole() {
        let mut fly = FlyCamera::from_camera(&scene_camera(Vec3::ZERO, Vec3::new(0.0, 0.0, -1.0)), Vec3::Y);
        // A quarter turn to the right: from −z to +x.
        fly.look(Vec2::new(std::f32::consts::FRAC_PI_2 / FlyCamera::LOOK_PER_PIXEL, 0.0));
        assert!((fly.forward() - Vec3::X).length() < 1e-5, "{:?}", fly.forward());
        // The mouse far down: the pitch stops at the limit, the view stays defined.
        fly.look(Vec2::new(0.0, 1e6));
        assert_eq!(fly.pitch, -FlyCamera::MAX_PITCH);
        let camera = fly.camera(480, 270);
        assert!(camera.forward.is_finite() && camera.right.is_finite() && camera.up.is_finite());
        assert!(camera.forward.dot(Vec3::Y) < -0.99);
    }

    #[test]
    fn walking_keeps_the_height_and_moves_along_the_heading() {
        let mut fly = FlyCamera::from_camera(&scene_camera(Vec3::new(0.0, 100.0, 0.0), Vec3::new(0.0, 0.0, -100.0)), Vec3::Y);
        let keys = MoveKeys { forward: true, right: true, ..MoveKeys::default() };
        let (f, r, u) = keys.steps(50.0, 0.5);
        assert_eq!((f, r, u), (25.0, 25.0, 0.0));
        fly.walk(f, r, u);
        // Looking down at 45°, walking forward still keeps y; right of −z is +x.
        assert!((fly.position - Vec3::new(25.0, 100.0, -25.0)).length() < 1e-4, "{:?}", fly.position);
        let both = MoveKeys { left: true, right: true, ..MoveKeys::default() };
        assert_eq!(both.steps(50.0, 1.0), (0.0, 0.0, 0.0));
        assert!(both.any() && !MoveKeys::default().any());
    }

    #[test]
    fn the_power_rises_over_its_time_and_a_release_strikes_once() {
        let mut meter = PowerMeter::default();
        assert_eq!(meter.power(3.0), 0.0);
        assert_eq!(meter.release(3.0), None);
        meter.press(10.0);
        assert!(meter.is_held());
        assert_eq!(meter.power(10.0), 0.0);
        assert!((meter.power(10.75) - 0.5).abs() < 1e-6);
        assert_eq!(meter.power(20.0), 1.0);
        assert!((meter.release(11.5).expect("held") - 1.0).abs() < 1e-6);
        assert_eq!(meter.release(12.0), None);
        meter.press(1.0);
        meter.cancel();
        assert_eq!(meter.release(2.0), None);
    }

    #[test]
    fn strikes_go_along_the_table_and_not_straight_down() {
        let d = strike_direction(Vec3::new(3.0, -4.0, 0.0).normalize(), Vec3::Y).expect("a direction");
        assert!((d - Vec3::X).length() < 1e-6);
        assert_eq!(strike_direction(-Vec3::Y, Vec3::Y), None);
    }

    #[test]
    fn the_eta_is_the_mean_tile_time_times_the_tiles_left() {
        assert_eq!(eta_seconds(0, 10, 5.0), None);
        assert_eq!(eta_seconds(4, 10, 2.0), Some(3.0));
        assert_eq!(eta_seconds(10, 10, 7.0), Some(0.0));
        assert_eq!(minutes_seconds(3.0), "0:03");
        assert_eq!(minutes_seconds(125.4), "2:05");
        assert_eq!(minutes_seconds(f64::NAN), "0:00");
    }
}
