//! `turboray bench`: build each backend, then trace identical ray sets on one thread.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use crate::accel::backend::Backend;
use crate::accel::kdtree::{KdTreeOptions, KdTreeStats};
use crate::accel::{Accelerator, AcceleratorKind, PACKET_LANES};
use crate::math::Ray;
use crate::scene::Scene;
use crate::testkit::ladder::LadderScene;
use crate::testkit::scenes::TestRng;

/// Rays per second of one backend on one ray set.
#[derive(Clone, Copy, Debug, Default)]
pub struct Throughput {
    pub rays: usize,
    pub seconds: f64,
}

impl Throughput {
    /// Millions of rays per second.
    #[must_use]
    pub fn mrays_per_second(&self) -> f64 {
        self.rays as f64 / self.seconds.max(1e-12) / 1e6
    }
}

/// The measurements of one backend.
#[derive(Clone, Debug)]
pub struct BenchRow {
    pub kind: AcceleratorKind,
    pub primitives: usize,
    pub build_seconds: f64,
    /// The kd-tree's statistics (of its static part), for the kd-tree.
    pub kdtree: Option<KdTreeStats>,
    pub primary: Throughput,
    pub shadow: Throughput,
    pub incoherent: Throughput,
    /// The primary rays in packets of [`PACKET_LANES`] neighbouring pixels
    /// ([`Accelerator::intersect_packet`]).
    pub primary_packets: Throughput,
    /// The shadow rays in packets of [`PACKET_LANES`] ([`Accelerator::occluded_packet`]).
    pub shadow_packets: Throughput,
}

/// What `bench` measured: one row per backend, in the order asked.
#[derive(Clone, Debug)]
pub struct BenchResult {
    /// Runs per ray set (the fastest counts), as asked.
    pub repeats: usize,
    pub rows: Vec<BenchRow>,
}

impl BenchResult {
    /// The table `turboray bench` prints, one line per `\n`: the scene (`scene` names it) and
    /// the ray counts, a header, then one line per backend with its build time and Mrays/s per
    /// ray set, one ray at a time and (primary and shadow rays) in packets (with more than one
    /// backend, each followed by its ratio to the first backend's), and for a kd-tree a line of
    /// its statistics.
    #[must_use]
    pub fn table(&self, scene: &Path) -> String {
        let rows = &self.rows;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{}: {} primitives; one thread; {} primary, {} shadow, {} incoherent rays; best of {}",
            scene.display(),
            rows.first().map_or(0, |r| r.primitives),
            rows.first().map_or(0, |r| r.primary.rays),
            rows.first().map_or(0, |r| r.shadow.rays),
            rows.first().map_or(0, |r| r.incoherent.rays),
            self.repeats
        );
        let _ = writeln!(
            out,
            "{:<13} {:>10} {:>16} {:>16} {:>16} {:>16} {:>16}",
            "accel",
            "build s",
            "primary Mrays/s",
            "shadow Mrays/s",
            "incoh. Mrays/s",
            format!("primary ×{PACKET_LANES}"),
            format!("shadow ×{PACKET_LANES}")
        );
        let Some(first) = rows.first() else { return out };
        let rate = |row: &BenchRow, set: fn(&BenchRow) -> &Throughput| {
            let ratio = if rows.len() > 1 {
                format!(" ({:.2}×)", set(row).mrays_per_second() / set(first).mrays_per_second().max(1e-12))
            } else {
                String::new()
            };
            format!("{:.3}{ratio}", set(row).mrays_per_second())
        };
        for row in rows {
            let _ = writeln!(
                out,
                "{:<13} {:>10.4} {:>16} {:>16} {:>16} {:>16} {:>16}",
                row.kind.name(),
                row.build_seconds,
                rate(row, |r| &r.primary),
                rate(row, |r| &r.shadow),
                rate(row, |r| &r.incoherent),
                rate(row, |r| &r.primary_packets),
                rate(row, |r| &r.shadow_packets),
            );
            if let Some(s) = &row.kdtree {
                let _ = writeln!(
                    out,
                    "         kd-tree: {} nodes, {} leaves ({} empty), depth max {} mean {:.1}, {:.2} primitives per leaf, {:.1} MiB",
                    s.nodes,
                    s.leaves,
                    s.empty_leaves,
                    s.max_depth,
                    s.mean_depth,
                    s.mean_primitives_per_leaf,
                    s.memory_bytes as f64 / (1024.0 * 1024.0)
                );
            }
        }
        out
    }

    /// One JSON object per backend (`turboray bench --json`): `accel`, `primitives`, `build_s`,
    /// `primary_mrays_s`, `shadow_mrays_s`, `incoherent_mrays_s`, `primary_packets_mrays_s`,
    /// `shadow_packets_mrays_s`, `primary_rays`, `shadow_rays`, `incoherent_rays`, and for a
    /// kd-tree `kdtree` (an object of its statistics).
    #[must_use]
    pub fn json_lines(&self) -> Vec<serde_json::Value> {
        self.rows
            .iter()
            .map(|row| {
                let mut line = serde_json::json!({
                    "accel": row.kind.name(),
                    "primitives": row.primitives,
                    "build_s": row.build_seconds,
                    "primary_mrays_s": row.primary.mrays_per_second(),
                    "shadow_mrays_s": row.shadow.mrays_per_second(),
                    "incoherent_mrays_s": row.incoherent.mrays_per_second(),
                    "primary_packets_mrays_s": row.primary_packets.mrays_per_second(),
                    "shadow_packets_mrays_s": row.shadow_packets.mrays_per_second(),
                    "primary_rays": row.primary.rays,
                    "shadow_rays": row.shadow.rays,
                    "incoherent_rays": row.incoherent.rays,
                });
                if let Some(s) = &row.kdtree {
                    line["kdtree"] = serde_json::json!({
                        "nodes": s.nodes, "leaves": s.leaves, "empty_leaves": s.empty_leaves,
                        "max_depth": s.max_depth, "mean_depth": s.mean_depth,
                        "mean_primitives_per_leaf": s.mean_primitives_per_leaf, "memory_bytes": s.memory_bytes,
                    });
                }
                line
            })
            .collect()
    }
}

