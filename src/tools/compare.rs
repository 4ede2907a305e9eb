//! `turboray compare`: the same rays through several backends, every difference classified.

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
