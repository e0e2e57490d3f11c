//! The solid a group of crossing shells stands for, computed with the `manifold-rust` mesh
//! booleans: the region where the shells' winding numbers add up to at least 1 (solid parts
//! unioned, voids cut out of the parts they lie in).
//!
//! Groups of outward solids take Manifold's exact boolean (a union, fast); a group with an inward
//! shell takes its robust engine (exact rational arithmetic, winding-number rebuild). Both are
//! sequential, so the result is the same bytes on every run and thread count.

use manifold_rust::manifold::Manifold;
use manifold_rust::types::{BooleanEngine, Error as Status, MeshGL64, OpType, WindingRule};

use super::Mesh;

/// One shell of a group, and whether its faces are reversed before the boolean.
#[derive(Debug, Clone, Copy)]
pub(super) struct Part {
    /// Shell index in the mesh.
    pub shell: u32,
    /// Reverse the shell's faces (an inside-out solid, or a group inside material).
    pub reverse: bool,
}

/// Positions (mm) and triangles of a boolean result, outward-oriented for its solid.
pub(super) type Soup = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// The shell's faces as a Manifold mesh (its own compact vertex numbering, in face order).
fn mesh_gl(mesh: &Mesh, faces: &[u32], reverse: bool) -> MeshGL64 {
    let mut local = vec![u64::MAX; mesh.vertices.len()];
    let mut gl = MeshGL64 {
        num_prop: 3,
        ..Default::default()
    };
    let mut count = 0u64;
    for &f in faces {
        let mut t = mesh.faces[f as usize];
        if reverse {
            t.swap(1, 2);
        }
        for v in t {
            let slot = &mut local[v as usize];
            if *slot == u64::MAX {
                *slot = count;
                count += 1;
                gl.vert_properties
                    .extend_from_slice(&mesh.vertices[v as usize]);
            }
            gl.tri_verts.push(*slot);
        }
    }
    gl
}

fn soup_of(m: &Manifold) -> Soup {
    let gl = m.get_mesh_gl64(-1);
    let np = (gl.num_prop as usize).max(3);
    let vertices = gl
        .vert_properties
        .chunks_exact(np)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    let faces = gl
        .tri_verts
        .chunks_exact(3)
        .map(|c| [c[0] as u32, c[1] as u32, c[2] as u32])
        .collect();
    (vertices, faces)
}

/// The boundary of {sum of the parts' winding numbers >= 1}. `all_outward` says every part
/// (after its reversal) bounds positive volume, so a plain union is enough.
pub(super) fn solid_of(
    mesh: &Mesh,
    faces_of: &[Vec<u32>],
    parts: &[Part],
    all_outward: bool,
) -> Result<Soup, String> {
    if all_outward {
        let solids: Vec<Manifold> = parts
            .iter()
            .map(|p| {
                Manifold::from_mesh_gl64(&mesh_gl(mesh, &faces_of[p.shell as usize], p.reverse))
            })
            .collect();
        if solids.iter().all(|m| m.status() == Status::NoError) {
            let u = balanced_union(solids);
            if u.status() == Status::NoError {
                return Ok(soup_of(&u));
            }
        }
    }
    // All parts as one soup; the robust engine reads it by winding number.
    let mut all = MeshGL64 {
        num_prop: 3,
        ..Default::default()
    };
    for p in parts {
        let gl = mesh_gl(mesh, &faces_of[p.shell as usize], p.reverse);
        let off = (all.vert_properties.len() / 3) as u64;
        all.vert_properties.extend_from_slice(&gl.vert_properties);
        all.tri_verts.extend(gl.tri_verts.iter().map(|v| v + off));
    }
    let soup = Manifold::from_mesh_gl64_robust(&all);
    if soup.status() != Status::NoError {
        return Err(format!(
            "the mesh boolean could not read the shells ({:?})",
            soup.status()
        ));
    }
    let solid = if parts.len() == 1 {
        soup
    } else {
        soup.rebuild_solid(WindingRule::Positive)
    };
    if solid.status() != Status::NoError {
        return Err(format!("the mesh boolean failed ({:?})", solid.status()));
    }
    Ok(soup_of(&solid))
}

/// The union of all `parts`, taken in pairs of neighbours level by level (a balanced tree): the
/// operands of each union stay about the same size, so many parts cost O(n log n), not O(n^2)
/// as when each part is added to one growing result. The order is fixed, so is the result.
fn balanced_union(mut parts: Vec<Manifold>) -> Manifold {
    while parts.len() > 1 {
        let mut next = Vec::with_capacity(parts.len().div_ceil(2));
        let mut it = parts.into_iter();
        while let Some(a) = it.next() {
            next.push(match it.next() {
                Some(b) => a.boolean_with_engine(&b, OpType::Add, BooleanEngine::Exact),
                None => a,
            });
        }
        parts = next;
    }
    parts.pop().unwrap_or_else(Manifold::empty)
}
