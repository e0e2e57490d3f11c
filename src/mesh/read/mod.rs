//! Reading mesh files into raw vertex and face lists: STL (binary and ASCII), OBJ, PLY (ASCII and
//! binary) and 3MF, with our own streaming readers. Welding and validation happen in
//! [`crate::mesh::Mesh::build`].
//!
//! Hostile and messy files are refused early and cheaply, each with a message naming the file and
//! the fix: anything but a regular file (checked before opening, so a FIFO never blocks), files
//! over the size limit, headers that announce more than the file holds (checked before
//! allocating), ZIP parts that unpack past the limit, the wrong extension for the content (see
//! [`sniff`]), compressed, image and UTF-16/32 files, binary data in a text file and over-long
//! lines. Text formats are read line by line (at most [`MAX_LINE`] bytes each) and coordinates
//! parsed as f64; an echoed token is cut short. Triangles with a repeated corner are dropped as
//! they are read (and counted), so memory follows the usable triangles, not the file.

mod lines;
mod obj;
mod ply;
mod share;
mod sniff;
mod stl;
mod threemf;

use std::fs::{File, Metadata};
use std::io::{BufReader, Read};
use std::path::Path;

use crate::{Error, Result};
use lines::Lines;
use share::{Dedup, key64};
use sniff::Content;

/// What a reader gives: positions (identical ones shared), triangles without a repeated corner,
/// and notes.
pub(super) struct RawMesh {
    /// Vertex positions: file units, or millimetres when [`RawMesh::declared_unit`] is set.
    pub positions: Vec<[f64; 3]>,
    /// Triangles as indices into `positions`, in file order; no triangle repeats a vertex.
    pub faces: Vec<[u32; 3]>,
    /// Triangles in the file (polygons count as the triangles they were fanned into; a 3MF
    /// object placed twice counts twice), degenerate ones included.
    pub triangles_read: usize,
    /// Triangles read but dropped because two corners are the same point (after the exact
    /// sharing of positions): in `triangles_read`, not in `faces`, and told in `notes`. The
    /// loader adds them to [`crate::mesh::Repairs::degenerate_dropped`].
    pub degenerate_dropped: usize,
    /// The unit the file itself declares (3MF). When set, `positions` are already converted to
    /// millimetres, so `--units` must not scale them again.
    pub declared_unit: Option<DeclaredUnit>,
    /// What the reader skipped or noticed, for the user.
    pub notes: Vec<String>,
}

/// A length unit a file declares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct DeclaredUnit {
    /// Its name as the file spells it ("inch").
    pub name: &'static str,
    /// Millimetres per unit.
    pub mm: f64,
}

/// Longest line a text mesh file may have (bytes).
const MAX_LINE: usize = 64 << 10;
/// How much of the file's start is looked at to tell formats apart (bytes).
const HEAD: usize = 1024;

/// The formats the extension names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ext {
    Stl,
    Obj,
    Ply,
    ThreeMf,
}

impl Ext {
    /// The format's name in messages.
    fn name(self) -> &'static str {
        match self {
            Ext::Stl => "STL",
            Ext::Obj => "OBJ",
            Ext::Ply => "PLY",
            Ext::ThreeMf => "3MF",
        }
    }
}

/// Most triangles a file may give (after dropping degenerate ones): as many as a binary STL at
/// the default size limit holds. A text face line fans into one triangle per two bytes, and a
/// 3MF places its objects any number of times, so the file size alone does not bound the memory.
pub(super) const MAX_TEXT_TRIANGLES: usize = (crate::mesh::DEFAULT_MAX_FILE_BYTES / 50) as usize;

/// The message for a file over [`MAX_TEXT_TRIANGLES`] (`what`: "a text mesh", "a 3MF file").
pub(super) fn too_many_triangles(what: &str) -> String {
    format!(
        "more than {MAX_TEXT_TRIANGLES} triangles, the most buoyant reads from {what}: decimate \
         the mesh (e.g. Blender's Decimate modifier){}",
        if what == "a text mesh" {
            " or export it as binary STL"
        } else {
            ""
        }
    )
}

