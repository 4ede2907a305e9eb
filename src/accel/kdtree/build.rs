//! Construction: the O(N log N) SAH build of Wald & Havran (2006) with perfect splits, the
//! binned SAH of Shevtsov, Soupikov & Kapustin (2007) and Wald (2007) for large nodes, and
//! the thesis' trivial spatial-median split.
//!
//! The build runs in two phases.
//!
//! * **Large nodes** (more than [`KdTreeOptions::binned_above`] primitives) hold an array of
//!   references: a primitive and its box clipped to the node's cell. With the SAH the plane
//!   is chosen among the boundaries of [`KdTreeOptions::sah_bins`] equal bins per axis
//!   ("min/max binning": one pass counts where each box begins and ends), so a large node
//!   costs linear time without any sorting. The references are then partitioned; those
//!   that straddle the plane are clipped to both child cells (perfect splits), as below.
//!   When the bins find no split cheaper than a leaf, the node goes to the exact phase,
//!   which decides.
//! * **Small nodes** run the exact sweep. The subtree's primitives get local indices
//!   `0..n` and three lists of events (one per axis), each sorted by (position, kind). An
//!   event is packed into a `u64`: the position's order-preserving bits, then the kind
//!   (end < planar < start), then the local primitive index, so that sorting the integers
//!   sorts the events. Splitting a node partitions its lists in order (primitives entirely
//!   on one side keep their events); primitives that straddle the plane are clipped to both
//!   child cells (Sutherland–Hodgman), their new events sorted and merged in. Nothing is
//!   sorted again, so every level costs linear time. The lists live on three stacks that
//!   are reused for the whole subtree (the node being split is on top; its children
//!   replace it, the right child's events below the left child's), so splitting allocates
//!   nothing.
//! * **Or, binned to the leaves** ([`KdTreeOptions::binned_to_leaves`]): the small nodes are
//!   binned like the large ones, with at most [`SMALL_NODE_BINS`] bins per axis, on one
//!   stack of references (the node being split on top, its children replacing it); a node
//!   whose bins find no plane cheaper than a leaf becomes a leaf. About twice as fast to
//!   build, for trees that trace a few per cent slower.
//!
//! The top levels build their two subtrees in parallel (rayon); the result does not depend
//! on the number of threads.

use glam::{Vec3, Vec3A, Vec4};
use rayon::prelude::*;

use super::node::{Node, MAX_NODE_INDEX};
use super::{block_layout, KdTreeOptions, SplitMethod, TriangleTest, BLOCK_LANES};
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
    // Sutherland–Hodgman, one cell plane at a time, between two buffers. Each edge runs from
    // `polygon[i]` to the next vertex, so every clip point is computed the same way whichever
    // buffer holds the polygon. Points in SIMD vectors: a clip point's three coordinates are
    // computed together by the same operations as one by one.
    let mut buffers = [[Vec3A::ZERO; 9]; 2];
    for (slot, &c) in buffers[0].iter_mut().zip(corners) {
        *slot = Vec3A::from(c);
    }
    let mut count = 3;
    let mut current = 0;
    let (own_min, own_max) = (own.min.to_array(), own.max.to_array());
    let (cell_min, cell_max) = (cell.min.to_array(), cell.max.to_array());
    for axis in 0..3 {
        for upper in [false, true] {
            // A plane the triangle does not reach out of cuts nothing off.
            if (upper && own_max[axis] <= cell_max[axis]) || (!upper && own_min[axis] >= cell_min[axis]) {
                continue;
            }
            let plane = if upper { cell_max[axis] } else { cell_min[axis] };
            let inside = |x: f32| if upper { x <= plane } else { x >= plane };
            let [from, to] = &mut buffers;
            let (polygon, out_polygon) = if current == 0 { (&*from, to) } else { (&*to, from) };
            let mut out = 0;
            let mut a = polygon[0];
            let mut a_x = a[axis];
            let mut ia = inside(a_x);
            for i in 0..count {
                let b = if i + 1 < count { polygon[i + 1] } else { polygon[0] };
                let b_x = b[axis];
                let ib = inside(b_x);
                if ia {
                    out_polygon[out] = a;
                    out += 1;
                }
                if ia != ib {
                    let s = (plane - a_x) / (b_x - a_x);
                    let mut p = a + s * (b - a);
                    p[axis] = plane;
                    out_polygon[out] = p;
                    out += 1;
                }
                (a, a_x, ia) = (b, b_x, ib);
            }
            count = out;
            current = 1 - current;
            if count == 0 {
                return None;
            }
        }
    }
    polygon_bounds(&buffers[current][..count], corners, limit)
}

/// The box of a clipped `polygon` (not empty) of the triangle `corners`, widened by a few
/// ulps of the triangle's coordinates where they were interpolated, then kept within
/// `limit` (the cell and the triangle's own box, which keeps exact planar bounds).
fn polygon_bounds(polygon: &[Vec3A], corners: &[Vec3; 3], limit: Aabb) -> Option<Aabb> {
    let (low, high) = polygon.iter().fold((polygon[0], polygon[0]), |(low, high), &p| (low.min(p), high.max(p)));
    let mut bounds = Aabb::new(low.into(), high.into());
    let magnitude = corners[0].abs().max(corners[1].abs()).max(corners[2].abs());
    let margin = magnitude * (8.0 * f32::EPSILON);
    bounds.min -= margin;
    bounds.max += margin;
    let bounds = bounds.intersection(limit);
    (!bounds.is_empty()).then_some(bounds)
}

