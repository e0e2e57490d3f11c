//! Benchmark of `print` on Spot scaled to 140 cm3 (the paper's gorilla), at 1 mm and 0.5 mm voxels.
//!
//! Run: `cargo run --release --example print_bench`.

use std::path::Path;
use std::time::Instant;

use buoyant::mesh::load;
use buoyant::mesh::pose::{PoseSpec, Waterline};
use buoyant::physics::analyze::AnalyzeOptions;
use buoyant::print::{PrintOptions, print};
use buoyant::util::timings::Timings;

fn main() {
    let spot = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/spot.stl");
    let v = load(&spot, &Default::default())
        .unwrap()
        .mesh
        .volume_and_centroid()
        .0;
    // Uniform scale for 140 cm3.
    let scale = (140_000.0 / v).cbrt();
    let dir = tempfile::tempdir().unwrap();
    for voxel in [1.0, 0.5] {
        let opts = PrintOptions {
            model: AnalyzeOptions {
                load: Default::default(),
                pose: PoseSpec {
                    scale: Some(scale),
                    ..Default::default()
                },
                waterline: Some(Waterline::Fraction(0.75)),
                fluid_density_g_cm3: 1.0,
                density_g_cm3: None,
            },
            material: "photopolymer".into(),
            voxel_mm: voxel,
            wall_mm: 1.5,
            out: dir.path().to_path_buf(),
        };
        let t = Instant::now();
        let mut tm = Timings::start();
        let r = print(&spot, &opts, &mut tm).unwrap();
        println!(
            "spot 140 cm3, voxel {voxel} mm: {:.0} ms wall; {} variables, {} fractional, mass error {:+.4} %, \
             C_G offset {:.3} mm, GM {:.2} mm",
            t.elapsed().as_secs_f64() * 1e3,
            r.design.variables,
            r.design.fractional,
            r.design.mass_error_pct,
            r.design.cg_offset_mm,
            r.design.gm_mm
        );
        print!("{}", tm.render());
    }
}
