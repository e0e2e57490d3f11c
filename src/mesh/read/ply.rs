//! A streaming PLY reader (the format of scanners): ASCII and binary, little- or big-endian.
//!
//! Reads `element vertex` (`x`, `y`, `z` of any numeric type, as f64; other properties are
//! skipped) and `element face` with a `list` property `vertex_indices` (or `vertex_index`) of any
//! integer types, polygons fanned into triangles. Other elements are skipped (byte by byte in a
//! binary file, line by line in an ASCII one) and named in a note. Hand-written rather than a
//! crate: the PLY crates collect every element in memory before the caller sees one, and none
//! bounds what a header may announce. Here the header is bounded ([`MAX_HEADER`] bytes), every
//! count is checked against the bytes that follow before anything is allocated, ASCII lines are
//! bounded as in the other text formats, and degenerate triangles are dropped as they come.

use std::io::{BufRead, Read};
use std::path::Path;

use super::{Dedup, Lines, RawMesh, Tris, fmt_bytes, integer, key64, number, show, tokens};
use crate::{Error, Result};

/// Longest header buoyant reads (bytes); a scanner's comments fit many times over.
const MAX_HEADER: u64 = 1 << 20;
/// Most vertices one face may have.
const MAX_FACE_VERTICES: usize = 1 << 16;

/// How the body after the header is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Ascii,
    Binary { big_endian: bool },
}

/// A PLY scalar type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    /// The type a header names (both the old and the sized spellings).
    fn parse(name: &[u8]) -> Option<Scalar> {
        Some(match name {
            b"char" | b"int8" => Scalar::I8,
            b"uchar" | b"uint8" => Scalar::U8,
            b"short" | b"int16" => Scalar::I16,
            b"ushort" | b"uint16" => Scalar::U16,
            b"int" | b"int32" => Scalar::I32,
            b"uint" | b"uint32" => Scalar::U32,
            b"float" | b"float32" => Scalar::F32,
            b"double" | b"float64" => Scalar::F64,
            _ => return None,
        })
    }

    /// Bytes of one value in a binary body.
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    /// The type's name as a header writes it.
    fn name(self) -> &'static str {
        match self {
            Scalar::I8 => "char",
            Scalar::U8 => "uchar",
            Scalar::I16 => "short",
            Scalar::U16 => "ushort",
            Scalar::I32 => "int",
            Scalar::U32 => "uint",
            Scalar::F32 => "float",
            Scalar::F64 => "double",
        }
    }

    fn is_integer(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }

    /// The value of the first [`Scalar::size`] bytes of `b` (exact in f64 for every type).
    fn decode(self, b: &[u8], big_endian: bool) -> f64 {
        let mut a = [0u8; 8];
        let n = self.size();
        a[..n].copy_from_slice(&b[..n]);
        if big_endian {
            a[..n].reverse();
        }
        let [b0, b1, b2, b3, ..] = a;
        match self {
            Scalar::I8 => b0 as i8 as f64,
            Scalar::U8 => b0 as f64,
            Scalar::I16 => i16::from_le_bytes([b0, b1]) as f64,
            Scalar::U16 => u16::from_le_bytes([b0, b1]) as f64,
            Scalar::I32 => i32::from_le_bytes([b0, b1, b2, b3]) as f64,
            Scalar::U32 => u32::from_le_bytes([b0, b1, b2, b3]) as f64,
            Scalar::F32 => f32::from_le_bytes([b0, b1, b2, b3]) as f64,
            Scalar::F64 => f64::from_le_bytes(a),
        }
    }
}

/// A property of an element.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Prop {
    Scalar(Scalar),
    /// A list: its length's type, then its items' type.
    List(Scalar, Scalar),
}

/// An element the header declares.
#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: u64,
    props: Vec<(String, Prop)>,
}

impl Element {
    /// The index of the property named one of `names`.
    fn prop(&self, names: &[&str]) -> Option<usize> {
        self.props.iter().position(|(n, _)| names.contains(&&n[..]))
    }

