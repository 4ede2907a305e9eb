//! Which dimension of which [`SampleKey`](super::SampleKey) feeds which random decision: the
//! one statement of the layout. Every random number of a render is `get(d)` or `bits(d)` of
//! one of the keys below; within one key no two decisions share a dimension, so they are
//! independent. Changing a number here changes every image.
//!
//! **Primary sample `i` of pixel (x, y)**, `SampleKey::new(seed, x, y, i)`:
//!
//! | dimensions | decision |
//! |---|---|
//! | [`PIXEL_JITTER`], + 1 | the point inside the pixel's antialiasing cell (nested, with jitter) or 5-D stratum |
//! | [`LENS`], + 1 | the lens point inside its stratum (depth of field) |
//! | [`TIME`] | the time inside its stratum (5-D motion blur) |
//! | [`SHUTTER_REJECTION`] + k, k = 0, 1, … | the k-th number the shutter's rejection sampler draws (nested motion blur) |
//!
//! **The pixel's own key**, `SampleKey::new(seed, x, y, PIXEL_KEY_SAMPLE)`, for what is
//! drawn once per pixel (`bits`):
//!
//! | dimensions | decision |
//! |---|---|
//! | [`LENS_PERMUTATION`] | the permutation pairing lens strata with pixel strata (uniform 5-D) |
//! | [`TIME_PERMUTATION`] | the permutation pairing time strata with pixel strata (uniform 5-D) |
//! | [`SOBOL_PIXEL`], + 1, + 2 | shuffle, x and y scrambles of the pixel-offset (0, 2)-sequence (adaptive 5-D) |
//! | [`SOBOL_LENS`], + 1, + 2 | the same for the lens points |
//! | [`SOBOL_TIME`], + 1, + 2 | the same for the times (first coordinate) |
//! | [`SOBOL_5D`], + 1 … + 5 | shuffle and the five scrambles of the 5-D digital sequence (uniform 5-D, samplers `net` and `sobol`) |
//! | [`PMJ02_PIXEL`], + 1, + 2, + 3 | set, x and y digital shifts and order of the pixel-offset pmj02 sequence (uniform 5-D, `pmj02`) |
//! | [`PMJ02_LENS`], + 1, + 2, + 3 | the same for the lens points |
//! | [`PMJ02_TIME`], + 1, + 2, + 3 | the same for the times (first coordinate) |
//!
//! **Below a primary sample**, `key.child(stream, index)` of the sample's key:
//!
//! | stream, index | key of |
//! |---|---|
//! | [`STREAM_PRIMARY`], 0 | the primary ray: the key the integrator gets, parent of all below |
//! | [`STREAM_SHADOW`] + j, i | shadow ray i toward light j |
//! | [`STREAM_REFLECTION`] + depth, i | ray i of the reflection bundle of a hit at `depth` |
//! | [`STREAM_REFRACTION`] + depth, i | ray i of the refraction bundle of a hit at `depth` |
//!
//! and in the key of one ray of a shadow, reflection or refraction bundle: [`BUNDLE_POINT`], + 1
//! the point inside its stratum; a reflected or refracted direction redrawn because it points
//! below the surface takes, for redraw r = 1, 2, …, the dimensions [`BUNDLE_REDRAW`] + 2(r − 1)
//! and + 1.

/// Dimensions 0 and 1 of a primary sample: its point inside the pixel's cell or stratum.
pub const PIXEL_JITTER: u32 = 0;
/// Dimensions 2 and 3 of a primary sample: its point inside its lens stratum.
pub const LENS: u32 = 2;
/// Dimension 4 of a primary sample: its time inside its time stratum (5-D).
pub const TIME: u32 = 4;
/// Dimensions 8, 9, … of a primary sample: the draws of the shutter's rejection sampler.
pub const SHUTTER_REJECTION: u32 = 8;

