//! Meshes made of several closed shells that cross each other: read as the union of their solid
//! parts (with a warning), or refused with `--no-union`; touching and nested shells unchanged.

mod common;

use std::f64::consts::PI;
use std::path::Path;

use buoyant::mesh::shapes::{Soup, cuboid, uv_sphere};
use buoyant::mesh::{BuildOptions, Mesh};
use common::{err, json, run_here as run};

/// Options of a loaded file: intersections checked, unioned unless `union` is false.
fn loaded(union: bool) -> BuildOptions {
    BuildOptions {
        weld_tolerance_mm: 0.0,
        check_intersections: true,
        union,
    }
}

/// Build a soup as a loaded file would be; returns the mesh and the warnings.
fn build(s: &Soup) -> (Mesh, Vec<String>) {
    let (m, r) = Mesh::build(
        s.vertices.clone(),
        s.faces.clone(),
        Path::new("t.stl"),
        &loaded(true),
    )
    .unwrap();
    (m, r.warnings)
}

/// Write the soup as binary STL (float32) exactly as given: no validation, no re-orientation.
fn write_soup(dir: &Path, name: &str, s: &Soup) -> String {
    let mut b = vec![0u8; 80];
    b.extend((s.faces.len() as u32).to_le_bytes());
    for f in &s.faces {
        b.extend([0u8; 12]);
        for &v in f {
            for c in s.vertices[v as usize] {
                b.extend((c as f32).to_le_bytes());
            }
        }
        b.extend([0u8; 2]);
    }
    let p = dir.join(name);
    std::fs::write(&p, b).unwrap();
    p.to_string_lossy().into_owned()
}

/// `buoyant analyze FILE --waterline W --json`, and its stderr.
fn analyze(file: &str, waterline: &str) -> (serde_json::Value, String) {
    let o = run(&["analyze", file, "--waterline", waterline, "--json"]);
    (json(&o), err(&o))
}

fn num(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("no {k} in {v}"))
}

/// A closed prism around the z axis through `c`: radius `r`, from z0 to z1 (mm), `n` sides.
fn cylinder(c: [f64; 2], r: f64, z0: f64, z1: f64, n: usize) -> Soup {
    let mut vertices = vec![[c[0], c[1], z0], [c[0], c[1], z1]];
    for z in [z0, z1] {
        for k in 0..n {
            let a = 2.0 * PI * (k as f64 + 0.5) / n as f64;
            vertices.push([c[0] + r * a.cos(), c[1] + r * a.sin(), z]);
        }
    }
    let (b, t) = (
        |k: usize| (2 + k % n) as u32,
        |k: usize| (2 + n + k % n) as u32,
    );
    let mut faces = Vec::new();
    for k in 0..n {
        faces.push([0, b(k + 1), b(k)]);
        faces.push([1, t(k), t(k + 1)]);
        faces.push([b(k), b(k + 1), t(k + 1)]);
        faces.push([b(k), t(k + 1), t(k)]);
    }
    Soup { vertices, faces }
}

fn two_cubes() -> Soup {
    cuboid([0.0; 3], [10.0; 3]).join(cuboid([5.0; 3], [15.0; 3]))
}

#[test]
fn overlapping_cubes_float_as_their_union() {
    let dir = tempfile::tempdir().unwrap();
    let f = write_soup(dir.path(), "cubes.stl", &two_cubes());
    let (v, e) = analyze(&f, "7.5");
    assert!(
        (num(&v, "displaced_volume_mm3") - 937.5).abs() < 1e-9,
        "{v}"
    );
    assert!((num(&v, "waterplane_area_mm2") - 175.0).abs() < 1e-9, "{v}");
    assert!(
        (num(&v, "material_volume_mm3") - 1875.0).abs() < 1e-9,
        "{v}"
    );
    for needle in [
        "union",
        "shell 1 (12 triangles",
        "shell 2 (12 triangles",
        "0.000 mm3 if read as nested",
        "1875.000 mm3 as the union",
    ] {
        assert!(e.contains(needle), "stderr lacks {needle:?}:\n{e}");
    }
    let (v, _) = analyze(&f, "20");
    assert!(
        (num(&v, "displaced_volume_mm3") - 1875.0).abs() < 1e-9,
        "{v}"
    );
}

