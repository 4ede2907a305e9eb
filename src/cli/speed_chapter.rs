//! `turboray speed-chapter`: [`turboray::tools::speed_chapter`], printed as markdown
//! (progress on standard error).

use turboray::tools::speed_chapter::{self, SpeedChapterOptions};

use super::args::SpeedChapterArgs;
use super::Failure;

/// Measures the chapter and prints its table.
pub fn run(args: &SpeedChapterArgs) -> Result<(), Failure> {
    let mut options = SpeedChapterOptions::new(args.scenes.clone(), (!args.no_cache).then(|| args.cache.clone()));
    (options.width, options.repeats, options.reference_factor, options.threads) =
        (args.width, args.repeats, args.reference_factor, args.threads);
    speed_chapter::run(&options, &mut |line| eprintln!("{line}")).map(|chapter| print!("{}", chapter.markdown())).map_err(Failure)
}
