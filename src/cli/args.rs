//! The command line's arguments (clap): the render's, and one struct per subcommand.

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use turboray::accel::AcceleratorKind;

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
    /// Render threads (0 = all cores). Overrides the scene's `threads`.
    #[arg(short = 't', long, value_name = "N")]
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
    #[command(flatten)]
    pub aov_denoise: AovDenoiseArgs,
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
    /// The scene file (.ray).
    pub scene: PathBuf,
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
    #[arg(short = 't', long, value_name = "N")]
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
    #[arg(short = 't', long, default_value_t = 0, value_name = "N")]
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
