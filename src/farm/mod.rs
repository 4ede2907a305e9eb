//! Splitting a render over processes and machines, and putting it back together.
//!
//! Every pixel is a pure function of (scene, settings, seed, pixel), so any set of tiles can
//! be rendered anywhere and merged into exactly the image one process makes. A *part*
//! ([`part`]) is a float EXR holding some tiles of one render and a header that names the
//! render ([`identity`]: the scene file's and every loaded file's bytes, the effective
//! settings, the seed, the size, the version) and which tiles it holds: part I of N of a
//! window (a crop; the whole image by default), or the finished tiles of an interrupted
//! render. [`merge`] checks that a set of parts is one render, complete and without overlap,
//! and assembles the image. [`frames`] turns a frame number into the shutter's opening time
//! and output names with a `%04d` pattern into file names.

pub mod frames;
pub mod identity;
pub mod merge;
pub mod part;
