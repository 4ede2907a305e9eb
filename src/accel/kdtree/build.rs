//! Construction: the O(N log N) SAH build of Wald & Havran (2006) with perfect splits, and
//! the thesis' trivial spatial-median split.
//!
//! Each node owns three lists of events (one per axis), each sorted by (position, kind).
//! An event is packed into a `u64`: the position's order-preserving bits, then the kind
//! (end < planar < start), then the primitive index, so that sorting the integers sorts
//! the events. Splitting a node partitions its lists in order (primitives entirely on one
//! side keep their events); primitives that straddle the plane are clipped to both child
//! cells (Sutherland–Hodgman), their new events sorted and merged in. Nothing is sorted
//! again, so every level costs linear time. The top levels build their two subtrees in
//! parallel (rayon); the result does not depend on the number of threads.

use glam::Vec3;
use rayon::prelude::*;

use super::node::{Node, MAX_NODE_INDEX};
use super::{KdTreeOptions, SplitMethod};
use crate::math::Aabb;

/// What the builder needs to know of one primitive.
#[derive(Clone, Copy, Debug)]
pub(super) enum BuildPrimitive {
    /// A triangle's corners.
    Triangle([Vec3; 3]),
    /// A primitive known only by its box (spheres, moving primitives): clipped to a cell
    /// by box intersection.
    Box(Aabb),
}

impl BuildPrimitive {
    pub(super) fn bounds(&self) -> Aabb {
        match self {
            BuildPrimitive::Triangle(c) => Aabb::from_points(*c),
            BuildPrimitive::Box(b) => *b,
        }
    }

    /// A box that contains the part of the primitive inside `cell` (`None` when that part
    /// is empty). For triangles the polygon clipped to the cell, with the bounds of
    /// computed (rounded) clip vertices widened by a few ulps so that the box is
    /// conservative; always within `cell` and within the primitive's own box.
    pub(super) fn clipped_bounds(&self, cell: &Aabb) -> Option<Aabb> {
        match self {
            BuildPrimitive::Box(b) => {
                let c = b.intersection(*cell);
                (!c.is_empty()).then_some(c)
            }
            BuildPrimitive::Triangle(corners) => clip_triangle_bounds(corners, cell),
        }
    }
}

/// Bounds of `corners`' triangle clipped to `cell` (see [`BuildPrimitive::clipped_bounds`]).
pub(super) fn clip_triangle_bounds(corners: &[Vec3; 3], cell: &Aabb) -> Option<Aabb> {
    let own = Aabb::from_points(*corners);
    let limit = own.intersection(*cell);
    if limit.is_empty() {
        return None;
    }
    // Entirely inside the cell: the exact box.
    if own.min.cmpge(cell.min).all() && own.max.cmple(cell.max).all() {
        return Some(own);
    }
    let mut polygon = [Vec3::ZERO; 9];
    let mut scratch = [Vec3::ZERO; 9];
    polygon[..3].copy_from_slice(corners);
    let mut count = 3;
    for axis in 0..3 {
        for upper in [false, true] {
            let plane = if upper { cell.max[axis] } else { cell.min[axis] };
            let inside = |p: Vec3| if upper { p[axis] <= plane } else { p[axis] >= plane };
            let mut out = 0;
            for i in 0..count {
                let a = polygon[i];
                let b = polygon[(i + 1) % count];
                let (ia, ib) = (inside(a), inside(b));
                if ia {
                    scratch[out] = a;
                    out += 1;
                }
                if ia != ib {
                    let s = (plane - a[axis]) / (b[axis] - a[axis]);
                    let mut p = a + s * (b - a);
                    p[axis] = plane;
                    scratch[out] = p;
                    out += 1;
                }
            }
            count = out;
            polygon[..count].copy_from_slice(&scratch[..count]);
            if count == 0 {
                return None;
            }
        }
    }
    let mut bounds = Aabb::from_points(polygon[..count].iter().copied());
    // Widen by a few ulps of the triangle's coordinates where they were interpolated, then
    // stay within the cell and the triangle's own box (which keeps exact planar bounds).
    let magnitude = corners[0].abs().max(corners[1].abs()).max(corners[2].abs());
    let margin = magnitude * (8.0 * f32::EPSILON);
    bounds.min -= margin;
    bounds.max += margin;
    let bounds = bounds.intersection(limit);
    (!bounds.is_empty()).then_some(bounds)
}

