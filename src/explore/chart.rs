//! `explore.png`: the waterline sweep as a chart. Waterline (% of the height) runs along x, GM (mm)
//! up y. Each waterline's dot is the GM of the loading it needs, the first that works of plywood
//! alone (green), bolts (blue) and cast (orange), in that colour; a grey cross where nothing works.
//! A bar of the same colours runs along the bottom, and thin lines show each loading's own GM.

use tiny_skia::{Color, Pixmap};

use crate::design::load::LoadKind;
use crate::explore::ExploreReport;
use crate::output::plot::{dot, line, nice_step, rect, text, trim, width};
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
