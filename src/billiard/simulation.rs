//! The physics of the game (rapier3d): balls as spheres on the felt, cushions as a static
//! triangle mesh, a fixed time step, and the rolling resistance rapier does not model.
//!
//! The model, in scene units (cm, s):
//! - the felt is a static box whose top is the felt's plane; gravity is 981 cm/s² down;
//! - a ball is a sphere of the room's radius, 170 g, with continuous collision detection;
//!   restitution [`Simulation::BALL_RESTITUTION`] between balls,
//!   [`Simulation::CUSHION_RESTITUTION`] off a cushion, none on the felt;
//! - sliding friction (Coulomb, rapier's contacts): [`Simulation::FELT_FRICTION`] on the felt
//!   (a struck ball slides, then rolls), [`Simulation::BALL_FRICTION`] between balls,
//!   [`Simulation::CUSHION_FRICTION`] on the cushions;
//! - rolling resistance, applied after every step to each ball on the felt: its horizontal
//!   speed drops by [`Simulation::ROLLING_RESISTANCE`] · g · dt, its rolling spin by the
//!   same over the radius (so a rolling ball keeps rolling), and its spin about the vertical
//!   by [`Simulation::SPIN_DECELERATION`] · dt; a ball slower than one step's loss stops;
//! - a fixed step of [`Simulation::STEP`] (1 ms): at the strongest strike
//!   ([`Simulation::MAX_SPEED`]) a ball moves 1 cm per step, a third of its radius, and CCD
//!   catches the rest, so no ball passes through a cushion or another ball.

use glam::{Quat, Vec2, Vec3};
use rapier3d::prelude::{CoefficientCombineRule, ColliderBuilder, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle, Vector as RapierVector};

use super::history::History;
use super::layout::{Layout, LayoutError};
use super::room::{Room, Table};

/// One ball at one moment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallState {
    /// The ball's centre.
    pub position: Vec3,
    /// Its rotation from the orientation it had in the layout (the identity there).
    pub rotation: Quat,
    /// Whether it is on the table; a hidden ball keeps its layout position and does not take
    /// part in the game.
    pub visible: bool,
}

impl BallState {
    /// The state a fraction `s` of the way from `self` to `later`: position linearly, rotation
    /// spherically (as the RAY format interpolates motion keys); `self`'s visibility.
    #[must_use]
    pub fn interpolate(&self, later: &Self, s: f32) -> Self {
        Self {
            position: self.position.lerp(later.position, s),
            rotation: self.rotation.slerp(later.rotation, s).normalize(),
            visible: self.visible,
        }
    }
}

/// A strike of the cue.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Strike {
    /// The ball struck (a visible one).
    pub ball: usize,
    /// Where it goes: only the horizontal part (x, z) counts, so the view's direction can be
    /// passed as it is; it must not be vertical.
    pub direction: Vec3,
    /// From 0 (a touch: the ball stays) to 1 ([`Simulation::MAX_SPEED`]); the ball's speed
    /// is `power · MAX_SPEED`, a centre strike (no spin: the ball slides, then rolls).
    pub power: f32,
}

/// Why a strike cannot be played.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StrikeError {
    #[error("there is no ball {ball} (the balls are 0 to {last})")]
    NoSuchBall { ball: usize, last: usize },
    #[error("ball {ball} is not on the table")]
    HiddenBall { ball: usize },
    #[error("power {power}: expected a number from 0 to 1")]
    Power { power: f32 },
    #[error("the direction has no horizontal part (expected a direction along the table)")]
    Direction,
}

/// A game in progress: the physics world of a room with a layout, its clock, and the
/// [`History`] since the last strike (or since the start).
pub struct Simulation {
    world: PhysicsWorld,
    table: Table,
    /// The rapier body of each ball, `None` for a hidden one.
    bodies: Vec<Option<RigidBodyHandle>>,
    /// The balls now.
    balls: Vec<BallState>,
    /// Steps done since the start.
    steps: u64,
    history: History,
}

impl Simulation {
    /// The fixed time step, seconds.
    pub const STEP: f64 = 0.001;
    /// A ball's speed at power 1, cm/s (a strong break).
    pub const MAX_SPEED: f32 = 1000.0;
    /// Gravity, cm/s².
    pub const GRAVITY: f32 = 981.0;
    /// A ball's mass, kg (it matters only relative to the others, which weigh the same).
    pub const BALL_MASS: f32 = 0.17;
    pub const BALL_RESTITUTION: f32 = 0.95;
    pub const CUSHION_RESTITUTION: f32 = 0.8;
    pub const FELT_FRICTION: f32 = 0.2;
    pub const BALL_FRICTION: f32 = 0.05;
    pub const CUSHION_FRICTION: f32 = 0.15;
    /// The coefficient of rolling resistance: a rolling ball slows by this × g.
    pub const ROLLING_RESISTANCE: f32 = 0.015;
    /// How fast a ball's spin about the vertical dies away on the felt, rad/s².
    pub const SPIN_DECELERATION: f32 = 10.0;
    /// Below these speeds (cm/s, rad/s) a ball counts as resting.
    pub const REST_SPEED: f32 = 0.05;
    pub const REST_SPIN: f32 = 0.05;

