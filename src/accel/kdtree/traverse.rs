//! Ray traversal: iterative, front to back, with a fixed-size explicit stack (algorithms.md
//! §5), made conservative so that no cell the ray passes through is skipped by rounding.
//!
//! * Every parametric distance computed from a plane is widened by a relative
//!   `WIDEN` (far more than its rounding error), so the intervals of the visited cells
//!   cover the exact ones; a ray near a plane visits both sides.
//! * Direction components of ±0 (or so small that `1/d` is infinite) never enter a
//!   product with an infinity: the ray is parallel to the plane and its origin decides the
//!   side; a ray lying in the plane visits both children.
//! * A hit does not end the search by itself: a stacked cell is skipped only when it begins
//!   (by its widened bound) after the best hit so far, so a hit found outside its leaf's
//!   interval cannot hide a closer one.
//! * Equal-`t` hits are resolved to the smallest `PrimitiveId`, as the list backend does,
//!   by letting a test accept `t` equal to the best one (`t_max` is set just above it).

use arrayvec::ArrayVec;
use glam::Vec3;

use super::{block_layout, leaf_triangles, KdTree, MovingRayCache, Node, MAX_DEPTH, STORED_BLOCKS_FROM};
use crate::geometry::triangle::{self, WatertightRay, BLOCK_LANES};
use crate::geometry::Hit;
use crate::math::Ray;

/// Relative widening of every computed plane distance.
const WIDEN: f32 = 1.0e-6;
const LOW: f32 = 1.0 - WIDEN;
const HIGH: f32 = 1.0 + WIDEN;

/// What [`KdTree::block_leaf`] did.
enum BlockLeaf {
    /// The leaf has no blocks.
    None,
    /// Its first `triangles` references were tested: the best hit and `t_max` after them.
    Tested { triangles: usize, best: Option<Hit>, t_max: f32 },
    /// With `ANY`: a hit.
    Hit(Hit),
}

#[derive(Clone, Copy)]
struct Entry {
    node: u32,
    t_near: f32,
    t_far: f32,
}

/// `x·(1 − WIDEN)` and `x·(1 + WIDEN)`, the smaller first; `(±∞, ±∞)` for `±∞`, NaN for
/// NaN.
#[inline]
pub(super) fn widen(x: f32) -> (f32, f32) {
    // Both products ordered by comparisons, not a branch on the sign of `x` (unpredictable
    // for rays that start among the planes): cheaper, and vectorised in the packet walk.
    let (a, b) = (x * LOW, x * HIGH);
    (if a < b { a } else { b }, if a < b { b } else { a })
}

pub(super) use crate::math::next_up;

impl KdTree {
    /// The conservative parametric interval of `ray` in the root box, within
    /// (`t_min`, `t_max`).
    #[inline]
    pub(super) fn clip_root(&self, ray: &Ray, inverse: Vec3) -> Option<(f32, f32)> {
        let mut t0 = ray.t_min;
        let mut t1 = ray.t_max;
        for axis in 0..3 {
            let o = ray.origin[axis];
            let (lo, hi) = (self.bounds.min[axis], self.bounds.max[axis]);
            if !inverse[axis].is_finite() {
                if o < lo || o > hi {
                    return None;
                }
                continue;
            }
            let a = (lo - o) * inverse[axis];
            let b = (hi - o) * inverse[axis];
            let (near, far) = if a <= b { (a, b) } else { (b, a) };
            let near = widen(near).0;
            let far = widen(far).1;
            if near > t0 {
                t0 = near;
            }
            if far < t1 {
                t1 = far;
            }
        }
        (t0 <= t1).then_some((t0, t1))
    }

    /// Front-to-back search. `test_triangle(slot, ray)` is the exact triangle test; with
    /// `blocks` (the watertight test's ray), leaves that have blocks test them with
    /// [`triangle::intersect_watertight_block`] instead. With `ANY` the first hit found is
    /// returned.
    #[inline]
    pub(super) fn search<const ANY: bool>(
        &self,
        ray: &Ray,
        blocks: Option<&WatertightRay>,
        test_triangle: impl Fn(usize, &Ray) -> Option<(f32, f32, f32)>,
    ) -> Option<Hit> {
        if self.nodes.is_empty() || !(ray.t_min < ray.t_max) {
            return None;
        }
        let inverse = Vec3::ONE / ray.direction;
        if inverse.is_finite() {
            self.search_from::<ANY, false>(ray, inverse, blocks, test_triangle)
        } else {
            self.search_from::<ANY, true>(ray, inverse, blocks, test_triangle)
        }
    }