/// [`clip_triangle_bounds`] of `corners` for both children of `cell` split by `plane`, in
/// one pass over the edges, when the triangle lies inside `cell` and crosses the plane:
/// then each child clips it by the plane alone, and both clips meet the same edges in the
/// same order, so one clip point serves both and the boxes are bit-identical to the two
/// clips'. `None` otherwise.
fn split_triangle_bounds(corners: &[Vec3; 3], cell: &Aabb, plane: &Plane) -> Option<[Option<Aabb>; 2]> {
    let own = Aabb::from_points(*corners);
    let (axis, p) = (plane.axis, plane.position);
    if !(own.min.cmpge(cell.min).all() && own.max.cmple(cell.max).all() && own.min[axis] < p && own.max[axis] > p) {
        return None;
    }
    let mut polygons = [[Vec3A::ZERO; 4]; 2];
    let mut counts = [0; 2];
    let mut a = Vec3A::from(corners[0]);
    for i in 0..3 {
        let b = Vec3A::from(corners[(i + 1) % 3]);
        let (a_x, b_x) = (a[axis], b[axis]);
        // Inside the left child: at or below the plane; the right: at or above.
        let (left_a, left_b, right_a, right_b) = (a_x <= p, b_x <= p, a_x >= p, b_x >= p);
        if left_a {
            polygons[0][counts[0]] = a;
            counts[0] += 1;
        }
        if right_a {
            polygons[1][counts[1]] = a;
            counts[1] += 1;
        }
        if left_a != left_b || right_a != right_b {
            let s = (p - a_x) / (b_x - a_x);
            let mut q = a + s * (b - a);
            q[axis] = p;
            if left_a != left_b {
                polygons[0][counts[0]] = q;
                counts[0] += 1;
            }
            if right_a != right_b {
                polygons[1][counts[1]] = q;
                counts[1] += 1;
            }
        }
        a = b;
    }
    let (left_cell, right_cell) = plane.children(cell);
    Some([(0, left_cell), (1, right_cell)].map(|(side, child)| {
        let limit = own.intersection(child);
        if limit.is_empty() || counts[side] == 0 {
            None
        } else {
            polygon_bounds(&polygons[side][..counts[side]], corners, limit)
        }
    }))
}

