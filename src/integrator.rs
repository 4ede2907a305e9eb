//! Whitted ray tracing (algorithms.md §1), written once, generic over the accelerator.

use arrayvec::ArrayVec;
use glam::{Vec2, Vec3};

use crate::accel::{Accelerator, BundleShape, Prediction, BUNDLE_RAYS};
use crate::aov::AovAccumulator;
use crate::geometry::{Hit, SurfacePoint};
use crate::light::LightSampler;
use crate::material::Material;
use crate::math::{set_bits, spawn_ray, Ray, ShadowRayOrigins};
use crate::sampling::dimensions::{BUNDLE_POINT, BUNDLE_REDRAW, STREAM_REFLECTION, STREAM_REFRACTION, STREAM_SHADOW};
use crate::sampling::warp::{centred_square, jittered_grid, JitteredGrid};
use crate::sampling::SampleKey;
use crate::scene::Scene;

/// Paths whose weight falls below this stop (algorithms.md §1).
pub const MINIMUM_WEIGHT: f32 = 1.0 / 256.0;

/// Rays traced, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayCounts {
    pub primary: u64,
    pub shadow: u64,
    /// Reflected and refracted rays.
    pub secondary: u64,
}

impl RayCounts {
    #[must_use]
    pub fn total(&self) -> u64 {
        self.primary + self.shadow + self.secondary
    }

    pub fn add(&mut self, other: &Self) {
        self.primary += other.primary;
        self.shadow += other.shadow;
        self.secondary += other.secondary;
    }
}

/// Traces rays through a scene with one accelerator.
pub struct Integrator<'a, A: Accelerator> {
    pub scene: &'a Scene,
    pub accelerator: &'a A,
}

/// The direction of `d` reflected about the unit normal `n`.
#[must_use]
#[inline]
pub fn reflect(d: Vec3, n: Vec3) -> Vec3 {
    d - 2.0 * d.dot(n) * n
}

/// Refracts the unit direction `d` through a surface with unit normal `n` facing against
/// `d` (`d·n ≤ 0`), for the ratio `eta = n1 / n2` of the indices on the incoming and the
/// outgoing side (Snell: sin θ2 = eta · sin θ1). Returns `None` when total internal
/// reflection occurs (sin θ2 > 1); otherwise a unit direction.
#[must_use]
#[inline]
pub fn refract(d: Vec3, n: Vec3, eta: f32) -> Option<Vec3> {
    let cos_i = -d.dot(n);
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i).max(0.0);
    if sin2_t > 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    Some((eta * d + (eta * cos_i - cos_t) * n).normalize())
}

/// A perturbed direction below the surface is redrawn at most this many times, then the
/// exact direction is used.
const MAXIMUM_REDRAWS: u32 = 16;

/// Unit axes perpendicular to the unit vector `p` and to each other, built from the
/// coordinate axis along `p`'s smallest component (algorithms.md §3).
#[must_use]
#[inline]
pub fn perpendicular_axes(p: Vec3) -> (Vec3, Vec3) {
    let a = p.abs();
    let axis = if a.x <= a.y && a.x <= a.z {
        Vec3::X
    } else if a.y <= a.z {
        Vec3::Y
    } else {
        Vec3::Z
    };
    let lx = p.cross(axis).normalize();
    (lx, p.cross(lx).normalize())
}

/// Sample `index` of an `n`-ray bundle around the unit direction `p`, spread over the square of
/// edge `dispersion` perpendicular to `p` (stratified on a jittered grid); `accept` says
/// whether a direction is on the right side of the surface. A rejected direction is redrawn
/// uniformly over the square; after [`MAXIMUM_REDRAWS`] the exact direction is returned.
fn bundle_direction(p: Vec3, dispersion: f32, index: u32, n: u32, key: &SampleKey, accept: impl Fn(Vec3) -> bool) -> Vec3 {
    let (lx, ly) = perpendicular_axes(p);
    let (lx, ly) = (lx * dispersion, ly * dispersion);
    let first = centred_square(jittered_grid(index, n, Vec2::new(key.get(BUNDLE_POINT), key.get(BUNDLE_POINT + 1))));
    let direction = (p + first.x * lx + first.y * ly).normalize();
    if accept(direction) {
        return direction;
    }
    for redraw in 1..=MAXIMUM_REDRAWS {
        let dimension = BUNDLE_REDRAW + 2 * (redraw - 1);
        let q = centred_square(Vec2::new(key.get(dimension), key.get(dimension + 1)));
        let direction = (p + q.x * lx + q.y * ly).normalize();
        if accept(direction) {
            return direction;
        }
    }
    p
}

/// Shadow rays of one bundle toward one light, traced in chunks of up to
/// [`ShadowBatch::CHUNK`]: the sample points and unshadowed terms of a chunk are computed
/// first, in a loop without calls, so that the processor overlaps consecutive samples; then
/// the chunk's rays go to [`Accelerator::occluded_bundle`] together. The sum is taken in
/// sample order, as a one-by-one loop would.
struct ShadowBatch<'o> {
    origins: &'o ShadowRayOrigins,
    /// The light's bounding ball, which holds every target.
    light: (Vec3, f32),
    pending: ArrayVec<(Vec3, Vec3), { ShadowBatch::CHUNK }>,
    /// The unshadowed terms of the visible samples so far.
    sum: Vec3,
    lit: u32,
    blocked: u32,
}

