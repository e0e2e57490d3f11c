//! A streaming Wavefront OBJ reader: vertices as f64, faces fanned into triangles.
//!
//! Reads `v x y z [w]` (further numbers, such as vertex colours, are ignored) and `f` with `v`,
//! `v/vt`, `v//vn` or `v/vt/vn` references, absolute (1-based, forward references allowed) or
//! relative (negative). Vertex indices are global across objects and groups, as OBJ says. `l` and
//! `p` elements are ignored with a note each; texture, normal, grouping and material statements
//! silently; anything else with one note. A line ending in `\` continues on the next. Every error
//! names the 1-based line.

use std::io::BufRead;
use std::path::Path;

use super::{Dedup, Lines, MAX_LINE, RawMesh, Tris, integer, key64, number, show, tokens};
use crate::{Error, Result};

/// Read an OBJ file from `r` (its start).
pub(super) fn read_obj(r: impl BufRead, path: &Path) -> Result<RawMesh> {
    let mut lines = Lines::new(r, "OBJ");
    let mut obj = Obj {
        dedup: Dedup::with_capacity(1024),
        remap: Vec::new(),
        tris: Tris::default(),
        corners: Vec::new(),
        highest: None,
        lines: 0,
        points: 0,
        other: 0,
        first_other: None,
    };
    // A statement continued over several lines (`\` at the end), and the line it started on.
    let mut joined: Vec<u8> = Vec::new();
    let mut start = 0;
    while let Some((n, line)) = lines.next_line().map_err(|m| Error::mesh(path, m))? {
        if joined.is_empty() {
            start = n;
        }
        let statement = if let Some(head) = line.strip_suffix(b"\\") {
            if joined.len() + line.len() > MAX_LINE {
                return Err(Error::mesh(
                    path,
                    format!(
                        "line {start}: a statement continued over lines is longer than {} KiB",
                        MAX_LINE >> 10
                    ),
                ));
            }
            joined.extend_from_slice(head);
            joined.push(b' ');
            continue;
        } else if joined.is_empty() {
            line
        } else {
            joined.extend_from_slice(line);
            &joined[..]
        };
        obj.statement(start, statement)
            .map_err(|m| Error::mesh(path, format!("line {start}: {m}")))?;
        joined.clear();
    }
    if !joined.is_empty() {
        let s = std::mem::take(&mut joined);
        obj.statement(start, &s)
            .map_err(|m| Error::mesh(path, format!("line {start}: {m}")))?;
    }
    obj.finish(path)
}

/// The OBJ reader's state.
struct Obj {
    dedup: Dedup<[u64; 3]>,
    /// Each OBJ vertex's index into the shared positions.
    remap: Vec<u32>,
    /// Triangles as 0-based OBJ vertex numbers (resolved once all vertices are known); those
    /// already known to repeat a point are only counted.
    tris: Tris,
    /// The current face's vertices.
    corners: Vec<u32>,
    /// The highest absolute (0-based) vertex number used, and the first line using it.
    highest: Option<(u32, usize)>,
    /// `l` and `p` elements seen.
    lines: usize,
    points: usize,
    /// Other statements seen, and the first one with its line.
    other: usize,
    first_other: Option<(String, usize)>,
}

impl Obj {
    /// Take the statement on line `n`; the error is the message after "line N: ".
    fn statement(&mut self, n: usize, line: &[u8]) -> Result<(), String> {
        let mut t = tokens(line);
        let Some(word) = t.next() else {
            return Ok(());
        };
        match word {
            _ if word.starts_with(b"#") => {}
            b"v" => self.vertex(t)?,
            b"f" => self.face(n, t)?,
            b"l" => self.lines += 1,
            b"p" => self.points += 1,
            b"vt" | b"vn" | b"vp" | b"o" | b"g" | b"s" | b"usemtl" | b"mtllib" => {}
            _ => {
                self.other += 1;
                self.first_other.get_or_insert_with(|| (show(word), n));
            }
        }
        Ok(())
    }

