//! `turboray play`: the billiard game. With `--script`, a scripted game without a window
//! (its moment printed or exported as a scene); without it, the window.
//!
//! Exit statuses: 0 done; 1 a failure the user can act on (a bad script, an unwritable
//! output); 2 what this build cannot do (no window, or no physics).

use std::process::ExitCode;

use crate::cli::args::PlayArgs;
#[cfg(feature = "billiard")]
use crate::cli::Failure;

/// The exit status when this build lacks what was asked for.
#[cfg(not(feature = "gui"))]
const EXIT_NOT_BUILT: u8 = 2;

/// Runs `turboray play`.
pub fn main(args: &PlayArgs) -> ExitCode {
    match &args.script {
        Some(_) => headless(args),
        None => window(),
    }
}

/// The window (`cli/window.rs`).
#[cfg(feature = "gui")]
pub fn window() -> ExitCode {
    crate::cli::window::play()
}

/// The window, which this build lacks.
#[cfg(not(feature = "gui"))]
pub fn window() -> ExitCode {
    eprintln!(
        "turboray play: the interactive window is not built into this turboray; \
         play a shot script without it: turboray play --script scenes/shots/break.json --export shot.ray"
    );
    ExitCode::from(EXIT_NOT_BUILT)
}

#[cfg(not(feature = "billiard"))]
fn headless(_args: &PlayArgs) -> ExitCode {
    eprintln!("turboray play --script: this turboray was built without the billiard physics (the `billiard` feature is off)");
    ExitCode::from(EXIT_NOT_BUILT)
}

#[cfg(feature = "billiard")]
fn headless(args: &PlayArgs) -> ExitCode {
    match play_script(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure(message)) => {
            eprintln!("{message}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(feature = "billiard")]
fn play_script(args: &PlayArgs) -> Result<(), Failure> {
    use turboray::billiard::{export, script, Room, Script};

    let path = args.script.as_deref().expect("headless play has a script");
    let room = Room::standard();
    let script = Script::load(path, room)?;
    if let Some(at) = args.at {
        if !(at.is_finite() && at >= 0.0) {
            return Err(Failure(format!("--at {at}: expected a time ≥ 0 (seconds from the start of the game)")));
        }
    }
    let motion = &script.settings.motion_blur;
    let half_shutter = if motion.enabled { f64::from(motion.shutter_ms) / 2000.0 } else { 0.0 };
    let game = script::play(room, &script, args.at.map(|t| t + half_shutter)).map_err(Failure)?;
    let moment = args.at.unwrap_or_else(|| game.simulation.time());

    match &args.export {
        Some(out) => {
            let text = export::scene_text(room, &game.history, moment, &script.camera, &script.settings)
                .map_err(|m| Failure(format!("{}: render: {m}", path.display())))?;
            // The export must be a scene the renderer accepts: the parser has the last word on
            // every range (samples, resolution, rays per pixel).
            if let Err(e) = turboray::scene::format::parse_str(&text, out) {
                return Err(Failure(format!("{}: the render settings make a scene turboray refuses: {}", path.display(), e.message)));
            }
            turboray::film::write_atomically(out, text.as_bytes())?;
            println!("wrote {} (t = {moment} s)", out.display());
        }
        None => {
            let balls = game.history.state_at(moment);
            println!("t = {moment} s");
            for (i, b) in balls.iter().enumerate().filter(|(_, b)| b.visible) {
                println!("ball {i}: x = {:.3} z = {:.3}", b.position.x, b.position.z);
            }
        }
    }
    Ok(())
}
