//! Split renders (`--part`, `--crop`), `turboray merge`, frames, `--continue`, and the
//! deploy/ recipes through GNU parallel and a real one-node Slurm (scripts/slurm-local).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use turboray::accel::AcceleratorKind;
use turboray::farm::identity::RenderIdentity;
use turboray::farm::part::{part_tiles, Part, PartHeader, PartSpec, Window};
use turboray::film::Film;
use turboray::scene::Scene;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn turboray() -> Command {
    Command::new(env!("CARGO_BIN_EXE_turboray"))
}

/// Runs `command`; its output when it succeeded, else a panic with its standard error.
fn run(command: &mut Command) -> Output {
    let output = command.output().unwrap();
    assert!(output.status.success(), "{command:?} failed: {}", String::from_utf8_lossy(&output.stderr));
    output
}

/// Runs `command`, which must fail with status 1: its standard error.
fn refused(command: &mut Command) -> String {
    let output = command.output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert_eq!(output.status.code(), Some(1), "{command:?} should be refused: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

/// The fastest backend this build has.
fn backend() -> &'static str {
    if AcceleratorKind::KdTree.is_built() {
        "kdtree"
    } else {
        "list"
    }
}

/// `scenes/NAME` with `edit` applied, written into `dir` (created; with the bunny's OBJ
/// beside it).
fn scene_copy(dir: &Path, name: &str, edit: impl Fn(&str) -> String) -> PathBuf {
    let text = std::fs::read_to_string(root().join("scenes").join(name)).unwrap();
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, edit(&text)).unwrap();
    if !dir.join("bunny.obj").exists() {
        std::fs::copy(root().join("scenes/bunny.obj"), dir.join("bunny.obj")).unwrap();
    }
    path
}