impl<'o> ShadowBatch<'o> {
    const CHUNK: usize = BUNDLE_RAYS;

    fn new(origins: &'o ShadowRayOrigins, light: (Vec3, f32)) -> Self {
        Self { origins, light, pending: ArrayVec::new(), sum: Vec3::ZERO, lit: 0, blocked: 0 }
    }

    /// Queues the shadow ray to `target`, whose unshadowed term is `term`.
    #[inline]
    fn push(&mut self, target: Vec3, term: Vec3, counts: &mut RayCounts, accelerator: &impl Accelerator) {
        self.pending.push((target, term));
        if self.pending.is_full() {
            self.flush(counts, accelerator);
        }
    }

    /// Traces every queued ray.
    fn flush(&mut self, counts: &mut RayCounts, accelerator: &impl Accelerator) {
        if self.pending.is_empty() {
            return;
        }
        counts.shadow += self.pending.len() as u64;
        let rays: ArrayVec<Ray, { ShadowBatch::CHUNK }> = self.pending.iter().map(|&(t, _)| self.origins.ray_to(t)).collect();
        let mut occluded = [false; ShadowBatch::CHUNK];
        accelerator.occluded_bundle(&rays, self.light, &mut occluded);
        for (&(_, term), &blocked) in self.pending.iter().zip(&occluded) {
            if blocked {
                self.blocked += 1;
            } else {
                self.lit += 1;
                self.sum += term;
            }
        }
        self.pending.clear();
    }
}

/// What every shadow ray of a surface point shares: the point, its normal, the direction to
/// the viewer and the material's terms.
struct Shading<'m> {
    point: Vec3,
    normal: Vec3,
    view: Vec3,
    /// The material's diffuse colour times its texture.
    diffuse: Vec3,
    material: &'m Material,
}

impl Shading<'_> {
    /// The light's diffuse and specular terms toward `target`, before visibility; `None` when
    /// the target is behind the surface (no shadow ray is needed). [`SampleBlock::evaluate`]
    /// computes the same values for a whole block of targets.
    #[inline]
    fn unshadowed(&self, target: Vec3) -> Option<Vec3> {
        let l = (target - self.point).normalize_or_zero();
        let n_dot_l = self.normal.dot(l);
        if n_dot_l <= 0.0 {
            return None;
        }
        let mut c = self.diffuse * n_dot_l;
        let material = self.material;
        if material.specular != Vec3::ZERO {
            // max(0, R·V)^e is 0 for R·V ≤ 0 when e > 0: no powf needed.
            let r_dot_v = reflect(-l, self.normal).dot(self.view);
            if r_dot_v > 0.0 || material.exponent <= 0.0 {
                c += material.specular * r_dot_v.max(0.0).powf(material.exponent);
            }
        }
        Some(c)
    }
}

/// One shadow bundle toward one area light: where its samples' random numbers come from, its
/// grid of strata, the light as seen from the point, and the point's shading.
struct Bundle<'b> {
    key: &'b SampleKey,
    stream: u32,
    grid: JitteredGrid,
    sampler: &'b LightSampler,
    shading: &'b Shading<'b>,
}

/// Up to [`ShadowBatch::CHUNK`] samples of one shadow bundle as structure-of-arrays lanes: for
/// each lane the sample's index and stratum, then ([`SampleBlock::evaluate`]) its point on the
/// light, whether that point is in front of the surface and its unshadowed terms. The lanes are
/// computed pass by pass (random numbers, strata, light points, terms), each pass a loop
/// without calls or branches over the lanes that the compiler vectorises; only the specular
/// power stays a scalar call, for the lanes that need it.
struct SampleBlock {
    len: usize,
    index: [u32; ShadowBatch::CHUNK],
    row: [u32; ShadowBatch::CHUNK],
    column: [u32; ShadowBatch::CHUNK],
    /// The sample in [0, 1)², then its point in the light's square of parameters.
    u_x: [f32; ShadowBatch::CHUNK],
    u_y: [f32; ShadowBatch::CHUNK],
    /// The point on the light.
    x: [f32; ShadowBatch::CHUNK],
    y: [f32; ShadowBatch::CHUNK],
    z: [f32; ShadowBatch::CHUNK],
    /// R·V, for the specular term.
    r_dot_v: [f32; ShadowBatch::CHUNK],
    /// [`Shading::unshadowed`] is `Some(term)` exactly when `visible`, `term` the lanes' `term_r`,
    /// `term_g`, `term_b`.
    visible: [bool; ShadowBatch::CHUNK],
    term_r: [f32; ShadowBatch::CHUNK],
    term_g: [f32; ShadowBatch::CHUNK],
    term_b: [f32; ShadowBatch::CHUNK],
    /// The probes of the last bundle of [`Integrator::bundle_at_once`] with probes among its
    /// samples: its sample count, probe count and grid columns, and the mask of its probes
    /// (bit `i` for sample `i`). Every bundle of a light has the same, so it is kept.
    probe_pattern: (u32, u32, u32, u64),
}

