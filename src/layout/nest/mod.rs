//! Nesting: lays kerf-offset part outlines out on stock sheets, with part-in-part and layer interleaving.
//!
//! jagua-rs is the collision engine (it answers "does this pose collide?"); the placement search is
//! ours: a bottom-left fill over a grid of candidate positions, refined by sliding each part down and
//! left, with parts taken largest first, followed by a seeded improvement loop that reorders parts
//! and keeps a reordering only when it uses fewer sheets (or packs the same sheets tighter).
//!
//! Part-in-part: every hole of a placed part becomes a container of its own (built in the host's
//! frame, queried with the host's translation);
//! the holes of every sheet are tried before the open area of any sheet, so the hollowed centres
//! of layers are filled; a part placed in a hole offers its own holes in turn (nest depth + 1).
//!
//! Guarantees of the returned [`SheetLayouts`] (checked by the tests with an independent polygon
//! check): every placed outline lies inside the sheet minus its margin; any two outlines are at least
//! `spacing_mm` apart; a part inside a host's hole is inside that hole and at least `spacing_mm` from
//! its boundary. jagua-rs works in `f32`, so the engine is given the spacing plus a small slack
//! ([`slack_mm`]) and the final poses are computed in `f64`.
//!
//! Determinism: the same parts, options and seed give the same layout. The improvement loop stops by
//! counts (`improve_iterations`, `improve_patience` stale tries, or the lower bound reached); the
//! time budget only caps it (checked between iterations): when the loop ends by its counts the
//! result does not depend on the budget or the machine; when the budget cuts it short, the report
//! says so (`budget_exhausted`) and the result depends on how many iterations ran.
//!
//! Here: the public types and entry points, and the search state. `engine`: the jagua-rs set-up and
//! pose queries; `place`: the bottom-left fill; `holes`: part-in-part; `improve`: the reorder loop.

mod cache;
mod engine;
mod holes;
mod improve;
mod place;

use std::cell::RefCell;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use jagua_rs::entities::{Item, Layout};
use jagua_rs::geometry::primitives::SPolygon;
use jagua_rs::io::import::Importer;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::layout::job::{JobPart, Polyline, Sheet};
pub use crate::layout::nest::cache::NestCache;
use crate::profiles::SheetSize;
use crate::util::geom2d::{Polygon, Ring, transform_ring};
use crate::{Error, Result};

/// One part to nest: a kerf-offset cut outline (outer CCW, holes CW = cut-outs), in mm.
#[derive(Debug, Clone, PartialEq)]
pub struct NestPart {
    /// Stable id used in messages and outputs, e.g. `L012-A`.
    pub id: String,
    /// Group key (the layer index): `Order::Interleave` spreads consecutive groups over sheets.
    pub group: usize,
    /// The outline (mm, any position; the placement says where it goes).
    pub polygon: Polygon,
}

/// Which rotations a part may take on the sheet.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RotationMode {
    /// 0, 90, 180 and 270 degrees (the default).
    Quarter,
    /// Every multiple of `step_deg` degrees (e.g. 15).
    Free {
        /// Angle step (degrees), in (0, 360].
        step_deg: f64,
    },
    /// No rotation: the wood grain stays aligned with the sheet (grain lock).
    Locked,
}

impl RotationMode {
    /// The allowed angles (degrees), ascending from 0.
    pub fn angles_deg(self) -> Result<Vec<f64>> {
        match self {
            RotationMode::Quarter => Ok(vec![0.0, 90.0, 180.0, 270.0]),
            RotationMode::Locked => Ok(vec![0.0]),
            RotationMode::Free { step_deg } => {
                if !(step_deg.is_finite() && step_deg > 0.0 && step_deg <= 360.0) {
                    return Err(Error::Invalid(format!(
                        "rotation step {step_deg} deg must be in (0, 360]"
                    )));
                }
                let n = (360.0 / step_deg).floor().max(1.0) as usize;
                Ok((0..n)
                    .map(|i| i as f64 * step_deg)
                    .filter(|a| *a < 360.0)
                    .collect())
            }
        }
    }
}

