//! Validation of the topology: every directed edge paired with its reverse, or a message saying
//! what is open, non-manifold or inconsistently oriented, with a place and the gap that causes it.

use super::bounds_of;

/// Triangles without a repeated corner, and how many had one.
pub(super) fn drop_degenerate(faces: Vec<[u32; 3]>) -> (Vec<[u32; 3]>, usize) {
    let before = faces.len();
    let faces: Vec<[u32; 3]> = faces
        .into_iter()
        .filter(|f| f[0] != f[1] && f[1] != f[2] && f[2] != f[0])
        .collect();
    let dropped = before - faces.len();
    (faces, dropped)
}

/// The edge structure of a closed triangle set: per face and local edge, the face across it.
pub(super) struct Matched {
    /// For face f and local edge k, the face across it. At an edge used by more than two faces
    /// (in balanced pairs) this is the next face of that edge, which keeps faces connected for
    /// telling shells apart but is no manifold neighbour.
    pub neighbors: Vec<[u32; 3]>,
    /// Edges used by more than two faces (as many in each direction): closed, but not a
    /// 2-manifold, e.g. two boxes sharing a face with the same vertices.
    pub nonmanifold: usize,
    /// One such edge, in words.
    pub nonmanifold_example: Option<String>,
}

/// Pair every directed edge with its reverse; returns per-face neighbours or a message saying
/// what is wrong (open, non-manifold, inconsistently oriented) with one example location.
pub(super) fn match_edges(
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
) -> std::result::Result<Vec<[u32; 3]>, String> {
    let m = match_closed(vertices, faces)?;
    if m.nonmanifold > 0 {
        return Err(format!(
            "mesh is not a 2-manifold: {} edge(s) used by more than two triangles, e.g. the edge {}",
            m.nonmanifold,
            m.nonmanifold_example.unwrap_or_default()
        ));
    }
    Ok(m.neighbors)
}

