//! Shells of a mesh: how they nest and face (outer shells face out, voids face in), and what to
//! do when two of them intersect.
//!
//! Shells that cross each other (see [`super::intersect`] for what counts: touching does not) are
//! parts of one solid, not nested shells. Within a group of crossing shells each one's role comes
//! from its orientation: a shell facing outward is a solid part; one facing inward is a void cut
//! out of the part it lies in if it lies mostly inside other shells (at least half of up to 64
//! sampled corners), and otherwise an inside-out solid (turned). The group is replaced by the boundary of the region where the
//! parts' winding numbers add up to at least 1 ([`super::union`]): parts unioned, voids cut out of
//! their parts. A group lying inside the material of other shells (an odd number of them around
//! it) stands for void, so it is evaluated reversed: overlapping voids merge, a solid part inside
//! a void fills that part of it. The rebuilt mesh then goes through the nesting rule as before.

use std::path::Path;

use super::intersect::{self, Crossing};
use super::union::{self, Part};
use super::{BuildOptions, Mesh, cross, det3, fmt_point, match_edges, sub, vertical_winding};
use crate::util::dsu::Dsu;
use crate::{Error, Result};

/// Give every shell the orientation its nesting asks for (see [`fix_shell_orientation`]). With
/// `opts.check_intersections`, shells that cross are first replaced by their union (a warning
/// names them and the volume before and after), or refused when `opts.union` is false.
pub(super) fn resolve(
    mut mesh: Mesh,
    opts: &BuildOptions,
    source: &Path,
    warnings: &mut Vec<String>,
) -> Result<Mesh> {
    let crossings = if opts.check_intersections && mesh.shells > 1 {
        intersect::find_crossings(&mesh)
    } else {
        Vec::new()
    };
    if crossings.is_empty() {
        fix_shell_orientation(&mut mesh, warnings);
        return Ok(mesh);
    }
    let stats = ShellStats::of(&mesh);
    if !opts.union {
        let c = crossings[0];
        return Err(Error::mesh(
            source,
            format!(
                "{} and {} intersect each other, e.g. at {} ({} pair(s) of shells cross). \
                 Overlapping parts cannot be read as nested shells: leave out --no-union to \
                 use their union, or union them in the modeller (Blender: Boolean modifier, \
                 Union) and export again",
                stats.name(c.a),
                stats.name(c.b),
                fmt_point(c.at),
                crossings.len()
            ),
        ));
    }
    let before = {
        let mut m = mesh.clone();
        fix_shell_orientation(&mut m, &mut Vec::new());
        m.volume_and_centroid().0
    };
    let groups = groups_of(mesh.shells, &crossings);
    let mut turned = 0;
    let mut soups = Vec::new();
    for g in &groups {
        let (parts, all_outward, flipped) = roles(&mesh, &stats, g);
        turned += flipped;
        let soup = union::solid_of(&mesh, &stats.faces_of, &parts, all_outward)
            .map_err(|m| Error::mesh(source, format!("uniting the crossing shells: {m}")))?;
        soups.push(soup);
    }
    let members: Vec<bool> = {
        let mut m = vec![false; mesh.shells];
        for g in &groups {
            for &s in g {
                m[s as usize] = true;
            }
        }
        m
    };
    let mut rebuilt = rebuild(&mesh, &members, soups).map_err(|m| {
        Error::mesh(
            source,
            format!("the union of the crossing shells is not a closed mesh: {m}"),
        )
    })?;
    fix_shell_orientation(&mut rebuilt, warnings);
    let after = rebuilt.volume_and_centroid().0;
    let listed: Vec<String> = groups
        .iter()
        .map(|g| {
            let names: Vec<String> = g.iter().map(|&s| stats.name(s)).collect();
            let at = crossings
                .iter()
                .find(|c| c.a == g[0] || c.b == g[0])
                .map(|c| fmt_point(c.at))
                .unwrap_or_default();
            format!("{} (crossing e.g. at {at})", names.join(", "))
        })
        .collect();
    warnings.push(format!(
        "intersecting shells replaced by their union: {}{}; material volume {before:.3} mm3 \
         if read as nested shells, {after:.3} mm3 as the union (--no-union refuses such a mesh)",
        listed.join("; "),
        if turned > 0 {
            format!("; {turned} inside-out part(s) turned outward first")
        } else {
            String::new()
        }
    ));
    Ok(rebuilt)
}

