//! Set-up shared by the benchmarks: the shipped sample meshes scaled to a volume and posed.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use buoyant::design::DesignOptions;
use buoyant::design::load::LoadKind;
use buoyant::mesh::load;
use buoyant::mesh::pose::{Orientation, PoseSpec, Waterline};
use buoyant::physics::analyze::AnalyzeOptions;

/// A shipped test mesh (`tests/data/NAME.stl`).
pub fn mesh(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/data/{name}.stl"))
}

/// The scale that gives `mesh` a volume of `volume_mm3`.
pub fn scale_to(mesh: &Path, volume_mm3: f64) -> f64 {
    let v = load(mesh, &Default::default())
        .unwrap()
        .mesh
        .volume_and_centroid()
        .0;
    (volume_mm3 / v).cbrt()
}

/// Design options for `mesh` scaled to `volume_mm3`, posed with `up` upward, at a waterline of
/// `waterline` (fraction of the height), on 1/8 in plywood with 2 mm pixels and 6/4 mm walls.
pub fn design_options(
    mesh: &Path,
    volume_mm3: f64,
    up: [f64; 3],
    waterline: f64,
    load: LoadKind,
    out: &Path,
) -> DesignOptions {
    let model = AnalyzeOptions {
        load: Default::default(),
        pose: PoseSpec {
            orientation: Orientation::Up(up),
            scale: Some(scale_to(mesh, volume_mm3)),
            height_mm: None,
        },
        waterline: Some(Waterline::Fraction(waterline)),
        fluid_density_g_cm3: 1.0,
        density_g_cm3: None,
    };
    DesignOptions {
        load,
        ..DesignOptions::new(model, out)
    }
}

/// Design options of the README's first command (`make tests/data/spot.stl --up 1,0,0 --height
/// 100 --waterline 40%`), writing into `out`.
pub fn readme_design_options(out: &Path) -> DesignOptions {
    let model = AnalyzeOptions {
        load: Default::default(),
        pose: PoseSpec {
            orientation: Orientation::Up([1.0, 0.0, 0.0]),
            scale: None,
            height_mm: Some(100.0),
        },
        waterline: Some(Waterline::Fraction(0.40)),
        fluid_density_g_cm3: 1.0,
        density_g_cm3: None,
    };
    DesignOptions::new(model, out)
}

/// `make`'s layout and output options as the CLI's defaults give them, on `machine` with a nesting
/// budget of `time_budget_s`, part-in-part as asked.
pub fn make_options(
    machine: &str,
    time_budget_s: f64,
    part_in_part: bool,
) -> buoyant::make::MakeOptions {
    buoyant::make::MakeOptions {
        machine: machine.into(),
        layout: buoyant::layout::LayoutOptions {
            parts: Default::default(),
            rotation: buoyant::layout::nest::RotationMode::Quarter,
            part_in_part,
            order: buoyant::layout::nest::NestOrder::Sequential,
            seed: 1,
            time_budget: std::time::Duration::from_secs_f64(time_budget_s),
        },
        png_px_per_mm: 2.0,
        gcode: Default::default(),
        progress: false,
    }
}

/// Run the README's first command (`make tests/data/spot.stl --up 1,0,0 --height 100 --waterline
/// 40% --time-budget 5`, laser generic-grbl-diode) into `out` through the library.
pub fn make_readme_sample(out: &Path) {
    let opts = readme_design_options(out);
    let d = buoyant::design::design(
        &mesh("spot"),
        &opts,
        &mut buoyant::util::timings::Timings::start(),
    )
    .unwrap();
    let lo = make_options("generic-grbl-diode", 5.0, true);
    buoyant::make::write_job(out, &d, &lo).unwrap();
}
