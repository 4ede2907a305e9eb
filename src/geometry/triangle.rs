//! Ray–triangle tests.
//!
//! [`intersect_watertight`] is the test of Woop, Benthin & Wald ("Watertight Ray/Triangle
//! Intersection", JCGT 2013): a ray through a shared edge or vertex of two triangles hits at
//! least one of them, so closed meshes do not leak. It is the reference every backend agrees
//! with.

use glam::Vec3;

use crate::math::Ray;

/// The per-ray part of the watertight test: the axis permutation that makes the
/// direction's largest component z, and the shear that maps the direction onto +z.
#[derive(Clone, Copy, Debug)]
pub struct WatertightRay {
    pub kx: usize,
    pub ky: usize,
    pub kz: usize,
    pub sx: f32,
    pub sy: f32,
    pub sz: f32,
}

impl WatertightRay {
    /// Precomputes the permutation and shear of `direction` (which must not be zero).
    #[must_use]
    #[inline]
    pub fn new(direction: Vec3) -> Self {
        let abs = direction.abs();
        let kz = if abs.x > abs.y && abs.x > abs.z {
            0
        } else if abs.y > abs.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if direction[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let dz = direction[kz];
        Self { kx, ky, kz, sx: direction[kx] / dz, sy: direction[ky] / dz, sz: 1.0 / dz }
    }
}

/// Watertight ray–triangle test: `(t, u, v)` with `t` in (`ray.t_min`, `ray.t_max`) and
/// barycentrics `u` (weight of `b`) and `v` (weight of `c`), or `None`. Back faces are hit
/// too. A degenerate (zero-area) triangle is never hit.
#[must_use]
#[inline]
pub fn intersect_watertight(ray: &Ray, a: Vec3, b: Vec3, c: Vec3) -> Option<(f32, f32, f32)> {
    intersect_watertight_prepared(ray, &WatertightRay::new(ray.direction), a, b, c)
}

/// [`intersect_watertight`] with the per-ray precomputation done once by the caller.
/// Always inlined: called out of line, its `Option` result went through memory (a
/// store-forwarding stall in the kd-tree's leaf loop).
#[must_use]
#[inline(always)]
pub fn intersect_watertight_prepared(ray: &Ray, k: &WatertightRay, a: Vec3, b: Vec3, c: Vec3) -> Option<(f32, f32, f32)> {
    // Permuted by indexing arrays of four (`& 3`: no bounds check, no branch per index;
    // glam's `Vec3` index is a `match`).
    let a = padded(a - ray.origin);
    let b = padded(b - ray.origin);
    let c = padded(c - ray.origin);
    let (kx, ky, kz) = (k.kx & 3, k.ky & 3, k.kz & 3);
    let ax = a[kx] - k.sx * a[kz];
    let ay = a[ky] - k.sy * a[kz];
    let bx = b[kx] - k.sx * b[kz];
    let by = b[ky] - k.sy * b[kz];
    let cx = c[kx] - k.sx * c[kz];
    let cy = c[ky] - k.sy * c[kz];
    let mut u = cx * by - cy * bx;
    let mut v = ax * cy - ay * cx;
    let mut w = bx * ay - by * ax;
    if u == 0.0 || v == 0.0 || w == 0.0 {
        // Exactly on an edge in single precision: decide in double precision.
        u = (f64::from(cx) * f64::from(by) - f64::from(cy) * f64::from(bx)) as f32;
        v = (f64::from(ax) * f64::from(cy) - f64::from(ay) * f64::from(cx)) as f32;
        w = (f64::from(bx) * f64::from(ay) - f64::from(by) * f64::from(ax)) as f32;
    }
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 {
        return None;
    }
    let az = k.sz * a[kz];
    let bz = k.sz * b[kz];
    let cz = k.sz * c[kz];
    let t_scaled = u * az + v * bz + w * cz;
    let inv_det = 1.0 / det;
    let t = t_scaled * inv_det;
    if !(t > ray.t_min && t < ray.t_max) {
        return None;
    }
    // u, v, w are the weights of a, b, c: return those of b and c.
    Some((t, v * inv_det, w * inv_det))
}

/// `[x, y, z, 0]`.
#[inline(always)]
fn padded(p: Vec3) -> [f32; 4] {
    [p.x, p.y, p.z, 0.0]
}

/// Lanes of a [`TriangleBlock`].
pub const BLOCK_LANES: usize = 8;

/// Up to [`BLOCK_LANES`] triangles in structure-of-arrays form, tested at once by
/// [`intersect_watertight_block`]: `corners[vertex][axis][lane]`. Unused lanes repeat a used
/// one (a repeated lane reports the same hit twice, which changes no closest hit).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub struct TriangleBlock {
    pub corners: [[[f32; BLOCK_LANES]; 3]; 3],
}

impl TriangleBlock {
    /// The block of `triangles` (1 to [`BLOCK_LANES`] of them; the last fills the rest).
    ///
    /// # Panics
    /// When `triangles` is empty or longer than [`BLOCK_LANES`].
    #[must_use]
    pub fn new(triangles: &[[Vec3; 3]]) -> Self {
        assert!(!triangles.is_empty() && triangles.len() <= BLOCK_LANES, "1..=8 triangles per block");
        let mut corners = [[[0.0; BLOCK_LANES]; 3]; 3];
        for lane in 0..BLOCK_LANES {
            let t = triangles[lane.min(triangles.len() - 1)];
            for (vertex, p) in t.iter().enumerate() {
                for axis in 0..3 {
                    corners[vertex][axis][lane] = p[axis];
                }
            }
        }
        Self { corners }
    }

    /// The block of the triangles `corners[slot]` for each of `slots` (1 to [`BLOCK_LANES`]
    /// of them; the last fills the rest): [`TriangleBlock::new`] of those triangles.
    ///
    /// # Panics
    /// When `slots` is empty or longer than [`BLOCK_LANES`], or a slot is out of range.
    #[must_use]
    #[inline]
    pub fn gather(corners: &[[Vec3; 3]], slots: &[u32]) -> Self {
        let lanes = block_lanes(corners, slots);
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx") {
                return gather_avx(&lanes);
            }
        }
        gather_portable(&lanes)
    }

    /// The corners of the triangle in `lane`.
    #[must_use]
    #[inline]
    pub fn triangle(&self, lane: usize) -> [Vec3; 3] {
        let c = &self.corners;
        [0, 1, 2].map(|v| Vec3::new(c[v][0][lane], c[v][1][lane], c[v][2][lane]))
    }
}

/// The triangles of a block's lanes: `corners[slot]` for each of `slots`, the last repeated
/// to fill the block.
///
/// # Panics
/// When `slots` is empty or longer than [`BLOCK_LANES`], or a slot is out of range.
#[inline(always)]
fn block_lanes<'a>(corners: &'a [[Vec3; 3]], slots: &[u32]) -> [&'a [Vec3; 3]; BLOCK_LANES] {
    assert!(!slots.is_empty() && slots.len() <= BLOCK_LANES, "1..=8 triangles per block");
    std::array::from_fn(|lane| &corners[slots[lane.min(slots.len() - 1)] as usize])
}

