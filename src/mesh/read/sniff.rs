//! Telling mesh formats apart by content, so a file whose extension lies is named for what it is.
//!
//! A binary STL is recognised first by its exact size (84 + 50 n bytes for the n triangles its
//! header announces), whatever its 80-byte header says (some exporters start it with "solid").
//! Then the start of the file decides: UTF-32 or UTF-16 text (a byte order mark, or NULs between
//! ASCII characters), a ZIP (a 3MF, or another archive), a compressed, image or document file by
//! its magic bytes, a PLY header, "solid" (ASCII STL, unless binary bytes follow), binary bytes,
//! OBJ statements, or some other text. [`refusal`] turns a mismatch with the extension into the
//! message naming what the file is and the fix.

use super::{Ext, show};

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
    /// UTF-32 text.
    Utf32 { big_endian: bool },
    /// A ZIP archive (a 3MF is one).
    Zip,
    /// A PLY file (its first line is `ply`).
    Ply,
    /// A file no mesh reader takes, known by its magic bytes: the message saying what it is and
    /// the fix ("is gzip-compressed: ...").
    Foreign(&'static str),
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
    if head.starts_with(&[0xFF, 0xFE, 0, 0]) {
        return Content::Utf32 { big_endian: false };
    }
    if head.starts_with(&[0, 0, 0xFE, 0xFF]) {
        return Content::Utf32 { big_endian: true };
    }
    if head.starts_with(&[0xFF, 0xFE]) {
        return Content::Utf16 { big_endian: false };
    }
    if head.starts_with(&[0xFE, 0xFF]) {
        return Content::Utf16 { big_endian: true };
    }
    if [&b"PK\x03\x04"[..], b"PK\x05\x06", b"PK\x07\x08"]
        .iter()
        .any(|m| head.starts_with(m))
    {
        return Content::Zip;
    }
    if let Some((_, message)) = MAGIC.iter().find(|(m, _)| head.starts_with(m)) {
        return Content::Foreign(message);
    }
    if let Some(big_endian) = nul_padded(head, 4) {
        return Content::Utf32 { big_endian };
    }
    if let Some(big_endian) = nul_padded(head, 2) {
        return Content::Utf16 { big_endian };
    }
    if head.starts_with(b"ply") && head.get(3).is_none_or(|b| b.is_ascii_whitespace()) {
        return Content::Ply;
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
    } else if contains(head, b"schemas.microsoft.com/3dmanufacturing") {
        Content::Foreign(
            "is the XML model part of a 3MF, unpacked: give the .3mf file itself (the ZIP \
             package it came in)",
        )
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

/// Files known by their first bytes that no mesh reader takes, with what to say about them.
const MAGIC: [(&[u8], &str); 10] = [
    (
        b"\x1F\x8B",
        "is gzip-compressed: decompress it first (gunzip, or 7-Zip on Windows), then give the \
         mesh file inside",
    ),
    (
        b"BZh",
        "is bzip2-compressed: decompress it first (bunzip2, or 7-Zip), then give the mesh file \
         inside",
    ),
    (
        b"\xFD7zXZ\0",
        "is xz-compressed: decompress it first (unxz, or 7-Zip), then give the mesh file inside",
    ),
    (
        b"\x28\xB5\x2F\xFD",
        "is zstd-compressed: decompress it first (unzstd), then give the mesh file inside",
    ),
    (
        b"7z\xBC\xAF\x27\x1C",
        "is a 7-Zip archive: unpack it first, then give the mesh file inside",
    ),
    (
        b"Rar!\x1A\x07",
        "is a RAR archive: unpack it first, then give the mesh file inside",
    ),
    (
        b"glTF",
        "is a binary glTF (GLB), which buoyant does not read: export the model as STL, 3MF, OBJ \
         or PLY (e.g. import it in Blender, then File > Export)",
    ),
    (
        b"\x89PNG\r\n\x1A\n",
        "is a PNG image, not a mesh: give the 3D model file (STL, 3MF, OBJ or PLY), not a picture \
         of it",
    ),
    (
        b"\xFF\xD8\xFF",
        "is a JPEG image, not a mesh: give the 3D model file (STL, 3MF, OBJ or PLY), not a \
         picture of it",
    ),
    (
        b"%PDF-",
        "is a PDF document, not a mesh: give the 3D model file (STL, 3MF, OBJ or PLY)",
    ),
];

/// Whether `hay` holds `needle` somewhere.
fn contains(hay: &[u8], needle: &[u8]) -> bool {
    hay.windows(needle.len()).any(|w| w == needle)
}

/// Whether `head` looks like ASCII text in `width`-byte code units without a byte order mark
/// (UTF-16 for 2, UTF-32 for 4): each unit one printable ASCII byte and NULs. Some(true) for
/// big-endian (the NULs first).
fn nul_padded(head: &[u8], width: usize) -> Option<bool> {
    let units: Vec<&[u8]> = head.chunks_exact(width).take(512 / width).collect();
    if units.len() < 2 {
        return None;
    }
    let ascii = |b: u8| (0x20..0x7F).contains(&b) || matches!(b, b'\t' | b'\n' | b'\r');
    let share = |at: usize| {
        let ok = units.iter().filter(|u| {
            u.iter()
                .enumerate()
                .all(|(i, &b)| if i == at { ascii(b) } else { b == 0 })
        });
        ok.count() * 10 >= units.len() * 9
    };
    if share(0) {
        Some(false)
    } else if share(width - 1) {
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
        .map(|g| format!(" ({g}: export it as STL, 3MF, OBJ or PLY)"))
        .unwrap_or_default();
    format!("its first line is {}{guess}", show(first))
}

/// The text mesh format (not read by buoyant) a file's first line announces, if any.
pub(super) fn other_format(first: &[u8]) -> Option<&'static str> {
    let lower = first.to_ascii_lowercase();
    let word = lower.split(|b| b.is_ascii_whitespace()).next()?;
    match word {
        b"off" | b"coff" | b"noff" | b"stoff" => Some("an OFF file"),
        _ if word.starts_with(b"<") => Some("XML, such as AMF, X3D or COLLADA"),
        _ if word.starts_with(b"{") => Some("JSON, such as glTF"),
        _ => None,
    }
}

/// What a mesh file of another format is, and the extension that reads it.
fn mesh_format(c: &Content) -> Option<(String, &'static str)> {
    Some(match c {
        Content::BinaryStl { triangles } => (
            format!(
                "is a binary STL (its size matches the {triangles} triangles its header announces)"
            ),
            "stl",
        ),
        Content::AsciiStl => (
            "holds ASCII STL text (it starts with 'solid' or 'facet')".into(),
            "stl",
        ),
        Content::Obj => ("holds OBJ text".into(), "obj"),
        Content::Ply => ("is a PLY file (its first line is 'ply')".into(), "ply"),
        _ => return None,
    })
}

/// Why a file named `.ext` whose start is `head` (of `len` bytes) and whose content is `c` is
/// refused before reading, naming what it is and the fix; `None` when the reader for `ext` takes
/// it. A ZIP is told apart by its directory, elsewhere.
pub(super) fn refusal(ext: Ext, c: &Content, head: &[u8], len: u64) -> Option<String> {
    let binary_at = || {
        head.iter()
            .position(|&b| is_binary_byte(b))
            .map(|o| format!(" (byte {o})"))
            .unwrap_or_default()
    };
    let reads = match (ext, c) {
        (_, Content::Utf16 { big_endian } | Content::Utf32 { big_endian }) => {
            let bits = if matches!(c, Content::Utf16 { .. }) {
                16
            } else {
                32
            };
            let be = if *big_endian { " (big-endian)" } else { "" };
            return Some(format!(
                "is UTF-{bits}{be} text; buoyant reads UTF-8 (or ASCII) text: save it as UTF-8 and \
                 try again"
            ));
        }
        (_, Content::Foreign(m)) => return Some(m.to_string()),
        (_, Content::Zip) => unreachable!("a ZIP is told apart by its directory"),
        (Ext::Stl, Content::BinaryStl { .. } | Content::AsciiStl | Content::Binary) => true,
        (Ext::Obj, Content::Obj) | (Ext::Ply, Content::Ply) => true,
        (Ext::Obj, Content::Text { first }) => other_format(first).is_none(),
        _ => false,
    };
    if reads {
        return None;
    }
    let name = ext.name();
    if let Some((what, right)) = mesh_format(c) {
        return Some(format!("{what}, not {name}: rename it to .{right}"));
    }
    Some(match (ext, c) {
        (Ext::Stl, Content::SolidThenBinary { offset }) => format!(
            "starts with 'solid' like an ASCII STL but holds binary data (byte {offset}), so it is \
             not a text STL; {}",
            binary_size_story(head, len)
        ),
        (_, Content::SolidThenBinary { offset }) => format!(
            "holds binary data (byte {offset}), not {name}; it starts with 'solid', so it may be an \
             STL: rename it to .stl"
        ),
        (Ext::Stl, Content::Text { first }) => format!(
            "is a text file but neither an ASCII STL (which starts with 'solid') nor OBJ: {}",
            describe_text(first)
        ),
        (Ext::Obj, Content::Text { first }) => {
            format!("is not OBJ text: {}", describe_text(first))
        }
        (Ext::Ply, Content::Text { first }) => format!(
            "is not a PLY file (a PLY file starts with the line 'ply'): {}",
            describe_text(first)
        ),
        (Ext::ThreeMf, Content::Text { first }) => format!(
            "is a text file, not a 3MF (a 3MF is a ZIP package): {}",
            describe_text(first)
        ),
        (Ext::Obj, _) => format!(
            "holds binary data{}, not OBJ text (an OBJ is a text file of 'v' and 'f' lines); if it \
             is a binary STL, rename it to .stl",
            binary_at()
        ),
        (Ext::Ply, _) => format!(
            "holds binary data{} but no PLY header (a PLY file starts with the line 'ply'); if it \
             is a binary STL, rename it to .stl",
            binary_at()
        ),
        _ => format!(
            "is not a 3MF: a 3MF is a ZIP package (its first bytes are 'PK'), this file starts \
             with {}",
            show(&head[..head.len().min(8)])
        ),
    })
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
        assert_eq!(of(b"ply\nformat ascii 1.0\n"), Content::Ply);
        assert_eq!(
            of(b"ply\r\nformat binary_little_endian 1.0\r\n\0\0"),
            Content::Ply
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
        assert!(describe_text(b"OFF").contains("OFF"));
        assert!(describe_text(b"<?xml version").contains("XML"));
        assert!(describe_text(b"hello").contains("'hello'"));
    }

    #[test]
    fn magic_bytes_name_what_a_file_is() {
        let is = |b: &[u8], needle: &str| match of(b) {
            Content::Foreign(m) => assert!(m.contains(needle), "{m}"),
            other => panic!("{other:?} for {needle}"),
        };
        is(b"\x1F\x8B\x08\0\0\0", "gunzip");
        is(b"glTF\x02\0\0\0", "binary glTF (GLB)");
        is(b"\x89PNG\r\n\x1A\n\0\0", "PNG image");
        is(b"\xFF\xD8\xFF\xE0", "JPEG image");
        is(b"%PDF-1.7\n", "PDF document");
        is(b"<?xml version=\"1.0\"?>\n<model xmlns=\"http://schemas.microsoft.com/3dmanufacturing/core/2015/02\">", "unpacked");
        assert_eq!(of(b"PK\x03\x04\x14\0\0\0"), Content::Zip);
        assert_eq!(of(b"PK\x05\x06\0\0\0\0"), Content::Zip);
    }

    #[test]
    fn utf32_is_seen_with_or_without_a_byte_order_mark() {
        let le: Vec<u8> = "v 1 2 3\n"
            .chars()
            .flat_map(|c| (c as u32).to_le_bytes())
            .collect();
        let be: Vec<u8> = "v 1 2 3\n"
            .chars()
            .flat_map(|c| (c as u32).to_be_bytes())
            .collect();
        assert_eq!(of(&le), Content::Utf32 { big_endian: false });
        assert_eq!(of(&be), Content::Utf32 { big_endian: true });
        let bom = [&[0xFF, 0xFE, 0, 0][..], &le].concat();
        assert_eq!(of(&bom), Content::Utf32 { big_endian: false });
        let bom = [&[0, 0, 0xFE, 0xFF][..], &be].concat();
        assert_eq!(of(&bom), Content::Utf32 { big_endian: true });
    }

    #[test]
    fn mismatches_name_the_format_and_the_rename() {
        let r = |ext, bytes: &[u8]| refusal(ext, &of(bytes), bytes, bytes.len() as u64);
        let ply = b"ply\nformat ascii 1.0\n";
        assert_eq!(r(Ext::Ply, ply), None);
        for ext in [Ext::Stl, Ext::Obj, Ext::ThreeMf] {
            let m = r(ext, ply).unwrap();
            assert!(
                m.contains("PLY file") && m.ends_with("rename it to .ply"),
                "{m}"
            );
        }
        let stl = binary(2, b"");
        let m = r(Ext::Ply, &stl).unwrap();
        assert!(
            m.contains("binary STL") && m.ends_with("rename it to .stl"),
            "{m}"
        );
        let m = r(Ext::ThreeMf, b"v 0 0 0\n").unwrap();
        assert!(m.contains("not 3MF") && m.ends_with(".obj"), "{m}");
        assert!(
            r(Ext::ThreeMf, b"\x01\x02junk")
                .unwrap()
                .contains("ZIP package")
        );
        assert!(r(Ext::Ply, b"hello\n").unwrap().contains("'hello'"));
    }
}
