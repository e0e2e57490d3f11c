//! Where two shells of a mesh cross each other: an exact triangle-triangle crossing test (Shewchuk's
//! orient3d from the `robust` crate) and a uniform grid over the region two shells share.
//!
//! What counts as crossing: the two surfaces pass through each other along a segment of positive
//! length, so the solids they bound overlap in a positive volume there. Touching does not count:
//! faces lying in one plane (two boxes sharing a face), an edge or a vertex resting on the other
//! surface, a void resting against its outer shell. A crossing is found where one triangle's
//! interior is cut by the other's plane along a segment that also runs through the other's
//! interior, or where a fold (an edge with its two triangles on opposite sides) lies in the other
//! triangle's plane through its interior (a sphere's equator lying in a box face). Not detected: a
//! crossing that runs only along edges of both shells at once (two folds on one line).

use rayon::prelude::*;

use super::Mesh;

/// Two shells that cross, and one point (mm) on both of them where they do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Crossing {
    /// The lower shell index.
    pub a: u32,
    /// The higher shell index.
    pub b: u32,
    /// A point of the crossing (mm), the middle of one crossing segment.
    pub at: [f64; 3],
}

/// A triangle (corners in mm) with, for each edge k (corner k to k+1), the far corner of the
/// triangle across that edge.
#[derive(Debug, Clone, Copy)]
pub(super) struct Tri {
    /// Corners, counter-clockwise seen from the side the triangle faces.
    pub p: [[f64; 3]; 3],
    /// For edge k, the corner of the neighbouring triangle that is not on the edge.
    pub across: [[f64; 3]; 3],
}

