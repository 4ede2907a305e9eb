use glam::Vec3;

/// A ray `origin + t · direction` restricted to `t` in the open interval (`t_min`, `t_max`),
/// sampled at the instant `time` (milliseconds, for moving objects).
///
/// The direction need not be normalised; every backend reports `t` in units of `direction`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: Vec3,
    pub direction: Vec3,
    pub t_min: f32,
    pub t_max: f32,
    pub time: f32,
}

impl Ray {
    /// An unbounded ray (`t` in (0, ∞)) at time 0.
    #[must_use]
    pub fn new(origin: Vec3, direction: Vec3) -> Self {
        Self { origin, direction, t_min: 0.0, t_max: f32::INFINITY, time: 0.0 }
    }

    /// The same ray with its far bound set to `t_max`.
    #[must_use]
    pub fn with_t_max(self, t_max: f32) -> Self {
        Self { t_max, ..self }
    }

    /// The same ray at another instant.
    #[must_use]
    pub fn at_time(self, time: f32) -> Self {
        Self { time, ..self }
    }

    /// The point at parameter `t`.
    #[must_use]
    #[inline]
    pub fn point_at(&self, t: f32) -> Vec3 {
        self.origin + t * self.direction
    }
}
