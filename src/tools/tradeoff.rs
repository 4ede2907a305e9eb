//! `turboray tradeoff`: what a sampling setting buys in accuracy for what it costs in time.
//!
//! The scene is rendered once per value of one setting (and optionally of a second setting, as
//! a second series), each image is compared with a converged reference of the same scene and
//! seed, and the results are written as a CSV, a markdown table and a log-log plot of RMSE
//! against seconds.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use crate::accel::backend::Backend;
use crate::accel::kdtree::KdTreeOptions;
use crate::accel::AcceleratorKind;
use crate::film::{encode_png_rgb8, write_atomically};
use crate::render::{render_backend, render_backend_with_aovs, RenderOptions};
use crate::scene::{AdaptiveSampling, Scene, MAX_BUNDLE_SAMPLES, MAX_PRIMARY_SAMPLES_PER_PIXEL};
use crate::tools::plot::{log_log_plot, PlotPoint, PlotSeries};
use crate::tools::reference_cache;

/// A setting `tradeoff` can vary, and what it maps to in the scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Setting {
    /// `samples`: the pixel bundle. 5D: the primary rays per pixel (`samples`); nested: the
    /// antialiasing bundle (rays on a rows × columns grid of cells, jittered if the scene says
    /// `jitter="1"`; 1 = one ray through the pixel centre), each with the scene's time and lens
    /// bundles.
    Samples,
    /// `shadow-samples`: the shadow rays of every area light (SphereLight and RectangleLight
    /// `samples`, and the squares of `<SoftShadows>`); 1 = one ray to the light's centre.
    ShadowSamples,
    /// `shadow-probes`: `<SoftShadows probes>`, the fraction of each area light's shadow rays
    /// sent first (shadow prediction); 0 = off.
    ShadowProbes,
    /// `reflection-samples`: the bundle of every blurry reflection (materials with a
    /// reflection and a dispersion > 0, or all reflective ones under `<BlurryReflection>`).
    ReflectionSamples,
    /// `translucency-samples`: the bundle of every translucent refraction (materials with a
    /// refraction and a dispersion > 0).
    TranslucencySamples,
    /// `lens-samples`: the lens bundle of depth of field (nested mode).
    LensSamples,
    /// `time-samples`: the time bundle of motion blur (nested mode).
    TimeSamples,
    /// `depth`: the maximum recursion depth.
    Depth,
    /// `noise-target`: adaptive sampling to this relative standard error (`--noise-target`),
    /// up to `--max-samples` primary rays per pixel.
    NoiseTarget,
}

impl Setting {
    /// Every setting, in the order of the documentation.
    pub const ALL: [Setting; 9] = [
        Setting::Samples,
        Setting::ShadowSamples,
        Setting::ShadowProbes,
        Setting::ReflectionSamples,
        Setting::TranslucencySamples,
        Setting::LensSamples,
        Setting::TimeSamples,
        Setting::Depth,
        Setting::NoiseTarget,
    ];

