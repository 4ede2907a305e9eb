//! What makes two renders the same render: the scene's bytes, the effective settings, the
//! seed, the image size and the program's version. Parts of one render agree on all of it;
//! [`RenderIdentity::difference`] names the first thing two renders disagree on.
//!
//! The hashes are FNV-1a ([`crate::tools::reference_cache::fnv1a`]), the same on every
//! platform, build and Rust release, so parts rendered on different machines compare.

use std::fmt::Write as _;
use std::path::Path;

use crate::accel::AcceleratorKind;
use crate::material::Texture;
use crate::scene::Scene;
use crate::tools::reference_cache::fnv1a;

/// This program's version, as parts record it.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The identity of one render (one frame: the shutter is part of the settings).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RenderIdentity {
    /// The turboray version that rendered it.
    pub version: String,
    /// FNV-1a of the scene file's bytes and of every file it loaded (each framed by its
    /// length), in the order [`Scene::loaded_files`] lists them.
    pub scene_hash: u64,
    /// The effective render settings after the command line's overrides (the thread count
    /// left out: it never changes the image), and the accelerator, as readable text.
    pub settings: String,
    /// FNV-1a of `settings` and of the built camera, lights and materials (so that an
    /// override of a material or the lens counts too).
    pub settings_hash: u64,
    pub seed: u64,
    pub width: u32,
    pub height: u32,
}

/// One way two renders differ: what, and each side's value.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Difference {
    /// `"version"`, `"image size"`, `"seed"`, `"scene"` or `"settings"`.
    pub what: &'static str,
    pub this: String,
    pub other: String,
}

impl RenderIdentity {
    /// The identity of rendering `scene` (loaded from `scene_path`) with `accelerator`.
    ///
    /// # Errors
    /// When the scene file or a file it loaded cannot be read again (it was removed or
    /// changed its permissions since the scene was loaded).
    pub fn of(scene_path: &Path, scene: &Scene, accelerator: AcceleratorKind) -> Result<Self, String> {
        let mut bytes = Vec::new();
        for path in std::iter::once(scene_path).chain(scene.loaded_files.iter().map(AsRef::as_ref)) {
            let content = std::fs::read(path).map_err(|e| format!("cannot read {} to hash it: {e}", path.display()))?;
            bytes.extend_from_slice(&(content.len() as u64).to_le_bytes());
            bytes.extend_from_slice(&content);
        }
        let mut settings = scene.settings.clone();
        settings.threads = 0;
        let settings = format!("{settings:?}; accelerator {}", accelerator.name());
        let mut built = settings.clone();
        let _ = write!(built, "\n{:?}\n{:?}", scene.camera, scene.lights);
        for material in &scene.materials {
            let mut material = material.clone();
            // A bitmap's pixels are hashed as its file's bytes.
            if matches!(material.texture, Some(Texture::Bitmap(_))) {
                material.texture = None;
                built.push_str("\nbitmap");
            }
            let _ = write!(built, "\n{material:?}");
        }
        Ok(Self {
            version: VERSION.to_string(),
            scene_hash: fnv1a(&bytes),
            settings_hash: fnv1a(built.as_bytes()),
            settings,
            seed: scene.settings.seed,
            width: scene.settings.width,
            height: scene.settings.height,
        })
    }

    /// The first way `other` is not the same render as `self`, checked from the plainest
    /// (version, size, seed) to the broadest (scene, settings); `None` when they are one render.
    #[must_use]
    pub fn difference(&self, other: &Self) -> Option<Difference> {
        let d = |what, this: String, other: String| Some(Difference { what, this, other });
        if self.version != other.version {
            return d("version", format!("turboray {}", self.version), format!("turboray {}", other.version));
        }
        if (self.width, self.height) != (other.width, other.height) {
            return d("image size", format!("{}×{}", self.width, self.height), format!("{}×{}", other.width, other.height));
        }
        if self.seed != other.seed {
            return d("seed", format!("seed {}", self.seed), format!("seed {}", other.seed));
        }
        if self.scene_hash != other.scene_hash {
            return d("scene", format!("scene hash {:016x}", self.scene_hash), format!("scene hash {:016x}", other.scene_hash));
        }
        if self.settings_hash != other.settings_hash {
            let (this, other) = first_difference(&self.settings, &other.settings).unwrap_or_else(|| {
                (format!("settings hash {:016x}", self.settings_hash), format!("settings hash {:016x}", other.settings_hash))
            });
            return d("settings", this, other);
        }
        None
    }
}

/// Where two settings texts first differ: a few characters of each around that place, or
/// `None` when the texts are equal (the difference is in the materials, lights or camera).
fn first_difference(a: &str, b: &str) -> Option<(String, String)> {
    // A char index of `a`; the texts agree before it, so it is one of `b` too.
    let at = a.char_indices().zip(b.chars()).find(|((_, x), y)| x != y).map(|((i, _), _)| i);
    let at = at.or_else(|| (a.len() != b.len()).then(|| a.len().min(b.len())))?;
    let excerpt = |s: &str| {
        let start = s[..at.min(s.len())].rfind(", ").map_or(0, |i| i + 2);
        let end = s[at.min(s.len())..].find(", ").map_or(s.len(), |i| at + i);
        format!("…{}…", &s[start..end])
    };
    Some((excerpt(a), excerpt(b)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_differing_setting_is_quoted_from_both_sides() {
        let (a, b) = first_difference("width: 64, depth: 5, seed: 1", "width: 64, depth: 7, seed: 1").unwrap();
        assert_eq!((a.as_str(), b.as_str()), ("…depth: 5…", "…depth: 7…"));
        assert_eq!(first_difference("same", "same"), None);
    }
}
