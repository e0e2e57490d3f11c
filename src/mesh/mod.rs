//! Closed triangle meshes: reading mesh files, welding, validation, and the solid they stand for.
//!
//! A [`Mesh`] is guaranteed to be an indexed, closed, consistently oriented 2-manifold with outward
//! normals (every edge shared by exactly two faces in opposite directions), with finite
//! coordinates in millimetres and no face repeating a vertex: the boundary of its solid. For a
//! file, that solid is the region where the winding number of all the file's triangles is at
//! least 1 (the `solid` module, the one place that decides inside and outside); several shells are
//! allowed, a shell inside solid material facing inward being a sealed void.
//!
//! In: a file (`.stl`, `.3mf`, `.obj`, `.ply`) in some unit. Out: a [`Mesh`] in millimetres, and with [`pose`] a
//! [`pose::PosedMesh`] (turned so the requested direction points up, lowest point at z = 0).
//! Owns: reading, welding, validation, the solid rule (`solid`, with the exact predicates of
//! `exact` and the contact scan of `contact`), the pose, and the primitive shapes ([`shapes`])
//! tests and benchmarks build from.

mod contact;
mod edges;
mod exact;
pub use exact::volume6;
pub(crate) use exact::{covers_perturbed, winding_number_below};
pub mod pose;
mod read;
pub mod shapes;
mod solid;
mod weld;

use std::path::Path;
use std::str::FromStr;

use rayon::prelude::*;

use crate::util::dsu::Dsu;
use crate::{Error, Result};
use edges::{drop_degenerate, fmt_point, match_closed};

/// Length unit of the numbers in a mesh file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Units {
    /// Millimetres (the default).
    #[default]
    Mm,
    /// Centimetres.
    Cm,
    /// Metres.
    M,
    /// Inches.
    In,
}

impl Units {
    /// Millimetres per file unit.
    pub fn mm_per_unit(self) -> f64 {
        match self {
            Units::Mm => 1.0,
            Units::Cm => 10.0,
            Units::M => 1000.0,
            Units::In => 25.4,
        }
    }
}

impl FromStr for Units {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "mm" => Ok(Units::Mm),
            "cm" => Ok(Units::Cm),
            "m" => Ok(Units::M),
            "in" | "inch" => Ok(Units::In),
            other => Err(Error::Invalid(format!(
                "--units '{other}' is not a unit; use mm, cm, m or in"
            ))),
        }
    }
}

/// Default weld tolerance, as a fraction of the bounding-box diagonal.
pub const DEFAULT_WELD_TOLERANCE: f64 = 1e-6;

/// Default largest mesh file read (bytes): 2 GiB, about 43 M binary STL triangles.
pub const DEFAULT_MAX_FILE_BYTES: u64 = 2 << 30;

/// How to read a mesh file and repair what downloads commonly get wrong.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadOptions {
    /// Unit of the numbers in the file.
    pub units: Units,
    /// Vertices closer than this fraction of the bounding-box diagonal are merged; 0 merges
    /// identical positions only.
    pub weld_tolerance: f64,
    /// Union shells that intersect each other (true), or refuse such a mesh (false).
    pub union: bool,
    /// Largest file read (bytes); bigger files are refused before reading.
    pub max_file_bytes: u64,
}

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions {
            units: Units::Mm,
            weld_tolerance: DEFAULT_WELD_TOLERANCE,
            union: true,
            max_file_bytes: DEFAULT_MAX_FILE_BYTES,
        }
    }
}

