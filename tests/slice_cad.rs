//! Issue 13: slicing CAD-like parts whose vertical walls make consecutive layer outlines coincide
//! (plates with vertical holes, bosses and steps, heights on layer interfaces and mid-planes) never
//! fails with a geometry error, at any thickness from 3.00 to 3.30 mm in 0.01 mm steps.

mod common;

use buoyant::design::slice::{Slices, slice};
use buoyant::mesh::Mesh;
use buoyant::mesh::shapes::{Soup, Terrace, cad_plate, circle_ring, rect_ring, terraced};
use rand::{RngExt, SeedableRng};

/// A 120 x 80 mm plate 6.2 mm thick with polygonal holes, a bored boss to 15.5 mm, a boss to
/// 12.8 mm with a blind bore to 10.5 mm, and a step to 9.3 mm with a round boss to 14.85 mm: heights
/// on interfaces (k t) and mid-planes ((k + 1/2) t) of several sweep thicknesses.
fn stepped_plate() -> Soup {
    let mut plate = Terrace::new(rect_ring(0.0, 0.0, 120.0, 80.0), 6.2);
    for (k, (x, y)) in [(10.0, 10.0), (110.0, 10.0), (110.0, 70.0), (10.0, 70.0)]
        .into_iter()
        .enumerate()
    {
        let ring = circle_ring([x, y], 3.0 + k as f64 * 0.4, 6 + 2 * k, 15.0);
        plate = plate.with(Terrace::new(ring, 0.0));
    }
    let boss1 = Terrace::new(circle_ring([35.0, 40.0], 12.0, 40, 0.0), 15.5)
        .with(Terrace::new(circle_ring([35.0, 40.0], 5.0, 20, 0.0), 0.0));
    let boss2 = Terrace::new(circle_ring([85.0, 25.0], 8.0, 36, 3.0), 12.8)
        .with(Terrace::new(circle_ring([85.0, 25.0], 4.0, 6, 0.0), 10.5));
    let step = Terrace::new(rect_ring(60.0, 45.0, 100.0, 70.0), 9.3)
        .with(Terrace::new(circle_ring([80.0, 57.5], 6.0, 32, 0.0), 14.85));
    terraced(&plate.with(boss1).with(boss2).with(step)).expect("valid terraces")
}

/// A random inch-dimensioned plate with round holes and bosses (some bored) of random tessellation.
fn random_plate(rng: &mut rand_pcg::Pcg64) -> Soup {
    let inch = 25.4;
    let w = rng.random_range(3..8) as f64 * 0.5 * inch;
    let d = rng.random_range(2..6) as f64 * 0.5 * inch;
    let top = rng.random_range(1..6) as f64 * 0.125 * inch;
    let mut plate = Terrace::new(rect_ring(0.0, 0.0, w, d), top);
    let bosses = rng.random_range(1..5);
    let mut placed: Vec<([f64; 2], f64)> = vec![];
    for _ in 0..12 {
        let r = rng.random_range(1..8) as f64 * 0.0625 * inch;
        if 2.0 * r + 5.0 > d.min(w) {
            continue;
        }
        let c = [
            rng.random_range(r + 2.0..w - r - 2.0),
            rng.random_range(r + 2.0..d - r - 2.0),
        ];
        if placed
            .iter()
            .any(|(q, rq)| (q[0] - c[0]).hypot(q[1] - c[1]) < r + rq + 1.0)
        {
            continue;
        }
        placed.push((c, r));
        let n = rng.random_range(6..72);
        let phase = rng.random_range(0.0..30.0);
        if placed.len() <= bosses {
            let h = top + rng.random_range(1..16) as f64 * 0.0625 * inch;
            let mut boss = Terrace::new(circle_ring(c, r, n, phase), h);
            if rng.random_range(0..2) == 0 {
                boss = boss.with(Terrace::new(circle_ring(c, r * 0.5, n / 2 + 3, 0.0), 0.0));
            }
            plate = plate.with(boss);
        } else {
            plate = plate.with(Terrace::new(circle_ring(c, r, n, phase), 0.0));
        }
    }
    terraced(&plate).expect("valid terraces")
}

/// Vertices rounded to f32, as an STL file stores them.
fn as_f32(v: &[[f64; 3]]) -> Vec<[f64; 3]> {
    v.iter().map(|p| p.map(|c| c as f32 as f64)).collect()
}

/// Vertices turned by `deg` about x (walls no longer exactly vertical).
fn tilted(v: &[[f64; 3]], deg: f64) -> Vec<[f64; 3]> {
    let (s, c) = deg.to_radians().sin_cos();
    v.iter()
        .map(|p| [p[0], p[1] * c - p[2] * s, p[1] * s + p[2] * c])
        .collect()
}

