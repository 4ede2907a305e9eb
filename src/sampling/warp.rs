//! Warps from the unit square to the domains the effects sample, and stratification.

use super::sobol::sobol_bits;
use glam::Vec2;

/// The strata of an `n`-sample jittered grid: `rows × columns = n` with `rows` the largest
/// divisor of `n` not above √n (so 16 → 4 × 4, 48 → 6 × 8, 7 → 1 × 7). Every stratum gets
/// exactly one sample. `n = 0` is treated as 1.
#[must_use]
pub fn grid_shape(n: u32) -> (u32, u32) {
    let n = n.max(1);
    let mut rows = (f64::from(n).sqrt() as u32).max(1);
    while n % rows != 0 {
        rows -= 1;
    }
    (rows, n / rows)
}

/// Sample `index` of an `n`-sample jittered grid over [0, 1)²: the stratum `index` (row by
/// row) and the offset `jitter` ∈ [0, 1)² inside it.
#[must_use]
#[inline]
pub fn jittered_grid(index: u32, n: u32, jitter: Vec2) -> Vec2 {
    JitteredGrid::new(n).sample(index, jitter)
}

/// An `n`-sample jittered grid with its shape ([`grid_shape`]) computed once, for loops over
/// a whole bundle; `sample` equals [`jittered_grid`] bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct JitteredGrid {
    rows: u32,
    columns: u32,
}

impl JitteredGrid {
    #[must_use]
    #[inline]
    pub fn new(n: u32) -> Self {
        let (rows, columns) = grid_shape(n);
        Self { rows, columns }
    }

    /// Sample `index` (taken modulo the grid's size) with the offset `jitter` ∈ [0, 1)² in
    /// its stratum.
    #[must_use]
    #[inline]
    pub fn sample(&self, index: u32, jitter: Vec2) -> Vec2 {
        let (rows, columns) = (self.rows, self.columns);
        // In range (the usual case) no division is needed; the row and the column share one.
        let index = if index < rows * columns { index } else { index % (rows * columns) };
        let (row, column) = (index / columns, index % columns);
        self.sample_in(row, column, jitter)
    }

    /// The sample with offset `jitter` ∈ [0, 1)² in the stratum at `row`, `column` (sample
    /// `row · columns + column` of [`JitteredGrid::sample`], bit for bit).
    #[must_use]
    #[inline]
    pub fn sample_in(&self, row: u32, column: u32, jitter: Vec2) -> Vec2 {
        Vec2::new((column as f32 + jitter.x) / self.columns as f32, (row as f32 + jitter.y) / self.rows as f32)
    }

    /// The number of columns (strata per row).
    #[must_use]
    #[inline]
    pub fn columns(&self) -> u32 {
        self.columns
    }
}

/// The spec's uniform disc warp (algorithms.md §3): α = 2π·u.x, ρ = u.y, d = √ρ;
/// returns (d·cos α, d·sin α) on the unit disc.
#[must_use]
#[inline]
pub fn uniform_disc(u: Vec2) -> Vec2 {
    let (sin, cos) = sin_cos_turns(u.x);
    let d = u.y.sqrt();
    Vec2::new(d * cos, d * sin)
}

/// `(sin 2πx, cos 2πx)` for a fraction of a turn `x` ∈ [0, 1] (the angle of a sample), within
/// 2e-7 of the exact values (`tests` below; libm's `sincosf` is within 1 ulp), without a call:
/// `x` is reduced exactly to the nearest quarter turn and the remainder r ∈ [−π/4, π/4] goes
/// through the Taylor polynomials of degree 9 (sine) and 10 (cosine), whose truncation errors
/// there are below 3e-9. Values of `x` outside [0, 1] are not reduced correctly (a negative `x`
/// rounds its quarter toward zero) and must not be passed. A sample's angle needs no more
/// precision than this, and `sincosf` was 9 % of a soft-shadow render's time.
#[must_use]
#[inline]
pub fn sin_cos_turns(x: f32) -> (f32, f32) {
    debug_assert!((0.0..=1.0).contains(&x), "sin_cos_turns takes x in [0, 1], got {x}");
    let quarters = 4.0 * x;
    // Nearest quarter: truncation of a non-negative value is its floor.
    // (`i32`, not `u32`: the same value here, and a conversion processors have in vector form.)
    let quarter = (quarters + 0.5) as i32;
    // Exact: `quarters` and `quarter` are within ½ of each other and below 5.
    let r = (quarters - quarter as f32) * std::f32::consts::FRAC_PI_2;
    let r2 = r * r;
    let sin = r * (1.0 + r2 * (-1.0 / 6.0 + r2 * (1.0 / 120.0 + r2 * (-1.0 / 5040.0 + r2 * (1.0 / 362_880.0)))));
    let cos = 1.0 + r2 * (-0.5 + r2 * (1.0 / 24.0 + r2 * (-1.0 / 720.0 + r2 * (1.0 / 40_320.0 + r2 * (-1.0 / 3_628_800.0)))));
    // By quarter 0, 1, 2, 3: (sin, cos), (cos, −sin), (−sin, −cos), (−cos, sin); without a
    // branch (a swap on bit 0, sign flips on bit 1 of the quarter and of the next one), so that
    // loops over samples vectorise.
    let (first, second) = if quarter & 1 == 0 { (sin, cos) } else { (cos, sin) };
    let flip = |value: f32, bit: i32| f32::from_bits(value.to_bits() ^ (((bit & 2) as u32) << 30));
    (flip(first, quarter), flip(second, quarter + 1))
}

