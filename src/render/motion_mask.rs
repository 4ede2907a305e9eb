//! The motion mask (algorithms.md §5): which pixels get the whole time bundle. A pixel is
//! left unmarked only when nothing that moves can change it during the shutter, so the mask
//! never costs accuracy: the pixels it leaves with one time ray are those whose time bundle
//! would see the same static scene at every instant.
//!
//! A pixel is marked when
//! - its footprint (the pixel square, widened by the lens' circle of confusion under depth
//!   of field) can meet a moving object's swept bounds over the open shutter (projected onto
//!   the image, whatever hides them);
//! - a shadow ray from its static visible points toward any light's area can meet those
//!   bounds (tested against the hull of the points and the light's bounding ball);
//! - its visible surface reflects or transmits (what a mirror or a glass shows of a moving
//!   object or its shadow is not followed: such pixels are always marked);
//! - any light moves (then every pixel is marked).
//!
//! The visible points of a pixel are found by pinhole rays through its four corners and its
//! centre; the points its other rays see lie on the same surfaces between them (within the
//! largest distance between those points, plus the spread of the lens rays at that depth).

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use crate::accel::Accelerator;
use crate::camera::Camera;
use crate::geometry::motion::Motion;
use crate::geometry::Shape;
use crate::integrator::RayCounts;
use crate::math::{Aabb, Ray};
use crate::scene::Scene;

/// How many pieces of the shutter interval one object's sweep is cut into, at most. Pieces
/// about as long as the object's radius follow a long or curved path tightly.
pub const MAX_SWEEP_PIECES: usize = 128;

/// Margin around every projected rectangle, pixels: covers the rounding of the projection.
const PROJECTION_MARGIN: f32 = 1.0;

/// Relative margin of the distance tests (the rounding of the geometry).
const DISTANCE_MARGIN: f32 = 1e-3;

/// How much farther along a surface than across the ray the lens rays of a pixel may land:
/// 1 / cos θ for surfaces seen up to θ ≈ 75° from the ray.
const LENS_SLOPE: f32 = 4.0;

/// The space a moving body sweeps over part of the shutter: every point within `radius` of
/// the segment `a`–`b`.
#[derive(Clone, Copy, Debug)]
struct Capsule {
    a: Vec3,
    b: Vec3,
    radius: f32,
}

impl Capsule {
    fn bounds(&self) -> Aabb {
        Aabb::new(self.a.min(self.b) - self.radius, self.a.max(self.b) + self.radius)
    }
}

/// A moving object's sweep over the open shutter: a ball around all of it (to reject
/// quickly) and its pieces.
struct Sweep {
    center: Vec3,
    radius: f32,
    pieces: Vec<Capsule>,
}

/// The ball (centre, radius) around an object's shape in its own frame.
fn local_ball(shape: &Shape) -> Option<(Vec3, f32)> {
    match shape {
        Shape::Sphere(s) => Some((s.center, s.radius)),
        Shape::Mesh(m) if m.triangles.is_empty() => None,
        Shape::Mesh(m) => {
            let used = m.triangles.iter().flatten().map(|&i| m.positions[i as usize]);
            let bounds = Aabb::from_points(used.clone());
            let center = bounds.center();
            Some((center, used.map(|p| (p - center).length()).fold(0.0, f32::max)))
        }
    }
}