/// Every effect at once (5D: soft shadows, glossy, translucency, DOF, motion blur), cheap.
fn every_effect(dir: &Path) -> PathBuf {
    scene_copy(dir, "combined_5d.ray", |t| t.replace(r#"samples="64""#, r#"samples="8""#))
}

const SIZE: [&str; 2] = ["--width", "128"];

/// The one-process render of `scene` to `NAME.exr` and `NAME.png` in `dir`.
fn one_process(scene: &Path, dir: &Path, name: &str, extra: &[&str]) -> (PathBuf, PathBuf) {
    let (exr, png) = (dir.join(format!("{name}.exr")), dir.join(format!("{name}.png")));
    for output in [&exr, &png] {
        run(turboray().arg(scene).arg("-o").arg(output).args(SIZE).args(["--accel", backend(), "-q"]).args(extra));
    }
    (exr, png)
}

/// Renders `count` parts of `scene` into `dir` and returns their paths.
fn parts(scene: &Path, dir: &Path, count: u32, extra: &[&str]) -> Vec<PathBuf> {
    std::fs::create_dir_all(dir).unwrap();
    (0..count)
        .map(|i| {
            let path = dir.join(format!("part-{i}-of-{count}.exr"));
            run(turboray()
                .arg(scene)
                .arg("--part")
                .arg(format!("{i}/{count}"))
                .arg("-o")
                .arg(&path)
                .args(SIZE)
                .args(["--accel", backend(), "-q"])
                .args(extra));
            path
        })
        .collect()
}

fn merge(parts: &[PathBuf], output: &Path) -> Command {
    let mut command = turboray();
    command.arg("merge").args(parts).arg("-o").arg(output).arg("-q");
    command
}

fn assert_same_bytes(a: &Path, b: &Path) {
    assert!(std::fs::read(a).unwrap() == std::fs::read(b).unwrap(), "{} and {} differ", a.display(), b.display());
}

fn assert_parts_merge_into_the_one_process_render(scene: &Path, dir: &Path) {
    let (exr, png) = one_process(scene, dir, "one", &[]);
    for count in [1, 2, 3, 7] {
        let files = parts(scene, dir, count, &[]);
        for (one, merged) in [(&exr, dir.join(format!("merged-{count}.exr"))), (&png, dir.join(format!("merged-{count}.png")))] {
            run(&mut merge(&files, &merged));
            assert_same_bytes(one, &merged);
        }
    }
}

#[test]
fn parts_of_the_every_effect_scene_merge_bit_for_bit_into_the_one_process_render() {
    let dir = tempfile::tempdir().unwrap();
    let scene = every_effect(dir.path());
    assert_parts_merge_into_the_one_process_render(&scene, dir.path());
}

#[test]
fn parts_of_the_bunny_merge_bit_for_bit_into_the_one_process_render() {
    let dir = tempfile::tempdir().unwrap();
    assert_parts_merge_into_the_one_process_render(&root().join("scenes/bunny.ray"), dir.path());
}

#[test]
fn a_crop_in_parts_merges_into_that_window_of_the_full_render() {
    let dir = tempfile::tempdir().unwrap();
    let scene = every_effect(dir.path());
    let (exr, _) = one_process(&scene, dir.path(), "one", &[]);
    let full = Film::read_exr(&exr).unwrap();
    let crop = ["--crop", "21,10,90,77"];
    let files = parts(&scene, dir.path(), 2, &crop);
    let merged = dir.path().join("crop.exr");
    run(&mut merge(&files, &merged));
    let window = Film::read_exr(&merged).unwrap();
    assert_eq!((window.width, window.height), (69, 67));
    for y in 0..67 {
        for x in 0..69 {
            assert_eq!(window.pixel(x, y).to_array().map(f32::to_bits), full.pixel(x + 21, y + 10).to_array().map(f32::to_bits));
        }
    }
    let header = Part::read(&files[0]).unwrap().header;
    assert_eq!(header.window, Window { x0: 21, y0: 10, x1: 90, y1: 77 });
    assert_eq!(header.part, PartSpec { index: 0, count: 2 });
}

#[test]
fn mismatched_missing_and_duplicated_parts_are_refused_naming_the_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = every_effect(d);
    let good = parts(&scene, d, 3, &[]);
    let out = d.join("out.png");
    let name = |p: &Path| p.display().to_string();
    let one_part = |file: &str, extra: &[&str], scene: &Path| {
        let path = d.join(file);
        run(turboray().arg(scene).args(["--part", "1/3", "-o"]).arg(&path).args(["--accel", backend(), "-q"]).args(extra));
        path
    };
    let with = |other: &Path| vec![good[0].clone(), other.to_path_buf(), good[2].clone()];
    let seed = one_part("seed.exr", &["--width", "128", "--seed", "9"], &scene);
    let message = refused(&mut merge(&with(&seed), &out));
    assert!(
        message.contains(&format!("{} differs from {} in the seed: seed 9 instead of seed 0", name(&seed), name(&good[0]))),
        "{message}"
    );
    let size = one_part("size.exr", &["--width", "96"], &scene);
    let message = refused(&mut merge(&with(&size), &out));
    assert!(
        message.contains(&format!("{} differs from {} in the image size: 96×72 instead of 128×96", name(&size), name(&good[0]))),
        "{message}"
    );
    let settings = one_part("settings.exr", &["--width", "128", "--noise-target", "0.5"], &scene);
    let message = refused(&mut merge(&with(&settings), &out));
    assert!(
        message.contains(&format!("{} differs from {} in the settings: …adaptive: Some", name(&settings), name(&good[0]))),
        "{message}"
    );
    let other_dir = tempfile::tempdir().unwrap();
    let other_scene = scene_copy(other_dir.path(), "combined_5d.ray", |t| {
        t.replace(r#"samples="64""#, r#"samples="8""#).replace("Every effect", "Each effect")
    });
    // Only the comment changed: the images are equal, but the hash is of the file's bytes.
    let changed = one_part("scene.exr", &SIZE, &other_scene);
    let message = refused(&mut merge(&with(&changed), &out));
    assert!(message.contains(&format!("{} differs from {} in the scene: scene hash", name(&changed), name(&good[0]))), "{message}");
    let message = refused(&mut merge(&[good[0].clone(), good[2].clone()], &out));
    assert!(message.contains("missing part(s) 1 of 3 (the parts are numbered 0 to 2; 2 given)"), "{message}");
    let copy = d.join("copy-of-part-0.exr");
    std::fs::copy(&good[0], &copy).unwrap();
    let message = refused(&mut merge(&[good[0].clone(), good[1].clone(), good[2].clone(), copy.clone()], &out));
    assert!(message.contains(&format!("part 0/3 is given 2 times: {}, {}", name(&good[0]), name(&copy))), "{message}");
    let message = refused(&mut merge(&[good[0].clone(), good[1].clone(), good[0].clone(), good[2].clone()], &out));
    assert!(message.contains(&format!("{} is given twice", name(&good[0]))), "{message}");
    let two = parts(&scene, d, 2, &[]);
    let message = refused(&mut merge(&[good[0].clone(), two[1].clone()], &out));
    assert!(
        message.contains(&format!(
            "{} is part 1/2 of the window 0,0,128,96, {} part 0/3 of the window 0,0,128,96",
            name(&two[1]),
            name(&good[0])
        )),
        "{message}"
    );
    let not_a_part = d.join("one.exr");
    run(turboray().arg(&scene).arg("-o").arg(&not_a_part).args(["--width", "32", "-q"]));
    let message = refused(&mut merge(std::slice::from_ref(&not_a_part), &out));
    assert!(message.contains(&format!("{}: not a turboray part: no attribute turboray.", name(&not_a_part))), "{message}");
    assert!(!out.exists(), "nothing is written when the merge is refused");
}

#[test]
fn bad_part_crop_and_frame_values_are_errors_with_messages() {
    let dir = tempfile::tempdir().unwrap();
    let scene = every_effect(dir.path());
    let out = dir.path().join("p.exr");
    let try_with = |args: &[&str], output: &Path| refused(turboray().arg(&scene).arg("-o").arg(output).args(SIZE).args(args));
    assert!(try_with(&["--part", "3/3"], &out).contains("--part 3/3: I must be below N (parts are numbered from 0)"));
    assert!(try_with(&["--part", "1/0"], &out).contains("--part 1/0: N must be at least 1"));
    assert!(try_with(&["--crop", "0,0,129,10"], &out).contains("--crop 0,0,129,10: the window reaches outside the image"));
    assert!(try_with(&["--crop", "5,5,5,10"], &out).contains("the window is empty"));
    assert!(try_with(&["--part", "0/2"], &dir.path().join("p.png")).contains("--part and --crop write a part file, an .exr"));
    assert!(try_with(&["--frames", "0..2"], &dir.path().join("still.png")).contains("has no frame number: put %04d"));
    assert!(try_with(&["--frame", "1", "--fps", "0"], &out).contains("--fps 0: expected a frame rate > 0"));
    assert!(try_with(&["--frames", "3..1"], &dir.path().join("f%d.png")).contains("--frames 3..1: A must not be above B"));
}

#[test]
fn the_scene_identity_covers_the_obj_file_the_scene_loads() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene_copy(dir.path(), "bunny.ray", str::to_string);
    let first = parts(&scene, dir.path(), 2, &[]);
    // The same mesh, other bytes: a comment line at the end of the OBJ file.
    let mut obj = std::fs::read(dir.path().join("bunny.obj")).unwrap();
    obj.extend_from_slice(b"\n# edited\n");
    std::fs::write(dir.path().join("bunny.obj"), obj).unwrap();
    let second = parts(&scene, &dir.path().join("second"), 2, &[]);
    let message = refused(&mut merge(&[first[0].clone(), second[1].clone()], &dir.path().join("out.png")));
    assert!(message.contains("in the scene: scene hash"), "{message}");
    let header = Part::read(&first[0]).unwrap().header;
    assert!(header.files.ends_with("bunny.obj"), "{}", header.files);
}

/// A partial file of `scene` holding `tiles`, its pixels from `film`, as an interrupted
/// render leaves it.
fn write_partial(scene_path: &Path, scene: &Scene, film: &Film, tiles: Vec<usize>, path: &Path) {
    let kind = AcceleratorKind::from_name(backend()).unwrap();
    let identity = RenderIdentity::of(scene_path, scene, kind).unwrap();
    let window = Window::whole(scene.settings.width, scene.settings.height);
    let header = PartHeader { identity, files: String::new(), window, part: PartSpec::WHOLE, tiles };
    Part::from_film(header, film).write(path).unwrap();
}

#[test]
fn continue_renders_only_the_missing_tiles_and_gives_the_uninterrupted_image() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene_path = every_effect(d);
    let (exr, png) = one_process(&scene_path, d, "one", &[]);
    let full = Film::read_exr(&exr).unwrap();
    let mut scene = Scene::load(&scene_path).unwrap();
    scene.set_requested_resolution(Some(128), None).unwrap();
    let all = part_tiles(128, 96, Window::whole(128, 96), PartSpec::WHOLE);
    let kept: Vec<usize> = all.iter().copied().filter(|t| t % 3 != 1).collect();
    // A partial of the true pixels: --continue completes it into the uninterrupted image.
    for output in [&png, &exr] {
        let resumed = d.join(format!("resumed.{}", output.extension().unwrap().to_string_lossy()));
        write_partial(&scene_path, &scene, &full, kept.clone(), &d.join("resumed.partial.exr"));
        let stderr = run(turboray().arg(&scene_path).arg("-o").arg(&resumed).args(SIZE).args(["--accel", backend(), "--continue"])).stderr;
        assert_same_bytes(output, &resumed);
        assert!(!d.join("resumed.partial.exr").exists(), "the partial is consumed: {}", String::from_utf8_lossy(&stderr));
    }
    // Kept tiles are not rendered again: marked pixels in the partial stay in the image.
    let marked = Film { pixels: vec![glam::Vec3::splat(0.25); full.pixels.len()], ..full.clone() };
    write_partial(&scene_path, &scene, &marked, kept.clone(), &d.join("marked.partial.exr"));
    let resumed = d.join("marked.exr");
    run(turboray().arg(&scene_path).arg("-o").arg(&resumed).args(SIZE).args(["--accel", backend(), "--continue", "-q"]));
    let image = Film::read_exr(&resumed).unwrap();
    for (index, tile) in turboray::render::tiles(128, 96).into_iter().enumerate() {
        let (x, y) = (tile.x0, tile.y0);
        if kept.contains(&index) {
            assert_eq!(image.pixel(x, y), glam::Vec3::splat(0.25), "tile {index} was kept");
        } else {
            assert_eq!(image.pixel(x, y), full.pixel(x, y), "tile {index} was rendered");
        }
    }
    // A partial of other settings is refused with the reason.
    write_partial(&scene_path, &scene, &full, kept, &d.join("other.partial.exr"));
    let message = refused(turboray().arg(&scene_path).arg("-o").arg(d.join("other.png")).args(SIZE).args(["--seed", "4", "--continue"]));
    assert!(
        message.contains(&format!(
            "--continue: {} is not a partial render of this one: its seed differs (seed 0 there, seed 4 here)",
            d.join("other.partial.exr").display()
        )),
        "{message}"
    );
}

