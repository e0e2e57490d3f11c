//! The 3MF reader: a ZIP (OPC) package whose model part (found through `_rels/.rels`, else at
//! `3D/3dmodel.model`) is XML ([`model`]); its build items, placed with their transforms through
//! nested components, become the shells of one mesh ([`build`]), converted to millimetres from
//! the unit the file declares.
//!
//! Bounded: the size limit applies to the ZIP itself, the directory may list at most
//! [`MAX_ENTRIES`] entries, and every part is refused *before* unpacking when its declared size
//! would take the unpacked total past the same limit (a ZIP bomb), and stopped if it unpacks to
//! more than it declared.

mod build;
mod model;

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use super::{Ext, RawMesh, fmt_bytes, show};
use crate::{Error, Result};

/// Most entries a package's directory may list; a 3MF holds a handful of parts and thumbnails.
const MAX_ENTRIES: u64 = 10_000;
/// Largest `_rels/.rels` read (bytes unpacked).
const MAX_RELS: u64 = 1 << 20;
/// The relationship type of a 3MF's model part.
const MODEL_REL: &str = "http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel";
/// Where the model part is when no relationship names it.
const DEFAULT_MODEL: &str = "3D/3dmodel.model";

/// The package's ZIP reader.
type Archive = zip::ZipArchive<Window>;

/// Read the 3MF package `file` of `len` bytes, unpacking at most `max_bytes` in all.
pub(super) fn read(file: File, len: u64, path: &Path, max_bytes: u64) -> Result<RawMesh> {
    let err = |m: String| Error::mesh(path, m);
    let mut zip = open(file, len).map_err(err)?;
    let names = names(&zip);
    let mut budget = max_bytes;
    let root = model_part(&mut zip, &names, &mut budget).map_err(err)?;
    let parts = model::read_parts(&mut zip, &names, &root, &mut budget, max_bytes).map_err(err)?;
    build::place(&parts).map_err(err)
}

/// What a ZIP named `.ext` (not `.3mf`) holds, and the fix: a 3MF to rename, or an archive to
/// unpack.
pub(super) fn zip_story(file: File, len: u64, ext: Ext) -> String {
    let name = ext.name();
    let mut zip = match open(file, len) {
        Ok(z) => z,
        Err(m) => return format!("starts like a ZIP archive (not {name}) but {m}"),
    };
    let names = names(&zip);
    let mut budget = MAX_RELS;
    if model_part(&mut zip, &names, &mut budget).is_ok() {
        return format!(
            "is a 3MF package (a ZIP holding a 3D model part), not {name}: rename it to .3mf"
        );
    }
    format!("is a ZIP archive, not {name}: {}", unpack_hint(&names))
}

