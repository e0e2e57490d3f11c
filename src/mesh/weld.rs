//! Tolerant welding: vertices that differ by rounding noise (a CAD export's -2.7e-16 next to 0, a
//! sphere's poles at sin(pi)) become one, so the edges on both sides of such a crack match.
//!
//! Vertices within the tolerance form clusters (each vertex joins the first earlier cluster
//! centre within reach, so a cluster spans at most twice the tolerance). Inside a cluster, pairs
//! merge closest first, each merge only if it leaves every edge at the merged vertex used by at
//! most two triangles, once in each direction: welding closes cracks but never glues two walls
//! that merely lie closer than the tolerance. Merging never opens a closed mesh (a collapsed
//! triangle's two remaining edges cancel), so welding never makes a mesh worse.

use rayon::prelude::*;
use rustc_hash::FxHashMap;

use super::{Repairs, drop_degenerate, fmt_point};
use crate::util::dsu::Dsu;

/// Merge the vertices of each cluster closer than `tol_mm` that can be merged (see the module
/// doc), drop the triangles that collapse, and say in `repairs` how many of each.
pub(super) fn weld(
    vertices: Vec<[f64; 3]>,
    faces: Vec<[u32; 3]>,
    tol_mm: f64,
    repairs: &mut Repairs,
) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    // Where coordinates dwarf the tolerance, cell keys would saturate into one cell (and f64 could
    // not tell such points apart anyway): weld nothing there.
    let far = vertices
        .par_iter()
        .map(|p| p.iter().fold(0.0f64, |m, c| m.max(c.abs())))
        .reduce(|| 0.0, f64::max);
    if !(tol_mm > 0.0 && far / tol_mm < 1e15) {
        return (vertices, faces);
    }
    let clusters = clusters(&vertices, tol_mm);
    if clusters.is_empty() {
        return (vertices, faces);
    }
    let (dsu, refused, crowded) = merge_clusters(&vertices, &faces, &clusters);
    let merged: usize = clusters.iter().map(|c| c.len()).sum::<usize>()
        - clusters
            .iter()
            .map(|c| {
                let mut roots: Vec<u32> = c.iter().map(|&v| dsu.root(v)).collect();
                roots.sort_unstable();
                roots.dedup();
                roots.len()
            })
            .sum::<usize>();
    let (wv, wf, collapsed) = apply(&vertices, &faces, &dsu);
    let whole = clusters.len() - refused.len() - crowded.len();
    if merged > 0 {
        repairs.welded_vertices = merged;
        repairs.degenerate_dropped += collapsed;
        repairs.warnings.push(format!(
            "{merged} vertex(es) closer than {tol_mm:.3e} mm to another merged (--weld-tolerance): \
             {whole} cluster(s) merged whole{}{}",
            if refused.is_empty() {
                String::new()
            } else {
                format!(", {} in part", refused.len())
            },
            if collapsed > 0 {
                format!("; {collapsed} triangle(s) collapsed by it dropped")
            } else {
                String::new()
            }
        ));
    }
    if let Some(&first) = crowded.first() {
        repairs.warnings.push(format!(
            "{} cluster(s) of more than {MAX_CLUSTER} vertices within {tol_mm:.3e} mm of each other \
             were left apart: that is detail, not rounding noise; give a smaller --weld-tolerance \
             to weld there, e.g. near {}",
            crowded.len(),
            fmt_point(vertices[first as usize])
        ));
    }
    if let Some(&first) = refused.first() {
        repairs.warnings.push(format!(
            "{} cluster(s) of vertices closer than {tol_mm:.3e} mm were left apart (in part or \
             whole) because merging them would make the mesh non-manifold (walls that only lie \
             close), e.g. near {}",
            refused.len(),
            fmt_point(vertices[first as usize])
        ));
    }
    (wv, wf)
}

