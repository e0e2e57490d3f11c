//! The layout wing: a design becomes the job, the ordered cuts on stock sheets.
//!
//! In: a [`DesignFile`] (layer outlines and cut-outs), the material's [`SheetSize`], the bed and the
//! kerf (mm). Out: a [`Layout`]: the [`Job`] (every path the laser follows, per sheet, sheet frame,
//! mm) and the nesting report. Stages: [`parts`] (struts, alignment strip, [`labels`], kerf) ->
//! [`nest`] (sheet layouts, part-in-part) -> [`job`]. Knows nothing of file formats or machines.

pub mod job;
pub mod labels;
pub mod nest;
pub mod parts;

use std::sync::atomic::AtomicUsize;
use std::time::Duration;

use rayon::prelude::*;

use crate::Result;
use crate::design::DesignFile;
use crate::layout::job::Job;
use crate::layout::nest::{NestCache, NestOptions, NestOrder, NestPart, NestReport, RotationMode};
use crate::layout::parts::{PartsOptions, Piece};
use crate::profiles::SheetSize;

/// The long free strip end tried by the layout search (mm): room for a label on every strip.
pub const STRIP_FREE_LONG_MM: f64 = 60.0;

/// Layout choices (the machine-independent ones: bed and kerf are given separately).
#[derive(Debug, Clone)]
pub struct LayoutOptions {
    /// Struts, strip, labels; `kerf_mm` and `fit_mm` are set by [`lay_out`].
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
}

/// What the layout produced: the job and how well it packed.
#[derive(Debug, Clone)]
pub struct Layout {
    /// Every path to cut, per sheet.
    pub job: Job,
    /// The pieces laid out: every layer's parts, joined by struts into pieces or loose, one of
    /// them with the strip.
    pub pieces: Vec<Piece>,
    /// Sheets against the lower bound, utilisation, parts in holes, nesting time.
    pub report: NestReport,
}

/// The nesting parts of `pieces`: their kerf-offset cut paths, grouped by layer.
fn nest_parts_of(pieces: &[Piece]) -> Vec<NestPart> {
    pieces
        .iter()
        .map(|p| NestPart {
            id: p.id.clone(),
            group: p.layer,
            polygon: p.sheet_cut(),
        })
        .collect()
}

/// A strip variant's score (sheets, minus the sum of squared utilisations) and its pieces.
type Scored = ((usize, f64), Vec<Piece>);

/// The pieces of the strip side and free end that pack into the fewest sheets, when the user fixed
/// neither; `None` when they did or no variant worked.
///
/// Sheet counts react to piece shapes in ways no bounding-box measure predicts, so every side with
/// a short and a long free strip end is packed once greedily, in parallel, and the best is kept. A
/// pass stops as soon as it needs more sheets than a finished one: it could not win, so the choice
/// does not depend on timing or the thread count (a fixed list, compared in its fixed order).
fn best_strip(
    design: &DesignFile,
    popts: &PartsOptions,
    no: &NestOptions,
    cache: &NestCache,
) -> Option<Vec<Piece>> {
    if popts.strip_side.is_some() || popts.strip_free_mm.is_some() {
        return None;
    }
    let tries: Vec<(u32, Option<f64>)> = (0..4u32)
        .flat_map(|side| [(side, None), (side, Some(STRIP_FREE_LONG_MM))])
        .collect();
    let cap = AtomicUsize::new(usize::MAX);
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
            let l = nest::nest_capped(&nest_parts_of(&p.pieces), no, cache, &cap).ok()??;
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
    best.map(|(_, p)| p)
}

/// Lay out `design` on sheets of `sheet` clipped to a bed of `bed_mm` (width, height), with cut
/// paths offset by half of `kerf_mm`. `stage` is told when each stage starts and `sheets` the sheet
/// count of the best packing so far (for a progress bar).
pub fn lay_out(
    design: &DesignFile,
    opts: &LayoutOptions,
    sheet: SheetSize,
    bed_mm: [f64; 2],
    kerf_mm: f64,
    stage: &dyn Fn(&str),
    sheets: &dyn Fn(usize),
) -> Result<Layout> {
    let mut no = NestOptions::new(sheet);
    no.bed_mm = Some(bed_mm);
    let usable = no.usable_rect_mm();
    stage("parts: struts, strip, labels, kerf");
    let popts = PartsOptions {
        kerf_mm,
        // The strip goes where every piece fits the usable sheet, when some side allows it.
        fit_mm: Some([usable[2] - usable[0], usable[3] - usable[1]]),
        ..opts.parts.clone()
    };
    // Wrong options would fail every strip try below; say why at once.
    popts.validate()?;
    // Cut paths already carry half the kerf: the spacing is the gap between neighbouring cut paths.
    no.spacing_mm = popts.spacing_mm;
    no.rotation = opts.rotation;
    no.part_in_part = opts.part_in_part;
    no.order = opts.order;
    no.seed = opts.seed;
    no.time_budget = opts.time_budget;
    stage("nesting");
    // The chosen variant's engine shapes are reused by the final packing.
    let cache = NestCache::default();
    let pieces = match best_strip(design, &popts, &no, &cache) {
        Some(p) => p,
        // Without a search, or when no try worked, the strip of `popts` itself (its errors name
        // the piece that does not fit).
        None => parts::build(design, &popts)?.pieces,
    };
    let layouts = nest::nest_reporting(&nest_parts_of(&pieces), &no, &cache, sheets)?;
    stage("job");
    let job_parts: Vec<_> = pieces.iter().map(|p| p.to_job_part()).collect();
    let job = Job {
        name: design.name.clone(),
        material: design.material.clone(),
        sheets: nest::job_sheets(&layouts, &job_parts)?,
    };
    Ok(Layout {
        job,
        pieces,
        report: layouts.report,
    })
}
