//! `buoyant design` end to end: hollowing plywood layers to float as asked, checked independently.

mod common;

use std::path::Path;

use common::{boundary_dist, data, inside, polys, run_here as run, write_box};

#[test]
fn box_is_hollowed_to_float_at_the_request() {
    let dir = tempfile::tempdir().unwrap();
    // Solid plywood would float at 0.63 * 60 = 37.8 mm; ask for 25 mm.
    let b = write_box(dir.path(), "box.stl", [200.0, 120.0, 60.0]);
    let out = dir.path().join("out");
    let o = run(&[
        "design",
        &b,
        "--waterline",
        "25",
        "--material",
        "plywood-3mm",
        "--wall",
        "6",
        "--overlap",
        "4",
        "--pixel",
        "1",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "layers",
        "variables",
        "feasible",
        "mass_g",
        "target_mass_g",
        "mass_error_pct",
        "center_of_gravity_mm",
        "center_of_buoyancy_mm",
        "cg_offset_mm",
        "gm_mm",
        "predicted_heel_deg",
        "solve_ms",
    ] {
        assert!(r.get(k).is_some(), "missing {k}");
    }
    let f = |k: &str| r[k].as_f64().unwrap();
    assert!(
        f("mass_error_pct").abs() < 0.1,
        "mass error {} %",
        f("mass_error_pct")
    );
    assert!(
        f("cg_offset_mm") < 0.5,
        "C_G off the vertical by {} mm",
        f("cg_offset_mm")
    );
    assert!(f("gm_mm") > 0.0);
    assert_eq!(r["layers"].as_u64().unwrap(), 19);

    // Independent check of the written design: every cut-out inside its C_i, walls and overlaps kept.
    let d: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("design.json")).unwrap()).unwrap();
    let layers = d["layers"].as_array().unwrap();
    let n = layers.len();
    assert!(
        polys(&layers[0]["cutout"]).is_empty() && polys(&layers[n - 1]["cutout"]).is_empty(),
        "top and bottom uncut"
    );
    let mut cut_layers = 0;
    for (i, l) in layers.iter().enumerate() {
        let cut = polys(&l["cutout"]);
        if cut.is_empty() {
            continue;
        }
        cut_layers += 1;
        let region = polys(&l["region"]);
        let outline = polys(&l["outline"]);
        for poly in &cut {
            for r in std::iter::once(&poly.outer).chain(&poly.holes) {
                for &p in r {
                    assert!(
                        inside(p, &region) || boundary_dist(p, &region) < 1e-6,
                        "layer {i}: cut-out point {p:?} outside C_i"
                    );
                    assert!(
                        boundary_dist(p, &outline) >= 6.0 - 1e-6,
                        "layer {i}: wall thinner than 6 mm at {p:?}"
                    );
                    for j in [i - 1, i + 1] {
                        let nb = polys(&layers[j]["outline"]);
                        assert!(
                            inside(p, &nb),
                            "layer {i}: cut-out point {p:?} over nothing in layer {j}"
                        );
                        assert!(
                            boundary_dist(p, &nb) >= 4.0 - 1e-6,
                            "layer {i}: overlap with layer {j} under 4 mm"
                        );
                    }
                }
            }
        }
    }
    assert!(cut_layers > 0);
}