/// The sweep's thicknesses as the command line parses them: 3.00, 3.01, ..., 3.30 mm.
fn sweep_thicknesses() -> Vec<f64> {
    (0..=30)
        .map(|k| format!("{:.2}", 3.0 + 0.01 * k as f64).parse().unwrap())
        .collect()
}

/// Slices and rebuilds the stack; fails with the geometry error, or if it is not exact.
fn check(v: &[[f64; 3]], f: &[[u32; 3]], t: f64) -> Result<(), String> {
    let s: Slices = slice(v, f, [0.0, 0.0, 1.0], t).map_err(|e| e.to_string())?;
    let (mv, mf) = s.to_mesh().map_err(|e| e.to_string())?;
    let (stack, _) =
        Mesh::from_indexed(mv, mf, std::path::Path::new("<stack>")).map_err(|e| e.to_string())?;
    let (vol, stacked) = (stack.volume_and_centroid().0, s.volume_mm3());
    if ((vol - stacked) / stacked).abs() > 1e-9 {
        return Err(format!(
            "stack mesh {vol} mm3 but outlines give {stacked} mm3"
        ));
    }
    Ok(())
}

/// One sweep case: a name, the vertices (mm) and the faces.
type Case<'a> = (String, Vec<[f64; 3]>, &'a [[u32; 3]]);

#[test]
fn coincident_walls_slice_and_close_at_every_thickness_from_3_00_to_3_30() {
    let (a, b) = (cad_plate().expect("cad plate"), stepped_plate());
    let seed: u64 = 0x1513_0001;
    println!("perturbation seed = {seed:#x}");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let jitter: Vec<[f64; 3]> = a
        .vertices
        .iter()
        .map(|p| p.map(|c| c + 1e-12 * rng.random_range(-1.0..1.0)))
        .collect();
    // Noise of about one snapping grid step (2.4e-7 mm here): walls no longer exactly vertical.
    let noise: Vec<[f64; 3]> = a
        .vertices
        .iter()
        .map(|p| p.map(|c| c + 1e-7 * rng.random_range(-1.0..1.0)))
        .collect();
    let mut cases: Vec<Case> = vec![
        ("cad_plate +-1e-7".into(), noise, &a.faces),
        ("cad_plate".into(), a.vertices.clone(), &a.faces),
        ("cad_plate f32".into(), as_f32(&a.vertices), &a.faces),
        ("cad_plate +-1e-12".into(), jitter, &a.faces),
        (
            "cad_plate tilted 0.05 deg".into(),
            tilted(&a.vertices, 0.05),
            &a.faces,
        ),
        ("stepped_plate".into(), b.vertices.clone(), &b.faces),
        ("stepped_plate f32".into(), as_f32(&b.vertices), &b.faces),
    ];
    // Random plates (seeded per case) that failed before the fix, stored as f32 like an STL.
    let randoms: Vec<(u64, Soup)> = [73u64, 91, 153]
        .into_iter()
        .map(|c| (c, random_plate(&mut rand_pcg::Pcg64::seed_from_u64(c))))
        .collect();
    for (c, soup) in &randoms {
        cases.push((
            format!("random plate {c} f32"),
            as_f32(&soup.vertices),
            &soup.faces,
        ));
    }
    let mut failures = Vec::new();
    for (name, v, f) in &cases {
        for &t in &sweep_thicknesses() {
            if let Err(e) = check(v, f, t) {
                failures.push(format!("{name} at {t:.2} mm: {e}"));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn design_of_coincident_wall_plates_gives_a_design_or_a_physics_reason() {
    let dir = tempfile::tempdir().unwrap();
    let plates = [
        ("cad_plate.stl", cad_plate().expect("cad plate"), "5.5mm"),
        ("stepped_plate.stl", stepped_plate(), "4.5mm"),
        (
            "random_plate_73.stl",
            random_plate(&mut rand_pcg::Pcg64::seed_from_u64(73)),
            "15%",
        ),
    ];
    for (name, soup, waterline) in plates {
        let path = dir.path().join(name);
        soup.into_mesh().unwrap().write_stl(&path).unwrap();
        // 3.00, 3.04 and 3.09 failed on plate 73 before the fix; 3.10 and 3.20 are the issue's.
        for t in ["3.00", "3.04", "3.09", "3.10", "3.20", "3.30"] {
            let out = dir.path().join(format!("{name}-{t}"));
            let o = common::run(
                dir.path(),
                &[
                    "design",
                    path.to_str().unwrap(),
                    "--thickness",
                    t,
                    "--waterline",
                    waterline,
                    "--out",
                    out.to_str().unwrap(),
                    "--wall",
                    "3",
                    "--overlap",
                    "2",
                    "--no-verify",
                    "--json",
                ],
            );
            let err = common::err(&o);
            println!(
                "{name} {t}: {} {}",
                o.status,
                err.lines().last().unwrap_or("")
            );
            assert!(
                o.status.success() || err.contains("no design:"),
                "{name} at --thickness {t}: {err}"
            );
        }
    }
}
