//! One interface plane of the layer stack: the outlines of the layer below and of the layer above,
//! every edge split where it meets another, and the caps between them.
//!
//! Coordinates are integers on a grid [`SUB`] times finer than the outlines' own (whose points are
//! grid points, so they convert exactly). Meetings are decided with exact integer predicates; a
//! proper crossing is rounded to the fine grid and split into both edges, and splitting repeats
//! until no two edges cross or touch inside, so the edges form a planar straight-line graph. Its
//! constrained Delaunay triangulation (spade, exact on these integer-valued coordinates) is
//! labelled with the winding numbers of the two outlines: a triangle inside the layer below only
//! is an up-facing cap, inside the layer above only a down-facing one. Nothing here compares
//! within a tolerance, so noise, coplanar walls and touching rings need no special case.

use rustc_hash::FxHashMap;
use spade::handles::FixedVertexHandle;
use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};

/// A point on the fine grid.
pub(super) type IPt = [i64; 2];

/// Outline rings on the fine grid (outer rings counter-clockwise, holes clockwise).
pub(super) type IRings = Vec<Vec<IPt>>;

/// Fine-grid steps per step of the outlines' grid: crossings move edges by under 1/2048 of it.
pub(super) const SUB: i64 = 1024;

/// Largest coordinate magnitude the exact arithmetic below allows (products stay in `i128`).
pub(super) const MAX_COORD: i64 = 1 << 40;

/// Most splitting rounds; rounding converges in one or two, so more means a bug.
const MAX_ROUNDS: usize = 64;

/// One side's ring edges split at the plane's meetings. Edge `e` (rings in order; edge j of a
/// ring runs from its point j to point j + 1) passes through `pts[starts[e]..starts[e + 1]]`,
/// then ends at `ends[e]`, the next ring point.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Chains {
    pts: Vec<IPt>,
    starts: Vec<usize>,
    ends: Vec<IPt>,
}

impl Chains {
    /// The rings' edges, not split.
    fn unsplit(rings: &IRings) -> Chains {
        let mut c = Chains {
            pts: Vec::new(),
            starts: vec![0],
            ends: Vec::new(),
        };
        for r in rings {
            for j in 0..r.len() {
                c.pts.push(r[j]);
                c.starts.push(c.pts.len());
                c.ends.push(r[(j + 1) % r.len()]);
            }
        }
        c
    }

    /// Number of ring edges.
    fn len(&self) -> usize {
        self.ends.len()
    }

    /// Edge `e` from its start to its end, every split point between, in order.
    pub(super) fn chain(&self, e: usize) -> impl Iterator<Item = IPt> + '_ {
        self.pts[self.starts[e]..self.starts[e + 1]]
            .iter()
            .copied()
            .chain(std::iter::once(self.ends[e]))
    }
}

/// One interface plane: both sides' split edges and the cap triangles.
#[derive(Debug, Clone)]
pub(super) struct Plane {
    /// The layer below's ring edges, split.
    pub(super) below: Chains,
    /// The layer above's ring edges, split.
    pub(super) above: Chains,
    /// Cap triangles (fine-grid points, counter-clockwise), each with whether it faces +n.
    pub(super) caps: Vec<([IPt; 3], bool)>,
}

/// Arranges one plane between the outline `below` and the outline `above` (either may be
/// empty). Fails, saying what broke, only where an invariant of this construction fails.
pub(super) fn arrange(below: &IRings, above: &IRings) -> Result<Plane, String> {
    let mut sides = [Chains::unsplit(below), Chains::unsplit(above)];
    if below == above {
        // A straight wall through the plane: the edges continue, nothing is exposed.
        let [below, above] = sides;
        return Ok(Plane {
            below,
            above,
            caps: Vec::new(),
        });
    }
    let mut round = 0;
    loop {
        let segs = segments(&sides);
        let (inserts, stuck) = meetings(&segs);
        if inserts.is_empty() {
            if let Some(p) = stuck {
                return Err(format!(
                    "two outline edges cross within a fine-grid step of their ends near {}",
                    show(p)
                ));
            }
            break;
        }
        round += 1;
        if round > MAX_ROUNDS {
            return Err(format!(
                "splitting crossing outline edges did not settle after {MAX_ROUNDS} rounds"
            ));
        }
        split(&mut sides, inserts);
    }
    let caps = caps(&sides)?;
    let [below, above] = sides;
    Ok(Plane { below, above, caps })
}

