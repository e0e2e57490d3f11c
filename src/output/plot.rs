//! Drawing helpers shared by the PNG charts (explore.png, gz.png): strokes, dots, bars,
//! single-stroke text in pixels, and round tick steps.

use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Stroke, Transform};

use crate::layout::labels::{text_polylines, text_width_mm};

/// A round step near `raw`: 1, 2 or 5 times a power of ten.
pub(crate) fn nice_step(raw: f64) -> f64 {
    let p = 10f64.powf(raw.max(1e-9).log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|k| k * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p)
}

/// A tick value without needless decimals.
pub(crate) fn trim(v: f64) -> String {
    let s = format!("{:.2}", if v.abs() < 1e-9 { 0.0 } else { v });
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Width of `s` in px at cap height `h_px`.
pub(crate) fn width(s: &str, h_px: f32) -> f32 {
    text_width_mm(s, f64::from(h_px)) as f32
}

/// `s` in single strokes, cap height `h_px`, from its baseline's left end (or centred).
pub(crate) fn text(pm: &mut Pixmap, s: &str, at: (f32, f32), h_px: f32, c: Color, centred: bool) {
    let x = if centred {
        at.0 - width(s, h_px) / 2.0
    } else {
        at.0
    };
    for pl in text_polylines(s, f64::from(h_px), [0.0, 0.0]) {
        let pts: Vec<(f32, f32)> = pl
            .points
            .iter()
            .map(|p| (x + p[0] as f32, at.1 - p[1] as f32))
            .collect();
        line(pm, &pts, c, 1.2);
    }
}

/// An anti-aliased paint of colour `c`.
pub(crate) fn paint(c: Color) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(c);
    p.anti_alias = true;
    p
}

/// A polyline through `pts`, `width_px` wide.
pub(crate) fn line(pm: &mut Pixmap, pts: &[(f32, f32)], c: Color, width_px: f32) {
    if pts.len() < 2 {
        return;
    }
    let mut pb = PathBuilder::new();
    pb.move_to(pts[0].0, pts[0].1);
    for &(x, y) in &pts[1..] {
        pb.line_to(x, y);
    }
    if let Some(path) = pb.finish() {
        let stroke = Stroke {
            width: width_px,
            ..Stroke::default()
        };
        pm.stroke_path(&path, &paint(c), &stroke, Transform::identity(), None);
    }
}

/// A filled disc.
pub(crate) fn dot(pm: &mut Pixmap, at: (f32, f32), r: f32, c: Color) {
    if let Some(path) = PathBuilder::from_circle(at.0, at.1, r) {
        pm.fill_path(
            &path,
            &paint(c),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
    }
}

/// A filled rectangle.
pub(crate) fn rect(pm: &mut Pixmap, x: f32, y: f32, w: f32, h: f32, c: Color) {
    if let Some(r) = tiny_skia::Rect::from_xywh(x, y, w, h) {
        pm.fill_rect(r, &paint(c), Transform::identity(), None);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round() {
        assert_eq!(nice_step(0.7), 1.0);
        assert_eq!(nice_step(1.3), 2.0);
        assert_eq!(nice_step(3.0), 5.0);
        assert_eq!(nice_step(12.0), 20.0);
        assert_eq!(trim(2.50), "2.5");
        assert_eq!(trim(-0.0), "0");
        assert_eq!(trim(10.0), "10");
    }
}