    /// The fewest bytes one element can take in the body.
    fn min_bytes(&self, format: Format) -> u64 {
        let per = |p: &Prop| match (format, p) {
            // A value and a separator.
            (Format::Ascii, _) => 2,
            (_, Prop::Scalar(t) | Prop::List(t, _)) => t.size() as u64,
        };
        self.props.iter().map(|(_, p)| per(p)).sum::<u64>().max(1)
    }
}

/// What the header says.
#[derive(Debug)]
struct Header {
    format: Format,
    elements: Vec<Element>,
    /// Bytes and lines of the header, `end_header` included.
    bytes: u64,
    lines: usize,
}

/// Read a PLY file of `len` bytes from `r` (its start).
pub(super) fn read_ply(mut r: impl BufRead, path: &Path, len: u64) -> Result<RawMesh> {
    let err = |m: String| Error::mesh(path, m);
    let h = header(&mut r).map_err(|m| err(with_fix(format!("PLY header {m}"))))?;
    let plan = Plan::new(&h, len).map_err(|m| err(with_fix(m)))?;
    let mut ply = Ply {
        dedup: Dedup::with_capacity(1024),
        remap: Vec::new(),
        tris: Tris::default(),
        corners: Vec::new(),
        polygons: 0,
    };
    let mut notes = Vec::new();
    match h.format {
        Format::Ascii => ascii_body(r, &h, &plan, &mut ply, &mut notes),
        Format::Binary { big_endian } => {
            binary_body(r, &h, &plan, &mut ply, &mut notes, big_endian)
        }
    }
    .map_err(|m| err(with_fix(m)))?;
    if !plan.skipped.is_empty() {
        notes.push(format!(
            "PLY: element(s) {} skipped",
            plan.skipped.join(", ")
        ));
    }
    if ply.polygons > 0 {
        notes.push(format!(
            "PLY: {} face(s) with more than 3 vertices were split into triangles",
            ply.polygons
        ));
    }
    if ply.tris.read == 0 {
        return Err(err("contains no faces (its face element is empty)".into()));
    }
    Ok(ply.tris.into_raw(ply.dedup.positions, notes))
}

/// A message about a broken file, with the fix when it names none.
fn with_fix(m: String) -> String {
    if m.contains("export") {
        return m;
    }
    format!("{m}; export (or download) it again")
}

/// The header, read up to and including its `end_header` line; the error is the message after
/// "PLY header".
fn header(r: &mut impl BufRead) -> std::result::Result<Header, String> {
    let mut h = Header {
        format: Format::Ascii,
        elements: Vec::new(),
        bytes: 0,
        lines: 0,
    };
    let mut format = None;
    let mut line = Vec::new();
    loop {
        line.clear();
        let got = r
            .take(MAX_HEADER - h.bytes)
            .read_until(b'\n', &mut line)
            .map_err(|e| format!("read error: {e}"))?;
        h.bytes += got as u64;
        h.lines += 1;
        let n = h.lines;
        if got == 0 || !line.ends_with(b"\n") {
            return Err(if h.bytes >= MAX_HEADER {
                format!(
                    "is longer than {} without 'end_header'",
                    fmt_bytes(MAX_HEADER)
                )
            } else {
                format!("ends at line {n} without 'end_header': the file is truncated")
            });
        }
        let text = line.trim_ascii_end();
        if let Some(c) = text.iter().position(|&b| super::sniff::is_binary_byte(b)) {
            return Err(format!(
                "line {n}, column {}: binary byte in the header",
                c + 1
            ));
        }
        let mut t = tokens(text);
        let word = t.next().unwrap_or_default();
        if n == 1 {
            if text != b"ply" {
                return Err("line 1 must be 'ply'".into());
            }
            continue;
        }
        match word {
            b"end_header" => break,
            b"comment" | b"obj_info" | b"" => {}
            b"format" => format = Some(format_line(t).map_err(|m| format!("line {n}: {m}"))?),
            b"element" => {
                let (name, count) = (t.next(), t.next().and_then(integer));
                let (Some(name), Some(count @ 0..)) = (name, count) else {
                    return Err(format!("line {n}: expected 'element NAME COUNT'"));
                };
                h.elements.push(Element {
                    name: String::from_utf8_lossy(name).into_owned(),
                    count: count as u64,
                    props: Vec::new(),
                });
            }
            b"property" => {
                let prop = property_line(t).map_err(|m| format!("line {n}: {m}"))?;
                let Some(el) = h.elements.last_mut() else {
                    return Err(format!("line {n}: a property before any element"));
                };
                el.props.push(prop);
            }
            _ => return Err(format!("line {n}: unknown keyword {}", show(word))),
        }
    }
    h.format = format.ok_or("has no 'format' line")?;
    Ok(h)
}