/// A file size for `--max-file-size`: bytes, or with a K, M or G suffix (powers of 1024).
pub fn parse_file_size(s: &str) -> Result<u64> {
    let t = s.trim();
    let bad = || {
        Error::Invalid(format!(
            "--max-file-size '{s}': give a size of at least 1 byte, in bytes or with a K, M or G suffix, e.g. 4G"
        ))
    };
    let (num, mult) = match t.char_indices().last() {
        Some((i, c)) if c.is_ascii_alphabetic() => {
            let m = match c.to_ascii_uppercase() {
                'K' => 1u64 << 10,
                'M' => 1 << 20,
                'G' => 1 << 30,
                _ => return Err(bad()),
            };
            (&t[..i], m)
        }
        _ => (t, 1),
    };
    match num.trim().parse::<f64>() {
        // Below one byte (0.5) would read as 0: refuse it rather than every file.
        Ok(v) if v * (mult as f64) >= 1.0 && v * (mult as f64) < u64::MAX as f64 => {
            Ok((v * mult as f64) as u64)
        }
        _ => Err(bad()),
    }
}

/// Most triangles a mesh may have: edge matching numbers directed edges as face * 4 + k in a u32.
pub const MAX_TRIANGLES: usize = (u32::MAX / 4) as usize;

/// Largest `--weld-tolerance` (fraction of the diagonal): beyond it welding erases real detail.
pub const MAX_WELD_TOLERANCE: f64 = 1e-2;

/// The warning for a mesh whose triangles face inward as a whole.
const INSIDE_OUT: &str = "mesh was inside-out (negative volume: its triangles face inward as a whole): \
                          all of them turned over";

/// How [`Mesh::build`] turns positions and triangles into a mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BuildOptions {
    /// Vertices closer than this are merged (mm); 0 merges identical positions only.
    pub weld_tolerance_mm: f64,
    /// Apply the solid rule (true, for files): scan the triangles for contacts and build the
    /// boundary of the region of winding number >= 1. False trusts the triangles to be that
    /// boundary already (meshes this crate generates), which then must be a 2-manifold.
    pub check_intersections: bool,
    /// Resolve a set of triangles that is not already the boundary of its solid (true) or refuse
    /// it (false, `--no-union`); only with `check_intersections`.
    pub union: bool,
}

impl BuildOptions {
    /// Identical positions welded, the triangles trusted to bound their solid.
    pub const EXACT: BuildOptions = BuildOptions {
        weld_tolerance_mm: 0.0,
        check_intersections: false,
        union: false,
    };
}

/// What [`Mesh::build`] found and repaired.
#[derive(Debug, Clone, Default)]
pub struct Repairs {
    /// Triangles dropped because two corners were the same vertex (in the file or after welding).
    pub degenerate_dropped: usize,
    /// Vertices merged into a neighbour closer than the weld tolerance.
    pub welded_vertices: usize,
    /// The same, and whatever else was fixed or noticed, in words.
    pub warnings: Vec<String>,
}

/// A closed, oriented, manifold triangle mesh in millimetres (see the module doc for guarantees).
#[derive(Debug, Clone)]
pub struct Mesh {
    vertices: Vec<[f64; 3]>,
    faces: Vec<[u32; 3]>,
    /// For face f and local edge k (from `faces[f][k]` to `faces[f][(k+1)%3]`), the face across it.
    neighbors: Vec<[u32; 3]>,
    shell_of_face: Vec<u32>,
    shells: usize,
}

/// A mesh read from a file, with what the reader had to say about it.
#[derive(Debug, Clone)]
pub struct LoadedMesh {
    /// The validated mesh (mm).
    pub mesh: Mesh,
    /// Triangles in the file.
    pub triangles_read: usize,
    /// Triangles dropped because two corners were the same vertex (in the file or after welding).
    pub degenerate_dropped: usize,
    /// Vertices merged into a neighbour closer than the weld tolerance.
    pub welded_vertices: usize,
    /// Human-readable warnings and notes (degenerate faces dropped, shells flipped, ...).
    pub warnings: Vec<String>,
}

impl Mesh {
    /// Vertex positions (mm).
    pub fn vertices(&self) -> &[[f64; 3]] {
        &self.vertices
    }

