//! The 3MF and PLY readers and the content sniffing, through the real binary (`buoyant analyze
//! FILE --json`) on files made here: exact volumes for cubes in every unit, build items and
//! nested components with transforms, mirrors, ZIP bombs and missing parts, PLY in all three
//! encodings, files whose extension lies, and a file of degenerate triangles refused in bounded
//! memory.

mod common;

use std::io::{Cursor, Write};
use std::path::Path;
use std::process::Output;

use buoyant::mesh::shapes::cuboid;
use common::{err, json, run_here, write_file};
use zip::write::SimpleFileOptions;

/// `buoyant analyze FILE --json` (extra flags after).
fn analyze(file: &str, extra: &[&str]) -> Output {
    let mut args = vec!["analyze", file, "--waterline", "0.5", "--json"];
    args.extend_from_slice(extra);
    run_here(&args)
}

/// The volume (mm3) and the JSON report of a file that reads.
fn volume(file: &str) -> (f64, serde_json::Value) {
    let v = json(&analyze(file, &[]));
    (v["material_volume_mm3"].as_f64().unwrap(), v)
}

/// Analyzing `file` exits 1 with a message naming the file and holding every needle.
fn refused(file: &str, extra: &[&str], needles: &[&str]) -> String {
    let o = analyze(file, extra);
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "{file}: {e}");
    let name = Path::new(file).file_name().unwrap().to_str().unwrap();
    assert!(e.contains(name), "message does not name {name}: {e}");
    for n in needles {
        assert!(e.contains(n), "expected {n:?} in: {e}");
    }
    e
}

/// Equal to 1e-12 relative (the volumes of boxes are exact up to rounding of the sum).
fn close(got: f64, want: f64) {
    assert!((got - want).abs() <= 1e-12 * want, "{got} vs {want}");
}

/// A box's corners and outward triangles.
fn box_mesh(lo: [f64; 3], hi: [f64; 3]) -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
    let s = cuboid(lo, hi);
    let f = s.faces.iter().map(|t| t.map(|c| c as usize)).collect();
    (s.vertices, f)
}

/// A 3MF `<object>` holding a mesh.
fn mesh_object(id: u32, v: &[[f64; 3]], f: &[[usize; 3]]) -> String {
    let mut s = format!("<object id=\"{id}\" type=\"model\"><mesh><vertices>\n");
    for p in v {
        s += &format!("<vertex x=\"{}\" y=\"{}\" z=\"{}\"/>\n", p[0], p[1], p[2]);
    }
    s += "</vertices><triangles>\n";
    for t in f {
        s += &format!(
            "<triangle v1=\"{}\" v2=\"{}\" v3=\"{}\"/>\n",
            t[0], t[1], t[2]
        );
    }
    s + "</triangles></mesh></object>\n"
}

/// The 10 mm cube as object `id`.
fn cube_object(id: u32) -> String {
    let (v, f) = box_mesh([0.0; 3], [10.0; 3]);
    mesh_object(id, &v, &f)
}

/// A model part: unit, resources and build items.
fn model(unit: &str, resources: &str, build: &str) -> String {
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<model unit=\"{unit}\" xml:lang=\"en-US\" \
         xmlns=\"http://schemas.microsoft.com/3dmanufacturing/core/2015/02\" \
         xmlns:p=\"http://schemas.microsoft.com/3dmanufacturing/production/2015/06\">\n\
         <metadata name=\"Application\">buoyant tests</metadata>\n\
         <resources>\n{resources}</resources>\n<build>{build}</build>\n</model>\n"
    )
}

/// A ZIP of `entries` (deflated).
fn zip_of(entries: &[(&str, &[u8])]) -> Vec<u8> {
    let mut z = zip::ZipWriter::new(Cursor::new(Vec::new()));
    let opts = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    for (name, bytes) in entries {
        z.start_file(*name, opts).unwrap();
        z.write_all(bytes).unwrap();
    }
    z.finish().unwrap().into_inner()
}

const CONTENT_TYPES: &str = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<Types \
    xmlns=\"http://schemas.openxmlformats.org/package/2006/content-types\"><Default \
    Extension=\"rels\" ContentType=\"application/vnd.openxmlformats-package.relationships+xml\"/>\
    <Default Extension=\"model\" ContentType=\"application/vnd.ms-package.3dmanufacturing-3dmodel+xml\"/></Types>";