#[test]
fn tilted_slicing_keeps_the_hydrostatics() {
    use buoyant::mesh::pose::{PoseSpec, pose};
    use buoyant::mesh::{Mesh, load};
    use buoyant::physics::hydrostatics::hydrostatics;
    let spot = load(&data("spot.stl"), &Default::default()).unwrap().mesh;
    let posed = pose(
        &spot,
        &PoseSpec {
            height_mm: Some(120.0),
            ..Default::default()
        },
    )
    .unwrap();
    let m = posed.mesh();
    for dir in [[0.0, 0.0, 1.0], [0.3, 0.0, 1.0], [0.2, -0.4, 1.0]] {
        let s = buoyant::design::slice::slice(m.vertices(), m.faces(), dir, 3.175).unwrap();
        let (v, f) = s.to_mesh().unwrap();
        let (stack, _) = Mesh::from_indexed(v, f, Path::new("stack")).unwrap();
        for h in [40.0, 60.0, 80.0] {
            let (a, b) = (hydrostatics(m, h), hydrostatics(&stack, h));
            let rel = |x: f64, y: f64| (x - y).abs() / y.abs();
            assert!(
                rel(b.displaced_volume_mm3, a.displaced_volume_mm3) < 0.01,
                "{dir:?} h {h}: V"
            );
            assert!(
                rel(b.waterplane.area_mm2, a.waterplane.area_mm2) < 0.05,
                "{dir:?} h {h}: waterplane"
            );
            // Centre of buoyancy within a layer thickness.
            let d = (0..3)
                .map(|k| (a.center_of_buoyancy_mm[k] - b.center_of_buoyancy_mm[k]).powi(2))
                .sum::<f64>();
            assert!(d.sqrt() < 3.175, "{dir:?} h {h}: C_B moved {}", d.sqrt());
        }
    }
}

fn expect_no_design(args: &[&str], needles: &[&str]) {
    let o = run(args);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    for n in needles {
        assert!(e.contains(n), "{e} lacks {n}");
    }
}

#[test]
fn infeasible_requests_are_explained() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    let b = write_box(dir.path(), "box.stl", [200.0, 120.0, 60.0]);
    let common = [
        "--wall",
        "6",
        "--overlap",
        "4",
        "--pixel",
        "2",
        "--out",
        out,
    ];
    fn with<'a>(b: &'a str, w: &'a str, common: &[&'a str]) -> Vec<&'a str> {
        let mut v = vec!["design", b, "--waterline", w];
        v.extend_from_slice(common);
        v
    }
    expect_no_design(
        &with(&b, "3", &common),
        &["too heavy", "raise the waterline", "--wall"],
    );
    expect_no_design(&with(&b, "80%", &common), &["too light", "loading"]);
    expect_no_design(
        &[
            "design",
            &b,
            "--waterline",
            "25",
            "--wall",
            "3",
            "--overlap",
            "5",
            "--out",
            out,
        ],
        &["--overlap", "--wall"],
    );
    let col = write_box(dir.path(), "column.stl", [60.0, 60.0, 300.0]);
    expect_no_design(
        &[
            "design",
            &col,
            "--waterline",
            "30%",
            "--wall",
            "4",
            "--overlap",
            "3",
            "--out",
            out,
        ],
        &["no stable design"],
    );
    assert!(
        !dir.path().join("out").join("design.json").exists(),
        "nothing written on failure"
    );
}

#[test]
fn an_infeasible_request_is_its_own_error_variant() {
    // Callers (the ui's 422) tell "no design meets this" from a bad value by the variant, not
    // by the message's words; the message stays the CLI's.
    let dir = tempfile::tempdir().unwrap();
    let b = write_box(dir.path(), "box.stl", [200.0, 120.0, 60.0]);
    let model = buoyant::physics::analyze::AnalyzeOptions {
        waterline: Some(buoyant::mesh::pose::Waterline::Mm(3.0)),
        fluid_density_g_cm3: 1.0,
        ..Default::default()
    };
    let mut opts = buoyant::design::DesignOptions::new(model, &dir.path().join("out"));
    opts.pixel_mm = 2.0;
    let got = buoyant::design::design(
        Path::new(&b),
        &opts,
        &mut buoyant::util::timings::Timings::start(),
    );
    match got {
        Err(buoyant::Error::Infeasible(m)) => {
            assert!(m.contains(": no design: too heavy"), "{m}")
        }
        Err(e) => panic!("not Error::Infeasible: {e:?}"),
        Ok(_) => panic!("a 3 mm waterline on a 60 mm plywood box has a design"),
    }
}