impl SampleBlock {
    fn new() -> Self {
        const N: usize = ShadowBatch::CHUNK;
        Self {
            len: 0,
            index: [0; N],
            row: [0; N],
            column: [0; N],
            u_x: [0.0; N],
            u_y: [0.0; N],
            x: [0.0; N],
            y: [0.0; N],
            z: [0.0; N],
            r_dot_v: [0.0; N],
            visible: [false; N],
            term_r: [0.0; N],
            term_g: [0.0; N],
            term_b: [0.0; N],
            probe_pattern: (0, 0, 0, 0),
        }
    }

    fn clear(&mut self) {
        self.len = 0;
    }

    /// The mask of the probes among the `n ≤` [`ShadowBatch::CHUNK`] samples of a bundle on
    /// `grid` with `probe_count` probes (bit `i` for sample `i`; [`visit_strata`]'s choice).
    fn probe_mask(&mut self, grid: JitteredGrid, n: u32, probe_count: u32) -> u64 {
        let (cached_n, cached_probes, cached_columns, mask) = self.probe_pattern;
        if (cached_n, cached_probes, cached_columns) == (n, probe_count, grid.columns()) {
            return mask;
        }
        let mut mask = 0u64;
        visit_strata(grid, n, probe_count, |i, _, _, probe| mask |= u64::from(probe) << i);
        self.probe_pattern = (n, probe_count, grid.columns(), mask);
        mask
    }

    fn is_full(&self) -> bool {
        self.len == ShadowBatch::CHUNK
    }

    /// Adds sample `index` of stratum (`row`, `column`).
    ///
    /// # Panics
    /// When the block is full.
    #[inline]
    fn push(&mut self, index: u32, row: u32, column: u32) {
        let lane = self.len;
        (self.index[lane], self.row[lane], self.column[lane]) = (index, row, column);
        self.len += 1;
    }

    /// The point on the light of `lane`.
    #[inline]
    fn target(&self, lane: usize) -> Vec3 {
        Vec3::new(self.x[lane], self.y[lane], self.z[lane])
    }

    /// Computes every lane's point on the light, `visible` and `term`: bit for bit what the
    /// one-sample code computes (the same operations in the same order, lane by lane), the
    /// sample point of stratum (row, column) from the sample's own random numbers and the
    /// terms of [`Shading::unshadowed`]. Runs [`evaluate_block`], compiled for AVX2 too.
    #[inline]
    fn evaluate(&mut self, bundle: &Bundle<'_>) {
        evaluate_block(self, bundle);
    }

    /// [`Self::evaluate`] for the instruction set of its caller (inlined into each of
    /// [`evaluate_block`]'s versions).
    #[inline(always)]
    fn evaluate_lanes(&mut self, bundle: &Bundle<'_>) {
        let len = self.len;
        for lane in 0..len {
            let k = bundle.key.child(bundle.stream, self.index[lane]);
            (self.u_x[lane], self.u_y[lane]) = (k.get(BUNDLE_POINT), k.get(BUNDLE_POINT + 1));
        }
        for lane in 0..len {
            let u = bundle.grid.sample_in(self.row[lane], self.column[lane], Vec2::new(self.u_x[lane], self.u_y[lane]));
            (self.u_x[lane], self.u_y[lane]) = (u.x, u.y);
        }
        bundle.sampler.points(&self.u_x[..len], &self.u_y[..len], &mut self.x[..len], &mut self.y[..len], &mut self.z[..len]);
        let Shading { point, normal, view, diffuse, material } = *bundle.shading;
        // `Shading::unshadowed` component by component, in glam's order of operations
        // (`normalize_or_zero`: × 1/√(x·x + y·y + z·z) when that is finite and positive, else
        // zero; `dot`: (x·x′ + y·y′) + z·z′; `reflect`).
        for lane in 0..len {
            let (dx, dy, dz) = (self.x[lane] - point.x, self.y[lane] - point.y, self.z[lane] - point.z);
            let reciprocal = 1.0 / (dx * dx + dy * dy + dz * dz).sqrt();
            let (lx, ly, lz) = if reciprocal.is_finite() && reciprocal > 0.0 {
                (dx * reciprocal, dy * reciprocal, dz * reciprocal)
            } else {
                (0.0, 0.0, 0.0)
            };
            let n_dot_l = normal.x * lx + normal.y * ly + normal.z * lz;
            // Not `> 0`: a NaN counts as in front, as in `Shading::unshadowed`.
            self.visible[lane] = n_dot_l > 0.0 || n_dot_l.is_nan();
            (self.term_r[lane], self.term_g[lane], self.term_b[lane]) = (diffuse.x * n_dot_l, diffuse.y * n_dot_l, diffuse.z * n_dot_l);
            // reflect(−l, n) · v.
            let twice = 2.0 * (-lx * normal.x + -ly * normal.y + -lz * normal.z);
            let (rx, ry, rz) = (-lx - twice * normal.x, -ly - twice * normal.y, -lz - twice * normal.z);
            self.r_dot_v[lane] = rx * view.x + ry * view.y + rz * view.z;
        }
        if material.specular != Vec3::ZERO {
            let specular = material.specular;
            for lane in 0..len {
                let r_dot_v = self.r_dot_v[lane];
                if self.visible[lane] && (r_dot_v > 0.0 || material.exponent <= 0.0) {
                    let power = r_dot_v.max(0.0).powf(material.exponent);
                    self.term_r[lane] += specular.x * power;
                    self.term_g[lane] += specular.y * power;
                    self.term_b[lane] += specular.z * power;
                }
            }
        }
    }

