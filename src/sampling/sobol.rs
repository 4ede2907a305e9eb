//! Sobol's sequence in five dimensions: the generator matrices of the 5-D sampler's points
//! (pixel offset, lens point, time) without a lens, and of `sampler="sobol"`.
//!
//! Direction numbers: dimension 0 is the van der Corput sequence, dimensions 1–4 are Joe and
//! Kuo's first four (`new-joe-kuo-6.21201`: (s, a, m) = (1, 0, 1), (2, 1, 1 3), (3, 1, 1 3 1),
//! (3, 2, 1 1 1)). Dimensions 0–1 are a (0, 2)-sequence; all five, a (5, 5)-sequence (the first
//! four, a (3, 4)-sequence). [`super::digital_net`] scrambles them.

use super::digital_net::{byte_tables, Generator};

/// The dimensions of the sequence.
pub const DIMENSIONS: usize = 5;

/// Joe and Kuo's (degree s, coefficients a, initial m_1..m_s) for dimensions 1–4.
const PRIMITIVES: [(u32, u32, [u32; 3]); DIMENSIONS - 1] = [(1, 0, [1, 0, 0]), (2, 1, [1, 3, 0]), (3, 1, [1, 3, 1]), (3, 2, [1, 1, 1])];

/// The 32 direction numbers of every dimension, as 32-bit fractions (most significant bit
/// first).
pub(super) const DIRECTIONS: [[u32; 32]; DIMENSIONS] = directions();

const fn directions() -> [[u32; 32]; DIMENSIONS] {
    let mut v = [[0u32; 32]; DIMENSIONS];
    let mut k = 0;
    while k < 32 {
        v[0][k] = 1 << (31 - k);
        k += 1;
    }
    let mut d = 1;
    while d < DIMENSIONS {
        let (s, a, m) = PRIMITIVES[d - 1];
        let s = s as usize;
        let mut i = 0;
        while i < 32 {
            v[d][i] = if i < s {
                m[i] << (31 - i)
            } else {
                let mut x = v[d][i - s] ^ (v[d][i - s] >> s);
                let mut j = 1;
                while j < s {
                    if (a >> (s - 1 - j)) & 1 == 1 {
                        x ^= v[d][i - j];
                    }
                    j += 1;
                }
                x
            };
            i += 1;
        }
        d += 1;
    }
    v
}

/// Each dimension's generator matrix as XOR tables of the index's bytes
/// ([`byte_tables`]).
pub(super) static BYTE_TABLES: [[[u32; 256]; 4]; DIMENSIONS] = byte_tables(&DIRECTIONS);

/// Coordinate `dimension` of point `index` of the (unscrambled) sequence, a 32-bit fraction
/// ([`Generator::bits`]).
///
/// # Panics
/// If `dimension >= DIMENSIONS`.
#[must_use]
#[inline]
pub fn sobol_bits(index: u32, dimension: usize) -> u32 {
    Generator::Sobol.bits(index, dimension)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first points of Sobol's sequence in these dimensions, in binary (not Gray-code)
    /// order: Joe and Kuo's generator lists (0.5, …), (0.75, 0.25, 0.25), (0.25, 0.75, 0.75),
    /// (0.375, 0.375, 0.625) for indices 1, 3, 2, 6.
    #[test]
    fn the_unscrambled_points_are_sobols() {
        let point = |i: u32| (0..DIMENSIONS).map(|d| f64::from(sobol_bits(i, d)) / 4_294_967_296.0).collect::<Vec<_>>();
        assert_eq!(point(0), vec![0.0; 5]);
        assert_eq!(point(1), vec![0.5; 5]);
        assert_eq!(point(2), vec![0.25, 0.75, 0.75, 0.75, 0.25]);
        assert_eq!(point(3), vec![0.75, 0.25, 0.25, 0.25, 0.75]);
        assert_eq!(point(4), vec![0.125, 0.625, 0.375, 0.125, 0.125]);
        assert_eq!(point(6)[..3], [0.375, 0.375, 0.625]);
    }
}
