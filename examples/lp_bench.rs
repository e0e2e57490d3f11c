//! Benchmark of the buoyancy LP alone on a ball of N unit elements (default 300,000).
//!
//! Run: `cargo run --release --example lp_bench [N]`.

use std::time::Instant;

use buoyant::physics::lp::{FillProblem, FillVar, PointMass, Target, mass_properties, solve};

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(300_000);
    let r = (n as f64 * 3.0 / (4.0 * std::f64::consts::PI)).cbrt();
    let ri = r.ceil() as i64;
    let mut vars = Vec::new();
    for i in -ri..=ri {
        for j in -ri..=ri {
            for k in -ri..=ri {
                let (x, y, z) = (i as f64, j as f64, k as f64);
                if x * x + y * y + z * z <= r * r {
                    // Layer-like: several elements share each z, as pixels of one plywood layer do.
                    vars.push(FillVar {
                        mass_g: 1.0,
                        centroid_mm: [x, y, (z / 1.5).floor() * 1.5],
                    });
                }
            }
        }
    }
    let total = vars.len() as f64;
    let p = FillProblem {
        vars,
        fixed: PointMass {
            mass_g: 0.1 * total,
            centroid_mm: [0.0, 0.0, 0.0],
        },
        target: Target {
            mass_g: 0.55 * total,
            center_xy_mm: [0.07 * r, -0.03 * r],
            metacenter_z_mm: 1e9,
        },
        extra: vec![],
    };
    for _ in 0..3 {
        let t = Instant::now();
        let s = solve(&p).unwrap().unwrap();
        let (m, g) = mass_properties(&p, &s.values);
        println!(
            "{} variables: {:.0} ms ({:?}, exact simplex over {}, {} fractional, {} band rounds); mass error {:.2e}, x_G error {:.2e}",
            p.vars.len(),
            t.elapsed().as_secs_f64() * 1e3,
            s.strategy,
            s.exact_vars,
            s.fractional,
            s.band_rounds,
            (m - p.target.mass_g) / p.target.mass_g,
            g[0] - p.target.center_xy_mm[0]
        );
    }
}