#[test]
fn a_render_interrupted_by_ctrl_c_continues_into_the_uninterrupted_image() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = scene_copy(d, "combined_5d.ray", |t| t.replace(r#"samples="64""#, r#"samples="32""#));
    let options = ["--width", "192", "--accel", "list", "-t", "1", "-q"];
    let output = d.join("image.png");
    let child = turboray().arg(&scene).arg("-o").arg(&output).args(options).stderr(std::process::Stdio::piped()).spawn().unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1000));
    assert!(Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap().success());
    let interrupted = child.wait_with_output().unwrap();
    assert_eq!(interrupted.status.code(), Some(130), "{}", String::from_utf8_lossy(&interrupted.stderr));
    let partial = Part::read(&d.join("image.partial.exr")).unwrap();
    let total = turboray::render::tiles(192, 144).len();
    assert!(!partial.header.tiles.is_empty() && partial.header.tiles.len() < total, "{} of {total} tiles", partial.header.tiles.len());
    run(turboray().arg(&scene).arg("-o").arg(&output).args(options).arg("--continue"));
    let uninterrupted = d.join("uninterrupted.png");
    run(turboray().arg(&scene).arg("-o").arg(&uninterrupted).args(options));
    assert_same_bytes(&uninterrupted, &output);
    assert!(!d.join("image.partial.exr").exists());
}