/// A point for messages: fine-grid coordinates.
fn show(p: IPt) -> String {
    format!("fine-grid point ({}, {})", p[0], p[1])
}

/// One piece of a split edge: from `a` to `b`, on `side` (0 below, 1 above), `slot` the index of
/// `a` in that side's `pts`.
#[derive(Debug, Clone, Copy)]
struct Seg {
    a: IPt,
    b: IPt,
    side: usize,
    slot: usize,
}

/// Every piece of every split edge of both sides.
fn segments(sides: &[Chains; 2]) -> Vec<Seg> {
    let mut out = Vec::new();
    for (side, c) in sides.iter().enumerate() {
        for e in 0..c.len() {
            let (s0, s1) = (c.starts[e], c.starts[e + 1]);
            for slot in s0..s1 {
                let b = if slot + 1 < s1 {
                    c.pts[slot + 1]
                } else {
                    c.ends[e]
                };
                out.push(Seg {
                    a: c.pts[slot],
                    b,
                    side,
                    slot,
                });
            }
        }
    }
    out
}

/// Twice the signed area of the triangle a, b, c (positive counter-clockwise), exactly.
fn orient(a: IPt, b: IPt, c: IPt) -> i128 {
    let (abx, aby) = ((b[0] - a[0]) as i128, (b[1] - a[1]) as i128);
    let (acx, acy) = ((c[0] - a[0]) as i128, (c[1] - a[1]) as i128);
    abx * acy - aby * acx
}

/// `(p - s.a) . (s.b - s.a)`: where `p` projects along the segment (0 at `a`, `|b - a|^2` at `b`).
fn param(s: &Seg, p: IPt) -> i128 {
    let d = [(s.b[0] - s.a[0]) as i128, (s.b[1] - s.a[1]) as i128];
    (p[0] - s.a[0]) as i128 * d[0] + (p[1] - s.a[1]) as i128 * d[1]
}

/// Whether `p` projects strictly between the segment's ends.
fn projects_inside(s: &Seg, p: IPt) -> bool {
    let t = param(s, p);
    t > 0 && t < param(s, s.b)
}

/// A point to split into a piece: (side, slot, where along the piece, the point).
type Insert = (usize, usize, i128, IPt);

/// Where pieces meet beyond their ends: the points to split into them, and a crossing that could
/// not be split (both candidate points at the pieces' ends), if any.
fn meetings(segs: &[Seg]) -> (Vec<Insert>, Option<IPt>) {
    let lo = |s: &Seg, k: usize| s.a[k].min(s.b[k]);
    let hi = |s: &Seg, k: usize| s.a[k].max(s.b[k]);
    let mut order: Vec<usize> = (0..segs.len()).collect();
    order.sort_unstable_by_key(|&i| (lo(&segs[i], 0), i));
    let mut inserts = Vec::new();
    let mut stuck = None;
    for (n, &i) in order.iter().enumerate() {
        let s = &segs[i];
        for &j in &order[n + 1..] {
            let t = &segs[j];
            if lo(t, 0) > hi(s, 0) {
                break;
            }
            if lo(t, 1) > hi(s, 1) || lo(s, 1) > hi(t, 1) {
                continue;
            }
            if meet(s, t, &mut inserts) {
                stuck = stuck.or(Some(s.a));
            }
        }
    }
    (inserts, stuck)
}

