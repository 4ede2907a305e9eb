//! The billiard room: a RAY scene whose named materials say what the physics needs, so that
//! the table's facts are stated once, in the scene file, for the renderer and the physics
//! alike.
//!
//! The rules a room file follows (`scenes/billiard_room.ray` is the standard room):
//! - the triangles of material [`Room::FELT`] are the felt: they lie in one level plane, whose
//!   height is [`Table::felt_height`], and the rectangle they cover (their bounds in x and z)
//!   is the playing area;
//! - the triangles of material [`Room::CUSHION`] are the cushions: the balls bounce off them
//!   (one static triangle-mesh collider; a ball never reaches their back or ends);
//! - the materials `ball.0`, `ball.1`, … (at most [`super::MAX_BALLS`], numbered without gaps)
//!   are the balls, `ball.0` the cue ball; a sphere of a ball material is that ball, visible
//!   where the game starts, resting on the felt inside the playing area; all ball spheres have
//!   the same radius, [`Table::ball_radius`], and there is at least one. A ball without a
//!   sphere is hidden at the start.
//!
//! Felt, cushion and ball objects are static (no `<Motion>`); everything else in the file
//! (walls, lights, camera, settings) is scenery, exported as it is.

use std::path::Path;

use glam::{Vec2, Vec3};

use crate::error::SceneError;
use crate::scene::format::{self, ObjectDescription, Placement, ShapeDescription};
use crate::scene::SceneDescription;

/// The standard room's text (`scenes/billiard_room.ray`), built into the binary so that
/// `turboray play` runs from any directory.
pub const STANDARD_ROOM_TEXT: &str = include_str!("../../scenes/billiard_room.ray");
/// The name the standard room's errors and exports give it.
pub const STANDARD_ROOM_NAME: &str = "billiard_room.ray";

/// The table as the physics sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// Height (y) of the felt's plane.
    pub felt_height: f32,
    /// The playing area's corners on the felt, (x, z): `min` < `max` in both.
    pub playing_area_min: Vec2,
    pub playing_area_max: Vec2,
    /// Radius of every ball.
    pub ball_radius: f32,
    /// The cushions' triangles, in file order.
    pub cushions: Vec<[Vec3; 3]>,
}

impl Table {
    /// Whether a ball centred at `position` (x, z) lies wholly inside the playing area
    /// (touching its edge counts as inside).
    #[must_use]
    pub fn holds(&self, position: Vec2) -> bool {
        let r = self.ball_radius;
        position.x >= self.playing_area_min.x + r
            && position.x <= self.playing_area_max.x - r
            && position.y >= self.playing_area_min.y + r
            && position.y <= self.playing_area_max.y - r
    }

    /// The centre of a ball resting on the felt at `position` (x, z).
    #[must_use]
    pub fn ball_centre(&self, position: Vec2) -> Vec3 {
        Vec3::new(position.x, self.felt_height + self.ball_radius, position.y)
    }
}

/// One ball the room defines.
#[derive(Clone, Debug, PartialEq)]
pub struct BallDefinition {
    /// Its material's name, `ball.N`.
    pub material: String,
    /// Where its sphere rests on the felt (x, z), when the file has one (the ball is then
    /// visible at the start).
    pub start: Option<Vec2>,
}

/// A parsed billiard room: the scene as the file says it, the table, and the balls.
#[derive(Clone, Debug)]
pub struct Room {
    /// The room file, parsed (its ball spheres included).
    pub description: SceneDescription,
    pub table: Table,
    /// The balls, by number (index 0: the cue ball).
    pub balls: Vec<BallDefinition>,
}

impl Room {
    /// The felt's material.
    pub const FELT: &'static str = "felt";
    /// The cushions' material.
    pub const CUSHION: &'static str = "cushion";
    /// The prefix of the balls' materials: `ball.0`, `ball.1`, …
    pub const BALL_PREFIX: &'static str = "ball.";