    /// The unshadowed terms of `lane` ([`Shading::unshadowed`]'s `Some` when `visible`).
    #[inline]
    fn term(&self, lane: usize) -> Vec3 {
        Vec3::new(self.term_r[lane], self.term_g[lane], self.term_b[lane])
    }

    /// Calls `consume` with the evaluated block of each run of up to [`ShadowBatch::CHUNK`]
    /// consecutive samples that [`for_each_stratum`] visits (probes or not), in order.
    fn for_each_evaluated(&mut self, bundle: &Bundle<'_>, n: u32, probe_count: u32, probes: bool, consume: &mut impl FnMut(&SampleBlock)) {
        self.clear();
        for_each_stratum(bundle.grid, n, probe_count, probes, |i, row, column| {
            self.push(i, row, column);
            if self.is_full() {
                self.evaluate(bundle);
                consume(self);
                self.clear();
            }
        });
        if self.len > 0 {
            self.evaluate(bundle);
            consume(self);
            self.clear();
        }
    }
}

/// [`SampleBlock::evaluate`]: compiled for the baseline instruction set and for AVX2, the
/// version chosen at run time by the processor. The lanes' loops are the same operations in
/// either (no fused multiply-add: Rust never contracts), so both give the same bits; AVX2
/// doubles their width.
#[multiversion::multiversion(targets("x86_64+avx2"))]
fn evaluate_block<'a>(block: &mut SampleBlock, bundle: &Bundle<'a>) {
    block.evaluate_lanes(bundle);
}

/// Calls `body(i, row, column)` for each sample `i` of an `n`-sample bundle on `grid`, in
/// order, that is a probe (`probes`) or is not one (`!probes`), with its stratum. With
/// `probe_count == n` every sample is a probe. Otherwise the strata are renumbered with each
/// row's columns rotated by the row's index, `k = row · columns + (column + row) mod columns`,
/// and stratum `k` is a probe when `(k · probe_count) mod n < probe_count`: `probe_count` of
/// every `n` consecutive strata, and, by the rotation, no two rows' probes in the same
/// columns (half the strata make a checkerboard; an eighth, a diagonal). Without it the
/// probes of every row would share columns, which the disc's polar warp maps to the same
/// sectors of the light.
///
/// `(k · probe_count) mod n` is kept up to date as `k` steps along a row (one addition and at
/// most one subtraction), with two divisions per row: at the row's start and where its rotated
/// columns wrap around.
#[inline]
fn for_each_stratum(grid: JitteredGrid, n: u32, probe_count: u32, probes: bool, mut body: impl FnMut(u32, u32, u32)) {
    if probe_count == n && !probes {
        return;
    }
    visit_strata(grid, n, probe_count, |i, row, column, probe| {
        if probe == probes {
            body(i, row, column);
        }
    });
}

/// Calls `body(i, row, column, probe)` for every sample `i` of the bundle in order, `probe`
/// saying whether [`for_each_stratum`] counts it as a probe.
#[inline]
fn visit_strata(grid: JitteredGrid, n: u32, probe_count: u32, mut body: impl FnMut(u32, u32, u32, bool)) {
    debug_assert!(probe_count >= 1 && probe_count <= n);
    let columns = grid.columns();
    if probe_count == n {
        let mut i = 0;
        for row in 0..n / columns {
            for column in 0..columns {
                body(i, row, column, true);
                i += 1;
            }
        }
        return;
    }
    let (n64, p64) = (u64::from(n), u64::from(probe_count));
    let residue = |k: u32| u64::from(k) * p64 % n64;
    let mut i = 0;
    for row in 0..n / columns {
        // `row < rows ≤ columns`: the row starts at rotated column `row`.
        let mut rotated = row;
        let mut m = residue(row * columns + rotated);
        for column in 0..columns {
            body(i, row, column, m < p64);
            i += 1;
            rotated += 1;
            if rotated == columns {
                rotated = 0;
                m = residue(row * columns);
            } else {
                m += p64;
                if m >= n64 {
                    m -= n64;
                }
            }
        }
    }
}

impl<'a, A: Accelerator> Integrator<'a, A> {
    #[must_use]
    pub fn new(scene: &'a Scene, accelerator: &'a A) -> Self {
        Self { scene, accelerator }
    }

    /// The radiance arriving along a primary ray; `key` seeds every random choice below it.
    pub fn trace_primary(&self, ray: &Ray, key: &SampleKey, counts: &mut RayCounts) -> Vec3 {
        self.shade_primary(ray, self.accelerator.intersect(ray), key, counts)
    }

    /// [`Self::trace_primary`] given the ray's closest hit, `hit` (as the accelerator's
    /// `intersect` finds it, e.g. by [`Accelerator::intersect_packet`]).
    pub fn shade_primary(&self, ray: &Ray, hit: Option<Hit>, key: &SampleKey, counts: &mut RayCounts) -> Vec3 {
        counts.primary += 1;
        match hit {
            None => self.scene.settings.background,
            Some(hit) => {
                let surface = self.scene.geometry.surface(ray, &hit);
                self.shade(ray, &surface, 0, 1.0, key, counts)
            }
        }
    }

    /// [`Self::trace_primary`] that also adds what the ray first meets to `aov` (the same
    /// radiance: the AOVs only read the first hit).
    pub fn trace_primary_recording(&self, ray: &Ray, key: &SampleKey, counts: &mut RayCounts, aov: &mut AovAccumulator) -> Vec3 {
        self.shade_primary_recording(ray, self.accelerator.intersect(ray), key, counts, aov)
    }

