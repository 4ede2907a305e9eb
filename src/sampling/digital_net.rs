//! Owen-scrambled digital sequences in up to five dimensions: the points of the uniform 5-D
//! pixel (pixel offset, lens point, time) stratified jointly, not only pair by pair.
//!
//! A digital sequence in base 2 is given by one generator matrix per dimension: coordinate `d`
//! of point `i` is matrix `d` times the bits of `i` over GF(2). Two generators are used
//! ([`Generator`]): Sobol's (offsets a (0, 2)-sequence, the first four dimensions together
//! only a (3, 4)-sequence) and Niederreiter and Xing's ((1, 4) and (2, 5)-sequences). The
//! index is shuffled by nested uniform scrambling (so every aligned block of 2^m indices is
//! still one block of the sequence), and each dimension scrambled on its own, which keeps the
//! nets' stratification (Owen 1995; the hash of Burley 2020).

use super::niederreiter_xing;
use super::sobol;
use super::warp::{nested_uniform_scramble, unit_fraction};

/// The most dimensions of a [`ScrambledNet`] point.
pub const DIMENSIONS: usize = 5;

/// Each dimension's generator matrix (32 direction numbers, 32-bit fractions, most
/// significant bit first) as XOR tables of the index's four bytes: entry `[d][k][b]` is the
/// XOR of the direction numbers `8k .. 8k + 8` of dimension `d` selected by the bits of byte
/// value `b`. Four lookups then multiply the matrix by an index, with no branch on its bits
/// (which a shuffled index makes unpredictable).
#[must_use]
pub const fn byte_tables<const D: usize>(directions: &[[u32; 32]; D]) -> [[[u32; 256]; 4]; D] {
    let mut tables = [[[0u32; 256]; 4]; D];
    let mut d = 0;
    while d < D {
        let mut k = 0;
        while k < 4 {
            let mut b = 0;
            while b < 256 {
                let mut bits = 0;
                let mut j = 0;
                while j < 8 {
                    if (b >> j) & 1 == 1 {
                        bits ^= directions[d][8 * k + j];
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

static NIEDERREITER_XING_4: [[[u32; 256]; 4]; 4] = byte_tables(&niederreiter_xing::DIRECTIONS_4);
static NIEDERREITER_XING_5: [[[u32; 256]; 4]; 5] = byte_tables(&niederreiter_xing::DIRECTIONS_5);

/// Which digital sequence a [`ScrambledNet`] takes its points from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Generator {
    /// Sobol's sequence ([`sobol`]): dimensions 0–1 (the offsets) a (0, 2)-sequence, the best
    /// possible pair; the five together only a (5, 5)-sequence.
    Sobol,
    /// Niederreiter and Xing's 4-D (1, 4)-sequence: offsets and lens point one net of t = 1
    /// (every pair t ≤ 1), where Sobol's have t = 3.
    NiederreiterXing4,
    /// Niederreiter and Xing's 5-D (2, 5)-sequence.
    NiederreiterXing5,
}

/// The fewest samples a pixel takes from Niederreiter and Xing's sequences
/// ([`Generator::for_effects`]).
pub const NIEDERREITER_XING_MIN_SAMPLES: u32 = 64;

impl Generator {
    /// The generator of the 5-D pixel's default sampler for `samples` points in a scene that
    /// uses a lens (`lens`) and motion blur (`time`): the sequence of least t in the dimensions
    /// the scene uses, Niederreiter and Xing's 4-D or 5-D one, from
    /// [`NIEDERREITER_XING_MIN_SAMPLES`] points on. Without a lens, and with fewer points,
    /// Sobol's: its offsets alone are a (0, 2)-sequence, where Niederreiter and Xing's pairs
    /// have t = 1 and some of their single coordinates are not stratified in the first 2 or 4
    /// points, which outweighs the joint net's gain at a few samples (docs: README, "5D
    /// sampling at equal error").
    #[must_use]
    pub fn for_effects(lens: bool, time: bool, samples: u32) -> Self {
        match (lens && samples >= NIEDERREITER_XING_MIN_SAMPLES, time) {
            (false, _) => Self::Sobol,
            (true, false) => Self::NiederreiterXing4,
            (true, true) => Self::NiederreiterXing5,
        }
    }

    /// The number of dimensions of the sequence.
    #[must_use]
    pub fn dimensions(self) -> usize {
        self.tables().len()
    }

    fn tables(self) -> &'static [[[u32; 256]; 4]] {
        match self {
            Self::Sobol => &sobol::BYTE_TABLES,
            Self::NiederreiterXing4 => &NIEDERREITER_XING_4,
            Self::NiederreiterXing5 => &NIEDERREITER_XING_5,
        }
    }

    /// Coordinate `dimension` of point `index` of the (unscrambled) sequence, a 32-bit
    /// fraction.
    ///
    /// # Panics
    /// If `dimension >= self.dimensions()`.
    #[must_use]
    #[inline]
    pub fn bits(self, index: u32, dimension: usize) -> u32 {
        multiply(&self.tables()[dimension], index)
    }
}

/// One generator matrix, as [`byte_tables`], times the bits of `index`: four lookups.
#[must_use]
#[inline]
fn multiply(tables: &[[u32; 256]; 4], index: u32) -> u32 {
    let [b0, b1, b2, b3] = index.to_le_bytes();
    tables[0][usize::from(b0)] ^ tables[1][usize::from(b1)] ^ tables[2][usize::from(b2)] ^ tables[3][usize::from(b3)]
}

/// One Owen-scrambled digital sequence: the generator, the index shuffle and each dimension's
/// scramble.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ScrambledNet {
    pub generator: Generator,
    pub shuffle: u32,
    pub scrambles: [u32; DIMENSIONS],
}

impl ScrambledNet {
    /// The first `count` coordinates of point `index` in [0, 1)^count, the others 0: a caller
    /// that uses only the leading dimensions does not pay for the rest. Every aligned block of
    /// 2^m consecutive indices holds the points of one block of the sequence: a (t, m, s)-net
    /// of the generator's t.
    ///
    /// # Panics
    /// If `count` exceeds the generator's dimensions.
    #[must_use]
    #[inline]
    pub fn leading_coordinates(&self, index: u32, count: usize) -> [f32; DIMENSIONS] {
        let shuffled = nested_uniform_scramble(index, self.shuffle);
        let tables = &self.generator.tables()[..count];
        let mut out = [0.0; DIMENSIONS];
        for ((value, table), &scramble) in out.iter_mut().zip(tables).zip(&self.scrambles) {
            *value = unit_fraction(nested_uniform_scramble(multiply(table, shuffled), scramble));
        }
        out
    }

    /// [`Self::leading_coordinates`] of the `N` points `first .. first + N`, coordinate `d` of
    /// point `first + i` in `[d][i]` (the others 0): the same values, computed lane by lane in
    /// one loop per dimension, compiled for AVX2 as well (its byte shuffles reverse the bits
    /// of eight lanes at once, which the baseline instruction set does with many) and chosen at
    /// run time.
    ///
    /// # Panics
    /// If `count` exceeds the generator's dimensions.
    #[must_use]
    #[inline]
    pub fn leading_coordinates_of<const N: usize>(&self, first: u32, count: usize) -> [[f32; N]; DIMENSIONS] {
        let mut out = [[0.0; N]; DIMENSIONS];
        coordinate_lanes(self, first, &mut out[..count]);
        out
    }
}

/// [`ScrambledNet::leading_coordinates_of`] into `out`, one row per leading dimension.
#[multiversion::multiversion(targets("x86_64+avx2"))]
fn coordinate_lanes<const N: usize>(sequence: &ScrambledNet, first: u32, out: &mut [[f32; N]]) {
    let mut shuffled = [0u32; N];
    for (lane, shuffled) in shuffled.iter_mut().enumerate() {
        *shuffled = nested_uniform_scramble(first.wrapping_add(lane as u32), sequence.shuffle);
    }
    let tables = &sequence.generator.tables()[..out.len()];
    for ((row, table), &scramble) in out.iter_mut().zip(tables).zip(&sequence.scrambles) {
        for (value, &index) in row.iter_mut().zip(&shuffled) {
            *value = unit_fraction(nested_uniform_scramble(multiply(table, index), scramble));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GENERATORS: [Generator; 3] = [Generator::Sobol, Generator::NiederreiterXing4, Generator::NiederreiterXing5];

    fn directions(generator: Generator) -> Vec<[u32; 32]> {
        match generator {
            Generator::Sobol => sobol::DIRECTIONS.to_vec(),
            Generator::NiederreiterXing4 => niederreiter_xing::DIRECTIONS_4.to_vec(),
            Generator::NiederreiterXing5 => niederreiter_xing::DIRECTIONS_5.to_vec(),
        }
    }

    #[test]
    fn the_byte_tables_multiply_by_the_generator_matrices() {
        let mut index = 0x9e37_79b9u32;
        for generator in GENERATORS {
            let directions = directions(generator);
            for i in 0..20_000u32 {
                // Small indices, every single bit, and a pseudo-random walk over all 32 bits.
                index = index.wrapping_mul(0x2c1b_3c6d).wrapping_add(0x297a_2d39);
                for candidate in [i, 1 << (i % 32), index, u32::MAX - i] {
                    for (d, column) in directions.iter().enumerate() {
                        let by_columns = (0..32).filter(|k| candidate >> k & 1 == 1).fold(0, |bits, k| bits ^ column[k]);
                        assert_eq!(generator.bits(candidate, d), by_columns, "{generator:?}, index {candidate:#x}, dimension {d}");
                    }
                }
            }
        }
    }

    /// The chunked coordinates (in the version the processor runs, AVX2 where it has it) are
    /// the one-point ones bit for bit: every generator, every leading count, chunks at 0, in
    /// the middle and at the end of the index range (wrapping).
    #[test]
    fn chunks_of_points_are_the_points_one_by_one() {
        for generator in GENERATORS {
            for (seed, first) in [(1u32, 0u32), (2, 8), (3, 1_000_003), (4, u32::MAX - 3)] {
                let net = ScrambledNet {
                    generator,
                    shuffle: seed.wrapping_mul(0x9e37_79b9),
                    scrambles: std::array::from_fn(|d| seed ^ (d as u32).wrapping_mul(0x85eb_ca6b)),
                };
                for count in 1..=generator.dimensions() {
                    let chunk = net.leading_coordinates_of::<8>(first, count);
                    for lane in 0..8u32 {
                        let one = net.leading_coordinates(first.wrapping_add(lane), count);
                        for d in 0..DIMENSIONS {
                            assert_eq!(
                                chunk[d][lane as usize].to_bits(),
                                one[d].to_bits(),
                                "{generator:?}, point {first} + {lane}, dimension {d} of {count}"
                            );
                        }
                    }
                }
            }
        }
    }

    /// Whether the rows (each a bit mask over the first `m` columns) are linearly independent
    /// over GF(2).
    fn independent(rows: &[u32]) -> bool {
        let mut basis = [0u32; 32];
        for &row in rows {
            let mut r = row;
            while r != 0 {
                let pivot = 31 - r.leading_zeros() as usize;
                if basis[pivot] == 0 {
                    basis[pivot] = r;
                    break;
                }
                r ^= basis[pivot];
            }
            if r == 0 {
                return false;
            }
        }
        true
    }

    /// Every way of writing `k` as an ordered sum of `parts` non-negative parts.
    fn compositions(k: usize, parts: usize) -> Vec<Vec<usize>> {
        if parts == 1 {
            return vec![vec![k]];
        }
        (0..=k)
            .flat_map(|first| {
                compositions(k - first, parts - 1).into_iter().map(move |mut rest| {
                    rest.insert(0, first);
                    rest
                })
            })
            .collect()
    }

    /// The t of the first 2^m points of the sequence in `dimensions`: m minus the largest k
    /// such that, for every d_1 + … + d_s = k, the first d_j rows of the matrices (restricted
    /// to the first m columns) are independent, so every elementary box of those side lengths
    /// 2^−d_j holds the same number of points.
    fn t_value(generator: Generator, dimensions: &[usize], m: usize) -> usize {
        let directions = directions(generator);
        let row = |d: usize, r: usize| (0..m).filter(|&j| directions[d][j] >> (31 - r) & 1 == 1).fold(0u32, |mask, j| mask | 1 << j);
        let strength = (1..=m)
            .take_while(|&k| {
                compositions(k, dimensions.len()).iter().all(|parts| {
                    let rows: Vec<u32> = parts.iter().zip(dimensions).flat_map(|(&count, &d)| (0..count).map(move |r| row(d, r))).collect();
                    independent(&rows)
                })
            })
            .last()
            .unwrap_or(0);
        m - strength
    }

    /// The t-values that choose the generator: Niederreiter and Xing's sequences are (1, 4) and
    /// (2, 5); Sobol's offsets are (0, 2), its first four dimensions only (3, 4).
    #[test]
    fn the_sequences_have_their_t_values() {
        for m in 1..=14 {
            assert!(t_value(Generator::NiederreiterXing4, &[0, 1, 2, 3], m) <= 1, "m {m}");
            assert!(t_value(Generator::NiederreiterXing5, &[0, 1, 2, 3, 4], m) <= 2, "m {m}");
            assert_eq!(t_value(Generator::Sobol, &[0, 1], m), 0, "m {m}");
            assert!(t_value(Generator::Sobol, &[0, 1, 2, 3], m) <= 3, "m {m}");
        }
        // Where Sobol's 4-D net is worse than Niederreiter and Xing's: t = 3 at 128, 256 and
        // 2,048 points.
        let sobol_4d: Vec<usize> = (1..=12).map(|m| t_value(Generator::Sobol, &[0, 1, 2, 3], m)).collect();
        assert_eq!(sobol_4d, [0, 1, 2, 2, 2, 2, 2, 3, 3, 2, 2, 3]);
    }

    #[test]
    fn leading_coordinates_are_the_points_first_coordinates() {
        for generator in GENERATORS {
            let net = ScrambledNet { generator, shuffle: 0x9e37_79b9, scrambles: [7, 77, 777, 7777, 77777] };
            let dimensions = generator.dimensions();
            for index in (0..3000u32).chain([u32::MAX - 1, u32::MAX]) {
                let point = net.leading_coordinates(index, dimensions);
                for count in 0..=dimensions {
                    let leading = net.leading_coordinates(index, count);
                    assert_eq!(leading[..count], point[..count], "{generator:?}, index {index}, count {count}");
                    assert!(leading[count..].iter().all(|&c| c == 0.0), "{generator:?}, index {index}, count {count}");
                }
            }
        }
    }

    /// Every block of 2^m scrambled points stratifies the point into every shape of elementary
    /// box of volume 2^(t − m) with 2^t points in each (t of the generator: Sobol's offsets
    /// alone, Niederreiter and Xing's all five or four), and each of Sobol's coordinates into
    /// 2^m intervals.
    #[test]
    fn blocks_are_stratified_as_their_nets() {
        for (generator, dimensions, t) in [
            (Generator::Sobol, vec![0, 1], 0),
            (Generator::NiederreiterXing4, vec![0, 1, 2, 3], 1),
            (Generator::NiederreiterXing5, vec![0, 1, 2, 3, 4], 2),
        ] {
            let net = ScrambledNet { generator, shuffle: 0x1234_5678, scrambles: [1, 22, 333, 4444, 55555] };
            for m in [4usize, 6, 8] {
                let n = 1u32 << m;
                for block in 0..3 {
                    let points: Vec<[f32; DIMENSIONS]> =
                        (block * n..(block + 1) * n).map(|i| net.leading_coordinates(i, generator.dimensions())).collect();
                    // Sobol's every coordinate is a (0, 1)-sequence; Niederreiter and Xing's only
                    // within their nets' t.
                    for d in (0..generator.dimensions()).filter(|_| generator == Generator::Sobol) {
                        let mut cells = vec![0; n as usize];
                        for p in &points {
                            cells[(p[d] * n as f32) as usize] += 1;
                        }
                        assert!(cells.iter().all(|&c| c == 1), "{generator:?}, m {m}, block {block}, dimension {d}");
                    }
                    for parts in compositions(m - t, dimensions.len()) {
                        let mut cells = vec![0; 1 << (m - t)];
                        for p in &points {
                            let cell = parts
                                .iter()
                                .zip(&dimensions)
                                .fold(0usize, |cell, (&bits, &d)| (cell << bits) | (p[d] * (1u32 << bits) as f32) as usize);
                            cells[cell] += 1;
                        }
                        assert!(cells.iter().all(|&c| c == 1 << t), "{generator:?}, m {m}, block {block}, box {parts:?}");
                    }
                }
            }
        }
    }
}