/// Per shell: signed volume (mm3, about the mesh centre), bounding box, a probe point on it (the
/// centroid of its first face with area) and its faces.
struct ShellStats {
    volume: Vec<f64>,
    bbox: Vec<([f64; 3], [f64; 3])>,
    probe: Vec<Option<[f64; 3]>>,
    faces_of: Vec<Vec<u32>>,
}

impl ShellStats {
    /// Volumes of every shell; face lists, boxes and probe points too when there are several.
    fn of(mesh: &Mesh) -> ShellStats {
        let n = mesh.shells;
        let mut st = ShellStats {
            volume: vec![0.0; n],
            bbox: vec![([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]); n],
            probe: vec![None; n],
            faces_of: vec![Vec::new(); n],
        };
        let (lo, hi) = mesh.bounds();
        let o = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
        // One shell (the common, large case) needs only its volume: no face lists or probes.
        let many = n > 1;
        for f in 0..mesh.faces.len() {
            let s = mesh.shell_of_face[f] as usize;
            let t = mesh.triangle(f);
            st.volume[s] += det3(sub(t[0], o), sub(t[1], o), sub(t[2], o)) / 6.0;
            if !many {
                continue;
            }
            st.faces_of[s].push(f as u32);
            for p in t {
                for k in 0..3 {
                    st.bbox[s].0[k] = st.bbox[s].0[k].min(p[k]);
                    st.bbox[s].1[k] = st.bbox[s].1[k].max(p[k]);
                }
            }
            if st.probe[s].is_none() && cross(sub(t[1], t[0]), sub(t[2], t[0])) != [0.0; 3] {
                st.probe[s] = Some([0, 1, 2].map(|k| (t[0][k] + t[1][k] + t[2][k]) / 3.0));
            }
        }
        st
    }

    /// Whether shell `s`'s probe point lies inside shell `t` (non-zero winding).
    fn probe_inside(&self, mesh: &Mesh, s: usize, t: usize) -> bool {
        match self.probe[s] {
            Some(p) if t != s => self.point_inside(mesh, p, t),
            _ => false,
        }
    }

    /// Whether the point `p` (mm) lies inside shell `t` (non-zero winding).
    fn point_inside(&self, mesh: &Mesh, p: [f64; 3], t: usize) -> bool {
        let b = &self.bbox[t];
        if !(0..3).all(|k| b.0[k] <= p[k] && p[k] <= b.1[k]) {
            return false;
        }
        let tris = self.faces_of[t].iter().map(|&f| mesh.triangle(f as usize));
        vertical_winding(tris, p, true) != 0
    }

    /// Whether shell `s` lies mostly inside other shells: at least half of up to 64 of its
    /// corners, spread evenly over its faces, are inside another shell. (One probe point is not
    /// enough for a shell that crosses another: it may sit on either side.)
    fn mostly_inside_others(&self, mesh: &Mesh, s: usize) -> bool {
        let faces = &self.faces_of[s];
        let samples = faces.len().min(64);
        let inside = (0..samples)
            .filter(|i| {
                let f = faces[i * faces.len() / samples] as usize;
                let p = mesh.vertices[mesh.faces[f][0] as usize];
                (0..mesh.shells).any(|t| t != s && self.point_inside(mesh, p, t))
            })
            .count();
        2 * inside >= samples
    }

