//! Cross-sections of a mesh at the layers' mid-planes: the pieces each face contributes, chained
//! into closed rings and normalised into one outline per layer.

use crate::util::geom2d::{self, Fill, Grid, MultiPolygon};
use crate::{Error, Result};

/// The mid-planes of a layer stack: `n` layers of thickness `t` from `s0` along the slice direction.
#[derive(Debug, Clone, Copy)]
pub(super) struct MidPlanes {
    /// Start of the stack (mm).
    pub(super) s0: f64,
    /// Layer thickness (mm).
    pub(super) t: f64,
    /// Number of layers.
    pub(super) n: usize,
}

impl MidPlanes {
    /// Mid-plane of layer `i` (mm).
    fn mid(&self, i: usize) -> f64 {
        self.s0 + (i as f64 + 0.5) * self.t
    }
}

/// One directed piece of a cross-section, keyed by the mesh edges it starts and ends on.
struct Seg {
    start_key: (u32, u32),
    end_key: (u32, u32),
    from: [f64; 2],
}

/// The outline of every layer: the cross-section of the mesh at its mid-plane, normalised on
/// `grid`. `s` and `uv` are each vertex's height along `n` and its layer coordinates (mm).
/// Fails, naming the layer and the mesh edge, where a cross-section does not close.
pub(super) fn sections(
    faces: &[[u32; 3]],
    s: &[f64],
    uv: &[[f64; 2]],
    planes: MidPlanes,
    grid: &Grid,
) -> Result<Vec<MultiPolygon>> {
    let segs = pieces(faces, s, uv, planes);
    let mut layers = Vec::with_capacity(planes.n);
    for (i, layer_segs) in segs.iter().enumerate() {
        // Every mesh reaching the slicer is a validated closed solid, so this is buoyant's fault.
        let loops = chain(layer_segs).map_err(|(a, b)| {
            Error::internal(
                "slicing",
                format!(
                    "layer {i} (mid-plane s = {:.4} mm): the cross-section does not close at mesh \
                     edge {a}-{b}: the mesh given to the slicer is not closed",
                    planes.mid(i)
                ),
            )
        })?;
        // Points within a fraction of a grid step of their neighbours' chord carry no shape that
        // snapping keeps, but land on different grid points in every layer: on a vertical wall
        // they would make consecutive outlines differ by slivers thinner than the caps resolve.
        let eps = 0.25 * grid.resolution_mm();
        let loops: Vec<Vec<[f64; 2]>> = loops.iter().map(|r| drop_collinear(r, eps)).collect();
        let refs: Vec<&[[f64; 2]]> = loops.iter().map(Vec::as_slice).collect();
        // The solid is where the winding number is positive (see `mesh`); a section inherits it.
        layers.push(geom2d::normalize(grid, &refs, Fill::Positive));
    }
    Ok(layers)
}

