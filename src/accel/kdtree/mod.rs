//! The thesis' kd-tree: an axis-aligned BSP tree built by the surface area heuristic with
//! perfect splits in O(N log N) (Wald & Havran 2006), or by the trivial spatial median;
//! compact 8-byte nodes in depth-first order; iterative front-to-back traversal with a
//! fixed-size stack.
//!
//! [`KdTree`] owns everything it traverses (triangle corners or the projection test's
//! coefficients, spheres, primitive ids, copies of moving objects): it can outlive the
//! [`Geometry`] it was built from. A moving object's primitives are bounded by their boxes
//! over the whole shutter interval ([`Geometry::primitive_bounds`]) and tested exactly at
//! the ray's time, in object space, with the watertight test (whatever
//! [`KdTreeOptions::triangle_test`] says), exactly as [`Geometry::intersect_primitive`].
//! It reports the same [`Hit`]s as the list backend: the same closest primitive (equal-`t`
//! ties go to the smallest [`PrimitiveId`], as in the list), the same `t`, `u`, `v` with the
//! watertight test.

// `!(x > 0.0)` is meant throughout the tree's code: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod build;
mod bundle;
mod node;
mod packet;
mod traverse;

use std::collections::HashSet;
use std::time::Instant;

use glam::Vec3;

pub use node::Node;

use arrayvec::ArrayVec;

use crate::accel::{Accelerator, PACKET_LANES};
use crate::geometry::triangle::{self, ProjectionTriangle, TriangleBlock, WatertightRay, BLOCK_LANES};
use crate::geometry::{sphere, Geometry, Hit, Object, PrimitiveId, Shape};
use crate::math::{Aabb, Ray};
use build::BuildPrimitive;

/// The deepest tree the traversal stack supports; deeper `max_depth` settings are clamped.
pub const MAX_DEPTH: usize = 60;

/// The most bins per axis [`KdTreeOptions::sah_bins`] may ask for.
pub const MAX_SAH_BINS: usize = 4096;

/// How inner nodes choose their split plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SplitMethod {
    /// The surface area heuristic over the (clipped) primitive bounds, with perfect splits;
    /// a node becomes a leaf when no split is cheaper than intersecting all its primitives.
    Sah,
    /// The thesis' trivial split: the middle of the cell, cycling the axes x, y, z by
    /// depth; a node becomes a leaf at the maximum depth or minimum count, or after three
    /// splits in a row that each cut through at least half of the primitives (primitives
    /// overlapping most of the cell, which further splits would mostly copy).
    SpatialMedian,
}

/// Which exact ray–triangle test the leaves run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TriangleTest {
    /// [`triangle::intersect_watertight_prepared`]: watertight, bit-identical to the list
    /// backend.
    Watertight,
    /// [`triangle::intersect_projection`]: the original's test with precomputed
    /// coefficients; not watertight, `t`, `u`, `v` differ from the list's by rounding.
    Projection,
}

/// Build settings of a [`KdTree`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KdTreeOptions {
    /// SAH cost of visiting an inner node (`C_traversal`).
    pub traversal_cost: f32,
    /// SAH cost of one primitive test (`C_intersect`).
    pub intersection_cost: f32,
    /// Factor (Wald & Havran's λ, in (0, 1]) applied to the cost of a split that leaves
    /// one child empty; 1 disables the bonus. Planes on the cell's boundary never count.
    pub empty_bonus: f32,
    /// Maximum depth; `None` = 8 + 1.3·log2 N (N primitives). Clamped to [`MAX_DEPTH`].
    pub max_depth: Option<usize>,
    /// Plane selection.
    pub split: SplitMethod,
    /// Triangle test of the leaves.
    pub triangle_test: TriangleTest,
    /// A node with at most this many primitives becomes a leaf.
    pub min_leaf_primitives: usize,
    /// SAH nodes with more primitives than this choose their plane among the boundaries of
    /// [`KdTreeOptions::sah_bins`] equal bins per axis (binned SAH, approximate); smaller
    /// nodes by the exact event sweep over every candidate plane. Both clip straddling
    /// triangles to the child cells (perfect splits). `usize::MAX` = exact everywhere
    /// (built on one thread). The spatial median builds the same tree either way.
    pub binned_above: usize,
    /// Bins per axis of the binned SAH, in 2..=[`MAX_SAH_BINS`].
    pub sah_bins: usize,
    /// With the SAH, nodes of at most [`KdTreeOptions::binned_above`] primitives are binned
    /// too instead of swept exactly: at most 32 bins per axis (no more than the node's
    /// references, at least 4), straddlers still clipped (perfect splits), and a node whose
    /// bins find no plane cheaper than a leaf becomes one. About twice as fast to build, for
    /// rays a few per cent slower: for scenes whose build outweighs their rays (previews of
    /// big meshes); see docs/kdtree.md, section "Binned to the leaves". The backend
    /// `kdtree-binned`; the spatial median ignores it.
    pub binned_to_leaves: bool,
    /// With the watertight test, a leaf with at least this many (≥ 1) triangle references
    /// tests them [`BLOCK_LANES`] at a time ([`triangle::intersect_watertight_block`],
    /// bit-identical to the one-at-a-time test); `usize::MAX` = never.
    pub block_leaves_from: usize,
    /// SAH cost of testing one block of [`BLOCK_LANES`] triangles, in the units of
    /// `intersection_cost`: with the watertight test and block leaves, the SAH prices a leaf
    /// of `n` triangles by its blocks and single tests (as [`KdTree`] will test it) instead
    /// of `n · intersection_cost` (a leaf's price is the cheapest test of as many or more
    /// primitives, so that the SAH never gains by adding primitives to a leaf). Nodes where
    /// fewer than 7 in 8 primitives are triangles (spheres, moving objects) keep the linear
    /// price, and so does every node when blocks start above 65,536 triangles. `None`: the
    /// classic SAH, every primitive one test.
    pub block_intersection_cost: Option<f32>,
    /// At most this many references (≥ 1) per primitive in the leaves, all leaves together:
    /// the tree's memory bound. The root may hold this many times its primitives; a node
    /// splits only where its children hold at most its allowance, and a node's allowance is
    /// shared between its children in proportion to their references (so no child holds more
    /// than its share, and the sum never exceeds the root's). The exact sweep takes the best
    /// plane whose SAH counts fit (a leaf if none beats one); a binned node (large nodes, the
    /// binned-to-the-leaves build, the spatial median) splits only while its allowance is at
    /// least twice its references, the most a split can make, and otherwise goes to the exact
    /// sweep (large nodes) or becomes a leaf. Only long primitives that cross many cells
    /// (slivers, hair) come near it: ordinary meshes hold 1.5–3 references per triangle.
    /// Large leaves store their blocks (see `STORED_BLOCKS_FROM`) only within what the
    /// references leave of the budget, a stored triangle counted as
    /// [`REFERENCES_PER_STORED_TRIANGLE`] references.
    /// The default, [`DEFAULT_REFERENCE_BUDGET`] (13), keeps a tree of triangles near 100
    /// bytes per triangle at most (36 bytes of corners, 4 of ids, 52 of references or stored
    /// blocks, and the nodes), at a cost in speed on long thin triangles measured in
    /// docs/kdtree.md, section "The gather fused with the test, and a default budget". `None`:
    /// no bound.
    pub reference_budget: Option<f32>,
}

