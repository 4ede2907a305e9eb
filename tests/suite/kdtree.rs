//! kd-tree structure: invariants on every test scene, statistics, awkward input.

use turboray::accel::kdtree::{KdTree, KdTreeOptions, SplitMethod, TriangleTest, REFERENCES_PER_STORED_TRIANGLE};
use turboray::accel::list::ListAccelerator;
use turboray::accel::Accelerator;
use turboray::geometry::{Geometry, Shape, Sphere};
use turboray::math::{Ray, RigidTransform, Vec3};
use turboray::testkit::conformance;
use turboray::testkit::{ladder, scenes};

fn all_scenes() -> Vec<(&'static str, Geometry)> {
    vec![
        ("soup", scenes::random_soup(2000, 0.2, 1)),
        ("integer-boxes", scenes::integer_boxes(80, 2)),
        ("flat-grid", scenes::flat_grid(30, 1.0)),
        ("spheres", scenes::random_spheres(300, 0.2, 3)),
        ("thin-crossing", scenes::thin_crossing_triangles(500, 4)),
        ("icosphere", scenes::geometry_from_meshes(vec![scenes::icosphere(3, Vec3::ZERO, 1.0)])),
        ("lumpy", scenes::geometry_from_meshes(vec![scenes::lumpy_sphere(10_000)])),
        ("mixed", scenes::mixed(5)),
        ("moving", scenes::moving_objects(6)),
        ("displaced", scenes::geometry_from_meshes(vec![ladder::displaced_icosphere(4, 1)])),
        ("terrain", scenes::geometry_from_meshes(vec![ladder::terrain(40, 2)])),
        ("lattice-cubes", scenes::geometry_from_meshes(vec![ladder::lattice_cubes(300, 10, 3)])),
    ]
}

#[test]
fn every_tree_is_consistent() {
    for (name, g) in all_scenes() {
        for (split, binned_to_leaves) in [(SplitMethod::Sah, false), (SplitMethod::SpatialMedian, false), (SplitMethod::Sah, true)] {
            let tree = KdTree::build(&g, &KdTreeOptions { split, binned_to_leaves, ..KdTreeOptions::default() });
            tree.assert_consistent();
            let s = tree.stats();
            assert_eq!(s.primitives, g.primitive_count(), "{name}");
            assert!(s.leaves >= 1 && s.nodes == 2 * s.leaves - 1, "{name}: {s:?}");
            assert!(s.max_depth <= tree.depth_limit(), "{name}: {s:?}");
            assert!(s.references >= s.primitives, "{name}: every primitive is in some leaf: {s:?}");
            assert!(s.memory_bytes >= s.nodes * 8 + s.references * 4, "{name}: {s:?}");
            assert!(s.mean_depth > 0.0 && s.mean_depth <= s.max_depth as f64, "{name}: {s:?}");
        }
    }
}