    /// Triangles as vertex indices, counter-clockwise seen from outside.
    pub fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }

    /// For each face and local edge k (vertex k to vertex k+1), the neighbouring face across it.
    pub fn neighbors(&self) -> &[[u32; 3]] {
        &self.neighbors
    }

    /// Number of closed shells (edge-connected components).
    pub fn shell_count(&self) -> usize {
        self.shells
    }

    /// Shell index of every face.
    pub fn shell_of_face(&self) -> &[u32] {
        &self.shell_of_face
    }

    /// The three corner positions of face `f` (mm).
    pub fn triangle(&self, f: usize) -> [[f64; 3]; 3] {
        let [a, b, c] = self.faces[f];
        [
            self.vertices[a as usize],
            self.vertices[b as usize],
            self.vertices[c as usize],
        ]
    }

    /// Axis-aligned bounds `(min, max)` (mm).
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        bounds_of(&self.vertices)
    }

    /// Enclosed volume (mm3) and its centroid (mm): sealed voids subtract.
    pub fn volume_and_centroid(&self) -> (f64, [f64; 3]) {
        let (lo, hi) = self.bounds();
        let o = [
            0.5 * (lo[0] + hi[0]),
            0.5 * (lo[1] + hi[1]),
            0.5 * (lo[2] + hi[2]),
        ];
        // Fixed chunks summed in order: the same digits whatever the thread count (a rayon
        // reduce splits where work stealing happens to, which changes the last digit run to run).
        let partial: Vec<(f64, [f64; 3])> = self
            .faces
            .par_chunks(8192)
            .map(|chunk| {
                chunk.iter().fold((0.0, [0.0; 3]), |acc, f| {
                    let t = [
                        sub(self.vertices[f[0] as usize], o),
                        sub(self.vertices[f[1] as usize], o),
                        sub(self.vertices[f[2] as usize], o),
                    ];
                    let v = det3(t[0], t[1], t[2]) / 6.0;
                    let s = add(add(t[0], t[1]), t[2]);
                    (
                        acc.0 + v,
                        add(acc.1, [v * s[0] / 4.0, v * s[1] / 4.0, v * s[2] / 4.0]),
                    )
                })
            })
            .collect();
        let (v, m) = partial
            .iter()
            .fold((0.0, [0.0; 3]), |a, b| (a.0 + b.0, add(a.1, b.1)));
        if v == 0.0 {
            return (0.0, o);
        }
        (v, [o[0] + m[0] / v, o[1] + m[1] / v, o[2] + m[2] / v])
    }

    /// The same topology with every vertex mapped by `f`, which must preserve orientation
    /// (a rotation, translation or positive scale).
    pub fn map_vertices(&self, f: impl Fn([f64; 3]) -> [f64; 3] + Sync) -> Mesh {
        Mesh {
            vertices: self.vertices.par_iter().map(|&p| f(p)).collect(),
            ..self.clone()
        }
    }

    /// Build and validate a mesh from positions (mm) and triangles, welding identical vertices
    /// only and trusting them to bound their solid (for meshes this crate generates); `source`
    /// names the input in errors. Degenerate triangles (a repeated vertex) are dropped and a set
    /// facing inward as a whole is turned over; both are reported as warnings.
    pub fn from_indexed(
        vertices: Vec<[f64; 3]>,
        faces: Vec<[u32; 3]>,
        source: &Path,
    ) -> Result<(Mesh, Vec<String>)> {
        let (mesh, repairs) = Mesh::build(vertices, faces, source, &BuildOptions::EXACT)?;
        Ok((mesh, repairs.warnings))
    }

    /// Build and validate a mesh from positions (mm) and triangles as `opts` asks: weld vertices
    /// closer than a tolerance, then apply the solid rule (or trust the triangles).
    pub fn build(
        vertices: Vec<[f64; 3]>,
        faces: Vec<[u32; 3]>,
        source: &Path,
        opts: &BuildOptions,
    ) -> Result<(Mesh, Repairs)> {
        let err = |m: String| Error::mesh(source, m);
        let mut repairs = Repairs::default();
        if let Some(i) = vertices
            .iter()
            .position(|p| p.iter().any(|c| !c.is_finite()))
        {
            return Err(err(format!(
                "vertex {i} has a non-finite coordinate (NaN or infinity); re-export the model"
            )));
        }
        let nv = vertices.len() as u32;
        if let Some(i) = faces.iter().position(|f| f.iter().any(|&v| v >= nv)) {
            return Err(err(format!(
                "face {i} refers to a vertex that does not exist ({} vertices)",
                nv
            )));
        }
        if faces.len() > MAX_TRIANGLES {
            return Err(err(format!(
                "{} triangles, more than the {MAX_TRIANGLES} buoyant can index: decimate the mesh",
                faces.len()
            )));
        }
        let (faces, dropped) = drop_degenerate(faces);
        if dropped > 0 {
            repairs.warnings.push(format!(
                "{dropped} degenerate triangle(s) (two corners at the same point) dropped"
            ));
        }
        repairs.degenerate_dropped = dropped;
        if faces.is_empty() {
            return Err(err("contains no usable triangles".into()));
        }
        let (vertices, faces) = weld::weld(vertices, faces, opts.weld_tolerance_mm, &mut repairs);
        if faces.is_empty() {
            return Err(err(format!(
                "welding vertices closer than {:.3e} mm collapsed every triangle: give a smaller \
                 --weld-tolerance",
                opts.weld_tolerance_mm
            )));
        }
        let zero_area = faces
            .par_iter()
            .filter(|f| {
                let t = [
                    vertices[f[0] as usize],
                    vertices[f[1] as usize],
                    vertices[f[2] as usize],
                ];
                cross(sub(t[1], t[0]), sub(t[2], t[0])) == [0.0; 3]
            })
            .count();
        if zero_area > 0 {
            repairs.warnings.push(format!(
                "{zero_area} zero-area triangle(s) with three distinct corners kept (they carry no area)"
            ));
        }
        let matched = match_closed(&vertices, &faces).map_err(err)?;
        let mesh = if opts.check_intersections {
            solid::resolve(
                vertices,
                faces,
                matched,
                opts.union,
                source,
                &mut repairs.warnings,
            )?
        } else {
            if matched.nonmanifold > 0 {
                return Err(err(format!(
                    "mesh is not a 2-manifold: {} edge(s) used by more than two triangles, e.g. \
                     the edge {}",
                    matched.nonmanifold,
                    matched.nonmanifold_example.unwrap_or_default()
                )));
            }
            let mut mesh = Mesh::with_neighbors(vertices, faces, matched.neighbors);
            if mesh.volume_and_centroid().0 < 0.0 {
                turn_over(&mut mesh.faces, &mut mesh.neighbors);
                repairs.warnings.push(INSIDE_OUT.into());
            }
            mesh
        };
        Ok((mesh, repairs))
    }

    /// A mesh from matched faces: labels the shells (faces connected across edges).
    fn with_neighbors(
        vertices: Vec<[f64; 3]>,
        faces: Vec<[u32; 3]>,
        neighbors: Vec<[u32; 3]>,
    ) -> Mesh {
        let (shell_of_face, shells) = shell_labels(&neighbors);
        Mesh::with_shells(vertices, faces, neighbors, shell_of_face, shells)
    }

    /// A mesh from matched faces whose shells are already labelled ([`shell_labels`]).
    fn with_shells(
        vertices: Vec<[f64; 3]>,
        faces: Vec<[u32; 3]>,
        neighbors: Vec<[u32; 3]>,
        shell_of_face: Vec<u32>,
        shells: usize,
    ) -> Mesh {
        Mesh {
            vertices,
            faces,
            neighbors,
            shell_of_face,
            shells,
        }
    }

    /// Write the mesh as binary STL (float32, as every STL is).
    pub fn write_stl(&self, path: &Path) -> Result<()> {
        let tris: Vec<stl_io::Triangle> = (0..self.faces.len())
            .map(|f| {
                let t = self.triangle(f);
                let n = normalize(cross(sub(t[1], t[0]), sub(t[2], t[0])));
                let v = |p: [f64; 3]| stl_io::Vertex::new([p[0] as f32, p[1] as f32, p[2] as f32]);
                stl_io::Triangle {
                    normal: stl_io::Normal::new([n[0] as f32, n[1] as f32, n[2] as f32]),
                    vertices: [v(t[0]), v(t[1]), v(t[2])],
                }
            })
            .collect();
        let mut buf = Vec::with_capacity(84 + 50 * tris.len());
        stl_io::write_stl(&mut buf, tris.iter()).map_err(|e| Error::io(path, e))?;
        crate::util::fsutil::write_atomic(path, &buf)
    }
}

