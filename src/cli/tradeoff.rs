//! `turboray tradeoff`: [`turboray::tools::tradeoff`] on the command line's scene.

use std::path::PathBuf;

use turboray::scene::Scene;
use turboray::tools::tradeoff::{self, Series, TradeoffOptions};

use super::args::TradeoffArgs;
use super::{choose_accelerator, Failure};

/// Runs the experiment, writes its CSV, markdown and plot, and prints the markdown.
pub fn run(args: &TradeoffArgs) -> Result<(), Failure> {
    let mut series = vec![Series::parse(&args.vary, &args.values).map_err(Failure)?];
    let denoise = args.compare_with.as_deref().is_some_and(|t| t.trim() == "denoise");
    if denoise && !turboray::denoise::AVAILABLE {
        return Err(Failure(turboray::denoise::DenoiseError::NotBuilt.to_string().replacen("--denoise", "--compare-with denoise", 1)));
    }
    if let Some(text) = args.compare_with.as_ref().filter(|_| !denoise) {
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
    let stem = args.scene.file_stem().map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned());
    let prefix = match (&args.output, &args.out) {
        (Some(prefix), _) => prefix.clone(),
        (None, Some(directory)) => directory.join(format!("{stem}.tradeoff")),
        (None, None) => PathBuf::from(format!("{stem}.tradeoff")),
    };
    if prefix.file_name().is_none() {
        return Err(Failure(format!("-o {}: expected a path prefix such as results/{stem}, not a directory", prefix.display())));
    }
    let directory = match prefix.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&directory).map_err(|e| Failure(format!("{}: {e}", directory.display())))?;
    let options = TradeoffOptions {
        accelerator: choose_accelerator(args.accel.as_deref(), &scene)?,
        threads: args.threads.unwrap_or(scene.settings.threads as usize),
        reference_samples: args.reference_samples,
        max_samples: args.max_samples.unwrap_or_else(|| scene.default_adaptive_max_samples()),
        cache_directory: directory.clone(),
        scene_identity: text,
        stem: stem.clone(),
        denoise,
    };
    let quiet = args.quiet;
    let result = tradeoff::run(&scene, &series, &options, &|line| {
        if !quiet {
            eprintln!("{line}");
        }
    })
    .map_err(Failure)?;
    let paths = result.write(&prefix, &stem).map_err(Failure)?;
    print!("{}", result.markdown(&stem));
    if !quiet {
        eprintln!("wrote {}, {} and {}", paths[0].display(), paths[1].display(), paths[2].display());
    }
    Ok(())
}