/// Incoherent rays: origins uniform inside `bounds`, directions uniform on the sphere.
#[must_use]
pub fn incoherent_rays(scene: &Scene, count: usize, seed: u64) -> Vec<Ray> {
    let bounds = scene.geometry.bounds();
    if bounds.is_empty() {
        return Vec::new();
    }
    let mut rng = TestRng::new(seed);
    let mut rays: Vec<Ray> = (0..count)
        .map(|_| {
            let u = glam::Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            let origin = bounds.min + u * bounds.extent();
            let z = 2.0 * rng.next_f32() - 1.0;
            let phi = std::f32::consts::TAU * rng.next_f32();
            let r = (1.0 - z * z).max(0.0).sqrt();
            Ray::new(origin, glam::Vec3::new(r * phi.cos(), r * phi.sin(), z))
        })
        .collect();
    super::assign_times(scene, seed, &mut rays);
    rays
}

/// A timing of a ray set lasts at least this long (seconds): the set is traced as many times
/// over as that takes (after one untimed pass, which also warms the caches) and the time is
/// divided by the passes. The thread CPU clock advances at scheduling ticks (4 ms here), so a
/// single pass of a few tens of milliseconds would be off by up to a tenth.
pub const SHORTEST_TIMING: f64 = 0.25;

/// Seconds per pass of `trace` over `rays` (by the thread's CPU time,
/// [`super::timing::timed`]: other processes' load on a shared machine inflates the wall
/// clock, much less a thread's own time), in passes of at least [`SHORTEST_TIMING`] in all.
fn time_passes(rays: &[Ray], trace: impl Fn(&Ray) -> bool) -> Throughput {
    time_whole_passes(rays, || rays.iter().filter(|ray| trace(ray)).count())
}

/// [`time_passes`] with `pass` tracing all of `rays` (and counting its hits).
fn time_whole_passes(rays: &[Ray], pass: impl Fn() -> usize) -> Throughput {
    if rays.is_empty() {
        return Throughput::default();
    }
    let start = Instant::now();
    std::hint::black_box(pass());
    let once = start.elapsed().as_secs_f64().max(1e-9);
    let passes = ((SHORTEST_TIMING / once).ceil() as usize).clamp(1, 1 << 20);
    let (seconds, count) = super::timing::timed(|| (0..passes).map(|_| pass()).sum::<usize>());
    std::hint::black_box(count);
    Throughput { rays: rays.len(), seconds: seconds / passes as f64 }
}

/// Closest hits of `rays`, timed by [`time_passes`].
pub fn time_closest(backend: &dyn Accelerator, rays: &[Ray]) -> Throughput {
    time_passes(rays, |ray| backend.intersect(ray).is_some())
}

/// Occlusion of `rays`, timed by [`time_passes`].
pub fn time_occluded(backend: &dyn Accelerator, rays: &[Ray]) -> Throughput {
    time_passes(rays, |ray| backend.occluded(ray))
}