impl std::str::FromStr for RotationMode {
    type Err = Error;
    /// `quarter`, `locked` or `free:STEP` (degrees), as `--rotation` takes them.
    fn from_str(r: &str) -> Result<Self> {
        match r {
            "quarter" => Ok(RotationMode::Quarter),
            "locked" => Ok(RotationMode::Locked),
            _ => match r.strip_prefix("free:").and_then(|x| x.parse::<f64>().ok()) {
                Some(step) if step > 0.0 && step <= 360.0 => {
                    Ok(RotationMode::Free { step_deg: step })
                }
                _ => Err(Error::Invalid(format!(
                    "--rotation '{r}': use quarter, locked or free:STEP (e.g. free:15)"
                ))),
            },
        }
    }
}

impl std::str::FromStr for NestOrder {
    type Err = Error;
    /// `sequential` or `interleave`, as `--order` takes them.
    fn from_str(o: &str) -> Result<Self> {
        match o {
            "sequential" => Ok(NestOrder::Sequential),
            "interleave" => Ok(NestOrder::Interleave),
            _ => Err(Error::Invalid(format!(
                "--order '{o}': use sequential or interleave"
            ))),
        }
    }
}

/// In which order parts are spread over sheets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NestOrder {
    /// Pack as tightly as possible, filling sheet 1 first; consecutive layers tend to share a sheet.
    Sequential,
    /// Consecutive groups (layers) start on different sheets (group rank modulo the sheet count),
    /// so density differences between sheets average out over the stack (paper 9.2).
    Interleave,
}

/// Everything the nester needs besides the parts.
#[derive(Debug, Clone, PartialEq)]
pub struct NestOptions {
    /// Stock sheet size and edge margin (mm).
    pub sheet: SheetSize,
    /// Machine bed size `[width, height]` (mm): the sheet is clipped to it when given.
    pub bed_mm: Option<[f64; 2]>,
    /// Minimum gap between any two part outlines, and between a part and the hole it sits in (mm).
    pub spacing_mm: f64,
    /// Allowed rotations.
    pub rotation: RotationMode,
    /// Whether parts may be placed inside the holes of other parts.
    pub part_in_part: bool,
    /// How consecutive groups are spread over sheets.
    pub order: NestOrder,
    /// Wall-time cap of the improvement loop, checked between iterations (a greedy pass in flight
    /// finishes; the first greedy pass always runs).
    pub time_budget: Duration,
    /// How many reorderings the improvement loop tries (0: greedy only).
    pub improve_iterations: usize,
    /// The improvement loop stops after this many reorderings in a row that score no better
    /// (checked per batch of two, so it may try one more).
    pub improve_patience: usize,
    /// Seed of the improvement loop's random reorderings.
    pub seed: u64,
}

impl NestOptions {
    /// Defaults for a sheet: 2 mm spacing, quarter turns, part-in-part on, sequential order,
    /// 20 improvement iterations within 60 s (6 in a row without gain stop them), seed 1.
    pub fn new(sheet: SheetSize) -> Self {
        NestOptions {
            sheet,
            bed_mm: None,
            spacing_mm: 2.0,
            rotation: RotationMode::Quarter,
            part_in_part: true,
            order: NestOrder::Sequential,
            time_budget: Duration::from_secs(60),
            improve_iterations: 20,
            improve_patience: 6,
            seed: 1,
        }
    }

    /// The sheet after clipping to the bed: `[width, height]` (mm).
    pub fn sheet_size_mm(&self) -> [f64; 2] {
        let mut w = self.sheet.width_mm;
        let mut h = self.sheet.height_mm;
        if let Some([bw, bh]) = self.bed_mm {
            w = w.min(bw);
            h = h.min(bh);
        }
        [w, h]
    }

    /// The usable rectangle `[min_x, min_y, max_x, max_y]` (mm, sheet frame): the sheet minus its margin.
    pub fn usable_rect_mm(&self) -> [f64; 4] {
        let [w, h] = self.sheet_size_mm();
        let m = self.sheet.margin_mm;
        [m, m, w - m, h - m]
    }
}

/// The extra gap (mm) given to the collision engine on top of the spacing: covers its `f32`
/// rounding and the chords of its round offset joins.
pub fn slack_mm(spacing_mm: f64) -> f64 {
    0.02 + 0.002 * spacing_mm
}

