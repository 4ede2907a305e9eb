//! The exact SAH sweep with perfect splits in O(N log N) (Wald & Havran 2006): the
//! exact phase's builder over three stacks of sorted events, and the plane search over them
//! (a branch and bound over runs of events at nodes of [`BOUNDED_SWEEP_FROM`] or more
//! primitives, which finds the plane of the full sweep).

use rayon::prelude::*;

use super::clipping::straddler_parts;
use super::cost_model::{mostly_triangles, with_empty_bonus, AxisCost, CostModel};
use super::events::{event_kind, event_position, event_primitive, from_order_bits, push_events, sort_events, END, PRIMITIVE_BITS, START};
use super::{next_stalled, spatial_median_plane, Budget, BuildPrimitive, Builder, Plane, Reference, Side, PARALLEL_PRIMITIVES};
use crate::accel::kdtree::node::Node;
use crate::accel::kdtree::SplitMethod;
use crate::math::Aabb;

impl Builder<'_> {
    /// Builds the subtree of `references` by the exact sweep.
    pub(super) fn exact_subtree(&mut self, references: &[Reference], cell: Aabb, depth: usize, stalled: usize, budget: Budget) {
        debug_assert!(self.events.iter().all(Vec::is_empty));
        self.globals.clear();
        self.globals.extend(references.iter().map(|r| r.primitive));
        let primitives = self.shared.primitives;
        self.locals.clear();
        self.locals.extend(self.globals.iter().map(|&g| primitives[g as usize]));
        let triangles = self.locals.iter().filter(|p| matches!(p, BuildPrimitive::Triangle(_))).count();
        self.model = CostModel::covering(self.shared.options, mostly_triangles(triangles, references.len()), references.len());
        self.side.clear();
        self.side.resize(references.len(), Side::Both);
        // Room for the stacks' growth (the pending right children along a path, straddlers'
        // copies): kept from one exact subtree to the next.
        for list in &mut self.events {
            list.reserve(8 * references.len());
        }
        for (local, r) in references.iter().enumerate() {
            push_events(&mut self.events, &r.bounds, local as u32);
        }
        if references.len() > PARALLEL_PRIMITIVES {
            self.events.par_iter_mut().for_each(sort_events);
        } else {
            self.events.iter_mut().for_each(sort_events);
        }
        self.node([0; 3], references.len(), cell, depth, stalled, budget);
    }

    /// The plane to split an exact-phase node at (with the children's primitive counts when
    /// known), or `None` for a leaf. The node's events
    /// are `events[axis][starts[axis]..]`. `stalled` counts the levels above whose split
    /// kept every primitive on both sides; a split must fit in `budget`.
    fn choose_plane(
        &mut self,
        starts: [usize; 3],
        count: usize,
        cell: &Aabb,
        depth: usize,
        stalled: usize,
        budget: Budget,
    ) -> Option<(Plane, Option<[usize; 2]>)> {
        let o = self.shared.options;
        if depth >= self.shared.max_depth || count <= o.min_leaf_primitives || count == 0 || self.indices_exhausted(count) {
            None
        } else {
            match o.split {
                SplitMethod::Sah => {
                    let Self { events, model, chunks, .. } = self;
                    let lists: [&[u64]; 3] = std::array::from_fn(|axis| &events[axis][starts[axis]..]);
                    // The SAH's counts are the children's references (or more: a straddler
                    // whose clipped part misses a child goes to one side only).
                    sah_plane(lists, count, cell, model, chunks, budget.limit()).map(|(p, counts)| (p, Some(counts)))
                }
                // Three useless splits in a row (one per axis, each cutting through at least
                // half of the primitives): they overlap most of the cell (e.g. moving
                // objects' boxes); more splits would mostly copy them.
                SplitMethod::SpatialMedian if stalled >= 3 || !budget.allows_any(count) => None,
                SplitMethod::SpatialMedian => spatial_median_plane(cell, depth).map(|p| (p, None)),
            }
        }
    }

    /// Builds the exact-phase node whose events are on top of the stacks from `starts` on;
    /// returns with the stacks cut back to `starts`.
    fn node(&mut self, starts: [usize; 3], count: usize, cell: Aabb, depth: usize, stalled: usize, budget: Budget) {
        let Some((plane, counts)) = self.choose_plane(starts, count, &cell, depth, stalled, budget) else {
            self.leaf(starts);
            return;
        };
        if let Some([left_count, right_count]) = counts {
            if left_count == 0 || right_count == 0 {
                // An empty-space cut: every primitive lies on one side, whose events are
                // this node's, unchanged (what `split` would produce).
                let (left_cell, right_cell) = plane.children(&cell);
                let stalled = next_stalled(stalled, count, left_count, right_count);
                let index = self.nodes.len();
                if left_count == 0 {
                    self.nodes.push(Node::inner(plane.axis, plane.position, index as u32 + 2));
                    self.nodes.push(Node::leaf(self.references.len() as u32, 0));
                    self.node(starts, count, right_cell, depth + 1, stalled, budget);
                } else {
                    self.nodes.push(Node::leaf(0, 0)); // replaced below
                    self.node(starts, count, left_cell, depth + 1, stalled, budget);
                    self.nodes[index] = Node::inner(plane.axis, plane.position, self.nodes.len() as u32);
                    self.nodes.push(Node::leaf(self.references.len() as u32, 0));
                }
                return;
            }
        }
        let (left_starts, left_count, right_count) = self.split(starts, &cell, plane);
        let (left_cell, right_cell) = plane.children(&cell);
        let index = self.nodes.len();
        self.nodes.push(Node::leaf(0, 0)); // replaced below
        let stalled = next_stalled(stalled, count, left_count, right_count);
        let (left_budget, right_budget) = budget.shares(left_count, right_count);
        // The left child's events are on top; the right child's lie below them, from `starts`.
        self.node(left_starts, left_count, left_cell, depth + 1, stalled, left_budget);
        self.nodes[index] = Node::inner(plane.axis, plane.position, self.nodes.len() as u32);
        self.node(starts, right_count, right_cell, depth + 1, stalled, right_budget);
    }

    fn leaf(&mut self, starts: [usize; 3]) {
        let start = self.references.len();
        let globals = &self.globals;
        self.references
            .extend(self.events[0][starts[0]..].iter().filter(|&&e| event_kind(e) != END).map(|&e| globals[event_primitive(e) as usize]));
        // Primitive order within a leaf does not matter; sorted keeps memory access tidy.
        self.references[start..].sort_unstable();
        let count = (self.references.len() - start) as u32;
        self.nodes.push(Node::leaf(start as u32, count));
        for (list, &s) in self.events.iter_mut().zip(&starts) {
            list.truncate(s);
        }
    }

    /// Splits the node on top of the stacks (events from `starts` on) by `plane`: replaces
    /// its events by the right child's (from `starts`) and then the left child's; returns
    /// (where the left child's events start, left count, right count).
    fn split(&mut self, starts: [usize; 3], cell: &Aabb, plane: Plane) -> ([usize; 3], usize, usize) {
        let Self { locals, side, events, straddling, kept_left, kept_right, new_events, .. } = self;
        let p = plane.position;
        // Classify and count in one pass: a primitive's start event comes before its end
        // event, so the start sets "right" or "both" (a straddler candidate) and the end
        // may then say "left".
        straddling.clear();
        let (mut left_count, mut right_count) = (0, 0);
        for &e in &events[plane.axis][starts[plane.axis]..] {
            let x = event_position(e);
            let prim = event_primitive(e);
            match event_kind(e) {
                START => {
                    if x >= p {
                        side[prim as usize] = Side::Right;
                        right_count += 1;
                    } else {
                        side[prim as usize] = Side::Both;
                        straddling.push(prim);
                    }
                }
                END => {
                    if x <= p {
                        // Its start was below the plane (a box ending at p and starting at
                        // or above it would be flat, with one planar event).
                        side[prim as usize] = Side::Left;
                        left_count += 1;
                    }
                }
                _ => {
                    let s = plane.side(x, x);
                    side[prim as usize] = s;
                    if s == Side::Left {
                        left_count += 1;
                    } else {
                        right_count += 1;
                    }
                }
            }
        }
        // Those that ended below the plane are on the left only.
        straddling.retain(|&prim| side[prim as usize] == Side::Both);
        for lists in new_events.iter_mut() {
            lists.iter_mut().for_each(Vec::clear);
        }
        if !straddling.is_empty() {
            for &prim in straddling.iter() {
                let primitive = &locals[prim as usize];
                let parts = straddler_parts(primitive, cell, &plane);
                for ((part, new), child_count) in parts.iter().zip(new_events.iter_mut()).zip([&mut left_count, &mut right_count]) {
                    if let Some(b) = part {
                        push_events(new, b, prim);
                        *child_count += 1;
                    }
                }
            }
            for lists in new_events.iter_mut() {
                lists.iter_mut().for_each(|list| list.sort_unstable());
            }
        }
        let [new_left, new_right] = new_events;
        let mut left_starts = [0; 3];
        for axis in 0..3 {
            let list = &mut events[axis];
            let s = starts[axis];
            // One pass: each kept event goes to its child's buffer, the straddlers' old events
            // are dropped, and their new events (sorted, ended by a sentinel above every
            // event) are merged in as the pass reaches their place. Every kept event is
            // written to both buffers and only the matching end advances (no branch on the
            // side); the buffers only grow, so nothing is cleared per node.
            let (new_l, new_r) = (&mut new_left[axis], &mut new_right[axis]);
            new_l.push(u64::MAX);
            new_r.push(u64::MAX);
            let needed = list.len() - s + new_l.len().max(new_r.len());
            for buffer in [&mut *kept_left, &mut *kept_right] {
                if buffer.len() < needed {
                    buffer.resize(needed, 0);
                }
            }
            let (mut l, mut r, mut jl, mut jr) = (0, 0, 0, 0);
            // The smaller of the two new events next in line: one test per event.
            let mut next_new = new_l[0].min(new_r[0]);
            for &e in &list[s..] {
                if next_new < e {
                    while new_l[jl] < e {
                        kept_left[l] = new_l[jl];
                        (l, jl) = (l + 1, jl + 1);
                    }
                    while new_r[jr] < e {
                        kept_right[r] = new_r[jr];
                        (r, jr) = (r + 1, jr + 1);
                    }
                    next_new = new_l[jl].min(new_r[jr]);
                }
                let to = side[event_primitive(e) as usize];
                kept_left[l] = e;
                kept_right[r] = e;
                l += usize::from(to == Side::Left);
                r += usize::from(to == Side::Right);
            }
            let (rest_l, rest_r) = (&new_l[jl..new_l.len() - 1], &new_r[jr..new_r.len() - 1]);
            kept_left[l..l + rest_l.len()].copy_from_slice(rest_l);
            kept_right[r..r + rest_r.len()].copy_from_slice(rest_r);
            list.truncate(s);
            list.extend_from_slice(&kept_right[..r + rest_r.len()]);
            left_starts[axis] = list.len();
            list.extend_from_slice(&kept_left[..l + rest_l.len()]);
        }
        (left_starts, left_count, right_count)
    }
}