/// Closest hits of `rays` by [`Accelerator::intersect_packet`] (packets of [`PACKET_LANES`]
/// consecutive rays), timed as [`time_passes`].
pub fn time_closest_packets(backend: &dyn Accelerator, rays: &[Ray]) -> Throughput {
    let hits = std::cell::RefCell::new(vec![None; rays.len()]);
    time_whole_passes(rays, || {
        let mut hits = hits.borrow_mut();
        backend.intersect_packet(rays, &mut hits);
        hits.iter().filter(|h| h.is_some()).count()
    })
}

/// Occlusion of `rays` by [`Accelerator::occluded_packet`], timed as [`time_passes`].
pub fn time_occluded_packets(backend: &dyn Accelerator, rays: &[Ray]) -> Throughput {
    let occluded = std::cell::RefCell::new(vec![false; rays.len()]);
    time_whole_passes(rays, || {
        let mut occluded = occluded.borrow_mut();
        backend.occluded_packet(rays, &mut occluded);
        occluded.iter().filter(|&&o| o).count()
    })
}

/// Builds every backend of `kinds` and traces, on the calling thread, the scene camera's
/// primary rays (closest hit), the shadow rays from the first backend's hits to every light
/// (occlusion) and `incoherent` random rays inside the scene's bounds (closest hit). Each
/// ray set is timed `repeats` times ([`time_passes`]: passes of at least [`SHORTEST_TIMING`]
/// seconds) and the fastest kept.
///
/// # Errors
/// A message when a backend cannot be built.
pub fn bench(scene: &Scene, kinds: &[AcceleratorKind], incoherent: usize, repeats: usize, seed: u64) -> Result<BenchResult, String> {
    let options = KdTreeOptions::default();
    let primary = super::camera_rays(scene, seed);
    let random = incoherent_rays(scene, incoherent, seed);
    let mut shadow: Option<Vec<Ray>> = None;
    let mut rows = Vec::new();
    for &kind in kinds {
        let start = Instant::now();
        let backend = Backend::build(kind, &scene.geometry, &options)?;
        let build_seconds = start.elapsed().as_secs_f64();
        let kdtree = match &backend {
            Backend::KdTree(t) => Some(t.static_part().stats()),
            _ => None,
        };
        let shadow = shadow.get_or_insert_with(|| super::shadow_rays(scene, &backend, &primary));
        let best = |f: &dyn Fn() -> Throughput| {
            (0..repeats.max(1)).map(|_| f()).min_by(|a, b| a.seconds.total_cmp(&b.seconds)).unwrap_or_default()
        };
        rows.push(BenchRow {
            kind,
            primitives: scene.geometry.primitive_count(),
            build_seconds,
            kdtree,
            primary: best(&|| time_closest(&backend, &primary)),
            shadow: best(&|| time_occluded(&backend, shadow)),
            incoherent: best(&|| time_closest(&backend, &random)),
            primary_packets: best(&|| time_closest_packets(&backend, &primary)),
            shadow_packets: best(&|| time_occluded_packets(&backend, shadow)),
        });
    }
    Ok(BenchResult { repeats, rows })
}