/// Distance (mm) from `p` to the segment a-b when `p` projects strictly inside it, else infinity.
fn off_chord(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let w = [p[0] - a[0], p[1] - a[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    let t = w[0] * d[0] + w[1] * d[1];
    if !(l2 > 0.0 && t > 0.0 && t < l2) {
        return f64::INFINITY;
    }
    (w[0] * d[1] - w[1] * d[0]).abs() / l2.sqrt()
}

/// The ring without the points lying within `eps_mm` of the chord between the points kept on
/// either side (every dropped point stays within `eps_mm` of the simplified ring). It starts at
/// the point farthest off its neighbours' chord, so the result does not depend on where the
/// ring was entered: the vertices of a vertical wall's edges are kept in every layer, and the
/// points interpolated on its faces' diagonals are dropped.
fn drop_collinear(ring: &[[f64; 2]], eps_mm: f64) -> Vec<[f64; 2]> {
    let n = ring.len();
    if n < 4 {
        return ring.to_vec();
    }
    let dev = |k: usize| off_chord(ring[k], ring[(k + n - 1) % n], ring[(k + 1) % n]);
    let start = (0..n)
        .max_by(|&a, &b| dev(a).total_cmp(&dev(b)).then(b.cmp(&a)))
        .unwrap_or(0);
    let mut out = vec![ring[start]];
    let mut dropped: Vec<[f64; 2]> = Vec::new();
    for j in 1..n {
        let p = ring[(start + j) % n];
        let next = ring[(start + j + 1) % n];
        let a = out[out.len() - 1];
        let fits = |q: [f64; 2]| off_chord(q, a, next) <= eps_mm;
        if fits(p) && dropped.iter().all(|&q| fits(q)) {
            dropped.push(p);
        } else {
            out.push(p);
            dropped.clear();
        }
    }
    out
}

/// Buckets the cross-section pieces of every face by layer.
fn pieces(faces: &[[u32; 3]], s: &[f64], uv: &[[f64; 2]], planes: MidPlanes) -> Vec<Vec<Seg>> {
    let (s0, thickness_mm, n_layers) = (planes.s0, planes.t, planes.n);
    let mut segs: Vec<Vec<Seg>> = (0..n_layers).map(|_| Vec::new()).collect();
    for f in faces {
        let fs = [s[f[0] as usize], s[f[1] as usize], s[f[2] as usize]];
        let lo = fs[0].min(fs[1]).min(fs[2]);
        let hi = fs[0].max(fs[1]).max(fs[2]);
        // Layers whose mid-plane h satisfies lo < h <= hi (a vertex at h counts as above).
        let mut i0 = (((lo - s0) / thickness_mm) - 0.5).floor().max(0.0) as usize;
        while i0 < n_layers && planes.mid(i0) <= lo {
            i0 += 1;
        }
        let mut i = i0;
        while i < n_layers && planes.mid(i) <= hi {
            let h = planes.mid(i);
            let above = [fs[0] >= h, fs[1] >= h, fs[2] >= h];
            let (mut start, mut end) = (None, None);
            for e in 0..3 {
                let (a, b) = (e, (e + 1) % 3);
                if above[a] && !above[b] {
                    start = Some((f[a], f[b]));
                } else if !above[a] && above[b] {
                    end = Some((f[a], f[b]));
                }
            }
            if let (Some((a, b)), Some((c, d))) = (start, end) {
                // The face on the far side of the end edge traverses it d -> c as its start edge.
                segs[i].push(Seg {
                    start_key: (a, b),
                    end_key: (d, c),
                    from: edge_point(s, uv, a, b, h),
                });
            }
            i += 1;
        }
    }
    segs
}

/// Where the section at height `h` crosses the mesh edge a-b (layer coordinates, mm).
fn edge_point(s: &[f64], uv: &[[f64; 2]], a: u32, b: u32, h: f64) -> [f64; 2] {
    // Canonical order so both faces of an edge compute bit-identical points.
    let (lo, hi) = if a < b {
        (a as usize, b as usize)
    } else {
        (b as usize, a as usize)
    };
    if s[lo] == h {
        return uv[lo];
    }
    if s[hi] == h {
        return uv[hi];
    }
    let t = (h - s[lo]) / (s[hi] - s[lo]);
    [
        uv[lo][0] + t * (uv[hi][0] - uv[lo][0]),
        uv[lo][1] + t * (uv[hi][1] - uv[lo][1]),
    ]
}

/// Chains the pieces of one section into closed loops; on failure returns the open mesh edge.
fn chain(segs: &[Seg]) -> std::result::Result<Vec<Vec<[f64; 2]>>, (u32, u32)> {
    // Start keys sorted once; a binary search finds the successor (deterministic, no hashing order).
    let mut starts: Vec<((u32, u32), usize)> = segs
        .iter()
        .enumerate()
        .map(|(k, g)| (g.start_key, k))
        .collect();
    starts.sort_unstable();
    let mut used = vec![false; segs.len()];
    let mut loops = Vec::new();
    for first in 0..segs.len() {
        if used[first] {
            continue;
        }
        let mut ring: Vec<[f64; 2]> = Vec::new();
        let mut cur = first;
        loop {
            used[cur] = true;
            let p = segs[cur].from;
            if ring.last() != Some(&p) {
                ring.push(p);
            }
            let key = segs[cur].end_key;
            if key == segs[first].start_key {
                break;
            }
            let lo = starts.partition_point(|e| e.0 < key);
            let mut found = None;
            let mut j = lo;
            while j < starts.len() && starts[j].0 == key {
                if !used[starts[j].1] {
                    found = Some(starts[j].1);
                    break;
                }
                j += 1;
            }
            match found {
                Some(k) => cur = k,
                None => return Err(key),
            }
        }
        while ring.len() > 1 && ring.first() == ring.last() {
            ring.pop();
        }
        if ring.len() >= 3 {
            loops.push(ring);
        }
    }
    Ok(loops)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::slice::slice;
    use crate::mesh::shapes::{Terrace, circle_ring, rect_ring, terraced};

    #[test]
    fn drop_collinear_keeps_corners_and_drops_points_on_chords() {
        // A square with points a hair off its sides (as interpolated on a wall's diagonal), in
        // every rotation of the ring: the result is the four corners.
        let ring = [
            [0.0, 0.0],
            [3.7, 1e-14],
            [10.0, 0.0],
            [10.0 - 1e-15, 6.1],
            [10.0, 10.0],
            [0.0, 10.0],
            [1e-14, 2.9],
        ];
        for r in 0..ring.len() {
            let mut rot = ring.to_vec();
            rot.rotate_left(r);
            let mut out = drop_collinear(&rot, 1e-9);
            out.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
            assert_eq!(
                out,
                [[0.0, 0.0], [0.0, 10.0], [10.0, 0.0], [10.0, 10.0]],
                "rotation {r}"
            );
        }
        // A real bump (1 um) is kept; a run of near-collinear points may not drift.
        assert_eq!(
            drop_collinear(&[[0.0, 0.0], [5.0, 1e-3], [10.0, 0.0], [5.0, 5.0]], 1e-9).len(),
            4
        );
        let run: Vec<[f64; 2]> = (0..=10)
            .map(|k| [k as f64, if k % 2 == 1 { 0.6e-9 } else { 0.0 }])
            .chain([[5.0, 5.0]])
            .collect();
        let out = drop_collinear(&run, 1e-9);
        for p in &run {
            let d = (0..out.len())
                .map(|j| {
                    crate::util::geom2d::point_segment_distance(
                        *p,
                        out[j],
                        out[(j + 1) % out.len()],
                    )
                })
                .fold(f64::INFINITY, f64::min);
            assert!(d <= 1e-9, "{p:?} is {d} mm off the simplified ring");
        }
    }

    #[test]
    fn vertical_walls_give_bit_identical_outlines_in_every_layer() {
        // Issue 13: holes tessellated as one quad per side (long triangles) made every layer's
        // outline differ from its neighbour's by slivers along the walls.
        let plate = Terrace::new(rect_ring(0.0, 0.0, 114.3, 76.2), 28.575)
            .with(Terrace::new(circle_ring([20.0, 20.0], 3.175, 28, 0.0), 0.0))
            .with(Terrace::new(circle_ring([70.0, 40.0], 9.525, 48, 7.5), 0.0));
        let soup = terraced(&plate).unwrap();
        let v: Vec<[f64; 3]> = soup
            .vertices
            .iter()
            .map(|p| p.map(|c| c as f32 as f64))
            .collect();
        for t in [3.1, 3.2, 3.175] {
            let s = slice(&v, &soup.faces, [0.0, 0.0, 1.0], t).unwrap();
            for i in 1..s.len() - 1 {
                assert_eq!(s.layer(i), s.layer(0), "t {t}: layer {i}");
            }
        }
    }
}
