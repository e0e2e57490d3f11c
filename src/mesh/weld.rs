//! Tolerant welding: vertices that differ by rounding noise (a CAD export's -2.7e-16 next to 0, a
//! sphere's poles at sin(pi)) become one, so the edges on both sides of such a crack match.

use rustc_hash::FxHashMap;

use super::{Repairs, drop_degenerate, match_edges};

/// Vertices, triangles and their edge neighbours after welding.
type Welded = (Vec<[f64; 3]>, Vec<[u32; 3]>, Vec<[u32; 3]>);

/// Merge vertices closer than `tol_mm`, drop the triangles that collapse, and match edges.
/// Welding never turns a valid mesh into an invalid one: if the welded mesh is open or
/// non-manifold but the unwelded one is closed, the unwelded one is kept (with a warning).
pub(super) fn weld_and_match(
    vertices: Vec<[f64; 3]>,
    faces: Vec<[u32; 3]>,
    tol_mm: f64,
    repairs: &mut Repairs,
) -> Result<Welded, String> {
    // Where coordinates dwarf the tolerance, cell keys would saturate into one cell (and f64 could
    // not tell such points apart anyway): weld nothing there.
    let far = vertices
        .iter()
        .flatten()
        .fold(0.0f64, |m, c| m.max(c.abs()));
    let (map, merged) = if tol_mm > 0.0 && far / tol_mm < 1e15 {
        cluster(&vertices, tol_mm)
    } else {
        (Vec::new(), 0)
    };
    if merged == 0 {
        let neighbors = match_edges(&vertices, &faces)?;
        return Ok((vertices, faces, neighbors));
    }
    let (wv, wf, collapsed) = apply(&vertices, &faces, &map);
    match match_edges(&wv, &wf) {
        Ok(neighbors) => {
            repairs.welded_vertices = merged;
            repairs.degenerate_dropped += collapsed;
            repairs.warnings.push(format!(
                "{merged} vertex(es) closer than {tol_mm:.3e} mm to another merged (--weld-tolerance){}",
                if collapsed > 0 {
                    format!(", {collapsed} triangle(s) collapsed by it dropped")
                } else {
                    String::new()
                }
            ));
            Ok((wv, wf, neighbors))
        }
        Err(welded_error) => match match_edges(&vertices, &faces) {
            Ok(neighbors) => {
                repairs.warnings.push(format!(
                    "welding {merged} vertex(es) closer than {tol_mm:.3e} mm would make the mesh \
                     non-manifold, so none were merged"
                ));
                Ok((vertices, faces, neighbors))
            }
            Err(_) => Err(welded_error),
        },
    }
}

/// Greedy clustering in vertex order: each vertex joins the first earlier representative within
/// `tol_mm` (by index, so the result does not depend on hashing), else becomes one itself.
/// Representatives never merge with each other, so a cluster spans at most 2 `tol_mm`.
/// Returns each vertex's representative and how many vertices were merged.
fn cluster(vertices: &[[f64; 3]], tol_mm: f64) -> (Vec<u32>, usize) {
    // Cells much larger than the tolerance: a point usually needs one cell, at most eight.
    let cell = 32.0 * tol_mm;
    let key = |x: f64| (x / cell).floor() as i64;
    let mut head: FxHashMap<[i64; 3], u32> = FxHashMap::default();
    head.reserve(vertices.len());
    let mut next = vec![u32::MAX; vertices.len()];
    let mut map = Vec::with_capacity(vertices.len());
    let mut merged = 0;
    let tol2 = tol_mm * tol_mm;
    for (v, p) in vertices.iter().enumerate() {
        let range = |k: usize| key(p[k] - tol_mm)..=key(p[k] + tol_mm);
        let mut best = u32::MAX;
        for x in range(0) {
            for y in range(1) {
                for z in range(2) {
                    let mut r = head.get(&[x, y, z]).copied().unwrap_or(u32::MAX);
                    while r != u32::MAX {
                        let q = vertices[r as usize];
                        let d2 = (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>();
                        if d2 <= tol2 && r < best {
                            best = r;
                        }
                        r = next[r as usize];
                    }
                }
            }
        }
        if best == u32::MAX {
            let slot = head
                .entry([key(p[0]), key(p[1]), key(p[2])])
                .or_insert(u32::MAX);
            next[v] = *slot;
            *slot = v as u32;
            map.push(v as u32);
        } else {
            merged += 1;
            map.push(best);
        }
    }
    (map, merged)
}

/// The welded mesh: representatives renumbered in order, triangles remapped, collapsed ones
/// dropped (returned count).
fn apply(
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
    map: &[u32],
) -> (Vec<[f64; 3]>, Vec<[u32; 3]>, usize) {
    let mut index = vec![u32::MAX; vertices.len()];
    let mut out = Vec::new();
    for (v, &r) in map.iter().enumerate() {
        if r as usize == v {
            index[v] = out.len() as u32;
            out.push(vertices[v]);
        }
    }
    let remapped = faces
        .iter()
        .map(|f| f.map(|v| index[map[v as usize] as usize]))
        .collect();
    let (kept, collapsed) = drop_degenerate(remapped);
    (out, kept, collapsed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_merges_and_distinct_points_stay() {
        let v = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, -2.7e-16],
            [1.0 + 1e-9, 0.0, 0.0],
            [0.5, 0.0, 0.0],
        ];
        let (map, merged) = cluster(&v, 1e-6);
        assert_eq!(map, vec![0, 1, 0, 1, 4]);
        assert_eq!(merged, 2);
        let (map, merged) = cluster(&v, 0.0f64.max(1e-12));
        assert_eq!(map, vec![0, 1, 0, 3, 4]);
        assert_eq!(merged, 1);
    }

    #[test]
    fn points_across_a_cell_boundary_merge() {
        // 32 * 1e-3 = 0.032 mm cells: these two straddle the boundary at 0.032.
        let v = vec![[0.0319999, 5.0, 5.0], [0.0320004, 5.0, 5.0]];
        let (map, merged) = cluster(&v, 1e-3);
        assert_eq!((map, merged), (vec![0, 0], 1));
    }

    #[test]
    fn collapsed_triangles_are_dropped() {
        let v = vec![[0.0; 3], [1e-9, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let f = vec![[0, 1, 2], [0, 2, 3]];
        let (map, _) = cluster(&v, 1e-6);
        let (wv, wf, collapsed) = apply(&v, &f, &map);
        assert_eq!((wv.len(), wf, collapsed), (3, vec![[0, 1, 2]], 1));
    }
}
