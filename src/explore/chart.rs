//! `explore.png`: the waterline sweep as a chart. Waterline (% of the height) runs along x, GM (mm)
//! up y. Each waterline's dot is the GM of the loading it needs, the first that works of plywood
//! alone (green), bolts (blue) and cast (orange), in that colour; a grey cross where nothing works.
//! A bar of the same colours runs along the bottom, and thin lines show each loading's own GM.

use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Stroke, Transform};

use crate::design::load::LoadKind;
use crate::explore::ExploreReport;
use crate::layout::labels::{text_polylines, text_width_mm};
use crate::{Error, Result};

/// Chart size (px).
const W: f32 = 900.0;
const H: f32 = 520.0;
/// Plot area (px).
const X0: f32 = 70.0;
const X1: f32 = W - 20.0;
const Y0: f32 = 50.0;
const Y1: f32 = H - 80.0;
/// Feasibility bar under the plot (px).
const BAR_Y: f32 = H - 58.0;
const BAR_H: f32 = 14.0;

/// Colour of a loading (`None`: nothing works).
fn colour(load: Option<LoadKind>) -> Color {
    match load {
        Some(LoadKind::None) | Some(LoadKind::Auto) => Color::from_rgba8(30, 150, 60, 255),
        Some(LoadKind::Bolts) => Color::from_rgba8(40, 90, 210, 255),
        Some(LoadKind::Cast) => Color::from_rgba8(230, 130, 20, 255),
        None => Color::from_rgba8(150, 150, 150, 255),
    }
}

/// The PNG of the sweep.
pub fn explore_png(r: &ExploreReport) -> Result<Vec<u8>> {
    let mut pm = Pixmap::new(W as u32, H as u32)
        .ok_or_else(|| Error::Invalid("cannot allocate the explore chart".into()))?;
    pm.fill(Color::WHITE);
    let gms: Vec<f64> = r
        .waterlines
        .iter()
        .flat_map(|w| [w.gm_plywood_mm, w.gm_bolts_mm, w.gm_cast_mm])
        .flatten()
        .collect();
    let gmax = gms.iter().copied().fold(1.0, f64::max) * 1.1;
    let gmin = gms.iter().copied().fold(0.0, f64::min) * 1.1;
    let px = |pct: f64| X0 + (X1 - X0) * (pct / 100.0) as f32;
    let py = |gm: f64| Y1 - (Y1 - Y0) * ((gm - gmin) / (gmax - gmin)) as f32;
    let grey = Color::from_rgba8(210, 210, 210, 255);
    let ink = Color::BLACK;
    for pct in (0..=100).step_by(10) {
        let x = px(pct as f64);
        line(&mut pm, &[(x, Y0), (x, Y1)], grey, 1.0);
        text(&mut pm, &format!("{pct}"), (x, Y1 + 16.0), 9.0, ink, true);
    }
    let step = nice_step((gmax - gmin) / 6.0);
    let mut g = (gmin / step).ceil() * step;
    while g <= gmax {
        let y = py(g);
        line(&mut pm, &[(X0, y), (X1, y)], grey, 1.0);
        text(
            &mut pm,
            &trim(g),
            (X0 - 8.0 - width(&trim(g), 9.0), y + 4.5),
            9.0,
            ink,
            false,
        );
        g += step;
    }
    line(&mut pm, &[(X0, py(0.0)), (X1, py(0.0))], ink, 1.0);
    line(&mut pm, &[(X0, Y0), (X0, Y1)], ink, 1.0);
    for (kind, get) in [
        (LoadKind::None, 0usize),
        (LoadKind::Bolts, 1),
        (LoadKind::Cast, 2),
    ] {
        let mut run: Vec<(f32, f32)> = Vec::new();
        for w in &r.waterlines {
            match [w.gm_plywood_mm, w.gm_bolts_mm, w.gm_cast_mm][get] {
                Some(gm) => run.push((px(w.waterline_pct), py(gm))),
                None => line(&mut pm, &std::mem::take(&mut run), colour(Some(kind)), 1.0),
            }
        }
        line(&mut pm, &run, colour(Some(kind)), 1.0);
    }
    // Each waterline's cell spans half the gap to its neighbours, clipped to the sweep.
    let pcts: Vec<f64> = r.waterlines.iter().map(|w| w.waterline_pct).collect();
    let cell = |i: usize| {
        let lo = if i == 0 {
            pcts[0]
        } else {
            (pcts[i - 1] + pcts[i]) / 2.0
        };
        let hi = if i + 1 == pcts.len() {
            pcts[i]
        } else {
            (pcts[i] + pcts[i + 1]) / 2.0
        };
        // A sweep of one waterline still shows a cell.
        let (lo, hi) = if hi - lo < 1.0 {
            (pcts[i] - 0.5, pcts[i] + 0.5)
        } else {
            (lo, hi)
        };
        (px(lo), px(hi))
    };
    for (i, w) in r.waterlines.iter().enumerate() {
        let (x, c) = (px(w.waterline_pct), colour(w.load));
        match w.needed_gm_mm() {
            Some(gm) => dot(&mut pm, (x, py(gm)), 5.0, c),
            None => {
                let y = py(0.0);
                line(&mut pm, &[(x - 5.0, y - 5.0), (x + 5.0, y + 5.0)], c, 2.0);
                line(&mut pm, &[(x - 5.0, y + 5.0), (x + 5.0, y - 5.0)], c, 2.0);
            }
        }
        let (x0, x1) = cell(i);
        rect(&mut pm, x0, BAR_Y, x1 - x0, BAR_H, c);
    }
    text(
        &mut pm,
        "waterline, % of the height",
        (X0, H - 22.0),
        10.0,
        ink,
        false,
    );
    text(&mut pm, "GM, mm", (8.0, Y0 - 14.0), 10.0, ink, false);
    let mut lx = X0 + 140.0;
    for (name, load) in [
        ("plywood alone", Some(LoadKind::None)),
        ("bolts", Some(LoadKind::Bolts)),
        ("cast", Some(LoadKind::Cast)),
        ("nothing works", None),
    ] {
        dot(&mut pm, (lx, Y0 - 18.0), 5.0, colour(load));
        text(&mut pm, name, (lx + 10.0, Y0 - 13.5), 10.0, ink, false);
        lx += 30.0 + width(name, 10.0);
    }
    pm.encode_png()
        .map_err(|e| Error::Invalid(format!("cannot encode the explore chart: {e}")))
}

/// A round step near `raw`: 1, 2 or 5 times a power of ten.
fn nice_step(raw: f64) -> f64 {
    let p = 10f64.powf(raw.max(1e-9).log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|k| k * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p)
}

/// A tick value without needless decimals.
fn trim(v: f64) -> String {
    let s = format!("{:.2}", if v.abs() < 1e-9 { 0.0 } else { v });
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Width of `s` in px at cap height `h_px`.
fn width(s: &str, h_px: f32) -> f32 {
    text_width_mm(s, f64::from(h_px)) as f32
}

/// `s` in single strokes, cap height `h_px`, from its baseline's left end (or centred).
fn text(pm: &mut Pixmap, s: &str, at: (f32, f32), h_px: f32, c: Color, centred: bool) {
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

fn paint(c: Color) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(c);
    p.anti_alias = true;
    p
}

/// A polyline through `pts`, `width_px` wide.
fn line(pm: &mut Pixmap, pts: &[(f32, f32)], c: Color, width_px: f32) {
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
fn dot(pm: &mut Pixmap, at: (f32, f32), r: f32, c: Color) {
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
fn rect(pm: &mut Pixmap, x: f32, y: f32, w: f32, h: f32, c: Color) {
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
