//! One conformance suite for every accelerator: ray generators for the hard cases and a
//! ray-by-ray comparison of a candidate backend against a reference (normally
//! [`crate::accel::list::ListAccelerator`]) that tells real disagreements from the
//! legitimate ones.
//!
//! A difference between two backends is one of
//! * a **tie**: both report a hit at the same `t` (within [`Tolerances::relative_t`]) on
//!   different primitives, e.g. coincident triangles or two triangles meeting at an edge;
//! * an **edge** case: a reported hit point lies within [`Tolerances::barycentric_edge`]
//!   (in barycentric terms) of an edge of its triangle, grazes a sphere (line-to-centre
//!   distance within that relative tolerance of the radius), comes from a ray running
//!   (nearly) inside the triangle's plane ([`Tolerances::grazing_cosine`]), lies at the
//!   ray's origin ([`Tolerances::near_origin`]) or at `t` within tolerance of the ray's
//!   `t_min` or `t_max` — places where exact tests legitimately round differently;
//! * a **mismatch**: anything else. A correct backend has none.
//!
//! Both queries are compared: closest hit ([`Accelerator::intersect`]) and occlusion
//! ([`Accelerator::occluded`]).

// `!(x > 0.0)` is meant: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::accel::Accelerator;
use crate::geometry::{Geometry, Hit, Shape};
use crate::math::{Aabb, Ray};
use crate::testkit::scenes::TestRng;

/// How close counts as "the same" and as "on an edge".
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance on `t`: `|Δt| ≤ relative_t · (|t| + |origin|∞ / |direction|∞)`
    /// (the second term is the scale of `t`'s rounding for hits near the origin).
    pub relative_t: f64,
    /// Barycentric distance to an edge (and relative distance to a sphere's silhouette)
    /// within which a hit counts as grazing.
    pub barycentric_edge: f64,
    /// A ray whose unit direction's cosine with a triangle's unit normal is at most this
    /// runs (nearly) inside the triangle's plane: every hit on that triangle is grazing.
    pub grazing_cosine: f64,
    /// A hit whose point is closer to the ray's origin than this times the larger
    /// coordinate magnitude (max norm) of the two is "at the start": whether it counts
    /// depends on rounding of the origin onto the surface (what spawned rays avoid by
    /// offsetting their origins).
    pub near_origin: f64,
}

impl Tolerances {
    /// The tolerances for backends that run the list backend's exact tests (or agree with
    /// them to rounding): `relative_t` 1e-5, `barycentric_edge` 1e-5, `grazing_cosine` 1e-4,
    /// `near_origin` 1e-5.
    pub const DEFAULT: Self = Self { relative_t: 1e-5, barycentric_edge: 1e-5, grazing_cosine: 1e-4, near_origin: 1e-5 };
}

impl Default for Tolerances {
    /// [`Tolerances::DEFAULT`].
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Which query a difference was found in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Query {
    Closest,
    Occlusion,
}

/// How one query's answers compare.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    Same,
    Tie,
    Edge,
    Mismatch,
}

/// A disagreement kept for the report: the ray and both answers (for occlusion queries
/// the hits are those of `intersect`, present or not as `occluded` answered).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Example {
    pub ray: Ray,
    pub query: Query,
    pub reference: Option<Hit>,
    pub candidate: Option<Hit>,
}

/// The result of comparing a candidate backend with a reference over a set of rays.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ComparisonReport {
    /// Rays compared (each with both queries).
    pub rays: usize,
    /// Closest-hit queries: identical primitive and `t` within tolerance (both misses too).
    pub same: usize,
    /// Closest-hit queries: different primitives at the same `t`.
    pub ties: usize,
    /// Closest-hit queries: differences explained by a grazing hit.
    pub edge: usize,
    /// Closest-hit queries: real disagreements.
    pub mismatches: usize,
    /// Occlusion queries answered alike.
    pub occlusion_same: usize,
    /// Occlusion queries that differ because of a grazing hit.
    pub occlusion_edge: usize,
    /// Occlusion queries that really disagree.
    pub occlusion_mismatches: usize,
    /// Largest `|Δt| / (|t| + |origin|∞ / |direction|∞)` (the measure of
    /// [`Tolerances::relative_t`]) over closest hits on the same primitive that are not
    /// grazing.
    pub max_rel_t_error: f64,
    /// Up to [`ComparisonReport::MAX_EXAMPLES`] mismatches (and, after them, edge cases).
    pub examples: Vec<Example>,
}

