//! turboray against POV-Ray 3.7 on the matched scene (`scenes/povray/matched.ray` and
//! `matched.pov`); run through `scripts/povray-compare`, which installs POV-Ray when missing.
//!
//! Times (wall clock, and CPU time from /proc/self/stat, each the best of `--repeats`, all in
//! this run, at 640 × 480 on 2 threads):
//! POV-Ray's `area_light` 8 × 8 jittered, POV-Ray with `adaptive 1`, turboray's 64 shadow rays,
//! turboray with shadow prediction (50 % and 25 % probes), turboray with 24 shadow rays and 50 %
//! prediction (to set against POV-Ray's adaptive light at equal error) and turboray with 16 shadow rays
//! (about POV-Ray's error). POV-Ray runs as a process
//! (`+A0.0 +AM1 +R4 -J +WT2 +FE`); turboray runs in this process (loading, build, render and
//! writing the EXR counted). Errors: each image against a converged reference *of the same
//! program* (POV-Ray with a 32 × 32 area light, turboray with 1,024 shadow rays and another
//! seed), because the two programs' images differ slightly (see matched.pov). The references
//! and the error images are rendered at `--error-width` (default 160 × 120) to keep the
//! references affordable; the RMSE of the two references against each other says how close
//! the matched scenes are.
//!
//! Options: `--repeats R` (2), `--error-width W` (160), `--width W` (640), `--out DIR`
//! (`target/povray-compare`), `--povray PATH` (`povray`).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use turboray::accel::backend::Backend;
use turboray::accel::kdtree::KdTreeOptions;
use turboray::accel::AcceleratorKind;
use turboray::film::Film;
use turboray::render::render;
use turboray::scene::Scene;
use turboray::tools::speed_chapter::{set_light_samples, REFERENCE_SEED};

/// The turboray side: light samples (64 or the reference's) and prediction probes.
#[derive(Clone, Copy)]
struct Turboray {
    samples: u32,
    probes: f32,
    seed: u64,
}

/// The POV-Ray side: samples per side of the area light and `adaptive` (None: every ray).
#[derive(Clone, Copy)]
struct PovRay {
    side: u32,
    adaptive: Option<u32>,
}

struct Settings {
    width: u32,
    error_width: u32,
    repeats: usize,
    out: PathBuf,
    povray: String,
    scenes: PathBuf,
}

/// Wall and CPU seconds of one render.
#[derive(Clone, Copy, Debug)]
struct Cost {
    wall: f64,
    cpu: f64,
}

/// CPU seconds used so far by this process (`own`) or by its waited-for children, from
/// /proc/self/stat (utime + stime, or cutime + cstime, in Linux's 100 Hz clock ticks).
fn cpu_seconds(own: bool) -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // The fields after the command name, which is in parentheses and may hold spaces.
    let fields: Vec<&str> = stat.rsplit_once(')').map_or("", |(_, rest)| rest).split_whitespace().collect();
    let field = |i: usize| fields.get(i).and_then(|f| f.parse::<f64>().ok()).unwrap_or(0.0);
    // Fields 14–17 of proc(5) (utime, stime, cutime, cstime) are 11–14 here.
    let ticks = if own { field(11) + field(12) } else { field(13) + field(14) };
    ticks / 100.0
}

fn turboray(settings: &Settings, t: Turboray, width: u32, output: &Path) -> Result<Cost, String> {
    let (start, cpu) = (Instant::now(), cpu_seconds(true));
    let mut scene = Scene::load(&settings.scenes.join("matched.ray")).map_err(|e| e.to_string())?;
    scene.set_resolution(width, width * 3 / 4);
    set_light_samples(&mut scene, t.samples);
    scene.settings.shadow_probes = t.probes;
    scene.settings.seed = t.seed;
    let backend = Backend::build(AcceleratorKind::KdTree, &scene.geometry, &KdTreeOptions::default())?;
    let Backend::KdTree(kdtree) = &backend else { unreachable!("a kd-tree was asked for") };
    let (film, _) = render(&scene, kdtree, 2, &|_, _| {}).map_err(|e| e.to_string())?;
    film.write(output).map_err(|e| e.to_string())?;
    Ok(Cost { wall: start.elapsed().as_secs_f64(), cpu: cpu_seconds(true) - cpu })
}