#[test]
fn the_union_is_deterministic() {
    let s = cuboid([0.0; 3], [10.0; 3]).join(uv_sphere([9.0, 8.0, 7.0], 5.0, 16, 24));
    let (a, _) = build(&s);
    let (b, _) = build(&s);
    assert_eq!(a.vertices(), b.vertices());
    assert_eq!(a.faces(), b.faces());
}

#[test]
fn sphere_and_cylinder_union_matches_the_closed_form() {
    // A cylinder along the sphere's vertical axis, sticking out at both poles: the lens they
    // share is the sphere inside the infinite cylinder.
    let (r_s, r_c, half) = (10.0, 4.0, 15.0);
    let sphere = uv_sphere([0.0; 3], r_s, 96, 192);
    let cyl = cylinder([0.0, 0.0], r_c, -half, half, 192);
    let v_of = |s: &Soup| s.clone().into_mesh().unwrap().volume_and_centroid().0;
    let (vs, vc) = (v_of(&sphere), v_of(&cyl));
    let (exact_s, exact_c) = (4.0 / 3.0 * PI * r_s.powi(3), PI * r_c * r_c * 2.0 * half);
    let shared = 4.0 / 3.0 * PI * (r_s.powi(3) - (r_s * r_s - r_c * r_c).powf(1.5));
    let exact = exact_s + exact_c - shared;
    // Inscribed tessellations lose at most what each shape alone loses.
    let tessellation = (exact_s - vs) + (exact_c - vc);
    let (m, w) = build(&sphere.join(cyl));
    let v = m.volume_and_centroid().0;
    println!("union {v:.4} mm3, closed form {exact:.4}, tessellation error <= {tessellation:.4}");
    assert!(
        v < exact && exact - v <= tessellation,
        "{v} vs {exact} (+-{tessellation})"
    );
    assert_eq!(m.shell_count(), 1);
    assert!(w.iter().any(|w| w.contains("union")), "{w:?}");
}

#[test]
fn a_head_whose_probe_lies_in_the_body_stays_solid() {
    // The sphere's first face is at its south pole, 3 mm deep inside the box.
    let (r, h) = (5.0, 3.0);
    let head = uv_sphere([10.0, 10.0, 12.0], r, 48, 96);
    let v_head = head.clone().into_mesh().unwrap().volume_and_centroid().0;
    let s = cuboid([0.0; 3], [20.0, 20.0, 10.0]).join(head);
    let (m, w) = build(&s);
    let v = m.volume_and_centroid().0;
    let cap = PI * h * h * (3.0 * r - h) / 3.0;
    let exact = 4000.0 + 4.0 / 3.0 * PI * r.powi(3) - cap;
    // Read as a void (as before), the head would take its volume away instead.
    assert!(
        (v - exact).abs() < 0.01 * (exact - 4000.0),
        "{v} vs {exact}"
    );
    assert!(v > 4000.0 + 0.5 * v_head);
    let msg = w.join("\n");
    assert!(msg.contains("union") && msg.contains("shell 2"), "{msg}");
    assert!(!msg.contains("inside-out"), "{msg}");
}

#[test]
fn a_void_crossing_a_solid_part_is_cut_from_its_body_only() {
    let body = || cuboid([0.0; 3], [30.0, 20.0, 20.0]);
    let void = || cuboid([5.0; 3], [15.0; 3]).inverted();
    let bar = |x0: f64, x1: f64| cuboid([x0, 8.0, 8.0], [x1, 12.0, 12.0]);
    let volume = |s: Soup| {
        let (m, w) = build(&s);
        (m.volume_and_centroid().0, w.join("\n"))
    };
    // The bar crosses the body's wall and the void: (body - void) + bar.
    let (v, w) = volume(body().join(void()).join(bar(12.0, 40.0)));
    assert!(
        (v - (12000.0 - 1000.0 + 448.0 - 240.0)).abs() < 1e-9,
        "{v}\n{w}"
    );
    // The bar only touches the void: the void stays a separate shell.
    let (v, w) = volume(body().join(void()).join(bar(15.0, 40.0)));
    assert!(
        (v - (12000.0 - 1000.0 + 400.0 - 240.0)).abs() < 1e-9,
        "{v}\n{w}"
    );
    // Bar and void both inside the body: only the void minus the bar stays empty.
    let (v, w) = volume(body().join(void()).join(bar(12.0, 25.0)));
    assert!((v - (12000.0 - 1000.0 + 48.0)).abs() < 1e-9, "{v}\n{w}");
    assert!(w.contains("union"), "{w}");
    // A void half out of its body (facing inward) cuts a notch.
    let notch = cuboid([20.0, 5.0, 5.0], [40.0, 15.0, 15.0]).inverted();
    let (v, w) = volume(body().join(notch));
    assert!((v - (12000.0 - 1000.0)).abs() < 1e-9, "{v}\n{w}");
}

