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
        let loops = chain(layer_segs).map_err(|(a, b)| {
            Error::Invalid(format!(
                "layer {i} (mid-plane s = {:.4} mm): the cross-section does not close at mesh edge {a}-{b}; \
                 the mesh is not closed",
                planes.mid(i)
            ))
        })?;
        let refs: Vec<&[[f64; 2]]> = loops.iter().map(Vec::as_slice).collect();
        layers.push(geom2d::normalize(grid, &refs, Fill::NonZero));
    }
    Ok(layers)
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
