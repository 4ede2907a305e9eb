//! The `turboray` command line: parse arguments, call the library, print, exit.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use turboray::accel::backend::Backend;
use turboray::accel::kdtree::KdTreeOptions;
use turboray::accel::AcceleratorKind;
use turboray::film::ImageFormat;

use turboray::render::{render_backend, RenderStatistics};
use turboray::scene::Scene;

/// A distributed ray tracer for RAY scene files.
#[derive(Parser, Debug)]
#[command(name = "turboray", version, about, long_about = None)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
struct Cli {
    #[command(flatten)]
    render: RenderArgs,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(clap::Args, Debug)]
struct RenderArgs {
    /// The scene file (.ray) to render.
    #[arg(required = true)]
    scene: Option<PathBuf>,
    /// Output image (.png or .exr); also `-o`. Default: the scene's name + .png in the current directory.
    output_positional: Option<PathBuf>,
    /// Output image (.png: 8-bit sRGB, .exr: linear float).
    #[arg(short, long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Accelerator: list (brute force), kdtree, kdtree-binned (the kd-tree binned to its leaves: faster to build), embree (watertight) or embree-native (Embree's own triangles). Overrides the scene's <Accelerator>.
    #[arg(long, value_name = "KIND")]
    accel: Option<String>,
    /// Render threads (0 = all cores). Overrides the scene's `threads`.
    #[arg(short = 't', long, value_name = "N")]
    threads: Option<usize>,
    /// Seed of all random numbers. Overrides the scene's `seed`.
    #[arg(long, value_name = "S")]
    seed: Option<u64>,
    /// Image width in pixels (the height follows the scene's aspect unless --height is given).
    #[arg(long, value_name = "PIXELS")]
    width: Option<u32>,
    /// Image height in pixels (the width follows the scene's aspect unless --width is given).
    #[arg(long, value_name = "PIXELS")]
    height: Option<u32>,
    /// No progress bar and no summary line.
    #[arg(short, long)]
    quiet: bool,
    /// Print the summary as one JSON object on the last line of standard output.
    #[arg(long)]
    json: bool,
    /// A converged image of the same scene (linear .exr): adds the RMSE and relative MSE of
    /// the result to the summary.
    #[arg(long, value_name = "EXR")]
    reference: Option<PathBuf>,
    /// Also write the motion mask (white: pixels that get the whole time bundle) to this
    /// image; needs <MotionBlur mask="1"> in the scene.
    #[arg(long, value_name = "FILE")]
    motion_mask: Option<PathBuf>,
    #[command(flatten)]
    adaptive: AdaptiveArgs,
}

/// Adaptive sampling options (the render and `tradeoff`).
#[derive(clap::Args, Debug, Clone, Copy)]
struct AdaptiveArgs {
    /// Adaptive sampling: sample each pixel in batches until the standard error of its mean
    /// luminance is at most X · (luminance + 0.1), or it has --max-samples primary rays.
    #[arg(long, value_name = "X")]
    noise_target: Option<f32>,
    /// With --noise-target: the most primary rays per pixel (default: 16 × the scene's
    /// uniform count).
    #[arg(long, value_name = "N", requires = "noise_target")]
    max_samples: Option<u32>,
}