impl ComparisonReport {
    /// Examples kept per report.
    pub const MAX_EXAMPLES: usize = 8;

    /// True when no query of either kind is a real mismatch.
    #[must_use]
    pub fn is_clean(&self) -> bool {
        self.mismatches == 0 && self.occlusion_mismatches == 0
    }

    /// Adds `other`'s counts (and examples, up to the limit) to this report.
    pub fn merge(&mut self, other: &ComparisonReport) {
        self.rays += other.rays;
        self.same += other.same;
        self.ties += other.ties;
        self.edge += other.edge;
        self.mismatches += other.mismatches;
        self.occlusion_same += other.occlusion_same;
        self.occlusion_edge += other.occlusion_edge;
        self.occlusion_mismatches += other.occlusion_mismatches;
        self.max_rel_t_error = self.max_rel_t_error.max(other.max_rel_t_error);
        for e in &other.examples {
            if self.examples.len() < Self::MAX_EXAMPLES {
                self.examples.push(*e);
            }
        }
    }
}

impl std::fmt::Display for ComparisonReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} rays: closest {} same, {} ties, {} edge, {} mismatches (max rel. t error {:.2e}); \
             occlusion {} same, {} edge, {} mismatches",
            self.rays,
            self.same,
            self.ties,
            self.edge,
            self.mismatches,
            self.max_rel_t_error,
            self.occlusion_same,
            self.occlusion_edge,
            self.occlusion_mismatches
        )
    }
}

/// A backend's answers to a set of rays, recorded once to compare several candidates
/// against it.
#[derive(Clone, Debug, Default)]
pub struct RecordedAnswers {
    pub closest: Vec<Option<Hit>>,
    pub occluded: Vec<bool>,
}

/// Runs both queries of `backend` for every ray (in parallel).
#[must_use]
pub fn record(backend: &dyn Accelerator, rays: &[Ray]) -> RecordedAnswers {
    let answers: Vec<(Option<Hit>, bool)> = rays.par_iter().map(|r| (backend.intersect(r), backend.occluded(r))).collect();
    let (closest, occluded) = answers.into_iter().unzip();
    RecordedAnswers { closest, occluded }
}

/// Compares `candidate` with `reference` over `rays` with the default [`Tolerances`];
/// `geometry` is the geometry both were built over (used to classify differences).
#[must_use]
pub fn compare_backends(geometry: &Geometry, reference: &dyn Accelerator, candidate: &dyn Accelerator, rays: &[Ray]) -> ComparisonReport {
    compare_with_recorded(geometry, &record(reference, rays), reference, candidate, rays, &Tolerances::default())
}

