//! Issue 24: the solid is the region of winding number >= 1 of the whole triangle set. Every case
//! here is a construction whose region is known exactly (or by a second, independent method):
//! overlapping bodies sharing planes, bodies inside bodies, voids crossing the surface,
//! self-intersecting and duplicated shells, touching parts, and `--no-union` refusing them all.

mod common;

use std::f64::consts::PI;
use std::path::Path;

use buoyant::mesh::shapes::{Soup, Terrace, cuboid, rect_ring, terraced, uv_sphere};
use buoyant::mesh::{BuildOptions, Mesh};
use buoyant::physics::hydrostatics::hydrostatics;
use common::{err, json, run_here as run};

/// Options of a loaded file: the solid rule applied, refused instead when `union` is false.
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
    .unwrap_or_else(|e| panic!("{e}"));
    (m, r.warnings)
}

/// The solid's volume (mm3) and the warnings.
fn volume(s: &Soup) -> (f64, String) {
    let (m, w) = build(s);
    (m.volume_and_centroid().0, w.join("\n"))
}

/// Write the soup as an ASCII STL exactly as given; its path.
fn write_soup(dir: &Path, name: &str, s: &Soup) -> String {
    common::write_file(dir, name, common::soup_ascii_stl(s))
}

/// `buoyant analyze FILE --waterline W --json` plus `extra`, and its stderr.
fn analyze(file: &str, waterline: &str, extra: &[&str]) -> (serde_json::Value, String) {
    let mut args = vec!["analyze", file, "--waterline", waterline, "--json"];
    args.extend_from_slice(extra);
    let o = run(&args);
    (json(&o), err(&o))
}

fn num(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("no {k} in {v}"))
}

fn close(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 1e-9 * b.abs().max(1.0),
        "{what}: {a} but exactly {b}"
    );
}

/// `--no-union` refuses `file` naming what it found.
fn refused_without_union(file: &str) {
    let o = run(&["analyze", file, "--waterline", "50%", "--no-union"]);
    assert_eq!(o.status.code(), Some(1), "{file}: {}", err(&o));
    let e = err(&o);
    assert!(e.contains("--no-union") && e.contains(file), "{e}");
}

#[test]
fn cubes_shifted_along_one_axis_float_as_their_union() {
    // Faces coplanar with the other cube's: read as a void before (material 0, V 500).
    let dir = tempfile::tempdir().unwrap();
    for (k, shift) in [
        [2.0, 0.0, 0.0],
        [3.0, 0.0, 0.0],
        [5.0, 0.0, 0.0],
        [9.9, 0.0, 0.0],
        [0.0, 5.0, 0.0],
        [0.0, 0.0, 5.0],
    ]
    .into_iter()
    .enumerate()
    {
        let s = cuboid([0.0; 3], [10.0; 3]).join(cuboid(shift, shift.map(|c| c + 10.0)));
        let f = write_soup(dir.path(), &format!("cubes{k}.stl"), &s);
        let (v, e) = analyze(&f, "50%", &[]);
        let along = shift[0] + shift[1] + shift[2];
        let material = 2000.0 - 100.0 * (10.0 - along);
        let what = format!("shift {shift:?}");
        close(num(&v, "material_volume_mm3"), material, &what);
        close(num(&v, "displaced_volume_mm3"), material / 2.0, &what);
        let waterplane = if shift[2] > 0.0 {
            100.0
        } else {
            material / 10.0
        };
        close(num(&v, "waterplane_area_mm2"), waterplane, &what);
        assert!(
            e.contains("winding number >= 1") && e.contains("shell 2"),
            "{e}"
        );
        assert!(!e.contains("inside-out"), "{e}");
        refused_without_union(&f);
    }
}

#[test]
fn an_outward_shell_inside_another_is_solid() {
    let s = cuboid([0.0; 3], [20.0; 3]).join(cuboid([8.0; 3], [12.0; 3]));
    let (v, w) = volume(&s);
    close(v, 8000.0, "4 mm cube inside a 20 mm cube");
    assert!(w.contains("bound no solid"), "{w}");
    // Facing inward it is a void.
    let s = cuboid([0.0; 3], [20.0; 3]).join(cuboid([8.0; 3], [12.0; 3]).inverted());
    let (v, w) = volume(&s);
    close(v, 8000.0 - 64.0, "inward 4 mm cube");
    assert!(w.is_empty(), "{w}");
    let dir = tempfile::tempdir().unwrap();
    let f = write_soup(
        dir.path(),
        "nested.stl",
        &cuboid([0.0; 3], [20.0; 3]).join(cuboid([8.0; 3], [12.0; 3])),
    );
    refused_without_union(&f);
}

/// The coordinates of `s` permuted so that axis `k` becomes z (an exact map).
fn axis_to_z(s: &Soup, k: usize) -> Soup {
    let mut t = s.clone();
    for p in &mut t.vertices {
        *p = match k {
            0 => [p[1], p[2], p[0]],
            1 => [p[2], p[0], p[1]],
            _ => *p,
        };
    }
    t
}