/// Adds the points where pieces `s` and `t` meet beyond their ends to `out`; true if they cross
/// but no point could be split into either.
fn meet(s: &Seg, t: &Seg, out: &mut Vec<Insert>) -> bool {
    let mut put = |g: &Seg, p: IPt| {
        if p != g.a && p != g.b && projects_inside(g, p) {
            out.push((g.side, g.slot, param(g, p), p));
            true
        } else {
            false
        }
    };
    let (o1, o2) = (orient(s.a, s.b, t.a), orient(s.a, s.b, t.b));
    let (o3, o4) = (orient(t.a, t.b, s.a), orient(t.a, t.b, s.b));
    if o1 == 0 && o2 == 0 {
        // Collinear: each end lying inside the other piece splits it.
        for p in [t.a, t.b] {
            put(s, p);
        }
        for p in [s.a, s.b] {
            put(t, p);
        }
        return false;
    }
    // An end touching the other piece inside splits it there (exactly: the point is on it).
    if o1 == 0 {
        put(s, t.a);
    }
    if o2 == 0 {
        put(s, t.b);
    }
    if o3 == 0 {
        put(t, s.a);
    }
    if o4 == 0 {
        put(t, s.b);
    }
    let opposite = |x: i128, y: i128| (x > 0 && y < 0) || (x < 0 && y > 0);
    if !(opposite(o1, o2) && opposite(o3, o4)) {
        return false;
    }
    // A proper crossing at s.a + (s.b - s.a) o3 / (o3 - o4), rounded to the fine grid.
    let den = o3 - o4;
    let along = |k: usize| {
        let d = (s.b[k] - s.a[k]) as i128;
        s.a[k] + div_round(d * o3, den) as i64
    };
    let mut p = [along(0), along(1)];
    // Rounding may carry the point past an end: then the end itself is the split.
    for g in [s, t] {
        let tp = param(g, p);
        if tp <= 0 {
            p = g.a;
        } else if tp >= param(g, g.b) {
            p = g.b;
        }
    }
    let split_s = put(s, p);
    let split_t = put(t, p);
    !(split_s || split_t)
}

/// `n / d` rounded to the nearest integer (halves away from zero); `d != 0`.
fn div_round(n: i128, d: i128) -> i128 {
    let (q, r) = (n / d, n % d);
    if 2 * r.abs() >= d.abs() {
        q + if (n < 0) == (d < 0) { 1 } else { -1 }
    } else {
        q
    }
}

/// Splits the points `inserts` into the pieces they belong to, in order along each piece.
fn split(sides: &mut [Chains; 2], mut inserts: Vec<Insert>) {
    inserts.sort_unstable();
    inserts.dedup_by(|x, y| (x.0, x.1, x.3) == (y.0, y.1, y.3));
    let mut next = inserts.iter().peekable();
    for (side, c) in sides.iter_mut().enumerate() {
        let mut pts = Vec::with_capacity(c.pts.len());
        let mut starts = Vec::with_capacity(c.starts.len());
        starts.push(0);
        for e in 0..c.len() {
            for slot in c.starts[e]..c.starts[e + 1] {
                pts.push(c.pts[slot]);
                while let Some(&&(s, k, _, p)) = next.peek() {
                    if (s, k) != (side, slot) {
                        break;
                    }
                    pts.push(p);
                    next.next();
                }
            }
            starts.push(pts.len());
        }
        c.pts = pts;
        c.starts = starts;
    }
}

/// Net winding change (below, above) across each edge of the planar graph, for the direction
/// from its lower to its higher vertex index: +1 for each piece running that way (its inside is
/// on its left), -1 for each running back.
type Deltas = FxHashMap<(u32, u32), [i32; 2]>;