impl AdaptiveArgs {
    /// Applies `--noise-target` / `--max-samples` to the scene.
    fn apply(&self, scene: &mut Scene) -> Result<(), Failure> {
        let Some(noise_target) = self.noise_target else { return Ok(()) };
        let max_samples = self.max_samples.unwrap_or_else(|| scene.default_adaptive_max_samples());
        scene.settings.adaptive = Some(turboray::scene::AdaptiveSampling::new(noise_target, max_samples).map_err(Failure)?);
        Ok(())
    }
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Trace the same rays through several backends and classify every difference.
    ///
    /// Rays: the scene camera's rays through every pixel centre, N random rays through the
    /// scene's bounds, and shadow rays from the first backend's hits to every light; both the
    /// closest-hit and the occlusion query for each. The first backend is the reference.
    /// Exits with status 1 when any difference is a real mismatch.
    Compare {
        /// The scene file (.ray).
        scene: PathBuf,
        /// Backends to compare, comma-separated, the reference first (default: every built one).
        #[arg(long, value_name = "A,B,...", value_delimiter = ',')]
        accel: Vec<String>,
        /// Random rays through the scene's bounds.
        #[arg(long, default_value_t = 100_000, value_name = "N")]
        rays: usize,
        /// Seed of the random rays.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Print one JSON object per compared backend instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Build each backend and trace identical ray sets on one thread: Mrays/s per set.
    ///
    /// Sets: the scene camera's primary rays (closest hit), shadow rays from those hits to
    /// every light (occlusion), and N incoherent rays inside the scene's bounds (closest hit).
    Bench {
        /// The scene file (.ray).
        scene: PathBuf,
        /// Backends, comma-separated; ratios are to the first (default: every built one).
        #[arg(long, value_name = "A,B,...", value_delimiter = ',')]
        accel: Vec<String>,
        /// Incoherent rays.
        #[arg(long, default_value_t = 200_000, value_name = "N")]
        rays: usize,
        /// Runs per ray set; the fastest counts.
        #[arg(long, default_value_t = 3, value_name = "R")]
        repeats: usize,
        /// Image width for the primary rays (the height keeps the scene's aspect).
        #[arg(long, value_name = "PIXELS")]
        width: Option<u32>,
        /// Print one JSON object per backend instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Render the scene at each value of one sampling setting and measure time and error
    /// against a converged reference: writes NAME.tradeoff.csv, .md and .png (RMSE against
    /// seconds, log-log).
    ///
    /// Settings: samples (5D samples or the nested antialiasing bundle), shadow-samples,
    /// shadow-probes, reflection-samples, translucency-samples, lens-samples, time-samples,
    /// depth, noise-target. The reference is the same scene and seed with the varied
    /// setting(s) raised to K (cached beside the outputs).
    Tradeoff(TradeoffArgs),
    /// Measure the thesis' speed chapter (algorithms.md §6) and print it as a markdown table.
    ///
    /// Each row renders two settings of a scene of SCENES/speed (or the bunny), interleaved,
    /// best of R: the time ratio, the rays and the RMSE against a converged reference.
    SpeedChapter {
        /// Image width (the height keeps 4:3; the AA + DOF row renders at half of it).
        #[arg(long, default_value_t = 160, value_name = "PIXELS")]
        width: u32,
        /// Renders per setting; the fastest counts.
        #[arg(long, default_value_t = 3, value_name = "R")]
        repeats: usize,
        /// References get this many times the samples of what they judge.
        #[arg(long, default_value_t = 16, value_name = "K")]
        reference_factor: u32,
        /// Render threads (0 = all cores); the threads row always compares 1 and 2.
        #[arg(short = 't', long, default_value_t = 0, value_name = "N")]
        threads: usize,
        /// The directory holding speed/*.ray and bunny.ray.
        #[arg(long, default_value = "scenes", value_name = "DIR")]
        scenes: PathBuf,
        /// Where the references are kept between runs.
        #[arg(long, default_value = "target/speed_chapter", value_name = "DIR")]
        cache: PathBuf,
        /// Render the references every time instead.
        #[arg(long)]
        no_cache: bool,
    },
}

#[derive(clap::Args, Debug)]
struct TradeoffArgs {
    /// The scene file (.ray).
    scene: PathBuf,
    /// The setting to vary.
    #[arg(long, value_name = "SETTING")]
    vary: String,
    /// Its values, comma-separated.
    #[arg(long, value_name = "A,B,...", value_delimiter = ',', required = true)]
    values: Vec<String>,
    /// A second series on the same plot and against the same reference, e.g. samples=16,32,64.
    #[arg(long, value_name = "SETTING=A,B,...")]
    compare_with: Option<String>,
    /// K of the reference: the raised setting's value (default: 16 × the largest value; see README).
    #[arg(long, value_name = "K")]
    reference_samples: Option<u32>,
    /// Directory for the outputs and the cached reference (default: the scene's directory).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Accelerator: list, kdtree, kdtree-binned, embree or embree-native.
    #[arg(long, value_name = "KIND")]
    accel: Option<String>,
    /// Render threads (0 = all cores).
    #[arg(short = 't', long, value_name = "N")]
    threads: Option<usize>,
    /// Image width in pixels (the height follows the scene's aspect unless --height is given).
    #[arg(long, value_name = "PIXELS")]
    width: Option<u32>,
    /// Image height in pixels.
    #[arg(long, value_name = "PIXELS")]
    height: Option<u32>,
    /// Seed of all random numbers.
    #[arg(long, value_name = "S")]
    seed: Option<u64>,
    /// For noise-target series: the most primary rays per pixel (default: 16 × the scene's uniform count).
    #[arg(long, value_name = "N")]
    max_samples: Option<u32>,
    /// No progress lines.
    #[arg(short, long)]
    quiet: bool,
}

/// Set by the first Ctrl-C: the render stops starting tiles.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);
/// Ctrl-C presses so far; the second ends the program at once.
static INTERRUPTS: AtomicUsize = AtomicUsize::new(0);
/// The exit status of a program ended by SIGINT (128 + 2).
const EXIT_INTERRUPTED: u8 = 130;

/// A failure the user can act on: printed as is, exit status 1.
struct Failure(String);

impl<E: std::fmt::Display> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure(e.to_string())
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // First Ctrl-C: finish the tiles being rendered, write what is done; second: stop now.
    let _ = ctrlc::set_handler(|| {
        if INTERRUPTS.fetch_add(1, Ordering::SeqCst) >= 1 {
            eprintln!("\ninterrupted again: stopping now, nothing written");
            std::process::exit(i32::from(EXIT_INTERRUPTED));
        }
        INTERRUPTED.store(true, Ordering::SeqCst);
    });
    let result = match &cli.command {
        None => run_render(&cli.render),
        Some(Command::Compare { scene, accel, rays, seed, json }) => run_compare(scene, accel, *rays, *seed, *json),
        Some(Command::Bench { scene, accel, rays, repeats, width, json }) => run_bench(scene, accel, *rays, *repeats, *width, *json),
        Some(Command::Tradeoff(args)) => run_tradeoff(args),
        Some(Command::SpeedChapter { width, repeats, reference_factor, threads, scenes, cache, no_cache }) => {
            let mut options = turboray::tools::speed_chapter::SpeedChapterOptions::new(scenes.clone(), (!no_cache).then(|| cache.clone()));
            (options.width, options.repeats, options.reference_factor, options.threads) = (*width, *repeats, *reference_factor, *threads);
            turboray::tools::speed_chapter::run(&options, &mut |line| eprintln!("{line}"))
                .map(|chapter| print!("{}", chapter.markdown()))
                .map_err(Failure)
        }
    };
    match result {
        Ok(()) if INTERRUPTED.load(Ordering::SeqCst) => ExitCode::from(EXIT_INTERRUPTED),
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure(message)) => {
            eprintln!("{message}");
            ExitCode::FAILURE
        }
    }
}

