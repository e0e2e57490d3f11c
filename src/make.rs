//! `buoyant make` / `buoyant layout`: from a design to every file a laser owner cuts from.
//!
//! On top of the pipeline: resolves the machine and material profiles, runs [`crate::layout`]
//! (design.json -> parts -> sheets -> [`crate::layout::job::Job`]), then writes `job.json`, SVG / DXF / PNG per sheet
//! ([`crate::output`]), the overview PNG, G-code per sheet ([`crate::machine::gcode`]) and
//! `summary.json`, all atomically into the design folder.

use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressFinish, ProgressStyle};
use serde::Serialize;

use crate::design::DesignFile;
use crate::layout::{self, LayoutOptions};
use crate::machine::{Machine, MachineCatalog};
use crate::output::png::{OverviewLayer, write_overview_png};
use crate::profiles::Catalog;
use crate::util::fsutil::write_atomic;
use crate::{Error, Result};

/// What `make` / `layout` is asked for: the machine, the layout choices and the previews.
#[derive(Debug, Clone)]
pub struct MakeOptions {
    /// Machine profile name.
    pub machine: String,
    /// Struts, strip, labels, rotations, part-in-part, order, seed, time budget; the kerf is the
    /// machine's (0 when it compensates).
    pub layout: LayoutOptions,
    /// Resolution of the PNG previews (pixels per mm).
    pub png_px_per_mm: f64,
    /// The G-code writer's tolerance, arcs and byte budget.
    pub gcode: crate::machine::gcode::GcodeOptions,
    /// Show a progress bar on a terminal.
    pub progress: bool,
}

/// What `make` / `layout` produced.
#[derive(Debug, Clone, Serialize)]
pub struct JobSummary {
    /// Model name.
    pub name: String,
    /// Machine profile.
    pub machine: String,
    /// Material profile.
    pub material: String,
    /// Sheets used.
    pub sheets: usize,
    /// Lower bound ceil(total part area / usable sheet area).
    pub sheets_lower_bound: usize,
    /// Utilisation of every sheet (0..1).
    pub utilisation: Vec<f64>,
    /// Parts placed inside other parts' cut-outs.
    pub parts_in_holes: usize,
    /// Pieces cut.
    pub parts: usize,
    /// Layers cut face down: engraved on their bottom face (mirrored on the sheet), glued with the
    /// stack turned over; the stack is glued out from the layer above the last of them.
    pub face_down_layers: Vec<usize>,
    /// Kerf applied to the cut paths (mm).
    pub kerf_mm: f64,
    /// Gap between neighbouring cut paths (mm).
    pub spacing_mm: f64,
    /// Path tolerance (mm): every path is within it of the exact one (0: not simplified).
    pub tolerance_mm: f64,
    /// Laser path length, all passes (mm).
    pub cut_length_mm: f64,
    /// Estimated cutting time of all sheets (s).
    pub estimated_time_s: f64,
    /// Nesting wall time (s).
    pub nesting_s: f64,
    /// Files written.
    pub files: Vec<String>,
}

/// The kerf (mm) the cut paths get on `machine`: 0 when it compensates the kerf itself.
pub fn applied_kerf_mm(machine: &Machine) -> f64 {
    if machine.compensates_kerf {
        0.0
    } else {
        machine.kerf_mm
    }
}

/// Checks the path tolerance and the spacing of `opts` against the kerf of `machine`, and the
/// strut, strip and label sizes (before any slow stage).
pub fn check_tolerance(opts: &MakeOptions, machine: &Machine) -> Result<()> {
    let kerf = applied_kerf_mm(machine);
    let name = Some(machine.name.as_str());
    layout::parts::check_tolerance(opts.layout.parts.tolerance_mm, kerf, name)?;
    layout::parts::check_spacing(opts.layout.parts.spacing_mm, kerf, name)?;
    // The layout checks these again, but only after the design has run.
    layout::parts::PartsOptions {
        kerf_mm: kerf,
        ..opts.layout.parts.clone()
    }
    .validate()
}

