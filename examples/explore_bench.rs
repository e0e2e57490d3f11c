//! Benchmark of `explore` on Spot on its side at 3,700 cm3: the preparation (load, pose, slice,
//! regions, pixels), then per waterline of the default 19-waterline sweep the time of each
//! loading's plan, and the whole sweep's wall time as `explore` runs it (waterlines in parallel).
//!
//! Run: `cargo run --release --example explore_bench [PIXEL_MM]`.

mod common;

use std::time::Instant;

use buoyant::design::load::LoadKind;
use buoyant::design::plan_kind;
use buoyant::explore::{ExploreOptions, Explorer, Sweep, explore};
use buoyant::profiles::Catalog;

fn main() {
    let pixel: f64 = std::env::args()
        .nth(1)
        .map_or(buoyant::explore::DEFAULT_PIXEL_MM, |a| {
            a.parse().expect("PIXEL_MM")
        });
    let mesh = common::mesh("spot");
    let dir = tempfile::tempdir().unwrap();
    let mut design = common::design_options(
        &mesh,
        3_700_000.0,
        [1.0, 0.0, 0.0],
        0.4,
        LoadKind::None,
        dir.path(),
    );
    design.pixel_mm = pixel;
    let opts = ExploreOptions {
        design: design.clone(),
    };
    let t = Instant::now();
    let ex = Explorer::new(&mesh, &opts).unwrap();
    println!(
        "prepare: {:.0} ms ({} pixels of {pixel} mm)",
        t.elapsed().as_secs_f64() * 1e3,
        ex.prepared().grid.len()
    );
    let catalog = Catalog::new(None);
    let h = ex.posed_height_mm();
    let mut sums = [0.0f64; 3];
    for pct in Sweep::default().values() {
        let (_, target) = ex.prepared().target_at(pct / 100.0 * h).unwrap();
        let ctx = ex.prepared().context(target);
        let mut row = format!("  {pct:>4} %");
        for (k, kind) in [LoadKind::None, LoadKind::Bolts, LoadKind::Cast]
            .into_iter()
            .enumerate()
        {
            let t = Instant::now();
            let ok = plan_kind(&ctx, kind, &catalog, &design).unwrap().is_ok();
            let ms = t.elapsed().as_secs_f64() * 1e3;
            sums[k] += ms;
            row += &format!(
                "  {:>6}: {ms:>7.1} ms {}",
                buoyant::design::load_name(kind),
                if ok { "ok" } else { "--" }
            );
        }
        let t = Instant::now();
        ex.at(pct / 100.0 * h).unwrap();
        row += &format!("   at(): {:>7.1} ms", t.elapsed().as_secs_f64() * 1e3);
        println!("{row}");
    }
    println!(
        "sums (sweep pixels, one thread): none {:.0} ms, bolts {:.0} ms, cast {:.0} ms",
        sums[0], sums[1], sums[2]
    );
    for run in 0..3 {
        let r = explore(&mesh, &opts, &Sweep::default().values()).unwrap();
        println!(
            "explore, 19 waterlines, run {run}: {:.0} ms wall (threads: {})",
            r.wall_ms,
            rayon::current_num_threads()
        );
    }
}
