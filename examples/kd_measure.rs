//! Measurements behind the kd-tree's defaults (single-threaded, wall clock):
//! `cargo run --release --example kd_measure [build|speed|sweep|all|binning|to_leaves|constants|fingerprints [max triangles]]`.

use turboray::accel::kdtree::{KdTree, KdTreeOptions, SplitMethod, TriangleTest};
use turboray::accel::list::ListAccelerator;
use turboray::accel::Accelerator;
use turboray::geometry::Geometry;
use turboray::math::Ray;
use turboray::testkit::conformance;
use turboray::testkit::scenes;
use turboray::tools::timing::timed;

/// CPU seconds per pass over `rays` (passes repeated until 0.5 s of CPU time) and hits.
fn trace(backend: &dyn Accelerator, rays: &[Ray]) -> (f64, usize) {
    repeat(|| rays.iter().filter(|r| backend.intersect(r).is_some()).count())
}

fn repeat(mut f: impl FnMut() -> usize) -> (f64, usize) {
    let mut total = 0.0;
    let mut passes = 0;
    let mut result = 0;
    while total < 0.5 || passes == 0 {
        let (s, r) = timed(&mut f);
        total += s;
        passes += 1;
        result = r;
    }
    (total / f64::from(passes), result)
}

fn best_of<T>(n: usize, mut f: impl FnMut() -> (f64, T)) -> (f64, T) {
    let mut best = f();
    for _ in 1..n {
        let r = f();
        if r.0 < best.0 {
            best = r;
        }
    }
    best
}

fn bunny() -> Geometry {
    scenes::load_mesh_geometry(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/bunny.obj"))).expect("bunny")
}

/// Runs `f` in a rayon pool of one thread, so that the build's parallel top levels run on
/// the measuring thread and its CPU time is the whole build's.
fn one_thread<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("a one-thread pool").install(f)
}

fn build_times() {
    for (label, options) in [
        ("exact sweep below 65,536 primitives (the default)", KdTreeOptions::default()),
        ("binned to the leaves (kdtree-binned)", KdTreeOptions { binned_to_leaves: true, ..KdTreeOptions::default() }),
    ] {
        println!("== build, {label} (one thread, CPU time, best of 3 below 1M) ==");
        let mut previous: Option<(usize, f64)> = None;
        for (name, g) in scenes::size_ladder(usize::MAX) {
            let n = g.primitive_count();
            let runs = if n >= 1_000_000 { 1 } else { 3 };
            let (seconds, tree) = best_of(runs, || one_thread(|| timed(|| KdTree::build(&g, &options))));
            let s = tree.stats();
            let ratio = previous
                .map(|(pn, ps)| format!(" ({:.1}x time for {:.1}x triangles)", seconds / ps, n as f64 / pn as f64))
                .unwrap_or_default();
            println!(
                "{name}: {n} triangles, build {seconds:.3} s = {:.2} M tri/s{ratio}; {} nodes, {} leaves ({} empty), depth max {} mean {:.1}, {:.2} prims/leaf, {:.1} MB",
                n as f64 / seconds / 1e6,
                s.nodes,
                s.leaves,
                s.empty_leaves,
                s.max_depth,
                s.mean_depth,
                s.mean_primitives_per_leaf,
                s.memory_bytes as f64 / 1e6
            );
            previous = Some((n, seconds));
        }
    }
    let g = bunny();
    let t = KdTree::build(&g, &KdTreeOptions::default());
    println!("bunny: {} triangles, build {:.3} s, {:?}", g.primitive_count(), t.stats().build_seconds, t.stats());
    let t = KdTree::build(&g, &KdTreeOptions { split: SplitMethod::SpatialMedian, ..KdTreeOptions::default() });
    println!("bunny spatial median: build {:.3} s, {:?}", t.stats().build_seconds, t.stats());
}

