//! Animation: frame K of an animation at F frames per second is the render whose shutter
//! opens at K · 1000 / F ms (the `<MotionBlur open>` of frame K; its `time` stays the
//! exposure), and output names with a `%04d`-style pattern.

use std::path::{Path, PathBuf};

use crate::scene::Scene;

/// A range of frames `first..last`, both included (as `--frames A..B` says them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameRange {
    pub first: u32,
    pub last: u32,
}

impl FrameRange {
    /// Parses `A..B` (`A ≤ B`, both included) or a single frame `K`.
    ///
    /// # Errors
    /// A message naming `--frames` and what was expected.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = |why: &str| format!("--frames {text}: {why} (expected A..B, both included, for example 0..199)");
        let number = |s: &str| s.trim().parse::<u32>().map_err(|_| bad(&format!("\"{s}\" is not a whole number ≥ 0")));
        let (first, last) = match text.split_once("..") {
            Some((a, b)) => (number(a)?, number(b)?),
            None => {
                let k = number(text)?;
                (k, k)
            }
        };
        if first > last {
            return Err(bad("A must not be above B"));
        }
        Ok(Self { first, last })
    }

    /// The frames, in order.
    pub fn frames(self) -> impl Iterator<Item = u32> {
        self.first..=self.last
    }

    /// How many frames.
    #[must_use]
    pub fn len(self) -> u64 {
        u64::from(self.last - self.first) + 1
    }

    /// Never: a range holds at least one frame.
    #[must_use]
    pub fn is_empty(self) -> bool {
        false
    }
}

/// Checks a frame rate (`--fps`): finite and > 0.
///
/// # Errors
/// A message naming `--fps`.
pub fn check_fps(fps: f64) -> Result<f64, String> {
    if fps.is_finite() && fps > 0.0 {
        Ok(fps)
    } else {
        Err(format!("--fps {fps}: expected a frame rate > 0 (for example 24)"))
    }
}

/// When frame `frame` opens the shutter at `fps` frames per second, ms: `frame · 1000 / fps`.
#[must_use]
pub fn shutter_open(frame: u32, fps: f64) -> f32 {
    (f64::from(frame) * 1000.0 / fps) as f32
}

/// Sets up `scene` to render the frames `range` at `fps`: every instant a ray of those frames
/// may have ([`crate::geometry::Geometry::time_range`], which bounds moving objects) is
/// covered, so one accelerator built afterwards serves every frame; [`set_frame`] then picks
/// the frame. A scene where nothing moves renders the same image at every frame.
///
/// # Errors
/// When something moves but the scene has no `<MotionBlur>` (whose `time` is each frame's
/// exposure).
pub fn prepare(scene: &mut Scene, range: FrameRange, fps: f64) -> Result<(), String> {
    let moves = scene.geometry.has_motion() || scene.lights.iter().any(|l| l.motion.is_some());
    let Some((_, shutter)) = scene.settings.motion_blur else {
        if moves {
            return Err("--frame/--frames: the scene has no <MotionBlur> element, so every frame would be the instant 0: \
                        add <MotionBlur time=\"…\"/> (each frame's exposure, ms) to its <Render>"
                .into());
        }
        return Ok(());
    };
    let open = shutter_open(range.first, fps);
    let close = shutter_open(range.last, fps) + shutter.time;
    scene.geometry.time_range = (open, close);
    Ok(())
}

/// Opens the shutter of `settings` at frame `frame`'s instant (nothing when the scene has no
/// motion blur: nothing moves).
pub fn set_frame(settings: &mut crate::scene::RenderSettings, frame: u32, fps: f64) {
    if let Some((_, shutter)) = &mut settings.motion_blur {
        shutter.open = shutter_open(frame, fps);
    }
}

/// The output of frame `frame`: `pattern` with its `%d` or `%0Nd` (N a digit) replaced by the
/// frame number, zero-padded to N digits; `%%` is a `%`. A pattern without a frame number
/// is returned as is.
///
/// # Errors
/// A `%` followed by anything else.
pub fn frame_path(pattern: &Path, frame: u32) -> Result<PathBuf, String> {
    let text = pattern.to_string_lossy();
    let mut out = String::new();
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        if c != '%' {
            out.push(c);
            continue;
        }
        match chars.next() {
            Some('%') => out.push('%'),
            Some('d') => out.push_str(&frame.to_string()),
            Some('0') => match (chars.next().and_then(|d| d.to_digit(10)), chars.next()) {
                (Some(width), Some('d')) => out.push_str(&format!("{frame:0width$}", width = width as usize)),
                _ => return Err(bad_pattern(pattern)),
            },
            _ => return Err(bad_pattern(pattern)),
        }
    }
    Ok(PathBuf::from(out))
}

/// Whether `pattern` holds a frame number (`%d` or `%0Nd`).
#[must_use]
pub fn has_frame_number(pattern: &Path) -> bool {
    frame_path(pattern, 0).ok() != frame_path(pattern, 1).ok()
}

fn bad_pattern(pattern: &Path) -> String {
    format!("{}: a '%' in an output name starts a frame number: %d or %0Nd (e.g. shot_%04d.png), or %% for '%'", pattern.display())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_numbers_fill_the_pattern() {
        assert_eq!(frame_path(Path::new("frames/shot_%04d.png"), 7).unwrap(), Path::new("frames/shot_0007.png"));
        assert_eq!(frame_path(Path::new("f%d-100%%.exr"), 12).unwrap(), Path::new("f12-100%.exr"));
        assert_eq!(frame_path(Path::new("still.png"), 3).unwrap(), Path::new("still.png"));
        assert!(frame_path(Path::new("a%s.png"), 3).is_err());
        assert!(has_frame_number(Path::new("shot_%04d.png")) && !has_frame_number(Path::new("still.png")));
    }

    #[test]
    fn frames_open_the_shutter_at_k_thousand_over_f_ms() {
        assert_eq!(shutter_open(0, 25.0), 0.0);
        assert_eq!(shutter_open(3, 25.0), 120.0);
        assert_eq!(FrameRange::parse("2..4").unwrap().frames().collect::<Vec<_>>(), [2, 3, 4]);
        assert_eq!(FrameRange::parse("5"), Ok(FrameRange { first: 5, last: 5 }));
        assert!(FrameRange::parse("4..2").unwrap_err().contains("A must not be above B"));
        assert!(check_fps(0.0).is_err() && check_fps(f64::NAN).is_err() && check_fps(24.0).is_ok());
    }
}