/// Largest distance (mm) between a part's outline (or a hole's) and the simplified copy the
/// collision engine is given: the engine's import cost grows with the square of the vertex count,
/// and the cut paths carry far more vertices than a collision test needs.
pub const ENGINE_SIMPLIFY_MM: f64 = 0.05;

/// The gap (mm) the collision engine keeps between its simplified outlines: the spacing, the slack,
/// and the simplification on both sides, so that the real outlines keep the spacing.
pub fn engine_gap_mm(spacing_mm: f64) -> f64 {
    spacing_mm + slack_mm(spacing_mm) + 2.0 * ENGINE_SIMPLIFY_MM
}

/// `ring` simplified for the collision engine: every point within [`ENGINE_SIMPLIFY_MM`] of the
/// original, either way (Douglas-Peucker only, no short-segment pass).
pub(crate) fn engine_ring(ring: &Ring) -> Ring {
    let tol = crate::util::simplify::Tolerance {
        deviation_mm: 2.0 * ENGINE_SIMPLIFY_MM,
        min_segment_mm: 0.0,
    };
    crate::util::simplify::simplify_with(ring, true, tol).points
}

/// Where one part goes: `p_sheet = R(rotation_deg) * p_part + translation_mm` (rotation about the
/// part frame's origin, counter-clockwise).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    /// Index of the part in the input slice.
    pub part: usize,
    /// Rotation (degrees, counter-clockwise).
    pub rotation_deg: f64,
    /// Translation after rotation (mm, sheet frame).
    pub translation_mm: [f64; 2],
    /// The part whose hole this part sits in (index in the input slice), if any.
    pub host: Option<usize>,
    /// Which hole of the host (index into the host's `holes`), if any.
    pub host_hole: Option<usize>,
    /// 0 on the bare sheet, host depth + 1 inside a hole; deeper parts are cut first.
    pub nest_depth: u32,
}

impl Placement {
    /// Maps a point of the part frame to the sheet frame (mm).
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        crate::util::geom2d::rotate_translate(p, self.rotation_deg, self.translation_mm)
    }

    /// The part's polygon in the sheet frame (mm).
    pub fn placed(&self, polygon: &Polygon) -> Polygon {
        polygon.transformed(self.rotation_deg, self.translation_mm)
    }
}

/// One sheet's placements.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SheetLayout {
    /// 1-based sheet number.
    pub index: usize,
    /// Placements on this sheet, in placement order.
    pub placements: Vec<Placement>,
    /// Part area on this sheet over the usable sheet area (0..1).
    pub utilisation: f64,
}

/// Figures about a nesting run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NestReport {
    /// Sheets used.
    pub sheets_used: usize,
    /// ceil(total part area / usable sheet area): no layout can use fewer sheets.
    pub lower_bound: usize,
    /// Per sheet: part area over usable area (0..1).
    pub utilisation: Vec<f64>,
    /// Total net part area (mm2).
    pub part_area_mm2: f64,
    /// Usable area of one sheet (mm2).
    pub usable_area_mm2: f64,
    /// Parts placed inside holes of other parts.
    pub parts_in_holes: usize,
    /// Improvement iterations that ran.
    pub iterations: usize,
    /// Whether the time budget stopped the improvement loop before `improve_iterations`.
    pub budget_exhausted: bool,
    /// Wall time of the run (s); the only field that varies between identical runs.
    pub elapsed_s: f64,
}

/// The result of nesting: sheets with placements, and a report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SheetLayouts {
    /// Sheet width after clipping to the bed (mm).
    pub width_mm: f64,
    /// Sheet height after clipping to the bed (mm).
    pub height_mm: f64,
    /// Edge margin (mm).
    pub margin_mm: f64,
    /// Spacing between parts (mm).
    pub spacing_mm: f64,
    /// Sheets in order.
    pub sheets: Vec<SheetLayout>,
    /// Figures about the run.
    pub report: NestReport,
}

/// Nests `parts` onto as few sheets as the search finds.
///
/// Errors: invalid options (spacing, margin, rotation step), a part the collision engine rejects
/// (degenerate or self-intersecting outline), and a part that fits no empty sheet, naming its id and
/// its size against the usable sheet.
pub fn nest(parts: &[NestPart], opts: &NestOptions) -> Result<SheetLayouts> {
    nest_reporting(parts, opts, &NestCache::default(), &|_| {})
}