/// The fix for a ZIP that is no 3MF: the mesh files it holds, or what it holds.
fn unpack_hint(names: &[String]) -> String {
    let mesh = names.iter().find(|n| {
        let l = n.to_ascii_lowercase();
        [".stl", ".3mf", ".obj", ".ply"]
            .iter()
            .any(|e| l.ends_with(e))
    });
    match mesh {
        Some(m) => format!(
            "unpack it and give the mesh inside ({})",
            show(m.as_bytes())
        ),
        None => format!(
            "it holds {} entr{} ({}) and no mesh file",
            names.len(),
            if names.len() == 1 { "y" } else { "ies" },
            names
                .iter()
                .take(3)
                .map(|n| show(n.as_bytes()))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// The package's ZIP directory, refused when it lists more than [`MAX_ENTRIES`] entries (before
/// any is read) or is not a readable ZIP.
fn open(file: File, len: u64) -> std::result::Result<Archive, String> {
    let mut w = Window::new(file, len).map_err(|e| format!("read error: {e}"))?;
    match entry_count(&mut w) {
        Ok(Some(n)) if n > MAX_ENTRIES => {
            return Err(format!(
                "its ZIP directory lists {n} entries, more than the {MAX_ENTRIES} a 3MF package \
                 needs: not a 3MF buoyant reads"
            ));
        }
        Err(e) => return Err(format!("read error: {e}")),
        _ => {}
    }
    zip::ZipArchive::new(w).map_err(|e| {
        format!(
            "is not a readable ZIP package ({e}): the download may be cut short; download or \
             export it again"
        )
    })
}

/// The names of the package's entries, in directory order (unreadable names left out).
fn names(zip: &Archive) -> Vec<String> {
    (0..zip.len())
        .filter_map(|i| zip.name_for_index(i)?.ok().map(|n| n.into_owned()))
        .collect()
}

/// The index of the entry named `name` (an OPC part name: no leading `/`, any case).
fn find(names: &[String], name: &str) -> Option<usize> {
    let name = name.trim_start_matches('/');
    names.iter().position(|n| n == name).or_else(|| {
        names
            .iter()
            .position(|n| n.trim_start_matches('/').eq_ignore_ascii_case(name))
    })
}

/// The name of the root model part: the target of the package's 3D model relationship, else
/// [`DEFAULT_MODEL`].
fn model_part(
    zip: &mut Archive,
    names: &[String],
    budget: &mut u64,
) -> std::result::Result<String, String> {
    let target = match find(names, "_rels/.rels") {
        Some(i) => {
            let r = unpack(zip, i, "_rels/.rels", budget, MAX_RELS)?;
            relationship_target(BufReader::new(r))?
        }
        None => None,
    };
    match target {
        Some(t) if find(names, &t).is_some() => Ok(t),
        Some(t) => Err(format!(
            "its _rels/.rels names the model part {}, which the package does not hold: export \
             the 3MF again",
            show(t.as_bytes())
        )),
        None if find(names, DEFAULT_MODEL).is_some() => Ok(DEFAULT_MODEL.into()),
        None => Err(format!(
            "is a ZIP archive but not a 3MF: it has no 3D model part (no {DEFAULT_MODEL}, and no \
             _rels/.rels relationship names one); {}",
            unpack_hint(names)
        )),
    }
}

/// The target of the first 3D model relationship in a `.rels` part, as a part name.
fn relationship_target(r: impl std::io::BufRead) -> std::result::Result<Option<String>, String> {
    use quick_xml::events::Event;
    let mut xml = quick_xml::Reader::from_reader(r);
    let mut buf = Vec::new();
    loop {
        let e = match xml.read_event_into(&mut buf) {
            Ok(Event::Eof) => return Ok(None),
            Ok(Event::Start(e) | Event::Empty(e)) => e,
            Ok(_) => {
                buf.clear();
                continue;
            }
            Err(e) => {
                return Err(format!(
                    "its _rels/.rels is not well-formed XML (byte {}: {e}): export the 3MF again",
                    xml.error_position()
                ));
            }
        };
        if e.local_name().as_ref() == "Relationship" {
            let attr = |k: &str| {
                e.attributes()
                    .flatten()
                    .find(|a| a.key.local_name().as_ref() == k)
                    .map(|a| a.value.to_string())
            };
            if attr("Type").is_some_and(|t| t == MODEL_REL)
                && let Some(t) = attr("Target")
            {
                return Ok(Some(t.trim_start_matches('/').to_string()));
            }
        }
        buf.clear();
    }
}

/// A reader of entry `i` (named `name`), refused before unpacking when its declared size is over
/// `limit` or what is left of `budget` (which it then uses up); it fails if the entry unpacks to
/// more than it declared.
fn unpack<'a>(
    zip: &'a mut Archive,
    i: usize,
    name: &str,
    budget: &mut u64,
    limit: u64,
) -> std::result::Result<impl Read + 'a, String> {
    let part = show(name.as_bytes());
    let f = zip.by_index(i).map_err(|e| match e {
        zip::result::ZipError::UnsupportedArchive(_)
        | zip::result::ZipError::CompressionMethodNotSupported(_) => format!(
            "part {part} is stored in a way buoyant does not read ({e}): save the 3MF again \
             with plain (deflate) compression"
        ),
        _ => format!("part {part} cannot be read ({e}): export the 3MF again"),
    })?;
    if f.encrypted() {
        return Err(format!(
            "part {part} is encrypted: export the model without protection"
        ));
    }
    let declared = f.size();
    if declared > limit.min(*budget) {
        return Err(format!(
            "part {part} declares {} ({declared} bytes) unpacked, over the {} buoyant unpacks \
             from one 3MF (--max-file-size applies to the unpacked parts too): a ZIP bomb, or a \
             very large model (then raise --max-file-size)",
            fmt_bytes(declared),
            fmt_bytes(limit.min(*budget))
        ));
    }
    *budget -= declared;
    Ok(Capped {
        r: f,
        left: declared,
        declared,
    })
}

/// An entry's unpacked bytes, failing past the size it declared.
struct Capped<R> {
    r: R,
    left: u64,
    declared: u64,
}

impl<R: Read> Read for Capped<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.r.read(buf)?;
        if n as u64 > self.left {
            return Err(std::io::Error::other(format!(
                "it unpacks to more than the {} bytes it declares (a forged ZIP entry)",
                self.declared
            )));
        }
        self.left -= n as u64;
        Ok(n)
    }
}

