//! STL readers: binary (f32 by format, parsed straight from the bytes in fixed-size batches) and
//! ASCII (f64, streamed line by line, tolerant of case, whitespace and several solids per file).

use std::io::{BufRead, Read};
use std::path::Path;

use super::sniff::{binary_size, header_count};
use super::{Dedup, Lines, RawMesh, Tris, key64, number, show, tokens};
use crate::{Error, Result};

/// Triangles parsed per read of the file.
const BATCH: usize = 4096;
/// Bytes of one binary STL triangle record: normal, three vertices (f32) and the attribute word.
const RECORD: usize = 50;
/// Most triangles (and vertices) reserved ahead from a header's count: more grow as they come,
/// so a header announcing many degenerate triangles reserves nothing it does not use.
const RESERVE: usize = 1 << 21;

/// Read a binary STL of `n` triangles (its size already checked) from `r`, positioned at the
/// file's start.
pub(super) fn read_binary(mut r: impl Read, path: &Path, n: u64) -> Result<RawMesh> {
    let mut header = [0u8; 84];
    r.read_exact(&mut header).map_err(|e| Error::io(path, e))?;
    if n == 0 {
        return Err(Error::mesh(path, "contains no triangles"));
    }
    triangles(r, path, n, Vec::new())
}

/// Read a binary STL whose size does not match its header from `r`, positioned at the file's
/// start (`len` bytes long): too short is truncated; extra bytes after the announced triangles are
/// ignored with a note.
pub(super) fn read_binary_mismatched(mut r: impl Read, path: &Path, len: u64) -> Result<RawMesh> {
    let err = |m: String| Err(Error::mesh(path, m));
    let mut header = [0u8; 84];
    if len < 84 {
        return err(format!(
            "truncated: a binary STL starts with an 84-byte header, this file has {len} bytes"
        ));
    }
    r.read_exact(&mut header).map_err(|e| Error::io(path, e))?;
    let n = header_count(&header).unwrap_or(0);
    let expect = binary_size(n);
    if expect > len {
        return err(format!(
            "truncated: the header announces {n} triangles ({expect} bytes) but the file has {len} \
             bytes; the download or export was cut short"
        ));
    }
    if n == 0 {
        return err(format!(
            "contains no triangles: its header announces 0, and the {} bytes after the header are \
             not read",
            len - 84
        ));
    }
    let note = format!(
        "binary STL: the {} bytes after the {n} triangles the header announces were ignored",
        len - expect
    );
    triangles(r, path, n, vec![note])
}

/// The `n` triangle records that follow the header in `r`, positions shared exactly and
/// degenerate triangles dropped (counted) before their corners are stored.
fn triangles(mut r: impl Read, path: &Path, n: u64, notes: Vec<String>) -> Result<RawMesh> {
    let err = |m: String| Error::mesh(path, m);
    if n > (u32::MAX / 3) as u64 {
        return Err(err(format!(
            "announces {n} triangles, more than buoyant can index ({})",
            u32::MAX / 3
        )));
    }
    let n = n as usize;
    // A closed mesh has about half as many vertices as triangles.
    let mut dedup = Dedup::<[u32; 3]>::with_capacity(n.min(RESERVE) / 2 + 16);
    let mut tris = Tris {
        faces: Vec::with_capacity(n.min(RESERVE)),
        ..Tris::default()
    };
    let mut buf = vec![0u8; RECORD * BATCH.min(n)];
    let mut done = 0;
    while done < n {
        let k = (n - done).min(BATCH);
        let chunk = &mut buf[..RECORD * k];
        r.read_exact(chunk).map_err(|e| {
            if e.kind() == std::io::ErrorKind::UnexpectedEof {
                err(format!(
                    "truncated: the file ended at triangle {done}+ of {n} (did it shrink while \
                     being read?)"
                ))
            } else {
                Error::io(path, e)
            }
        })?;
        for (j, rec) in chunk.chunks_exact(RECORD).enumerate() {
            let mut keys = [[0u32; 3]; 3];
            for (v, key) in keys.iter_mut().enumerate() {
                let o = 12 + 12 * v;
                let c = |i: usize| {
                    let b = &rec[o + 4 * i..o + 4 * i + 4];
                    u32::from_le_bytes([b[0], b[1], b[2], b[3]])
                };
                let bits = [c(0), c(1), c(2)];
                // All exponent bits set: infinity or NaN.
                if bits.iter().any(|&b| b & 0x7F80_0000 == 0x7F80_0000) {
                    return Err(err(format!(
                        "triangle {} has a non-finite coordinate (NaN or infinity); re-export the \
                         model",
                        done + j
                    )));
                }
                // +0.0 and -0.0 are the same point.
                *key = bits.map(|b| if b << 1 == 0 { 0 } else { b });
            }
            // A repeated corner is dropped here, before anything of it is stored.
            if keys[0] == keys[1] || keys[1] == keys[2] || keys[2] == keys[0] {
                tris.degenerate += 1;
                continue;
            }
            let mut face = [0u32; 3];
            for (corner, key) in face.iter_mut().zip(keys) {
                *corner = dedup.index(key, key.map(|b| f32::from_bits(b) as f64));
            }
            tris.faces.push(face);
        }
        done += k;
    }
    tris.read = n;
    Ok(tris.into_raw(dedup.positions, notes))
}