    /// The name on the command line.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Setting::Samples => "samples",
            Setting::ShadowSamples => "shadow-samples",
            Setting::ShadowProbes => "shadow-probes",
            Setting::ReflectionSamples => "reflection-samples",
            Setting::TranslucencySamples => "translucency-samples",
            Setting::LensSamples => "lens-samples",
            Setting::TimeSamples => "time-samples",
            Setting::Depth => "depth",
            Setting::NoiseTarget => "noise-target",
        }
    }

    /// The setting of a command-line name.
    ///
    /// # Errors
    /// A message listing the names when `name` is none of them.
    pub fn from_name(name: &str) -> Result<Self, String> {
        Self::ALL.into_iter().find(|s| s.name() == name.trim()).ok_or_else(|| {
            let names: Vec<&str> = Self::ALL.iter().map(|s| s.name()).collect();
            format!("--vary {name}: unknown setting (expected one of: {})", names.join(", "))
        })
    }

    /// Parses one value: a count ≥ 1 (`depth`: ≥ 0) within the renderer's limits, a
    /// fraction in [0, 1] (`shadow-probes`) or a number > 0 (`noise-target`).
    fn parse_value(self, text: &str) -> Result<f64, String> {
        let bad = |expected: &str| format!("--vary {}: value \"{text}\": expected {expected}", self.name());
        match self {
            Setting::ShadowProbes => match text.trim().parse::<f64>() {
                Ok(v) if (0.0..=1.0).contains(&v) => Ok(v),
                _ => Err(bad("a fraction in [0, 1]")),
            },
            Setting::NoiseTarget => match text.trim().parse::<f64>() {
                Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
                _ => Err(bad("a relative standard error > 0 (for example 0.02)")),
            },
            Setting::Depth => match text.trim().parse::<u32>() {
                Ok(v) if v <= 1000 => Ok(f64::from(v)),
                _ => Err(bad("a depth from 0 to 1000")),
            },
            Setting::Samples => match text.trim().parse::<u64>() {
                Ok(v) if (1..=MAX_PRIMARY_SAMPLES_PER_PIXEL).contains(&v) => Ok(v as f64),
                _ => Err(bad(&format!("a sample count from 1 to {MAX_PRIMARY_SAMPLES_PER_PIXEL}"))),
            },
            _ => match text.trim().parse::<u32>() {
                Ok(v) if (1..=MAX_BUNDLE_SAMPLES).contains(&v) => Ok(f64::from(v)),
                _ => Err(bad(&format!("a sample count from 1 to {MAX_BUNDLE_SAMPLES}"))),
            },
        }
    }

    /// Whether the setting changes anything in `scene`.
    ///
    /// # Errors
    /// A message saying why not (for example soft-shadow samples on a scene without an
    /// area light).
    pub fn check_applies(self, scene: &Scene) -> Result<(), String> {
        let settings = &scene.settings;
        let why = match self {
            Setting::Samples | Setting::NoiseTarget => None,
            Setting::ShadowSamples | Setting::ShadowProbes => (!scene.lights.iter().any(|l| l.has_area()))
                .then_some("the scene has no area light (a SphereLight, a RectangleLight or <SoftShadows>)"),
            Setting::ReflectionSamples => (!scene.materials.iter().any(|m| is_glossy(scene, m)))
                .then_some("the scene has no blurry reflection (a <Reflection> with a dispersion > 0, or <BlurryReflection>)"),
            Setting::TranslucencySamples => (!scene.materials.iter().any(is_translucent))
                .then_some("the scene has no translucent material (a <Refraction> with a dispersion > 0)"),
            Setting::LensSamples if !scene.camera.has_lens() => Some("the scene has no depth of field (<DepthOfField>)"),
            Setting::LensSamples if settings.raytrace5d => {
                Some("in 5D mode every primary ray has its own lens point: vary `samples` instead")
            }
            Setting::TimeSamples if settings.motion_blur.is_none() => {
                Some("the scene has no motion blur (<MotionBlur> and something that moves)")
            }
            Setting::TimeSamples if settings.raytrace5d => Some("in 5D mode every primary ray has its own time: vary `samples` instead"),
            Setting::LensSamples | Setting::TimeSamples => None,
            Setting::Depth => (!scene.materials.iter().any(|m| m.reflection != glam::Vec3::ZERO || m.refraction != glam::Vec3::ZERO))
                .then_some("no material reflects or refracts, so the depth changes nothing"),
        };
        why.map_or(Ok(()), |why| Err(format!("--vary {}: {why}", self.name())))
    }

    /// Sets the setting to `value` in `scene` (checked by [`Self::check_applies`]).
    /// `max_samples` is the adaptive maximum for `noise-target`.
    fn apply(self, scene: &mut Scene, value: f64, max_samples: u32) -> Result<(), String> {
        let count = value as u32;
        match self {
            Setting::Samples => set_pixel_samples(scene, count),
            Setting::ShadowSamples => {
                for light in scene.lights.iter_mut().filter(|l| l.has_area()) {
                    light.samples = count;
                }
            }
            Setting::ShadowProbes => scene.settings.shadow_probes = value as f32,
            Setting::ReflectionSamples => {
                if let Some((_, dispersion)) = scene.settings.blurry_reflection {
                    scene.settings.blurry_reflection = Some((count, dispersion));
                }
                let glossy: Vec<bool> = scene.materials.iter().map(|m| is_glossy(scene, m)).collect();
                for (m, _) in scene.materials.iter_mut().zip(glossy).filter(|(_, g)| *g) {
                    m.reflection_samples = count;
                }
            }
            Setting::TranslucencySamples => {
                for m in scene.materials.iter_mut().filter(|m| is_translucent(m)) {
                    m.refraction_samples = count;
                }
            }
            Setting::LensSamples => scene.settings.lens_samples = count,
            Setting::TimeSamples => {
                if let Some((_, shutter)) = scene.settings.motion_blur {
                    scene.settings.motion_blur = Some((count, shutter));
                }
            }
            Setting::Depth => scene.settings.depth = count,
            Setting::NoiseTarget => scene.settings.adaptive = Some(AdaptiveSampling::new(value as f32, max_samples)?),
        }
        if scene.uniform_samples_per_pixel() > MAX_PRIMARY_SAMPLES_PER_PIXEL {
            return Err(format!(
                "--vary {} {value}: {} primary rays per pixel, at most {MAX_PRIMARY_SAMPLES_PER_PIXEL} are allowed",
                self.name(),
                scene.uniform_samples_per_pixel()
            ));
        }
        Ok(())
    }

    /// The default `K` of the reference for `values` (see [`Self::raise`]): 16 × the largest
    /// count (4 × for `reflection-samples` and `translucency-samples`, whose bundles multiply
    /// at every bounce); for `noise-target` the adaptive maximum (in nested mode divided by the time and
    /// lens rays of each antialiasing ray); for `shadow-probes` 16 × the scene's largest
    /// area-light sample count; for `depth` twice the largest value plus 4.
    fn default_reference(self, scene: &Scene, values: &[f64], max_samples: u32) -> u32 {
        let largest = values.iter().copied().fold(0.0, f64::max) as u32;
        match self {
            Setting::NoiseTarget => {
                let per_antialiasing_ray = if scene.settings.raytrace5d {
                    1
                } else {
                    let mut one = scene.clone();
                    set_pixel_samples(&mut one, 1);
                    one.uniform_samples_per_pixel().max(1) as u32
                };
                (max_samples / per_antialiasing_ray).max(1)
            }
            Setting::ShadowProbes => 16 * scene.lights.iter().filter(|l| l.has_area()).map(|l| l.samples).max().unwrap_or(1).max(1),
            Setting::Depth => 2 * largest + 4,
            // Glossy and translucent bundles multiply at every bounce: a smaller factor.
            Setting::ReflectionSamples | Setting::TranslucencySamples => 4 * largest.max(1),
            _ => 16 * largest.max(1),
        }
    }

    /// Raises the setting in `scene` to `k` for the reference: counts are set to `k`;
    /// `shadow-probes` turns prediction off and sets the area lights' samples to `k`;
    /// `noise-target` turns adaptive sampling off and sets the pixel bundle (`samples`) to `k`;
    /// `depth` is set to `k`.
    fn raise(self, scene: &mut Scene, k: u32) -> Result<(), String> {
        match self {
            Setting::ShadowProbes => {
                scene.settings.shadow_probes = 0.0;
                Setting::ShadowSamples.apply(scene, f64::from(k), 1)
            }
            Setting::NoiseTarget => {
                scene.settings.adaptive = None;
                Setting::Samples.apply(scene, f64::from(k), 1)
            }
            _ => self.apply(scene, f64::from(k), 1),
        }
    }

    /// What [`Self::raise`] does with `k`, for the reports.
    fn raised_description(self, k: u32) -> String {
        match self {
            Setting::ShadowProbes => format!("shadow-probes=0 and shadow-samples={k}"),
            Setting::NoiseTarget => format!("uniform samples={k}"),
            _ => format!("{}={k}", self.name()),
        }
    }
}

