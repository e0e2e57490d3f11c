//! What the solid rule costs in `Mesh::build` on 1, 2, 10 and 100 shells: each case built with the
//! check off (as for generated meshes) and on (as for loaded files), best of 3, with the volume;
//! then the contact scan alone and the weld on the 1 M-triangle torus, best of 5.
//!
//! Run: `cargo run --release --example union_bench` (`-- stages` for the last part only).

use std::path::Path;
use std::time::Instant;

use buoyant::mesh::shapes::{Soup, torus, uv_sphere};
use buoyant::mesh::{BuildOptions, DEFAULT_WELD_TOLERANCE, Mesh};

// The contact scan is private to the library; compiled here from its own source (with the
// library's crate-wide lint settings), it can be timed alone.
#[allow(
    dead_code,
    clippy::needless_range_loop,
    clippy::neg_cmp_op_on_partial_ord
)]
#[path = "../src/mesh/contact.rs"]
mod contact;
#[allow(
    dead_code,
    clippy::needless_range_loop,
    clippy::neg_cmp_op_on_partial_ord
)]
#[path = "../src/mesh/exact.rs"]
mod exact;

fn main() {
    if std::env::args().nth(1).as_deref() != Some("stages") {
        cases();
    }
    stages();
}

/// The union cases, check off and on.
fn cases() {
    // About 20k triangles each: rings * segments * 2.
    let sphere = |c: [f64; 3], r: f64| uv_sphere(c, r, 100, 100);
    let cases: Vec<(&str, Soup)> = vec![
        (
            "1 M-triangle torus, one shell",
            torus([0.0; 3], 200.0, 60.0, 1000, 500),
        ),
        (
            "two crossing 20k-triangle spheres",
            sphere([0.0; 3], 10.0).join(sphere([12.0, 3.0, 2.0], 10.0)),
        ),
        (
            "sphere with a nested void, no crossing",
            sphere([0.0; 3], 10.0).join(sphere([1.0, 0.0, 0.0], 6.0).inverted()),
        ),
        ("ten spheres in a row, each crossing the next", {
            (1..10).fold(sphere([0.0; 3], 10.0), |s, i| {
                s.join(sphere([15.0 * i as f64, 0.0, 0.0], 10.0))
            })
        }),
        (
            "100 2k-triangle spheres in a 10 x 10 grid, each crossing its neighbours",
            {
                (1..100).fold(uv_sphere([0.0; 3], 10.0, 20, 50), |s, i| {
                    let (x, y) = ((i % 10) as f64 * 15.0, (i / 10) as f64 * 15.0);
                    s.join(uv_sphere([x, y, 0.0], 10.0, 20, 50))
                })
            },
        ),
    ];
    for (name, soup) in cases {
        let mut line = format!("{name} ({} triangles):", soup.faces.len());
        for check in [false, true] {
            let opts = BuildOptions {
                weld_tolerance_mm: 0.0,
                check_intersections: check,
                union: true,
            };
            let mut best = f64::INFINITY;
            let mut result = None;
            for _ in 0..3 {
                let (v, f) = (soup.vertices.clone(), soup.faces.clone());
                let t = Instant::now();
                let built = Mesh::build(v, f, Path::new("<bench>"), &opts).unwrap();
                best = best.min(t.elapsed().as_secs_f64() * 1e3);
                result = Some(built.0);
            }
            let m = result.unwrap();
            line += &format!(
                " check {}: {best:.0} ms, {} shell(s), V {:.3} mm3;",
                if check { "on" } else { "off" },
                m.shell_count(),
                m.volume_and_centroid().0
            );
        }
        println!("{line}");
    }
}

/// Best wall time (ms) of `f` over `runs` runs, and its last result.
fn best_of<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..runs {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed().as_secs_f64() * 1e3);
        last = Some(r);
    }
    (best, last.unwrap())
}

/// The contact scan alone, and the weld (the default tolerance against exact welding, the
/// rest of the build the same) on the tilted torus `analyze_bench` loads.
fn stages() {
    let mut soup = torus([0.0; 3], 200.0, 60.0, 1000, 500);
    for p in &mut soup.vertices {
        *p = [p[0], p[1] * 0.9 + p[2] * 0.3, p[2] * 0.9 - p[1] * 0.3];
    }
    let threads = rayon::current_num_threads();
    let (ms, found) = best_of(5, || contact::scan(&soup.vertices, &soup.faces));
    println!(
        "contact scan, {} triangles, {threads} thread(s): {ms:.1} ms ({} contacts)",
        soup.faces.len(),
        found.count
    );
    let (lo, hi) = soup.vertices.iter().fold(
        ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
        |(lo, hi), p| {
            (
                [0, 1, 2].map(|k| lo[k].min(p[k])),
                [0, 1, 2].map(|k| hi[k].max(p[k])),
            )
        },
    );
    let diagonal = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
    let tol = DEFAULT_WELD_TOLERANCE * diagonal;
    // Exact and tolerant welding in turns, so that both see the same machine.
    let (mut best, mut merged) = ([f64::INFINITY; 2], 0);
    for _ in 0..7 {
        for (i, weld) in [0.0, tol].into_iter().enumerate() {
            let opts = BuildOptions {
                weld_tolerance_mm: weld,
                check_intersections: false,
                union: false,
            };
            let (v, f) = (soup.vertices.clone(), soup.faces.clone());
            let t = Instant::now();
            let (_, repairs) = Mesh::build(v, f, Path::new("<bench>"), &opts).unwrap();
            best[i] = best[i].min(t.elapsed().as_secs_f64() * 1e3);
            merged = repairs.welded_vertices;
        }
    }
    let [exact_ms, tolerant_ms] = best;
    println!(
        "weld, {} vertices, tolerance {tol:.2e} mm ({merged} merged): {:.1} ms (build {tolerant_ms:.1} ms against {exact_ms:.1} ms with exact welding)",
        soup.vertices.len(),
        tolerant_ms - exact_ms
    );
}
