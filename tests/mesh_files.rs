//! Reading mesh files that are hostile, mislabelled or messy: each is refused quickly with a
//! message naming the file and the fix (or read, with a note), never a hang, a crash or a huge
//! allocation. The hostile files are made sparse (`File::set_len`), never written out.

mod common;

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

use buoyant::mesh::shapes::cuboid;
use buoyant::mesh::{LoadOptions, load};
use common::{bin, data};

/// Longest a run may take before it counts as hung (a hang guard, not a speed test).
const HANG: Duration = Duration::from_secs(20);

/// Run buoyant with `args`, killing it (and failing) after [`HANG`].
fn run(args: &[&str]) -> Output {
    let mut child = bin()
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run buoyant");
    let drain = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut v = Vec::new();
            let _ = r.read_to_end(&mut v);
            v
        })
    };
    let out = drain(Box::new(child.stdout.take().unwrap()));
    let err = drain(Box::new(child.stderr.take().unwrap()));
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > HANG {
            let _ = child.kill();
            let _ = child.wait();
            panic!("buoyant {args:?} hung: killed after {HANG:?}");
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    Output {
        status,
        stdout: out.join().unwrap(),
        stderr: err.join().unwrap(),
    }
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `buoyant analyze FILE --json` on a path.
fn analyze(file: &Path) -> Output {
    run(&[
        "analyze",
        file.to_str().unwrap(),
        "--waterline",
        "0.5",
        "--json",
    ])
}

/// Analyzing `file` exits 1 with a message naming the file and holding every needle.
fn refused(file: &Path, needles: &[&str]) -> String {
    let o = analyze(file);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{}: {e}", file.display());
    let name = file.file_name().unwrap().to_str().unwrap();
    assert!(e.contains(name), "message does not name {name}: {e}");
    for n in needles {
        assert!(e.contains(n), "expected {n:?} in: {e}");
    }
    e
}

/// Analyzing `file` succeeds; its JSON report and the warnings printed.
fn read_fine(file: &Path) -> (serde_json::Value, String) {
    let o = analyze(file);
    assert!(o.status.success(), "{}: {}", file.display(), stderr(&o));
    (serde_json::from_slice(&o.stdout).unwrap(), stderr(&o))
}

/// A binary STL header (80 bytes, then the triangle count).
fn header(n: u32) -> Vec<u8> {
    let mut h = vec![0u8; 80];
    h.extend(n.to_le_bytes());
    h
}

/// Write `bytes` to `dir/name`, then make the file `len` bytes long (sparse).
fn sparse(dir: &Path, name: &str, bytes: &[u8], len: u64) -> PathBuf {
    let p = dir.join(name);
    let mut f = std::fs::File::create(&p).unwrap();
    f.write_all(bytes).unwrap();
    f.set_len(len).unwrap();
    p
}

fn write(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// The unit cube as OBJ text: quads, 1-based absolute indices.
const CUBE_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\n\
                        f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";

/// The corners of a box with the given x, y, z ranges, and its outward triangles.
fn box_mesh(x: [f64; 2], y: [f64; 2], z: [f64; 2]) -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
    let s = cuboid([x[0], y[0], z[0]], [x[1], y[1], z[1]]);
    let f = s.faces.iter().map(|t| t.map(|c| c as usize)).collect();
    (s.vertices, f)
}

fn ascii_stl(name: &str, v: &[[String; 3]], f: &[[usize; 3]]) -> String {
    let mut s = format!("solid {name}\n");
    for t in f {
        s += "  facet normal 0 0 0\n    outer loop\n";
        for &i in t {
            s += &format!("      vertex {} {} {}\n", v[i][0], v[i][1], v[i][2]);
        }
        s += "    endloop\n  endfacet\n";
    }
    s + &format!("endsolid {name}\n")
}

#[test]
fn sparse_2gib_file_announcing_100m_triangles_is_truncated_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let f = sparse(dir.path(), "huge.stl", &header(100_000_000), 2 << 30);
    refused(
        &f,
        &["truncated", "100000000 triangles", "2147483648 bytes"],
    );
}