/// The pixel bundle: 5D `samples`, or the nested antialiasing bundle (turned on).
fn set_pixel_samples(scene: &mut Scene, count: u32) {
    if scene.settings.raytrace5d {
        scene.settings.samples_5d = count;
    } else {
        scene.settings.antialiasing = true;
        scene.settings.antialiasing_samples = count;
    }
}

fn is_glossy(scene: &Scene, m: &crate::material::Material) -> bool {
    m.reflection != glam::Vec3::ZERO && (m.reflection_dispersion > 0.0 || scene.settings.blurry_reflection.is_some_and(|(_, d)| d > 0.0))
}

fn is_translucent(m: &crate::material::Material) -> bool {
    m.refraction != glam::Vec3::ZERO && m.refraction_dispersion > 0.0
}

/// One series: a setting and its values (with the text the user wrote, for labels).
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub setting: Setting,
    pub values: Vec<(f64, String)>,
}

impl Series {
    /// Parses `--vary SETTING --values a,b,c`.
    ///
    /// # Errors
    /// An unknown setting, no values, or a value that is not valid for the setting.
    pub fn parse(setting: &str, values: &[String]) -> Result<Self, String> {
        let setting = Setting::from_name(setting)?;
        let values = values
            .iter()
            .filter(|v| !v.trim().is_empty())
            .map(|v| setting.parse_value(v).map(|x| (x, v.trim().to_owned())))
            .collect::<Result<Vec<_>, _>>()?;
        if values.is_empty() {
            return Err(format!("--vary {}: --values names no value", setting.name()));
        }
        Ok(Self { setting, values })
    }

