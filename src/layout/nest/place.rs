//! The placement search: greedy passes that put each part bottom-left into the first bin it fits,
//! scanning a grid of candidate positions with the engine's collision checks and sliding down and left.

use std::sync::atomic::{AtomicUsize, Ordering};

use crate::layout::nest::{
    Bin, ENGINE_SIMPLIFY_MM, Found, Nester, Placement, SearchKey, SearchMemo, SheetState, slack_mm,
};
use crate::{Error, Result};

/// Which bins of a sheet a placement tries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Where {
    /// The cut-outs of placed parts.
    Holes,
    /// The sheet's open area.
    Open,
}

impl SearchMemo {
    /// The result of the search `key`: remembered, or run by `search` and remembered.
    fn search(&self, key: &SearchKey, search: impl FnOnce() -> Found) -> Found {
        // A poisoned lock only means another pass panicked; the map itself is still whole.
        let lock = || self.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(r) = lock().get(key) {
            return *r;
        }
        let r = search();
        lock().insert(key.clone(), r);
        r
    }
}

impl Nester<'_> {
    /// One greedy pass over `order`. With `interleave_sheets > 0`, that many sheets are opened up
    /// front and each part tries the sheets starting at its group rank modulo that count.
    pub(super) fn greedy(
        &self,
        order: &[usize],
        interleave_sheets: usize,
    ) -> Result<Vec<SheetState>> {
        let sheets = self.greedy_capped(order, interleave_sheets, None)?;
        Ok(sheets.unwrap_or_default())
    }

    /// [`Self::greedy`], given up (`None`) as soon as it needs more sheets than `cap` holds.
    pub(super) fn greedy_capped(
        &self,
        order: &[usize],
        interleave_sheets: usize,
        cap: Option<&AtomicUsize>,
    ) -> Result<Option<Vec<SheetState>>> {
        let mut sheets: Vec<SheetState> = Vec::new();
        for _ in 0..interleave_sheets {
            sheets.push(self.new_sheet()?);
        }
        for &part in order {
            let n = sheets.len();
            let first = if interleave_sheets > 0 {
                self.group_rank[part] % interleave_sheets
            } else {
                0
            };
            // Cut-outs of every sheet first (otherwise waste), then open sheet area.
            let mut placed = false;
            'search: for where_ in [Where::Holes, Where::Open] {
                if where_ == Where::Holes && !self.opts.part_in_part {
                    continue;
                }
                for k in 0..n {
                    let s = (first + k) % n;
                    if self.place_on_sheet(&mut sheets[s], part, where_) {
                        placed = true;
                        break 'search;
                    }
                }
            }
            if !placed {
                let mut sheet = self.new_sheet()?;
                if !self.place_on_sheet(&mut sheet, part, Where::Open) {
                    return Err(self.fits_no_sheet(part));
                }
                sheets.push(sheet);
                if cap.is_some_and(|c| sheets.len() > c.load(Ordering::Relaxed)) {
                    return Ok(None);
                }
            }
        }
        // Drop sheets that interleaving opened but nothing landed on.
        sheets.retain(|s| !s.placements.is_empty());
        Ok(Some(sheets))
    }

    /// The error for a part that an empty sheet does not take.
    fn fits_no_sheet(&self, part: usize) -> Error {
        let p = &self.parts[part];
        let b = p.polygon.bbox();
        let u = self.usable;
        Error::Invalid(format!(
            "part {} ({:.1} x {:.1} mm) does not fit an empty usable sheet {:.1} x {:.1} mm \
             with {} mm spacing",
            p.id,
            b[2] - b[0],
            b[3] - b[1],
            u[2] - u[0],
            u[3] - u[1],
            self.opts.spacing_mm
        ))
    }

    /// Tries the sheet's holes (smallest first) or its open area; places the part on success.
    fn place_on_sheet(&self, sheet: &mut SheetState, part: usize, where_: Where) -> bool {
        let prep = &self.prepared[part];
        let bin_order: Vec<usize> = if where_ == Where::Holes {
            sheet.holes_smallest_first()
        } else {
            vec![0]
        };
        let history = sheet
            .placements
            .iter()
            .map(|p| {
                let t = p.translation_mm;
                (
                    p.part,
                    p.rotation_deg.to_bits(),
                    t[0].to_bits(),
                    t[1].to_bits(),
                )
            })
            .collect();
        let mut key = (history, 0, part);
        for b in bin_order {
            let bin = &sheet.bins[b];
            // The engine's inscribed circles are approximations: a 2% tolerance keeps the
            // filter from rejecting a snug fit.
            if bin.free_area_mm2 < prep.footprint_mm2 || prep.inscribed_mm > 1.02 * bin.inscribed_mm
            {
                continue;
            }
            key.1 = b;
            if let Some((rot, t)) = self.memo.search(&key, || self.find_position(bin, part)) {
                let bin = &mut sheet.bins[b];
                let dt = self.engine_pose(bin, part, rot, t);
                bin.layout.place_item(&prep.item, dt);
                bin.free_area_mm2 -= prep.footprint_mm2;
                let pl = Placement {
                    part,
                    rotation_deg: rot,
                    translation_mm: t,
                    host: bin.host.map(|h| h.0),
                    host_hole: bin.host.map(|h| h.1),
                    nest_depth: bin.depth,
                };
                if self.opts.part_in_part {
                    self.add_hole_bins(sheet, &pl);
                }
                sheet.placements.push(pl);
                return true;
            }
        }
        false
    }

    /// Bottom-left search: the leftmost grid column holding a feasible pose, slid down and left,
    /// for every rotation; the pose with the smallest right extent (then top extent) wins.
    fn find_position(&self, bin: &Bin, part: usize) -> Option<(f64, [f64; 2])> {
        let prep = &self.prepared[part];
        // The engine keeps outlines half the slack inside the usable area: scanning from the very
        // edge would make a snug part (a few mm to spare) collide at every grid position.
        let inset = slack_mm(self.opts.spacing_mm) + ENGINE_SIMPLIFY_MM;
        let fb0 = bin.free_box;
        let fb = [
            fb0[0] + inset,
            fb0[1] + inset,
            fb0[2] - inset,
            fb0[3] - inset,
        ];
        let mut best: Option<((f64, f64), f64, [f64; 2])> = None;
        for &(rot, rb) in &prep.rotations {
            let best_right = best.map(|(bk, _, _)| bk.0);
            let Some((key, t)) = self.bottom_left(bin, part, rot, rb, fb, best_right) else {
                continue;
            };
            let better = match best {
                None => true,
                Some((bk, _, _)) => {
                    key.0 < bk.0 - 1e-6 || ((key.0 - bk.0).abs() <= 1e-6 && key.1 < bk.1 - 1e-6)
                }
            };
            if better {
                best = Some((key, rot, t));
            }
        }
        best.map(|(_, rot, t)| (rot, t))
    }

    /// For one rotation `rot` (rotated bounding box `rb`) inside the box `fb`: the lowest feasible
    /// pose of the leftmost grid column holding one, slid down and left, with its key (right
    /// extent, top extent). The scan stops at columns whose right extent is a grid step beyond
    /// `best_right` (the best right extent so far), as they cannot win.
    fn bottom_left(
        &self,
        bin: &Bin,
        part: usize,
        rot: f64,
        rb: [f64; 4],
        fb: [f64; 4],
        best_right: Option<f64>,
    ) -> Option<((f64, f64), [f64; 2])> {
        let (w, h) = (rb[2] - rb[0], rb[3] - rb[1]);
        let step = bin.step_mm;
        let (x0, x1) = (fb[0], fb[2] - w);
        let (y0, y1) = (fb[1], fb[3] - h);
        if x1 < x0 || y1 < y0 {
            return None;
        }
        // Translation that puts the rotated bbox's lower-left corner at (px, py).
        let t_of = |px: f64, py: f64| [px - rb[0], py - rb[1]];
        let nx = ((x1 - x0) / step).ceil() as usize;
        let ny = ((y1 - y0) / step).ceil() as usize;
        let mut found = None;
        'scan: for ix in 0..=nx {
            let px = (x0 + ix as f64 * step).min(x1);
            if let Some(right) = best_right
                && px + w > right + step
            {
                break;
            }
            for iy in 0..=ny {
                let py = (y0 + iy as f64 * step).min(y1);
                if self.feasible(bin, part, rot, t_of(px, py)) {
                    found = Some((px, py));
                    break 'scan;
                }
            }
        }
        let (mut px, mut py) = found?;
        // Slide down, then left, until neither moves more than a twentieth of a millimetre.
        for _ in 0..4 {
            let ny_ = self.slide(py, y0, |y| self.feasible(bin, part, rot, t_of(px, y)));
            let nx_ = self.slide(px, x0, |x| self.feasible(bin, part, rot, t_of(x, ny_)));
            let moved = (py - ny_).abs() + (px - nx_).abs();
            px = nx_;
            py = ny_;
            if moved < 0.05 {
                break;
            }
        }
        Some(((px + w, py + h), t_of(px, py)))
    }

    /// From a feasible coordinate `from`, the lowest coordinate towards `limit` found feasible by
    /// bisection (only ever returns a coordinate that was checked feasible).
    fn slide(&self, from: f64, limit: f64, feasible: impl Fn(f64) -> bool) -> f64 {
        if from - limit < 1e-3 {
            return from;
        }
        if feasible(limit) {
            return limit;
        }
        let (mut lo, mut hi) = (limit, from);
        while hi - lo > 0.02 {
            let mid = 0.5 * (lo + hi);
            if feasible(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        hi
    }
}
