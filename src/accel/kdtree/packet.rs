//! Packet traversal: up to [`PACKET_LANES`] rays walk the tree together (Wald's coherent
//! ray tracing), one node fetch and one decision for all of them, each lane keeping its own
//! interval exactly as [`KdTree::search`] computes it.
//!
//! A lane whose interval in a cell is empty (`t_near > t_far`) is inactive there: the packet
//! enters a child when any active lane needs it, and a lane enters it only when it would
//! alone. Every lane therefore visits the cells it would visit alone, with the same
//! intervals, in the same order (the rays share their direction signs, so near and far are the
//! same for all), tests the same primitives with the same `t_max` and skips a stacked cell
//! by the same rule: each lane's hit is [`KdTree::search`]'s, bit for bit.
//!
//! A packet is traced this way only when its rays have the same sign on each axis, no
//! direction component so small that its inverse is infinite, and a non-empty interval each;
//! any other packet is traced ray by ray.

use arrayvec::ArrayVec;
use glam::Vec3;

use super::traverse::{next_up, widen};
use super::{KdTree, MovingRayCache, Node, MAX_DEPTH};
use crate::accel::PACKET_LANES;
use crate::geometry::triangle::{self, WatertightPacket, WatertightRay};
use crate::geometry::Hit;
use crate::math::Ray;

/// One value per lane.
type Lanes = [f32; PACKET_LANES];

/// A leaf is tested for all its active lanes at once ([`triangle::intersect_watertight_packet`],
/// one triangle against the rays) when at least this many lanes are active; for fewer, lane by
/// lane ([`KdTree::test_leaf`]: blocks of triangles against one ray).
const SHARED_TEST_FROM: u32 = 3;

/// A stacked cell: its node and every lane's interval in it.
#[derive(Clone, Copy)]
struct PacketEntry {
    node: u32,
    t_near: Lanes,
    t_far: Lanes,
}

/// Whether [`KdTree::search_packet`] can trace `rays` together: at most [`PACKET_LANES`],
/// the same direction sign on every axis, finite inverse directions.
#[must_use]
fn traceable_together(rays: &[Ray]) -> bool {
    let Some(first) = rays.first() else { return false };
    rays.len() <= PACKET_LANES
        && rays.iter().all(|ray| {
            let inverse = Vec3::ONE / ray.direction;
            inverse.is_finite() && (0..3).all(|axis| (ray.direction[axis] > 0.0) == (first.direction[axis] > 0.0)) && ray.origin.is_finite()
        })
}

