//! What the shell intersection test and the union cost in `Mesh::build`: each case built with the
//! check off (as for generated meshes) and on (as for loaded files), best of 3, with the volume.
//!
//! Run: `cargo run --release --example union_bench`.

use std::path::Path;
use std::time::Instant;

use buoyant::mesh::shapes::{Soup, torus, uv_sphere};
use buoyant::mesh::{BuildOptions, Mesh};

fn main() {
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
