//! The render: `turboray SCENE [OUTPUT]`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use turboray::accel::backend::Backend;
use turboray::accel::kdtree::KdTreeOptions;
use turboray::accel::AcceleratorKind;
use turboray::film::ImageFormat;
use turboray::render::{render_backend_with, RenderOptions, RenderStatistics, TileUpdate};
use turboray::scene::{Override, Scene};
use turboray::stats::{AcceleratorStatistics, PhaseSeconds};

use super::args::{AdaptiveArgs, RenderArgs};
use super::stats::RunStatistics;
use super::{choose_accelerator, Failure};

/// Without an output on the command line: the scene's stem + `.png`, in the current directory.
fn default_output(scene_path: &Path) -> PathBuf {
    let stem = scene_path.file_stem().map_or_else(|| "out".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from(format!("{stem}.png"))
}

/// Renders the scene to the output image (with Ctrl-C, `interrupted`: the finished tiles to
/// the partial image) and prints the summary.
pub fn run(args: &RenderArgs, interrupted: &AtomicBool) -> Result<(), Failure> {
    run_with_canvas(args, interrupted, None)
}

/// The canvas a `--preview` window shows (`cli/preview.rs`); without the `gui` feature there is
/// none.
#[cfg(feature = "gui")]
pub type PreviewCanvas = turboray::gui::canvas::SharedCanvas;
#[cfg(not(feature = "gui"))]
pub type PreviewCanvas = std::convert::Infallible;

/// [`run`] that also paints every finished tile into `canvas` (restarted for each frame and
/// marked as ended when the frame's render ends).
pub fn run_with_canvas(args: &RenderArgs, interrupted: &AtomicBool, canvas: Option<&PreviewCanvas>) -> Result<(), Failure> {
    let scene_path = args.scene.as_ref().expect("clap requires the scene");
    let output = match (&args.output, &args.output_positional) {
        (Some(_), Some(_)) => return Err(Failure("give the output either as -o FILE or as the second argument, not both".into())),
        (Some(o), None) | (None, Some(o)) => o.clone(),
        (None, None) => default_output(scene_path),
    };
    if ImageFormat::from_path(&output).is_none() {
        return Err(Failure(format!("{}: unknown image format (expected a .png or .exr file name)", output.display())));
    }
    let extra = super::aov::ExtraOutputs::from_args(&args.aov_denoise)?;
    let started = Instant::now();
    let overrides = args.set.iter().map(|a| Override::parse(a)).collect::<Result<Vec<_>, _>>().map_err(Failure)?;
    let mut scene = Scene::load_with(scene_path, &overrides)?;
    let parse_seconds = started.elapsed().as_secs_f64();
    if scene.degenerate_triangles > 0 && !args.quiet {
        eprintln!("warning: skipped {} zero-area triangle(s): they can never be hit", scene.degenerate_triangles);
    }
    if let Some(seed) = args.seed {
        scene.settings.seed = seed;
    }
    scene.set_requested_resolution(args.width, args.height).map_err(Failure)?;
    let reference = match &args.reference {
        None => None,
        Some(path) => {
            let film = turboray::film::Film::read_exr(path).map_err(Failure)?;
            if (film.width, film.height) != (scene.settings.width, scene.settings.height) {
                return Err(Failure(format!(
                    "--reference {}: the reference is {}×{}, the image {}×{}",
                    path.display(),
                    film.width,
                    film.height,
                    scene.settings.width,
                    scene.settings.height
                )));
            }
            Some(film)
        }
    };
    apply_adaptive(&args.adaptive, &mut scene)?;
    let threads = args.threads.unwrap_or(scene.settings.threads as usize);
    let kind = choose_accelerator(args.accel.as_deref(), &scene)?;
    // Parts, crops, frames and --continue (cli/parts.rs); before the accelerator, which
    // bounds moving objects over every frame's shutter.
    let plan = super::parts::Plan::new(&args.parts, &output, &mut scene)?;
    // One monomorphised render per backend: no dynamic dispatch on the hot path.
    let started = Instant::now();
    let backend = Backend::build(kind, &scene.geometry, &KdTreeOptions::default()).map_err(Failure)?;
    let build_seconds = started.elapsed().as_secs_f64();
    for frame in plan.frames() {
        plan.set_frame(&mut scene.settings, frame);
        let job = plan.job(frame, scene_path, &scene, kind)?;
        if extra.gathers_aovs() && (job.writes_part || job.resumed_tiles() > 0) {
            return Err(Failure(
                "--aov and --denoise need the whole image in one render: they cannot be combined with --part, --crop or --continue".into(),
            ));
        }
        let started = Instant::now();
        let (film, aovs, statistics) = render_with(&scene, &backend, threads, args, interrupted, &job.tiles, extra.gathers_aovs(), canvas)?;
        let render_seconds = started.elapsed().as_secs_f64();
        let complete = statistics.is_complete();
        let started = Instant::now();
        // The error is of what was written: with --denoise, the denoised image.
        let (complete, error) = match aovs {
            Some(aovs) if complete => {
                let written = extra.write(&scene, film, Some(&aovs), &job.output, args.quiet || args.json)?;
                (true, reference.as_ref().and_then(|r| written.error_against(r)))
            }
            _ => {
                let error = if complete && !job.writes_part { reference.as_ref().and_then(|r| film.error_against(r)) } else { None };
                (job.finish(film, &statistics)?, error)
            }
        };
        if !complete {
            let done = job.resumed_tiles() + statistics.tiles_done;
            eprintln!(
                "interrupted: {done} of {} tiles ({:.0} %) rendered, {} of them in {:.2} s; the finished tiles are in {} (turboray … --continue renders the rest)",
                job.total_tiles(),
                100.0 * done as f64 / job.total_tiles().max(1) as f64,
                statistics.tiles_done,
                statistics.seconds,
                job.partial.display()
            );
            return Ok(());
        }
        let write_seconds = started.elapsed().as_secs_f64();
        let run = args.stats.then(|| RunStatistics {
            phases: PhaseSeconds { parse: parse_seconds, build: build_seconds, render: render_seconds, write: write_seconds },
            render: &statistics,
            accelerator: AcceleratorStatistics::of(&backend, &scene.geometry, build_seconds),
            peak_memory_bytes: turboray::stats::peak_memory_bytes(),
        });
        report(&scene, &statistics, &job.output, kind, error, args, run.as_ref());
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn render_with(
    scene: &Scene,
    accelerator: &Backend<'_>,
    threads: usize,
    args: &RenderArgs,
    interrupted: &AtomicBool,
    tiles: &[usize],
    gather_aovs: bool,
    canvas: Option<&PreviewCanvas>,
) -> Result<(turboray::film::Film, Option<turboray::aov::AovImages>, RenderStatistics), Failure> {
    let show_progress = !args.quiet && std::io::stderr().is_terminal();
    let bar = if show_progress {
        let bar = indicatif::ProgressBar::new(1);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} tiles, ETA {eta}")
                .expect("a valid template"),
        );
        Some(bar)
    } else {
        None
    };
    let progress = |done: usize, total: usize| {
        if let Some(bar) = &bar {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        }
    };
    if let Some(path) = &args.motion_mask {
        if !scene.settings.motion_mask {
            return Err(Failure(format!(
                "--motion-mask {}: the scene has no motion mask (it needs <MotionBlur mask=\"1\"> and something that moves)",
                path.display()
            )));
        }
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
        let mask = pool.install(|| turboray::render::motion_mask(scene, accelerator, &mut Default::default()));
        let mut film = turboray::film::Film::new(scene.settings.width, scene.settings.height);
        for (pixel, &marked) in film.pixels.iter_mut().zip(&mask) {
            *pixel = if marked { glam::Vec3::ONE } else { glam::Vec3::ZERO };
        }
        film.write(path)?;
    }
    #[cfg(not(feature = "gui"))]
    let _ = canvas;
    #[cfg(feature = "gui")]
    if let Some(canvas) = canvas {
        canvas.lock().expect("no panics while holding the canvas").restart(scene.settings.width, scene.settings.height);
    }
    let on_tile = |update: &TileUpdate<'_>| {
        progress(update.done, update.total);
        #[cfg(feature = "gui")]
        if let Some(canvas) = canvas {
            canvas.lock().expect("no panics while holding the canvas").paint(update);
        }
    };
    let options = RenderOptions { threads, tiles: Some(tiles), cancel: Some(interrupted), on_tile: Some(&on_tile) };
    let result = if gather_aovs {
        let (film, aovs, statistics) = turboray::render::render_backend_with_aovs(scene, accelerator, &options)?;
        (film, Some(aovs), statistics)
    } else {
        let (film, statistics) = render_backend_with(scene, accelerator, &options)?;
        (film, None, statistics)
    };
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    #[cfg(feature = "gui")]
    if let Some(canvas) = canvas {
        canvas.lock().expect("no panics while holding the canvas").end();
    }
    Ok(result)
}

