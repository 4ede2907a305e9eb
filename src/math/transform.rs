use glam::{Quat, Vec3};

/// A rotation followed by a translation: `p ↦ rotation · p + translation`. The RAY format
/// only has translations and rotations, so every placement is rigid; keeping the two parts
/// apart makes interpolation between motion keys exact (lerp + slerp).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidTransform {
    pub rotation: Quat,
    pub translation: Vec3,
}

impl Default for RigidTransform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl RigidTransform {
    pub const IDENTITY: Self = Self { rotation: Quat::IDENTITY, translation: Vec3::ZERO };

    #[must_use]
    pub fn translation(t: Vec3) -> Self {
        Self { rotation: Quat::IDENTITY, translation: t }
    }

    /// Rotation about the x, y or z axis (`axis` 0, 1, 2) by `degrees`, right-handed.
    #[must_use]
    pub fn rotation_about_axis(axis: usize, degrees: f32) -> Self {
        let radians = degrees.to_radians();
        let rotation = match axis {
            0 => Quat::from_rotation_x(radians),
            1 => Quat::from_rotation_y(radians),
            _ => Quat::from_rotation_z(radians),
        };
        Self { rotation, translation: Vec3::ZERO }
    }

    /// `self` applied after `first`: `(self ∘ first)(p) = self(first(p))`.
    #[must_use]
    pub fn after(&self, first: &Self) -> Self {
        Self { rotation: (self.rotation * first.rotation).normalize(), translation: self.rotation * first.translation + self.translation }
    }

    #[must_use]
    pub fn inverse(&self) -> Self {
        let rotation = self.rotation.conjugate();
        Self { rotation, translation: -(rotation * self.translation) }
    }

    #[must_use]
    #[inline]
    pub fn transform_point(&self, p: Vec3) -> Vec3 {
        self.rotation * p + self.translation
    }

    /// Rotates a direction or a normal (rigid transforms preserve both).
    #[must_use]
    #[inline]
    pub fn transform_vector(&self, v: Vec3) -> Vec3 {
        self.rotation * v
    }

    /// Interpolates between two placements: translation linearly, rotation by slerp.
    #[must_use]
    pub fn interpolate(&self, other: &Self, s: f32) -> Self {
        Self { rotation: self.rotation.slerp(other.rotation, s).normalize(), translation: self.translation.lerp(other.translation, s) }
    }
}
