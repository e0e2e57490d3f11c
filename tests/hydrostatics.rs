//! Hydrostatics against the reference table of tests/data (exact for the polyhedra) and closed forms.

mod common;

use std::path::Path;

use buoyant::mesh::pose::{Orientation, PoseSpec, pose};
use buoyant::mesh::shapes::{cuboid, torus, uv_sphere};
use buoyant::mesh::{LoadOptions, Mesh, Units, load};
use buoyant::physics::hydrostatics::{
    Hydrostatics, equilibrium_waterline_mm, hydrostatics, solid_mass,
};

fn data(name: &str) -> Mesh {
    load(&common::data(name), &Default::default()).unwrap().mesh
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

fn check(name: &str, got: f64, want: f64, tol: f64) {
    assert!(
        rel(got, want) <= tol,
        "{name}: got {got}, want {want} (rel {:.2e} > {tol:.0e})",
        rel(got, want)
    );
}

/// (mesh, h, V, KB, waterplane area, BM_T, BM_L, BM_min) from tests/data's reference table.
type Row = (&'static str, f64, f64, f64, f64, f64, f64, f64);
const TABLE: &[Row] = &[
    (
        "box_barge_10x4x2.stl",
        1.0,
        40.0,
        0.5,
        40.0,
        1.333333,
        8.333333,
        1.333333,
    ),
    (
        "cube_unit.stl",
        0.25,
        0.25,
        0.125,
        1.0,
        0.3333333,
        0.3333333,
        0.3333333,
    ),
    (
        "sphere_r1_ico5.stl",
        1.0,
        2.093262,
        0.6250677,
        3.140592,
        0.3750097,
        0.3749184,
        0.3749184,
    ),
    (
        "cylinder_r1_h2.stl",
        1.0,
        3.141277,
        0.5,
        3.141277,
        0.2499749,
        0.2499749,
        0.2499749,
    ),
    (
        "wigley_hull.stl",
        0.0625,
        0.002777151,
        0.03906372,
        0.06666204,
        0.01371516,
        1.200132,
        0.01371516,
    ),
    (
        "spot.stl", 0.687884, 0.3591292, 0.4375346, 0.762301, 0.213444, 0.07864432, 0.07864432,
    ),
    (
        "blub.stl", 0.8, 0.7650892, 0.532099, 1.332068, 0.5178896, 0.09083668, 0.09083668,
    ),
    (
        "teapot_solid.stl",
        3.0,
        231.8641,
        1.712602,
        96.92691,
        2.942656,
        3.672985,
        2.942656,
    ),
];

#[test]
fn reference_table_reproduced() {
    for &(name, h, v, kb, wpa, bmt, bml, bmmin) in TABLE {
        let m = data(name);
        let hs = hydrostatics(&m, h);
        // The table has 7 significant digits: agreement to its last digit is ~1e-6 relative.
        let tol = 1e-6;
        check(&format!("{name} V"), hs.displaced_volume_mm3, v, tol);
        check(&format!("{name} KB"), hs.center_of_buoyancy_mm[2], kb, tol);
        check(
            &format!("{name} waterplane"),
            hs.waterplane.area_mm2,
            wpa,
            tol,
        );
        check(
            &format!("{name} BM_T"),
            hs.waterplane.ixx_mm4 / hs.displaced_volume_mm3,
            bmt,
            tol,
        );
        check(
            &format!("{name} BM_L"),
            hs.waterplane.iyy_mm4 / hs.displaced_volume_mm3,
            bml,
            tol,
        );
        check(&format!("{name} BM_min"), hs.bm_min_mm, bmmin, tol);
        check(&format!("{name} z_M"), hs.metacenter_z_mm, kb + bmmin, 2e-6);
        assert_eq!(hs.cavities, 0, "{name} has no cavity");
    }
}

#[test]
fn closed_forms() {
    // Box barge: KB = T/2, BM = B^2 / 12T.
    let b = data("box_barge_10x4x2.stl");
    for t in [0.3, 1.0, 1.7] {
        let hs = hydrostatics(&b, t);
        check("barge KB", hs.center_of_buoyancy_mm[2], t / 2.0, 1e-12);
        check("barge BM", hs.bm_min_mm, 16.0 / (12.0 * t), 1e-12);
    }
    // Wigley hull: V = 4/9 LBT, waterplane 2/3 LB, KB = 5T/8 (the polyhedron approximates them).
    let w = data("wigley_hull.stl");
    let (lo, hi) = w.bounds();
    let (l, bb, t) = (hi[0] - lo[0], hi[1] - lo[1], 0.0625);
    let hs = hydrostatics(&w, t);
    check(
        "wigley V",
        hs.displaced_volume_mm3,
        4.0 / 9.0 * l * bb * t,
        2e-3,
    );
    check(
        "wigley WP",
        hs.waterplane.area_mm2,
        2.0 / 3.0 * l * bb,
        2e-3,
    );
    check(
        "wigley KB",
        hs.center_of_buoyancy_mm[2],
        5.0 * t / 8.0,
        2e-3,
    );
    // Sphere: KM = R at any draft.
    let s = data("sphere_r1_ico5.stl");
    for h in [0.4, 1.0, 1.6] {
        check("sphere KM", hydrostatics(&s, h).metacenter_z_mm, 1.0, 2e-3);
    }
}

/// The cup of tests/data (cm, 1.18 g/cm3): floats only because its dry cavity counts.
#[test]
fn cup_cavity_case() {
    let cup = load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/cup_open.stl"),
        &LoadOptions {
            units: Units::Cm,
            ..Default::default()
        },
    )
    .unwrap()
    .mesh;
    let solid = solid_mass(&cup, 1.18);
    check("cup material volume", solid.volume_mm3, 110_371.9, 1e-5);
    check("cup mass", solid.mass_g, 130.239, 1e-5);
    check("cup KG", solid.center_of_gravity_mm[2], 35.705, 1e-4);
    let t = equilibrium_waterline_mm(&cup, solid.mass_g, 1.0).expect("the cup floats");
    check("cup draft", t, 25.9128, 1e-4);
    let hs = hydrostatics(&cup, t);
    check("cup V", hs.displaced_volume_mm3, 130_238.9, 1e-4);
    check("cup KB", hs.center_of_buoyancy_mm[2], 12.9564, 1e-4);
    check("cup waterplane", hs.waterplane.area_mm2, 5026.04, 1e-4);
    check("cup BM_min", hs.bm_min_mm, 15.4348, 1e-4);
    check(
        "cup GM",
        hs.metacenter_z_mm - solid.center_of_gravity_mm[2],
        -7.3137,
        1e-4,
    );
    assert_eq!(hs.cavities, 1);
    // Counting only the material it would sink: 110.4 cm3 of material is less than 130.2 cm3 needed.
    let full = hydrostatics(&cup, 89.0);
    assert!(full.material_below_volume_mm3 < solid.mass_g * 1000.0);
    assert!(rel(hs.material_below_volume_mm3, hs.displaced_volume_mm3) > 0.5);
}

#[test]
fn ring_lying_flat_hole_is_not_displacement() {
    let ring = torus([0.0, 0.0, 10.0], 30.0, 10.0, 96, 48)
        .into_mesh()
        .unwrap();
    let hs = hydrostatics(&ring, 10.0);
    let whole = ring.volume_and_centroid().0;
    // Half the torus is under water; the hole is open to the water underneath.
    check("ring V", hs.displaced_volume_mm3, whole / 2.0, 1e-9);
    assert_eq!(hs.cavities, 0);
    assert_eq!(hs.cavity_volume_mm3, 0.0);
    // Waterplane is the annulus, not the disc.
    let annulus = std::f64::consts::PI * (40f64.powi(2) - 20f64.powi(2));
    check("ring waterplane", hs.waterplane.area_mm2, annulus, 3e-3);
}

#[test]
fn hollow_sphere_void_counts_and_mass_excludes_it() {
    let outer = uv_sphere([0.0, 0.0, 50.0], 50.0, 48, 96);
    let inner = uv_sphere([0.0, 0.0, 50.0], 40.0, 48, 96).inverted();
    let m = outer.clone().join(inner).into_mesh().unwrap();
    let solid_outer = outer.into_mesh().unwrap();
    for h in [30.0, 50.0, 70.0, 120.0] {
        let hs = hydrostatics(&m, h);
        let envelope = hydrostatics(&solid_outer, h);
        check(
            "hollow sphere V = envelope",
            hs.displaced_volume_mm3,
            envelope.displaced_volume_mm3,
            1e-12,
        );
        check(
            "waterplane = envelope",
            hs.waterplane.area_mm2.max(1e-300),
            envelope.waterplane.area_mm2.max(1e-300),
            1e-12,
        );
        if h > 10.0 {
            assert!(hs.cavity_volume_mm3 > 0.0);
        }
    }
    let shell = solid_mass(&m, 1.0);
    let v_void = uv_sphere([0.0; 3], 40.0, 48, 96)
        .into_mesh()
        .unwrap()
        .volume_and_centroid()
        .0;
    let v_out = solid_outer.volume_and_centroid().0;
    check(
        "shell mass excludes the void",
        shell.volume_mm3,
        v_out - v_void,
        1e-12,
    );
}

#[test]
fn catamaran_has_two_waterplane_pieces() {
    // Two 100 x 10 x 10 hulls, 30 apart, waterline 5 (whatever joins them above the water does
    // not change anything below it).
    let cat = cuboid([0.0, 0.0, 0.0], [100.0, 10.0, 10.0])
        .join(cuboid([0.0, 40.0, 0.0], [100.0, 50.0, 10.0]))
        .into_mesh();
    let m = cat.unwrap();
    let hs = hydrostatics(&m, 5.0);
    check(
        "cat V",
        hs.displaced_volume_mm3,
        2.0 * 100.0 * 10.0 * 5.0,
        1e-12,
    );
    check("cat waterplane", hs.waterplane.area_mm2, 2000.0, 1e-12);
    check(
        "cat centre of roll y",
        hs.waterplane.center_of_roll_mm[1],
        25.0,
        1e-12,
    );
    // Ixx of two strips at +-20 from the centre: 2 (100*10^3/12 + 1000 * 20^2).
    let ixx = 2.0 * (100.0 * 1000.0 / 12.0 + 1000.0 * 400.0);
    check("cat Ixx (parallel axis)", hs.waterplane.ixx_mm4, ixx, 1e-12);
    assert_eq!(hs.cavities, 0);
}

#[test]
fn box_barge_on_its_side_via_up() {
    let b = data("box_barge_10x4x2.stl");
    // Model-frame +y up: the 4-wide side becomes the height, the 2 side the beam.
    let posed = pose(
        &b,
        &PoseSpec {
            orientation: Orientation::Up([0.0, 1.0, 0.0]),
            ..Default::default()
        },
    )
    .unwrap();
    assert!((posed.height_mm() - 4.0).abs() < 1e-12);
    let (lo, _) = posed.mesh().bounds();
    assert!(lo[2].abs() < 1e-12, "lowest point at z = 0");
    let hs: Hydrostatics = hydrostatics(posed.mesh(), 1.0);
    check("side V", hs.displaced_volume_mm3, 10.0 * 2.0 * 1.0, 1e-12);
    check("side KB", hs.center_of_buoyancy_mm[2], 0.5, 1e-12);
    check("side BM", hs.bm_min_mm, 4.0 / 12.0, 1e-12);
}

#[test]
fn totally_submerged_body() {
    let s = data("sphere_r1_ico5.stl");
    let hs = hydrostatics(&s, 5.0);
    assert!(hs.submerged);
    check(
        "submerged V",
        hs.displaced_volume_mm3,
        s.volume_and_centroid().0,
        1e-12,
    );
    assert_eq!(hs.waterplane.area_mm2, 0.0);
    assert_eq!(hs.waterplane.i_min_mm4, 0.0);
    assert_eq!(hs.metacenter_z_mm, hs.center_of_buoyancy_mm[2]);
    check("submerged KB", hs.center_of_buoyancy_mm[2], 1.0, 1e-9);
}

#[test]
fn sealed_void_in_submerged_hull_and_ball_in_void() {
    // A box with a sealed void holding a loose ball: the ball sits inside the dry void.
    let m = cuboid([0.0; 3], [100.0, 100.0, 100.0])
        .join(cuboid([10.0; 3], [90.0; 3]).inverted())
        .join(uv_sphere([50.0, 50.0, 30.0], 15.0, 24, 48))
        .into_mesh()
        .unwrap();
    for h in [20.0, 40.0, 60.0, 200.0] {
        let hs = hydrostatics(&m, h);
        let want = 100.0 * 100.0 * h.min(100.0);
        check("envelope volume", hs.displaced_volume_mm3, want, 1e-12);
    }
}