/// The stages of `buoyant make` on its progress bar, in order (`layout` shows the middle four).
pub const MAKE_STAGES: [&str; 6] = ["design", "strips", "nesting", "writing", "G-code", "verify"];

/// The progress bar of `make` / `layout`: one tick per stage of [`MAKE_STAGES`] and the sheets
/// nested so far. It is the hook between the pipeline and the terminal: the library reports
/// through it, the binary decides whether it is drawn.
pub struct Progress {
    bar: ProgressBar,
}

impl Progress {
    /// A bar of `stages` ticks on stderr when `show`, else one that draws nothing.
    pub fn new(show: bool, stages: usize) -> Self {
        let bar = if show {
            ProgressBar::new(stages as u64)
        } else {
            ProgressBar::hidden()
        }
        // A run that fails part-way drops the bar: clear it so the error is the last line.
        .with_finish(ProgressFinish::AndClear);
        bar.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} {prefix}{msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        if show {
            // Nesting runs for seconds without a stage change: keep the clock moving.
            bar.enable_steady_tick(std::time::Duration::from_millis(120));
        }
        Progress { bar }
    }

    /// Stage `name` starts (the previous one is done).
    pub fn stage(&self, name: &str) {
        self.bar.set_message(name.to_string());
        self.bar.inc(1);
    }

    /// A detail of the current stage, without a tick.
    pub fn detail(&self, text: &str) {
        self.bar.set_message(text.to_string());
    }

    /// `n` sheets are nested so far: shown in front of every later message.
    pub fn sheets(&self, n: usize) {
        self.bar.set_prefix(format!("{n} sheet(s) | "));
    }

    /// Run `f` (which prints) with the bar taken off the terminal, so lines do not mix with it.
    pub fn suspend<R>(&self, f: impl FnOnce() -> R) -> R {
        self.bar.suspend(f)
    }

