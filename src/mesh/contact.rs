//! Where the triangles of a mesh meet beyond the edges and corners they share: crossings,
//! touches, coplanar overlaps and coincident faces, within a shell or between shells.
//!
//! Every pair of triangles whose bounding boxes overlap is decided by
//! [`super::exact::triangles_meet`] (exact predicates), unless it is proven apart more cheaply:
//! pairs sharing a vertex whose fan is certified flat ([`fan_is_flat_enough`], exact) meet
//! only along what they share, and pairs sharing no vertex are often split by a plane whose
//! rounding is bounded ([`separated`]). The pairs come from a bounding-volume hierarchy built
//! bottom up over the triangles in Morton order (leaves of [`LANES`] consecutive ones, tested
//! a whole leaf at a time in vector compares; each level boxing pairs of the one below),
//! traversed against itself, in parallel near the top. Boxes are rounded outward to `f32`, so
//! no pair that meets is filtered out. The tree and the traversal depend only on the mesh, and
//! every task keeps its smallest samples, so the answer (and which contacts are kept as
//! examples) is the same on any thread count. Degenerate triangles (collinear corners) bound
//! no area and take no part.

use rayon::prelude::*;

use super::exact::{bounds_area, fan_is_flat_enough, projection_axis, triangles_meet};

/// Two triangles that meet beyond what they share, and a point (mm) near where they do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Contact {
    /// The two faces, the lower index first.
    pub faces: [u32; 2],
    /// The middle of the overlap of the two triangles' bounding boxes (mm): near the contact.
    pub near: [f64; 3],
}

/// What a scan found: how many pairs meet, and the first few of them (in face order).
#[derive(Debug, Clone, Default)]
pub(crate) struct Contacts {
    /// Pairs of triangles that meet.
    pub count: usize,
    /// Up to [`SAMPLES`] of them, sorted by face indices.
    pub samples: Vec<Contact>,
}

/// How many contacts a scan keeps as examples.
pub(crate) const SAMPLES: usize = 256;

impl Contacts {
    /// Adds another task's findings.
    fn absorb(&mut self, other: Contacts) {
        self.count += other.count;
        self.samples.extend(other.samples);
        self.trim(2 * SAMPLES);
    }

    /// Keeps the `SAMPLES` smallest once more than `limit` pile up: the smallest of a part
    /// include its share of the smallest overall, whatever the split.
    fn trim(&mut self, limit: usize) {
        if self.samples.len() > limit {
            self.samples.sort_by_key(|c| c.faces);
            self.samples.truncate(SAMPLES);
        }
    }
}

/// An axis-aligned box with `f32` corners.
#[derive(Clone, Copy)]
struct Aabb {
    lo: [f32; 3],
    hi: [f32; 3],
}

impl Aabb {
    const EMPTY: Aabb = Aabb {
        lo: [f32::INFINITY; 3],
        hi: [f32::NEG_INFINITY; 3],
    };

    /// Whether the closed boxes share a point (no short cuts: cheaper than the branches).
    fn overlaps(&self, o: &Aabb) -> bool {
        (self.lo[0] <= o.hi[0])
            & (o.lo[0] <= self.hi[0])
            & (self.lo[1] <= o.hi[1])
            & (o.lo[1] <= self.hi[1])
            & (self.lo[2] <= o.hi[2])
            & (o.lo[2] <= self.hi[2])
    }

    fn union(&self, o: &Aabb) -> Aabb {
        Aabb {
            lo: [0, 1, 2].map(|k| self.lo[k].min(o.lo[k])),
            hi: [0, 1, 2].map(|k| self.hi[k].max(o.hi[k])),
        }
    }
}

/// Triangles per leaf: one triangle is tested against a whole leaf in a few vector operations.
const LANES: usize = 16;

/// Up to [`LANES`] consecutive triangles in Morton order, by lane: their boxes (rounded outward
/// to `f32`), corners, faces and fan certificates. Unused lanes hold empty boxes and no corners.
#[derive(Clone, Copy)]
struct Leaf {
    lo: [[f32; LANES]; 3],
    hi: [[f32; LANES]; 3],
    v: [[u32; LANES]; 3],
    face: [u32; LANES],
    /// Bit k of lane i set: the fan of corner k of triangle i is certified flat.
    flat: [u8; LANES],
}

