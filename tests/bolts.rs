//! `buoyant design --load bolts`: a request hollowing cannot meet becomes feasible with embedded
//! bolts, checked independently on design.json's polygons.

mod common;

use std::path::Path;
use std::process::Output;

use common::{boundary_dist, data, inside, polys, ring_area_centroid, run_here as run};
use serde_json::Value;

fn cube() -> String {
    data("cube_unit.stl").display().to_string()
}

/// A 100 mm cube asked to float with 85 % of its height submerged: plywood (0.63) alone is too light.
fn design(dir: &Path, load: &str, extra: &[&str]) -> Output {
    let out = dir.join(load);
    let c = cube();
    let mut args = vec![
        "design",
        c.as_str(),
        "--scale",
        "100",
        "--waterline",
        "85%",
        "--load",
        load,
        "--json",
        "--no-verify",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    run(&args)
}

fn pt(v: &Value) -> [f64; 2] {
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
}

#[test]
fn hollowing_alone_is_too_light_but_bolts_make_it_float() {
    let tmp = tempfile::tempdir().unwrap();
    let none = design(tmp.path(), "none", &[]);
    assert!(!none.status.success());
    let err = String::from_utf8_lossy(&none.stderr);
    assert!(
        err.contains("too light") && err.contains("loading"),
        "{err}"
    );

    let out = design(tmp.path(), "bolts", &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let r: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["load"], "bolts");
    let count = r["bolts"]["count"].as_u64().unwrap();
    assert!(count > 0);
    assert!(
        ["milp", "milp_node_limit", "lp_rounded"].contains(&r["bolts"]["solver"].as_str().unwrap())
    );
    // The bolts are fixed before the wood is re-solved at pixel resolution, so the rounding of the
    // bolts is absorbed: the error is that of a hollow-only design (a few pixels of wood), far
    // below the half bolt (10 g) that rounding alone would allow.
    let bolt_g = 20.3;
    let err_g = r["mass_error_g"].as_f64().unwrap();
    assert!(err_g.abs() < 0.05 * bolt_g, "mass error {err_g} g");
    assert!(r["mass_error_pct"].as_f64().unwrap().abs() < 0.01);
    assert!(
        r["cg_offset_mm"].as_f64().unwrap() < 0.5,
        "{}",
        r["cg_offset_mm"]
    );
    assert!(r["gm_mm"].as_f64().unwrap() > 0.0);
    let total = r["bolts"]["mass_g"].as_f64().unwrap();
    assert!((total - count as f64 * bolt_g).abs() < 1e-9);

    let d: Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("bolts/design.json")).unwrap(),
    )
    .unwrap();
    let layers = d["layers"].as_array().unwrap();
    let bolts = d["load"]["bolts"].as_array().unwrap();
    assert_eq!(bolts.len() as u64, count);
    let head_r = (14.38 + 0.6) / 2.0;
    let shank_r = (8.0 + 0.6) / 2.0;
    let span = |b: &Value| {
        let s = b["layer_start"].as_u64().unwrap() as usize;
        (s, s + b["layers"].as_u64().unwrap() as usize)
    };
    for b in bolts {
        let c = pt(&b["center_uv_mm"]);
        let (s, e) = span(b);
        // 45.3 mm of bolt over 3.175 mm layers.
        assert_eq!(e - s, 15);
        assert!(e <= layers.len());
        for (j, layer) in layers.iter().enumerate().take(e).skip(s) {
            // Inside E_s: the head-sized hole lies in C_j on every layer the bolt spans.
            let region = polys(&layer["region"]);
            assert!(inside(c, &region), "bolt at {c:?} outside C_{j}");
            let d = boundary_dist(c, &region);
            assert!(d >= head_r, "bolt at {c:?}: {d} mm from the edge of C_{j}");
            // And there is a hole in the wood there.
            assert!(
                !inside(c, &polys(&layer["parts"])),
                "no hole for the bolt at {c:?} in layer {j}"
            );
        }
        if s > 0 {
            assert!(
                inside(c, &polys(&layers[s - 1]["parts"])),
                "no wood under the head of the bolt at {c:?}"
            );
        }
    }
    // No two bolts intersect: sharing a layer, their axes are at least a head hole apart.
    for (a, ba) in bolts.iter().enumerate() {
        for bb in &bolts[a + 1..] {
            let ((s1, e1), (s2, e2)) = (span(ba), span(bb));
            if s1 < e2 && s2 < e1 {
                let (p, q) = (pt(&ba["center_uv_mm"]), pt(&bb["center_uv_mm"]));
                let dist = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
                assert!(dist >= 2.0 * head_r, "bolts at {p:?} and {q:?} collide");
            }
        }
    }
    // Round holes appear in exactly the layers bolts span: count, per layer, the hole rings of the
    // parts that are circles of the head or shank size centred on a bolt.
    for (j, layer) in layers.iter().enumerate() {
        let expected = bolts
            .iter()
            .filter(|b| {
                let (s, e) = span(b);
                (s..e).contains(&j)
            })
            .count();
        let mut found = 0;
        for poly in polys(&layer["parts"]) {
            for h in &poly.holes {
                let (a, c) = ring_area_centroid(h);
                let on_bolt = bolts.iter().any(|b| {
                    let p = pt(&b["center_uv_mm"]);
                    ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sqrt() < 0.01
                });
                let round = [head_r, shank_r]
                    .iter()
                    .any(|r| (a / (std::f64::consts::PI * r * r) - 1.0).abs() < 0.02);
                if on_bolt && round {
                    found += 1;
                }
            }
        }
        assert_eq!(found, expected, "bolt holes in layer {j}");
    }
}

#[test]
fn auto_takes_bolts_and_bolt_profiles_are_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let out = design(tmp.path(), "auto", &["--bolt", "M10x50"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["load"], "bolts");
    assert_eq!(r["bolts"]["bolt"], "M10x50");

    let bad = design(tmp.path(), "bolts", &["--bolt", "M99"]);
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("M99") && err.contains("M8x40"), "{err}");
    let wrong = design(tmp.path(), "bolts", &["--bolt", "water"]);
    let err = String::from_utf8_lossy(&wrong.stderr);
    assert!(
        !wrong.status.success() && err.contains("not a bolt type"),
        "{err}"
    );
}

#[test]
fn a_stack_shorter_than_a_bolt_is_explained() {
    let tmp = tempfile::tempdir().unwrap();
    let c = cube();
    let out = run(&[
        "design",
        &c,
        "--scale",
        "40",
        "--waterline",
        "85%",
        "--load",
        "bolts",
        "--no-verify",
        "--out",
        tmp.path().to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no room for a M8x40 bolt") && err.contains("spans 15 layers"),
        "{err}"
    );
    assert!(!tmp.path().join("design.json").exists());
}

#[test]
fn a_request_too_heavy_for_any_hollowing_says_so_with_bolts_too() {
    let dir = tempfile::tempdir().unwrap();
    let o = common::run_here(&[
        "design",
        common::data("spot.stl").to_str().unwrap(),
        "--up",
        "1,0,0",
        "--height",
        "100",
        "--waterline",
        "20%",
        "--load",
        "bolts",
        "--pixel",
        "8",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let e = common::err(&o);
    assert!(e.contains("too heavy"), "{e}");
}