/// [`nest`], with the engine shapes taken from and kept in `cache`, telling `on_sheets` the
/// sheet count of the best layout so far: once the first layout is done, then at every
/// improvement (never more sheets than the call before).
pub fn nest_reporting(
    parts: &[NestPart],
    opts: &NestOptions,
    cache: &NestCache,
    on_sheets: &dyn Fn(usize),
) -> Result<SheetLayouts> {
    let start = Instant::now();
    let nester = Nester::new(parts, opts, cache)?;
    let base_order = nester.largest_first();
    let (first, n_interleave) = nester.first_layout(&base_order)?;
    on_sheets(first.len());
    let outcome = nester.improve(base_order, first, n_interleave, start, on_sheets)?;
    Ok(nester.finish(outcome, start.elapsed()))
}

/// One greedy pass (largest part first, no improvement loop), given up (`None`) as soon as it
/// needs more sheets than `cap` holds; a finished pass lowers `cap` to its sheet count.
///
/// For comparing variants in parallel: a pass given up would have used more sheets than one that
/// finished, so which passes finish depends on timing but the best of them does not.
pub fn nest_capped(
    parts: &[NestPart],
    opts: &NestOptions,
    cache: &NestCache,
    cap: &AtomicUsize,
) -> Result<Option<SheetLayouts>> {
    let start = Instant::now();
    let nester = Nester::new(parts, opts, cache)?;
    let order = nester.largest_first();
    let Some(sheets) = nester.greedy_capped(&order, 0, Some(cap))? else {
        return Ok(None);
    };
    cap.fetch_min(sheets.len(), Ordering::Relaxed);
    let outcome = Outcome {
        sheets,
        iterations: 0,
        budget_exhausted: false,
    };
    Ok(Some(nester.finish(outcome, start.elapsed())))
}

/// A part with its engine item and precomputed rotations.
#[derive(Clone)]
struct Prepared {
    item: Arc<Item>,
    /// The engine's centring offset (its centroid), mm.
    centre: [f64; 2],
    /// Outer-ring area (mm2): the footprint, used for ordering and free-area pruning.
    footprint_mm2: f64,
    /// Net area (mm2).
    area_mm2: f64,
    /// Per allowed rotation: angle (deg) and the rotated outer ring's bounding box.
    rotations: Vec<(f64, [f64; 4])>,
    /// Scratch copy of the engine shape, transformed in place for each query.
    buffer: RefCell<SPolygon>,
    /// Radius of the engine shape's largest inscribed circle (mm): a region whose own inscribed
    /// circle is smaller cannot hold the part.
    inscribed_mm: f64,
}

/// A region parts can be placed in: a sheet's usable area or a placed part's hole.
struct Bin {
    /// The engine's layout, in the bin's own frame: the sheet frame shifted by `origin_mm`.
    layout: Layout,
    /// Where the engine frame's origin lies in the sheet frame (mm): a hole's container is
    /// prepared once around its host's origin and reused wherever the host goes.
    origin_mm: [f64; 2],
    /// Bounding box of the region (mm, sheet frame).
    free_box: [f64; 4],
    /// Region area left (mm2), a quick bound to skip bins that cannot hold a part.
    free_area_mm2: f64,
    host: Option<(usize, usize)>,
    depth: u32,
    /// Grid step of the candidate scan (mm).
    step_mm: f64,
    /// Radius of the region's largest inscribed circle after the spacing offset (mm).
    inscribed_mm: f64,
}

/// A sheet's placements in order, exactly (part, then the bits of the rotation and translation):
/// with a bin's index, all that a position search in that bin depends on.
type History = Vec<(usize, u64, u64, u64)>;

/// A position search's key: the sheet's history, the bin, the part.
type SearchKey = (History, usize, usize);

/// A position search's result: the rotation (degrees) and translation (mm), or none found.
type Found = Option<(f64, [f64; 2])>;

/// Position searches already run and their results. The greedy passes of the improvement loop
/// repeat the best order's start, so most of their searches (nearly all of them the scans that
/// find nothing on a full sheet) are ones an earlier pass ran on the very same bin state.
#[derive(Default)]
struct SearchMemo(std::sync::Mutex<std::collections::HashMap<SearchKey, Found>>);