/// The first `len` bytes of a file, seekable: what was checked against the size limit is all
/// the ZIP reader sees, even if the file grows.
struct Window {
    file: File,
    len: u64,
    pos: u64,
}

impl Window {
    fn new(mut file: File, len: u64) -> std::io::Result<Window> {
        file.seek(SeekFrom::Start(0))?;
        Ok(Window { file, len, pos: 0 })
    }
}

impl Read for Window {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let room = self.len.saturating_sub(self.pos).min(buf.len() as u64) as usize;
        let n = self.file.read(&mut buf[..room])?;
        self.pos += n as u64;
        Ok(n)
    }
}

impl Seek for Window {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        let pos = match to {
            SeekFrom::Start(p) => Some(p),
            SeekFrom::End(d) => self.len.checked_add_signed(d),
            SeekFrom::Current(d) => self.pos.checked_add_signed(d),
        }
        .ok_or_else(|| std::io::Error::other("seek before the start of the file"))?;
        self.pos = self.file.seek(SeekFrom::Start(pos))?;
        Ok(self.pos)
    }
}

/// The entry count the ZIP's end-of-directory record gives (the ZIP64 one when that is used),
/// read from the last 64 KiB; `None` when there is none to find (the ZIP reader then says why).
fn entry_count(w: &mut Window) -> std::io::Result<Option<u64>> {
    let tail_len = w.len.min(22 + 0xFFFF);
    let mut tail = vec![0u8; tail_len as usize];
    w.seek(SeekFrom::Start(w.len - tail_len))?;
    w.read_exact(&mut tail)?;
    let Some(at) = (0..tail.len().saturating_sub(21))
        .rev()
        .find(|&i| tail[i..].starts_with(b"PK\x05\x06"))
    else {
        return Ok(None);
    };
    let u16_at = |b: &[u8], o: usize| u16::from_le_bytes([b[o], b[o + 1]]) as u64;
    let u64_at = |b: &[u8], o: usize| u64::from_le_bytes(b[o..o + 8].try_into().unwrap());
    let n = u16_at(&tail, at + 10);
    // ZIP64: the locator sits just before the record and points at the ZIP64 record.
    if n != 0xFFFF || at < 20 || !tail[at - 20..].starts_with(b"PK\x06\x07") {
        return Ok(Some(n));
    }
    let record = u64_at(&tail, at - 20 + 8);
    let mut z64 = [0u8; 40];
    if record.saturating_add(40) > w.len {
        return Ok(None);
    }
    w.seek(SeekFrom::Start(record))?;
    w.read_exact(&mut z64)?;
    Ok(z64.starts_with(b"PK\x06\x06").then(|| u64_at(&z64, 32)))
}
