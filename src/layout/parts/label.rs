//! Engraving on a piece: its label, on the strip's wood-free run when it fits there, else on a face
//! glued to a neighbouring layer, and the glue guide (the outline of the layer glued to the engraved
//! face: the one above, or below for a piece cut face down, whose label is mirrored to read right
//! on the sheet).

use crate::layout::job::Polyline;
use crate::layout::parts::geom::{clip_rings_inside, widest_span};
use crate::layout::parts::{Builder, LOOSE_LABEL_MIN_MM};
use crate::util::geom2d::{self, BoolOp, Grid, Polygon};

impl Builder<'_> {
    /// The engraving of piece `id` of layer `li` (its `wood` and `wood_rings`, strip frame): the
    /// label and the glue guide. `strip_end` is where the strip's wood-free run ends when the strip
    /// is part of this piece.
    pub(super) fn engrave(
        &self,
        li: usize,
        id: &str,
        wood: &[Polygon],
        wood_rings: &[&[[f64; 2]]],
        strip_end: Option<f64>,
    ) -> Vec<Polyline> {
        let mut engrave = self.label(li, id, wood, strip_end);
        if self.face_down(li) {
            self.mirror_label(&mut engrave);
        }
        if self.opts.glue_guide
            && let Some(next) = self.guide_of(li).and_then(|g| self.turned.get(g))
        {
            let guide = geom2d::rings(next);
            engrave.extend(clip_rings_inside(&self.grid, &guide, wood_rings));
        }
        engrave
    }

    /// Mirrors the label strokes `lines` (strip frame) across the middle of their bounding box,
    /// along the strip-frame axis that is the layer frame's x: the piece goes on the sheet mirrored
    /// in x, so the label reads right there and stays where it was placed.
    fn mirror_label(&self, lines: &mut [Polyline]) {
        let b = crate::layout::job::polylines_bbox(lines);
        // A quarter turn maps the layer frame's x onto the strip frame's v.
        let axis = (self.strip.quarter_turns % 2) as usize;
        let mid = 0.5 * (b[axis] + b[axis + 2]);
        for l in lines {
            for p in &mut l.points {
                p[axis] = 2.0 * mid - p[axis];
            }
        }
    }

    /// The cap height (mm) that `text` gets on `wood` (strip frame) when no strip takes it: 0 when
    /// it finds no room for [`Self::loose_label_min_mm`].
    pub(super) fn label_height_on(&self, text: &str, wood: &[Polygon]) -> f64 {
        let h = self.opts.label_height_mm;
        let min = self.loose_label_min_mm();
        label_box_on(&self.grid, wood, h, min).map_or(0.0, |bx| fitted_height(text, h, bx))
    }

    /// The label height (mm) a loose piece must have room for: [`LOOSE_LABEL_MIN_MM`], or the
    /// asked label height when that is smaller.
    pub(super) fn loose_label_min_mm(&self) -> f64 {
        LOOSE_LABEL_MIN_MM.min(self.opts.label_height_mm)
    }
}

/// The cap height (mm) `text` gets when fitted at most `h` mm high into the box `bx`
/// ([`fit_text`]); 0 for an empty text.
fn fitted_height(text: &str, h: f64, bx: [f64; 4]) -> f64 {
    let probe = crate::layout::labels::text_polylines(text, h, [0.0, 0.0]);
    let b = crate::layout::job::polylines_bbox(&probe);
    let (bw, bh) = (b[2] - b[0], b[3] - b[1]);
    if !(bw > 0.0 && bh > 0.0) {
        return 0.0;
    }
    h * ((bx[2] - bx[0]) / bw).min((bx[3] - bx[1]) / bh).min(1.0)
}

impl Builder<'_> {
    /// The label strokes of piece `id` of layer `li`; see [`Builder::engrave`].
    fn label(
        &self,
        li: usize,
        id: &str,
        wood: &[Polygon],
        strip_end: Option<f64>,
    ) -> Vec<Polyline> {
        let opts = self.opts;
        let grid = &self.grid;
        // A piece without the strip is a loose part of a layer whose strip piece names the model:
        // a short id (`12B` for `L012-B`) leaves room for a readable label on a small part.
        let text = if strip_end.is_some() {
            format!("{} {id}", self.name)
        } else {
            short_id(id)
        };
        if let Some(free_end) = strip_end {
            let (u_reg, v0, w) = (self.strip.u_reg_mm, self.strip.v0_mm, self.strip.width_mm);
            let margin = self.margin;
            // The strip's run up to this layer's wood is free of wood: the label goes there when
            // it fits at 60 % of its size or more.
            let label_h = opts.label_height_mm.min(w - 2.0 * margin);
            let strip_box = [
                u_reg + margin,
                v0 + margin,
                free_end - self.clearance,
                v0 + w - margin,
            ];
            let full = crate::layout::job::polylines_bbox(&crate::layout::labels::text_polylines(
                &text,
                label_h,
                [0.0, 0.0],
            ));
            if strip_box[2] - strip_box[0] >= 0.6 * (full[2] - full[0]) {
                return fit_text(&text, opts.label_height_mm, strip_box, true);
            }
        }
        // No room on a strip: engrave a face that gets glued to a neighbour, the one on the
        // engraved face first. A loose piece takes such a face only where its label stays
        // readable, else anywhere on its wood (which [`Self::label_height_on`] checked).
        let min_h = if strip_end.is_none() {
            self.loose_label_min_mm()
        } else {
            0.0
        };
        let readable = |bx: &[f64; 4]| fitted_height(&text, opts.label_height_mm, *bx) >= min_h;
        let mut spot = None;
        let order = if self.face_down(li) {
            [li.wrapping_sub(1), li + 1]
        } else {
            [li + 1, li.wrapping_sub(1)]
        };
        for nb in order {
            if let Some(n) = self.turned.get(nb) {
                let glued = geom2d::boolean(grid, wood, n, BoolOp::Intersection);
                spot = label_box_on(grid, &glued, opts.label_height_mm, min_h).filter(readable);
                if spot.is_some() {
                    break;
                }
            }
        }
        let spot = spot.or_else(|| label_box_on(grid, wood, opts.label_height_mm, 0.0));
        match spot {
            Some(bx) => fit_text(&text, opts.label_height_mm, bx, false),
            None => Vec::new(),
        }
    }
}

