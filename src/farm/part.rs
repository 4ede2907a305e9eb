//! A part of a render: some of its tiles, in a float EXR whose header says which render
//! ([`RenderIdentity`]) and which tiles.
//!
//! Which tiles: the render covers a window of the image (`--crop X0,Y0,X1,Y1`, pixels,
//! half-open like pbrt's crop window; the whole image by default). The tiles of
//! [`crate::render::tiles`] that meet the window are dealt round robin, row by row, each
//! row shifted by a golden-ratio step ([`part_tiles`]): part I of N ([`PartSpec`]) gets one
//! tile of every run of N neighbours of a row, so about the same share of every region of the
//! window, and the parts take about equally long. A crop is part 0 of 1 of its window; an
//! interrupted render's partial file is a part that holds the tiles it finished.
//!
//! The file: an RGB float (f32, uncompressed) EXR, [`TILE_SIZE`] pixels wide, with one
//! [`TILE_SIZE`]² block per held tile in the order of `tiles`, stacked top to bottom; a
//! block holds the tile's pixels inside the window at its top-left (the rest is black).
//! Header attributes (text): `turboray.version`, `turboray.scene` (hash, hex),
//! `turboray.files` (the files the scene loaded), `turboray.settings`,
//! `turboray.settingsHash` (hex), `turboray.seed`, `turboray.size` (`W×H`),
//! `turboray.window` (`X0,Y0,X1,Y1`), `turboray.part` (`I/N`), `turboray.tiles` (the held
//! tiles' indices, as ranges `0-5,9`).

use std::collections::HashMap;
use std::fmt;
use std::path::Path;

use glam::Vec3;

use super::identity::RenderIdentity;
use crate::film::{write_atomically, Film, WriteError};
use crate::render::{tiles, Tile, TILE_SIZE};

/// Part `index` (0-based) of `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PartSpec {
    pub index: u32,
    pub count: u32,
}

impl PartSpec {
    /// The whole render: part 0 of 1.
    pub const WHOLE: Self = Self { index: 0, count: 1 };

    /// Parses `I/N` (`0 ≤ I < N`).
    ///
    /// # Errors
    /// A message naming `--part` and what was expected.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = |why: &str| format!("--part {text}: {why} (expected I/N with 0 ≤ I < N, for example 3/8)");
        let (index, count) = text.split_once('/').ok_or_else(|| bad("no '/'"))?;
        let index: u32 = index.trim().parse().map_err(|_| bad("I is not a whole number"))?;
        let count: u32 = count.trim().parse().map_err(|_| bad("N is not a whole number"))?;
        if count == 0 {
            return Err(bad("N must be at least 1"));
        }
        if index >= count {
            return Err(bad("I must be below N (parts are numbered from 0)"));
        }
        Ok(Self { index, count })
    }
}

