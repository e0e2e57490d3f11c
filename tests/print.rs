//! `buoyant print` end to end: hollowing a sphere for 3D printing, the output STL checked independently.

mod common;

use common::{data, run_here as run};

use buoyant::mesh::load;
use buoyant::mesh::shapes::cuboid;
use buoyant::print::voxel::point_triangle_dist2;

#[test]
fn sphere_half_submerged_is_hollowed_to_the_right_mass() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let sphere = data("sphere_r1_ico5.stl");
    let o = run(&[
        "print",
        sphere.to_str().unwrap(),
        "--height",
        "60",
        "--waterline",
        "50%",
        "--material",
        "photopolymer",
        "--voxel",
        "1",
        "--wall",
        "1.5",
        "--out",
        out,
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "feasible",
        "variables",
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
        f("mass_error_pct").abs() < 0.5,
        "mass error {}",
        f("mass_error_pct")
    );
    // Half a sphere of water for a 1.185 g/cm3 solid: most of the inside must go.
    let target = 0.5 * 4.0 / 3.0 * std::f64::consts::PI * 30f64.powi(3) / 1000.0;
    assert!((f("target_mass_g") - target).abs() / target < 2e-3);
    // C_G on the vertical through C_B, within half a voxel, and below the metacentre.
    assert!(f("cg_offset_mm") < 0.5, "offset {}", f("cg_offset_mm"));
    assert!(f("gm_mm") > 0.0);
    assert!(
        r["center_of_gravity_mm"][2].as_f64().unwrap() < 30.0,
        "voids at the top lower C_G"
    );

    // The STL loads back through our own loader as closed, with one void.
    let stl = dir.path().join("hollowed.stl");
    let loaded = load(&stl, &Default::default()).expect("output is a valid closed mesh");
    assert!(
        loaded.warnings.iter().all(|w| !w.contains("inside-out")),
        "{:?}",
        loaded.warnings
    );
    assert_eq!(loaded.mesh.shell_count(), 2);
    let (vol, _) = loaded.mesh.volume_and_centroid();
    let want = f("mass_g") / 1.185 * 1000.0;
    assert!(
        (vol - want).abs() / want < 5e-3,
        "material volume {vol} vs mass/density {want}"
    );

    // No void point closer than the wall to the outer surface (brute force over sampled points).
    let m = &loaded.mesh;
    let shell = m.shell_of_face();
    let outer_shell = shell[0];
    let outer: Vec<[[f64; 3]; 3]> = (0..m.faces().len())
        .filter(|&f| shell[f] == outer_shell)
        .map(|f| m.triangle(f))
        .collect();
    let void_faces: Vec<usize> = (0..m.faces().len())
        .filter(|&f| shell[f] != outer_shell)
        .collect();
    assert!(!void_faces.is_empty());
    let step = (void_faces.len() / 1500).max(1);
    let mut min_d = f64::INFINITY;
    for &f in void_faces.iter().step_by(step) {
        let t = m.triangle(f);
        for p in [
            t[0],
            [
                (t[0][0] + t[1][0] + t[2][0]) / 3.0,
                (t[0][1] + t[1][1] + t[2][1]) / 3.0,
                (t[0][2] + t[1][2] + t[2][2]) / 3.0,
            ],
        ] {
            let d = outer
                .iter()
                .map(|&o| point_triangle_dist2(p, o))
                .fold(f64::INFINITY, f64::min)
                .sqrt();
            min_d = min_d.min(d);
        }
    }
    assert!(
        min_d >= 1.5 - 1e-3,
        "a void point is {min_d} mm from the outside"
    );
    assert!(dir.path().join("report.json").exists());
}

fn expect_no_design(args: &[&str], needle: &str) {
    let o = run(args);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains(needle) && !e.contains("panicked"), "{e}");
}

#[test]
fn infeasible_requests_are_explained() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    let sphere = data("sphere_r1_ico5.stl");
    let s = sphere.to_str().unwrap();
    // 5 % submerged: even hollowed to the walls it is too heavy.
    expect_no_design(
        &[
            "print",
            s,
            "--height",
            "60",
            "--waterline",
            "5%",
            "--out",
            out,
        ],
        "too heavy",
    );
    // Fully under a fluid denser than PLA: even solid it is too light.
    expect_no_design(
        &[
            "print",
            s,
            "--height",
            "60",
            "--waterline",
            "200%",
            "--material",
            "pla",
            "--fluid-density",
            "1.3",
            "--out",
            out,
        ],
        "too light",
    );
    // A tall column floating upright: its fixed walls keep C_G above the metacentre.
    let col = dir.path().join("column.stl");
    cuboid([0.0; 3], [60.0, 60.0, 300.0])
        .into_mesh()
        .unwrap()
        .write_stl(&col)
        .unwrap();
    expect_no_design(
        &[
            "print",
            col.to_str().unwrap(),
            "--waterline",
            "50%",
            "--voxel",
            "2",
            "--out",
            out,
        ],
        "no stable design",
    );
    expect_no_design(
        &[
            "print",
            s,
            "--waterline",
            "50%",
            "--material",
            "water",
            "--out",
            out,
        ],
        "not a printing material",
    );
    expect_no_design(
        &[
            "print",
            s,
            "--waterline",
            "50%",
            "--voxel",
            "0",
            "--out",
            out,
        ],
        "--voxel",
    );
    assert!(
        !dir.path().join("out").join("hollowed.stl").exists(),
        "nothing written on failure"
    );
}
