//! Benchmark of `make` on Spot and Blub scaled to 3,700 cm3 on 600 x 400 mm plywood sheets: design,
//! then layout with and without part-in-part (Spot for the generic 400 x 400 diode laser, so the
//! sheet is clipped to 400 x 400, and for the 600 x 600 Sculpfun S30 Ultra class, which takes the
//! whole sheet; Blub, whose layers are 390 mm long, for the Sculpfun only); pieces, sheets used against the lower bound, utilisation per sheet
//! (min/mean/max), nesting time and the wall time of the whole `make`.
//!
//! Run: `cargo run --release --example make_bench` (nesting budget 20 s a layout, as `make`'s default).

mod common;

use std::time::{Duration, Instant};

use buoyant::design::design;
use buoyant::design::load::LoadKind;
use buoyant::layout::LayoutOptions;
use buoyant::layout::nest::{NestOrder, RotationMode};
use buoyant::make::{MakeOptions, write_job};
use buoyant::util::timings::Timings;

fn main() {
    for (name, up, waterline, machine) in [
        ("spot", [1.0, 0.0, 0.0], 0.40, "generic-grbl-diode"),
        ("spot", [1.0, 0.0, 0.0], 0.40, "sculpfun-s30-ultra"),
        ("blub", [0.0, 0.0, 1.0], 0.35, "sculpfun-s30-ultra"),
    ] {
        let mesh = common::mesh(name);
        let dir = tempfile::tempdir().unwrap();
        let opts = common::design_options(
            &mesh,
            3_700_000.0,
            up,
            waterline,
            LoadKind::None,
            dir.path(),
        );
        let t0 = Instant::now();
        let d = design(&mesh, &opts, &mut Timings::start()).unwrap();
        let t_design = t0.elapsed().as_secs_f64();
        for part_in_part in [true, false] {
            let lo = MakeOptions {
                machine: machine.into(),
                layout: LayoutOptions {
                    parts: Default::default(),
                    rotation: RotationMode::Quarter,
                    part_in_part,
                    order: NestOrder::Sequential,
                    seed: 1,
                    time_budget: Duration::from_secs(20),
                },
                png_px_per_mm: 2.0,
                gcode: Default::default(),
                progress: false,
            };
            let t1 = Instant::now();
            let s = write_job(dir.path(), &d, &lo).unwrap();
            let t_layout = t1.elapsed().as_secs_f64();
            let util: Vec<String> = s
                .utilisation
                .iter()
                .map(|u| format!("{:.0}%", u * 100.0))
                .collect();
            let u = &s.utilisation;
            let (min, max) = u
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
            let mean = u.iter().sum::<f64>() / u.len().max(1) as f64;
            println!(
                "{name} 3700 cm3 on {machine}, {} layers, part-in-part {part_in_part}: {} pieces, {} sheets \
                 (lower bound {}), {} in cut-outs, utilisation min/mean/max {:.0}/{:.0}/{:.0} % [{}], \
                 nesting {:.1} s; make wall time {:.1} s (design {:.2} s + layout {:.1} s)",
                d.layers.len(),
                s.parts,
                s.sheets,
                s.sheets_lower_bound,
                s.parts_in_holes,
                100.0 * min,
                100.0 * mean,
                100.0 * max,
                util.join(" "),
                s.nesting_s,
                t_design + t_layout,
                t_design,
                t_layout
            );
        }
    }
}
