//! Sobol's sequence in five dimensions, Owen-scrambled: the 5-D sampler's points (pixel
//! offset, lens point, time) stratified jointly, not only pair by pair.
//!
//! Direction numbers: dimension 0 is the van der Corput sequence, dimensions 1–4 are Joe and
//! Kuo's first four (`new-joe-kuo-6.21201`: (s, a, m) = (1, 0, 1), (2, 1, 1 3), (3, 1, 1 3 1),
//! (3, 2, 1 1 1)). The index is shuffled by nested uniform scrambling (so every aligned block of
//! 2^m indices is still one block of the sequence), and each dimension scrambled on its own,
//! which keeps the net's stratification (Owen 1995; the hash of Burley 2020).

use super::warp::{nested_uniform_scramble, unit_fraction};

/// The dimensions of [`Sobol5`].
pub const DIMENSIONS: usize = 5;

/// Joe and Kuo's (degree s, coefficients a, initial m_1..m_s) for dimensions 1–4.
const PRIMITIVES: [(u32, u32, [u32; 3]); DIMENSIONS - 1] = [(1, 0, [1, 0, 0]), (2, 1, [1, 3, 0]), (3, 1, [1, 3, 1]), (3, 2, [1, 1, 1])];

/// The 32 direction numbers of every dimension, as 32-bit fractions (most significant bit
/// first).
const DIRECTIONS: [[u32; 32]; DIMENSIONS] = directions();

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

/// Each dimension's generator matrix as XOR tables of the index's four bytes: entry
/// `[d][k][b]` is the XOR of the direction numbers `8k .. 8k + 8` of dimension `d` selected
/// by the bits of byte value `b`.
static BYTE_TABLES: [[[u32; 256]; 4]; DIMENSIONS] = byte_tables();

const fn byte_tables() -> [[[u32; 256]; 4]; DIMENSIONS] {
    let mut tables = [[[0u32; 256]; 4]; DIMENSIONS];
    let mut d = 0;
    while d < DIMENSIONS {
        let mut k = 0;
        while k < 4 {
            let mut b = 0;
            while b < 256 {
                let mut bits = 0;
                let mut j = 0;
                while j < 8 {
                    if (b >> j) & 1 == 1 {
                        bits ^= DIRECTIONS[d][8 * k + j];
                    }
                    j += 1;
                }
                tables[d][k][b] = bits;
                b += 1;
            }
            k += 1;
        }
        d += 1;
    }
    tables
}

/// Coordinate `dimension` of point `index` of the (unscrambled) sequence, a 32-bit fraction:
/// the generator matrix times the index's bits, by four table lookups (no branch on the
/// index's bits, which a shuffled index makes unpredictable).
///
/// # Panics
/// If `dimension >= DIMENSIONS`.
#[must_use]
#[inline]
pub fn sobol_bits(index: u32, dimension: usize) -> u32 {
    let tables = &BYTE_TABLES[dimension];
    let [b0, b1, b2, b3] = index.to_le_bytes();
    tables[0][usize::from(b0)] ^ tables[1][usize::from(b1)] ^ tables[2][usize::from(b2)] ^ tables[3][usize::from(b3)]
}

/// Seeds of one Owen-scrambled 5-D Sobol sequence: the index shuffle and each dimension's
/// scramble.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sobol5 {
    pub shuffle: u32,
    pub scrambles: [u32; DIMENSIONS],
}

impl Sobol5 {
    /// Point `index` in [0, 1)^5. Every aligned block of 2^m consecutive indices holds the
    /// points of one block of the sequence: one point in each interval of length 2^−m of every
    /// coordinate, and the 2-D projections of dimensions (0, 1) are (0, m, 2)-nets.
    #[must_use]
    #[inline]
    pub fn point(&self, index: u32) -> [f32; DIMENSIONS] {
        self.leading_coordinates(index, DIMENSIONS)
    }

    /// The first `count` coordinates of [`Self::point`] (the same values), the others 0: a
    /// caller that uses only the leading dimensions does not pay for the rest.
    #[must_use]
    #[inline]
    pub fn leading_coordinates(&self, index: u32, count: usize) -> [f32; DIMENSIONS] {
        let shuffled = nested_uniform_scramble(index, self.shuffle);
        let mut out = [0.0; DIMENSIONS];
        for (d, value) in out.iter_mut().enumerate().take(count) {
            *value = unit_fraction(nested_uniform_scramble(sobol_bits(shuffled, d), self.scrambles[d]));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generator matrix times the index, column by column: what the byte tables must
    /// equal.
    fn sobol_bits_by_columns(mut index: u32, dimension: usize) -> u32 {
        let mut bits = 0;
        let mut k = 0;
        while index != 0 {
            if index & 1 != 0 {
                bits ^= DIRECTIONS[dimension][k];
            }
            index >>= 1;
            k += 1;
        }
        bits
    }

    #[test]
    fn the_byte_tables_multiply_by_the_generator_matrix() {
        let mut index = 0x9e37_79b9u32;
        for i in 0..20_000u32 {
            // Small indices, every single bit, and a pseudo-random walk over all 32 bits.
            index = index.wrapping_mul(0x2c1b_3c6d).wrapping_add(0x297a_2d39);
            for candidate in [i, 1 << (i % 32), index, u32::MAX - i] {
                for d in 0..DIMENSIONS {
                    assert_eq!(sobol_bits(candidate, d), sobol_bits_by_columns(candidate, d), "index {candidate:#x}, dimension {d}");
                }
            }
        }
    }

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

    #[test]
    fn leading_coordinates_are_the_points_first_coordinates() {
        let sequence = Sobol5 { shuffle: 0x9e37_79b9, scrambles: [7, 77, 777, 7777, 77777] };
        for index in (0..5000u32).chain([u32::MAX - 1, u32::MAX]) {
            let point = sequence.point(index);
            for count in 0..=DIMENSIONS {
                let leading = sequence.leading_coordinates(index, count);
                assert_eq!(leading[..count], point[..count], "index {index}, count {count}");
                assert!(leading[count..].iter().all(|&c| c == 0.0), "index {index}, count {count}");
            }
        }
    }

    /// Every block of 2^m points stratifies each coordinate into 2^m intervals, and every pair
    /// of coordinates into the 2^a × 2^b elementary boxes that the net guarantees for the pair
    /// (0, 1) (all shapes), before and after scrambling.
    #[test]
    fn blocks_are_stratified_in_every_dimension() {
        let sequence = Sobol5 { shuffle: 0x1234_5678, scrambles: [1, 22, 333, 4444, 55555] };
        for m in [4u32, 6, 8] {
            let n = 1u32 << m;
            for block in 0..3 {
                let points: Vec<[f32; DIMENSIONS]> = (block * n..(block + 1) * n).map(|i| sequence.point(i)).collect();
                for d in 0..DIMENSIONS {
                    let mut cells = vec![0; n as usize];
                    for p in &points {
                        cells[(p[d] * n as f32) as usize] += 1;
                    }
                    assert!(cells.iter().all(|&c| c == 1), "m {m}, block {block}, dimension {d}");
                }
                for a in 0..=m {
                    let (nx, ny) = (1u32 << a, 1u32 << (m - a));
                    let mut cells = vec![0; n as usize];
                    for p in &points {
                        cells[((p[0] * nx as f32) as u32 * ny + (p[1] * ny as f32) as u32) as usize] += 1;
                    }
                    assert!(cells.iter().all(|&c| c == 1), "m {m}, block {block}, {nx} × {ny}");
                }
            }
        }
    }
}