#[test]
fn a_void_crossing_each_face_and_a_corner_is_cut_from_the_body() {
    // An inward ball (r 5) centred on each face of a 20 mm cube: the body loses the part of the
    // ball inside it, which the hydrostatics of the ball alone gives (volume below a plane).
    let cube = || cuboid([0.0; 3], [20.0; 3]);
    for (k, sign) in [
        (0, 1.0),
        (0, -1.0),
        (1, 1.0),
        (1, -1.0),
        (2, 1.0),
        (2, -1.0),
    ] {
        let mut c = [10.0; 3];
        c[k] = if sign > 0.0 { 20.0 } else { 0.0 };
        let ball = uv_sphere(c, 5.0, 24, 48);
        let (v, w) = volume(&cube().join(ball.clone().inverted()));
        // The ball inside the cube: below the face plane (+ faces) or above it (- faces).
        let (b, _) = Mesh::from_indexed(
            axis_to_z(&ball, k).vertices,
            ball.faces.clone(),
            Path::new("ball"),
        )
        .unwrap();
        let h = hydrostatics(&b, c[k]);
        let inside = if sign > 0.0 {
            h.displaced_volume_mm3
        } else {
            b.volume_and_centroid().0 - h.displaced_volume_mm3
        };
        close(
            v,
            8000.0 - inside,
            &format!("ball on face {k} {sign:+}\n{w}"),
        );
        assert!(8000.0 - v > 0.49 * 4.0 / 3.0 * PI * 125.0, "face {k}: {v}");
    }
    // An inward box over a corner and one along an edge.
    let (v, _) = volume(&cube().join(cuboid([15.0; 3], [25.0; 3]).inverted()));
    close(v, 8000.0 - 125.0, "corner");
    let (v, _) = volume(&cube().join(cuboid([15.0, 15.0, 5.0], [25.0, 25.0, 15.0]).inverted()));
    close(v, 8000.0 - 250.0, "edge");
}

/// A 10 mm box whose top is a fan of four triangles around an apex at `apex`.
fn fan_topped_box(apex: [f64; 3]) -> Soup {
    let mut s = cuboid([0.0; 3], [10.0; 3]);
    // Drop the two top triangles (4 5 6, 5 7 6) and fan the top square around the apex.
    s.faces.retain(|f| !f.iter().all(|&v| v >= 4));
    s.vertices.push(apex);
    for (a, b) in [(4, 5), (5, 7), (7, 6), (6, 4)] {
        s.faces.push([a, b, 8]);
    }
    s
}

#[test]
fn a_self_intersecting_shell_is_its_winding_region() {
    let (v, w) = volume(&fan_topped_box([5.0, 5.0, 10.0]));
    close(v, 1000.0, "flat fan");
    assert!(w.is_empty(), "{w}");
    // The apex pushed through the bottom to z = -5: the inverted pyramid (500 mm3) leaves the
    // box except its tip below z = 0 (1/27 of it), where the winding number is -1.
    let s = fan_topped_box([5.0, 5.0, -5.0]);
    let (v, w) = volume(&s);
    close(v, 1000.0 - 500.0 + 500.0 / 27.0, "pushed-through apex");
    assert!(
        w.contains("winding number >= 1") && w.contains("shell 1"),
        "{w}"
    );
    let dir = tempfile::tempdir().unwrap();
    refused_without_union(&write_soup(dir.path(), "pushed.stl", &s));
}

#[test]
fn duplicated_and_touching_bodies_are_one_solid() {
    let c = || cuboid([0.0; 3], [10.0; 3]);
    let (v, w) = volume(&c().join(c()));
    close(v, 1000.0, "duplicated cube");
    assert!(w.contains("winding number >= 1"), "{w}");
    // Face to face (a shared face, welded into edges of four triangles), edge to edge, offset.
    for (lo, exact) in [
        ([10.0, 0.0, 0.0], 2000.0),
        ([10.0, 10.0, 0.0], 2000.0),
        ([10.0, 5.0, 5.0], 2000.0),
    ] {
        let s = c().join(cuboid(lo, lo.map(|x| x + 10.0)));
        let (v, _) = volume(&s);
        close(v, exact, &format!("touching at {lo:?}"));
    }
    // Apart, or nested as a void, nothing is resolved and the triangles stay as they were.
    for s in [
        c().join(cuboid([11.0; 3], [12.0; 3])),
        c().join(cuboid([2.0; 3], [8.0; 3]).inverted()),
    ] {
        let (m, w) = build(&s);
        assert!(w.is_empty(), "{w:?}");
        assert_eq!(m.faces(), &s.faces[..]);
    }
}