/// The cheapest exact SAH plane over a node's sorted event `lists` (one per axis) with the
/// children's primitive counts, or `None` when no split is cheaper than a leaf of `count`
/// primitives. `chunks` is scratch.
fn sah_plane(
    lists: [&[u64]; 3],
    count: usize,
    cell: &Aabb,
    model: &CostModel,
    chunks: &mut Vec<SweepChunk>,
    limit: u32,
) -> Option<(Plane, [usize; 2])> {
    // Block prices of a node whose every count is in the table (each exact subtree's table
    // covers its size) are read from it directly, the same arithmetic as
    // `CostModel::split_before_bonus` without its branches; every other node takes that rule.
    if let Some(prices) = model.table.get(..=count).filter(|_| model.blocks_from != u32::MAX) {
        let t = model.traversal;
        sah_plane_with(lists, count, cell, model, chunks, limit, |(pl, pr), nl, nr| {
            t + (pl * prices[nl as usize] + pr * prices[nr as usize])
        })
    } else {
        sah_plane_with(lists, count, cell, model, chunks, limit, |probabilities, nl, nr| model.split_before_bonus(probabilities, nl, nr))
    }
}

/// Events per chunk of the bounded search's first pass (extended to the end of a position).
const SWEEP_CHUNK: usize = 32;