/// [`TriangleBlock::gather`] lane by lane.
fn gather_portable(lanes: &[&[Vec3; 3]; BLOCK_LANES]) -> TriangleBlock {
    let mut block = TriangleBlock { corners: [[[0.0; BLOCK_LANES]; 3]; 3] };
    for (lane, t) in lanes.iter().enumerate() {
        for (vertex, p) in t.iter().enumerate() {
            block.corners[vertex][0][lane] = p.x;
            block.corners[vertex][1][lane] = p.y;
            block.corners[vertex][2][lane] = p.z;
        }
    }
    block
}

/// [`TriangleBlock::gather`] with AVX: each triangle's first eight coordinates in one
/// unaligned load, the 8 × 8 transpose in registers (unpack, shuffle, swap of halves), the
/// ninth coordinates lane by lane, and the block written by whole-vector stores. The stores
/// matter as much as the loads: the block kernel reads the block by vector loads, which a
/// processor cannot forward from the 72 scalar stores of a lane-by-lane gather, so it waits
/// for them to reach the cache.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
fn gather_avx(lanes: &[&[Vec3; 3]; BLOCK_LANES]) -> TriangleBlock {
    // SAFETY: only called after `is_x86_feature_detected!("avx")`.
    unsafe { gather_avx_kernel(lanes) }
}

/// The nine rows of the block of `lanes` in registers, row `3 · vertex + axis` holding that
/// coordinate of the eight lanes' triangles: [`gather_avx`]'s loads and transpose.
///
/// # Safety
/// The processor must have AVX.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn gather_avx_rows(lanes: &[&[Vec3; 3]; BLOCK_LANES]) -> [std::arch::x86_64::__m256; 9] {
    use std::arch::x86_64::{
        __m256, _mm256_loadu_ps, _mm256_permute2f128_ps, _mm256_setr_ps, _mm256_shuffle_ps, _mm256_unpackhi_ps, _mm256_unpacklo_ps,
    };
    // Row `i`: triangle `i`'s a.x, a.y, a.z, b.x, b.y, b.z, c.x, c.y.
    // SAFETY: a `[Vec3; 3]` is nine contiguous `f32`s (`Vec3` is `repr(C)` of three
    // `f32`), so its first eight are in bounds; `loadu` takes any alignment.
    let r: [__m256; BLOCK_LANES] = std::array::from_fn(|i| unsafe { _mm256_loadu_ps(lanes[i].as_ptr().cast::<f32>()) });
    let unpacked: [__m256; BLOCK_LANES] = std::array::from_fn(|i| {
        let (a, b) = (r[i / 2 * 2], r[i / 2 * 2 + 1]);
        if i % 2 == 0 {
            _mm256_unpacklo_ps(a, b)
        } else {
            _mm256_unpackhi_ps(a, b)
        }
    });
    // Quarter `q` of rows 4h..4h+4: columns q and q + 4 of those rows.
    let quarter = |h: usize, q: usize| {
        let (low, high) = (unpacked[4 * h + q / 2], unpacked[4 * h + 2 + q / 2]);
        if q % 2 == 0 {
            _mm256_shuffle_ps::<0x44>(low, high)
        } else {
            _mm256_shuffle_ps::<0xee>(low, high)
        }
    };
    let quarters: [[__m256; 4]; 2] = std::array::from_fn(|h| std::array::from_fn(|q| quarter(h, q)));
    let column = |j: usize| {
        let (first, second) = (quarters[0][j % 4], quarters[1][j % 4]);
        if j < 4 {
            _mm256_permute2f128_ps::<0x20>(first, second)
        } else {
            _mm256_permute2f128_ps::<0x31>(first, second)
        }
    };
    let c = |i: usize| lanes[i][2].z;
    let last = _mm256_setr_ps(c(0), c(1), c(2), c(3), c(4), c(5), c(6), c(7));
    std::array::from_fn(|j| if j < 8 { column(j) } else { last })
}

/// The body of [`gather_avx`]: its rows stored into a block.
///
/// # Safety
/// The processor must have AVX.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn gather_avx_kernel(lanes: &[&[Vec3; 3]; BLOCK_LANES]) -> TriangleBlock {
    use std::arch::x86_64::_mm256_store_ps;
    // SAFETY: the caller has AVX.
    let rows = unsafe { gather_avx_rows(lanes) };
    let mut block = TriangleBlock { corners: [[[0.0; BLOCK_LANES]; 3]; 3] };
    for (j, &value) in rows.iter().enumerate() {
        // SAFETY: `corners[j / 3][j % 3]` is eight `f32`s at a 32-byte boundary
        // (`TriangleBlock` is `align(32)` and each row is 32 bytes).
        unsafe { _mm256_store_ps(block.corners[j / 3][j % 3].as_mut_ptr(), value) };
    }
    block
}

/// The hits of one [`intersect_watertight_block`]: bit `i` of `mask` set when lane `i` is
/// hit at `t[i]` with barycentrics `u[i]`, `v[i]` (the other lanes' values are meaningless).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BlockHits {
    pub mask: u32,
    pub t: [f32; BLOCK_LANES],
    pub u: [f32; BLOCK_LANES],
    pub v: [f32; BLOCK_LANES],
}

/// [`intersect_watertight_prepared`] on every lane of `block`, with bit-identical results:
/// the lanes run the same single-precision operations in the same order (Rust never fuses
/// a multiply and an add), and a lane whose `u`, `v` or `w` is exactly zero is decided by the
/// scalar test itself (its double-precision path). Uses AVX2 intrinsics when the processor
/// has AVX2, else the portable kernel (vectorised for the baseline instruction set).
#[must_use]
#[inline]
pub fn intersect_watertight_block(ray: &Ray, k: &WatertightRay, block: &TriangleBlock) -> BlockHits {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            return block_avx2(ray, k, block);
        }
    }
    block_kernel(ray, k, block)
}

/// [`block_kernel`] in AVX2 intrinsics ([`block_kernel_avx2`]).
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
fn block_avx2(ray: &Ray, k: &WatertightRay, block: &TriangleBlock) -> BlockHits {
    #[target_feature(enable = "avx2")]
    unsafe fn kernel(ray: &Ray, k: &WatertightRay, block: &TriangleBlock) -> BlockHits {
        use std::arch::x86_64::_mm256_load_ps;
        // SAFETY: `corners[j / 3][j % 3]` is eight `f32`s at a 32-byte boundary
        // (`TriangleBlock` is `align(32)` and each row is 32 bytes).
        let rows = std::array::from_fn(|j| unsafe { _mm256_load_ps(block.corners[j / 3][j % 3].as_ptr()) });
        // SAFETY: the caller has AVX2.
        unsafe { block_kernel_avx2(ray, k, &rows, |lane| block.triangle(lane)) }
    }
    // SAFETY: only called after `is_x86_feature_detected!("avx2")`.
    unsafe { kernel(ray, k, block) }
}