    /// Take the bar off the terminal for good.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// Lay out the design in `dir` (its design.json) and write every output there, with a progress
/// bar of its own when `opts.progress`.
pub fn write_job(dir: &Path, design: &DesignFile, opts: &MakeOptions) -> Result<JobSummary> {
    let progress = Progress::new(opts.progress, 4);
    let summary = write_job_with(dir, design, opts, &progress);
    progress.finish();
    summary
}

/// [`write_job`] reporting its stages (strips, nesting, writing, G-code) to `progress`.
pub fn write_job_with(
    dir: &Path,
    design: &DesignFile,
    opts: &MakeOptions,
    progress: &Progress,
) -> Result<JobSummary> {
    // The layout names its stages as they start: parts (where the strip sides are packed and
    // compared, the longest part) and nesting tick; its last one (the job) is quick.
    let calls = std::cell::Cell::new(0usize);
    let stage = |m: &str| {
        let labels = [MAKE_STAGES[1], MAKE_STAGES[2]];
        match labels.get(calls.get()) {
            Some(l) => progress.stage(&format!("{l}: {m}")),
            None => progress.detail(m),
        }
        calls.set(calls.get() + 1);
    };
    let catalog = Catalog::new(None);
    let machine = MachineCatalog::new(None).get(&opts.machine)?;
    let sheet = catalog.sheet(&design.material)?;
    machine.laser_settings(&sheet)?;
    let kerf = applied_kerf_mm(&machine);
    check_tolerance(opts, &machine)?;
    let bed = [machine.bed.width_mm, machine.bed.height_mm];
    let sheets = |n: usize| progress.sheets(n);
    let laid = layout::lay_out(
        design,
        &opts.layout,
        sheet.sheet,
        bed,
        kerf,
        &stage,
        &sheets,
    )?;
    let job = &laid.job;
    progress.sheets(laid.report.sheets_used);
    let mut files: Vec<PathBuf> = Vec::new();
    let job_json = dir.join("job.json");
    let text = serde_json::to_string(job).map_err(|e| Error::Invalid(e.to_string()))?;
    write_atomic(&job_json, text.as_bytes())?;
    files.push(job_json);
    progress.stage("writing: SVG, DXF and PNG per sheet");
    files.extend(crate::output::write_sheet_outputs(
        dir,
        job,
        opts.png_px_per_mm,
    )?);
    let overview: Vec<OverviewLayer> = design
        .layers
        .iter()
        .filter(|l| !l.parts.is_empty())
        .map(|l| OverviewLayer {
            label: format!("{}", l.index),
            polygons: l.parts.clone(),
        })
        .collect();
    let ov = dir.join(format!("{}-layers.png", design.name));
    write_overview_png(&ov, &overview, (opts.png_px_per_mm / 2.0).max(0.5))?;
    files.push(ov);
    progress.stage("G-code per sheet");
    let gcode =
        crate::machine::gcode::write_sheet_files(job, &machine, &catalog, &opts.gcode, dir)?;
    let (mut cut, mut time) = (0.0, 0.0);
    for (path, g) in &gcode {
        cut += g.laser_length_mm;
        time += g.estimated_time_s;
        files.push(path.clone());
    }
    progress.detail("summary");
    // The design the job was laid out from, and the summary itself, are files of the folder too.
    let design_json = dir.join("design.json");
    if design_json.is_file() {
        files.insert(0, design_json);
    }
    files.push(dir.join("summary.json"));
    let report = &laid.report;
    let summary = JobSummary {
        name: design.name.clone(),
        machine: machine.name.clone(),
        material: design.material.clone(),
        sheets: report.sheets_used,
        sheets_lower_bound: report.lower_bound,
        utilisation: report.utilisation.clone(),
        parts_in_holes: report.parts_in_holes,
        parts: laid.pieces.len(),
        face_down_layers: crate::layout::parts::face_down_layers(&laid.pieces),
        kerf_mm: kerf,
        spacing_mm: opts.layout.parts.spacing_mm,
        tolerance_mm: opts.layout.parts.tolerance_mm,
        cut_length_mm: cut,
        estimated_time_s: time,
        nesting_s: report.elapsed_s,
        files: files.iter().map(|f| f.display().to_string()).collect(),
    };
    write_summary(dir, &summary)?;
    Ok(summary)
}

/// Write `summary` as `DIR/summary.json`.
fn write_summary(dir: &Path, summary: &JobSummary) -> Result<()> {
    let text = serde_json::to_string_pretty(summary).map_err(|e| Error::Invalid(e.to_string()))?;
    write_atomic(&dir.join("summary.json"), text.as_bytes())
}

/// Add `names` (files written into `dir` after the job, e.g. by verify) to the `files` of
/// `summary`, and write it again.
pub fn record_files(dir: &Path, summary: &mut JobSummary, names: &[&str]) -> Result<()> {
    for n in names {
        let f = dir.join(n).display().to_string();
        if !summary.files.contains(&f) {
            summary.files.push(f);
        }
    }
    write_summary(dir, summary)
}

impl JobSummary {
    /// Readable lines.
    pub fn render(&self) -> String {
        let assembly = match (self.face_down_layers.first(), self.face_down_layers.last()) {
            (Some(a), Some(b)) => format!(
                "  {:<28} {} cut face down (engraving on the underside): glue the stack out from \
                 layer {b} and the one above it, lined up by the strips, onto the engraved guides\n",
                "assembly",
                if a == b {
                    format!("layer {a} is")
                } else {
                    format!("layers {a}-{b} are")
                },
            ),
            _ => String::new(),
        };
        let util: Vec<String> = self
            .utilisation
            .iter()
            .map(|u| format!("{:.0} %", 100.0 * u))
            .collect();
        format!(
            "  {:<28} {} sheet(s) (lower bound {}), utilisation {}\n  {:<28} {} ({} inside cut-outs), kerf {} mm, path tolerance {} mm\n  \
             {:<28} {:.2} m, estimated {} on {}\n{}",
            "sheets",
            self.sheets,
            self.sheets_lower_bound,
            util.join(", "),
            "parts",
            self.parts,
            self.parts_in_holes,
            self.kerf_mm,
            self.tolerance_mm,
            "laser path",
            self.cut_length_mm / 1000.0,
            crate::machine::gcode::format_duration(self.estimated_time_s),
            self.machine,
            assembly
        )
    }
}
