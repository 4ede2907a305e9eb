//! The exact sweep's events packed into `u64`s (the position's order-preserving bits, the
//! kind, the local primitive index: sorting the integers sorts the events) and their radix
//! sort.

use crate::math::Aabb;

pub(super) const END: u64 = 0;
pub(super) const PLANAR: u64 = 1;
pub(super) const START: u64 = 2;
pub(super) const PRIMITIVE_BITS: u32 = 30;
const PRIMITIVE_MASK: u64 = (1 << PRIMITIVE_BITS) - 1;
/// The largest primitive count the event packing can hold.
pub(in crate::accel::kdtree) const MAX_PRIMITIVES: usize = (1 << PRIMITIVE_BITS) - 1;

#[inline]
fn order_bits(x: f32) -> u32 {
    let bits = (x + 0.0).to_bits(); // −0 → +0
    if bits & 0x8000_0000 != 0 {
        !bits
    } else {
        bits | 0x8000_0000
    }
}

#[inline]
pub(super) fn from_order_bits(b: u32) -> f32 {
    if b & 0x8000_0000 != 0 {
        f32::from_bits(b & 0x7FFF_FFFF)
    } else {
        f32::from_bits(!b)
    }
}

#[inline]
fn event(position: f32, kind: u64, primitive: u32) -> u64 {
    (u64::from(order_bits(position)) << 32) | (kind << PRIMITIVE_BITS) | u64::from(primitive)
}

#[inline]
pub(super) fn event_kind(e: u64) -> u64 {
    (e >> PRIMITIVE_BITS) & 3
}

#[inline]
pub(super) fn event_primitive(e: u64) -> u32 {
    (e & PRIMITIVE_MASK) as u32
}

#[inline]
pub(super) fn event_position(e: u64) -> f32 {
    from_order_bits((e >> 32) as u32)
}

pub(super) fn push_events(events: &mut [Vec<u64>; 3], bounds: &Aabb, primitive: u32) {
    for (axis, list) in events.iter_mut().enumerate() {
        let (lo, hi) = (bounds.min[axis], bounds.max[axis]);
        if lo == hi {
            list.push(event(lo, PLANAR, primitive));
        } else {
            list.push(event(lo, START, primitive));
            list.push(event(hi, END, primitive));
        }
    }
}

/// Sorts `events` by position and kind, the order the build needs: among events of equal
/// position and kind, the order of their primitives changes no count, no plane and (with
/// each leaf's references sorted) no part of the tree. Up to 256 events by the standard sort
/// (of the whole key); longer lists by a stable least-significant-digit radix sort over the 34
/// bits above the primitive index in three passes of 11, 11 and 12 bits (a general radix sort
/// of `u64` would make eight byte passes), a pass skipped when every event has the same digit.
pub(super) fn sort_events(events: &mut Vec<u64>) {
    const DIGITS: [(u32, usize); 3] = [(PRIMITIVE_BITS, 11), (PRIMITIVE_BITS + 11, 11), (PRIMITIVE_BITS + 22, 12)];
    if events.len() <= 256 {
        events.sort_unstable();
        return;
    }
    let mut counts = [vec![0u32; 1 << 11], vec![0u32; 1 << 11], vec![0u32; 1 << 12]];
    for &e in events.iter() {
        for (count, &(shift, bits)) in counts.iter_mut().zip(&DIGITS) {
            count[((e >> shift) as usize) & ((1 << bits) - 1)] += 1;
        }
    }
    let mut scratch = vec![0u64; events.len()];
    for (count, &(shift, bits)) in counts.iter_mut().zip(&DIGITS) {
        if count.iter().any(|&c| c as usize == events.len()) {
            continue;
        }
        // Counts to starting offsets.
        let mut offset = 0;
        for c in count.iter_mut() {
            (*c, offset) = (offset, offset + *c);
        }
        for &e in events.iter() {
            let slot = &mut count[((e >> shift) as usize) & ((1 << bits) - 1)];
            scratch[*slot as usize] = e;
            *slot += 1;
        }
        std::mem::swap(events, &mut scratch);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::scenes::TestRng;

    #[test]
    fn event_packing_sorts_by_position_then_kind() {
        let mut e = [
            event(1.0, START, 5),
            event(-2.0, END, 1),
            event(1.0, END, 9),
            event(-0.0, PLANAR, 3),
            event(0.0, START, 2),
            event(1.0, PLANAR, 0),
        ];
        e.sort_unstable();
        let decoded: Vec<(f32, u64, u32)> = e.iter().map(|&e| (event_position(e), event_kind(e), event_primitive(e))).collect();
        assert_eq!(decoded, vec![(-2.0, END, 1), (0.0, PLANAR, 3), (0.0, START, 2), (1.0, END, 9), (1.0, PLANAR, 0), (1.0, START, 5)]);
    }

    #[test]
    fn the_event_sort_orders_positions_and_kinds() {
        // Positions of both signs with many repeats, every kind, shuffled primitive indices.
        let mut rng = TestRng::new(0x2545_f491_4f6c_dd1d);
        for len in [0, 1, 200, 257, 5000] {
            let mut events: Vec<u64> = (0..len)
                .map(|i| {
                    let position = (rng.below(64) as f32 - 32.0) * 0.37;
                    event(position, rng.below(3) as u64, i as u32 ^ 0x155)
                })
                .collect();
            let mut expected = events.clone();
            sort_events(&mut events);
            assert!(events.windows(2).all(|w| w[0] >> PRIMITIVE_BITS <= w[1] >> PRIMITIVE_BITS), "{len}");
            events.sort_unstable();
            expected.sort_unstable();
            assert_eq!(events, expected, "a permutation");
        }
        // Every event at one position and kind: the passes are skipped, the order kept.
        let mut same: Vec<u64> = (0..1000).rev().map(|i| event(1.5, START, i)).collect();
        let before = same.clone();
        sort_events(&mut same);
        assert_eq!(same, before);
    }
}