    /// Parses `--compare-with SETTING=a,b,c`.
    ///
    /// # Errors
    /// As [`Self::parse`], or no `=`.
    pub fn parse_assignment(text: &str) -> Result<Self, String> {
        let (setting, values) =
            text.split_once('=').ok_or_else(|| format!("--compare-with {text}: expected SETTING=a,b,c (for example samples=16,32,64)"))?;
        let values: Vec<String> = values.split(',').map(str::to_owned).collect();
        Self::parse(setting, &values)
    }
}

/// How to run the experiment.
#[derive(Clone, Debug)]
pub struct TradeoffOptions {
    pub accelerator: AcceleratorKind,
    pub threads: usize,
    /// `K` of the reference; `None`: each setting's default.
    pub reference_samples: Option<u32>,
    /// The adaptive maximum for `noise-target` series.
    pub max_samples: u32,
    /// Where the reference image is cached.
    pub cache_directory: PathBuf,
    /// Bytes that identify the scene (its file's content) in the cache key.
    pub scene_identity: Vec<u8>,
    /// The scene's file stem, for file names.
    pub stem: String,
    /// Also render every value of the first series denoised (`--compare-with denoise`): the
    /// same render with the AOVs, then Open Image Denoise ([`crate::denoise`]); its time is
    /// the render's plus the denoiser's.
    pub denoise: bool,
}

/// One render of the experiment.
#[derive(Clone, Debug, PartialEq)]
pub struct TradeoffRow {
    pub setting: Setting,
    pub value: f64,
    pub value_text: String,
    pub seconds: f64,
    pub rays: u64,
    pub samples_per_pixel: f64,
    pub rmse: f64,
    pub relative_mse: f64,
    /// For the denoised series: the denoiser's own time, included in `seconds`.
    pub denoise_seconds: Option<f64>,
}

