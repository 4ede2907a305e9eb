//! `cargo bench --bench speed_chapter`: prints the thesis' speed chapter (algorithms.md §6)
//! measured on turboray, as a markdown table (progress on standard error).
//!
//! Environment: `SPEED_CHAPTER_WIDTH` (image width, default 160), `SPEED_CHAPTER_REPEATS`
//! (renders per setting, the fastest counts; default 3), `SPEED_CHAPTER_REFERENCE` (the
//! references' sample factor, default 16), `SPEED_CHAPTER_THREADS` (0 = all cores).
//! References are cached under the target directory (`speed_chapter/`).

use std::path::PathBuf;

use turboray::tools::speed_chapter::{run, SpeedChapterOptions};

fn variable<T: std::str::FromStr>(name: &str, default: T) -> T {
    match std::env::var(name) {
        Err(_) => default,
        Ok(text) => text.parse().unwrap_or_else(|_| {
            eprintln!("{name}={text}: not a number");
            std::process::exit(2)
        }),
    }
}

fn main() {
    // `cargo bench` passes `--bench`; any other argument is a filter this bench does not take.
    let scenes = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let cache = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("speed_chapter");
    let mut options = SpeedChapterOptions::new(scenes, Some(cache));
    options.width = variable("SPEED_CHAPTER_WIDTH", options.width);
    options.repeats = variable("SPEED_CHAPTER_REPEATS", options.repeats);
    options.reference_factor = variable("SPEED_CHAPTER_REFERENCE", options.reference_factor);
    options.threads = variable("SPEED_CHAPTER_THREADS", options.threads);
    match run(&options, &mut |line| eprintln!("{line}")) {
        Ok(chapter) => print!("{}", chapter.markdown()),
        Err(message) => {
            eprintln!("speed chapter: {message}");
            std::process::exit(1);
        }
    }
}