    /// [`Self::trace_primary_recording`] given the ray's closest hit, `hit`.
    pub fn shade_primary_recording(
        &self,
        ray: &Ray,
        hit: Option<Hit>,
        key: &SampleKey,
        counts: &mut RayCounts,
        aov: &mut AovAccumulator,
    ) -> Vec3 {
        counts.primary += 1;
        match hit {
            None => {
                aov.add_miss(self.scene.settings.background);
                self.scene.settings.background
            }
            Some(hit) => {
                let surface = self.scene.geometry.surface(ray, &hit);
                aov.add_hit(self.scene, ray, &hit, &surface);
                self.shade(ray, &surface, 0, 1.0, key, counts)
            }
        }
    }

    /// Direct light at a surface point: each light's terms averaged over its shadow rays.
    #[allow(clippy::too_many_arguments)]
    fn direct(
        &self,
        s: &SurfacePoint,
        normal: Vec3,
        geometric_normal: Vec3,
        view: Vec3,
        diffuse: Vec3,
        material: &Material,
        time: f32,
        key: &SampleKey,
        counts: &mut RayCounts,
    ) -> Vec3 {
        let shading = Shading { point: s.point, normal, view, diffuse, material };
        let mut color = Vec3::ZERO;
        let probes = self.scene.settings.shadow_probes;
        // Made on the first area light: point lights never pay for clearing it.
        let mut block: Option<SampleBlock> = None;
        // Made on the first shadow ray, then shared by every light's.
        let mut shadow_origins: Option<ShadowRayOrigins> = None;
        for (j, light) in self.scene.lights.iter().enumerate() {
            if !light.is_area() {
                let target = light.center(time);
                if let Some(c) = shading.unshadowed(target) {
                    counts.shadow += 1;
                    let origins = shadow_origins.get_or_insert_with(|| ShadowRayOrigins::new(s.point, geometric_normal, s.magnitude, time));
                    let ray = origins.ray_to(target);
                    if !self.accelerator.occluded_toward_light(&ray, j) {
                        color += light.color * c;
                    }
                }
                continue;
            }
            let n = light.samples;
            let block = block.get_or_insert_with(SampleBlock::new);
            // The light's axes, the grid's shape and the rays' origins, once per bundle.
            let (sampler, grid) = (light.sampler(s.point, time), JitteredGrid::new(n));
            let origins = *shadow_origins.get_or_insert_with(|| ShadowRayOrigins::new(s.point, geometric_normal, s.magnitude, time));
            let bundle = Bundle { key, stream: STREAM_SHADOW + j as u32, grid, sampler: &sampler, shading: &shading };
            // Shadow prediction: a fraction of the bundle, spread evenly over the strata, goes
            // first; if those that could be blocked all agree, the rest is not traced.
            let probe_count = if probes > 0.0 { ((probes * n as f32).round() as u32).clamp(1, n) } else { n };
            let sum = if n as usize <= ShadowBatch::CHUNK {
                self.bundle_at_once(&bundle, &origins, n, probe_count, block, counts)
            } else {
                self.bundle_in_chunks(&bundle, &origins, n, probe_count, block, counts)
            };
            color += light.color * sum / n as f32;
        }
        color
    }

