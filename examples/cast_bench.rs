//! Benchmark of `design --load cast` (load to design.json) on Spot scaled to 3,700 cm3, 1/8 in
//! layers, 2 mm pixels, lying on its side at a waterline plywood alone cannot reach, with cement.
//!
//! Run: `cargo run --release --example cast_bench`.

use std::path::Path;
use std::time::Instant;

use buoyant::analyze::AnalyzeOptions;
use buoyant::design::{DesignOptions, design};
use buoyant::load::LoadKind;
use buoyant::mesh::{Units, load};
use buoyant::pose::{Orientation, PoseSpec, Waterline};
use buoyant::timings::Timings;

fn main() {
    let name = "spot";
    let up = [1.0, 0.0, 0.0];
    let mesh = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/data/{name}.stl"));
    let v = load(&mesh, Units::Mm).unwrap().mesh.volume_and_centroid().0;
    let scale = (3_700_000.0 / v).cbrt();
    for waterline in [0.65, 0.75] {
        let dir = tempfile::tempdir().unwrap();
        let mut opts = DesignOptions {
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
            load: LoadKind::None,
            bolt: "M8x40".into(),
            cast: "cement".into(),
            out: dir.path().to_path_buf(),
        };
        let hollow = design(&mesh, &opts, &mut Timings::start());
        println!(
            "{name} 3700 cm3 on its side, waterline {:.0} %, hollowing only: {}",
            waterline * 100.0,
            match &hollow {
                Ok(_) => "feasible".to_string(),
                Err(e) => format!("{e}"),
            }
        );
        opts.load = LoadKind::Cast;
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
                    println!("  cast: {e}");
                    break;
                }
            }
        }
        let Some((d, tm)) = last else { continue };
        let r = &d.report;
        let l = &d.load;
        println!(
            "  cast (cement): {} layers, mold iterations {}, cast {:.1} cm3 = {:.1} g, mass error {:+.5} % \
             ({:+.3} g), C_G offset {:.4} mm, GM {:.1} mm, predicted heel {:.4} deg; \
             design wall time {:.0} ms (best of 3)",
            d.layers.len(),
            l.mold_iterations,
            l.cast_volume_mm3 / 1000.0,
            l.cast_mass_g,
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
