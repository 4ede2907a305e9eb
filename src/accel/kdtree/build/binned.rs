//! The binned SAH: the plane search over equal bins per axis that large nodes use
//! ([`binned_plane`]), and the build that bins down to the leaves on one stack of references
//! ([`KdTreeOptions::binned_to_leaves`](crate::accel::kdtree::KdTreeOptions::binned_to_leaves)).

use glam::{Vec3A, Vec4};

use super::cost_model::{AxisCost, CostModel};
use super::{partition, Budget, Builder, Child, Plane, Reference};
use crate::accel::kdtree::node::Node;
use crate::math::Aabb;

/// The cheapest plane among the boundaries of `bins` equal bins per axis, or `None` when
/// none is cheaper than a leaf. A box counts on the left of a boundary when the bin of its
/// minimum is below it, on the right when the bin of its maximum is not: the counts are
/// exact for boxes that do not end in the boundary's neighbouring bins, close otherwise.
/// `counts` (`8 · bins + 6` zeros) is scratch. `price(n)` is
/// [`CostModel::leaf`] of `n` (a faster rule when the caller has one). A split costs
/// [`CostModel::split`], the same operations four boundaries at a time; equal costs go to
/// the lower axis, then the lower boundary.
pub(super) fn binned_plane(
    references: &[Reference],
    cell: &Aabb,
    model: &CostModel,
    bins: usize,
    counts: &mut [u32],
    price: impl Fn(u32) -> f32,
) -> Option<Plane> {
    let count = references.len();
    let (counts, prefix) = counts.split_at_mut(6 * bins);
    let (begins, ends) = counts.split_at_mut(3 * bins);
    let (begins_x, rest) = begins.split_at_mut(bins);
    let (begins_y, begins_z) = rest.split_at_mut(bins);
    let (ends_x, rest) = ends.split_at_mut(bins);
    let (ends_y, ends_z) = rest.split_at_mut(bins);
    let origin = Vec3A::from(cell.min);
    let scale = Vec3A::splat(bins as f32) / Vec3A::from(cell.extent()).max(Vec3A::splat(f32::MIN_POSITIVE));
    let last = Vec3A::splat((bins - 1) as f32);
    for r in references {
        let lo = bin_indices((Vec3A::from(r.bounds.min) - origin) * scale, last);
        let hi = bin_indices((Vec3A::from(r.bounds.max) - origin) * scale, last);
        begins_x[lo[0] as usize] += 1;
        begins_y[lo[1] as usize] += 1;
        begins_z[lo[2] as usize] += 1;
        ends_x[hi[0] as usize] += 1;
        ends_y[hi[1] as usize] += 1;
        ends_z[hi[2] as usize] += 1;
    }
    let (begins, ends) = counts.split_at(3 * bins);
    let linear = model.blocks_from == u32::MAX;
    let (traversal, intersection, bonus) = (Vec4::splat(model.traversal), Vec4::splat(model.intersection), Vec4::splat(model.empty_bonus));
    let mut best: Option<(f32, Plane)> = None;
    for (axis, cost) in AxisCost::all(cell).into_iter().enumerate() {
        let Some(cost) = cost else { continue };
        let (begins, ends) = (&begins[axis * bins..(axis + 1) * bins], &ends[axis * bins..(axis + 1) * bins]);
        let extent = cost.hi - cost.lo;
        let (lo, hi) = (Vec4::splat(cost.lo), Vec4::splat(cost.hi));
        let (mut lane_cost, mut lane_k) = (Vec4::INFINITY, Vec4::ZERO);
        // The counts on either side of boundary k = 1..bins, at k - 1 (then padding).
        let (lefts, rights) = prefix.split_at_mut(bins + 3);
        let (mut left, mut right) = (0u32, count as u32);
        for k in 1..bins {
            left += begins[k - 1];
            right -= ends[k - 1];
            lefts[k - 1] = left;
            rights[k - 1] = right;
        }
        // Boundaries k = first..first + 4 (those past the last bin are masked out).
        for first in (1..bins).step_by(4) {
            let nl: [u32; 4] = lefts[first - 1..first + 3].try_into().expect("four counts");
            let nr: [u32; 4] = rights[first - 1..first + 3].try_into().expect("four counts");
            let k = Vec4::splat(first as f32) + Vec4::new(0.0, 1.0, 2.0, 3.0);
            let position = lo + Vec4::splat(extent) * (k / Vec4::splat(bins as f32));
            let pl = (Vec4::splat(cost.cap) + (position - lo) * Vec4::splat(cost.ring)) * Vec4::splat(cost.scale);
            let pr = (Vec4::splat(cost.cap) + (hi - position) * Vec4::splat(cost.ring)) * Vec4::splat(cost.scale);
            let c = if linear {
                let (l, r) = (Vec4::from_array(nl.map(|n| n as f32)), Vec4::from_array(nr.map(|n| n as f32)));
                traversal + intersection * (pl * l + pr * r)
            } else {
                traversal + (pl * Vec4::from_array(nl.map(&price)) + pr * Vec4::from_array(nr.map(&price)))
            };
            let empty = glam::BVec4A::from_array(std::array::from_fn(|j| nl[j] == 0 || nr[j] == 0));
            let c = Vec4::select(empty, c * bonus, c);
            let valid = position.cmpgt(lo) & position.cmplt(hi) & k.cmplt(Vec4::splat(bins as f32));
            let better = valid & c.cmplt(lane_cost);
            lane_cost = Vec4::select(better, c, lane_cost);
            lane_k = Vec4::select(better, k, lane_k);
        }
        // The cheapest lane, the lowest boundary among equal costs.
        let (costs, ks) = (lane_cost.to_array(), lane_k.to_array());
        let mut j = 0;
        for m in 1..4 {
            if costs[m] < costs[j] || (costs[m] == costs[j] && ks[m] < ks[j]) {
                j = m;
            }
        }
        if costs[j] < best.map_or(f32::INFINITY, |(b, _)| b) {
            let position = cost.lo + extent * (ks[j] / bins as f32);
            best = Some((costs[j], Plane { axis, position, planar_left: true }));
        }
    }
    best.filter(|&(c, _)| c < price(count as u32)).map(|(_, p)| p)
}