/// A `_rels/.rels` naming `target` as the 3D model.
fn rels(target: &str) -> String {
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<Relationships \
         xmlns=\"http://schemas.openxmlformats.org/package/2006/relationships\"><Relationship \
         Target=\"{target}\" Id=\"rel0\" \
         Type=\"http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel\"/></Relationships>"
    )
}

/// A 3MF package holding `model` as its one model part.
fn package(model: &str) -> Vec<u8> {
    zip_of(&[
        ("[Content_Types].xml", CONTENT_TYPES.as_bytes()),
        ("_rels/.rels", rels("/3D/3dmodel.model").as_bytes()),
        ("3D/3dmodel.model", model.as_bytes()),
    ])
}

/// A build item of object `id` moved by `(dx, dy, dz)`.
fn moved(id: u32, d: [f64; 3]) -> String {
    format!(
        "<item objectid=\"{id}\" transform=\"1 0 0 0 1 0 0 0 1 {} {} {}\"/>",
        d[0], d[1], d[2]
    )
}

#[test]
fn a_3mf_cube_reads_in_every_unit_with_the_exact_volume() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let item = "<item objectid=\"1\"/>";
    let f = write_file(
        d,
        "cube.3mf",
        package(&model("millimeter", &cube_object(1), item)),
    );
    let (vol, v) = volume(&f);
    close(vol, 1000.0);
    assert_eq!(v["triangles"], 12);
    assert_eq!(v["triangles_read"], 12);
    let units = [
        ("inch", 25.4),
        ("centimeter", 10.0),
        ("micron", 0.001),
        ("foot", 304.8),
        ("meter", 1000.0),
    ];
    for (unit, mm) in units {
        let f = write_file(
            d,
            &format!("cube_{unit}.3mf"),
            package(&model(unit, &cube_object(1), item)),
        );
        let o = analyze(&f, &[]);
        assert!(err(&o).contains(&format!("unit is {unit}")), "{}", err(&o));
        let vol = json(&o)["material_volume_mm3"].as_f64().unwrap();
        let want: f64 = 10.0 * mm;
        assert!(
            (vol - want.powi(3)).abs() <= 1e-9 * want.powi(3),
            "{unit}: {vol}"
        );
    }
    // The brief's figure: a 10 mm cube written in centimetres is 10 cm on a side.
    let f = write_file(
        d,
        "cube_cm.3mf",
        package(&model("centimeter", &cube_object(1), item)),
    );
    close(volume(&f).0, 1_000_000.0);
    // The file's own unit wins over --units, with a note.
    let o = analyze(&f, &["--units", "in"]);
    assert!(err(&o).contains("--units ignored: the file declares its unit (centimeter)"));
    close(
        json(&o)["material_volume_mm3"].as_f64().unwrap(),
        1_000_000.0,
    );
}

#[test]
fn two_different_objects_are_two_shells() {
    let dir = tempfile::tempdir().unwrap();
    // A 10 mm cube and a 20 x 10 x 10 box beside it (placed 30 mm along x by its item).
    let (v, f) = box_mesh([0.0; 3], [20.0, 10.0, 10.0]);
    let res = cube_object(1) + &mesh_object(2, &v, &f);
    let items = "<item objectid=\"1\"/>".to_string() + &moved(2, [30.0, 0.0, 0.0]);
    let file = write_file(
        dir.path(),
        "pair.3mf",
        package(&model("millimeter", &res, &items)),
    );
    let (vol, j) = volume(&file);
    close(vol, 3000.0);
    assert_eq!(
        (j["shells"].as_u64(), j["triangles"].as_u64()),
        (Some(2), Some(24))
    );
    // Standing on its side, it is as tall as both bodies and the gap: 50 mm.
    let h = json(&analyze(&file, &["--up", "1,0,0"]))["posed_height_mm"]
        .as_f64()
        .unwrap();
    assert!((h - 50.0).abs() < 1e-9, "{h}");
}

