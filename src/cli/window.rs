//! The play window from the command line (`turboray` without arguments, `turboray play`
//! without `--script`): opens it on the standard billiard room, or says that it needs a
//! display and how to render a file instead (exit status 2).

use std::process::ExitCode;

use turboray::gui::app::RunError;

/// The exit status when there is no display for the window.
pub const EXIT_NO_DISPLAY: u8 = 2;

/// Opens the play window and waits until it is closed.
pub fn play() -> ExitCode {
    if !turboray::gui::display_named() {
        eprintln!("{}", turboray::gui::NO_DISPLAY_MESSAGE);
        return ExitCode::from(EXIT_NO_DISPLAY);
    }
    match turboray::gui::app::run(turboray::billiard::Room::standard().clone(), 0) {
        Ok(()) => ExitCode::SUCCESS,
        Err(RunError::Game(e)) => {
            eprintln!("turboray play: {e}");
            ExitCode::FAILURE
        }
        Err(RunError::Window(e)) => {
            eprintln!("cannot open the play window: {e}\n{}", turboray::gui::NO_DISPLAY_MESSAGE);
            ExitCode::from(EXIT_NO_DISPLAY)
        }
    }
}
