//! Exact sharing of vertex positions: every distinct position gets one index, numbered in the
//! order positions are first seen, so the same file always gives the same vertex list.
//!
//! A std hash map with the Fx hasher, keyed by the position's exact bits (for a binary STL its
//! f32 bits: 12 bytes, so 16-byte slots). Kept after measuring alternatives on the 1 M-triangle STL
//! of `analyze_bench` (2 cores): an own open-addressing table with 8-byte tagged slots and batched
//! lookups (level with Fx, 20 % slower with a strong hash), chunks shared locally then merged, two
//! threads on two halves or two hash partitions, and a cache of recent corners were none faster.
//! Exporters write neighbouring triangles together, so a repeated corner's slot is still in cache.

use std::hash::Hash;

use rustc_hash::FxHashMap;

/// Identical positions shared: each distinct key gets one index into `positions`.
pub(super) struct Dedup<K> {
    map: FxHashMap<K, u32>,
    /// The distinct positions, in order of first use.
    pub positions: Vec<[f64; 3]>,
}

impl<K: Hash + Eq> Dedup<K> {
    /// An empty map with room for `n` distinct positions before it grows.
    pub(super) fn with_capacity(n: usize) -> Self {
        let mut map = FxHashMap::default();
        map.reserve(n);
        Dedup {
            map,
            positions: Vec::with_capacity(n),
        }
    }

    /// The index of the position `p` with key `key` (added if new).
    #[inline]
    pub(super) fn index(&mut self, key: K, p: [f64; 3]) -> u32 {
        let positions = &mut self.positions;
        let next = positions.len() as u32;
        *self.map.entry(key).or_insert_with(|| {
            positions.push(p);
            next
        })
    }
}

impl<K: Hash + Eq + Copy> Dedup<K> {
    /// The triangle whose corners have keys `k` at positions `p`, its corners shared; `None`
    /// (nothing stored) when two corners are the same point.
    #[inline]
    pub(super) fn triangle(&mut self, k: [K; 3], p: [[f64; 3]; 3]) -> Option<[u32; 3]> {
        if k[0] == k[1] || k[1] == k[2] || k[2] == k[0] {
            return None;
        }
        Some([
            self.index(k[0], p[0]),
            self.index(k[1], p[1]),
            self.index(k[2], p[2]),
        ])
    }
}

/// A position's exact key: its bits, with -0.0 taken as +0.0 (the same point).
#[inline]
pub(super) fn key64(p: [f64; 3]) -> [u64; 3] {
    p.map(|c| if c == 0.0 { 0 } else { c.to_bits() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_are_numbered_in_order_of_first_use_and_signed_zeros_are_one() {
        let mut d = Dedup::with_capacity(1);
        let ps = [
            [1.0, 2.0, 3.0],
            [0.0; 3],
            [1.0, 2.0, 3.0],
            [-0.0, 0.0, -0.0],
            [4.0; 3],
        ];
        let idx: Vec<u32> = ps.iter().map(|&p| d.index(key64(p), p)).collect();
        assert_eq!(idx, [0, 1, 0, 1, 2]);
        assert_eq!(d.positions, [[1.0, 2.0, 3.0], [0.0; 3], [4.0; 3]]);
    }

    #[test]
    fn triangles_with_a_repeated_point_store_nothing() {
        let mut d = Dedup::with_capacity(4);
        let t = |p: [[f64; 3]; 3]| (p.map(key64), p);
        let (k, p) = t([[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
        assert_eq!(d.triangle(k, p), Some([0, 1, 2]));
        let (k, p) = t([[2.0; 3], [-0.0, 0.0, 0.0], [0.0; 3]]);
        assert_eq!(d.triangle(k, p), None);
        assert_eq!(d.positions.len(), 3);
    }
}