/// [`intersect_watertight_block`] of [`TriangleBlock::gather`]`(corners, slots)`, the same
/// hits bit for bit, in one function: the gathered block stays in the kernel's frame (no
/// call, no copy of its 288 bytes, one feature check).
///
/// # Panics
/// As [`TriangleBlock::gather`].
#[must_use]
#[inline]
pub fn intersect_watertight_gathered(ray: &Ray, k: &WatertightRay, corners: &[[Vec3; 3]], slots: &[u32]) -> BlockHits {
    let lanes = block_lanes(corners, slots);
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            return gathered_avx2(ray, k, &lanes);
        }
    }
    block_kernel(ray, k, &gather_portable(&lanes))
}

/// [`intersect_watertight_gathered`] compiled for AVX2: the AVX gather and the AVX2 kernel in
/// one frame, the block in registers.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
fn gathered_avx2(ray: &Ray, k: &WatertightRay, lanes: &[&[Vec3; 3]; BLOCK_LANES]) -> BlockHits {
    #[target_feature(enable = "avx2")]
    unsafe fn kernel(ray: &Ray, k: &WatertightRay, lanes: &[&[Vec3; 3]; BLOCK_LANES]) -> BlockHits {
        // SAFETY: the caller has AVX2 (which implies AVX).
        unsafe { block_kernel_avx2(ray, k, &gather_avx_rows(lanes), |lane| *lanes[lane]) }
    }
    // SAFETY: only called after `is_x86_feature_detected!("avx2")`.
    unsafe { kernel(ray, k, lanes) }
}

/// [`block_kernel`] on a block's rows in registers (row `3 · vertex + axis`), in AVX2
/// intrinsics: each lane runs the single-precision operations of
/// [`intersect_watertight_prepared`] in its order (the comparisons ordered where Rust's are,
/// `!=` unordered), so the hits are [`block_kernel`]'s bit for bit; a lane with an exactly zero
/// edge function is decided by the scalar test of its `triangle(lane)`. Written out rather
/// than left to the vectoriser, which kept the sheared vertices in memory and built the lane
/// masks by horizontal reductions.
///
/// # Safety
/// The processor must have AVX2.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn block_kernel_avx2(
    ray: &Ray,
    k: &WatertightRay,
    rows: &[std::arch::x86_64::__m256; 9],
    triangle: impl Fn(usize) -> [Vec3; 3],
) -> BlockHits {
    use std::arch::x86_64::{__m256, _mm256_mul_ps, _mm256_set1_ps, _mm256_setzero_ps, _mm256_sub_ps};
    let origin = padded(ray.origin);
    let (kx, ky, kz) = (k.kx & 3, k.ky & 3, k.kz & 3);
    let (ox, oy, oz) = (_mm256_set1_ps(origin[kx]), _mm256_set1_ps(origin[ky]), _mm256_set1_ps(origin[kz]));
    let (sx, sy) = (_mm256_set1_ps(k.sx), _mm256_set1_ps(k.sy));
    // Indexed by an axis (`& 3`, no bounds check); the fourth row is never read.
    let by_axis: [[__m256; 4]; 3] =
        std::array::from_fn(|vertex| std::array::from_fn(|axis| if axis < 3 { rows[3 * vertex + axis] } else { _mm256_setzero_ps() }));
    // Sheared x and y and the relative z of each vertex.
    let sheared = |vertex: usize| {
        let p = &by_axis[vertex];
        let rz = _mm256_sub_ps(p[kz], oz);
        (_mm256_sub_ps(_mm256_sub_ps(p[kx], ox), _mm256_mul_ps(sx, rz)), _mm256_sub_ps(_mm256_sub_ps(p[ky], oy), _mm256_mul_ps(sy, rz)), rz)
    };
    // SAFETY: the caller has AVX2.
    let (mut hits, zero_mask) = unsafe {
        sheared_lanes_avx2(
            [sheared(0), sheared(1), sheared(2)],
            _mm256_set1_ps(k.sz),
            _mm256_set1_ps(ray.t_min),
            _mm256_set1_ps(ray.t_max),
            !0,
        )
    };
    hits.decide_by_scalar_test(zero_mask, |lane| {
        let [a, b, c] = triangle(lane);
        intersect_watertight_prepared(ray, k, a, b, c)
    });
    hits
}

/// [`sheared_lanes`] in AVX2 intrinsics, on each vertex's sheared (x, y, z) in registers: the
/// same operations lane by lane, the comparisons ordered (`!=` unordered) as Rust's are, so the
/// same hits and zero mask bit for bit.
///
/// # Safety
/// The processor must have AVX2.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn sheared_lanes_avx2(
    vertices: [(std::arch::x86_64::__m256, std::arch::x86_64::__m256, std::arch::x86_64::__m256); 3],
    sz: std::arch::x86_64::__m256,
    t_min: std::arch::x86_64::__m256,
    t_max: std::arch::x86_64::__m256,
    active: u32,
) -> (BlockHits, u32) {
    use std::arch::x86_64::{
        __m256, _mm256_add_ps, _mm256_and_ps, _mm256_cmp_ps, _mm256_div_ps, _mm256_movemask_ps, _mm256_mul_ps, _mm256_or_ps,
        _mm256_set1_ps, _mm256_setzero_ps, _mm256_storeu_ps, _mm256_sub_ps, _CMP_EQ_OQ, _CMP_GT_OQ, _CMP_LT_OQ, _CMP_NEQ_UQ,
    };
    let [(ax, ay, az), (bx, by, bz), (cx, cy, cz)] = vertices;
    let zero = _mm256_setzero_ps();
    let u = _mm256_sub_ps(_mm256_mul_ps(cx, by), _mm256_mul_ps(cy, bx));
    let v = _mm256_sub_ps(_mm256_mul_ps(ax, cy), _mm256_mul_ps(ay, cx));
    let w = _mm256_sub_ps(_mm256_mul_ps(bx, ay), _mm256_mul_ps(by, ax));
    let any = |a: __m256, b: __m256, c: __m256| _mm256_movemask_ps(_mm256_or_ps(_mm256_or_ps(a, b), c)) as u32;
    let zero_mask = any(_mm256_cmp_ps::<_CMP_EQ_OQ>(u, zero), _mm256_cmp_ps::<_CMP_EQ_OQ>(v, zero), _mm256_cmp_ps::<_CMP_EQ_OQ>(w, zero));
    let negative = any(_mm256_cmp_ps::<_CMP_LT_OQ>(u, zero), _mm256_cmp_ps::<_CMP_LT_OQ>(v, zero), _mm256_cmp_ps::<_CMP_LT_OQ>(w, zero));
    let positive = any(_mm256_cmp_ps::<_CMP_GT_OQ>(u, zero), _mm256_cmp_ps::<_CMP_GT_OQ>(v, zero), _mm256_cmp_ps::<_CMP_GT_OQ>(w, zero));
    let active = active & ((1 << BLOCK_LANES) - 1);
    let zero_mask = zero_mask & active;
    let inside_mask = !(zero_mask | (negative & positive)) & active;
    let mut hits = BlockHits::default();
    if inside_mask != 0 {
        let det = _mm256_add_ps(_mm256_add_ps(u, v), w);
        let t_scaled = _mm256_add_ps(
            _mm256_add_ps(_mm256_mul_ps(u, _mm256_mul_ps(sz, az)), _mm256_mul_ps(v, _mm256_mul_ps(sz, bz))),
            _mm256_mul_ps(w, _mm256_mul_ps(sz, cz)),
        );
        let inverse_det = _mm256_div_ps(_mm256_set1_ps(1.0), det);
        let t = _mm256_mul_ps(t_scaled, inverse_det);
        let ok = _mm256_and_ps(
            _mm256_and_ps(_mm256_cmp_ps::<_CMP_NEQ_UQ>(det, zero), _mm256_cmp_ps::<_CMP_GT_OQ>(t, t_min)),
            _mm256_cmp_ps::<_CMP_LT_OQ>(t, t_max),
        );
        // SAFETY: each array is eight `f32`s; `storeu` takes any alignment.
        unsafe {
            _mm256_storeu_ps(hits.t.as_mut_ptr(), t);
            _mm256_storeu_ps(hits.u.as_mut_ptr(), _mm256_mul_ps(v, inverse_det));
            _mm256_storeu_ps(hits.v.as_mut_ptr(), _mm256_mul_ps(w, inverse_det));
        }
        hits.mask = _mm256_movemask_ps(ok) as u32 & inside_mask;
    }
    (hits, zero_mask)
}

