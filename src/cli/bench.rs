//! `turboray bench`: [`turboray::tools::bench`], printed as a table or JSON lines.

use turboray::scene::Scene;

use super::args::BenchArgs;
use super::{parse_backends, Failure};

/// Measures the backends (on one thread; the random rays' seed is 1) and prints the result.
pub fn run(args: &BenchArgs) -> Result<(), Failure> {
    let kinds = parse_backends(&args.accel)?;
    let mut scene = Scene::load(&args.scene)?;
    scene.set_requested_resolution(args.width, None).map_err(Failure)?;
    let result = turboray::tools::bench::bench(&scene, &kinds, args.rays, args.repeats, 1).map_err(Failure)?;
    if args.json {
        for line in result.json_lines() {
            println!("{line}");
        }
    } else {
        print!("{}", result.table(&args.scene));
    }
    Ok(())
}
