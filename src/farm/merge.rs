//! Assembling parts into the image: only parts of one render, all of them, each once.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::part::{part_tiles, Part, PartHeader, Window};
use crate::film::Film;

/// Reads the parts at `paths` (in parallel) and [`merge`]s them.
///
/// # Errors
/// The first file that cannot be read as a part, or [`merge`]'s refusal.
pub fn read_and_merge(paths: &[PathBuf]) -> Result<(Film, PartHeader), String> {
    let parts: Vec<Part> = paths.par_iter().map(|p| Part::read(p)).collect::<Result<_, _>>()?;
    let named: Vec<(&Path, Part)> = paths.iter().map(PathBuf::as_path).zip(parts).collect();
    merge(&named)
}

/// The image of the window the parts cover (the whole image unless they are of a crop),
/// bit for bit the pixels one process renders, and the header of the first part.
///
/// # Errors
/// A message naming the files, when the parts are none; when a file is given twice; when
/// they are of different renders (version, image size, seed, scene or settings: the
/// difference is quoted), of different windows or numbers of parts; when a part index is
/// given twice or two files hold the same tile; when parts are missing (their indices are
/// listed) or a part is a partial render missing tiles.
pub fn merge(parts: &[(&Path, Part)]) -> Result<(Film, PartHeader), String> {
    let Some((first_path, first)) = parts.first() else { return Err("merge: no parts given".into()) };
    let first = &first.header;
    let name = |p: &Path| p.display().to_string();
    // One file given twice: the same path, or the same file through links.
    let canonical: Vec<Option<PathBuf>> = parts.iter().map(|(p, _)| p.canonicalize().ok()).collect();
    for (i, (a, _)) in parts.iter().enumerate() {
        let same = |j: usize| parts[j].0 == *a || (canonical[i].is_some() && canonical[j] == canonical[i]);
        if let Some(j) = (0..i).find(|&j| same(j)) {
            let b = parts[j].0;
            return Err(if *a == b {
                format!("{} is given twice", name(a))
            } else {
                format!("{} and {} are the same file, given twice", name(b), name(a))
            });
        }
    }
    // Different renders: every file that disagrees with the first, with the difference.
    let mut differences = Vec::new();
    for (path, part) in &parts[1..] {
        if let Some(d) = first.identity.difference(&part.header.identity) {
            differences.push(format!(
                "{} differs from {} in the {}: {} instead of {}",
                name(path),
                name(first_path),
                d.what,
                d.other,
                d.this
            ));
        }
    }
    if !differences.is_empty() {
        return Err(format!("these parts are not of one render:\n  {}", differences.join("\n  ")));
    }
    let mut splits = Vec::new();
    for (path, part) in &parts[1..] {
        let h = &part.header;
        if h.window != first.window || h.part.count != first.part.count {
            splits.push(format!(
                "{} is part {} of the window {}, {} part {} of the window {}",
                name(path),
                h.part,
                h.window,
                name(first_path),
                first.part,
                first.window
            ));
        }
    }
    if !splits.is_empty() {
        return Err(format!("these parts split the render differently:\n  {}", splits.join("\n  ")));
    }
    let count = first.part.count as usize;
    let mut by_index: Vec<Vec<&Path>> = vec![Vec::new(); count];
    for (path, part) in parts {
        by_index[part.header.part.index as usize].push(path);
    }
    let twice: Vec<String> = by_index
        .iter()
        .enumerate()
        .filter(|(_, files)| files.len() > 1)
        .map(|(i, files)| {
            format!("part {i}/{count} is given {} times: {}", files.len(), files.iter().map(|p| name(p)).collect::<Vec<_>>().join(", "))
        })
        .collect();
    if !twice.is_empty() {
        return Err(format!("duplicated or overlapping parts:\n  {}", twice.join("\n  ")));
    }
    let missing: Vec<String> = by_index.iter().enumerate().filter(|(_, f)| f.is_empty()).map(|(i, _)| i.to_string()).collect();
    if !missing.is_empty() {
        return Err(format!(
            "missing part(s) {} of {count} (the parts are numbered 0 to {}; {} given)",
            missing.join(", "),
            count - 1,
            parts.len()
        ));
    }
    let (width, height) = (first.identity.width, first.identity.height);
    let mut incomplete = Vec::new();
    for (path, part) in parts {
        let h = &part.header;
        let expected = part_tiles(width, height, h.window, h.part);
        if h.tiles != expected {
            incomplete.push(format!(
                "{} (part {}) holds {} of its {} tiles: a partial render (finish it with --continue)",
                name(path),
                h.part,
                h.tiles.len(),
                expected.len()
            ));
        }
    }
    if !incomplete.is_empty() {
        return Err(format!("incomplete parts:\n  {}", incomplete.join("\n  ")));
    }
    let window: Window = first.window;
    let mut film = Film::new(window.width(), window.height());
    for (_, part) in parts {
        part.paste_into(&mut film, (window.x0, window.y0));
    }
    Ok((film, first.clone()))
}