/// Where the ASCII STL reader is in the nesting of solid, facet and loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum At {
    /// Between solids (or before the first).
    Outside,
    /// Inside `solid`, between facets.
    Solid,
    /// After `facet`, before `outer loop`.
    Facet,
    /// Inside `outer loop`.
    Loop,
    /// After `endloop`, before `endfacet`.
    LoopDone,
}

/// Read an ASCII STL from `r` (the file's start), coordinates as f64.
pub(super) fn read_ascii(r: impl BufRead, path: &Path) -> Result<RawMesh> {
    let mut lines = Lines::new(r, "ASCII STL");
    let mut s = AsciiStl {
        dedup: Dedup::with_capacity(1024),
        tris: Tris::default(),
        corners: Vec::with_capacity(4),
        at: At::Outside,
        facet_line: 0,
        no_solid_line: false,
        polygons: 0,
    };
    let mut last = 0;
    while let Some((n, line)) = lines.next_line().map_err(|m| Error::mesh(path, m))? {
        last = n;
        s.line(n, line)
            .map_err(|m| Error::mesh(path, format!("line {n}: ASCII STL {m}")))?;
    }
    s.finish(path, last)
}

/// The ASCII STL reader's state.
struct AsciiStl {
    dedup: Dedup<[u64; 3]>,
    tris: Tris,
    /// The current loop's vertices (stored once a triangle of them is kept).
    corners: Vec<[f64; 3]>,
    at: At,
    /// Where the current facet started.
    facet_line: usize,
    /// A facet came before any `solid` line.
    no_solid_line: bool,
    /// Facets with more than three vertices (fanned into triangles).
    polygons: usize,
}

impl AsciiStl {
    /// Take one line; the error is the message after "line N: ASCII STL".
    fn line(&mut self, n: usize, line: &[u8]) -> Result<(), String> {
        let mut t = tokens(line);
        let Some(word) = t.next() else {
            return Ok(());
        };
        let is = |kw: &[u8]| word.eq_ignore_ascii_case(kw);
        let expected = match self.at {
            At::Outside if is(b"solid") => {
                self.at = At::Solid;
                return Ok(());
            }
            At::Outside if is(b"facet") => {
                self.no_solid_line = true;
                self.at = At::Facet;
                self.facet_line = n;
                return Ok(());
            }
            At::Outside => "'solid'",
            At::Solid if is(b"facet") => {
                self.at = At::Facet;
                self.facet_line = n;
                return Ok(());
            }
            At::Solid if is(b"endsolid") => {
                self.at = At::Outside;
                return Ok(());
            }
            At::Solid => "'facet' or 'endsolid'",
            At::Facet if is(b"outer") => {
                self.at = At::Loop;
                self.corners.clear();
                return Ok(());
            }
            At::Facet => "'outer loop'",
            At::Loop if is(b"vertex") => return self.vertex(t),
            At::Loop if is(b"endloop") => return self.end_loop(),
            At::Loop => "'vertex' or 'endloop'",
            At::LoopDone if is(b"endfacet") => {
                self.at = At::Solid;
                return Ok(());
            }
            At::LoopDone => "'endfacet'",
        };
        Err(format!("expected {expected}, found {}", show(word)))
    }

