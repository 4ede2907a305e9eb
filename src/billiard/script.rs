//! Shot scripts: a game without a window, as JSON (`turboray play --script`).
//!
//! ```json
//! {
//!   "layout": [ { "ball": 0, "position": [-50, 0] }, { "ball": 1, "position": [50, 0] } ],
//!   "strikes": [ { "time": 0, "ball": 0, "direction": [1, 0], "power": 0.6 } ],
//!   "camera": { "position": [-215, 190, -185], "look_at": [0, 70, 0], "fov": 45 },
//!   "render": { "width": 800, "height": 450, "motion_blur": { "enabled": true, "shutter_ms": 40 } }
//! }
//! ```
//!
//! - `strikes` (required, may be empty): in order of `time` (seconds from the start of the
//!   game, ≥ 0, strictly increasing); `ball`, a visible ball's number; `direction`, `[x, z]`
//!   along the table (not zero); `power`, 0 to 1. A strike is played at the first physics
//!   step at or after its time.
//! - `layout` (optional): the balls on the table and where (x, z on the felt); every ball not
//!   listed is hidden. Or `"rack": true`: every ball of the room, racked ([`Layout::rack`]).
//!   Without either, the room's start ([`Layout::of_room`]).
//! - `camera` (optional): `position`, `look_at`, `up` (default `[0, 1, 0]`), `fov` (degrees);
//!   without it, the room file's camera.
//! - `render` (optional): the fields of [`ShotSettings`] (each optional, the room's values
//!   by default; the effects as objects with `enabled` and their values).
//!
//! Unknown keys are refused. Every error is `file:line:col: message`, at the offending value.

use std::path::Path;

use glam::{Vec2, Vec3};
use serde::Deserialize;

use super::export::{CameraView, ShotSettings};
use super::history::History;
use super::layout::{BallPlacement, Layout, LayoutError};
use super::room::Room;
use super::simulation::{Simulation, Strike};
use crate::error::{SceneError, SourceMap};

/// A strike at a time of the game.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimedStrike {
    /// Seconds from the start of the game.
    pub time: f64,
    pub strike: Strike,
}