fn povray(settings: &Settings, p: PovRay, width: u32, output: &Path) -> Result<Cost, String> {
    let mut command = Command::new(&settings.povray);
    command
        .arg(format!("+I{}", settings.scenes.join("matched.pov").display()))
        .arg(format!("+O{}", output.display()))
        .arg(format!("+W{width}"))
        .arg(format!("+H{}", width * 3 / 4))
        .args(["+A0.0", "+AM1", "+R4", "-J", "+WT2", "+FE", "-D", "-GA"])
        .arg(format!("Declare=LightSamples={}", p.side));
    if let Some(a) = p.adaptive {
        command.arg(format!("Declare=Adaptive={a}"));
    }
    let (start, cpu) = (Instant::now(), cpu_seconds(false));
    let run = command.output().map_err(|e| format!("cannot run {}: {e}", settings.povray))?;
    let seconds = Cost { wall: start.elapsed().as_secs_f64(), cpu: cpu_seconds(false) - cpu };
    if !run.status.success() {
        let tail: String = String::from_utf8_lossy(&run.stderr).lines().rev().take(5).collect::<Vec<_>>().join("\n");
        return Err(format!("{} failed ({}): {tail}", settings.povray, run.status));
    }
    Ok(seconds)
}

fn rmse(image: &Path, reference: &Path) -> Result<f64, String> {
    let (a, b) = (Film::read_exr(image)?, Film::read_exr(reference)?);
    a.error_against(&b).map(|e| e.rmse).ok_or_else(|| "images of different sizes".to_owned())
}