/// The parts of a primitive that straddles `plane` inside the two children of `cell`. A
/// straddling primitive crosses the plane, so both parts are non-empty; if rounding lost
/// one, the primitive's box clipped to that cell stands in for it (conservative).
fn straddler_parts(primitive: &BuildPrimitive, cell: &Aabb, plane: &Plane) -> [Option<Aabb>; 2] {
    let (left_cell, right_cell) = plane.children(cell);
    let parts = match primitive {
        BuildPrimitive::Triangle(corners) => split_triangle_bounds(corners, cell, plane),
        BuildPrimitive::Box(_) => None,
    }
    .unwrap_or_else(|| [left_cell, right_cell].map(|child| primitive.clipped_bounds(&child)));
    [(parts[0], left_cell), (parts[1], right_cell)].map(|(part, child)| {
        part.or_else(|| {
            let b = primitive.bounds().intersection(child);
            (!b.is_empty()).then_some(b)
        })
    })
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

impl Plane {
    /// The (left, right) halves of `cell`.
    fn children(&self, cell: &Aabb) -> (Aabb, Aabb) {
        let mut left = *cell;
        left.max[self.axis] = self.position;
        let mut right = *cell;
        right.min[self.axis] = self.position;
        (left, right)
    }

    /// Where a primitive whose box spans `lo..=hi` on the plane's axis goes.
    #[inline]
    fn side(&self, lo: f32, hi: f32) -> Side {
        let p = self.position;
        if hi < p || (hi == p && (lo < p || self.planar_left)) {
            Side::Left
        } else if lo >= p {
            Side::Right
        } else {
            Side::Both
        }
    }
}

/// The surface area heuristic of one cell on one axis.
struct AxisCost {
    lo: f32,
    hi: f32,
    /// Area of the faces perpendicular to the axis (one of them).
    cap: f32,
    /// Half the perimeter of those faces.
    ring: f32,
    /// 2 / the cell's surface area.
    scale: f32,
}

impl AxisCost {
    /// The heuristic of each axis of `cell`: `None` for an axis on which the cell is flat
    /// (or every axis when its area is zero or not finite).
    fn all(cell: &Aabb) -> [Option<Self>; 3] {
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
    fn probabilities(&self, position: f32) -> (f32, f32) {
        ((self.cap + (position - self.lo) * self.ring) * self.scale, (self.cap + (self.hi - position) * self.ring) * self.scale)
    }
}

/// Whether a node of `count` primitives, `triangles` of them triangles, is priced with blocks:
/// when at least 7 in 8 are triangles (a sphere or moving object among them is priced as a
/// triangle of a block, though it is tested alone).
fn mostly_triangles(triangles: usize, count: usize) -> bool {
    8 * triangles >= 7 * count
}

/// Leaf sizes whose price [`CostModel`] looks up instead of computing (at least; with blocks,
/// up to a block past [`KdTreeOptions::block_leaves_from`]).
const LEAF_COST_TABLE: usize = 128;

/// Blocks are priced only when leaves of at most this many primitives get them.
const PRICED_BLOCKS_FROM: usize = 65_536;

/// The SAH's costs: of a traversal step, and of testing a leaf of `n` primitives.
#[derive(Clone, Debug)]
struct CostModel {
    traversal: f32,
    intersection: f32,
    empty_bonus: f32,
    /// Leaves of at least this many primitives test them in SIMD blocks (`u32::MAX`: never,
    /// every primitive costs `intersection`).
    blocks_from: u32,
    /// The cost of testing one block.
    block: f32,
    /// [`CostModel::leaf`] of the smaller leaves.
    table: Vec<f32>,
    /// For more than 8 primitives: the cheapest price of a last chunk of `t` or more (up to a
    /// full block), by `t`.
    tail: [f32; BLOCK_LANES],
}

impl CostModel {
    /// The model of a node whose primitives are (mostly, see [`mostly_triangles`]) triangles
    /// or not: the leaves' block tests apply only to triangles, so a node with many other
    /// primitives counts every primitive as one test, as does every node when the leaves get
    /// no blocks (the projection test, or blocks only from more than 65,536 primitives).
    fn new(o: &KdTreeOptions, triangles: bool) -> Self {
        Self::covering(o, triangles, 0)
    }

    /// [`CostModel::new`] with the prices of leaves up to `largest` primitives in the table
    /// (when blocks are priced), so that a subtree's sweeps need no other rule.
    fn covering(o: &KdTreeOptions, triangles: bool, largest: usize) -> Self {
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
    /// up to a block with primitives that could be cut away (on the bunny's scene, the floor's
    /// two big triangles went into every leaf along the floor, and camera rays ran 1.6× slower).
    /// Looked up in the table; above it, full blocks plus the cheapest price of the last chunk.
    #[inline]
    fn leaf(&self, n: u32) -> f32 {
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
    fn split(&self, probabilities: (f32, f32), nl: usize, nr: usize) -> f32 {
        // Through u32 (exact: counts stay below 2^30): converting a usize to f32 takes a
        // branch on x86-64, a u32 one instruction.
        let (nl, nr) = (nl as u32, nr as u32);
        with_empty_bonus(self.split_before_bonus(probabilities, nl, nr), nl, nr, self.empty_bonus)
    }

    /// [`CostModel::split`] before the empty bonus (nondecreasing in each count).
    #[inline]
    fn split_before_bonus(&self, (pl, pr): (f32, f32), nl: u32, nr: u32) -> f32 {
        if self.blocks_from == u32::MAX {
            self.traversal + self.intersection * (pl * nl as f32 + pr * nr as f32)
        } else {
            self.traversal + (pl * self.leaf(nl) + pr * self.leaf(nr))
        }
    }
}

/// A split's cost `c` with the empty-space `bonus` applied when a child is empty.
#[inline(always)]
fn with_empty_bonus(c: f32, nl: u32, nr: u32, bonus: f32) -> f32 {
    if nl == 0 || nr == 0 {
        c * bonus
    } else {
        c
    }
}

/// The result of a build: nodes in depth-first order and the leaves' references.
pub(super) struct Built {
    pub nodes: Vec<Node>,
    pub references: Vec<u32>,
}

/// A primitive in a large node: its index and its box clipped to the node's cell.
#[derive(Clone, Copy, Debug)]
struct Reference {
    bounds: Aabb,
    primitive: u32,
}

/// What every subtree build reads.
struct Shared<'a> {
    primitives: &'a [BuildPrimitive],
    options: &'a KdTreeOptions,
    max_depth: usize,
    /// Whether every primitive is a triangle (then no node needs to count them).
    all_triangles: bool,
}

impl Shared<'_> {
    /// [`mostly_triangles`] of a node's references (without counting when every primitive
    /// is a triangle).
    fn mostly_triangles(&self, references: &[Reference]) -> bool {
        self.all_triangles || {
            let triangles =
                references.iter().filter(|r| matches!(self.primitives[r.primitive as usize], BuildPrimitive::Triangle(_))).count();
            mostly_triangles(triangles, references.len())
        }
    }
}

/// Builds the tree over `primitives` (at most [`MAX_PRIMITIVES`]) inside `root` (which
/// contains them all) to at most `max_depth` levels.
pub(super) fn build(primitives: &[BuildPrimitive], root: Aabb, options: &KdTreeOptions, max_depth: usize) -> Built {
    debug_assert!(primitives.len() <= MAX_PRIMITIVES);
    let references: Vec<Reference> = primitives
        .iter()
        .enumerate()
        .filter_map(|(index, p)| p.clipped_bounds(&root).map(|bounds| Reference { bounds, primitive: index as u32 }))
        .collect();
    let all_triangles = primitives.iter().all(|p| matches!(p, BuildPrimitive::Triangle(_)));
    let mut built = build_subtree(&Shared { primitives, options, max_depth, all_triangles }, references, root, 0, 0);
    built.nodes.shrink_to_fit();
    built.references.shrink_to_fit();
    built
}

/// Subtrees with more primitives than this are built in parallel (rayon) down to
/// [`PARALLEL_DEPTH`]; below, one thread builds the whole subtree.
const PARALLEL_PRIMITIVES: usize = 20_000;
const PARALLEL_DEPTH: usize = 6;

/// Builds the subtree of a node with local node and reference indices.
fn build_subtree(shared: &Shared<'_>, references: Vec<Reference>, cell: Aabb, depth: usize, stalled: usize) -> Built {
    let parallel = references.len() > PARALLEL_PRIMITIVES && depth < PARALLEL_DEPTH && rayon::current_num_threads() > 1;
    let plane = if parallel { large_plane(shared, &references, &cell, depth, stalled) } else { None };
    let Some(plane) = plane else {
        let mut builder = Builder::new(shared);
        // Room for about what the SAH builds (nodes and references about 2× and 3× the
        // primitives; reserved, not touched), so that the arrays are not moved as they grow.
        builder.nodes.reserve(2 * references.len());
        builder.references.reserve(3 * references.len());
        builder.large_node(references, cell, depth, stalled);
        return Built { nodes: builder.nodes, references: builder.references };
    };
    let count = references.len();
    let (left_references, right_references) = partition(shared.primitives, references, &cell, plane);
    let (left_cell, right_cell) = plane.children(&cell);
    let stalled = next_stalled(stalled, count, left_references.len(), right_references.len());
    let (left, right) = rayon::join(
        || build_subtree(shared, left_references, left_cell, depth + 1, stalled),
        || build_subtree(shared, right_references, right_cell, depth + 1, stalled),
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

/// The plane of a large node, or `None` to hand the node to the exact phase (which makes
/// the final choice, leaves included): at most [`KdTreeOptions::binned_above`] primitives,
/// a leaf by depth or count, or no binned plane cheaper than a leaf.
fn large_plane(shared: &Shared<'_>, references: &[Reference], cell: &Aabb, depth: usize, stalled: usize) -> Option<Plane> {
    let o = shared.options;
    if references.len() <= o.binned_above || references.len() <= o.min_leaf_primitives || depth >= shared.max_depth {
        return None;
    }
    match o.split {
        SplitMethod::Sah => {
            let model = CostModel::new(o, shared.mostly_triangles(references));
            binned_plane(references, cell, &model, o.sah_bins, &mut vec![0; 8 * o.sah_bins + 6], |n| model.leaf(n))
        }
        SplitMethod::SpatialMedian if stalled >= 3 => None,
        SplitMethod::SpatialMedian => spatial_median_plane(cell, depth),
    }
}

/// The cheapest plane among the boundaries of `bins` equal bins per axis, or `None` when
/// none is cheaper than a leaf. A box counts on the left of a boundary when the bin of its
/// minimum is below it, on the right when the bin of its maximum is not: the counts are
/// exact for boxes that do not end in the boundary's neighbouring bins, close otherwise.
/// `counts` (`8 · bins + 6` zeros) is scratch. `price(n)` is
/// [`CostModel::leaf`] of `n` (a faster rule when the caller has one). A split costs
/// [`CostModel::split`], the same operations four boundaries at a time; equal costs go to
/// the lower axis, then the lower boundary.
fn binned_plane(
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
/// [`KdTreeOptions::binned_above`] primitives.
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

/// Splits a large node's references by `plane` into (left, right); straddling primitives
/// are clipped to both child cells. The left references replace the node's in its own
/// buffer (each reference makes at most one left one, written no further than it was read),
/// so only the right child's buffer is new.
fn partition(primitives: &[BuildPrimitive], mut references: Vec<Reference>, cell: &Aabb, plane: Plane) -> (Vec<Reference>, Vec<Reference>) {
    let mut right = Vec::with_capacity(references.len() / 2 + references.len() / 8);
    let mut kept = 0;
    for i in 0..references.len() {
        let r = references[i];
        match plane.side(r.bounds.min[plane.axis], r.bounds.max[plane.axis]) {
            Side::Left => {
                references[kept] = r;
                kept += 1;
            }
            Side::Right => right.push(r),
            Side::Both => {
                let [l, rr] = straddler_parts(&primitives[r.primitive as usize], cell, &plane);
                if let Some(bounds) = l {
                    references[kept] = Reference { bounds, primitive: r.primitive };
                    kept += 1;
                }
                if let Some(bounds) = rr {
                    right.push(Reference { bounds, primitive: r.primitive });
                }
            }
        }
    }
    references.truncate(kept);
    (references, right)
}

/// One thread's builder: writes nodes and references of one subtree, and keeps the exact
/// phase's buffers from one small subtree to the next.
struct Builder<'a> {
    shared: &'a Shared<'a>,
    nodes: Vec<Node>,
    references: Vec<u32>,
    /// Global primitive index by local index, for the current exact subtree.
    globals: Vec<u32>,
    /// The primitives by local index, for the current exact subtree: a copy, so that the
    /// clipping of straddlers reads a subtree-sized array instead of the scene's.
    locals: Vec<BuildPrimitive>,
    /// Classification by local index during a split.
    side: Vec<Side>,
    /// The event stacks, one per axis: every pending node's sorted events, the node being
    /// split on top.
    events: [Vec<u64>; 3],
    /// Scratch of a split: straddling primitives (local), the left and right child's events
    /// as they are merged (lengths only grow), the straddlers' new events for the left and
    /// the right child.
    straddling: Vec<u32>,
    kept_left: Vec<u64>,
    kept_right: Vec<u64>,
    new_events: [[Vec<u64>; 3]; 2],
    /// The cost model of the current exact subtree.
    model: CostModel,
    /// Scratch of the SAH search.
    chunks: Vec<SweepChunk>,
    /// The binned-to-the-leaves build's stack of references (the node being split on top)
    /// and, during a split, the left child's references.
    arena: Vec<Reference>,
    left_references: Vec<Reference>,
}

impl<'a> Builder<'a> {
    fn new(shared: &'a Shared<'a>) -> Self {
        Self {
            shared,
            nodes: Vec::new(),
            references: Vec::new(),
            globals: Vec::new(),
            locals: Vec::new(),
            side: Vec::new(),
            events: Default::default(),
            straddling: Vec::new(),
            kept_left: Vec::new(),
            kept_right: Vec::new(),
            new_events: Default::default(),
            model: CostModel::new(shared.options, false),
            chunks: Default::default(),
            arena: Vec::new(),
            left_references: Vec::new(),
        }
    }

    /// Builds the subtree of a node of the large-node phase.
    fn large_node(&mut self, references: Vec<Reference>, cell: Aabb, depth: usize, stalled: usize) {
        let Some(plane) = large_plane(self.shared, &references, &cell, depth, stalled) else {
            if self.shared.options.binned_to_leaves && self.shared.options.split == SplitMethod::Sah {
                self.model = CostModel::covering(self.shared.options, self.shared.mostly_triangles(&references), references.len());
                debug_assert!(self.arena.is_empty());
                self.arena.extend_from_slice(&references);
                drop(references);
                self.binned_node(0, cell, depth);
            } else {
                self.exact_subtree(&references, cell, depth, stalled);
            }
            return;
        };
        let count = references.len();
        let (left, right) = partition(self.shared.primitives, references, &cell, plane);
        let (left_cell, right_cell) = plane.children(&cell);
        let stalled = next_stalled(stalled, count, left.len(), right.len());
        let index = self.nodes.len();
        self.nodes.push(Node::leaf(0, 0)); // replaced below
        self.large_node(left, left_cell, depth + 1, stalled);
        self.nodes[index] = Node::inner(plane.axis, plane.position, self.nodes.len() as u32);
        self.large_node(right, right_cell, depth + 1, stalled);
    }

    /// Builds a node of the binned-to-the-leaves build whose references are on top of the
    /// arena from `start` on; returns with the arena cut back to `start`.
    fn binned_node(&mut self, start: usize, cell: Aabb, depth: usize) {
        let o = self.shared.options;
        let count = self.arena.len() - start;
        let plane = if depth >= self.shared.max_depth
            || count <= o.min_leaf_primitives
            || self.nodes.len() + 2 >= MAX_NODE_INDEX as usize
            || self.references.len() + 2 * count >= u32::MAX as usize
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
        // The right references are compacted in place, the left ones gathered aside (each
        // reference makes at most one of each, so the right ones never outrun the reading);
        // then the left ones go on top.
        lefts.clear();
        let mut kept = start;
        for i in start..start + count {
            let r = arena[i];
            match plane.side(r.bounds.min[plane.axis], r.bounds.max[plane.axis]) {
                Side::Left => lefts.push(r),
                Side::Right => {
                    arena[kept] = r;
                    kept += 1;
                }
                Side::Both => {
                    let [l, rr] = straddler_parts(&primitives[r.primitive as usize], &cell, &plane);
                    if let Some(bounds) = l {
                        lefts.push(Reference { bounds, primitive: r.primitive });
                    }
                    if let Some(bounds) = rr {
                        arena[kept] = Reference { bounds, primitive: r.primitive };
                        kept += 1;
                    }
                }
            }
        }
        arena.truncate(kept);
        let left_start = kept;
        arena.extend_from_slice(lefts);
        let (left_cell, right_cell) = plane.children(&cell);
        let index = self.nodes.len();
        self.nodes.push(Node::leaf(0, 0)); // replaced below
        self.binned_node(left_start, left_cell, depth + 1);
        self.nodes[index] = Node::inner(plane.axis, plane.position, self.nodes.len() as u32);
        self.binned_node(start, right_cell, depth + 1);
    }

    /// Builds the subtree of `references` by the exact sweep.
    fn exact_subtree(&mut self, references: &[Reference], cell: Aabb, depth: usize, stalled: usize) {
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
        self.node([0; 3], references.len(), cell, depth, stalled);
    }

    /// The plane to split an exact-phase node at (with the children's primitive counts when
    /// known), or `None` for a leaf. The node's events
    /// are `events[axis][starts[axis]..]`. `stalled` counts the levels above whose split
    /// kept every primitive on both sides.
    fn choose_plane(
        &mut self,
        starts: [usize; 3],
        count: usize,
        cell: &Aabb,
        depth: usize,
        stalled: usize,
    ) -> Option<(Plane, Option<[usize; 2]>)> {
        let o = self.shared.options;
        if depth >= self.shared.max_depth
            || count <= o.min_leaf_primitives
            || count == 0
            // Keep every index representable (never reached in practice).
            || self.nodes.len() + 2 >= MAX_NODE_INDEX as usize
            || self.references.len() + 2 * count >= u32::MAX as usize
        {
            None
        } else {
            match o.split {
                SplitMethod::Sah => {
                    let Self { events, model, chunks, .. } = self;
                    let lists: [&[u64]; 3] = std::array::from_fn(|axis| &events[axis][starts[axis]..]);
                    sah_plane(lists, count, cell, model, chunks).map(|(p, counts)| (p, Some(counts)))
                }
                // Three useless splits in a row (one per axis, each cutting through at least
                // half of the primitives): they overlap most of the cell (e.g. moving
                // objects' boxes); more splits would mostly copy them.
                SplitMethod::SpatialMedian if stalled >= 3 => None,
                SplitMethod::SpatialMedian => spatial_median_plane(cell, depth).map(|p| (p, None)),
            }
        }
    }

    /// Builds the exact-phase node whose events are on top of the stacks from `starts` on;
    /// returns with the stacks cut back to `starts`.
    fn node(&mut self, starts: [usize; 3], count: usize, cell: Aabb, depth: usize, stalled: usize) {
        let Some((plane, counts)) = self.choose_plane(starts, count, &cell, depth, stalled) else {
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
                    self.node(starts, count, right_cell, depth + 1, stalled);
                } else {
                    self.nodes.push(Node::leaf(0, 0)); // replaced below
                    self.node(starts, count, left_cell, depth + 1, stalled);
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
        // The left child's events are on top; the right child's lie below them, from `starts`.
        self.node(left_starts, left_count, left_cell, depth + 1, stalled);
        self.nodes[index] = Node::inner(plane.axis, plane.position, self.nodes.len() as u32);
        self.node(starts, right_count, right_cell, depth + 1, stalled);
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
) -> Option<(Plane, [usize; 2])> {
    // Block prices of a node whose every count is in the table (each exact subtree's table
    // covers its size) are read from it directly, the same arithmetic as
    // `CostModel::split_before_bonus` without its branches; every other node takes that rule.
    if let Some(prices) = model.table.get(..=count).filter(|_| model.blocks_from != u32::MAX) {
        let t = model.traversal;
        sah_plane_with(lists, count, cell, model, chunks, |(pl, pr), nl, nr| t + (pl * prices[nl as usize] + pr * prices[nr as usize]))
    } else {
        sah_plane_with(lists, count, cell, model, chunks, |probabilities, nl, nr| model.split_before_bonus(probabilities, nl, nr))
    }
}

/// Events per chunk of the bounded search's first pass (extended to the end of a position).
const SWEEP_CHUNK: usize = 32;

/// Nodes of at least this many primitives are searched by branch and bound; smaller ones by
/// one sweep of every event (their chunks' bounds are too loose to pay for the first pass: in
/// the 1M build, bounds made nodes of 8–31 primitives sweep 19 % slower and 32–127 8 % slower,
/// larger ones 2–3× faster; from 64, 128 or 256 on the build took 1.95, 1.96–1.98 and 1.98 s).
const BOUNDED_SWEEP_FROM: usize = 64;

/// A run of one axis' events (whole positions) and a lower bound of its candidates' costs.
#[derive(Clone, Copy, Debug)]
struct SweepChunk {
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
    split: impl Fn((f32, f32), u32, u32) -> f32,
) -> Option<(Plane, [usize; 2])> {
    let leaf = model.leaf(count as u32);
    let costs = AxisCost::all(cell);
    let mut best = Candidate { cost: leaf, axis: usize::MAX, key: 0, planar_left: true, counts: [0; 2] };
    if count < BOUNDED_SWEEP_FROM {
        for (axis, list) in lists.iter().enumerate() {
            if let Some(cost) = &costs[axis] {
                sweep_axis(list, (0, count as u32), cost, axis, model.empty_bonus, &mut best, &split);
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
        sweep_axis(events, (chunk.left, chunk.right), cost, chunk.axis, model.empty_bonus, best, &split);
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
/// planar primitives on the cheaper side (left on a tie); a candidate replaces `best` when
/// cheaper, or as cheap on a lower axis or at a lower position.
#[inline(always)]
fn sweep_axis(
    list: &[u64],
    (left, right): (u32, u32),
    cost: &AxisCost,
    axis: usize,
    empty_bonus: f32,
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
        if position > cost.lo && position < cost.hi {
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

/// The children's count of useless splits: one more when at least half of the primitives
/// straddled the plane (went to both children).
fn next_stalled(stalled: usize, count: usize, left: usize, right: usize) -> usize {
    if 2 * (left + right) >= 3 * count {
        stalled + 1
    } else {
        0
    }
}

/// Sorts `events` by position and kind, the order the build needs: among events of equal
/// position and kind, the order of their primitives changes no count, no plane and (with
/// each leaf's references sorted) no part of the tree. Up to 256 events by the standard sort
/// (of the whole key); longer lists by a stable least-significant-digit radix sort over the 34
/// bits above the primitive index in three passes of 11, 11 and 12 bits (a general radix sort
/// of `u64` would make eight byte passes), a pass skipped when every event has the same digit.
fn sort_events(events: &mut Vec<u64>) {
    const DIGITS: [(u32, usize); 3] = [(PRIMITIVE_BITS, 11), (PRIMITIVE_BITS + 11, 11), (PRIMITIVE_BITS + 22, 12)];
    if events.len() <= 256 {
        events.sort_unstable();
        return;
    }
    let mut counts = [vec![0u32; 1 << 11], vec![0u32; 1 << 11], vec![0u32; 1 << 12]];
    for &e in events.iter() {
        for (count, &(shift, bits)) in counts.iter_mut().zip(&DIGITS) {
            count[((e >> shift) as usize) & ((1 << bits) - 1)] += 1;
        }
    }
    let mut scratch = vec![0u64; events.len()];
    for (count, &(shift, bits)) in counts.iter_mut().zip(&DIGITS) {
        if count.iter().any(|&c| c as usize == events.len()) {
            continue;
        }
        // Counts to starting offsets.
        let mut offset = 0;
        for c in count.iter_mut() {
            (*c, offset) = (offset, offset + *c);
        }
        for &e in events.iter() {
            let slot = &mut count[((e >> shift) as usize) & ((1 << bits) - 1)];
            scratch[*slot as usize] = e;
            *slot += 1;
        }
        std::mem::swap(events, &mut scratch);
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

    /// A xorshift generator from `seed`.
    fn xorshift(mut state: u64) -> impl FnMut() -> u64 {
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        }
    }

    /// A random box in `cell` with corners on a grid of `grid` steps per axis (shared
    /// positions, boxes reaching the cell's faces), one in five flat on an axis; or, when
    /// `near_full`, a box that nearly fills the cell.
    fn grid_box(next: &mut impl FnMut() -> u64, cell: &Aabb, grid: f32, near_full: bool) -> Aabb {
        let mut b = Aabb::EMPTY;
        for corner in 0..2 {
            let mut t = Vec3::new((next() % 1001) as f32, (next() % 1001) as f32, (next() % 1001) as f32) / 1000.0;
            if near_full {
                t = if corner == 0 { t * 0.05 } else { Vec3::ONE - t * 0.05 };
            }
            b = b.grow(cell.min + ((t * grid).round() / grid) * cell.extent());
        }
        if !near_full && next() % 5 == 0 {
            let axis = (next() % 3) as usize;
            b.max[axis] = b.min[axis];
        }
        b
    }

    /// The one-pass clip of a triangle inside its cell gives both children the boxes of
    /// two separate clips, bit for bit, including vertices on the plane.
    #[test]
    fn splitting_a_triangle_in_one_pass_matches_two_clips() {
        let mut next = xorshift(0x1234_5678_9abc_def1u64);
        let cell = Aabb::new(Vec3::new(-1.0, 2.0, -3.0), Vec3::new(1.5, 2.5, 0.0));
        let (mut fast, mut other) = (0, 0);
        for round in 0..20_000 {
            // Corners on a coarse grid in (or, one time in four, around) the cell, so that
            // corners on the plane occur.
            let grow = if round % 4 == 0 { 0.3 } else { 0.0 };
            let corner = |next: &mut dyn FnMut() -> u64| {
                let t = Vec3::new((next() % 9) as f32, (next() % 9) as f32, (next() % 9) as f32) / 8.0;
                cell.min - Vec3::splat(grow) + t * (cell.extent() + Vec3::splat(2.0 * grow))
            };
            let corners = [corner(&mut next), corner(&mut next), corner(&mut next)];
            let axis = (next() % 3) as usize;
            let position = cell.min[axis] + cell.extent()[axis] * ((1 + next() % 7) as f32 / 8.0);
            let plane = Plane { axis, position, planar_left: true };
            let (left_cell, right_cell) = plane.children(&cell);
            let separate = [clip_triangle_bounds(&corners, &left_cell), clip_triangle_bounds(&corners, &right_cell)];
            match split_triangle_bounds(&corners, &cell, &plane) {
                Some(parts) => {
                    fast += 1;
                    let bits = |b: Option<Aabb>| b.map(|b| (b.min.to_array().map(f32::to_bits), b.max.to_array().map(f32::to_bits)));
                    assert_eq!(parts.map(bits), separate.map(bits), "{corners:?} split at {position} on {axis}");
                }
                None => other += 1,
            }
        }
        assert!(fast > 2_000 && other > 2_000, "{fast} one-pass, {other} not");
    }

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
        let mut next = xorshift(0x2545_f491_4f6c_dd1du64);
        for _ in 0..100_000 {
            let state = next();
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
        let mut next = xorshift(0x9e37_79b9_7f4a_7c15u64);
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
            let count = [1, 3, 9, 40, 300, 3000][round % 6] + (next() % 7) as usize;
            let bins = [2, 3, 4, 5, 8, 13, 32, 128, 1000][round % 9];
            let grid = [4, 32, 1000][round % 3] as f32;
            let near_full = round % 5 == 4;
            let references: Vec<Reference> = (0..count)
                .map(|primitive| Reference { bounds: grid_box(&mut next, &cell, grid, near_full), primitive: primitive as u32 })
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
        assert_eq!(decoded, vec![(-2.0, END, 1), (0.0, PLANAR, 3), (0.0, START, 2), (1.0, END, 9), (1.0, PLANAR, 0), (1.0, START, 5)]);
    }

    #[test]
    fn the_event_sort_orders_positions_and_kinds() {
        // Positions of both signs with many repeats, every kind, shuffled primitive indices.
        let mut next = xorshift(0x2545_f491_4f6c_dd1du64);
        for len in [0, 1, 200, 257, 5000] {
            let mut events: Vec<u64> = (0..len)
                .map(|i| {
                    let position = ((next() % 64) as f32 - 32.0) * 0.37;
                    event(position, next() % 3, i as u32 ^ 0x155)
                })
                .collect();
            let mut expected = events.clone();
            sort_events(&mut events);
            assert!(events.windows(2).all(|w| w[0] >> PRIMITIVE_BITS <= w[1] >> PRIMITIVE_BITS), "{len}");
            events.sort_unstable();
            expected.sort_unstable();
            assert_eq!(events, expected, "a permutation");
        }
        // Every event at one position and kind: the passes are skipped, the order kept.
        let mut same: Vec<u64> = (0..1000).rev().map(|i| event(1.5, START, i)).collect();
        let before = same.clone();
        sort_events(&mut same);
        assert_eq!(same, before);
    }

    #[test]
    fn the_bounded_search_finds_the_plane_of_the_full_sweep() {
        // Random nodes of 64 to 3,000 boxes in a cell: positions on a coarse grid (many shared
        // positions, boxes flat on an axis, boxes reaching the cell's faces), every cost model.
        let mut next = xorshift(0x9e37_79b9_7f4a_7c15u64);
        let cell = Aabb::new(Vec3::new(-4.0, -2.0, 0.0), Vec3::new(4.0, 6.0, 1.0));
        let base = KdTreeOptions::default();
        let models = [
            CostModel::covering(&base, true, 3000),
            CostModel::covering(&KdTreeOptions { empty_bonus: 1.0, ..base }, true, 3000),
            CostModel::covering(&KdTreeOptions { empty_bonus: 0.5, block_intersection_cost: Some(30.0), ..base }, true, 3000),
            CostModel::covering(&base, false, 3000),
            CostModel::new(&base, true),
        ];
        let (mut splits, mut leaves) = (0, 0);
        for round in 0..300 {
            let count = [BOUNDED_SWEEP_FROM, 100, 700, 3000][round % 4] + (next() % 50) as usize;
            let grid = [4, 32, 1000][round % 3] as f32;
            let mut events: [Vec<u64>; 3] = Default::default();
            for primitive in 0..count {
                // Every fifth node: boxes that nearly fill the cell (no split pays: a leaf).
                let b = grid_box(&mut next, &cell, grid, round % 5 == 4);
                push_events(&mut events, &b, primitive as u32);
            }
            events.iter_mut().for_each(|list| list.sort_unstable());
            let lists: [&[u64]; 3] = std::array::from_fn(|axis| events[axis].as_slice());
            for model in &models {
                let bounded = sah_plane(lists, count, &cell, model, &mut Vec::new());
                // The full sweep, axes in order, the first of equal costs kept.
                let mut best = Candidate { cost: f32::INFINITY, axis: usize::MAX, key: 0, planar_left: true, counts: [0; 2] };
                for (axis, list) in lists.iter().enumerate() {
                    let cost = AxisCost::all(&cell).into_iter().nth(axis).flatten().unwrap();
                    let split = |probabilities, nl, nr| model.split_before_bonus(probabilities, nl, nr);
                    sweep_axis(list, (0, count as u32), &cost, axis, model.empty_bonus, &mut best, &split);
                }
                let full = best.plane(model.leaf(count as u32));
                let key = |r: Option<(Plane, [usize; 2])>| r.map(|(p, c)| (p.axis, p.position.to_bits(), p.planar_left, c));
                assert_eq!(key(bounded), key(full), "round {round}, {count} boxes, grid {grid}");
                if full.is_some() {
                    splits += 1;
                } else {
                    leaves += 1;
                }
            }
        }
        assert!(splits > 100 && leaves > 10, "{splits} splits, {leaves} leaves: both outcomes covered");
    }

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
        let (left, right) = partition(&primitives, references, &cell, plane);
        assert_eq!((left.len(), right.len()), (5, 5));
        assert!(left.iter().all(|r| r.bounds.max.x < 5.0) && right.iter().all(|r| r.bounds.min.x > 5.0));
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
