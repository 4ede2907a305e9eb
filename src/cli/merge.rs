//! `turboray merge PARTS... -o IMAGE`.

use std::time::Instant;

use turboray::farm::merge::read_and_merge;

use super::args::MergeArgs;
use super::Failure;

/// Merges the parts into the image and prints a summary line.
pub fn run(args: &MergeArgs) -> Result<(), Failure> {
    if turboray::film::ImageFormat::from_path(&args.output).is_none() {
        return Err(Failure(format!("{}: unknown image format (expected a .png or .exr file name)", args.output.display())));
    }
    let started = Instant::now();
    let (film, header) = read_and_merge(&args.parts).map_err(Failure)?;
    film.write(&args.output)?;
    if !args.quiet {
        eprintln!(
            "merged {} part(s) of the window {} of a {}×{} image in {:.2} s → {}",
            args.parts.len(),
            header.window,
            header.identity.width,
            header.identity.height,
            started.elapsed().as_secs_f64(),
            args.output.display()
        );
    }
    Ok(())
}
