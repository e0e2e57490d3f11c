//! Telling mesh formats apart by content, so a file whose extension lies is named for what it is.
//!
//! A binary STL is recognised first by its exact size (84 + 50 n bytes for the n triangles its
//! header announces), whatever its 80-byte header says (some exporters start it with "solid").
//! Then the start of the file decides: UTF-16 text (a byte order mark, or NULs between ASCII
//! characters), "solid" (ASCII STL, unless binary bytes follow), binary bytes, OBJ statements,
//! or some other text.

use super::show;

/// What the start of a file looks like.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) enum Content {
    /// A binary STL whose size matches the triangle count in its header.
    BinaryStl { triangles: u64 },
    /// Text starting with `solid` (or `facet`).
    AsciiStl,
    /// Starts with `solid` but holds binary bytes (first at this offset).
    SolidThenBinary { offset: usize },
    /// Text starting with an OBJ statement or a `#` comment.
    Obj,
    /// UTF-16 text.
    Utf16 { big_endian: bool },
    /// Some other text; its first line (cut to the head).
    Text { first: Vec<u8> },
    /// Binary bytes, but not a binary STL of the right size.
    Binary,
}

/// The triangle count a binary STL header holds (bytes 80..84), if the file is that long.
pub(super) fn header_count(head: &[u8]) -> Option<u64> {
    let b = head.get(80..84)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u64)
}

/// The size a binary STL of `n` triangles has.
pub(super) fn binary_size(n: u64) -> u64 {
    84 + 50 * n
}

/// A byte that text mesh files never hold: NUL and control characters other than tab, line
/// feed, vertical tab, form feed, carriage return and the DOS end-of-file mark (Ctrl-Z).
pub(super) fn is_binary_byte(b: u8) -> bool {
    b < 0x20 && !matches!(b, b'\t' | b'\n' | 0x0B | 0x0C | b'\r' | 0x1A)
}

/// What the file whose first bytes are `head` (all of it, or at least the first 1 KiB) and
/// whose size is `len` holds.
pub(super) fn sniff(head: &[u8], len: u64) -> Content {
    if let Some(n) = header_count(head)
        && binary_size(n) == len
    {
        return Content::BinaryStl { triangles: n };
    }
    if head.starts_with(&[0xFF, 0xFE]) {
        return Content::Utf16 { big_endian: false };
    }
    if head.starts_with(&[0xFE, 0xFF]) {
        return Content::Utf16 { big_endian: true };
    }
    if let Some(big_endian) = nul_interleaved(head) {
        return Content::Utf16 { big_endian };
    }
    let bom = if head.starts_with(b"\xEF\xBB\xBF") {
        3
    } else {
        0
    };
    let text = &head[bom..];
    let binary_at = text
        .iter()
        .position(|&b| is_binary_byte(b))
        .map(|o| o + bom);
    let start = text.trim_ascii_start();
    if keyword_is(start, b"solid") {
        return match binary_at {
            Some(offset) => Content::SolidThenBinary { offset },
            None => Content::AsciiStl,
        };
    }
    if binary_at.is_some() {
        return Content::Binary;
    }
    let first = text
        .split(|&b| b == b'\n' || b == b'\r')
        .map(|l| l.trim_ascii())
        .find(|l| !l.is_empty())
        .unwrap_or_default();
    let word = first
        .split(|b| b.is_ascii_whitespace())
        .next()
        .unwrap_or_default();
    const OBJ: [&[u8]; 12] = [
        b"v", b"vt", b"vn", b"vp", b"f", b"l", b"p", b"o", b"g", b"s", b"usemtl", b"mtllib",
    ];
    if word.starts_with(b"#") || OBJ.contains(&word) {
        Content::Obj
    } else if word.eq_ignore_ascii_case(b"facet") {
        Content::AsciiStl
    } else {
        Content::Text {
            first: first.to_vec(),
        }
    }
}

/// Whether `text` starts with the word `kw` (any case) followed by whitespace or its end.
fn keyword_is(text: &[u8], kw: &[u8]) -> bool {
    text.len() >= kw.len()
        && text[..kw.len()].eq_ignore_ascii_case(kw)
        && text.get(kw.len()).is_none_or(|b| b.is_ascii_whitespace())
}

/// Whether `head` looks like ASCII text as UTF-16 without a byte order mark: NUL in every other
/// byte, printable ASCII between. Some(true) for big-endian (the NUL first).
fn nul_interleaved(head: &[u8]) -> Option<bool> {
    let pairs: Vec<[u8; 2]> = head
        .chunks_exact(2)
        .take(256)
        .map(|p| [p[0], p[1]])
        .collect();
    if pairs.len() < 2 {
        return None;
    }
    let ascii = |b: u8| (0x20..0x7F).contains(&b) || matches!(b, b'\t' | b'\n' | b'\r');
    let share = |f: &dyn Fn(u8, u8) -> bool| {
        pairs.iter().filter(|p| f(p[0], p[1])).count() * 10 >= pairs.len() * 9
    };
    if share(&|a, b| ascii(a) && b == 0) {
        Some(false)
    } else if share(&|a, b| a == 0 && ascii(b)) {
        Some(true)
    } else {
        None
    }
}