const END: u64 = 0;
const PLANAR: u64 = 1;
const START: u64 = 2;
const PRIMITIVE_BITS: u32 = 30;
const PRIMITIVE_MASK: u64 = (1 << PRIMITIVE_BITS) - 1;
/// The largest primitive count the event packing can hold.
pub(super) const MAX_PRIMITIVES: usize = (1 << PRIMITIVE_BITS) - 1;

#[inline]
fn order_bits(x: f32) -> u32 {
    let bits = (x + 0.0).to_bits(); // −0 → +0
    if bits & 0x8000_0000 != 0 {
        !bits
    } else {
        bits | 0x8000_0000
    }
}

#[inline]
fn from_order_bits(b: u32) -> f32 {
    if b & 0x8000_0000 != 0 {
        f32::from_bits(b & 0x7FFF_FFFF)
    } else {
        f32::from_bits(!b)
    }
}

#[inline]
fn event(position: f32, kind: u64, primitive: u32) -> u64 {
    (u64::from(order_bits(position)) << 32) | (kind << PRIMITIVE_BITS) | u64::from(primitive)
}

#[inline]
fn event_kind(e: u64) -> u64 {
    (e >> PRIMITIVE_BITS) & 3
}

#[inline]
fn event_primitive(e: u64) -> u32 {
    (e & PRIMITIVE_MASK) as u32
}

#[inline]
fn event_position(e: u64) -> f32 {
    from_order_bits((e >> 32) as u32)
}

fn push_events(events: &mut [Vec<u64>; 3], bounds: &Aabb, primitive: u32) {
    for (axis, list) in events.iter_mut().enumerate() {
        let (lo, hi) = (bounds.min[axis], bounds.max[axis]);
        if lo == hi {
            list.push(event(lo, PLANAR, primitive));
        } else {
            list.push(event(lo, START, primitive));
            list.push(event(hi, END, primitive));
        }
    }
}

/// Where a primitive goes when a node is split.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Side {
    Both,
    Left,
    Right,
}

/// A chosen split plane.
#[derive(Clone, Copy, Debug)]
struct Plane {
    axis: usize,
    position: f32,
    /// Whether primitives lying in the plane go to the left (below) child.
    planar_left: bool,
}

/// The result of a build: nodes in depth-first order and the leaves' references.
pub(super) struct Built {
    pub nodes: Vec<Node>,
    pub references: Vec<u32>,
}

struct Builder<'a> {
    primitives: &'a [BuildPrimitive],
    options: &'a KdTreeOptions,
    max_depth: usize,
    nodes: Vec<Node>,
    references: Vec<u32>,
    side: Vec<Side>,
}

/// Builds the tree over `primitives` (at most [`MAX_PRIMITIVES`]) inside `root` (which
/// contains them all) to at most `max_depth` levels.
pub(super) fn build(primitives: &[BuildPrimitive], root: Aabb, options: &KdTreeOptions, max_depth: usize) -> Built {
    debug_assert!(primitives.len() <= MAX_PRIMITIVES);
    let mut events: [Vec<u64>; 3] = std::array::from_fn(|_| Vec::with_capacity(2 * primitives.len()));
    let mut count = 0;
    for (index, primitive) in primitives.iter().enumerate() {
        if let Some(b) = primitive.clipped_bounds(&root) {
            push_events(&mut events, &b, index as u32);
            count += 1;
        }
    }
    events.par_iter_mut().for_each(|list| list.sort_unstable());
    build_subtree(&Shared { primitives, options, max_depth }, events, count, root, 0, 0)
}

/// What every subtree build reads.
struct Shared<'a> {
    primitives: &'a [BuildPrimitive],
    options: &'a KdTreeOptions,
    max_depth: usize,
}

/// Subtrees with more primitives than this are built in parallel (rayon) down to
/// [`PARALLEL_DEPTH`]; below, one thread builds the whole subtree.
const PARALLEL_PRIMITIVES: usize = 20_000;
const PARALLEL_DEPTH: usize = 6;

