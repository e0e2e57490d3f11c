//! Issue 24: every valid solid slices. Touching and overlapping boxes, CAD plates with vertex
//! noise from 1e-8 to 1e-4 of their diagonal, poses a hair off an axis, partial welds, and at
//! least 400 generated CAD-like meshes at several thicknesses go through loading, the solid
//! rule, slicing, the stack of prisms, watertight regions and pixels (`Prepared`, all of
//! `design`'s geometry) with no error; a sample of them through the whole design.

mod common;

use std::path::{Path, PathBuf};

use buoyant::design::prepare::{DesignOptions, Prepared};
use buoyant::mesh::LoadOptions;
use buoyant::mesh::pose::{Orientation, PoseSpec, Waterline};
use buoyant::mesh::shapes::{Soup, Terrace, circle_ring, cuboid, rect_ring, terraced};
use buoyant::physics::analyze::AnalyzeOptions;
use buoyant::util::timings::Timings;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

/// Write the soup as a binary STL (f32, as most downloads are); its path.
fn write_stl(dir: &Path, name: &str, s: &Soup) -> PathBuf {
    PathBuf::from(common::write_file(dir, name, common::soup_binary_stl(s)))
}

/// Design options for a small part: 3 mm walls, 2 mm overlaps, the given up direction and
/// thickness.
fn options(out: &Path, up: [f64; 3], t: f64) -> DesignOptions {
    let model = AnalyzeOptions {
        load: LoadOptions::default(),
        pose: PoseSpec {
            orientation: Orientation::Up(up),
            ..Default::default()
        },
        waterline: Some(Waterline::Fraction(0.35)),
        fluid_density_g_cm3: 1.0,
        density_g_cm3: None,
    };
    let mut o = DesignOptions::new(model, out);
    o.thickness_mm = Some(t);
    o.wall_mm = 3.0;
    o.overlap_mm = 2.0;
    o
}

/// Loads, poses, slices and pixelates `file`: the error text, if any.
fn prepare(file: &Path, up: [f64; 3], t: f64) -> Result<Prepared, String> {
    let opts = options(&file.with_extension("out"), up, t);
    Prepared::new(file, &opts, &mut Timings::start()).map_err(|e| e.to_string())
}

/// The whole design: Ok, or a physics reason (the request cannot be met); never a geometry error.
fn design_ok(file: &Path, up: [f64; 3], t: f64) -> Result<(), String> {
    let opts = options(&file.with_extension("out"), up, t);
    match buoyant::design::design(file, &opts, &mut Timings::start()) {
        Ok(_) => Ok(()),
        Err(e @ buoyant::Error::Infeasible(_)) => {
            println!("{}: {e}", file.display());
            Ok(())
        }
        Err(e) => Err(e.to_string()),
    }
}

/// Ten boxes of one CAD export on a 2 x 5 grid, touching face to face, heights 10 to 28 mm.
fn ten_touching_boxes() -> Soup {
    (0..10).fold(Soup::default(), |s, k| {
        let (x, y) = ((k % 5) as f64 * 12.0, (k / 5) as f64 * 12.0);
        let h = 10.0 + 2.0 * k as f64;
        s.join(cuboid([x, y, 0.0], [x + 12.0, y + 12.0, h]))
    })
}

