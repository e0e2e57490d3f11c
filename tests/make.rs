//! `buoyant make` end to end: design, parts, nesting, SVG/DXF/PNG, G-code, then a dry run on the
//! simulated GRBL; and the errors a user meets first.

mod common;

use buoyant::mesh::shapes::cuboid;
use common::{run_here as run, write_box};

#[test]
fn make_writes_every_sheet_file_and_the_gcode_streams_clean() {
    let dir = tempfile::tempdir().unwrap();
    let b = write_box(dir.path(), "crate.stl", [120.0, 80.0, 30.0]);
    let out = dir.path().join("job");
    let o = run(&[
        "make",
        &b,
        "--waterline",
        "12",
        "--wall",
        "5",
        "--overlap",
        "3",
        "--pixel",
        "2",
        "--machine",
        "generic-grbl-diode",
        "--time-budget",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let sheets = summary["sheets"].as_u64().unwrap() as usize;
    assert!(sheets >= 1 && sheets >= summary["sheets_lower_bound"].as_u64().unwrap() as usize);
    assert!(summary["estimated_time_s"].as_f64().unwrap() > 0.0);
    for i in 1..=sheets {
        let stem = out.join(format!("crate-sheet-{i:02}"));
        // SVG opens at its physical size (the sheet clipped to the 400 x 400 bed).
        let svg = std::fs::read(stem.with_extension("svg")).unwrap();
        let tree = usvg::Tree::from_data(&svg, &usvg::Options::default()).unwrap();
        let mm = 25.4 / 96.0;
        assert!(
            tree.size().width() as f64 * mm <= 400.0 + 1e-3
                && tree.size().height() as f64 * mm <= 400.0 + 1e-3
        );
        assert!(stem.with_extension("dxf").exists() && stem.with_extension("png").exists());
    }
    assert!(out.join("crate-layers.png").exists() && out.join("job.json").exists());
    // summary.json lists every file of the folder, itself, the design and verify's included.
    let mut listed: Vec<String> = summary["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            let p = std::path::PathBuf::from(f.as_str().unwrap());
            p.file_name().unwrap().to_string_lossy().to_string()
        })
        .collect();
    let mut there: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    listed.sort();
    there.sort();
    assert_eq!(listed, there);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains(&format!("{} files in", there.len())),
        "{stdout}"
    );
    // The README's second step: stream a sheet to the simulated laser.
    // Every sheet's G-code is named like its SVG, DXF and PNG, even when there is one sheet.
    for i in 1..=sheets {
        assert!(
            out.join(format!("crate-sheet-{i:02}.gcode")).exists(),
            "sheet {i} G-code"
        );
    }
    assert!(!out.join("crate.gcode").exists() && !out.join("crate-sheet-1.gcode").exists());
    let gcode = out.join("crate-sheet-01.gcode");
    let o = run(&[
        "send",
        gcode.to_str().unwrap(),
        "--port",
        "sim",
        "--sim",
        "speedup=1000",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("laser off"));
    // `layout` redoes the layout from design.json alone, identically for the same seed.
    let before = std::fs::read(out.join("crate-sheet-01.svg")).unwrap();
    let o = run(&["layout", out.to_str().unwrap(), "--time-budget", "2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read(out.join("crate-sheet-01.svg")).unwrap(),
        before,
        "deterministic"
    );
}

#[test]
fn make_puts_small_layers_into_the_cut_outs_of_hollowed_ones() {
    // A wide flat tray with a small tower on it: the tray's layers are hollowed to float high,
    // the tower's layers are small pieces that fit inside those cut-outs.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("tray.stl");
    cuboid([0.0; 3], [200.0, 150.0, 12.0])
        .join(cuboid([85.0, 60.0, 12.0], [115.0, 90.0, 36.0]))
        .into_mesh()
        .unwrap()
        .write_stl(&p)
        .unwrap();
    let out = dir.path().join("job");
    let o = run(&[
        "make",
        p.to_str().unwrap(),
        "--waterline",
        "5",
        "--wall",
        "5",
        "--overlap",
        "3",
        "--pixel",
        "2",
        "--machine",
        "generic-grbl-diode",
        "--time-budget",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        o.status.success(),
        "make failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert!(
        summary["parts_in_holes"].as_u64().unwrap() >= 1,
        "no part in a cut-out: {summary}"
    );
    // The written job agrees: some part is cut inside another (nest depth 1 or more).
    let job: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("job.json")).unwrap()).unwrap();
    let nested = job["sheets"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|s| s["parts"].as_array().unwrap())
        .filter(|p| p["nest_depth"].as_u64().unwrap() >= 1)
        .count();
    assert_eq!(nested as u64, summary["parts_in_holes"].as_u64().unwrap());
}

#[test]
fn make_errors_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let b = write_box(dir.path(), "crate.stl", [120.0, 80.0, 30.0]);
    let out = dir.path().join("job");
    let o = run(&[
        "make",
        &b,
        "--waterline",
        "12",
        "--machine",
        "no-such-laser",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("no-such-laser") && e.contains("generic-grbl-diode"),
        "{e}"
    );
    assert!(
        !out.join("design.json").exists(),
        "nothing designed for a missing machine"
    );
    // A layer larger than any sheet of the 300 x 200 K40 bed.
    let big = write_box(dir.path(), "big.stl", [420.0, 260.0, 30.0]);
    let o = run(&[
        "make",
        &big,
        "--waterline",
        "12",
        "--machine",
        "k40-grbl",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("does not fit") && e.contains("L00"), "{e}");
    let o = run(&["layout", dir.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("buoyant design"));
    // A model in metres read as millimetres (0.94 mm tall): its height and the flags that
    // size it, not an internal error, and nothing written.
    let tiny = write_box(dir.path(), "tiny.stl", [2.0, 1.5, 0.94]);
    let fresh = dir.path().join("tiny-job");
    let o = run(&[
        "make",
        &tiny,
        "--waterline",
        "40%",
        "--out",
        fresh.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("0.940 mm tall") && e.contains("--height") && !e.contains("internal error"),
        "{e}"
    );
    assert!(!fresh.join("design.json").exists());
    // --out naming a file: refused at once, the file left as it was.
    let file = dir.path().join("not-a-folder");
    std::fs::write(&file, b"keep me").unwrap();
    let t = std::time::Instant::now();
    let o = run(&[
        "make",
        &b,
        "--waterline",
        "12",
        "--out",
        file.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("is a file, not a folder"), "{e}");
    assert!(
        t.elapsed().as_secs_f64() < 5.0,
        "checked only after {:?}",
        t.elapsed()
    );
    assert_eq!(std::fs::read(&file).unwrap(), b"keep me");
    // Bad strip flags are refused before anything is read.
    for (flag, value) in [("--strip-side", "5"), ("--strip-free", "-3")] {
        let o = run(&["layout", dir.path().to_str().unwrap(), flag, value]);
        assert_eq!(o.status.code(), Some(1));
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(flag) && !e.contains("buoyant design"), "{e}");
    }
}
