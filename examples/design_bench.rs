//! Benchmark of `design` (load to design.json) on Spot and Blub scaled to 3,700 cm3, 1/8 in layers,
//! 2 mm pixels: hollow-only at waterlines plywood reaches, and with embedded bolts or cast cement at
//! waterlines it cannot (`verify_bench` times `verify` on such designs).
//!
//! Run: `cargo run --release --example design_bench`.

mod common;

use std::time::Instant;

use buoyant::design::design;
use buoyant::design::load::LoadKind;
use buoyant::util::timings::Timings;

fn main() {
    for (name, up, waterline, load, bolt) in [
        ("spot", [1.0, 0.0, 0.0], 0.40, LoadKind::None, ""),
        ("blub", [0.0, 0.0, 1.0], 0.35, LoadKind::None, ""),
        ("spot", [1.0, 0.0, 0.0], 0.70, LoadKind::Bolts, "M8x40"),
        ("spot", [1.0, 0.0, 0.0], 0.70, LoadKind::Bolts, "M10x50"),
        ("blub", [0.0, 0.0, 1.0], 0.55, LoadKind::Bolts, "M8x40"),
        ("spot", [1.0, 0.0, 0.0], 0.65, LoadKind::Cast, ""),
        ("spot", [1.0, 0.0, 0.0], 0.75, LoadKind::Cast, ""),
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
        let loading = match load {
            LoadKind::Bolts => format!(
                ", {} x {bolt} ({:.1} g, {:?})",
                s.bolts.count, s.bolts.mass_g, s.bolts.solver
            ),
            LoadKind::Cast => format!(
                ", cast {:.1} cm3 = {:.1} g of {}, {} mold iterations",
                s.cast_volume_mm3 / 1000.0,
                s.cast_mass_g,
                opts.cast,
                s.mold_iterations
            ),
            _ => String::new(),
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
    }
}