impl TradeoffRow {
    /// The series the row belongs to: the setting's name, `+denoise` for the denoised series.
    #[must_use]
    pub fn series_name(&self) -> String {
        if self.denoise_seconds.is_some() {
            format!("{}+denoise", self.setting.name())
        } else {
            self.setting.name().to_owned()
        }
    }
}

/// The reference image and how it was obtained.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceInfo {
    pub path: PathBuf,
    /// What was raised, e.g. `samples=1024`.
    pub description: String,
    /// True when a cached reference was read instead of rendered.
    pub reused: bool,
    /// Render time, when it was rendered now.
    pub seconds: Option<f64>,
}

/// Everything `tradeoff` measured.
#[derive(Clone, Debug)]
pub struct TradeoffResult {
    pub width: u32,
    pub height: u32,
    pub seed: u64,
    pub accelerator: AcceleratorKind,
    pub threads: usize,
    pub reference: ReferenceInfo,
    pub rows: Vec<TradeoffRow>,
}

/// The reference scene: `base` with every series' setting raised ([`Setting::raise`]), in the
/// order of increasing `K` so that a quantity two settings share (the pixel bundle of
/// `samples` and `noise-target`) gets the larger. Returns the scene and its description.
fn reference_scene(base: &Scene, series: &[Series], options: &TradeoffOptions) -> Result<(Scene, String), String> {
    let values = |s: &Series| s.values.iter().map(|v| v.0).collect::<Vec<_>>();
    let mut raises: Vec<(u32, Setting)> = series
        .iter()
        .map(|s| {
            let k = options.reference_samples.unwrap_or_else(|| s.setting.default_reference(base, &values(s), options.max_samples));
            (k, s.setting)
        })
        .collect();
    raises.sort_by_key(|&(k, _)| k);
    for s in series {
        let (k, _) = raises.iter().find(|r| r.1 == s.setting).expect("every series has a raise");
        let largest = values(s).into_iter().fold(0.0, f64::max);
        let counts = !matches!(s.setting, Setting::ShadowProbes | Setting::NoiseTarget);
        if counts && f64::from(*k) < largest {
            return Err(format!(
                "--reference-samples {k}: below the largest value of --vary {} ({largest}): the reference must be the converged image",
                s.setting.name()
            ));
        }
    }
    let mut scene = base.clone();
    for &(k, setting) in &raises {
        setting.raise(&mut scene, k).map_err(|e| format!("the reference: {e}"))?;
    }
    let description = raises.iter().map(|&(k, s)| s.raised_description(k)).collect::<Vec<_>>().join(", ");
    Ok((scene, description))
}

