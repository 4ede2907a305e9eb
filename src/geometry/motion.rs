//! Rigid motion over time: keys evenly spaced from `start` to `end`, translation
//! interpolated linearly and rotation by slerp; before `start` and after `end` the first /
//! last key holds.

use glam::Vec3;

use crate::math::{Aabb, RigidTransform};

/// A rigid motion: `world_from_object` as a function of time (ms).
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    pub start: f32,
    pub end: f32,
    /// At least one key.
    pub keys: Vec<RigidTransform>,
}

impl Motion {
    /// The placement at `time`.
    #[must_use]
    #[inline]
    pub fn at(&self, time: f32) -> RigidTransform {
        let n = self.keys.len();
        if n == 1 || !(time > self.start && self.end > self.start) {
            return self.keys[0];
        }
        if time >= self.end {
            return self.keys[n - 1];
        }
        let s = (time - self.start) / (self.end - self.start) * (n - 1) as f32;
        let i = (s as usize).min(n - 2);
        self.keys[i].interpolate(&self.keys[i + 1], s - i as f32)
    }

    /// Whether the motion changes anything between `t0` and `t1` (false for one key or for
    /// identical keys).
    #[must_use]
    pub fn moves(&self) -> bool {
        self.keys.windows(2).any(|w| w[0] != w[1])
    }

    /// A box containing a body that lies inside the sphere (`center`, `radius`) of object space
    /// at every time in [`t0`, `t1`]: the sphere's centre is followed over small time steps and
    /// each step's box is widened by the largest deviation of the rotation's arc from its chord.
    #[must_use]
    pub fn bounds(&self, center: Vec3, radius: f32, t0: f32, t1: f32) -> Aabb {
        const STEPS_PER_KEY: usize = 32;
        let (t0, t1) = (t0.min(t1), t0.max(t1));
        let steps = STEPS_PER_KEY * self.keys.len().max(2);
        // Sample times: even steps plus every key instant inside the interval, so that two
        // consecutive samples always lie in one segment (lerp + slerp, no bend between them).
        let mut times: Vec<f32> = (0..=steps).map(|k| t0 + (t1 - t0) * k as f32 / steps as f32).collect();
        if self.keys.len() > 1 {
            let n = (self.keys.len() - 1) as f32;
            times.extend((0..self.keys.len()).map(|i| self.start + (self.end - self.start) * i as f32 / n).filter(|&t| t > t0 && t < t1));
        }
        times.sort_by(f32::total_cmp);
        let mut bounds = Aabb::EMPTY;
        let mut previous = self.at(times[0]);
        for &t in &times {
            let placement = self.at(t);
            let angle = previous.rotation.angle_between(placement.rotation);
            // Arc of radius |c| over `angle`: its sagitta bounds the distance to the chord.
            let sagitta = center.length() * (1.0 - (0.5 * angle).cos()) + 1e-5 * (1.0 + center.length());
            let a = previous.transform_point(center);
            let b = placement.transform_point(center);
            let grow = Vec3::splat(radius * (1.0 + 1e-6) + sagitta);
            bounds = bounds.union(Aabb::new(a.min(b) - grow, a.max(b) + grow));
            previous = placement;
        }
        bounds
    }
}
