//! The command line's flags (clap definitions) and their checks; `main.rs` runs the commands.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Parser, Subcommand, ValueEnum};

mod explore;
mod values;
pub(crate) use explore::ExploreArgs;
pub(crate) use values::missing_value;
use values::{file_size, real, text, whole};

use buoyant::mesh::Units;
use buoyant::mesh::pose::{Orientation, PoseSpec, Waterline, parse_vec3};

/// `s` seconds given to `flag` as a duration; refused when negative or too long for a `Duration`
/// (where `Duration::from_secs_f64` would panic).
pub(crate) fn seconds(flag: &str, s: f64) -> anyhow::Result<std::time::Duration> {
    std::time::Duration::try_from_secs_f64(s)
        .ok()
        .with_context(|| {
            format!(
                "{flag} {s:?} must be a number of seconds from 0 to {:e}",
                std::time::Duration::MAX.as_secs_f64()
            )
        })
}

/// Make 3D models float the way you ask, then cut them from plywood on a GRBL laser.
#[derive(Parser)]
#[command(name = "buoyant", version, about)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

// One command is parsed once per process: boxing the big variants would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
pub(crate) enum Command {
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
        #[command(flatten)]
        arcs: ArcsArgs,
        /// Path tolerance (mm) of the job: the writer's merges and arcs keep the cut within half
        /// of it of the job's paths (the layout used the other half); 0 writes them as they are.
        #[arg(
            long,
            allow_hyphen_values = true,
            value_parser = real(),
            default_value_t = buoyant::layout::parts::DEFAULT_TOLERANCE_MM,
        )]
        tolerance: f64,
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
        #[arg(long, allow_hyphen_values = true, value_parser = whole(1..=usize::MAX))]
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
        #[arg(
            long,
            default_value_t = 1,
            allow_hyphen_values = true,
            value_parser = whole(1..=usize::MAX),
        )]
        sheet: usize,
        /// Trace with M4 at this power (% of $30, at most 10) instead of with the laser off.
        #[arg(long, allow_hyphen_values = true, value_parser = real())]
        power: Option<f64>,
    },
    /// List serial ports.
    Ports,
    /// Hollow a model for 3D printing so it floats in the pose: writes OUT/hollowed.stl (outer
    /// surface plus inward-facing void surfaces) and OUT/report.json.
    Print(PrintArgs),
    /// Where a model can float: sweep the waterline for a pose (mass range, which loading works,
    /// best GM, why not) or rank up-directions with --orientations; writes OUT/explore.png.
    Explore(ExploreArgs),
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
    /// A local web page to choose the pose and waterline by looking (3D view, live hydrostatics
    /// and feasibility), then design, make and send from it; serves http://127.0.0.1:PORT/.
    Ui(UiArgs),
}

/// The mesh and its floating pose, shared by the commands that read a model.
#[derive(Args, Clone)]
pub(crate) struct PoseArgs {
    /// Mesh file: .stl (binary or ASCII), .3mf, .obj or .ply (ASCII or binary).
    pub(crate) mesh: PathBuf,
    /// Unit of the numbers in the mesh file: mm, cm, m or in.
    #[arg(long, default_value = "mm")]
    pub(crate) units: String,
    /// Uniform scale factor applied after unit conversion.
    #[arg(long, allow_hyphen_values = true, value_parser = real(), conflicts_with = "height")]
    pub(crate) scale: Option<f64>,
    /// Scale the posed model to this height (mm).
    #[arg(long, allow_hyphen_values = true, value_parser = real())]
    pub(crate) height: Option<f64>,
    /// Model-frame direction that must point up, X,Y,Z (e.g. 0,1,0 for a Y-up model).
    #[arg(long, conflicts_with = "rotate", allow_hyphen_values = true, value_parser = text())]
    pub(crate) up: Option<String>,
    /// Rotation in degrees about X, then Y, then Z: RX,RY,RZ.
    #[arg(long, allow_hyphen_values = true, value_parser = text())]
    pub(crate) rotate: Option<String>,
    /// Waterline above the lowest point: millimetres (35 or 35mm) or a percentage of the posed height (40%).
    #[arg(long, allow_hyphen_values = true, value_parser = text())]
    pub(crate) waterline: Option<String>,
    /// Fluid density (g/cm3); fresh water is 1.0, sea water 1.025.
    #[arg(
        long,
        allow_hyphen_values = true, value_parser = real(),
        default_value_t = 1.0,
        conflicts_with = "fluid"
    )]
    pub(crate) fluid_density: f64,
    /// Fluid profile by name (water, seawater, or one of your own) instead of --fluid-density.
    #[arg(long)]
    pub(crate) fluid: Option<String>,
    /// Merge vertices closer than this fraction of the bounding-box diagonal (0: identical
    /// positions only).
    #[arg(
        long,
        allow_hyphen_values = true,
        value_parser = real(),
        default_value_t = buoyant::mesh::DEFAULT_WELD_TOLERANCE,
    )]
    pub(crate) weld_tolerance: f64,
    /// Refuse a mesh whose shells intersect each other, instead of unioning them.
    #[arg(long)]
    pub(crate) no_union: bool,
    /// Largest mesh file read: bytes, or with a K, M or G suffix (powers of 1024), e.g. 4G.
    #[arg(long, default_value = "2G", allow_hyphen_values = true, value_parser = file_size())]
    pub(crate) max_file_size: u64,
}