/// Picks the backend: the command line's, else the scene's, else the kd-tree.
fn choose_accelerator(requested: Option<&str>, scene: &Scene) -> Result<AcceleratorKind, Failure> {
    let kind = match requested {
        Some(name) => AcceleratorKind::from_name(name).ok_or_else(|| {
            Failure(format!("--accel {name}: unknown accelerator (expected list, kdtree, kdtree-binned, embree or embree-native)"))
        })?,
        None => scene.settings.accelerator.unwrap_or(AcceleratorKind::KdTree),
    };
    if !kind.is_built() {
        let built: Vec<&str> = AcceleratorKind::ALL.iter().filter(|k| k.is_built()).map(|k| k.name()).collect();
        let why = match kind {
            AcceleratorKind::Embree | AcceleratorKind::EmbreeNative => {
                "this turboray was built without Embree (the `embree` feature is off)"
            }
            _ => "this version of turboray does not have it yet",
        };
        return Err(Failure(format!("accelerator \"{kind}\" is not available: {why}; choose one of: {} (with --accel)", built.join(", "))));
    }
    Ok(kind)
}

/// `out.png` → `out.partial.png`: where an interrupted render's finished tiles go.
fn partial_path(output: &Path) -> PathBuf {
    let stem = output.file_stem().map_or_else(|| "out".into(), |s| s.to_string_lossy().into_owned());
    let extension = output.extension().map_or_else(String::new, |e| e.to_string_lossy().into_owned());
    output.with_file_name(format!("{stem}.partial.{extension}"))
}

