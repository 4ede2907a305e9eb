//! The `turboray` command line: parse the arguments, run the subcommand ([`cli`]), exit with
//! its status; the Ctrl-C handler.

mod cli;

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use clap::Parser;

use cli::args::{Cli, Command};
use cli::Failure;

/// Set by the first Ctrl-C: the render stops starting tiles.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);
/// Ctrl-C presses so far; the second ends the program at once.
static INTERRUPTS: AtomicUsize = AtomicUsize::new(0);
/// The exit status of a program ended by SIGINT (128 + 2).
const EXIT_INTERRUPTED: u8 = 130;

fn main() -> ExitCode {
    // No arguments at all: the play window, as the original started.
    if std::env::args_os().len() == 1 {
        return cli::play::window();
    }
    let cli = Cli::parse();
    // First Ctrl-C: finish the tiles being rendered, write what is done; second: stop now.
    let _ = ctrlc::set_handler(|| {
        if INTERRUPTS.fetch_add(1, Ordering::SeqCst) >= 1 {
            eprintln!("\ninterrupted again: stopping now, nothing written");
            std::process::exit(i32::from(EXIT_INTERRUPTED));
        }
        INTERRUPTED.store(true, Ordering::SeqCst);
    });
    let result = match &cli.command {
        #[cfg(feature = "gui")]
        None if cli.render.preview => cli::preview::run(&cli.render, &INTERRUPTED),
        #[cfg(not(feature = "gui"))]
        None if cli.render.preview => {
            eprintln!("--preview: this turboray was built without the window (the `gui` feature is off): rendering without it");
            cli::render::run(&cli.render, &INTERRUPTED)
        }
        None => cli::render::run(&cli.render, &INTERRUPTED),
        Some(Command::Compare(args)) => cli::compare::run(args),
        Some(Command::Bench(args)) => cli::bench::run(args),
        Some(Command::Tradeoff(args)) => cli::tradeoff::run(args),
        Some(Command::SpeedChapter(args)) => cli::speed_chapter::run(args),
        Some(Command::Merge(args)) => cli::merge::run(args),
        Some(Command::Farm(command)) => cli::farm::run(command),
        // `play` has its own exit statuses (2: the window is not in this build).
        Some(Command::Play(args)) => return cli::play::main(args),
    };
    match result {
        Ok(()) if INTERRUPTED.load(Ordering::SeqCst) => ExitCode::from(EXIT_INTERRUPTED),
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure(message)) => {
            eprintln!("{message}");
            ExitCode::FAILURE
        }
    }
}
