//! A moment of a game as a complete RAY scene: the room (its materials, scenery and lights, as
//! the room file describes them), the balls where the game has them, with `<Motion>` keys
//! from the simulation over the shutter when motion blur is on, the camera, and the render
//! settings of a [`ShotSettings`].
//!
//! The window renders a moment by exporting it and parsing the text with the normal parser,
//! so `turboray shot.ray` renders the window's image by construction. The text is a pure
//! function of its inputs (same inputs, same bytes), and every number is written with the
//! shortest decimal that parses back to the same 32-bit float (Rust's `Display` of `f32`).
//!
//! Times: the scene's time 0 is the moment. With motion blur the shutter is centred on it,
//! open from −T/2 to +T/2 (T the shutter time), and each ball carries `2n + 1` keys evenly
//! spaced over that interval, n = ⌈(T/2) / step⌉: keys at most one physics step apart (at
//! every step when T/2 is a whole number of steps from the moment), so the path between keys
//! is the simulated one, rotation included; the middle key is the moment itself. A ball that
//! does not move over the shutter is written without keys.

use std::fmt::Write as _;
use std::path::Path;

use glam::{EulerRot, Quat, Vec3};
use serde::{Deserialize, Serialize};

use super::history::History;
use super::room::Room;
use super::simulation::BallState;
use crate::accel::AcceleratorKind;
use crate::math::RigidTransform;
use crate::scene::format::{BundleDescription, LightShape, MaterialDescription, Placement, ShapeDescription, TextureDescription};

/// The camera of a shot.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraView {
    pub position: [f32; 3],
    pub look_at: [f32; 3],
    #[serde(default = "CameraView::default_up")]
    pub up: [f32; 3],
    /// Horizontal field of view, degrees (greater than 0, less than 180).
    pub fov: f32,
}

impl CameraView {
    fn default_up() -> [f32; 3] {
        [0.0, 1.0, 0.0]
    }

    /// The room file's camera.
    #[must_use]
    pub fn of_room(room: &Room) -> Self {
        let c = &room.description.render.camera;
        Self { position: c.position.to_array(), look_at: c.look_at.to_array(), up: c.up.to_array(), fov: c.fov }
    }
}

/// 5-D sampling: each of `samples` primary rays per pixel has its own pixel offset, lens point
/// and time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sampling5d {
    pub enabled: bool,
    pub samples: u32,
}

impl Default for Sampling5d {
    fn default() -> Self {
        Self { enabled: false, samples: 64 }
    }
}

/// Motion blur over a shutter centred on the moment.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionBlurSettings {
    pub enabled: bool,
    /// Time rays per primary ray (nested mode).
    pub samples: u32,
    /// How long the shutter is open, ms.
    pub shutter_ms: f32,
    /// The motion mask ("fast"): only pixels that motion can change get the time rays; nested
    /// mode only (refused with 5-D sampling).
    pub mask: bool,
}

impl Default for MotionBlurSettings {
    fn default() -> Self {
        Self { enabled: false, samples: 16, shutter_ms: 40.0, mask: true }
    }
}

/// Depth of field.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DepthOfFieldSettings {
    pub enabled: bool,
    /// Lens rays per primary ray (nested mode).
    pub samples: u32,
    /// Distance of the plane of focus along the view, cm.
    pub focus_distance: f32,
    pub fnumber: f32,
}

impl Default for DepthOfFieldSettings {
    fn default() -> Self {
        Self { enabled: false, samples: 16, focus_distance: 250.0, fnumber: 2.8 }
    }
}

/// Soft shadows: every point light becomes a square area light.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SoftShadowSettings {
    pub enabled: bool,
    /// Shadow rays per light.
    pub samples: u32,
    /// The squares' edge, cm.
    pub size: f32,
    /// Shadow prediction ("fast"): [`ShotSettings::PREDICTION_PROBES`] of the rays first.
    pub prediction: bool,
}

impl Default for SoftShadowSettings {
    fn default() -> Self {
        Self { enabled: false, samples: 16, size: 20.0, prediction: true }
    }
}

/// Blurry (glossy) reflection on every reflective material.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BlurryReflectionSettings {
    pub enabled: bool,
    pub samples: u32,
    pub dispersion: f32,
}

impl Default for BlurryReflectionSettings {
    fn default() -> Self {
        Self { enabled: false, samples: 9, dispersion: 0.1 }
    }
}