    /// A game of `room` with its balls where `layout` puts them, at time 0, all at rest.
    ///
    /// # Errors
    /// When the layout does not fit the room ([`Layout::check`]).
    pub fn new(room: &Room, layout: &Layout) -> Result<Self, LayoutError> {
        layout.check(room)?;
        let table = room.table.clone();
        let mut world = PhysicsWorld::new();
        world.gravity = RapierVector::new(0.0, -Self::GRAVITY, 0.0);
        world.integration_parameters.dt = Self::STEP as f32;
        // Tolerances are scaled by the length unit: 1 m is 100 scene units.
        world.integration_parameters.length_unit = 100.0;

        // The felt: a box under the playing area (and well beyond it), top at the felt.
        let centre = (table.playing_area_min + table.playing_area_max) * 0.5;
        let half = (table.playing_area_max - table.playing_area_min) * 0.5 + Vec2::splat(100.0);
        let felt = ColliderBuilder::cuboid(half.x, 10.0, half.y)
            .translation(RapierVector::new(centre.x, table.felt_height - 10.0, centre.y))
            .restitution(0.0)
            .restitution_combine_rule(CoefficientCombineRule::Min)
            .friction(Self::FELT_FRICTION)
            .friction_combine_rule(CoefficientCombineRule::Max);
        world.colliders.insert(felt);

        // The cushions: one triangle mesh.
        let vertices: Vec<RapierVector> = table.cushions.iter().flatten().map(|p| RapierVector::new(p.x, p.y, p.z)).collect();
        let indices: Vec<[u32; 3]> = (0..table.cushions.len() as u32).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect();
        let cushions = ColliderBuilder::trimesh(vertices, indices)
            .expect("the room's cushion triangles are finite and non-degenerate (the parser dropped zero-area ones)")
            .restitution(Self::CUSHION_RESTITUTION)
            .restitution_combine_rule(CoefficientCombineRule::Min)
            .friction(Self::CUSHION_FRICTION)
            .friction_combine_rule(CoefficientCombineRule::Max);
        world.colliders.insert(cushions);

        let mut bodies = Vec::with_capacity(layout.balls.len());
        let mut balls = Vec::with_capacity(layout.balls.len());
        for placement in &layout.balls {
            let position = table.ball_centre(placement.position);
            balls.push(BallState { position, rotation: Quat::IDENTITY, visible: placement.visible });
            if !placement.visible {
                bodies.push(None);
                continue;
            }
            let body = RigidBodyBuilder::dynamic().translation(RapierVector::new(position.x, position.y, position.z)).ccd_enabled(true);
            let collider = ColliderBuilder::ball(table.ball_radius)
                .mass(Self::BALL_MASS)
                .restitution(Self::BALL_RESTITUTION)
                .friction(Self::BALL_FRICTION);
            let (handle, _) = world.insert(body, collider);
            bodies.push(Some(handle));
        }
        let history = History::new(Self::STEP, 0, &balls);
        Ok(Self { world, table, bodies, balls, steps: 0, history })
    }

    /// Strikes a ball now: sets its velocity to `power · MAX_SPEED` along the strike's
    /// horizontal direction (and its spin to none), and starts a new [`History`] at this
    /// moment (its first frame is the balls now, before they move).
    ///
    /// # Errors
    /// An unknown or hidden ball, a power outside [0, 1] (or NaN), a direction without a
    /// finite, non-zero horizontal part. The game is then unchanged.
    pub fn strike(&mut self, strike: Strike) -> Result<(), StrikeError> {
        let Some(body) = self.bodies.get(strike.ball) else {
            return Err(StrikeError::NoSuchBall { ball: strike.ball, last: self.bodies.len().saturating_sub(1) });
        };
        let Some(handle) = *body else {
            return Err(StrikeError::HiddenBall { ball: strike.ball });
        };
        if !(0.0..=1.0).contains(&strike.power) {
            return Err(StrikeError::Power { power: strike.power });
        }
        let horizontal = Vec2::new(strike.direction.x, strike.direction.z);
        let direction = horizontal.normalize_or_zero();
        if !horizontal.is_finite() || direction == Vec2::ZERO {
            return Err(StrikeError::Direction);
        }
        let velocity = direction * (strike.power * Self::MAX_SPEED);
        let body = &mut self.world.bodies[handle];
        body.set_linvel(RapierVector::new(velocity.x, 0.0, velocity.y), true);
        body.set_angvel(RapierVector::ZERO, true);
        self.history = History::new(Self::STEP, self.steps, &self.balls);
        Ok(())
    }

