//! Deterministic random numbers and the warps that turn them into sample points.
//!
//! Every random number turboray uses is [`SampleKey::get`]: a pure function of
//! (seed, pixel, sample index, dimension). No generator state is carried between pixels
//! or threads, so tile order and thread count cannot change an image. [`dimensions`] states
//! which dimension of which key each decision takes.

pub mod digital_net;
pub mod dimensions;
pub mod niederreiter_xing;
pub mod pmj02;
pub mod sobol;
pub mod warp;

/// Identifies one sample of one pixel; `get(dimension)` gives its random numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SampleKey {
    hashed: u64,
}

impl SampleKey {
    /// The key of sample `sample` of the pixel (`x`, `y`) under `seed`.
    #[must_use]
    #[inline]
    pub fn new(seed: u64, x: u32, y: u32, sample: u32) -> Self {
        let pixel = (u64::from(y) << 32) | u64::from(x);
        let h = mix64(seed ^ 0x9E37_79B9_7F4A_7C15);
        let h = mix64(h ^ pixel);
        Self { hashed: mix64(h ^ u64::from(sample).wrapping_mul(0xD1B5_4A32_D192_ED03)) }
    }

    /// A uniform number in [0, 1) for `dimension`, independent of every other dimension.
    #[must_use]
    #[inline]
    pub fn get(&self, dimension: u32) -> f32 {
        let bits = mix64(self.hashed ^ u64::from(dimension).wrapping_mul(0xA24B_AED4_963E_E407));
        // 24 high bits → [0, 1) exactly representable in f32.
        (bits >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// 32 uniformly distributed bits for `dimension` (for permutation keys).
    #[must_use]
    #[inline]
    pub fn bits(&self, dimension: u32) -> u32 {
        (mix64(self.hashed ^ u64::from(dimension).wrapping_mul(0xA24B_AED4_963E_E407)) >> 32) as u32
    }

    /// A key derived from this one for a nested bundle (for example sample `i` of a shadow
    /// bundle inside this primary sample), still a pure function of its inputs.
    #[must_use]
    #[inline]
    pub fn child(&self, stream: u32, index: u32) -> Self {
        let h = mix64(self.hashed ^ (u64::from(stream) << 32 | u64::from(index)).wrapping_mul(0x9FB2_1C65_1E98_DF25));
        Self { hashed: h }
    }
}

/// The finaliser of SplitMix64 / Stafford's Mix13: a bijective 64-bit mixing function.
#[must_use]
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// How the uniform 5-D pixel places its `samples` points (pixel offset, lens point, time):
/// `<Render sampler>`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Sampler5d {
    /// `net`: one Owen-scrambled digital sequence per pixel, offsets, lens points and times
    /// stratified jointly, from the generator of least t in the dimensions the scene uses
    /// ([`digital_net::Generator::for_effects`]): with a lens and at least
    /// [`digital_net::NIEDERREITER_XING_MIN_SAMPLES`] samples, Niederreiter and Xing's (1, 4)-
    /// or, with motion blur too, (2, 5)-sequence; otherwise as `sobol`.
    #[default]
    Net,
    /// `sobol`: one Owen-scrambled Sobol sequence in five dimensions per pixel (the offsets a
    /// (0, 2)-sequence, offsets and lens point a (3, 4)-sequence).
    Sobol,
    /// `padded`: padded Sobol, one Owen-scrambled (0, 2)-sequence for the offsets, one for
    /// the lens points and the first coordinate of a third for the times, each pixel's three
    /// index-shuffled independently (pbrt-v4's `PaddedSobolSampler`): every pair stratified
    /// as a (0, 2)-sequence (the stratification of pmj02, progressive and multi-jittered in
    /// every elementary interval), the pairs decorrelated instead of stratified jointly. The
    /// same points as the adaptive 5-D batches.
    Padded,
    /// `pmj02`: progressive multi-jittered (0, 2) sequences (Christensen et al. 2018), one for
    /// the offsets, one for the lens points and the first coordinate of a third for the
    /// times: each a precomputed set chosen by a hash of the pixel, under a random binary
    /// digital shift, its first `samples` points visited in an order of its own
    /// ([`pmj02::ShuffledPmj02`]): every pair one point in each elementary interval when
    /// `samples` is a power of two (up to 4096), the pairs decorrelated, not stratified jointly.
    Pmj02,
    /// `permuted`: the thesis' sampler, jittered strata of the offsets, lens points and times
    /// paired by random permutations.
    Permuted,
}

impl Sampler5d {
    /// Every sampler, in the order of the format's documentation.
    pub const ALL: [Self; 5] = [Self::Net, Self::Sobol, Self::Padded, Self::Pmj02, Self::Permuted];

    /// The name in `<Render sampler>`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Net => "net",
            Self::Sobol => "sobol",
            Self::Padded => "padded",
            Self::Pmj02 => "pmj02",
            Self::Permuted => "permuted",
        }
    }

    /// The sampler named `name`, if any.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }
}