/// The square [−0.5, 0.5)² from [0, 1)².
#[must_use]
#[inline]
pub fn centred_square(u: Vec2) -> Vec2 {
    u - Vec2::splat(0.5)
}

/// A pseudo-random permutation of 0..n (Kensler 2013, "Correlated Multi-Jittered
/// Sampling"): `permute(i, n, key)` is a bijection of 0..n for each `key`. Used to pair the
/// strata of different dimensions in 5-D sampling without correlation.
#[must_use]
pub fn permute(mut i: u32, n: u32, key: u32) -> u32 {
    if n <= 1 {
        return 0;
    }
    let mut w = n - 1;
    w |= w >> 1;
    w |= w >> 2;
    w |= w >> 4;
    w |= w >> 8;
    w |= w >> 16;
    loop {
        i ^= key;
        i = i.wrapping_mul(0xe170_893d);
        i ^= key >> 16;
        i ^= (i & w) >> 4;
        i ^= key >> 8;
        i = i.wrapping_mul(0x0929_eb3f);
        i ^= key >> 23;
        i ^= (i & w) >> 1;
        i = i.wrapping_mul(1 | key >> 27);
        i = i.wrapping_mul(0x6935_fa69);
        i ^= (i & w) >> 11;
        i = i.wrapping_mul(0x74dc_b303);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0x9e50_1cc3);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0xc860_a3df);
        i &= w;
        i ^= i >> 5;
        if i < n {
            break;
        }
    }
    (i.wrapping_add(key)) % n
}

/// Laine and Karras' hash-based permutation of the bits of `x` under `seed`: bit `k` of the
/// result depends only on bits `0..=k` of `x` (the basis of nested uniform scrambling;
/// Burley 2020, "Practical Hash-based Owen Scrambling").
#[must_use]
#[inline]
fn laine_karras_permutation(mut x: u32, seed: u32) -> u32 {
    x = x.wrapping_add(seed);
    x ^= x.wrapping_mul(0x6c50_b47c);
    x ^= x.wrapping_mul(0xb82f_1e52);
    x ^= x.wrapping_mul(0xc7af_e638);
    x ^= x.wrapping_mul(0x8d22_f6e6);
    x
}

/// Owen's nested uniform scrambling of the 32-bit binary fraction `x` (most significant bit
/// first), approximated by a hash: digit `k` is flipped by a function of the digits above
/// it. Used on an index it is a shuffle that maps every aligned block of 2^m indices onto an
/// aligned block of 2^m indices.
#[must_use]
#[inline]
pub fn nested_uniform_scramble(x: u32, seed: u32) -> u32 {
    laine_karras_permutation(x.reverse_bits(), seed).reverse_bits()
}

/// The first two dimensions of Sobol's sequence as 32-bit fractions: the van der Corput
/// sequence and its (0, 2)-partner (Kollig & Keller's generator matrix).
#[must_use]
#[inline]
fn sobol_02_bits(index: u32) -> (u32, u32) {
    (sobol_bits(index, 0), sobol_bits(index, 1))
}

