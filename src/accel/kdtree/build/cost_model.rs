//! The SAH's cost model: the probabilities of a cell's children ([`AxisCost`]) and the
//! price of a traversal step and of a leaf as it will be tested ([`CostModel`]: SIMD blocks
//! and single tests, the cheapest of as many or more primitives).

use glam::Vec3;

use super::super::{block_layout, KdTreeOptions, TriangleTest, BLOCK_LANES};
use crate::math::Aabb;

/// The surface area heuristic of one cell on one axis.
pub(super) struct AxisCost {
    pub(super) lo: f32,
    pub(super) hi: f32,
    /// Area of the faces perpendicular to the axis (one of them).
    pub(super) cap: f32,
    /// Half the perimeter of those faces.
    pub(super) ring: f32,
    /// 2 / the cell's surface area.
    pub(super) scale: f32,
}

impl AxisCost {
    /// The heuristic of each axis of `cell`: `None` for an axis on which the cell is flat
    /// (or every axis when its area is zero or not finite).
    pub(super) fn all(cell: &Aabb) -> [Option<Self>; 3] {
        let (area, extent) = (cell.surface_area(), cell.extent());
        std::array::from_fn(|axis| Self::with_area(cell, axis, area, extent))
    }

    #[inline]
    fn with_area(cell: &Aabb, axis: usize, area: f32, extent: Vec3) -> Option<Self> {
        let (lo, hi) = (cell.min[axis], cell.max[axis]);
        if !(lo < hi) || !(area > 0.0) || !area.is_finite() {
            return None;
        }
        let (a, b) = (extent[(axis + 1) % 3], extent[(axis + 2) % 3]);
        Some(Self { lo, hi, cap: a * b, ring: a + b, scale: 2.0 / area })
    }

    /// The probabilities (area ratios) of the left and right child for a plane at `position`.
    #[inline]
    pub(super) fn probabilities(&self, position: f32) -> (f32, f32) {
        ((self.cap + (position - self.lo) * self.ring) * self.scale, (self.cap + (self.hi - position) * self.ring) * self.scale)
    }
}

/// Whether a node of `count` primitives, `triangles` of them triangles, is priced with blocks:
/// when at least 7 in 8 are triangles (a sphere or moving object among them is priced as a
/// triangle of a block, though it is tested alone).
pub(super) fn mostly_triangles(triangles: usize, count: usize) -> bool {
    8 * triangles >= 7 * count
}

/// Leaf sizes whose price [`CostModel`] looks up instead of computing (at least; with blocks,
/// up to a block past [`KdTreeOptions::block_leaves_from`]).
const LEAF_COST_TABLE: usize = 128;

/// Blocks are priced only when leaves of at most this many primitives get them.
const PRICED_BLOCKS_FROM: usize = 65_536;

/// The SAH's costs: of a traversal step, and of testing a leaf of `n` primitives.
#[derive(Clone, Debug)]
pub(super) struct CostModel {
    pub(super) traversal: f32,
    pub(super) intersection: f32,
    pub(super) empty_bonus: f32,
    /// Leaves of at least this many primitives test them in SIMD blocks (`u32::MAX`: never,
    /// every primitive costs `intersection`).
    pub(super) blocks_from: u32,
    /// The cost of testing one block.
    block: f32,
    /// [`CostModel::leaf`] of the smaller leaves.
    pub(super) table: Vec<f32>,
    /// For more than 8 primitives: the cheapest price of a last chunk of `t` or more (up to a
    /// full block), by `t`.
    tail: [f32; BLOCK_LANES],
}

impl CostModel {
    /// The model of a node whose primitives are (mostly, see [`mostly_triangles`]) triangles
    /// or not: the leaves' block tests apply only to triangles, so a node with many other
    /// primitives counts every primitive as one test, as does every node when the leaves get
    /// no blocks (the projection test, or blocks only from more than 65,536 primitives).
    pub(super) fn new(o: &KdTreeOptions, triangles: bool) -> Self {
        Self::covering(o, triangles, 0)
    }

    /// [`CostModel::new`] with the prices of leaves up to `largest` primitives in the table
    /// (when blocks are priced), so that a subtree's sweeps need no other rule.
    pub(super) fn covering(o: &KdTreeOptions, triangles: bool, largest: usize) -> Self {
        let block = o
            .block_intersection_cost
            .filter(|_| triangles && o.triangle_test == TriangleTest::Watertight && o.block_leaves_from <= PRICED_BLOCKS_FROM);
        let mut model = Self {
            traversal: o.traversal_cost,
            intersection: o.intersection_cost,
            empty_bonus: o.empty_bonus,
            blocks_from: if block.is_some() { o.block_leaves_from as u32 } else { u32::MAX },
            block: block.unwrap_or(f32::INFINITY),
            table: Vec::new(),
            tail: [0.0; BLOCK_LANES],
        };
        // Suffix minima, from the price above the table (the formula) down.
        let block = model.block;
        for t in (0..BLOCK_LANES).rev() {
            // What a last chunk of `t` adds to full blocks, as `block_layout` lays it out.
            let (blocks, blocked) = block_layout(BLOCK_LANES + t);
            let chunk = block * (blocks - 1) as f32 + model.intersection * (BLOCK_LANES + t - blocked) as f32;
            model.tail[t] = chunk.min(if t + 1 < BLOCK_LANES { model.tail[t + 1] } else { block });
        }
        // Above the table every size gets blocks, where the formula of `leaf` holds.
        let priced = model.blocks_from != u32::MAX;
        let size = if priced { LEAF_COST_TABLE.max(o.block_leaves_from + BLOCK_LANES) } else { LEAF_COST_TABLE }.max(largest + 1);
        let mut cheapest = if priced { model.leaf(size as u32) } else { f32::INFINITY };
        model.table = vec![0.0; size];
        for n in (0..size).rev() {
            cheapest = cheapest.min(model.leaf_cost(n as u32));
            model.table[n] = cheapest;
        }
        model
    }