/// Pair every directed edge with its reverse. A closed triangle set (every edge used as often in
/// each direction, so it bounds a region with a well-defined winding number) is accepted, edges
/// used by more than two faces included; otherwise a message says what is open or
/// inconsistently oriented, with one example location.
// Long because: one pass over the edge buckets classifies, pairs and records examples together.
pub(super) fn match_closed(
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
) -> std::result::Result<Matched, String> {
    // Bucket the directed edges by their smaller vertex (a counting sort, linear time), then
    // group each small bucket by the larger vertex. Payload: face * 4 + local edge index.
    let nv = vertices.len();
    let mut start = vec![0u32; nv + 1];
    for t in faces {
        for k in 0..3 {
            start[t[k].min(t[(k + 1) % 3]) as usize + 1] += 1;
        }
    }
    for v in 0..nv {
        start[v + 1] += start[v];
    }
    let mut fill = start.clone();
    let mut slots = vec![(0u32, 0u32); faces.len() * 3];
    for (f, t) in faces.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let lo = a.min(b) as usize;
            slots[fill[lo] as usize] = (a.max(b), (f as u32) * 4 + k as u32);
            fill[lo] += 1;
        }
    }
    let mut neighbors = vec![[u32::MAX; 3]; faces.len()];
    let (mut boundary, mut nonmanifold, mut misoriented) = (0usize, 0usize, 0usize);
    let (mut ex_boundary, mut ex_nonmanifold, mut ex_misoriented) = (None, None, None);
    let mut open_vertices: Vec<u32> = Vec::new();
    let dir = |x: u32| {
        let t = faces[(x / 4) as usize];
        let k = (x % 4) as usize;
        t[k] < t[(k + 1) % 3]
    };
    for lo in 0..nv {
        let bucket = &mut slots[start[lo] as usize..start[lo + 1] as usize];
        bucket.sort_unstable();
        let mut i = 0;
        while i < bucket.len() {
            let mut j = i + 1;
            while j < bucket.len() && bucket[j].0 == bucket[i].0 {
                j += 1;
            }
            let key = ((lo as u64) << 32) | bucket[i].0 as u64;
            let group = &bucket[i..j];
            let forward = group.iter().filter(|e| dir(e.1)).count();
            if 2 * forward != group.len() {
                // Unbalanced: an odd count is a hole, an even one faces pointing the same way.
                if group.len() % 2 == 1 {
                    boundary += 1;
                    ex_boundary.get_or_insert(key);
                    open_vertices.extend([lo as u32, bucket[i].0]);
                } else {
                    misoriented += 1;
                    ex_misoriented.get_or_insert(key);
                }
            } else if group.len() == 2 {
                let (p, q) = (group[0].1, group[1].1);
                neighbors[(p / 4) as usize][(p % 4) as usize] = q / 4;
                neighbors[(q / 4) as usize][(q % 4) as usize] = p / 4;
            } else {
                nonmanifold += 1;
                ex_nonmanifold.get_or_insert(key);
                for (k, e) in group.iter().enumerate() {
                    let next = group[(k + 1) % group.len()].1 / 4;
                    neighbors[(e.1 / 4) as usize][(e.1 % 4) as usize] = next;
                }
            }
            i = j;
        }
    }
    let at = |key: u64| {
        let (a, b) = ((key >> 32) as usize, (key & 0xffff_ffff) as usize);
        format!("{} - {}", fmt_point(vertices[a]), fmt_point(vertices[b]))
    };
    if boundary > 0 {
        let gap = ex_boundary
            .map(|key| gap_hint(vertices, &open_vertices, key))
            .unwrap_or_default();
        return Err(format!(
            "mesh is not closed: {boundary} boundary edge(s) (used by an odd number of \
             triangles: a hole beside them), e.g. the edge {}{gap}. buoyant needs a watertight solid: \
             close the holes (e.g. Blender's 3D-Print toolbox or MeshLab) and export again",
            ex_boundary.map(at).unwrap_or_default()
        ));
    }
    if misoriented > 0 {
        return Err(format!(
            "inconsistent orientation: {misoriented} edge(s) join triangles facing opposite ways, \
             e.g. the edge {}. Recalculate the normals outside (Blender: Mesh > Normals > Recalculate \
             Outside) and export again",
            ex_misoriented.map(at).unwrap_or_default()
        ));
    }
    Ok(Matched {
        neighbors,
        nonmanifold,
        nonmanifold_example: ex_nonmanifold.map(at),
    })
}

/// How far the open edge `key` (two vertex indices) is from the nearest other open vertex, and
/// the weld tolerance that would close a crack that small.
fn gap_hint(vertices: &[[f64; 3]], open: &[u32], key: u64) -> String {
    let (a, b) = ((key >> 32) as u32, (key & 0xffff_ffff) as u32);
    let dist = |p: [f64; 3], q: [f64; 3]| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>().sqrt();
    let nearest = open
        .iter()
        .filter(|&&v| v != a && v != b)
        .map(|&v| {
            let q = vertices[v as usize];
            (
                dist(vertices[a as usize], q).min(dist(vertices[b as usize], q)),
                v,
            )
        })
        .min_by(|x, y| x.0.total_cmp(&y.0));
    let Some((d, v)) = nearest else {
        return String::new();
    };
    let (lo, hi) = bounds_of(vertices);
    let diagonal = dist(lo, hi);
    let mut s = format!(
        "; the nearest other open vertex is {d:.3e} mm away, at {}",
        fmt_point(vertices[v as usize])
    );
    if diagonal > 0.0 && d < 1e-3 * diagonal {
        s += &format!(
            " (a crack: --weld-tolerance {:.0e} would close it)",
            (2.0 * d / diagonal).max(1e-12)
        );
    }
    s
}

/// A point with every digit needed to tell it from its neighbours (the shortest exact form).
pub(super) fn fmt_point(p: [f64; 3]) -> String {
    format!("({:?}, {:?}, {:?})", p[0], p[1], p[2])
}