impl KdTree {
    /// [`KdTree::search`] for each ray of `rays` into `hits` (the same hits), the rays walking
    /// the tree together when they can (see the module's docs), otherwise one by one.
    /// `test_triangle(lane, slot, ray)` and `blocks[lane]` are `search`'s for ray `lane`.
    pub(super) fn search_packet<const ANY: bool>(
        &self,
        rays: &[Ray],
        blocks: Option<&[WatertightRay]>,
        test_triangle: impl Fn(usize, usize, &Ray) -> Option<(f32, f32, f32)>,
        hits: &mut [Option<Hit>],
    ) {
        let hits = &mut hits[..rays.len()];
        if self.nodes.is_empty() {
            hits.fill(None);
            return;
        }
        if !traceable_together(rays) {
            for (lane, (ray, hit)) in rays.iter().zip(hits.iter_mut()).enumerate() {
                *hit = self.search::<ANY>(ray, blocks.map(|b| &b[lane]), |slot, r| test_triangle(lane, slot, r));
            }
            return;
        }
        let lanes = rays.len();
        // Lanes beyond `lanes` copy the first ray and stay inactive (empty intervals).
        let ray_of = |lane: usize| &rays[lane.min(lanes - 1)];
        let origin: [Lanes; 3] = std::array::from_fn(|axis| std::array::from_fn(|lane| ray_of(lane).origin[axis]));
        let inverse: [Lanes; 3] = std::array::from_fn(|axis| std::array::from_fn(|lane| 1.0 / ray_of(lane).direction[axis]));
        let mut t_near: Lanes = [f32::INFINITY; PACKET_LANES];
        let mut t_far: Lanes = [f32::NEG_INFINITY; PACKET_LANES];
        for (lane, ray) in rays.iter().enumerate() {
            hits[lane] = None;
            if !(ray.t_min < ray.t_max) {
                continue;
            }
            let inverse = Vec3::new(inverse[0][lane], inverse[1][lane], inverse[2][lane]);
            if let Some((near, far)) = self.clip_root(ray, inverse) {
                (t_near[lane], t_far[lane]) = (near, far);
            }
        }
        // Per lane: its search state, and the widened best `t` beyond which a stacked cell is
        // skipped.
        let mut local: [Ray; PACKET_LANES] = std::array::from_fn(|lane| *ray_of(lane));
        let mut best: [Option<Hit>; PACKET_LANES] = [None; PACKET_LANES];
        let mut moving_cache = [MovingRayCache::EMPTY; PACKET_LANES];
        let mut limit: Lanes = [f32::INFINITY; PACKET_LANES];
        // With `ANY`: lanes that have their hit (padding lanes count as done).
        let mut done: [bool; PACKET_LANES] = std::array::from_fn(|lane| lane >= lanes);
        let positive: [bool; 3] = std::array::from_fn(|axis| rays[0].direction[axis] > 0.0);
        // At most one entry per level is pending: the capacity is never exceeded.
        let mut stack: ArrayVec<PacketEntry, { MAX_DEPTH + 4 }> = ArrayVec::new();
        // With the watertight test and one permutation for all rays: the rays' shared test.
        let mut shared = blocks.and_then(|k| WatertightPacket::new(rays, k));
        let mut index = 0usize;
        if !(0..lanes).any(|lane| t_near[lane] <= t_far[lane]) {
            return;
        }
        loop {
            let node = self.nodes[index];
            if !node.is_leaf() {
                let axis = node.axis();
                let split = node.split();
                let below = index + 1;
                let above = node.right_child();
                let (near, far) = if positive[axis] { (below, above) } else { (above, below) };
                let mut lo: Lanes = [0.0; PACKET_LANES];
                let mut hi: Lanes = [0.0; PACKET_LANES];
                let mut needs_near = false;
                let mut needs_far = false;
                for lane in 0..PACKET_LANES {
                    let t = (split - origin[axis][lane]) * inverse[axis][lane];
                    (lo[lane], hi[lane]) = widen(t);
                    let active = t_near[lane] <= t_far[lane];
                    needs_near |= active & !(hi[lane] < t_near[lane]);
                    needs_far |= active & !(lo[lane] > t_far[lane]);
                }
                if !needs_far {
                    index = near;
                } else if !needs_near {
                    index = far;
                } else {
                    let mut entry = PacketEntry { node: far as u32, t_near, t_far };
                    for lane in 0..PACKET_LANES {
                        entry.t_near[lane] = t_near[lane].max(lo[lane]);
                        t_far[lane] = t_far[lane].min(hi[lane]);
                    }
                    stack.push(entry);
                    index = near;
                }
                continue;
            }
            if node.primitive_count() > 0 {
                let active = (0..lanes).filter(|&lane| t_near[lane] <= t_far[lane]).fold(0u32, |m, lane| m | 1 << lane);
                match &mut shared {
                    Some(packet) if active.count_ones() >= SHARED_TEST_FROM => {
                        self.shared_leaf::<ANY>(node, rays, packet, active, &mut best, hits, &mut moving_cache, &mut done);
                        for lane in 0..lanes {
                            local[lane].t_max = packet.t_max[lane];
                            if done[lane] {
                                (t_near[lane], t_far[lane]) = (f32::INFINITY, f32::NEG_INFINITY);
                            }
                        }
                    }
                    _ => {
                        for lane in 0..lanes {
                            if active & (1 << lane) == 0 {
                                continue;
                            }
                            let test = |slot: usize, r: &Ray| test_triangle(lane, slot, r);
                            let blocks = blocks.map(|b| &b[lane]);
                            if let Some(hit) = self.test_leaf::<ANY>(
                                node,
                                &rays[lane],
                                blocks,
                                &test,
                                &mut local[lane],
                                &mut best[lane],
                                &mut moving_cache[lane],
                            ) {
                                hits[lane] = Some(hit);
                                done[lane] = true;
                                (t_near[lane], t_far[lane]) = (f32::INFINITY, f32::NEG_INFINITY);
                            }
                        }
                        if let Some(packet) = &mut shared {
                            for (t_max, ray) in packet.t_max.iter_mut().zip(&local[..lanes]) {
                                *t_max = ray.t_max;
                            }
                        }
                    }
                }
                if !ANY {
                    for lane in 0..lanes {
                        if let Some(b) = &best[lane] {
                            limit[lane] = widen(b.t).1;
                        }
                    }
                }
            }
            if ANY && done.iter().all(|&d| d) {
                return;
            }
            // Next cell: the nearest stacked one that some lane enters (begins, for that lane,
            // before its best hit).
            loop {
                let Some(mut e) = stack.pop() else {
                    if !ANY {
                        hits.copy_from_slice(&best[..lanes]);
                    }
                    return;
                };
                let mut any = false;
                for lane in 0..PACKET_LANES {
                    let enters = !done[lane] && e.t_near[lane] <= e.t_far[lane] && e.t_near[lane] <= limit[lane];
                    if !enters {
                        (e.t_near[lane], e.t_far[lane]) = (f32::INFINITY, f32::NEG_INFINITY);
                    }
                    any |= enters;
                }
                if any {
                    index = e.node as usize;
                    t_near = e.t_near;
                    t_far = e.t_far;
                    break;
                }
            }
        }
    }

