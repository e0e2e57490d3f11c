//! Shells of a mesh: how they nest and face (outer shells face out, voids face in), and what to
//! do when two of them intersect.

use std::path::Path;

use super::{BuildOptions, Mesh, cross, det3, sub, vertical_winding};
use crate::Result;

/// Give every shell the orientation its nesting asks for (see [`fix_shell_orientation`]).
/// `opts` says whether to look for intersecting shells and whether to union them or refuse.
pub(super) fn resolve(
    mut mesh: Mesh,
    _opts: &BuildOptions,
    _source: &Path,
    warnings: &mut Vec<String>,
) -> Result<Mesh> {
    fix_shell_orientation(&mut mesh, warnings);
    Ok(mesh)
}

/// Flip shells whose orientation does not match their nesting depth: an outermost shell must enclose
/// positive volume, a shell inside it negative (a void), and so on.
fn fix_shell_orientation(mesh: &mut Mesh, warnings: &mut Vec<String>) {
    let n = mesh.shells;
    let mut volume = vec![0.0f64; n];
    let mut bbox = vec![([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]); n];
    let mut probe: Vec<Option<[f64; 3]>> = vec![None; n];
    let (lo, hi) = mesh.bounds();
    let o = [
        0.5 * (lo[0] + hi[0]),
        0.5 * (lo[1] + hi[1]),
        0.5 * (lo[2] + hi[2]),
    ];
    for f in 0..mesh.faces.len() {
        let s = mesh.shell_of_face[f] as usize;
        let t = mesh.triangle(f);
        volume[s] += det3(sub(t[0], o), sub(t[1], o), sub(t[2], o)) / 6.0;
        for p in t {
            for k in 0..3 {
                bbox[s].0[k] = bbox[s].0[k].min(p[k]);
                bbox[s].1[k] = bbox[s].1[k].max(p[k]);
            }
        }
        if probe[s].is_none() && cross(sub(t[1], t[0]), sub(t[2], t[0])) != [0.0; 3] {
            probe[s] = Some([
                (t[0][0] + t[1][0] + t[2][0]) / 3.0,
                (t[0][1] + t[1][1] + t[2][1]) / 3.0,
                (t[0][2] + t[1][2] + t[2][2]) / 3.0,
            ]);
        }
    }
    let mut depth = vec![0u32; n];
    if n > 1 {
        let mut faces_of: Vec<Vec<u32>> = vec![Vec::new(); n];
        for (f, &s) in mesh.shell_of_face.iter().enumerate() {
            faces_of[s as usize].push(f as u32);
        }
        for s in 0..n {
            let Some(p) = probe[s] else { continue };
            for t in 0..n {
                if t == s || !(0..3).all(|k| bbox[t].0[k] <= p[k] && p[k] <= bbox[t].1[k]) {
                    continue;
                }
                let w = vertical_winding(
                    faces_of[t].iter().map(|&f| mesh.triangle(f as usize)),
                    p,
                    true,
                );
                if w != 0 {
                    depth[s] += 1;
                }
            }
        }
    }
    let mut flipped = Vec::new();
    for s in 0..n {
        let want_positive = depth[s].is_multiple_of(2);
        if volume[s] != 0.0 && (volume[s] > 0.0) != want_positive {
            flipped.push(s);
        }
    }
    if flipped.is_empty() {
        return;
    }
    let flip: Vec<bool> = (0..n).map(|s| flipped.contains(&s)).collect();
    for f in 0..mesh.faces.len() {
        if flip[mesh.shell_of_face[f] as usize] {
            let [a, b, c] = mesh.faces[f];
            mesh.faces[f] = [a, c, b];
            // Edges (a,b),(b,c),(c,a) become (a,c),(c,b),(b,a): local edge 0 is old 2, 1 is old 1, 2 is old 0.
            let [n0, n1, n2] = mesh.neighbors[f];
            mesh.neighbors[f] = [n2, n1, n0];
        }
    }
    if n == 1 {
        warnings.push("mesh was inside-out (negative volume): flipped all triangles".into());
    } else {
        warnings.push(format!(
            "{} of {n} shells were inside-out for their nesting (outer shells face out, voids face in): flipped",
            flipped.len()
        ));
    }
}