/// Runs the experiment: checks every series applies to `scene`, builds the backend once,
/// renders or reuses the reference, then renders each value of each series and measures its
/// time, rays, samples per pixel and error. `log` receives one line per step.
///
/// The reference is cached in `options.cache_directory` as
/// `STEM.tradeoff-reference-KEY.exr`, KEY a [`reference_cache::key`] of the scene file's
/// content, the image size, the seed, the raised settings and this program's version (files
/// the scene names, such as OBJ meshes and bitmaps, are not part of the key).
///
/// # Errors
/// A message for a setting that does not apply, a value the renderer refuses, a backend that
/// cannot be built, or a reference that cannot be read or written.
pub fn run(scene: &Scene, series: &[Series], options: &TradeoffOptions, log: &dyn Fn(&str)) -> Result<TradeoffResult, String> {
    for s in series {
        s.setting.check_applies(scene)?;
    }
    let mut scenes = Vec::new();
    for s in series {
        for (value, text) in &s.values {
            let mut variant = scene.clone();
            s.setting.apply(&mut variant, *value, options.max_samples).map_err(|e| format!("--vary {} {text}: {e}", s.setting.name()))?;
            scenes.push((s.setting, *value, text.clone(), variant));
        }
    }
    let (reference_scene, description) = reference_scene(scene, series, options)?;
    let backend = Backend::build(options.accelerator, &scene.geometry, &KdTreeOptions::default())?;
    let never = AtomicBool::new(false);
    let render = |s: &Scene| render_backend(s, &backend, options.threads, &|_, _| {}, &never).map_err(|e| e.to_string());
    let (width, height) = (scene.settings.width, scene.settings.height);
    let key = reference_cache::key(
        "turboray tradeoff reference 1",
        &options.scene_identity,
        &format!("{width}x{height} seed {} {description}", scene.settings.seed),
    );
    let reference_path = options.cache_directory.join(format!("{}.tradeoff-reference-{key:016x}.exr", options.stem));
    let (reference, rendered) = reference_cache::get_or_render(&reference_path, width, height, || {
        log(&format!("reference ({description}): rendering…"));
        render(&reference_scene)
    })?;
    let seconds = rendered.map(|statistics| statistics.seconds);
    match seconds {
        None => log(&format!("reference ({description}): reusing {}", reference_path.display())),
        Some(seconds) => log(&format!("reference: {seconds:.2} s → {}", reference_path.display())),
    }
    let reused = seconds.is_none();
    let mut rows = Vec::new();
    let row_of =
        |setting: Setting, value: f64, value_text: &str, film: &crate::film::Film, statistics: &crate::render::RenderStatistics| {
            let error = film.error_against(&reference).expect("same size");
            TradeoffRow {
                setting,
                value,
                value_text: value_text.to_owned(),
                seconds: statistics.seconds,
                rays: statistics.rays.total(),
                samples_per_pixel: statistics.samples_per_pixel(width, height),
                rmse: error.rmse,
                relative_mse: error.relative_mse,
                denoise_seconds: None,
            }
        };
    let log_row = |row: &TradeoffRow| {
        let denoiser = row.denoise_seconds.map_or_else(String::new, |s| format!(" ({s:.3} s of it denoising)"));
        log(&format!(
            "{}={}: {:.3} s{denoiser}, {} rays, {:.1} samples/pixel, RMSE {:.6}, relative MSE {:.3e}",
            row.series_name(),
            row.value_text,
            row.seconds,
            row.rays,
            row.samples_per_pixel,
            row.rmse,
            row.relative_mse
        ));
    };
    let mut denoised_rows = Vec::new();
    for (index, (setting, value, value_text, variant)) in scenes.iter().enumerate() {
        let (film, statistics) = render(variant)?;
        let row = row_of(*setting, *value, value_text, &film, &statistics);
        log_row(&row);
        rows.push(row);
        if options.denoise && index < series[0].values.len() {
            let render_options = RenderOptions { threads: options.threads, ..RenderOptions::default() };
            let (film, aovs, statistics) = render_backend_with_aovs(variant, &backend, &render_options).map_err(|e| e.to_string())?;
            let started = std::time::Instant::now();
            let clean = crate::denoise::auxiliary_images_are_clean(variant);
            let denoised = crate::denoise::denoise(&film, &aovs, clean).map_err(|e| e.to_string())?;
            let denoise_seconds = started.elapsed().as_secs_f64();
            let mut row = row_of(*setting, *value, value_text, &denoised, &statistics);
            row.seconds += denoise_seconds;
            row.denoise_seconds = Some(denoise_seconds);
            log_row(&row);
            denoised_rows.push(row);
        }
    }
    rows.extend(denoised_rows);
    Ok(TradeoffResult {
        width,
        height,
        seed: scene.settings.seed,
        accelerator: options.accelerator,
        threads: options.threads,
        reference: ReferenceInfo { path: reference_path, description, reused, seconds },
        rows,
    })
}