impl Leaf {
    const EMPTY: Leaf = Leaf {
        lo: [[f32::INFINITY; LANES]; 3],
        hi: [[f32::NEG_INFINITY; LANES]; 3],
        v: [[u32::MAX; LANES]; 3],
        face: [u32::MAX; LANES],
        flat: [0; LANES],
    };

    /// Lanes whose boxes overlap `b` (bit i for lane i).
    fn reaching(&self, b: &Aabb) -> u32 {
        // Written so that it compiles to vector compares and masks, without branches.
        let mut m = 0;
        for i in 0..LANES {
            let hit = (0..3).fold(true, |h, k| {
                h & (self.lo[k][i] <= b.hi[k]) & (b.lo[k] <= self.hi[k][i])
            });
            m |= (hit as u32) << i;
        }
        m
    }

    /// Lanes that may meet triangle `t` of `at`: boxes overlapping, and no certified-flat corner
    /// of it shared (neighbours around such a corner meet only along what they share). Vector
    /// compares, no branches.
    fn candidates(&self, at: &Leaf, t: usize) -> u32 {
        self.candidates_from::<0>(at, t)
    }

    /// [`Leaf::candidates`] among lanes `FROM..` only (fewer vector steps).
    fn candidates_from<const FROM: usize>(&self, at: &Leaf, t: usize) -> u32 {
        let (lo, hi) = (
            [0, 1, 2].map(|k| at.lo[k][t]),
            [0, 1, 2].map(|k| at.hi[k][t]),
        );
        // A corner that is not certified never matches: no vertex has index u32::MAX. (No
        // branch: an unset bit less one is all ones.)
        let flat = at.flat[t] as u32;
        let f = [0, 1, 2].map(|k| at.v[k][t] | (flat >> k & 1).wrapping_sub(1));
        let mut m = 0;
        for i in FROM..LANES {
            let hit = (0..3).fold(true, |h, k| {
                h & (self.lo[k][i] <= hi[k]) & (lo[k] <= self.hi[k][i])
            });
            let corner =
                |s: bool, w: &[u32; LANES]| s | (w[i] == f[0]) | (w[i] == f[1]) | (w[i] == f[2]);
            let shared = self.v.iter().fold(false, corner);
            m |= ((hit & !shared) as u32) << i;
        }
        m
    }
}

/// What the traversal reads.
struct Ctx<'a> {
    vertices: &'a [[f64; 3]],
    leaves: &'a [Leaf],
    /// The tree's boxes by level: level 0 boxes the leaves, each next one pairs of the last.
    levels: &'a [Vec<Aabb>],
}

/// Levels at and above which the traversal forks (nodes of `LANES << PAR_LEVEL` triangles):
/// hundreds of tasks on a large mesh, none on a small one.
const PAR_LEVEL: usize = 6;

/// An `f32` at most `x` (`up` false) or at least `x`: the nearest one stepped once outward,
/// which needs no test (the way `x` rounded is unpredictable) and loosens a box by one step.
fn round_f32(x: f64, up: bool) -> f32 {
    let r = x as f32;
    if up { r.next_up() } else { r.next_down() }
}

/// Spreads the low 21 bits of `x` to every third bit (for a 63-bit Morton code).
fn spread(mut x: u64) -> u64 {
    x &= 0x1f_ffff;
    x = (x | x << 32) & 0x1f00000000ffff;
    x = (x | x << 16) & 0x1f0000ff0000ff;
    x = (x | x << 8) & 0x100f00f00f00f00f;
    x = (x | x << 4) & 0x10c30c30c30c30c3;
    (x | x << 2) & 0x1249249249249249
}

