//! The render's `--part`, `--crop`, `--frame`/`--frames`/`--fps` and `--continue`: which
//! frames, which tiles of each, where each goes, and the partial file of an interrupted render.

use std::path::{Path, PathBuf};

use turboray::accel::AcceleratorKind;
use turboray::farm::frames::{self, FrameRange};
use turboray::farm::identity::RenderIdentity;
use turboray::farm::part::{part_tiles, Part, PartHeader, PartSpec, Window};
use turboray::film::{Film, ImageFormat};
use turboray::render::RenderStatistics;
use turboray::scene::Scene;

use super::args::PartArgs;
use super::Failure;

/// What the command line asks of the render besides one whole still image.
pub struct Plan {
    /// `Some` when the render writes a part file (--part or --crop) rather than an image.
    split: Option<(PartSpec, Window)>,
    /// The frames (`None`: a still, the scene's own shutter).
    frames: Option<FrameRange>,
    fps: f64,
    resume: bool,
    output: PathBuf,
}

/// `out.png` → `out.partial.exr`: where an interrupted render's finished tiles go, with the
/// header of a part (the tiles held and the render's identity) so that `--continue` can
/// check and keep them.
#[must_use]
pub fn partial_path(output: &Path) -> PathBuf {
    let stem = output.file_stem().map_or_else(|| "out".into(), |s| s.to_string_lossy().into_owned());
    output.with_file_name(format!("{stem}.partial.exr"))
}

impl Plan {
    /// Checks the options against the scene (already at its final size) and the output, and
    /// prepares the scene for the frames (before its accelerator is built).
    ///
    /// # Errors
    /// Bad --part, --crop, --frames or --fps values; a part or crop to anything but .exr;
    /// --frames without a frame number in the output name; frames of a scene that moves
    /// without `<MotionBlur>`.
    pub fn new(args: &PartArgs, output: &Path, scene: &mut Scene) -> Result<Self, Failure> {
        let (width, height) = (scene.settings.width, scene.settings.height);
        let part = args.part.as_deref().map(PartSpec::parse).transpose()?;
        let window = args.crop.as_deref().map(|c| Window::parse(c, width, height)).transpose()?;
        let split = (part.is_some() || window.is_some())
            .then(|| (part.unwrap_or(PartSpec::WHOLE), window.unwrap_or_else(|| Window::whole(width, height))));
        let fps = frames::check_fps(args.fps)?;
        let range = match (&args.frames, args.frame) {
            (Some(text), _) => Some(FrameRange::parse(text)?),
            (None, Some(k)) => Some(FrameRange { first: k, last: k }),
            (None, None) => None,
        };
        if let Some(range) = range {
            if range.len() > 1 && !frames::has_frame_number(output) {
                return Err(Failure(format!(
                    "--frames {}..{}: the output {} has no frame number: put %04d (or %d) in its name, e.g. shot_%04d.png",
                    range.first,
                    range.last,
                    output.display()
                )));
            }
            frames::prepare(scene, range, fps)?;
        }
        let named = frames::frame_path(output, range.map_or(0, |r| r.first))?;
        if split.is_some() && ImageFormat::from_path(&named) != Some(ImageFormat::Exr) {
            return Err(Failure(format!(
                "{}: --part and --crop write a part file, an .exr (turboray merge then writes the image)",
                output.display()
            )));
        }
        Ok(Self { split, frames: range, fps, resume: args.resume, output: output.to_path_buf() })
    }

    /// The frames to render, in order (`[None]` for a still).
    #[must_use]
    pub fn frames(&self) -> Vec<Option<u32>> {
        match self.frames {
            None => vec![None],
            Some(range) => range.frames().map(Some).collect(),
        }
    }

    /// Opens the shutter of `settings` at `frame` (nothing for a still).
    pub fn set_frame(&self, settings: &mut turboray::scene::RenderSettings, frame: Option<u32>) {
        if let Some(k) = frame {
            frames::set_frame(settings, k, self.fps);
        }
    }