/// The sample index of a pixel's own key, above the index of every primary sample (those are
/// numbered from 0 and far fewer than 2^32).
pub const PIXEL_KEY_SAMPLE: u32 = u32::MAX;
/// Bits 0 of the pixel's key: the lens strata's permutation.
pub const LENS_PERMUTATION: u32 = 0;
/// Bits 1 of the pixel's key: the time strata's permutation.
pub const TIME_PERMUTATION: u32 = 1;
/// Bits 2, 3, 4 of the pixel's key: the pixel-offset (0, 2)-sequence.
pub const SOBOL_PIXEL: u32 = 2;
/// Bits 5, 6, 7 of the pixel's key: the lens (0, 2)-sequence.
pub const SOBOL_LENS: u32 = 5;
/// Bits 8, 9, 10 of the pixel's key: the time (0, 2)-sequence.
pub const SOBOL_TIME: u32 = 8;
/// Pixel-key dimensions 11–16: the shuffle and the five scrambles of the uniform 5-D pixel's
/// Owen-scrambled Sobol sequence.
pub const SOBOL_5D: u32 = 11;
/// Bits 17–20 of the pixel's key: the set, the two digital shifts and the index shuffle of the
/// pixel-offset pmj02 sequence ([`super::pmj02::ShuffledPmj02`]).
pub const PMJ02_PIXEL: u32 = 17;
/// Bits 21–24 of the pixel's key: the lens pmj02 sequence.
pub const PMJ02_LENS: u32 = 21;
/// Bits 25–28 of the pixel's key: the time pmj02 sequence.
pub const PMJ02_TIME: u32 = 25;

/// The child stream of a primary sample's key that the primary ray's key is.
pub const STREAM_PRIMARY: u32 = 0;
/// The child streams of shadow rays: one per light, `STREAM_SHADOW + light index`.
pub const STREAM_SHADOW: u32 = 1 << 20;
/// The child streams of reflection bundles: one per depth, `STREAM_REFLECTION + depth`.
pub const STREAM_REFLECTION: u32 = 2 << 20;
/// The child streams of refraction bundles: one per depth, `STREAM_REFRACTION + depth`.
pub const STREAM_REFRACTION: u32 = 3 << 20;

/// Dimensions 0 and 1 of a bundle ray's key: its point inside its stratum.
pub const BUNDLE_POINT: u32 = 0;
/// Dimensions 2, 3, … of a bundle ray's key: redraw r ≥ 1 takes `BUNDLE_REDRAW + 2(r − 1)`
/// and the next one.
pub const BUNDLE_REDRAW: u32 = 2;

#[cfg(test)]
mod tests {
    use super::*;

    /// No two decisions of one key share a dimension (ranges as half-open intervals; the
    /// open-ended ones run to the end).
    #[test]
    fn the_decisions_of_one_key_are_disjoint() {
        let disjoint = |ranges: &[(u32, u32)]| {
            for (i, a) in ranges.iter().enumerate() {
                for b in &ranges[i + 1..] {
                    assert!(a.1 <= b.0 || b.1 <= a.0, "{a:?} and {b:?} overlap");
                }
            }
        };
        disjoint(&[(PIXEL_JITTER, PIXEL_JITTER + 2), (LENS, LENS + 2), (TIME, TIME + 1), (SHUTTER_REJECTION, u32::MAX)]);
        disjoint(&[
            (LENS_PERMUTATION, LENS_PERMUTATION + 1),
            (TIME_PERMUTATION, TIME_PERMUTATION + 1),
            (SOBOL_PIXEL, SOBOL_PIXEL + 3),
            (SOBOL_LENS, SOBOL_LENS + 3),
            (SOBOL_TIME, SOBOL_TIME + 3),
            (SOBOL_5D, SOBOL_5D + 6),
            (PMJ02_PIXEL, PMJ02_PIXEL + 4),
            (PMJ02_LENS, PMJ02_LENS + 4),
            (PMJ02_TIME, PMJ02_TIME + 4),
        ]);
        // Streams: one per light or depth below the next stream.
        disjoint(&[
            (STREAM_PRIMARY, STREAM_PRIMARY + 1),
            (STREAM_SHADOW, STREAM_REFLECTION),
            (STREAM_REFLECTION, STREAM_REFRACTION),
            (STREAM_REFRACTION, STREAM_REFRACTION + (1 << 20)),
        ]);
        disjoint(&[(BUNDLE_POINT, BUNDLE_POINT + 2), (BUNDLE_REDRAW, u32::MAX)]);
    }
}