/// The format after `format`.
fn format_line<'a>(mut t: impl Iterator<Item = &'a [u8]>) -> std::result::Result<Format, String> {
    match t.next().unwrap_or_default() {
        b"ascii" => Ok(Format::Ascii),
        b"binary_little_endian" => Ok(Format::Binary { big_endian: false }),
        b"binary_big_endian" => Ok(Format::Binary { big_endian: true }),
        other => Err(format!(
            "unknown format {}: expected ascii, binary_little_endian or binary_big_endian",
            show(other)
        )),
    }
}

/// A property's name and type after `property`.
fn property_line<'a>(
    mut t: impl Iterator<Item = &'a [u8]>,
) -> std::result::Result<(String, Prop), String> {
    let ty = |tok: Option<&[u8]>| {
        let tok = tok.unwrap_or_default();
        Scalar::parse(tok).ok_or_else(|| format!("unknown property type {}", show(tok)))
    };
    let first = t.next();
    let prop = if first == Some(b"list") {
        Prop::List(ty(t.next())?, ty(t.next())?)
    } else {
        Prop::Scalar(ty(first)?)
    };
    let name = t.next().ok_or("a property needs a name")?;
    Ok((String::from_utf8_lossy(name).into_owned(), prop))
}

/// What to do with each element: which is the vertex and which the face element, and where
/// their properties are.
struct Plan {
    vertex: usize,
    /// The positions of `x`, `y`, `z` among the vertex properties.
    xyz: [usize; 3],
    face: usize,
    /// The position of the vertex index list among the face properties.
    indices: usize,
    /// The elements skipped, as "'name' (count)".
    skipped: Vec<String>,
}

impl Plan {
    /// The plan for header `h` of a file of `len` bytes; refuses a header announcing more than
    /// the file can hold.
    fn new(h: &Header, len: u64) -> std::result::Result<Plan, String> {
        let find = |name: &str| h.elements.iter().position(|e| e.name == name);
        let vertex = find("vertex").ok_or("has no 'element vertex' in its header")?;
        let v = &h.elements[vertex];
        let mut xyz = [0; 3];
        for (k, axis) in ["x", "y", "z"].into_iter().enumerate() {
            xyz[k] = match v.prop(&[axis]) {
                Some(i) if matches!(v.props[i].1, Prop::Scalar(_)) => i,
                _ => {
                    return Err(format!(
                        "the vertex element has no number property '{axis}'"
                    ));
                }
            };
        }
        let Some(face) = find("face") else {
            return Err(format!(
                "has {} vertices but no faces (a point cloud): reconstruct a surface first (e.g. \
                 MeshLab's Screened Poisson) and export that mesh",
                v.count
            ));
        };
        let f = &h.elements[face];
        let indices = match f.prop(&["vertex_indices", "vertex_index"]) {
            Some(i) if matches!(f.props[i].1, Prop::List(_, t) if t.is_integer()) => i,
            _ => {
                return Err(
                    "the face element has no integer list 'vertex_indices' (or 'vertex_index')"
                        .into(),
                );
            }
        };
        if face < vertex {
            return Err(
                "the face element comes before the vertex element; buoyant reads PLY files \
                 with the vertices first: re-export the mesh"
                    .into(),
            );
        }
        let body = len.saturating_sub(h.bytes);
        let mut need: u128 = 0;
        for e in &h.elements {
            need += e.count as u128 * e.min_bytes(h.format) as u128;
            if need > body as u128 {
                return Err(format!(
                    "truncated or a false header: it announces {} {} element(s), which take at \
                     least {need} bytes with the elements before them, but only {body} bytes \
                     follow the header (the file has {len})",
                    e.count, e.name
                ));
            }
        }
        if v.count > u32::MAX as u64 {
            return Err(format!(
                "announces {} vertices, more than buoyant can index",
                v.count
            ));
        }
        let skipped = (h.elements.iter().enumerate())
            .filter(|&(i, _)| i != vertex && i != face)
            .map(|(_, e)| format!("'{}' ({})", e.name, e.count))
            .collect();
        Ok(Plan {
            vertex,
            xyz,
            face,
            indices,
            skipped,
        })
    }
}

