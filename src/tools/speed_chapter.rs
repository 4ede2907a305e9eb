//! `turboray speed-chapter` (and `cargo bench --bench speed_chapter`): the thesis' speed
//! chapter (algorithms.md §6) measured on turboray.
//!
//! Each row compares two settings of one scene (the files in `scenes/speed/`, and the bunny
//! for the accelerators), rendered in the same run, interleaved, best of a few repeats. Per
//! setting it reports the render's wall time, its rays and its RMSE against a converged
//! reference of the row (the same scene with many more samples, rendered with another seed so
//! its noise is independent; cached as EXR when a cache directory is given
//! ([`reference_cache`]), keyed by the scene text, the setting, the size and the crate
//! version: delete the cache after changing the renderer). Targets are reported, never asserted: timings on a shared machine are noisy.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use crate::accel::backend::Backend;
use crate::accel::kdtree::{KdTreeOptions, SplitMethod};
use crate::accel::AcceleratorKind;
use crate::film::Film;
use crate::integrator::RayCounts;
use crate::light::LightShape;
use crate::render::{render_backend, RenderStatistics};
use crate::sampling::Sampler5d;
use crate::scene::Scene;
use crate::tools::reference_cache;

/// The seed of every reference render (the measured renders keep the scene's seed 0), so a
/// reference's noise is independent of the images it judges.
pub const REFERENCE_SEED: u64 = 0x5EED_F00D;

/// The narrowest image the chapter renders (the accelerator row renders a quarter of it).
pub const MIN_WIDTH: u32 = 8;
/// The widest.
pub const MAX_WIDTH: u32 = 4096;

/// What to measure and how hard.
#[derive(Clone, Debug)]
pub struct SpeedChapterOptions {
    /// The directory holding `speed/*.ray` and `bunny.ray` (the project's `scenes/`).
    pub scenes: PathBuf,
    /// Image width; the height keeps the scenes' 4:3. The antialiasing + depth-of-field row,
    /// 512 primary rays per pixel, renders at half this width.
    pub width: u32,
    /// Render threads of every row but the threads row (0 = all cores).
    pub threads: usize,
    /// Renders per setting; the fastest counts.
    pub repeats: usize,
    /// A reference has this many times the samples of the setting it judges (a quarter of it
    /// for the two expensive rows: antialiasing + depth of field, motion blur with soft
    /// shadows).
    pub reference_factor: u32,
    /// Where converged references are kept between runs (`None`: rendered every run).
    pub cache: Option<PathBuf>,
}

impl SpeedChapterOptions {
    /// The defaults of the command: 160 × 120, all cores, best of 3, references at 16×.
    #[must_use]
    pub fn new(scenes: PathBuf, cache: Option<PathBuf>) -> Self {
        Self { scenes, width: 160, threads: 0, repeats: 3, reference_factor: 16, cache }
    }
}

/// One measured setting.
#[derive(Clone, Debug)]
pub struct Measurement {
    pub label: String,
    /// The fastest render's wall time (the pre-passes included, the accelerator's build not).
    pub seconds: f64,
    pub rays: RayCounts,
    /// RMSE against the row's reference.
    pub rmse: f64,
    pub width: u32,
    pub height: u32,
}

/// How a row's ratio reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RatioKind {
    /// The variant costs more: ratio = variant time / baseline time.
    Slower,
    /// The variant saves time: ratio = baseline time / variant time.
    Faster,
}

/// A row's target: the variant at least `speedup` times faster than the baseline, with at
/// most `max_rmse_increase` (a fraction) more RMSE when given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Target {
    pub speedup: f64,
    pub max_rmse_increase: Option<f64>,
}

/// One row of the chapter.
#[derive(Clone, Debug)]
pub struct Row {
    pub name: String,
    pub baseline: Measurement,
    pub variant: Measurement,
    pub kind: RatioKind,
    /// The thesis' figure for this row, as it reported it ("" when it gave none).
    pub thesis: &'static str,
    /// How the row's reference was made.
    pub reference: String,
    pub target: Option<Target>,
}

impl Row {
    /// The time ratio, ≥ 1 when the row goes the expected way (see [`RatioKind`]).
    #[must_use]
    pub fn ratio(&self) -> f64 {
        let (b, v) = (self.baseline.seconds.max(1e-9), self.variant.seconds.max(1e-9));
        match self.kind {
            RatioKind::Slower => v / b,
            RatioKind::Faster => b / v,
        }
    }