impl fmt::Display for PartSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// A rectangle of pixels `[x0, x1) × [y0, y1)` of the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Window {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl Window {
    /// The whole `width` × `height` image.
    #[must_use]
    pub fn whole(width: u32, height: u32) -> Self {
        Self { x0: 0, y0: 0, x1: width, y1: height }
    }

    /// Parses `X0,Y0,X1,Y1` for a `width` × `height` image: not empty, inside the image.
    ///
    /// # Errors
    /// A message naming `--crop` and what is wrong.
    pub fn parse(text: &str, width: u32, height: u32) -> Result<Self, String> {
        let bad =
            |why: String| format!("--crop {text}: {why} (expected X0,Y0,X1,Y1 in pixels, half-open, inside the {width}×{height} image)");
        let numbers: Vec<&str> = text.split(',').map(str::trim).collect();
        let [x0, y0, x1, y1] = numbers[..] else { return Err(bad(format!("{} numbers instead of 4", numbers.len()))) };
        let number = |s: &str| s.parse::<u32>().map_err(|_| bad(format!("\"{s}\" is not a whole number ≥ 0")));
        let window = Self { x0: number(x0)?, y0: number(y0)?, x1: number(x1)?, y1: number(y1)? };
        if window.x0 >= window.x1 || window.y0 >= window.y1 {
            return Err(bad("the window is empty (X0 < X1 and Y0 < Y1 are needed)".into()));
        }
        if window.x1 > width || window.y1 > height {
            return Err(bad("the window reaches outside the image".into()));
        }
        Ok(window)
    }

    #[must_use]
    pub fn width(&self) -> u32 {
        self.x1 - self.x0
    }

    #[must_use]
    pub fn height(&self) -> u32 {
        self.y1 - self.y0
    }

    /// The part of `tile` inside the window (`None` when they do not meet).
    #[must_use]
    pub fn clip(&self, tile: Tile) -> Option<Tile> {
        let clipped = Tile { x0: tile.x0.max(self.x0), y0: tile.y0.max(self.y0), x1: tile.x1.min(self.x1), y1: tile.y1.min(self.y1) };
        (clipped.x0 < clipped.x1 && clipped.y0 < clipped.y1).then_some(clipped)
    }
}

impl fmt::Display for Window {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{},{},{},{}", self.x0, self.y0, self.x1, self.y1)
    }
}

/// The indices (into [`tiles`]) of a `width` × `height` image's tiles that meet `window`, in
/// increasing order.
#[must_use]
pub fn window_tiles(width: u32, height: u32, window: Window) -> Vec<usize> {
    tiles(width, height).into_iter().enumerate().filter(|(_, t)| window.clip(*t).is_some()).map(|(i, _)| i).collect()
}

/// The tiles of part `spec` of `window`, in increasing order. The [`window_tiles`], row by
/// row, are dealt round robin (the k-th to part k mod N, so each part gets one tile of every
/// run of N neighbours, and neighbouring tiles cost about the same), each row of tiles
/// starting ⌊r·φ·N⌋ parts further on (r the row, φ = 0.618…, the golden ratio's fraction) so
/// that a part's tiles never line up in columns, as plain round robin does when the row's
/// tile count is a multiple of N. In every row of tiles the parts hold the same number (±1).
#[must_use]
pub fn part_tiles(width: u32, height: u32, window: Window, spec: PartSpec) -> Vec<usize> {
    let count = u64::from(spec.count);
    let all = tiles(width, height);
    let first_row = window.y0 / TILE_SIZE;
    window_tiles(width, height, window)
        .into_iter()
        .enumerate()
        .filter(|&(k, tile)| {
            let row = u64::from(all[tile].y0 / TILE_SIZE - first_row);
            // ⌊row · N · φ⌋ with φ in 32-bit fixed point (exact integer arithmetic).
            let shift = (row * count * 2_654_435_769) >> 32;
            (k as u64 + shift) % count == u64::from(spec.index)
        })
        .map(|(_, tile)| tile)
        .collect()
}

/// What a part's header says.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PartHeader {
    pub identity: RenderIdentity,
    /// The files the scene loaded, as the scene named them (for people; the hash decides).
    pub files: String,
    pub window: Window,
    pub part: PartSpec,
    /// The tiles the file holds (indices into [`tiles`], increasing): those of
    /// [`part_tiles`] for a finished part, fewer for a partial render.
    pub tiles: Vec<usize>,
}

/// A part: its header and, per held tile, a [`TILE_SIZE`]² block of pixels (the tile's
/// pixels inside the window at its top-left, row by row; the rest black).
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    pub header: PartHeader,
    pub blocks: Vec<Vec3>,
}

const BLOCK: usize = (TILE_SIZE * TILE_SIZE) as usize;

