//! Tolerant welding end to end: meshes whose vertices differ by rounding noise are closed by the
//! default `--weld-tolerance`, refused with the gap shown when it is 0, and never made non-manifold.

mod common;

use std::fmt::Write as _;

use buoyant::mesh::shapes::cuboid;
use buoyant::mesh::{LoadOptions, load};
use common::{data, err, json, run_here as run, write_file};

/// Positions and triangles as an OBJ with every digit (Rust's shortest exact form).
fn obj(v: &[[f64; 3]], f: &[[u32; 3]]) -> String {
    let mut s = String::new();
    for p in v {
        writeln!(s, "v {:?} {:?} {:?}", p[0], p[1], p[2]).unwrap();
    }
    for t in f {
        writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1).unwrap();
    }
    s
}

/// The shipped icosphere with both poles split into one copy per triangle around them, each moved
/// sideways by up to `noise` (as generators that put a pole at sin(pi) = 1.2e-16 leave them).
/// Returns the mesh and how many copies were added.
fn sphere_with_noisy_poles(noise: f64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>, usize) {
    let exact = LoadOptions {
        weld_tolerance: 0.0,
        ..Default::default()
    };
    let m = load(&data("sphere_r1_ico5.stl"), &exact).unwrap().mesh;
    let mut v = m.vertices().to_vec();
    let mut f = m.faces().to_vec();
    let by_z = |a: &usize, b: &usize| v[*a][2].total_cmp(&v[*b][2]);
    let bottom = (0..v.len()).min_by(by_z).unwrap() as u32;
    let top = (0..v.len()).max_by(by_z).unwrap() as u32;
    let mut added = 0;
    for (i, t) in f.iter_mut().enumerate() {
        for c in t.iter_mut() {
            if *c == bottom || *c == top {
                let a = i as f64 * 0.7;
                let p = v[*c as usize];
                v.push([p[0] + noise * a.cos(), p[1] + noise * a.sin(), p[2]]);
                *c = (v.len() - 1) as u32;
                added += 1;
            }
        }
    }
    // The two original poles are no longer used by any face: leave them out.
    let keep: Vec<u32> = (0..v.len() as u32)
        .filter(|&i| i != bottom && i != top)
        .collect();
    let mut index = vec![u32::MAX; v.len()];
    for (k, &i) in keep.iter().enumerate() {
        index[i as usize] = k as u32;
    }
    let v2 = keep.iter().map(|&i| v[i as usize]).collect();
    for t in &mut f {
        *t = t.map(|c| index[c as usize]);
    }
    (v2, f, added)
}

