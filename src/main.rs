//! The `buoyant` command line: parses flags with clap and calls the library.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::Context;
use clap::{Args, Parser, Subcommand, ValueEnum};

use buoyant::machine::gcode;
use buoyant::machine::grbl_sim::{SimConfig, SimPort};
use buoyant::machine::port::{self, Port};
use buoyant::machine::stream::{self, OnError, Program, Protocol, SendOptions};
use buoyant::machine::{Machine, MachineCatalog};
use buoyant::profiles::Catalog;

use buoyant::mesh::Units;
use buoyant::mesh::pose::{Orientation, PoseSpec, Waterline, parse_vec3};
use buoyant::util::timings::Timings;

/// Make 3D models float the way you ask, then cut them from plywood on a GRBL laser.
#[derive(Parser)]
#[command(name = "buoyant", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

// One command is parsed once per process: boxing the big variants would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
enum Command {
    /// How a model floats in a pose: displacement (cavities included), centre of buoyancy,
    /// waterplane, metacentre, and with --density the mass, centre of gravity and GM.
    Analyze(AnalyzeArgs),
    /// List the machine profiles (built-in and from --machines / BUOYANT_MACHINES).
    Machines {
        /// Folder of extra machine profiles (*.yaml), searched before the built-ins.
        #[arg(long)]
        machines: Option<PathBuf>,
    },
    /// Write G-code (one file per sheet) from a job saved as JSON.
    Gcode {
        /// The job file (JSON of a buoyant job).
        job: PathBuf,
        /// Machine profile name.
        #[arg(long)]
        machine: String,
        /// Output file; with several sheets, `-sheet-NN` is added before the extension.
        #[arg(long)]
        out: PathBuf,
        /// Folder of extra machine profiles.
        #[arg(long)]
        machines: Option<PathBuf>,
        /// Folder of extra material profiles.
        #[arg(long)]
        profiles: Option<PathBuf>,
    },
    /// Stream a G-code file to a GRBL laser (or the simulator with `--port sim`).
    Send {
        /// The G-code file.
        file: PathBuf,
        #[command(flatten)]
        link: LinkArgs,
        /// Run the whole file in GRBL check mode ($C) first; cut only if it has no errors.
        #[arg(long)]
        check: bool,
        /// Resume from this file line (1-based), restoring the modal state first.
        #[arg(long)]
        from_line: Option<usize>,
        /// What to do when GRBL answers error:N.
        #[arg(long, value_enum, default_value = "stop")]
        on_error: OnErrorArg,
        /// Wait for each answer before sending the next line (slow; for comparison).
        #[arg(long)]
        send_response: bool,
    },
    /// Trace the bounding box of a job or G-code file with the laser off (or at low --power).
    Frame {
        /// A job (.json) or a G-code file.
        input: PathBuf,
        #[command(flatten)]
        link: LinkArgs,
        /// Sheet of a job to frame (1-based).
        #[arg(long, default_value_t = 1)]
        sheet: usize,
        /// Trace with M4 at this power (% of $30, at most 10) instead of with the laser off.
        #[arg(long, allow_negative_numbers = true)]
        power: Option<f64>,
    },
    /// List serial ports.
    Ports,
    /// Hollow a model for 3D printing so it floats in the pose: writes OUT/hollowed.stl (outer
    /// surface plus inward-facing void surfaces) and OUT/report.json.
    Print(PrintArgs),
    /// Slice a model into plywood layers and hollow them (the LP) so the stack floats in the pose,
    /// watertight: writes OUT/design.json.
    Design(DesignArgs),
    /// How the design in DIR floats as built: equilibrium, density sensitivity, Monte Carlo and
    /// righting-arm curves; writes DIR/verify.json and DIR/gz.png.
    Verify(VerifyArgs),
    /// Design, then lay out and write everything to cut: parts with struts, alignment strip and
    /// labels, nested sheets as SVG/DXF/PNG, G-code per sheet and a job summary, into OUT.
    Make(MakeArgs),
    /// Redo the layout and outputs of an existing design (DIR/design.json).
    Layout(LayoutDirArgs),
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
    #[arg(long, allow_negative_numbers = true, conflicts_with = "height")]
    scale: Option<f64>,
    /// Scale the posed model to this height (mm).
    #[arg(long, allow_negative_numbers = true)]
    height: Option<f64>,
    /// Model-frame direction that must point up, X,Y,Z (e.g. 0,1,0 for a Y-up model).
    #[arg(long, conflicts_with = "rotate", allow_hyphen_values = true)]
    up: Option<String>,
    /// Rotation in degrees about X, then Y, then Z: RX,RY,RZ.
    #[arg(long, allow_hyphen_values = true)]
    rotate: Option<String>,
    /// Waterline above the lowest point: millimetres (35 or 35mm) or a percentage of the posed height (40%).
    #[arg(long, allow_hyphen_values = true)]
    waterline: Option<String>,
    /// Fluid density (g/cm3); fresh water is 1.0, sea water 1.025.
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 1.0,
        conflicts_with = "fluid"
    )]
    fluid_density: f64,
    /// Fluid profile by name (water, seawater, or one of your own) instead of --fluid-density.
    #[arg(long)]
    fluid: Option<String>,
    /// Merge vertices closer than this fraction of the bounding-box diagonal (0: identical
    /// positions only).
    #[arg(long, allow_negative_numbers = true, default_value_t = buoyant::mesh::DEFAULT_WELD_TOLERANCE)]
    weld_tolerance: f64,
    /// Refuse a mesh whose shells intersect each other, instead of unioning them.
    #[arg(long)]
    no_union: bool,
    /// Largest mesh file read: bytes, or with a K, M or G suffix (powers of 1024), e.g. 4G.
    #[arg(long, default_value = "2G", value_parser = buoyant::mesh::parse_file_size)]
    max_file_size: u64,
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
    /// Units, pose, waterline and fluid of the model, with an optional solid density (g/cm3).
    fn model(
        &self,
        density_g_cm3: Option<f64>,
    ) -> anyhow::Result<buoyant::physics::analyze::AnalyzeOptions> {
        Ok(buoyant::physics::analyze::AnalyzeOptions {
            load: buoyant::mesh::LoadOptions {
                units: self.units()?,
                weld_tolerance: self.weld_tolerance,
                union: !self.no_union,
                max_file_bytes: self.max_file_size,
            },
            pose: self.pose()?,
            waterline: self.waterline()?,
            fluid_density_g_cm3: self.fluid_density()?,
            density_g_cm3,
        })
    }
    /// The fluid density (g/cm3), from --fluid when given.
    fn fluid_density(&self) -> anyhow::Result<f64> {
        match &self.fluid {
            Some(name) => Ok(buoyant::profiles::Catalog::new(None)
                .fluid(name)?
                .density_g_cm3),
            None => Ok(self.fluid_density),
        }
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
    #[arg(long, allow_negative_numbers = true)]
    density: Option<f64>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Print the wall time of each stage and the peak memory to stderr.
    #[arg(long)]
    timings: bool,
}