/// Six times the signed volume of (a, b, c, d): positive when d lies on the side the normal
/// (b - a) x (c - a) points to. Exact in sign.
pub fn volume6(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> f64 {
    let k = |p: [f64; 3]| robust::Coord3D {
        x: p[0],
        y: p[1],
        z: p[2],
    };
    // robust::orient3d is positive when d lies below the plane of a, b, c (the other side).
    -robust::orient3d(k(a), k(b), k(c), k(d))
}

fn sign(x: f64) -> i8 {
    if x > 0.0 {
        1
    } else if x < 0.0 {
        -1
    } else {
        0
    }
}

/// One end of a triangle's cut by the other triangle's plane: the edge (hi, lo) it lies on, hi on
/// the side of the other plane's normal (or on it) and lo on the far side (or on it), and their
/// signed distances (scaled) for placing the point.
#[derive(Debug, Clone, Copy)]
struct End {
    hi: [f64; 3],
    lo: [f64; 3],
    d_hi: f64,
    d_lo: f64,
}

impl End {
    fn new(apex: [f64; 3], d_apex: f64, other: [f64; 3], d_other: f64) -> End {
        if d_apex > 0.0 {
            End {
                hi: apex,
                lo: other,
                d_hi: d_apex,
                d_lo: d_other,
            }
        } else {
            End {
                hi: other,
                lo: apex,
                d_hi: d_other,
                d_lo: d_apex,
            }
        }
    }

    /// The point (mm) where the edge meets the plane (rounded; only for messages).
    fn point(&self) -> [f64; 3] {
        let t = self.d_hi / (self.d_hi - self.d_lo);
        [0, 1, 2].map(|k| self.hi[k] + t * (self.lo[k] - self.hi[k]))
    }
}

/// How triangle `t` meets the plane of `o`: the two ends of its cut (the segment on the line
/// where the planes meet), and whether it is a fold (an edge of `t` in the plane, its two sides on
/// opposite sides) rather than a strict crossing. None when `t` only touches the plane or stays on
/// one side of it.
fn cut(t: &Tri, o: &Tri) -> Option<([End; 2], bool)> {
    let d = t.p.map(|x| volume6(o.p[0], o.p[1], o.p[2], x));
    let s = d.map(sign);
    let (pos, neg) = (
        s.iter().filter(|&&x| x > 0).count(),
        s.iter().filter(|&&x| x < 0).count(),
    );
    let (apex, fold) = if pos >= 1 && neg >= 1 {
        // The corner alone on its side: the cut runs over its two edges.
        let i = if pos == 1 {
            s.iter().position(|&x| x > 0)?
        } else {
            s.iter().position(|&x| x < 0)?
        };
        (i, false)
    } else if pos + neg == 1 {
        let i = s.iter().position(|&x| x != 0)?;
        let j = (i + 1) % 3;
        // Edge j runs from corner j to corner i + 2, the edge lying in the plane.
        let far = sign(volume6(o.p[0], o.p[1], o.p[2], t.across[j]));
        if far != -s[i] {
            return None;
        }
        (i, true)
    } else {
        return None;
    };
    let (j, k) = ((apex + 1) % 3, (apex + 2) % 3);
    let end = |m: usize| End::new(t.p[apex], d[apex], t.p[m], d[m]);
    Some(([end(j), end(k)], fold))
}

/// Whether triangles `p` and `q` cross (see the module doc), and if so a point of the crossing.
pub(super) fn crossing(p: &Tri, q: &Tri) -> Option<[f64; 3]> {
    let (a, a_fold) = cut(p, q)?;
    let (b, b_fold) = cut(q, p)?;
    if a_fold && b_fold {
        return None;
    }
    // On the line where the planes meet, ordered along n_q x n_p, the sign of
    // volume6(a.hi, a.lo, b.hi, b.lo) is the sign of (position of a - position of b): a
    // crossing needs some end of each cut strictly before some end of the other.
    let mut before = false;
    let mut after = false;
    for x in &a {
        for y in &b {
            match sign(volume6(x.hi, x.lo, y.hi, y.lo)) {
                1 => after = true,
                -1 => before = true,
                _ => {}
            }
        }
    }
    if !(before && after) {
        return None;
    }
    // The middle of the overlap, in floating point (only for messages).
    let ends = [a[0].point(), a[1].point(), b[0].point(), b[1].point()];
    let dir = super::cross(
        super::cross(super::sub(q.p[1], q.p[0]), super::sub(q.p[2], q.p[0])),
        super::cross(super::sub(p.p[1], p.p[0]), super::sub(p.p[2], p.p[0])),
    );
    let along = |x: [f64; 3]| x[0] * dir[0] + x[1] * dir[1] + x[2] * dir[2];
    let first = |u: [f64; 3], v: [f64; 3]| if along(u) <= along(v) { u } else { v };
    let last = |u: [f64; 3], v: [f64; 3]| if along(u) >= along(v) { u } else { v };
    // The overlap runs from the later start to the earlier end.
    let lo = last(first(ends[0], ends[1]), first(ends[2], ends[3]));
    let hi = first(last(ends[0], ends[1]), last(ends[2], ends[3]));
    Some([0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k])))
}

/// Face `f` of `mesh` as a [`Tri`].
fn tri(mesh: &Mesh, f: usize) -> Tri {
    let t = mesh.faces[f];
    let across = [0, 1, 2].map(|k| {
        let g = mesh.faces[mesh.neighbors[f][k] as usize];
        let (a, b) = (t[k], t[(k + 1) % 3]);
        let v = g.iter().copied().find(|&v| v != a && v != b).unwrap_or(a);
        mesh.vertices[v as usize]
    });
    Tri {
        p: mesh.triangle(f),
        across,
    }
}

/// Axis-aligned box `(lo, hi)` (mm).
type Aabb = ([f64; 3], [f64; 3]);

fn tri_box(t: &[[f64; 3]; 3]) -> Aabb {
    let mut b = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in t {
        for k in 0..3 {
            b.0[k] = b.0[k].min(p[k]);
            b.1[k] = b.1[k].max(p[k]);
        }
    }
    b
}

fn overlaps(a: &Aabb, b: &Aabb) -> bool {
    (0..3).all(|k| a.0[k] <= b.1[k] && b.0[k] <= a.1[k])
}

