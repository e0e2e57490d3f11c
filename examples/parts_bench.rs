//! Benchmark of the parts stage (struts, strip, labels, glue guides, kerf) on a real design.
//!
//! Run with `cargo run --release --example parts_bench [MESH.stl] [HEIGHT_MM]`: designs the mesh
//! (default: the teapot at 150 mm, waterline 40%: up to three parts per layer) once into a
//! temporary folder, then prints the median wall time of `parts::build` over several runs and the
//! piece, strut and stroke counts. With `PARTS_PREVIEW=FILE.png` it also draws every piece.

use std::time::Instant;

use buoyant::design::{DesignOptions, design};
use buoyant::layout::parts::{self, PartsOptions, StrutMode};
use buoyant::mesh::pose::{Orientation, PoseSpec, Waterline};
use buoyant::physics::analyze::AnalyzeOptions;
use buoyant::util::timings::Timings;

const RUNS: usize = 5;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let mesh = args
        .next()
        .unwrap_or_else(|| format!("{}/tests/data/teapot_solid.stl", env!("CARGO_MANIFEST_DIR")));
    let height_mm: f64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(150.0);
    let dir = tempfile::tempdir()?;
    let model = AnalyzeOptions {
        load: Default::default(),
        pose: PoseSpec {
            orientation: Orientation::Up([0.0, 0.0, 1.0]),
            scale: None,
            height_mm: Some(height_mm),
        },
        waterline: Some(Waterline::Fraction(0.4)),
        fluid_density_g_cm3: 1.0,
        density_g_cm3: None,
    };
    let opts = DesignOptions::new(model, dir.path());
    let t0 = Instant::now();
    let d = design(std::path::Path::new(&mesh), &opts, &mut Timings::start())?;
    println!(
        "design of {mesh} at {height_mm} mm: {} layers, {} parts, {:.0} ms (not part of the figure)",
        d.layers.len(),
        d.layers.iter().map(|l| l.parts.len()).sum::<usize>(),
        t0.elapsed().as_secs_f64() * 1e3
    );
    for mode in [StrutMode::Guided, StrutMode::Mst, StrutMode::Delaunay] {
        let po = PartsOptions {
            struts: mode,
            ..PartsOptions::default()
        };
        let mut ms = Vec::new();
        let mut last = None;
        for _ in 0..RUNS {
            let t = Instant::now();
            let p = parts::build(&d, &po)?;
            ms.push(t.elapsed().as_secs_f64() * 1e3);
            last = Some(p);
        }
        ms.sort_by(f64::total_cmp);
        let p = last.expect("RUNS > 0");
        let strokes: usize = p.pieces.iter().map(|x| x.engrave.len()).sum();
        let scores: usize = p.pieces.iter().map(|x| x.score.len()).sum();
        println!(
            "parts::build ({mode:?}): median {:.1} ms over {RUNS} runs (min {:.1}, max {:.1}); \
             {} pieces, {} struts, {scores} score lines, {strokes} engrave strokes",
            ms[RUNS / 2],
            ms[0],
            ms[RUNS - 1],
            p.pieces.len(),
            p.struts.len(),
        );
        if mode == StrutMode::Mst
            && let Ok(png) = std::env::var("PARTS_PREVIEW")
        {
            preview(&p, std::path::Path::new(&png))?;
            println!("preview: {png}");
        }
    }
    Ok(())
}

/// All pieces on one big sheet, in rows, drawn by the PNG writer.
fn preview(p: &parts::Parts, path: &std::path::Path) -> anyhow::Result<()> {
    use buoyant::layout::job::{Polyline, Sheet};
    let cols = 6;
    let (mut cell_w, mut cell_h) = (0.0f64, 0.0f64);
    for x in &p.pieces {
        let b = x.cut.bbox();
        cell_w = cell_w.max(b[2] - b[0] + 10.0);
        cell_h = cell_h.max(b[3] - b[1] + 10.0);
    }
    let rows = p.pieces.len().div_ceil(cols);
    let mut parts = Vec::new();
    for (i, x) in p.pieces.iter().enumerate() {
        let b = x.cut.bbox();
        let t = [
            (i % cols) as f64 * cell_w + 5.0 - b[0],
            (rows - 1 - i / cols) as f64 * cell_h + 5.0 - b[1],
        ];
        let mv = |ls: &[Polyline]| -> Vec<Polyline> {
            ls.iter()
                .map(|l| Polyline {
                    points: l
                        .points
                        .iter()
                        .map(|q| [q[0] + t[0], q[1] + t[1]])
                        .collect(),
                    closed: l.closed,
                })
                .collect()
        };
        let j = x.to_job_part();
        parts.push(buoyant::layout::job::JobPart {
            engrave: mv(&j.engrave),
            score: mv(&j.score),
            inner: mv(&j.inner),
            outer: mv(&j.outer),
            ..j
        });
    }
    let sheet = Sheet {
        index: 1,
        width_mm: cols as f64 * cell_w,
        height_mm: rows as f64 * cell_h,
        parts,
    };
    std::fs::write(path, buoyant::output::png::sheet_png(&sheet, 1.2)?)?;
    Ok(())
}