#[test]
fn no_union_refuses_naming_two_shells_and_a_point() {
    let s = two_cubes();
    let e = Mesh::build(s.vertices, s.faces, Path::new("parts.stl"), &loaded(false))
        .unwrap_err()
        .to_string();
    for needle in [
        "parts.stl",
        "shell 1",
        "shell 2",
        "intersect",
        "e.g. at (",
        "--no-union",
    ] {
        assert!(e.contains(needle), "{e} lacks {needle:?}");
    }
}

/// Needs the `--no-union` flag of `buoyant analyze`.
#[test]
fn cli_no_union_refuses_intersecting_shells() {
    let dir = tempfile::tempdir().unwrap();
    let f = write_soup(dir.path(), "cubes.stl", &two_cubes());
    let o = run(&["analyze", &f, "--waterline", "7.5", "--json", "--no-union"]);
    assert_eq!(o.status.code(), Some(1), "{}", err(&o));
    let e = err(&o);
    assert!(
        e.contains("shell 1") && e.contains("shell 2") && e.contains("e.g. at ("),
        "{e}"
    );
}

#[test]
fn single_shells_touching_and_nested_shells_are_unchanged() {
    let cases = [
        cuboid([0.0; 3], [10.0; 3]),
        uv_sphere([0.0; 3], 5.0, 12, 16),
        cuboid([0.0; 3], [10.0; 3]).join(cuboid([2.0; 3], [8.0; 3]).inverted()),
        cuboid([0.0; 3], [10.0; 3]).join(cuboid([10.0, 0.0, 0.0], [20.0, 10.0, 10.0])),
        cuboid([0.0; 3], [10.0; 3]).join(cuboid([10.0, 10.0, 0.0], [20.0, 20.0, 10.0])),
        cuboid([0.0; 3], [10.0; 3]).join(cuboid([10.0, 5.0, 5.0], [20.0, 15.0, 15.0])),
    ];
    for s in cases {
        let (m, w) = build(&s);
        let (reference, _) =
            Mesh::from_indexed(s.vertices.clone(), s.faces.clone(), Path::new("t")).unwrap();
        assert!(w.is_empty(), "{w:?}");
        assert_eq!(m.vertices(), reference.vertices());
        assert_eq!(m.faces(), reference.faces());
    }
}

#[test]
fn cubes_touching_face_to_face_float_as_two_shells() {
    let dir = tempfile::tempdir().unwrap();
    // Offset by half a face, so no edge is shared (an exactly shared face welds into edges of
    // four triangles, which the edge matcher refuses as non-manifold).
    let s = cuboid([0.0; 3], [10.0; 3]).join(cuboid([10.0, 5.0, 0.0], [20.0, 15.0, 10.0]));
    let f = write_soup(dir.path(), "pair.stl", &s);
    let (v, e) = analyze(&f, "5");
    assert!(
        (num(&v, "displaced_volume_mm3") - 1000.0).abs() < 1e-9,
        "{v}"
    );
    assert!((num(&v, "waterplane_area_mm2") - 200.0).abs() < 1e-9, "{v}");
    assert!(!e.contains("union"), "{e}");
}

#[test]
fn an_inside_out_part_crossing_another_is_turned_and_unioned() {
    // Facing inward but inside no other shell: an inside-out solid part, not a void.
    let s = cuboid([0.0; 3], [10.0; 3]).join(cuboid([5.0; 3], [15.0; 3]).inverted());
    let (m, w) = build(&s);
    assert!((m.volume_and_centroid().0 - 1875.0).abs() < 1e-9);
    let msg = w.join("\n");
    assert!(msg.contains("1 inside-out part(s) turned outward"), "{msg}");
}
