//! SVG output: one file per sheet, at physical size, for LightBurn and Inkscape.
//!
//! - `width`/`height` in mm and a viewBox in mm, so one user unit is one millimetre.
//! - The sheet frame is y-up; SVG is y-down: every point is written as `(x, height - y)`.
//! - Hairline strokes: `stroke-width="0.1"` (0.1 mm), no fill.
//! - One top-level group per operation (id = operation name, in cutting order: engrave, score,
//!   inner_cut, outer_cut), holding one group per part with id `<part id>-<operation>`; parts are
//!   listed deepest nest first, so a part is never cut from a slug that has already dropped out.
//! - Palette (LightBurn's default layer colours): see [`crate::output::style::PALETTE`].
//!
//! Coordinates are written with 3 decimals (1 µm) and no locale, so the output is deterministic.

use std::fmt::Write as _;
use std::path::Path;

use svg::Document;
use svg::node::element::{Group, Path as SvgPath, Title};

use crate::Result;
use crate::layout::job::{Job, Operation, Polyline, Sheet};
use crate::output::style::{colour_hex, cut_order};

/// A number with at most 3 decimals, trailing zeros removed (`12.5`, `3`, never `-0`).
pub fn fmt_mm(x: f64) -> String {
    let mut s = format!("{x:.3}");
    if s.contains('.') {
        while s.ends_with('0') {
            s.pop();
        }
        if s.ends_with('.') {
            s.pop();
        }
    }
    if s == "-0" {
        s = "0".into();
    }
    s
}

/// Characters allowed in an XML id; others become `_`.
pub fn xml_id(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

fn path_data(pl: &Polyline, height_mm: f64) -> String {
    let mut d = String::new();
    for (i, p) in pl.points.iter().enumerate() {
        let _ = write!(
            d,
            "{}{} {}",
            if i == 0 { "M" } else { " L" },
            fmt_mm(p[0]),
            fmt_mm(height_mm - p[1])
        );
    }
    if pl.closed {
        d.push_str(" Z");
    }
    d
}

/// The SVG text of one sheet.
pub fn sheet_svg(job: &Job, sheet: &Sheet) -> String {
    let (w, h) = (sheet.width_mm, sheet.height_mm);
    let mut doc = Document::new()
        .set("width", format!("{}mm", fmt_mm(w)))
        .set("height", format!("{}mm", fmt_mm(h)))
        .set("viewBox", format!("0 0 {} {}", fmt_mm(w), fmt_mm(h)))
        .add(Title::new(format!(
            "{} sheet {} ({} x {} mm, {})",
            job.name,
            sheet.index,
            fmt_mm(w),
            fmt_mm(h),
            job.material
        )));
    let order = cut_order(sheet);
    for op in Operation::ORDER {
        let mut g = Group::new()
            .set("id", op.name())
            .set("stroke", colour_hex(op))
            .set("stroke-width", "0.1")
            .set("fill", "none");
        for &i in &order {
            let part = &sheet.parts[i];
            let paths = part.paths(op);
            if paths.is_empty() {
                continue;
            }
            let mut pg = Group::new()
                .set("id", format!("{}-{}", xml_id(&part.id), op.name()))
                .set("class", "part");
            for pl in paths.iter().filter(|pl| pl.points.len() >= 2) {
                pg = pg.add(SvgPath::new().set("d", path_data(pl, h)));
            }
            g = g.add(pg);
        }
        doc = doc.add(g);
    }
    let mut s = doc.to_string();
    s.push('\n');
    s
}

/// Writes one sheet's SVG to `path` (atomically).
pub fn write_sheet_svg(path: &Path, job: &Job, sheet: &Sheet) -> Result<()> {
    crate::util::fsutil::write_atomic(path, sheet_svg(job, sheet).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::style::colour_rgb;

    #[test]
    fn numbers_are_short_and_stable() {
        assert_eq!(fmt_mm(12.5), "12.5");
        assert_eq!(fmt_mm(3.0), "3");
        assert_eq!(fmt_mm(-0.0001), "0");
        assert_eq!(fmt_mm(1.23456), "1.235");
        assert_eq!(colour_rgb(Operation::InnerCut), [0, 0xE0, 0]);
        assert_eq!(xml_id("L1 A/b"), "L1_A_b");
    }

    #[test]
    fn y_is_flipped() {
        let pl = Polyline {
            points: vec![[1.0, 0.0], [2.0, 10.0]],
            closed: false,
        };
        assert_eq!(path_data(&pl, 10.0), "M1 10 L2 0");
    }
}