#[test]
fn sah_cuts_away_empty_space_and_agrees_with_the_median_split() {
    let g = scenes::geometry_from_meshes(vec![scenes::lumpy_sphere(10_000)]);
    let sah = KdTree::build(&g, &KdTreeOptions::default()).stats();
    assert!(sah.empty_leaves > 0, "{sah:?}");
    // With one price per primitive the SAH splits down to leaves of about 2 references;
    // pricing the SIMD blocks as they are tested keeps larger ones (about 5 on this mesh).
    let linear = KdTree::build(&g, &KdTreeOptions { block_intersection_cost: None, ..KdTreeOptions::default() }).stats();
    assert!(linear.empty_leaves > 0 && linear.mean_primitives_per_leaf < 3.0, "{linear:?}");
    assert!(sah.mean_primitives_per_leaf > 4.0 && sah.mean_primitives_per_leaf < 8.0, "{sah:?}");
    assert!(sah.nodes * 3 < linear.nodes, "{sah:?} {linear:?}");
    // Both split methods see the same image.
    let rays = conformance::camera_rays_at(&g.bounds(), 64, 64);
    let median = KdTree::build(&g, &KdTreeOptions { split: SplitMethod::SpatialMedian, ..KdTreeOptions::default() });
    let sah_tree = KdTree::build(&g, &KdTreeOptions::default());
    let mut hits = 0;
    for ray in &rays {
        // The same watertight test on the same triangle gives the same t bit for bit; two
        // triangles may differ only where they tie (a shared edge), at the same t.
        match (median.intersect(ray), sah_tree.intersect(ray)) {
            (None, None) => {}
            (Some(m), Some(s)) => {
                assert_eq!(m.t.to_bits(), s.t.to_bits(), "{ray:?}: median {m:?}, SAH {s:?}");
                if m.primitive == s.primitive {
                    assert_eq!((m.u.to_bits(), m.v.to_bits()), (s.u.to_bits(), s.v.to_bits()), "{ray:?}: median {m:?}, SAH {s:?}");
                }
                hits += 1;
            }
            (m, s) => panic!("{ray:?}: median {m:?}, SAH {s:?}"),
        }
    }
    assert!(hits > rays.len() / 4, "{hits} of {} rays hit", rays.len());
}

#[test]
fn depth_and_leaf_size_limits_are_obeyed() {
    let g = scenes::random_soup(3000, 0.1, 8);
    for depth in [0usize, 1, 5, 12] {
        let tree = KdTree::build(&g, &KdTreeOptions { max_depth: Some(depth), ..KdTreeOptions::default() });
        tree.assert_consistent();
        assert!(tree.stats().max_depth <= depth);
    }
    let tree = KdTree::build(&g, &KdTreeOptions { max_depth: Some(1000), ..KdTreeOptions::default() });
    assert_eq!(tree.depth_limit(), turboray::accel::kdtree::MAX_DEPTH);
    tree.assert_consistent();
    let big_leaves =
        KdTree::build(&g, &KdTreeOptions { split: SplitMethod::SpatialMedian, min_leaf_primitives: 50, ..KdTreeOptions::default() });
    big_leaves.assert_consistent();
    assert!(big_leaves.stats().leaves < KdTree::build(&g, &KdTreeOptions::default()).stats().leaves);
}

/// Degenerate and extreme input: identical triangles, zero-area triangles, points,
/// non-finite corners, spheres of radius 0 or NaN, huge and tiny coordinates.
#[test]
fn awkward_geometry_builds_and_agrees_with_the_list() {
    let mut positions = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::splat(f32::NAN), Vec3::new(f32::INFINITY, 0.0, 0.0)];
    let mut triangles = vec![[0, 1, 2]; 50]; // 50 identical
    triangles.extend([[0, 0, 0], [0, 1, 1], [0, 1, 3], [4, 1, 2]]); // point, segment, NaN, inf
    let base = positions.len() as u32;
    positions.extend([Vec3::splat(1e30), Vec3::new(1e30, 2e30, 1e30), Vec3::new(2e30, 1e30, 1e30)]);
    triangles.push([base, base + 1, base + 2]);
    let base = positions.len() as u32;
    positions.extend([Vec3::splat(1e-30), Vec3::new(1e-30, 2e-30, 1e-30), Vec3::new(2e-30, 1e-30, 1e-30)]);
    triangles.push([base, base + 1, base + 2]);
    let mut g = scenes::geometry_from_meshes(vec![scenes::mesh(positions, triangles)]);
    for radius in [0.0, f32::NAN, -1.0, 0.5] {
        g.objects.push(scenes::object(Shape::Sphere(Sphere {
            center: Vec3::new(0.2, 0.2, 0.0),
            radius,
            world_from_object: RigidTransform::IDENTITY,
        })));
    }
    let list = ListAccelerator::new(&g);
    for (split, binned_to_leaves) in [(SplitMethod::Sah, false), (SplitMethod::SpatialMedian, false), (SplitMethod::Sah, true)] {
        for triangle_test in [TriangleTest::Watertight, TriangleTest::Projection] {
            let tree = KdTree::build(&g, &KdTreeOptions { split, triangle_test, binned_to_leaves, ..KdTreeOptions::default() });
            tree.assert_consistent();
            let mut rays = conformance::random_rays(&turboray::math::Aabb::new(Vec3::splat(-1.0), Vec3::splat(2.0)), 20_000, 3);
            rays.push(Ray::new(Vec3::new(0.25, 0.25, 5.0), Vec3::new(0.0, 0.0, -1.0)));
            rays.push(Ray::new(Vec3::new(1.5e30, 1.5e30, 0.0), Vec3::new(0.0, -0.0, 1.0)));
            let report = conformance::compare_backends(&g, &list, &tree, &rays);
            assert!(report.is_clean(), "{split:?} {triangle_test:?} binned {binned_to_leaves}: {report}\n{:?}", report.examples);
            let hit = tree.intersect(&rays[rays.len() - 2]).expect("the duplicated triangle");
            assert_eq!(hit.primitive.index, 0, "ties go to the smallest id");
        }
    }
}