    /// Plans the render of `frame` of `scene` (after [`Plan::set_frame`]): the tiles still to
    /// render and where the result goes.
    ///
    /// # Errors
    /// A bad output pattern; a scene file that cannot be hashed; with --continue, a partial
    /// file that cannot be read or is of another render.
    pub fn job(&self, frame: Option<u32>, scene_path: &Path, scene: &Scene, accelerator: AcceleratorKind) -> Result<Job, Failure> {
        let output = match frame {
            Some(k) => frames::frame_path(&self.output, k)?,
            None => self.output.clone(),
        };
        let (width, height) = (scene.settings.width, scene.settings.height);
        let (part, window) = self.split.unwrap_or((PartSpec::WHOLE, Window::whole(width, height)));
        let identity = RenderIdentity::of(scene_path, scene, accelerator)?;
        let files = scene.loaded_files.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join("; ");
        let all = part_tiles(width, height, window, part);
        let header = PartHeader { identity, files, window, part, tiles: all.clone() };
        let partial = partial_path(&output);
        let resumed = if self.resume && partial.exists() { Some(resume_from(&partial, &header)?) } else { None };
        let tiles = match &resumed {
            None => all,
            Some(done) => all.into_iter().filter(|t| done.header.tiles.binary_search(t).is_err()).collect(),
        };
        Ok(Job { header, tiles, resumed, output, partial, writes_part: self.split.is_some() })
    }
}

/// The partial file at `path`, when it is of the render `header` describes.
fn resume_from(path: &Path, header: &PartHeader) -> Result<Part, Failure> {
    let done = Part::read(path).map_err(|e| Failure(format!("--continue: {e}")))?;
    let refuse = |why: String| {
        Failure(format!(
            "--continue: {} is not a partial render of this one: {why}; delete it or render without --continue",
            path.display()
        ))
    };
    if let Some(d) = done.header.identity.difference(&header.identity) {
        return Err(refuse(format!("its {} differs ({} there, {} here)", d.what, d.this, d.other)));
    }
    if (done.header.part, done.header.window) != (header.part, header.window) {
        return Err(refuse(format!(
            "it is part {} of the window {}, this render part {} of the window {}",
            done.header.part, done.header.window, header.part, header.window
        )));
    }
    Ok(done)
}

/// One frame's render: the tiles to render now and what to do with the film.
pub struct Job {
    /// The header of the finished result (all its tiles).
    header: PartHeader,
    /// The tiles still to render (all but those of the partial file continued from).
    pub tiles: Vec<usize>,
    resumed: Option<Part>,
    pub output: PathBuf,
    pub partial: PathBuf,
    /// Whether the result is a part file (--part, --crop) rather than the image.
    pub writes_part: bool,
}

impl Job {
    /// Tiles kept from the partial file continued from.
    #[must_use]
    pub fn resumed_tiles(&self) -> usize {
        self.resumed.as_ref().map_or(0, |p| p.header.tiles.len())
    }

    /// Writes what the render made: the image or the part when every tile is done (and
    /// removes the partial file continued from), else the partial file (the tiles continued
    /// from and those finished now). Returns whether the result is complete.
    ///
    /// # Errors
    /// When a file cannot be written.
    pub fn finish(&self, mut film: Film, statistics: &RenderStatistics) -> Result<bool, Failure> {
        if let Some(done) = &self.resumed {
            done.paste_into(&mut film, (0, 0));
        }
        if !statistics.is_complete() {
            let mut header = self.header.clone();
            let kept = self.resumed.as_ref().map_or(&[][..], |p| &p.header.tiles[..]);
            header.tiles = kept.iter().chain(&statistics.finished_tiles).copied().collect();
            header.tiles.sort_unstable();
            Part::from_film(header, &film).write(&self.partial)?;
            return Ok(false);
        }
        if self.writes_part {
            Part::from_film(self.header.clone(), &film).write(&self.output)?;
        } else {
            film.write(&self.output)?;
        }
        if self.resumed.is_some() {
            std::fs::remove_file(&self.partial).map_err(|e| Failure(format!("cannot remove {}: {e}", self.partial.display())))?;
        }
        Ok(true)
    }

    /// The whole result's tiles.
    #[must_use]
    pub fn total_tiles(&self) -> usize {
        self.header.tiles.len()
    }
}