    /// The cost of testing a leaf of `n` primitives: `n` single tests, or the blocks and single
    /// tests of [`block_layout`].
    fn leaf_cost(&self, n: u32) -> f32 {
        if n < self.blocks_from {
            self.intersection * n as f32
        } else {
            let (blocks, blocked) = block_layout(n as usize);
            self.block * blocks as f32 + self.intersection * (n as usize - blocked) as f32
        }
    }

    /// The price of a leaf of `n` primitives: the cheapest [`CostModel::leaf_cost`] of `n`
    /// or more primitives. The test of a leaf is not monotone in its size (6 triangles are
    /// tested one by one, 8 in one block, which can cost less; 11 = a block and 3 single
    /// tests, 12 = two blocks), but a price must be: otherwise the SAH gains by filling leaves
    /// up to a block with primitives that could be cut away (see docs/kdtree.md, section
    /// "Pricing the blocks in the SAH").
    /// Looked up in the table; above it, full blocks plus the cheapest price of the last chunk.
    #[inline]
    pub(super) fn leaf(&self, n: u32) -> f32 {
        match self.table.get(n as usize) {
            Some(&c) => c,
            None if self.blocks_from == u32::MAX => self.intersection * n as f32,
            None => {
                let (full, tail) = (n / BLOCK_LANES as u32, n % BLOCK_LANES as u32);
                self.block * full as f32 + self.tail[tail as usize]
            }
        }
    }

    /// The SAH cost of a split with child probabilities `(pl, pr)` and `nl`, `nr` primitives
    /// (the reference of the tests; the searches evaluate the same arithmetic).
    #[cfg(test)]
    pub(super) fn split(&self, probabilities: (f32, f32), nl: usize, nr: usize) -> f32 {
        // Through u32 (exact: counts stay below 2^30): converting a usize to f32 takes a
        // branch on x86-64, a u32 one instruction.
        let (nl, nr) = (nl as u32, nr as u32);
        with_empty_bonus(self.split_before_bonus(probabilities, nl, nr), nl, nr, self.empty_bonus)
    }

    /// [`CostModel::split`] before the empty bonus (nondecreasing in each count).
    #[inline]
    pub(super) fn split_before_bonus(&self, (pl, pr): (f32, f32), nl: u32, nr: u32) -> f32 {
        if self.blocks_from == u32::MAX {
            self.traversal + self.intersection * (pl * nl as f32 + pr * nr as f32)
        } else {
            self.traversal + (pl * self.leaf(nl) + pr * self.leaf(nr))
        }
    }
}

/// A split's cost `c` with the empty-space `bonus` applied when a child is empty.
#[inline(always)]
pub(super) fn with_empty_bonus(c: f32, nl: u32, nr: u32, bonus: f32) -> f32 {
    if nl == 0 || nr == 0 {
        c * bonus
    } else {
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leaf_prices_are_the_cheapest_tests_of_as_many_or_more() {
        let o = KdTreeOptions { intersection_cost: 20.0, block_intersection_cost: Some(30.0), ..KdTreeOptions::default() };
        let model = CostModel::new(&o, true);
        // Tests: below 8 one by one (7 → 140), 8 one block (30), 11 a block and 3 single
        // tests (90), 12 two blocks (60). Prices: the cheapest of as many or more.
        assert_eq!([model.leaf_cost(7), model.leaf_cost(8), model.leaf_cost(11), model.leaf_cost(12)], [140.0, 30.0, 90.0, 60.0]);
        assert_eq!([model.leaf(0), model.leaf(1), model.leaf(2), model.leaf(7), model.leaf(8)], [0.0, 20.0, 30.0, 30.0, 30.0]);
        assert_eq!([model.leaf(9), model.leaf(11), model.leaf(12)], [50.0, 60.0, 60.0]);
        let mut previous = 0.0;
        for n in 0..3000 {
            let price = model.leaf(n);
            let cheapest = (n..n + 64).map(|m| model.leaf_cost(m)).fold(f32::INFINITY, f32::min);
            assert_eq!(price, cheapest, "{n}");
            assert!(price >= previous, "monotone at {n}");
            previous = price;
        }
        // Blocks only from 200: single tests below, then blocks; still the cheapest of as many
        // or more.
        let late = CostModel::new(&KdTreeOptions { block_leaves_from: 200, ..o }, true);
        assert_eq!([late.leaf(150), late.leaf(199), late.leaf(200), late.leaf(1000)], [750.0, 750.0, 750.0, 3750.0]);
        // Spheres or moving objects in the node, the projection test, or blocks off: linear.
        for model in [
            CostModel::new(&o, false),
            CostModel::new(&KdTreeOptions { triangle_test: TriangleTest::Projection, ..o }, true),
            CostModel::new(&KdTreeOptions { block_leaves_from: usize::MAX, ..o }, true),
            CostModel::new(&KdTreeOptions { block_intersection_cost: None, ..o }, true),
        ] {
            assert_eq!([model.leaf(8), model.leaf(1000)], [160.0, 20_000.0]);
        }
    }
}
