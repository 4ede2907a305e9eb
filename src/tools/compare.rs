//! `turboray compare`: the same rays through several backends, every difference classified.

use std::fmt::Write as _;
use std::path::Path;

use crate::accel::backend::Backend;
use crate::accel::kdtree::KdTreeOptions;
use crate::accel::AcceleratorKind;
use crate::scene::Scene;
use crate::testkit::conformance::{compare_with_recorded, random_rays, record, ComparisonReport, Tolerances};

/// One candidate's comparison with the reference backend.
#[derive(Clone, Debug)]
pub struct CompareRow {
    pub reference: AcceleratorKind,
    pub candidate: AcceleratorKind,
    pub report: ComparisonReport,
}

/// What `compare` measured.
#[derive(Clone, Debug)]
pub struct CompareResult {
    pub camera_rays: usize,
    pub random_rays: usize,
    pub shadow_rays: usize,
    pub tolerances: Tolerances,
    pub rows: Vec<CompareRow>,
}

impl CompareResult {
    /// True when no candidate has a real mismatch.
    #[must_use]
    pub fn is_clean(&self) -> bool {
        self.rows.iter().all(|r| r.report.is_clean())
    }

    /// The table `turboray compare` prints, one line per `\n`: the rays traced (`scene` names
    /// the scene), the tolerances, a header, then one line per candidate followed by up to
    /// three of its differences.
    #[must_use]
    pub fn table(&self, scene: &Path) -> String {
        let mut out = String::new();
        let total = self.camera_rays + self.random_rays + self.shadow_rays;
        let _ = writeln!(
            out,
            "{}: {total} rays ({} camera, {} random through the scene's bounds, {} shadow), both queries each",
            scene.display(),
            self.camera_rays,
            self.random_rays,
            self.shadow_rays
        );
        let t = &self.tolerances;
        let _ = writeln!(
            out,
            "tolerances: t within {:.0e} relative; an edge is within {:.0e} (barycentric) of a triangle's edge or a sphere's silhouette, a ray within cos {:.0e} of a triangle's plane, or a hit within {:.0e} of the origin",
            t.relative_t, t.barycentric_edge, t.grazing_cosine, t.near_origin
        );
        let _ = writeln!(
            out,
            "{:<16} {:>10} {:>10} {:>8} {:>8} {:>10} | {:>10} {:>8} {:>10} | {:>12}",
            "reference→accel", "rays", "same", "ties", "edge", "mismatches", "occl same", "occl edge", "occl mism", "max rel t err"
        );
        for row in &self.rows {
            let r = &row.report;
            let _ = writeln!(
                out,
                "{:<16} {:>10} {:>10} {:>8} {:>8} {:>10} | {:>10} {:>8} {:>10} | {:>12.2e}",
                format!("{}→{}", row.reference, row.candidate),
                r.rays,
                r.same,
                r.ties,
                r.edge,
                r.mismatches,
                r.occlusion_same,
                r.occlusion_edge,
                r.occlusion_mismatches,
                r.max_rel_t_error
            );
            for e in r.examples.iter().take(3) {
                let _ = writeln!(out, "    example: {:?} ray {:?}: {:?} vs {:?}", e.query, e.ray, e.reference, e.candidate);
            }
        }
        out
    }

    /// One JSON object per candidate (`turboray compare --json`): `reference`, `accel`, `rays`,
    /// `same`, `ties`, `edge`, `mismatches` (closest-hit and occlusion together),
    /// `closest_mismatches`, `occlusion_same`, `occlusion_edge`, `occlusion_mismatches`,
    /// `max_rel_t_error`.
    #[must_use]
    pub fn json_lines(&self) -> Vec<serde_json::Value> {
        self.rows
            .iter()
            .map(|row| {
                let r = &row.report;
                serde_json::json!({
                    "reference": row.reference.name(),
                    "accel": row.candidate.name(),
                    "rays": r.rays,
                    "same": r.same,
                    "ties": r.ties,
                    "edge": r.edge,
                    "mismatches": r.mismatches + r.occlusion_mismatches,
                    "closest_mismatches": r.mismatches,
                    "occlusion_same": r.occlusion_same,
                    "occlusion_edge": r.occlusion_edge,
                    "occlusion_mismatches": r.occlusion_mismatches,
                    "max_rel_t_error": r.max_rel_t_error,
                })
            })
            .collect()
    }
}

/// Traces the scene's camera rays, `random` rays through the scene's bounds and the shadow
/// rays from the reference's hits to every light through each backend of `kinds` (the first
/// is the reference), both queries (closest hit and occlusion) for every ray. When the scene
/// moves, each ray has its own time in the shutter.
///
/// # Errors
/// A message when fewer than two backends are named or one cannot be built.
pub fn compare(scene: &Scene, kinds: &[AcceleratorKind], random: usize, seed: u64) -> Result<CompareResult, String> {
    if kinds.len() < 2 {
        return Err("compare needs at least two backends (for example --accel kdtree,embree)".into());
    }
    let options = KdTreeOptions::default();
    let backends = kinds.iter().map(|&k| Backend::build(k, &scene.geometry, &options)).collect::<Result<Vec<_>, _>>()?;
    let reference = &backends[0];
    let mut rays = super::camera_rays(scene, seed);
    let camera_count = rays.len();
    let bounds = scene.geometry.bounds();
    let mut random_set = if bounds.is_empty() { Vec::new() } else { random_rays(&bounds, random, seed) };
    super::assign_times(scene, seed, &mut random_set);
    let random_count = random_set.len();
    rays.extend(random_set);
    let shadows = super::shadow_rays(scene, reference, &rays);
    let shadow_count = shadows.len();
    rays.extend(shadows);
    let recorded = record(reference, &rays);
    let tolerances = Tolerances::default();
    let rows = backends[1..]
        .iter()
        .map(|candidate| CompareRow {
            reference: reference.kind(),
            candidate: candidate.kind(),
            report: compare_with_recorded(&scene.geometry, &recorded, reference, candidate, &rays, &tolerances),
        })
        .collect();
    Ok(CompareResult { camera_rays: camera_count, random_rays: random_count, shadow_rays: shadow_count, tolerances, rows })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_and_the_json_have_a_row_per_candidate() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/billiard.ray");
        let mut scene = Scene::load(&path).unwrap();
        scene.set_resolution(8, 6);
        let kinds = [AcceleratorKind::List, AcceleratorKind::KdTree, AcceleratorKind::KdTreeBinned];
        let result = compare(&scene, &kinds, 100, 1).unwrap();
        assert!(result.is_clean());
        let table = result.table(&path);
        let lines: Vec<&str> = table.lines().filter(|l| !l.starts_with("    example: ")).collect();
        assert_eq!(lines.len(), 5, "{table}");
        assert!(lines[0].starts_with(&format!("{}: ", path.display())) && lines[0].ends_with("shadow), both queries each"), "{table}");
        assert!(lines[1].starts_with("tolerances: ") && lines[2].starts_with("reference→accel"), "{table}");
        assert!(lines[3].starts_with("list→kdtree ") && lines[4].starts_with("list→kdtree-binned "), "{table}");
        let json = result.json_lines();
        assert_eq!(json.len(), 2);
        assert_eq!((&json[1]["reference"], &json[1]["accel"]), (&"list".into(), &"kdtree-binned".into()));
        let rays = (result.camera_rays + result.random_rays + result.shadow_rays) as u64;
        assert_eq!(json[0]["rays"].as_u64(), Some(rays));
        assert_eq!(json[0]["mismatches"], 0);
    }
}