    /// A `vertex x y z` line's numbers (after the keyword).
    fn vertex<'a>(&mut self, mut t: impl Iterator<Item = &'a [u8]>) -> Result<(), String> {
        let mut p = [0.0; 3];
        for (k, c) in p.iter_mut().enumerate() {
            let tok = t
                .next()
                .ok_or_else(|| format!("'vertex' needs 3 numbers (x y z), found {k}"))?;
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
        if self.corners.len() >= 1 << 16 {
            return Err("facet has more than 65536 vertices".into());
        }
        if self.dedup.positions.len() >= u32::MAX as usize - 3 {
            return Err("more than 4294967292 distinct vertices".into());
        }
        self.corners.push(p);
        Ok(())
    }

    /// `endloop`: the loop's vertices become a triangle (or a fan of them).
    fn end_loop(&mut self) -> Result<(), String> {
        let c = &self.corners;
        if c.len() < 3 {
            return Err(format!("facet has {} vertices; a facet needs 3", c.len()));
        }
        if c.len() > 3 {
            self.polygons += 1;
        }
        self.tris.room(c.len() - 2, "a text mesh")?;
        for i in 1..c.len() - 1 {
            let p = [c[0], c[i], c[i + 1]];
            self.tris.push(self.dedup.triangle(p.map(key64), p));
        }
        self.at = At::LoopDone;
        Ok(())
    }

    /// The mesh read, after the last line (`last`).
    fn finish(self, path: &Path, last: usize) -> Result<RawMesh> {
        let err = |m: String| Err(Error::mesh(path, m));
        if matches!(self.at, At::Facet | At::Loop | At::LoopDone) {
            return err(format!(
                "truncated: the ASCII STL ends at line {last} inside the facet started on line {}",
                self.facet_line
            ));
        }
        if self.tris.read == 0 {
            return err("contains no triangles (an ASCII STL without facets)".into());
        }
        let mut notes = Vec::new();
        if self.no_solid_line {
            notes.push("ASCII STL: facets before any 'solid' line were read".into());
        }
        if self.at == At::Solid {
            notes.push(
                "ASCII STL: the file ends without 'endsolid'; it may have been cut short".into(),
            );
        }
        if self.polygons > 0 {
            notes.push(format!(
                "ASCII STL: {} facet(s) with more than 3 vertices were split into triangles",
                self.polygons
            ));
        }
        Ok(self.tris.into_raw(self.dedup.positions, notes))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn binary(tris: &[[[f32; 3]; 3]]) -> Vec<u8> {
        let mut b = vec![0u8; 80];
        b.extend((tris.len() as u32).to_le_bytes());
        for t in tris {
            b.extend([0u8; 12]);
            for c in t.iter().flatten() {
                b.extend(c.to_le_bytes());
            }
            b.extend([0u8; 2]);
        }
        b
    }

    #[test]
    fn binary_positions_are_shared_exactly_and_signed_zeros_are_one_point() {
        let t = [
            [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            [
                [-0.0, 0.0, -0.0],
                [0.0, 1.0, 0.0],
                [1.0, 1.0, f32::MIN_POSITIVE],
            ],
        ];
        let b = binary(&t);
        let m = read_binary(&b[..], Path::new("t.stl"), 2).unwrap();
        assert_eq!(m.faces, [[0, 1, 2], [0, 2, 3]]);
        assert_eq!(m.triangles_read, 2);
        assert_eq!(m.positions[0][0].to_bits(), 0, "stored as +0.0");
        assert_eq!(m.positions[3][2], f32::MIN_POSITIVE as f64);
    }

    #[test]
    fn ascii_reads_polygons_and_names_what_it_expected() {
        let quad = "solid q\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n\
                    vertex 1 1 0\nvertex 0 1 -0\nendloop\nendfacet\nendsolid q\n";
        let m = read_ascii(quad.as_bytes(), Path::new("q.stl")).unwrap();
        assert_eq!(m.faces, [[0, 1, 2], [0, 2, 3]]);
        assert!(
            m.notes[0].contains("1 facet(s) with more than 3 vertices"),
            "{:?}",
            m.notes
        );
        let bad = quad.replace("outer loop", "vertex 0 0 0");
        let e = read_ascii(bad.as_bytes(), Path::new("q.stl"))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("line 3: ASCII STL expected 'outer loop'"), "{e}");
    }
}