    /// [`Self::search`] for a non-empty tree and interval, given `1 / ray.direction`. With
    /// `PARALLEL` false every component of `inverse` must be finite (the ray is parallel to
    /// no plane), so the per-node test for it is left out.
    #[inline(always)]
    fn search_from<const ANY: bool, const PARALLEL: bool>(
        &self,
        ray: &Ray,
        inverse: Vec3,
        blocks: Option<&WatertightRay>,
        test_triangle: impl Fn(usize, &Ray) -> Option<(f32, f32, f32)>,
    ) -> Option<Hit> {
        let (mut t_near, mut t_far) = self.clip_root(ray, inverse)?;
        // Indexed by the node's axis (0, 1, 2; 3 is never read): loads instead of a branch on
        // the axis, which varies from node to node and is poorly predicted.
        let origin = [ray.origin.x, ray.origin.y, ray.origin.z, 0.0];
        let inverse4 = [inverse.x, inverse.y, inverse.z, 0.0];
        let positive = [ray.direction.x > 0.0, ray.direction.y > 0.0, ray.direction.z > 0.0, false];
        let mut local = *ray;
        let mut best: Option<Hit> = None;
        let mut moving_cache = MovingRayCache::EMPTY;
        // At most one entry per level is pending: the capacity is never exceeded.
        let mut stack: ArrayVec<Entry, { MAX_DEPTH + 4 }> = ArrayVec::new();
        let mut index = 0usize;
        loop {
            let node = self.nodes[index];
            if !node.is_leaf() {
                let axis = node.axis() & 3;
                let split = node.split();
                let o = origin[axis];
                let below = index + 1;
                let above = node.right_child();
                let inv = inverse4[axis];
                if PARALLEL && !inv.is_finite() {
                    // Parallel to the plane.
                    if o < split {
                        index = below;
                    } else if o > split {
                        index = above;
                    } else {
                        stack.push(Entry { node: above as u32, t_near, t_far });
                        index = below;
                    }
                    continue;
                }
                let (near, far) = if positive[axis] { (below, above) } else { (above, below) };
                let (lo, hi) = widen((split - o) * inv);
                if lo > t_far {
                    index = near;
                } else if hi < t_near {
                    index = far;
                } else {
                    // As `max` and `min`: a NaN bound fails the comparison and keeps the
                    // cell's own.
                    stack.push(Entry { node: far as u32, t_near: if lo > t_near { lo } else { t_near }, t_far });
                    index = near;
                    if hi < t_far {
                        t_far = hi;
                    }
                }
                continue;
            }
            if let Some(hit) = self.test_leaf::<ANY>(node, ray, blocks, &test_triangle, &mut local, &mut best, &mut moving_cache) {
                return Some(hit);
            }
            // Next cell: the nearest stacked one that begins before the best hit.
            let limit = best.map_or(f32::INFINITY, |b| widen(b.t).1);
            loop {
                let Some(e) = stack.pop() else {
                    return best;
                };
                if e.t_near <= limit {
                    index = e.node as usize;
                    t_near = e.t_near;
                    t_far = e.t_far;
                    break;
                }
            }
        }
    }