#[test]
fn degenerate_triangles_dropped_while_reading_are_counted() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (v, f) = box_mesh([0.0; 3], [10.0; 3]);
    let mut tris: Vec<[[f32; 3]; 3]> = f
        .iter()
        .map(|t| t.map(|i| v[i].map(|c| c as f32)))
        .collect();
    // A repeated corner, and -0.0 against 0.0 (one point).
    tris.insert(3, [[1.0, 2.0, 3.0], [1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    tris.push([[0.0, 0.0, 0.0], [-0.0, 0.0, -0.0], [10.0, 0.0, 0.0]]);
    let (vol, j) = volume(&write_file(
        d,
        "cube_degenerate.stl",
        common::binary_stl(&tris),
    ));
    close(vol, 1000.0);
    let counts = |j: &serde_json::Value| {
        ["triangles_read", "triangles", "degenerate_dropped"].map(|k| j[k].as_u64().unwrap())
    };
    assert_eq!(counts(&j), [14, 12, 2]);
    // In a 3MF: a repeated vertex index, and two indices at one point.
    let mut v3 = v.clone();
    v3.push(v[0]);
    let mut f3 = f.clone();
    f3.push([0, 0, 1]);
    f3.push([0, 8, 1]);
    let m = model(
        "millimeter",
        &mesh_object(1, &v3, &f3),
        "<item objectid=\"1\"/>",
    );
    let (vol, j) = volume(&write_file(d, "cube_degenerate.3mf", package(&m)));
    close(vol, 1000.0);
    assert_eq!(counts(&j), [14, 12, 2]);
}

#[test]
fn build_items_components_and_mirrors_place_their_objects() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Two items of one object, 20 mm apart: two shells, twice the volume.
    let two = model(
        "millimeter",
        &cube_object(1),
        &(moved(1, [0.0; 3]) + &moved(1, [20.0, 0.0, 0.0])),
    );
    let (vol, v) = volume(&write_file(d, "two.3mf", package(&two)));
    close(vol, 2000.0);
    assert_eq!(
        (v["shells"].as_u64(), v["triangles"].as_u64()),
        (Some(2), Some(24))
    );
    // A mirror (x -> -x) keeps the volume positive and needs no flip.
    let mirror = "<item objectid=\"1\" transform=\"-1 0 0 0 1 0 0 0 1 0 0 0\"/>";
    let o = analyze(
        &write_file(
            d,
            "mirror.3mf",
            package(&model("millimeter", &cube_object(1), mirror)),
        ),
        &[],
    );
    assert!(!err(&o).contains("inside-out"), "{}", err(&o));
    close(json(&o)["material_volume_mm3"].as_f64().unwrap(), 1000.0);
    // Components two deep: object 3 places object 2 twice (one turned a quarter about z), each
    // placing the cube; the item scales everything by 2: 2 x 8 x 1000.
    let nested = cube_object(1)
        + "<object id=\"2\"><components><component objectid=\"1\" \
           transform=\"1 0 0 0 1 0 0 0 1 5 0 0\"/></components></object>\n\
           <object id=\"3\"><components><component objectid=\"2\"/><component objectid=\"2\" \
           transform=\"0 1 0 -1 0 0 0 0 1 -50 0 0\"/></components></object>\n";
    let item = "<item objectid=\"3\" transform=\"2 0 0 0 2 0 0 0 2 0 0 0\"/>";
    let (vol, v) = volume(&write_file(
        d,
        "nested.3mf",
        package(&model("millimeter", &nested, item)),
    ));
    close(vol, 16000.0);
    assert_eq!(v["shells"], 2);
}

#[test]
fn model_parts_are_found_by_relationship_and_production_paths() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The relationship names another part; that part's component names a third one.
    let root = model(
        "millimeter",
        "<object id=\"5\"><components><component p:path=\"/3D/Objects/cube.model\" \
         objectid=\"1\"/></components></object>\n",
        "<item objectid=\"5\"/>",
    );
    let part = model("millimeter", &cube_object(1), "");
    let bytes = zip_of(&[
        ("[Content_Types].xml", CONTENT_TYPES.as_bytes()),
        ("_rels/.rels", rels("/3D/main.model").as_bytes()),
        ("3D/main.model", root.as_bytes()),
        ("3D/Objects/cube.model", part.as_bytes()),
    ]);
    close(volume(&write_file(d, "parts.3mf", bytes)).0, 1000.0);
    // Support objects are skipped with a note.
    let res = cube_object(1) + &cube_object(2).replace("type=\"model\"", "type=\"support\"");
    let o = analyze(
        &write_file(
            d,
            "support.3mf",
            package(&model(
                "millimeter",
                &res,
                &(moved(1, [0.0; 3]) + &moved(2, [30.0, 0.0, 0.0])),
            )),
        ),
        &[],
    );
    assert!(err(&o).contains("1 of type support"), "{}", err(&o));
    close(json(&o)["material_volume_mm3"].as_f64().unwrap(), 1000.0);
}

