//! `buoyant verify` end to end: a design verifies within its predicted heel, and a deliberately
//! offset design is found tilted by the amount its offset implies.

mod common;

use std::path::Path;

use common::run_here as run;

use buoyant::mesh::shapes::cuboid;
use buoyant::verify::{VerifyOptions, read_design, verify};

/// A 200 x 120 x 60 box designed to float at 25 mm (solid plywood would float at 37.8 mm).
fn box_design(dir: &Path) -> std::path::PathBuf {
    let stl = dir.join("box.stl");
    cuboid([0.0; 3], [200.0, 120.0, 60.0])
        .into_mesh()
        .unwrap()
        .write_stl(&stl)
        .unwrap();
    let out = dir.join("design");
    let o = run(&[
        "design",
        stl.to_str().unwrap(),
        "--waterline",
        "25",
        "--wall",
        "6",
        "--overlap",
        "4",
        "--pixel",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // design prints the one-line verdict too.
    assert!(String::from_utf8_lossy(&o.stderr).contains("verify: floats stably"));
    out
}

#[test]
fn a_design_verifies_within_its_predicted_heel() {
    let dir = tempfile::tempdir().unwrap();
    let out = box_design(dir.path());
    let o = run(&[
        "verify",
        out.to_str().unwrap(),
        "--monte-carlo",
        "300",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "achieved_heel_deg",
        "achieved_trim_deg",
        "orientation_error_deg",
        "waterline_error_mm",
        "gm_mm",
        "stable",
        "tilt_per_density_pct_deg",
        "mc_p95_orientation_error_deg",
        "vanishing_stability_deg",
    ] {
        assert!(r.get(k).is_some(), "missing {k}");
    }
    let d = read_design(&out).unwrap();
    let f = |k: &str| r[k].as_f64().unwrap();
    assert!(r["stable"].as_bool().unwrap());
    assert!(
        f("orientation_error_deg") <= d.report.predicted_heel_deg + 0.01,
        "{}",
        f("orientation_error_deg")
    );
    // The rounding leaves a mass error of a few pixels: the waterline moves by mass / (rho A).
    let dm = d.report.mass_error_g;
    let expect = dm * 1000.0 / (1.0 * 200.0 * 120.0);
    assert!(
        (f("waterline_error_mm") - expect).abs() < 0.01,
        "{} vs {expect}",
        f("waterline_error_mm")
    );
    assert!((f("gm_mm") - d.report.gm_mm).abs() < 0.5);
    // Per-layer density noise of 0.0089 g/cm3 tilts a symmetric box only a little.
    assert!(f("mc_p95_orientation_error_deg") > 0.0 && f("mc_p95_orientation_error_deg") < 1.0);
    assert!(out.join("verify.json").exists() && out.join("gz.png").exists());
    let png = std::fs::read(out.join("gz.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn an_offset_design_tilts_by_the_offset() {
    let dir = tempfile::tempdir().unwrap();
    let out = box_design(dir.path());
    let mut d = read_design(&out).unwrap();
    // Cut a 4 x 80 mm slot into the left wall (x in 1..5) of every middle layer: lighter on the left.
    let n = d.layers.len();
    let mut removed = 0.0;
    for l in &mut d.layers[2..n - 2] {
        let hole = vec![[1.0, 20.0], [1.0, 100.0], [5.0, 100.0], [5.0, 20.0]];
        l.parts[0].holes.push(hole);
        removed += 4.0 * 80.0 * d.frame.thickness_mm * d.density_g_cm3 / 1000.0;
    }
    let r = verify(
        &d,
        &VerifyOptions {
            monte_carlo: 0,
            ..Default::default()
        },
    )
    .unwrap();
    // The slots move C_G right by removed * (100 - 3) / mass; the box trims (about y, its stiff
    // axis, GM_L = gm_max) until C_B is under it: tan(angle) = offset / GM_L for small angles.
    let offset = r.center_of_gravity_mm[0] - d.hydrostatics.center_of_buoyancy_mm[0];
    let want = removed * (100.0 - 3.0) / r.mass_g;
    assert!(
        (offset - want).abs() < 0.01 * want,
        "C_G moved {offset} mm, slots imply {want}"
    );
    let expect = offset.atan2(r.gm_max_mm).to_degrees();
    assert!(
        expect > 0.3,
        "the test offset should be noticeable: {expect}"
    );
    assert!(
        (r.orientation_error_deg - expect).abs() < 0.05 * expect,
        "tilt {} vs offset-implied {expect}",
        r.orientation_error_deg
    );
    assert!(r.achieved_trim_deg.abs() > 0.9 * expect && r.achieved_heel_deg.abs() < 0.01);
    assert!(r.stable);
}

#[test]
fn verify_without_a_design_says_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&["verify", dir.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("design.json") && e.contains("buoyant design"),
        "{e}"
    );
    std::fs::write(dir.path().join("design.json"), b"{ not json").unwrap();
    let o = run(&["verify", dir.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a design file"));
}

/// A frustum leaning to +x: 100 x 60 mm at the bottom, 70 x 45 mm at the top (flush on the +x
/// side), 48 mm tall. Layer footprints shrink upward, so the largest-first nester fills sheet 1
/// with the bottom layers; layer centroids move 15 mm in x from bottom to top.
fn leaning_frustum(path: &Path) {
    let mut soup = cuboid([0.0; 3], [1.0, 1.0, 1.0]);
    for p in &mut soup.vertices {
        let z = p[2];
        let (x0, x1) = (30.0 * z, 100.0);
        let (y0, y1) = (7.5 * z, 60.0 - 7.5 * z);
        *p = [x0 + p[0] * (x1 - x0), y0 + p[1] * (y1 - y0), 48.0 * z];
    }
    soup.into_mesh().unwrap().write_stl(path).unwrap();
}

#[test]
fn interleaved_sheets_spread_density_errors_over_the_stack() {
    let dir = tempfile::tempdir().unwrap();
    let stl = dir.path().join("frustum.stl");
    leaning_frustum(&stl);
    let mut report = Vec::new();
    for order in ["sequential", "interleave"] {
        let out = dir.path().join(order);
        // The small K40 bed makes a few sheets; no part-in-part, a fixed strip side and no search
        // time keep which layers share a sheet down to the order alone.
        let o = run(&[
            "make",
            stl.to_str().unwrap(),
            "--waterline",
            "14",
            "--wall",
            "5",
            "--overlap",
            "3",
            "--pixel",
            "2",
            "--machine",
            "k40-grbl",
            "--no-part-in-part",
            "--strip-side",
            "0",
            "--scale",
            "1.25",
            "--time-budget",
            "0",
            "--order",
            order,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
        let sheets = summary["sheets"].as_u64().unwrap();
        let o = run(&[
            "verify",
            out.to_str().unwrap(),
            "--monte-carlo",
            "4000",
            "--json",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(r["mc_density_unit"], "sheet", "{order}");
        assert_eq!(r["mc_sheets"].as_u64(), Some(sheets), "{order}");
        assert!(
            sheets >= 3,
            "{order}: {sheets} sheets are too few to tell the orders apart"
        );
        report.push((
            sheets,
            r["mc_p95_orientation_error_deg"].as_f64().unwrap(),
            r["mc_p95_waterline_error_mm"].as_f64().unwrap(),
        ));
    }
    // Sequential: each sheet holds a run of neighbouring layers, all off-centre the same way, so
    // one dense sheet shifts C_G sideways. Interleaved: every sheet holds layers from the whole
    // stack, whose offsets largely cancel, so the same sheet-to-sheet spread tilts it less. The
    // waterline depends on the total mass only, about the same either way; the factor leaves
    // room for the sampling noise of a 95th percentile of 4000 draws (about 3 %).
    let (seq, int) = (report[0], report[1]);
    assert!(
        int.1 < 0.7 * seq.1,
        "orientation p95: interleave {} deg vs sequential {} deg ({} vs {} sheets)",
        int.1,
        seq.1,
        int.0,
        seq.0
    );
}