/// Clusters of at least two vertices (indices ascending, the centre first): each vertex joins
/// the first earlier centre within `tol_mm` (by index, so the result does not depend on
/// hashing), else becomes a centre itself. Centres never merge with each other.
fn clusters(vertices: &[[f64; 3]], tol_mm: f64) -> Vec<Vec<u32>> {
    let near = close_pairs(vertices, tol_mm);
    if near.is_empty() {
        return Vec::new();
    }
    // For each vertex with company, the earlier ones within reach.
    let mut earlier: FxHashMap<u32, Vec<u32>> = FxHashMap::default();
    for &(a, b) in &near {
        earlier.entry(b).or_default().push(a);
    }
    let mut keys: Vec<u32> = near.iter().flat_map(|&(a, b)| [a, b]).collect();
    keys.sort_unstable();
    keys.dedup();
    let mut centre_of: FxHashMap<u32, u32> = FxHashMap::default();
    let mut members: FxHashMap<u32, Vec<u32>> = FxHashMap::default();
    for v in keys {
        let best = earlier.get(&v).and_then(|list| {
            list.iter()
                .copied()
                .filter(|u| centre_of.get(u) == Some(u))
                .min()
        });
        match best {
            Some(c) => {
                centre_of.insert(v, c);
                members.entry(c).or_default().push(v);
            }
            None => {
                centre_of.insert(v, v);
            }
        }
    }
    let mut out: Vec<Vec<u32>> = members
        .into_iter()
        .map(|(c, mut m)| {
            m.insert(0, c);
            m
        })
        .collect();
    out.sort_unstable();
    out
}

/// Cell side in tolerances: a point needs its neighbours' cells only within a tolerance of its
/// cell's sides, a few percent of the points.
const CELL_TOLS: f64 = 64.0;
/// Largest cell coordinate: three of them pack into one `u64` key, in the order of the triple.
const MAX_CELL: i64 = (1 << 21) - 1;
/// Sorted entries each task scans (enough to make forking worth it).
const CHUNK: usize = 4096;