#[test]
fn files_over_the_size_limit_are_refused_before_reading() {
    let dir = tempfile::tempdir().unwrap();
    let n = 100_000_000u64;
    let f = sparse(dir.path(), "zeros.stl", &header(n as u32), 84 + 50 * n);
    refused(&f, &["--max-file-size", "2.0 GiB", "5000000084 bytes"]);
    // The limit is the caller's: a small one refuses a small file, naming the limit.
    let cube = data("cube_unit.stl");
    let opts = LoadOptions {
        max_file_bytes: 100,
        ..Default::default()
    };
    let e = load(&cube, &opts).unwrap_err().to_string();
    assert!(
        e.contains("cube_unit.stl") && e.contains("--max-file-size") && e.contains("100 bytes"),
        "{e}"
    );
}

#[test]
fn solid_followed_by_a_gibibyte_of_zeros_is_binary_not_text() {
    let dir = tempfile::tempdir().unwrap();
    let f = sparse(dir.path(), "solidzeros.stl", b"solid x", 7 + (1 << 30));
    let e = refused(&f, &["'solid'", "binary data"]);
    assert!(e.len() < 600, "message too long: {} bytes", e.len());
}

#[cfg(unix)]
#[test]
fn devices_fifos_directories_and_sockets_are_refused_without_reading() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let zero = d.join("zero.stl");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    refused(
        &zero,
        &["character device", "/dev/zero", "not a regular file"],
    );

    let fifo = d.join("pipe.stl");
    let ok = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(ok.success());
    // Opening a FIFO would block until a writer comes: it must be refused before that.
    refused(&fifo, &["FIFO", "not a regular file"]);

    let sub = d.join("folder.obj");
    std::fs::create_dir(&sub).unwrap();
    refused(&sub, &["directory"]);

    let sock = d.join("sock.stl");
    let _listener = std::os::unix::net::UnixListener::bind(&sock).unwrap();
    refused(&sock, &["socket"]);
}

#[test]
fn content_beats_a_wrong_extension() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    refused(
        &write(d, "really_obj.stl", CUBE_OBJ),
        &["OBJ text", "rename it to .obj"],
    );
    let binary = std::fs::read(data("cube_unit.stl")).unwrap();
    refused(
        &write(d, "really_stl.obj", &binary),
        &["binary STL", "12 triangles", "rename it to .stl"],
    );
    let (v, f) = box_mesh([0.0, 1.0], [0.0, 1.0], [0.0, 1.0]);
    let v: Vec<[String; 3]> = v.iter().map(|p| p.map(|c| c.to_string())).collect();
    refused(
        &write(d, "ascii.obj", ascii_stl("c", &v, &f)),
        &["ASCII STL", "rename it to .stl"],
    );
    let ply = "ply\nformat ascii 1.0\nelement vertex 8\n";
    refused(&write(d, "model.stl", ply), &["PLY", "'ply'"]);
    refused(&write(d, "model.obj", ply), &["not OBJ", "PLY"]);
}

#[test]
fn utf16_text_is_named_with_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let le: Vec<u8> = CUBE_OBJ
        .encode_utf16()
        .flat_map(|u| u.to_le_bytes())
        .collect();
    let be: Vec<u8> = CUBE_OBJ
        .encode_utf16()
        .flat_map(|u| u.to_be_bytes())
        .collect();
    let bom = [&[0xFF, 0xFE][..], &le].concat();
    for (name, bytes) in [
        ("le.obj", &le),
        ("be.obj", &be),
        ("bom.obj", &bom),
        ("bom.stl", &bom),
    ] {
        refused(&write(d, name, bytes), &["UTF-16", "save it as UTF-8"]);
    }
}

#[test]
fn obj_with_a_byte_order_mark_crlf_and_comments_reads() {
    let dir = tempfile::tempdir().unwrap();
    // A DOS end-of-file mark (Ctrl-Z) ends the text.
    let text = format!(
        "\u{FEFF}# exported\r\n{}\u{1A}",
        CUBE_OBJ.replace('\n', "\r\n")
    );
    let (v, _) = read_fine(&write(dir.path(), "bom.obj", text));
    assert_eq!(v["triangles"], 12);
    assert!((v["material_volume_mm3"].as_f64().unwrap() - 1.0).abs() < 1e-12);
}

