//! Reading mesh files into raw vertex and face lists: STL (binary and ASCII) and OBJ, with our own
//! streaming readers. Welding and validation happen in [`crate::mesh::Mesh::build`].
//!
//! Hostile and messy files are refused early and cheaply, each with a message naming the file and
//! the fix: anything but a regular file (checked before opening, so a FIFO never blocks), files
//! over the size limit, binary STL headers that announce more triangles than the file holds (checked
//! before allocating), the wrong extension for the content (see [`sniff`]), UTF-16 text, binary
//! data in a text file and over-long lines. Text formats are read line by line (at most
//! [`MAX_LINE`] bytes each) and coordinates parsed as f64; an echoed token is cut short.

mod obj;
mod sniff;
mod stl;

use std::fs::{File, Metadata};
use std::hash::Hash;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use rustc_hash::FxHashMap;

use crate::{Error, Result};
use sniff::Content;

/// What a reader gives: positions in file units (identical ones shared), triangles, and notes.
pub(super) struct RawMesh {
    /// Vertex positions (file units).
    pub positions: Vec<[f64; 3]>,
    /// Triangles as indices into `positions`, in file order.
    pub faces: Vec<[u32; 3]>,
    /// Triangles in the file (polygons count as the triangles they were fanned into).
    pub triangles_read: usize,
    /// What the reader skipped or noticed, for the user.
    pub notes: Vec<String>,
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
}

/// Most triangles a text file may give: as many as a binary STL at the default size limit holds.
/// A text face line fans into one triangle per two bytes, so the file size alone does not bound
/// the memory.
pub(super) const MAX_TEXT_TRIANGLES: usize = (crate::mesh::DEFAULT_MAX_FILE_BYTES / 50) as usize;

/// The message for a text file over [`MAX_TEXT_TRIANGLES`].
pub(super) fn too_many_triangles() -> String {
    format!(
        "more than {MAX_TEXT_TRIANGLES} triangles, the most buoyant reads from a text mesh: \
         decimate the mesh (e.g. Blender's Decimate modifier) or export it as binary STL"
    )
}