/// Builds the subtree of a node with local node and reference indices.
fn build_subtree(
    shared: &Shared<'_>,
    events: [Vec<u64>; 3],
    count: usize,
    cell: Aabb,
    depth: usize,
    stalled: usize,
) -> Built {
    let mut builder = Builder {
        primitives: shared.primitives,
        options: shared.options,
        max_depth: shared.max_depth,
        nodes: Vec::new(),
        references: Vec::new(),
        side: vec![Side::Both; shared.primitives.len()],
    };
    let parallel = count > PARALLEL_PRIMITIVES && depth < PARALLEL_DEPTH && rayon::current_num_threads() > 1;
    let plane = if parallel { builder.choose_plane(&events, count, &cell, depth, stalled) } else { None };
    let Some(plane) = plane else {
        builder.node(events, count, cell, depth, stalled);
        return Built { nodes: builder.nodes, references: builder.references };
    };
    let (left_events, left_count, right_events, right_count) = builder.split(events, &cell, plane);
    drop(builder);
    let mut left_cell = cell;
    left_cell.max[plane.axis] = plane.position;
    let mut right_cell = cell;
    right_cell.min[plane.axis] = plane.position;
    let stalled = next_stalled(stalled, count, left_count, right_count);
    let (left, right) = rayon::join(
        || build_subtree(shared, left_events, left_count, left_cell, depth + 1, stalled),
        || build_subtree(shared, right_events, right_count, right_cell, depth + 1, stalled),
    );
    // Concatenate: this node, the left subtree, the right subtree, with indices shifted.
    let mut nodes = Vec::with_capacity(1 + left.nodes.len() + right.nodes.len());
    let right_start = 1 + left.nodes.len();
    nodes.push(Node::inner(plane.axis, plane.position, right_start as u32));
    let shift = |n: Node, node_offset: usize, reference_offset: usize| {
        if n.is_leaf() {
            Node::leaf((n.primitive_offset() + reference_offset) as u32, n.primitive_count() as u32)
        } else {
            Node::inner(n.axis(), n.split(), (n.right_child() + node_offset) as u32)
        }
    };
    nodes.extend(left.nodes.iter().map(|&n| shift(n, 1, 0)));
    nodes.extend(right.nodes.iter().map(|&n| shift(n, right_start, left.references.len())));
    let mut references = left.references;
    references.extend_from_slice(&right.references);
    Built { nodes, references }
}

