//! A recorded stretch of a game: the balls' states after every physics step, so that any
//! moment of it can be shown again ([`History::state_at`]).

use glam::Vec3;

use super::simulation::BallState;

/// The balls' states at consecutive physics steps: frame `k` is the state at time
/// `(first_step + k) · step` seconds. Every frame holds the same balls, in number order.
#[derive(Clone, Debug, PartialEq)]
pub struct History {
    step: f64,
    first_step: u64,
    balls: usize,
    /// Frames one after the other, `balls` states each.
    states: Vec<BallState>,
}

impl History {
    /// A history that starts with `frame`, the state at step number `first_step` (time
    /// `first_step · step` seconds).
    ///
    /// # Panics
    /// When `step` is not a finite number > 0 (a programming error: the simulation's step is
    /// a constant).
    #[must_use]
    pub fn new(step: f64, first_step: u64, frame: &[BallState]) -> Self {
        assert!(step.is_finite() && step > 0.0, "a history's step is a time > 0");
        Self { step, first_step, balls: frame.len(), states: frame.to_vec() }
    }

    /// Appends the state of the next step.
    ///
    /// # Panics
    /// When `frame` has another number of balls than the history's first.
    pub fn push(&mut self, frame: &[BallState]) {
        assert_eq!(frame.len(), self.balls, "every frame of a history holds the same balls");
        self.states.extend_from_slice(frame);
    }

    /// Appends `later`, which starts where this history ends (its first frame is at this
    /// history's last step, and is the same moment: it is not repeated) or one step after it.
    ///
    /// # Panics
    /// When `later` does not continue this history (another step, another number of balls, or
    /// a gap).
    pub fn append(&mut self, later: &History) {
        assert!(later.step == self.step && later.balls == self.balls, "appending a history of another simulation");
        let skip = match later.first_step.checked_sub(self.last_step()) {
            Some(0) => 1,
            Some(1) => 0,
            _ => panic!("appending a history that does not continue this one"),
        };
        self.states.extend_from_slice(&later.states[skip * self.balls..]);
    }

    /// The time of one step, seconds.
    #[must_use]
    pub fn step(&self) -> f64 {
        self.step
    }

    /// The number of frames (at least 1).
    #[must_use]
    pub fn len(&self) -> usize {
        self.states.len() / self.balls.max(1)
    }

    /// Always false: a history starts with one frame. (For clippy's `len` rule.)
    #[must_use]
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The step number of the first frame.
    #[must_use]
    pub fn first_step(&self) -> u64 {
        self.first_step
    }

    /// The step number of the last frame.
    #[must_use]
    pub fn last_step(&self) -> u64 {
        self.first_step + self.len() as u64 - 1
    }

    /// The time of the first frame, seconds.
    #[must_use]
    pub fn start_time(&self) -> f64 {
        self.first_step as f64 * self.step
    }

    /// The time of the last frame, seconds.
    #[must_use]
    pub fn end_time(&self) -> f64 {
        self.last_step() as f64 * self.step
    }

    /// Frame `index` (0: the first), the balls in number order.
    ///
    /// # Panics
    /// When `index` ≥ [`History::len`].
    #[must_use]
    pub fn frame(&self, index: usize) -> &[BallState] {
        &self.states[index * self.balls..(index + 1) * self.balls]
    }

    /// The balls at time `time` (seconds): between two frames the position is interpolated
    /// linearly and the rotation spherically (as the RAY format interpolates motion keys);
    /// before the first frame, the first; after the last, the last (the game then stands
    /// still: a history is recorded until the balls rest, or up to the present). Visibility
    /// is the earlier frame's. A NaN time gives the first frame.
    #[must_use]
    pub fn state_at(&self, time: f64) -> Vec<BallState> {
        let position = (time / self.step - self.first_step as f64).clamp(0.0, (self.len() - 1) as f64);
        let position = if position.is_nan() { 0.0 } else { position };
        let index = position.floor() as usize;
        let fraction = (position - index as f64) as f32;
        if index + 1 >= self.len() || fraction == 0.0 {
            return self.frame(index).to_vec();
        }
        self.frame(index).iter().zip(self.frame(index + 1)).map(|(a, b)| a.interpolate(b, fraction)).collect()
    }

    /// The largest distance any ball's centre moves between two frames from `from` to `to`
    /// seconds (clamped to the history), cm: 0 when nothing moves.
    #[must_use]
    pub fn largest_step_distance(&self, from: f64, to: f64) -> f32 {
        let index = |t: f64| ((t / self.step - self.first_step as f64).floor().clamp(0.0, (self.len() - 1) as f64)) as usize;
        let (a, b) = (index(from), (index(to) + 1).min(self.len() - 1));
        (a..b).flat_map(|k| self.frame(k).iter().zip(self.frame(k + 1)).map(|(p, q)| p.position.distance(q.position))).fold(0.0, f32::max)
    }

    /// Every ball's centre, frame by frame (a convenience for tests and plots).
    #[must_use]
    pub fn positions(&self, ball: usize) -> Vec<Vec3> {
        (0..self.len()).map(|k| self.frame(k)[ball].position).collect()
    }
}

#[cfg(test)]
mod tests {
    use glam::Quat;

    use super::*;

    fn ball(x: f32) -> BallState {
        BallState { position: Vec3::new(x, 0.0, 0.0), rotation: Quat::IDENTITY, visible: true }
    }

    #[test]
    fn state_at_interpolates_between_frames_and_clamps_outside() {
        let mut h = History::new(0.5, 2, &[ball(0.0)]);
        h.push(&[ball(4.0)]);
        h.push(&[ball(6.0)]);
        assert_eq!((h.start_time(), h.end_time(), h.len()), (1.0, 2.0, 3));
        assert_eq!(h.state_at(0.0)[0].position.x, 0.0);
        assert_eq!(h.state_at(1.25)[0].position.x, 2.0);
        assert_eq!(h.state_at(1.5)[0].position.x, 4.0);
        assert_eq!(h.state_at(1.75)[0].position.x, 5.0);
        assert_eq!(h.state_at(9.0)[0].position.x, 6.0);
        assert_eq!(h.state_at(f64::NAN)[0].position.x, 0.0);
    }

    #[test]
    fn append_drops_the_shared_moment() {
        let mut a = History::new(1.0, 0, &[ball(0.0)]);
        a.push(&[ball(1.0)]);
        let mut b = History::new(1.0, 1, &[ball(1.0)]);
        b.push(&[ball(3.0)]);
        a.append(&b);
        assert_eq!(a.positions(0).iter().map(|p| p.x).collect::<Vec<_>>(), [0.0, 1.0, 3.0]);
        let c = History::new(1.0, 3, &[ball(4.0)]);
        a.append(&c);
        assert_eq!(a.len(), 4);
    }
}
