//! Converged reference images kept as EXR files between runs, for `tradeoff` and the speed
//! chapter: a file's name carries a key of what made the image, hashed by FNV-1a, which is
//! the same on every platform, build and Rust release.

use std::path::Path;

use crate::film::Film;

/// FNV-1a, 64 bits.
#[must_use]
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// The key of a reference: [`fnv1a`] of `tool`, this program's version, `scene` (the scene
/// file's bytes) and `setting` (the size, the seed and what was raised), each after a NUL.
/// Files the scene names (OBJ meshes, bitmaps) are not part of it.
#[must_use]
pub fn key(tool: &str, scene: &[u8], setting: &str) -> u64 {
    let mut bytes = tool.as_bytes().to_vec();
    for part in [env!("CARGO_PKG_VERSION").as_bytes(), scene, setting.as_bytes()] {
        bytes.push(0);
        bytes.extend_from_slice(part);
    }
    fnv1a(&bytes)
}

/// The reference cached at `path` when that file holds a `width` × `height` image; else the
/// film `render` returns, written to `path` (its directory created) before it is returned.
/// Returns the film and, when it was rendered now, what `render` returned beside it.
///
/// # Errors
/// A file at `path` that cannot be read as EXR, `render`'s error, or a film that cannot be
/// written.
pub fn get_or_render<T>(
    path: &Path,
    width: u32,
    height: u32,
    render: impl FnOnce() -> Result<(Film, T), String>,
) -> Result<(Film, Option<T>), String> {
    if path.exists() {
        let film = Film::read_exr(path)?;
        if (film.width, film.height) == (width, height) {
            return Ok((film, None));
        }
    }
    let (film, rendered) = render()?;
    std::fs::create_dir_all(path.parent().unwrap_or(Path::new("."))).map_err(|e| format!("cannot create the cache: {e}"))?;
    film.write(path).map_err(|e| e.to_string())?;
    Ok((film, Some(rendered)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hash_is_fnv1a_and_the_key_frames_its_parts() {
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
        let framed = format!("tool\0{}\0scene\0setting", env!("CARGO_PKG_VERSION"));
        assert_eq!(key("tool", b"scene", "setting"), fnv1a(framed.as_bytes()));
    }

    #[test]
    fn a_reference_is_rendered_once_then_read_and_rendered_again_at_another_size() {
        let directory = tempfile::tempdir().unwrap();
        let path = directory.path().join("cache/reference.exr");
        let mut film = Film::new(4, 3);
        film.pixels[5] = glam::Vec3::new(0.25, 0.5, 1.0);
        let (first, rendered) = get_or_render(&path, 4, 3, || Ok((film.clone(), "rendered"))).unwrap();
        assert_eq!((first.pixels, rendered), (film.pixels.clone(), Some("rendered")));
        let (second, rendered) = get_or_render(&path, 4, 3, || -> Result<(Film, ()), String> { panic!("cached") }).unwrap();
        assert_eq!((second.pixels, rendered), (film.pixels, None));
        let (third, rendered) = get_or_render(&path, 2, 2, || Ok((Film::new(2, 2), ()))).unwrap();
        assert_eq!(((third.width, third.height), rendered), ((2, 2), Some(())));
        std::fs::write(&path, b"not an EXR").unwrap();
        assert!(get_or_render(&path, 2, 2, || Ok((Film::new(2, 2), ()))).is_err(), "an unreadable cache file is an error");
    }
}
