//! Benchmark of the whole `buoyant make` (design, layout, SVG/DXF/PNG, G-code and the verdict, as
//! the CLI runs it): the README sample (Spot 100 mm high, `--time-budget 5`) and Spot scaled to
//! 3,700 cm3 (default budget 20 s), both on the generic 400 x 400 diode laser; per case the
//! sheets against the lower bound, utilisation, nesting time and the wall time of each stage.
//!
//! With `--all`, also Spot on the 600 x 600 Sculpfun S30 Ultra class (the whole 600 x 400 sheet)
//! and Blub at 3,700 cm3 (layers 390 mm long, Sculpfun only), each with and without part-in-part.
//!
//! With `--mst`, the parts are built with `--struts mst` (the whole strut tree: every layer one
//! piece, nothing face down) instead of the default `guided`.
//!
//! Run: `cargo run --release --example make_bench [-- --all] [--mst]`.

mod common;

use std::path::Path;
use std::time::Instant;

use buoyant::design::load::LoadKind;
use buoyant::design::{DesignOptions, design};
use buoyant::layout::parts::StrutMode;
use buoyant::make::write_job;
use buoyant::util::geom2d::{ring_bbox, ring_signed_area};
use buoyant::util::timings::Timings;
use buoyant::verify::{VerifyOptions, read_design, read_job, verify_dir};

/// One `make` run to measure.
struct Case {
    label: String,
    mesh: &'static str,
    machine: &'static str,
    time_budget_s: f64,
    part_in_part: bool,
    design: fn(&Path, &Path) -> DesignOptions,
}

/// Spot at 3,700 cm3, posed as the README poses it.
fn spot_3700(mesh: &Path, out: &Path) -> DesignOptions {
    common::design_options(
        mesh,
        3_700_000.0,
        [1.0, 0.0, 0.0],
        0.40,
        LoadKind::None,
        out,
    )
}

/// Blub at 3,700 cm3, upright.
fn blub_3700(mesh: &Path, out: &Path) -> DesignOptions {
    common::design_options(
        mesh,
        3_700_000.0,
        [0.0, 0.0, 1.0],
        0.35,
        LoadKind::None,
        out,
    )
}

/// Spot at 3,700 cm3 on the 400 x 400 diode laser, the default budget.
fn spot_case() -> Case {
    Case {
        label: "spot 3700 cm3".into(),
        mesh: "spot",
        machine: "generic-grbl-diode",
        time_budget_s: 20.0,
        part_in_part: true,
        design: spot_3700,
    }
}

/// The cases to run: the two of issue 16, and with `all` the others.
fn cases(all: bool) -> Vec<Case> {
    let mut v = vec![
        Case {
            label: "README sample (spot 100 mm, budget 5 s)".into(),
            mesh: "spot",
            machine: "generic-grbl-diode",
            time_budget_s: 5.0,
            part_in_part: true,
            design: |_, out| common::readme_design_options(out),
        },
        spot_case(),
    ];
    if all {
        v.push(Case {
            label: "spot 3700 cm3".into(),
            part_in_part: false,
            ..spot_case()
        });
        for part_in_part in [true, false] {
            v.push(Case {
                machine: "sculpfun-s30-ultra",
                part_in_part,
                ..spot_case()
            });
            v.push(Case {
                label: "blub 3700 cm3".into(),
                mesh: "blub",
                machine: "sculpfun-s30-ultra",
                part_in_part,
                design: blub_3700,
                ..spot_case()
            });
        }
    }
    v
}

