//! Smooth closed surfaces around sets of voxels, by marching tetrahedra.
//!
//! The voxel centres are the nodes of a lattice; every lattice cube is split into six tetrahedra
//! around its main diagonal (the Freudenthal split, which matches across neighbouring cubes), so
//! the iso-surface of the 0/1 indicator is a closed, consistently oriented 2-manifold with no
//! ambiguous cases. The iso-level is chosen so the enclosed volume equals the voxels' own volume.

use rustc_hash::{FxHashMap, FxHashSet};

/// A surface enclosing a set of voxels: positions (mm) and triangles whose normals point into the set.
#[derive(Debug, Clone, Default)]
pub struct VoxelSurface {
    /// Positions (mm).
    pub vertices: Vec<[f64; 3]>,
    /// Triangles; their normals point into the enclosed voxel region.
    pub faces: Vec<[u32; 3]>,
    /// Volume enclosed (mm3).
    pub volume_mm3: f64,
    /// The iso-level used (0..1 along each lattice edge).
    pub iso: f64,
}

/// The six tetrahedra of a unit cube, as corner bit masks (bit 0 = x, 1 = y, 2 = z).
const TETS: [[u8; 4]; 6] = [
    [0, 1, 3, 7],
    [0, 1, 5, 7],
    [0, 2, 3, 7],
    [0, 2, 6, 7],
    [0, 4, 5, 7],
    [0, 4, 6, 7],
];

/// The surface around the voxels `set` (given as (i, j, k) of a lattice with voxel edge `size_mm`
/// whose voxel (0, 0, 0) has its centre at `center0`), enclosing exactly their volume.
pub fn surround(set: &[[usize; 3]], center0: [f64; 3], size_mm: f64) -> VoxelSurface {
    if set.is_empty() {
        return VoxelSurface {
            iso: 0.5,
            ..Default::default()
        };
    }
    let member: FxHashSet<[i64; 3]> = set.iter().map(|v| v.map(|c| c as i64)).collect();
    // Only cubes with member and non-member corners carry surface.
    let mut mixed: Vec<[i64; 3]> = Vec::new();
    let mut seen: FxHashSet<[i64; 3]> = FxHashSet::default();
    for v in &member {
        for c in 0..8 {
            let base = [v[0] - (c & 1), v[1] - ((c >> 1) & 1), v[2] - ((c >> 2) & 1)];
            if !seen.insert(base) {
                continue;
            }
            let n = (0..8)
                .filter(|&k| member.contains(&corner(base, k)))
                .count();
            if n < 8 {
                mixed.push(base);
            }
        }
    }
    mixed.sort_unstable();
    let target = set.len() as f64 * size_mm.powi(3);
    // The indicator is 0/1, so which edges and triangles exist does not depend on the level:
    // build them once, then move the vertices along their edges.
    let topo = topology(&mixed, &member, center0, size_mm);
    // Enclosed volume falls as the iso-level rises: bisect for the voxels' volume.
    let (mut lo, mut hi) = (0.02, 0.98);
    let mut iso = 0.5;
    let mut vol = topo.volume(iso);
    for _ in 0..60 {
        if (vol - target).abs() <= 1e-9 * target {
            break;
        }
        if vol > target {
            lo = iso;
        } else {
            hi = iso;
        }
        iso = 0.5 * (lo + hi);
        vol = topo.volume(iso);
    }
    VoxelSurface {
        vertices: topo.positions(iso),
        faces: topo.faces,
        volume_mm3: vol,
        iso,
    }
}

fn corner(base: [i64; 3], k: u8) -> [i64; 3] {
    let k = k as i64;
    [
        base[0] + (k & 1),
        base[1] + ((k >> 1) & 1),
        base[2] + ((k >> 2) & 1),
    ]
}

/// Surface vertices as (member end, other end) of their lattice edge, and oriented triangles.
struct Topology {
    ends: Vec<([f64; 3], [f64; 3])>,
    faces: Vec<[u32; 3]>,
}

impl Topology {
    /// Vertex positions at level `iso`: indicator 1 at the member end, 0 at the other.
    fn positions(&self, iso: f64) -> Vec<[f64; 3]> {
        let t = 1.0 - iso;
        self.ends
            .iter()
            .map(|(a, b)| {
                [
                    a[0] + t * (b[0] - a[0]),
                    a[1] + t * (b[1] - a[1]),
                    a[2] + t * (b[2] - a[2]),
                ]
            })
            .collect()
    }

    /// Volume enclosed at level `iso` (mm3). Normals point into the region, so the divergence
    /// theorem gives minus the volume; the surface is closed, so any reference point works.
    fn volume(&self, iso: f64) -> f64 {
        let p = self.positions(iso);
        let o = p.first().copied().unwrap_or([0.0; 3]);
        let mut v = 0.0;
        for f in &self.faces {
            let a = crate::mesh::sub(p[f[0] as usize], o);
            let b = crate::mesh::sub(p[f[1] as usize], o);
            let c = crate::mesh::sub(p[f[2] as usize], o);
            v -= crate::mesh::det3(a, b, c) / 6.0;
        }
        v
    }
}