    /// The variant's RMSE relative to the baseline's, minus 1 (0.1 = 10 % more error); 0 when
    /// both are 0.
    #[must_use]
    pub fn rmse_increase(&self) -> f64 {
        if self.baseline.rmse == 0.0 {
            if self.variant.rmse == 0.0 {
                0.0
            } else {
                f64::INFINITY
            }
        } else {
            self.variant.rmse / self.baseline.rmse - 1.0
        }
    }

    /// Whether the target is met (`None` without a target).
    #[must_use]
    pub fn target_met(&self) -> Option<bool> {
        let t = self.target?;
        let faster = self.kind == RatioKind::Faster && self.ratio() >= t.speedup;
        Some(faster && t.max_rmse_increase.is_none_or(|m| self.rmse_increase() <= m))
    }
}

/// The measured chapter.
#[derive(Clone, Debug)]
pub struct SpeedChapter {
    pub options: SpeedChapterOptions,
    pub rows: Vec<Row>,
    /// The threads the rows other than the threads row ran on.
    pub threads: usize,
}

/// Which backend renders a setting.
#[derive(Clone, Copy, Debug)]
struct Backing {
    kind: AcceleratorKind,
    split: SplitMethod,
}

const KDTREE: Backing = Backing { kind: AcceleratorKind::KdTree, split: SplitMethod::Sah };

/// One setting of a scene: the file, what is changed after loading it, how it is rendered.
struct Setup {
    /// Names the setting in the log, in its group's rows ([`RowPlan`]) and, for a reference,
    /// in the cache key; unique within a group.
    label: String,
    file: &'static str,
    adjust: Box<dyn Fn(&mut Scene)>,
    backing: Backing,
    threads: usize,
    /// The image is the options' width divided by this.
    shrink: u32,
    /// The 5-D sampler of its 5-D renders (and of the 5-D renders [`Setup::five_d`] makes
    /// like it).
    sampler: Sampler5d,
}

impl Setup {
    fn new(label: impl Into<String>, file: &'static str, threads: usize, adjust: impl Fn(&mut Scene) + 'static) -> Self {
        Self { label: label.into(), file, adjust: Box::new(adjust), backing: KDTREE, threads, shrink: 1, sampler: Sampler5d::default() }
    }

    fn sampled(mut self, sampler: Sampler5d) -> Self {
        self.sampler = sampler;
        self
    }

    fn backed(mut self, backing: Backing) -> Self {
        self.backing = backing;
        self
    }

    fn shrunk(mut self, shrink: u32) -> Self {
        self.shrink = shrink;
        self
    }

    /// `like`'s scene file, size, backend and threads, in 5D with `samples` primary rays per
    /// pixel (`like`'s own adjustment left out), labelled `5D N`.
    fn five_d(like: &Setup, samples: u32) -> Self {
        Setup::new(format!("5D {samples}"), like.file, like.threads, move |s| set_5d(s, samples))
            .backed(like.backing)
            .shrunk(like.shrink)
            .sampled(like.sampler)
    }
}

/// What a group's RMSE is measured against.
enum Reference {
    /// A converged render of this setup (with [`REFERENCE_SEED`], cached when the options give
    /// a cache); the rows say so by its label.
    Converged(Setup),
    /// The image of the group's first setup; the rows say so by this text.
    FirstImage(&'static str),
}

/// A row of the table: its two setups named by their labels in its group. In `name`,
/// `baseline` and `variant`, `{samples}` stands for the 5D sample count the group found
/// ([`Group::equal_rmse_5d`]).
struct RowPlan {
    name: &'static str,
    baseline: &'static str,
    variant: &'static str,
    kind: RatioKind,
    thesis: &'static str,
    target: Option<Target>,
}

impl RowPlan {
    /// A row whose variant costs more ([`RatioKind::Slower`]).
    fn slower(name: &'static str, baseline: &'static str, variant: &'static str, thesis: &'static str) -> Self {
        Self { name, baseline, variant, kind: RatioKind::Slower, thesis, target: None }
    }

    /// A row whose variant saves time ([`RatioKind::Faster`]).
    fn faster(name: &'static str, baseline: &'static str, variant: &'static str, thesis: &'static str) -> Self {
        Self { name, baseline, variant, kind: RatioKind::Faster, thesis, target: None }
    }