/// Compares `candidate` with answers recorded from `reference` (`recorded` must hold
/// exactly one answer per ray of `rays`; `reference` itself is asked again only to
/// classify occlusion differences).
///
/// # Panics
/// When `recorded` does not match `rays` in length.
#[must_use]
pub fn compare_with_recorded(
    geometry: &Geometry,
    recorded: &RecordedAnswers,
    reference: &dyn Accelerator,
    candidate: &dyn Accelerator,
    rays: &[Ray],
    tolerances: &Tolerances,
) -> ComparisonReport {
    assert_eq!(recorded.closest.len(), rays.len(), "recorded answers do not match the rays");
    assert_eq!(recorded.occluded.len(), rays.len(), "recorded answers do not match the rays");
    const CHUNK: usize = 4096;
    let reports: Vec<ComparisonReport> = rays
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(chunk, rays)| {
            let mut report = ComparisonReport::default();
            let mut edge_examples = Vec::new();
            for (i, ray) in rays.iter().enumerate() {
                let index = chunk * CHUNK + i;
                report.rays += 1;
                let r = recorded.closest[index];
                let c = candidate.intersect(ray);
                let (outcome, rel) = classify_closest(geometry, ray, r, c, tolerances);
                report.max_rel_t_error = report.max_rel_t_error.max(rel);
                let example = Example { ray: *ray, query: Query::Closest, reference: r, candidate: c };
                match outcome {
                    Outcome::Same => report.same += 1,
                    Outcome::Tie => report.ties += 1,
                    Outcome::Edge => {
                        report.edge += 1;
                        edge_examples.push(example);
                    }
                    Outcome::Mismatch => {
                        report.mismatches += 1;
                        report.examples.push(example);
                    }
                }
                let ro = recorded.occluded[index];
                let co = candidate.occluded(ray);
                if ro == co {
                    report.occlusion_same += 1;
                    continue;
                }
                // The side that saw a hit names one through its closest-hit query.
                let hit = if ro { reference.intersect(ray) } else { c };
                let example = Example {
                    ray: *ray,
                    query: Query::Occlusion,
                    reference: if ro { hit } else { None },
                    candidate: if co { hit } else { None },
                };
                if hit.is_some_and(|h| grazing(geometry, ray, &h, tolerances)) {
                    report.occlusion_edge += 1;
                    edge_examples.push(example);
                } else {
                    report.occlusion_mismatches += 1;
                    report.examples.push(example);
                }
            }
            report.examples.truncate(ComparisonReport::MAX_EXAMPLES);
            for e in edge_examples {
                if report.examples.len() >= ComparisonReport::MAX_EXAMPLES {
                    break;
                }
                report.examples.push(e);
            }
            report
        })
        .collect();
    // Mismatch examples first across chunks.
    let mut total = ComparisonReport::default();
    let mut mismatch_examples = Vec::new();
    let mut edge_examples = Vec::new();
    for r in &reports {
        let mut counts = r.clone();
        for e in counts.examples.drain(..) {
            let is_mismatch = match e.query {
                Query::Closest => classify_closest(geometry, &e.ray, e.reference, e.candidate, tolerances).0 == Outcome::Mismatch,
                Query::Occlusion => !e.reference.or(e.candidate).is_some_and(|h| grazing(geometry, &e.ray, &h, tolerances)),
            };
            if is_mismatch {
                mismatch_examples.push(e);
            } else {
                edge_examples.push(e);
            }
        }
        total.merge(&counts);
    }
    total.examples = mismatch_examples.into_iter().chain(edge_examples).take(ComparisonReport::MAX_EXAMPLES).collect();
    total
}

/// Scale of `t`'s absolute rounding error near the origin: `|origin|∞ / |direction|∞`.
fn t_scale(ray: &Ray) -> f64 {
    let d = f64::from(ray.direction.abs().max_element());
    if d > 0.0 {
        f64::from(ray.origin.abs().max_element()) / d
    } else {
        0.0
    }
}

fn t_close(ray: &Ray, a: f32, b: f32, tolerances: &Tolerances) -> bool {
    let (a, b) = (f64::from(a), f64::from(b));
    (a - b).abs() <= tolerances.relative_t * (a.abs().max(b.abs()) + t_scale(ray))
}