#[test]
fn sphere_with_noisy_poles_welds_and_reproduces_the_reference_row() {
    let dir = tempfile::tempdir().unwrap();
    let (v, f, added) = sphere_with_noisy_poles(1e-15);
    let file = write_file(dir.path(), "noisy_sphere.obj", obj(&v, &f));
    let r = json(&run(&["analyze", &file, "--waterline", "1", "--json"]));
    // Each pole's copies become one vertex again: all but one per pole are merged.
    assert_eq!(r["welded_vertices"], (added - 2) as u64, "{r}");
    assert_eq!(r["triangles"], 20480);
    assert_eq!(r["degenerate_dropped"], 0);
    // The reference row of tests/data (../shared/meshes/README.md), to its 7 digits.
    let close = |k: &str, want: f64| {
        let got = r[k].as_f64().unwrap();
        assert!((got - want).abs() < 1e-6 * want, "{k}: {got} vs {want}");
    };
    close("displaced_volume_mm3", 2.093262);
    close("waterplane_area_mm2", 3.140592);
    close("bm_t_mm", 0.3750097);
    close("bm_l_mm", 0.3749184);
    close("bm_min_mm", 0.3749184);
    let kb = r["center_of_buoyancy_mm"][2].as_f64().unwrap();
    assert!((kb - 0.6250677).abs() < 1e-6, "KB {kb}");
    assert!(
        r["warnings"][0]
            .as_str()
            .unwrap()
            .contains("merged (--weld-tolerance)"),
        "{r}"
    );

    // Exact welding only: refused, and the message shows the gap with every digit needed.
    let o = run(&[
        "analyze",
        &file,
        "--waterline",
        "1",
        "--weld-tolerance",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = err(&o);
    for needle in [
        "noisy_sphere.obj",
        "not closed",
        "the nearest other open vertex is",
        "mm away, at (",
        "a crack: --weld-tolerance",
    ] {
        assert!(e.contains(needle), "lacks {needle:?}: {e}");
    }
}

/// A 10 mm cube with its lowest corner at `o`: 8 corners and 12 outward triangles (the bottom
/// face first).
fn cube(o: [f64; 3]) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let s = cuboid(o, [o[0] + 10.0, o[1] + 10.0, o[2] + 10.0]);
    (s.vertices, s.faces)
}

#[test]
fn cad_crack_of_a_few_ulps_is_welded_in_a_binary_stl() {
    // The bottom face's triangles use z = -2.7e-16 where the walls use 0: a CAD export's crack.
    let (v, f) = cube([0.0; 3]);
    let mut tris: Vec<[[f32; 3]; 3]> = Vec::new();
    for (k, t) in f.iter().enumerate() {
        tris.push(t.map(|c| {
            let mut p = v[c as usize];
            if k < 2 && p[2] == 0.0 {
                p[2] = -2.7e-16;
            }
            p.map(|x| x as f32)
        }));
    }
    let mut b = vec![0u8; 80];
    b.extend((tris.len() as u32).to_le_bytes());
    for t in &tris {
        b.extend([0u8; 12]);
        t.iter().flatten().for_each(|c| b.extend(c.to_le_bytes()));
        b.extend([0u8; 2]);
    }
    let dir = tempfile::tempdir().unwrap();
    let file = write_file(dir.path(), "crack.stl", b);
    let r = json(&run(&["analyze", &file, "--waterline", "5", "--json"]));
    assert_eq!(r["welded_vertices"], 4);
    assert!((r["displaced_volume_mm3"].as_f64().unwrap() - 500.0).abs() < 1e-9);
    let o = run(&[
        "analyze",
        &file,
        "--waterline",
        "5",
        "--weld-tolerance",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(err(&o).contains("2.700e-16 mm away"), "{}", err(&o));
}

#[test]
fn welding_never_makes_a_valid_mesh_non_manifold() {
    // Two cubes stacked with a 1e-5 mm gap, under the tolerance (1e-6 of a 24 mm diagonal): welding
    // would zip the top of one to the bottom of the other into edges of four faces.
    let (mut v, mut f) = cube([0.0; 3]);
    let (v2, f2) = cube([0.0, 0.0, 10.0 + 1e-5]);
    let off = v.len() as u32;
    v.extend(v2);
    f.extend(f2.iter().map(|t| t.map(|c| c + off)));
    let dir = tempfile::tempdir().unwrap();
    let file = write_file(dir.path(), "stacked.obj", obj(&v, &f));
    let r = json(&run(&["analyze", &file, "--waterline", "15", "--json"]));
    assert_eq!(r["welded_vertices"], 0);
    assert_eq!(r["shells"], 2);
    assert!((r["displaced_volume_mm3"].as_f64().unwrap() - 1500.0).abs() < 1e-3);
    let w = r["warnings"].to_string();
    assert!(w.contains("would make the mesh non-manifold"), "{w}");
}

#[test]
fn vertices_no_triangle_uses_do_not_move_the_model_or_the_tolerance() {
    // A stray vertex 1 km below, as some exporters leave: it must not become the lowest point
    // (the posed frame's z = 0) nor widen the diagonal the weld tolerance scales with.
    let (mut v, f) = cube([0.0; 3]);
    v.push([0.0, 0.0, -1e6]);
    let dir = tempfile::tempdir().unwrap();
    let file = write_file(dir.path(), "stray.obj", obj(&v, &f));
    let r = json(&run(&["analyze", &file, "--waterline", "50%", "--json"]));
    assert_eq!(r["posed_height_mm"].as_f64().unwrap(), 10.0);
    assert_eq!(r["vertices"], 8);
    assert!((r["displaced_volume_mm3"].as_f64().unwrap() - 500.0).abs() < 1e-9);
    assert!(
        r["warnings"]
            .to_string()
            .contains("1 vertex(es) used by no triangle ignored"),
        "{r}"
    );
}

#[test]
fn a_tolerance_that_would_erase_the_model_is_refused() {
    let d = data("cube_unit.stl");
    let o = run(&[
        "analyze",
        d.to_str().unwrap(),
        "--waterline",
        "0.5",
        "--weld-tolerance",
        "0.5",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(err(&o).contains("from 0 to 0.01"), "{}", err(&o));
}
