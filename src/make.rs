//! `buoyant layout` / `buoyant make`: from a design to the files a laser owner cuts from.
//!
//! Stages: design.json -> [`crate::parts`] (struts, alignment strip, labels, kerf) -> [`crate::nest`]
//! (sheets) -> [`crate::job::Job`] -> SVG / DXF / PNG per sheet, an overview PNG, G-code per sheet
//! ([`crate::gcode`]), `job.json` and `summary.json`, all written atomically into the design folder.

use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::design::DesignFile;
use crate::job::Job;
use crate::machine::MachineCatalog;
use crate::nest::{self, NestOptions, NestOrder, NestPart, RotationMode};
use crate::parts::{self, PartsOptions};
use crate::png_out::{OverviewLayer, write_overview_png};
use crate::profiles::Catalog;
use crate::{Error, Result};

/// The long free strip end tried by the layout search (mm): room for a label on every strip.
pub const STRIP_FREE_LONG_MM: f64 = 60.0;

/// The nesting parts of `pieces`: their kerf-offset cut paths, grouped by layer.
fn nest_parts_of(pieces: &[parts::Piece]) -> Vec<NestPart> {
    pieces
        .iter()
        .map(|p| NestPart {
            id: p.id.clone(),
            group: p.layer,
            polygon: p.cut.clone(),
        })
        .collect()
}

/// Layout choices.
#[derive(Debug, Clone)]
pub struct LayoutOptions {
    /// Machine profile name.
    pub machine: String,
    /// Struts, strip, labels; `kerf_mm` is replaced by the machine's (0 when it compensates).
    pub parts: PartsOptions,
    /// Rotations allowed on the sheet.
    pub rotation: RotationMode,
    /// Place small parts in the cut-outs of large ones.
    pub part_in_part: bool,
    /// Sequential or interleaved layers over sheets.
    pub order: NestOrder,
    /// Seed of the nesting search.
    pub seed: u64,
    /// Time budget of the nesting improvement loop.
    pub time_budget: Duration,
    /// Resolution of the PNG previews (pixels per mm).
    pub png_px_per_mm: f64,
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
    /// Kerf applied to the cut paths (mm).
    pub kerf_mm: f64,
    /// Laser path length, all passes (mm).
    pub cut_length_mm: f64,
    /// Estimated cutting time of all sheets (s).
    pub estimated_time_s: f64,
    /// Nesting wall time (s).
    pub nesting_s: f64,
    /// Files written.
    pub files: Vec<String>,
}

/// A strip try's score (sheets, minus the sum of squared utilisations) and its pieces.
type Scored = ((usize, f64), Vec<parts::Piece>);