impl TradeoffResult {
    /// The CSV: a header, then one line per render:
    /// `setting,value,seconds,rays,rmse,relative_mse,samples_per_pixel,denoise_seconds`
    /// (`setting` is [`TradeoffRow::series_name`]; `denoise_seconds` is empty for renders that
    /// were not denoised).
    #[must_use]
    pub fn csv(&self) -> String {
        let mut out = String::from("setting,value,seconds,rays,rmse,relative_mse,samples_per_pixel,denoise_seconds\n");
        for r in &self.rows {
            let _ = writeln!(
                out,
                "{},{},{:.6},{},{:.8},{:.8e},{:.3},{}",
                r.series_name(),
                r.value_text,
                r.seconds,
                r.rays,
                r.rmse,
                r.relative_mse,
                r.samples_per_pixel,
                r.denoise_seconds.map_or_else(String::new, |s| format!("{s:.6}"))
            );
        }
        out
    }

    /// The markdown report: what was measured, then a table with one row per render.
    #[must_use]
    pub fn markdown(&self, scene_name: &str) -> String {
        let mut out = format!(
            "# Trade-off: {scene_name}\n\n{}×{}, seed {}, {} on {} thread(s). Reference: {} ({}).\n\n",
            self.width,
            self.height,
            self.seed,
            self.accelerator,
            if self.threads == 0 { "all".to_owned() } else { self.threads.to_string() },
            self.reference.description,
            if self.reference.reused {
                "reused from the cache".to_owned()
            } else {
                format!("rendered in {:.2} s", self.reference.seconds.unwrap_or(0.0))
            }
        );
        out.push_str("| setting | value | seconds | rays | samples/pixel | RMSE | relative MSE |\n|---|---|---|---|---|---|---|\n");
        for r in &self.rows {
            let _ = writeln!(
                out,
                "| {} | {} | {:.3} | {} | {:.1} | {:.6} | {:.3e} |",
                r.series_name(),
                r.value_text,
                r.seconds,
                r.rays,
                r.samples_per_pixel,
                r.rmse,
                r.relative_mse
            );
        }
        let denoised: Vec<&TradeoffRow> = self.rows.iter().filter(|r| r.denoise_seconds.is_some()).collect();
        if !denoised.is_empty() {
            let noisy: Vec<(f64, f64)> = self
                .rows
                .iter()
                .filter(|r| r.denoise_seconds.is_none() && r.setting == denoised[0].setting)
                .map(|r| (r.seconds, r.rmse))
                .collect();
            out.push_str(
                "\nDenoised against noisy at equal time (the noisy RMSE interpolated on log-log axes at the denoised render's \
                 seconds, denoiser included; — outside the noisy series' times):\n\n\
                 | value | seconds | of which denoising | denoised RMSE | noisy RMSE at equal time | noisy ÷ denoised |\n|---|---|---|---|---|---|\n",
            );
            for r in denoised {
                let at_equal_time = equal_time_rmse(&noisy, r.seconds);
                let _ = writeln!(
                    out,
                    "| {} | {:.3} | {:.3} | {:.6} | {} | {} |",
                    r.value_text,
                    r.seconds,
                    r.denoise_seconds.unwrap_or(0.0),
                    r.rmse,
                    at_equal_time.map_or_else(|| "—".to_owned(), |e| format!("{e:.6}")),
                    at_equal_time.map_or_else(|| "—".to_owned(), |e| format!("{:.2}", e / r.rmse))
                );
            }
        }
        out
    }

    /// The plot: RMSE against seconds on log-log axes, one series per setting, each point
    /// labelled by its value ([`crate::tools::plot::PLOT_WIDTH`] ×
    /// [`crate::tools::plot::PLOT_HEIGHT`] RGB).
    ///
    /// # Errors
    /// When the plot cannot be drawn.
    pub fn plot(&self, scene_name: &str) -> Result<Vec<u8>, String> {
        let mut series: Vec<PlotSeries> = Vec::new();
        for r in &self.rows {
            let point = PlotPoint { x: r.seconds, y: r.rmse, label: r.value_text.clone() };
            let name = r.series_name();
            match series.iter_mut().find(|s| s.name == name) {
                Some(s) => s.points.push(point),
                None => series.push(PlotSeries { name, points: vec![point] }),
            }
        }
        log_log_plot(&format!("{scene_name}: RMSE against time"), "seconds", "RMSE", &series)
    }

