//! `buoyant design --load bolts`: a request hollowing cannot meet becomes feasible with embedded
//! bolts, checked independently on design.json's polygons.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_buoyant"))
        .args(args)
        .output()
        .expect("run buoyant")
}

fn cube() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/cube_unit.stl")
        .display()
        .to_string()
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

type Pt = [f64; 2];

fn pt(v: &Value) -> Pt {
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
}

fn rings(poly: &Value) -> Vec<Vec<Pt>> {
    let mut out = vec![poly["outer"].as_array().unwrap().iter().map(pt).collect()];
    for h in poly["holes"].as_array().unwrap() {
        out.push(h.as_array().unwrap().iter().map(pt).collect());
    }
    out
}

fn ring_contains(r: &[Pt], p: Pt) -> bool {
    let mut inside = false;
    for k in 0..r.len() {
        let (a, b) = (r[k], r[(k + 1) % r.len()]);
        if (a[1] > p[1]) != (b[1] > p[1])
            && p[0] < a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0])
        {
            inside = !inside;
        }
    }
    inside
}

/// Whether `p` is inside the multipolygon (even-odd over all rings).
fn contains(mp: &Value, p: Pt) -> bool {
    mp.as_array().unwrap().iter().any(|poly| {
        let rs = rings(poly);
        ring_contains(&rs[0], p) && !rs[1..].iter().any(|h| ring_contains(h, p))
    })
}

fn seg_dist(p: Pt, a: Pt, b: Pt) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p[0] - a[0] - t * dx).powi(2) + (p[1] - a[1] - t * dy).powi(2)).sqrt()
}

/// Distance from `p` to the nearest edge of any ring of the multipolygon.
fn boundary_dist(mp: &Value, p: Pt) -> f64 {
    let mut d = f64::INFINITY;
    for poly in mp.as_array().unwrap() {
        for r in rings(poly) {
            for k in 0..r.len() {
                d = d.min(seg_dist(p, r[k], r[(k + 1) % r.len()]));
            }
        }
    }
    d
}

fn ring_area_centroid(r: &[Pt]) -> (f64, Pt) {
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
            let region = &layer["region"];
            assert!(contains(region, c), "bolt at {c:?} outside C_{j}");
            let d = boundary_dist(region, c);
            assert!(d >= head_r, "bolt at {c:?}: {d} mm from the edge of C_{j}");
            // And there is a hole in the wood there.
            assert!(
                !contains(&layer["parts"], c),
                "no hole for the bolt at {c:?} in layer {j}"
            );
        }
        if s > 0 {
            assert!(
                contains(&layers[s - 1]["parts"], c),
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
        for poly in layer["parts"].as_array().unwrap() {
            for h in &rings(poly)[1..] {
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