/// The render dialog's settings, written into the exported scene's `<Render>`. Each effect
/// has its own `enabled` flag, so that turning it off keeps its values for later.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShotSettings {
    pub width: u32,
    pub height: u32,
    #[serde(with = "accelerator_name")]
    pub accelerator: AcceleratorKind,
    /// Antialiasing: a jittered 4 × 4 grid of rays per pixel (nested mode).
    pub antialiasing: bool,
    pub sampling_5d: Sampling5d,
    /// Render threads, 0 = all cores.
    pub threads: u32,
    pub seed: u64,
    /// Maximum depth of reflected and refracted rays.
    pub depth: u32,
    pub motion_blur: MotionBlurSettings,
    pub depth_of_field: DepthOfFieldSettings,
    pub soft_shadows: SoftShadowSettings,
    pub blurry_reflection: BlurryReflectionSettings,
}

/// The standard room's settings ([`ShotSettings::of_room`] of [`Room::standard`]).
impl Default for ShotSettings {
    fn default() -> Self {
        Self::of_room(Room::standard())
    }
}

impl ShotSettings {
    /// The fraction of shadow rays sent first with shadow prediction on: at 50 % the speed
    /// chapter measured half the time at the same error (README, "Shadow prediction").
    pub const PREDICTION_PROBES: f32 = 0.5;

    /// The room file's `<Render>` settings: size, antialiasing, 5-D sampling, threads, seed,
    /// depth, accelerator (the kd-tree when it names none), and each effect it has (enabled,
    /// with its values); the effects it lacks are off, at their defaults.
    #[must_use]
    pub fn of_room(room: &Room) -> Self {
        let r = &room.description.render;
        let mut s = Self {
            width: r.width,
            height: r.height,
            accelerator: r.accelerator.unwrap_or(AcceleratorKind::KdTree),
            antialiasing: r.antialiasing,
            sampling_5d: Sampling5d { enabled: r.raytrace5d, samples: r.samples },
            threads: r.threads,
            seed: r.seed,
            depth: r.depth,
            motion_blur: MotionBlurSettings::default(),
            depth_of_field: DepthOfFieldSettings::default(),
            soft_shadows: SoftShadowSettings::default(),
            blurry_reflection: BlurryReflectionSettings::default(),
        };
        if let Some(m) = r.motion_blur {
            s.motion_blur = MotionBlurSettings { enabled: true, samples: m.samples, shutter_ms: m.time, mask: m.mask };
        }
        if let Some(d) = r.depth_of_field {
            s.depth_of_field = DepthOfFieldSettings { enabled: true, samples: d.samples, focus_distance: d.distance, fnumber: d.fnumber };
        }
        if let Some(x) = r.soft_shadows {
            s.soft_shadows =
                SoftShadowSettings { enabled: true, samples: x.samples, size: x.size, prediction: x.probes > 0.0 && x.probes < 1.0 };
        }
        if let Some(b) = r.blurry_reflection {
            s.blurry_reflection = BlurryReflectionSettings { enabled: true, samples: b.samples, dispersion: b.dispersion };
        }
        s
    }

    /// Checks what the export cannot write as a valid scene; the parser checks the rest of
    /// the ranges when the scene is read (with the line of the exported text).
    ///
    /// # Errors
    /// A message naming the setting: a zero width or height; the motion mask with 5-D
    /// sampling; a shutter time, focus distance, f-number, light size or dispersion that is
    /// not a finite number in range.
    pub fn check(&self) -> Result<(), String> {
        if self.width == 0 || self.height == 0 {
            return Err(format!("resolution {}x{}: expected at least 1 pixel each way", self.width, self.height));
        }
        let m = &self.motion_blur;
        if m.enabled && m.mask && self.sampling_5d.enabled {
            return Err("the motion mask works in nested mode only: turn off 5D sampling or the mask".to_owned());
        }
        if m.enabled && !(m.shutter_ms.is_finite() && m.shutter_ms >= 0.0) {
            return Err(format!("shutter time {} ms: expected a time ≥ 0", m.shutter_ms));
        }
        let d = &self.depth_of_field;
        if d.enabled && !(d.focus_distance.is_finite() && d.focus_distance > 0.0) {
            return Err(format!("focus distance {} cm: expected a distance > 0", d.focus_distance));
        }
        if d.enabled && !(d.fnumber.is_finite() && d.fnumber > 0.0) {
            return Err(format!("f-number {}: expected a number > 0", d.fnumber));
        }
        let s = &self.soft_shadows;
        if s.enabled && !(s.size.is_finite() && s.size >= 0.0) {
            return Err(format!("soft shadow size {} cm: expected a size ≥ 0", s.size));
        }
        let b = &self.blurry_reflection;
        if b.enabled && !(b.dispersion.is_finite() && b.dispersion >= 0.0) {
            return Err(format!("reflection dispersion {}: expected a number ≥ 0", b.dispersion));
        }
        Ok(())
    }
}

