//! Light sources.

use glam::Vec3;

/// A light source. Lights do not fall off with distance (algorithms.md §1).
#[derive(Clone, Copy, Debug)]
pub enum Light {
    /// A point light at `position`.
    Point { position: Vec3, color: Vec3 },
}

impl Light {
    #[must_use]
    pub fn color(&self) -> Vec3 {
        match self {
            Light::Point { color, .. } => *color,
        }
    }

    #[must_use]
    pub fn position(&self) -> Vec3 {
        match self {
            Light::Point { position, .. } => *position,
        }
    }
}