/// Each face's shell (faces connected across matched edges, numbered in order of first face)
/// and how many there are.
fn shell_labels(neighbors: &[[u32; 3]]) -> (Vec<u32>, usize) {
    let mut dsu = Dsu::new(neighbors.len());
    for (f, nb) in neighbors.iter().enumerate() {
        for &g in nb {
            if g != u32::MAX {
                dsu.union(f as u32, g);
            }
        }
    }
    dsu.labels()
}

/// Every triangle turned over, `neighbors` (per face and local edge) kept in step.
fn turn_over(faces: &mut [[u32; 3]], neighbors: &mut [[u32; 3]]) {
    for (f, n) in faces.iter_mut().zip(neighbors.iter_mut()) {
        let [a, b, c] = *f;
        *f = [a, c, b];
        // Edges (a,b),(b,c),(c,a) become (a,c),(c,b),(b,a): local edge 0 is old 2, 1 is old 1,
        // 2 is old 0.
        let [n0, n1, n2] = *n;
        *n = [n2, n1, n0];
    }
}

/// The vertices some triangle uses, renumbered in order, and how many were left out. Indices out
/// of range are kept out of range, for [`Mesh::build`] to report.
fn drop_unused(
    vertices: Vec<[f64; 3]>,
    mut faces: Vec<[u32; 3]>,
) -> (Vec<[f64; 3]>, Vec<[u32; 3]>, usize) {
    let n = vertices.len();
    let mut index = vec![u32::MAX; n];
    for &v in faces.iter().flatten() {
        if (v as usize) < n {
            index[v as usize] = 0;
        }
    }
    let mut kept = Vec::with_capacity(n);
    for (v, p) in vertices.into_iter().enumerate() {
        if index[v] == 0 {
            index[v] = kept.len() as u32;
            kept.push(p);
        }
    }
    let unused = n - kept.len();
    if unused > 0 {
        for f in &mut faces {
            for v in f.iter_mut() {
                if (*v as usize) < n {
                    *v = index[*v as usize];
                } else {
                    *v = u32::MAX;
                }
            }
        }
    }
    (kept, faces, unused)
}

