//! `turboray tradeoff`: [`turboray::tools::tradeoff`] on the command line's scene.

use std::path::PathBuf;

use turboray::scene::Scene;
use turboray::tools::tradeoff::{self, Series, TradeoffOptions};

use super::args::TradeoffArgs;
use super::{choose_accelerator, Failure};

/// Runs the experiment, writes its CSV, markdown and plot, and prints the markdown.
pub fn run(args: &TradeoffArgs) -> Result<(), Failure> {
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
    let result = tradeoff::run(&scene, &series, &options, &|line| {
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
