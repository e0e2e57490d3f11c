//! Benchmark of `design` (load to design.json) on Spot and Blub scaled to 3,700 cm3, 1/8 in layers,
//! 2 mm pixels: hollow-only at waterlines plywood reaches, and with embedded bolts at waterlines it
//! cannot; then `verify` with 1,000 Monte Carlo samples on each design.
//!
//! Run: `cargo run --release --example design_bench`.

mod common;

use std::time::Instant;

use buoyant::design::design;
use buoyant::load::LoadKind;
use buoyant::timings::Timings;
use buoyant::verify::{VerifyOptions, verify};

fn main() {
    for (name, up, waterline, load, bolt) in [
        ("spot", [1.0, 0.0, 0.0], 0.40, LoadKind::None, ""),
        ("blub", [0.0, 0.0, 1.0], 0.35, LoadKind::None, ""),
        ("spot", [1.0, 0.0, 0.0], 0.70, LoadKind::Bolts, "M8x40"),
        ("spot", [1.0, 0.0, 0.0], 0.70, LoadKind::Bolts, "M10x50"),
        ("blub", [0.0, 0.0, 1.0], 0.55, LoadKind::Bolts, "M8x40"),
    ] {
        let mesh = common::mesh(name);
        let dir = tempfile::tempdir().unwrap();
        let mut opts = common::design_options(&mesh, 3_700_000.0, up, waterline, load, dir.path());
        if !bolt.is_empty() {
            opts.bolt = bolt.into();
        }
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
        let loading = if s.bolts.count > 0 {
            format!(
                ", {} x {bolt} ({:.1} g, {:?})",
                s.bolts.count, s.bolts.mass_g, s.bolts.solver
            )
        } else {
            String::new()
        };
        println!(
            "{name} 3700 cm3 (up {up:?}, waterline {:.0} %{loading}): {} layers, {} variables, {} fractional, \
             mass error {:+.5} % ({:+.4} g), C_G offset {:.4} mm, GM {:.1} mm, predicted heel {:.4} deg; \
             design wall time {:.0} ms (best of 3)",
            waterline * 100.0,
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
