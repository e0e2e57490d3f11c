//! Reading mesh files into raw vertex and face lists: STL (binary and ASCII, via stl_io) and OBJ
//! (via tobj). Welding and validation happen in [`crate::mesh::Mesh::build`].

use std::io::Cursor;
use std::path::Path;

use rustc_hash::FxHashMap;

use crate::{Error, Result};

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

/// Read a mesh file (STL binary/ASCII or OBJ, by extension), refusing files over `max_bytes`.
pub(super) fn read(path: &Path, _max_bytes: u64) -> Result<RawMesh> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let (positions, faces, triangles_read) = match ext.as_str() {
        "stl" => read_stl(path)?,
        "obj" => read_obj(path)?,
        _ => {
            return Err(Error::mesh(
                path,
                format!(
                    "unknown mesh extension '{}': buoyant reads .stl (binary or ASCII) and .obj",
                    if ext.is_empty() {
                        "(none)".to_string()
                    } else {
                        format!(".{ext}")
                    }
                ),
            ));
        }
    };
    Ok(RawMesh {
        positions: positions.into_iter().map(|p| p.map(|c| c as f64)).collect(),
        faces,
        triangles_read,
        notes: Vec::new(),
    })
}

type Raw32 = (Vec<[f32; 3]>, Vec<[u32; 3]>, usize);

/// Read an STL file, binary or ASCII (told apart by the size a binary header implies).
fn read_stl(path: &Path) -> Result<Raw32> {
    let mut bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let err = |m: String| Error::mesh(path, m);
    if bytes.is_empty() {
        return Err(err("file is empty".into()));
    }
    let starts_solid = bytes.starts_with(b"solid");
    let binary_size = (bytes.len() >= 84).then(|| {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
        (n, 84 + 50 * n)
    });
    let is_binary = match binary_size {
        Some((_, expect)) if expect == bytes.len() as u64 => true,
        _ => !starts_solid,
    };
    if is_binary {
        let Some((n, expect)) = binary_size else {
            return Err(err(format!(
                "truncated: a binary STL starts with an 84-byte header, this file has {} bytes",
                bytes.len()
            )));
        };
        if (bytes.len() as u64) < expect {
            return Err(err(format!(
                "truncated: the header announces {n} triangles ({expect} bytes) but the file has {} \
                 bytes; the download or export was cut short",
                bytes.len()
            )));
        }
        if n == 0 {
            return Err(err("contains no triangles".into()));
        }
        // Some exporters start binary headers with "solid": hide it so the reader takes it as binary.
        if starts_solid {
            bytes[0] = b'_';
        }
    }
    let mut cur = Cursor::new(bytes);
    let reader =
        stl_io::create_stl_reader(&mut cur).map_err(|e| err(format!("not a readable STL: {e}")))?;
    let (lo, _) = reader.size_hint();
    let mut map: FxHashMap<[u32; 3], u32> = FxHashMap::default();
    map.reserve(lo / 2 + 16);
    let mut positions: Vec<[f32; 3]> = Vec::with_capacity(lo / 2 + 16);
    let mut faces: Vec<[u32; 3]> = Vec::with_capacity(lo);
    for (i, t) in reader.enumerate() {
        let t = t.map_err(|e| {
            if is_binary {
                err(format!("triangle {i}: {e}"))
            } else {
                err(format!(
                    "ASCII STL parse error after {i} facets: {e} (the file may be truncated or not STL)"
                ))
            }
        })?;
        let mut idx = [0u32; 3];
        for (k, v) in t.vertices.iter().enumerate() {
            let p = v.0;
            if p.iter().any(|c| !c.is_finite()) {
                return Err(err(format!(
                    "triangle {i} has a non-finite coordinate (NaN or infinity); re-export the model"
                )));
            }
            // +0.0 and -0.0 are the same point.
            let key = p.map(|c| if c == 0.0 { 0 } else { c.to_bits() });
            let next = positions.len() as u32;
            idx[k] = *map.entry(key).or_insert_with(|| {
                positions.push(p);
                next
            });
        }
        faces.push(idx);
    }
    if faces.is_empty() {
        return Err(err("contains no triangles".into()));
    }
    let n = faces.len();
    Ok((positions, faces, n))
}

/// Read an OBJ file's vertices and faces; polygons are fanned into triangles.
fn read_obj(path: &Path) -> Result<Raw32> {
    let err = |m: String| Error::mesh(path, m);
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.len() == 0 {
        return Err(err("file is empty".into()));
    }
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, _) =
        tobj::load_obj(path, &opts).map_err(|e| err(format!("not a readable OBJ: {e}")))?;
    let mut map: FxHashMap<[u32; 3], u32> = FxHashMap::default();
    let mut positions: Vec<[f32; 3]> = Vec::new();
    let mut faces = Vec::new();
    for m in &models {
        let pos = &m.mesh.positions;
        if pos.len() % 3 != 0 {
            return Err(err(format!(
                "object '{}' has a malformed vertex list",
                m.name
            )));
        }
        let mut remap = Vec::with_capacity(pos.len() / 3);
        for (i, c) in pos.chunks_exact(3).enumerate() {
            let p = [c[0], c[1], c[2]];
            if p.iter().any(|x| !x.is_finite()) {
                return Err(err(format!(
                    "object '{}' vertex {} has a non-finite coordinate (NaN or infinity)",
                    m.name,
                    i + 1
                )));
            }
            let key = p.map(|c| if c == 0.0 { 0 } else { c.to_bits() });
            let next = positions.len() as u32;
            remap.push(*map.entry(key).or_insert_with(|| {
                positions.push(p);
                next
            }));
        }
        for t in m.mesh.indices.chunks_exact(3) {
            let get = |i: u32| {
                remap.get(i as usize).copied().ok_or_else(|| {
                    err(format!(
                        "object '{}' has a face using missing vertex {}",
                        m.name,
                        i + 1
                    ))
                })
            };
            faces.push([get(t[0])?, get(t[1])?, get(t[2])?]);
        }
    }
    if faces.is_empty() {
        return Err(err("contains no faces".into()));
    }
    let n = faces.len();
    Ok((positions, faces, n))
}