impl KdTreeOptions {
    /// The settings chosen by measurement (see docs/kdtree.md, section "Defaults"): traversal
    /// 25, intersection 20, empty bonus 0.9, automatic depth, SAH, watertight test, leaves of
    /// at most 1 primitive; the binned SAH (128 bins) above 65,536 primitives, the exact
    /// sweep below; SIMD blocks in leaves of 8 or more triangles, a block priced at 60; a
    /// reference budget of 13.
    pub const DEFAULT: Self = Self {
        traversal_cost: 25.0,
        intersection_cost: 20.0,
        empty_bonus: 0.9,
        max_depth: None,
        split: SplitMethod::Sah,
        triangle_test: TriangleTest::Watertight,
        min_leaf_primitives: 1,
        binned_above: 65_536,
        sah_bins: 128,
        binned_to_leaves: false,
        block_leaves_from: 8,
        block_intersection_cost: Some(60.0),
        reference_budget: Some(DEFAULT_REFERENCE_BUDGET),
    };
}

/// [`KdTreeOptions::reference_budget`] by default: references per primitive.
pub const DEFAULT_REFERENCE_BUDGET: f32 = 13.0;

/// What a triangle whose block is stored costs against [`KdTreeOptions::reference_budget`]:
/// its corners' bytes in references' (36 / 4 = 9).
pub const REFERENCES_PER_STORED_TRIANGLE: usize = std::mem::size_of::<[Vec3; 3]>() / std::mem::size_of::<u32>();

impl Default for KdTreeOptions {
    /// [`KdTreeOptions::DEFAULT`].
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Why a kd-tree cannot be built.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum KdTreeError {
    /// More primitives than the tree's 30-bit primitive indices can name.
    #[error("the geometry has {0} primitives; the kd-tree supports at most {max}", max = build::MAX_PRIMITIVES)]
    TooManyPrimitives(usize),
    /// A setting is out of range (costs must be finite and positive, the bonus in (0, 1]).
    #[error("invalid kd-tree option: {0}")]
    InvalidOption(&'static str),
}

/// Size and shape of a built tree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KdTreeStats {
    /// Inner nodes + leaves.
    pub nodes: usize,
    pub leaves: usize,
    /// Leaves that list no primitive.
    pub empty_leaves: usize,
    /// Depth of the deepest leaf (the root has depth 0).
    pub max_depth: usize,
    /// Mean depth over all leaves.
    pub mean_depth: f64,
    /// Mean number of primitive references over all leaves (empty ones included).
    pub mean_primitives_per_leaf: f64,
    /// Primitive references in the fullest leaf.
    pub max_primitives_per_leaf: usize,
    /// Primitive references over all leaves (a primitive may be in several leaves).
    pub references: usize,
    /// Primitives in the tree.
    pub primitives: usize,
    /// Heap bytes owned by the tree (nodes, references, primitive data, ids, stored blocks).
    pub memory_bytes: usize,
    /// Triangles in stored blocks (the largest leaves', at most one per triangle of the tree).
    pub stored_triangles: usize,
    /// Leaves of [`STORED_BLOCKS_FROM`] or more triangles that gather their blocks instead.
    pub gathered_large_leaves: usize,
    /// Wall-clock time of [`KdTree::build`].
    pub build_seconds: f64,
}

/// A kd-tree over a copy of a [`Geometry`]'s primitives; see the module documentation.
pub struct KdTree {
    nodes: Vec<Node>,
    /// Per leaf, its references from its offset on. In a leaf of at least
    /// [`KdTreeOptions::block_leaves_from`] references (with the watertight test) the
    /// triangles come first: the traversal finds how many by the leaf's last reference,
    /// without a table, and tests them in [`TriangleBlock`]s gathered from `corners` (or
    /// stored, in `stored_blocks`).
    references: Vec<u32>,
    /// The blocks of the largest leaves (see [`store_blocks`]), leaf after leaf (each leaf's
    /// blocks in the order `block_layout` tests them).
    stored_blocks: Vec<TriangleBlock>,
    /// Per such leaf, in depth-first order: (its reference offset, its first stored block).
    stored_leaves: Vec<(u32, u32)>,
    bounds: Aabb,
    /// Triangle corners, by slot (triangle slots come first in `references`), numbered in the
    /// order of their first reference in the depth-first leaf order: a leaf's triangles are
    /// mostly neighbours in memory.
    corners: Vec<[Vec3; 3]>,
    /// The projection test's coefficients by slot (empty with the watertight test).
    projection: Vec<ProjectionTriangle>,
    triangle_ids: TriangleIds,
    /// (centre, radius) by sphere slot (reference − triangle count).
    spheres: Vec<(Vec3, f32)>,
    sphere_ids: Vec<PrimitiveId>,
    /// Copies of the moving objects (shape in object space + motion).
    moving_objects: Vec<Object>,
    /// Moving primitives by slot (reference − triangles − spheres): index into
    /// `moving_objects`, the primitive's id and its box over the shutter interval.
    moving: Vec<(u32, PrimitiveId, Aabb)>,
    options: KdTreeOptions,
    max_depth: usize,
    build_seconds: f64,
}

impl KdTree {
    /// Builds the tree over every primitive of `geometry` (triangles with a non-finite
    /// corner, and spheres with a non-finite centre or a radius that is not finite and
    /// positive, are left out: no exact test hits them). Empty geometry gives a tree that
    /// every ray misses.
    ///
    /// # Panics
    /// Only when [`KdTree::try_build`] fails: more than 2³⁰ − 1 primitives, or invalid
    /// `options`. Use `try_build` for input a user controls.
    #[must_use]
    pub fn build(geometry: &Geometry, options: &KdTreeOptions) -> Self {
        match Self::try_build(geometry, options) {
            Ok(tree) => tree,
            Err(e) => panic!("{e}"),
        }
    }