/// Every pair of shells that cross, with a point of their crossing, ordered by (a, b). Only
/// shells whose bounding boxes overlap are compared, and only their triangles inside the shared
/// box, through a uniform grid; the pairs run in parallel, each one in a fixed order, so the
/// result does not depend on the thread count.
pub(super) fn find_crossings(mesh: &Mesh) -> Vec<Crossing> {
    let n = mesh.shells;
    if n < 2 {
        return Vec::new();
    }
    let mut faces_of: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut bbox = vec![([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]); n];
    for (f, &s) in mesh.shell_of_face.iter().enumerate() {
        faces_of[s as usize].push(f as u32);
        let b = tri_box(&mesh.triangle(f));
        let sb = &mut bbox[s as usize];
        for k in 0..3 {
            sb.0[k] = sb.0[k].min(b.0[k]);
            sb.1[k] = sb.1[k].max(b.1[k]);
        }
    }
    // Sweep over x: a shell is compared with the later-starting shells that start before it ends.
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| bbox[i].0[0].total_cmp(&bbox[j].0[0]).then(i.cmp(&j)));
    let mut pairs = Vec::new();
    for (x, &s) in order.iter().enumerate() {
        for &t in &order[x + 1..] {
            if bbox[t].0[0] > bbox[s].1[0] {
                break;
            }
            if overlaps(&bbox[s], &bbox[t]) {
                pairs.push((s.min(t), s.max(t)));
            }
        }
    }
    pairs.sort_unstable();
    pairs
        .par_iter()
        .filter_map(|&(s, t)| {
            let shared = (
                [0, 1, 2].map(|k| bbox[s].0[k].max(bbox[t].0[k])),
                [0, 1, 2].map(|k| bbox[s].1[k].min(bbox[t].1[k])),
            );
            first_crossing(mesh, &faces_of[s], &faces_of[t], &shared).map(|at| Crossing {
                a: s as u32,
                b: t as u32,
                at,
            })
        })
        .collect()
}