/// How a file of `len` bytes starting with `head` fails to be a binary STL, in words.
pub(super) fn binary_size_story(head: &[u8], len: u64) -> String {
    match header_count(head) {
        None => format!(
            "as a binary STL it is truncated: a binary STL starts with an 84-byte header, this file \
             has {len} bytes"
        ),
        Some(n) if binary_size(n) > len => format!(
            "as a binary STL it is truncated: its header announces {n} triangles ({} bytes) but the \
             file has {len} bytes",
            binary_size(n)
        ),
        Some(n) => format!(
            "as a binary STL its header announces {n} triangles ({} bytes) but the file has {len} \
             bytes; re-export the model",
            binary_size(n)
        ),
    }
}

/// The first line of a text file that is no mesh format buoyant reads, with a guess at what it
/// is.
pub(super) fn describe_text(first: &[u8]) -> String {
    if first.is_empty() {
        return "it holds only blank lines".into();
    }
    let guess = other_format(first)
        .map(|g| format!(" ({g}: export it as STL or OBJ)"))
        .unwrap_or_default();
    format!("its first line is {}{guess}", show(first))
}

/// The text mesh format (not read by buoyant) a file's first line announces, if any.
pub(super) fn other_format(first: &[u8]) -> Option<&'static str> {
    let lower = first.to_ascii_lowercase();
    let word = lower.split(|b| b.is_ascii_whitespace()).next()?;
    match word {
        b"ply" => Some("a PLY file"),
        b"off" | b"coff" | b"noff" | b"stoff" => Some("an OFF file"),
        _ if word.starts_with(b"<") => Some("XML, such as AMF, X3D or COLLADA"),
        _ if word.starts_with(b"{") => Some("JSON, such as glTF"),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn binary(n: u32, header: &[u8]) -> Vec<u8> {
        let mut b = vec![0u8; 80];
        b[..header.len()].copy_from_slice(header);
        b.extend(n.to_le_bytes());
        b.extend(std::iter::repeat_n(7u8, 50 * n as usize));
        b
    }

    fn of(bytes: &[u8]) -> Content {
        sniff(&bytes[..bytes.len().min(1024)], bytes.len() as u64)
    }

    #[test]
    fn binary_stl_is_known_by_its_size_whatever_its_header() {
        assert_eq!(
            of(&binary(3, b"solid x")),
            Content::BinaryStl { triangles: 3 }
        );
        assert_eq!(of(&binary(0, b"")), Content::BinaryStl { triangles: 0 });
        let mut cut = binary(3, b"solid x");
        cut.pop();
        assert!(matches!(of(&cut), Content::SolidThenBinary { offset: 7 }));
        let mut cut = binary(3, b"");
        cut.pop();
        assert_eq!(of(&cut), Content::Binary);
    }

    #[test]
    fn text_formats_are_told_apart() {
        assert_eq!(of(b"solid cube\nfacet normal 0 0 1\n"), Content::AsciiStl);
        assert_eq!(of(b"  SOLID\r\n"), Content::AsciiStl);
        assert_eq!(of(b"facet normal 0 0 1\n"), Content::AsciiStl);
        assert_eq!(of(b"# Blender\nmtllib a.mtl\nv 1 2 3\n"), Content::Obj);
        assert_eq!(of(b"\xEF\xBB\xBFv 1 2 3\n"), Content::Obj);
        assert_eq!(of(b"\n\nf 1 2 3\n"), Content::Obj);
        assert_eq!(
            of(b"ply\nformat ascii 1.0\n"),
            Content::Text {
                first: b"ply".to_vec()
            }
        );
        assert_eq!(
            of(b"solidify\n"),
            Content::Text {
                first: b"solidify".to_vec()
            }
        );
        assert!(matches!(
            of(b"solid x\0\0\0"),
            Content::SolidThenBinary { offset: 7 }
        ));
    }

    #[test]
    fn utf16_is_seen_with_or_without_a_byte_order_mark() {
        let le: Vec<u8> = "v 1 2 3\n"
            .encode_utf16()
            .flat_map(|u| u.to_le_bytes())
            .collect();
        let be: Vec<u8> = "v 1 2 3\n"
            .encode_utf16()
            .flat_map(|u| u.to_be_bytes())
            .collect();
        assert_eq!(of(&le), Content::Utf16 { big_endian: false });
        assert_eq!(of(&be), Content::Utf16 { big_endian: true });
        let bom = [&[0xFF, 0xFE][..], &le].concat();
        assert_eq!(of(&bom), Content::Utf16 { big_endian: false });
    }

    #[test]
    fn other_formats_are_guessed() {
        assert!(describe_text(b"ply").contains("PLY"));
        assert!(describe_text(b"OFF").contains("OFF"));
        assert!(describe_text(b"<?xml version").contains("XML"));
        assert!(describe_text(b"hello").contains("'hello'"));
    }
}