/// The motion blur scene, small, nested, with 4 time rays.
fn moving(dir: &Path) -> PathBuf {
    scene_copy(dir, "motion_blur.ray", |t| t.replace(r#"samples="24""#, r#"samples="4""#))
}

#[test]
fn frames_open_the_shutter_at_k_thousand_over_fps_and_a_range_equals_single_frames() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = moving(d);
    let small = ["--width", "64", "--fps", "100", "-q"];
    run(turboray().arg(&scene).args(["--frames", "0..2", "-o"]).arg(d.join("range_%04d.exr")).args(small));
    for k in 0..3u32 {
        let single = d.join(format!("single_{k}.exr"));
        run(turboray().arg(&scene).args(["--frame", &k.to_string(), "-o"]).arg(&single).args(small));
        assert_same_bytes(&single, &d.join(format!("range_{k:04}.exr")));
        // Frame K at 100 fps is the scene with the shutter opening at 10·K ms.
        let opened = scene_copy(&d.join(format!("open_{k}")), "motion_blur.ray", |t| {
            t.replace(r#"samples="24""#, r#"samples="4""#).replace(r#"open="0""#, &format!(r#"open="{}""#, 10 * k))
        });
        let edited = d.join(format!("edited_{k}.exr"));
        run(turboray().arg(&opened).arg("-o").arg(&edited).args(["--width", "64", "-q"]));
        assert_same_bytes(&single, &edited);
    }
    assert!(std::fs::read(d.join("range_0000.exr")).unwrap() != std::fs::read(d.join("range_0001.exr")).unwrap(), "the balls move");
}

#[test]
fn the_gnu_parallel_recipe_renders_and_merges_the_parts() {
    let dir = tempfile::tempdir().unwrap();
    let scene = every_effect(dir.path());
    let (_, png) = one_process(&scene, dir.path(), "one", &[]);
    let merged = dir.path().join("parallel.png");
    let script = root().join("deploy/parallel/render-parts.sh");
    run(Command::new(script)
        .arg(&scene)
        .arg("4")
        .arg(&merged)
        .args(SIZE)
        .args(["--accel", backend()])
        .env("TURBORAY", env!("CARGO_BIN_EXE_turboray")));
    assert_same_bytes(&png, &merged);
}

/// A one-node Slurm cluster (scripts/slurm-local), stopped when dropped.
struct Slurm {
    dir: tempfile::TempDir,
}

impl Slurm {
    fn start() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let output = Command::new(root().join("scripts/slurm-local")).arg("start").arg(dir.path()).output().unwrap();
        assert!(
            output.status.success(),
            "Slurm did not start (scripts/slurm-local needs root and scripts/install-deps' slurm-wlm and munge): {}",
            String::from_utf8_lossy(&output.stderr)
        );
        Self { dir }
    }

    fn command(&self, program: &str) -> Command {
        let mut command = Command::new(program);
        command.env("SLURM_CONF", self.dir.path().join("slurm.conf")).env("TURBORAY", env!("CARGO_BIN_EXE_turboray"));
        command
    }
}

impl Drop for Slurm {
    fn drop(&mut self) {
        let _ = Command::new(root().join("scripts/slurm-local")).arg("stop").arg(self.dir.path()).status();
    }
}

#[test]
fn through_a_real_slurm_parts_merge_a_killed_task_reruns_and_frames_render() {
    let slurm = Slurm::start();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = every_effect(d);
    let accel = ["--accel", backend()];
    // The array and the merge job, submitted and awaited by `turboray farm slurm`.
    for (scene, parts) in [(scene.clone(), "3"), (root().join("scenes/bunny.ray"), "2")] {
        let (exr, png) = one_process(&scene, d, "one", &[]);
        for one in [exr, png] {
            let image = d.join(format!("slurm.{}", one.extension().unwrap().to_string_lossy()));
            run(slurm
                .command(env!("CARGO_BIN_EXE_turboray"))
                .args(["farm", "slurm"])
                .arg(&scene)
                .args(["--parts", parts, "-o"])
                .arg(&image)
                .arg("--")
                .args(SIZE)
                .args(accel));
            assert_same_bytes(&one, &image);
        }
    }
    // A task killed mid-render leaves no part; run again, it writes the same part.
    let slow = scene_copy(&d.join("slow"), "combined_5d.ray", |t| t.replace(r#"samples="64""#, r#"samples="48""#));
    let (one, _) = one_process(&slow, d, "slow", &[]);
    let parts_dir = d.join("killed.parts");
    let script = root().join("deploy/slurm/render.sbatch");
    let job = run(slurm
        .command("sbatch")
        .args(["--parsable", "--array=0-1"])
        .arg(format!("--output={}/slurm-%A_%a.out", d.display()))
        .arg(&script)
        .args(["part", "2"])
        .arg(&slow)
        .arg(&parts_dir)
        .args(SIZE)
        .args(accel));
    let job = String::from_utf8_lossy(&job.stdout).trim().to_string();
    let task = format!("{job}_1");
    let started = std::time::Instant::now();
    loop {
        let jobs = run(slurm.command("squeue").args(["-h", "-o", "%i %T"])).stdout;
        if String::from_utf8_lossy(&jobs).lines().any(|l| l.trim() == format!("{task} RUNNING")) {
            break;
        }
        assert!(started.elapsed().as_secs() < 60, "task {task} never ran");
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    std::thread::sleep(std::time::Duration::from_millis(500));
    run(slurm.command("scancel").args(["--full", &task]));
    loop {
        let left = run(slurm.command("squeue").args(["-h", "-o", "%i"])).stdout;
        if left.is_empty() {
            break;
        }
        assert!(started.elapsed().as_secs() < 120, "job {job} never ended");
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
    assert!(parts_dir.join("part-00000.exr").exists(), "task 0 finished");
    assert!(!parts_dir.join("part-00001.exr").exists(), "the killed task left no part");
    run(slurm
        .command("sbatch")
        .args(["--wait", "--array=1"])
        .arg(format!("--output={}/slurm-%A_%a.out", d.display()))
        .arg(&script)
        .args(["part", "2"])
        .arg(&slow)
        .arg(&parts_dir)
        .args(SIZE)
        .args(accel));
    let merged = d.join("killed.exr");
    run(slurm
        .command("sbatch")
        .arg("--wait")
        .arg(format!("--output={}/slurm-merge-%j.out", d.display()))
        .arg(root().join("deploy/slurm/merge.sbatch"))
        .arg(&parts_dir)
        .arg(&merged));
    assert_same_bytes(&one, &merged);
    // A 3-frame animation as an array of frames equals three single renders.
    let animation = moving(&d.join("animation"));
    let pattern = d.join("frames/shot_%04d.png");
    std::fs::create_dir_all(d.join("frames")).unwrap();
    let frame_options = ["--width", "64"];
    run(slurm
        .command(env!("CARGO_BIN_EXE_turboray"))
        .args(["farm", "slurm"])
        .arg(&animation)
        .args(["--frames", "0..2", "--fps", "100", "-o"])
        .arg(&pattern)
        .arg("--")
        .args(frame_options));
    for k in 0..3 {
        let single = d.join(format!("single_{k}.png"));
        run(turboray().arg(&animation).args(["--frame", &k.to_string(), "--fps", "100", "-q", "-o"]).arg(&single).args(frame_options));
        assert_same_bytes(&single, &d.join(format!("frames/shot_{k:04}.png")));
    }
}