/// The lane-parallel watertight test, written as loops over the lanes that the compiler
/// vectorises; every lane computes exactly what [`intersect_watertight_prepared`] does.
#[inline(always)]
#[allow(clippy::needless_range_loop)] // lane loops over parallel arrays, meant to vectorise
fn block_kernel(ray: &Ray, k: &WatertightRay, block: &TriangleBlock) -> BlockHits {
    const N: usize = BLOCK_LANES;
    let o = ray.origin;
    let (ox, oy, oz) = (o[k.kx], o[k.ky], o[k.kz]);
    let (sx, sy, sz) = (k.sx, k.sy, k.sz);
    // Sheared x and y and the relative z of the three vertices.
    let mut x = [[0.0f32; N]; 3];
    let mut y = [[0.0f32; N]; 3];
    let mut z = [[0.0f32; N]; 3];
    for vertex in 0..3 {
        let p = &block.corners[vertex];
        let (px, py, pz) = (&p[k.kx], &p[k.ky], &p[k.kz]);
        for i in 0..N {
            let rz = pz[i] - oz;
            z[vertex][i] = rz;
            x[vertex][i] = (px[i] - ox) - sx * rz;
            y[vertex][i] = (py[i] - oy) - sy * rz;
        }
    }
    let (mut hits, zero_mask) = sheared_lanes(&x, &y, &z, &[sz; N], &[ray.t_min; N], &[ray.t_max; N], !0);
    hits.decide_by_scalar_test(zero_mask, |lane| {
        let [a, b, c] = block.triangle(lane);
        intersect_watertight_prepared(ray, k, a, b, c)
    });
    hits
}

impl BlockHits {
    /// Sets lanes of `lanes` (bits) to `test(lane)`'s hit, where it has one: the scalar test
    /// of the lanes the vectorised one cannot decide.
    #[inline(always)]
    fn decide_by_scalar_test(&mut self, lanes: u32, test: impl Fn(usize) -> Option<(f32, f32, f32)>) {
        let mut rest = lanes;
        while rest != 0 {
            let lane = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            if let Some((t, u, v)) = test(lane) {
                self.mask |= 1 << lane;
                self.t[lane] = t;
                self.u[lane] = u;
                self.v[lane] = v;
            }
        }
    }
}

/// The second half of the watertight test on [`BLOCK_LANES`] lanes, shared by the block and
/// the packet kernels: from each lane's sheared vertices (`x`, `y`, and `z` relative to the
/// origin, `[vertex][lane]`), its `sz` and its interval (`t_min`, `t_max`), the hits of the
/// lanes of `active` whose edge functions are all non-zero, and the mask of the lanes of
/// `active` where one is exactly zero, which the caller decides by the scalar test. Each lane
/// computes exactly what [`intersect_watertight_prepared`] does.
#[inline(always)]
#[allow(clippy::needless_range_loop)] // lane loops over parallel arrays, meant to vectorise
fn sheared_lanes(
    x: &[[f32; BLOCK_LANES]; 3],
    y: &[[f32; BLOCK_LANES]; 3],
    z: &[[f32; BLOCK_LANES]; 3],
    sz: &[f32; BLOCK_LANES],
    t_min: &[f32; BLOCK_LANES],
    t_max: &[f32; BLOCK_LANES],
    active: u32,
) -> (BlockHits, u32) {
    const N: usize = BLOCK_LANES;
    let [ax, bx, cx] = x;
    let [ay, by, cy] = y;
    let mut u = [0.0f32; N];
    let mut v = [0.0f32; N];
    let mut w = [0.0f32; N];
    // Masks built in the lane loop itself (a compare and a move-mask), not from arrays of
    // `bool`.
    let mut zero_mask = 0u32;
    let mut inside_mask = 0u32;
    for i in 0..N {
        u[i] = cx[i] * by[i] - cy[i] * bx[i];
        v[i] = ax[i] * cy[i] - ay[i] * cx[i];
        w[i] = bx[i] * ay[i] - by[i] * ax[i];
        let zero = (u[i] == 0.0) | (v[i] == 0.0) | (w[i] == 0.0);
        let negative = (u[i] < 0.0) | (v[i] < 0.0) | (w[i] < 0.0);
        let positive = (u[i] > 0.0) | (v[i] > 0.0) | (w[i] > 0.0);
        zero_mask |= u32::from(zero) << i;
        inside_mask |= u32::from(!zero & !(negative & positive)) << i;
    }
    let zero_mask = zero_mask & active;
    let inside_mask = inside_mask & active;
    let mut hits = BlockHits::default();
    if inside_mask != 0 {
        let [az, bz, cz] = z;
        let mut ok = 0u32;
        for i in 0..N {
            let det = u[i] + v[i] + w[i];
            let t_scaled = u[i] * (sz[i] * az[i]) + v[i] * (sz[i] * bz[i]) + w[i] * (sz[i] * cz[i]);
            let inv_det = 1.0 / det;
            let t = t_scaled * inv_det;
            hits.t[i] = t;
            hits.u[i] = v[i] * inv_det;
            hits.v[i] = w[i] * inv_det;
            ok |= u32::from((det != 0.0) & (t > t_min[i]) & (t < t_max[i])) << i;
        }
        hits.mask = ok & inside_mask;
    }
    (hits, zero_mask)
}

