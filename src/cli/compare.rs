//! `turboray compare`: [`turboray::tools::compare`], printed as a table or JSON lines.

use turboray::scene::Scene;

use super::args::CompareArgs;
use super::{parse_backends, Failure};

/// Compares the backends; a real mismatch is a failure (exit status 1) after the output.
pub fn run(args: &CompareArgs) -> Result<(), Failure> {
    let kinds = parse_backends(&args.accel)?;
    let scene = Scene::load(&args.scene)?;
    let result = turboray::tools::compare::compare(&scene, &kinds, args.rays, args.seed).map_err(Failure)?;
    if args.json {
        for line in result.json_lines() {
            println!("{line}");
        }
    } else {
        print!("{}", result.table(&args.scene));
    }
    if result.is_clean() {
        Ok(())
    } else {
        Err(Failure("compare: real mismatches found (see above)".into()))
    }
}
