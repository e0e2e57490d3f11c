//! PNG previews with tiny-skia: one image per sheet, and an overview of all layers side by side.
//!
//! Sheet previews: the sheet in light grey, each part filled in a wood colour (holes left open),
//! every path stroked in its operation's colour (the SVG palette), and the part id drawn in
//! single-stroke text at the roomiest point of the part. Images are y-down, so y is flipped.

use std::path::Path;

use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Stroke, Transform};

use crate::layout::job::{Job, JobPart, Operation, Polyline, Sheet};
use crate::util::geom2d::{Polygon, point_segment_distance, ring_contains};
use crate::{Error, Result};

/// Default preview resolution (pixels per mm).
pub const DEFAULT_PX_PER_MM: f64 = 2.0;
/// Largest image side (pixels); bigger drawings are scaled down to fit.
pub const MAX_SIDE_PX: f64 = 8192.0;

const WOOD: [u8; 3] = [0xE8, 0xC9, 0x9A];
const SHEET: [u8; 3] = [0xF2, 0xF2, 0xF2];
const INK: [u8; 3] = [0x30, 0x20, 0x10];

/// Maps mm (y up) to pixels (y down).
#[derive(Clone, Copy)]
struct View {
    scale: f64,
    height_px: f64,
    offset: [f64; 2],
}

impl View {
    fn px(&self, p: [f64; 2]) -> (f32, f32) {
        (
            ((p[0] + self.offset[0]) * self.scale) as f32,
            (self.height_px - (p[1] + self.offset[1]) * self.scale) as f32,
        )
    }
}

fn paint(rgb: [u8; 3]) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(rgb[0], rgb[1], rgb[2], 255);
    p.anti_alias = true;
    p
}

fn add_path(pb: &mut PathBuilder, pts: &[[f64; 2]], closed: bool, v: View) {
    for (i, p) in pts.iter().enumerate() {
        let (x, y) = v.px(*p);
        if i == 0 {
            pb.move_to(x, y);
        } else {
            pb.line_to(x, y);
        }
    }
    if closed {
        pb.close();
    }
}

fn fill_rings(pm: &mut Pixmap, rings: &[&[[f64; 2]]], rgb: [u8; 3], v: View) {
    let mut pb = PathBuilder::new();
    for r in rings.iter().filter(|r| r.len() >= 3) {
        add_path(&mut pb, r, true, v);
    }
    if let Some(path) = pb.finish() {
        pm.fill_path(
            &path,
            &paint(rgb),
            FillRule::EvenOdd,
            Transform::identity(),
            None,
        );
    }
}

fn stroke_lines(pm: &mut Pixmap, lines: &[Polyline], rgb: [u8; 3], width_px: f32, v: View) {
    let mut pb = PathBuilder::new();
    for l in lines.iter().filter(|l| l.points.len() >= 2) {
        add_path(&mut pb, &l.points, l.closed, v);
    }
    if let Some(path) = pb.finish() {
        let stroke = Stroke {
            width: width_px,
            ..Default::default()
        };
        pm.stroke_path(&path, &paint(rgb), &stroke, Transform::identity(), None);
    }
}

/// The roomiest of a grid of points inside the material (outer minus holes) and its clearance (mm).
fn label_spot(outer: &[&[[f64; 2]]], holes: &[&[[f64; 2]]]) -> Option<([f64; 2], f64)> {
    let all: Vec<&[[f64; 2]]> = outer.iter().chain(holes).copied().collect();
    let pts = outer.iter().flat_map(|r| r.iter());
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in pts {
        b = [
            b[0].min(p[0]),
            b[1].min(p[1]),
            b[2].max(p[0]),
            b[3].max(p[1]),
        ];
    }
    if !b[0].is_finite() {
        return None;
    }
    let n = 24;
    let mut best: Option<([f64; 2], f64)> = None;
    for i in 0..n {
        for j in 0..n {
            let p = [
                b[0] + (b[2] - b[0]) * (i as f64 + 0.5) / n as f64,
                b[1] + (b[3] - b[1]) * (j as f64 + 0.5) / n as f64,
            ];
            let inside = outer.iter().any(|r| ring_contains(r, p))
                && !holes.iter().any(|r| ring_contains(r, p));
            if !inside {
                continue;
            }
            let mut d = f64::INFINITY;
            for r in &all {
                for k in 0..r.len() {
                    d = d.min(point_segment_distance(p, r[k], r[(k + 1) % r.len()]));
                }
            }
            if best.is_none_or(|(_, bd)| d > bd) {
                best = Some((p, d));
            }
        }
    }
    best
}