/// Nodes of at least this many primitives are searched by branch and bound; smaller ones by
/// one sweep of every event, since their runs' bounds are too loose to pay for the first pass
/// (see docs/kdtree.md, section "Where the 1M build's time goes, by node size").
const BOUNDED_SWEEP_FROM: usize = 64;

/// A run of one axis' events (whole positions) and a lower bound of its candidates' costs.
#[derive(Clone, Copy, Debug)]
pub(super) struct SweepChunk {
    start: usize,
    end: usize,
    axis: usize,
    /// The sweep's counts before the chunk.
    left: u32,
    right: u32,
    bound: f32,
}

/// [`sah_plane`] with the pricing rule `split` (before the empty bonus; nondecreasing in
/// each argument, as every rule is).
///
/// Branch and bound over the sweep, with the result of the full sweep: a first pass only
/// counts each chunk's event kinds and bounds its candidates' costs from below — by the
/// smallest left probability (at its first position), the smallest right one (at its last),
/// the fewest primitives on either side, and the empty bonus where a side may be empty — which
/// holds under rounding too, every step being monotone. Chunks that cannot beat a leaf are
/// dropped; the one with the lowest bound is swept first, then the others unless their bound
/// exceeds the best cost found. Equal costs go to the lowest axis, then the lowest position,
/// as in one sweep of the axes in order, so the chosen plane is the same.
#[inline(always)]
fn sah_plane_with(
    lists: [&[u64]; 3],
    count: usize,
    cell: &Aabb,
    model: &CostModel,
    chunks: &mut Vec<SweepChunk>,
    limit: u32,
    split: impl Fn((f32, f32), u32, u32) -> f32,
) -> Option<(Plane, [usize; 2])> {
    let leaf = model.leaf(count as u32);
    let costs = AxisCost::all(cell);
    let mut best = Candidate { cost: leaf, axis: usize::MAX, key: 0, planar_left: true, counts: [0; 2] };
    if count < BOUNDED_SWEEP_FROM {
        for (axis, list) in lists.iter().enumerate() {
            if let Some(cost) = &costs[axis] {
                sweep_axis(list, (0, count as u32), cost, axis, model.empty_bonus, limit, &mut best, &split);
            }
        }
        return best.plane(leaf);
    }
    let bonus = model.empty_bonus.min(1.0);
    chunks.clear();
    for (axis, list) in lists.iter().enumerate() {
        let Some(cost) = &costs[axis] else {
            continue;
        };
        let (mut left, mut right) = (0u32, count as u32);
        let mut i = 0;
        while i < list.len() {
            let start = i;
            let mut end = (i + SWEEP_CHUNK).min(list.len());
            while end < list.len() && list[end] >> 32 == list[end - 1] >> 32 {
                end += 1;
            }
            // Kinds by their bits: start 10, planar 01, end 00.
            let (mut starts, mut planars) = (0u32, 0u32);
            for &e in &list[start..end] {
                starts += ((e >> (PRIMITIVE_BITS + 1)) & 1) as u32;
                planars += ((e >> PRIMITIVE_BITS) & 1) as u32;
            }
            let ends = (end - start) as u32 - starts - planars;
            let (left_after, right_after) = (left + starts + planars, right - ends - planars);
            let (pl, _) = cost.probabilities(event_position(list[start]));
            let (_, pr) = cost.probabilities(event_position(list[end - 1]));
            let mut bound = split((pl, pr), left, right_after);
            if left == 0 || right_after == 0 {
                bound *= bonus;
            }
            if bound < leaf {
                chunks.push(SweepChunk { start, end, axis, left, right, bound });
            }
            (left, right, i) = (left_after, right_after, end);
        }
    }
    let first = chunks.iter().enumerate().min_by(|a, b| a.1.bound.total_cmp(&b.1.bound))?.0;
    let sweep = |chunk: &SweepChunk, best: &mut Candidate| {
        let Some(cost) = &costs[chunk.axis] else { return };
        let events = &lists[chunk.axis][chunk.start..chunk.end];
        sweep_axis(events, (chunk.left, chunk.right), cost, chunk.axis, model.empty_bonus, limit, best, &split);
    };
    sweep(&chunks[first], &mut best);
    for (index, chunk) in chunks.iter().enumerate() {
        if index != first && chunk.bound <= best.cost {
            sweep(chunk, &mut best);
        }
    }
    best.plane(leaf)
}