#[test]
fn the_solid_is_deterministic_and_a_union_matches_the_closed_form() {
    let s = cuboid([0.0; 3], [10.0; 3]).join(uv_sphere([9.0, 8.0, 7.0], 5.0, 16, 24));
    let (a, _) = build(&s);
    let (b, _) = build(&s);
    assert_eq!(a.vertices(), b.vertices());
    assert_eq!(a.faces(), b.faces());
    // Two overlapping cubes, one turned inside out: the winding region is the first cube minus
    // the second (1000 - 125), not their union.
    let s = cuboid([0.0; 3], [10.0; 3]).join(cuboid([5.0; 3], [15.0; 3]).inverted());
    close(volume(&s).0, 875.0, "cube minus an inward cube");
    // A body, a void inside it and a bar through both: the bar refills the void where it
    // crosses it (winding 1 - 1 + 1) and adds its part outside the body.
    let body = || cuboid([0.0; 3], [30.0, 20.0, 20.0]);
    let void = || cuboid([5.0; 3], [15.0; 3]).inverted();
    let bar = |x0: f64, x1: f64| cuboid([x0, 8.0, 8.0], [x1, 12.0, 12.0]);
    let (v, _) = volume(&body().join(void()).join(bar(12.0, 40.0)));
    close(
        v,
        12000.0 - 1000.0 + 48.0 + 160.0,
        "bar through void and wall",
    );
}

/// A 30 mm square cup 20 mm tall with 3 mm walls and floor, as one shell.
fn cup_one_shell() -> Soup {
    let cup = Terrace::new(rect_ring(0.0, 0.0, 30.0, 30.0), 20.0)
        .with(Terrace::new(rect_ring(3.0, 3.0, 27.0, 27.0), 3.0));
    terraced(&cup).unwrap()
}

/// The same cup from five crossing parts: a floor and four walls overlapping it and each other.
fn cup_of_parts() -> Soup {
    [
        ([0.0, 0.0, 1.0], [3.0, 30.0, 20.0]),
        ([27.0, 0.0, 1.0], [30.0, 30.0, 20.0]),
        ([0.0, 0.0, 1.0], [30.0, 3.0, 20.0]),
        ([0.0, 27.0, 1.0], [30.0, 30.0, 20.0]),
    ]
    .into_iter()
    .fold(cuboid([0.0; 3], [30.0, 30.0, 3.0]), |s, (lo, hi)| {
        s.join(cuboid(lo, hi))
    })
}

#[test]
fn a_cup_between_crossing_parts_keeps_its_cavity_at_any_rotation() {
    use rand::{RngExt, SeedableRng};
    let seed: u64 = 0x5EED_2404;
    println!("a_cup_between_crossing_parts_keeps_its_cavity_at_any_rotation seed = {seed:#x}");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let dir = tempfile::tempdir().unwrap();
    let parts = write_soup(dir.path(), "parts.stl", &cup_of_parts());
    let one = write_soup(dir.path(), "one.stl", &cup_one_shell());
    let mut rotations = vec!["30,20,0".to_string(), "0,0,0".to_string()];
    for _ in 0..4 {
        let r: [f64; 3] = std::array::from_fn(|_| rng.random_range(-60.0..60.0));
        rotations.push(format!("{},{},{}", r[0], r[1], r[2]));
    }
    for rot in &rotations {
        for wl in ["35%", "55%", "80%"] {
            let what = format!("seed {seed:#x} --rotate {rot} --waterline {wl}");
            let (a, _) = analyze(&parts, wl, &["--rotate", rot]);
            let (b, _) = analyze(&one, wl, &["--rotate", rot]);
            for k in [
                "material_volume_mm3",
                "displaced_volume_mm3",
                "cavity_volume_mm3",
                "waterplane_area_mm2",
                "bm_min_mm",
            ] {
                let (x, y) = (num(&a, k), num(&b, k));
                assert!(
                    (x - y).abs() <= 1e-7 * y.abs().max(1.0),
                    "{what}: {k} {x} from parts, {y} from one shell"
                );
            }
        }
    }
    let (a, _) = analyze(&parts, "55%", &["--rotate", "0,0,0"]);
    close(
        num(&a, "material_volume_mm3"),
        30.0 * 30.0 * 20.0 - 24.0 * 24.0 * 17.0,
        "cup",
    );
}

#[test]
fn warnings_over_many_shells_are_summarised() {
    // 160 overlapping cubes in a row: the warning names a few and counts the rest.
    let s = (0..160).fold(Soup::default(), |s, i| {
        let x = 5.0 * i as f64;
        s.join(cuboid([x, 0.0, 0.0], [x + 10.0, 10.0, 10.0]))
    });
    let (v, w) = volume(&s);
    close(v, 100.0 * (5.0 * 159.0 + 10.0), "160 cubes");
    assert!(w.len() < 1500, "{} characters: {w}", w.len());
    assert!(w.contains("more"), "{w}");
}