    /// [`KdTree::build`], reporting too many primitives or invalid options as an error.
    ///
    /// # Errors
    /// [`KdTreeError`] as described there.
    pub fn try_build(geometry: &Geometry, options: &KdTreeOptions) -> Result<Self, KdTreeError> {
        let start = Instant::now();
        if !(options.traversal_cost.is_finite() && options.traversal_cost >= 0.0) {
            return Err(KdTreeError::InvalidOption("traversal_cost must be finite and not negative"));
        }
        if !(options.intersection_cost.is_finite() && options.intersection_cost > 0.0) {
            return Err(KdTreeError::InvalidOption("intersection_cost must be finite and positive"));
        }
        if !(options.empty_bonus > 0.0 && options.empty_bonus <= 1.0) {
            return Err(KdTreeError::InvalidOption("empty_bonus must be in (0, 1]"));
        }
        if !(2..=MAX_SAH_BINS).contains(&options.sah_bins) {
            return Err(KdTreeError::InvalidOption("sah_bins must be in 2..=4096"));
        }
        if options.block_intersection_cost.is_some_and(|c| !(c.is_finite() && c > 0.0)) {
            return Err(KdTreeError::InvalidOption("block_intersection_cost must be finite and positive"));
        }
        if options.block_leaves_from == 0 {
            return Err(KdTreeError::InvalidOption("block_leaves_from must be at least 1"));
        }
        if options.reference_budget.is_some_and(|b| !(b >= 1.0)) {
            return Err(KdTreeError::InvalidOption("reference_budget must be at least 1"));
        }
        let mut corners = Vec::new();
        let mut triangle_ids = TriangleIds::default();
        let mut spheres = Vec::new();
        let mut sphere_ids = Vec::new();
        let mut moving_objects = Vec::new();
        let mut moving = Vec::new();
        for (object_index, object) in geometry.objects.iter().enumerate() {
            if object.motion.is_some() {
                // Bounded over the whole shutter interval; tested at the ray's time.
                let slot = moving_objects.len() as u32;
                let count = match &object.shape {
                    Shape::Mesh(m) => m.triangles.len() as u32,
                    Shape::Sphere(_) => 1,
                };
                for index in 0..count {
                    let id = PrimitiveId { object: object_index as u32, index };
                    let b = geometry.primitive_bounds(id);
                    if !b.is_empty() && b.min.is_finite() && b.max.is_finite() {
                        moving.push((slot, id, b));
                    }
                }
                moving_objects.push(object.clone());
                continue;
            }
            match &object.shape {
                Shape::Mesh(mesh) => {
                    let first = triangle_ids.add_mesh(object_index as u32, mesh.triangles.len())?;
                    for index in 0..mesh.triangles.len() as u32 {
                        let c = mesh.corners(index);
                        if c.iter().all(|p| p.is_finite()) {
                            corners.push(c);
                            triangle_ids.numbers.push(first + index);
                        }
                    }
                }
                Shape::Sphere(s) => {
                    if s.center.is_finite() && s.radius.is_finite() && s.radius > 0.0 {
                        spheres.push((s.center, s.radius));
                        sphere_ids.push(PrimitiveId { object: object_index as u32, index: 0 });
                    }
                }
            }
        }
        let count = corners.len() + spheres.len() + moving.len();
        if count > build::MAX_PRIMITIVES {
            return Err(KdTreeError::TooManyPrimitives(count));
        }
        let primitives: Vec<BuildPrimitive> = corners
            .iter()
            .map(|&c| BuildPrimitive::Triangle(c))
            .chain(spheres.iter().map(|&(c, r)| BuildPrimitive::Box(Aabb::new(c - Vec3::splat(r), c + Vec3::splat(r)))))
            .chain(moving.iter().map(|&(_, _, b)| BuildPrimitive::Box(b)))
            .collect();
        let bounds = primitives.iter().fold(Aabb::EMPTY, |b, p| b.union(p.bounds()));
        let max_depth = options.max_depth.unwrap_or_else(|| (8.0 + 1.3 * (count.max(1) as f64).log2()).round() as usize).min(MAX_DEPTH);
        let mut built = if count == 0 {
            build::Built { nodes: Vec::new(), references: Vec::new() }
        } else {
            build::build(&primitives, bounds, options, max_depth)
        };
        renumber_triangles(&mut built.references, &mut corners, &mut triangle_ids.numbers);
        let (mut stored_blocks, mut stored_leaves) = (Vec::new(), Vec::new());
        if options.triangle_test == TriangleTest::Watertight {
            triangles_first(&built.nodes, &mut built.references, corners.len(), options.block_leaves_from);
            let limit = stored_triangles_limit(options, corners.len(), count, built.references.len());
            (stored_blocks, stored_leaves) = store_blocks(&built.nodes, &built.references, &corners, options.block_leaves_from, limit);
        }
        // The heap holds capacity, not length: grown vectors are trimmed.
        built.nodes.shrink_to_fit();
        built.references.shrink_to_fit();
        corners.shrink_to_fit();
        triangle_ids.numbers.shrink_to_fit();
        triangle_ids.meshes.shrink_to_fit();
        stored_blocks.shrink_to_fit();
        stored_leaves.shrink_to_fit();
        let projection = match options.triangle_test {
            TriangleTest::Watertight => Vec::new(),
            TriangleTest::Projection => corners.iter().map(|&[a, b, c]| ProjectionTriangle::new(a, b, c)).collect(),
        };
        Ok(Self {
            nodes: built.nodes,
            references: built.references,
            stored_blocks,
            stored_leaves,
            bounds,
            corners,
            projection,
            triangle_ids,
            spheres,
            sphere_ids,
            moving_objects,
            moving,
            options: *options,
            max_depth,
            build_seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// The options the tree was built with.
    #[must_use]
    pub fn options(&self) -> &KdTreeOptions {
        &self.options
    }

    /// The root cell: the bounds of every primitive in the tree (empty for no primitive).
    #[must_use]
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// The depth limit the tree was built with (after the automatic rule and clamping).
    #[must_use]
    pub fn depth_limit(&self) -> usize {
        self.max_depth
    }

    /// Every inner node's split plane as (axis, coordinate), in node order: for tests that
    /// start rays exactly on the planes.
    #[must_use]
    pub fn split_planes(&self) -> Vec<(usize, f32)> {
        self.nodes.iter().filter(|n| !n.is_leaf()).map(|n| (n.axis(), n.split())).collect()
    }

    /// A 64-bit hash of the tree's structure: every node (axis, split plane or leaf offset
    /// and count) and every leaf's references, in order. Two builds give equal fingerprints
    /// when they built the same tree (up to hash collisions); for checking that a change to
    /// the builder leaves its trees unchanged.
    #[must_use]
    pub fn fingerprint(&self) -> u64 {
        // FNV-1a over 32-bit words: stable across runs and platforms, unlike `DefaultHasher`.
        let words = self.nodes.iter().flat_map(|n| n.words()).chain(self.references.iter().copied());
        words.fold(0xcbf2_9ce4_8422_2325u64, |h, w| (h ^ u64::from(w)).wrapping_mul(0x0100_0000_01b3))
    }

    /// Size and shape of the tree.
    #[must_use]
    pub fn stats(&self) -> KdTreeStats {
        let mut leaves = 0;
        let mut empty_leaves = 0;
        let mut max_depth = 0;
        let mut max_primitives_per_leaf = 0;
        let mut depth_sum = 0usize;
        let mut stack = vec![(0usize, 0usize)];
        if self.nodes.is_empty() {
            stack.clear();
        }
        while let Some((index, depth)) = stack.pop() {
            let n = self.nodes[index];
            if n.is_leaf() {
                leaves += 1;
                empty_leaves += usize::from(n.primitive_count() == 0);
                max_primitives_per_leaf = max_primitives_per_leaf.max(n.primitive_count());
                max_depth = max_depth.max(depth);
                depth_sum += depth;
            } else {
                stack.push((index + 1, depth + 1));
                stack.push((n.right_child(), depth + 1));
            }
        }
        let (mut stored_triangles, mut gathered_large_leaves) = (0, 0);
        if self.options.triangle_test == TriangleTest::Watertight {
            for (offset, blocked) in large_block_leaves(&self.nodes, &self.references, self.corners.len(), self.options.block_leaves_from) {
                if self.stored_leaves.binary_search_by_key(&(offset as u32), |&(o, _)| o).is_ok() {
                    stored_triangles += blocked;
                } else {
                    gathered_large_leaves += 1;
                }
            }
        }
        let memory_bytes = self.nodes.capacity() * std::mem::size_of::<Node>()
            + self.references.capacity() * 4
            + self.stored_blocks.capacity() * std::mem::size_of::<TriangleBlock>()
            + self.stored_leaves.capacity() * std::mem::size_of::<(u32, u32)>()
            + self.corners.capacity() * std::mem::size_of::<[Vec3; 3]>()
            + self.projection.capacity() * std::mem::size_of::<ProjectionTriangle>()
            + self.triangle_ids.memory_bytes()
            + self.sphere_ids.capacity() * std::mem::size_of::<PrimitiveId>()
            + self.spheres.capacity() * std::mem::size_of::<(Vec3, f32)>()
            + self.moving.capacity() * std::mem::size_of::<(u32, PrimitiveId, Aabb)>()
            + self
                .moving_objects
                .iter()
                .map(|o| match &o.shape {
                    Shape::Mesh(m) => m.positions.capacity() * 12 + m.triangles.capacity() * 12,
                    Shape::Sphere(_) => 0,
                } + std::mem::size_of::<Object>())
                .sum::<usize>();
        KdTreeStats {
            nodes: self.nodes.len(),
            leaves,
            empty_leaves,
            max_depth,
            mean_depth: if leaves > 0 { depth_sum as f64 / leaves as f64 } else { 0.0 },
            mean_primitives_per_leaf: if leaves > 0 { self.references.len() as f64 / leaves as f64 } else { 0.0 },
            max_primitives_per_leaf,
            references: self.references.len(),
            primitives: self.primitive_count(),
            memory_bytes,
            stored_triangles,
            gathered_large_leaves,
            build_seconds: self.build_seconds,
        }
    }

    /// Primitives in the tree (static triangles, static spheres, moving primitives).
    fn primitive_count(&self) -> usize {
        self.corners.len() + self.spheres.len() + self.moving.len()
    }

    fn primitive_box(&self, slot: usize) -> Aabb {
        let (t, s) = (self.corners.len(), self.spheres.len());
        if slot < t {
            Aabb::from_points(self.corners[slot])
        } else if slot < t + s {
            let (c, r) = self.spheres[slot - t];
            Aabb::new(c - Vec3::splat(r), c + Vec3::splat(r))
        } else {
            self.moving[slot - t - s].2
        }
    }

    /// The exact test of a sphere or moving primitive slot (at or beyond the triangles),
    /// as [`Geometry::intersect_primitive`] does it. `cache` keeps the last moving object's
    /// ray in object space (it depends only on the ray's origin, direction and time).
    #[inline]
    fn intersect_other(&self, slot: usize, ray: &Ray, cache: &mut MovingRayCache) -> (Option<(f32, f32, f32)>, PrimitiveId) {
        let s = slot - self.corners.len();
        if s < self.spheres.len() {
            let (c, r) = self.spheres[s];
            return (sphere::intersect(ray, c, r).map(|t| (t, 0.0, 0.0)), self.sphere_ids[s]);
        }
        let (object_slot, id, _) = self.moving[s - self.spheres.len()];
        let object = &self.moving_objects[object_slot as usize];
        if cache.object != object_slot {
            let local = object.local_ray(ray);
            *cache = MovingRayCache {
                object: object_slot,
                origin: local.origin,
                direction: local.direction,
                watertight: WatertightRay::new(local.direction),
            };
        }
        let local = Ray { origin: cache.origin, direction: cache.direction, ..*ray };
        let hit = match &object.shape {
            Shape::Mesh(m) => {
                let [a, b, c] = m.corners(id.index);
                triangle::intersect_watertight_prepared(&local, &cache.watertight, a, b, c)
            }
            Shape::Sphere(sp) => sphere::intersect(&local, sp.center, sp.radius).map(|t| (t, 0.0, 0.0)),
        };
        (hit, id)
    }

    /// Checks the tree's invariants and panics with a description of the first violation:
    /// the depth-first layout (left child at `i + 1`, right child right after the left
    /// subtree, every node reached once), leaf ranges tiling the reference array, split
    /// planes strictly inside their cells (so children partition the cell), depth within
    /// the limit, no primitive twice in a leaf, every referenced primitive's box touching
    /// the leaf cell, and every primitive that overlaps the inside of a leaf cell (by more
    /// than [`CONSISTENCY_MARGIN`] of the cell, or by exact clipping for cells flat on an axis)
    /// referenced by that leaf. Costs about as much as a build; meant for tests.
    pub fn assert_consistent(&self) {
        let primitive_count = self.primitive_count();
        assert_eq!(self.triangle_ids.len(), self.corners.len());
        assert_eq!(self.sphere_ids.len(), self.spheres.len());
        if self.options.triangle_test == TriangleTest::Projection {
            assert_eq!(self.projection.len(), self.corners.len());
        }
        if self.nodes.is_empty() {
            assert_eq!(primitive_count, 0, "a tree without nodes must have no primitives");
            assert!(self.references.is_empty());
            return;
        }
        let all: Vec<u32> = (0..primitive_count as u32).collect();
        let mut next_reference = 0usize;
        let end = self.check_node(0, self.bounds, 0, &all, &mut next_reference);
        assert_eq!(end, self.nodes.len(), "nodes not reached from the root");
        assert_eq!(next_reference, self.references.len(), "references not owned by any leaf");
        // The stored blocks are the blocks of exactly the leaves that store them.
        if self.options.triangle_test == TriangleTest::Watertight {
            let limit = stored_triangles_limit(&self.options, self.corners.len(), self.primitive_count(), self.references.len());
            let (blocks, leaves) = store_blocks(&self.nodes, &self.references, &self.corners, self.options.block_leaves_from, limit);
            let stored: usize = blocks.len() * BLOCK_LANES;
            assert!(stored <= limit + BLOCK_LANES * leaves.len(), "{stored} stored lanes over the limit {limit}");
            assert_eq!(leaves, self.stored_leaves, "leaves with stored blocks");
            assert!(blocks == self.stored_blocks, "stored blocks differ from their leaves' triangles");
        } else {
            assert!(self.stored_blocks.is_empty() && self.stored_leaves.is_empty());
        }
    }

    /// Checks the subtree at `index`; returns the index just after it.
    fn check_node(&self, index: usize, cell: Aabb, depth: usize, candidates: &[u32], next_reference: &mut usize) -> usize {
        assert!(index < self.nodes.len(), "node index {index} out of range");
        assert!(depth <= self.max_depth, "node {index} at depth {depth} beyond the limit {}", self.max_depth);
        let node = self.nodes[index];
        if node.is_leaf() {
            let (offset, count) = (node.primitive_offset(), node.primitive_count());
            assert_eq!(offset, *next_reference, "leaf {index}: references not in depth-first order");
            assert!(offset + count <= self.references.len(), "leaf {index}: reference range out of bounds");
            *next_reference += count;
            let refs = &self.references[offset..offset + count];
            let set: HashSet<u32> = refs.iter().copied().collect();
            assert_eq!(set.len(), refs.len(), "leaf {index} lists a primitive twice");
            let touch = expand(&cell);
            for &r in refs {
                assert!((r as usize) < self.primitive_count(), "leaf {index}: bad reference {r}");
                let b = self.primitive_box(r as usize);
                assert!(!b.intersection(touch).is_empty(), "leaf {index} lists primitive slot {r} that misses its cell {cell:?}");
            }
            let inside = shrink(&cell);
            for &c in candidates {
                let slot = c as usize;
                let overlaps = if slot < self.corners.len() {
                    build::clip_triangle_bounds(&self.corners[slot], &inside).is_some()
                } else {
                    !self.primitive_box(slot).intersection(inside).is_empty()
                };
                assert!(!overlaps || set.contains(&c), "leaf {index} (cell {cell:?}) misses primitive slot {c} that overlaps it");
            }
            return index + 1;
        }
        let axis = node.axis();
        let split = node.split();
        assert!(
            split > cell.min[axis] && split < cell.max[axis],
            "node {index}: split {split} on axis {axis} not strictly inside its cell {cell:?}"
        );
        let mut left = cell;
        left.max[axis] = split;
        let mut right = cell;
        right.min[axis] = split;
        let filter = |child: &Aabb| -> Vec<u32> {
            let touch = expand(child);
            candidates.iter().copied().filter(|&c| !self.primitive_box(c as usize).intersection(touch).is_empty()).collect()
        };
        let after_left = self.check_node(index + 1, left, depth + 1, &filter(&left), next_reference);
        assert_eq!(node.right_child(), after_left, "node {index}: right child is not right after the left subtree");
        self.check_node(after_left, right, depth + 1, &filter(&right), next_reference)
    }
}

/// How a block leaf of `triangles` triangles is tested: (blocks, triangles in them). After
/// full blocks, a short last chunk (3 of 8 lanes or fewer) is left to the one-at-a-time test;
/// fewer than 8 triangles make one block with repeated lanes.
#[must_use]
pub(crate) fn block_layout(triangles: usize) -> (usize, usize) {
    let tail = triangles % BLOCK_LANES;
    let blocked = if triangles > BLOCK_LANES && tail <= 3 { triangles - tail } else { triangles };
    (blocked.div_ceil(BLOCK_LANES), blocked)
}

/// Renumbers the triangle slots in the order of their first reference (references are in
/// depth-first leaf order), so that the triangles a leaf tests are mostly contiguous in
/// `corners`; unreferenced triangles keep their relative order after the others. Slots of
/// other primitives (at or beyond the triangle count) are unchanged.
fn renumber_triangles(references: &mut [u32], corners: &mut Vec<[Vec3; 3]>, triangle_numbers: &mut Vec<u32>) {
    let count = corners.len();
    let mut new_slot = vec![u32::MAX; count];
    let mut next = 0u32;
    for &r in references.iter() {
        if (r as usize) < count && new_slot[r as usize] == u32::MAX {
            new_slot[r as usize] = next;
            next += 1;
        }
    }
    for slot in &mut new_slot {
        if *slot == u32::MAX {
            *slot = next;
            next += 1;
        }
    }
    for r in references.iter_mut() {
        if (*r as usize) < count {
            *r = new_slot[*r as usize];
        }
    }
    let mut new_corners = vec![[Vec3::ZERO; 3]; count];
    let mut new_numbers = vec![0; count];
    for (old, &new) in new_slot.iter().enumerate() {
        new_corners[new as usize] = corners[old];
        new_numbers[new as usize] = triangle_numbers[old];
    }
    *corners = new_corners;
    *triangle_numbers = new_numbers;
}

/// Leaves of at least this many triangles (and of at least
/// [`KdTreeOptions::block_leaves_from`] references) may keep their blocks stored instead of
/// gathering them at each test. Such leaves are few where the SAH can separate the triangles
/// (ordinary meshes' leaves hold 8–16 references) and hot where it cannot (a knot of long
/// triangles through one point: every ray through it tests them all), and there a stored
/// block makes the rays about 1.3× faster than a gathered one (see docs/kdtree.md, section
/// "Stored blocks for large leaves").
pub(crate) const STORED_BLOCKS_FROM: usize = 64;

/// The number of triangles of a block leaf's `references` (triangles first, as
/// [`triangles_first`] leaves them).
#[must_use]
#[inline]
pub(crate) fn leaf_triangles(references: &[u32], triangle_count: u32) -> usize {
    // Triangles first: the last reference tells whether the leaf holds anything else.
    if references.last().is_some_and(|&r| r < triangle_count) {
        references.len()
    } else {
        references.partition_point(|&r| r < triangle_count)
    }
}

/// The (offset, blocked triangles) of every block leaf (at least `from` references) of at
/// least [`STORED_BLOCKS_FROM`] triangles, in depth-first order: the leaves that may store
/// their blocks.
fn large_block_leaves<'a>(
    nodes: &'a [Node],
    references: &'a [u32],
    triangle_count: usize,
    from: usize,
) -> impl Iterator<Item = (usize, usize)> + 'a {
    let least = from.max(STORED_BLOCKS_FROM);
    nodes.iter().filter(move |n| n.is_leaf() && n.primitive_count() >= least).filter_map(move |n| {
        let offset = n.primitive_offset();
        let blocked = block_layout(leaf_triangles(&references[offset..offset + n.primitive_count()], triangle_count as u32)).1;
        (blocked >= least).then_some((offset, blocked))
    })
}

/// The stored blocks, and per leaf that has them its (offset, first block) in depth-first
/// order: block leaves (at least `from` references) of at least [`STORED_BLOCKS_FROM`]
/// triangles, the largest first, while their blocked triangles total at most `limit`. A
/// stored triangle takes 36 bytes, so a limit of the triangle count bounds them at 36 bytes
/// per triangle whatever the tree.
fn store_blocks(
    nodes: &[Node],
    references: &[u32],
    corners: &[[Vec3; 3]],
    from: usize,
    limit: usize,
) -> (Vec<TriangleBlock>, Vec<(u32, u32)>) {
    let mut candidates: Vec<(usize, usize)> = large_block_leaves(nodes, references, corners.len(), from).collect();
    // The largest first (then by offset: one order for every build).
    candidates.sort_unstable_by_key(|&(offset, blocked)| (std::cmp::Reverse(blocked), offset));
    let mut total = 0;
    candidates.retain(|&(_, blocked)| {
        let fits = total + blocked <= limit;
        total += if fits { blocked } else { 0 };
        fits
    });
    candidates.sort_unstable();
    let (mut blocks, mut leaves) = (Vec::new(), Vec::new());
    for (offset, blocked) in candidates {
        leaves.push((offset as u32, blocks.len() as u32));
        blocks.extend(references[offset..offset + blocked].chunks(BLOCK_LANES).map(|chunk| TriangleBlock::gather(corners, chunk)));
    }
    (blocks, leaves)
}

/// The limit of [`store_blocks`] for a tree of `triangles` triangles among `primitives`
/// whose leaves hold `references`, built with `options`: the triangle count, and with a
/// reference budget at most what the references left unspent would have taken (a stored
/// triangle costs [`REFERENCES_PER_STORED_TRIANGLE`]), so that the budget bounds the
/// references and the stored blocks together.
fn stored_triangles_limit(options: &KdTreeOptions, triangles: usize, primitives: usize, references: usize) -> usize {
    match options.reference_budget {
        None => triangles,
        Some(budget) => {
            let unspent = (f64::from(budget) * primitives as f64 - references as f64).max(0.0);
            triangles.min((unspent / REFERENCES_PER_STORED_TRIANGLE as f64) as usize)
        }
    }
}

/// Puts the triangle references first in every leaf of at least `from` references, in their
/// built order (stable), so that the traversal tests a leaf's triangles in blocks from its
/// offset on.
fn triangles_first(nodes: &[Node], references: &mut [u32], triangle_count: usize, from: usize) {
    let triangle_count = triangle_count as u32;
    for node in nodes.iter().filter(|n| n.is_leaf() && n.primitive_count() >= from) {
        let offset = node.primitive_offset();
        let refs = &mut references[offset..offset + node.primitive_count()];
        // A stable sort allocates: only when the leaf holds other primitives.
        if refs.iter().any(|&r| r >= triangle_count) {
            refs.sort_by_key(|&r| r >= triangle_count);
        }
    }
}

/// Each triangle slot's [`PrimitiveId`], in four bytes a slot: the triangle's number among
/// the static meshes' triangles (mesh after mesh in object order, each mesh's triangles in
/// order, the non-finite ones counted too), and per static mesh its first number and its
/// object. Numbers rise with (object, index), the order of [`PrimitiveId`], so a mesh is found
/// by bisection (and without one in a scene of one mesh).
#[derive(Clone, Debug, Default)]
struct TriangleIds {
    /// By slot.
    numbers: Vec<u32>,
    /// (first number, object) per static mesh with triangles, by first number.
    meshes: Vec<(u32, u32)>,
    /// The next mesh's first number.
    next: u32,
}

impl TriangleIds {
    /// Registers the static mesh of `object` with `triangles` triangles, after the others;
    /// returns its first number.
    fn add_mesh(&mut self, object: u32, triangles: usize) -> Result<u32, KdTreeError> {
        let first = self.next;
        let end = u64::from(first) + triangles as u64;
        self.next = u32::try_from(end).map_err(|_| KdTreeError::TooManyPrimitives(end as usize))?;
        if triangles > 0 {
            self.meshes.push((first, object));
        }
        Ok(first)
    }