/// Up to [`BLOCK_LANES`] rays sharing the watertight test's axis permutation, in
/// structure-of-arrays form, for [`intersect_watertight_packet`]: lane `i` is a ray's origin,
/// its [`WatertightRay`] shear and its interval (`t_max` updated by the caller as hits are
/// found).
#[derive(Clone, Copy, Debug)]
pub struct WatertightPacket {
    pub kx: usize,
    pub ky: usize,
    pub kz: usize,
    /// `origin[axis][lane]`, world axes.
    pub origin: [[f32; BLOCK_LANES]; 3],
    pub sx: [f32; BLOCK_LANES],
    pub sy: [f32; BLOCK_LANES],
    pub sz: [f32; BLOCK_LANES],
    pub t_min: [f32; BLOCK_LANES],
    pub t_max: [f32; BLOCK_LANES],
}

impl WatertightPacket {
    /// The packet of `rays` (at most [`BLOCK_LANES`]) with their precomputations `k`; lanes
    /// beyond them repeat the first. `None` when the rays' permutations differ (or there is
    /// no ray).
    #[must_use]
    pub fn new(rays: &[Ray], k: &[WatertightRay]) -> Option<Self> {
        let first = k.first()?;
        if rays.len() > BLOCK_LANES
            || k.len() < rays.len()
            || k[..rays.len()].iter().any(|r| (r.kx, r.ky, r.kz) != (first.kx, first.ky, first.kz))
        {
            return None;
        }
        let lane = |i: usize| i.min(rays.len() - 1);
        Some(Self {
            kx: first.kx,
            ky: first.ky,
            kz: first.kz,
            origin: std::array::from_fn(|axis| std::array::from_fn(|i| rays[lane(i)].origin[axis])),
            sx: std::array::from_fn(|i| k[lane(i)].sx),
            sy: std::array::from_fn(|i| k[lane(i)].sy),
            sz: std::array::from_fn(|i| k[lane(i)].sz),
            t_min: std::array::from_fn(|i| rays[lane(i)].t_min),
            t_max: std::array::from_fn(|i| rays[lane(i)].t_max),
        })
    }

    /// Lane `lane` as a ray and its precomputation, for [`intersect_watertight_prepared`]
    /// (which reads the origin and the interval, not the direction).
    fn lane(&self, lane: usize) -> (Ray, WatertightRay) {
        let origin = Vec3::new(self.origin[0][lane], self.origin[1][lane], self.origin[2][lane]);
        let ray = Ray { origin, direction: Vec3::ZERO, t_min: self.t_min[lane], t_max: self.t_max[lane], time: 0.0 };
        (ray, WatertightRay { kx: self.kx, ky: self.ky, kz: self.kz, sx: self.sx[lane], sy: self.sy[lane], sz: self.sz[lane] })
    }
}

/// [`intersect_watertight_prepared`] of triangle (`a`, `b`, `c`) for every lane of `packet`
/// whose bit is set in `active`, with bit-identical results (the same single-precision
/// operations in the same order in each lane; a lane whose `u`, `v` or `w` is exactly zero is
/// decided by the scalar test itself). The hits' mask has only `active` bits. Uses AVX2 when
/// the processor has it, as [`intersect_watertight_block`].
#[must_use]
#[inline]
pub fn intersect_watertight_packet(packet: &WatertightPacket, active: u32, a: Vec3, b: Vec3, c: Vec3) -> BlockHits {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            return packet_avx2(packet, active, [a, b, c]);
        }
    }
    packet_kernel(packet, active, [a, b, c])
}

/// [`packet_kernel`] in AVX2 intrinsics ([`sheared_lanes_avx2`]).
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
fn packet_avx2(packet: &WatertightPacket, active: u32, triangle: [Vec3; 3]) -> BlockHits {
    #[target_feature(enable = "avx2")]
    unsafe fn kernel(packet: &WatertightPacket, active: u32, triangle: [Vec3; 3]) -> BlockHits {
        use std::arch::x86_64::{_mm256_loadu_ps, _mm256_mul_ps, _mm256_set1_ps, _mm256_sub_ps};
        // SAFETY (every load): each array is eight `f32`s; `loadu` takes any alignment.
        let lanes = |values: &[f32; BLOCK_LANES]| unsafe { _mm256_loadu_ps(values.as_ptr()) };
        let (kx, ky, kz) = (packet.kx & 3, packet.ky & 3, packet.kz & 3);
        let (ox, oy, oz) = (lanes(&packet.origin[kx.min(2)]), lanes(&packet.origin[ky.min(2)]), lanes(&packet.origin[kz.min(2)]));
        let (sx, sy) = (lanes(&packet.sx), lanes(&packet.sy));
        // As `packet_kernel`: the vertex's coordinate minus each lane's origin.
        let sheared = |p: Vec3| {
            let p = padded(p);
            let rz = _mm256_sub_ps(_mm256_set1_ps(p[kz]), oz);
            let x = _mm256_sub_ps(_mm256_sub_ps(_mm256_set1_ps(p[kx]), ox), _mm256_mul_ps(sx, rz));
            let y = _mm256_sub_ps(_mm256_sub_ps(_mm256_set1_ps(p[ky]), oy), _mm256_mul_ps(sy, rz));
            (x, y, rz)
        };
        // SAFETY: the caller has AVX2.
        let (mut hits, zero_mask) =
            unsafe { sheared_lanes_avx2(triangle.map(sheared), lanes(&packet.sz), lanes(&packet.t_min), lanes(&packet.t_max), active) };
        hits.decide_by_scalar_test(zero_mask, |lane| {
            let (ray, k) = packet.lane(lane);
            intersect_watertight_prepared(&ray, &k, triangle[0], triangle[1], triangle[2])
        });
        hits
    }
    // SAFETY: only called after `is_x86_feature_detected!("avx2")`.
    unsafe { kernel(packet, active, triangle) }
}