impl Part {
    /// The part of `film` (the whole image, as the renderer fills it) that `header` names.
    #[must_use]
    pub fn from_film(header: PartHeader, film: &Film) -> Self {
        let all = tiles(film.width, film.height);
        let mut blocks = vec![Vec3::ZERO; header.tiles.len() * BLOCK];
        for (k, &index) in header.tiles.iter().enumerate() {
            let Some(region) = header.window.clip(all[index]) else { continue };
            for y in region.y0..region.y1 {
                let row = k * BLOCK + (y - region.y0) as usize * TILE_SIZE as usize;
                let w = (region.x1 - region.x0) as usize;
                let start = y as usize * film.width as usize + region.x0 as usize;
                blocks[row..row + w].copy_from_slice(&film.pixels[start..start + w]);
            }
        }
        Self { header, blocks }
    }

    /// Copies the held pixels into `film`, pixel (x, y) of the image to (x − `origin.0`,
    /// y − `origin.1`) of the film (which must hold the window there).
    pub fn paste_into(&self, film: &mut Film, origin: (u32, u32)) {
        let identity = &self.header.identity;
        let all = tiles(identity.width, identity.height);
        for (k, &index) in self.header.tiles.iter().enumerate() {
            let Some(region) = self.header.window.clip(all[index]) else { continue };
            let w = (region.x1 - region.x0) as usize;
            for y in region.y0..region.y1 {
                let row = k * BLOCK + (y - region.y0) as usize * TILE_SIZE as usize;
                let start = (y - origin.1) as usize * film.width as usize + (region.x0 - origin.0) as usize;
                film.pixels[start..start + w].copy_from_slice(&self.blocks[row..row + w]);
            }
        }
    }

    /// Writes the part to `path` (atomically: whole or not at all).
    ///
    /// # Errors
    /// An I/O failure, or an EXR encoder failure.
    pub fn write(&self, path: &Path) -> Result<(), WriteError> {
        let bytes = self.encode().map_err(|e| WriteError::Io { path: path.to_path_buf(), message: e.to_string() })?;
        write_atomically(path, &bytes)
    }

    fn encode(&self) -> Result<Vec<u8>, exr::error::Error> {
        use exr::prelude::*;
        let h = &self.header;
        let id = &h.identity;
        let mut attributes = LayerAttributes::named("turboray part");
        let mut put = |name: &str, value: String| {
            attributes.other.insert(Text::from(name), AttributeValue::Text(latin1(&value)));
        };
        put("turboray.version", id.version.clone());
        put("turboray.scene", format!("{:016x}", id.scene_hash));
        put("turboray.files", h.files.clone());
        put("turboray.settings", id.settings.clone());
        put("turboray.settingsHash", format!("{:016x}", id.settings_hash));
        put("turboray.seed", id.seed.to_string());
        put("turboray.size", format!("{}x{}", id.width, id.height));
        put("turboray.window", h.window.to_string());
        put("turboray.part", h.part.to_string());
        put("turboray.tiles", ranges(&h.tiles));
        let rows = (h.tiles.len() * TILE_SIZE as usize).max(1);
        let channels = SpecificChannels::rgb(|position: Vec2<usize>| {
            let p = self.blocks.get(position.y() * TILE_SIZE as usize + position.x()).copied().unwrap_or(Vec3::ZERO);
            (p.x, p.y, p.z)
        });
        let layer = Layer::new((TILE_SIZE as usize, rows), attributes, Encoding::UNCOMPRESSED, channels);
        let mut bytes = std::io::Cursor::new(Vec::new());
        Image::from_layer(layer).write().non_parallel().to_buffered(&mut bytes)?;
        Ok(bytes.into_inner())
    }