#[test]
fn the_tree_owns_its_data() {
    let tree = {
        let g = scenes::random_soup(100, 0.5, 4);
        KdTree::build(&g, &KdTreeOptions::default())
    };
    let rays = conformance::random_rays(&tree.bounds(), 1000, 5);
    assert!(rays.iter().any(|r| tree.intersect(r).is_some()));
}

/// The binned SAH of the large nodes (forced down to 8 primitives, with 2 to 4096 bins)
/// keeps every invariant, including every primitive that overlaps a leaf being listed by it,
/// and finds the same hits as the list.
#[test]
fn binned_trees_are_consistent_and_agree_with_the_list() {
    for (name, g) in all_scenes() {
        let list = ListAccelerator::new(&g);
        let rays = conformance::random_rays(&g.bounds(), 4_000, 11);
        for sah_bins in [2, 5, 64, 4096] {
            let options = KdTreeOptions { binned_above: 8, sah_bins, ..KdTreeOptions::default() };
            let tree = KdTree::build(&g, &options);
            tree.assert_consistent();
            let s = tree.stats();
            assert_eq!(s.primitives, g.primitive_count(), "{name}");
            assert!(s.leaves > 1, "{name} {sah_bins} bins: {s:?}");
            let report = conformance::compare_backends(&g, &list, &tree, &rays);
            assert!(report.is_clean(), "{name} {sah_bins} bins: {report}");
        }
    }
}

/// The exact sweep everywhere and binned levels above 1024 primitives build trees of about
/// the same size on a mesh large enough to bin (the binned planes are near the exact ones).
#[test]
fn binning_changes_the_tree_only_a_little() {
    let g = scenes::geometry_from_meshes(vec![scenes::lumpy_sphere(30_000)]);
    let exact = KdTree::build(&g, &KdTreeOptions { binned_above: usize::MAX, ..KdTreeOptions::default() }).stats();
    let binned = KdTree::build(&g, &KdTreeOptions { binned_above: 1024, ..KdTreeOptions::default() }).stats();
    assert_ne!(binned.nodes, exact.nodes, "binning must have changed some planes");
    let ratio = binned.nodes as f64 / exact.nodes as f64;
    assert!((0.97..1.03).contains(&ratio), "{binned:?} against {exact:?}");
    let leaf_ratio = binned.mean_primitives_per_leaf / exact.mean_primitives_per_leaf;
    assert!((0.97..1.03).contains(&leaf_ratio), "{binned:?} against {exact:?}");
}