/// The ray-parallel watertight test: [`block_kernel`] with one triangle and the rays in the
/// lanes.
#[inline(always)]
#[allow(clippy::needless_range_loop)] // lane loops over parallel arrays, meant to vectorise
fn packet_kernel(packet: &WatertightPacket, active: u32, triangle: [Vec3; 3]) -> BlockHits {
    const N: usize = BLOCK_LANES;
    let (kx, ky, kz) = (packet.kx & 3, packet.ky & 3, packet.kz & 3);
    let (ox, oy, oz) = (&packet.origin[kx.min(2)], &packet.origin[ky.min(2)], &packet.origin[kz.min(2)]);
    let mut x = [[0.0f32; N]; 3];
    let mut y = [[0.0f32; N]; 3];
    let mut z = [[0.0f32; N]; 3];
    for (vertex, p) in triangle.iter().enumerate() {
        let p = padded(*p);
        let (px, py, pz) = (p[kx], p[ky], p[kz]);
        for i in 0..N {
            let rz = pz - oz[i];
            z[vertex][i] = rz;
            x[vertex][i] = (px - ox[i]) - packet.sx[i] * rz;
            y[vertex][i] = (py - oy[i]) - packet.sy[i] * rz;
        }
    }
    let (mut hits, zero_mask) = sheared_lanes(&x, &y, &z, &packet.sz, &packet.t_min, &packet.t_max, active);
    hits.decide_by_scalar_test(zero_mask, |lane| {
        let (ray, k) = packet.lane(lane);
        intersect_watertight_prepared(&ray, &k, triangle[0], triangle[1], triangle[2])
    });
    hits
}

/// The per-triangle coefficients of the original's projection test (after Badouel 1990 and
/// Wald's "TriAccel"): the plane, normalised so that its dominant axis `k` has coefficient
/// 1, and the 2D barycentric solve in the coordinate plane that drops `k`, folded into two
/// affine functions so that a test costs one division (for `t`) and no other.
///
/// Built by [`ProjectionTriangle::new`]; tested by [`intersect_projection`]. Unlike the
/// watertight test it is not watertight: a ray through a shared edge may miss both
/// triangles by rounding.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProjectionTriangle {
    /// Plane: `p[k] + n_u·p[u] + n_v·p[v] = n_d` (with `u = (k+1) % 3`, `v = (k+2) % 3`).
    pub n_u: f32,
    pub n_v: f32,
    pub n_d: f32,
    /// Weight of the second vertex: `β = b_u·h_u + b_v·h_v + b_d` at the hit point `h`.
    pub b_u: f32,
    pub b_v: f32,
    pub b_d: f32,
    /// Weight of the third vertex: `γ = c_u·h_u + c_v·h_v + c_d`.
    pub c_u: f32,
    pub c_v: f32,
    pub c_d: f32,
    /// The dropped (dominant normal) axis 0, 1 or 2; 3 marks a degenerate triangle that is
    /// never hit.
    pub k: u32,
}

impl ProjectionTriangle {
    /// Precomputes the coefficients of triangle (`a`, `b`, `c`). The computation is done in
    /// double precision and rounded once. A triangle whose projected area is zero (or whose
    /// coordinates are not finite) gets `k = 3` and is never hit.
    #[must_use]
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN-rejecting on purpose
    pub fn new(a: Vec3, b: Vec3, c: Vec3) -> Self {
        let degenerate = Self { n_u: 0.0, n_v: 0.0, n_d: 0.0, b_u: 0.0, b_v: 0.0, b_d: 0.0, c_u: 0.0, c_v: 0.0, c_d: 0.0, k: 3 };
        let a = a.as_dvec3();
        let b = b.as_dvec3();
        let c = c.as_dvec3();
        let e1 = b - a;
        let e2 = c - a;
        let n = e1.cross(e2);
        let abs = n.abs();
        let k = if abs.x >= abs.y && abs.x >= abs.z {
            0
        } else if abs.y >= abs.z {
            1
        } else {
            2
        };
        if !(abs[k] > 0.0) || !n.is_finite() || !a.is_finite() {
            return degenerate;
        }
        let u = (k + 1) % 3;
        let v = (k + 2) % 3;
        let n_u = n[u] / n[k];
        let n_v = n[v] / n[k];
        let n_d = a[k] + n_u * a[u] + n_v * a[v];
        // β·e1 + γ·e2 = h − a in the (u, v) plane.
        let det = e1[u] * e2[v] - e1[v] * e2[u];
        if det == 0.0 || !det.is_finite() {
            return degenerate;
        }
        let b_u = e2[v] / det;
        let b_v = -e2[u] / det;
        let b_d = -(b_u * a[u] + b_v * a[v]);
        let c_u = -e1[v] / det;
        let c_v = e1[u] / det;
        let c_d = -(c_u * a[u] + c_v * a[v]);
        Self {
            n_u: n_u as f32,
            n_v: n_v as f32,
            n_d: n_d as f32,
            b_u: b_u as f32,
            b_v: b_v as f32,
            b_d: b_d as f32,
            c_u: c_u as f32,
            c_v: c_v as f32,
            c_d: c_d as f32,
            k: k as u32,
        }
    }
}