#[test]
fn obj_lines_and_points_are_ignored_with_one_note_each() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!("{CUBE_OBJ}l 1 2 3\nl 4 5\nl 6 7\np 1 2\ncstype bspline\ncurv 0 1 1 2\n");
    let (v, err) = read_fine(&write(dir.path(), "lines.obj", text));
    assert_eq!(v["triangles"], 12);
    assert!(
        err.contains("OBJ: 3 line element(s) (l) ignored: only faces make a solid"),
        "{err}"
    );
    assert!(err.contains("OBJ: 1 point element(s) (p) ignored"), "{err}");
    assert!(
        err.contains("2 statement(s)") && err.contains("'cstype'"),
        "{err}"
    );
    assert_eq!(err.matches("line element").count(), 1, "{err}");
    // Lines alone make no solid, and the message says why.
    refused(
        &write(dir.path(), "only_lines.obj", "v 0 0 0\nv 1 0 0\nl 1 2\n"),
        &["contains no faces", "1 line element(s)"],
    );
}

#[test]
fn obj_reference_forms_polygons_objects_and_continuations_read() {
    let dir = tempfile::tempdir().unwrap();
    // Two objects sharing one global vertex list; every reference form; negative indices; a
    // continued line; vertex weights and colours; a face before the vertices it uses.
    let text = "mtllib cube.mtl\no bottom_and_top\nf 1/1 3/2 4/3 2/4\n\
                v 0 0 0\nv 1 0 0 1.0\nv 0 1 0 0.5 0.5 0.5\nv 1 1 0\nv 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\n\
                vt 0 0\nvn 0 0 1\ns off\nusemtl wood\n\
                f -4//1 -3//1 -1//1 -2//1 # top\n\
                g sides\nf 1/1/1 2/2/1 6/3/1 5/4/1\nf 3 7 \\\n 8 4\no other\nf 1 5 7 3\nf 2 4 8 6\n";
    let (v, err) = read_fine(&write(dir.path(), "forms.obj", text));
    assert_eq!(v["triangles"], 12, "{err}");
    assert_eq!(v["vertices"], 8);
    assert!((v["material_volume_mm3"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    assert!(!err.contains("warning"), "{err}");
    // A hexagon is fanned into 4 triangles (a hexagonal prism: 2 x 4 + 6 x 2 = 20).
    let mut hex = String::new();
    for z in [0.0, 1.0] {
        for k in 0..6 {
            let a = k as f64 * std::f64::consts::PI / 3.0;
            hex += &format!("v {} {} {z}\n", a.cos(), a.sin());
        }
    }
    hex += "f 6 5 4 3 2 1\nf 7 8 9 10 11 12\n";
    for k in 0..6 {
        let (a, b) = (k + 1, (k + 1) % 6 + 1);
        hex += &format!("f {a} {b} {} {}\n", b + 6, a + 6);
    }
    let (v, err) = read_fine(&write(dir.path(), "hex.obj", hex));
    assert_eq!(v["triangles"], 20, "{err}");
}

#[test]
fn obj_errors_carry_line_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases: [(&str, String, &[&str]); 7] = [
        (
            "range.obj",
            format!("{CUBE_OBJ}f 1 2 99\n"),
            &["line 15", "face vertex 99", "8 vertices"],
        ),
        (
            "zero.obj",
            format!("{CUBE_OBJ}f 0 1 2\n"),
            &["line 15", "start at 1"],
        ),
        (
            "back.obj",
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n".into(),
            &["line 4", "-4", "3 defined so far"],
        ),
        (
            "word.obj",
            "v 0 0 0\n\nv 1 0 x1\n".into(),
            &["line 3", "'x1'", "not a number"],
        ),
        (
            "nan.obj",
            "v 0 0 0\nv nan 0 0\n".into(),
            &["line 2", "not finite"],
        ),
        (
            "short.obj",
            "v 0 0 0\nv 1 0\n".into(),
            &["line 2", "needs x y z"],
        ),
        (
            "two.obj",
            format!("{CUBE_OBJ}f 1 2\n"),
            &["line 15", "at least 3"],
        ),
    ];
    for (name, text, needles) in cases {
        refused(&write(d, name, text), needles);
    }
    let e = refused(
        &write(d, "badref.obj", format!("{CUBE_OBJ}f 1 a/2 3\n")),
        &["line 15", "'a/2'"],
    );
    assert!(e.contains("v/vt/vn"), "{e}");
}

#[test]
fn long_bad_tokens_and_lines_are_cut_short() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let token = "9".repeat(10) + &"x".repeat(60_000);
    let e = refused(
        &write(d, "token.obj", format!("v 0 0 0\nv 1 1 {token}\n")),
        &["line 2", "not a number", "(60010 bytes)"],
    );
    assert!(e.len() < 300, "message {} bytes: {e}", e.len());
    let e = refused(
        &write(
            d,
            "line.obj",
            format!("v 0 0 0\nv 1 1 1 {}\n", "1 ".repeat(40_000)),
        ),
        &["line 2", "longer than 64 KiB", "not a text mesh file"],
    );
    assert!(e.len() < 300, "{e}");
    let e = refused(
        &write(d, "line.stl", format!("solid x\n{}\n", "a".repeat(100_000))),
        &["line 2", "longer than 64 KiB"],
    );
    assert!(e.len() < 300, "{e}");
}

/// Coordinates that need all 17 significant digits (none is an f32).
fn digits17() -> ([f64; 2], [f64; 2], [f64; 2]) {
    let x = [0.1 + 0.2, 1.0 + f64::EPSILON];
    let y = [-0.123_456_789_012_345_68, std::f64::consts::E];
    let z = [1.234_567_890_123_456_7e-3, std::f64::consts::PI];
    for c in x.iter().chain(&y).chain(&z) {
        assert_ne!(*c as f32 as f64, *c);
    }
    (x, y, z)
}

/// The positions `file` loads (exact welding only), and the cube's corners as the file spells
/// them parsed by Rust's f64 parser, both sorted by bits.
fn loaded_and_expected(file: &Path, text: &[[String; 3]]) -> (Vec<[u64; 3]>, Vec<[u64; 3]>) {
    let opts = LoadOptions {
        weld_tolerance: 0.0,
        ..Default::default()
    };
    let m = load(file, &opts).unwrap();
    let mut got: Vec<[u64; 3]> = m
        .mesh
        .vertices()
        .iter()
        .map(|p| p.map(f64::to_bits))
        .collect();
    let mut want: Vec<[u64; 3]> = text
        .iter()
        .map(|p| p.clone().map(|s| s.parse::<f64>().unwrap().to_bits()))
        .collect();
    got.sort();
    want.sort();
    (got, want)
}

#[test]
fn obj_and_ascii_stl_coordinates_are_read_as_f64_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let (x, y, z) = digits17();
    let (v, f) = box_mesh(x, y, z);
    // 17 significant digits, as exporters that keep doubles write them.
    let text: Vec<[String; 3]> = v.iter().map(|p| p.map(|c| format!("{c:.16e}"))).collect();
    let mut obj = String::new();
    for p in &text {
        obj += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for t in &f {
        obj += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    let obj = write(dir.path(), "digits.obj", obj);
    let (got, want) = loaded_and_expected(&obj, &text);
    assert_eq!(got, want);
    let stl = write(dir.path(), "digits.stl", ascii_stl("d", &text, &f));
    let (got, want) = loaded_and_expected(&stl, &text);
    assert_eq!(got, want);
}

#[test]
fn ascii_stl_is_tolerant_of_case_whitespace_and_several_solids() {
    let dir = tempfile::tempdir().unwrap();
    let (v, f) = box_mesh([0.0, 1.0], [0.0, 1.0], [0.0, 1.0]);
    let a: Vec<[String; 3]> = v.iter().map(|p| p.map(|c| c.to_string())).collect();
    let b: Vec<[String; 3]> = v
        .iter()
        .map(|p| p.map(|c| format!("{:e}", c + 3.0)))
        .collect();
    let text = ascii_stl("a", &a, &f).to_uppercase().replace("  ", "\t \t")
        + "\r\n\r\n"
        + &ascii_stl("b", &b, &f).replace('\n', "\r\n");
    let (v, err) = read_fine(&write(dir.path(), "two.stl", text));
    assert_eq!(v["triangles"], 24);
    assert_eq!(v["shells"], 2);
    assert!((v["material_volume_mm3"].as_f64().unwrap() - 2.0).abs() < 1e-12);
    assert!(!err.contains("warning"), "{err}");
    // No endsolid: read, with a note.
    let cut = ascii_stl("a", &a, &f).replace("endsolid a\n", "");
    let (_, err) = read_fine(&write(dir.path(), "noend.stl", cut));
    assert!(err.contains("without 'endsolid'"), "{err}");
}

#[test]
fn ascii_stl_errors_carry_line_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (v, f) = box_mesh([0.0, 1.0], [0.0, 1.0], [0.0, 1.0]);
    let a: Vec<[String; 3]> = v.iter().map(|p| p.map(|c| c.to_string())).collect();
    let good = ascii_stl("a", &a, &f);
    let lines: Vec<&str> = good.lines().collect();
    // Cut inside the 3rd facet (lines 2-8 are the first facet).
    let cut = lines[..17].join("\n");
    refused(
        &write(d, "cut.stl", cut),
        &["truncated", "line 17", "line 16"],
    );
    let bad = good.replacen("vertex 0 0 0", "vertex 0 0", 1);
    refused(
        &write(d, "two.stl", bad),
        &["line 4", "ASCII STL", "found 2"],
    );
    let bad = good.replacen("vertex 0 0 0", "vertex 0 0 1e999", 1);
    refused(&write(d, "inf.stl", bad), &["line 4", "not finite"]);
    let bad = good.replacen("endloop", "endlop", 1);
    refused(
        &write(d, "typo.stl", bad),
        &["line 7", "'endlop'", "'vertex' or 'endloop'"],
    );
    // A NUL near the start is seen at once; one further in stops the line reader there.
    let mut bin = good.clone().into_bytes();
    bin[200] = 0;
    refused(&write(d, "nul.stl", bin), &["binary data", "byte 200"]);
    let mut bin = good.into_bytes();
    let at = bin.len() - 30;
    bin[at] = 1;
    refused(&write(d, "late.stl", bin), &["binary byte 0x01", "line 84"]);
    refused(
        &write(d, "nofacet.stl", "solid empty\nendsolid empty\n"),
        &["contains no triangles"],
    );
}

#[test]
fn binary_stl_edge_cases_keep_their_messages() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cube = std::fs::read(data("cube_unit.stl")).unwrap();
    refused(&write(d, "zero.stl", header(0)), &["contains no triangles"]);
    refused(&write(d, "empty.stl", b""), &["file is empty"]);
    refused(&write(d, "empty.obj", b""), &["file is empty"]);
    refused(
        &write(d, "cut.stl", &cube[..cube.len() - 1]),
        &["truncated", "12 triangles"],
    );
    refused(
        &write(d, "short.stl", &cube[..50]),
        &["truncated", "84-byte header"],
    );
    // A header starting with "solid", truncated: named as binary, and as truncated.
    let mut solid = cube.clone();
    solid[..6].copy_from_slice(b"solid ");
    refused(
        &write(d, "solidcut.stl", &solid[..600]),
        &["binary", "truncated"],
    );
    // Extra bytes after the announced triangles are ignored, with a note.
    let mut long = cube.clone();
    long.extend([0u8; 7]);
    let (v, err) = read_fine(&write(d, "long.stl", long));
    assert_eq!(v["triangles"], 12);
    assert!(err.contains("7 bytes after the 12 triangles"), "{err}");
    // A NaN is found, by triangle.
    let mut nan = cube;
    let o = 84 + 50 * 5 + 12 + 4;
    nan[o..o + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    refused(&write(d, "nan.stl", nan), &["triangle 5", "non-finite"]);
}

#[test]
fn upper_case_extensions_read() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "CUBE.OBJ", CUBE_OBJ);
    let (v, _) = read_fine(&f);
    assert_eq!(v["triangles"], 12);
}