fn speed() {
    println!("== trace speed (one thread, CPU time, closest hit, best of 3) ==");
    let g = bunny();
    let rays = conformance::camera_rays_at(&g.bounds(), 512, 512);
    let list = ListAccelerator::new(&g);
    let list_rays = &rays[..4096.min(rays.len())];
    // An evenly spread subset for the list.
    let step = rays.len() / 4096;
    let list_rays: Vec<Ray> = if step > 0 { rays.iter().step_by(step).copied().take(4096).collect() } else { list_rays.to_vec() };
    let (list_s, list_hits) = trace(&list, &list_rays);
    let list_rate = list_rays.len() as f64 / list_s;
    println!("bunny list: {} rays in {list_s:.3} s = {:.0} rays/s ({list_hits} hits)", list_rays.len(), list_rate);
    for (label, options) in [
        ("sah watertight", KdTreeOptions::default()),
        ("sah projection", KdTreeOptions { triangle_test: TriangleTest::Projection, ..KdTreeOptions::default() }),
        ("median watertight", KdTreeOptions { split: SplitMethod::SpatialMedian, ..KdTreeOptions::default() }),
        (
            "median projection",
            KdTreeOptions { split: SplitMethod::SpatialMedian, triangle_test: TriangleTest::Projection, ..KdTreeOptions::default() },
        ),
    ] {
        let tree = KdTree::build(&g, &options);
        let (s, hits) = trace(&tree, &rays);
        let (ls, _) = trace(&tree, &list_rays);
        let rate = rays.len() as f64 / s;
        println!(
            "bunny kd-tree {label}: {} camera rays in {s:.3} s = {:.2} M rays/s ({hits} hits); vs list on the same {} rays: {:.0}x",
            rays.len(),
            rate / 1e6,
            list_rays.len(),
            list_s / ls
        );
        let (s, n) = repeat(|| rays.iter().filter(|r| tree.occluded(r)).count());
        println!("   occluded: {:.2} M rays/s ({n})", rays.len() as f64 / s / 1e6);
    }
    for (name, g) in scenes::size_ladder(1_000_000) {
        let rays = conformance::camera_rays_at(&g.bounds(), 256, 256);
        for (label, test) in [("watertight", TriangleTest::Watertight), ("projection", TriangleTest::Projection)] {
            let tree = KdTree::build(&g, &KdTreeOptions { triangle_test: test, ..KdTreeOptions::default() });
            let (s, _) = trace(&tree, &rays);
            println!("{name} {label}: {:.2} M camera rays/s", rays.len() as f64 / s / 1e6);
        }
    }
}

fn sweep() {
    println!("== SAH parameter sweep: CPU seconds of build / trace (camera 512² + 262k random rays), one thread ==");
    let cases: Vec<(String, Geometry)> = vec![("bunny".into(), bunny())]
        .into_iter()
        .chain(scenes::size_ladder(100_000).into_iter().skip(2))
        .chain([("mixed".to_string(), scenes::mixed(5))])
        .collect();
    for (name, g) in &cases {
        let mut rays = conformance::camera_rays_at(&g.bounds(), 512, 512);
        rays.extend(conformance::random_rays(&g.bounds(), 262_144, 1));
        for traversal_cost in [10.0, 15.0, 25.0] {
            for empty_bonus in [0.8, 0.9, 1.0] {
                for min_leaf_primitives in [1, 2] {
                    let options = KdTreeOptions { traversal_cost, empty_bonus, min_leaf_primitives, ..KdTreeOptions::default() };
                    let (build_s, tree) = timed(|| KdTree::build(g, &options));
                    let (s, _) = trace(&tree, &rays);
                    let st = tree.stats();
                    println!(
                        "{name} Ct={traversal_cost} Ci=20 bonus={empty_bonus} minleaf={min_leaf_primitives}: build {build_s:.2} s, trace {s:.2} s, {} nodes, {:.1} MB",
                        st.nodes,
                        st.memory_bytes as f64 / 1e6
                    );
                }
            }
        }
    }
}

/// Build time (one thread) and trace time of the binned SAH's threshold and bin count,
/// against the exact sweep everywhere.
fn binning(max_triangles: usize) {
    println!("== binned SAH: threshold x bins; CPU seconds of build (one thread) / trace (camera 512² + 262k random rays) ==");
    let cases: Vec<(String, Geometry)> =
        vec![("bunny".into(), bunny())].into_iter().chain(scenes::size_ladder(max_triangles).into_iter().skip(2)).collect();
    let settings =
        [(usize::MAX, 128), (65_536, 128), (16_384, 128), (4096, 128), (1024, 32), (1024, 128), (1024, 256), (256, 128), (64, 128)];
    for (name, g) in &cases {
        let mut rays = conformance::camera_rays_at(&g.bounds(), 512, 512);
        rays.extend(conformance::random_rays(&g.bounds(), 262_144, 1));
        let mut reference: Option<(f64, f64)> = None;
        for &(binned_above, sah_bins) in &settings {
            let options = KdTreeOptions { binned_above, sah_bins, ..KdTreeOptions::default() };
            let runs = if g.primitive_count() >= 1_000_000 { 1 } else { 3 };
            let (build_s, tree) = best_of(runs, || one_thread(|| timed(|| KdTree::build(g, &options))));
            let (s, _) = best_of(3, || trace(&tree, &rays));
            let (rb, rt) = *reference.get_or_insert((build_s, s));
            let st = tree.stats();
            let label = if binned_above == usize::MAX { "exact".to_string() } else { format!("above {binned_above} bins {sah_bins}") };
            println!(
                "{name} {label}: build {build_s:.3} s ({:.2}x), trace {s:.3} s ({:.3}x), {} nodes, {:.2} refs/leaf",
                build_s / rb,
                s / rt,
                st.nodes,
                st.mean_primitives_per_leaf
            );
        }
    }
}