/// The first crossing (in face order) between faces `fa` and `fb` inside the box `shared`, found
/// through a uniform grid of about as many cells as triangles.
fn first_crossing(mesh: &Mesh, fa: &[u32], fb: &[u32], shared: &Aabb) -> Option<[f64; 3]> {
    let inside = |fs: &[u32]| -> Vec<(u32, Aabb)> {
        fs.iter()
            .map(|&f| (f, tri_box(&mesh.triangle(f as usize))))
            .filter(|(_, b)| overlaps(b, shared))
            .collect()
    };
    let (a, b) = (inside(fa), inside(fb));
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let grid = Grid::new(shared, a.len() + b.len());
    let mut start = vec![0u32; grid.cells() + 1];
    for (_, bx) in &a {
        grid.each_cell(bx, |c| start[c + 1] += 1);
    }
    for c in 0..grid.cells() {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut slots = vec![0u32; start[grid.cells()] as usize];
    for (i, (_, bx)) in a.iter().enumerate() {
        grid.each_cell(bx, |c| {
            slots[fill[c] as usize] = i as u32;
            fill[c] += 1;
        });
    }
    let tris_a: Vec<Tri> = a.iter().map(|&(f, _)| tri(mesh, f as usize)).collect();
    let mut tested = vec![u32::MAX; a.len()];
    for (j, (g, bx)) in b.iter().enumerate() {
        let q = tri(mesh, *g as usize);
        let mut found = None;
        grid.each_cell(bx, |c| {
            if found.is_some() {
                return;
            }
            for &i in &slots[start[c] as usize..start[c + 1] as usize] {
                let i = i as usize;
                if tested[i] == j as u32 || !overlaps(&a[i].1, bx) {
                    continue;
                }
                tested[i] = j as u32;
                if let Some(at) = crossing(&tris_a[i], &q) {
                    found = Some(at);
                    return;
                }
            }
        });
        if found.is_some() {
            return found;
        }
    }
    None
}

/// A uniform grid over a box (mm).
struct Grid {
    lo: [f64; 3],
    cell: [f64; 3],
    dims: [usize; 3],
}

impl Grid {
    /// About `items` cells, cubes as far as the box allows (a flat box gets one layer).
    fn new(b: &Aabb, items: usize) -> Grid {
        let ext = [0, 1, 2].map(|k| (b.1[k] - b.0[k]).max(0.0));
        let big = ext.iter().cloned().fold(0.0, f64::max);
        let floor = big / 64.0;
        let vol: f64 = ext.iter().map(|&e| e.max(floor)).product();
        let h = (vol / items.max(1) as f64).cbrt();
        let dims = ext.map(|e| {
            if h > 0.0 && e > 0.0 {
                ((e / h).ceil() as usize).clamp(1, 256)
            } else {
                1
            }
        });
        let cell = [0, 1, 2].map(|k| {
            if dims[k] > 1 {
                ext[k] / dims[k] as f64
            } else {
                f64::INFINITY
            }
        });
        Grid {
            lo: b.0,
            cell,
            dims,
        }
    }

    fn cells(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// Cell coordinate of `x` along axis k, clamped to the grid (monotone in x).
    fn at(&self, k: usize, x: f64) -> usize {
        let c = ((x - self.lo[k]) / self.cell[k]).floor();
        if c.is_nan() || c < 0.0 {
            0
        } else {
            (c as usize).min(self.dims[k] - 1)
        }
    }

    /// Call `f` with every cell the box touches.
    fn each_cell(&self, b: &Aabb, mut f: impl FnMut(usize)) {
        let r = |k: usize| self.at(k, b.0[k])..=self.at(k, b.1[k]);
        for z in r(2) {
            for y in r(1) {
                for x in r(0) {
                    f((z * self.dims[1] + y) * self.dims[0] + x);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::shapes::{Soup, cuboid};
    use rand::{RngExt, SeedableRng};
    use std::path::Path;

    fn t(p: [[f64; 3]; 3]) -> Tri {
        // Far corners well away from every plane used here, so no fold is read by accident.
        Tri {
            p,
            across: [[1e3, 1e3, 1e3]; 3],
        }
    }

    fn crossings_of(soup: Soup) -> Vec<Crossing> {
        let (m, _) = Mesh::from_indexed(soup.vertices, soup.faces, Path::new("t")).unwrap();
        find_crossings(&m)
    }

    #[test]
    fn crossing_triangles_are_found_touching_ones_are_not() {
        let p = t([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 4.0, 0.0]]);
        let through = t([[1.0, 1.0, -1.0], [1.0, 1.0, 1.0], [2.0, -1.0, 0.0]]);
        let at = crossing(&p, &through).expect("crossing");
        assert!(at[2].abs() < 1e-12, "{at:?}");
        assert!(crossing(&through, &p).is_some());
        // Coplanar overlap, an edge resting on the face, a corner touching it: all touching.
        let coplanar = t([[1.0, 1.0, 0.0], [3.0, 1.0, 0.0], [1.0, 3.0, 0.0]]);
        assert!(crossing(&p, &coplanar).is_none());
        let resting = t([[1.0, 1.0, 0.0], [2.0, 1.0, 0.0], [1.5, 1.0, 2.0]]);
        assert!(crossing(&p, &resting).is_none());
        let corner = t([[1.0, 1.0, 0.0], [2.0, 1.0, 1.0], [1.0, 2.0, 1.0]]);
        assert!(crossing(&p, &corner).is_none());
        // Cut by the plane but beside the triangle.
        let beside = t([[5.0, 5.0, -1.0], [5.0, 5.0, 1.0], [6.0, 4.0, 0.0]]);
        assert!(crossing(&p, &beside).is_none());
    }

    #[test]
    fn overlapping_cubes_cross_even_through_diagonals() {
        // Every crossing segment of these cubes starts and ends on face diagonals.
        let c = crossings_of(cuboid([0.0; 3], [10.0; 3]).join(cuboid([5.0; 3], [15.0; 3])));
        assert_eq!(c.len(), 1, "{c:?}");
        assert_eq!((c[0].a, c[0].b), (0, 1));
        assert!(c[0].at.iter().all(|&x| (5.0..=10.0).contains(&x)), "{c:?}");
    }

    #[test]
    fn cubes_sharing_a_face_an_edge_or_nested_do_not_cross() {
        let a = || cuboid([0.0; 3], [10.0; 3]);
        assert!(crossings_of(a().join(cuboid([10.0, 0.0, 0.0], [20.0, 10.0, 10.0]))).is_empty());
        assert!(crossings_of(a().join(cuboid([10.0, 5.0, 5.0], [20.0, 15.0, 15.0]))).is_empty());
        assert!(crossings_of(a().join(cuboid([10.0, 10.0, 0.0], [20.0, 20.0, 10.0]))).is_empty());
        // Nested, apart from and touching the outer shell from inside.
        assert!(crossings_of(a().join(cuboid([2.0; 3], [8.0; 3]).inverted())).is_empty());
        assert!(crossings_of(a().join(cuboid([0.0, 2.0, 2.0], [8.0; 3]).inverted())).is_empty());
        // Poking out of the outer shell is a crossing.
        assert_eq!(
            crossings_of(a().join(cuboid([2.0; 3], [12.0, 8.0, 8.0]).inverted())).len(),
            1
        );
    }

    #[test]
    fn an_equator_lying_in_a_box_face_crosses() {
        // Octahedron with its equator edges in the plane z = 0 of the box's top face: no triangle
        // pair crosses strictly, the folds along the equator do.
        let v = vec![
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ];
        let mut f = Vec::new();
        for k in 0..4u32 {
            f.push([k, (k + 1) % 4, 4]);
            f.push([(k + 1) % 4, k, 5]);
        }
        let octa = Soup {
            vertices: v,
            faces: f,
        };
        let boxed = cuboid([-3.0, -2.5, -5.0], [3.0, 3.5, 0.0]);
        let c = crossings_of(boxed.join(octa));
        assert_eq!(c.len(), 1, "{c:?}");
        assert!(c[0].at[2].abs() < 1e-12);
    }

    /// Generic triangles with small integer corners (orientations exact in floating point)
    /// against the overlap of the two cut segments computed directly.
    #[test]
    fn random_generic_pairs_agree_with_the_segment_overlap() {
        let seed = 13;
        println!("seed {seed}");
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let mut corner = || [0; 3].map(|_| rng.random_range(-4..=4) as f64);
        let (mut checked, mut crossed) = (0, 0);
        for _ in 0..20000 {
            let p = [corner(), corner(), corner()];
            let q = [corner(), corner(), corner()];
            let Some(expected) = reference(&p, &q) else {
                continue;
            };
            checked += 1;
            crossed += expected as usize;
            assert_eq!(crossing(&t(p), &t(q)).is_some(), expected, "{p:?} {q:?}");
        }
        println!("{checked} generic pairs, {crossed} crossing");
        assert!(checked > 1000 && crossed > 100);
    }

    /// Whether the cut segments overlap, or None when a corner lies in the other plane or the
    /// segments' ends are too close to decide in floating point.
    fn reference(p: &[[f64; 3]; 3], q: &[[f64; 3]; 3]) -> Option<bool> {
        use crate::mesh::{cross, sub};
        let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let normal = |t: &[[f64; 3]; 3]| cross(sub(t[1], t[0]), sub(t[2], t[0]));
        let (np, nq) = (normal(p), normal(q));
        if np == [0.0; 3] || nq == [0.0; 3] {
            return None;
        }
        let dir = cross(np, nq);
        let seg = |t: &[[f64; 3]; 3], n: [f64; 3], o: [f64; 3]| -> Option<Option<[f64; 2]>> {
            let d = t.map(|x| dot(n, sub(x, o)));
            if d.contains(&0.0) {
                return None;
            }
            let mut ends = Vec::new();
            for k in 0..3 {
                let (a, b) = (k, (k + 1) % 3);
                if (d[a] > 0.0) != (d[b] > 0.0) {
                    let s = d[a] / (d[a] - d[b]);
                    ends.push(dot(
                        dir,
                        [0, 1, 2].map(|i| t[a][i] + s * (t[b][i] - t[a][i])),
                    ));
                }
            }
            Some((ends.len() == 2).then(|| [ends[0].min(ends[1]), ends[0].max(ends[1])]))
        };
        let (Some(a), Some(b)) = (seg(p, nq, q[0])?, seg(q, np, p[0])?) else {
            return Some(false);
        };
        let gaps = [a[1] - b[0], b[1] - a[0]];
        if gaps.iter().any(|g| g.abs() < 1e-6) {
            return None;
        }
        Some(gaps.iter().all(|&g| g > 0.0))
    }
}
