//! The `buoyant` command line: parses flags with clap and calls the library.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

use buoyant::mesh::Units;
use buoyant::pose::{Orientation, PoseSpec, Waterline, parse_vec3};
use buoyant::timings::Timings;

/// Make 3D models float the way you ask, then cut them from plywood on a GRBL laser.
#[derive(Parser)]
#[command(name = "buoyant", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// How a model floats in a pose: displacement (cavities included), centre of buoyancy,
    /// waterplane, metacentre, and with --density the mass, centre of gravity and GM.
    Analyze(AnalyzeArgs),
    /// Hollow a model for 3D printing so it floats in the pose: writes OUT/hollowed.stl (outer
    /// surface plus inward-facing void surfaces) and OUT/report.json.
    Print(PrintArgs),
    /// Slice a model into plywood layers and hollow them (the LP) so the stack floats in the pose,
    /// watertight: writes OUT/design.json.
    Design(DesignArgs),
    /// How the design in DIR floats as built: equilibrium, density sensitivity, Monte Carlo and
    /// righting-arm curves; writes DIR/verify.json and DIR/gz.png.
    Verify(VerifyArgs),
}

/// The mesh and its floating pose, shared by the commands that read a model.
#[derive(Args, Clone)]
struct PoseArgs {
    /// Mesh file: .stl (binary or ASCII) or .obj.
    mesh: PathBuf,
    /// Unit of the numbers in the mesh file: mm, cm, m or in.
    #[arg(long, default_value = "mm")]
    units: String,
    /// Uniform scale factor applied after unit conversion.
    #[arg(long, conflicts_with = "height")]
    scale: Option<f64>,
    /// Scale the posed model to this height (mm).
    #[arg(long)]
    height: Option<f64>,
    /// Model-frame direction that must point up, X,Y,Z (e.g. 0,1,0 for a Y-up model).
    #[arg(long, conflicts_with = "rotate", allow_hyphen_values = true)]
    up: Option<String>,
    /// Rotation in degrees about X, then Y, then Z: RX,RY,RZ.
    #[arg(long, allow_hyphen_values = true)]
    rotate: Option<String>,
    /// Waterline above the lowest point: millimetres (35 or 35mm) or a percentage of the posed height (40%).
    #[arg(long)]
    waterline: Option<String>,
    /// Fluid density (g/cm3); fresh water is 1.0, sea water 1.025.
    #[arg(long, default_value_t = 1.0)]
    fluid_density: f64,
}

impl PoseArgs {
    fn units(&self) -> anyhow::Result<Units> {
        Ok(self.units.parse()?)
    }
    fn pose(&self) -> anyhow::Result<PoseSpec> {
        let orientation = match (&self.up, &self.rotate) {
            (Some(u), _) => Orientation::Up(parse_vec3(u, "--up")?),
            (None, Some(r)) => Orientation::RotateDeg(parse_vec3(r, "--rotate")?),
            (None, None) => Orientation::AsIs,
        };
        Ok(PoseSpec {
            orientation,
            scale: self.scale,
            height_mm: self.height,
        })
    }
    fn waterline(&self) -> anyhow::Result<Option<Waterline>> {
        Ok(self.waterline.as_deref().map(str::parse).transpose()?)
    }
}

#[derive(Args)]
struct AnalyzeArgs {
    #[command(flatten)]
    pose: PoseArgs,
    /// Density of the model as a uniform solid (g/cm3): adds mass, centre of gravity, GM and the
    /// equilibrium waterline.
    #[arg(long)]
    density: Option<f64>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Print the wall time of each stage and the peak memory to stderr.
    #[arg(long)]
    timings: bool,
}

#[derive(Args)]
struct PrintArgs {
    #[command(flatten)]
    pose: PoseArgs,
    /// Printing material profile: photopolymer, pla, petg, or one of your own.
    #[arg(long, default_value = "photopolymer")]
    material: String,
    /// Voxel edge (mm).
    #[arg(long, default_value_t = 1.0)]
    voxel: f64,
    /// Minimum wall thickness under the surface (mm).
    #[arg(long, default_value_t = 1.5)]
    wall: f64,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
    /// Print the wall time of each stage and the peak memory to stderr.
    #[arg(long)]
    timings: bool,
}

