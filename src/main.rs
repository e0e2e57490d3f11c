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