/// Read a mesh file (STL binary/ASCII, OBJ, PLY or 3MF), convert it to millimetres (from
/// `--units`, or the unit a 3MF declares), weld close vertices, validate it and union
/// intersecting shells, as `opts` asks.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<LoadedMesh> {
    // Flags first: a bad tolerance must not wait for a 2 GB file to be read.
    if !(0.0..=MAX_WELD_TOLERANCE).contains(&opts.weld_tolerance) {
        return Err(Error::Invalid(format!(
            "--weld-tolerance {} must be a fraction of the bounding-box diagonal from 0 to \
             {MAX_WELD_TOLERANCE} (e.g. 1e-6, or 0 for exact)",
            opts.weld_tolerance
        )));
    }
    let raw = read::read(path, opts.max_file_bytes)?;
    let mut notes = raw.notes;
    // A 3MF states its unit and its positions arrive in mm: --units must not scale them again.
    let k = match raw.declared_unit {
        Some(u) => {
            if opts.units != Units::Mm {
                notes.push(format!(
                    "--units ignored: the file declares its unit ({})",
                    u.name
                ));
            }
            1.0
        }
        None => opts.units.mm_per_unit(),
    };
    let vertices: Vec<[f64; 3]> = raw
        .positions
        .into_iter()
        .map(|p| [p[0] * k, p[1] * k, p[2] * k])
        .collect();
    // Vertices no triangle uses (common in exports) must not move the lowest point or widen the
    // diagonal the weld tolerance scales with.
    let (vertices, faces, unused) = drop_unused(vertices, raw.faces);
    if unused > 0 {
        notes.push(format!("{unused} vertex(es) used by no triangle ignored"));
    }
    let (lo, hi) = bounds_of(&vertices);
    let diagonal = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
    let build = BuildOptions {
        weld_tolerance_mm: if diagonal.is_finite() {
            opts.weld_tolerance * diagonal
        } else {
            0.0
        },
        check_intersections: true,
        union: opts.union,
    };
    let (mesh, mut repairs) = Mesh::build(vertices, faces, path, &build)?;
    let mut warnings = notes;
    warnings.append(&mut repairs.warnings);
    Ok(LoadedMesh {
        mesh,
        triangles_read: raw.triangles_read,
        // The reader drops (and counts) those it sees as it goes; build, those welding makes.
        degenerate_dropped: raw.degenerate_dropped + repairs.degenerate_dropped,
        welded_vertices: repairs.welded_vertices,
        warnings,
    })
}