impl Builder<'_> {
    /// The plane to split a node at, or `None` for a leaf. `stalled` counts the levels
    /// above whose split kept every primitive on both sides.
    fn choose_plane(&self, events: &[Vec<u64>; 3], count: usize, cell: &Aabb, depth: usize, stalled: usize) -> Option<Plane> {
        if depth >= self.max_depth
            || count <= self.options.min_leaf_primitives
            || count == 0
            // Keep every index representable (never reached in practice).
            || self.nodes.len() + 2 >= MAX_NODE_INDEX as usize
            || self.references.len() + 2 * count >= u32::MAX as usize
        {
            None
        } else {
            match self.options.split {
                SplitMethod::Sah => self.sah_plane(events, count, cell),
                // Three useless splits in a row (one per axis, each cutting through at least
                // half of the primitives): they overlap most of the cell (e.g. moving
                // objects' boxes); more splits would mostly copy them.
                SplitMethod::SpatialMedian if stalled >= 3 => None,
                SplitMethod::SpatialMedian => spatial_median_plane(cell, depth),
            }
        }
    }

    fn node(&mut self, events: [Vec<u64>; 3], count: usize, cell: Aabb, depth: usize, stalled: usize) {
        let plane = self.choose_plane(&events, count, &cell, depth, stalled);
        let Some(plane) = plane else {
            self.leaf(&events[0]);
            return;
        };
        let (left_events, left_count, right_events, right_count) = self.split(events, &cell, plane);
        let mut left_cell = cell;
        left_cell.max[plane.axis] = plane.position;
        let mut right_cell = cell;
        right_cell.min[plane.axis] = plane.position;
        let index = self.nodes.len();
        self.nodes.push(Node::leaf(0, 0)); // replaced below
        let stalled = next_stalled(stalled, count, left_count, right_count);
        self.node(left_events, left_count, left_cell, depth + 1, stalled);
        let right = self.nodes.len() as u32;
        self.nodes[index] = Node::inner(plane.axis, plane.position, right);
        self.node(right_events, right_count, right_cell, depth + 1, stalled);
    }

    fn leaf(&mut self, axis_events: &[u64]) {
        let offset = self.references.len() as u32;
        self.references.extend(axis_events.iter().filter(|&&e| event_kind(e) != END).map(|&e| event_primitive(e)));
        // Primitive order within a leaf does not matter; sorted keeps memory access tidy.
        let start = offset as usize;
        self.references[start..].sort_unstable();
        let count = (self.references.len() - start) as u32;
        self.nodes.push(Node::leaf(offset, count));
    }

    /// The cheapest SAH plane, or `None` when no split is cheaper than a leaf.
    fn sah_plane(&self, events: &[Vec<u64>; 3], count: usize, cell: &Aabb) -> Option<Plane> {
        let extent = cell.extent();
        let area = cell.surface_area();
        if !(area > 0.0) || !area.is_finite() {
            return None;
        }
        let inverse_area = 1.0 / area;
        let o = self.options;
        let leaf_cost = o.intersection_cost * count as f32;
        let mut best: Option<(f32, Plane)> = None;
        for (axis, list) in events.iter().enumerate() {
            let (lo, hi) = (cell.min[axis], cell.max[axis]);
            if !(lo < hi) {
                continue;
            }
            let a = extent[(axis + 1) % 3];
            let b = extent[(axis + 2) % 3];
            let cap = a * b;
            let ring = a + b;
            let (mut left, mut right) = (0usize, count);
            let mut i = 0;
            while i < list.len() {
                let key = list[i] >> 32;
                // Counts of end, planar and start events at this position.
                let mut counts = [0usize; 4];
                while i < list.len() && list[i] >> 32 == key {
                    counts[event_kind(list[i]) as usize] += 1;
                    i += 1;
                }
                let [ends, planars, starts, _] = counts;
                let position = from_order_bits(key as u32);
                right -= planars + ends;
                if position > lo && position < hi {
                    let left_area = 2.0 * (cap + (position - lo) * ring);
                    let right_area = 2.0 * (cap + (hi - position) * ring);
                    let (pl, pr) = (left_area * inverse_area, right_area * inverse_area);
                    let cost = |nl: usize, nr: usize| {
                        let c = o.traversal_cost + o.intersection_cost * (pl * nl as f32 + pr * nr as f32);
                        if nl == 0 || nr == 0 {
                            c * o.empty_bonus
                        } else {
                            c
                        }
                    };
                    let with_left = cost(left + planars, right);
                    let with_right = cost(left, right + planars);
                    let (c, planar_left) =
                        if with_left <= with_right { (with_left, true) } else { (with_right, false) };
                    if best.is_none_or(|(b, _)| c < b) {
                        best = Some((c, Plane { axis, position, planar_left }));
                    }
                }
                left += starts + planars;
            }
        }
        best.filter(|&(c, _)| c < leaf_cost).map(|(_, p)| p)
    }

    /// Splits the node's events by `plane`: (left events, left count, right events, right count).
    fn split(&mut self, events: [Vec<u64>; 3], cell: &Aabb, plane: Plane) -> ([Vec<u64>; 3], usize, [Vec<u64>; 3], usize) {
        let p = plane.position;
        // Classify in one pass: a primitive's start event comes before its end event, so
        // the start sets "right" or "both" and the end may then say "left".
        for &e in &events[plane.axis] {
            let x = event_position(e);
            let prim = event_primitive(e) as usize;
            match event_kind(e) {
                START => self.side[prim] = if x >= p { Side::Right } else { Side::Both },
                END => {
                    if x <= p {
                        self.side[prim] = Side::Left;
                    }
                }
                _ => {
                    self.side[prim] = if x < p || (x == p && plane.planar_left) { Side::Left } else { Side::Right };
                }
            }
        }
        let mut straddling = Vec::new();
        let (mut left_count, mut right_count) = (0, 0);
        for &e in &events[0] {
            if event_kind(e) == END {
                continue;
            }
            let prim = event_primitive(e);
            match self.side[prim as usize] {
                Side::Left => left_count += 1,
                Side::Right => right_count += 1,
                Side::Both => straddling.push(prim),
            }
        }
        // Left events go to new lists; right events are compacted in place.
        let mut left: [Vec<u64>; 3] = Default::default();
        let mut right = events;
        for axis in 0..3 {
            let list = &mut right[axis];
            let mut l = Vec::with_capacity(list.len());
            let mut kept = 0;
            for i in 0..list.len() {
                let e = list[i];
                match self.side[event_primitive(e) as usize] {
                    Side::Left => l.push(e),
                    Side::Right => {
                        list[kept] = e;
                        kept += 1;
                    }
                    Side::Both => {}
                }
            }
            list.truncate(kept);
            left[axis] = l;
        }
        if !straddling.is_empty() {
            let mut left_cell = *cell;
            left_cell.max[plane.axis] = p;
            let mut right_cell = *cell;
            right_cell.min[plane.axis] = p;
            let mut new_left: [Vec<u64>; 3] = Default::default();
            let mut new_right: [Vec<u64>; 3] = Default::default();
            for &prim in &straddling {
                let primitive = &self.primitives[prim as usize];
                // A straddling primitive crosses the plane, so both parts are non-empty; if
                // rounding lost one, keep the primitive's box there (conservative).
                let own = primitive.bounds();
                for (child_cell, new, child_count) in
                    [(&left_cell, &mut new_left, &mut left_count), (&right_cell, &mut new_right, &mut right_count)]
                {
                    let b = primitive.clipped_bounds(child_cell).or_else(|| {
                        let b = own.intersection(*child_cell);
                        (!b.is_empty()).then_some(b)
                    });
                    if let Some(b) = b {
                        push_events(new, &b, prim);
                        *child_count += 1;
                    }
                }
            }
            for axis in 0..3 {
                merge_into(&mut left[axis], &mut new_left[axis]);
                merge_into(&mut right[axis], &mut new_right[axis]);
            }
        }
        (left, left_count, right, right_count)
    }
}