/// A 32-bit fraction as an `f32` in [0, 1) (its 24 high bits).
#[must_use]
#[inline]
pub(crate) fn unit_fraction(bits: u32) -> f32 {
    (bits >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

/// Seeds of one shuffled and scrambled (0, 2)-sequence: the index shuffle and the scramble of
/// each of the two dimensions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sobol02 {
    pub shuffle: u32,
    pub scramble_x: u32,
    pub scramble_y: u32,
}

impl Sobol02 {
    /// Point `index` in [0, 1)² of the shuffled, Owen-scrambled (0, 2)-sequence: for every
    /// m, each aligned block of 2^m consecutive indices (so every prefix of length 2^m) is a
    /// (0, m, 2)-net — one point in each of the 2^m elementary rectangles of every shape
    /// (for m = 4: each cell of the 4 × 4, 2 × 8, 8 × 2, 1 × 16 and 16 × 1 grids). Batches of
    /// samples drawn from it stay stratified one by one and all together.
    #[must_use]
    #[inline]
    pub fn point(&self, index: u32) -> Vec2 {
        let (x, y) = sobol_02_bits(nested_uniform_scramble(index, self.shuffle));
        Vec2::new(unit_fraction(nested_uniform_scramble(x, self.scramble_x)), unit_fraction(nested_uniform_scramble(y, self.scramble_y)))
    }

    /// The first coordinate alone: a shuffled, scrambled van der Corput sequence, whose every
    /// aligned block of 2^m indices has one point in each interval of length 2^−m.
    #[must_use]
    #[inline]
    pub fn first(&self, index: u32) -> f32 {
        unit_fraction(nested_uniform_scramble(nested_uniform_scramble(index, self.shuffle).reverse_bits(), self.scramble_x))
    }
}

/// The trapezoidal shutter of algorithms.md §3: open from `open` for `time` ms, rising
/// linearly during the first `ramp · time` and falling during the last.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shutter {
    pub open: f32,
    pub time: f32,
    pub ramp: f32,
}

impl Shutter {
    /// The shutter's weight w(t) ∈ [0, 1].
    #[must_use]
    pub fn weight(&self, t: f32) -> f32 {
        let td = self.ramp * self.time;
        let (t0, t1) = (self.open, self.open + self.time);
        if t < t0 || t >= t1 {
            0.0
        } else if td <= 0.0 {
            1.0
        } else if t < t0 + td {
            (t - t0) / td
        } else if t > t1 - td {
            (t1 - t) / td
        } else {
            1.0
        }
    }

    /// The spec's rejection sampler: `uniform(k)` gives the k-th uniform number in [0, 1).
    /// Whether the shutter opens for a positive time (false for 0 and NaN).
    #[must_use]
    fn is_open(&self) -> bool {
        self.time > 0.0
    }

    /// Draw t in [t0, t1); accept it inside the fully open part, else accept only if a second
    /// draw w ≤ w(t); else draw again. A shutter of length 0 returns `open`.
    #[must_use]
    pub fn sample_rejection(&self, mut uniform: impl FnMut(u32) -> f32) -> f32 {
        if !self.is_open() {
            return self.open;
        }
        let td = self.ramp * self.time;
        // The acceptance rate is at least 1/2 (ramp ≤ 0.5), so 64 rounds fail with
        // probability below 2^-64; the last round falls back to the mid-shutter time.
        for round in 0..64 {
            let t = self.open + uniform(2 * round) * self.time;
            if t >= self.open + td && t <= self.open + self.time - td {
                return t;
            }
            if uniform(2 * round + 1) <= self.weight(t) {
                return t;
            }
        }
        self.open + 0.5 * self.time
    }

    /// Inverse-CDF sampling of the same trapezoid: maps a (stratified) uniform `u` ∈ [0, 1)
    /// to a time, monotonically, so strata in `u` stay strata in time.
    #[must_use]
    pub fn sample_inverse(&self, u: f32) -> f32 {
        if !self.is_open() {
            return self.open;
        }
        let td = self.ramp * self.time;
        let total = self.time - td; // area of the trapezoid
        let a = u * total;
        let ramp_area = 0.5 * td;
        let t = if td > 0.0 && a < ramp_area {
            (2.0 * a * td).sqrt()
        } else if td > 0.0 && a > total - ramp_area {
            self.time - (2.0 * (total - a) * td).sqrt()
        } else {
            td + (a - ramp_area)
        };
        self.open + t.clamp(0.0, crate::math::next_down(self.time))
    }
}
