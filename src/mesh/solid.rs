//! The one rule that turns triangles into a solid: **the solid is the region where the winding
//! number of all the triangles is at least 1**, after turning the whole set over when its signed
//! volume is negative (an inside-out export).
//!
//! Every later stage consumes the [`Mesh`] this module returns, the boundary of that region, and
//! never infers inside or outside again. How it gets there:
//!
//! - An exact scan ([`super::contact`]) finds every pair of triangles that meet beyond the
//!   edges and corners they share: shells crossing, touching, overlapping in a common plane or
//!   duplicated, and shells crossing themselves.
//! - Without any such contact, and with every edge used by two triangles, the shells are
//!   disjoint closed surfaces: each one separates two regions whose winding numbers (exact, from
//!   a vertex of the shell against all the others) differ by one. A shell is kept when it
//!   separates 0 from 1 (the boundary of the solid); a shell with solid on both sides (an
//!   outward body inside another, a void inside solid filling it) or with none (an inward
//!   shell enclosing nothing) is left out. That is the region's boundary exactly, so no boolean
//!   is needed and nothing moves.
//! - Otherwise the boundary is computed by a mesh boolean (manifold-rust): the union with its
//!   exact engine when every shell faces outward and none crosses itself, else its robust engine
//!   (exact rational arithmetic over the triangle arrangement) rebuilding the region of winding
//!   number >= 1 directly.
//!
//! Each resolution is a warning that says what was found and the material volume before (the
//! triangles' signed volume) and after; `--no-union` refuses instead.

use std::path::Path;

use manifold_rust::manifold::Manifold;
use manifold_rust::types::{BooleanEngine, Error as Status, MeshGL64, OpType, WindingRule};
use rayon::prelude::*;

use super::contact::{self, Contacts};
use super::edges::{Matched, match_edges};
use super::exact::winding_number;
use super::{Mesh, det3, drop_degenerate, fmt_point, sub, turn_over};
use crate::{Error, Result};

/// How many shells, pairs or places a warning names before it counts the rest.
const NAMED: usize = 4;