/// Every pair of vertices (lower index first) within `tol_mm` of each other, sorted. Vertices
/// are bucketed in cells (from the bounding box's corner) much larger than the tolerance and
/// sorted by cell; a point needs the cells of its neighbours only when it lies within the
/// tolerance of its own cell's side, which is noted beside it before sorting, so that on a mesh
/// with nothing to weld (where this is all welding costs) few positions are looked up again.
fn close_pairs(vertices: &[[f64; 3]], tol_mm: f64) -> Vec<(u32, u32)> {
    let (lo, hi) = super::bounds_of(vertices);
    let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
    // Coarser where the tolerance is tiny against the extent, so coordinates fit 21 bits.
    let cell = (CELL_TOLS * tol_mm).max(extent / (MAX_CELL - 1) as f64);
    let coord = |x: f64, k: usize| floor((x - lo[k]) / cell);
    let pack = |c: [i64; 3]| (c[0] as u64) << 42 | (c[1] as u64) << 21 | c[2] as u64;
    // (cell, vertex, sides): bit 2k of sides set when the vertex lies within the tolerance of
    // its cell's lower side along axis k, bit 2k + 1 of the upper one.
    let mut keyed: Vec<(u64, u32, u32)> = vertices
        .par_iter()
        .enumerate()
        .map(|(v, p)| {
            let own = [0, 1, 2].map(|k| coord(p[k], k));
            let sides = (0..3).fold(0, |m, k| {
                let below = (coord(p[k] - tol_mm, k) < own[k]) as u32;
                let above = (coord(p[k] + tol_mm, k) > own[k]) as u32;
                m | below << (2 * k) | above << (2 * k + 1)
            });
            (pack(own), v as u32, sides)
        })
        .collect();
    keyed.par_sort_unstable();
    let tol2 = tol_mm * tol_mm;
    let close = |p: [f64; 3], b: u32| {
        let q = vertices[b as usize];
        (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>() <= tol2
    };
    let mut pairs: Vec<(u32, u32)> = keyed
        .par_chunks(CHUNK)
        .enumerate()
        .flat_map_iter(|(n, chunk)| {
            let mut found = Vec::new();
            for (j, &(k, v, sides)) in chunk.iter().enumerate() {
                let i = n * CHUNK + j;
                let rest = &keyed[i + 1..];
                let alone = rest.first().is_none_or(|e| e.0 != k);
                if alone && sides == 0 {
                    continue;
                }
                let p = vertices[v as usize];
                // The same cell, after this entry.
                for e in rest.iter().take_while(|e| e.0 == k) {
                    if close(p, e.1) {
                        found.push((v.min(e.1), v.max(e.1)));
                    }
                }
                if sides == 0 {
                    continue;
                }
                // Neighbouring cells within reach: a pair across cells is found from the lower
                // one, so only later entries are searched.
                let own = [42, 21, 0].map(|s| (k >> s) as i64 & MAX_CELL);
                let from = [0, 1, 2].map(|a| (own[a] - (sides >> (2 * a) & 1) as i64).max(0));
                let to = [0, 1, 2].map(|a| own[a] + (sides >> (2 * a + 1) & 1) as i64);
                for x in from[0]..=to[0] {
                    for y in from[1]..=to[1] {
                        for z in from[2]..=to[2] {
                            if [x, y, z] <= own {
                                continue;
                            }
                            let c = pack([x, y, z]);
                            let s = first_at_least(rest, c);
                            for e in rest[s..].iter().take_while(|e| e.0 == c) {
                                if close(p, e.1) {
                                    found.push((v.min(e.1), v.max(e.1)));
                                }
                            }
                        }
                    }
                }
            }
            found
        })
        .collect();
    pairs.sort_unstable();
    pairs.dedup();
    pairs
}

/// `x` rounded down to a whole number, inline (`f64::floor` is a library call on baseline
/// x86-64, and this runs a few times per vertex).
fn floor(x: f64) -> i64 {
    let t = x as i64;
    t - ((t as f64) > x) as i64
}

/// The first position in `sorted` whose key is at least `key`, searched outward from the start
/// (neighbouring cells are usually near).
fn first_at_least(sorted: &[(u64, u32, u32)], key: u64) -> usize {
    let mut end = 1;
    while end < sorted.len() && sorted[end - 1].0 < key {
        end *= 2;
    }
    let from = end / 2;
    from + sorted[from..end.min(sorted.len())].partition_point(|e| e.0 < key)
}

/// Most vertices in a cluster that welding merges pair by pair: noise makes pairs and small stars,
/// so a bigger cluster (its pairs would cost O(n^2)) merges whole (a pole of many copies) or not
/// at all (a tolerance too coarse for the model).
const MAX_CLUSTER: usize = 64;

/// Merges inside each cluster, closest pairs first, each only if the mesh stays manifold at the
/// merged vertex. Returns the classes, the centres of clusters left (partly) apart, and those of
/// clusters too big to try.
fn merge_clusters(
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
    clusters: &[Vec<u32>],
) -> (Dsu, Vec<u32>, Vec<u32>) {
    let mut dsu = Dsu::new(vertices.len());
    // Faces around each clustered vertex.
    let mut around: FxHashMap<u32, Vec<u32>> = FxHashMap::default();
    for c in clusters {
        for &v in c {
            around.insert(v, Vec::new());
        }
    }
    for (f, t) in faces.iter().enumerate() {
        for &v in t {
            if let Some(list) = around.get_mut(&v) {
                list.push(f as u32);
            }
        }
    }
    let mut refused = Vec::new();
    let mut crowded = Vec::new();
    for c in clusters {
        if c.len() > MAX_CLUSTER {
            // A pole of many copies merges whole; anything else is left as it is.
            let mut group: Vec<u32> = c.iter().map(|&v| dsu.find(v)).collect();
            group.dedup();
            if stays_manifold(faces, c, &around, &mut dsu, &group) {
                for &r in &group[1..] {
                    dsu.union(group[0], r);
                }
            } else {
                crowded.push(c[0]);
            }
            continue;
        }
        let d2 = |a: u32, b: u32| {
            let (p, q) = (vertices[a as usize], vertices[b as usize]);
            (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>()
        };
        let mut pairs: Vec<(f64, u32, u32)> = Vec::new();
        for (i, &a) in c.iter().enumerate() {
            for &b in &c[i + 1..] {
                pairs.push((d2(a, b), a, b));
            }
        }
        pairs.sort_by(|x, y| x.0.total_cmp(&y.0).then((x.1, x.2).cmp(&(y.1, y.2))));
        let mut left_apart = false;
        for (_, a, b) in pairs {
            let (ra, rb) = (dsu.find(a), dsu.find(b));
            if ra == rb {
                continue;
            }
            if stays_manifold(faces, c, &around, &mut dsu, &[ra, rb]) {
                dsu.union(ra, rb);
            } else {
                left_apart = true;
            }
        }
        if left_apart {
            refused.push(c[0]);
        }
    }
    (dsu, refused, crowded)
}

/// Whether merging the classes `group` (roots, of cluster `cluster`) keeps the mesh manifold at the
/// merged vertex: every edge there used by at most two triangles, at most once in each direction,
/// and never two closed stars pinched into one vertex (two separate walls that only lie close;
/// the vertices beside a crack have open stars).
fn stays_manifold(
    faces: &[[u32; 3]],
    cluster: &[u32],
    around: &FxHashMap<u32, Vec<u32>>,
    dsu: &mut Dsu,
    group: &[u32],
) -> bool {
    let ra = group[0];
    let mut touched: Vec<u32> = cluster
        .iter()
        .filter(|&&v| group.contains(&dsu.find(v)))
        .flat_map(|v| around[v].iter().copied())
        .collect();
    touched.sort_unstable();
    touched.dedup();
    // Each touched triangle in classes, before the merge (the centre ra or rb) and after (ra).
    let before: Vec<[u32; 3]> = touched
        .iter()
        .map(|&f| faces[f as usize].map(|v| dsu.find(v)))
        .collect();
    let after: Vec<[u32; 3]> = before
        .iter()
        .map(|t| t.map(|c| if group.contains(&c) { ra } else { c }))
        .filter(|t| t[0] != t[1] && t[1] != t[2] && t[2] != t[0])
        .collect();
    // Uses of each edge (merged vertex -> other class) and back.
    let mut uses: FxHashMap<u32, (u32, u32)> = FxHashMap::default();
    for t in &after {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if a == ra {
                uses.entry(b).or_default().0 += 1;
            } else if b == ra {
                uses.entry(a).or_default().1 += 1;
            }
        }
    }
    // Merging may collapse slivers along a crack, never everything around the vertex.
    if uses.is_empty() || !uses.values().all(|&(out, back)| out <= 1 && back <= 1) {
        return false;
    }
    // Two closed stars would pinch into one vertex; a crack's vertices have open ones.
    group.iter().filter(|&&r| closed_star(&before, r)).count() <= 1
}

/// Whether the triangles `tris` around the vertex class `centre` close around it: each edge there
/// used once in each direction (an open star has a crack or hole beside it).
fn closed_star(tris: &[[u32; 3]], centre: u32) -> bool {
    let mut uses: FxHashMap<u32, (u32, u32)> = FxHashMap::default();
    for t in tris {
        if let Some(k) = t.iter().position(|&c| c == centre) {
            uses.entry(t[(k + 1) % 3]).or_default().0 += 1;
            uses.entry(t[(k + 2) % 3]).or_default().1 += 1;
        }
    }
    !uses.is_empty() && uses.values().all(|&u| u == (1, 1))
}

/// The welded mesh: each class at the position of its lowest vertex, renumbered in order,
/// triangles remapped, collapsed ones dropped (returned count).
fn apply(
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
    dsu: &Dsu,
) -> (Vec<[f64; 3]>, Vec<[u32; 3]>, usize) {
    // The lowest vertex of each class stands for it.
    let n = vertices.len();
    let mut lowest = vec![u32::MAX; n];
    for v in 0..n as u32 {
        let r = dsu.root(v) as usize;
        lowest[r] = lowest[r].min(v);
    }
    let mut index = vec![u32::MAX; n];
    let mut out = Vec::new();
    for v in 0..n {
        let r = dsu.root(v as u32) as usize;
        if lowest[r] == v as u32 {
            index[r] = out.len() as u32;
            out.push(vertices[v]);
        }
    }
    let remapped = faces
        .par_iter()
        .map(|f| f.map(|v| index[dsu.root(v) as usize]))
        .collect();
    let (kept, collapsed) = drop_degenerate(remapped);
    (out, kept, collapsed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_clusters_and_distinct_points_stay() {
        let v = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, -2.7e-16],
            [1.0 + 1e-9, 0.0, 0.0],
            [0.5, 0.0, 0.0],
        ];
        assert_eq!(clusters(&v, 1e-6), vec![vec![0, 2], vec![1, 3]]);
        assert_eq!(clusters(&v, 1e-12), vec![vec![0, 2]]);
    }

    #[test]
    fn points_across_a_cell_boundary_cluster() {
        // 32 * 1e-3 = 0.032 mm cells: these two straddle the boundary at 0.032.
        let v = vec![[0.0319999, 5.0, 5.0], [0.0320004, 5.0, 5.0]];
        assert_eq!(clusters(&v, 1e-3), vec![vec![0, 1]]);
        let v = vec![[-0.0000001, -5.0, 5.0], [0.0000004, -5.0, 5.0]];
        assert_eq!(clusters(&v, 1e-3), vec![vec![0, 1]]);
    }

    #[test]
    fn collapsed_triangles_are_dropped() {
        let v = vec![[0.0; 3], [1e-9, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let f = vec![[0, 1, 2], [0, 2, 3]];
        let mut r = Repairs::default();
        let (wv, wf) = weld(v, f, 1e-6, &mut r);
        assert_eq!((wv.len(), wf), (3, vec![[0, 1, 2]]));
        assert_eq!((r.welded_vertices, r.degenerate_dropped), (1, 1));
    }
}