/// Read a mesh file (STL binary/ASCII or OBJ, by extension, checked against the content), refusing
/// anything but a regular file and files over `max_bytes`.
pub(super) fn read(path: &Path, max_bytes: u64) -> Result<RawMesh> {
    let ext = extension(path)?;
    // Follows symlinks, and never opens: a FIFO would block the open itself.
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    check_file(path, &meta, max_bytes)?;
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    // What was opened is what counts (the path may have been swapped since).
    let meta = file.metadata().map_err(|e| Error::io(path, e))?;
    let len = check_file(path, &meta, max_bytes)?;
    let mut file = file.take(len);
    let mut head = Vec::with_capacity(HEAD);
    (&mut file)
        .take(HEAD as u64)
        .read_to_end(&mut head)
        .map_err(|e| Error::io(path, e))?;
    let content = sniff::sniff(&head, len);
    let rest = std::io::Cursor::new(head.clone()).chain(file);
    let err = |m: String| Err(Error::mesh(path, m));
    match (ext, content) {
        (_, Content::Utf16 { big_endian }) => err(format!(
            "is UTF-16{} text; buoyant reads UTF-8 (or ASCII) text: save it as UTF-8 and try again",
            if big_endian { " (big-endian)" } else { "" }
        )),
        (Ext::Stl, Content::BinaryStl { triangles }) => stl::read_binary(rest, path, triangles),
        (Ext::Stl, Content::AsciiStl) => {
            stl::read_ascii(BufReader::with_capacity(1 << 16, rest), path)
        }
        (Ext::Stl, Content::SolidThenBinary { offset }) => err(format!(
            "starts with 'solid' like an ASCII STL but holds binary data (byte {offset}), so it is not \
             a text STL; {}",
            sniff::binary_size_story(&head, len)
        )),
        (Ext::Stl, Content::Obj) => err("holds OBJ text, not STL: rename it to .obj".into()),
        (Ext::Stl, Content::Text { first }) => err(format!(
            "is a text file but neither an ASCII STL (which starts with 'solid') nor OBJ: {}",
            sniff::describe_text(&first)
        )),
        (Ext::Stl, Content::Binary) => stl::read_binary_mismatched(rest, path, len),
        (Ext::Obj, Content::BinaryStl { triangles }) => err(format!(
            "is a binary STL (its size matches the {triangles} triangles its header announces), not \
             OBJ text: rename it to .stl"
        )),
        (Ext::Obj, Content::AsciiStl) => err(
            "holds ASCII STL text (it starts with 'solid' or 'facet'), not OBJ: rename it to .stl"
                .into(),
        ),
        (Ext::Obj, Content::SolidThenBinary { offset }) => err(format!(
            "holds binary data (byte {offset}), not OBJ text; it starts with 'solid', so it may be an \
             STL: rename it to .stl"
        )),
        (Ext::Obj, Content::Binary) => {
            let offset = head.iter().position(|&b| sniff::is_binary_byte(b));
            err(format!(
                "holds binary data{}, not OBJ text (an OBJ is a text file of 'v' and 'f' lines); \
                 if it is a binary STL, rename it to .stl",
                offset.map(|o| format!(" (byte {o})")).unwrap_or_default()
            ))
        }
        (Ext::Obj, Content::Text { first }) if sniff::other_format(&first).is_some() => {
            err(format!("is not OBJ text: {}", sniff::describe_text(&first)))
        }
        (Ext::Obj, Content::Obj | Content::Text { .. }) => {
            obj::read_obj(BufReader::with_capacity(1 << 16, rest), path)
        }
    }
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
        _ => Err(Error::mesh(
            path,
            format!(
                "unknown mesh extension '{}': buoyant reads .stl (binary or ASCII) and .obj",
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

/// Identical positions shared: each distinct key gets one index into `positions`.
struct Dedup<K> {
    map: FxHashMap<K, u32>,
    positions: Vec<[f64; 3]>,
}

impl<K: Hash + Eq> Dedup<K> {
    fn with_capacity(n: usize) -> Self {
        let mut map = FxHashMap::default();
        map.reserve(n);
        Dedup {
            map,
            positions: Vec::with_capacity(n),
        }
    }

    /// The index of the position `p` with key `key` (added if new).
    #[inline]
    fn index(&mut self, key: K, p: [f64; 3]) -> u32 {
        let positions = &mut self.positions;
        let next = positions.len() as u32;
        *self.map.entry(key).or_insert_with(|| {
            positions.push(p);
            next
        })
    }
}

/// A position's exact key: its bits, with -0.0 taken as +0.0 (the same point).
#[inline]
fn key64(p: [f64; 3]) -> [u64; 3] {
    p.map(|c| if c == 0.0 { 0 } else { c.to_bits() })
}

/// Why a line could not be read.
#[derive(Debug)]
enum LineError {
    /// Reading failed.
    Io(std::io::Error),
    /// The line is longer than [`MAX_LINE`].
    TooLong,
    /// The line holds a byte no text mesh file has (a NUL or other control character), at this
    /// 1-based column.
    Binary { column: usize, byte: u8 },
}

/// A text file read line by line with bounded memory: lines end at `\n`, `\r\n` or a lone `\r`;
/// none may be longer than [`MAX_LINE`] or hold binary bytes. A UTF-8 byte order mark is skipped,
/// and a DOS end-of-file mark (Ctrl-Z, 0x1A) ends the text. A line that lies whole in the
/// reader's buffer is handed out from there, uncopied.
struct Lines<R> {
    r: R,
    /// A line that spans buffer refills, copied together.
    buf: Vec<u8>,
    /// 1-based number of the line last returned.
    number: usize,
    /// The last line ended with `\r`: a `\n` right after it belongs to that line end.
    after_cr: bool,
    /// Bytes of the reader's buffer to consume before the next line (the line last returned).
    pending: usize,
    /// A DOS end-of-file mark was met: no more lines.
    ended: bool,
    /// The format, for messages ("OBJ", "ASCII STL").
    format: &'static str,
}

/// The DOS end-of-file mark (Ctrl-Z), which old Windows tools append to text files.
const DOS_EOF: u8 = 0x1A;

/// Where [`Lines::scan`] left the next line.
enum Scan {
    /// No more lines.
    End,
    /// The first `n` bytes of the reader's buffer.
    InBuffer(usize),
    /// In `buf`.
    Copied,
}

impl<R: BufRead> Lines<R> {
    fn new(r: R, format: &'static str) -> Self {
        Lines {
            r,
            buf: Vec::new(),
            number: 0,
            after_cr: false,
            pending: 0,
            ended: false,
            format,
        }
    }

    /// The next line's 1-based number and text, without its line end; `None` at the end of the
    /// file; the error is a message starting "line N".
    fn next_line(&mut self) -> std::result::Result<Option<(usize, &[u8])>, String> {
        self.r.consume(std::mem::take(&mut self.pending));
        let (number, format) = (self.number + 1, self.format);
        let scan = self.scan().map_err(|e| line_error(e, number, format))?;
        let line = match scan {
            Scan::End => return Ok(None),
            // The buffer is not refilled while it holds unconsumed bytes.
            Scan::InBuffer(n) => match self.r.fill_buf() {
                Ok(b) => &b[..n],
                Err(e) => return Err(line_error(LineError::Io(e), number, format)),
            },
            Scan::Copied => &self.buf[..],
        };
        let line = if number == 1 {
            line.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(line)
        } else {
            line
        };
        Ok(Some((number, line)))
    }

    /// Find the next line (counting it): in the reader's buffer, or copied into `buf`.
    fn scan(&mut self) -> std::result::Result<Scan, LineError> {
        self.buf.clear();
        if self.ended {
            return Ok(Scan::End);
        }
        let mut any = false;
        loop {
            let avail = match self.r.fill_buf() {
                Ok(b) => b,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(LineError::Io(e)),
            };
            if avail.is_empty() {
                return Ok(if any { Scan::Copied } else { Scan::End });
            }
            if std::mem::take(&mut self.after_cr) && avail[0] == b'\n' {
                self.r.consume(1);
                continue;
            }
            if !any {
                any = true;
                self.number += 1;
            }
            let stop = avail
                .iter()
                .position(|&b| b < 0x20 && !matches!(b, b'\t' | 0x0B | 0x0C));
            let take = stop.unwrap_or(avail.len());
            if self.buf.len() + take > MAX_LINE {
                return Err(LineError::TooLong);
            }
            match stop.map(|i| avail[i]) {
                None => {
                    self.buf.extend_from_slice(avail);
                    self.r.consume(take);
                }
                Some(end @ (b'\n' | b'\r' | DOS_EOF)) => {
                    self.after_cr = end == b'\r';
                    self.ended = end == DOS_EOF;
                    if self.buf.is_empty() {
                        self.pending = take + 1;
                        return Ok(Scan::InBuffer(take));
                    }
                    self.buf.extend_from_slice(&avail[..take]);
                    self.r.consume(take + 1);
                    return Ok(Scan::Copied);
                }
                Some(byte) => {
                    return Err(LineError::Binary {
                        column: self.buf.len() + take + 1,
                        byte,
                    });
                }
            }
        }
    }
}

/// The message for a line that could not be read, as "line N: ..." (`format` names the format).
fn line_error(e: LineError, number: usize, format: &str) -> String {
    match e {
        LineError::Io(e) => format!("line {number}: read error: {e}"),
        LineError::TooLong => format!(
            "line {number} is longer than {} KiB: not a text mesh file (an {format} line holds a \
             few numbers)",
            MAX_LINE >> 10
        ),
        LineError::Binary { column, byte } => format!(
            "line {number}, column {column}: binary byte 0x{byte:02X}: not a text {format} file"
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(text: &[u8]) -> Vec<String> {
        let mut l = Lines::new(BufReader::with_capacity(3, text), "OBJ");
        let mut out = Vec::new();
        while let Some((n, s)) = l.next_line().unwrap() {
            out.push(format!("{n}:{}", String::from_utf8_lossy(s)));
        }
        out
    }

    #[test]
    fn line_ends_of_every_kind_count_once() {
        assert_eq!(lines(b"ab\ncd\r\nef\rgh"), ["1:ab", "2:cd", "3:ef", "4:gh"]);
        assert_eq!(lines(b"a\r\n\r\nb\n"), ["1:a", "2:", "3:b"]);
        assert_eq!(lines(b""), Vec::<String>::new());
        assert_eq!(lines(b"\n"), ["1:"]);
        assert_eq!(lines(b"\xEF\xBB\xBFv 1\n"), ["1:v 1"]);
        assert_eq!(lines(b"a\nb\x1A\0junk\n"), ["1:a", "2:b"]);
    }

    #[test]
    fn long_lines_and_binary_bytes_stop_the_reader() {
        let long = vec![b'x'; MAX_LINE + 1];
        let mut l = Lines::new(BufReader::new(&long[..]), "OBJ");
        let e = l.next_line().unwrap_err();
        assert!(e.starts_with("line 1 is longer than 64 KiB"), "{e}");
        let mut l = Lines::new(BufReader::new(&b"ok\nab\0c"[..]), "OBJ");
        assert!(l.next_line().is_ok());
        let e = l.next_line().unwrap_err();
        assert!(e.starts_with("line 2, column 3: binary byte 0x00"), "{e}");
    }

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
}