/// Lay out the design in `dir` (its design.json) and write every output there.
pub fn layout(dir: &Path, design: &DesignFile, opts: &LayoutOptions) -> Result<JobSummary> {
    let bar = if opts.progress {
        ProgressBar::new(6)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let stage = |m: &str| {
        bar.set_message(m.to_string());
        bar.inc(1);
    };
    let catalog = Catalog::new(None);
    let machine = MachineCatalog::new(None).get(&opts.machine)?;
    let sheet = catalog.sheet(&design.material)?;
    machine.laser_settings(&sheet)?;
    let kerf = if machine.compensates_kerf {
        0.0
    } else {
        machine.kerf_mm
    };
    let mut no = NestOptions::new(sheet.sheet);
    no.bed_mm = Some([machine.bed.width_mm, machine.bed.height_mm]);
    let usable = no.usable_rect_mm();
    stage("parts: struts, strip, labels, kerf");
    let popts = PartsOptions {
        kerf_mm: kerf,
        // The strip goes where every piece fits the usable sheet, when some side allows it.
        fit_mm: Some([usable[2] - usable[0], usable[3] - usable[1]]),
        ..opts.parts.clone()
    };
    // Cut paths already carry half the kerf; keep the profile's margin between neighbouring cuts.
    no.spacing_mm = kerf + sheet.sheet.margin_mm;
    no.rotation = opts.rotation;
    no.part_in_part = opts.part_in_part;
    no.order = opts.order;
    no.seed = opts.seed;
    no.time_budget = opts.time_budget;
    // Sheet counts react to piece shapes in ways no bounding-box measure predicts, so unless the
    // user fixed the strip, every side with a short and a long free strip end is packed once
    // greedily and the best is kept (a fixed list: the result does not depend on timing).
    let mut searched = None;
    if popts.strip_side.is_none() && popts.strip_free_mm.is_none() {
        let mut quick = no.clone();
        quick.improve_iterations = 0;
        let tries: Vec<(u32, Option<f64>)> = (0..4u32)
            .flat_map(|side| [(side, None), (side, Some(STRIP_FREE_LONG_MM))])
            .collect();
        // The tries are independent: packed in parallel, compared in their fixed order.
        let scored: Vec<Option<Scored>> = tries
            .par_iter()
            .map(|&(side, free)| {
                let trial = PartsOptions {
                    strip_side: Some(side),
                    strip_free_mm: free,
                    ..popts.clone()
                };
                // A side where some piece cannot be built or fit is simply not a candidate.
                let p = parts::build(design, &trial).ok()?;
                let l = nest::nest(&nest_parts_of(&p.pieces), &quick).ok()?;
                let sq: f64 = l.report.utilisation.iter().map(|u| u * u).sum();
                Some(((l.report.sheets_used, -sq), p.pieces))
            })
            .collect();
        let mut best: Option<Scored> = None;
        for (s, p) in scored.into_iter().flatten() {
            if best
                .as_ref()
                .is_none_or(|b| s.0 < b.0.0 || (s.0 == b.0.0 && s.1 < b.0.1 - 1e-12))
            {
                best = Some((s, p));
            }
        }
        searched = best.map(|(_, p)| p);
    }
    // Without a search, or when no try worked, the strip of `popts` itself (its errors name the
    // piece that does not fit).
    let pieces = match searched {
        Some(p) => p,
        None => parts::build(design, &popts)?.pieces,
    };
    stage("nesting");
    let nest_parts = nest_parts_of(&pieces);
    let layouts = nest::nest(&nest_parts, &no)?;
    stage("job");
    let job_parts: Vec<_> = pieces.iter().map(|p| p.to_job_part()).collect();
    let job = Job {
        name: design.name.clone(),
        material: design.material.clone(),
        sheets: nest::job_sheets(&layouts, &job_parts)?,
    };
    let mut files: Vec<PathBuf> = Vec::new();
    let job_json = dir.join("job.json");
    let text = serde_json::to_string(&job).map_err(|e| Error::Invalid(e.to_string()))?;
    crate::fsutil::write_atomic(&job_json, text.as_bytes())?;
    files.push(job_json);
    stage("SVG, DXF and PNG per sheet");
    files.extend(crate::svg_out::write_sheet_outputs(
        dir,
        &job,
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
    stage("G-code per sheet");
    let gcode = crate::gcode::write_sheet_files(&job, &machine, &catalog, dir)?;
    let (mut cut, mut time) = (0.0, 0.0);
    for (path, g) in &gcode {
        cut += g.laser_length_mm;
        time += g.estimated_time_s;
        files.push(path.clone());
    }
    stage("summary");
    let report = &layouts.report;
    let summary = JobSummary {
        name: design.name.clone(),
        machine: machine.name.clone(),
        material: design.material.clone(),
        sheets: report.sheets_used,
        sheets_lower_bound: report.lower_bound,
        utilisation: report.utilisation.clone(),
        parts_in_holes: report.parts_in_holes,
        parts: pieces.len(),
        kerf_mm: kerf,
        cut_length_mm: cut,
        estimated_time_s: time,
        nesting_s: report.elapsed_s,
        files: files.iter().map(|f| f.display().to_string()).collect(),
    };
    let text = serde_json::to_string_pretty(&summary).map_err(|e| Error::Invalid(e.to_string()))?;
    crate::fsutil::write_atomic(&dir.join("summary.json"), text.as_bytes())?;
    bar.finish_and_clear();
    Ok(summary)
}

impl JobSummary {
    /// Readable lines.
    pub fn render(&self) -> String {
        let util: Vec<String> = self
            .utilisation
            .iter()
            .map(|u| format!("{:.0} %", 100.0 * u))
            .collect();
        format!(
            "  {:<28} {} sheet(s) (lower bound {}), utilisation {}\n  {:<28} {} ({} inside cut-outs), kerf {} mm\n  \
             {:<28} {:.2} m, estimated {} on {}\n",
            "sheets",
            self.sheets,
            self.sheets_lower_bound,
            util.join(", "),
            "parts",
            self.parts,
            self.parts_in_holes,
            self.kerf_mm,
            "laser path",
            self.cut_length_mm / 1000.0,
            crate::gcode::format_duration(self.estimated_time_s),
            self.machine
        )
    }
}