/// Most bins per axis of the binned build's nodes at or below
/// [`KdTreeOptions::binned_above`](crate::accel::kdtree::KdTreeOptions::binned_above) primitives.
const SMALL_NODE_BINS: usize = 32;

/// The bins `0..=last` of `x`'s three coordinates (`last` < 2^22): the coordinates clamped
/// to `0..=last` (NaN → 0) and rounded down, in SIMD. Adding 2^23 rounds a float in that
/// range to an integer held in its low mantissa bits.
#[inline]
fn bin_indices(x: Vec3A, last: Vec3A) -> [u32; 3] {
    const SHIFT: f32 = 8_388_608.0; // 2^23
    let clamped = x.max(Vec3A::ZERO).min(last);
    let nearest = (clamped + Vec3A::splat(SHIFT)) - Vec3A::splat(SHIFT);
    let floor = nearest - Vec3A::select(nearest.cmpgt(clamped), Vec3A::ONE, Vec3A::ZERO);
    (floor + Vec3A::splat(SHIFT)).to_array().map(|f| f.to_bits() - SHIFT.to_bits())
}

impl Builder<'_> {
    /// Builds a node of the binned-to-the-leaves build whose references are on top of the
    /// arena from `start` on; returns with the arena cut back to `start`.
    pub(super) fn binned_node(&mut self, start: usize, cell: Aabb, depth: usize, budget: Budget) {
        let o = self.shared.options;
        let count = self.arena.len() - start;
        let plane = if depth >= self.shared.max_depth
            || count <= o.min_leaf_primitives
            || self.indices_exhausted(count)
            || !budget.allows_any(count)
        {
            None
        } else {
            // The table covers the subtree's largest node (no child has more references
            // than its parent).
            let prices = &self.model.table[..=count];
            let bins = o.sah_bins.min(SMALL_NODE_BINS).min(count.max(4));
            let mut counts = [0; 8 * SMALL_NODE_BINS + 6];
            binned_plane(&self.arena[start..], &cell, &self.model, bins, &mut counts, |n| prices[(n as usize).min(count)])
        };
        let Some(plane) = plane else {
            let first = self.references.len();
            self.references.extend(self.arena[start..].iter().map(|r| r.primitive));
            self.references[first..].sort_unstable();
            self.nodes.push(Node::leaf(first as u32, count as u32));
            self.arena.truncate(start);
            return;
        };
        let primitives = self.shared.primitives;
        let Self { arena, left_references: lefts, .. } = self;
        // The right references stay in place, the left ones are gathered aside and then go on
        // top.
        lefts.clear();
        partition(primitives, arena, start, &cell, &plane, Child::Right, lefts);
        let left_start = arena.len();
        arena.extend_from_slice(lefts);
        let (left_cell, right_cell) = plane.children(&cell);
        let (left_budget, right_budget) = budget.shares(arena.len() - left_start, left_start - start);
        let index = self.nodes.len();
        self.nodes.push(Node::leaf(0, 0)); // replaced below
        self.binned_node(left_start, left_cell, depth + 1, left_budget);
        self.nodes[index] = Node::inner(plane.axis, plane.position, self.nodes.len() as u32);
        self.binned_node(start, right_cell, depth + 1, right_budget);
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::super::testing::grid_box;
    use super::super::{split_references, BuildPrimitive};
    use super::*;
    use crate::accel::kdtree::KdTreeOptions;
    use crate::testkit::scenes::TestRng;

    #[test]
    fn bin_indices_round_down_and_clamp() {
        let last = 31.0;
        let values = [0.0, -0.0, 0.5, 0.999_999_9, 1.0, 1.5, 2.999_999_8, 3.0, 30.999_998, 31.0, 31.5, 32.0, 1e30, f32::INFINITY];
        let odd = [-1e-30, -0.5, -7.0, f32::NEG_INFINITY, f32::NAN];
        for &x in values.iter().chain(&odd) {
            // `as usize` saturates (NaN and below zero: 0).
            let expected = ((x as usize).min(31)) as u32;
            let got = bin_indices(Vec3A::new(x, x, x), Vec3A::splat(last));
            assert_eq!(got, [expected; 3], "{x}");
        }
        let mut rng = TestRng::new(0x2545_f491_4f6c_dd1d);
        for _ in 0..100_000 {
            let state = rng.next_u64();
            let x = f32::from_bits(state as u32 & 0x7fff_ffff) % 40.0 - 4.0;
            let bins = (state >> 40) as u32 % 4096 + 1;
            let last = (bins - 1) as f32;
            let expected = (x as usize).min(bins as usize - 1) as u32;
            assert_eq!(bin_indices(Vec3A::new(x, 0.0, last + 3.0), Vec3A::splat(last)), [expected, 0, bins - 1], "{x} of {bins} bins");
        }
    }

    /// The binned search (four boundaries at a time) finds the plane of a plain search over
    /// every boundary in turn with [`CostModel::split`], on random nodes under several cost
    /// models and bin counts.
    #[test]
    fn the_binned_search_matches_the_boundary_by_boundary_search() {
        let mut rng = TestRng::new(0x9e37_79b9_7f4a_7c15);
        let cell = Aabb::new(Vec3::new(-4.0, -2.0, 0.0), Vec3::new(4.0, 6.0, 1.0));
        let base = KdTreeOptions::default();
        let models = [
            CostModel::new(&base, true),
            CostModel::covering(&base, true, 3000),
            CostModel::new(&KdTreeOptions { empty_bonus: 1.0, ..base }, true),
            CostModel::new(&KdTreeOptions { empty_bonus: 0.5, block_intersection_cost: Some(30.0), ..base }, true),
            CostModel::new(&base, false),
        ];
        let (mut splits, mut leaves) = (0, 0);
        for round in 0..400 {
            let count = [1, 3, 9, 40, 300, 3000][round % 6] + rng.below(7);
            let bins = [2, 3, 4, 5, 8, 13, 32, 128, 1000][round % 9];
            let grid = [4, 32, 1000][round % 3] as f32;
            let near_full = round % 5 == 4;
            let references: Vec<Reference> = (0..count)
                .map(|primitive| Reference { bounds: grid_box(&mut rng, &cell, grid, near_full), primitive: primitive as u32 })
                .collect();
            for model in &models {
                let mut counts = vec![0; 8 * bins + 6];
                let found = binned_plane(&references, &cell, model, bins, &mut counts, |n| model.leaf(n));
                // Every boundary in turn, axes in order, the first of equal costs kept.
                let bin = |x: f32, axis: usize| {
                    let scale = bins as f32 / cell.extent()[axis].max(f32::MIN_POSITIVE);
                    (((x - cell.min[axis]) * scale) as usize).min(bins - 1)
                };
                let mut best: Option<(f32, Plane)> = None;
                for axis in 0..3 {
                    let cost = AxisCost::all(&cell).into_iter().nth(axis).flatten().unwrap();
                    for k in 1..bins {
                        let left = references.iter().filter(|r| bin(r.bounds.min[axis], axis) < k).count();
                        let right = references.iter().filter(|r| bin(r.bounds.max[axis], axis) >= k).count();
                        let position = cost.lo + (cost.hi - cost.lo) * (k as f32 / bins as f32);
                        if !(position > cost.lo && position < cost.hi) {
                            continue;
                        }
                        let c = model.split(cost.probabilities(position), left, right);
                        if best.is_none_or(|(b, _)| c < b) {
                            best = Some((c, Plane { axis, position, planar_left: true }));
                        }
                    }
                }
                let expected = best.filter(|&(c, _)| c < model.leaf(count as u32)).map(|(_, p)| p);
                let key = |p: Option<Plane>| p.map(|p| (p.axis, p.position.to_bits()));
                assert_eq!(key(found), key(expected), "round {round}: {count} boxes, {bins} bins, grid {grid}");
                if expected.is_some() {
                    splits += 1;
                } else {
                    leaves += 1;
                }
            }
        }
        assert!(splits > 200 && leaves > 50, "{splits} splits, {leaves} leaves: both outcomes covered");
    }

    #[test]
    fn binned_counts_bound_the_plane_choice() {
        // Ten unit boxes side by side on x in [0, 10]: 10 bins put every box in its own bin,
        // so the counts are exact and the middle boundary x = 5 splits them 5 / 5.
        let references: Vec<Reference> = (0..10)
            .map(|i| Reference {
                bounds: Aabb::new(Vec3::new(i as f32 + 0.1, 0.0, 0.0), Vec3::new(i as f32 + 0.9, 1.0, 1.0)),
                primitive: i,
            })
            .collect();
        let cell = Aabb::new(Vec3::ZERO, Vec3::new(10.0, 1.0, 1.0));
        let options = KdTreeOptions { sah_bins: 10, empty_bonus: 1.0, ..KdTreeOptions::default() };
        let model = CostModel::new(&options, false);
        let plane = binned_plane(&references, &cell, &model, 10, &mut [0; 86], |n| model.leaf(n)).expect("a split pays");
        assert_eq!((plane.axis, plane.position), (0, 5.0));
        let primitives: Vec<BuildPrimitive> = references.iter().map(|r| BuildPrimitive::Box(r.bounds)).collect();
        let (left, right) = split_references(&primitives, references, &cell, plane);
        assert_eq!((left.len(), right.len()), (5, 5));
        assert!(left.iter().all(|r| r.bounds.max.x < 5.0) && right.iter().all(|r| r.bounds.min.x > 5.0));
    }
}