/// The original's projection test against precomputed coefficients: intersect the plane,
/// project the hit onto the coordinate plane that drops the normal's dominant axis and
/// accept when `β ≥ 0`, `γ ≥ 0`, `β + γ ≤ 1`. Returns `(t, u, v)` with `t` in
/// (`ray.t_min`, `ray.t_max`), `u = β` the weight of the second vertex and `v = γ` that of
/// the third, the convention of [`intersect_watertight`]. Back faces are hit; a ray parallel
/// to the plane never hits.
#[must_use]
#[inline]
#[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN-rejecting on purpose
pub fn intersect_projection(ray: &Ray, tri: &ProjectionTriangle) -> Option<(f32, f32, f32)> {
    let (k, u, v) = match tri.k {
        0 => (0, 1, 2),
        1 => (1, 2, 0),
        2 => (2, 0, 1),
        _ => return None,
    };
    let o = ray.origin;
    let d = ray.direction;
    let denominator = d[k] + tri.n_u * d[u] + tri.n_v * d[v];
    let numerator = tri.n_d - o[k] - tri.n_u * o[u] - tri.n_v * o[v];
    let t = numerator / denominator;
    // Also rejects NaN (a ray in the plane, or parallel to it).
    if !(t > ray.t_min && t < ray.t_max) {
        return None;
    }
    let h_u = o[u] + t * d[u];
    let h_v = o[v] + t * d[v];
    let beta = tri.b_u * h_u + tri.b_v * h_v + tri.b_d;
    if !(beta >= 0.0) {
        return None;
    }
    let gamma = tri.c_u * h_u + tri.c_v * h_v + tri.c_d;
    if !(gamma >= 0.0) || beta + gamma > 1.0 {
        return None;
    }
    Some((t, beta, gamma))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_and_watertight_agree_inside_a_triangle() {
        let (a, b, c) = (Vec3::new(0.0, 0.0, 1.0), Vec3::new(2.0, 0.0, 1.5), Vec3::new(0.0, 3.0, 0.5));
        let p = ProjectionTriangle::new(a, b, c);
        let mut checked = 0;
        for i in 0..20 {
            for j in 0..20 {
                let target = Vec3::new(0.1 * i as f32, 0.15 * j as f32, 0.0);
                let ray = Ray::new(target + Vec3::new(0.3, -0.2, 5.0), Vec3::new(-0.3, 0.2, -5.0));
                let w = intersect_watertight(&ray, a, b, c);
                let q = intersect_projection(&ray, &p);
                match (w, q) {
                    (Some(w), Some(q)) => {
                        assert!((w.0 - q.0).abs() <= 1e-5 * w.0, "{w:?} {q:?}");
                        assert!((w.1 - q.1).abs() <= 1e-5 && (w.2 - q.2).abs() <= 1e-5, "{w:?} {q:?}");
                        checked += 1;
                    }
                    (None, None) => {}
                    (w, q) => {
                        // Only allowed on an edge.
                        let (_, u, v) = w.or(q).unwrap();
                        assert!(u.min(v).min(1.0 - u - v) < 1e-5, "{w:?} {q:?}");
                    }
                }
            }
        }
        assert!(checked > 50);
    }

    /// Asserts that every lane of `block` answers `ray` exactly as the scalar test does,
    /// through the dispatching test, the portable kernel and the fused gather and test of
    /// `triangles` (the block's); returns the lanes hit.
    fn assert_block_matches(ray: &Ray, block: &TriangleBlock, triangles: &[[Vec3; 3]]) -> u32 {
        let k = WatertightRay::new(ray.direction);
        let simd = intersect_watertight_block(ray, &k, block);
        let portable = block_kernel(ray, &k, block);
        let slots: Vec<u32> = (0..triangles.len() as u32).collect();
        let gathered = intersect_watertight_gathered(ray, &k, triangles, &slots);
        for hits in [simd, portable, gathered] {
            assert_eq!(hits.mask, simd.mask, "{ray:?}");
            for lane in 0..BLOCK_LANES {
                let [a, b, c] = block.triangle(lane);
                let scalar = intersect_watertight_prepared(ray, &k, a, b, c);
                let lane_hit = (hits.mask >> lane & 1 == 1).then(|| (hits.t[lane], hits.u[lane], hits.v[lane]));
                let bits = |h: Option<(f32, f32, f32)>| h.map(|(t, u, v)| (t.to_bits(), u.to_bits(), v.to_bits()));
                assert_eq!(bits(lane_hit), bits(scalar), "lane {lane} of {ray:?} against {:?}", [a, b, c]);
            }
        }
        simd.mask
    }

    #[test]
    fn the_packet_test_equals_the_scalar_test_bit_for_bit() {
        let mut rng = crate::testkit::scenes::TestRng::new(4242);
        let (mut hit_lanes, mut edge_lanes) = (0usize, 0usize);
        for round in 0..3000 {
            // Random, integer-cornered (exact zeros) and, now and then, degenerate triangles.
            let integer = round % 3 == 1;
            let mut tri = [rng.point_in_cube(2.0), rng.point_in_cube(2.0), rng.point_in_cube(2.0)];
            if integer {
                tri = tri.map(|p| (p * 2.0).round());
            }
            if round % 97 == 0 {
                tri[2] = tri[1];
            }
            // Up to eight rays from about one point at the triangle's vertices, edges and inside.
            let base = if integer { rng.point_in_cube(4.0).round() } else { rng.point_in_cube(4.0) };
            let mut rays = Vec::new();
            for _ in 0..BLOCK_LANES {
                let (b1, b2) = (rng.next_f32(), rng.next_f32());
                let target = match rng.below(4) {
                    0 => tri[rng.below(3)],
                    1 => tri[rng.below(3)].lerp(tri[rng.below(3)], (b1 * 8.0).round() / 8.0),
                    2 => tri[0] + (tri[1] - tri[0]) * b1 * 0.5 + (tri[2] - tri[0]) * b2 * 0.5,
                    _ => rng.point_in_cube(2.5),
                };
                let origin = if integer { base } else { base + rng.point_in_cube(0.01) };
                let mut ray = Ray::new(origin, target - origin);
                if rng.below(4) == 0 {
                    ray.t_min = rng.range(0.0, 0.9);
                    ray.t_max = rng.range(0.9, 1.1);
                }
                if ray.direction != Vec3::ZERO {
                    rays.push(ray);
                }
            }
            let Some(first) = rays.first().map(|r| WatertightRay::new(r.direction)) else { continue };
            // The rays that share the first one's permutation.
            rays.retain(|r| {
                let k = WatertightRay::new(r.direction);
                (k.kx, k.ky, k.kz) == (first.kx, first.ky, first.kz)
            });
            let k: Vec<WatertightRay> = rays.iter().map(|r| WatertightRay::new(r.direction)).collect();
            let packet = WatertightPacket::new(&rays, &k).expect("one permutation");
            let active = (rng.below(256) as u32 | 1) & ((1 << rays.len()) - 1);
            let [a, b, c] = tri;
            for hits in [intersect_watertight_packet(&packet, active, a, b, c), packet_kernel(&packet, active, tri)] {
                assert_eq!(hits.mask & !active, 0, "{rays:?}");
                for (lane, (ray, k)) in rays.iter().zip(&k).enumerate() {
                    let scalar = if active >> lane & 1 == 1 { intersect_watertight_prepared(ray, k, a, b, c) } else { None };
                    let lane_hit = (hits.mask >> lane & 1 == 1).then(|| (hits.t[lane], hits.u[lane], hits.v[lane]));
                    let bits = |h: Option<(f32, f32, f32)>| h.map(|(t, u, v)| (t.to_bits(), u.to_bits(), v.to_bits()));
                    assert_eq!(bits(lane_hit), bits(scalar), "lane {lane} of {ray:?} against {tri:?}");
                }
            }
            for (lane, (ray, k)) in rays.iter().zip(&k).enumerate() {
                hit_lanes += usize::from(active >> lane & 1 == 1 && intersect_watertight_prepared(ray, k, a, b, c).is_some());
                let [a, b, c] = tri.map(|p| p - ray.origin);
                let sheared = |p: Vec3| (p[k.kx] - k.sx * p[k.kz], p[k.ky] - k.sy * p[k.kz]);
                let ((ax, ay), (bx, by), (cx, cy)) = (sheared(a), sheared(b), sheared(c));
                edge_lanes += usize::from(cx * by - cy * bx == 0.0 || ax * cy - ay * cx == 0.0 || bx * ay - by * ax == 0.0);
            }
        }
        // The cases meant to be covered were: many hits, many lanes on the double path.
        assert!(hit_lanes > 3_000 && edge_lanes > 1_000, "{hit_lanes} hits, {edge_lanes} lanes with a zero");
    }

    #[test]
    fn the_block_test_equals_the_scalar_test_bit_for_bit() {
        let mut rng = crate::testkit::scenes::TestRng::new(12345);
        let mut hit_lanes = 0usize;
        let mut edge_lanes = 0usize;
        for round in 0..4000 {
            // Triangles: random, slivers, shared edges (a strip), integer corners (exact zeros),
            // a degenerate one; 1 to 8 per block.
            let count = 1 + rng.below(BLOCK_LANES);
            let mut tris: Vec<[Vec3; 3]> = Vec::new();
            let integer = round % 4 == 1;
            for i in 0..count {
                let mut t = [rng.point_in_cube(2.0), rng.point_in_cube(2.0), rng.point_in_cube(2.0)];
                if integer {
                    t = t.map(|p| (p * 2.0).round());
                }
                match i % 4 {
                    1 => t[2] = t[0] + (t[1] - t[0]) * 0.5 + rng.point_in_cube(1e-3),
                    2 if i > 0 => t = [tris[i - 1][1], tris[i - 1][2], t[2]],
                    _ => {}
                }
                if round % 97 == 0 && i == 0 {
                    t[2] = t[1];
                }
                tris.push(t);
            }
            let block = TriangleBlock::new(&tris);
            for _ in 0..8 {
                let tri = tris[rng.below(count)];
                let (b1, b2) = (rng.next_f32(), rng.next_f32());
                let target = match rng.below(6) {
                    0 => tri[rng.below(3)],
                    1 => tri[0].lerp(tri[1], b1),
                    2 => tri[1].lerp(tri[2], b1),
                    3 => tri[2].lerp(tri[0], (b1 * 8.0).round() / 8.0),
                    4 => tri[0] + (tri[1] - tri[0]) * b1 * 0.5 + (tri[2] - tri[0]) * b2 * 0.5,
                    _ => rng.point_in_cube(2.5),
                };
                let mut origin = if integer { rng.point_in_cube(4.0).round() } else { rng.point_in_cube(4.0) };
                let mut direction = target - origin;
                match rng.below(5) {
                    // ±0 components, axis-parallel rays.
                    0 => direction[rng.below(3)] = if rng.next_f32() < 0.5 { 0.0 } else { -0.0 },
                    1 => {
                        let keep = rng.below(3);
                        for axis in 0..3 {
                            if axis != keep {
                                direction[axis] = if rng.next_f32() < 0.5 { 0.0 } else { -0.0 };
                            }
                        }
                        origin = target - direction;
                    }
                    // In the triangle's plane (parallel to it).
                    2 => {
                        origin = tri[0];
                        direction = tri[1] - tri[0] + (tri[2] - tri[0]) * b1;
                    }
                    _ => {}
                }
                if direction == Vec3::ZERO || !direction.is_finite() {
                    continue;
                }
                let mut ray = Ray::new(origin, direction);
                if rng.below(4) == 0 {
                    ray.t_min = rng.range(0.0, 0.9);
                    ray.t_max = rng.range(0.9, 1.1);
                }
                let mask = assert_block_matches(&ray, &block, &tris);
                hit_lanes += mask.count_ones() as usize;
                let k = WatertightRay::new(ray.direction);
                edge_lanes += (0..BLOCK_LANES)
                    .filter(|&lane| {
                        let [a, b, c] = block.triangle(lane).map(|p| p - ray.origin);
                        let sx = |p: Vec3| (p[k.kx] - k.sx * p[k.kz], p[k.ky] - k.sy * p[k.kz]);
                        let ((ax, ay), (bx, by), (cx, cy)) = (sx(a), sx(b), sx(c));
                        cx * by - cy * bx == 0.0 || ax * cy - ay * cx == 0.0 || bx * ay - by * ax == 0.0
                    })
                    .count();
            }
        }
        // The cases meant to be covered were: many hits, many lanes on the double path.
        assert!(hit_lanes > 20_000 && edge_lanes > 2_000, "{hit_lanes} hits, {edge_lanes} lanes with a zero");
    }

    #[test]
    fn a_gathered_block_is_the_block_of_its_triangles() {
        let mut rng = crate::testkit::scenes::TestRng::new(9);
        let corners: Vec<[Vec3; 3]> = (0..40).map(|_| [rng.point_in_cube(1.0), rng.point_in_cube(1.0), rng.point_in_cube(1.0)]).collect();
        let mut hits = 0;
        for round in 0..200 {
            let count = round % BLOCK_LANES + 1;
            // The last triangle too: its ninth coordinate ends the array.
            let slots: Vec<u32> =
                (0..count).map(|lane| if lane == 0 && round % 3 == 0 { 39 } else { rng.below(corners.len()) as u32 }).collect();
            let triangles: Vec<[Vec3; 3]> = slots.iter().map(|&s| corners[s as usize]).collect();
            let expected = TriangleBlock::new(&triangles);
            assert_eq!(TriangleBlock::gather(&corners, &slots), expected, "{slots:?}");
            // Each implementation, whichever `gather` picks here.
            let lanes: [&[Vec3; 3]; BLOCK_LANES] = std::array::from_fn(|lane| &corners[slots[lane.min(count - 1)] as usize]);
            assert_eq!(gather_portable(&lanes), expected, "{slots:?}");
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx") {
                assert_eq!(gather_avx(&lanes), expected, "{slots:?}");
            }
            // The fused gather and test answers as the test of the gathered block, bit for
            // bit: rays aimed at a lane's centroid, so that lanes are hit.
            for triangle in &triangles {
                let target = triangle.iter().copied().sum::<Vec3>() / 3.0;
                let origin = rng.point_in_cube(3.0);
                let ray = Ray::new(origin, target - origin);
                let k = WatertightRay::new(ray.direction);
                let fused = intersect_watertight_gathered(&ray, &k, &corners, &slots);
                let (separate, portable) = (intersect_watertight_block(&ray, &k, &expected), block_kernel(&ray, &k, &expected));
                for other in [separate, portable] {
                    assert_eq!(fused.mask, other.mask, "{slots:?} {ray:?}");
                    let bits = |h: &BlockHits, lane: usize| (h.t[lane].to_bits(), h.u[lane].to_bits(), h.v[lane].to_bits());
                    for lane in (0..BLOCK_LANES).filter(|lane| fused.mask >> lane & 1 == 1) {
                        assert_eq!(bits(&fused, lane), bits(&other, lane), "lane {lane} of {slots:?}");
                    }
                }
                hits += fused.mask.count_ones();
            }
        }
        assert!(hits > 200, "{hits} lanes hit");
    }

    #[test]
    fn degenerate_triangle_is_never_hit_by_the_projection_test() {
        let a = Vec3::new(1.0, 1.0, 1.0);
        let p = ProjectionTriangle::new(a, a, Vec3::new(2.0, 2.0, 2.0));
        assert_eq!(p.k, 3);
        assert!(intersect_projection(&Ray::new(Vec3::ZERO, Vec3::ONE), &p).is_none());
    }
}