    /// Tests leaf `node` for the lanes of `active` at once, one triangle against all of them
    /// (`packet.t_max` is each lane's `t_max`, just above its best hit), with
    /// [`KdTree::test_leaf`]'s results lane by lane: `best` and `packet.t_max` updated; with
    /// `ANY` a lane's first hit goes to `hits` and the lane is `done`. Spheres and moving
    /// objects are tested lane by lane.
    #[allow(clippy::too_many_arguments)]
    fn shared_leaf<const ANY: bool>(
        &self,
        node: Node,
        rays: &[Ray],
        packet: &mut WatertightPacket,
        mut active: u32,
        best: &mut [Option<Hit>; PACKET_LANES],
        hits: &mut [Option<Hit>],
        moving_cache: &mut [MovingRayCache; PACKET_LANES],
        done: &mut [bool; PACKET_LANES],
    ) {
        let offset = node.primitive_offset();
        let triangle_count = self.triangle_ids.len();
        for &reference in &self.references[offset..offset + node.primitive_count()] {
            let slot = reference as usize;
            let mut found = |lane: usize, (t, u, v): (f32, f32, f32), primitive, active: &mut u32, t_max: &mut [f32; PACKET_LANES]| {
                if ANY {
                    hits[lane] = Some(Hit { t, primitive, u, v });
                    done[lane] = true;
                    *active &= !(1 << lane);
                } else if best[lane].is_none_or(|b| t < b.t || (t == b.t && primitive < b.primitive)) {
                    best[lane] = Some(Hit { t, primitive, u, v });
                    t_max[lane] = next_up(t).min(rays[lane].t_max);
                }
            };
            if slot < triangle_count {
                let [a, b, c] = self.corners[slot];
                let found_hits = triangle::intersect_watertight_packet(packet, active, a, b, c);
                let mut mask = found_hits.mask;
                // The id only for a hit: a triangle's takes a lookup.
                if mask != 0 {
                    let primitive = self.triangle_ids.get(slot);
                    while mask != 0 {
                        let lane = mask.trailing_zeros() as usize;
                        mask &= mask - 1;
                        found(
                            lane,
                            (found_hits.t[lane], found_hits.u[lane], found_hits.v[lane]),
                            primitive,
                            &mut active,
                            &mut packet.t_max,
                        );
                    }
                }
            } else {
                let mut rest = active;
                while rest != 0 {
                    let lane = rest.trailing_zeros() as usize;
                    rest &= rest - 1;
                    let local = Ray { t_max: packet.t_max[lane], ..rays[lane] };
                    let (hit, primitive) = self.intersect_other(slot, &local, &mut moving_cache[lane]);
                    if let Some(hit) = hit {
                        found(lane, hit, primitive, &mut active, &mut packet.t_max);
                    }
                }
            }
            if ANY && active == 0 {
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::kdtree::KdTreeOptions;
    use crate::accel::Accelerator;
    use crate::testkit::conformance::camera_rays_at;
    use crate::testkit::scenes;

    #[test]
    fn camera_rays_of_neighbouring_pixels_go_together_and_mixed_signs_do_not() {
        let geometry = scenes::random_soup(400, 0.3, 5);
        let camera = camera_rays_at(&geometry.bounds(), 128, 96);
        let together = camera.chunks(PACKET_LANES).filter(|p| traceable_together(p)).count();
        // Only packets across the lines where a component of the direction changes sign (one
        // packet a row for x, a few for y) mix signs.
        assert!(together * 10 >= camera.len() / PACKET_LANES * 9, "{together} of {} packets", camera.len() / PACKET_LANES);
        let mixed = [Ray::new(Vec3::ZERO, Vec3::new(1.0, 0.1, 0.1)), Ray::new(Vec3::ZERO, Vec3::new(-1.0, 0.1, 0.1))];
        assert!(!traceable_together(&mixed));
        assert!(!traceable_together(&[Ray::new(Vec3::ZERO, Vec3::X)]), "a zero component has an infinite inverse");
        assert!(!traceable_together(&[]));
        assert!(!traceable_together(&camera[..PACKET_LANES + 1]));
    }

    #[test]
    fn a_packet_gets_each_rays_own_hit_whatever_its_lanes() {
        let geometry = scenes::random_soup(400, 0.3, 5);
        let tree = KdTree::build(&geometry, &KdTreeOptions::default());
        let camera = camera_rays_at(&geometry.bounds(), 32, 24);
        // Short and empty intervals, and packets of 1 to 8 rays.
        let rays: Vec<Ray> = camera
            .iter()
            .enumerate()
            .map(|(i, r)| match i % 5 {
                0 => Ray { t_max: 0.5 * r.t_max.min(20.0), ..*r },
                1 => Ray { t_min: 3.0, t_max: 3.0, ..*r },
                _ => *r,
            })
            .collect();
        let hits_found = rays.iter().filter(|r| tree.intersect(r).is_some()).count();
        assert!(hits_found > rays.len() / 8, "{hits_found} hits: the rays must see the soup");
        let mut start = 0;
        let mut size = 1;
        while start < rays.len() {
            let packet = &rays[start..(start + size).min(rays.len())];
            let mut hits = [None; PACKET_LANES];
            let mut occluded = [true; PACKET_LANES];
            tree.intersect_packet(packet, &mut hits);
            tree.occluded_packet(packet, &mut occluded);
            for (i, ray) in packet.iter().enumerate() {
                assert_eq!(hits[i], tree.intersect(ray), "ray {}", start + i);
                assert_eq!(occluded[i], tree.occluded(ray), "ray {}", start + i);
            }
            start += size;
            size = size % PACKET_LANES + 1;
        }
    }
}