/// Binned down to the leaves, the tree is another tree (some planes differ) but close to
/// the exact one: bin boundaries near the exact planes, about as many nodes and references
/// per leaf, empty space still cut off.
#[test]
fn binning_to_the_leaves_builds_a_tree_close_to_the_exact_one() {
    let g = scenes::geometry_from_meshes(vec![scenes::lumpy_sphere(30_000)]);
    let exact_tree = KdTree::build(&g, &KdTreeOptions::default());
    let binned_tree = KdTree::build(&g, &KdTreeOptions { binned_to_leaves: true, ..KdTreeOptions::default() });
    assert!(binned_tree.options().binned_to_leaves);
    let (exact, binned) = (exact_tree.stats(), binned_tree.stats());
    assert_ne!(exact_tree.split_planes(), binned_tree.split_planes());
    let ratio = binned.nodes as f64 / exact.nodes as f64;
    assert!((0.9..1.15).contains(&ratio), "{binned:?} against {exact:?}");
    let leaf_ratio = binned.mean_primitives_per_leaf / exact.mean_primitives_per_leaf;
    assert!((0.9..1.2).contains(&leaf_ratio), "{binned:?} against {exact:?}");
    assert!(binned.empty_leaves > 0, "empty space is cut off: {binned:?}");
}

/// The build does not depend on the number of threads (its top levels run in parallel).
#[test]
fn the_build_is_independent_of_the_thread_count() {
    let g = scenes::geometry_from_meshes(vec![scenes::lumpy_sphere(60_000)]);
    // Nodes above `binned_above` (and 20,000 primitives) are split in parallel.
    for options in [
        KdTreeOptions { binned_above: 1024, ..KdTreeOptions::default() },
        KdTreeOptions { binned_above: usize::MAX, ..KdTreeOptions::default() },
        KdTreeOptions { split: SplitMethod::SpatialMedian, binned_above: 1024, ..KdTreeOptions::default() },
        KdTreeOptions { binned_to_leaves: true, ..KdTreeOptions::default() },
        KdTreeOptions { binned_to_leaves: true, binned_above: 1024, ..KdTreeOptions::default() },
    ] {
        let build = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
            pool.install(|| KdTree::build(&g, &options))
        };
        let (one, several) = (build(1), build(3));
        assert_eq!(one.split_planes(), several.split_planes(), "{options:?}");
        let (a, b) = (one.stats(), several.stats());
        assert_eq!((a.nodes, a.leaves, a.references, a.max_depth), (b.nodes, b.leaves, b.references, b.max_depth), "{options:?}");
        let rays = conformance::random_rays(&g.bounds(), 2_000, 2);
        for r in &rays {
            assert_eq!(one.intersect(r), several.intersect(r));
        }
    }
}

#[test]
fn bin_counts_out_of_range_are_errors() {
    let g = scenes::random_soup(10, 0.5, 1);
    for sah_bins in [0, 1, 4097] {
        let o = KdTreeOptions { sah_bins, ..KdTreeOptions::default() };
        assert!(matches!(KdTree::try_build(&g, &o), Err(turboray::accel::kdtree::KdTreeError::InvalidOption(_))), "{sah_bins}");
    }
}

/// The bench ladder's meshes, small: the tree's heap (nodes, references, corners, ids, block
/// tables) stays within 100 bytes per triangle (it was 150–175 when block leaves kept copies
/// of their triangles), the slivers' too with a reference budget of 12 (250 bytes without
/// one), and its closest hits and occlusion equal the list's on rays through the bounds and
/// the mesh's vertices.
#[test]
fn ladder_meshes_take_at_most_100_bytes_per_triangle_and_agree_with_the_list() {
    let meshes = [ladder::displaced_icosphere(5, 1), ladder::terrain(64, 2), ladder::lattice_cubes(1000, 14, 3)];
    // The slivers, each crossing many cells, are kept within it by a reference budget of 12.
    let slivers = [scenes::thin_diagonal_triangles(4000, 4), scenes::thin_diagonal_triangles(2500, 9)];
    let budget = KdTreeOptions { reference_budget: Some(12.0), ..KdTreeOptions::default() };
    let cases = meshes.into_iter().map(|m| (scenes::geometry_from_meshes(vec![m]), KdTreeOptions::default()));
    for (g, options) in cases.chain(slivers.into_iter().map(|g| (g, budget))) {
        let tree = KdTree::build(&g, &options);
        let s = tree.stats();
        let per_triangle = s.memory_bytes as f64 / s.primitives as f64;
        assert!(per_triangle <= 100.0, "{per_triangle:.1} bytes per triangle: {s:?}");
        let rays = conformance::random_rays(&tree.bounds(), 20_000, 7);
        let report = conformance::compare_backends(&g, &ListAccelerator::new(&g), &tree, &rays);
        assert!(report.is_clean(), "{report}\n{:?}", report.examples);
    }
}

