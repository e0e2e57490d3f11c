//! Benchmark of the whole `buoyant make` (design, layout, SVG/DXF/PNG, G-code and the verdict, as
//! the CLI runs it): the README sample (Spot 100 mm high, `--time-budget 5`) and Spot scaled to
//! 3,700 cm3 (default budget 20 s), both on the generic 400 x 400 diode laser; per case the
//! sheets against the lower bound, utilisation, nesting time and the wall time of each stage.
//!
//! With `--all`, also Spot on the 600 x 600 Sculpfun S30 Ultra class (the whole 600 x 400 sheet)
//! and Blub at 3,700 cm3 (layers 390 mm long, Sculpfun only), each with and without part-in-part.
//!
//! Run: `cargo run --release --example make_bench [-- --all]`.

mod common;

use std::path::Path;
use std::time::Instant;

use buoyant::design::load::LoadKind;
use buoyant::design::{DesignOptions, design};
use buoyant::make::write_job;
use buoyant::util::timings::Timings;
use buoyant::verify::{VerifyOptions, read_design, verify_dir};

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

/// Run `c` as `buoyant make` does and print its line.
fn run(c: &Case) {
    let mesh = common::mesh(c.mesh);
    let dir = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    design(&mesh, &(c.design)(&mesh, dir.path()), &mut Timings::start()).unwrap();
    // The CLI reads the design back from design.json before the layout.
    let d = read_design(dir.path()).unwrap();
    let t_design = t0.elapsed().as_secs_f64();
    let lo = common::make_options(c.machine, c.time_budget_s, c.part_in_part);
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
    let u = &s.utilisation;
    let mean = u.iter().sum::<f64>() / u.len().max(1) as f64;
    let util: Vec<String> = u.iter().map(|x| format!("{:.0}", x * 100.0)).collect();
    println!(
        "{} on {}, part-in-part {}: {} layers, {} pieces, {} sheets (lower bound {}), {} in cut-outs, \
         utilisation mean {:.0} % [{}], nesting {:.1} s; make wall time {:.1} s (design {:.2} s, \
         layout + outputs + G-code {:.1} s, verify {:.2} s)",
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
        t_verify
    );
}

fn main() {
    let all = std::env::args().any(|a| a == "--all");
    for c in cases(all) {
        run(&c);
    }
}