    /// The sum of the visible samples' unshadowed terms of a bundle of `n ≤`
    /// [`ShadowBatch::CHUNK`] samples: every sample is evaluated in one [`SampleBlock`], in
    /// sample order, and the rays of those in front of the surface go to
    /// [`Accelerator::occluded_bundle_deferred`] together, made only if the backend asks (one
    /// walk of the kd-tree for the probes and, when they disagree, the others; none made when
    /// the walk finds nothing). Summed in the order probes then others, each in sample order,
    /// as [`Self::bundle_in_chunks`] does.
    fn bundle_at_once(
        &self,
        bundle: &Bundle<'_>,
        origins: &ShadowRayOrigins,
        n: u32,
        probe_count: u32,
        block: &mut SampleBlock,
        counts: &mut RayCounts,
    ) -> Vec3 {
        block.clear();
        for_each_stratum(bundle.grid, n, n, true, |i, row, column| block.push(i, row, column));
        let every_sample = u64::MAX.checked_shr(u64::BITS - n).unwrap_or(0);
        let probes = if probe_count == n { every_sample } else { block.probe_mask(bundle.grid, n, probe_count) };
        block.evaluate(bundle);
        let block = &*block;
        let visible = (0..block.len).fold(0u64, |mask, lane| mask | u64::from(block.visible[lane]) << lane);
        // The visible lanes, probes first, each in sample order: the order of the rays (the
        // probes lead) and of the sum.
        let ordered = || set_bits(visible & probes).chain(set_bits(visible & !probes));
        // The rays' shape first (their origins are the two offset points): when nothing can
        // be in their way, the rays are never made.
        let (ray_count, probe_rays) = (visible.count_ones() as usize, (visible & probes).count_ones() as usize);
        let mut behind = 0;
        for lane in 0..block.len {
            behind += usize::from(block.visible[lane]) & usize::from(origins.is_behind(block.target(lane)));
        }
        let first_behind = match behind {
            0 => false,
            b if b == ray_count => true,
            _ => ordered().next().is_some_and(|lane| origins.is_behind(block.target(lane))),
        };
        let first_origin = origins.origin(first_behind);
        // As the kd-tree's `fold(0.0, f32::max)` of every ray's distance to the first origin.
        let spread =
            if behind == 0 || behind == ray_count { 0.0 } else { 0.0f32.max((origins.origin(!first_behind) - first_origin).length()) };
        let shape = BundleShape { origin: first_origin, spread, rays: ray_count, light: bundle.sampler.bounding_ball() };
        let mut terms: ArrayVec<Vec3, BUNDLE_RAYS> = ArrayVec::new();
        let mut make_rays = |rays: &mut ArrayVec<Ray, BUNDLE_RAYS>| {
            for lane in ordered() {
                rays.push(origins.ray_to(block.target(lane)));
                terms.push(block.term(lane));
            }
        };
        let mut occluded = [false; BUNDLE_RAYS];
        let Some(prediction) = self.accelerator.occluded_bundle_deferred(shape, probe_rays, &mut make_rays, &mut occluded) else {
            // Nothing in the way: every visible sample counts, as when the rays are traced
            // (and counted as they would be: the probes when they would have agreed).
            let predicted = probe_rays > 0 && ray_count > probe_rays;
            counts.shadow += if predicted { probe_rays } else { ray_count } as u64;
            return ordered().fold(Vec3::ZERO, |sum, lane| sum + block.term(lane));
        };
        match prediction {
            Prediction::Shadowed => {
                counts.shadow += probe_rays as u64;
                Vec3::ZERO
            }
            Prediction::Lit => {
                // Every other sample point counts as visible, untraced (its terms are still
                // averaged: only visibility is predicted).
                counts.shadow += probe_rays as u64;
                terms.iter().fold(Vec3::ZERO, |sum, &term| sum + term)
            }
            Prediction::Traced => {
                counts.shadow += ray_count as u64;
                terms.iter().zip(&occluded).filter(|(_, &blocked)| !blocked).fold(Vec3::ZERO, |sum, (&term, _)| sum + term)
            }
        }
    }

    /// [`Self::bundle_at_once`] for bundles of more than [`ShadowBatch::CHUNK`] samples: the
    /// samples are evaluated block by block and their rays traced chunk by chunk
    /// ([`ShadowBatch`]), the probes first; the prediction is made once every probe is traced.
    fn bundle_in_chunks(
        &self,
        bundle: &Bundle<'_>,
        origins: &ShadowRayOrigins,
        n: u32,
        probe_count: u32,
        block: &mut SampleBlock,
        counts: &mut RayCounts,
    ) -> Vec3 {
        let mut batch = ShadowBatch::new(origins, bundle.sampler.bounding_ball());
        let mut trace = |block: &SampleBlock| {
            for lane in (0..block.len).filter(|&lane| block.visible[lane]) {
                batch.push(block.target(lane), block.term(lane), counts, self.accelerator);
            }
        };
        block.for_each_evaluated(bundle, n, probe_count, true, &mut trace);
        if probe_count == n {
            batch.flush(counts, self.accelerator);
            return batch.sum;
        }
        batch.flush(counts, self.accelerator);
        if batch.blocked == 0 && batch.lit > 0 {
            // Lit: the other samples' terms count, untraced.
            block.for_each_evaluated(bundle, n, probe_count, false, &mut |block: &SampleBlock| {
                for lane in (0..block.len).filter(|&lane| block.visible[lane]) {
                    batch.sum += block.term(lane);
                }
            });
            return batch.sum;
        }
        if batch.lit == 0 && batch.blocked > 0 {
            // In shadow.
            return Vec3::ZERO;
        }
        let mut trace = |block: &SampleBlock| {
            for lane in (0..block.len).filter(|&lane| block.visible[lane]) {
                batch.push(block.target(lane), block.term(lane), counts, self.accelerator);
            }
        };
        block.for_each_evaluated(bundle, n, probe_count, false, &mut trace);
        batch.flush(counts, self.accelerator);
        batch.sum
    }