#[derive(Args)]
struct DesignArgs {
    #[command(flatten)]
    pose: PoseArgs,
    /// Sheet material profile (see profiles/): sets density and thickness.
    #[arg(long, default_value = "plywood-3mm")]
    material: String,
    /// Measured sheet thickness overriding the profile's (mm).
    #[arg(long)]
    thickness: Option<f64>,
    /// Slice direction X,Y,Z in the posed frame (layers are normal to it).
    #[arg(long, default_value = "0,0,1", allow_hyphen_values = true)]
    slice_dir: String,
    /// Minimum side wall thickness T_wall (mm).
    #[arg(long, default_value_t = 6.0)]
    wall: f64,
    /// Minimum overlap between neighbouring layers T_overlap (mm); must not exceed --wall.
    #[arg(long, default_value_t = 4.0)]
    overlap: f64,
    /// Pixel size of the fill variables (mm).
    #[arg(long, default_value_t = 2.0)]
    pixel: f64,
    /// Output folder (design.json is written there).
    #[arg(long)]
    out: PathBuf,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
    /// Print the wall time of each stage and the peak memory to stderr.
    #[arg(long)]
    timings: bool,
    /// Skip the verification verdict.
    #[arg(long)]
    no_verify: bool,
}

#[derive(Args)]
struct VerifyArgs {
    /// A folder holding design.json (from `buoyant design --out DIR`).
    dir: PathBuf,
    /// Monte Carlo samples over per-layer density.
    #[arg(long, default_value_t = 1000)]
    monte_carlo: usize,
    /// Seed of the Monte Carlo draws.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Heel step of the righting-arm curves (deg).
    #[arg(long, default_value_t = 5.0)]
    gz_step: f64,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Analyze(a) => analyze(a),
        Command::Print(a) => print(a),
        Command::Design(a) => design(a),
        Command::Verify(a) => verify(a),
    }
}

fn analyze(a: AnalyzeArgs) -> anyhow::Result<ExitCode> {
    let opts = buoyant::analyze::AnalyzeOptions {
        units: a.pose.units()?,
        pose: a.pose.pose()?,
        waterline: a.pose.waterline()?,
        fluid_density_g_cm3: a.pose.fluid_density,
        density_g_cm3: a.density,
    };
    let mut t = Timings::start();
    let report = buoyant::analyze::analyze(&a.pose.mesh, &opts, &mut t)?;
    if a.json {
        for w in &report.warnings {
            eprintln!("warning: {w}");
        }
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.render());
    }
    if a.timings {
        eprint!("{}", t.render());
    }
    Ok(ExitCode::SUCCESS)
}

fn print(a: PrintArgs) -> anyhow::Result<ExitCode> {
    let opts = buoyant::print3d::PrintOptions {
        model: buoyant::analyze::AnalyzeOptions {
            units: a.pose.units()?,
            pose: a.pose.pose()?,
            waterline: a.pose.waterline()?,
            fluid_density_g_cm3: a.pose.fluid_density,
            density_g_cm3: None,
        },
        material: a.material,
        voxel_mm: a.voxel,
        wall_mm: a.wall,
        out: a.out,
    };
    let mut t = Timings::start();
    let report = buoyant::print3d::print(&a.pose.mesh, &opts, &mut t)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.render());
    }
    if a.timings {
        eprint!("{}", t.render());
    }
    Ok(ExitCode::SUCCESS)
}

fn design(a: DesignArgs) -> anyhow::Result<ExitCode> {
    let opts = buoyant::design::DesignOptions {
        model: buoyant::analyze::AnalyzeOptions {
            units: a.pose.units()?,
            pose: a.pose.pose()?,
            waterline: a.pose.waterline()?,
            fluid_density_g_cm3: a.pose.fluid_density,
            density_g_cm3: None,
        },
        material: a.material,
        thickness_mm: a.thickness,
        slice_dir: parse_vec3(&a.slice_dir, "--slice-dir")?,
        wall_mm: a.wall,
        overlap_mm: a.overlap,
        pixel_mm: a.pixel,
        out: a.out.clone(),
    };
    let mut t = Timings::start();
    let d = buoyant::design::design(&a.pose.mesh, &opts, &mut t)?;
    let summary = d.summary();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", summary.render());
        println!("  {:<28} {}", "wrote", a.out.join("design.json").display());
    }
    if !a.no_verify {
        let v = buoyant::verify::verify(
            &d,
            &buoyant::verify::VerifyOptions {
                monte_carlo: 200,
                ..Default::default()
            },
        )?;
        t.lap("verify");
        eprintln!("{}", v.verdict());
    }
    if a.timings {
        eprint!("{}", t.render());
    }
    Ok(ExitCode::SUCCESS)
}

fn verify(a: VerifyArgs) -> anyhow::Result<ExitCode> {
    let opts = buoyant::verify::VerifyOptions {
        monte_carlo: a.monte_carlo,
        seed: a.seed,
        gz_step_deg: a.gz_step,
    };
    anyhow::ensure!(
        a.gz_step > 0.0 && a.gz_step <= 45.0,
        "--gz-step {} must be between 0 and 45 degrees",
        a.gz_step
    );
    let r = buoyant::verify::verify_dir(&a.dir, &opts)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{}", r.render());
        println!("{}", r.verdict());
    }
    Ok(ExitCode::SUCCESS)
}