/// Build (one thread) and trace CPU seconds of the SAH constants beyond the first sweep's
/// range: higher traversal costs (bigger leaves, which the SIMD blocks test cheaply).
fn constants(max_triangles: usize) {
    println!("== SAH constants: CPU seconds of build (one thread) / trace (camera 512² + 262k random rays) ==");
    let cases: Vec<(String, Geometry)> = vec![("bunny".into(), bunny())]
        .into_iter()
        .chain(scenes::size_ladder(max_triangles).into_iter().skip(2))
        .chain([("mixed".to_string(), scenes::mixed(5))])
        .collect();
    // KD_CONSTANTS="Ct,bonus,minleaf,Cblock;…" (Cblock 0: blocks not priced, the linear SAH).
    let settings: Vec<(f32, f32, usize, f32)> = std::env::var("KD_CONSTANTS")
        .ok()
        .map(|v| {
            v.split(';')
                .map(|c| {
                    let f: Vec<&str> = c.split(',').collect();
                    (f[0].parse().unwrap(), f[1].parse().unwrap(), f[2].parse().unwrap(), f[3].parse().unwrap())
                })
                .collect()
        })
        .unwrap_or_else(|| {
            vec![(25.0, 0.9, 1, 0.0), (25.0, 0.9, 1, 40.0), (25.0, 0.9, 1, 60.0), (25.0, 0.9, 1, 80.0), (40.0, 0.9, 1, 60.0)]
        });
    for (name, g) in &cases {
        let mut rays = conformance::camera_rays_at(&g.bounds(), 512, 512);
        rays.extend(conformance::random_rays(&g.bounds(), 262_144, 1));
        let mut reference: Option<(f64, f64)> = None;
        for &(traversal_cost, empty_bonus, min_leaf_primitives, block_cost) in &settings {
            let block_intersection_cost = (block_cost > 0.0).then_some(block_cost);
            let options =
                KdTreeOptions { traversal_cost, empty_bonus, min_leaf_primitives, block_intersection_cost, ..KdTreeOptions::default() };
            let runs = if g.primitive_count() >= 1_000_000 { 1 } else { 3 };
            let (build_s, tree) = best_of(runs, || one_thread(|| timed(|| KdTree::build(g, &options))));
            let (s, _) = best_of(3, || trace(&tree, &rays));
            let (rb, rt) = *reference.get_or_insert((build_s, s));
            let st = tree.stats();
            println!(
                "{name} Ct={traversal_cost} bonus={empty_bonus} minleaf={min_leaf_primitives} Cb={block_cost}: build {build_s:.3} s ({:.2}x), trace {s:.3} s ({:.3}x), {} nodes, {:.2} refs/leaf, {:.1} MB",
                build_s / rb,
                s / rt,
                st.nodes,
                st.mean_primitives_per_leaf,
                st.memory_bytes as f64 / 1e6
            );
        }
    }
}