/// One sheet being filled: its bins and the placements so far.
struct SheetState {
    /// bins[0] is the sheet itself; the rest are holes, in creation order.
    bins: Vec<Bin>,
    placements: Vec<Placement>,
}

/// The search state shared by every greedy pass: the parts prepared for the engine, the usable
/// sheet and the group ranks. Its methods live in the submodules (engine set-up, placement, holes,
/// improvement).
struct Nester<'a> {
    parts: &'a [NestPart],
    opts: &'a NestOptions,
    /// Engine shapes shared with other runs (items, hole containers).
    cache: &'a NestCache,
    prepared: Vec<Prepared>,
    importer: Importer,
    usable: [f64; 4],
    /// Rank of each part's group among the distinct groups (for interleaving).
    group_rank: Vec<usize>,
    min_part_area_mm2: f64,
    /// Searches run by this nester and its forks (same parts, same options).
    memo: Arc<SearchMemo>,
}

/// What the search ends with: the best sheets found and how the improvement loop went.
struct Outcome {
    sheets: Vec<SheetState>,
    /// Improvement iterations that ran.
    iterations: usize,
    /// Whether the time budget stopped the loop.
    budget_exhausted: bool,
}

impl Nester<'_> {
    /// Area of the usable sheet rectangle (mm2).
    fn usable_area(&self) -> f64 {
        (self.usable[2] - self.usable[0]) * (self.usable[3] - self.usable[1])
    }

    /// ceil(total net part area / usable sheet area): no layout uses fewer sheets.
    fn lower_bound(&self) -> usize {
        let part_area: f64 = self.prepared.iter().map(|p| p.area_mm2).sum();
        (part_area / self.usable_area() - 1e-9).ceil().max(0.0) as usize
    }

    /// The public layout and report of the search's outcome.
    fn finish(&self, outcome: Outcome, elapsed: Duration) -> SheetLayouts {
        let Outcome {
            sheets,
            iterations,
            budget_exhausted,
        } = outcome;
        let ua = self.usable_area();
        let part_area: f64 = self.prepared.iter().map(|p| p.area_mm2).sum();
        let layouts: Vec<SheetLayout> = sheets
            .into_iter()
            .enumerate()
            .map(|(i, s)| {
                let a: f64 = s
                    .placements
                    .iter()
                    .map(|p| self.prepared[p.part].area_mm2)
                    .sum();
                SheetLayout {
                    index: i + 1,
                    placements: s.placements,
                    utilisation: a / ua,
                }
            })
            .collect();
        let [w, h] = self.opts.sheet_size_mm();
        SheetLayouts {
            width_mm: w,
            height_mm: h,
            margin_mm: self.opts.sheet.margin_mm,
            spacing_mm: self.opts.spacing_mm,
            report: NestReport {
                sheets_used: layouts.len(),
                lower_bound: self.lower_bound(),
                utilisation: layouts.iter().map(|s| s.utilisation).collect(),
                part_area_mm2: part_area,
                usable_area_mm2: ua,
                parts_in_holes: layouts
                    .iter()
                    .flat_map(|s| &s.placements)
                    .filter(|p| p.host.is_some())
                    .count(),
                iterations,
                budget_exhausted,
                elapsed_s: elapsed.as_secs_f64(),
            },
            sheets: layouts,
        }
    }
}

/// The job sheets of a layout: `parts[i]` (the paths of part `i` in its own frame, the frame of
/// its [`NestPart`] polygon) moved to its placement, with the placement's nest depth.
pub fn job_sheets(layouts: &SheetLayouts, parts: &[JobPart]) -> Result<Vec<Sheet>> {
    let mut out = Vec::with_capacity(layouts.sheets.len());
    for s in &layouts.sheets {
        let mut job_parts = Vec::with_capacity(s.placements.len());
        for pl in &s.placements {
            let src = parts.get(pl.part).ok_or_else(|| {
                Error::Invalid(format!(
                    "sheet {}: placement of part {} but only {} job parts given",
                    s.index,
                    pl.part,
                    parts.len()
                ))
            })?;
            let mv = |ls: &[Polyline]| -> Vec<Polyline> {
                ls.iter()
                    .map(|l| Polyline {
                        points: transform_ring(&l.points, pl.rotation_deg, pl.translation_mm),
                        closed: l.closed,
                    })
                    .collect()
            };
            job_parts.push(JobPart {
                id: src.id.clone(),
                nest_depth: pl.nest_depth,
                engrave: mv(&src.engrave),
                score: mv(&src.score),
                inner: mv(&src.inner),
                outer: mv(&src.outer),
            });
        }
        out.push(Sheet {
            index: s.index,
            width_mm: layouts.width_mm,
            height_mm: layouts.height_mm,
            parts: job_parts,
        });
    }
    Ok(out)
}