/// The sweep of a body inside the ball (`center`, `radius`) of its frame, moved by `motion`
/// over [`t0`, `t1`]. Pieces never straddle a key, so within one the placement is a lerp
/// and a slerp: the ball's centre then runs on a circular arc plus a line, within
/// |c|·θ²/8 of the chord between its ends (θ the rotation's angle over the piece; the
/// error of linear interpolation with |c''| ≤ |c|·θ²).
fn sweep(motion: &Motion, center: Vec3, radius: f32, t0: f32, t1: f32) -> Sweep {
    let mut cuts = vec![t0, t1];
    if motion.keys.len() > 1 {
        let n = (motion.keys.len() - 1) as f32;
        cuts.extend(
            (0..motion.keys.len()).map(|i| motion.start + (motion.end - motion.start) * i as f32 / n).filter(|&t| t > t0 && t < t1),
        );
    }
    cuts.sort_by(f32::total_cmp);
    let at = |t: f32| motion.at(t).transform_point(center);
    let length: f32 = cuts.windows(2).map(|w| (at(w[1]) - at(w[0])).length()).sum();
    let per_unit = (MAX_SWEEP_PIECES as f32 / length.max(f32::MIN_POSITIVE)).min(1.0 / radius.max(1e-6));
    let mut pieces = Vec::new();
    for w in cuts.windows(2) {
        let steps = (((at(w[1]) - at(w[0])).length() * per_unit).ceil() as usize).clamp(1, MAX_SWEEP_PIECES);
        for k in 0..steps {
            let a = w[0] + (w[1] - w[0]) * k as f32 / steps as f32;
            let b = if k + 1 == steps { w[1] } else { w[0] + (w[1] - w[0]) * (k + 1) as f32 / steps as f32 };
            let angle = motion.at(a).rotation.angle_between(motion.at(b).rotation);
            let bend = center.length() * angle * angle / 8.0;
            let (pa, pb) = (at(a), at(b));
            let grow = radius + bend + DISTANCE_MARGIN * (radius + pa.abs().max_element().max(pb.abs().max_element()));
            pieces.push(Capsule { a: pa, b: pb, radius: grow });
        }
    }
    let whole = pieces.iter().fold(Aabb::EMPTY, |b, c| b.union(c.bounds()));
    let center = whole.center();
    let reach = pieces.iter().map(|c| (c.a - center).length().max((c.b - center).length()) + c.radius).fold(0.0, f32::max);
    Sweep { center, radius: reach, pieces }
}

/// The sweeps of every moving object over [`t0`, `t1`].
fn sweeps(scene: &Scene, t0: f32, t1: f32) -> Vec<Sweep> {
    scene
        .geometry
        .objects
        .iter()
        .filter_map(|object| {
            let motion = object.motion.as_ref()?;
            let (center, radius) = local_ball(&object.shape)?;
            Some(sweep(motion, center, radius, t0, t1))
        })
        .collect()
}

/// The pixels `[x0, x1] × [y0, y1]` (inclusive, clamped to the image) whose footprint may
/// meet `bounds`; `None` when none can; the whole image when the box reaches behind the lens.
fn projected_pixels(camera: &Camera, bounds: &Aabb) -> Option<(u32, u32, u32, u32)> {
    let (width, height) = (camera.width as f32, camera.height as f32);
    let corners: Vec<Vec3> = (0..8)
        .map(|i| {
            Vec3::new([bounds.min.x, bounds.max.x][i & 1], [bounds.min.y, bounds.max.y][(i >> 1) & 1], [bounds.min.z, bounds.max.z][i >> 2])
        })
        .collect();
    let depths: Vec<f32> = corners.iter().map(|&c| (c - camera.position).dot(camera.forward)).collect();
    let (near, far) = depths.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(n, f), &d| (n.min(d), f.max(d)));
    if far <= 0.0 {
        return None; // entirely behind the lens: no camera ray goes there
    }
    let lens = camera.lens.filter(|l| l.radius > 0.0);
    // Every corner must be safely in front of the lens (its disc lies in the plane depth 0).
    if near <= 1e-6 * (1.0 + far) {
        return Some((0, 0, camera.width - 1, camera.height - 1));
    }
    let (mut lo, mut hi) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
    for (&c, &depth) in corners.iter().zip(&depths) {
        let d = c - camera.position;
        let sx = d.dot(camera.right) / depth / camera.half_width;
        let sy = d.dot(camera.up) / depth / camera.half_height;
        let p = Vec2::new((sx + 1.0) * 0.5 * width, (1.0 - sy) * 0.5 * height);
        lo = lo.min(p);
        hi = hi.max(p);
    }
    // The lens rays of a pixel that meet a point at depth z come from film positions within
    // R·|1/f − 1/z| (at distance 1) of the point's pinhole projection.
    let blur = lens.map_or(0.0, |l| {
        let spread = (1.0 / l.focus_distance - 1.0 / near).abs().max((1.0 / l.focus_distance - 1.0 / far).abs());
        l.radius * spread * 0.5 * width / camera.half_width
    });
    let margin = PROJECTION_MARGIN + blur;
    let (lo, hi) = (lo - margin, hi + margin);
    if !(lo.x < width && lo.y < height && hi.x >= 0.0 && hi.y >= 0.0) {
        return if lo.is_finite() && hi.is_finite() { None } else { Some((0, 0, camera.width - 1, camera.height - 1)) };
    }
    let clamp = |v: f32, n: u32| (v.max(0.0) as u32).min(n - 1);
    Some((clamp(lo.x, camera.width), clamp(lo.y, camera.height), clamp(hi.x, camera.width), clamp(hi.y, camera.height)))
}