    fn len(&self) -> usize {
        self.numbers.len()
    }

    /// The id of the triangle in `slot`.
    #[inline]
    fn get(&self, slot: usize) -> PrimitiveId {
        let number = self.numbers[slot];
        let mesh = if self.meshes.len() == 1 { 0 } else { self.meshes.partition_point(|&(first, _)| first <= number) - 1 };
        let (first, object) = self.meshes[mesh];
        PrimitiveId { object, index: number - first }
    }

    fn memory_bytes(&self) -> usize {
        self.numbers.capacity() * 4 + self.meshes.capacity() * 8
    }
}

/// One ray's origin and direction in the space of the moving object it was last tested
/// against (`object` = `u32::MAX`: none yet).
#[derive(Clone, Copy, Debug)]
pub(crate) struct MovingRayCache {
    pub(crate) object: u32,
    origin: Vec3,
    direction: Vec3,
    watertight: WatertightRay,
}

impl MovingRayCache {
    pub(crate) const EMPTY: Self = Self {
        object: u32::MAX,
        origin: Vec3::ZERO,
        direction: Vec3::Z,
        watertight: WatertightRay { kx: 0, ky: 1, kz: 2, sx: 0.0, sy: 0.0, sz: 1.0 },
    };
}

/// Margin of [`KdTree::assert_consistent`]'s tests, relative to a cell's extent: a leaf's
/// primitives must touch its cell grown by it ([`expand`]), and the primitives that overlap
/// the cell shrunk by it ([`shrink`]) must be in the leaf. Between the two lies a band
/// around the cell's faces where either answer is right: clipped boxes are conservative by a
/// few ulps, and a primitive that only touches a plane within rounding may go to either side.
/// Far above the rounding of the build, far below a cell's size.
const CONSISTENCY_MARGIN: f32 = 1e-4;

/// Margin of the same tests relative to the magnitude of a cell's coordinates: 64 ulps, for
/// cells so thin or so far from the origin that [`CONSISTENCY_MARGIN`] of their extent is
/// below the rounding of their coordinates (clipped triangle boxes are widened by 8 ulps of
/// the triangle's coordinates).
const CONSISTENCY_ULPS: f32 = 64.0 * f32::EPSILON;

/// The margin of [`expand`] and [`shrink`] on each axis of `cell`.
fn consistency_margin(cell: &Aabb) -> Vec3 {
    cell.extent() * CONSISTENCY_MARGIN + cell.min.abs().max(cell.max.abs()) * CONSISTENCY_ULPS
}

/// The cell grown by [`consistency_margin`] on every side.
fn expand(cell: &Aabb) -> Aabb {
    let margin = consistency_margin(cell);
    Aabb::new(cell.min - margin, cell.max + margin)
}

/// The cell shrunk by [`consistency_margin`] (at most a quarter of its extent, and at least
/// one ulp) on every axis where it is not flat; empty for cells only an ulp or two thick.
fn shrink(cell: &Aabb) -> Aabb {
    let e = cell.extent();
    let margin = consistency_margin(cell).min(e * 0.25);
    let mut shrunk = Aabb::new(cell.min + margin, cell.max - margin);
    for axis in 0..3 {
        if e[axis] > 0.0 {
            shrunk.min[axis] = shrunk.min[axis].max(traverse::next_up(cell.min[axis]));
            shrunk.max[axis] = shrunk.max[axis].min(-traverse::next_up(-cell.max[axis]));
        }
    }
    shrunk
}

impl KdTree {
    /// [`Self::search_packet`] over `rays` in packets of [`PACKET_LANES`], with the tree's
    /// triangle test, into `hits`.
    fn packets<const ANY: bool>(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
        for (rays, hits) in rays.chunks(PACKET_LANES).zip(hits[..rays.len()].chunks_mut(PACKET_LANES)) {
            match self.options.triangle_test {
                TriangleTest::Watertight => {
                    let k: ArrayVec<WatertightRay, PACKET_LANES> = rays.iter().map(|r| WatertightRay::new(r.direction)).collect();
                    self.search_packet::<ANY>(
                        rays,
                        Some(&k),
                        |lane, slot, r| {
                            let [a, b, c] = self.corners[slot];
                            triangle::intersect_watertight_prepared(r, &k[lane], a, b, c)
                        },
                        hits,
                    );
                }
                TriangleTest::Projection => {
                    self.search_packet::<ANY>(rays, None, |_, slot, r| triangle::intersect_projection(r, &self.projection[slot]), hits);
                }
            }
        }
    }
}

impl Accelerator for KdTree {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        match self.options.triangle_test {
            TriangleTest::Watertight => {
                let k = WatertightRay::new(ray.direction);
                self.search::<false>(ray, Some(&k), |slot, r| {
                    let [a, b, c] = self.corners[slot];
                    triangle::intersect_watertight_prepared(r, &k, a, b, c)
                })
            }
            TriangleTest::Projection => {
                self.search::<false>(ray, None, |slot, r| triangle::intersect_projection(r, &self.projection[slot]))
            }
        }
    }

