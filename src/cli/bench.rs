//! `turboray bench`: [`turboray::tools::bench`], printed as a table or JSON lines.

use turboray::scene::Scene;

use super::args::BenchArgs;
use super::{parse_backends, Failure};

/// Measures the backends (on one thread; the random rays' seed is 1) and prints the result.
pub fn run(args: &BenchArgs) -> Result<(), Failure> {
    if args.ladder {
        return ladder(args);
    }
    let Some(path) = &args.scene else {
        return Err(Failure("bench: give a scene file or --ladder".into()));
    };
    let kinds = parse_backends(&args.accel)?;
    let mut scene = Scene::load(path)?;
    scene.set_requested_resolution(args.width, None).map_err(Failure)?;
    let result = turboray::tools::bench::bench(&scene, &kinds, args.rays, args.repeats, 1).map_err(Failure)?;
    if args.json {
        for line in result.json_lines() {
            println!("{line}");
        }
    } else {
        print!("{}", result.table(path));
    }
    Ok(())
}

/// `bench --ladder`: every ladder scene at --width (default 320) × ¾ of it, each scene's
/// per-backend table as it finishes (or its JSON lines, with a `scene` key), then the
/// summary table.
fn ladder(args: &BenchArgs) -> Result<(), Failure> {
    if !args.accel.is_empty() {
        return Err(Failure("--accel: the ladder always compares kdtree, embree and embree-native".into()));
    }
    let bunny = turboray::scene::obj::load_obj(&args.bunny).map_err(|e| Failure(format!("--bunny: {e}")))?.0;
    let width = args.width.unwrap_or(320);
    let entries = turboray::testkit::ladder::ladder(bunny);
    let json = args.json;
    let rows = turboray::tools::bench::ladder(&entries, (width, width * 3 / 4), args.rays, args.repeats, 1, &mut |row| {
        if json {
            for mut line in row.result.json_lines() {
                line["scene"] = row.name.into();
                println!("{line}");
            }
        } else {
            println!("{}", row.result.table(std::path::Path::new(row.name)));
        }
    })
    .map_err(Failure)?;
    if !json {
        print!("{}", turboray::tools::bench::ladder_table(&rows));
    }
    Ok(())
}