    /// How a message names shell `s`: its number (from 1, in face order), size and centre.
    fn name(&self, s: u32) -> String {
        let s = s as usize;
        let (lo, hi) = self.bbox[s];
        format!(
            "shell {} ({} triangles, centre {})",
            s + 1,
            self.faces_of[s].len(),
            fmt_point([0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k])))
        )
    }
}

/// Groups of shells connected by crossings (each sorted, groups by their first shell).
fn groups_of(n: usize, crossings: &[Crossing]) -> Vec<Vec<u32>> {
    let mut dsu = Dsu::new(n);
    for c in crossings {
        dsu.union(c.a, c.b);
    }
    let mut by_root: Vec<Vec<u32>> = vec![Vec::new(); n];
    for c in crossings {
        for s in [c.a, c.b] {
            let r = dsu.find(s) as usize;
            if !by_root[r].contains(&s) {
                by_root[r].push(s);
            }
        }
    }
    let mut groups: Vec<Vec<u32>> = by_root.into_iter().filter(|g| !g.is_empty()).collect();
    for g in &mut groups {
        g.sort_unstable();
    }
    groups.sort_unstable();
    groups
}

/// The parts of a group with their reversal (see the module doc), whether all of them then bound
/// positive volume, and how many inside-out solids were turned.
fn roles(mesh: &Mesh, st: &ShellStats, group: &[u32]) -> (Vec<Part>, bool, usize) {
    let n = mesh.shells;
    // Shells around the group that are not part of it: an odd count puts it in material.
    let around = (0..n)
        .filter(|t| !group.contains(&(*t as u32)))
        .filter(|&t| st.probe_inside(mesh, group[0] as usize, t))
        .count();
    let in_material = around % 2 == 1;
    let mut turned = 0;
    let parts: Vec<Part> = group
        .iter()
        .map(|&s| {
            let s_us = s as usize;
            let inward = st.volume[s_us] < 0.0;
            let void = inward && st.mostly_inside_others(mesh, s_us);
            if inward && !void {
                turned += 1;
            }
            Part {
                shell: s,
                reverse: (inward && !void) != in_material,
            }
        })
        .collect();
    let all_outward = parts
        .iter()
        .all(|p| (st.volume[p.shell as usize] > 0.0) != p.reverse);
    (parts, all_outward, turned)
}

/// The mesh with the shells marked in `members` replaced by the boolean results, vertices
/// renumbered in order of first use, edges matched again.
fn rebuild(
    mesh: &Mesh,
    members: &[bool],
    soups: Vec<union::Soup>,
) -> std::result::Result<Mesh, String> {
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    let mut index = vec![u32::MAX; mesh.vertices.len()];
    for (f, t) in mesh.faces.iter().enumerate() {
        if members[mesh.shell_of_face[f] as usize] {
            continue;
        }
        faces.push(t.map(|v| {
            let slot = &mut index[v as usize];
            if *slot == u32::MAX {
                *slot = vertices.len() as u32;
                vertices.push(mesh.vertices[v as usize]);
            }
            *slot
        }));
    }
    for (sv, sf) in soups {
        let off = vertices.len() as u32;
        vertices.extend(sv);
        faces.extend(sf.into_iter().map(|t| t.map(|v| v + off)));
    }
    if faces.is_empty() {
        return Err("nothing is left (the parts cancel out)".into());
    }
    let neighbors = match_edges(&vertices, &faces)?;
    Ok(Mesh::with_neighbors(vertices, faces, neighbors))
}

/// Flip shells whose orientation does not match their nesting depth: an outermost shell must enclose
/// positive volume, a shell inside it negative (a void), and so on.
fn fix_shell_orientation(mesh: &mut Mesh, warnings: &mut Vec<String>) {
    let n = mesh.shells;
    let st = ShellStats::of(mesh);
    let volume = &st.volume;
    let mut depth = vec![0u32; n];
    if n > 1 {
        for (s, d) in depth.iter_mut().enumerate() {
            *d = (0..n).filter(|&t| st.probe_inside(mesh, s, t)).count() as u32;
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