pub(crate) fn bounds_of(v: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in v {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

pub(crate) fn det3(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    let x = cross(b, c);
    a[0] * x[0] + a[1] * x[1] + a[2] * x[2]
}

pub(crate) fn normalize(a: [f64; 3]) -> [f64; 3] {
    let l = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    if l == 0.0 {
        a
    } else {
        [a[0] / l, a[1] / l, a[2] / l]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Unit cube [0,1]^3 with outward faces.
    pub(crate) fn cube(o: [f64; 3], s: f64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let mut v = Vec::new();
        for i in 0..8 {
            v.push([
                o[0] + s * (i & 1) as f64,
                o[1] + s * ((i >> 1) & 1) as f64,
                o[2] + s * ((i >> 2) & 1) as f64,
            ]);
        }
        let f = vec![
            [0, 2, 1],
            [1, 2, 3], // z = 0
            [4, 5, 6],
            [5, 7, 6], // z = 1
            [0, 1, 4],
            [1, 5, 4], // y = 0
            [2, 6, 3],
            [3, 6, 7], // y = 1
            [0, 4, 2],
            [2, 4, 6], // x = 0
            [1, 3, 5],
            [3, 7, 5], // x = 1
        ];
        (v, f)
    }

    #[test]
    fn file_sizes_parse_with_binary_suffixes() {
        assert_eq!(parse_file_size("2G").unwrap(), DEFAULT_MAX_FILE_BYTES);
        assert_eq!(parse_file_size("1.5k").unwrap(), 1536);
        assert_eq!(parse_file_size(" 100 ").unwrap(), 100);
        for bad in ["", "0", "0.5", "-1M", "3X", "G", "1e30G"] {
            assert!(parse_file_size(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn cube_is_valid_with_unit_volume() {
        let (v, f) = cube([0.0; 3], 1.0);
        let (m, w) = Mesh::from_indexed(v, f, Path::new("cube")).unwrap();
        assert!(w.is_empty(), "{w:?}");
        let (vol, c) = m.volume_and_centroid();
        assert!((vol - 1.0).abs() < 1e-12);
        assert!(c.iter().all(|x| (x - 0.5).abs() < 1e-12));
        assert_eq!(m.shell_count(), 1);
    }

    #[test]
    fn inside_out_cube_is_flipped() {
        let (v, mut f) = cube([0.0; 3], 1.0);
        for t in &mut f {
            t.swap(1, 2);
        }
        let (m, w) = Mesh::from_indexed(v, f, Path::new("cube")).unwrap();
        assert!(w[0].contains("inside-out"), "{w:?}");
        assert!((m.volume_and_centroid().0 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn nested_shells_follow_the_winding_rule() {
        let loaded = BuildOptions {
            weld_tolerance_mm: 0.0,
            check_intersections: true,
            union: true,
        };
        let nested = |inward: bool| {
            let (mut v, mut f) = cube([0.0; 3], 3.0);
            let (v2, f2) = cube([1.0; 3], 1.0);
            let off = v.len() as u32;
            v.extend(v2);
            f.extend(f2.iter().map(|t| {
                let t = [t[0] + off, t[1] + off, t[2] + off];
                if inward { [t[0], t[2], t[1]] } else { t }
            }));
            Mesh::build(v, f, Path::new("box"), &loaded).unwrap()
        };
        // Facing inward it is a void; facing outward it is solid inside solid (winding 2).
        let (m, r) = nested(true);
        assert_eq!((m.shell_count(), r.warnings.len()), (2, 0));
        assert!((m.volume_and_centroid().0 - 26.0).abs() < 1e-9);
        let (m, r) = nested(false);
        assert_eq!(m.shell_count(), 1);
        assert!((m.volume_and_centroid().0 - 27.0).abs() < 1e-9);
        assert!(
            r.warnings[0].contains("1 of 2 shells bound no solid"),
            "{:?}",
            r.warnings
        );
        let no_union = BuildOptions {
            union: false,
            ..loaded
        };
        let (mut v, mut f) = cube([0.0; 3], 3.0);
        let (v2, f2) = cube([1.0; 3], 1.0);
        v.extend(v2);
        f.extend(f2.iter().map(|t| t.map(|x| x + 8)));
        let e = Mesh::build(v, f, Path::new("box.stl"), &no_union).unwrap_err();
        assert!(e.to_string().contains("--no-union"), "{e}");
    }

    #[test]
    fn open_mesh_is_rejected_with_an_example_edge() {
        let (v, mut f) = cube([0.0; 3], 1.0);
        f.pop();
        let e = Mesh::from_indexed(v, f, Path::new("open.stl"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("open.stl") && e.contains("not closed") && e.contains("3 boundary edge"),
            "{e}"
        );
    }

    #[test]
    fn misoriented_face_is_rejected() {
        let (v, mut f) = cube([0.0; 3], 1.0);
        f[0].swap(1, 2);
        let e = Mesh::from_indexed(v, f, Path::new("x.stl"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("inconsistent orientation"), "{e}");
    }

    #[test]
    fn degenerate_faces_are_dropped_and_counted() {
        let (v, mut f) = cube([0.0; 3], 1.0);
        f.push([0, 0, 1]);
        let (_, w) = Mesh::from_indexed(v, f, Path::new("x.stl")).unwrap();
        assert!(w[0].starts_with("1 degenerate"), "{w:?}");
    }

    #[test]
    fn winding_counts_shared_edges_once() {
        let (v, f) = cube([0.0; 3], 1.0);
        let (m, _) = Mesh::from_indexed(v, f, Path::new("c")).unwrap();
        let tris: Vec<[[f64; 3]; 3]> = (0..m.faces().len()).map(|i| m.triangle(i)).collect();
        // The vertical line through the face diagonal hits shared edges exactly.
        for (p, w) in [
            ([0.5, 0.5, 0.5], 1),
            ([0.25, 0.75, 0.5], 1),
            ([0.5, 0.5, 1.5], 0),
            ([1.5, 0.5, 0.5], 0),
        ] {
            assert_eq!(exact::winding_number(tris.iter(), p), w, "{p:?}");
            assert_eq!(exact::winding_number_below(tris.iter(), p), w, "{p:?}");
        }
    }
}