    fn occluded(&self, ray: &Ray) -> bool {
        match self.options.triangle_test {
            TriangleTest::Watertight => {
                let k = WatertightRay::new(ray.direction);
                self.search::<true>(ray, Some(&k), |slot, r| {
                    let [a, b, c] = self.corners[slot];
                    triangle::intersect_watertight_prepared(r, &k, a, b, c)
                })
                .is_some()
            }
            TriangleTest::Projection => {
                self.search::<true>(ray, None, |slot, r| triangle::intersect_projection(r, &self.projection[slot])).is_some()
            }
        }
    }

    fn intersect_packet(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
        self.packets::<false>(rays, hits);
    }

    fn occluded_packet(&self, rays: &[Ray], occluded: &mut [bool]) {
        let mut hits = [None; PACKET_LANES];
        for (rays, out) in rays.chunks(PACKET_LANES).zip(occluded[..rays.len()].chunks_mut(PACKET_LANES)) {
            self.packets::<true>(rays, &mut hits);
            for (o, h) in out.iter_mut().zip(&hits) {
                *o = h.is_some();
            }
        }
    }

    fn occluded_bundle(&self, rays: &[Ray], light: (Vec3, f32), occluded: &mut [bool]) {
        self.occluded_bundle_impl(rays, light, occluded);
    }