/// Where values come from: an ASCII line's tokens or a binary body's bytes.
trait Values {
    /// The next value, of type `t`; the error says what is wrong.
    fn next(&mut self, t: Scalar) -> std::result::Result<f64, String>;
}

/// The values of one ASCII line.
struct Tokens<I>(I);

impl<'a, I: Iterator<Item = &'a [u8]>> Values for Tokens<I> {
    fn next(&mut self, t: Scalar) -> std::result::Result<f64, String> {
        let tok = self
            .0
            .next()
            .ok_or("fewer values than the header declares")?;
        let v = if t.is_integer() {
            integer(tok).map(|i| i as f64)
        } else {
            number(tok)
        };
        v.ok_or_else(|| format!("{} is not a {} value", show(tok), t.name()))
    }
}

/// The values of a binary body.
struct Binary<R> {
    r: R,
    big_endian: bool,
    /// Offset in the file of the next value (bytes), for messages.
    offset: u64,
}

impl<R: Read> Values for Binary<R> {
    fn next(&mut self, t: Scalar) -> std::result::Result<f64, String> {
        let mut b = [0u8; 8];
        self.r.read_exact(&mut b[..t.size()]).map_err(|e| {
            if e.kind() == std::io::ErrorKind::UnexpectedEof {
                "the file ends here (truncated)".to_string()
            } else {
                format!("read error: {e}")
            }
        })?;
        self.offset += t.size() as u64;
        Ok(t.decode(&b, self.big_endian))
    }
}

/// The PLY reader's state.
struct Ply {
    dedup: Dedup<[u64; 3]>,
    /// Each PLY vertex's index into the shared positions.
    remap: Vec<u32>,
    tris: Tris,
    /// The current face's vertices.
    corners: Vec<u32>,
    /// Faces with more than three vertices (fanned into triangles).
    polygons: usize,
}

impl Ply {
    /// Read one element of `el` (the header's element number `which`) from `src` as `plan`
    /// says; the error says what is wrong with it.
    fn element(
        &mut self,
        src: &mut impl Values,
        plan: &Plan,
        which: usize,
        el: &Element,
    ) -> std::result::Result<(), String> {
        let mut p = [0.0; 3];
        self.corners.clear();
        for (k, (_, prop)) in el.props.iter().enumerate() {
            match *prop {
                Prop::Scalar(t) => {
                    let v = src.next(t)?;
                    if which == plan.vertex
                        && let Some(axis) = plan.xyz.iter().position(|&a| a == k)
                    {
                        if !v.is_finite() {
                            return Err("a coordinate is not finite (NaN or infinity); re-export \
                                        the model"
                                .into());
                        }
                        p[axis] = v + 0.0;
                    }
                }
                Prop::List(count, item) => {
                    let n = src.next(count)?;
                    if !(0.0..=MAX_FACE_VERTICES as f64).contains(&n) {
                        return Err(format!("a list of {n} values"));
                    }
                    let face = which == plan.face && k == plan.indices;
                    for _ in 0..n as usize {
                        let v = src.next(item)?;
                        if face {
                            self.corners.push(self.index(v)?);
                        }
                    }
                }
            }
        }
        if which == plan.vertex {
            self.remap.push(self.dedup.index(key64(p), p));
        } else if which == plan.face {
            self.fan()?;
        }
        Ok(())
    }