fn default_output(scene_path: &Path) -> PathBuf {
    let stem = scene_path.file_stem().map_or_else(|| "out".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from(format!("{stem}.png"))
}

fn run_render(args: &RenderArgs) -> Result<(), Failure> {
    let scene_path = args.scene.as_ref().expect("clap requires the scene");
    let output = match (&args.output, &args.output_positional) {
        (Some(_), Some(_)) => return Err(Failure("give the output either as -o FILE or as the second argument, not both".into())),
        (Some(o), None) | (None, Some(o)) => o.clone(),
        (None, None) => default_output(scene_path),
    };
    if ImageFormat::from_path(&output).is_none() {
        return Err(Failure(format!("{}: unknown image format (expected a .png or .exr file name)", output.display())));
    }
    let mut scene = Scene::load(scene_path)?;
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
    args.adaptive.apply(&mut scene)?;
    let threads = args.threads.unwrap_or(scene.settings.threads as usize);
    let kind = choose_accelerator(args.accel.as_deref(), &scene)?;
    // One monomorphised render per backend: no dynamic dispatch on the hot path.
    let backend = Backend::build(kind, &scene.geometry, &KdTreeOptions::default()).map_err(Failure)?;
    let (film, statistics) = render_with(&scene, &backend, threads, args)?;
    if !statistics.is_complete() {
        let partial = partial_path(&output);
        film.write(&partial)?;
        eprintln!(
            "interrupted: {} of {} tiles ({:.0} %) rendered in {:.2} s; the finished tiles are in {} (the rest is black)",
            statistics.tiles_done,
            statistics.tiles_total,
            100.0 * statistics.tiles_done as f64 / statistics.tiles_total.max(1) as f64,
            statistics.seconds,
            partial.display()
        );
        return Ok(());
    }
    film.write(&output)?;
    let error = reference.as_ref().and_then(|r| film.error_against(r));
    report(&scene, &statistics, &output, kind, error, args);
    Ok(())
}

fn render_with(
    scene: &Scene,
    accelerator: &Backend<'_>,
    threads: usize,
    args: &RenderArgs,
) -> Result<(turboray::film::Film, RenderStatistics), Failure> {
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
    let result = render_backend(scene, accelerator, threads, &progress, &INTERRUPTED)?;
    if let Some(bar) = bar {
        bar.finish_and_clear();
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
        println!("{json}");
    }
}

fn run_tradeoff(args: &TradeoffArgs) -> Result<(), Failure> {
    use turboray::tools::tradeoff::{run, Series, TradeoffOptions};
    let mut series = vec![Series::parse(&args.vary, &args.values).map_err(Failure)?];
    if let Some(text) = &args.compare_with {
        let second = Series::parse_assignment(text).map_err(Failure)?;
        if second.setting == series[0].setting {
            return Err(Failure(format!("--compare-with {text}: the same setting as --vary; give all its values to --values")));
        }
        series.push(second);
    }
    let text = std::fs::read(&args.scene).map_err(|e| Failure(format!("{}: {e}", args.scene.display())))?;
    let mut scene = Scene::load(&args.scene)?;
    if let Some(seed) = args.seed {
        scene.settings.seed = seed;
    }
    scene.set_requested_resolution(args.width, args.height).map_err(Failure)?;
    let directory = match &args.out {
        Some(d) => d.clone(),
        None => match args.scene.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        },
    };
    std::fs::create_dir_all(&directory).map_err(|e| Failure(format!("--out {}: {e}", directory.display())))?;
    let stem = args.scene.file_stem().map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned());
    let options = TradeoffOptions {
        accelerator: choose_accelerator(args.accel.as_deref(), &scene)?,
        threads: args.threads.unwrap_or(scene.settings.threads as usize),
        reference_samples: args.reference_samples,
        max_samples: args.max_samples.unwrap_or_else(|| scene.default_adaptive_max_samples()),
        cache_directory: directory.clone(),
        scene_identity: text,
        stem: stem.clone(),
    };
    let quiet = args.quiet;
    let result = run(&scene, &series, &options, &|line| {
        if !quiet {
            eprintln!("{line}");
        }
    })
    .map_err(Failure)?;
    let paths = result.write(&directory, &stem).map_err(Failure)?;
    print!("{}", result.markdown(&stem));
    if !quiet {
        eprintln!("wrote {}, {} and {}", paths[0].display(), paths[1].display(), paths[2].display());
    }
    Ok(())
}

/// The backends named on the command line (all built ones when none is named).
fn parse_backends(names: &[String]) -> Result<Vec<AcceleratorKind>, Failure> {
    if names.is_empty() {
        return Ok(AcceleratorKind::ALL.into_iter().filter(|k| k.is_built()).collect());
    }
    names
        .iter()
        .map(|name| {
            let kind = AcceleratorKind::from_name(name.trim()).ok_or_else(|| {
                Failure(format!("--accel {name}: unknown accelerator (expected list, kdtree, kdtree-binned, embree or embree-native)"))
            })?;
            if kind.is_built() {
                Ok(kind)
            } else {
                Err(Failure(format!("--accel {name}: this turboray was built without it")))
            }
        })
        .collect()
}

fn run_compare(scene_path: &Path, accel: &[String], rays: usize, seed: u64, json: bool) -> Result<(), Failure> {
    let kinds = parse_backends(accel)?;
    let scene = Scene::load(scene_path)?;
    let result = turboray::tools::compare::compare(&scene, &kinds, rays, seed).map_err(Failure)?;
    if json {
        for line in result.json_lines() {
            println!("{line}");
        }
    } else {
        print!("{}", result.table(scene_path));
    }
    if result.is_clean() {
        Ok(())
    } else {
        Err(Failure("compare: real mismatches found (see above)".into()))
    }
}

fn run_bench(scene_path: &Path, accel: &[String], rays: usize, repeats: usize, width: Option<u32>, json: bool) -> Result<(), Failure> {
    let kinds = parse_backends(accel)?;
    let mut scene = Scene::load(scene_path)?;
    scene.set_requested_resolution(width, None).map_err(Failure)?;
    let result = turboray::tools::bench::bench(&scene, &kinds, rays, repeats, 1).map_err(Failure)?;
    if json {
        for line in result.json_lines() {
            println!("{line}");
        }
    } else {
        print!("{}", result.table(scene_path));
    }
    Ok(())
}