#[test]
fn broken_3mf_packages_are_refused_with_the_part_and_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A ZIP bomb: 4 MiB of zeros deflate to a few KiB; the limit is 1 MiB.
    let zeros = vec![b' '; 4 << 20];
    let bomb = zip_of(&[("3D/3dmodel.model", &zeros)]);
    assert!(bomb.len() < 100 << 10);
    refused(
        &write_file(d, "bomb.3mf", bomb),
        &["--max-file-size", "1M"],
        &[
            "'3D/3dmodel.model'",
            "4194304 bytes",
            "ZIP bomb",
            "--max-file-size",
        ],
    );
    let no_model = zip_of(&[
        ("[Content_Types].xml", CONTENT_TYPES.as_bytes()),
        ("readme.txt", b"hello"),
    ]);
    refused(
        &write_file(d, "nomodel.3mf", no_model),
        &[],
        &["not a 3MF", "3D/3dmodel.model", "2 entries"],
    );
    let dangling = zip_of(&[("_rels/.rels", rels("/3D/gone.model").as_bytes())]);
    refused(
        &write_file(d, "dangling.3mf", dangling),
        &[],
        &["'3D/gone.model'", "does not hold"],
    );
    let (v, mut f) = box_mesh([0.0; 3], [10.0; 3]);
    f[3][1] = 8;
    let bad = model(
        "millimeter",
        &mesh_object(4, &v, &f),
        "<item objectid=\"4\"/>",
    );
    refused(
        &write_file(d, "range.3mf", package(&bad)),
        &[],
        &[
            "triangle 3 of object 4 refers to vertex 8",
            "8 vertices",
            "line ",
        ],
    );
    let missing = model("millimeter", &cube_object(1), "<item objectid=\"9\"/>");
    refused(
        &write_file(d, "missing.3mf", package(&missing)),
        &[],
        &["object 9", "does not define"],
    );
    let cycle = "<object id=\"1\"><components><component objectid=\"2\"/></components></object>\
                 <object id=\"2\"><components><component objectid=\"1\"/></components></object>";
    refused(
        &write_file(
            d,
            "cycle.3mf",
            package(&model("millimeter", cycle, "<item objectid=\"1\"/>")),
        ),
        &[],
        &["contains itself", "1 -> 2 -> 1"],
    );
    let cut = package(&model(
        "millimeter",
        &cube_object(1),
        "<item objectid=\"1\"/>",
    ));
    refused(
        &write_file(d, "cut.3mf", &cut[..cut.len() / 2]),
        &[],
        &["ZIP", "download"],
    );
}

/// The 10 mm cube as PLY faces: quads, as scanners' meshes often are.
const QUADS: [[u32; 4]; 6] = [
    [0, 2, 3, 1],
    [4, 5, 7, 6],
    [0, 1, 5, 4],
    [2, 6, 7, 3],
    [0, 4, 6, 2],
    [1, 3, 7, 5],
];

/// The cube's corners: bit 0 is x, bit 1 y, bit 2 z.
fn corner(i: u32) -> [f64; 3] {
    [0, 1, 2].map(|k| if i >> k & 1 == 1 { 10.0 } else { 0.0 })
}

fn ascii_ply() -> String {
    let mut s = String::from(
        "ply\nformat ascii 1.0\ncomment made by buoyant's tests\nelement vertex 8\n\
         property float x\nproperty float y\nproperty double z\nproperty uchar red\n\
         element face 6\nproperty list uchar int vertex_indices\nproperty uchar flags\n\
         element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n",
    );
    for i in 0..8 {
        let p = corner(i);
        s += &format!("{} {} {} 255\n", p[0], p[1], p[2]);
    }
    for q in QUADS {
        s += &format!("4 {} {} {} {} 0\n", q[0], q[1], q[2], q[3]);
    }
    s + "0 1\n"
}

