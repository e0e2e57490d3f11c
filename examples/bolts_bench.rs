//! Benchmark of `design --load bolts` (load to design.json) on Spot and Blub scaled to 3,700 cm3,
//! 1/8 in layers, 2 mm pixels, at waterlines plywood alone cannot reach; then `verify` with 1,000
//! Monte Carlo samples on the same design.
//!
//! Run: `cargo run --release --example bolts_bench`.

use std::path::Path;
use std::time::Instant;

use buoyant::analyze::AnalyzeOptions;
use buoyant::design::{DesignOptions, design};
use buoyant::mesh::{Units, load};
use buoyant::pose::{Orientation, PoseSpec, Waterline};
use buoyant::timings::Timings;
use buoyant::verify::{VerifyOptions, verify};

fn main() {
    for (name, up, waterline, bolt) in [
        ("spot", [1.0, 0.0, 0.0], 0.70, "M8x40"),
        ("spot", [1.0, 0.0, 0.0], 0.70, "M10x50"),
        ("blub", [0.0, 0.0, 1.0], 0.55, "M8x40"),
    ] {
        let mesh = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/data/{name}.stl"));
        let v = load(&mesh, Units::Mm).unwrap().mesh.volume_and_centroid().0;
        let scale = (3_700_000.0 / v).cbrt();
        let dir = tempfile::tempdir().unwrap();
        let opts = DesignOptions {
            model: AnalyzeOptions {
                units: Units::Mm,
                pose: PoseSpec {
                    orientation: Orientation::Up(up),
                    scale: Some(scale),
                    height_mm: None,
                },
                waterline: Some(Waterline::Fraction(waterline)),
                fluid_density_g_cm3: 1.0,
                density_g_cm3: None,
            },
            material: "plywood-3mm".into(),
            thickness_mm: None,
            slice_dir: [0.0, 0.0, 1.0],
            wall_mm: 6.0,
            overlap_mm: 4.0,
            pixel_mm: 2.0,
            load: buoyant::load::LoadKind::Bolts,
            bolt: bolt.into(),
            cast: "cement".into(),
            out: dir.path().to_path_buf(),
        };
        let mut best = f64::INFINITY;
        let mut last = None;
        for _ in 0..3 {
            let t0 = Instant::now();
            let mut tm = Timings::start();
            match design(&mesh, &opts, &mut tm) {
                Ok(d) => {
                    best = best.min(t0.elapsed().as_secs_f64());
                    last = Some((d, tm));
                }
                Err(e) => {
                    println!("{name}: {e}");
                    break;
                }
            }
        }
        let Some((d, tm)) = last else { continue };
        let r = &d.report;
        let s = d.summary();
        println!(
            "{name} 3700 cm3 (up {up:?}, waterline {:.0} %) with {bolt}: {} bolts ({:.1} g, {:?}), {} layers, \
             {} variables, {} fractional, mass error {:+.5} % ({:+.4} g), C_G offset {:.4} mm, GM {:.1} mm, \
             predicted heel {:.4} deg; design wall time {:.0} ms (best of 3)",
            waterline * 100.0,
            s.bolts.count,
            s.bolts.mass_g,
            s.bolts.solver,
            d.layers.len(),
            r.variables,
            r.fractional,
            r.mass_error_pct,
            r.mass_error_g,
            r.cg_offset_mm,
            r.gm_mm,
            r.predicted_heel_deg,
            best * 1e3
        );
        print!("{}", tm.render());
        let t0 = Instant::now();
        let vr = verify(
            &d,
            &VerifyOptions {
                monte_carlo: 1000,
                ..Default::default()
            },
        )
        .unwrap();
        println!(
            "  verify (1000 Monte Carlo samples): {:.0} ms",
            t0.elapsed().as_secs_f64() * 1e3
        );
        println!("  {}", vr.verdict());
        println!(
            "  tilt per % density {:.3} deg, per % fluid density {:.3} deg, vanishing stability {:?} deg",
            vr.tilt_per_density_pct_deg,
            vr.tilt_per_fluid_density_pct_deg,
            vr.vanishing_stability_deg
        );
    }
}
