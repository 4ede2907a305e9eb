//! The command line's arguments (clap): the render's, and one struct per subcommand.

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use turboray::accel::AcceleratorKind;
use turboray::scene::format::MAX_THREADS;

/// A distributed ray tracer for RAY scene files.
#[derive(Parser, Debug)]
#[command(name = "turboray", version, about, long_about = None)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Cli {
    #[command(flatten)]
    pub render: RenderArgs,
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The render (no subcommand): the scene, the output and what overrides the scene's settings.
#[derive(clap::Args, Debug)]
pub struct RenderArgs {
    /// The scene file (.ray) to render.
    #[arg(required = true)]
    pub scene: Option<PathBuf>,
    /// Output image (.png or .exr); also `-o`. Default: the scene's name + .png in the current directory.
    pub output_positional: Option<PathBuf>,
    /// Output image (.png: 8-bit sRGB, .exr: linear float).
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    // The help names every backend of `AcceleratorKind::ALL`.
    #[arg(long, value_name = "KIND", help = format!("Accelerator: {}. Overrides the scene's <Accelerator>", AcceleratorKind::names_sentence_with_notes()))]
    pub accel: Option<String>,
    #[arg(short = 't', long, value_name = "N", value_parser = thread_count,
          help = format!("Render threads (0 = all cores, at most {MAX_THREADS}). Overrides the scene's `threads`"))]
    pub threads: Option<usize>,
    /// Seed of all random numbers. Overrides the scene's `seed`.
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Image width in pixels (the height follows the scene's aspect unless --height is given).
    #[arg(long, value_name = "PIXELS")]
    pub width: Option<u32>,
    /// Image height in pixels (the width follows the scene's aspect unless --width is given).
    #[arg(long, value_name = "PIXELS")]
    pub height: Option<u32>,
    /// No progress bar and no summary line.
    #[arg(short, long)]
    pub quiet: bool,
    /// Print the summary as one JSON object on the last line of standard output.
    #[arg(long)]
    pub json: bool,
    /// A converged image of the same scene (linear .exr): adds the RMSE and relative MSE of
    /// the result to the summary.
    #[arg(long, value_name = "EXR")]
    pub reference: Option<PathBuf>,
    /// Also write the motion mask (white: pixels that get the whole time bundle) to this
    /// image; needs <MotionBlur mask="1"> in the scene.
    #[arg(long, value_name = "FILE")]
    pub motion_mask: Option<PathBuf>,
    #[command(flatten)]
    pub adaptive: AdaptiveArgs,
    /// Set an attribute of the scene's render settings or of a named material, as if the file
    /// said it (repeatable): KEY is ELEMENT.attribute (Render.width, SoftShadows.samples,
    /// Lens.fov, Accelerator.type) or Material[NAME].ELEMENT.attribute. --width, --seed,
    /// --threads and --accel apply after it.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print statistics after the render: time per phase, rays by kind, the accelerator's
    /// shape and memory, peak memory, and the samples-per-pixel histogram (with --json: keys
    /// of the summary object).
    #[arg(long)]
    pub stats: bool,
    #[command(flatten)]
    pub parts: PartArgs,
    #[command(flatten)]
    pub aov_denoise: AovDenoiseArgs,
    /// Show the render refining in a window, tile by tile (the file is still written);
    /// without a display, says so and renders without the window. Escape in the window
    /// stops the render as Ctrl-C does.
    #[arg(long)]
    pub preview: bool,
}

/// A thread count of the command line: 0 (all cores) to [`MAX_THREADS`].
fn thread_count(text: &str) -> Result<usize, String> {
    let n: u64 = text.trim().parse().map_err(|_| format!("expected a number of threads (0 = all cores, at most {MAX_THREADS})"))?;
    if n > u64::from(MAX_THREADS) {
        return Err(format!("at most {MAX_THREADS} threads (0 = all cores)"));
    }
    Ok(n as usize)
}

