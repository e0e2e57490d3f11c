//! `buoyant design --load cast` end to end: a request hollowing cannot meet becomes feasible with a
//! cast pocket, and the written design.json is checked independently (its polygons only): mold walls
//! at least T_wall, the pocket closed below and above except for its pour channel, the channel open
//! to the outside, and the reported pour volume, mass error and C_G offset.

mod common;

use std::path::Path;
use std::process::Output;

use buoyant::design::regions::boundary_distance_mm;
use buoyant::util::geom2d::{BoolOp, Grid, boolean, multi_area};
use common::{polys, run_here as run, write_box};

/// `design` of a 120 x 80 x 40 mm box asked to float with 85 % of its height submerged.
fn design_box(dir: &Path, load: &str) -> Output {
    let b = write_box(dir, "box.stl", [120.0, 80.0, 40.0]);
    let out = dir.join("out");
    run(&[
        "design",
        &b,
        "--waterline",
        "85%",
        "--material",
        "plywood-3mm",
        "--wall",
        "6",
        "--overlap",
        "4",
        "--pixel",
        "2",
        "--load",
        load,
        "--cast",
        "cement",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ])
}

#[test]
fn box_at_85_percent_is_infeasible_hollow_and_feasible_cast() {
    let dir = tempfile::tempdir().unwrap();
    let o = design_box(dir.path(), "none");
    assert!(!o.status.success(), "plywood alone cannot sit that low");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("too light"), "{err}");

    let o = design_box(dir.path(), "cast");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let f = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("missing {k}"));
    assert_eq!(r["load"], "cast");
    assert_eq!(r["cast"], "cement");
    let iters = r["mold_iterations"].as_u64().unwrap();
    assert!((1..=10).contains(&iters), "{iters} mold iterations");
    println!(
        "mold iterations {iters}, cast {:.1} cm3 = {:.1} g, mass error {:.4} %, C_G offset {:.3} mm, GM {:.1} mm",
        f("cast_volume_mm3") / 1000.0,
        f("cast_mass_g"),
        f("mass_error_pct"),
        f("cg_offset_mm"),
        f("gm_mm")
    );
    // One wood pixel of 2 x 2 x 3.175 mm is 0.008 g, a cast one 0.03 g: rounding stays far below 0.1 %.
    assert!(
        f("mass_error_pct").abs() < 0.1,
        "mass error {} %",
        f("mass_error_pct")
    );
    assert!(
        f("cg_offset_mm") < 0.5,
        "C_G offset {} mm",
        f("cg_offset_mm")
    );
    assert!(f("gm_mm") > 0.0);
    assert!((f("cast_mass_g") - f("cast_volume_mm3") * 2.37e-3).abs() < 1e-6 * f("cast_mass_g"));

    // Independent checks on design.json.
    let d: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("out/design.json")).unwrap())
            .unwrap();
    let wall = d["wall_mm"].as_f64().unwrap();
    let t = d["frame"]["thickness_mm"].as_f64().unwrap();
    let layers = d["layers"].as_array().unwrap();
    let n = layers.len();
    let g = Grid::covering(500.0);
    let get = |i: usize, k: &str| polys(&layers[i][k]);
    let mut cast_volume = 0.0;
    let mut cast_layers = 0;
    let mut exits = 0;
    for i in 0..n {
        let cast = get(i, "cast");
        if cast.is_empty() {
            continue;
        }
        cast_layers += 1;
        cast_volume += multi_area(&cast) * t;
        let outline = get(i, "outline");
        let cutout = get(i, "cutout");
        // The cast lies in the layer's cut-out, at least T_wall inside the outline.
        let stray = boolean(&g, &cast, &cutout, BoolOp::Difference);
        assert!(
            multi_area(&stray) < 1e-2,
            "layer {i}: cast outside the cut-out"
        );
        let d_out = boundary_distance_mm(&cast, &outline);
        assert!(
            d_out >= wall - 1e-6,
            "layer {i}: cast {d_out} mm from the outline"
        );
        // Mold walls: every cut-out that is not cast is at least T_wall from the cast.
        let other = boolean(&g, &cutout, &cast, BoolOp::Difference);
        for piece in other.iter().filter(|p| p.area() > 1e-2) {
            let d = boundary_distance_mm(&cast, std::slice::from_ref(piece));
            assert!(d >= wall - 1e-6, "layer {i}: mold wall {d} mm < {wall} mm");
        }
        // Closed below: under the cast is wood or cast.
        assert!(i > 0, "cast in the bottom layer");
        let below = boolean(&g, &get(i - 1, "parts"), &get(i - 1, "cast"), BoolOp::Union);
        let open = boolean(&g, &cast, &below, BoolOp::Difference);
        assert!(multi_area(&open) < 1e-2, "layer {i}: pocket open below");
        // Closed above, except where the channel leaves into the open air.
        let above = if i + 1 < n {
            boolean(&g, &get(i + 1, "parts"), &get(i + 1, "cast"), BoolOp::Union)
        } else {
            Vec::new()
        };
        let open = boolean(&g, &cast, &above, BoolOp::Difference);
        if multi_area(&open) > 1e-2 {
            exits += 1;
            for j in i + 1..n {
                let hit = boolean(&g, &open, &get(j, "outline"), BoolOp::Intersection);
                assert!(
                    multi_area(&hit) < 1e-2,
                    "layer {i}: the pocket opens under layer {j}, not to the outside"
                );
            }
        }
    }
    assert!(cast_layers >= 2, "{cast_layers} cast layers");
    assert!(exits >= 1, "no pour channel reaches the outside");
    assert!(
        (cast_volume - f("cast_volume_mm3")).abs() < 1e-3 * cast_volume,
        "cast polygons {cast_volume} mm3 vs reported {} mm3",
        f("cast_volume_mm3")
    );
    // The channel is cut through the top layer as a hole.
    assert!(!get(n - 1, "load_holes").is_empty());
}

#[test]
fn auto_finds_a_loaded_design_for_the_heavy_box() {
    let dir = tempfile::tempdir().unwrap();
    let o = design_box(dir.path(), "auto");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let load = r["load"].as_str().unwrap();
    assert!(load == "bolts" || load == "cast", "auto chose {load}");
    assert!(r["mass_error_pct"].as_f64().unwrap().abs() < 0.5);
}

#[test]
fn cast_needs_layers_stacked_upward() {
    let dir = tempfile::tempdir().unwrap();
    let b = write_box(dir.path(), "box.stl", [60.0, 40.0, 30.0]);
    let out = dir.path().join("out");
    let o = run(&[
        "design",
        &b,
        "--waterline",
        "85%",
        "--slice-dir",
        "1,0,0",
        "--load",
        "cast",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("stacked upward"), "{err}");
}