#[test]
fn ten_touching_boxes_design_at_every_waterline_and_pose() {
    let dir = tempfile::tempdir().unwrap();
    let f = write_stl(dir.path(), "boxes.stl", &ten_touching_boxes());
    for wl in ["20%", "35%", "50%"] {
        let out = dir.path().join(format!("out{wl}"));
        let o = common::run_here(&[
            "design",
            f.to_str().unwrap(),
            "--waterline",
            wl,
            "--wall",
            "3",
            "--overlap",
            "2",
            "--out",
            out.to_str().unwrap(),
            "--no-verify",
            "--json",
        ]);
        let e = common::err(&o);
        assert!(
            o.status.success() || e.contains("no design:"),
            "--waterline {wl}: {e}"
        );
        assert!(!e.contains("internal error"), "{e}");
    }
    // The poses `explore --orientations` ranks (7 of 8 failed before) and every axis up, each a
    // hair off as explore hands them out.
    let out = dir.path().join("explore");
    let o = common::run_here(&[
        "explore",
        f.to_str().unwrap(),
        "--orientations",
        "8",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let v = common::json(&o);
    let poses = v["orientations"].as_array().expect("orientations");
    assert_eq!(poses.len(), 8, "{v}");
    for p in poses {
        assert!(p["error"].is_null(), "{p}");
    }
    for up in axes_off_by(3e-7) {
        prepare(&f, up, 3.175).unwrap_or_else(|e| panic!("up {up:?}: {e}"));
    }
}

/// The six axis directions, each turned by `eps` radians about another axis.
fn axes_off_by(eps: f64) -> Vec<[f64; 3]> {
    let (s, c) = eps.sin_cos();
    let mut out = Vec::new();
    for k in 0..3 {
        for sign in [1.0, -1.0] {
            let mut d = [0.0; 3];
            d[k] = sign * c;
            d[(k + 1) % 3] = s;
            d[(k + 2) % 3] = 0.3 * s;
            out.push(d);
        }
    }
    out
}

/// A 40 mm cube with one 20 mm corner cut away, exported as three touching bodies.
fn cube_without_a_corner() -> Soup {
    cuboid([0.0; 3], [40.0, 40.0, 20.0])
        .join(cuboid([0.0, 0.0, 20.0], [20.0, 40.0, 40.0]))
        .join(cuboid([20.0, 0.0, 20.0], [40.0, 20.0, 40.0]))
}

#[test]
fn cad_parts_slice_at_up_directions_a_hair_off_an_axis() {
    let dir = tempfile::tempdir().unwrap();
    let corner = write_stl(dir.path(), "corner.stl", &cube_without_a_corner());
    let plate = write_stl(
        dir.path(),
        "plate.stl",
        &plate(&mut Pcg64::seed_from_u64(7)),
    );
    let mut failures = Vec::new();
    for f in [&corner, &plate] {
        // The pose `explore --orientations` gave for the resting face -y (issue 24).
        let mut ups = vec![[2.9e-7, 0.99999999999995, 9.5e-8]];
        for eps in [1e-9, 1e-8, 1e-7, 1e-6, 1e-5] {
            ups.extend(axes_off_by(eps));
        }
        for up in ups {
            for t in [3.0, 3.175] {
                if let Err(e) = prepare(f, up, t) {
                    failures.push(format!("{} up {up:?} t {t}: {e}", f.display()));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// A CAD-like plate: a rectangle with round holes and bosses (some bored), random sizes.
fn plate(rng: &mut Pcg64) -> Soup {
    let w = rng.random_range(40.0..120.0);
    let d = rng.random_range(30.0..80.0);
    let top = rng.random_range(3.0..12.0);
    let mut p = Terrace::new(rect_ring(0.0, 0.0, w, d), top);
    let mut placed: Vec<([f64; 2], f64)> = vec![];
    for _ in 0..8 {
        let r = rng.random_range(2.0..10.0);
        if 2.0 * r + 6.0 > d.min(w) {
            continue;
        }
        let c = [
            rng.random_range(r + 3.0..w - r - 3.0),
            rng.random_range(r + 3.0..d - r - 3.0),
        ];
        if placed
            .iter()
            .any(|(q, rq)| (q[0] - c[0]).hypot(q[1] - c[1]) < r + rq + 2.0)
        {
            continue;
        }
        placed.push((c, r));
        let n = rng.random_range(6..48);
        let ring = circle_ring(c, r, n, rng.random_range(0.0..30.0));
        if rng.random_range(0..3) == 0 {
            let h = top + rng.random_range(2.0..15.0);
            let mut boss = Terrace::new(ring, h);
            if r > 4.0 && rng.random_range(0..2) == 0 {
                boss = boss.with(Terrace::new(circle_ring(c, r * 0.5, n / 2 + 3, 0.0), 0.0));
            }
            p = p.with(boss);
        } else {
            p = p.with(Terrace::new(ring, 0.0));
        }
    }
    terraced(&p).expect("valid terraces")
}

/// Every vertex moved by up to `amount` (mm) along each axis.
fn noisy(mut s: Soup, amount: f64, rng: &mut Pcg64) -> Soup {
    for p in &mut s.vertices {
        for c in p.iter_mut() {
            *c += amount * rng.random_range(-1.0..1.0);
        }
    }
    s
}

/// The diagonal of the soup's bounding box (mm).
fn diagonal(s: &Soup) -> f64 {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in &s.vertices {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt()
}

#[test]
fn cad_plates_with_vertex_noise_slice_at_every_level() {
    let seed: u64 = 0x5EED_2405;
    println!("cad_plates_with_vertex_noise_slice_at_every_level seed = {seed:#x}");
    let mut rng = Pcg64::seed_from_u64(seed);
    let dir = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for level in [1e-8, 1e-7, 1e-6, 1e-5, 1e-4] {
        for k in 0..10 {
            let p = plate(&mut rng);
            let amount = level * diagonal(&p);
            let s = noisy(p, amount, &mut rng);
            let f = write_stl(dir.path(), &format!("plate-{level:e}-{k}.stl"), &s);
            for t in [3.0, 3.175] {
                if let Err(e) = prepare(&f, [0.0, 0.0, 1.0], t) {
                    failures.push(format!(
                        "seed {seed:#x} noise {level:e} plate {k} t {t}: {e}"
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn a_weld_that_would_break_the_mesh_is_left_apart_and_the_rest_merged() {
    // Two cubes 1e-6 mm apart (within the weld tolerance: merging them would make non-manifold
    // edges) and one corner of the first duplicated 1e-9 mm away (merging it closes the mesh).
    let mut s = cuboid([0.0; 3], [10.0; 3]).join(cuboid([10.000001, 0.0, 0.0], [20.0, 10.0, 10.0]));
    let n = s.vertices.len() as u32;
    s.vertices.push([1e-9, 0.0, 0.0]);
    let f = s.faces.iter().position(|f| f.contains(&0)).unwrap();
    let slot = s.faces[f].iter().position(|&v| v == 0).unwrap();
    s.faces[f][slot] = n;
    let dir = tempfile::tempdir().unwrap();
    // f64 text, so the 1e-6 and 1e-9 gaps survive.
    let file = PathBuf::from(common::write_file(
        dir.path(),
        "weld.stl",
        common::soup_ascii_stl(&s),
    ));
    let o = common::run_here(&[
        "analyze",
        file.to_str().unwrap(),
        "--waterline",
        "50%",
        "--json",
    ]);
    let v = common::json(&o);
    let e = common::err(&o);
    assert!(
        (v["material_volume_mm3"].as_f64().unwrap() - 2000.0).abs() < 2e-4,
        "{v}"
    );
    assert!(e.contains("merged") && e.contains("left apart"), "{e}");
    assert_eq!(v["shells"], 2, "{v}");
}

/// One generated CAD-like mesh: touching or overlapping boxes on a lattice, boxes at random
/// offsets, blocks on a common floor, or a plate with holes, some with noise.
fn cad_like(rng: &mut Pcg64) -> Soup {
    match rng.random_range(0..5) {
        0 => (0..rng.random_range(2..9)).fold(Soup::default(), |s, _| {
            let lo: [f64; 3] = std::array::from_fn(|_| rng.random_range(0..6) as f64 * 5.0);
            let size: [f64; 3] = std::array::from_fn(|_| rng.random_range(1..5) as f64 * 5.0);
            s.join(cuboid(lo, std::array::from_fn(|k| lo[k] + size[k])))
        }),
        1 => (0..rng.random_range(2..6)).fold(Soup::default(), |s, _| {
            let lo: [f64; 3] = std::array::from_fn(|_| rng.random_range(0.0..20.0));
            let size: [f64; 3] = std::array::from_fn(|_| rng.random_range(6.0..25.0));
            s.join(cuboid(lo, std::array::from_fn(|k| lo[k] + size[k])))
        }),
        2 => (0..rng.random_range(2..7)).fold(Soup::default(), |s, k| {
            // Blocks stacked on a common floor, each meeting the next along a shared face plane.
            let x = 8.0 * k as f64;
            let h = rng.random_range(1..8) as f64 * 3.0;
            s.join(cuboid(
                [x, 0.0, 0.0],
                [x + 8.0 + rng.random_range(0..2) as f64 * 4.0, 20.0, h],
            ))
        }),
        3 => plate(rng),
        _ => {
            let p = plate(rng);
            let amount = 10f64.powf(rng.random_range(-8.0..-4.0)) * diagonal(&p);
            noisy(p, amount, rng)
        }
    }
}

#[test]
fn four_hundred_generated_cad_meshes_prepare_without_a_geometry_error() {
    let seed: u64 = 0x5EED_2406;
    println!("four_hundred_generated_cad_meshes_prepare_without_a_geometry_error seed = {seed:#x}");
    let mut rng = Pcg64::seed_from_u64(seed);
    let dir = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    let mut designed = 0;
    for k in 0..400 {
        let s = cad_like(&mut rng);
        let f = write_stl(dir.path(), &format!("m{k}.stl"), &s);
        let up = match rng.random_range(0..4) {
            0 => [0.0, 0.0, 1.0],
            1 => axes_off_by(10f64.powf(rng.random_range(-9.0..-5.0)))[rng.random_range(0..6)],
            _ => std::array::from_fn(|_| rng.random_range(-1.0..1.0)),
        };
        for t in [3.0, 3.175, 4.2] {
            if let Err(e) = prepare(&f, up, t) {
                failures.push(format!("seed {seed:#x} mesh {k} up {up:?} t {t}: {e}"));
            }
        }
        if k % 40 == 0 {
            designed += 1;
            if let Err(e) = design_ok(&f, up, 3.175) {
                failures.push(format!("seed {seed:#x} mesh {k} up {up:?} design: {e}"));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert_eq!(designed, 10);
}
