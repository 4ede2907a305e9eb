//! `turboray farm slurm SCENE --parts N -o IMAGE` (or `--frames A..B`): submits
//! deploy/slurm/render.sbatch as a job array and, for parts, deploy/slurm/merge.sbatch after
//! it (`afterok`), then waits (`sbatch --wait`). The scripts are built into the binary and
//! written beside the outputs, so the jobs run what this turboray ships.

use std::path::{Path, PathBuf};
use std::process::Command;

use turboray::farm::frames::{self, FrameRange};

use super::args::{FarmCommand, SlurmArgs};
use super::Failure;

const RENDER_SBATCH: &str = include_str!("../../deploy/slurm/render.sbatch");
const MERGE_SBATCH: &str = include_str!("../../deploy/slurm/merge.sbatch");

/// Runs a `turboray farm` subcommand.
pub fn run(command: &FarmCommand) -> Result<(), Failure> {
    match command {
        FarmCommand::Slurm(args) => slurm(args),
    }
}

/// `path` made absolute (the jobs may start elsewhere); its directory is created.
fn absolute(path: &Path) -> Result<PathBuf, Failure> {
    let directory = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(directory).map_err(|e| Failure(format!("cannot create {}: {e}", directory.display())))?;
    let directory = directory.canonicalize().map_err(|e| Failure(format!("{}: {e}", directory.display())))?;
    let name = path.file_name().ok_or_else(|| Failure(format!("{}: names no file", path.display())))?;
    Ok(directory.join(name))
}

fn slurm(args: &SlurmArgs) -> Result<(), Failure> {
    if !args.scene.is_file() {
        return Err(Failure(format!("{}: no such scene file", args.scene.display())));
    }
    let scene = absolute(&args.scene)?;
    let output = absolute(&args.output)?;
    let turboray = std::env::current_exe().map_err(|e| Failure(format!("cannot find this program's path: {e}")))?;
    let stem = output.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    // The job scripts and logs (and the parts) go to IMAGE.parts/.
    let directory = output.with_file_name(format!("{}.parts", stem.replace('%', "")));
    std::fs::create_dir_all(&directory).map_err(|e| Failure(format!("cannot create {}: {e}", directory.display())))?;
    let write = |name: &str, text: &str| -> Result<PathBuf, Failure> {
        let path = directory.join(name);
        turboray::film::write_atomically(&path, text.as_bytes())?;
        Ok(path)
    };
    let render_script = write("render.sbatch", RENDER_SBATCH)?;
    let merge_script = write("merge.sbatch", MERGE_SBATCH)?;
    let export = format!("--export=ALL,TURBORAY={}", turboray.display());
    let mut render = Command::new("sbatch");
    render.arg("--parsable").arg(&export).args(&args.sbatch);
    render.arg(format!("--output={}/slurm-%A_%a.out", directory.display()));
    if let Some(text) = &args.frames {
        let range = FrameRange::parse(text)?;
        frames::check_fps(args.fps)?;
        if range.len() > 1 && !frames::has_frame_number(&output) {
            return Err(Failure(format!("{}: --frames needs a frame number in the output name, e.g. shot_%04d.png", output.display())));
        }
        if !args.no_wait {
            render.arg("--wait");
        }
        render.arg(format!("--array={}-{}", range.first, range.last)).arg(&render_script);
        render.arg("frame").arg(args.fps.to_string()).arg(&scene).arg(&output).args(&args.render_options);
        let job = submit(&mut render, "the render array")?;
        eprintln!(
            "rendered frames {}..{} as Slurm job {job} → {} (logs in {})",
            range.first,
            range.last,
            output.display(),
            directory.display()
        );
        return Ok(());
    }
    let parts = args.parts.expect("clap requires --parts or --frames");
    if parts == 0 {
        return Err(Failure("--parts 0: expected at least 1 part".into()));
    }
    // Parts of an earlier submission would not merge with these.
    for entry in std::fs::read_dir(&directory).map_err(|e| Failure(format!("{}: {e}", directory.display())))? {
        let path = entry.map_err(|e| Failure(e.to_string()))?.path();
        let name = path.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        if name.starts_with("part-") && name.ends_with(".exr") {
            std::fs::remove_file(&path).map_err(|e| Failure(format!("cannot remove {}: {e}", path.display())))?;
        }
    }
    render.arg(format!("--array=0-{}", parts - 1)).arg(&render_script);
    render.arg("part").arg(parts.to_string()).arg(&scene).arg(&directory).args(&args.render_options);
    let render_job = submit(&mut render, "the render array")?;
    let mut merge = Command::new("sbatch");
    merge.arg("--parsable").arg(&export).args(&args.sbatch);
    merge.arg(format!("--dependency=afterok:{render_job}")).arg("--kill-on-invalid-dep=yes");
    merge.arg(format!("--output={}/slurm-merge-%j.out", directory.display()));
    if !args.no_wait {
        merge.arg("--wait");
    }
    merge.arg(&merge_script).arg(&directory).arg(&output);
    let merge_job = submit(&mut merge, "the merge job").map_err(|Failure(e)| {
        let log = std::fs::read_dir(&directory)
            .ok()
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.file_name().is_some_and(|n| n.to_string_lossy().starts_with("slurm-merge-")))
            .filter_map(|p| std::fs::read_to_string(p).ok())
            .collect::<Vec<_>>()
            .join("");
        Failure(format!(
            "{e} (render array {render_job}; logs in {}){}",
            directory.display(),
            if log.is_empty() { String::new() } else { format!(":\n{log}") }
        ))
    })?;
    if args.no_wait {
        eprintln!("submitted render array {render_job} ({parts} tasks) and merge job {merge_job} → {}", output.display());
    } else {
        eprintln!("rendered {parts} parts as Slurm job {render_job}, merged by job {merge_job} → {}", output.display());
    }
    Ok(())
}

/// Runs an `sbatch --parsable` command: the job id, or why it failed.
fn submit(command: &mut Command, what: &str) -> Result<String, Failure> {
    let run = command.output().map_err(|e| Failure(format!("cannot run sbatch for {what}: {e} (is Slurm installed?)")))?;
    let stdout = String::from_utf8_lossy(&run.stdout);
    // --parsable prints "id" or "id;cluster"; with --wait the id comes first, then the job runs.
    let id = stdout.lines().next().unwrap_or("").split(';').next().unwrap_or("").trim().to_string();
    if !run.status.success() {
        let stderr = String::from_utf8_lossy(&run.stderr);
        return Err(Failure(format!(
            "{what} failed ({}){}: {}",
            run.status,
            if id.is_empty() { String::new() } else { format!(", job {id}") },
            stderr.trim()
        )));
    }
    if id.is_empty() {
        return Err(Failure(format!("sbatch printed no job id for {what}")));
    }
    Ok(id)
}