    /// Reads a part written by [`Part::write`].
    ///
    /// # Errors
    /// A message naming the file when it cannot be read, is not an EXR, or lacks or garbles
    /// an attribute of the header.
    pub fn read(path: &Path) -> Result<Self, String> {
        use exr::prelude::*;
        let fail = |why: String| format!("{}: {why}", path.display());
        let image = read()
            .no_deep_data()
            .largest_resolution_level()
            .specific_channels()
            .required("R")
            .required("G")
            .required("B")
            .collect_pixels(
                |resolution, _| (resolution.width(), vec![Vec3::ZERO; resolution.width() * resolution.height()]),
                |(width, pixels): &mut (usize, Vec<Vec3>), position, (r, g, b): (f32, f32, f32)| {
                    pixels[position.y() * *width + position.x()] = Vec3::new(r, g, b);
                },
            )
            .first_valid_layer()
            .all_attributes()
            .non_parallel()
            .from_file(path)
            .map_err(|e| fail(format!("cannot read it as an EXR image: {e}")))?;
        let layer = image.layer_data;
        let other = &layer.attributes.other;
        let header = parse_header(other).map_err(|why| fail(format!("not a turboray part: {why}")))?;
        let (width, blocks) = layer.channel_data.pixels;
        if width != TILE_SIZE as usize || blocks.len() < header.tiles.len() * BLOCK {
            return Err(fail(format!("the pixels do not match the header's {} tiles", header.tiles.len())));
        }
        let mut blocks = blocks;
        blocks.truncate(header.tiles.len() * BLOCK);
        Ok(Self { header, blocks })
    }
}

/// The header's attributes, parsed and checked against each other.
fn parse_header(other: &HashMap<exr::meta::attribute::Text, exr::meta::attribute::AttributeValue>) -> Result<PartHeader, String> {
    use exr::meta::attribute::AttributeValue;
    let get = |name: &str| -> Result<String, String> {
        match other.get(&exr::meta::attribute::Text::from(name)) {
            Some(AttributeValue::Text(t)) => Ok(t.to_string()),
            Some(_) => Err(format!("the attribute {name} is not text")),
            None => Err(format!("no attribute {name}")),
        }
    };
    let hex = |name: &str| -> Result<u64, String> {
        let text = get(name)?;
        u64::from_str_radix(&text, 16).map_err(|_| format!("{name} \"{text}\" is not a hexadecimal hash"))
    };
    let size = get("turboray.size")?;
    let (width, height) = size
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse::<u32>().ok()?, h.parse::<u32>().ok()?)))
        .ok_or_else(|| format!("turboray.size \"{size}\" is not W×H"))?;
    let seed = get("turboray.seed")?;
    let identity = RenderIdentity {
        version: get("turboray.version")?,
        scene_hash: hex("turboray.scene")?,
        settings: get("turboray.settings")?,
        settings_hash: hex("turboray.settingsHash")?,
        seed: seed.parse().map_err(|_| format!("turboray.seed \"{seed}\" is not a whole number"))?,
        width,
        height,
    };
    let window = Window::parse(&get("turboray.window")?, width, height).map_err(|e| format!("turboray.window: {e}"))?;
    let part = PartSpec::parse(&get("turboray.part")?).map_err(|e| format!("turboray.part: {e}"))?;
    let tiles = parse_ranges(&get("turboray.tiles")?)?;
    let expected = part_tiles(width, height, window, part);
    if tiles.iter().any(|t| expected.binary_search(t).is_err()) {
        return Err(format!("turboray.tiles lists tiles that are not of part {part} of the window {window}"));
    }
    Ok(PartHeader { identity, files: get("turboray.files")?, window, part, tiles })
}

/// EXR text is Latin-1: other characters become '?'.
fn latin1(text: &str) -> exr::meta::attribute::Text {
    let bytes: Vec<u8> = text.chars().map(|c| u8::try_from(u32::from(c)).unwrap_or(b'?')).collect();
    exr::meta::attribute::Text::from_slice_unchecked(&bytes)
}