/// The children's count of useless splits: one more when at least half of the primitives
/// straddled the plane (went to both children).
fn next_stalled(stalled: usize, count: usize, left: usize, right: usize) -> usize {
    if 2 * (left + right) >= 3 * count {
        stalled + 1
    } else {
        0
    }
}

/// Sorts `extra` and merges it into the sorted `list` (in place, from the back).
fn merge_into(list: &mut Vec<u64>, extra: &mut [u64]) {
    if extra.is_empty() {
        return;
    }
    extra.sort_unstable();
    let old_len = list.len();
    list.resize(old_len + extra.len(), 0);
    let (mut i, mut j, mut k) = (old_len, extra.len(), list.len());
    while j > 0 {
        k -= 1;
        if i > 0 && list[i - 1] > extra[j - 1] {
            list[k] = list[i - 1];
            i -= 1;
        } else {
            list[k] = extra[j - 1];
            j -= 1;
        }
    }
}

/// The thesis' trivial split: the middle of the cell, on x, y, z in turn by depth (skipping
/// axes on which the cell is flat). `None` when the cell is a point.
fn spatial_median_plane(cell: &Aabb, depth: usize) -> Option<Plane> {
    (0..3).map(|i| (depth + i) % 3).find_map(|axis| {
        let (lo, hi) = (cell.min[axis], cell.max[axis]);
        let position = 0.5 * lo + 0.5 * hi;
        (position > lo && position < hi).then_some(Plane { axis, position, planar_left: true })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn event_packing_sorts_by_position_then_kind() {
        let mut e = [
            event(1.0, START, 5),
            event(-2.0, END, 1),
            event(1.0, END, 9),
            event(-0.0, PLANAR, 3),
            event(0.0, START, 2),
            event(1.0, PLANAR, 0),
        ];
        e.sort_unstable();
        let decoded: Vec<(f32, u64, u32)> = e.iter().map(|&e| (event_position(e), event_kind(e), event_primitive(e))).collect();
        assert_eq!(
            decoded,
            vec![(-2.0, END, 1), (0.0, PLANAR, 3), (0.0, START, 2), (1.0, END, 9), (1.0, PLANAR, 0), (1.0, START, 5)]
        );
    }

    #[test]
    fn clipping_a_triangle_to_a_cell_bounds_only_the_part_inside() {
        let tri = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(4.0, 0.0, 0.0), Vec3::new(0.0, 4.0, 0.0)];
        let cell = Aabb::new(Vec3::new(2.0, -1.0, -1.0), Vec3::new(5.0, 5.0, 1.0));
        let b = clip_triangle_bounds(&tri, &cell).unwrap();
        assert_eq!(b.min.x, 2.0);
        assert_eq!(b.max.x, 4.0);
        assert_eq!(b.min.z, 0.0);
        assert_eq!(b.max.z, 0.0, "planar bounds stay exact");
        assert!(b.max.y >= 2.0 && b.max.y < 2.0001, "{b:?}");
        let away = Aabb::new(Vec3::new(3.0, 3.0, -1.0), Vec3::new(5.0, 5.0, 1.0));
        assert!(clip_triangle_bounds(&tri, &away).is_none());
    }
}