/// The cap triangles of a plane whose split edges form a planar straight-line graph.
fn caps(sides: &[Chains; 2]) -> Result<Vec<([IPt; 3], bool)>, String> {
    let mut points: Vec<IPt> = sides.iter().flat_map(|c| c.pts.iter().copied()).collect();
    points.sort_unstable();
    points.dedup();
    let index = |p: IPt| points.binary_search(&p).map(|i| i as u32);
    let mut deltas: Deltas = FxHashMap::default();
    for s in segments(sides) {
        let (a, b) = (index(s.a), index(s.b));
        let (Ok(a), Ok(b)) = (a, b) else {
            return Err("a split point is missing from the plane's vertices".into());
        };
        let (key, sign) = if a < b { ((a, b), 1) } else { ((b, a), -1) };
        deltas.entry(key).or_insert([0, 0])[s.side] += sign;
    }
    let positions: Vec<Point2<f64>> = points
        .iter()
        .map(|p| Point2::new(p[0] as f64, p[1] as f64))
        .collect();
    let mut cdt: ConstrainedDelaunayTriangulation<Point2<f64>> =
        ConstrainedDelaunayTriangulation::bulk_load_cdt(positions, Vec::new())
            .map_err(|e| format!("triangulating the plane failed: {e:?}"))?;
    if cdt.num_vertices() != points.len() {
        return Err("the triangulation merged distinct plane vertices".into());
    }
    let mut keys: Vec<(u32, u32)> = deltas
        .iter()
        .filter(|(_, d)| **d != [0, 0])
        .map(|(k, _)| *k)
        .collect();
    keys.sort_unstable();
    for (a, b) in keys {
        let (ha, hb) = (
            FixedVertexHandle::from_index(a as usize),
            FixedVertexHandle::from_index(b as usize),
        );
        if !cdt.exists_constraint(ha, hb) && cdt.try_add_constraint(ha, hb).len() != 1 {
            return Err(format!(
                "the edge {}-{} of the plane's graph could not be kept in its triangulation",
                show(points[a as usize]),
                show(points[b as usize])
            ));
        }
    }
    let winding = label(&cdt, &deltas)?;
    let mut out = Vec::new();
    for f in cdt.inner_faces() {
        let [wb, wa] = winding[f.fix().index()];
        let v = f.vertices().map(|h| points[h.fix().index()]);
        match (wb, wa) {
            (1, 0) => out.push((v, true)),
            (0, 1) => out.push((v, false)),
            (0, 0) | (1, 1) => {}
            _ => {
                return Err(format!(
                    "winding numbers {wb} (below) and {wa} (above) near {}: an outline is not \
                     a simple region",
                    show(v[0])
                ));
            }
        }
    }
    Ok(out)
}