/// Classifies one closest-hit answer pair; also returns the relative `t` difference (as
/// in [`ComparisonReport::max_rel_t_error`]) when both name the same primitive and the hit
/// is not grazing (0 otherwise).
#[must_use]
pub fn classify_closest(
    geometry: &Geometry,
    ray: &Ray,
    reference: Option<Hit>,
    candidate: Option<Hit>,
    tolerances: &Tolerances,
) -> (Outcome, f64) {
    match (reference, candidate) {
        (None, None) => (Outcome::Same, 0.0),
        (Some(r), Some(c)) => {
            if r.primitive == c.primitive {
                let rel = if r.t == c.t {
                    0.0
                } else {
                    (f64::from(r.t) - f64::from(c.t)).abs() / (f64::from(r.t.abs().max(c.t.abs())) + t_scale(ray)).max(f64::MIN_POSITIVE)
                };
                if t_close(ray, r.t, c.t, tolerances) {
                    (Outcome::Same, rel)
                } else if grazing(geometry, ray, &r, tolerances) || grazing(geometry, ray, &c, tolerances) {
                    (Outcome::Edge, 0.0)
                } else {
                    (Outcome::Mismatch, rel)
                }
            } else if t_close(ray, r.t, c.t, tolerances) {
                (Outcome::Tie, 0.0)
            } else if grazing(geometry, ray, &r, tolerances) || grazing(geometry, ray, &c, tolerances) {
                (Outcome::Edge, 0.0)
            } else {
                (Outcome::Mismatch, 0.0)
            }
        }
        (Some(h), None) | (None, Some(h)) => {
            if grazing(geometry, ray, &h, tolerances) {
                (Outcome::Edge, 0.0)
            } else {
                (Outcome::Mismatch, 0.0)
            }
        }
    }
}

/// True when `hit` is a place where exact tests may legitimately disagree: near an edge
/// of its triangle (by the reported or the recomputed barycentrics), at a sphere's
/// silhouette, or at `t` near the ray's bounds.
#[must_use]
pub fn grazing(geometry: &Geometry, ray: &Ray, hit: &Hit, tolerances: &Tolerances) -> bool {
    if t_close(ray, hit.t, ray.t_max, tolerances) || t_close(ray, hit.t, ray.t_min, tolerances) {
        return true;
    }
    let Some(object) = geometry.objects.get(hit.primitive.object as usize) else {
        return false;
    };
    let tol = tolerances.barycentric_edge;
    let o = ray.origin.as_dvec3();
    let d = ray.direction.as_dvec3();
    let step = f64::from(hit.t) * d;
    if step.abs().max_element() <= tolerances.near_origin * o.abs().max_element().max((o + step).abs().max_element()) {
        return true;
    }
    match &object.shape {
        Shape::Mesh(m) => {
            if hit.primitive.index as usize >= m.triangles.len() {
                return false;
            }
            let reported = f64::from((1.0 - hit.u - hit.v).min(hit.u).min(hit.v));
            if reported.abs() <= tol {
                return true;
            }
            let [a, b, c] = m.corners(hit.primitive.index).map(|p| p.as_dvec3());
            let normal = (b - a).cross(c - a);
            let scale = normal.length() * d.length();
            if !(scale > 0.0) || normal.dot(d).abs() <= tolerances.grazing_cosine * scale {
                return true;
            }
            let p = o + f64::from(hit.t) * d;
            match barycentric(a, b, c, p) {
                Some(w) => w.min_element().abs() <= tol,
                None => true, // degenerate: all edge
            }
        }
        Shape::Sphere(s) => {
            let c = s.center.as_dvec3();
            let r = f64::from(s.radius);
            let dd = d.length_squared();
            if dd == 0.0 {
                return true;
            }
            let closest = o + ((c - o).dot(d) / dd) * d;
            ((closest - c).length() - r).abs() <= tol * r
        }
    }
}

/// Barycentric weights of `p` projected onto triangle (`a`, `b`, `c`); `None` when the
/// triangle is degenerate.
fn barycentric(a: DVec3, b: DVec3, c: DVec3, p: DVec3) -> Option<DVec3> {
    let (v0, v1, v2) = (b - a, c - a, p - a);
    let (d00, d01, d11) = (v0.dot(v0), v0.dot(v1), v1.dot(v1));
    let (d20, d21) = (v2.dot(v0), v2.dot(v1));
    let denominator = d00 * d11 - d01 * d01;
    if !(denominator > 1e-300) {
        return None;
    }
    let beta = (d11 * d20 - d01 * d21) / denominator;
    let gamma = (d00 * d21 - d01 * d20) / denominator;
    Some(DVec3::new(1.0 - beta - gamma, beta, gamma))
}