/// The reference budget bounds the leaves' references by budget × primitives on slivers, which
/// without it hold many times that, and the bounded tree still answers as the list does; on
/// a closed mesh, whose triangles cross few cells, it changes nothing.
#[test]
fn the_reference_budget_bounds_the_references_and_binds_only_where_they_pile_up() {
    let g = scenes::thin_diagonal_triangles(3000, 5);
    let unbounded = KdTree::build(&g, &KdTreeOptions { reference_budget: None, ..KdTreeOptions::default() }).stats();
    assert!(unbounded.references > 12 * unbounded.primitives, "{unbounded:?}");
    // The exact sweep, the binned build to the leaves, and large binned nodes above the sweep.
    for (budget, binned_to_leaves, binned_above) in
        [(12.0, false, 65_536), (4.0, false, 65_536), (1.0, false, 65_536), (4.0, true, 65_536), (4.0, false, 256)]
    {
        let options = KdTreeOptions { reference_budget: Some(budget), binned_to_leaves, binned_above, ..KdTreeOptions::default() };
        let tree = KdTree::build(&g, &options);
        let s = tree.stats();
        assert!(s.references as f64 <= f64::from(budget) * s.primitives as f64, "budget {budget}: {s:?}");
        let rays = conformance::random_rays(&tree.bounds(), 5_000, 3);
        let report = conformance::compare_backends(&g, &ListAccelerator::new(&g), &tree, &rays);
        assert!(report.is_clean(), "budget {budget}: {report}\n{:?}", report.examples);
    }
    let closed = scenes::geometry_from_meshes(vec![ladder::displaced_icosphere(4, 2)]);
    let with = KdTree::build(&closed, &KdTreeOptions { reference_budget: Some(12.0), ..KdTreeOptions::default() }).stats();
    let without = KdTree::build(&closed, &KdTreeOptions { reference_budget: None, ..KdTreeOptions::default() }).stats();
    assert_eq!((with.nodes, with.references), (without.nodes, without.references));
}

/// The default reference budget binds only where references pile up: every scene of the
/// project and the ladder's meshes build the same tree with it as without one, while the
/// slivers' is bounded (and answers as the list does).
#[test]
fn the_default_budget_changes_no_ordinary_tree() {
    assert_eq!(KdTreeOptions::default().reference_budget, Some(turboray::accel::kdtree::DEFAULT_REFERENCE_BUDGET));
    let unbounded = KdTreeOptions { reference_budget: None, ..KdTreeOptions::default() };
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut files: Vec<_> = ["", "speed"]
        .iter()
        .flat_map(|dir| std::fs::read_dir(root.join(dir)).unwrap().map(|e| e.unwrap().path()))
        .filter(|p| p.extension().is_some_and(|e| e == "ray"))
        .collect();
    files.sort();
    assert!(files.len() >= 20, "{files:?}");
    let scenes = files.iter().map(|f| (f.display().to_string(), turboray::scene::Scene::load(f).unwrap().geometry));
    let meshes = [ladder::displaced_icosphere(4, 1), ladder::terrain(64, 2), ladder::lattice_cubes(1000, 14, 3)]
        .into_iter()
        .enumerate()
        .map(|(i, m)| (format!("ladder mesh {i}"), scenes::geometry_from_meshes(vec![m])));
    for (name, g) in scenes.chain(meshes) {
        let (with, without) = (KdTree::build(&g, &KdTreeOptions::default()), KdTree::build(&g, &unbounded));
        assert_eq!(with.fingerprint(), without.fingerprint(), "{name}");
    }
    let slivers = scenes::thin_diagonal_triangles(3000, 5);
    let (with, without) = (KdTree::build(&slivers, &KdTreeOptions::default()), KdTree::build(&slivers, &unbounded));
    let (s, u) = (with.stats(), without.stats());
    let budget = f64::from(turboray::accel::kdtree::DEFAULT_REFERENCE_BUDGET);
    assert!(u.references as f64 > budget * u.primitives as f64, "{u:?}");
    assert!((s.references + REFERENCES_PER_STORED_TRIANGLE * s.stored_triangles) as f64 <= budget * s.primitives as f64, "{s:?}");
    let rays = conformance::random_rays(&with.bounds(), 5_000, 4);
    let report = conformance::compare_backends(&slivers, &ListAccelerator::new(&slivers), &with, &rays);
    assert!(report.is_clean(), "{report}\n{:?}", report.examples);
}