fn report(
    scene: &Scene,
    s: &RenderStatistics,
    output: &Path,
    kind: AcceleratorKind,
    error: Option<turboray::film::ImageError>,
    args: &RenderArgs,
    run: Option<&RunStatistics<'_>>,
) {
    let rays = s.rays;
    let rate = rays.total() as f64 / s.seconds.max(1e-9);
    let error_text = error.map_or_else(String::new, |e| format!(", RMSE {:.6} (relative MSE {:.6})", e.rmse, e.relative_mse));
    let samples_per_pixel = s.samples_per_pixel(scene.settings.width, scene.settings.height);
    let adaptive_text =
        if scene.settings.adaptive.is_some() { format!(", {samples_per_pixel:.1} samples per pixel (adaptive)") } else { String::new() };
    if !args.quiet && !args.json {
        eprintln!(
            "rendered {}×{} in {:.2} s with {kind} on {} thread(s): {} rays ({} primary, {} shadow, {} secondary), {:.2} Mrays/s{adaptive_text}{error_text} → {}",
            scene.settings.width,
            scene.settings.height,
            s.seconds,
            s.threads,
            rays.total(),
            rays.primary,
            rays.shadow,
            rays.secondary,
            rate / 1e6,
            output.display()
        );
    }
    if args.json {
        let json = serde_json::json!({
            "width": scene.settings.width,
            "height": scene.settings.height,
            "seconds": s.seconds,
            "threads": s.threads,
            "accel": kind.name(),
            "rays_total": rays.total(),
            "rays_primary": rays.primary,
            "rays_shadow": rays.shadow,
            "rays_secondary": rays.secondary,
            "rays_per_second": rate,
            "samples_per_pixel": samples_per_pixel,
            "output": output.display().to_string(),
        });
        let mut json = json;
        if let Some(e) = error {
            json["rmse"] = serde_json::json!(e.rmse);
            json["relative_mse"] = serde_json::json!(e.relative_mse);
        }
        if let Some(run) = run {
            run.add_to_json(&mut json);
        }
        println!("{json}");
    } else if let Some(run) = run {
        print!("{}", run.block());
    }
}

/// Applies `--noise-target` / `--max-samples` to the scene.
fn apply_adaptive(args: &AdaptiveArgs, scene: &mut Scene) -> Result<(), Failure> {
    let Some(noise_target) = args.noise_target else { return Ok(()) };
    let max_samples = args.max_samples.unwrap_or_else(|| scene.default_adaptive_max_samples());
    scene.settings.adaptive = Some(turboray::scene::AdaptiveSampling::new(noise_target, max_samples).map_err(Failure)?);
    Ok(())
}