    /// Tests the primitives of leaf `node` for `ray` (the search's state: `local`, whose
    /// `t_max` is just above the best hit so far, `best` and the moving-object cache), as
    /// [`Self::search`] does: blocks first when it has them, then one at a time. With `ANY`
    /// returns the first hit found; otherwise `None`, `best` and `local.t_max` updated.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn test_leaf<const ANY: bool>(
        &self,
        node: Node,
        ray: &Ray,
        blocks: Option<&WatertightRay>,
        test_triangle: &impl Fn(usize, &Ray) -> Option<(f32, f32, f32)>,
        local: &mut Ray,
        best: &mut Option<Hit>,
        moving_cache: &mut MovingRayCache,
    ) -> Option<Hit> {
        let offset = node.primitive_offset();
        let mut scalar = &self.references[offset..offset + node.primitive_count()];
        if let Some(k) = blocks.filter(|_| scalar.len() >= self.options.block_leaves_from) {
            match self.block_leaf::<ANY>(offset, scalar.len(), ray, k, local.t_max, *best) {
                BlockLeaf::None => {}
                BlockLeaf::Tested { triangles, best: b, t_max } => {
                    scalar = &scalar[triangles..];
                    *best = b;
                    local.t_max = t_max;
                }
                BlockLeaf::Hit(hit) => return Some(hit),
            }
        }
        let triangle_count = self.triangle_ids.len();
        for &reference in scalar {
            let slot = reference as usize;
            // The id only for a hit: a triangle's takes a lookup.
            let found = if slot < triangle_count {
                test_triangle(slot, local).map(|hit| (hit, self.triangle_ids.get(slot)))
            } else {
                let (hit, primitive) = self.intersect_other(slot, local, moving_cache);
                hit.map(|hit| (hit, primitive))
            };
            if let Some(((t, u, v), primitive)) = found {
                if ANY {
                    return Some(Hit { t, primitive, u, v });
                }
                if best.is_none_or(|b| t < b.t || (t == b.t && primitive < b.primitive)) {
                    *best = Some(Hit { t, primitive, u, v });
                    local.t_max = next_up(t).min(ray.t_max);
                }
            }
        }
        None
    }

    /// The index of the first stored block of the leaf whose references start at `offset`, if
    /// it has stored blocks: a binary search of the few leaves that have them.
    fn first_stored_block(&self, offset: usize) -> Option<usize> {
        let index = self.stored_leaves.partition_point(|&(o, _)| (o as usize) < offset);
        self.stored_leaves.get(index).filter(|&&(o, _)| o as usize == offset).map(|&(_, first)| first as usize)
    }

    /// Tests the triangles of the leaf of `count` references at reference `offset` in
    /// blocks, if it has [`KdTreeOptions::block_leaves_from`] or more (they come first in such
    /// a leaf), from the search state `t_max`, `best`, updating them as the
    /// one-at-a-time loop does. Out of line and `#[cold]`, so that the traversal loop is laid
    /// out as without blocks (a block leaf's tests dwarf the call).
    ///
    /// [`KdTreeOptions::block_leaves_from`]: super::KdTreeOptions::block_leaves_from
    #[cold]
    #[inline(never)]
    fn block_leaf<const ANY: bool>(
        &self,
        offset: usize,
        count: usize,
        ray: &Ray,
        k: &WatertightRay,
        t_max: f32,
        mut best: Option<Hit>,
    ) -> BlockLeaf {
        let references = &self.references[offset..offset + count];
        let triangles = leaf_triangles(references, self.triangle_ids.len() as u32);
        if triangles < self.options.block_leaves_from {
            return BlockLeaf::None;
        }
        let blocked = block_layout(triangles).1;
        let stored = if triangles >= STORED_BLOCKS_FROM { self.first_stored_block(offset) } else { None };
        let mut local = Ray { t_max, ..*ray };
        for (index, chunk) in references[..blocked].chunks(BLOCK_LANES).enumerate() {
            // Every lane was tested against the same `t_max`; a lane beyond a closer hit of
            // the same block fails the comparison with `best`, so the result is that of
            // testing the lanes one by one.
            let hits = match stored {
                Some(first) => triangle::intersect_watertight_block(&local, k, &self.stored_blocks[first + index]),
                None => triangle::intersect_watertight_gathered(&local, k, &self.corners, chunk),
            };
            let mut mask = hits.mask;
            while mask != 0 {
                let lane = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let (t, u, v) = (hits.t[lane], hits.u[lane], hits.v[lane]);
                let primitive = self.triangle_ids.get(chunk[lane.min(chunk.len() - 1)] as usize);
                if ANY {
                    return BlockLeaf::Hit(Hit { t, primitive, u, v });
                }
                if best.is_none_or(|b| t < b.t || (t == b.t && primitive < b.primitive)) {
                    best = Some(Hit { t, primitive, u, v });
                    local.t_max = next_up(t).min(ray.t_max);
                }
            }
        }
        BlockLeaf::Tested { triangles: blocked, best, t_max: local.t_max }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn widen_orders_the_two_products_as_choosing_by_sign_would() {
        let values = [0.0, -0.0, 1.0, -1.0, 1e-45, -1e-45, 3.0e38, -3.0e38, f32::INFINITY, f32::NEG_INFINITY, 0.1, -7.25e-3];
        for x in values {
            let expected = if x >= 0.0 { (x * LOW, x * HIGH) } else { (x * HIGH, x * LOW) };
            let (lo, hi) = widen(x);
            assert_eq!((lo.to_bits(), hi.to_bits()), (expected.0.to_bits(), expected.1.to_bits()), "{x}");
            assert!(lo <= x && x <= hi, "{x}");
        }
        let (lo, hi) = widen(f32::NAN);
        assert!(lo.is_nan() && hi.is_nan());
    }
}