/// Per vertex, whether its triangles are proven to meet only along their shared edges: on a
/// smooth surface nearly all are, which spares the exact test of every pair of neighbours.
fn flat_fans(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Vec<bool> {
    let n = vertices.len();
    let mut start = vec![0u32; n + 1];
    for f in faces {
        for &v in f {
            start[v as usize + 1] += 1;
        }
    }
    for v in 0..n {
        start[v + 1] += start[v];
    }
    // Each fan in face order, so the certificate does not depend on the thread count.
    let mut fill = start.clone();
    let mut around = vec![0u32; 3 * faces.len()];
    for (fi, f) in faces.iter().enumerate() {
        for &v in f {
            around[fill[v as usize] as usize] = fi as u32;
            fill[v as usize] += 1;
        }
    }
    drop(fill);
    (0..n)
        .into_par_iter()
        .with_min_len(1024)
        .map_init(
            || (Vec::new(), Vec::new()),
            |(links, fan): &mut (Vec<_>, Vec<_>), v| {
                let v32 = v as u32;
                links.clear();
                links.extend(
                    around[start[v] as usize..start[v + 1] as usize]
                        .iter()
                        .map(|&f| {
                            let [a, b, c] = faces[f as usize];
                            if a == v32 {
                                (b, c)
                            } else if b == v32 {
                                (c, a)
                            } else {
                                (a, b)
                            }
                        }),
                );
                if !closed_link(links) {
                    return false;
                }
                // Each corner looked up once, though the certificate reads each twice.
                fan.clear();
                let at = |&(a, b): &(u32, u32)| (vertices[a as usize], vertices[b as usize]);
                fan.extend(links.iter().map(at));
                fan_is_flat_enough(vertices[v], fan.len(), |i| fan[i])
            },
        )
        .collect()
}

/// Fans up to this size are checked for closure without the heap.
const FAN: usize = 16;

/// Whether the edges opposite a vertex (one per triangle around it) close up, as around every
/// vertex of a closed mesh: every corner starts as many as it ends. The fan certificate counts
/// windings along one ray, which proves single cover only for closed ones.
fn closed_link(links: &[(u32, u32)]) -> bool {
    let n = links.len();
    if n < 3 {
        return false;
    }
    if n > FAN {
        // If every start is balanced, the ends (as many) are all starts too.
        return links.iter().all(|&(a, _)| {
            let balance = |n: i32, &(s, e): &(u32, u32)| n + (s == a) as i32 - (e == a) as i32;
            links.iter().fold(0, balance) == 0
        });
    }
    // The same corners start and end edges: sorted, the two lists are equal.
    let (mut starts, mut ends) = ([0u32; FAN], [0u32; FAN]);
    for (i, &(a, b)) in links.iter().enumerate() {
        starts[i] = a;
        ends[i] = b;
    }
    starts[..n].sort_unstable();
    ends[..n].sort_unstable();
    starts[..n] == ends[..n]
}

/// Every pair of triangles of `faces` (over `vertices`, mm) that meet beyond shared corners and
/// edges.
pub(crate) fn scan(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Contacts {
    let curve = Morton::new(vertices);
    // The fans' certificates (partly sequential) beside the keys and their (sequential) sort.
    let (keys, flat) = rayon::join(
        || {
            let mut keys = keys(vertices, faces, &curve);
            sort(vertices, faces, &curve, &mut keys);
            keys
        },
        || flat_fans(vertices, faces),
    );
    if keys.len() < 2 {
        return Contacts::default();
    }
    let (leaves, boxes): (Vec<Leaf>, Vec<Aabb>) = keys
        .par_chunks(LANES)
        .map(|run| leaf(vertices, faces, &flat, run))
        .unzip();
    drop((keys, flat));
    let levels = tree(boxes);
    let cx = Ctx {
        vertices,
        leaves: &leaves,
        levels: &levels,
    };
    let mut found = Contacts::default();
    self_pairs(&cx, levels.len() - 1, 0, &mut found);
    found.trim(0);
    found
}

/// Morton codes of triangles' centroids within the bounding box of a mesh.
struct Morton {
    lo: [f64; 3],
    scale: [f64; 3],
}

/// Largest coordinate along each axis of a Morton code (21 bits).
const TOP: f64 = ((1u64 << 21) - 1) as f64;

impl Morton {
    fn new(vertices: &[[f64; 3]]) -> Morton {
        let (lo, hi) = vertices.iter().fold(
            ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
            |(lo, hi), p| {
                let (l, h) = (
                    [0, 1, 2].map(|k| lo[k].min(p[k])),
                    [0, 1, 2].map(|k| hi[k].max(p[k])),
                );
                (l, h)
            },
        );
        let scale = [0, 1, 2].map(|k| {
            let d = hi[k] - lo[k];
            if d > 0.0 { TOP / d } else { 0.0 }
        });
        Morton { lo, scale }
    }

    /// The 63-bit code of triangle `p`'s centroid.
    fn code(&self, p: &[[f64; 3]; 3]) -> u64 {
        let c = |k: usize| {
            let mid = (p[0][k] + p[1][k] + p[2][k]) / 3.0;
            spread(((mid - self.lo[k]) * self.scale[k]).clamp(0.0, TOP) as u64)
        };
        c(0) | c(1) << 1 | c(2) << 2
    }
}

/// The top 30 bits of a code (10 per axis): with the face in one word, what the sort moves.
const COARSE: u32 = 33;

/// Per face, its coarse Morton code above its index, so that sorting the words sorts the
/// triangles along the curve (ties by face); degenerate triangles (collinear corners bound no
/// area and take no part) get the top bit, after all others.
fn keys(vertices: &[[f64; 3]], faces: &[[u32; 3]], curve: &Morton) -> Vec<u64> {
    faces
        .par_iter()
        .enumerate()
        .map(|(f, idx)| {
            let p = idx.map(|v| vertices[v as usize]);
            if bounds_area(&p) {
                (curve.code(&p) >> COARSE) << 32 | f as u64
            } else {
                1 << 63 | f as u64
            }
        })
        .collect()
}

/// Runs longer than this of one coarse code are ordered by the full code.
const REFINE: usize = 4 * LANES;

/// Sorts the keys, drops the degenerate triangles, and orders long runs of one coarse code (a
/// region far denser than the rest) by the full code, so that leaves stay compact there too.
/// Faces are unique, so the order is total: the same on every run.
fn sort(vertices: &[[f64; 3]], faces: &[[u32; 3]], curve: &Morton, keys: &mut Vec<u64>) {
    radix_sort(keys);
    keys.truncate(keys.partition_point(|k| k >> 63 == 0));
    keys.par_chunk_by_mut(|a, b| a >> 32 == b >> 32)
        .filter(|run| run.len() > REFINE)
        .for_each(|run| {
            let mut fine: Vec<(u64, u32)> = run
                .iter()
                .map(|&k| {
                    let f = k as u32;
                    (
                        curve.code(&faces[f as usize].map(|v| vertices[v as usize])),
                        f,
                    )
                })
                .collect();
            fine.sort_unstable();
            for (k, (_, f)) in run.iter_mut().zip(fine) {
                *k = *k >> 32 << 32 | f as u64;
            }
        });
}

/// Sorts keys made in face order by their upper halves (the code), which leaves them sorted
/// whole: three stable counting passes, each skipped where one digit holds every key.
fn radix_sort(keys: &mut Vec<u64>) {
    let mut spare = Vec::new();
    for (shift, bits) in [(32, 11), (43, 11), (54, 10)] {
        let digit = |k: u64| (k >> shift & ((1 << bits) - 1)) as usize;
        let mut at = vec![0usize; 1 << bits];
        for &k in keys.iter() {
            at[digit(k)] += 1;
        }
        if at.contains(&keys.len()) {
            continue;
        }
        let mut sum = 0;
        for a in &mut at {
            (*a, sum) = (sum, sum + *a);
        }
        spare.resize(keys.len(), 0);
        for &k in keys.iter() {
            spare[at[digit(k)]] = k;
            at[digit(k)] += 1;
        }
        std::mem::swap(keys, &mut spare);
    }
}

/// The leaf of the triangles `run` (sorted keys), and its box.
fn leaf(vertices: &[[f64; 3]], faces: &[[u32; 3]], flat: &[bool], run: &[u64]) -> (Leaf, Aabb) {
    let mut l = Leaf::EMPTY;
    let mut b = Aabb::EMPTY;
    for (i, &k) in run.iter().enumerate() {
        let f = k as u32;
        let v = faces[f as usize];
        let p = v.map(|x| vertices[x as usize]);
        for a in 0..3 {
            l.lo[a][i] = round_f32(p[0][a].min(p[1][a]).min(p[2][a]), false);
            l.hi[a][i] = round_f32(p[0][a].max(p[1][a]).max(p[2][a]), true);
            l.v[a][i] = v[a];
            b.lo[a] = b.lo[a].min(l.lo[a][i]);
            b.hi[a] = b.hi[a].max(l.hi[a][i]);
        }
        l.face[i] = f;
        l.flat[i] = (0..3).fold(0, |m, c| m | (flat[v[c] as usize] as u8) << c);
    }
    (l, b)
}

/// The tree's boxes, level by level from the leaves up to the single root.
fn tree(leaves: Vec<Aabb>) -> Vec<Vec<Aabb>> {
    let mut levels = vec![leaves];
    while let Some(last) = levels.last().filter(|l| l.len() > 1) {
        let next = last
            .par_chunks(2)
            .map(|c| c.iter().fold(Aabb::EMPTY, |b, x| b.union(x)))
            .collect();
        levels.push(next);
    }
    levels
}

/// Runs `f` into fresh contacts (one forked task's share).
fn task(f: impl FnOnce(&mut Contacts)) -> Contacts {
    let mut c = Contacts::default();
    f(&mut c);
    c
}

/// The contacts among the triangles under node `i` of level `l`.
fn self_pairs(cx: &Ctx, l: usize, i: usize, out: &mut Contacts) {
    if l == 0 {
        let leaf = &cx.leaves[i];
        // The last leaf may be short: its empty lanes are last.
        let used = leaf.face.iter().filter(|&&f| f != u32::MAX).count();
        for t in 0..used.saturating_sub(1) {
            // The later lanes only, in the upper half alone once past it.
            let c = if t < LANES / 2 {
                leaf.candidates(leaf, t)
            } else {
                leaf.candidates_from::<{ LANES / 2 }>(leaf, t)
            };
            pairs(cx, (i, t), i, c & u32::MAX << (t + 1), out);
        }
        return;
    }
    let (a, b) = (2 * i, 2 * i + 1);
    if b >= cx.levels[l - 1].len() {
        return self_pairs(cx, l - 1, a, out);
    }
    if l >= PAR_LEVEL {
        let (x, (y, z)) = rayon::join(
            || task(|o| self_pairs(cx, l - 1, a, o)),
            || {
                rayon::join(
                    || task(|o| self_pairs(cx, l - 1, b, o)),
                    || task(|o| cross(cx, (l - 1, a), (l - 1, b), o)),
                )
            },
        );
        out.absorb(x);
        out.absorb(y);
        out.absorb(z);
    } else {
        self_pairs(cx, l - 1, a, out);
        self_pairs(cx, l - 1, b, out);
        cross(cx, (l - 1, a), (l - 1, b), out);
    }
}

/// The contacts between the triangles under two disjoint nodes, each given as (level, index).
fn cross(cx: &Ctx, (la, a): (usize, usize), (lb, b): (usize, usize), out: &mut Contacts) {
    if !cx.levels[la][a].overlaps(&cx.levels[lb][b]) {
        return;
    }
    if la == 0 && lb == 0 {
        // Only the triangles reaching into the other leaf's box can meet anything in it: those
        // of the side with fewer are tested against the other leaf.
        let (ma, mb) = (
            cx.leaves[a].reaching(&cx.levels[0][b]),
            cx.leaves[b].reaching(&cx.levels[0][a]),
        );
        let (mut m, a, b) = if ma.count_ones() <= mb.count_ones() {
            (ma, a, b)
        } else {
            (mb, b, a)
        };
        while m != 0 {
            let t = m.trailing_zeros() as usize;
            m &= m - 1;
            let c = cx.leaves[b].candidates(&cx.leaves[a], t);
            pairs(cx, (a, t), b, c, out);
        }
        return;
    }
    // Split the higher node; the other stays whole.
    let ((l, n), other) = if la >= lb {
        ((la, a), (lb, b))
    } else {
        ((lb, b), (la, a))
    };
    let (k0, k1) = (2 * n, 2 * n + 1);
    if k1 >= cx.levels[l - 1].len() {
        return cross(cx, (l - 1, k0), other, out);
    }
    if l >= PAR_LEVEL {
        let (x, y) = rayon::join(
            || task(|o| cross(cx, (l - 1, k0), other, o)),
            || task(|o| cross(cx, (l - 1, k1), other, o)),
        );
        out.absorb(x);
        out.absorb(y);
    } else {
        cross(cx, (l - 1, k0), other, out);
        cross(cx, (l - 1, k1), other, out);
    }
}

/// The tests of triangle `t` of leaf `a` against the lanes `m` of leaf `b` (boxes overlapping),
/// contacts recorded into `out`.
fn pairs(cx: &Ctx, (a, t): (usize, usize), b: usize, mut m: u32, out: &mut Contacts) {
    if m == 0 {
        return;
    }
    let (la, lb) = (&cx.leaves[a], &cx.leaves[b]);
    let va = [0, 1, 2].map(|k| la.v[k][t]);
    let mut corners = None;
    while m != 0 {
        let u = m.trailing_zeros() as usize;
        m &= m - 1;
        let vb = [0, 1, 2].map(|k| lb.v[k][u]);
        let pa = *corners.get_or_insert_with(|| va.map(|v| cx.vertices[v as usize]));
        let pb = vb.map(|v| cx.vertices[v as usize]);
        if vb.iter().all(|w| !va.contains(w)) && separated(&pa, &pb) {
            continue;
        }
        // Both bound area (a degenerate triangle has no leaf), so both have an axis.
        let (Some(xa), Some(xb)) = (projection_axis(&pa), projection_axis(&pb)) else {
            continue;
        };
        if triangles_meet(&pa, va, xa, &pb, vb, xb) {
            out.count += 1;
            // From the exact boxes (the leaves' are a step wider), for clean numbers in messages.
            let near = [0, 1, 2].map(|k| {
                let lo = |t: &[[f64; 3]; 3]| t[0][k].min(t[1][k]).min(t[2][k]);
                let hi = |t: &[[f64; 3]; 3]| t[0][k].max(t[1][k]).max(t[2][k]);
                0.5 * (lo(&pa).max(lo(&pb)) + hi(&pa).min(hi(&pb)))
            });
            out.samples.push(Contact {
                faces: [la.face[t].min(lb.face[u]), la.face[t].max(lb.face[u])],
                near,
            });
            out.trim(4 * SAMPLES);
        }
    }
}

/// Whether a plane provably separates triangles `a` and `b`: one across the line through their
/// centroids, every dot product's rounding bounded, so a pair that meets is never passed over.
/// A cheap proof for nearby triangles of a curved surface that share no corner but whose boxes
/// overlap (on a smooth mesh, most of the pairs left for the exact test).
fn separated(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> bool {
    let d = [0, 1, 2].map(|k| (b[0][k] + b[1][k] + b[2][k]) - (a[0][k] + a[1][k] + a[2][k]));
    let mut finite = true;
    let mut range = |t: &[[f64; 3]; 3]| {
        t.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                // The computed d.p is within 3u sum|d_k p_k| of the true one (u = 2^-53); 16u also
                // covers rounding that sum and adding the bound, MIN_POSITIVE any underflow.
                let s = d[0] * p[0] + d[1] * p[1] + d[2] * p[2];
                let mag =
                    d[0].abs() * p[0].abs() + d[1].abs() * p[1].abs() + d[2].abs() * p[2].abs();
                let e = mag * (8.0 * f64::EPSILON) + f64::MIN_POSITIVE;
                finite &= e.is_finite();
                (lo.min(s - e), hi.max(s + e))
            })
    };
    let ((alo, ahi), (blo, bhi)) = (range(a), range(b));
    // Overflow proves nothing (and min/max would pass over a NaN).
    finite && (ahi < blo || bhi < alo)
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};

    use super::*;
    use crate::mesh::shapes::{Soup, cuboid, torus, uv_sphere};

    fn count(s: &Soup) -> usize {
        scan(&s.vertices, &s.faces).count
    }

    /// Every pair of non-degenerate triangles that meet, found by testing all pairs.
    fn every_pair(s: &Soup) -> Vec<[u32; 2]> {
        let tris: Vec<_> = s
            .faces
            .iter()
            .map(|f| {
                let p = f.map(|v| s.vertices[v as usize]);
                (p, *f, projection_axis(&p))
            })
            .collect();
        let mut out = Vec::new();
        for (i, (pa, ia, xa)) in tris.iter().enumerate() {
            for (j, (pb, ib, xb)) in tris.iter().enumerate().skip(i + 1) {
                if let (Some(xa), Some(xb)) = (xa, xb)
                    && triangles_meet(pa, *ia, *xa, pb, *ib, *xb)
                {
                    out.push([i as u32, j as u32]);
                }
            }
        }
        out
    }

    /// The scan agrees with testing every pair: the count, and the samples are the first pairs.
    fn agrees(s: &Soup, what: &str) -> usize {
        let found = scan(&s.vertices, &s.faces);
        let all = every_pair(s);
        assert_eq!(found.count, all.len(), "{what}");
        let kept: Vec<[u32; 2]> = found.samples.iter().map(|c| c.faces).collect();
        assert_eq!(kept, all[..all.len().min(SAMPLES)], "{what}");
        all.len()
    }

    fn cube(x: f64, y: f64, z: f64) -> Soup {
        cuboid([x, y, z], [x + 10.0, y + 10.0, z + 10.0])
    }

    #[test]
    fn closed_surfaces_have_no_contacts() {
        assert_eq!(count(&cuboid([0.0; 3], [1.0, 2.0, 3.0])), 0);
        assert_eq!(count(&uv_sphere([0.0; 3], 5.0, 40, 80)), 0);
        assert_eq!(count(&torus([0.0; 3], 10.0, 3.0, 120, 40)), 0);
        assert_eq!(count(&torus([0.0; 3], 200.0, 60.0, 400, 200)), 0);
    }

    #[test]
    fn crossing_overlapping_touching_and_nested_bodies() {
        assert!(agrees(&cube(0.0, 0.0, 0.0).join(cube(5.0, 5.0, 5.0)), "crossing") > 0);
        // Shifted along one axis: the faces y = 0, 10 and z = 0, 10 overlap in their planes.
        assert!(agrees(&cube(0.0, 0.0, 0.0).join(cube(5.0, 0.0, 0.0)), "coplanar") > 0);
        let touching = cube(0.0, 0.0, 0.0).join(cube(10.0, 0.0, 0.0));
        assert!(agrees(&touching, "touching faces") > 0);
        let corners = cube(0.0, 0.0, 0.0).join(cube(10.0, 10.0, 10.0));
        assert!(agrees(&corners, "touching corners") > 0);
        assert_eq!(count(&cube(0.0, 0.0, 0.0).join(cube(10.5, 0.0, 0.0))), 0);
        let nested = cuboid([0.0; 3], [20.0; 3]).join(cuboid([8.0; 3], [12.0; 3]));
        assert_eq!(count(&nested), 0);
        let dup = cube(0.0, 0.0, 0.0).join(cube(0.0, 0.0, 0.0));
        assert!(
            agrees(&dup, "duplicated") >= 12,
            "every face coincides with its copy"
        );
    }

    /// A unit box whose top is a fan of four triangles around a centre apex at height `apex`.
    fn box_with_apex(apex: f64) -> Soup {
        let mut vertices = Vec::new();
        for z in [0.0, 1.0] {
            vertices.extend([[0.0, 0.0, z], [1.0, 0.0, z], [1.0, 1.0, z], [0.0, 1.0, z]]);
        }
        vertices.push([0.5, 0.5, apex]);
        // Bottom, the four sides, then the top fan around the apex (vertex 8), all outward.
        let corners = [
            0, 2, 1, 0, 3, 2, 0, 1, 5, 0, 5, 4, 1, 2, 6, 1, 6, 5, 2, 3, 7, 2, 7, 6, 3, 0, 4, 3, 4,
            7, 4, 5, 8, 5, 6, 8, 6, 7, 8, 7, 4, 8,
        ];
        let faces = corners.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
        Soup { vertices, faces }
    }

    #[test]
    fn a_shell_crossing_or_touching_itself_is_found() {
        assert_eq!(agrees(&box_with_apex(1.0), "flat top"), 0);
        assert_eq!(agrees(&box_with_apex(1.5), "tent"), 0);
        // The apex on the bottom's diagonal, then through the bottom.
        assert!(agrees(&box_with_apex(0.0), "apex touching") > 0);
        assert!(agrees(&box_with_apex(-0.5), "apex through") > 0);
        // A sphere whose north cap is pushed down through the south cap.
        let mut s = uv_sphere([0.0; 3], 10.0, 24, 48);
        for p in &mut s.vertices {
            if p[2] > 6.0 {
                p[2] -= 30.0;
            }
        }
        assert!(agrees(&s, "sphere pushed through itself") > 0);
    }

    /// A coarse noisy sphere (its fans mostly certified flat) and loose triangles on a grid, some
    /// on the sphere's vertices, some repeated: touches, coplanar overlaps and shared corners.
    fn random_soup(rng: &mut rand_pcg::Pcg64, case: usize) -> Soup {
        let mut s = uv_sphere([0.0; 3], 3.0, 4 + case % 5, 5 + case % 7);
        let noise = [0.0, 1e-3, 0.3][case % 3];
        for p in &mut s.vertices {
            for c in p.iter_mut() {
                *c += rng.random_range(-noise..=noise);
            }
        }
        let grid = [1.0, 0.5, 0.25][case % 3];
        for _ in 0..rng.random_range(20..200) {
            if !s.faces.is_empty() && rng.random_bool(0.03) {
                let f = s.faces[rng.random_range(0..s.faces.len())];
                s.faces.push([f[0], f[2], f[1]]);
                continue;
            }
            let c: [f64; 3] = [0, 1, 2].map(|_| rng.random_range(-4.0..4.0));
            let mut f = [0u32; 3];
            for v in &mut f {
                if rng.random_bool(0.2) {
                    *v = rng.random_range(0..s.vertices.len() as u32);
                } else {
                    let r = rng.random_range(0.2..2.5);
                    let q = c.map(|x| ((x + rng.random_range(-r..r)) / grid).round() * grid);
                    *v = s.vertices.len() as u32;
                    s.vertices.push(q);
                }
            }
            if f[0] != f[1] && f[1] != f[2] && f[2] != f[0] {
                s.faces.push(f);
            }
        }
        s
    }

    #[test]
    fn random_soups_agree_with_testing_every_pair() {
        let seed: u64 = std::env::var("CONTACT_SEED")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(0x5eed_0c0c);
        println!("contact random test seed {seed} (set CONTACT_SEED to replay)");
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let mut met = 0;
        for case in 0..60 {
            let s = random_soup(&mut rng, case);
            met += agrees(&s, &format!("seed {seed} case {case}"));
        }
        assert!(met > 100, "seed {seed}: only {met} meeting pairs exercised");
    }

    #[test]
    fn the_answer_does_not_depend_on_the_thread_count() {
        // Two crossing spheres, one duplicated: thousands of contacts, samples truncated.
        let a = uv_sphere([0.0; 3], 10.0, 60, 120);
        let s = a
            .clone()
            .join(a)
            .join(uv_sphere([7.0, 2.0, 1.0], 10.0, 50, 90));
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| scan(&s.vertices, &s.faces))
        };
        let one = run(1);
        assert!(one.count > SAMPLES, "{}", one.count);
        for threads in [2, 3, 8] {
            let other = run(threads);
            assert_eq!(one.count, other.count);
            assert_eq!(one.samples, other.samples);
        }
    }
}
