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

/// Coordinate `dimension` of point `index` of the (unscrambled) sequence, a 32-bit fraction.
#[must_use]
#[inline]
pub fn sobol_bits(mut index: u32, dimension: usize) -> u32 {
    let directions = &DIRECTIONS[dimension];
    let mut bits = 0;
    let mut k = 0;
    while index != 0 {
        if index & 1 != 0 {
            bits ^= directions[k];
        }
        index >>= 1;
        k += 1;
    }
    bits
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
        let shuffled = nested_uniform_scramble(index, self.shuffle);
        let mut out = [0.0; DIMENSIONS];
        for (d, value) in out.iter_mut().enumerate() {
            *value = unit_fraction(nested_uniform_scramble(sobol_bits(shuffled, d), self.scrambles[d]));
        }
        out
    }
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