/// Read a mesh file (STL binary/ASCII, OBJ, PLY or 3MF, by extension, checked against the
/// content), refusing anything but a regular file and files over `max_bytes`.
pub(super) fn read(path: &Path, max_bytes: u64) -> Result<RawMesh> {
    let ext = extension(path)?;
    // Follows symlinks, and never opens: a FIFO would block the open itself.
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    check_file(path, &meta, max_bytes)?;
    let mut file = File::open(path).map_err(|e| Error::io(path, e))?;
    // What was opened is what counts (the path may have been swapped since).
    let meta = file.metadata().map_err(|e| Error::io(path, e))?;
    let len = check_file(path, &meta, max_bytes)?;
    let mut head = Vec::with_capacity(HEAD);
    (&mut file)
        .take(HEAD as u64)
        .read_to_end(&mut head)
        .map_err(|e| Error::io(path, e))?;
    let content = sniff::sniff(&head, len);
    let err = |m: String| Err(Error::mesh(path, m));
    if content == Content::Zip {
        // Only the archive's directory tells a 3MF from another ZIP.
        return match ext {
            Ext::ThreeMf => threemf::read(file, len, path, max_bytes).and_then(|r| finish(path, r)),
            _ => err(threemf::zip_story(file, len, ext)),
        };
    }
    if let Some(m) = sniff::refusal(ext, &content, &head, len) {
        return err(m);
    }
    let rest = std::io::Cursor::new(head.clone()).chain(file.take(len - head.len() as u64));
    let text = || BufReader::with_capacity(1 << 16, rest);
    let raw = match (ext, content) {
        (Ext::Stl, Content::BinaryStl { triangles }) => stl::read_binary(text(), path, triangles),
        (Ext::Stl, Content::AsciiStl) => stl::read_ascii(text(), path),
        (Ext::Stl, _) => stl::read_binary_mismatched(text(), path, len),
        (Ext::Obj, _) => obj::read_obj(text(), path),
        (Ext::Ply, _) => ply::read_ply(text(), path, len),
        (Ext::ThreeMf, c) => unreachable!("refused above: {c:?}"),
    }?;
    finish(path, raw)
}

/// The mesh a reader gave, refused when every triangle was degenerate, with a note on those
/// dropped.
fn finish(path: &Path, mut raw: RawMesh) -> Result<RawMesh> {
    let n = raw.degenerate_dropped;
    if raw.faces.is_empty() {
        return Err(Error::mesh(
            path,
            format!(
                "contains no usable triangles: all {n} triangle(s) read have two corners at the \
                 same point (degenerate); re-export the model"
            ),
        ));
    }
    if n > 0 {
        // The same words Mesh::build uses for the ones it finds.
        raw.notes.push(format!(
            "{n} degenerate triangle(s) (two corners at the same point) dropped"
        ));
    }
    Ok(raw)
}

/// The format named by the path's extension.
fn extension(path: &Path) -> Result<Ext> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "stl" => Ok(Ext::Stl),
        "obj" => Ok(Ext::Obj),
        "ply" => Ok(Ext::Ply),
        "3mf" => Ok(Ext::ThreeMf),
        _ => Err(Error::mesh(
            path,
            format!(
                "unknown mesh extension '{}': buoyant reads .stl (binary or ASCII), .3mf, .obj \
                 and .ply",
                if ext.is_empty() {
                    "(none)".to_string()
                } else {
                    format!(".{ext}")
                }
            ),
        )),
    }
}
/// The file's length, if it is a regular, non-empty file of at most `max_bytes`.
fn check_file(path: &Path, meta: &Metadata, max_bytes: u64) -> Result<u64> {
    let err = |m: String| Err(Error::mesh(path, m));
    if !meta.is_file() {
        let what = file_kind(meta);
        // Through a symlink: say where it leads.
        let target = std::fs::symlink_metadata(path)
            .is_ok_and(|m| m.file_type().is_symlink())
            .then(|| std::fs::canonicalize(path).ok())
            .flatten();
        let what = match target {
            Some(t) => format!("a symlink to {}, which is {what}", t.display()),
            None => what.to_string(),
        };
        return err(format!(
            "is {what}, not a regular file: give the path of a mesh file"
        ));
    }
    let len = meta.len();
    if len == 0 {
        return err("file is empty".into());
    }
    if len > max_bytes {
        return err(format!(
            "is {} ({len} bytes), over the limit of {} ({max_bytes} bytes) set by --max-file-size; \
             raise --max-file-size if this really is one mesh",
            fmt_bytes(len),
            fmt_bytes(max_bytes)
        ));
    }
    Ok(len)
}

/// What a file that is not a regular file is, in words.
fn file_kind(meta: &Metadata) -> &'static str {
    if meta.is_dir() {
        return "a directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    "a special file"
}

/// A byte count for people: "512 bytes", "3.2 MiB", "2.0 GiB".
fn fmt_bytes(n: u64) -> String {
    const UNITS: [&str; 5] = ["KiB", "MiB", "GiB", "TiB", "PiB"];
    if n < 1024 {
        return format!("{n} bytes");
    }
    let mut x = n as f64 / 1024.0;
    let mut u = 0;
    while x >= 1024.0 && u + 1 < UNITS.len() {
        x /= 1024.0;
        u += 1;
    }
    format!("{x:.1} {}", UNITS[u])
}

/// Longest piece of a token echoed in a message (bytes).
const SHOW_MAX: usize = 32;