/// The winding numbers (below, above) of every face of the triangulation, outer face 0 first:
/// spread from the outer face (0, 0) across edges by their deltas.
fn label(
    cdt: &ConstrainedDelaunayTriangulation<Point2<f64>>,
    deltas: &Deltas,
) -> Result<Vec<[i32; 2]>, String> {
    let nf = cdt.num_all_faces();
    // Each undirected edge once: (left face, right face, winding left minus right).
    let mut links: Vec<(usize, usize, [i32; 2])> = Vec::with_capacity(cdt.num_undirected_edges());
    for e in cdt.undirected_edges() {
        let d = e.as_directed();
        let (from, to) = (d.from().fix().index() as u32, d.to().fix().index() as u32);
        let delta = if from < to {
            deltas.get(&(from, to)).copied().unwrap_or([0, 0])
        } else {
            deltas
                .get(&(to, from))
                .map(|x| [-x[0], -x[1]])
                .unwrap_or([0, 0])
        };
        links.push((d.face().fix().index(), d.rev().face().fix().index(), delta));
    }
    let mut start = vec![0usize; nf + 1];
    for &(l, r, _) in &links {
        start[l + 1] += 1;
        start[r + 1] += 1;
    }
    for i in 0..nf {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut adj = vec![(0usize, [0i32; 2]); 2 * links.len()];
    for &(l, r, d) in &links {
        adj[fill[l]] = (r, [-d[0], -d[1]]);
        fill[l] += 1;
        adj[fill[r]] = (l, d);
        fill[r] += 1;
    }
    let outer = cdt.outer_face().fix().index();
    let mut winding: Vec<Option<[i32; 2]>> = vec![None; nf];
    winding[outer] = Some([0, 0]);
    let mut stack = vec![outer];
    while let Some(f) = stack.pop() {
        let w = winding[f].unwrap_or([0, 0]);
        for &(g, d) in &adj[start[f]..start[f + 1]] {
            let wg = [w[0] + d[0], w[1] + d[1]];
            match winding[g] {
                None => {
                    winding[g] = Some(wg);
                    stack.push(g);
                }
                Some(x) if x != wg => {
                    let near = cdt
                        .inner_faces()
                        .find(|t| t.fix().index() == g)
                        .map(|t| {
                            let p = t.center();
                            format!(" near fine-grid point ({:.0}, {:.0})", p.x, p.y)
                        })
                        .unwrap_or_default();
                    return Err(format!(
                        "the outlines' winding numbers disagree around a triangle{near}"
                    ));
                }
                Some(_) => {}
            }
        }
    }
    winding
        .into_iter()
        .map(|w| w.ok_or_else(|| "a triangle of the plane was not reached".to_string()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x: i64, y: i64, w: i64) -> Vec<IPt> {
        vec![[x, y], [x + w, y], [x + w, y + w], [x, y + w]]
    }

    /// Twice the cap area (fine-grid units squared): (up, down).
    fn cap_areas(p: &Plane) -> (i128, i128) {
        let mut a = (0, 0);
        for (t, up) in &p.caps {
            let o = orient(t[0], t[1], t[2]);
            assert!(o > 0, "cap triangle {t:?} is not counter-clockwise");
            if *up {
                a.0 += o;
            } else {
                a.1 += o;
            }
        }
        a
    }

    #[test]
    fn crossing_squares_split_both_edges_and_cap_the_differences() {
        let below = vec![square(0, 0, 10 * SUB)];
        let above = vec![square(5 * SUB, 3 * SUB, 10 * SUB)];
        let p = arrange(&below, &above).unwrap();
        // Each square's two crossed edges gain one point.
        assert_eq!(p.below.pts.len(), 6);
        assert_eq!(p.above.pts.len(), 6);
        let s2 = (SUB * SUB) as i128;
        // 100 - overlap 5 x 7 = 65 each way, doubled.
        assert_eq!(cap_areas(&p), (130 * s2, 130 * s2));
    }

    #[test]
    fn shared_and_collinear_edges_split_exactly_and_cancel() {
        // The layer above is the left half of the one below: its right edge runs inside, its
        // other edges along the lower square's.
        let below = vec![square(0, 0, 10 * SUB)];
        let above = vec![vec![
            [0, 0],
            [5 * SUB, 0],
            [5 * SUB, 10 * SUB],
            [0, 10 * SUB],
        ]];
        let p = arrange(&below, &above).unwrap();
        let s2 = (SUB * SUB) as i128;
        assert_eq!(cap_areas(&p), (100 * s2, 0));
        // The lower square's bottom and top edges are split at x = 5.
        assert_eq!(p.below.chain(0).collect::<Vec<_>>().len(), 3);
        let same = arrange(&below, &below).unwrap();
        assert!(same.caps.is_empty());
    }

    #[test]
    fn rounded_crossings_converge_and_keep_areas() {
        use rand::{RngExt, SeedableRng};
        let seed: u64 = 0x5EED_0024;
        println!("rounded_crossings_converge_and_keep_areas seed = {seed:#x}");
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        for case in 0..200 {
            // Two random triangles with odd coordinates: crossings are almost never on the grid.
            let mut tri = || {
                let mut t: Vec<IPt> = (0..3)
                    .map(|_| {
                        [
                            rng.random_range(0..1000) * SUB,
                            rng.random_range(0..1000) * SUB,
                        ]
                    })
                    .collect();
                if orient(t[0], t[1], t[2]) < 0 {
                    t.swap(1, 2);
                }
                t
            };
            let (b, a) = (tri(), tri());
            if orient(b[0], b[1], b[2]) == 0 || orient(a[0], a[1], a[2]) == 0 {
                continue;
            }
            let p = arrange(&vec![b.clone()], &vec![a.clone()])
                .unwrap_or_else(|e| panic!("seed {seed:#x} case {case}: {e}"));
            let (up, down) = cap_areas(&p);
            let (ab, aa) = (orient(b[0], b[1], b[2]), orient(a[0], a[1], a[2]));
            // up - down = area below - area above, up to the rounding of the crossing points.
            let err = (up - down) - (ab - aa);
            assert!(
                err.abs() <= 8 * 1000 * SUB as i128,
                "seed {seed:#x} case {case}: cap balance off by {err}"
            );
        }
    }

    #[test]
    fn division_rounds_to_nearest() {
        assert_eq!(div_round(7, 2), 4);
        assert_eq!(div_round(-7, 2), -4);
        assert_eq!(div_round(5, 3), 2);
        assert_eq!(div_round(-5, 3), -2);
        assert_eq!(div_round(4, -3), -1);
    }
}
