//! Helpers shared by the integration tests: the binary runner, job and G-code generators, test
//! meshes, and small independent geometry checks on the polygons the binary writes.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use buoyant::layout::job::{Job, JobPart, Polyline, Sheet};
use buoyant::mesh::shapes::{Soup, cuboid};
use buoyant::util::geom2d::{Polygon, ring_contains};

/// A square ring (mm).
pub fn square(x: f64, y: f64, s: f64) -> Polyline {
    Polyline {
        points: vec![[x, y], [x + s, y], [x + s, y + s], [x, y + s]],
        closed: true,
    }
}

/// A job of `n` small parts in a grid on one 200 x 150 mm sheet, each with a label, a hole and an outline.
pub fn grid_job(n: usize) -> Job {
    let parts = (0..n)
        .map(|i| {
            let (x, y) = (5.0 + (i % 8) as f64 * 24.0, 5.0 + (i / 8) as f64 * 24.0);
            // A many-sided outline, like a sliced layer's.
            let outer = Polyline {
                points: (0..48)
                    .map(|k| {
                        let a = k as f64 / 48.0 * std::f64::consts::TAU;
                        [x + 10.0 + 9.5 * a.cos(), y + 10.0 + 9.5 * a.sin()]
                    })
                    .collect(),
                closed: true,
            };
            JobPart {
                id: format!("P{i}"),
                nest_depth: 0,
                engrave: vec![Polyline {
                    points: vec![
                        [x + 6.0, y + 14.0],
                        [x + 9.0, y + 16.0],
                        [x + 12.0, y + 14.0],
                    ],
                    closed: false,
                }],
                score: vec![Polyline {
                    points: vec![[x + 4.0, y + 10.0], [x + 16.0, y + 10.0]],
                    closed: false,
                }],
                inner: vec![square(x + 8.0, y + 5.0, 4.0)],
                outer: vec![outer],
            }
        })
        .collect();
    Job {
        name: "grid".into(),
        material: "plywood-3mm".into(),
        sheets: vec![Sheet {
            index: 1,
            width_mm: 200.0,
            height_mm: 150.0,
            parts,
        }],
    }
}

/// A G-code file of `n` short moves (zig-zag, 0.3-0.6 mm) with a proper header and footer.
pub fn short_lines(n: usize) -> String {
    let mut s =
        String::from("; generated short lines\nG21 G90 G17 G94\nM5 S0\nM4 S0\nG0 X10 Y10\n");
    s += "G1 X10.3 Y10.2 F3000 S600\n";
    for i in 0..n {
        let x = 10.0 + (i % 400) as f64 * 0.3;
        let y = 10.0 + (i / 400) as f64 * 0.5 + if i % 2 == 0 { 0.2 } else { 0.0 };
        s += &format!("G1 X{x:.3} Y{y:.3}\n");
    }
    s += "M9 M5 S0\nG0 X0 Y0\nM2\n";
    s
}

/// The buoyant binary.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_buoyant"))
}

/// Run buoyant with `args` in `dir`.
pub fn run(dir: &Path, args: &[&str]) -> Output {
    bin()
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run buoyant")
}

/// Stderr as text.
pub fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Stdout as text.
pub fn out(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A shipped test mesh.
pub fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// Run buoyant with `args` in the current folder.
pub fn run_here(args: &[&str]) -> Output {
    bin().args(args).output().expect("run buoyant")
}

/// Write a box of `size` (mm) with a corner at the origin as STL; returns its path.
pub fn write_box(dir: &Path, name: &str, size: [f64; 3]) -> String {
    let p = dir.join(name);
    cuboid([0.0; 3], size)
        .into_mesh()
        .unwrap()
        .write_stl(&p)
        .unwrap();
    p.to_string_lossy().into_owned()
}

/// Distance from `p` to the segment `a`-`b` (mm).
pub fn seg_dist(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p[0] - a[0] - t * dx).powi(2) + (p[1] - a[1] - t * dy).powi(2)).sqrt()
}

/// Distance from `p` to the boundary of a multipolygon (mm).
pub fn boundary_dist(p: [f64; 2], mp: &[Polygon]) -> f64 {
    let mut d = f64::INFINITY;
    for poly in mp {
        for r in std::iter::once(&poly.outer).chain(&poly.holes) {
            for i in 0..r.len() {
                d = d.min(seg_dist(p, r[i], r[(i + 1) % r.len()]));
            }
        }
    }
    d
}

/// Whether `p` lies inside a multipolygon (inside an outer ring, outside its holes).
pub fn inside(p: [f64; 2], mp: &[Polygon]) -> bool {
    mp.iter().any(|poly| {
        ring_contains(&poly.outer, p) && !poly.holes.iter().any(|h| ring_contains(h, p))
    })
}

/// A multipolygon as written to design.json.
pub fn polys(v: &serde_json::Value) -> Vec<Polygon> {
    serde_json::from_value(v.clone()).unwrap()
}

/// Area (mm2, unsigned) and centroid (mm) of a ring.
pub fn ring_area_centroid(r: &[[f64; 2]]) -> (f64, [f64; 2]) {
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for k in 0..r.len() {
        let (p, q) = (r[k], r[(k + 1) % r.len()]);
        let w = p[0] * q[1] - q[0] * p[1];
        a += w;
        cx += (p[0] + q[0]) * w;
        cy += (p[1] + q[1]) * w;
    }
    (a.abs() / 2.0, [cx / (3.0 * a), cy / (3.0 * a)])
}

/// Write `bytes` to `name` in `dir`; returns the file's path.
pub fn write_file(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> String {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p.to_string_lossy().into_owned()
}

/// The JSON object a successful run printed on stdout.
pub fn json(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "failed: {}", err(o));
    serde_json::from_slice(&o.stdout).expect("stdout is one JSON object")
}

/// Designs `stl` with the real binary into `out` (2 mm pixels, no verify) at `waterline`, and reads
/// the design back.
pub fn design_of(stl: &Path, waterline: &str, out: &Path) -> buoyant::design::DesignFile {
    let o = run_here(&[
        "design",
        stl.to_str().unwrap(),
        "--waterline",
        waterline,
        "--pixel",
        "2",
        "--no-verify",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "design failed: {}", err(&o));
    buoyant::verify::read_design(out).unwrap()
}

/// The soup as an ASCII STL exactly as given (shortest round-trip digits, so f64 positions
/// survive): no validation, no re-orientation.
pub fn soup_ascii_stl(s: &Soup) -> String {
    let mut t = String::from("solid t\n");
    for f in &s.faces {
        t.push_str(" facet normal 0 0 0\n  outer loop\n");
        for &v in f {
            let p = s.vertices[v as usize];
            t.push_str(&format!("   vertex {:e} {:e} {:e}\n", p[0], p[1], p[2]));
        }
        t.push_str("  endloop\n endfacet\n");
    }
    t.push_str("endsolid t\n");
    t
}

/// The soup as a binary STL (f32, as most downloads are), exactly as given.
pub fn soup_binary_stl(s: &Soup) -> Vec<u8> {
    let tris: Vec<[[f32; 3]; 3]> = s
        .faces
        .iter()
        .map(|f| f.map(|v| s.vertices[v as usize].map(|c| c as f32)))
        .collect();
    binary_stl(&tris)
}

/// A binary STL of `tris` (corners in mm, f32 by format), normals and attributes zero.
pub fn binary_stl(tris: &[[[f32; 3]; 3]]) -> Vec<u8> {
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