/// Flags shared by the commands that talk to a machine.
#[derive(Args)]
struct LinkArgs {
    /// Serial device (e.g. /dev/ttyUSB0) or `sim` for the simulated GRBL.
    #[arg(long)]
    port: String,
    /// Baud rate (default: the machine profile's).
    #[arg(long)]
    baud: Option<u32>,
    /// Machine profile name.
    #[arg(long, default_value = "generic-grbl-diode")]
    machine: String,
    /// Folder of extra machine profiles.
    #[arg(long)]
    machines: Option<PathBuf>,
    /// Cut even if GRBL's $32 / $30 do not match the machine profile.
    #[arg(long)]
    force: bool,
    /// Seconds an answer may be missing while GRBL is idle before giving up.
    #[arg(long, allow_negative_numbers = true, default_value_t = 10.0)]
    ack_timeout_s: f64,
    /// Simulator options KEY=VALUE (speedup=F, motion-speedup=F, set=N:V, drop-after=BYTES,
    /// delay-ok=LINE:S, lose-ok=LINE, garble=LINE, error=LINE:CODE, alarm=LINE:CODE).
    #[arg(long = "sim")]
    sim: Vec<String>,
}

#[derive(Clone, Copy, ValueEnum)]
enum OnErrorArg {
    Stop,
    Continue,
}

