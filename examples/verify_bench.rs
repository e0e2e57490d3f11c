//! Benchmark of `verify` with 1,000 Monte Carlo samples on Spot and Blub designs scaled to
//! 3,700 cm3 (1/8 in layers, 2 mm pixels): hollow only (Spot lying on its side at a 40 % waterline,
//! Blub upright at 35 %), with M8x40 bolts (Spot at 70 %, Blub at 55 %) and with cast cement (Spot at
//! 65 %). Prints the figures of the issue note and the wall time (best of 3).
//!
//! Run: `cargo run --release --example verify_bench`.

mod common;

use std::time::Instant;

use buoyant::design::design;
use buoyant::design::load::LoadKind;
use buoyant::util::timings::Timings;
use buoyant::verify::{VerifyOptions, verify_timed};

fn main() {
    for (name, up, waterline, load) in [
        ("spot", [1.0, 0.0, 0.0], 0.40, LoadKind::None),
        ("blub", [0.0, 0.0, 1.0], 0.35, LoadKind::None),
        ("spot", [1.0, 0.0, 0.0], 0.70, LoadKind::Bolts),
        ("blub", [0.0, 0.0, 1.0], 0.55, LoadKind::Bolts),
        ("spot", [1.0, 0.0, 0.0], 0.65, LoadKind::Cast),
    ] {
        let mesh = common::mesh(name);
        let dir = tempfile::tempdir().unwrap();
        let opts = common::design_options(&mesh, 3_700_000.0, up, waterline, load, dir.path());
        let d = match design(&mesh, &opts, &mut Timings::start()) {
            Ok(d) => d,
            Err(e) => {
                println!("{name}: {e}");
                continue;
            }
        };
        let vopts = VerifyOptions {
            monte_carlo: 1000,
            ..Default::default()
        };
        let mut best = f64::INFINITY;
        let mut last = None;
        for _ in 0..3 {
            let t0 = Instant::now();
            let mut tm = Timings::start();
            let r = verify_timed(&d, None, &vopts, &mut tm).unwrap();
            let s = t0.elapsed().as_secs_f64();
            if s < best {
                best = s;
                last = Some((r, tm));
            }
        }
        let Some((r, tm)) = last else { continue };
        println!(
            "{name} 3700 cm3 (up {up:?}, waterline {:.0} %, {} layers, {}, mass {:.1} g):",
            waterline * 100.0,
            d.layers.len(),
            match load {
                LoadKind::Bolts => format!("{} x {} bolts", d.load.bolts.len(), opts.bolt),
                LoadKind::Cast => format!("{:.0} g of cast {}", d.load.cast_mass_g, opts.cast),
                _ => "hollow only".to_string(),
            },
            r.mass_g
        );
        println!(
            "  achieved heel {:.4} deg, trim {:.4} deg, orientation error {:.4} deg, waterline error {:+.4} mm",
            r.achieved_heel_deg, r.achieved_trim_deg, r.orientation_error_deg, r.waterline_error_mm
        );
        println!(
            "  GM {:.2} mm (least-stable axis) / {:.2} mm (other), {}",
            r.gm_mm,
            r.gm_max_mm,
            if r.stable { "stable" } else { "UNSTABLE" }
        );
        println!(
            "  tilt per % material density {:.4} deg (waterline {:.3} mm), per % fluid density {:.4} deg",
            r.tilt_per_density_pct_deg,
            r.waterline_per_density_pct_mm,
            r.tilt_per_fluid_density_pct_deg
        );
        println!(
            "  Monte Carlo {} samples per {:?} (sigma {} g/cm3): orientation median {:.4} / p95 {:.4} deg, \
             waterline median {:.4} / p95 {:.4} mm, linearisation error {:.2e} deg",
            r.mc_samples,
            r.mc_density_unit,
            r.mc_density_std_g_cm3,
            r.mc_median_orientation_error_deg,
            r.mc_p95_orientation_error_deg,
            r.mc_median_waterline_error_mm,
            r.mc_p95_waterline_error_mm,
            r.mc_linearization_error_deg
        );
        println!(
            "  vanishing stability {} (least-stable axis), {} (other axis)",
            r.vanishing_stability_deg
                .map_or("none".into(), |v| format!("{v:.2} deg")),
            r.gz_other
                .vanishing_stability_deg
                .map_or("none".into(), |v| format!("{v:.2} deg")),
        );
        println!(
            "  verify wall time (1000 Monte Carlo samples): {:.0} ms (best of 3)",
            best * 1e3
        );
        print!("{}", tm.render());
    }
}