/// Synthetic layer-like parts for benchmarks and tests: `n` seeded blobs of 20-160 mm across,
/// the larger ones hollowed to rings with 8-14 mm walls (like hollowed plywood layers), one per group.
pub fn demo_parts(n: usize, seed: u64) -> Vec<NestPart> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let diameter = 20.0 + 140.0 * rng.random_range(0.0..1.0f64);
            let r = 0.5 * diameter;
            let lobes = rng.random_range(2..6) as f64;
            let amp = rng.random_range(0.03..0.15f64);
            let phase = rng.random_range(0.0..std::f64::consts::TAU);
            let stretch = rng.random_range(0.7..1.0f64);
            let shape = |scale: f64, k: usize, m: usize| {
                let th = std::f64::consts::TAU * k as f64 / m as f64;
                let rr = scale * (1.0 + amp * (lobes * th + phase).sin());
                [r + rr * th.cos(), r + stretch * rr * th.sin()]
            };
            let m = 48;
            let outer: Ring = (0..m).map(|k| shape(r / (1.0 + amp), k, m)).collect();
            let wall = rng.random_range(8.0..14.0f64);
            let holes = if diameter > 50.0 {
                let inner_r = r / (1.0 + amp) - wall / stretch;
                let mut h: Ring = (0..m).map(|k| shape(inner_r, k, m)).collect();
                h.reverse();
                vec![h]
            } else {
                vec![]
            };
            NestPart {
                id: format!("L{:03}-A", i + 1),
                group: i + 1,
                polygon: Polygon { outer, holes },
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(w: f64, h: f64) -> Polygon {
        Polygon {
            outer: vec![[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]],
            holes: vec![],
        }
    }

    fn opts() -> NestOptions {
        let mut o = NestOptions::new(SheetSize {
            width_mm: 200.0,
            height_mm: 100.0,
            margin_mm: 5.0,
        });
        o.improve_iterations = 0;
        o
    }

    #[test]
    fn the_sheet_count_is_reported_as_the_search_goes() {
        let seed = 7;
        println!("seed {seed}");
        let parts = demo_parts(30, seed);
        let mut o = NestOptions::new(SheetSize {
            width_mm: 300.0,
            height_mm: 300.0,
            margin_mm: 5.0,
        });
        o.improve_iterations = 30;
        o.seed = seed;
        let seen = RefCell::new(Vec::new());
        let cache = NestCache::default();
        let l = nest_reporting(&parts, &o, &cache, &|n| seen.borrow_mut().push(n)).unwrap();
        let seen = seen.into_inner();
        assert!(!seen.is_empty());
        assert!(seen.windows(2).all(|w| w[1] <= w[0]), "{seen:?}");
        assert_eq!(*seen.last().unwrap(), l.report.sheets_used, "{seen:?}");
        // The same search without the hook, and without the shapes cached by the first run,
        // gives the same layout.
        let plain = nest(&parts, &o).unwrap();
        assert_eq!(plain.sheets, l.sheets);
        assert_eq!(plain.report.iterations, l.report.iterations);
        // And with them, too.
        let again = nest_reporting(&parts, &o, &cache, &|_| {}).unwrap();
        assert_eq!(again.sheets, l.sheets);
    }

    #[test]
    fn remembered_searches_give_the_passes_a_fresh_nester_gives() {
        let seed = 11;
        println!("seed {seed}");
        let parts = demo_parts(24, seed);
        let o = NestOptions::new(SheetSize {
            width_mm: 300.0,
            height_mm: 300.0,
            margin_mm: 5.0,
        });
        let cache = NestCache::default();
        let placements = |s: Vec<SheetState>| -> Vec<Vec<Placement>> {
            s.into_iter().map(|s| s.placements).collect()
        };
        let a: Vec<usize> = (0..parts.len()).collect();
        let b: Vec<usize> = a.iter().rev().copied().collect();
        let fresh = Nester::new(&parts, &o, &cache).unwrap();
        let want = placements(fresh.greedy(&a, 0).unwrap());
        // Another order first, on the same nester and on a fork sharing its memo.
        let warm = Nester::new(&parts, &o, &cache).unwrap();
        warm.fork().greedy(&b, 0).unwrap();
        assert_eq!(placements(warm.greedy(&a, 0).unwrap()), want);
        // Run again, every search is remembered: nothing new is stored, the result is the same.
        let n = warm.memo.0.lock().unwrap().len();
        assert!(n > 0);
        assert_eq!(placements(warm.greedy(&a, 0).unwrap()), want);
        assert_eq!(warm.memo.0.lock().unwrap().len(), n);
    }

    #[test]
    fn rotation_modes_list_their_angles() {
        assert_eq!(
            RotationMode::Quarter.angles_deg().unwrap(),
            vec![0.0, 90.0, 180.0, 270.0]
        );
        assert_eq!(RotationMode::Locked.angles_deg().unwrap(), vec![0.0]);
        assert_eq!(
            RotationMode::Free { step_deg: 15.0 }
                .angles_deg()
                .unwrap()
                .len(),
            24
        );
        assert!(RotationMode::Free { step_deg: 0.0 }.angles_deg().is_err());
    }

    #[test]
    fn two_squares_share_one_sheet_apart_by_the_spacing() {
        let parts: Vec<NestPart> = (0..2)
            .map(|i| NestPart {
                id: format!("P{i}"),
                group: i,
                polygon: rect(40.0, 40.0),
            })
            .collect();
        let out = nest(&parts, &opts()).unwrap();
        assert_eq!(out.sheets.len(), 1);
        let a = out.sheets[0].placements[0].placed(&parts[0].polygon);
        let b = out.sheets[0].placements[1].placed(&parts[1].polygon);
        let d = crate::util::geom2d::ring_distance(&a.outer, &b.outer);
        assert!(d >= 2.0 - 1e-6, "gap {d} mm");
        // Bottom-left packing keeps the gap close to the spacing.
        assert!(d < 2.5, "gap {d} mm is wasteful");
        assert_eq!(out.report.lower_bound, 1);
    }

    #[test]
    fn a_snug_part_fits_an_empty_sheet() {
        // A layer 262 x 385.6 mm on a 400 x 400 sheet with 5 mm margin: 4.4 mm to spare.
        let mut o = NestOptions::new(SheetSize {
            width_mm: 400.0,
            height_mm: 400.0,
            margin_mm: 5.0,
        });
        o.spacing_mm = 5.15;
        o.improve_iterations = 0;
        let parts = vec![NestPart {
            id: "L028".into(),
            group: 28,
            polygon: rect(262.0, 385.6),
        }];
        let out = nest(&parts, &o).unwrap();
        let b = out.sheets[0].placements[0].placed(&parts[0].polygon).bbox();
        assert!(b[0] >= 5.0 - 1e-9 && b[1] >= 5.0 - 1e-9, "{b:?}");
        assert!(b[2] <= 395.0 + 1e-9 && b[3] <= 395.0 + 1e-9, "{b:?}");
    }

    #[test]
    fn grain_lock_keeps_rotation_zero_and_rejects_a_part_that_only_fits_turned() {
        let mut o = opts();
        o.rotation = RotationMode::Locked;
        let tall = vec![NestPart {
            id: "L003-A".into(),
            group: 3,
            polygon: rect(20.0, 150.0),
        }];
        let err = nest(&tall, &o).unwrap_err().to_string();
        assert!(
            err.contains("L003-A") && err.contains("20.0 x 150.0"),
            "{err}"
        );
        o.rotation = RotationMode::Quarter;
        let out = nest(&tall, &o).unwrap();
        assert_eq!(out.sheets[0].placements[0].rotation_deg % 180.0, 90.0);
    }
}