/// The render's split into parts and crops, its frames, and resuming it (docs/farm.md).
#[derive(clap::Args, Debug, Clone)]
pub struct PartArgs {
    /// Render only part I (0-based) of N of the tiles (every N-th tile, scattered, so parts
    /// take about equally long) and write it as a part file (.exr) for `turboray merge`.
    #[arg(long, value_name = "I/N")]
    pub part: Option<String>,
    /// Render only this window (pixels, half-open, like pbrt's crop window) and write it as
    /// a part file (.exr) for `turboray merge`; with --part, part I of N of the window.
    #[arg(long, value_name = "X0,Y0,X1,Y1")]
    pub crop: Option<String>,
    /// Render frame K of an animation: the shutter opens at K·1000/F ms (F: --fps). A %04d
    /// (or %d) in the output name becomes the frame number.
    #[arg(long, value_name = "K", conflicts_with = "frames")]
    pub frame: Option<u32>,
    /// Render the frames A to B (both included) in one process (the scene and accelerator
    /// are built once); the output name needs a %04d (or %d) for the frame number.
    #[arg(long, value_name = "A..B")]
    pub frames: Option<String>,
    /// Frames per second of --frame and --frames.
    #[arg(long, value_name = "F", default_value_t = 24.0)]
    pub fps: f64,
    /// Continue an interrupted render: keep the tiles of NAME.partial.exr (after checking
    /// that it is of this scene and these settings) and render only the missing ones.
    #[arg(long = "continue")]
    pub resume: bool,
}

/// The render's extra outputs: AOV layers and the denoiser.
#[derive(clap::Args, Debug, Clone)]
pub struct AovDenoiseArgs {
    /// Also write these AOVs, comma-separated (depth, normal, albedo, position, samples,
    /// variance, motion): layers of the same EXR (depth.Z, normal.X/Y/Z, albedo.R/G/B, …), or
    /// with a .png output one PNG each beside it (OUT.depth.png, …).
    #[arg(long, value_name = "A,B,...")]
    pub aov: Option<String>,
    /// Denoise the finished image with Intel Open Image Denoise 2, guided by the albedo and
    /// normal AOVs.
    #[arg(long)]
    pub denoise: bool,
}

/// The render's adaptive sampling options.
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct AdaptiveArgs {
    /// Adaptive sampling: sample each pixel in batches until the standard error of its mean
    /// luminance is at most X · (luminance + 0.1), or it has --max-samples primary rays.
    #[arg(long, value_name = "X")]
    pub noise_target: Option<f32>,
    /// With --noise-target: the most primary rays per pixel (default: 16 × the scene's
    /// uniform count).
    #[arg(long, value_name = "N", requires = "noise_target")]
    pub max_samples: Option<u32>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Trace the same rays through several backends and classify every difference.
    ///
    /// Rays: the scene camera's rays through every pixel centre, N random rays through the
    /// scene's bounds, and shadow rays from the first backend's hits to every light; both the
    /// closest-hit and the occlusion query for each. The first backend is the reference.
    /// Exits with status 1 when any difference is a real mismatch.
    Compare(CompareArgs),
    /// Build each backend and trace identical ray sets on one thread: Mrays/s per set.
    ///
    /// Sets: the scene camera's primary rays (closest hit), shadow rays from those hits to
    /// every light (occlusion), and N incoherent rays inside the scene's bounds (closest hit).
    Bench(BenchArgs),
    /// Render the scene at each value of one sampling setting and measure time and error
    /// against a converged reference: writes NAME.tradeoff.csv, .md and .png (RMSE against
    /// seconds, log-log) in the current directory, or PREFIX.csv, .md and .png with -o PREFIX.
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
    SpeedChapter(SpeedChapterArgs),
    /// Assemble the parts of a split render (`--part`, `--crop`) into the image.
    ///
    /// Refuses, naming the files, parts of different renders (scene files, settings, seed,
    /// size, version), missing parts (listing their indices), parts given twice or
    /// overlapping, and partial renders. The image is bit for bit the one-process render's.
    Merge(MergeArgs),
    /// Render on a cluster through its batch scheduler (docs/farm.md).
    #[command(subcommand)]
    Farm(FarmCommand),
    /// Play billiard: the window (no options), or a scripted game without one (--script).
    ///
    /// With --script: plays the shot script (JSON; README, "Playing billiard") in the
    /// billiard room, then prints the balls at --at, or writes that moment as a scene with
    /// --export (the balls with <Motion> keys over the shutter when the script's render
    /// settings turn motion blur on).
    Play(PlayArgs),
}