/// A checked shot script.
#[derive(Clone, Debug, PartialEq)]
pub struct Script {
    pub layout: Layout,
    /// In increasing order of time.
    pub strikes: Vec<TimedStrike>,
    pub camera: CameraView,
    pub settings: ShotSettings,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ScriptFile {
    #[serde(default)]
    rack: bool,
    #[serde(default)]
    layout: Option<Vec<PlacementFile>>,
    strikes: Vec<StrikeFile>,
    #[serde(default)]
    camera: Option<CameraView>,
    #[serde(default)]
    render: Option<ShotSettings>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlacementFile {
    ball: usize,
    position: [f32; 2],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StrikeFile {
    time: f64,
    ball: usize,
    direction: [f32; 2],
    power: f32,
}

impl Script {
    /// Reads and checks a script for `room`.
    ///
    /// # Errors
    /// `file:1:1` when the file cannot be read; otherwise as [`Script::parse`].
    pub fn load(path: &Path, room: &Room) -> Result<Self, SceneError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SourceMap::new(path, "").error(0, format!("cannot read the script: {}", crate::scene::format::io_reason(&e))))?;
        Self::parse(&text, path, room)
    }

    /// Parses and checks script text; `path` names it in errors.
    ///
    /// # Errors
    /// `file:line:col: message` for malformed JSON, a missing or unknown key, a value of the
    /// wrong type, and values out of range: a ball the room does not have or that is not on
    /// the table, a power outside [0, 1], a zero direction, a negative time or one not after
    /// the previous strike's, a layout ball listed twice, off the table or overlapping another,
    /// render settings that [`ShotSettings::check`] refuses.
    pub fn parse(text: &str, path: &Path, room: &Room) -> Result<Self, SceneError> {
        let source = SourceMap::new(path, text);
        let file: ScriptFile = serde_json::from_str(text).map_err(|e| {
            let message = e.to_string();
            let message = message.rsplit_once(" at line ").map_or(message.as_str(), |(m, _)| m).to_owned();
            let (line, column) = (e.line().max(1), e.column().max(1));
            SceneError { file: path.to_path_buf(), line, column, message, argument: None }
        })?;
        let at = |keys: &[Key], message: String| source.error(locate(text, keys), message);
        let ball_count = room.balls.len();

        let layout = match &file.layout {
            None if file.rack => Layout::rack(room),
            Some(_) if file.rack => {
                return Err(at(&[Key::Field("rack")], "\"rack\": true and \"layout\" both place the balls: give one of them".to_owned()));
            }
            None => Layout::of_room(room),
            Some(entries) => {
                let mut layout = Layout::of_room(room);
                for b in &mut layout.balls {
                    b.visible = false;
                }
                for (i, entry) in entries.iter().enumerate() {
                    let here = |key| [Key::Field("layout"), Key::Index(i), Key::Field(key)];
                    if entry.ball >= ball_count {
                        return Err(at(
                            &here("ball"),
                            format!("layout: there is no ball {} (the room's balls are 0 to {})", entry.ball, ball_count - 1),
                        ));
                    }
                    if layout.balls[entry.ball].visible {
                        return Err(at(&here("ball"), format!("layout: ball {} is listed twice", entry.ball)));
                    }
                    layout.balls[entry.ball] = BallPlacement { visible: true, position: Vec2::from_array(entry.position) };
                }
                if let Err(e) = layout.check(room) {
                    let ball = match e {
                        LayoutError::OffTable { ball } | LayoutError::Overlap { ball, .. } => ball,
                        LayoutError::WrongCount { .. } => unreachable!("the layout has one placement per ball of the room"),
                    };
                    let index = entries.iter().position(|entry| entry.ball == ball).unwrap_or(0);
                    return Err(at(&[Key::Field("layout"), Key::Index(index), Key::Field("position")], format!("layout: {e}")));
                }
                layout
            }
        };

        let mut strikes = Vec::with_capacity(file.strikes.len());
        let mut previous: Option<f64> = None;
        for (i, s) in file.strikes.iter().enumerate() {
            let here = |key| [Key::Field("strikes"), Key::Index(i), Key::Field(key)];
            let n = i + 1;
            if !(s.time >= 0.0) {
                return Err(at(&here("time"), format!("strike {n}: time {} s: expected a time ≥ 0", s.time)));
            }
            if let Some(p) = previous.filter(|&p| s.time <= p) {
                return Err(at(
                    &here("time"),
                    format!("strike {n}: time {} s is not after strike {i}'s ({p} s): strike times increase", s.time),
                ));
            }
            previous = Some(s.time);
            if s.ball >= ball_count {
                return Err(at(
                    &here("ball"),
                    format!("strike {n}: there is no ball {} (the room's balls are 0 to {})", s.ball, ball_count - 1),
                ));
            }
            if !layout.balls[s.ball].visible {
                let visible: Vec<String> = layout.visible().iter().map(ToString::to_string).collect();
                return Err(at(
                    &here("ball"),
                    format!("strike {n}: ball {} is not on the table (the balls on it: {})", s.ball, visible.join(", ")),
                ));
            }
            if !(0.0..=1.0).contains(&s.power) {
                return Err(at(&here("power"), format!("strike {n}: power {}: expected a number from 0 to 1", s.power)));
            }
            let direction = Vec2::from_array(s.direction);
            if direction == Vec2::ZERO {
                return Err(at(
                    &here("direction"),
                    format!("strike {n}: direction [0, 0]: expected a direction along the table, [x, z], not zero"),
                ));
            }
            strikes.push(TimedStrike {
                time: s.time,
                strike: Strike { ball: s.ball, direction: Vec3::new(direction.x, 0.0, direction.y), power: s.power },
            });
        }

        let camera = match file.camera {
            Some(c) => {
                if !(c.fov > 0.0 && c.fov < 180.0) {
                    return Err(at(
                        &[Key::Field("camera"), Key::Field("fov")],
                        format!("camera: fov {}: expected a field of view greater than 0 and less than 180 degrees", c.fov),
                    ));
                }
                c
            }
            None => CameraView::of_room(room),
        };
        // Absent render fields take the room's values (the struct's serde default is the
        // standard room's, which is the room `turboray play` plays in).
        let settings = match file.render {
            Some(s) => {
                s.check().map_err(|m| at(&[Key::Field("render")], format!("render: {m}")))?;
                s
            }
            None => ShotSettings::of_room(room),
        };
        Ok(Self { layout, strikes, camera, settings })
    }
}

/// A scripted game played: the simulation at its end and the history of the whole game.
pub struct Game {
    pub simulation: Simulation,
    /// Every step from time 0 to the end.
    pub history: History,
}

/// Plays `script` in `room` until `end` seconds (or, with `end` `None`, until the balls rest
/// after the last strike, at most [`REST_LIMIT`] seconds after it).
///
/// # Errors
/// None for a script that [`Script::parse`] accepted for the same room; the layout's or a
/// strike's error otherwise.
pub fn play(room: &Room, script: &Script, end: Option<f64>) -> Result<Game, String> {
    let mut simulation = Simulation::new(room, &script.layout).map_err(|e| e.to_string())?;
    let mut history: Option<History> = None;
    let keep = |history: &mut Option<History>, simulation: &Simulation| match history {
        None => *history = Some(simulation.history().clone()),
        Some(h) => h.append(simulation.history()),
    };
    for s in &script.strikes {
        simulation.advance_to(s.time);
        keep(&mut history, &simulation);
        simulation.strike(s.strike).map_err(|e| e.to_string())?;
    }
    match end {
        Some(t) => simulation.advance_to(t),
        None => {
            simulation.run_until_rest(REST_LIMIT);
        }
    }
    keep(&mut history, &simulation);
    let history = history.expect("kept at least once");
    Ok(Game { simulation, history })
}

/// The longest a game plays on after its last strike when it is to run until the balls rest,
/// seconds.
pub const REST_LIMIT: f64 = 120.0;

/// A step of a path into a JSON document.
#[derive(Clone, Copy, Debug)]
enum Key<'a> {
    Field(&'a str),
    Index(usize),
}

/// The byte offset of the value at `path` in `text` (a document serde_json accepted), or of
/// the deepest part of the path that is there (0 for none).
fn locate(text: &str, path: &[Key]) -> usize {
    let bytes = text.as_bytes();
    let mut at = skip_space(bytes, 0);
    for key in path {
        let found = match *key {
            Key::Field(name) => field(bytes, at, name),
            Key::Index(index) => element(bytes, at, index),
        };
        match found {
            Some(p) => at = p,
            None => break,
        }
    }
    at
}

fn skip_space(b: &[u8], mut i: usize) -> usize {
    while i < b.len() && b[i].is_ascii_whitespace() {
        i += 1;
    }
    i
}

/// The end of the string starting at `i` (its opening quote), after the closing quote.
fn skip_string(b: &[u8], mut i: usize) -> usize {
    i += 1;
    while i < b.len() {
        match b[i] {
            b'\\' => i += 2,
            b'"' => return i + 1,
            _ => i += 1,
        }
    }
    i
}

/// The end of the value starting at `i`.
fn skip_value(b: &[u8], i: usize) -> usize {
    match b.get(i) {
        Some(b'"') => skip_string(b, i),
        Some(b'{' | b'[') => {
            let mut depth = 0usize;
            let mut j = i;
            while j < b.len() {
                match b[j] {
                    b'"' => {
                        j = skip_string(b, j);
                        continue;
                    }
                    b'{' | b'[' => depth += 1,
                    b'}' | b']' => {
                        depth -= 1;
                        if depth == 0 {
                            return j + 1;
                        }
                    }
                    _ => {}
                }
                j += 1;
            }
            j
        }
        _ => {
            let mut j = i;
            while j < b.len() && !matches!(b[j], b',' | b'}' | b']') && !b[j].is_ascii_whitespace() {
                j += 1;
            }
            j
        }
    }
}

/// The offset of field `name`'s value in the object at `i`.
fn field(b: &[u8], i: usize, name: &str) -> Option<usize> {
    if b.get(i) != Some(&b'{') {
        return None;
    }
    let mut j = skip_space(b, i + 1);
    while b.get(j) == Some(&b'"') {
        let end = skip_string(b, j);
        let key = &b[j + 1..end - 1];
        let value = skip_space(b, skip_space(b, end) + 1);
        if key == name.as_bytes() {
            return Some(value);
        }
        j = skip_space(b, skip_value(b, value));
        if b.get(j) == Some(&b',') {
            j = skip_space(b, j + 1);
        }
    }
    None
}

/// The offset of element `index` of the array at `i`.
fn element(b: &[u8], i: usize, index: usize) -> Option<usize> {
    if b.get(i) != Some(&b'[') {
        return None;
    }
    let mut j = skip_space(b, i + 1);
    for _ in 0..index {
        if matches!(b.get(j), None | Some(b']')) {
            return None;
        }
        j = skip_space(b, skip_value(b, j));
        if b.get(j) != Some(&b',') {
            return None;
        }
        j = skip_space(b, j + 1);
    }
    (!matches!(b.get(j), None | Some(b']'))).then_some(j)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locate_finds_nested_values() {
        let text = r#"{ "a": 1, "s": [ {"x": "q\"}", "p": [1, 2]}, { "p" : 7 } ] }"#;
        assert_eq!(&text[locate(text, &[Key::Field("s"), Key::Index(1), Key::Field("p")])..][..1], "7");
        assert_eq!(&text[locate(text, &[Key::Field("s"), Key::Index(0), Key::Field("p")])..][..6], "[1, 2]");
        assert_eq!(&text[locate(text, &[Key::Field("a")])..][..1], "1");
        // A missing key: the deepest part that is there.
        assert_eq!(&text[locate(text, &[Key::Field("s"), Key::Index(5)])..][..1], "[");
    }
}
