//! `buoyant analyze` end to end: the real binary on good and bad mesh files.

mod common;

use common::{binary_stl, data, err as stderr, json, run_here as run, write_file as write};

/// A unit cube's 12 triangles, outward.
fn cube_tris() -> Vec<[[f32; 3]; 3]> {
    let p = |i: usize| [(i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32];
    let f = [
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    f.iter().map(|t| [p(t[0]), p(t[1]), p(t[2])]).collect()
}

fn expect_error(args: &[&str], needles: &[&str]) {
    let o = run(args);
    assert_eq!(
        o.status.code(),
        Some(1),
        "exit code for {args:?}: {}",
        stderr(&o)
    );
    let e = stderr(&o);
    assert!(!e.contains("panicked"), "{e}");
    for n in needles {
        assert!(e.contains(n), "stderr of {args:?} lacks {n:?}:\n{e}");
    }
}

#[test]
fn json_has_the_documented_keys() {
    let d = data("box_barge_10x4x2.stl");
    let v = json(&run(&[
        "analyze",
        d.to_str().unwrap(),
        "--waterline",
        "1",
        "--json",
        "--density",
        "0.5",
    ]));
    for k in [
        "displaced_volume_mm3",
        "center_of_buoyancy_mm",
        "waterplane_area_mm2",
        "center_of_roll_mm",
        "i_min_mm4",
        "bm_min_mm",
        "metacenter_z_mm",
        "displaced_mass_g",
        "material_volume_mm3",
        "mass_g",
        "center_of_gravity_mm",
        "gm_min_mm",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    assert!((v["displaced_volume_mm3"].as_f64().unwrap() - 40.0).abs() < 1e-9);
    // Half-density barge: draft 1, GM = KB + BM - KG = 0.5 + 1.3333 - 1.
    assert!((v["gm_min_mm"].as_f64().unwrap() - (0.5 + 4.0 / 3.0 - 1.0)).abs() < 1e-9);
    assert!((v["equilibrium_waterline_mm"].as_f64().unwrap() - 1.0).abs() < 1e-9);
    assert_eq!(v["stable_equilibrium"], true);
}

#[test]
fn fluid_profiles_set_the_fluid_density() {
    let d = data("box_barge_10x4x2.stl");
    let v = json(&run(&[
        "analyze",
        d.to_str().unwrap(),
        "--waterline",
        "1",
        "--fluid",
        "seawater",
        "--json",
    ]));
    assert!((v["displaced_mass_g"].as_f64().unwrap() - 40.0 * 1.025 / 1000.0).abs() < 1e-12);
    assert_eq!(v["fluid_density_g_cm3"].as_f64().unwrap(), 1.025);
    expect_error(
        &[
            "analyze",
            d.to_str().unwrap(),
            "--waterline",
            "1",
            "--fluid",
            "plywood-3mm",
        ],
        &["not a fluid"],
    );
    expect_error(
        &[
            "analyze",
            d.to_str().unwrap(),
            "--waterline",
            "1",
            "--fluid",
            "milk",
        ],
        &["milk", "seawater"],
    );
}

#[test]
fn table_output_and_percent_waterline_and_units() {
    let d = data("box_barge_10x4x2.stl");
    let o = run(&[
        "analyze",
        d.to_str().unwrap(),
        "--waterline",
        "50%",
        "--units",
        "cm",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("waterline") && s.contains("10.0000 mm"), "{s}");
    assert!(s.contains("40000.0000 mm3"), "{s}");
    // --height rescales the posed model.
    let v = json(&run(&[
        "analyze",
        d.to_str().unwrap(),
        "--waterline",
        "50%",
        "--height",
        "20",
        "--json",
    ]));
    assert!((v["posed_height_mm"].as_f64().unwrap() - 20.0).abs() < 1e-12);
    assert!((v["displaced_volume_mm3"].as_f64().unwrap() - 40.0 * 1000.0).abs() < 1e-6);
}

#[test]
fn rotate_and_up_pose_the_same_way() {
    let d = data("box_barge_10x4x2.stl");
    let a = json(&run(&[
        "analyze",
        d.to_str().unwrap(),
        "--waterline",
        "1",
        "--up",
        "0,1,0",
        "--json",
    ]));
    let b = json(&run(&[
        "analyze",
        d.to_str().unwrap(),
        "--waterline",
        "1",
        "--rotate",
        "-90,0,0",
        "--json",
    ]));
    for k in [
        "displaced_volume_mm3",
        "bm_min_mm",
        "waterplane_area_mm2",
        "posed_height_mm",
    ] {
        assert!(
            (a[k].as_f64().unwrap() - b[k].as_f64().unwrap()).abs() < 1e-9,
            "{k}"
        );
    }
    assert!((a["posed_height_mm"].as_f64().unwrap() - 4.0).abs() < 1e-12);
}

#[test]
fn ascii_stl_and_obj_quads_read_like_binary() {
    let dir = tempfile::tempdir().unwrap();
    let mut ascii = String::from("solid cube\n");
    for t in cube_tris() {
        ascii += "facet normal 0 0 0\n outer loop\n";
        for v in t {
            ascii += &format!("  vertex {} {} {}\n", v[0], v[1], v[2]);
        }
        ascii += " endloop\nendfacet\n";
    }
    ascii += "endsolid cube\n";
    let a = write(dir.path(), "cube.stl", ascii.as_bytes());
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\n\
               f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";
    let b = write(dir.path(), "cube.obj", obj.as_bytes());
    // A binary file whose header starts with "solid" is still binary.
    let mut bin_bytes = binary_stl(&cube_tris());
    bin_bytes[..6].copy_from_slice(b"solid ");
    let c = write(dir.path(), "solidheader.stl", &bin_bytes);
    for f in [a, b, c] {
        let v = json(&run(&["analyze", &f, "--waterline", "0.5", "--json"]));
        assert!(
            (v["displaced_volume_mm3"].as_f64().unwrap() - 0.5).abs() < 1e-12,
            "{f}"
        );
        assert!(
            (v["material_volume_mm3"].as_f64().unwrap() - 1.0).abs() < 1e-12,
            "{f}"
        );
    }
}

#[test]
fn inside_out_is_flipped_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let tris: Vec<_> = cube_tris()
        .into_iter()
        .map(|t| [t[0], t[2], t[1]])
        .collect();
    let f = write(dir.path(), "inv.stl", binary_stl(&tris));
    let o = run(&["analyze", &f, "--waterline", "0.5", "--json"]);
    let v = json(&o);
    assert!(stderr(&o).contains("inside-out"), "{}", stderr(&o));
    assert!((v["material_volume_mm3"].as_f64().unwrap() - 1.0).abs() < 1e-12);
}

#[test]
fn degenerate_faces_are_dropped_with_a_count() {
    let dir = tempfile::tempdir().unwrap();
    let mut tris = cube_tris();
    tris.push([[0.0; 3], [0.0; 3], [1.0, 0.0, 0.0]]);
    tris.push([[1.0; 3], [1.0; 3], [1.0; 3]]);
    let f = write(dir.path(), "deg.stl", binary_stl(&tris));
    let o = run(&["analyze", &f, "--waterline", "0.5"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("2 degenerate triangle(s)"));
}

#[test]
fn bad_inputs_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut open = cube_tris();
    open.pop();
    let open = write(d, "open.stl", binary_stl(&open));
    expect_error(
        &["analyze", &open, "--waterline", "1"],
        &["open.stl", "not closed", "3 boundary edge", "(1.0, "],
    );

    let mut flip = cube_tris();
    flip[3] = [flip[3][0], flip[3][2], flip[3][1]];
    let flip = write(d, "flip.stl", binary_stl(&flip));
    expect_error(
        &["analyze", &flip, "--waterline", "1"],
        &["flip.stl", "inconsistent orientation"],
    );

    let mut nan = cube_tris();
    nan[5][1][2] = f32::NAN;
    let nan = write(d, "nan.stl", binary_stl(&nan));
    expect_error(
        &["analyze", &nan, "--waterline", "1"],
        &["nan.stl", "triangle 5", "non-finite"],
    );

    let mut inf = cube_tris();
    inf[0][0][0] = f32::INFINITY;
    let inf = write(d, "inf.stl", binary_stl(&inf));
    expect_error(
        &["analyze", &inf, "--waterline", "1"],
        &["inf.stl", "non-finite"],
    );

    let full = binary_stl(&cube_tris());
    let cut = write(d, "cut.stl", &full[..full.len() - 30]);
    expect_error(
        &["analyze", &cut, "--waterline", "1"],
        &["cut.stl", "truncated", "12 triangles"],
    );
    let tiny = write(d, "tiny.stl", &full[..40]);
    expect_error(
        &["analyze", &tiny, "--waterline", "1"],
        &["tiny.stl", "truncated"],
    );

    let empty = write(d, "empty.stl", b"");
    expect_error(
        &["analyze", &empty, "--waterline", "1"],
        &["empty.stl", "empty"],
    );
    let empty_obj = write(d, "empty.obj", b"");
    expect_error(
        &["analyze", &empty_obj, "--waterline", "1"],
        &["empty.obj", "empty"],
    );
    let zero = write(d, "zero.stl", binary_stl(&[]));
    expect_error(
        &["analyze", &zero, "--waterline", "1"],
        &["zero.stl", "no triangles"],
    );

    let ascii = write(
        d,
        "bad.stl",
        b"solid x\nfacet normal 0 0 0\n outer loop\n vertex 1 2\n",
    );
    expect_error(
        &["analyze", &ascii, "--waterline", "1"],
        &["bad.stl", "ASCII STL"],
    );

    let off = write(d, "model.off", b"OFF\n");
    expect_error(
        &["analyze", &off, "--waterline", "1"],
        &["model.off", "unknown mesh extension '.off'", ".3mf", ".ply"],
    );

    let missing = d.join("nope.stl");
    expect_error(
        &["analyze", missing.to_str().unwrap(), "--waterline", "1"],
        &["nope.stl"],
    );

    let good = data("cube_unit.stl");
    let g = good.to_str().unwrap();
    expect_error(
        &["analyze", g, "--waterline", "abc"],
        &["--waterline 'abc'", "40%"],
    );
    expect_error(&["analyze", g, "--waterline=-1"], &["--waterline"]);
    expect_error(&["analyze", g], &["--waterline", "--density"]);
    expect_error(
        &["analyze", g, "--waterline", "1", "--units", "ft"],
        &["--units 'ft'"],
    );
    expect_error(
        &["analyze", g, "--waterline", "1", "--up", "0,0"],
        &["--up"],
    );
    expect_error(
        &["analyze", g, "--waterline", "1", "--up", "0,0,0"],
        &["--up"],
    );
    expect_error(
        &["analyze", g, "--waterline", "1", "--density=-2"],
        &["--density"],
    );
    expect_error(
        &["analyze", g, "--waterline", "1", "--fluid-density", "0"],
        &["--fluid-density"],
    );
    expect_error(&["analyze", g, "--density", "3"], &["sinks"]);
}

#[test]
fn negative_numbers_get_the_real_reason_not_a_flag_error() {
    let d = data("cube_unit.stl");
    let m = d.to_str().unwrap();
    for (args, needle) in [
        (
            vec!["--waterline", "-5"],
            "--waterline '-5' must be above the lowest point",
        ),
        (
            vec!["--waterline", "-5%"],
            "--waterline '-5%' must be above",
        ),
        (
            vec!["--waterline", "50%", "--height", "-3"],
            "--height -3 must be a positive length",
        ),
        (
            vec!["--waterline", "50%", "--density", "-1"],
            "--density -1 must be a positive density",
        ),
        (
            vec!["--waterline", "50%", "--fluid-density", "-1"],
            "--fluid-density -1 must be a positive",
        ),
        (
            vec!["--waterline", "50%", "--scale", "-2"],
            "--scale -2 must be a positive number",
        ),
        (
            vec!["--waterline", "50%", "--weld-tolerance", "-1"],
            "--weld-tolerance -1 must be",
        ),
    ] {
        let mut a = vec!["analyze", m];
        a.extend(args);
        expect_error(&a, &[needle]);
        assert!(!stderr(&run(&a)).contains("unexpected argument"));
    }
}

#[test]
fn sizes_that_overflow_or_underflow_are_refused() {
    let d = data("cube_unit.stl");
    let m = d.to_str().unwrap();
    expect_error(
        &[
            "analyze",
            m,
            "--waterline",
            "50%",
            "--height",
            "1e300",
            "--json",
        ],
        &["--height 1e300", "1e300 mm across", "0.001 mm to 1e6 mm"],
    );
    expect_error(
        &[
            "analyze",
            m,
            "--waterline",
            "50%",
            "--scale",
            "1e-300",
            "--json",
        ],
        &["--scale 1e-300", "0.001 mm to 1e6 mm"],
    );
    expect_error(
        &[
            "analyze",
            m,
            "--waterline",
            "50%",
            "--units",
            "m",
            "--scale",
            "1e4",
        ],
        &["--scale 10000.0", "10000000.0 mm across"],
    );
}

#[test]
fn waterline_far_above_the_top_is_the_fully_submerged_model() {
    let dir = tempfile::tempdir().unwrap();
    let cube = common::write_box(dir.path(), "cube.stl", [10.0; 3]);
    for w in ["10.5", "1e9", "1e12", "1e300"] {
        let v = json(&run(&["analyze", &cube, "--waterline", w, "--json"]));
        assert_eq!(v["submerged"], true, "{w}");
        assert!(
            (v["displaced_volume_mm3"].as_f64().unwrap() - 1000.0).abs() < 1e-9,
            "{w}: {v}"
        );
        let cb = v["center_of_buoyancy_mm"].as_array().unwrap();
        for c in cb {
            assert!((c.as_f64().unwrap() - 5.0).abs() < 1e-9, "{w}: z_B {cb:?}");
        }
        assert_eq!(v["waterplane_area_mm2"].as_f64().unwrap(), 0.0);
    }
}

#[test]
fn json_counts_triangles_after_dropping_degenerate_ones() {
    let dir = tempfile::tempdir().unwrap();
    let mut tris = cube_tris();
    tris.push([[0.0; 3], [0.0; 3], [1.0, 0.0, 0.0]]);
    let f = write(dir.path(), "deg.stl", binary_stl(&tris));
    let v = json(&run(&["analyze", &f, "--waterline", "0.5", "--json"]));
    assert_eq!(v["triangles"], 12);
    assert_eq!(v["triangles_read"], 13);
    assert_eq!(v["degenerate_dropped"], 1);
    assert_eq!(v["welded_vertices"], 0);
}

#[test]
fn a_pose_out_of_equilibrium_says_which_condition_fails() {
    // A 10 x 4 x 2 mm box at half the density of water floats at 1 mm: yes there, and at 1.5 mm
    // it is stable (GM > 0) but too heavy for that waterline, which the answer must say.
    let d = data("box_barge_10x4x2.stl");
    let text = |w: &str| {
        let o = run(&[
            "analyze",
            d.to_str().unwrap(),
            "--waterline",
            w,
            "--density",
            "0.5",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let t = String::from_utf8_lossy(&o.stdout).to_string();
        t.lines()
            .find(|l| l.contains("stable equilibrium at this pose"))
            .unwrap_or_else(|| panic!("no equilibrium row in\n{t}"))
            .to_string()
    };
    assert!(text("1").trim_end().ends_with("yes"), "{}", text("1"));
    let no = text("1.5");
    assert!(
        no.contains("no: its mass differs from the displaced mass by -33.333 %")
            && !no.contains("GM_min"),
        "{no}"
    );
}