// The arguments of `turboray play`; its help text is the doc comment of its `Command` variant.
#[derive(clap::Args, Debug)]
pub struct PlayArgs {
    /// A shot script (JSON): play it without a window.
    #[arg(long, value_name = "FILE")]
    pub script: Option<PathBuf>,
    /// The moment, seconds from the start of the game (default: when the balls rest after
    /// the last strike).
    #[arg(long, value_name = "SECONDS", requires = "script")]
    pub at: Option<f64>,
    /// Write the moment as a .ray scene.
    #[arg(long, value_name = "FILE", requires = "script")]
    pub export: Option<PathBuf>,
}

// The arguments of `turboray merge`; its help text is the doc comment of its `Command` variant.
#[derive(clap::Args, Debug)]
pub struct MergeArgs {
    /// The part files (.exr) written by `turboray SCENE --part I/N` or `--crop`.
    #[arg(required = true)]
    pub parts: Vec<PathBuf>,
    /// The image (.png or .exr).
    #[arg(short, long, value_name = "IMAGE")]
    pub output: PathBuf,
    /// No summary line.
    #[arg(short, long)]
    pub quiet: bool,
}

/// `turboray farm SCHEDULER ...`.
#[derive(Subcommand, Debug)]
pub enum FarmCommand {
    /// Submit the render to Slurm as a job array (deploy/slurm/render.sbatch, one task per
    /// part or frame) and, for parts, the merge job (deploy/slurm/merge.sbatch, afterok),
    /// then wait for them.
    Slurm(SlurmArgs),
}

// The arguments of `turboray farm slurm`; its help text is the doc comment of its variant.
#[derive(clap::Args, Debug)]
pub struct SlurmArgs {
    /// The scene file (.ray).
    pub scene: PathBuf,
    /// Split the image into N parts, one array task each, merged by the merge job.
    #[arg(long, value_name = "N", conflicts_with = "frames", required_unless_present = "frames")]
    pub parts: Option<u32>,
    /// Render the frames A to B (both included), one array task per frame (no merge).
    #[arg(long, value_name = "A..B")]
    pub frames: Option<String>,
    /// Frames per second of --frames.
    #[arg(long, value_name = "F", default_value_t = 24.0)]
    pub fps: f64,
    /// The image (.png or .exr); with --frames a pattern such as frames/shot_%04d.png.
    /// With --parts the parts go to IMAGE.parts/ beside it.
    #[arg(short, long, value_name = "IMAGE")]
    pub output: PathBuf,
    /// An option for both sbatch calls (repeatable), e.g. --sbatch=--partition=render.
    #[arg(long, value_name = "OPTION", allow_hyphen_values = true)]
    pub sbatch: Vec<String>,
    /// Submit and print the job ids without waiting for the jobs.
    #[arg(long)]
    pub no_wait: bool,
    /// Options for every render task (after --), e.g. -- --seed 3 --width 1920.
    #[arg(last = true, value_name = "RENDER OPTIONS")]
    pub render_options: Vec<String>,
}

// The arguments of `turboray compare`; its help text is the doc comment of its `Command` variant.
#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// The scene file (.ray).
    pub scene: PathBuf,
    /// Backends to compare, comma-separated, the reference first (default: every built one).
    #[arg(long, value_name = "A,B,...", value_delimiter = ',')]
    pub accel: Vec<String>,
    /// Random rays through the scene's bounds.
    #[arg(long, default_value_t = 100_000, value_name = "N")]
    pub rays: usize,
    /// Seed of the random rays.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print one JSON object per compared backend instead of a table.
    #[arg(long)]
    pub json: bool,
}

// The arguments of `turboray bench`; its help text is the doc comment of its `Command` variant.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// The scene file (.ray); not with --ladder.
    #[arg(required_unless_present = "ladder", conflicts_with = "ladder")]
    pub scene: Option<PathBuf>,
    /// Instead of a scene: the kd-tree's ladder (generated meshes and the bunny from another
    /// camera), kd-tree against embree and embree-native, one markdown table.
    #[arg(long)]
    pub ladder: bool,
    /// With --ladder: the bunny's OBJ file.
    #[arg(long, value_name = "FILE", default_value = "scenes/bunny.obj", requires = "ladder")]
    pub bunny: PathBuf,
    /// Backends, comma-separated; ratios are to the first (default: every built one).
    #[arg(long, value_name = "A,B,...", value_delimiter = ',')]
    pub accel: Vec<String>,
    /// Incoherent rays.
    #[arg(long, default_value_t = 200_000, value_name = "N")]
    pub rays: usize,
    /// Runs per ray set; the fastest counts.
    #[arg(long, default_value_t = 3, value_name = "R")]
    pub repeats: usize,
    /// Image width for the primary rays (the height keeps the scene's aspect).
    #[arg(long, value_name = "PIXELS")]
    pub width: Option<u32>,
    /// Print one JSON object per backend instead of a table.
    #[arg(long)]
    pub json: bool,
}