impl PoseArgs {
    pub(crate) fn units(&self) -> anyhow::Result<Units> {
        Ok(self.units.parse()?)
    }
    pub(crate) fn pose(&self) -> anyhow::Result<PoseSpec> {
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
    pub(crate) fn model(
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
    pub(crate) fn fluid_density(&self) -> anyhow::Result<f64> {
        match &self.fluid {
            Some(name) => Ok(buoyant::profiles::Catalog::new(None)
                .fluid(name)?
                .density_g_cm3),
            None => Ok(self.fluid_density),
        }
    }
    pub(crate) fn waterline(&self) -> anyhow::Result<Option<Waterline>> {
        Ok(self.waterline.as_deref().map(str::parse).transpose()?)
    }
}

#[derive(Args)]
pub(crate) struct AnalyzeArgs {
    #[command(flatten)]
    pub(crate) pose: PoseArgs,
    /// Density of the model as a uniform solid (g/cm3): adds mass, centre of gravity, GM and the
    /// equilibrium waterline.
    #[arg(long, allow_hyphen_values = true, value_parser = real())]
    pub(crate) density: Option<f64>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub(crate) json: bool,
    /// Print the wall time of each stage and the peak memory to stderr.
    #[arg(long)]
    pub(crate) timings: bool,
}

/// Flags shared by the commands that talk to a machine.
#[derive(Args)]
pub(crate) struct LinkArgs {
    /// Serial device (e.g. /dev/ttyUSB0) or `sim` for the simulated GRBL.
    #[arg(long)]
    pub(crate) port: String,
    /// Baud rate (default: the machine profile's).
    #[arg(long, allow_hyphen_values = true, value_parser = whole(1..=u32::MAX))]
    pub(crate) baud: Option<u32>,
    /// Machine profile name.
    #[arg(long, default_value = "generic-grbl-diode")]
    pub(crate) machine: String,
    /// Folder of extra machine profiles.
    #[arg(long)]
    pub(crate) machines: Option<PathBuf>,
    /// Cut even if GRBL's $32 / $30 do not match the machine profile, or the G-code's header
    /// names another machine.
    #[arg(long)]
    pub(crate) force: bool,
    /// Seconds an answer may be missing while GRBL is idle before giving up.
    #[arg(long, allow_hyphen_values = true, value_parser = real(), default_value_t = 10.0)]
    pub(crate) ack_timeout_s: f64,
    /// Simulator options KEY=VALUE (speedup=F, motion-speedup=F, set=N:V, drop-after=BYTES,
    /// delay-ok=LINE:S, lose-ok=LINE, stall=LINE, garble=LINE, error=LINE:CODE, alarm=LINE:CODE,
    /// laser-log=PATH).
    #[arg(long = "sim")]
    pub(crate) sim: Vec<String>,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum OnErrorArg {
    Stop,
    Continue,
}

#[derive(Args)]
pub(crate) struct PrintArgs {
    #[command(flatten)]
    pub(crate) pose: PoseArgs,
    /// Printing material profile: photopolymer, pla, petg, or one of your own.
    #[arg(long, default_value = "photopolymer")]
    pub(crate) material: String,
    /// Voxel edge (mm).
    #[arg(long, allow_hyphen_values = true, value_parser = real(), default_value_t = 1.0)]
    pub(crate) voxel: f64,
    /// Minimum wall thickness under the surface (mm).
    #[arg(long, allow_hyphen_values = true, value_parser = real(), default_value_t = 1.5)]
    pub(crate) wall: f64,
    /// Output folder.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub(crate) json: bool,
    /// Print the wall time of each stage and the peak memory to stderr.
    #[arg(long)]
    pub(crate) timings: bool,
}

/// The layer stack and loading profiles, shared by `design`, `make` and `explore`.
#[derive(Args, Clone)]
pub(crate) struct StackArgs {
    /// Sheet material profile (see profiles/): sets density and thickness.
    #[arg(long, default_value = "plywood-3mm")]
    pub(crate) material: String,
    /// Measured sheet thickness overriding the profile's (mm).
    #[arg(long, allow_hyphen_values = true, value_parser = real())]
    pub(crate) thickness: Option<f64>,
    /// Slice direction X,Y,Z in the posed frame (layers are normal to it).
    #[arg(long, default_value = "0,0,1", allow_hyphen_values = true, value_parser = text())]
    pub(crate) slice_dir: String,
    /// Minimum side wall thickness T_wall (mm).
    #[arg(long, allow_hyphen_values = true, value_parser = real(), default_value_t = 6.0)]
    pub(crate) wall: f64,
    /// Minimum overlap between neighbouring layers T_overlap (mm); must not exceed --wall.
    #[arg(long, allow_hyphen_values = true, value_parser = real(), default_value_t = 4.0)]
    pub(crate) overlap: f64,
    /// Bolt profile for embedded bolts (see profiles/: M8x40, M10x50).
    #[arg(long, default_value = "M8x40")]
    pub(crate) bolt: String,
    /// Casting material profile for a cast pocket (see profiles/: cement, lead-shot).
    #[arg(long, default_value = "cement")]
    pub(crate) cast: String,
}

impl StackArgs {
    /// The design request these flags make, with the model, pixel size (mm), loading and folder.
    pub(crate) fn design_options(
        &self,
        model: buoyant::physics::analyze::AnalyzeOptions,
        pixel_mm: f64,
        load: buoyant::design::load::LoadKind,
        out: &std::path::Path,
    ) -> anyhow::Result<buoyant::design::DesignOptions> {
        Ok(buoyant::design::DesignOptions {
            model,
            material: self.material.clone(),
            thickness_mm: self.thickness,
            slice_dir: parse_vec3(&self.slice_dir, "--slice-dir")?,
            wall_mm: self.wall,
            overlap_mm: self.overlap,
            pixel_mm,
            load,
            bolt: self.bolt.clone(),
            cast: self.cast.clone(),
            out: out.to_path_buf(),
        })
    }
}

#[derive(Args)]
pub(crate) struct DesignArgs {
    #[command(flatten)]
    pub(crate) pose: PoseArgs,
    #[command(flatten)]
    pub(crate) stack: StackArgs,
    /// Pixel size of the fill variables (mm).
    #[arg(long, allow_hyphen_values = true, value_parser = real(), default_value_t = buoyant::design::prepare::DESIGN_PIXEL_MM)]
    pub(crate) pixel: f64,
    /// Dense loading: none (hollowing only), bolts, cast, or auto (the first feasible of those).
    #[arg(long, value_enum, default_value = "none")]
    pub(crate) load: buoyant::design::load::LoadKind,
    /// Output folder (design.json is written there).
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub(crate) json: bool,
    /// Print the wall time of each stage and the peak memory to stderr.
    #[arg(long)]
    pub(crate) timings: bool,
    /// Skip the verification verdict.
    #[arg(long)]
    pub(crate) no_verify: bool,
}

#[derive(Args, Clone)]
pub(crate) struct LayoutArgs {
    /// Machine profile (see `buoyant machines`): bed size, kerf, laser class.
    #[arg(long, default_value = "generic-grbl-diode")]
    pub(crate) machine: String,
    /// Struts joining the disconnected parts of a layer: guided (the minimum spanning tree without
    /// its branches to parts that sit on the glue guide of the layer they are glued to: those are
    /// cut as pieces of their own, and the layers below a pivot are cut face down; needs glue
    /// guides), mst (the whole minimum spanning tree: every layer one piece) or delaunay (every
    /// triangulation edge).
    #[arg(long, default_value = "guided")]
    pub(crate) struts: String,
    /// Width of the struts (mm).
    #[arg(long, allow_hyphen_values = true, value_parser = real(), default_value_t = 4.0)]
    pub(crate) strut_width: f64,
    /// Leave out a strut, as LAYER:A-B (parts lettered A, B, ... within the layer); repeatable.
    #[arg(long, allow_hyphen_values = true, value_parser = text())]
    pub(crate) drop_strut: Vec<String>,
    /// Width of the alignment strip (mm).
    #[arg(long, allow_hyphen_values = true, value_parser = real(), default_value_t = 8.0)]
    pub(crate) strip_width: f64,
    /// Side of the strips' registration edge: auto (pack every side with a short and a long free
    /// end once and keep the fewest sheets; slow on big models) or 0-3 (quarter turns
    /// counter-clockwise from the layers' low-u side; fast).
    #[arg(long, default_value = "auto", allow_hyphen_values = true, value_parser = text())]
    pub(crate) strip_side: String,
    /// Length of the strip's free end beyond the registration edge (mm); default: a short clearance.
    #[arg(long, allow_hyphen_values = true, value_parser = real())]
    pub(crate) strip_free: Option<f64>,
    /// Height of the engraved labels (mm).
    #[arg(long, allow_hyphen_values = true, value_parser = real(), default_value_t = 5.0)]
    pub(crate) label_height: f64,
    /// Do not engrave the outline of the next layer as a glue guide (then no part is cut loose).
    #[arg(long)]
    pub(crate) no_glue_guide: bool,
    /// Rotations on the sheet: quarter (0/90/180/270), free:STEP (degrees) or locked (grain lock).
    #[arg(long, default_value = "quarter")]
    pub(crate) rotation: String,
    /// Do not place small parts inside the cut-outs of large ones.
    #[arg(long)]
    pub(crate) no_part_in_part: bool,
    /// sequential, or interleave to spread consecutive layers over the sheets (paper 9.2).
    #[arg(long, default_value = "sequential")]
    pub(crate) order: String,
    /// Seed of the nesting search.
    #[arg(
        long,
        default_value_t = 1,
        allow_hyphen_values = true,
        value_parser = whole(0..=u64::MAX),
    )]
    pub(crate) seed: u64,
    /// Time budget of the nesting search (s).
    #[arg(long, allow_hyphen_values = true, value_parser = real(), default_value_t = 20.0)]
    pub(crate) time_budget: f64,
    /// Path tolerance (mm): cut, score and engrave paths are simplified to within it of the exact
    /// ones, with no move shorter than it where that allows; 0 keeps them as computed. At most a
    /// quarter of the machine's kerf (0.05 mm on a machine that compensates the kerf).
    #[arg(
        long,
        allow_hyphen_values = true,
        value_parser = real(),
        default_value_t = buoyant::layout::parts::DEFAULT_TOLERANCE_MM,
    )]
    pub(crate) tolerance: f64,
    /// Gap between neighbouring cut paths on the sheet, and between a part and the cut-out it sits
    /// in (mm); at least the machine's kerf + 0.5 mm. The sheet-edge margin is the material's.
    #[arg(
        long,
        allow_hyphen_values = true,
        value_parser = real(),
        default_value_t = buoyant::layout::parts::DEFAULT_SPACING_MM,
    )]
    pub(crate) spacing: f64,
    #[command(flatten)]
    pub(crate) arcs: ArcsArgs,
}