/// The cube as a binary PLY: f32 x, a skipped list, f64 y and z; faces with a uint list
/// after a skipped float; an edge element skipped after them.
fn binary_ply(big: bool) -> Vec<u8> {
    let mut b = format!(
        "ply\nformat binary_{}_endian 1.0\nelement vertex 8\nproperty float x\n\
         property list uchar short junk\nproperty double y\nproperty double z\nelement face 6\n\
         property float quality\nproperty list ushort uint vertex_indices\nelement edge 1\n\
         property int a\nproperty int b\nend_header\n",
        if big { "big" } else { "little" }
    )
    .into_bytes();
    let put = |b: &mut Vec<u8>, le: &[u8]| {
        let mut x = le.to_vec();
        if big {
            x.reverse();
        }
        b.extend(x);
    };
    for i in 0..8 {
        let p = corner(i);
        put(&mut b, &(p[0] as f32).to_le_bytes());
        b.push(2);
        put(&mut b, &7i16.to_le_bytes());
        put(&mut b, &(-7i16).to_le_bytes());
        put(&mut b, &p[1].to_le_bytes());
        put(&mut b, &p[2].to_le_bytes());
    }
    for q in QUADS {
        put(&mut b, &0.5f32.to_le_bytes());
        put(&mut b, &4u16.to_le_bytes());
        for i in q {
            put(&mut b, &i.to_le_bytes());
        }
    }
    put(&mut b, &0i32.to_le_bytes());
    put(&mut b, &1i32.to_le_bytes());
    b
}

#[test]
fn ply_cubes_read_in_ascii_and_both_byte_orders() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let files = [
        write_file(d, "ascii.ply", ascii_ply()),
        write_file(d, "le.ply", binary_ply(false)),
        write_file(d, "be.ply", binary_ply(true)),
    ];
    for f in &files {
        let o = analyze(f, &[]);
        let e = err(&o);
        assert!(
            e.contains("6 face(s) with more than 3 vertices"),
            "{f}: {e}"
        );
        assert!(e.contains("'edge' (1) skipped"), "{f}: {e}");
        let v = json(&o);
        close(v["material_volume_mm3"].as_f64().unwrap(), 1000.0);
        assert_eq!(
            (v["triangles"].as_u64(), v["triangles_read"].as_u64()),
            (Some(12), Some(12))
        );
    }
}

#[test]
fn false_ply_headers_are_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut huge = b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\n\
                     property float x\nproperty float y\nproperty float z\nelement face 1\n\
                     property list uchar int vertex_indices\nend_header\n"
        .to_vec();
    huge.resize(1024, 0);
    refused(
        &write_file(d, "huge.ply", huge),
        &[],
        &["announces 1000000000000 vertex", "1024", "false header"],
    );
    let ascii = ascii_ply();
    refused(
        &write_file(d, "cut.ply", &ascii[..ascii.len() - 40]),
        &[],
        &["truncated", "face"],
    );
    refused(
        &write_file(d, "range.ply", ascii.replace("4 0 2 3 1 0", "4 0 2 3 9 0")),
        &[],
        &["line 24", "vertex index 9 is out of range", "8 vertices"],
    );
    refused(
        &write_file(d, "noend.ply", "ply\nformat ascii 1.0\nelement vertex 3\n"),
        &[],
        &["without 'end_header'"],
    );
    // A binary face index out of range: the element and the byte just after the bad index.
    let mut bad = binary_ply(false);
    let body = bad.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    // 8 vertices of 25 bytes, 2 faces of 22, then face 2's quality, count and two indices.
    let at = body + 8 * 25 + 2 * 22 + 4 + 2 + 2 * 4;
    bad[at..at + 4].copy_from_slice(&99u32.to_le_bytes());
    let place = format!(
        "face 2 of 6 (binary, byte {}): vertex index 99 is out of range",
        at + 4
    );
    refused(
        &write_file(d, "index.ply", bad),
        &[],
        &[&place, "export (or download) it again"],
    );
    let cloud = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
                 property float z\nend_header\n0 0 0\n";
    refused(
        &write_file(d, "cloud.ply", cloud),
        &[],
        &["point cloud", "Poisson"],
    );
}