fn topology(
    mixed: &[[i64; 3]],
    member: &FxHashSet<[i64; 3]>,
    center0: [f64; 3],
    s: f64,
) -> Topology {
    let mut ends: Vec<([f64; 3], [f64; 3])> = Vec::new();
    let mut faces: Vec<[u32; 3]> = Vec::new();
    let mut edge_vertex: FxHashMap<([i64; 3], [i64; 3]), u32> = FxHashMap::default();
    let pos = |p: [i64; 3]| {
        [
            center0[0] + p[0] as f64 * s,
            center0[1] + p[1] as f64 * s,
            center0[2] + p[2] as f64 * s,
        ]
    };
    for &base in mixed {
        for tet in TETS {
            let nodes = tet.map(|k| corner(base, k));
            let inside = nodes.map(|n| member.contains(&n));
            let count = inside.iter().filter(|&&b| b).count();
            if count == 0 || count == 4 {
                continue;
            }
            let mut vid = |a: [i64; 3], b: [i64; 3]| -> u32 {
                // `a` is the member end.
                *edge_vertex.entry((a, b)).or_insert_with(|| {
                    ends.push((pos(a), pos(b)));
                    (ends.len() - 1) as u32
                })
            };
            let ins: Vec<usize> = (0..4).filter(|&k| inside[k]).collect();
            let outs: Vec<usize> = (0..4).filter(|&k| !inside[k]).collect();
            let mut tris: Vec<[u32; 3]> = Vec::new();
            match ins.len() {
                1 => tris.push([
                    vid(nodes[ins[0]], nodes[outs[0]]),
                    vid(nodes[ins[0]], nodes[outs[1]]),
                    vid(nodes[ins[0]], nodes[outs[2]]),
                ]),
                3 => tris.push([
                    vid(nodes[ins[0]], nodes[outs[0]]),
                    vid(nodes[ins[1]], nodes[outs[0]]),
                    vid(nodes[ins[2]], nodes[outs[0]]),
                ]),
                _ => {
                    let (a, b, c, d) = (
                        vid(nodes[ins[0]], nodes[outs[0]]),
                        vid(nodes[ins[0]], nodes[outs[1]]),
                        vid(nodes[ins[1]], nodes[outs[1]]),
                        vid(nodes[ins[1]], nodes[outs[0]]),
                    );
                    tris.push([a, b, c]);
                    tris.push([a, c, d]);
                }
            }
            // Orient each triangle to face the member side (at mid level; moving the vertices
            // along their edges never flips it).
            let cin = centroid(ins.iter().map(|&k| pos(nodes[k])));
            let cout = centroid(outs.iter().map(|&k| pos(nodes[k])));
            let towards = [cin[0] - cout[0], cin[1] - cout[1], cin[2] - cout[2]];
            let mid = |v: u32| {
                let (a, b) = ends[v as usize];
                [
                    0.5 * (a[0] + b[0]),
                    0.5 * (a[1] + b[1]),
                    0.5 * (a[2] + b[2]),
                ]
            };
            for t in tris {
                let (p, q, r) = (mid(t[0]), mid(t[1]), mid(t[2]));
                let n = crate::mesh::cross(crate::mesh::sub(q, p), crate::mesh::sub(r, p));
                let d = n[0] * towards[0] + n[1] * towards[1] + n[2] * towards[2];
                faces.push(if d >= 0.0 { t } else { [t[0], t[2], t[1]] });
            }
        }
    }
    Topology { ends, faces }
}

fn centroid(pts: impl Iterator<Item = [f64; 3]>) -> [f64; 3] {
    let mut c = [0.0; 3];
    let mut n = 0.0;
    for p in pts {
        for k in 0..3 {
            c[k] += p[k];
        }
        n += 1.0;
    }
    [c[0] / n, c[1] / n, c[2] / n]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Mesh;
    use std::path::Path;

    #[test]
    fn ball_of_voxels_is_closed_and_keeps_its_volume() {
        let mut set = Vec::new();
        for i in 0..21usize {
            for j in 0..21usize {
                for k in 0..21usize {
                    let d = [i as f64 - 10.0, j as f64 - 10.0, k as f64 - 10.0];
                    if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] <= 64.0 {
                        set.push([i, j, k]);
                    }
                }
            }
        }
        let s = surround(&set, [0.0; 3], 0.5);
        let want = set.len() as f64 * 0.125;
        assert!(
            (s.volume_mm3 - want).abs() < 1e-6 * want,
            "{} vs {want}",
            s.volume_mm3
        );
        // Closed and oriented: the mesh validator accepts it, and as a shell facing inward it has
        // negative volume, which the validator flips for a lone shell.
        let (m, w) =
            Mesh::from_indexed(s.vertices.clone(), s.faces.clone(), Path::new("ball")).unwrap();
        assert!(w.iter().any(|w| w.contains("inside-out")), "{w:?}");
        assert!((m.volume_and_centroid().0 - want).abs() < 1e-6 * want);
    }

    #[test]
    fn two_separate_blobs_give_two_shells() {
        let set = vec![[0, 0, 0], [1, 0, 0], [5, 5, 5]];
        let s = surround(&set, [0.0; 3], 1.0);
        let (m, _) = Mesh::from_indexed(s.vertices, s.faces, Path::new("blobs")).unwrap();
        assert_eq!(m.shell_count(), 2);
    }
}