fn draw_label(pm: &mut Pixmap, text: &str, centre: [f64; 2], height_mm: f64, v: View) {
    let lines = crate::layout::labels::centred_text(text, height_mm, centre);
    let w = (height_mm * v.scale / 8.0).max(1.0) as f32;
    stroke_lines(pm, &lines, INK, w, v);
}

fn draw_part(pm: &mut Pixmap, part: &JobPart, v: View) {
    let outer: Vec<&[[f64; 2]]> = part.outer.iter().map(|l| l.points.as_slice()).collect();
    let holes: Vec<&[[f64; 2]]> = part.inner.iter().map(|l| l.points.as_slice()).collect();
    let rings: Vec<&[[f64; 2]]> = outer.iter().chain(&holes).copied().collect();
    fill_rings(pm, &rings, WOOD, v);
    for op in Operation::ORDER {
        let w = if matches!(op, Operation::OuterCut | Operation::InnerCut) {
            1.5
        } else {
            1.0
        };
        stroke_lines(
            pm,
            part.paths(op),
            crate::output::style::colour_rgb(op),
            w,
            v,
        );
    }
    if let Some((c, clearance)) = label_spot(&outer, &holes) {
        // Fit the text within about five clearances of length, so it stays mostly on the part.
        let per_mm = crate::layout::labels::text_width_mm(&part.id, 1.0).max(1e-9);
        let h = (1.2 * clearance).min(8.0).min(5.0 * clearance / per_mm);
        if h * v.scale >= 4.0 {
            draw_label(pm, &part.id, c, h, v);
        }
    }
}

fn new_pixmap(w_mm: f64, h_mm: f64, px_per_mm: f64) -> Result<(Pixmap, f64)> {
    if !(px_per_mm.is_finite() && px_per_mm > 0.0 && w_mm > 0.0 && h_mm > 0.0) {
        return Err(Error::Invalid(format!(
            "preview of {w_mm} x {h_mm} mm at {px_per_mm} px/mm: sizes and resolution must be > 0"
        )));
    }
    let scale = px_per_mm.min(MAX_SIDE_PX / w_mm.max(h_mm));
    let (wp, hp) = ((w_mm * scale).ceil() as u32, (h_mm * scale).ceil() as u32);
    let pm = Pixmap::new(wp.max(1), hp.max(1))
        .ok_or_else(|| Error::Invalid(format!("preview {wp} x {hp} px cannot be allocated")))?;
    Ok((pm, scale))
}

fn encode(pm: &Pixmap, what: &str) -> Result<Vec<u8>> {
    pm.encode_png()
        .map_err(|e| Error::Invalid(format!("{what}: PNG encoding failed: {e}")))
}

/// Pixel size `(width, height)` of a sheet preview at `px_per_mm`.
pub fn sheet_png_size(sheet: &Sheet, px_per_mm: f64) -> (u32, u32) {
    let scale = px_per_mm.min(MAX_SIDE_PX / sheet.width_mm.max(sheet.height_mm));
    (
        (sheet.width_mm * scale).ceil() as u32,
        (sheet.height_mm * scale).ceil() as u32,
    )
}