/// The short label of a loose piece: `L012-B` -> `12B`, `L003` -> `3`.
pub(super) fn short_id(id: &str) -> String {
    let rest = id.strip_prefix('L').unwrap_or(id);
    let (num, letter) = rest.split_once('-').unwrap_or((rest, ""));
    let num = num.trim_start_matches('0');
    format!("{}{letter}", if num.is_empty() { "0" } else { num })
}

/// The strokes of `text` scaled down (never up) to fit the box `[u0, v0, u1, v1]` and centred in it;
/// empty when the box is degenerate.
fn fit_text(text: &str, height_mm: f64, bx: [f64; 4], left_align: bool) -> Vec<Polyline> {
    let probe = crate::layout::labels::text_polylines(text, height_mm, [0.0, 0.0]);
    let b = crate::layout::job::polylines_bbox(&probe);
    let (bw, bh) = (b[2] - b[0], b[3] - b[1]);
    let (aw, ah) = (bx[2] - bx[0], bx[3] - bx[1]);
    if !(bw > 0.0 && bh > 0.0 && aw > 0.0 && ah > 0.0) {
        return Vec::new();
    }
    let s = (aw / bw).min(ah / bh).min(1.0);
    let lines = crate::layout::labels::text_polylines(text, height_mm * s, [0.0, 0.0]);
    let b = crate::layout::job::polylines_bbox(&lines);
    let (w, h) = (b[2] - b[0], b[3] - b[1]);
    let u = if left_align {
        bx[0]
    } else {
        0.5 * (bx[0] + bx[2] - w)
    };
    let t = [u - b[0], 0.5 * (bx[1] + bx[3] - h) - b[1]];
    lines
        .into_iter()
        .map(|l| Polyline {
            points: l
                .points
                .iter()
                .map(|p| [p[0] + t[0], p[1] + t[1]])
                .collect(),
            closed: false,
        })
        .collect()
}

/// A label box on the wood of `region` (e.g. a glued face): the widest horizontal span of the
/// region eroded by half the box height, so the whole box stays on wood. `None` if nothing fits.
fn label_box_on(grid: &Grid, region: &[Polygon], height_mm: f64, min_mm: f64) -> Option<[f64; 4]> {
    let mut h = height_mm;
    // Heights under `min_mm` are not worth the offset: the caller would not take them.
    for _ in 0..4 {
        if h < min_mm {
            return None;
        }
        // Text with descenders is about 1.45 cap heights tall; keep that band on wood.
        let half = 0.75 * h;
        let core = geom2d::inset(grid, region, half);
        let mut best: Option<(f64, [f64; 4])> = None;
        for p in &core {
            if let Some((x0, x1, y)) = widest_span(p, 16)
                && best.is_none_or(|(l, _)| x1 - x0 > l)
            {
                best = Some((x1 - x0, [x0, y - 0.7 * h, x1, y + 0.7 * h]));
            }
        }
        if let Some((len, bx)) = best
            && len > h
        {
            return Some(bx);
        }
        h *= 0.5;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loose_pieces_get_short_ids() {
        assert_eq!(short_id("L012-B"), "12B");
        assert_eq!(short_id("L000-AA"), "0AA");
        assert_eq!(short_id("L030"), "30");
    }

    #[test]
    fn fitted_text_stays_in_its_box() {
        let bx = [5.0, 2.0, 35.0, 8.0];
        let lines = fit_text("spot L012-B", 5.0, bx, true);
        assert!(!lines.is_empty());
        let b = crate::layout::job::polylines_bbox(&lines);
        assert!(
            b[0] >= bx[0] - 1e-9
                && b[2] <= bx[2] + 1e-9
                && b[1] >= bx[1] - 1e-9
                && b[3] <= bx[3] + 1e-9,
            "{b:?} outside {bx:?}"
        );
        assert!((b[0] - bx[0]).abs() < 1e-9, "left aligned");
        assert!(fit_text("x", 5.0, [0.0, 0.0, 0.0, 1.0], false).is_empty());
    }
}