#[test]
fn lying_extensions_name_what_the_file_is() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mf = package(&model(
        "millimeter",
        &cube_object(1),
        "<item objectid=\"1\"/>",
    ));
    for name in ["model.stl", "model.obj", "model.ply"] {
        refused(
            &write_file(d, name, &mf),
            &[],
            &["3MF package", "rename it to .3mf"],
        );
    }
    let ply = ascii_ply();
    for name in ["ply.stl", "ply.obj", "ply.3mf"] {
        refused(
            &write_file(d, name, &ply),
            &[],
            &["PLY file", "rename it to .ply"],
        );
    }
    let stl = std::fs::read(common::data("cube_unit.stl")).unwrap();
    for name in ["stl.ply", "stl.3mf"] {
        refused(
            &write_file(d, name, &stl),
            &[],
            &["binary STL", "rename it to .stl"],
        );
    }
    refused(
        &write_file(d, "obj.ply", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
        &[],
        &["OBJ text", "rename it to .obj"],
    );
    let archive = zip_of(&[("readme.txt", b"hi"), ("models/boat.stl", &stl)]);
    for name in ["zip.stl", "zip.3mf"] {
        refused(
            &write_file(d, name, &archive),
            &[],
            &["ZIP", "'models/boat.stl'"],
        );
    }
    let magic: [(&str, &[u8], &str); 6] = [
        (
            "gz.stl",
            b"\x1F\x8B\x08\x00\x00\x00\x00\x00\x00\x03",
            "gzip-compressed: decompress it first (gunzip",
        ),
        (
            "model.obj",
            b"glTF\x02\x00\x00\x00\x10\x00\x00\x00",
            "binary glTF (GLB)",
        ),
        (
            "scene.stl",
            b"glTF\x02\x00\x00\x00\x10\x00\x00\x00",
            "binary glTF (GLB), which buoyant does not read: export the model as STL, 3MF",
        ),
        (
            "shot.stl",
            b"\x89PNG\r\n\x1A\n\x00\x00\x00\x0DIHDR",
            "PNG image",
        ),
        ("photo.ply", b"\xFF\xD8\xFF\xE0\x00\x10JFIF", "JPEG image"),
        ("doc.3mf", b"%PDF-1.7\n%\xE2\xE3\n", "PDF document"),
    ];
    for (name, bytes, needle) in magic {
        refused(&write_file(d, name, bytes), &[], &[needle]);
    }
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    let le: Vec<u8> = obj.chars().flat_map(|c| (c as u32).to_le_bytes()).collect();
    let be: Vec<u8> = obj.chars().flat_map(|c| (c as u32).to_be_bytes()).collect();
    let bom = [&[0xFF, 0xFE, 0, 0][..], &le].concat();
    for (name, bytes, needle) in [
        ("u32bom.obj", &bom, "UTF-32 text"),
        ("u32le.stl", &le, "UTF-32 text"),
        ("u32be.obj", &be, "UTF-32 (big-endian)"),
    ] {
        refused(
            &write_file(d, name, bytes),
            &[],
            &[needle, "save it as UTF-8"],
        );
    }
}

/// A binary STL of `n` triangles whose every coordinate is zero, made sparse (no disk used).
fn zero_stl(dir: &Path, n: u32) -> String {
    let p = dir.join("zeros.stl");
    let mut f = std::fs::File::create(&p).unwrap();
    let mut h = vec![0u8; 80];
    h.extend(n.to_le_bytes());
    f.write_all(&h).unwrap();
    f.set_len(84 + 50 * n as u64).unwrap();
    p.to_string_lossy().into_owned()
}

/// Triangles in the degenerate file: 500 MB, read in well under a second.
const ZERO_TRIANGLES: u32 = 10_000_000;

#[test]
fn a_file_of_degenerate_triangles_is_refused_in_little_memory() {
    let dir = tempfile::tempdir().unwrap();
    let f = zero_stl(dir.path(), ZERO_TRIANGLES);
    refused(
        &f,
        &[],
        &[
            "contains no usable triangles",
            "all 10000000 triangle(s)",
            "degenerate",
        ],
    );
    // The same read in a child process of this test binary, which reports its peak memory.
    let o = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "degenerate_child",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("BUOYANT_DEGENERATE_CHILD", &f)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    let kib: u64 = out
        .lines()
        .find_map(|l| l.split("PEAK_KIB=").nth(1))
        .unwrap_or_else(|| panic!("no peak from the child: {out}"))
        .trim()
        .parse()
        .unwrap();
    // Holding the triangles would take 120 MB of indices alone.
    assert!(
        kib < 40 << 10,
        "peak {kib} KiB reading {ZERO_TRIANGLES} degenerate triangles"
    );
}

/// The child of the test above: load the file it names and print the peak memory.
#[test]
fn degenerate_child() {
    let Ok(f) = std::env::var("BUOYANT_DEGENERATE_CHILD") else {
        return;
    };
    let e = buoyant::mesh::load(Path::new(&f), &Default::default()).unwrap_err();
    assert!(e.to_string().contains("no usable triangles"), "{e}");
    let kib = buoyant::util::timings::peak_rss_kib().unwrap_or(0);
    println!("PEAK_KIB={kib}");
}