/// Whether the G-code writer fits `G2`/`G3` arcs (off by default until measured on machines).
#[derive(Args, Clone, Copy)]
pub(crate) struct ArcsArgs {
    /// Write runs of points on a circle (within the writer tolerance) as G2/G3 arcs.
    #[arg(long, overrides_with = "no_arcs")]
    pub(crate) arcs: bool,
    /// Write every path as straight G1 moves (the default).
    #[arg(long, overrides_with = "arcs")]
    pub(crate) no_arcs: bool,
}

impl ArcsArgs {
    /// The writer's options: default tolerance and budget, arcs as asked.
    pub(crate) fn gcode_options(self) -> buoyant::machine::gcode::GcodeOptions {
        buoyant::machine::gcode::GcodeOptions {
            arcs: self.arcs && !self.no_arcs,
            ..Default::default()
        }
    }
}

impl LayoutArgs {
    pub(crate) fn options(&self) -> anyhow::Result<buoyant::make::MakeOptions> {
        let time_budget = seconds("--time-budget", self.time_budget)?;
        buoyant::layout::parts::check_tolerance_value(self.tolerance)?;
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
            tolerance_mm: self.tolerance,
            spacing_mm: self.spacing,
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
                time_budget,
            },
            png_px_per_mm: 2.0,
            // The writer's merges and arcs use the same tolerance as the paths.
            gcode: buoyant::machine::gcode::GcodeOptions {
                tolerance_mm: self.tolerance,
                ..self.arcs.gcode_options()
            },
            progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
        })
    }
}

