//! The `turboray` binary's parts: the arguments ([`args`]), one module per subcommand (the
//! render with its [`parts`] and its `--stats` block, [`stats`]; [`compare`], [`bench`],
//! [`tradeoff`], [`speed_chapter`], [`merge`], [`farm`], [`play`]), and what they share: the user's
//! failure and the choice of backends. The library knows nothing of this module.

pub mod aov;
pub mod args;
pub mod bench;
pub mod compare;
pub mod farm;
pub mod merge;
pub mod parts;
pub mod play;
#[cfg(feature = "gui")]
pub mod preview;
pub mod render;
pub mod speed_chapter;
pub mod stats;
pub mod tradeoff;
#[cfg(feature = "gui")]
pub mod window;

use turboray::accel::AcceleratorKind;
use turboray::scene::Scene;

/// A failure the user can act on: printed as is, exit status 1.
pub struct Failure(pub String);

impl<E: std::fmt::Display> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure(e.to_string())
    }
}

/// Picks the backend: the command line's, else the scene's, else the kd-tree.
pub fn choose_accelerator(requested: Option<&str>, scene: &Scene) -> Result<AcceleratorKind, Failure> {
    let kind = match requested {
        Some(name) => AcceleratorKind::from_name(name)
            .ok_or_else(|| Failure(format!("--accel {name}: unknown accelerator (expected {})", AcceleratorKind::names_sentence())))?,
        None => scene.settings.accelerator.unwrap_or(AcceleratorKind::KdTree),
    };
    if let Some(why) = kind.missing_reason() {
        let built: Vec<&str> = AcceleratorKind::built().map(AcceleratorKind::name).collect();
        return Err(Failure(format!("accelerator \"{kind}\" is not available: {why}; choose one of: {} (with --accel)", built.join(", "))));
    }
    Ok(kind)
}

/// The backends named on the command line (all built ones when none is named).
pub fn parse_backends(names: &[String]) -> Result<Vec<AcceleratorKind>, Failure> {
    if names.is_empty() {
        return Ok(AcceleratorKind::built().collect());
    }
    names
        .iter()
        .map(|name| {
            let kind = AcceleratorKind::from_name(name.trim())
                .ok_or_else(|| Failure(format!("--accel {name}: unknown accelerator (expected {})", AcceleratorKind::names_sentence())))?;
            if kind.is_built() {
                Ok(kind)
            } else {
                Err(Failure(format!("--accel {name}: this turboray was built without it")))
            }
        })
        .collect()
}