// The arguments of `turboray tradeoff`; its help text is the doc comment of its `Command` variant.
#[derive(clap::Args, Debug)]
pub struct TradeoffArgs {
    /// The scene file (.ray).
    pub scene: PathBuf,
    /// The setting to vary.
    #[arg(long, value_name = "SETTING")]
    pub vary: String,
    /// Its values, comma-separated.
    #[arg(long, value_name = "A,B,...", value_delimiter = ',', required = true)]
    pub values: Vec<String>,
    /// A second series on the same plot and against the same reference, e.g. samples=16,32,64;
    /// or `denoise`: every value of --vary again, denoised with Open Image Denoise (its time
    /// added to the render's).
    #[arg(long, value_name = "SETTING=A,B,...|denoise")]
    pub compare_with: Option<String>,
    /// K of the reference: the raised setting's value (default: 16 × the largest value; see README).
    #[arg(long, value_name = "K")]
    pub reference_samples: Option<u32>,
    /// The outputs' path without extension: PREFIX.csv, PREFIX.md, PREFIX.png; the cached
    /// reference goes into PREFIX's directory (default: NAME.tradeoff in the current directory).
    #[arg(short = 'o', long = "output", value_name = "PREFIX", conflicts_with = "out")]
    pub output: Option<PathBuf>,
    /// Directory for the outputs (NAME.tradeoff.*) and the cached reference, instead of the
    /// current directory.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    // The help names every backend of `AcceleratorKind::ALL`.
    #[arg(long, value_name = "KIND", help = format!("Accelerator: {}", AcceleratorKind::names_sentence()))]
    pub accel: Option<String>,
    /// Render threads (0 = all cores).
    #[arg(short = 't', long, value_name = "N", value_parser = thread_count)]
    pub threads: Option<usize>,
    /// Image width in pixels (the height follows the scene's aspect unless --height is given).
    #[arg(long, value_name = "PIXELS")]
    pub width: Option<u32>,
    /// Image height in pixels.
    #[arg(long, value_name = "PIXELS")]
    pub height: Option<u32>,
    /// Seed of all random numbers.
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// For noise-target series: the most primary rays per pixel (default: 16 × the scene's uniform count).
    #[arg(long, value_name = "N")]
    pub max_samples: Option<u32>,
    /// No progress lines.
    #[arg(short, long)]
    pub quiet: bool,
}

// The arguments of `turboray speed-chapter`; its help text is the doc comment of its `Command` variant.
#[derive(clap::Args, Debug)]
pub struct SpeedChapterArgs {
    /// Image width (the height keeps 4:3; the AA + DOF row renders at half of it).
    #[arg(long, default_value_t = 160, value_name = "PIXELS")]
    pub width: u32,
    /// Renders per setting; the fastest counts.
    #[arg(long, default_value_t = 3, value_name = "R")]
    pub repeats: usize,
    /// References get this many times the samples of what they judge.
    #[arg(long, default_value_t = 16, value_name = "K")]
    pub reference_factor: u32,
    /// Render threads (0 = all cores); the threads row always compares 1 and 2.
    #[arg(short = 't', long, default_value_t = 0, value_name = "N", value_parser = thread_count)]
    pub threads: usize,
    /// The directory holding speed/*.ray and bunny.ray.
    #[arg(long, default_value = "scenes", value_name = "DIR")]
    pub scenes: PathBuf,
    /// Where the references are kept between runs.
    #[arg(long, default_value = "target/speed_chapter", value_name = "DIR")]
    pub cache: PathBuf,
    /// Render the references every time instead.
    #[arg(long)]
    pub no_cache: bool,
}