/// The boundary of the solid of `faces` over `vertices` (mm), closed (`matched` is its edge
/// structure). With `union` false, a set of triangles that is not already that boundary is
/// refused. What was resolved is pushed onto `warnings`.
pub(super) fn resolve(
    vertices: Vec<[f64; 3]>,
    mut faces: Vec<[u32; 3]>,
    mut matched: Matched,
    union: bool,
    source: &Path,
    warnings: &mut Vec<String>,
) -> Result<Mesh> {
    let total = signed_volume(&vertices, &faces);
    if total < 0.0 {
        turn_over(&mut faces, &mut matched.neighbors);
        warnings.push(super::INSIDE_OUT.into());
    }
    let shells = Shells::of(&vertices, &faces, &matched.neighbors);
    let contacts = contact::scan(&vertices, &faces);
    if contacts.count == 0 && matched.nonmanifold == 0 {
        let keep = shells.straddling(&vertices, &faces);
        if keep.iter().all(|&k| k) {
            // The shells as labelled here are the mesh's: label them once.
            let Shells { of_face, count, .. } = shells;
            return Ok(Mesh::with_shells(
                vertices,
                faces,
                matched.neighbors,
                of_face,
                count,
            ));
        }
        let left_out = shells.left_out(&keep);
        if !union {
            return Err(Error::mesh(
                source,
                format!("{left_out}. {}", refuse_hint()),
            ));
        }
        let before = total.abs();
        let kept: Vec<[u32; 3]> = faces
            .iter()
            .zip(&shells.of_face)
            .filter(|(_, s)| keep[**s as usize])
            .map(|(f, _)| *f)
            .collect();
        let mesh = from_soup(vertices, kept, "leaving out shells")?;
        warnings.push(format!(
            "{left_out}: the solid is the region of winding number >= 1 of the triangles; \
             material volume {:.3} mm3 (the triangles' signed volume was {before:.3} mm3)",
            mesh.volume_and_centroid().0
        ));
        return Ok(mesh);
    }
    let found = shells.describe(&contacts, &matched);
    if !union {
        return Err(Error::mesh(source, format!("{found}. {}", refuse_hint())));
    }
    let outward = shells.volume.iter().all(|&v| v > 0.0);
    let self_crossing = if contacts.count <= contacts.samples.len() {
        contacts
            .samples
            .iter()
            .any(|c| shells.of_face[c.faces[0] as usize] == shells.of_face[c.faces[1] as usize])
    } else {
        // Too many contacts to have kept them all: scan each shell alone (it costs what the
        // whole scan did; the robust rebuild it may spare costs far more).
        !outward
            || shells.faces_of.iter().any(|fs| {
                let own: Vec<[u32; 3]> = fs.iter().map(|&f| faces[f as usize]).collect();
                contact::scan(&vertices, &own).count > 0
            })
    };
    // The exact engine's union is enough (and faster) for disjointly meshed outward parts.
    let plain_union = matched.nonmanifold == 0 && !self_crossing && outward;
    let (sv, sf) = boolean(&vertices, &faces, &shells, plain_union)
        .map_err(|m| Error::mesh(source, format!("{found}, and the mesh boolean failed: {m}")))?;
    if sf.is_empty() {
        return Err(Error::mesh(
            source,
            format!(
                "{found}, and no region has winding number >= 1: the triangles enclose no solid \
                 (check the normals face outward)"
            ),
        ));
    }
    let mesh = from_soup(sv, sf, "the mesh boolean's result")?;
    warnings.push(format!(
        "{found}: the solid is the region of winding number >= 1 of the triangles ({}); \
         material volume {:.3} mm3 (the triangles' signed volume was {:.3} mm3, overlaps counted \
         twice and inward parts subtracted)",
        if plain_union {
            "the union of the parts"
        } else {
            "rebuilt by the robust mesh boolean"
        },
        mesh.volume_and_centroid().0,
        total.abs()
    ));
    Ok(mesh)
}

/// What `--no-union` says after what it found.
fn refuse_hint() -> &'static str {
    "--no-union refuses a mesh that is not already the boundary of one solid: leave it out to \
     use the region of winding number >= 1 of all the triangles, or union the parts in the \
     modeller (Blender: Boolean modifier, Union) and export again"
}

/// A validated mesh from triangles that must be a closed 2-manifold (degenerate ones dropped);
/// anything else is buoyant's fault at `stage`.
fn from_soup(vertices: Vec<[f64; 3]>, faces: Vec<[u32; 3]>, stage: &str) -> Result<Mesh> {
    let (faces, _) = drop_degenerate(faces);
    let neighbors = match_edges(&vertices, &faces)
        .map_err(|m| Error::internal(format!("building the solid ({stage})"), m))?;
    Ok(Mesh::with_neighbors(vertices, faces, neighbors))
}