    /// A `v` statement's numbers (after the keyword).
    fn vertex<'a>(&mut self, t: impl Iterator<Item = &'a [u8]>) -> Result<(), String> {
        let mut p = [0.0; 3];
        let mut t = t.take_while(|w| !w.starts_with(b"#"));
        for (k, c) in p.iter_mut().enumerate() {
            let tok = t
                .next()
                .ok_or_else(|| format!("vertex has {k} coordinate(s); 'v' needs x y z"))?;
            let x = number(tok)
                .ok_or_else(|| format!("vertex coordinate {} is not a number", show(tok)))?;
            if !x.is_finite() {
                return Err(format!(
                    "vertex coordinate {} is not finite (NaN or infinity); re-export the model",
                    show(tok)
                ));
            }
            *c = x + 0.0;
        }
        if self.remap.len() >= u32::MAX as usize {
            return Err("more than 4294967295 vertices".into());
        }
        self.remap.push(self.dedup.index(key64(p), p));
        Ok(())
    }

    /// An `f` statement's vertex references (after the keyword), fanned into triangles.
    fn face<'a>(&mut self, n: usize, t: impl Iterator<Item = &'a [u8]>) -> Result<(), String> {
        self.corners.clear();
        for tok in t.take_while(|w| !w.starts_with(b"#")) {
            let v = tok.split(|&b| b == b'/').next().unwrap_or_default();
            let i = integer(v).ok_or_else(|| {
                format!(
                    "face vertex {} is not a vertex number (faces are 'f v1 v2 v3 ...', each \
                         v, v/vt, v//vn or v/vt/vn)",
                    show(tok)
                )
            })?;
            let defined = self.remap.len() as i64;
            let index = match i {
                0 => {
                    return Err(
                        "face vertex 0: OBJ vertex numbers start at 1 (or -1 for the last one)"
                            .into(),
                    );
                }
                i if i > u32::MAX as i64 => {
                    return Err(format!("face vertex {i} is out of range"));
                }
                i if i > 0 => {
                    let index = (i - 1) as u32;
                    if self.highest.is_none_or(|(h, _)| index > h) {
                        self.highest = Some((index, n));
                    }
                    index
                }
                i if defined + i < 0 => {
                    return Err(format!(
                        "face vertex {i} counts back past the first vertex ({defined} defined so \
                         far)"
                    ));
                }
                i => (defined + i) as u32,
            };
            self.corners.push(index);
        }
        let c = &self.corners;
        if c.len() < 3 {
            return Err(format!(
                "face has {} vertex(es); a face needs at least 3",
                c.len()
            ));
        }
        self.tris.room(c.len() - 2, "a text mesh")?;
        for k in 1..c.len() - 1 {
            let t = [c[0], c[k], c[k + 1]];
            // Vertices defined already tell now whether two corners are one point; forward
            // references wait for the end.
            let known = t.iter().all(|&i| (i as usize) < self.remap.len());
            let m = known.then(|| t.map(|i| self.remap[i as usize]));
            let repeated = m.is_some_and(|m| m[0] == m[1] || m[1] == m[2] || m[2] == m[0]);
            self.tris.push((!repeated).then_some(t));
        }
        Ok(())
    }

    /// The mesh read, once every line is in.
    fn finish(mut self, path: &Path) -> Result<RawMesh> {
        let err = |m: String| Err(Error::mesh(path, m));
        let defined = self.remap.len();
        if let Some((h, n)) = self.highest
            && h as usize >= defined
        {
            return err(format!(
                "line {n}: face vertex {} is out of range: the file defines {defined} vertices",
                h as u64 + 1
            ));
        }
        for f in &mut self.tris.faces {
            *f = f.map(|i| self.remap[i as usize]);
        }
        let before = self.tris.faces.len();
        self.tris
            .faces
            .retain(|f| f[0] != f[1] && f[1] != f[2] && f[2] != f[0]);
        self.tris.degenerate += before - self.tris.faces.len();
        let mut notes = Vec::new();
        if self.lines > 0 {
            notes.push(format!(
                "OBJ: {} line element(s) (l) ignored: only faces make a solid",
                self.lines
            ));
        }
        if self.points > 0 {
            notes.push(format!(
                "OBJ: {} point element(s) (p) ignored: only faces make a solid",
                self.points
            ));
        }
        if let Some((word, n)) = &self.first_other {
            notes.push(format!(
                "OBJ: {} statement(s) buoyant does not read were ignored (the first, {word}, on \
                 line {n}); only 'v' and 'f' make the solid",
                self.other
            ));
        }
        if self.tris.read == 0 {
            let why = if notes.is_empty() {
                String::new()
            } else {
                format!(" ({})", notes.join("; "))
            };
            return err(format!("contains no faces{why}"));
        }
        Ok(self.tris.into_raw(self.dedup.positions, notes))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obj(text: &str) -> std::result::Result<RawMesh, String> {
        read_obj(text.as_bytes(), Path::new("t.obj")).map_err(|e| e.to_string())
    }

    #[test]
    fn identical_vertices_are_shared_and_indices_stay_global() {
        let m = obj("o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\no b\nv -0 0 0\nv 1 1 0\nf 4 -1 3\n")
            .unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.faces, [[0, 1, 2], [0, 3, 2]]);
    }

    #[test]
    fn repeated_points_are_dropped_and_counted_with_forward_references_too() {
        // Face 1 repeats a point through two vertex numbers; face 2 refers ahead to vertex 5.
        let m = obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 0\nf 1 2 4\nf 1 2 3\nf 2 3 5\nv 1 0 0\n")
            .unwrap();
        assert_eq!(m.faces, [[0, 1, 2]]);
        assert_eq!((m.triangles_read, m.degenerate_dropped), (3, 2));
    }

    #[test]
    fn polygons_fan_from_their_first_vertex() {
        let m = obj("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv -1 1 0\nf 1 2 3 4 5\n").unwrap();
        assert_eq!(m.faces, [[0, 1, 2], [0, 2, 3], [0, 3, 4]]);
        assert_eq!(m.triangles_read, 3);
    }

    #[test]
    fn a_continued_statement_keeps_its_first_line_number() {
        let e = obj("v 0 0 0\nv 1 \\\n 0 \\\n x\n").err().unwrap();
        assert!(e.contains("line 2: vertex coordinate 'x'"), "{e}");
    }
}