/// The largest leaves keep their blocks stored, at most one stored triangle per triangle of
/// the tree: the knot of crossing slivers (every one of them in one leaf) is stored; where the
/// large leaves hold more than the triangles (a shallow tree) the limit binds and the rest
/// gather; ordinary meshes have no leaf that large; under a reference budget a stored
/// triangle counts as nine references, so the knot (1.4 references per triangle) stores as
/// without one and slivers that spend most of the budget store only what is left. Every
/// tree answers as the list does.
#[test]
fn the_largest_leaves_store_their_blocks_within_one_triangle_per_triangle() {
    let knot = scenes::thin_crossing_triangles(1000, 7);
    let soup = scenes::random_soup(3000, 0.3, 2);
    let mesh = scenes::geometry_from_meshes(vec![ladder::displaced_icosphere(4, 1)]);
    let shallow = KdTreeOptions { max_depth: Some(3), ..KdTreeOptions::default() };
    let slivers = scenes::thin_diagonal_triangles(3000, 5);
    let budget = KdTreeOptions { reference_budget: Some(12.0), ..KdTreeOptions::default() };
    for (name, g, options) in [
        ("knot", &knot, KdTreeOptions::default()),
        ("knot, budget", &knot, budget),
        ("slivers, budget", &slivers, budget),
        ("shallow soup", &soup, shallow),
        ("mesh", &mesh, KdTreeOptions::default()),
    ] {
        let tree = KdTree::build(g, &options);
        tree.assert_consistent();
        let s = tree.stats();
        assert!(s.stored_triangles <= s.primitives, "{name}: {s:?}");
        if let Some(budget) = options.reference_budget {
            let spent = s.references + REFERENCES_PER_STORED_TRIANGLE * s.stored_triangles;
            assert!(spent as f64 <= f64::from(budget) * s.primitives as f64, "{name}: {spent} references' worth: {s:?}");
        }
        match name {
            "knot" | "knot, budget" => assert!(s.stored_triangles >= 1000 && s.gathered_large_leaves == 0, "{name}: {s:?}"),
            "slivers, budget" => assert!(s.stored_triangles > 0 && s.gathered_large_leaves >= 1, "{name}: {s:?}"),
            "shallow soup" => {
                assert!(s.references > s.primitives && s.stored_triangles > 0 && s.gathered_large_leaves >= 1, "{name}: {s:?}")
            }
            _ => assert!(s.stored_triangles == 0 && s.gathered_large_leaves == 0, "{name}: {s:?}"),
        }
        let rays = conformance::random_rays(&tree.bounds(), 5_000, 11);
        let report = conformance::compare_backends(g, &ListAccelerator::new(g), &tree, &rays);
        assert!(report.is_clean(), "{name}: {report}\n{:?}", report.examples);
    }
}