#[derive(Args)]
pub(crate) struct MakeArgs {
    #[command(flatten)]
    pub(crate) design: DesignArgs,
    #[command(flatten)]
    pub(crate) layout: LayoutArgs,
    /// No progress bar (it is drawn only when stderr is a terminal anyway).
    #[arg(long)]
    pub(crate) quiet: bool,
}

#[derive(Args)]
pub(crate) struct LayoutDirArgs {
    /// A folder holding design.json (from `buoyant design` or `buoyant make`).
    pub(crate) dir: PathBuf,
    #[command(flatten)]
    pub(crate) layout: LayoutArgs,
    /// No progress bar (it is drawn only when stderr is a terminal anyway).
    #[arg(long)]
    pub(crate) quiet: bool,
}

#[derive(Args)]
pub(crate) struct VerifyArgs {
    /// A folder holding design.json (from `buoyant design --out DIR`).
    pub(crate) dir: PathBuf,
    /// Monte Carlo samples over per-layer density.
    #[arg(
        long,
        default_value_t = 1000,
        allow_hyphen_values = true,
        value_parser = whole(0..=usize::MAX),
    )]
    pub(crate) monte_carlo: usize,
    /// Seed of the Monte Carlo draws.
    #[arg(
        long,
        default_value_t = 1,
        allow_hyphen_values = true,
        value_parser = whole(0..=u64::MAX),
    )]
    pub(crate) seed: u64,
    /// Heel step of the righting-arm curves (deg).
    #[arg(long, allow_hyphen_values = true, value_parser = real(), default_value_t = 5.0)]
    pub(crate) gz_step: f64,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub(crate) json: bool,
}

#[derive(Args)]
pub(crate) struct UiArgs {
    /// Mesh file to start with (.stl, .3mf, .obj or .ply); the page can upload another.
    pub(crate) mesh: Option<PathBuf>,
    /// Output folder: uploads, design.json, sheets and G-code are written there.
    #[arg(long, default_value = "buoyant-ui")]
    pub(crate) out: PathBuf,
    /// Port to listen on; 0 picks a free one (the URL is printed first).
    #[arg(
        long,
        default_value_t = 8765,
        allow_hyphen_values = true,
        value_parser = whole(0..=u16::MAX),
    )]
    pub(crate) port: u16,
    /// Address to listen on. Anything but loopback lets other machines use the page (and write
    /// files into --out): only on a network you trust.
    #[arg(long, default_value = "127.0.0.1")]
    pub(crate) listen: std::net::IpAddr,
    /// Largest mesh upload (MB, powers of 1024).
    #[arg(
        long = "max-upload",
        default_value_t = 64,
        allow_hyphen_values = true,
        value_parser = whole(1..=4096u64),
    )]
    pub(crate) max_upload_mb: u64,
    /// Unit of the numbers in the mesh files: mm, cm, m or in.
    #[arg(long, default_value = "mm")]
    pub(crate) units: String,
}