    fn with_target(mut self, target: Option<Target>) -> Self {
        self.target = target;
        self
    }
}

/// Setups of one scene measured together (interleaved, against one reference) and the rows
/// made of them. A setup whose backend this build lacks is left out, and with it the rows
/// that name it.
struct Group {
    reference: Reference,
    setups: Vec<Setup>,
    /// `(label, max)`: before the group is measured, its setup of that label is measured alone
    /// and the fewest 5D samples that reach its RMSE are found ([`Runner::equal_rmse_5d`], at
    /// most `max`); the group then also measures [`Setup::five_d`] of that setup, labelled
    /// `5D {samples}` in the rows.
    equal_rmse_5d: Option<(&'static str, u32)>,
    rows: Vec<RowPlan>,
}

/// Turns every light into a point at its centre: one shadow ray, hard shadows.
pub fn make_lights_points(scene: &mut Scene) {
    for light in &mut scene.lights {
        light.shape = LightShape::Point;
        light.samples = 1;
    }
}

/// Sets every area light's shadow rays.
pub fn set_light_samples(scene: &mut Scene, samples: u32) {
    for light in scene.lights.iter_mut().filter(|l| l.shape != LightShape::Point) {
        light.samples = samples;
    }
}

fn set_5d(scene: &mut Scene, samples: u32) {
    scene.settings.raytrace5d = true;
    scene.settings.samples_5d = samples;
}

fn set_refraction(scene: &mut Scene, samples: u32, dispersion: f32) {
    for m in scene.materials.iter_mut().filter(|m| m.refraction != glam::Vec3::ZERO) {
        m.refraction_samples = samples;
        m.refraction_dispersion = dispersion;
    }
}

fn set_time_samples(scene: &mut Scene, samples: u32) {
    if let Some((n, _)) = &mut scene.settings.motion_blur {
        *n = samples;
    }
}

fn motion_mask_off(scene: &mut Scene) {
    scene.settings.motion_mask = false;
}

fn no_antialiasing(scene: &mut Scene) {
    scene.settings.antialiasing = false;
}

/// Loads, renders and measures setups, telling `log` of each render.
struct Runner<'o, 'l> {
    options: &'o SpeedChapterOptions,
    log: &'l mut dyn FnMut(&str),
}

impl Runner<'_, '_> {
    fn load(&self, setup: &Setup) -> Result<(Scene, String), String> {
        let path = self.options.scenes.join(setup.file);
        let text = std::fs::read_to_string(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let mut scene = Scene::from_text(&text, &path).map_err(|e| e.to_string())?;
        let width = (self.options.width / setup.shrink).max(2);
        let height = ((u64::from(width) * u64::from(scene.settings.height) / u64::from(scene.settings.width)) as u32).max(1);
        scene.set_resolution(width, height);
        scene.settings.sampler_5d = setup.sampler;
        (setup.adjust)(&mut scene);
        Ok((scene, text))
    }

    /// Builds the setup's backend and renders once.
    fn render(&self, scene: &Scene, setup: &Setup) -> Result<(Film, RenderStatistics), String> {
        let options = KdTreeOptions { split: setup.backing.split, ..KdTreeOptions::default() };
        let backend = Backend::build(setup.backing.kind, &scene.geometry, &options)?;
        let quiet = |_: usize, _: usize| {};
        let result = render_backend(scene, &backend, setup.threads, &quiet, &AtomicBool::new(false));
        result.map_err(|e| format!("cannot start the render threads: {e}"))
    }

    /// The reference image of `setup` (rendered with [`REFERENCE_SEED`]), from the cache when
    /// it holds one for the same scene text, size and setting: `STEM-WxH-KEY.exr`, KEY a
    /// [`reference_cache::key`] of the scene text, the size, the seed and the setup's label.
    fn reference(&mut self, setup: &Setup) -> Result<Film, String> {
        let (mut scene, text) = self.load(setup)?;
        scene.settings.seed = REFERENCE_SEED;
        let (width, height) = (scene.settings.width, scene.settings.height);
        let render = |runner: &mut Self| -> Result<(Film, ()), String> {
            let (film, statistics) = runner.render(&scene, setup)?;
            (runner.log)(&format!(
                "reference {} ({}): {:.1} s, {:.1} M rays",
                setup.file,
                setup.label,
                statistics.seconds,
                statistics.rays.total() as f64 / 1e6
            ));
            Ok((film, ()))
        };
        let Some(directory) = &self.options.cache else { return render(self).map(|(film, ())| film) };
        let key = reference_cache::key(
            "turboray speed chapter reference 1",
            text.as_bytes(),
            &format!("{width}x{height} seed {REFERENCE_SEED} {}", setup.label),
        );
        let stem = Path::new(setup.file).file_stem().map_or_else(String::new, |s| s.to_string_lossy().into_owned());
        let path = directory.join(format!("{stem}-{width}x{height}-{key:016x}.exr"));
        let (film, rendered) = reference_cache::get_or_render(&path, width, height, || render(self))?;
        if rendered.is_none() {
            (self.log)(&format!("reference {} ({}): cached {}", setup.file, setup.label, path.display()));
        }
        Ok(film)
    }

    /// Renders every setup `repeats` times, interleaved (so a change in the machine's load
    /// touches all alike), keeping each one's fastest time; the RMSE is against `reference`,
    /// or against the first setup's image when it is `None`.
    fn measure(&mut self, setups: &[Setup], reference: Option<&Film>) -> Result<Vec<Measurement>, String> {
        let scenes = setups.iter().map(|s| self.load(s).map(|(scene, _)| scene)).collect::<Result<Vec<_>, _>>()?;
        let mut best: Vec<Option<(Film, RenderStatistics)>> = setups.iter().map(|_| None).collect();
        for _ in 0..self.options.repeats.max(1) {
            for ((setup, scene), best) in setups.iter().zip(&scenes).zip(&mut best) {
                let (film, statistics) = self.render(scene, setup)?;
                if best.as_ref().is_none_or(|(_, b)| statistics.seconds < b.seconds) {
                    *best = Some((film, statistics));
                }
            }
        }
        let best: Vec<(Film, RenderStatistics)> = best.into_iter().map(|b| b.expect("at least one repeat")).collect();
        let reference = reference.unwrap_or(&best[0].0);
        let mut out = Vec::new();
        for (setup, (film, statistics)) in setups.iter().zip(&best) {
            let rmse = film.error_against(reference).ok_or("a reference of another size")?.rmse;
            (self.log)(&format!(
                "{} {}: {:.3} s, {:.2} M rays, RMSE {rmse:.5}",
                setup.file,
                setup.label,
                statistics.seconds,
                statistics.rays.total() as f64 / 1e6
            ));
            out.push(Measurement {
                label: setup.label.clone(),
                seconds: statistics.seconds,
                rays: statistics.rays,
                rmse,
                width: film.width,
                height: film.height,
            });
        }
        Ok(out)
    }

    /// The smallest 5D sample count ([`Setup::five_d`] of `like`) whose RMSE against
    /// `reference` is at most `target`: doubling from 8, then bisection to within 1/8. Capped
    /// at `max` (returned when even that misses the target).
    fn equal_rmse_5d(&mut self, like: &Setup, target: f64, max: u32, reference: &Film) -> Result<u32, String> {
        let rmse_at = |runner: &mut Self, n: u32| -> Result<f64, String> {
            let setup = Setup::five_d(like, n);
            let (scene, _) = runner.load(&setup)?;
            let (film, _) = runner.render(&scene, &setup)?;
            let rmse = film.error_against(reference).ok_or("a reference of another size")?.rmse;
            (runner.log)(&format!("{} 5D {n}: RMSE {rmse:.5} (nested {target:.5})", like.file));
            Ok(rmse)
        };
        let (mut low, mut high) = (0u32, 8u32);
        while rmse_at(self, high)? > target {
            if high >= max {
                return Ok(max);
            }
            low = high;
            high = (high * 2).min(max);
        }
        while high - low > (high / 8).max(1) {
            let middle = (low + high) / 2;
            if rmse_at(self, middle)? > target {
                low = middle;
            } else {
                high = middle;
            }
        }
        Ok(high)
    }

    /// Measures one group: its reference, the equal-RMSE search when it has one, then its
    /// setups; returns its rows.
    fn measure_group(&mut self, group: Group) -> Result<Vec<Row>, String> {
        let (reference, reference_text) = match &group.reference {
            Reference::Converged(setup) => (Some(self.reference(setup)?), setup.label.clone()),
            Reference::FirstImage(text) => (None, (*text).to_owned()),
        };
        let mut setups: Vec<Setup> = group.setups.into_iter().filter(|s| s.backing.kind.is_built()).collect();
        let mut samples = None;
        if let Some((label, max)) = group.equal_rmse_5d {
            let like = setups.iter().find(|s| s.label == label).expect("the equal-RMSE search names a setup of its group");
            let reference = reference.as_ref().expect("an equal-RMSE search has a converged reference");
            let target = self.measure(std::slice::from_ref(like), Some(reference))?[0].rmse;
            let found = self.equal_rmse_5d(like, target, max, reference)?;
            setups.push(Setup::five_d(like, found));
            samples = Some(found);
        }
        let measured = self.measure(&setups, reference.as_ref())?;
        let fill = |text: &str| samples.map_or_else(|| text.to_owned(), |n| text.replace("{samples}", &n.to_string()));
        let find = |label: &str| measured.iter().find(|m| m.label == fill(label));
        let rows = group.rows.iter().filter_map(|plan| {
            Some(Row {
                name: fill(plan.name),
                baseline: find(plan.baseline)?.clone(),
                variant: find(plan.variant)?.clone(),
                kind: plan.kind,
                thesis: plan.thesis,
                reference: reference_text.clone(),
                target: plan.target,
            })
        });
        Ok(rows.collect())
    }
}

/// The chapter as data: every group of setups and its rows, in the table's order.
fn groups(options: &SpeedChapterOptions) -> Vec<Group> {
    let threads = options.threads;
    let k = options.reference_factor.max(1);
    // The two expensive rows' references: a quarter of the factor.
    let k4 = (k / 4).max(1);
    let (shadows, glossy, glass, motion, bunny) =
        ("speed/shadows.ray", "speed/glossy.ray", "speed/glass.ray", "speed/motion.ray", "bunny.ray");
    let dense = "speed/shadows_dense.ray";
    let soft_shadows_reference =
        || Setup::new(format!("2 lights × {} rays", 48 * k), shadows, threads, move |s| set_light_samples(s, 48 * k));
    let probes = |p: u32| move |s: &mut Scene| s.settings.shadow_probes = p as f32 / 48.0;
    let embree_native = Backing { kind: AcceleratorKind::EmbreeNative, split: SplitMethod::Sah };
    let prediction = Some(Target { speedup: 1.4, max_rmse_increase: Some(0.10) });
    let mut chapter = vec![
        // Shadows: hard, soft 48, prediction. The kd-tree answers a bundle of shadow rays from
        // the primitives in its hull; Embree's own triangles trace them one by one, as the
        // thesis did: prediction measured there too.
        Group {
            reference: Reference::Converged(soft_shadows_reference()),
            setups: vec![
                Setup::new("2 point lights", shadows, threads, make_lights_points),
                Setup::new("2 lights × 48 rays", shadows, threads, |_| {}),
                Setup::new("probes 6/48", shadows, threads, probes(6)),
                Setup::new("probes 12/48", shadows, threads, probes(12)),
                Setup::new("probes 24/48", shadows, threads, probes(24)),
                Setup::new("probes 36/48", shadows, threads, probes(36)),
                Setup::new("2 lights × 48 rays, Embree", shadows, threads, |_| {}).backed(embree_native),
                Setup::new("probes 24/48, Embree", shadows, threads, probes(24)).backed(embree_native),
            ],
            equal_rmse_5d: None,
            rows: vec![
                RowPlan::slower("hard → soft shadows (2 lights, 48 rays)", "2 point lights", "2 lights × 48 rays", "≈ 48× slower"),
                RowPlan::faster("prediction 6/48 (12.5 % probes)", "2 lights × 48 rays", "probes 6/48", "3.4× faster"),
                RowPlan::faster("prediction 12/48 (25 % probes)", "2 lights × 48 rays", "probes 12/48", "“66 % faster”"),
                RowPlan::faster("prediction 24/48 (50 % probes)", "2 lights × 48 rays", "probes 24/48", "1.6× faster; “45 % faster”")
                    .with_target(prediction),
                RowPlan::faster("prediction 36/48 (75 % probes)", "2 lights × 48 rays", "probes 36/48", "“25 % faster”"),
                RowPlan::faster(
                    "prediction 24/48, shadow rays one by one (Embree's own triangles)",
                    "2 lights × 48 rays, Embree",
                    "probes 24/48, Embree",
                    "1.6× faster; “45 % faster”",
                )
                .with_target(prediction),
                RowPlan::faster(
                    "soft 48: one by one (Embree's own triangles) → kd-tree bundles",
                    "2 lights × 48 rays, Embree",
                    "2 lights × 48 rays",
                    "",
                ),
            ],
        },
        // Shadows on a scene the rows above were not tuned on (issue 19): a grid of balls and
        // a fence of slats under a rectangle light of 64 rays and a sphere light of 36, seen
        // from another camera; prediction with the kd-tree's one-walk bundles.
        Group {
            reference: Reference::Converged(Setup::new(format!("dense: 2 lights × {} rays", 64 * k), dense, threads, move |s| {
                set_light_samples(s, 64 * k);
            })),
            setups: vec![
                Setup::new("dense: 64 + 36 rays", dense, threads, |_| {}),
                Setup::new("dense: probes 1/2", dense, threads, |s| s.settings.shadow_probes = 0.5),
            ],
            equal_rmse_5d: None,
            rows: vec![RowPlan::faster(
                "prediction 50 % (dense shadows: rectangle 64 rays + sphere 36)",
                "dense: 64 + 36 rays",
                "dense: probes 1/2",
                "",
            )
            .with_target(Some(Target { speedup: 1.3, max_rmse_increase: Some(0.10) }))],
        },
        // Blurry reflection.
        Group {
            reference: Reference::Converged(Setup::new(format!("{} glossy rays", 9 * k), glossy, threads, move |s| {
                s.settings.blurry_reflection = Some((9 * k, 0.5));
            })),
            setups: vec![
                Setup::new("mirror", glossy, threads, |_| {}),
                Setup::new("9 glossy rays", glossy, threads, |s| s.settings.blurry_reflection = Some((9, 0.5))),
            ],
            equal_rmse_5d: None,
            rows: vec![RowPlan::slower("mirror → 9 glossy rays (dispersion 0.5)", "mirror", "9 glossy rays", "≈ 6× slower")],
        },
        // Translucency.
        Group {
            reference: Reference::Converged(Setup::new(format!("{} refracted rays", 32 * k), glass, threads, move |s| {
                set_refraction(s, 32 * k, 0.3);
            })),
            setups: vec![
                Setup::new("clear", glass, threads, |_| {}),
                Setup::new("32 translucent rays", glass, threads, |s| set_refraction(s, 32, 0.3)),
            ],
            equal_rmse_5d: None,
            rows: vec![RowPlan::slower("clear → 32 translucent rays (dispersion 0.3)", "clear", "32 translucent rays", "≈ 32× slower")],
        },
        // Antialiasing + depth of field: nested (16 × 32 = 512 primary rays) against 5D at the
        // same RMSE, at half the width; with the default sampler, then the thesis' (strata
        // paired by permutations).
        dof_5d_group(
            Sampler5d::Net,
            "AA 4×4 + DOF 32 nested (512 rays) → 5D {samples} rays at equal RMSE (+ soft 9; half width)",
            "3.75× faster (5D 128 rays)",
            Some(Target { speedup: 3.0, max_rmse_increase: None }),
            threads,
            k4,
        ),
        dof_5d_group(
            Sampler5d::Permuted,
            "AA 4×4 + DOF 32 nested (512 rays) → 5D permuted {samples} rays at equal RMSE (+ soft 9; half width)",
            "",
            None,
            threads,
            k4,
        ),
        // Motion blur: the mask, with point lights and with soft shadows (6 rays).
        point_light_mask_group(
            motion,
            "motion blur 64 → with mask (point lights)",
            Target { speedup: 2.0, max_rmse_increase: Some(0.10) },
            threads,
            k,
        ),
        Group {
            reference: Reference::Converged(Setup::new(format!("{} time rays", 64 * k4), motion, threads, move |s| {
                motion_mask_off(s);
                set_time_samples(s, 64 * k4);
            })),
            setups: vec![
                Setup::new("64 time rays", motion, threads, motion_mask_off),
                Setup::new("64 time rays, mask", motion, threads, |_| {}),
            ],
            equal_rmse_5d: None,
            rows: vec![RowPlan::faster(
                "motion blur 64 + soft 6 → with mask",
                "64 time rays",
                "64 time rays, mask",
                "with mask 26 min; 5D 50 min",
            )],
        },
    ];
    // The mask on movers of other kinds (point lights: the mask's own error, without the
    // soft shadows' noise it also trades).
    chapter.extend(
        MOVERS
            .iter()
            .map(|&(file, row)| point_light_mask_group(file, row, Target { speedup: 1.0, max_rmse_increase: Some(0.10) }, threads, k)),
    );
    chapter.extend(vec![
        // Accelerators: the bunny, one ray per pixel; the RMSE is against the list's image. The
        // list, about a thousand times slower, renders a quarter of the width (beside the
        // kd-tree at that size).
        Group {
            reference: Reference::FirstImage("the list backend's image"),
            setups: vec![
                Setup::new("list", bunny, threads, no_antialiasing)
                    .backed(Backing { kind: AcceleratorKind::List, split: SplitMethod::Sah })
                    .shrunk(4),
                Setup::new("kd-tree SAH", bunny, threads, no_antialiasing).shrunk(4),
            ],
            equal_rmse_5d: None,
            rows: vec![RowPlan::faster(
                "list → kd-tree SAH (bunny, 27,864 triangles; quarter width)",
                "list",
                "kd-tree SAH",
                "“hours into minutes”",
            )],
        },
        // At full width the list would take minutes: the kd-tree's image is the reference here
        // (the row above checks it against the list's).
        Group {
            reference: Reference::FirstImage("the kd-tree's image"),
            setups: vec![
                Setup::new("kd-tree SAH", bunny, threads, no_antialiasing),
                Setup::new("kd-tree spatial median", bunny, threads, no_antialiasing)
                    .backed(Backing { kind: AcceleratorKind::KdTree, split: SplitMethod::SpatialMedian }),
                Setup::new("Embree", bunny, threads, no_antialiasing)
                    .backed(Backing { kind: AcceleratorKind::Embree, split: SplitMethod::Sah }),
            ],
            equal_rmse_5d: None,
            rows: vec![
                RowPlan::slower("kd-tree SAH → spatial median (bunny)", "kd-tree SAH", "kd-tree spatial median", "SAH best"),
                RowPlan::faster("kd-tree SAH → Embree (bunny)", "kd-tree SAH", "Embree", ""),
            ],
        },
        // Threads.
        Group {
            reference: Reference::Converged(soft_shadows_reference()),
            setups: vec![Setup::new("1 thread", shadows, 1, |_| {}), Setup::new("2 threads", shadows, 2, |_| {})],
            equal_rmse_5d: None,
            rows: vec![RowPlan::faster("1 → 2 threads (soft shadows 48)", "1 thread", "2 threads", "“as many threads as cores”")
                .with_target(Some(Target { speedup: 1.9, max_rmse_increase: None }))],
        },
    ]);
    chapter
}

/// Nested AA 4×4 × DOF 32 on `speed/dof.ray` at half width against 5D by `sampler` at the same
/// RMSE (found by the equal-RMSE search), with the converged 5D reference of `512 · k4` rays.
fn dof_5d_group(sampler: Sampler5d, row: &'static str, thesis: &'static str, target: Option<Target>, threads: usize, k4: u32) -> Group {
    let dof = "speed/dof.ray";
    Group {
        reference: Reference::Converged(Setup::new(format!("5D {} rays", 512 * k4), dof, threads, move |s| set_5d(s, 512 * k4)).shrunk(2)),
        setups: vec![Setup::new("nested 4×4 × 32", dof, threads, |_| {}).shrunk(2).sampled(sampler)],
        equal_rmse_5d: Some(("nested 4×4 × 32", 2048)),
        rows: vec![RowPlan::faster(row, "nested 4×4 × 32", "5D {samples}", thesis).with_target(target)],
    }
}

/// 64 time rays on `file` with the lights made points, without and with the motion mask,
/// against `64 · k` time rays.
fn point_light_mask_group(file: &'static str, row: &'static str, target: Target, threads: usize, k: u32) -> Group {
    Group {
        reference: Reference::Converged(Setup::new(format!("{} time rays, point lights", 64 * k), file, threads, move |s| {
            make_lights_points(s);
            motion_mask_off(s);
            set_time_samples(s, 64 * k);
        })),
        setups: vec![
            Setup::new("64 time rays", file, threads, |s| {
                make_lights_points(s);
                motion_mask_off(s);
            }),
            Setup::new("64 time rays, mask", file, threads, make_lights_points),
        ],
        equal_rmse_5d: None,
        rows: vec![RowPlan::faster(row, "64 time rays", "64 time rays, mask", "").with_target(Some(target))],
    }
}

/// Scenes whose movers the motion mask must follow, and their rows.
const MOVERS: [(&str, &str); 4] = [
    ("speed/motion_fast.ray", "motion mask, fast ball (40 units in 100 ms, point lights)"),
    ("speed/motion_rotating.ray", "motion mask, spinning bar (half a turn, point lights)"),
    ("speed/motion_tiny.ray", "motion mask, tiny fast ball (radius 0.3, point lights)"),
    ("speed/motion_entering.ray", "motion mask, ball entering from off screen (point lights)"),
];

/// Measures every row of the chapter; `log` hears of each render as it finishes.
///
/// # Errors
/// A message when the width is outside [`MIN_WIDTH`]..=[`MAX_WIDTH`], a scene cannot be
/// loaded, a backend cannot be built or a reference cannot be cached.
pub fn run(options: &SpeedChapterOptions, log: &mut dyn FnMut(&str)) -> Result<SpeedChapter, String> {
    if !(MIN_WIDTH..=MAX_WIDTH).contains(&options.width) {
        return Err(format!("speed chapter: width {} is outside {MIN_WIDTH} to {MAX_WIDTH} pixels", options.width));
    }
    let mut runner = Runner { options, log };
    let mut rows = Vec::new();
    for group in groups(options) {
        rows.extend(runner.measure_group(group)?);
    }
    let threads =
        if options.threads == 0 { std::thread::available_parallelism().map_or(1, std::num::NonZero::get) } else { options.threads };
    Ok(SpeedChapter { options: options.clone(), rows, threads })
}

impl SpeedChapter {
    /// The chapter as a markdown table, with a line saying how it was measured.
    #[must_use]
    pub fn markdown(&self) -> String {
        let o = &self.options;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "turboray speed chapter: {} × {} (the AA + DOF row at half the width), {} thread(s), best of {}, references at {}× the samples (seed {REFERENCE_SEED:#x})\n",
            self.rows.first().map_or(o.width, |r| r.baseline.width),
            self.rows.first().map_or(0, |r| r.baseline.height),
            self.threads,
            o.repeats.max(1),
            o.reference_factor.max(1)
        );
        out.push_str("| row | seconds | turboray | thesis | rays | RMSE | reference | target |\n|---|---|---|---|---|---|---|---|\n");
        for row in &self.rows {
            let (b, v) = (&row.baseline, &row.variant);
            let ratio = match row.kind {
                RatioKind::Slower => format!("{:.2}× slower", row.ratio()),
                RatioKind::Faster => format!("{:.2}× faster", row.ratio()),
            };
            let mrays = |m: &Measurement| m.rays.total() as f64 / 1e6;
            let increase =
                if row.rmse_increase().is_finite() { format!(" ({:+.0} %)", 100.0 * row.rmse_increase()) } else { String::new() };
            let target = match (row.target, row.target_met()) {
                (Some(t), Some(met)) => {
                    let rmse = t.max_rmse_increase.map_or_else(String::new, |m| format!(", ≤ {:.0} % more RMSE", 100.0 * m));
                    format!("≥ {}× faster{rmse}: {}", t.speedup, if met { "met" } else { "**missed**" })
                }
                _ => String::new(),
            };
            let _ = writeln!(
                out,
                "| {} | {:.3} → {:.3} | {ratio} | {} | {:.2} M → {:.2} M | {:.5} → {:.5}{increase} | {} | {target} |",
                row.name,
                b.seconds,
                v.seconds,
                row.thesis,
                mrays(b),
                mrays(v),
                b.rmse,
                v.rmse,
                row.reference
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every row names two setups of its group (the 5D setup an equal-RMSE search adds is
    /// named `5D {samples}`, filled in once the count is found), labels are unique within a
    /// group, and the search names a setup.
    #[test]
    fn every_row_names_setups_of_its_group() {
        let groups = groups(&SpeedChapterOptions::new(PathBuf::from("scenes"), None));
        let mut rows = 0;
        for group in &groups {
            let mut labels: Vec<&str> = group.setups.iter().map(|s| s.label.as_str()).collect();
            if let Some((label, _)) = group.equal_rmse_5d {
                assert!(labels.contains(&label), "{label}");
                labels.push("5D {samples}");
            }
            let mut unique = labels.clone();
            unique.sort_unstable();
            unique.dedup();
            assert_eq!(unique.len(), labels.len(), "{labels:?}");
            for row in &group.rows {
                assert!(labels.contains(&row.baseline) && labels.contains(&row.variant), "{}: {labels:?}", row.name);
                rows += 1;
            }
        }
        assert_eq!(rows, 22);
    }
}