// ---------------------------------------------------------------------------------------
// Ray generators. All deterministic in their seed; rays are not normalised (backends
// report t in units of the direction) and about a quarter have a finite t_max.
// ---------------------------------------------------------------------------------------

fn grown(bounds: &Aabb, factor: f32) -> (Vec3, Vec3) {
    if bounds.is_empty() {
        return (Vec3::splat(-1.0), Vec3::splat(1.0));
    }
    let c = bounds.center();
    let h = (0.5 * bounds.extent() * factor).max(Vec3::splat(1e-3));
    (c - h, c + h)
}

fn maybe_finite(rng: &mut TestRng, ray: Ray) -> Ray {
    if rng.below(4) == 0 {
        ray.with_t_max(rng.range(0.05, 1.5))
    } else {
        ray
    }
}

/// Rays from random points of `bounds` grown by half toward random points of `bounds`
/// (`t = 1` at the target).
#[must_use]
pub fn random_rays(bounds: &Aabb, count: usize, seed: u64) -> Vec<Ray> {
    let mut rng = TestRng::new(seed);
    let (olo, ohi) = grown(bounds, 1.5);
    let (tlo, thi) = grown(bounds, 1.0);
    (0..count)
        .map(|_| {
            let origin = rng.point_in(olo, ohi);
            let mut target = rng.point_in(tlo, thi);
            if target == origin {
                target += Vec3::X;
            }
            let ray = Ray::new(origin, target - origin);
            maybe_finite(&mut rng, ray)
        })
        .collect()
}

/// Rays along ±x, ±y or ±z from random points of `bounds` grown by half, the other two
/// components randomly +0 or −0, random lengths.
#[must_use]
pub fn axis_parallel_rays(bounds: &Aabb, count: usize, seed: u64) -> Vec<Ray> {
    let mut rng = TestRng::new(seed);
    let (lo, hi) = grown(bounds, 1.5);
    (0..count)
        .map(|_| {
            let origin = rng.point_in(lo, hi);
            let axis = rng.below(3);
            let mut d = [0.0f32; 3];
            for (k, x) in d.iter_mut().enumerate() {
                *x = if k == axis {
                    let s = rng.range(0.1, 10.0);
                    if rng.below(2) == 0 {
                        s
                    } else {
                        -s
                    }
                } else if rng.below(2) == 0 {
                    0.0
                } else {
                    -0.0
                };
            }
            maybe_finite(&mut rng, Ray::new(origin, Vec3::from_array(d)))
        })
        .collect()
}

/// Rays toward random points of `bounds` whose direction has one or two components
/// replaced by +0 or −0 (but never all three).
#[must_use]
pub fn signed_zero_rays(bounds: &Aabb, count: usize, seed: u64) -> Vec<Ray> {
    let mut rng = TestRng::new(seed);
    let (olo, ohi) = grown(bounds, 1.5);
    (0..count)
        .map(|_| {
            let origin = rng.point_in(olo, ohi);
            let target = rng.point_in(bounds.min.min(bounds.max), bounds.max.max(bounds.min));
            let mut d = (target - origin).to_array();
            let keep = rng.below(3);
            let zeros = 1 + rng.below(2);
            for j in 0..zeros {
                let k = (keep + 1 + j) % 3;
                d[k] = if rng.below(2) == 0 { 0.0 } else { -0.0 };
            }
            if d[keep] == 0.0 {
                d[keep] = 1.0;
            }
            maybe_finite(&mut rng, Ray::new(origin, Vec3::from_array(d)))
        })
        .collect()
}