    /// The standard room, `scenes/billiard_room.ray` as built into the binary (parsed once).
    ///
    /// # Panics
    /// Never for a released binary: the unit tests load the same text.
    #[must_use]
    pub fn standard() -> &'static Self {
        static STANDARD: std::sync::OnceLock<Room> = std::sync::OnceLock::new();
        STANDARD.get_or_init(|| {
            Self::from_text(STANDARD_ROOM_TEXT, Path::new(STANDARD_ROOM_NAME)).expect("the standard billiard room is a valid room")
        })
    }

    /// Reads a room file.
    ///
    /// # Errors
    /// The parser's located errors, and `file:line:col` errors for a file that breaks the
    /// rules of this module's documentation.
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        Self::from_description(format::parse_file(path)?)
    }

    /// Parses a room from text; `path` names it in errors.
    ///
    /// # Errors
    /// As [`Room::load`].
    pub fn from_text(text: &str, path: &Path) -> Result<Self, SceneError> {
        Self::from_description(format::parse_str(text, path)?)
    }

    /// The room of a parsed scene.
    ///
    /// # Errors
    /// As [`Room::load`], located at the offending element.
    pub fn from_description(description: SceneDescription) -> Result<Self, SceneError> {
        let source = &description.source;
        let at = |offset: usize, message: String| source.error(offset, message);
        let root = description.render.offset;

        // The balls' materials: ball.0 .. ball.(n-1).
        let mut ball_count = 0;
        for m in &description.materials {
            let Some(number) = m.name.strip_prefix(Self::BALL_PREFIX) else { continue };
            let expected = ball_count.to_string();
            if number != expected {
                return Err(at(m.offset, format!("ball material \"{}\": expected \"{}{expected}\" (the balls' materials are numbered from 0, in order, without gaps)", m.name, Self::BALL_PREFIX)));
            }
            if ball_count == super::MAX_BALLS {
                return Err(at(m.offset, format!("ball material \"{}\": a room has at most {} balls", m.name, super::MAX_BALLS)));
            }
            ball_count += 1;
        }
        let mut balls: Vec<BallDefinition> =
            (0..ball_count).map(|i| BallDefinition { material: format!("{}{i}", Self::BALL_PREFIX), start: None }).collect();

        let static_placement = |o: &ObjectDescription, what: &str| match &o.placement {
            Placement::Static(t) => Ok(*t),
            Placement::Moving(m) => Err(at(m.offset, format!("a {what} of the billiard room cannot move (no <Motion>)"))),
        };

        // The felt.
        let mut felt_height: Option<f32> = None;
        let mut min = Vec2::splat(f32::INFINITY);
        let mut max = Vec2::splat(f32::NEG_INFINITY);
        for o in description.objects.iter().filter(|o| o.material == Self::FELT) {
            let ShapeDescription::Triangle(vertices) = &o.shape else {
                return Err(at(o.offset, format!("the felt (material \"{}\") is made of triangles only", Self::FELT)));
            };
            static_placement(o, "felt triangle")?;
            for v in vertices {
                let p = v.position;
                if *felt_height.get_or_insert(p.y) != p.y {
                    return Err(at(
                        o.offset,
                        format!(
                            "the felt is not level: a vertex at y = {} where the felt's first vertex is at y = {}",
                            p.y,
                            felt_height.unwrap_or(p.y)
                        ),
                    ));
                }
                min = min.min(Vec2::new(p.x, p.z));
                max = max.max(Vec2::new(p.x, p.z));
            }
        }
        let Some(felt_height) = felt_height else {
            return Err(at(root, format!("a billiard room needs a felt: triangles of material \"{}\"", Self::FELT)));
        };
        if !(min.x < max.x && min.y < max.y) {
            return Err(at(root, "the felt covers no area".to_owned()));
        }

        // The cushions.
        let mut cushions: Vec<[Vec3; 3]> = Vec::new();
        for o in description.objects.iter().filter(|o| o.material == Self::CUSHION) {
            let ShapeDescription::Triangle(vertices) = &o.shape else {
                return Err(at(o.offset, format!("a cushion (material \"{}\") is made of triangles only", Self::CUSHION)));
            };
            static_placement(o, "cushion triangle")?;
            cushions.push(vertices.map(|v| v.position));
        }
        if cushions.is_empty() {
            return Err(at(root, format!("a billiard room needs cushions: triangles of material \"{}\"", Self::CUSHION)));
        }

        // The ball spheres.
        let mut radius: Option<f32> = None;
        let mut placed: Vec<(usize, Vec3, usize)> = Vec::new();
        for o in &description.objects {
            let Some(number) = o.material.strip_prefix(Self::BALL_PREFIX) else { continue };
            let ShapeDescription::Sphere { radius: r } = o.shape else {
                return Err(at(o.offset, format!("a ball (material \"{}\") must be a <Sphere>", o.material)));
            };
            let ball: usize = number.parse().expect("ball materials were checked above");
            let transform = static_placement(o, "ball")?;
            if *radius.get_or_insert(r) != r {
                return Err(at(
                    o.offset,
                    format!(
                        "ball {ball} has radius {r}, but the first ball has radius {}: all balls are the same size",
                        radius.unwrap_or(r)
                    ),
                ));
            }
            if r <= 0.0 {
                return Err(at(o.offset, format!("ball {ball} has radius {r}: expected a radius > 0")));
            }
            if balls[ball].start.is_some() {
                return Err(at(o.offset, format!("ball {ball} has a second sphere (each ball is at most one)")));
            }
            let centre = transform.translation;
            balls[ball].start = Some(Vec2::new(centre.x, centre.z));
            placed.push((ball, centre, o.offset));
        }
        let Some(ball_radius) = radius else {
            return Err(at(root, format!("a billiard room needs at least one ball: a <Sphere> of material \"{}0\"", Self::BALL_PREFIX)));
        };
        let table = Table { felt_height, playing_area_min: min, playing_area_max: max, ball_radius, cushions };
        for &(ball, centre, offset) in &placed {
            let resting = felt_height + ball_radius;
            if (centre.y - resting).abs() > 1e-3 * ball_radius.max(1.0) {
                return Err(at(
                    offset,
                    format!(
                        "ball {ball} is not on the felt: its centre is at y = {}, expected the felt's height + the radius = {resting}",
                        centre.y
                    ),
                ));
            }
            if !table.holds(Vec2::new(centre.x, centre.z)) {
                return Err(at(offset, format!("ball {ball} at x = {}, z = {} is not wholly inside the playing area", centre.x, centre.z)));
            }
        }
        for (i, &(a, pa, _)) in placed.iter().enumerate() {
            for &(b, pb, offset) in &placed[i + 1..] {
                if pa.distance(pb) < 2.0 * ball_radius {
                    return Err(at(offset, format!("ball {b} overlaps ball {a}")));
                }
            }
        }
        Ok(Self { description, table, balls })
    }

    /// The name of the room's file, as its errors show it.
    #[must_use]
    pub fn file(&self) -> &Path {
        self.description.source.file()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_standard_room_has_a_200_by_100_table_cushions_and_four_visible_balls_of_sixteen() {
        let room = Room::standard();
        let t = &room.table;
        assert_eq!((t.playing_area_min, t.playing_area_max), (Vec2::new(-100.0, -50.0), Vec2::new(100.0, 50.0)));
        assert_eq!(t.felt_height, 78.0);
        assert_eq!(t.ball_radius, 2.9);
        assert_eq!(t.cushions.len(), 2 * (5 + 5 + 3 + 3), "two boxes of 5 faces, two of 3");
        assert_eq!(room.balls.len(), 16);
        let visible: Vec<usize> = (0..16).filter(|&i| room.balls[i].start.is_some()).collect();
        assert_eq!(visible, [0, 1, 2, 3]);
    }
}