    /// Advances the game by one [`Simulation::STEP`] and records the new state in the
    /// history.
    pub fn step(&mut self) {
        self.world.step();
        self.apply_rolling_resistance();
        self.steps += 1;
        for (state, body) in self.balls.iter_mut().zip(&self.bodies) {
            if let Some(handle) = body {
                let b = &self.world.bodies[*handle];
                let (t, r) = (b.translation(), b.rotation());
                state.position = Vec3::new(t.x, t.y, t.z);
                state.rotation = Quat::from_xyzw(r.x, r.y, r.z, r.w);
            }
        }
        self.history.push(&self.balls);
    }

    /// Steps until [`Simulation::time`] is at least `time` (seconds); nothing when it already
    /// is.
    pub fn advance_to(&mut self, time: f64) {
        while self.time() < time {
            self.step();
        }
    }

    /// Steps until every ball rests ([`Simulation::at_rest`]) or `limit` seconds of game time
    /// have passed; returns whether they rest.
    pub fn run_until_rest(&mut self, limit: f64) -> bool {
        let end = self.time() + limit;
        while !self.at_rest() {
            if self.time() >= end {
                return false;
            }
            self.step();
        }
        true
    }

    /// The game's time: steps since the start × [`Simulation::STEP`], seconds.
    #[must_use]
    pub fn time(&self) -> f64 {
        self.steps as f64 * Self::STEP
    }

    /// The steps done since the start.
    #[must_use]
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The balls now, by number (hidden ones included, `visible` false).
    #[must_use]
    pub fn balls(&self) -> &[BallState] {
        &self.balls
    }

    /// A ball's velocity now, cm/s (zero for a hidden ball or a number out of range).
    #[must_use]
    pub fn velocity(&self, ball: usize) -> Vec3 {
        match self.bodies.get(ball).copied().flatten() {
            Some(handle) => {
                let v = self.world.bodies[handle].linvel();
                Vec3::new(v.x, v.y, v.z)
            }
            None => Vec3::ZERO,
        }
    }

    /// A ball's angular velocity now, rad/s (zero for a hidden ball).
    #[must_use]
    pub fn spin(&self, ball: usize) -> Vec3 {
        match self.bodies.get(ball).copied().flatten() {
            Some(handle) => {
                let w = self.world.bodies[handle].angvel();
                Vec3::new(w.x, w.y, w.z)
            }
            None => Vec3::ZERO,
        }
    }

    /// Whether every visible ball rests: slower than [`Simulation::REST_SPEED`] and
    /// [`Simulation::REST_SPIN`] (or put to sleep by rapier).
    #[must_use]
    pub fn at_rest(&self) -> bool {
        self.bodies.iter().flatten().all(|&handle| {
            let b = &self.world.bodies[handle];
            b.is_sleeping() || (b.linvel().length() < Self::REST_SPEED && b.angvel().length() < Self::REST_SPIN)
        })
    }

    /// The states since the last strike (or since the start, before the first).
    #[must_use]
    pub fn history(&self) -> &History {
        &self.history
    }

    /// The table the game is played on.
    #[must_use]
    pub fn table(&self) -> &Table {
        &self.table
    }

    /// Rolling resistance and the decay of spin about the vertical, for each ball on the felt
    /// (see the module's documentation).
    fn apply_rolling_resistance(&mut self) {
        let dt = Self::STEP as f32;
        let loss = Self::ROLLING_RESISTANCE * Self::GRAVITY * dt;
        let spin_loss = Self::SPIN_DECELERATION * dt;
        let resting_height = self.table.felt_height + self.table.ball_radius;
        let radius = self.table.ball_radius;
        for handle in self.bodies.iter().flatten() {
            let body = &mut self.world.bodies[*handle];
            if body.is_sleeping() || body.translation().y > resting_height + 0.01 * radius {
                continue;
            }
            let v = body.linvel();
            let w = body.angvel();
            let horizontal = Vec2::new(v.x, v.z);
            let speed = horizontal.length();
            let (new_v, dw) = if speed <= loss {
                (Vec2::ZERO, None)
            } else {
                let dv = horizontal * (loss / speed);
                // The change of rolling spin that matches a change of speed dv: (ŷ × dv) / R.
                (horizontal - dv, Some(Vec2::new(dv.y, -dv.x) / radius))
            };
            let (wx, wz) = match dw {
                Some(d) => (w.x - d.x, w.z - d.y),
                None => (0.0, 0.0),
            };
            let wy = if w.y.abs() <= spin_loss { 0.0 } else { w.y - spin_loss * w.y.signum() };
            body.set_linvel(RapierVector::new(new_v.x, v.y, new_v.y), false);
            body.set_angvel(RapierVector::new(wx, wy, wz), false);
        }
    }
}