/// Fingerprints of the trees built over the test scenes with several option sets: a change
/// to the builder that prints the same lines builds the same trees. The trees of
/// `kdtree-binned` (binned to the leaves) come after all the others, so that the lines of the
/// other option sets keep their order.
fn fingerprints(max_triangles: usize) {
    let cases: Vec<(String, Geometry)> = vec![("bunny".into(), bunny())]
        .into_iter()
        .chain(scenes::size_ladder(max_triangles))
        .chain([("mixed".to_string(), scenes::mixed(5))])
        .collect();
    let option_sets = [
        ("default", KdTreeOptions::default()),
        ("exact", KdTreeOptions { binned_above: usize::MAX, ..KdTreeOptions::default() }),
        ("15/0.8/2", KdTreeOptions { traversal_cost: 15.0, empty_bonus: 0.8, min_leaf_primitives: 2, ..KdTreeOptions::default() }),
        ("median", KdTreeOptions { split: SplitMethod::SpatialMedian, ..KdTreeOptions::default() }),
    ];
    // KD_LINEAR=1: without block leaves, so the SAH prices every primitive alike.
    let linear = std::env::var_os("KD_LINEAR").is_some();
    let print = |name: &str, label: &str, g: &Geometry, options: &KdTreeOptions| {
        let options = &KdTreeOptions { block_leaves_from: if linear { usize::MAX } else { options.block_leaves_from }, ..*options };
        let (seconds, tree) = one_thread(|| timed(|| KdTree::build(g, options)));
        println!("{name} {label}: {:016x} ({} nodes, {seconds:.3} s)", tree.fingerprint(), tree.stats().nodes);
    };
    for (name, g) in &cases {
        for (label, options) in &option_sets {
            if g.primitive_count() > 200_000 && *label != "default" {
                continue;
            }
            print(name, label, g, options);
        }
    }
    // The backend `kdtree-binned`, on every scene (it is that backend's only setting).
    let binned = KdTreeOptions { binned_to_leaves: true, ..KdTreeOptions::default() };
    for (name, g) in &cases {
        print(name, "kdtree-binned", g, &binned);
    }
}

/// The build binned to the leaves against the default (exact below 65,536 primitives):
/// build CPU seconds (one thread) and trace CPU seconds (camera 512² + 262k random rays),
/// by `sah_bins` (`KD_BINS=a,b,…`, default 128: the small nodes get at most 32).
fn to_leaves(max_triangles: usize) {
    println!("== binned to the leaves: CPU seconds of build (one thread) / trace (camera 512² + 262k random rays) ==");
    let cases: Vec<(String, Geometry)> =
        vec![("bunny".into(), bunny())].into_iter().chain(scenes::size_ladder(max_triangles).into_iter().skip(2)).collect();
    let bins: Vec<usize> =
        std::env::var("KD_BINS").ok().map(|v| v.split(',').filter_map(|b| b.parse().ok()).collect()).unwrap_or(vec![128]);
    for (name, g) in &cases {
        let mut rays = conformance::camera_rays_at(&g.bounds(), 512, 512);
        rays.extend(conformance::random_rays(&g.bounds(), 262_144, 1));
        let mut reference: Option<(f64, f64)> = None;
        for &b in [0].iter().chain(&bins) {
            let options = if b == 0 {
                KdTreeOptions::default()
            } else {
                KdTreeOptions { binned_to_leaves: true, sah_bins: b, ..KdTreeOptions::default() }
            };
            let runs = if g.primitive_count() >= 1_000_000 { 1 } else { 3 };
            let (build_s, tree) = best_of(runs, || one_thread(|| timed(|| KdTree::build(g, &options))));
            let (s, _) = best_of(3, || trace(&tree, &rays));
            let (rb, rt) = *reference.get_or_insert((build_s, s));
            let st = tree.stats();
            let label = if b == 0 { "default".to_string() } else { format!("binned to the leaves, sah_bins {b}") };
            println!(
                "{name} {label}: build {build_s:.3} s ({:.2}x, {:.2} M tri/s), trace {s:.3} s ({:.3}x), {} nodes, {:.2} refs/leaf",
                build_s / rb,
                g.primitive_count() as f64 / build_s / 1e6,
                s / rt,
                st.nodes,
                st.mean_primitives_per_leaf
            );
        }
    }
}

fn main() {
    let what = std::env::args().nth(1).unwrap_or_else(|| "all".into());
    if what == "to_leaves" {
        to_leaves(std::env::args().nth(2).and_then(|a| a.parse().ok()).unwrap_or(1_000_000));
    }
    if what == "build" || what == "all" {
        build_times();
    }
    if what == "speed" || what == "all" {
        speed();
    }
    if what == "sweep" || what == "all" {
        sweep();
    }
    if what == "fingerprints" {
        fingerprints(std::env::args().nth(2).and_then(|a| a.parse().ok()).unwrap_or(1_000_000));
    }
    if what == "constants" {
        constants(std::env::args().nth(2).and_then(|a| a.parse().ok()).unwrap_or(1_000_000));
    }
    if what == "binning" {
        binning(std::env::args().nth(2).and_then(|a| a.parse().ok()).unwrap_or(1_000_000));
    }
}
