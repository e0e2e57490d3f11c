//! Single-stroke text as polylines (mm) for engraved labels, from the Hershey "Roman simplex" font.
//!
//! The laser follows each stroke once, so labels engrave fast and cleanly. The font data comes from
//! the vector-text-hershey crate; its acknowledgement ships in `THIRD-PARTY.md`.
//!
//! Frame: text runs along +x from `origin` (the left end of the baseline), y up, like the sheet and
//! layer frames. `height_mm` is the cap height (the height of "H").

use vector_text_core::Renderer;
use vector_text_hershey::{HersheyFont, HersheyRenderer};

use crate::layout::job::Polyline;

/// Hershey Roman simplex: capitals rise from y = 9 (baseline) to y = -12 (y down), 21 font units.
const CAP_UNITS: f64 = 21.0;
const BASELINE_UNITS: f64 = 9.0;

/// The strokes of `text` (mm): one open polyline per pen-down run. Characters outside Latin-1 or
/// without a glyph are skipped.
pub fn text_polylines(text: &str, height_mm: f64, origin: [f64; 2]) -> Vec<Polyline> {
    let s = height_mm / CAP_UNITS;
    let mut out: Vec<Polyline> = Vec::new();
    let mut current: Vec<[f64; 2]> = Vec::new();
    for p in HersheyRenderer::render_text(text, HersheyFont::Romans) {
        let q = [
            origin[0] + f64::from(p.x) * s,
            origin[1] + (BASELINE_UNITS - f64::from(p.y)) * s,
        ];
        if !p.pen {
            flush(&mut out, &mut current);
        }
        current.push(q);
    }
    flush(&mut out, &mut current);
    out
}

fn flush(out: &mut Vec<Polyline>, current: &mut Vec<[f64; 2]>) {
    if current.len() >= 2 {
        out.push(Polyline {
            points: std::mem::take(current),
            closed: false,
        });
    } else {
        current.clear();
    }
}

/// Advance width (mm) of `text` at cap height `height_mm`: where the next character would start.
pub fn text_width_mm(text: &str, height_mm: f64) -> f64 {
    // The renderer does not report its pen position; a trailing "I" shows it: the offset of its
    // strokes against an "I" rendered alone is the advance of `text`.
    let probe = HersheyRenderer::render_text("I", HersheyFont::Romans);
    let with = HersheyRenderer::render_text(&format!("{text}I"), HersheyFont::Romans);
    if probe.is_empty() || with.len() < probe.len() {
        return 0.0;
    }
    let last = &with[with.len() - probe.len()];
    f64::from(last.x - probe[0].x) * height_mm / CAP_UNITS
}

/// The label engraved on a part: model name, layer number and part letter, e.g. `spot 12A`.
pub fn part_label(model: &str, layer: usize, part_letter: char) -> String {
    format!("{model} {layer}{part_letter}")
}

/// The strokes of `text` centred on `centre` (mm), at cap height `height_mm`.
pub fn centred_text(text: &str, height_mm: f64, centre: [f64; 2]) -> Vec<Polyline> {
    let w = text_width_mm(text, height_mm);
    text_polylines(
        text,
        height_mm,
        [centre[0] - 0.5 * w, centre[1] - 0.5 * height_mm],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capital_h_has_the_requested_height_and_three_strokes() {
        let h = text_polylines("H", 5.0, [10.0, 20.0]);
        assert_eq!(h.len(), 3, "two stems and a bar");
        let b = crate::layout::job::polylines_bbox(&h);
        assert!((b[1] - 20.0).abs() < 1e-9, "sits on the baseline: {b:?}");
        assert!((b[3] - b[1] - 5.0).abs() < 0.3, "cap height 5 mm: {b:?}");
        assert!(h.iter().all(|l| !l.closed));
    }

    #[test]
    fn width_grows_with_text_and_centring_centres() {
        let w1 = text_width_mm("L1", 4.0);
        let w2 = text_width_mm("L12A", 4.0);
        assert!(w1 > 2.0 && w2 > w1 + 4.0, "{w1} {w2}");
        let b = crate::layout::job::polylines_bbox(&centred_text("L12A", 4.0, [50.0, 50.0]));
        assert!(((b[0] + b[2]) / 2.0 - 50.0).abs() < 1.0, "{b:?}");
        assert!(((b[1] + b[3]) / 2.0 - 50.0).abs() < 0.5, "{b:?}");
        assert_eq!(part_label("spot", 12, 'A'), "spot 12A");
    }
}