    /// The shared position of vertex number `v`.
    fn index(&self, v: f64) -> std::result::Result<u32, String> {
        if v < 0.0 || v >= self.remap.len() as f64 {
            return Err(format!(
                "vertex index {v} is out of range: the file has {} vertices",
                self.remap.len()
            ));
        }
        Ok(self.remap[v as usize])
    }

    /// The current face's triangles, fanned from its first vertex.
    fn fan(&mut self) -> std::result::Result<(), String> {
        let c = &self.corners;
        if c.len() < 3 {
            return Err(format!(
                "a face has {} vertex(es); a face needs at least 3",
                c.len()
            ));
        }
        if c.len() > 3 {
            self.polygons += 1;
        }
        self.tris.room(c.len() - 2, "a PLY file")?;
        for k in 1..c.len() - 1 {
            self.tris.push(Some([c[0], c[k], c[k + 1]]));
        }
        Ok(())
    }
}

/// Read an ASCII body (one element per line, blank lines skipped).
fn ascii_body(
    r: impl BufRead,
    h: &Header,
    plan: &Plan,
    ply: &mut Ply,
    notes: &mut Vec<String>,
) -> std::result::Result<(), String> {
    let mut lines = Lines::new(r, "ASCII PLY");
    let (mut which, mut i) = (0, 0);
    while let Some(el) = h.elements.get(which) {
        if i == el.count {
            (which, i) = (which + 1, 0);
            continue;
        }
        let Some((n, line)) = lines.next_line().map_err(|m| format!("body {m}"))? else {
            return Err(format!(
                "truncated: the file ends before {} {i} of {}",
                el.name, el.count
            ));
        };
        if line.trim_ascii().is_empty() {
            continue;
        }
        let mut t = Tokens(tokens(line));
        ply.element(&mut t, plan, which, el)
            .and_then(|()| match t.0.next() {
                Some(_) => Err("more values than the header declares".into()),
                None => Ok(()),
            })
            .map_err(|m| format!("line {}: {} {i}: {m}", n + h.lines, el.name))?;
        i += 1;
    }
    let mut extra = 0;
    while let Some((_, l)) = lines.next_line().map_err(|m| format!("body {m}"))? {
        extra += usize::from(!l.trim_ascii().is_empty());
    }
    if extra > 0 {
        notes.push(format!(
            "PLY: {extra} line(s) after the last element ignored"
        ));
    }
    Ok(())
}

/// Read a binary body.
fn binary_body(
    r: impl BufRead,
    h: &Header,
    plan: &Plan,
    ply: &mut Ply,
    notes: &mut Vec<String>,
    big_endian: bool,
) -> std::result::Result<(), String> {
    let mut src = Binary {
        r,
        big_endian,
        offset: h.bytes,
    };
    for (which, el) in h.elements.iter().enumerate() {
        for i in 0..el.count {
            ply.element(&mut src, plan, which, el).map_err(|m| {
                let (name, n, at) = (&el.name, el.count, src.offset);
                format!("{name} {i} of {n} (binary, byte {at}): {m}")
            })?;
        }
    }
    let extra = std::io::copy(&mut src.r, &mut std::io::sink()).map_err(|e| e.to_string())?;
    if extra > 0 {
        notes.push(format!(
            "PLY: the {extra} bytes after the last element were ignored"
        ));
    }
    Ok(())
}