/// What a pinhole probe ray sees.
#[derive(Clone, Copy)]
enum Probe {
    Background,
    Surface {
        point: Vec3,
        object: u32,
        /// Depth along the viewing direction.
        depth: f32,
        /// Sees a moving object, or a surface that reflects or transmits.
        marks: bool,
    },
}

fn probe<A: Accelerator>(scene: &Scene, accelerator: &A, ray: &Ray) -> Probe {
    let Some(hit) = accelerator.intersect(ray) else { return Probe::Background };
    let object = &scene.geometry.objects[hit.primitive.object as usize];
    let surface = scene.geometry.surface(ray, &hit);
    let material = &scene.materials[surface.material as usize];
    let marks = object.motion.is_some() || material.reflection != Vec3::ZERO || material.refraction != Vec3::ZERO;
    Probe::Surface {
        point: surface.point,
        object: hit.primitive.object,
        depth: (surface.point - scene.camera.position).dot(scene.camera.forward),
        marks,
    }
}

/// The distance between the segments `p0`–`p1` and `q0`–`q1` (closest points by clamped
/// parameters, as in Ericson's *Real-Time Collision Detection*, 5.1.9).
fn segment_distance(p0: Vec3, p1: Vec3, q0: Vec3, q1: Vec3) -> f32 {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.length_squared(), d2.length_squared(), d2.dot(r));
    let (s, t) = if a <= f32::EPSILON && e <= f32::EPSILON {
        (0.0, 0.0)
    } else if a <= f32::EPSILON {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(r);
        if e <= f32::EPSILON {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(d2);
            let denominator = a * e - b * b;
            let mut s = if denominator > 0.0 { ((b * f - c * e) / denominator).clamp(0.0, 1.0) } else { 0.0 };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    ((p0 + s * d1) - (q0 + t * d2)).length()
}

/// The distance from `p` to the segment `a`–`b`.
fn point_segment_distance(p: Vec3, a: Vec3, b: Vec3) -> f32 {
    segment_distance(p, p, a, b)
}

/// Whether a shadow ray from a point within `spread` of `point` toward any point of a light
/// can meet a moving object's sweep.
fn shadow_may_move(scene: &Scene, sweeps: &[Sweep], point: Vec3, spread: f32, time: f32) -> bool {
    scene.lights.iter().any(|light| {
        let (center, radius) = light.sampler(point, time).bounding_ball();
        // The hull of the ball (point, spread) and the light's ball lies within max(spread,
        // radius) of the segment between their centres.
        let reach = spread.max(radius);
        let slack = DISTANCE_MARGIN * (reach + (center - point).length());
        sweeps.iter().any(|sweep| {
            point_segment_distance(sweep.center, point, center) <= sweep.radius + reach + slack
                && sweep.pieces.iter().any(|c| segment_distance(c.a, c.b, point, center) <= c.radius + reach + slack)
        })
    })
}

/// The motion mask: `true` for the pixels whose time bundle may see motion (see the module's
/// documentation). All `false` without motion blur; all `true` when a light moves.
pub fn motion_mask<A: Accelerator>(scene: &Scene, accelerator: &A, counts: &mut RayCounts) -> Vec<bool> {
    motion_mask_of(scene, accelerator, None, counts)
}

/// [`motion_mask`] of the pixels `needed` marks (row by row; `None`: all); the others stay
/// `false`, and no probe ray is traced for them.
pub fn motion_mask_of<A: Accelerator>(scene: &Scene, accelerator: &A, needed: Option<&[bool]>, counts: &mut RayCounts) -> Vec<bool> {
    let (width, height) = (scene.settings.width as usize, scene.settings.height as usize);
    let Some((_, shutter)) = scene.settings.motion_blur else { return vec![false; width * height] };
    if scene.lights.iter().any(|l| l.motion.is_some()) {
        return vec![true; width * height];
    }
    let (t0, t1) = (shutter.open, shutter.open + shutter.time.max(0.0));
    let sweeps = sweeps(scene, t0, t1);
    let mut mask = vec![false; width * height];
    if sweeps.is_empty() || width == 0 || height == 0 {
        return mask;
    }
    // Directly seen: the projected pieces.
    for piece in sweeps.iter().flat_map(|s| &s.pieces) {
        if let Some((x0, y0, x1, y1)) = projected_pixels(&scene.camera, &piece.bounds()) {
            for y in y0..=y1 {
                mask[y as usize * width + x0 as usize..=y as usize * width + x1 as usize].fill(true);
            }
        }
    }
    // Probes at the pixels' corners ((width + 1) × (height + 1)) and centres.
    let camera = &scene.camera;
    let time = t0;
    let is_needed = |x: usize, y: usize| needed.is_none_or(|n| n[y * width + x]);
    // A corner is probed when one of the (up to four) pixels around it is needed.
    let corner_needed = |cx: usize, cy: usize| {
        (cy.saturating_sub(1)..=cy.min(height - 1)).any(|y| (cx.saturating_sub(1)..=cx.min(width - 1)).any(|x| is_needed(x, y)))
    };
    let corners: Vec<Option<Probe>> = (0..(width + 1) * (height + 1))
        .into_par_iter()
        .map(|i| {
            let (cx, cy) = (i % (width + 1), i / (width + 1));
            corner_needed(cx, cy).then(|| probe(scene, accelerator, &camera.primary_ray(cx as f32, cy as f32).at_time(time)))
        })
        .collect();
    counts.primary += corners.iter().filter(|c| c.is_some()).count() as u64;
    let lens = camera.lens.filter(|l| l.radius > 0.0);
    let corner = |x: usize, y: usize| corners[y * (width + 1) + x].expect("the corners of needed pixels are probed");
    let shadows: Vec<bool> = (0..width * height)
        .into_par_iter()
        .map(|i| {
            let (x, y) = (i % width, i / width);
            if !is_needed(x, y) {
                return false;
            }
            if mask[i] {
                return true;
            }
            let centre = probe(scene, accelerator, &camera.primary_ray(x as f32 + 0.5, y as f32 + 0.5).at_time(time));
            let probes = [centre, corner(x, y), corner(x + 1, y), corner(x, y + 1), corner(x + 1, y + 1)];
            probes.iter().any(|p| {
                let Probe::Surface { point, object, depth, marks } = *p else { return false };
                if marks {
                    return true;
                }
                // The pixel's points on this surface lie between its probes on it.
                let between = probes
                    .iter()
                    .filter_map(|q| match *q {
                        Probe::Surface { point: other, object: o, .. } if o == object => Some((other - point).length()),
                        _ => None,
                    })
                    .fold(0.0f32, f32::max);
                // Lens rays meet that depth up to R·|1 − z/f| from the pinhole ray.
                let lens_spread = lens.map_or(0.0, |l| l.radius * (1.0 - depth / l.focus_distance).abs() * LENS_SLOPE);
                shadow_may_move(scene, &sweeps, point, between + lens_spread, time)
            })
        })
        .collect();
    counts.primary += (0..width * height).filter(|&i| is_needed(i % width, i / width)).count() as u64;
    shadows
}
