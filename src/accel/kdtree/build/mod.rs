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
//!   binned like the large ones, with at most [`binned::SMALL_NODE_BINS`] bins per axis, on one
//!   stack of references (the node being split on top, its children replacing it); a node
//!   whose bins find no plane cheaper than a leaf becomes a leaf. About twice as fast to
//!   build, for trees that trace a few per cent slower.
//!
//! The top levels build their two subtrees in parallel (rayon); the result does not depend
//! on the number of threads.
//!
//! Files: [`clipping`] (a primitive's part inside a cell, a straddler's two parts),
//! [`events`] (the packed events and their sort), [`cost_model`] (the SAH's prices),
//! [`binned`] (the binned search and the binned-to-the-leaves build), [`exact_sweep`] (the
//! exact phase and its search); this file the entry point, the large-node phase and what
//! the phases share (references, planes, the partition of a node's references).

use glam::Vec3;

use super::node::{Node, MAX_NODE_INDEX};
use super::{KdTreeOptions, SplitMethod};
use crate::math::Aabb;

mod binned;
mod clipping;
mod cost_model;
mod events;
mod exact_sweep;

use binned::binned_plane;
pub(super) use clipping::clip_triangle_bounds;
use clipping::straddler_parts;
use cost_model::{mostly_triangles, CostModel};
pub(super) use events::MAX_PRIMITIVES;
use exact_sweep::SweepChunk;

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

/// A node's allowance of references ([`KdTreeOptions::reference_budget`]): never below
/// the node's own references.
#[derive(Clone, Copy, Debug)]
pub(super) struct Budget(f64);

impl Budget {
    /// Whether any split of a node of `count` references stays within it: a split makes at
    /// most twice the references.
    fn allows_any(self, count: usize) -> bool {
        (2 * count) as f64 <= self.0
    }

    /// The most references a split's children may hold together.
    fn limit(self) -> u32 {
        self.0.min(f64::from(u32::MAX)) as u32
    }

    /// The children's shares, in proportion to their references.
    fn shares(self, left: usize, right: usize) -> (Budget, Budget) {
        let total = (left + right).max(1) as f64;
        (Budget(self.0 * left as f64 / total), Budget(self.0 * right as f64 / total))
    }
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
    let budget = Budget(options.reference_budget.map_or(f64::INFINITY, |b| f64::from(b) * references.len() as f64));
    let mut built = build_subtree(&Shared { primitives, options, max_depth, all_triangles }, references, root, 0, 0, budget);
    built.nodes.shrink_to_fit();
    built.references.shrink_to_fit();
    built
}

/// Subtrees with more primitives than this are built in parallel (rayon) down to
/// [`PARALLEL_DEPTH`]; below, one thread builds the whole subtree.
const PARALLEL_PRIMITIVES: usize = 20_000;
const PARALLEL_DEPTH: usize = 6;