/// A token from the file for a message: quoted, control characters escaped, cut after
/// [`SHOW_MAX`] bytes with its full length given.
fn show(tok: &[u8]) -> String {
    let cut = &tok[..tok.len().min(SHOW_MAX)];
    let text: String = String::from_utf8_lossy(cut)
        .chars()
        .flat_map(|c| {
            let esc: Vec<char> = if c.is_control() {
                c.escape_default().collect()
            } else {
                vec![c]
            };
            esc
        })
        .collect();
    if tok.len() > SHOW_MAX {
        format!("'{text}…' ({} bytes)", tok.len())
    } else {
        format!("'{text}'")
    }
}

/// A decimal number token as f64 (correctly rounded, as Rust parses it); `None` if it is not one.
/// Infinities and NaN parse: callers check finiteness to say so.
fn number(tok: &[u8]) -> Option<f64> {
    std::str::from_utf8(tok).ok()?.parse().ok()
}

/// A decimal integer token (optional sign, digits only); `None` if it is not one. Values beyond
/// 18 digits saturate (they are out of range for any use here).
fn integer(tok: &[u8]) -> Option<i64> {
    let (negative, digits) = match tok.first()? {
        b'-' => (true, &tok[1..]),
        b'+' => (false, &tok[1..]),
        _ => (false, tok),
    };
    if digits.is_empty() || !digits.iter().all(u8::is_ascii_digit) {
        return None;
    }
    let v = if digits.len() > 18 {
        i64::MAX
    } else {
        digits.iter().fold(0i64, |v, d| v * 10 + (d - b'0') as i64)
    };
    Some(if negative { -v } else { v })
}

/// The whitespace-separated tokens of a line.
fn tokens(line: &[u8]) -> impl Iterator<Item = &[u8]> {
    line.split(|b| b.is_ascii_whitespace() || *b == 0x0B)
        .filter(|t| !t.is_empty())
}

/// The triangles a reader keeps, and how many it read and dropped as degenerate (a repeated
/// corner), counted as they come so such triangles hold no memory.
#[derive(Default)]
struct Tris {
    faces: Vec<[u32; 3]>,
    read: usize,
    degenerate: usize,
}

impl Tris {
    /// Take one triangle read: `None` or a repeated index is a degenerate one.
    #[inline]
    fn push(&mut self, t: Option<[u32; 3]>) {
        self.read += 1;
        match t {
            Some(t) if t[0] != t[1] && t[1] != t[2] && t[2] != t[0] => self.faces.push(t),
            _ => self.degenerate += 1,
        }
    }

    /// Whether `more` triangles still fit under [`MAX_TEXT_TRIANGLES`] (the message if not;
    /// `what` names the file kind as [`too_many_triangles`] does).
    fn room(&self, more: usize, what: &str) -> std::result::Result<(), String> {
        if self.faces.len() + more > MAX_TEXT_TRIANGLES {
            return Err(too_many_triangles(what));
        }
        Ok(())
    }

    /// The mesh of these triangles over `positions`, with `notes`.
    fn into_raw(self, positions: Vec<[f64; 3]>, notes: Vec<String>) -> RawMesh {
        RawMesh {
            positions,
            faces: self.faces,
            triangles_read: self.read,
            degenerate_dropped: self.degenerate,
            declared_unit: None,
            notes,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shown_tokens_are_cut_and_escaped() {
        assert_eq!(show(b"abc"), "'abc'");
        assert_eq!(show(b"a\x01"), "'a\\u{1}'");
        let s = show(&[b'y'; 5000]);
        assert!(s.len() < 60 && s.contains("(5000 bytes)"), "{s}");
        // A cut through a multi-byte character stays valid text.
        let s = show("é".repeat(40).as_bytes());
        assert!(s.contains('…'), "{s}");
    }

    #[test]
    fn integers_parse_without_surprises() {
        assert_eq!(integer(b"12"), Some(12));
        assert_eq!(integer(b"-3"), Some(-3));
        assert_eq!(integer(b"+7"), Some(7));
        assert_eq!(integer(b"99999999999999999999"), Some(i64::MAX));
        for bad in [&b""[..], b"-", b"1.5", b"1e3", b"x"] {
            assert_eq!(integer(bad), None);
        }
    }

    #[test]
    fn sizes_read_like_people_write_them() {
        assert_eq!(fmt_bytes(512), "512 bytes");
        assert_eq!(fmt_bytes(2 << 30), "2.0 GiB");
        assert_eq!(fmt_bytes(5_000_000_084), "4.7 GiB");
    }

    #[test]
    fn degenerate_triangles_are_counted_and_never_stored() {
        let mut d = Dedup::<[u64; 3]>::with_capacity(4);
        let mut t = Tris::default();
        let p = [[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        t.push(d.triangle(p.map(key64), p));
        let q = [[2.0; 3], [2.0; 3], [3.0; 3]];
        t.push(d.triangle(q.map(key64), q));
        t.push(Some([0, 0, 1]));
        assert_eq!((t.read, t.degenerate, t.faces.len()), (3, 2, 1));
        assert_eq!(
            d.positions.len(),
            3,
            "no corner of a degenerate triangle is stored"
        );
    }
}