    /// Writes `PREFIX.csv`, `PREFIX.md` and `PREFIX.png` (each atomically; `stem` names the
    /// scene in the markdown and the plot) and returns their paths.
    ///
    /// # Errors
    /// A message when a file cannot be written.
    pub fn write(&self, prefix: &Path, stem: &str) -> Result<[PathBuf; 3], String> {
        let paths = ["csv", "md", "png"].map(|e| {
            let mut name = prefix.as_os_str().to_owned();
            name.push(format!(".{e}"));
            PathBuf::from(name)
        });
        write_atomically(&paths[0], self.csv().as_bytes()).map_err(|e| e.to_string())?;
        write_atomically(&paths[1], self.markdown(stem).as_bytes()).map_err(|e| e.to_string())?;
        let png = encode_png_rgb8(&self.plot(stem)?, crate::tools::plot::PLOT_WIDTH, crate::tools::plot::PLOT_HEIGHT)
            .map_err(|e| format!("cannot encode the plot: {e}"))?;
        write_atomically(&paths[2], &png).map_err(|e| e.to_string())?;
        Ok(paths)
    }
}

/// The RMSE of the series `points` (seconds, RMSE) at `seconds`: linear on log-log axes
/// between the two points of nearest times around it (the points are sorted by time first);
/// `None` outside their times or for non-positive values.
#[must_use]
pub fn equal_time_rmse(points: &[(f64, f64)], seconds: f64) -> Option<f64> {
    let mut sorted: Vec<(f64, f64)> = points.iter().copied().filter(|&(t, e)| t > 0.0 && e > 0.0).collect();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    if seconds <= 0.0 {
        return None;
    }
    sorted.windows(2).find(|w| w[0].0 <= seconds && seconds <= w[1].0).map(|w| {
        let ((t0, e0), (t1, e1)) = (w[0], w[1]);
        if t1 == t0 {
            return e0.min(e1);
        }
        let f = (seconds.ln() - t0.ln()) / (t1.ln() - t0.ln());
        (e0.ln() + f * (e1.ln() - e0.ln())).exp()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_time_rmse_interpolates_on_log_log_axes() {
        let points = [(4.0, 0.01), (1.0, 0.04)];
        assert!((equal_time_rmse(&points, 2.0).unwrap() - 0.02).abs() < 1e-12);
        assert!((equal_time_rmse(&points, 1.0).unwrap() - 0.04).abs() < 1e-12, "an end point");
        assert_eq!(equal_time_rmse(&points, 0.5), None);
        assert_eq!(equal_time_rmse(&points, 5.0), None);
    }

    #[test]
    fn names_round_trip_and_unknown_names_list_the_choices() {
        for s in Setting::ALL {
            assert_eq!(Setting::from_name(s.name()), Ok(s));
        }
        let e = Setting::from_name("aa").unwrap_err();
        assert!(e.contains("unknown setting") && e.contains("noise-target") && e.contains("shadow-samples"), "{e}");
    }

    #[test]
    fn values_are_checked_per_setting() {
        assert!(Series::parse("shadow-probes", &["0.5".into(), "1".into()]).is_ok());
        assert!(Series::parse("shadow-probes", &["1.5".into()]).unwrap_err().contains("a fraction in [0, 1]"));
        assert!(Series::parse("samples", &["0".into()]).unwrap_err().contains("a sample count"));
        assert!(Series::parse("noise-target", &["-1".into()]).unwrap_err().contains("> 0"));
        assert!(Series::parse("depth", &["0".into()]).is_ok());
        assert!(Series::parse("samples", &[]).unwrap_err().contains("no value"));
        let s = Series::parse_assignment("samples=16,32").unwrap();
        assert_eq!(s.values, vec![(16.0, "16".to_owned()), (32.0, "32".to_owned())]);
        assert!(Series::parse_assignment("samples").unwrap_err().contains("SETTING=a,b,c"));
    }
}