fn main() -> Result<(), String> {
    let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut settings = Settings {
        width: 640,
        error_width: 160,
        repeats: 2,
        out: manifest.join("target").join("povray-compare"),
        povray: "povray".to_owned(),
        scenes: manifest.join("scenes").join("povray"),
    };
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let mut value = || args.next().ok_or_else(|| format!("{flag} needs a value"));
        let number = |v: String| v.parse::<u32>().map_err(|_| format!("{flag} {v}: not a number"));
        match flag.as_str() {
            "--width" => settings.width = number(value()?)?.max(4),
            "--error-width" => settings.error_width = number(value()?)?.max(4),
            "--repeats" => settings.repeats = number(value()?)?.max(1) as usize,
            "--out" => settings.out = PathBuf::from(value()?),
            "--povray" => settings.povray = value()?,
            _ => return Err(format!("unknown option {flag} (expected --width, --error-width, --repeats, --out, --povray)")),
        }
    }
    std::fs::create_dir_all(&settings.out).map_err(|e| format!("cannot create {}: {e}", settings.out.display()))?;
    let out = |name: &str| settings.out.join(name);

    enum Setup {
        Pov(PovRay),
        Turbo(Turboray),
    }
    let setups = [
        ("POV-Ray area_light 8×8 jitter", "pov_full", Setup::Pov(PovRay { side: 8, adaptive: None })),
        ("POV-Ray area_light 8×8 jitter, adaptive 1", "pov_adaptive", Setup::Pov(PovRay { side: 8, adaptive: Some(1) })),
        ("turboray 64 shadow rays", "turbo_full", Setup::Turbo(Turboray { samples: 64, probes: 0.0, seed: 0 })),
        ("turboray 64, prediction 50 %", "turbo_p50", Setup::Turbo(Turboray { samples: 64, probes: 0.5, seed: 0 })),
        ("turboray 64, prediction 25 %", "turbo_p25", Setup::Turbo(Turboray { samples: 64, probes: 0.25, seed: 0 })),
        ("turboray 24 shadow rays, prediction 50 %", "turbo_24_p50", Setup::Turbo(Turboray { samples: 24, probes: 0.5, seed: 0 })),
        ("turboray 16 shadow rays (about POV-Ray's error)", "turbo_16", Setup::Turbo(Turboray { samples: 16, probes: 0.0, seed: 0 })),
    ];
    let run = |setup: &Setup, width: u32, output: &Path| match setup {
        Setup::Pov(p) => povray(&settings, *p, width, output),
        Setup::Turbo(t) => turboray(&settings, *t, width, output),
    };

    // References, at the error size (cached by name and size).
    let e = settings.error_width;
    let pov_reference = out(&format!("pov_reference_{e}.exr"));
    let turbo_reference = out(&format!("turbo_reference_{e}.exr"));
    if !pov_reference.exists() {
        let s = povray(&settings, PovRay { side: 32, adaptive: None }, e, &pov_reference)?;
        eprintln!("POV-Ray reference (32 × 32 area light) at {e}: {:.1} s", s.wall);
    }
    if !turbo_reference.exists() {
        let s = turboray(&settings, Turboray { samples: 1024, probes: 0.0, seed: REFERENCE_SEED }, e, &turbo_reference)?;
        eprintln!("turboray reference (1,024 shadow rays) at {e}: {:.1} s", s.wall);
    }

    // Times at the full size, interleaved, best of the repeats (wall and CPU each).
    let mut best = vec![Cost { wall: f64::INFINITY, cpu: f64::INFINITY }; setups.len()];
    for repeat in 0..settings.repeats {
        for (i, (label, name, setup)) in setups.iter().enumerate() {
            let cost = run(setup, settings.width, &out(&format!("{name}_{}.exr", settings.width)))?;
            eprintln!("{label} at {} (run {}): {:.2} s wall, {:.2} s CPU", settings.width, repeat + 1, cost.wall, cost.cpu);
            best[i] = Cost { wall: best[i].wall.min(cost.wall), cpu: best[i].cpu.min(cost.cpu) };
        }
    }
    // Errors at the error size.
    let mut errors = Vec::new();
    for (_, name, setup) in &setups {
        let image = out(&format!("{name}_{e}.exr"));
        run(setup, e, &image)?;
        let reference = if matches!(setup, Setup::Pov(_)) { &pov_reference } else { &turbo_reference };
        errors.push(rmse(&image, reference)?);
    }
    let between = rmse(&pov_reference, &turbo_reference)?;

    println!(
        "POV-Ray vs turboray, scenes/povray/matched: {} × {}, 4×4 AA, depth 4, 2 threads, wall seconds best of {}; RMSE against each program's own converged reference at {e} × {}",
        settings.width,
        settings.width * 3 / 4,
        settings.repeats,
        e * 3 / 4
    );
    println!("\n| setting | wall seconds | CPU seconds | RMSE |\n|---|---|---|---|");
    for ((label, _, _), (cost, error)) in setups.iter().zip(best.iter().zip(&errors)) {
        println!("| {label} | {:.2} | {:.2} | {error:.5} |", cost.wall, cost.cpu);
    }
    let ratio = |a: usize, b: usize| (best[a].wall / best[b].wall, best[a].cpu / best[b].cpu);
    let (wall, cpu) = ratio(0, 2);
    println!(
        "\nPOV-Ray 8×8 / turboray 64 rays, time: {wall:.2} (wall), {cpu:.2} (CPU) (target ≥ 2: {})",
        if wall >= 2.0 { "met" } else { "missed" }
    );
    for (i, label) in [(3, "prediction 50 %"), (4, "prediction 25 %"), (5, "24 rays, prediction 50 %"), (6, "16 rays")] {
        let (wall, cpu) = ratio(1, i);
        let met = wall > 1.0 && errors[i] <= errors[1];
        println!(
            "POV-Ray adaptive 1 / turboray {label}, time: {wall:.2} (wall), {cpu:.2} (CPU); RMSE {:.5} vs {:.5} (target: time ratio > 1 at no more error: {})",
            errors[i],
            errors[1],
            if met { "met" } else { "missed" }
        );
    }
    println!("the two converged references differ by RMSE {between:.5} (the matched scenes' remaining differences)");
    Ok(())
}
