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

use std::time::Duration;

use rayon::prelude::*;

use crate::Result;
use crate::design::DesignFile;
use crate::layout::job::Job;
use crate::layout::nest::{NestOptions, NestOrder, NestPart, NestReport, RotationMode};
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
    /// The pieces laid out (one per part of every layer, with struts and strip).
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
            polygon: p.cut.clone(),
        })
        .collect()
}

/// How many strip variants, best by [`strip_estimate_mm2`], are nested in full.
pub const STRIP_VARIANTS_NESTED: usize = 2;

/// A strip variant's estimated need of sheet area (mm2): the sum of its pieces' bounding boxes
/// (what a bottom-left fill roughly consumes), to rank the variants without nesting them.
fn strip_estimate_mm2(pieces: &[Piece]) -> f64 {
    pieces
        .iter()
        .map(|p| {
            let b = p.cut.bbox();
            (b[2] - b[0]) * (b[3] - b[1])
        })
        .sum()
}

/// A nested strip variant: its score (sheets, minus the sum of squared utilisations), pieces and
/// layout.
type Nested = ((usize, f64), Vec<Piece>, nest::SheetLayouts);

/// The pieces of the strip side and free end that pack into the fewest sheets, with their nesting,
/// when the user fixed neither; `None` when they did or no variant could be built.
///
/// Every side with a short and a long free strip end is built; they are ranked by
/// [`strip_estimate_mm2`] and the [`STRIP_VARIANTS_NESTED`] best are nested in full, in parallel
/// (a fixed list and fixed ranks: the result depends neither on timing nor on the thread count).
fn best_strip(
    design: &DesignFile,
    popts: &PartsOptions,
    no: &NestOptions,
) -> Result<Option<(Vec<Piece>, nest::SheetLayouts)>> {
    if popts.strip_side.is_some() || popts.strip_free_mm.is_some() {
        return Ok(None);
    }
    let tries: Vec<(u32, Option<f64>)> = (0..4u32)
        .flat_map(|side| [(side, None), (side, Some(STRIP_FREE_LONG_MM))])
        .collect();
    // A side where some piece cannot be built or fit is simply not a candidate.
    let mut built: Vec<(f64, usize, Vec<Piece>)> = tries
        .par_iter()
        .enumerate()
        .filter_map(|(i, &(side, free))| {
            let trial = PartsOptions {
                strip_side: Some(side),
                strip_free_mm: free,
                ..popts.clone()
            };
            let p = parts::build(design, &trial).ok()?.pieces;
            Some((strip_estimate_mm2(&p), i, p))
        })
        .collect();
    if built.is_empty() {
        return Ok(None);
    }
    built.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    built.truncate(STRIP_VARIANTS_NESTED);
    // A variant that does not nest is not a candidate either (the fallback names the error).
    let nested: Vec<Option<Nested>> = built
        .into_par_iter()
        .map(|(_, _, p)| {
            let l = nest::nest(&nest_parts_of(&p), no).ok()?;
            let sq: f64 = l.report.utilisation.iter().map(|u| u * u).sum();
            Some(((l.report.sheets_used, -sq), p, l))
        })
        .collect();
    let mut best: Option<Nested> = None;
    for n in nested.into_iter().flatten() {
        if best
            .as_ref()
            .is_none_or(|b| n.0.0 < b.0.0 || (n.0.0 == b.0.0 && n.0.1 < b.0.1 - 1e-12))
        {
            best = Some(n);
        }
    }
    Ok(best.map(|(_, p, l)| (p, l)))
}

/// Lay out `design` on sheets of `sheet` clipped to a bed of `bed_mm` (width, height), with cut
/// paths offset by half of `kerf_mm`. `stage` is told when each stage starts (for a progress bar).
pub fn lay_out(
    design: &DesignFile,
    opts: &LayoutOptions,
    sheet: SheetSize,
    bed_mm: [f64; 2],
    kerf_mm: f64,
    stage: &dyn Fn(&str),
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
    let (pieces, layouts) = match best_strip(design, &popts, &no)? {
        Some(best) => best,
        // Without a search, the strip of `popts` itself (its errors name the piece that does not
        // fit).
        None => {
            let pieces = parts::build(design, &popts)?.pieces;
            let layouts = nest::nest(&nest_parts_of(&pieces), &no)?;
            (pieces, layouts)
        }
    };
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