    #[allow(clippy::too_many_lines)]
    fn shade(&self, ray: &Ray, s: &SurfacePoint, depth: u32, weight: f32, key: &SampleKey, counts: &mut RayCounts) -> Vec3 {
        let material = &self.scene.materials[s.material as usize];
        let d = ray.direction.normalize();
        let view = -d;
        // Normals facing the incoming ray.
        let outside = s.geometric_normal.dot(d) < 0.0;
        let geometric_normal = if outside { s.geometric_normal } else { -s.geometric_normal };
        let mut normal = if outside { s.shading_normal } else { -s.shading_normal };
        if normal.dot(view) < 0.0 {
            // An interpolated normal that faces away from the viewer: use the true one.
            normal = geometric_normal;
        }
        let texture = material.texture.as_ref().map_or(Vec3::ONE, |t| t.color(s.uv, s.object_point));
        let mut color = material.ambient * texture;
        let diffuse = material.diffuse * texture;
        if diffuse != Vec3::ZERO || material.specular != Vec3::ZERO {
            color += self.direct(s, normal, geometric_normal, view, diffuse, material, ray.time, key, counts);
        }
        if depth >= self.scene.settings.depth {
            return color;
        }
        let mut reflected_weight = material.reflection;
        if material.refraction != Vec3::ZERO {
            // Entering when the ray meets the outside of the surface.
            let eta = if outside { 1.0 / material.index } else { material.index };
            match refract(d, normal, eta) {
                Some(exact) => {
                    let w = weight * material.refraction.max_element();
                    if w >= MINIMUM_WEIGHT {
                        // The bundle is spread only when entering an object.
                        let n = if outside && material.refraction_dispersion > 0.0 { material.refraction_samples.max(1) } else { 1 };
                        let mut sum = Vec3::ZERO;
                        for i in 0..n {
                            let k = key.child(STREAM_REFRACTION + depth, i);
                            let t = if n == 1 {
                                exact
                            } else {
                                bundle_direction(exact, material.refraction_dispersion, i, n, &k, |t| t.dot(geometric_normal) < 0.0)
                            };
                            let child = spawn_ray(s.point, geometric_normal, s.magnitude, t, ray.time);
                            counts.secondary += 1;
                            sum +=
                                self.trace_with_highlight(&child, material.refraction_highlight, material.exponent, depth, w, &k, counts);
                        }
                        color += material.refraction * sum / n as f32;
                    }
                }
                // Total internal reflection: the transmitted energy goes into the mirror ray.
                None => reflected_weight += material.refraction,
            }
        }
        if reflected_weight != Vec3::ZERO {
            let w = weight * reflected_weight.max_element();
            if w >= MINIMUM_WEIGHT {
                let exact = reflect(d, normal);
                let (samples, dispersion) = match self.scene.settings.blurry_reflection {
                    Some(over) if material.reflection != Vec3::ZERO => over,
                    _ => (material.reflection_samples, material.reflection_dispersion),
                };
                let n = if dispersion > 0.0 { samples.max(1) } else { 1 };
                let mut sum = Vec3::ZERO;
                for i in 0..n {
                    let k = key.child(STREAM_REFLECTION + depth, i);
                    let r = if n == 1 { exact } else { bundle_direction(exact, dispersion, i, n, &k, |r| r.dot(geometric_normal) > 0.0) };
                    let child = spawn_ray(s.point, geometric_normal, s.magnitude, r, ray.time);
                    counts.secondary += 1;
                    sum += self.trace_with_highlight(&child, material.reflection_highlight, material.exponent, depth, w, &k, counts);
                }
                color += reflected_weight * sum / n as f32;
            }
        }
        color
    }