/// Run `c` as `buoyant make` does (with the whole strut tree when `mst`) and print its line.
fn run(c: &Case, mst: bool) {
    let mesh = common::mesh(c.mesh);
    let dir = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    design(&mesh, &(c.design)(&mesh, dir.path()), &mut Timings::start()).unwrap();
    // The CLI reads the design back from design.json before the layout.
    let d = read_design(dir.path()).unwrap();
    let t_design = t0.elapsed().as_secs_f64();
    let mut lo = common::make_options(c.machine, c.time_budget_s, c.part_in_part);
    if mst {
        lo.layout.parts.struts = StrutMode::Mst;
    }
    let t1 = Instant::now();
    let s = write_job(dir.path(), &d, &lo).unwrap();
    let t_layout = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    let vo = VerifyOptions {
        monte_carlo: 200,
        ..Default::default()
    };
    verify_dir(dir.path(), &vo).unwrap();
    let t_verify = t2.elapsed().as_secs_f64();
    let (fit, fit_in, fit_sheets) = cut_out_candidates(dir.path(), s.spacing_mm, &s.utilisation);
    let u = &s.utilisation;
    let mean = u.iter().sum::<f64>() / u.len().max(1) as f64;
    let util: Vec<String> = u.iter().map(|x| format!("{:.0}", x * 100.0)).collect();
    println!(
        "{} on {}, part-in-part {}: {} layers, {} pieces, {} sheets (lower bound {}), {} in cut-outs, \
         utilisation mean {:.0} % [{}], nesting {:.1} s; make wall time {:.1} s (design {:.2} s, \
         layout + outputs + G-code {:.1} s, verify {:.2} s); pieces whose bounding box fits in \
         another's cut-out: {} ({} of them in one), {:.3} sheets of footprint",
        c.label,
        c.machine,
        c.part_in_part,
        d.layers.len(),
        s.parts,
        s.sheets,
        s.sheets_lower_bound,
        s.parts_in_holes,
        100.0 * mean,
        util.join(" "),
        s.nesting_s,
        t_design + t_layout + t_verify,
        t_design,
        t_layout,
        t_verify,
        fit,
        fit_in,
        fit_sheets
    );
}

/// How much part-in-part could still save, at most: the pieces whose bounding box (in a quarter
/// turn) fits inside the bounding box of another piece's cut-out with the spacing all round, as
/// `(count, already in a cut-out, their footprint in sheets)`. A piece failing this test fits no
/// cut-out in any quarter turn.
fn cut_out_candidates(dir: &Path, spacing_mm: f64, utilisation: &[f64]) -> (usize, usize, f64) {
    let job = read_job(dir).unwrap().unwrap();
    let parts: Vec<_> = job.sheets.iter().flat_map(|s| &s.parts).collect();
    // Utilisation is net part area over the usable sheet area: the usable area follows.
    let net: f64 = parts
        .iter()
        .map(|p| {
            ring_signed_area(&p.outer[0].points).abs()
                - p.inner
                    .iter()
                    .map(|h| ring_signed_area(&h.points).abs())
                    .sum::<f64>()
        })
        .sum();
    let usable_mm2 = net / utilisation.iter().sum::<f64>().max(f64::MIN_POSITIVE);
    let dims = |r: &[[f64; 2]]| {
        let b = ring_bbox(r);
        (b[2] - b[0], b[3] - b[1])
    };
    let holes: Vec<(usize, (f64, f64))> = parts
        .iter()
        .enumerate()
        .flat_map(|(i, p)| p.inner.iter().map(move |h| (i, dims(&h.points))))
        .collect();
    let (mut n, mut inside, mut area) = (0, 0, 0.0);
    for (i, p) in parts.iter().enumerate() {
        let outer = &p.outer[0].points;
        let (w, h) = dims(outer);
        let fits = |(hw, hh): (f64, f64)| {
            let g = 2.0 * spacing_mm;
            (w + g <= hw && h + g <= hh) || (h + g <= hw && w + g <= hh)
        };
        if holes.iter().any(|&(j, d)| j != i && fits(d)) {
            n += 1;
            inside += usize::from(p.nest_depth > 0);
            area += ring_signed_area(outer).abs();
        }
    }
    (n, inside, area / usable_mm2)
}

fn main() {
    let all = std::env::args().any(|a| a == "--all");
    let mst = std::env::args().any(|a| a == "--mst");
    for c in cases(all) {
        run(&c, mst);
    }
}