/// The scene of a ladder entry ([`crate::testkit::ladder`]) at `width` × `height`: its
/// geometry under one grey material, its camera and one white point light.
///
/// # Errors
/// The resolution's message ([`Scene::set_requested_resolution`]) when `width` × `height` is
/// out of range.
pub fn ladder_scene(entry: &LadderScene, width: u32, height: u32) -> Result<Scene, String> {
    let v = |name: &str, p: glam::Vec3| format!(r#"<{name} x="{}" y="{}" z="{}"/>"#, p.x, p.y, p.z);
    let text = format!(
        r#"<TurboRAY unit="1"><Materials><Material name="grey"><Diffuse r="0.7" g="0.7" b="0.7"/></Material></Materials>
<Scene><PointLight><Color r="1" g="1" b="1"/><Translate x="{}" y="{}" z="{}"/></PointLight></Scene>
<Render width="320" height="240" aa="1"><Camera>{}{}<Lens fov="{}"/></Camera></Render></TurboRAY>"#,
        entry.light.x,
        entry.light.y,
        entry.light.z,
        v("Position", entry.eye),
        v("LookAt", entry.look_at),
        entry.fov
    );
    let mut scene = Scene::from_text(&text, Path::new(entry.name)).map_err(|e| e.to_string())?;
    scene.set_requested_resolution(Some(width), Some(height))?;
    scene.geometry = entry.geometry.clone();
    Ok(scene)
}

/// The backends the ladder compares, the kd-tree first (ratios are to it).
pub const LADDER_BACKENDS: [AcceleratorKind; 3] = [AcceleratorKind::KdTree, AcceleratorKind::Embree, AcceleratorKind::EmbreeNative];

/// One scene of `turboray bench --ladder`: its name, triangles and [`bench`]'s rows for
/// [`LADDER_BACKENDS`] (those built).
#[derive(Clone, Debug)]
pub struct LadderRow {
    pub name: &'static str,
    pub triangles: usize,
    pub result: BenchResult,
}

impl LadderRow {
    /// The kd-tree's heap bytes per triangle ([`KdTreeStats::memory_bytes`]: nodes, leaf
    /// reference lists, triangle corners and blocks, ids).
    #[must_use]
    pub fn kdtree_bytes_per_triangle(&self) -> f64 {
        let s = self.result.rows.first().and_then(|r| r.kdtree);
        s.map_or(0.0, |s| s.memory_bytes as f64 / self.triangles.max(1) as f64)
    }

    /// The kd-tree's rate over `kind`'s on one ray set (> 1: the kd-tree is faster); `None`
    /// when `kind` was not measured.
    #[must_use]
    pub fn ratio(&self, kind: AcceleratorKind, set: fn(&BenchRow) -> &Throughput) -> Option<f64> {
        let kd = self.result.rows.first()?;
        let other = self.result.rows.iter().find(|r| r.kind == kind)?;
        Some(set(kd).mrays_per_second() / set(other).mrays_per_second().max(1e-12))
    }
}

/// Runs [`bench`] with [`LADDER_BACKENDS`] (those this build has) on every scene of
/// `ladder` at `width` × `height` primary rays, calling `progress` after each scene.
///
/// # Errors
/// A message when a backend cannot be built.
pub fn ladder(
    ladder: &[LadderScene],
    (width, height): (u32, u32),
    incoherent: usize,
    repeats: usize,
    seed: u64,
    progress: &mut dyn FnMut(&LadderRow),
) -> Result<Vec<LadderRow>, String> {
    let kinds: Vec<AcceleratorKind> = LADDER_BACKENDS.into_iter().filter(|k| k.is_built()).collect();
    let mut rows = Vec::new();
    for entry in ladder {
        let scene = ladder_scene(entry, width, height)?;
        let result = bench(&scene, &kinds, incoherent, repeats, seed)?;
        let row = LadderRow { name: entry.name, triangles: scene.geometry.primitive_count(), result };
        progress(&row);
        rows.push(row);
    }
    Ok(rows)
}

/// The ladder's summary table (markdown): per scene the triangles, build times, the
/// kd-tree's bytes per triangle and Mrays/s, per ray set the kd-tree's rate over `embree`'s
/// and over `embree-native`'s (> 1: the kd-tree is faster), and for the packets of primary and
/// shadow rays the kd-tree's rate over `embree`'s packets and over its own rays one by one.
#[must_use]
pub fn ladder_table(rows: &[LadderRow]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "| scene | triangles | build s kd / embree | kd B/tri | kd Mrays/s prim / shad / inc | kd ÷ embree prim / shad / inc | kd ÷ embree-native prim / shad / inc | packets ×{PACKET_LANES}: kd ÷ embree prim / shad | kd packets ÷ kd rays prim / shad |"
    );
    let _ = writeln!(out, "|---|---:|---|---:|---|---|---|---|---|");
    let sets: [fn(&BenchRow) -> &Throughput; 3] = [|r| &r.primary, |r| &r.shadow, |r| &r.incoherent];
    for row in rows {
        let kd = &row.result.rows[0];
        let build = |kind| row.result.rows.iter().find(|r| r.kind == kind).map_or("–".to_string(), |r| format!("{:.2}", r.build_seconds));
        let ratios = |kind| sets.map(|set| row.ratio(kind, set).map_or("–".to_string(), |x| format!("{x:.2}"))).join(" / ");
        let packets: [fn(&BenchRow) -> &Throughput; 2] = [|r| &r.primary_packets, |r| &r.shadow_packets];
        let packet_ratios =
            packets.map(|set| row.ratio(AcceleratorKind::Embree, set).map_or("–".to_string(), |x| format!("{x:.2}"))).join(" / ");
        let gains = [(packets[0], sets[0]), (packets[1], sets[1])]
            .map(|(p, one)| format!("{:.2}", p(kd).mrays_per_second() / one(kd).mrays_per_second().max(1e-12)))
            .join(" / ");
        let _ = writeln!(
            out,
            "| {} | {} | {} / {} | {:.0} | {} | {} | {} | {} | {} |",
            row.name,
            row.triangles,
            build(AcceleratorKind::KdTree),
            build(AcceleratorKind::Embree),
            row.kdtree_bytes_per_triangle(),
            sets.map(|set| format!("{:.2}", set(kd).mrays_per_second())).join(" / "),
            ratios(AcceleratorKind::Embree),
            ratios(AcceleratorKind::EmbreeNative),
            packet_ratios,
            gains,
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn billiard() -> (std::path::PathBuf, Scene) {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/billiard.ray");
        let mut scene = Scene::load(&path).unwrap();
        scene.set_resolution(8, 6);
        (path, scene)
    }

    #[test]
    fn the_table_has_a_line_per_backend_and_ratios_only_beside_another_backend() {
        let (path, scene) = billiard();
        let both = bench(&scene, &[AcceleratorKind::List, AcceleratorKind::KdTree], 50, 1, 1).unwrap();
        let table = both.table(&path);
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(lines.len(), 5, "{table}");
        assert!(lines[0].ends_with("13 primitives; one thread; 48 primary, 80 shadow, 50 incoherent rays; best of 1"), "{table}");
        assert!(lines[2].starts_with("list ") && lines[2].contains("(1.00×)"), "{table}");
        assert!(lines[3].starts_with("kdtree ") && lines[4].starts_with("         kd-tree: 17 nodes"), "{table}");
        let alone = bench(&scene, &[AcceleratorKind::List], 50, 1, 1).unwrap().table(&path);
        assert!(!alone.contains("×)"), "no ratio without another backend: {alone}");
        let json = both.json_lines();
        assert_eq!(json.len(), 2);
        assert_eq!((&json[0]["accel"], &json[1]["accel"]), (&"list".into(), &"kdtree".into()));
        assert!(json[0].get("kdtree").is_none() && json[1]["kdtree"]["nodes"] == 17);
        assert_eq!(json[1]["incoherent_rays"], 50);
    }

    #[test]
    fn a_timing_traces_whole_passes_and_reports_seconds_per_pass() {
        let rays: Vec<Ray> = (0..100).map(|i| Ray::new(glam::Vec3::splat(i as f32), glam::Vec3::X)).collect();
        let calls = std::cell::Cell::new(0usize);
        let started = Instant::now();
        let t = time_passes(&rays, |ray| {
            calls.set(calls.get() + 1);
            std::hint::black_box(ray.origin.x) > 50.0
        });
        let wall = started.elapsed().as_secs_f64();
        assert_eq!(t.rays, 100);
        assert!(calls.get() % 100 == 0 && calls.get() >= 200, "{} calls: a warm-up pass and at least one timed", calls.get());
        let passes = calls.get() / 100 - 1;
        assert!(t.seconds > 0.0 && t.seconds * passes as f64 <= wall + 0.01, "{t:?} over {passes} passes in {wall} s");
        assert_eq!(time_passes(&[], |_| true).rays, 0);
    }

    #[test]
    fn the_ladder_table_has_a_row_per_scene_with_the_kdtree_bytes_per_triangle() {
        let entry = LadderScene {
            name: "tiny",
            geometry: crate::testkit::scenes::geometry_from_meshes(vec![crate::testkit::ladder::terrain(8, 1)]),
            eye: glam::Vec3::new(0.0, 2.0, 2.0),
            look_at: glam::Vec3::ZERO,
            fov: 45.0,
            light: glam::Vec3::new(0.0, 3.0, 0.0),
        };
        let scene = ladder_scene(&entry, 8, 6).unwrap();
        assert_eq!((scene.camera.width, scene.camera.height, scene.lights.len()), (8, 6, 1));
        let too_big = ladder_scene(&entry, 70_000, 52_500).unwrap_err();
        assert!(too_big.starts_with("--width/--height 70000×52500: expected 1 to 65536 pixels per side"), "{too_big}");
        let rows = ladder(&[entry], (8, 6), 20, 1, 1, &mut |_| {}).unwrap();
        assert_eq!(rows.len(), 1);
        let kd = rows[0].result.rows[0].kdtree.expect("the kd-tree comes first");
        assert!((rows[0].kdtree_bytes_per_triangle() - kd.memory_bytes as f64 / 128.0).abs() < 1e-9);
        let table = ladder_table(&rows);
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(lines.len(), 3, "{table}");
        assert!(lines[2].starts_with("| tiny | 128 | "), "{table}");
        assert_eq!(lines[2].matches(" / ").count(), 1 + 2 + 2 + 2 + 1 + 1, "{table}");
    }
}
