//! Nesting benchmark: 60 synthetic hollow layers (20-160 mm) on 600 x 300 mm sheets, with and
//! without part-in-part, greedy only and with the improvement loop.
//!
//! Run: `cargo run --release --example nest_bench [-- --quick] [--out DIR]`: `--quick` skips the
//! improvement runs; DIR gets the SVG, DXF and PNG of every sheet of the last configuration.

use std::time::{Duration, Instant};

use buoyant::layout::job::Job;
use buoyant::layout::job::cut_job_part;
use buoyant::layout::nest::{NestOptions, NestOrder, demo_parts, job_sheets, nest};
use buoyant::profiles::SheetSize;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let out_dir = args
        .iter()
        .position(|a| a == "--out")
        .and_then(|i| args.get(i + 1))
        .cloned();
    let seed = 2026;
    let parts = demo_parts(60, seed);
    println!("60 demo parts (seed {seed}), sheets 600 x 300 mm, margin 5 mm, spacing 2 mm");
    let quick = args.iter().any(|a| a == "--quick");
    let mut last = None;
    for (part_in_part, order, iterations) in [
        (false, NestOrder::Sequential, 0),
        (true, NestOrder::Sequential, 0),
        (false, NestOrder::Sequential, 20),
        (true, NestOrder::Sequential, 20),
        (true, NestOrder::Interleave, 20),
    ] {
        if quick && iterations > 0 {
            continue;
        }
        let mut o = NestOptions::new(SheetSize {
            width_mm: 600.0,
            height_mm: 300.0,
            margin_mm: 5.0,
        });
        o.part_in_part = part_in_part;
        o.order = order;
        o.improve_iterations = iterations;
        o.time_budget = Duration::from_secs(120);
        o.seed = 1;
        let t = Instant::now();
        let out = nest(&parts, &o)?;
        let r = &out.report;
        let util: Vec<String> = r
            .utilisation
            .iter()
            .map(|u| format!("{:.0}%", 100.0 * u))
            .collect();
        println!(
            "part-in-part {:<5} order {:<10} iterations {:>2}: sheets {} (lower bound {}), in holes {:>2}, \
             utilisation [{}], time {:.2} s",
            part_in_part,
            format!("{order:?}"),
            r.iterations,
            r.sheets_used,
            r.lower_bound,
            r.parts_in_holes,
            util.join(" "),
            t.elapsed().as_secs_f64()
        );
        last = Some(out);
    }
    if let (Some(dir), Some(layouts)) = (out_dir, last) {
        let jp: Vec<_> = parts
            .iter()
            .map(|p| cut_job_part(&p.id, &p.polygon))
            .collect();
        let job = Job {
            name: "bench".into(),
            material: "plywood-3mm".into(),
            sheets: job_sheets(&layouts, &jp)?,
        };
        for path in buoyant::output::write_sheet_outputs(std::path::Path::new(&dir), &job, 2.0)? {
            println!("wrote {}", path.display());
        }
    }
    Ok(())
}