/// Increasing indices as ranges: `[0, 1, 2, 5, 7, 8]` → `0-2,5,7-8`.
#[must_use]
pub fn ranges(indices: &[usize]) -> String {
    let mut out = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let mut j = i;
        while j + 1 < indices.len() && indices[j + 1] == indices[j] + 1 {
            j += 1;
        }
        out.push(if i == j { indices[i].to_string() } else { format!("{}-{}", indices[i], indices[j]) });
        i = j + 1;
    }
    out.join(",")
}

/// The inverse of [`ranges`]; the indices must increase.
fn parse_ranges(text: &str) -> Result<Vec<usize>, String> {
    let mut out: Vec<usize> = Vec::new();
    for piece in text.split(',').filter(|p| !p.is_empty()) {
        let bad = || format!("turboray.tiles: \"{piece}\" is not an index or a range A-B");
        let (a, b) = piece.split_once('-').unwrap_or((piece, piece));
        let (a, b): (usize, usize) = (a.parse().map_err(|_| bad())?, b.parse().map_err(|_| bad())?);
        if a > b || out.last().is_some_and(|&last| last >= a) {
            return Err("turboray.tiles: the indices do not increase".into());
        }
        out.extend(a..=b);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_deal_every_tile_of_the_window_once_and_evenly() {
        let window = Window { x0: 10, y0: 5, x1: 300, y1: 200 };
        let all = window_tiles(320, 240, window);
        assert_eq!(all.len(), 10 * 7);
        let row = |t: usize| tiles(320, 240)[t].y0;
        for count in [1, 2, 3, 7, 10, 64, 100] {
            let mut union = Vec::new();
            for index in 0..count {
                let mine = part_tiles(320, 240, window, PartSpec { index, count });
                for y0 in (0..224).step_by(32) {
                    let in_row = mine.iter().filter(|&&t| row(t) == y0).count();
                    assert!(
                        in_row == 10 / count as usize || in_row == 10usize.div_ceil(count as usize),
                        "{count} parts: {in_row} in a row"
                    );
                }
                union.extend(mine);
            }
            union.sort_unstable();
            assert_eq!(union, all, "{count} parts cover the window exactly once");
        }
        // Ten tiles a row, five parts: plain round robin would give part 0 the same two
        // columns in every row; the shifted rows do not.
        let columns: std::collections::BTreeSet<u32> =
            part_tiles(320, 240, window, PartSpec { index: 0, count: 5 }).iter().map(|&t| tiles(320, 240)[t].x0).collect();
        assert!(columns.len() > 2, "{columns:?}");
    }

    #[test]
    fn part_and_crop_values_are_checked_with_messages() {
        assert_eq!(PartSpec::parse("3/8"), Ok(PartSpec { index: 3, count: 8 }));
        assert!(PartSpec::parse("8/8").unwrap_err().contains("I must be below N"));
        assert!(PartSpec::parse("1/0").unwrap_err().contains("N must be at least 1"));
        assert!(PartSpec::parse("x").unwrap_err().starts_with("--part x: no '/'"));
        assert_eq!(Window::parse("1,2,30,40", 64, 48), Ok(Window { x0: 1, y0: 2, x1: 30, y1: 40 }));
        assert!(Window::parse("1,2,30", 64, 48).unwrap_err().contains("3 numbers instead of 4"));
        assert!(Window::parse("5,2,5,40", 64, 48).unwrap_err().contains("the window is empty"));
        assert!(Window::parse("0,0,65,48", 64, 48).unwrap_err().contains("outside the image"));
        assert!(Window::parse("0,-1,6,8", 64, 48).unwrap_err().contains("\"-1\" is not a whole number"));
    }

    #[test]
    fn ranges_round_trip() {
        let indices = [0, 1, 2, 5, 7, 8, 20];
        assert_eq!(ranges(&indices), "0-2,5,7-8,20");
        assert_eq!(parse_ranges(&ranges(&indices)).unwrap(), indices);
        assert_eq!(parse_ranges("").unwrap(), Vec::<usize>::new());
        assert!(parse_ranges("3,2").is_err());
    }
}