/// Builds the subtree of a node with local node and reference indices.
fn build_subtree(shared: &Shared<'_>, references: Vec<Reference>, cell: Aabb, depth: usize, stalled: usize, budget: Budget) -> Built {
    let parallel = references.len() > PARALLEL_PRIMITIVES && depth < PARALLEL_DEPTH && rayon::current_num_threads() > 1;
    let plane = if parallel { large_plane(shared, &references, &cell, depth, stalled, budget) } else { None };
    let Some(plane) = plane else {
        let mut builder = Builder::new(shared);
        // Room for about what the SAH builds (nodes and references about 2× and 3× the
        // primitives; reserved, not touched), so that the arrays are not moved as they grow.
        builder.nodes.reserve(2 * references.len());
        builder.references.reserve(3 * references.len());
        builder.large_node(references, cell, depth, stalled, budget);
        return Built { nodes: builder.nodes, references: builder.references };
    };
    let count = references.len();
    let (left_references, right_references) = split_references(shared.primitives, references, &cell, plane);
    let (left_cell, right_cell) = plane.children(&cell);
    let stalled = next_stalled(stalled, count, left_references.len(), right_references.len());
    let (left_budget, right_budget) = budget.shares(left_references.len(), right_references.len());
    let (left, right) = rayon::join(
        || build_subtree(shared, left_references, left_cell, depth + 1, stalled, left_budget),
        || build_subtree(shared, right_references, right_cell, depth + 1, stalled, right_budget),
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
/// a leaf by depth or count, an allowance that not every split fits in, or no binned plane
/// cheaper than a leaf.
fn large_plane(shared: &Shared<'_>, references: &[Reference], cell: &Aabb, depth: usize, stalled: usize, budget: Budget) -> Option<Plane> {
    let o = shared.options;
    if references.len() <= o.binned_above
        || references.len() <= o.min_leaf_primitives
        || depth >= shared.max_depth
        || !budget.allows_any(references.len())
    {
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

/// A child of a split node.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Child {
    Left,
    Right,
}

/// Splits a large node's references by `plane` into (left, right); straddling primitives
/// are clipped to both child cells. The left references replace the node's in its own
/// buffer, so only the right child's buffer is new.
fn split_references(
    primitives: &[BuildPrimitive],
    mut references: Vec<Reference>,
    cell: &Aabb,
    plane: Plane,
) -> (Vec<Reference>, Vec<Reference>) {
    let mut right = Vec::with_capacity(references.len() / 2 + references.len() / 8);
    partition(primitives, &mut references, 0, cell, &plane, Child::Left, &mut right);
    (references, right)
}

/// Splits the references `references[start..]` of a node in `cell` by `plane`, keeping their
/// order; straddling primitives are clipped to both child cells (perfect splits). The
/// references of the child `stays` replace the node's in place, and `references` then ends
/// after them (each reference makes at most one of each child's, so none is written
/// beyond where it was read); the other child's are pushed onto `moved`. Inlined, so that
/// `stays` is a constant in each caller's loop.
#[inline(always)]
fn partition(
    primitives: &[BuildPrimitive],
    references: &mut Vec<Reference>,
    start: usize,
    cell: &Aabb,
    plane: &Plane,
    stays: Child,
    moved: &mut Vec<Reference>,
) {
    let mut kept = start;
    for i in start..references.len() {
        let r = references[i];
        let side = plane.side(r.bounds.min[plane.axis], r.bounds.max[plane.axis]);
        if side == Side::Both {
            let [left, right] = straddler_parts(&primitives[r.primitive as usize], cell, plane);
            let (stay, go) = match stays {
                Child::Left => (left, right),
                Child::Right => (right, left),
            };
            if let Some(bounds) = stay {
                references[kept] = Reference { bounds, primitive: r.primitive };
                kept += 1;
            }
            if let Some(bounds) = go {
                moved.push(Reference { bounds, primitive: r.primitive });
            }
        } else if (side == Side::Left) == (stays == Child::Left) {
            // A reference on one side moves as it is, not through a pair of parts like the
            // straddlers' (see docs/kdtree.md, section "Binned to the leaves").
            references[kept] = r;
            kept += 1;
        } else {
            moved.push(r);
        }
    }
    references.truncate(kept);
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

    /// Whether a node of `count` references must become a leaf so that every node and
    /// reference index stays representable (never reached in practice).
    fn indices_exhausted(&self, count: usize) -> bool {
        self.nodes.len() + 2 >= MAX_NODE_INDEX as usize || self.references.len() + 2 * count >= u32::MAX as usize
    }

    /// Builds the subtree of a node of the large-node phase.
    fn large_node(&mut self, references: Vec<Reference>, cell: Aabb, depth: usize, stalled: usize, budget: Budget) {
        let Some(plane) = large_plane(self.shared, &references, &cell, depth, stalled, budget) else {
            if self.shared.options.binned_to_leaves && self.shared.options.split == SplitMethod::Sah {
                self.model = CostModel::covering(self.shared.options, self.shared.mostly_triangles(&references), references.len());
                debug_assert!(self.arena.is_empty());
                self.arena.extend_from_slice(&references);
                drop(references);
                self.binned_node(0, cell, depth, budget);
            } else {
                self.exact_subtree(&references, cell, depth, stalled, budget);
            }
            return;
        };
        let count = references.len();
        let (left, right) = split_references(self.shared.primitives, references, &cell, plane);
        let (left_cell, right_cell) = plane.children(&cell);
        let stalled = next_stalled(stalled, count, left.len(), right.len());
        let (left_budget, right_budget) = budget.shares(left.len(), right.len());
        let index = self.nodes.len();
        self.nodes.push(Node::leaf(0, 0)); // replaced below
        self.large_node(left, left_cell, depth + 1, stalled, left_budget);
        self.nodes[index] = Node::inner(plane.axis, plane.position, self.nodes.len() as u32);
        self.large_node(right, right_cell, depth + 1, stalled, right_budget);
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

/// The thesis' trivial split: the middle of the cell, on x, y, z in turn by depth (skipping
/// axes on which the cell is flat). `None` when the cell is a point.
fn spatial_median_plane(cell: &Aabb, depth: usize) -> Option<Plane> {
    (0..3).map(|i| (depth + i) % 3).find_map(|axis| {
        let (lo, hi) = (cell.min[axis], cell.max[axis]);
        let position = 0.5 * lo + 0.5 * hi;
        (position > lo && position < hi).then_some(Plane { axis, position, planar_left: true })
    })
}

/// What the unit tests of the build's parts share.
#[cfg(test)]
mod testing {
    use glam::Vec3;

    use crate::math::Aabb;
    use crate::testkit::scenes::TestRng;

    /// A random box in `cell` with corners on a grid of `grid` steps per axis (shared
    /// positions, boxes reaching the cell's faces), one in five flat on an axis; or, when
    /// `near_full`, a box that nearly fills the cell.
    pub(super) fn grid_box(rng: &mut TestRng, cell: &Aabb, grid: f32, near_full: bool) -> Aabb {
        let mut b = Aabb::EMPTY;
        for corner in 0..2 {
            let mut t = Vec3::new(rng.below(1001) as f32, rng.below(1001) as f32, rng.below(1001) as f32) / 1000.0;
            if near_full {
                t = if corner == 0 { t * 0.05 } else { Vec3::ONE - t * 0.05 };
            }
            b = b.grow(cell.min + ((t * grid).round() / grid) * cell.extent());
        }
        if !near_full && rng.below(5) == 0 {
            let axis = rng.below(3);
            b.max[axis] = b.min[axis];
        }
        b
    }
}