/// Rays whose origin lies exactly on one of `planes` ((axis, coordinate) pairs, e.g. a
/// kd-tree's split planes or integer coordinates), the other coordinates random in
/// `bounds`; a third of them run inside the plane (that direction component ±0).
#[must_use]
pub fn rays_on_planes(bounds: &Aabb, planes: &[(usize, f32)], count: usize, seed: u64) -> Vec<Ray> {
    if planes.is_empty() {
        return Vec::new();
    }
    let mut rng = TestRng::new(seed);
    let (lo, hi) = grown(bounds, 1.2);
    (0..count)
        .map(|_| {
            let (axis, value) = planes[rng.below(planes.len())];
            let mut origin = rng.point_in(lo, hi);
            origin[axis] = value;
            let target = rng.point_in(lo, hi);
            let mut d = target - origin;
            if rng.below(3) == 0 {
                d[axis] = if rng.below(2) == 0 { 0.0 } else { -0.0 };
            }
            if d == Vec3::ZERO || d.abs().max_element() == 0.0 {
                d[(axis + 1) % 3] = 1.0;
            }
            maybe_finite(&mut rng, Ray::new(origin, d))
        })
        .collect()
}

/// For random triangles of `geometry`: rays starting in the triangle's plane (barycentric
/// weights in [−0.5, 1.5]) going anywhere, and rays running inside the plane (grazing).
#[must_use]
pub fn rays_in_triangle_planes(geometry: &Geometry, count: usize, seed: u64) -> Vec<Ray> {
    let triangles: Vec<[Vec3; 3]> = all_triangles(geometry);
    if triangles.is_empty() {
        return Vec::new();
    }
    let bounds = geometry.bounds();
    let (lo, hi) = grown(&bounds, 1.2);
    let mut rng = TestRng::new(seed);
    (0..count)
        .map(|_| {
            let [a, b, c] = triangles[rng.below(triangles.len())];
            let (u, v) = (rng.range(-0.5, 1.5), rng.range(-0.5, 1.5));
            let origin = a + u * (b - a) + v * (c - a);
            let d = if rng.below(2) == 0 {
                rng.point_in(lo, hi) - origin
            } else {
                rng.range(-1.0, 1.0) * (b - a) + rng.range(-1.0, 1.0) * (c - a)
            };
            let d = if d.abs().max_element() > 0.0 { d } else { b - a };
            maybe_finite(&mut rng, Ray::new(origin, d))
        })
        .collect()
}

/// Rays from random `origins` aimed exactly at mesh vertices or at points on triangle
/// edges (`a + s·(b − a)`) of `geometry`, with `t = 1` at the target.
#[must_use]
pub fn rays_at_edges_and_vertices(geometry: &Geometry, origins: &[Vec3], count: usize, seed: u64) -> Vec<Ray> {
    let triangles = all_triangles(geometry);
    if triangles.is_empty() || origins.is_empty() {
        return Vec::new();
    }
    let mut rng = TestRng::new(seed);
    (0..count)
        .map(|_| {
            let origin = origins[rng.below(origins.len())];
            let tri = triangles[rng.below(triangles.len())];
            let k = rng.below(3);
            let target = if rng.below(3) == 0 {
                tri[k]
            } else {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                a + rng.next_f32() * (b - a)
            };
            let d = target - origin;
            Ray::new(origin, if d == Vec3::ZERO { Vec3::X } else { d })
        })
        .collect()
}

/// The same rays at random instants in [`t0`, `t1`] (for moving geometry), a tenth of them
/// exactly at `t0` or `t1`.
#[must_use]
pub fn with_random_times(mut rays: Vec<Ray>, t0: f32, t1: f32, seed: u64) -> Vec<Ray> {
    let mut rng = TestRng::new(seed);
    for r in &mut rays {
        r.time = match rng.below(20) {
            0 => t0,
            1 => t1,
            _ => rng.range(t0, t1),
        };
    }
    rays
}