/// Signed volume (mm3) of the triangle set, about its bounding-box centre.
fn signed_volume(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> f64 {
    let (lo, hi) = super::bounds_of(vertices);
    let o = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
    faces
        .par_chunks(8192)
        .map(|c| {
            c.iter()
                .map(|f| {
                    let t = f.map(|v| sub(vertices[v as usize], o));
                    det3(t[0], t[1], t[2]) / 6.0
                })
                .sum::<f64>()
        })
        .collect::<Vec<f64>>()
        .iter()
        .sum()
}

/// The shells (faces connected across edges) and what messages say about each.
struct Shells {
    of_face: Vec<u32>,
    count: usize,
    volume: Vec<f64>,
    faces_of: Vec<Vec<u32>>,
    lo: Vec<[f64; 3]>,
    hi: Vec<[f64; 3]>,
}

impl Shells {
    fn of(vertices: &[[f64; 3]], faces: &[[u32; 3]], neighbors: &[[u32; 3]]) -> Shells {
        let (of_face, count) = super::shell_labels(neighbors);
        let (lo, hi) = super::bounds_of(vertices);
        let o = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
        let mut s = Shells {
            of_face,
            count,
            volume: vec![0.0; count],
            faces_of: vec![Vec::new(); count],
            lo: vec![[f64::INFINITY; 3]; count],
            hi: vec![[f64::NEG_INFINITY; 3]; count],
        };
        for (f, t) in faces.iter().enumerate() {
            let k = s.of_face[f] as usize;
            let p = t.map(|v| vertices[v as usize]);
            s.volume[k] += det3(sub(p[0], o), sub(p[1], o), sub(p[2], o)) / 6.0;
            s.faces_of[k].push(f as u32);
            for q in p {
                for a in 0..3 {
                    s.lo[k][a] = s.lo[k][a].min(q[a]);
                    s.hi[k][a] = s.hi[k][a].max(q[a]);
                }
            }
        }
        s
    }

    /// How a message names shell `s`: its number (from 1, in face order), size and centre.
    fn name(&self, s: usize) -> String {
        let c = [0, 1, 2].map(|k| 0.5 * (self.lo[s][k] + self.hi[s][k]));
        format!(
            "shell {} ({} triangles, centre {})",
            s + 1,
            self.faces_of[s].len(),
            fmt_point(c)
        )
    }

    /// Per shell, whether it separates winding number 0 from 1 (see the module doc). Only for
    /// shells that meet nothing, where each one's sides differ by exactly one.
    fn straddling(&self, vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Vec<bool> {
        if self.count == 1 {
            return vec![self.volume[0] > 0.0];
        }
        let tris: Vec<Vec<[[f64; 3]; 3]>> = self
            .faces_of
            .iter()
            .map(|fs| {
                fs.iter()
                    .map(|&f| faces[f as usize].map(|v| vertices[v as usize]))
                    .collect()
            })
            .collect();
        (0..self.count)
            .into_par_iter()
            .map(|s| {
                let p = vertices[faces[self.faces_of[s][0] as usize][0] as usize];
                let around: i32 = (0..self.count)
                    .filter(|&t| {
                        t != s
                            && (0..2).all(|k| self.lo[t][k] <= p[k] && p[k] <= self.hi[t][k])
                            && p[2] <= self.hi[t][2]
                    })
                    .map(|t| winding_number(tris[t].iter(), p))
                    .sum();
                if self.volume[s] > 0.0 {
                    around == 0
                } else {
                    around == 1
                }
            })
            .collect()
    }

    /// The shells `keep` leaves out, in words.
    fn left_out(&self, keep: &[bool]) -> String {
        let out: Vec<usize> = (0..self.count).filter(|&s| !keep[s]).collect();
        let named: Vec<String> = out.iter().take(NAMED).map(|&s| self.name(s)).collect();
        format!(
            "{} of {} shells bound no solid: {}{} (each lies inside solid material with solid \
             on both sides, such as a body inside another, or faces inward around nothing) and \
             {} left out",
            out.len(),
            self.count,
            named.join(", "),
            more(out.len()),
            if out.len() == 1 { "was" } else { "were" }
        )
    }

    /// What the contacts and the edges say, in words: which shells meet, which cross
    /// themselves, how many edges have more than two triangles.
    fn describe(&self, contacts: &Contacts, matched: &Matched) -> String {
        let mut pairs: Vec<(u32, u32, [f64; 3])> = Vec::new();
        let mut selves: Vec<(u32, [f64; 3])> = Vec::new();
        for c in &contacts.samples {
            let (a, b) = (
                self.of_face[c.faces[0] as usize],
                self.of_face[c.faces[1] as usize],
            );
            if a == b {
                if !selves.iter().any(|s| s.0 == a) {
                    selves.push((a, c.near));
                }
            } else {
                let (a, b) = (a.min(b), a.max(b));
                if !pairs.iter().any(|p| (p.0, p.1) == (a, b)) {
                    pairs.push((a, b, c.near));
                }
            }
        }
        pairs.sort_by_key(|p| (p.0, p.1));
        selves.sort_by_key(|s| s.0);
        let mut parts = Vec::new();
        if !pairs.is_empty() {
            let named: Vec<String> = pairs
                .iter()
                .take(NAMED)
                .map(|&(a, b, at)| {
                    format!(
                        "{} and {} (near {})",
                        self.name(a as usize),
                        self.name(b as usize),
                        fmt_point(at)
                    )
                })
                .collect();
            parts.push(format!(
                "shells that cross, touch or overlap each other: {}{}",
                named.join("; "),
                more_pairs(pairs.len(), contacts)
            ));
        }
        if !selves.is_empty() {
            let named: Vec<String> = selves
                .iter()
                .take(NAMED)
                .map(|&(s, at)| format!("{} (near {})", self.name(s as usize), fmt_point(at)))
                .collect();
            parts.push(format!(
                "shells that cross or touch themselves: {}{}",
                named.join("; "),
                more(selves.len())
            ));
        }
        if matched.nonmanifold > 0 {
            parts.push(format!(
                "{} edge(s) used by more than two triangles (e.g. {})",
                matched.nonmanifold,
                matched.nonmanifold_example.clone().unwrap_or_default()
            ));
        }
        format!(
            "{} triangle pair(s) meet beyond their shared edges among {} shell(s): {}",
            contacts.count,
            self.count,
            parts.join("; ")
        )
    }
}

/// ", and N more" for a list of `n` items of which [`NAMED`] are named.
fn more(n: usize) -> String {
    if n > NAMED {
        format!(", and {} more", n - NAMED)
    } else {
        String::new()
    }
}

/// The same for pairs of shells, which are only known among the sampled contacts.
fn more_pairs(n: usize, contacts: &Contacts) -> String {
    let complete = contacts.count <= contacts.samples.len();
    match (n > NAMED, complete) {
        (true, true) => format!(", and {} more pair(s)", n - NAMED),
        (true, false) => format!(", and {} more pair(s) among the first contacts", n - NAMED),
        (false, false) => ", and possibly others".into(),
        (false, true) => String::new(),
    }
}

/// The shell's faces (in face order) as a Manifold mesh with its own compact vertex numbering.
fn mesh_gl(vertices: &[[f64; 3]], faces: impl Iterator<Item = [u32; 3]>) -> MeshGL64 {
    let mut local = rustc_hash::FxHashMap::default();
    let mut gl = MeshGL64 {
        num_prop: 3,
        ..Default::default()
    };
    for t in faces {
        for v in t {
            let next = local.len() as u64;
            let slot = *local.entry(v).or_insert_with(|| {
                gl.vert_properties.extend_from_slice(&vertices[v as usize]);
                next
            });
            gl.tri_verts.push(slot);
        }
    }
    gl
}

/// Positions (mm) and triangles.
type Soup = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// Positions (mm) and triangles of a Manifold result.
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

/// The boundary of {winding number >= 1}: a balanced union of the shells with the exact engine
/// when `plain_union` (every shell an outward, embedded manifold), else the robust engine's
/// rebuild of the whole set. Both run sequentially, so the result is the same bytes every run.
fn boolean(
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
    shells: &Shells,
    plain_union: bool,
) -> std::result::Result<Soup, String> {
    if plain_union {
        let parts: Vec<Manifold> = shells
            .faces_of
            .iter()
            .map(|fs| {
                Manifold::from_mesh_gl64(&mesh_gl(vertices, fs.iter().map(|&f| faces[f as usize])))
            })
            .collect();
        if parts.iter().all(|m| m.status() == Status::NoError) {
            let u = balanced_union(parts);
            if u.status() == Status::NoError {
                return Ok(soup_of(&u));
            }
        }
    }
    let soup = Manifold::from_mesh_gl64_robust(&mesh_gl(vertices, faces.iter().copied()));
    if soup.status() != Status::NoError {
        return Err(format!(
            "the triangles could not be read ({:?})",
            soup.status()
        ));
    }
    let solid = soup.rebuild_solid(WindingRule::Positive);
    if solid.status() != Status::NoError {
        return Err(format!("{:?}", solid.status()));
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