/// `AcceleratorKind` as its name in JSON.
mod accelerator_name {
    use serde::{Deserialize, Deserializer, Serializer};

    use crate::accel::AcceleratorKind;

    pub fn serialize<S: Serializer>(kind: &AcceleratorKind, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(kind.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<AcceleratorKind, D::Error> {
        let name = String::deserialize(deserializer)?;
        AcceleratorKind::from_name(&name).ok_or_else(|| {
            serde::de::Error::custom(format!("unknown accelerator \"{name}\" (expected {})", AcceleratorKind::names_sentence()))
        })
    }
}

/// The moment `time` (seconds) of a game recorded in `history`, in `room`, seen by `camera`
/// with `settings`, as the text of a `.ray` file (see the module's documentation).
///
/// # Errors
/// [`ShotSettings::check`]'s message.
pub fn scene_text(room: &Room, history: &History, time: f64, camera: &CameraView, settings: &ShotSettings) -> Result<String, String> {
    settings.check()?;
    let d = &room.description;
    let mut out = String::new();
    let w = &mut out;
    let _ = writeln!(w, "<?xml version=\"1.0\"?>");
    let _ = writeln!(
        w,
        "<!-- A moment of a billiard game, exported by turboray play: t = {time} s of the game in {}; the scene's time 0 is that moment. -->",
        escape(&room.file().display().to_string())
    );
    let _ = writeln!(w, "<TurboRAY unit=\"{}\">", d.unit);
    let _ = writeln!(w, "  <Materials>");
    for m in &d.materials {
        write_material(w, m, &d.directory);
    }
    let _ = writeln!(w, "  </Materials>");
    let _ = writeln!(w, "  <Scene>");
    for o in d.objects.iter().filter(|o| !o.material.starts_with(Room::BALL_PREFIX)) {
        let material = escape(&o.material);
        match &o.shape {
            ShapeDescription::Triangle(vertices) => {
                let _ = write!(w, "    <Triangle material=\"{material}\">");
                for v in vertices {
                    let _ = write!(w, " <Vertex{}", xyz(v.position));
                    if let Some(n) = v.normal {
                        let _ = write!(w, " nx=\"{}\" ny=\"{}\" nz=\"{}\"", n.x, n.y, n.z);
                    }
                    if let Some(uv) = v.uv {
                        let _ = write!(w, " u=\"{}\" v=\"{}\"", uv.x, uv.y);
                    }
                    let _ = write!(w, "/>");
                }
                // A triangle's placement is a <Motion> or nothing.
                if let Placement::Moving(_) = &o.placement {
                    write_placement(w, &o.placement);
                }
                let _ = writeln!(w, " </Triangle>");
            }
            ShapeDescription::Sphere { radius } => {
                let _ = write!(w, "    <Sphere radius=\"{radius}\" material=\"{material}\">");
                write_placement(w, &o.placement);
                let _ = writeln!(w, " </Sphere>");
            }
            ShapeDescription::Model { file } => {
                let path = if file.is_absolute() { file.clone() } else { d.directory.join(file) };
                let _ = write!(w, "    <Model file=\"{}\" material=\"{material}\">", escape(&path.display().to_string()));
                write_placement(w, &o.placement);
                let _ = writeln!(w, " </Model>");
            }
        }
    }
    write_balls(w, room, history, time, settings);
    for l in &d.lights {
        let color = format!("<Color r=\"{}\" g=\"{}\" b=\"{}\"/>", l.color.x, l.color.y, l.color.z);
        match &l.shape {
            LightShape::Point => {
                let _ = write!(w, "    <PointLight> {color}");
                write_placement(w, &l.placement);
                let _ = writeln!(w, " </PointLight>");
            }
            LightShape::Sphere { radius, samples } => {
                let _ = write!(w, "    <SphereLight radius=\"{radius}\" samples=\"{samples}\"> {color}");
                write_placement(w, &l.placement);
                let _ = writeln!(w, " </SphereLight>");
            }
            LightShape::Rectangle { samples, corners } => {
                let _ = write!(w, "    <RectangleLight samples=\"{samples}\">");
                for c in corners {
                    let _ = write!(w, " <Vertex{}/>", xyz(*c));
                }
                let _ = writeln!(w, " {color} </RectangleLight>");
            }
        }
    }
    let _ = writeln!(w, "  </Scene>");
    write_render(w, room, camera, settings);
    let _ = writeln!(w, "</TurboRAY>");
    Ok(out)
}

/// The visible balls at the moment: static, or with keys over the shutter.
fn write_balls(w: &mut String, room: &Room, history: &History, time: f64, settings: &ShotSettings) {
    let radius = room.table.ball_radius;
    let m = &settings.motion_blur;
    let half_ms = m.shutter_ms * 0.5;
    let moving = m.enabled && half_ms > 0.0;
    // n keys on each side of the moment, at most one step apart.
    let half_seconds = f64::from(half_ms) / 1000.0;
    let n = if moving { (half_seconds / history.step()).ceil().max(1.0) as usize } else { 0 };
    let times: Vec<f64> = (0..=2 * n).map(|k| time + half_seconds * (k as f64 / n.max(1) as f64 - 1.0)).collect();
    let frames: Vec<Vec<BallState>> =
        if moving { times.iter().map(|&t| history.state_at(t)).collect() } else { vec![history.state_at(time)] };
    let now = &frames[frames.len() / 2];
    let _ = writeln!(w, "    <!-- the balls -->");
    for (ball, state) in now.iter().enumerate().filter(|(_, s)| s.visible) {
        let material = escape(&room.balls[ball].material);
        let _ = write!(w, "    <Sphere radius=\"{radius}\" material=\"{material}\">");
        let keys: Vec<RigidTransform> =
            frames.iter().map(|f| RigidTransform { rotation: f[ball].rotation, translation: f[ball].position }).collect();
        if keys.iter().all(|k| *k == keys[0]) {
            let _ = write!(w, " {}", transform_text(&keys[0]));
        } else {
            let _ = write!(w, "\n      <Motion start=\"{}\" end=\"{half_ms}\">", -half_ms);
            for k in &keys {
                let _ = write!(w, "\n        <Key>{}</Key>", transform_text(k));
            }
            let _ = write!(w, "\n      </Motion>\n   ");
        }
        let _ = writeln!(w, " </Sphere>");
        let _ = state;
    }
}

fn write_render(w: &mut String, room: &Room, camera: &CameraView, s: &ShotSettings) {
    let _ = write!(w, "  <Render width=\"{}\" height=\"{}\"", s.width, s.height);
    if s.antialiasing {
        let _ = write!(w, " aa=\"1\" jitter=\"1\"");
    }
    if s.sampling_5d.enabled {
        let _ = write!(w, " raytrace5d=\"1\" samples=\"{}\"", s.sampling_5d.samples);
    }
    let _ = writeln!(w, " depth=\"{}\" threads=\"{}\" seed=\"{}\">", s.depth, s.threads, s.seed);
    let v = |a: [f32; 3]| xyz(Vec3::from_array(a));
    let _ = writeln!(w, "    <Camera>");
    let _ = writeln!(w, "      <Position{}/>", v(camera.position));
    let _ = writeln!(w, "      <LookAt{}/>", v(camera.look_at));
    let _ = writeln!(w, "      <Up{}/>", v(camera.up));
    let _ = writeln!(w, "      <Lens fov=\"{}\"/>", camera.fov);
    let _ = writeln!(w, "    </Camera>");
    let b = room.description.render.background;
    let _ = writeln!(w, "    <Background r=\"{}\" g=\"{}\" b=\"{}\"/>", b.x, b.y, b.z);
    let m = &s.motion_blur;
    if m.enabled {
        let half = m.shutter_ms * 0.5;
        let mask = if m.mask && !s.sampling_5d.enabled { " mask=\"1\"" } else { "" };
        let _ = writeln!(w, "    <MotionBlur samples=\"{}\" open=\"{}\" time=\"{}\"{mask}/>", m.samples, -half, m.shutter_ms);
    }
    let d = &s.depth_of_field;
    if d.enabled {
        let _ = writeln!(w, "    <DepthOfField distance=\"{}\" samples=\"{}\" fnumber=\"{}\"/>", d.focus_distance, d.samples, d.fnumber);
    }
    let x = &s.soft_shadows;
    if x.enabled {
        let probes = if x.prediction { format!(" probes=\"{}\"", ShotSettings::PREDICTION_PROBES) } else { String::new() };
        let _ = writeln!(w, "    <SoftShadows samples=\"{}\" size=\"{}\"{probes}/>", x.samples, x.size);
    }
    let r = &s.blurry_reflection;
    if r.enabled {
        let _ = writeln!(w, "    <BlurryReflection samples=\"{}\" dispersion=\"{}\"/>", r.samples, r.dispersion);
    }
    let _ = writeln!(w, "    <Accelerator type=\"{}\"/>", s.accelerator.name());
    let _ = writeln!(w, "  </Render>");
}

fn write_material(w: &mut String, m: &MaterialDescription, directory: &Path) {
    let _ = write!(w, "    <Material name=\"{}\">", escape(&m.name));
    let rgb = |c: Vec3| format!(" r=\"{}\" g=\"{}\" b=\"{}\"", c.x, c.y, c.z);
    if m.ambient != Vec3::ZERO {
        let _ = write!(w, " <Ambient{}/>", rgb(m.ambient));
    }
    if let Some(diffuse) = m.diffuse {
        let _ = write!(w, " <Diffuse{}/>", rgb(diffuse));
    }
    let _ = write!(w, " <Specular{} exponent=\"{}\"/>", rgb(m.specular), m.exponent);
    let bundle = |name: &str, b: &BundleDescription, extra: String| {
        format!(" <{name}{} samples=\"{}\" dispersion=\"{}\" highlight=\"{}\"{extra}/>", rgb(b.color), b.samples, b.dispersion, b.highlight)
    };
    let plain = BundleDescription { offset: m.reflection.offset, ..BundleDescription::default() };
    if m.reflection != plain {
        let _ = write!(w, "{}", bundle("Reflection", &m.reflection, String::new()));
    }
    let plain = BundleDescription { offset: m.refraction.offset, ..BundleDescription::default() };
    if m.refraction != plain || m.index != 1.0 {
        let _ = write!(w, "{}", bundle("Refraction", &m.refraction, format!(" index=\"{}\"", m.index)));
    }
    match &m.texture {
        None => {}
        Some(TextureDescription::Checker { scale, colors }) => {
            let _ = write!(w, " <Checker scale=\"{scale}\"> <Color{}/> <Color{}/> </Checker>", rgb(colors[0]), rgb(colors[1]));
        }
        Some(TextureDescription::Bitmap { file, .. }) => {
            let path = if file.is_absolute() { file.clone() } else { directory.join(file) };
            let _ = write!(w, " <Bitmap file=\"{}\"/>", escape(&path.display().to_string()));
        }
    }
    let _ = writeln!(w, " </Material>");
}

fn write_placement(w: &mut String, placement: &Placement) {
    match placement {
        Placement::Static(t) => {
            if *t != RigidTransform::IDENTITY {
                let _ = write!(w, " {}", transform_text(t));
            }
        }
        Placement::Moving(m) => {
            let _ = write!(w, " <Motion start=\"{}\" end=\"{}\">", m.start, m.end);
            for k in &m.keys {
                let _ = write!(w, " <Key>{}</Key>", transform_text(k));
            }
            let _ = write!(w, " </Motion>");
        }
    }
}

/// A placement as transforms: the rotation as rotations about x, then y, then z (degrees;
/// none when it is the identity), then the translation.
fn transform_text(t: &RigidTransform) -> String {
    let mut s = String::new();
    if t.rotation != Quat::IDENTITY {
        let (z, y, x) = t.rotation.to_euler(EulerRot::ZYX);
        for (name, angle) in [("RotateX", x), ("RotateY", y), ("RotateZ", z)] {
            let degrees = angle.to_degrees();
            if degrees != 0.0 {
                let _ = write!(s, "<{name} angle=\"{degrees}\"/>");
            }
        }
    }
    let _ = write!(s, "<Translate{}/>", xyz(t.translation));
    s
}

fn xyz(p: Vec3) -> String {
    format!(" x=\"{}\" y=\"{}\" z=\"{}\"", p.x, p.y, p.z)
}

/// Text for an XML attribute value.
fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}