    fn occluded_bundle_predicted(
        &self,
        rays: &[Ray],
        probes: usize,
        light: (Vec3, f32),
        occluded: &mut [bool],
    ) -> crate::accel::Prediction {
        self.occluded_bundle_predicted_impl(rays, probes, light, occluded)
    }

    fn occluded_bundle_deferred(
        &self,
        shape: crate::accel::BundleShape,
        probes: usize,
        make_rays: &mut dyn FnMut(&mut arrayvec::ArrayVec<Ray, { crate::accel::BUNDLE_RAYS }>),
        occluded: &mut [bool],
    ) -> Option<crate::accel::Prediction> {
        self.occluded_bundle_deferred_impl(shape, probes, make_rays, occluded)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_geometry_misses_everything() {
        let tree = KdTree::build(&Geometry::default(), &KdTreeOptions::default());
        tree.assert_consistent();
        let ray = Ray::new(Vec3::ZERO, Vec3::X);
        assert!(tree.intersect(&ray).is_none());
        assert!(!tree.occluded(&ray));
        assert_eq!(tree.stats().nodes, 0);
    }

    #[test]
    fn every_triangle_slot_is_named_by_its_mesh_and_index() {
        use crate::geometry::Mesh;
        use crate::testkit::scenes;
        // Meshes around an empty one and a sphere, one with a non-finite triangle (left out,
        // but counted in the numbering).
        let Shape::Mesh(first) = scenes::random_soup(40, 0.3, 1).objects[0].shape.clone() else { unreachable!() };
        let Shape::Mesh(mut third) = scenes::random_soup(30, 0.3, 2).objects[0].shape.clone() else { unreachable!() };
        third.positions[3] = Vec3::new(f32::NAN, 0.0, 0.0);
        let Shape::Mesh(fourth) = scenes::random_soup(25, 0.3, 3).objects[0].shape.clone() else { unreachable!() };
        let mut g = scenes::geometry_from_meshes(vec![first, Mesh::default(), third, fourth]);
        g.objects.insert(2, scenes::random_spheres(1, 0.5, 4).objects[0].clone());
        let tree = KdTree::build(&g, &KdTreeOptions::default());
        let mut seen = HashSet::new();
        for slot in 0..tree.triangle_ids.len() {
            let id = tree.triangle_ids.get(slot);
            let Shape::Mesh(m) = &g.objects[id.object as usize].shape else { panic!("slot {slot}: {id:?} is not a mesh's") };
            assert_eq!(tree.corners[slot], m.corners(id.index), "slot {slot}: {id:?}");
            assert!(seen.insert(id), "{id:?} twice");
        }
        // 40 + 29 + 25 finite triangles, none of the non-finite one's.
        assert_eq!(seen.len(), 94);
        assert!(!seen.contains(&PrimitiveId { object: 3, index: 1 }));
        // Object indices beyond the first mesh's are found by bisection.
        assert_eq!(seen.iter().map(|id| id.object).collect::<HashSet<_>>(), HashSet::from([0, 3, 4]));
    }

    #[test]
    fn triangle_slots_follow_the_first_reference_in_leaf_order() {
        let g = crate::testkit::scenes::random_soup(3000, 0.2, 8);
        let tree = KdTree::build(&g, &KdTreeOptions::default());
        let mut seen = vec![false; tree.corners.len()];
        let mut next = 0u32;
        for &r in &tree.references {
            if !seen[r as usize] {
                assert_eq!(r, next, "slot {r} first referenced before slot {next}");
                seen[r as usize] = true;
                next += 1;
            }
        }
        // Slots are a permutation: each triangle's corners are still its own.
        let crate::geometry::Shape::Mesh(m) = &g.objects[0].shape else { unreachable!() };
        for slot in 0..tree.triangle_ids.len() {
            let id = tree.triangle_ids.get(slot);
            assert_eq!(tree.corners[slot], m.corners(id.index));
        }
    }

    #[test]
    fn invalid_options_are_errors() {
        let o = KdTreeOptions { empty_bonus: 0.0, ..KdTreeOptions::default() };
        assert!(matches!(KdTree::try_build(&Geometry::default(), &o), Err(KdTreeError::InvalidOption(_))));
        let o = KdTreeOptions { intersection_cost: f32::NAN, ..KdTreeOptions::default() };
        assert!(KdTree::try_build(&Geometry::default(), &o).is_err());
        for budget in [0.5, f32::NAN] {
            let o = KdTreeOptions { reference_budget: Some(budget), ..KdTreeOptions::default() };
            assert!(matches!(KdTree::try_build(&Geometry::default(), &o), Err(KdTreeError::InvalidOption(_))));
        }
    }

    #[test]
    fn a_grid_of_triangles_is_hit_where_expected() {
        let n = 16u32;
        let g = crate::testkit::scenes::flat_grid(n, 0.0);
        for split in [SplitMethod::Sah, SplitMethod::SpatialMedian] {
            for triangle_test in [TriangleTest::Watertight, TriangleTest::Projection] {
                let tree = KdTree::build(&g, &KdTreeOptions { split, triangle_test, ..KdTreeOptions::default() });
                tree.assert_consistent();
                let s = tree.stats();
                assert!(s.leaves > 1, "{s:?}");
                for j in 0..n {
                    for i in 0..n {
                        let ray = Ray::new(Vec3::new(i as f32 + 0.75, j as f32 + 0.25, 2.0), Vec3::new(0.0, -0.0, -1.0));
                        let hit = tree.intersect(&ray).expect("grid hit");
                        assert!((hit.t - 2.0).abs() < 1e-5);
                        assert_eq!(hit.primitive.index, 2 * (j * n + i));
                        assert!(tree.occluded(&ray));
                        assert!(!tree.occluded(&ray.with_t_max(1.5)));
                    }
                }
            }
        }
    }
}