#[derive(Args)]
struct PrintArgs {
    #[command(flatten)]
    pose: PoseArgs,
    /// Printing material profile: photopolymer, pla, petg, or one of your own.
    #[arg(long, default_value = "photopolymer")]
    material: String,
    /// Voxel edge (mm).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1.0)]
    voxel: f64,
    /// Minimum wall thickness under the surface (mm).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1.5)]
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
    #[arg(long, allow_negative_numbers = true)]
    thickness: Option<f64>,
    /// Slice direction X,Y,Z in the posed frame (layers are normal to it).
    #[arg(long, default_value = "0,0,1", allow_hyphen_values = true)]
    slice_dir: String,
    /// Minimum side wall thickness T_wall (mm).
    #[arg(long, allow_negative_numbers = true, default_value_t = 6.0)]
    wall: f64,
    /// Minimum overlap between neighbouring layers T_overlap (mm); must not exceed --wall.
    #[arg(long, allow_negative_numbers = true, default_value_t = 4.0)]
    overlap: f64,
    /// Pixel size of the fill variables (mm).
    #[arg(long, allow_negative_numbers = true, default_value_t = 2.0)]
    pixel: f64,
    /// Dense loading: none (hollowing only), bolts, cast, or auto (the first feasible of those).
    #[arg(long, value_enum, default_value = "none")]
    load: buoyant::design::load::LoadKind,
    /// Bolt profile for --load bolts (see profiles/: M8x40, M10x50).
    #[arg(long, default_value = "M8x40")]
    bolt: String,
    /// Casting material profile for --load cast (see profiles/: cement, lead-shot).
    #[arg(long, default_value = "cement")]
    cast: String,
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

#[derive(Args, Clone)]
struct LayoutArgs {
    /// Machine profile (see `buoyant machines`): bed size, kerf, laser class.
    #[arg(long, default_value = "generic-grbl-diode")]
    machine: String,
    /// Struts joining the disconnected parts of a layer: mst (minimum spanning tree) or delaunay.
    #[arg(long, default_value = "mst")]
    struts: String,
    /// Width of the struts (mm).
    #[arg(long, allow_negative_numbers = true, default_value_t = 4.0)]
    strut_width: f64,
    /// Leave out a strut, as LAYER:A-B (parts lettered A, B, ... within the layer); repeatable.
    #[arg(long)]
    drop_strut: Vec<String>,
    /// Width of the alignment strip (mm).
    #[arg(long, allow_negative_numbers = true, default_value_t = 8.0)]
    strip_width: f64,
    /// Side of the strips' registration edge: auto (pack every side with a short and a long free
    /// end once and keep the fewest sheets; slow on big models) or 0-3 (quarter turns
    /// counter-clockwise from the layers' low-u side; fast).
    #[arg(long, default_value = "auto")]
    strip_side: String,
    /// Length of the strip's free end beyond the registration edge (mm); default: a short clearance.
    #[arg(long, allow_hyphen_values = true)]
    strip_free: Option<f64>,
    /// Height of the engraved labels (mm).
    #[arg(long, allow_negative_numbers = true, default_value_t = 5.0)]
    label_height: f64,
    /// Do not engrave the outline of the next layer as a glue guide.
    #[arg(long)]
    no_glue_guide: bool,
    /// Rotations on the sheet: quarter (0/90/180/270), free:STEP (degrees) or locked (grain lock).
    #[arg(long, default_value = "quarter")]
    rotation: String,
    /// Do not place small parts inside the cut-outs of large ones.
    #[arg(long)]
    no_part_in_part: bool,
    /// sequential, or interleave to spread consecutive layers over the sheets (paper 9.2).
    #[arg(long, default_value = "sequential")]
    order: String,
    /// Seed of the nesting search.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Time budget of the nesting search (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 20.0)]
    time_budget: f64,
}

impl LayoutArgs {
    fn options(&self) -> anyhow::Result<buoyant::make::MakeOptions> {
        anyhow::ensure!(
            self.time_budget >= 0.0 && self.time_budget.is_finite(),
            "--time-budget {} must be a number of seconds >= 0",
            self.time_budget
        );
        let parts = buoyant::layout::parts::PartsOptions {
            struts: self.struts.parse()?,
            strut_width_mm: self.strut_width,
            drop_struts: self
                .drop_strut
                .iter()
                .map(|d| d.parse())
                .collect::<Result<_, _>>()?,
            strip_width_mm: self.strip_width,
            label_height_mm: self.label_height,
            glue_guide: !self.no_glue_guide,
            strip_side: buoyant::layout::parts::parse_strip_side(&self.strip_side)?,
            strip_free_mm: match self.strip_free {
                Some(f) if !(f >= 0.0 && f.is_finite()) => {
                    anyhow::bail!("--strip-free {f} must be a length in mm >= 0")
                }
                f => f,
            },
            ..Default::default()
        };
        Ok(buoyant::make::MakeOptions {
            machine: self.machine.clone(),
            layout: buoyant::layout::LayoutOptions {
                parts,
                rotation: self.rotation.parse()?,
                part_in_part: !self.no_part_in_part,
                order: self.order.parse()?,
                seed: self.seed,
                time_budget: std::time::Duration::from_secs_f64(self.time_budget),
            },
            png_px_per_mm: 2.0,
            progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
        })
    }
}

#[derive(Args)]
struct MakeArgs {
    #[command(flatten)]
    design: DesignArgs,
    #[command(flatten)]
    layout: LayoutArgs,
}

#[derive(Args)]
struct LayoutDirArgs {
    /// A folder holding design.json (from `buoyant design` or `buoyant make`).
    dir: PathBuf,
    #[command(flatten)]
    layout: LayoutArgs,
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
    #[arg(long, allow_negative_numbers = true, default_value_t = 5.0)]
    gz_step: f64,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
}

/// Print each warning on stderr.
fn warn(warnings: &[String]) {
    warnings.iter().for_each(|w| eprintln!("warning: {w}"));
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
        Command::Machines { machines } => list_machines(machines),
        Command::Gcode {
            job,
            machine,
            out,
            machines,
            profiles,
        } => write_gcode(&job, &machine, &out, machines, profiles),
        Command::Send {
            file,
            link,
            check,
            from_line,
            on_error,
            send_response,
        } => {
            let program = Program::read(&file)?;
            let mut opts = send_options(&link);
            opts.check = check;
            opts.from_line = from_line;
            opts.on_error = match on_error {
                OnErrorArg::Stop => OnError::Stop,
                OnErrorArg::Continue => OnError::Continue,
            };
            if send_response {
                opts.protocol = Protocol::SendResponse;
            }
            stream_to(&link, &program, &opts)
                .with_context(|| format!("sending {}", file.display()))?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Frame {
            input,
            link,
            sheet,
            power,
        } => frame(&input, &link, sheet, power),
        Command::Ports => list_ports(),
        Command::Print(a) => print(a),
        Command::Design(a) => design(a),
        Command::Verify(a) => verify(a),
        Command::Make(a) => make(a),
        Command::Layout(a) => layout(a),
    }
}

fn list_machines(machines: Option<PathBuf>) -> anyhow::Result<ExitCode> {
    for m in MachineCatalog::new(machines).all()? {
        println!(
            "{:<20} {:<5} {:>4} x {:<4} mm  S max {:<5} {}  {}",
            m.name,
            m.class.key(),
            m.bed.width_mm,
            m.bed.height_mm,
            m.s_max,
            m.power_mode.word(),
            m.description
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn write_gcode(
    job: &Path,
    machine: &str,
    out: &Path,
    machines: Option<PathBuf>,
    profiles: Option<PathBuf>,
) -> anyhow::Result<ExitCode> {
    let m = MachineCatalog::new(machines).get(machine)?;
    let j = gcode::read_job_json(job)?;
    let written = gcode::write_job_files(&j, &m, &Catalog::new(profiles), out)?;
    for (path, g) in written {
        println!(
            "{}: sheet {}, estimated time {} ({:.0} s)",
            path.display(),
            g.sheet_index,
            gcode::format_duration(g.estimated_time_s),
            g.estimated_time_s
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn frame(
    input: &Path,
    link: &LinkArgs,
    sheet: usize,
    power: Option<f64>,
) -> anyhow::Result<ExitCode> {
    let machine = MachineCatalog::new(link.machines.clone()).get(&link.machine)?;
    let bbox = if input.extension().is_some_and(|e| e == "json") {
        job_bbox(input, &machine, sheet)?
    } else {
        stream::program_bbox_mm(&Program::read(input)?)
            .with_context(|| format!("{} has no moves to frame", input.display()))?
    };
    println!(
        "framing X {:.3}..{:.3} Y {:.3}..{:.3} mm",
        bbox[0], bbox[2], bbox[1], bbox[3]
    );
    let program = stream::frame_program(bbox, &machine, power)?;
    let opts = send_options(link);
    stream_to(link, &program, &opts).context("framing")?;
    Ok(ExitCode::SUCCESS)
}

fn list_ports() -> anyhow::Result<ExitCode> {
    let ports = port::list_ports();
    if ports.is_empty() {
        println!("no serial ports found");
    }
    for p in ports {
        println!("{}  {}  {}", p.path, p.driver, p.usb.unwrap_or_default());
    }
    Ok(ExitCode::SUCCESS)
}

fn analyze(a: AnalyzeArgs) -> anyhow::Result<ExitCode> {
    let opts = a.pose.model(a.density)?;
    let mut t = Timings::start();
    let report = buoyant::physics::analyze::analyze(&a.pose.mesh, &opts, &mut t)?;
    if a.json {
        warn(&report.warnings);
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.render());
    }
    if a.timings {
        eprint!("{}", t.render());
    }
    Ok(ExitCode::SUCCESS)
}

fn send_options(link: &LinkArgs) -> SendOptions {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    // Only the first handler can be installed; one command runs per process.
    let _ = ctrlc::set_handler(move || f.store(true, std::sync::atomic::Ordering::SeqCst));
    SendOptions {
        force: link.force,
        progress: true,
        ack_timeout: Duration::from_secs_f64(link.ack_timeout_s.max(0.1)),
        interrupt: Some(flag),
        ..SendOptions::default()
    }
}

/// The bounding box (mm, machine coordinates) of sheet `sheet` of the job file at `path`.
fn job_bbox(path: &Path, machine: &Machine, sheet: usize) -> anyhow::Result<[f64; 4]> {
    let job = gcode::read_job_json(path)?;
    let s = job
        .sheets
        .iter()
        .find(|s| s.index == sheet)
        .with_context(|| format!("{} has no sheet {sheet}", path.display()))?;
    machine
        .sheet_bbox_mm(s)
        .with_context(|| format!("sheet {sheet} of {} has no paths", path.display()))
}

/// Open the port (real or simulated), stream, print the summary (and the simulator's account).
fn stream_to(link: &LinkArgs, program: &Program, opts: &SendOptions) -> anyhow::Result<()> {
    let machine = MachineCatalog::new(link.machines.clone()).get(&link.machine)?;
    let baud = link.baud.unwrap_or(machine.baud);
    if link.port == "sim" {
        let mut cfg = SimConfig::for_machine(&machine);
        cfg.baud = baud;
        for o in &link.sim {
            cfg.apply(o)?;
        }
        let mut port = SimPort::new(cfg);
        let result = stream::send(&mut port, program, &machine, opts);
        let stats = port.finish(24.0 * 3600.0);
        eprintln!(
            "sim: laser {}, rx overflows {}, program lines {}, ok {}, errors {}, alarms {}, resets {}",
            if stats.laser_on { "ON" } else { "off" },
            stats.rx_overflow_bytes,
            stats.program_lines,
            stats.oks,
            stats.errors,
            stats.alarms,
            stats.resets
        );
        print_report(result?);
    } else {
        let mut port = port::open_serial(&link.port, baud)?;
        let result = stream::send(&mut port as &mut dyn Port, program, &machine, opts);
        print_report(result?);
    }
    Ok(())
}

fn print_report(r: stream::SendReport) {
    warn(&r.warnings);
    println!(
        "done: {} lines, {} bytes in {:.1} s streaming, {:.1} s total ({}, rx buffer {} bytes)",
        r.lines_acked, r.bytes_sent, r.stream_s, r.elapsed_s, r.firmware, r.rx_buffer_bytes
    );
}

fn print(a: PrintArgs) -> anyhow::Result<ExitCode> {
    let opts = buoyant::print::PrintOptions {
        model: a.pose.model(None)?,
        material: a.material,
        voxel_mm: a.voxel,
        wall_mm: a.wall,
        out: a.out,
    };
    let mut t = Timings::start();
    let report = buoyant::print::print(&a.pose.mesh, &opts, &mut t)?;
    warn(&report.mesh_warnings);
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
        model: a.pose.model(None)?,
        material: a.material,
        thickness_mm: a.thickness,
        slice_dir: parse_vec3(&a.slice_dir, "--slice-dir")?,
        wall_mm: a.wall,
        overlap_mm: a.overlap,
        pixel_mm: a.pixel,
        load: a.load,
        bolt: a.bolt,
        cast: a.cast,
        out: a.out.clone(),
    };
    let mut t = Timings::start();
    let d = buoyant::design::design(&a.pose.mesh, &opts, &mut t)?;
    warn(&d.mesh_warnings);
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

fn make(a: MakeArgs) -> anyhow::Result<ExitCode> {
    // Check the layout flags before spending time on the design.
    let opts = a.layout.options()?;
    buoyant::machine::MachineCatalog::new(None).get(&opts.machine)?;
    let dir = a.design.out.clone();
    let check = !a.design.no_verify;
    // The verdict comes after the layout, so its Monte Carlo draws one density per sheet.
    design(DesignArgs {
        no_verify: true,
        ..a.design
    })?;
    let d = buoyant::verify::read_design(&dir)?;
    let s = buoyant::make::write_job(&dir, &d, &opts)?;
    print!("{}", s.render());
    println!(
        "  {:<28} {} files in {}",
        "wrote",
        s.files.len() + 2,
        dir.display()
    );
    if check {
        let v = buoyant::verify::verify_dir(
            &dir,
            &buoyant::verify::VerifyOptions {
                monte_carlo: 200,
                ..Default::default()
            },
        )?;
        eprintln!("{}", v.verdict());
    }
    Ok(ExitCode::SUCCESS)
}

fn layout(a: LayoutDirArgs) -> anyhow::Result<ExitCode> {
    let opts = a.layout.options()?;
    let d = buoyant::verify::read_design(&a.dir)?;
    let s = buoyant::make::write_job(&a.dir, &d, &opts)?;
    print!("{}", s.render());
    println!(
        "  {:<28} {} files in {}",
        "wrote",
        s.files.len() + 1,
        a.dir.display()
    );
    Ok(ExitCode::SUCCESS)
}