/// PNG bytes of one sheet's preview at `px_per_mm`.
pub fn sheet_png(sheet: &Sheet, px_per_mm: f64) -> Result<Vec<u8>> {
    let (mut pm, scale) = new_pixmap(sheet.width_mm, sheet.height_mm, px_per_mm)?;
    pm.fill(Color::from_rgba8(SHEET[0], SHEET[1], SHEET[2], 255));
    let v = View {
        scale,
        height_px: f64::from(pm.height()),
        offset: [0.0, 0.0],
    };
    for part in &sheet.parts {
        draw_part(&mut pm, part, v);
    }
    encode(&pm, &format!("sheet {}", sheet.index))
}

/// Writes one sheet's preview to `path` (atomically).
pub fn write_sheet_png(path: &Path, _job: &Job, sheet: &Sheet, px_per_mm: f64) -> Result<()> {
    crate::util::fsutil::write_atomic(path, &sheet_png(sheet, px_per_mm)?)
}

/// One layer of the overview: its label and its polygons in the layer plane (mm).
#[derive(Debug, Clone, PartialEq)]
pub struct OverviewLayer {
    /// Text drawn under the layer, e.g. `12`.
    pub label: String,
    /// The layer's parts (mm, layer-plane frame).
    pub polygons: Vec<Polygon>,
}

/// PNG bytes of all layers side by side in a grid (row-major from the top left, first layer first),
/// each labelled, at `px_per_mm` (scaled down if the image would exceed [`MAX_SIDE_PX`]).
pub fn overview_png(layers: &[OverviewLayer], px_per_mm: f64) -> Result<Vec<u8>> {
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in layers
        .iter()
        .flat_map(|l| &l.polygons)
        .flat_map(|p| &p.outer)
    {
        b = [
            b[0].min(p[0]),
            b[1].min(p[1]),
            b[2].max(p[0]),
            b[3].max(p[1]),
        ];
    }
    if layers.is_empty() || !b[0].is_finite() {
        return Err(Error::Invalid("overview: no layer has any polygon".into()));
    }
    // Every cell has the union bbox of all layers, so layers keep their common registration.
    let label_h = 8.0;
    let gap = 10.0;
    let (cw, ch) = (b[2] - b[0] + gap, b[3] - b[1] + gap + label_h * 1.5);
    let cols = (layers.len() as f64).sqrt().ceil() as usize;
    let rows = layers.len().div_ceil(cols);
    let (w_mm, h_mm) = (cols as f64 * cw + gap, rows as f64 * ch + gap);
    let (mut pm, scale) = new_pixmap(w_mm, h_mm, px_per_mm)?;
    pm.fill(Color::from_rgba8(255, 255, 255, 255));
    let height_px = f64::from(pm.height());
    for (k, layer) in layers.iter().enumerate() {
        let (c, r) = (k % cols, k / cols);
        // Cell's lower-left corner in the image's mm frame (y up from the image bottom).
        let x0 = gap + c as f64 * cw;
        let y0 = h_mm - (r as f64 + 1.0) * ch;
        let v = View {
            scale,
            height_px,
            offset: [x0 - b[0], y0 + label_h * 1.5 - b[1]],
        };
        for poly in &layer.polygons {
            let rings: Vec<&[[f64; 2]]> = std::iter::once(poly.outer.as_slice())
                .chain(poly.holes.iter().map(|h| h.as_slice()))
                .collect();
            fill_rings(&mut pm, &rings, WOOD, v);
            let lines: Vec<Polyline> = rings
                .iter()
                .map(|r| Polyline {
                    points: r.to_vec(),
                    closed: true,
                })
                .collect();
            stroke_lines(&mut pm, &lines, INK, 1.0, v);
        }
        let centre = [0.5 * (b[0] + b[2]), b[1] - 0.9 * label_h];
        draw_label(&mut pm, &layer.label, centre, label_h.min(0.8 * ch), v);
    }
    encode(&pm, "overview")
}

/// Writes the overview to `path` (atomically).
pub fn write_overview_png(path: &Path, layers: &[OverviewLayer], px_per_mm: f64) -> Result<()> {
    crate::util::fsutil::write_atomic(path, &overview_png(layers, px_per_mm)?)
}