    /// Traces a secondary ray and adds `highlight` × the light sources it passes before its
    /// hit: each light whose centre projects on the ray before the hit adds
    /// `highlight · color · max(0, d·L)^exponent` (the Phong lobe of the material around the
    /// ray, so a lamp shows as a bright spot in a mirror ball).
    #[allow(clippy::too_many_arguments)]
    fn trace_with_highlight(
        &self,
        ray: &Ray,
        highlight: f32,
        exponent: f32,
        depth: u32,
        weight: f32,
        key: &SampleKey,
        counts: &mut RayCounts,
    ) -> Vec3 {
        let hit = self.accelerator.intersect(ray);
        let mut color = match &hit {
            None => self.scene.settings.background,
            Some(h) => {
                let surface = self.scene.geometry.surface(ray, h);
                self.shade(ray, &surface, depth + 1, weight, key, counts)
            }
        };
        if highlight > 0.0 {
            let d = ray.direction.normalize();
            let hit_distance = hit.map_or(f32::INFINITY, |h| h.t * ray.direction.length());
            for light in &self.scene.lights {
                let to_light = light.center(ray.time) - ray.origin;
                let along = to_light.dot(d);
                if along <= 0.0 || along >= hit_distance {
                    continue;
                }
                let cosine = along / to_light.length();
                color += highlight * light.color * cosine.powf(exponent);
            }
        }
        color
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::light::{Light, LightShape};

    /// The probes of [`for_each_stratum`]: `probe_count` strata, the rest their complement,
    /// in every row, in every column at the thesis' fractions, a checkerboard at one half.
    #[test]
    fn probes_are_spread_over_every_row_and_column() {
        for n in [4u32, 9, 16, 36, 48, 64, 100] {
            let grid = JitteredGrid::new(n);
            let (rows, columns) = crate::sampling::warp::grid_shape(n);
            for probe_count in 1..=n {
                let mut seen = vec![0u32; n as usize];
                let mut probe_rows = vec![0u32; rows as usize];
                let mut probe_columns = vec![0u32; columns as usize];
                for_each_stratum(grid, n, probe_count, true, |i, row, column| {
                    assert_eq!(i, row * columns + column);
                    // The closed form of the documentation.
                    let k = row * columns + (column + row) % columns;
                    assert!(probe_count == n || u64::from(k) * u64::from(probe_count) % u64::from(n) < u64::from(probe_count));
                    seen[i as usize] += 1;
                    probe_rows[row as usize] += 1;
                    probe_columns[column as usize] += 1;
                });
                assert_eq!(seen.iter().sum::<u32>(), probe_count, "{n} samples, {probe_count} probes");
                for_each_stratum(grid, n, probe_count, false, |i, _, _| seen[i as usize] += 1);
                assert!(seen.iter().all(|&s| s == 1), "{n} samples, {probe_count} probes: not a partition");
                if probe_count >= rows {
                    assert!(probe_rows.iter().all(|&c| c > 0), "{n}/{probe_count}: a row without probes");
                }
                // The fractions the thesis measures (1/8, 1/4, 1/2, 3/4): every column too.
                let thesis_fraction = [8, 4, 2].iter().any(|&d| probe_count * d == n) || 4 * probe_count == 3 * n;
                if thesis_fraction && probe_count >= columns {
                    assert!(probe_columns.iter().all(|&c| c > 0), "{n}/{probe_count}: a column without probes");
                }
            }
        }
        // 24 of 48 (6 × 8): a checkerboard.
        for_each_stratum(JitteredGrid::new(48), 48, 24, true, |_, row, column| assert_eq!((row + column) % 2, 0));
    }

    /// [`evaluate_block`], in the version the processor runs (AVX2 where it has it), gives
    /// the bits of the lanes' loops compiled for the baseline instruction set (this test's
    /// own code), and both the bits of the one-sample [`Shading::unshadowed`] and
    /// [`LightSampler::point`]: every light shape, lights beside, behind and at the point,
    /// specular exponents 0, 1 and 90, full and partial blocks.
    #[test]
    fn the_block_evaluation_gives_the_same_bits_in_every_version() {
        let material = |specular: f32, exponent: f32| Material {
            name: String::new(),
            ambient: Vec3::ZERO,
            diffuse: Vec3::new(0.8, 0.5, 0.2),
            specular: Vec3::splat(specular),
            exponent,
            reflection: Vec3::ZERO,
            reflection_highlight: 0.0,
            reflection_samples: 1,
            reflection_dispersion: 0.0,
            refraction: Vec3::ZERO,
            refraction_highlight: 0.0,
            refraction_samples: 1,
            refraction_dispersion: 0.0,
            index: 1.0,
            texture: None,
        };
        let shapes = [
            LightShape::Sphere { radius: 1.5 },
            LightShape::Square { size: 2.0 },
            LightShape::Rectangle {
                corner: Vec3::new(-1.0, 4.0, -1.0),
                edge_x: Vec3::new(2.0, 0.0, 0.0),
                edge_y: Vec3::new(0.0, 0.5, 2.0),
            },
            LightShape::Point,
        ];
        let positions = [Vec3::new(0.3, 5.0, -0.2), Vec3::new(4.0, 0.2, 0.0), Vec3::new(0.0, -3.0, 0.0), Vec3::ZERO];
        let (mut lanes_checked, mut specular_lanes) = (0, 0);
        for (case, (&shape, &position)) in shapes.iter().cycle().zip(positions.iter().cycle().take(12)).enumerate() {
            let light = Light { shape, color: Vec3::ONE, position, samples: 36, motion: None };
            let sampler = light.sampler(Vec3::ZERO, 0.0);
            for (specular, exponent) in [(0.0, 0.0), (0.6, 0.0), (0.6, 1.0), (0.6, 90.0)] {
                let material = material(specular, exponent);
                let normal = Vec3::new(0.1, 1.0, -0.2).normalize();
                let shading = Shading {
                    point: Vec3::ZERO,
                    normal,
                    view: Vec3::new(0.3, 0.8, 0.5).normalize(),
                    diffuse: material.diffuse,
                    material: &material,
                };
                let key = SampleKey::new(7, 3, case as u32, 11);
                let grid = JitteredGrid::new(36);
                let bundle = Bundle { key: &key, stream: STREAM_SHADOW, grid, sampler: &sampler, shading: &shading };
                for len in [ShadowBatch::CHUNK, 36, 5] {
                    let (mut dispatched, mut baseline) = (SampleBlock::new(), SampleBlock::new());
                    for i in 0..len as u32 {
                        let (row, column) = (i % 36 / grid.columns(), i % 36 % grid.columns());
                        dispatched.push(i, row, column);
                        baseline.push(i, row, column);
                    }
                    evaluate_block(&mut dispatched, &bundle);
                    baseline.evaluate_lanes(&bundle);
                    for lane in 0..len {
                        let bits = |b: &SampleBlock| {
                            (b.target(lane).to_array().map(f32::to_bits), b.visible[lane], b.term(lane).to_array().map(f32::to_bits))
                        };
                        assert_eq!(bits(&dispatched), bits(&baseline), "case {case}, exponent {exponent}, lane {lane} of {len}");
                        let k = key.child(STREAM_SHADOW, lane as u32);
                        let u = grid.sample_in(
                            baseline.row[lane],
                            baseline.column[lane],
                            Vec2::new(k.get(BUNDLE_POINT), k.get(BUNDLE_POINT + 1)),
                        );
                        let target = sampler.point(u);
                        assert_eq!(baseline.target(lane).to_array().map(f32::to_bits), target.to_array().map(f32::to_bits));
                        let one = shading.unshadowed(target);
                        assert_eq!(one.is_some(), baseline.visible[lane]);
                        if let Some(term) = one {
                            assert_eq!(
                                term.to_array().map(f32::to_bits),
                                baseline.term(lane).to_array().map(f32::to_bits),
                                "case {case}, lane {lane}"
                            );
                            specular_lanes += usize::from(specular > 0.0 && baseline.r_dot_v[lane] > 0.0);
                        }
                        lanes_checked += 1;
                    }
                }
            }
        }
        assert!(lanes_checked > 3000 && specular_lanes > 100, "{lanes_checked} lanes, {specular_lanes} with a highlight");
    }
}