/// The best split plane found so far by [`sweep_axis`].
struct Candidate {
    cost: f32,
    /// `usize::MAX` while there is none.
    axis: usize,
    /// The position's order bits.
    key: u64,
    planar_left: bool,
    counts: [usize; 2],
}

impl Candidate {
    /// The plane and the children's counts, when one was found and costs less than `leaf`.
    fn plane(&self, leaf: f32) -> Option<(Plane, [usize; 2])> {
        (self.axis != usize::MAX && self.cost < leaf)
            .then(|| (Plane { axis: self.axis, position: from_order_bits(self.key as u32), planar_left: self.planar_left }, self.counts))
    }
}

/// Sweeps a run of one axis' sorted events (whole positions; `(left, right)` are the counts
/// before it): every distinct position inside the cell is a candidate plane, priced by
/// `split` (the SAH of the child probabilities and counts, before the empty bonus) with the
/// planar primitives on the cheaper side (left on a tie), except candidates whose children
/// would hold more than `limit` references together; a candidate replaces `best` when
/// cheaper, or as cheap on a lower axis or at a lower position.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn sweep_axis(
    list: &[u64],
    (left, right): (u32, u32),
    cost: &AxisCost,
    axis: usize,
    empty_bonus: f32,
    limit: u32,
    best: &mut Candidate,
    split: &impl Fn((f32, f32), u32, u32) -> f32,
) {
    // Counts stay below 2^30: through u32, whose conversion to f32 is one instruction.
    let price = |probabilities, nl: u32, nr: u32| with_empty_bonus(split(probabilities, nl, nr), nl, nr, empty_bonus);
    let (mut left, mut right) = (left, right);
    let mut i = 0;
    while i < list.len() {
        let key = list[i] >> 32;
        // Counts of end, planar and start events at this position.
        let mut counts = [0u32; 4];
        while i < list.len() && list[i] >> 32 == key {
            counts[event_kind(list[i]) as usize] += 1;
            i += 1;
        }
        let [ends, planars, starts, _] = counts;
        let position = from_order_bits(key as u32);
        right -= planars + ends;
        if position > cost.lo && position < cost.hi && left + planars + right <= limit {
            let probabilities = cost.probabilities(position);
            let with_left = price(probabilities, left + planars, right);
            let (c, planar_left) = if planars == 0 {
                (with_left, true)
            } else {
                let with_right = price(probabilities, left, right + planars);
                if with_left <= with_right {
                    (with_left, true)
                } else {
                    (with_right, false)
                }
            };
            if c < best.cost || (c == best.cost && (axis, key) < (best.axis, best.key)) {
                let counts = if planar_left { [left + planars, right] } else { [left, right + planars] };
                *best = Candidate { cost: c, axis, key, planar_left, counts: counts.map(|n| n as usize) };
            }
        }
        left += starts + planars;
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::super::testing::grid_box;
    use super::*;
    use crate::accel::kdtree::KdTreeOptions;
    use crate::testkit::scenes::TestRng;

    #[test]
    fn the_bounded_search_finds_the_plane_of_the_full_sweep() {
        // Random nodes of 64 to 3,000 boxes in a cell: positions on a coarse grid (many shared
        // positions, boxes flat on an axis, boxes reaching the cell's faces), every cost model.
        let mut rng = TestRng::new(0x9e37_79b9_7f4a_7c15);
        let cell = Aabb::new(Vec3::new(-4.0, -2.0, 0.0), Vec3::new(4.0, 6.0, 1.0));
        let base = KdTreeOptions::default();
        let models = [
            CostModel::covering(&base, true, 3000),
            CostModel::covering(&KdTreeOptions { empty_bonus: 1.0, ..base }, true, 3000),
            CostModel::covering(&KdTreeOptions { empty_bonus: 0.5, block_intersection_cost: Some(30.0), ..base }, true, 3000),
            CostModel::covering(&base, false, 3000),
            CostModel::new(&base, true),
        ];
        let (mut splits, mut leaves, mut limited_splits) = (0, 0, 0);
        for round in 0..300 {
            let count = [BOUNDED_SWEEP_FROM, 100, 700, 3000][round % 4] + rng.below(50);
            let grid = [4, 32, 1000][round % 3] as f32;
            let mut events: [Vec<u64>; 3] = Default::default();
            for primitive in 0..count {
                // Every fifth node: boxes that nearly fill the cell (no split pays: a leaf).
                let b = grid_box(&mut rng, &cell, grid, round % 5 == 4);
                push_events(&mut events, &b, primitive as u32);
            }
            events.iter_mut().for_each(|list| list.sort_unstable());
            let lists: [&[u64]; 3] = std::array::from_fn(|axis| events[axis].as_slice());
            // Unbounded, and with a reference limit the best plane often exceeds.
            for model in &models {
                let mut unbounded_total = usize::MAX;
                for limit in [u32::MAX, (count + count / 8) as u32] {
                    let bounded = sah_plane(lists, count, &cell, model, &mut Vec::new(), limit);
                    // The full sweep, axes in order, the first of equal costs kept.
                    let mut best = Candidate { cost: f32::INFINITY, axis: usize::MAX, key: 0, planar_left: true, counts: [0; 2] };
                    for (axis, list) in lists.iter().enumerate() {
                        let cost = AxisCost::all(&cell).into_iter().nth(axis).flatten().unwrap();
                        let split = |probabilities, nl, nr| model.split_before_bonus(probabilities, nl, nr);
                        sweep_axis(list, (0, count as u32), &cost, axis, model.empty_bonus, limit, &mut best, &split);
                    }
                    let full = best.plane(model.leaf(count as u32));
                    let key = |r: Option<(Plane, [usize; 2])>| r.map(|(p, c)| (p.axis, p.position.to_bits(), p.planar_left, c));
                    assert_eq!(key(bounded), key(full), "round {round}, {count} boxes, grid {grid}, limit {limit}");
                    match full {
                        Some((_, [left, right])) => {
                            assert!(left + right <= limit as usize, "round {round}: {left} + {right} references over the limit {limit}");
                            splits += 1;
                            if limit == u32::MAX {
                                unbounded_total = left + right;
                            } else if unbounded_total > limit as usize {
                                // The unbounded plane did not fit: another one was found.
                                limited_splits += 1;
                            }
                        }
                        None => leaves += 1,
                    }
                }
            }
        }
        assert!(
            splits > 100 && leaves > 10 && limited_splits > 300,
            "{splits} splits ({limited_splits} by another plane under the limit), {leaves} leaves: every outcome covered"
        );
    }
}