/// Pinhole camera rays, one per pixel centre of a `width` × `height` image, from `eye`
/// toward `look_at` with vertical field of view `fov_degrees` (y up).
#[must_use]
pub fn camera_rays(eye: Vec3, look_at: Vec3, fov_degrees: f32, width: u32, height: u32) -> Vec<Ray> {
    let forward = (look_at - eye).normalize_or(Vec3::NEG_Z);
    let right = forward.cross(Vec3::Y).normalize_or(Vec3::X);
    let up = right.cross(forward);
    let h = (0.5 * fov_degrees.to_radians()).tan();
    let aspect = width as f32 / height.max(1) as f32;
    let mut rays = Vec::with_capacity((width * height) as usize);
    for y in 0..height {
        for x in 0..width {
            let sx = (2.0 * (x as f32 + 0.5) / width as f32 - 1.0) * h * aspect;
            let sy = (1.0 - 2.0 * (y as f32 + 0.5) / height as f32) * h;
            rays.push(Ray::new(eye, forward + sx * right + sy * up));
        }
    }
    rays
}

/// Camera rays looking at the whole of `bounds` from the front (+z side, slightly above),
/// framed so the box fills most of the image: "primary-like" rays for benchmarks.
#[must_use]
pub fn camera_rays_at(bounds: &Aabb, width: u32, height: u32) -> Vec<Ray> {
    let (lo, hi) = grown(bounds, 1.0);
    let center = 0.5 * (lo + hi);
    let radius = 0.5 * (hi - lo).length();
    let eye = center + Vec3::new(0.3, 0.4, 2.6).normalize() * radius * 1.9;
    camera_rays(eye, center, 45.0, width, height)
}

fn all_triangles(geometry: &Geometry) -> Vec<[Vec3; 3]> {
    geometry
        .objects
        .iter()
        .filter_map(|o| match &o.shape {
            Shape::Mesh(m) => Some((0..m.triangles.len() as u32).map(move |i| m.corners(i))),
            Shape::Sphere(_) => None,
        })
        .flatten()
        .collect()
}

/// The standard mix of the suite for `geometry`, about `count` rays: random (35 %),
/// axis-parallel (15 %), signed zeros (15 %), on `planes` and on the integer planes
/// through the scene (15 %), in triangle planes (10 %) and aimed at edges and vertices
/// from random points (10 %); at random instants of the shutter interval when the geometry
/// has moving objects.
#[must_use]
pub fn standard_rays(geometry: &Geometry, planes: &[(usize, f32)], count: usize, seed: u64) -> Vec<Ray> {
    let bounds = geometry.bounds();
    let part = |p: usize| count * p / 100;
    let mut rays = random_rays(&bounds, part(35), seed);
    rays.extend(axis_parallel_rays(&bounds, part(15), seed + 1));
    rays.extend(signed_zero_rays(&bounds, part(15), seed + 2));
    let mut all_planes = planes.to_vec();
    if !bounds.is_empty() {
        for axis in 0..3 {
            let (lo, hi) = (bounds.min[axis].ceil(), bounds.max[axis].floor());
            let mut x = lo;
            let mut n = 0;
            while x <= hi && n < 64 {
                all_planes.push((axis, x));
                x += 1.0;
                n += 1;
            }
            all_planes.push((axis, bounds.min[axis]));
            all_planes.push((axis, bounds.max[axis]));
        }
    }
    rays.extend(rays_on_planes(&bounds, &all_planes, part(15), seed + 3));
    let triangle_rays = rays_in_triangle_planes(geometry, part(10), seed + 4);
    let have_triangles = !triangle_rays.is_empty();
    rays.extend(triangle_rays);
    let mut rng = TestRng::new(seed + 5);
    let (lo, hi) = grown(&bounds, 1.5);
    let origins: Vec<Vec3> = (0..64).map(|_| rng.point_in(lo, hi)).collect();
    rays.extend(rays_at_edges_and_vertices(geometry, &origins, part(10), seed + 6));
    if !have_triangles {
        rays.extend(random_rays(&bounds, part(20), seed + 7));
    }
    if geometry.has_motion() {
        let (t0, t1) = geometry.time_range;
        rays = with_random_times(rays, t0, t1, seed + 8);
    }
    rays
}
