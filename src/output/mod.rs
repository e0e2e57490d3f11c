//! The output wing: a [`Job`] becomes the files a laser owner opens or imports.
//!
//! In: a [`Job`] (sheets of parts, paths in the sheet frame, mm). Out: per sheet an SVG at
//! physical size ([`svg`]), a DXF R2000 in millimetres ([`dxf`]) and a PNG preview ([`png`]), plus
//! the overview PNG of the layers. The writers share only [`style`] (colours, cutting order, file
//! names); [`plot`] holds the drawing helpers of the PNG charts of explore and verify;
//! [`write_sheet_outputs`] is the one place that writes all three for every sheet.

pub mod dxf;
pub mod plot;
pub mod png;
pub mod style;
pub mod svg;

use std::path::{Path, PathBuf};

use crate::Result;
use crate::layout::job::Job;
use crate::output::style::sheet_file_stem;

/// Writes `<stem>.svg`, `<stem>.dxf` and `<stem>.png` (preview at `png_px_per_mm`) for every sheet
/// of `job` into `dir` (see [`sheet_file_stem`]); returns the paths written, sheet by sheet.
pub fn write_sheet_outputs(dir: &Path, job: &Job, png_px_per_mm: f64) -> Result<Vec<PathBuf>> {
    use rayon::prelude::*;
    // Sheets are independent files: written side by side, reported (and failing) in sheet order.
    let per_sheet: Vec<Result<[PathBuf; 3]>> = job
        .sheets
        .par_iter()
        .map(|sheet| {
            let stem = sheet_file_stem(job, sheet);
            let svg = dir.join(format!("{stem}.svg"));
            svg::write_sheet_svg(&svg, job, sheet)?;
            let dxf = dir.join(format!("{stem}.dxf"));
            dxf::write_sheet_dxf(&dxf, job, sheet)?;
            let png = dir.join(format!("{stem}.png"));
            png::write_sheet_png(&png, job, sheet, png_px_per_mm)?;
            Ok([svg, dxf, png])
        })
        .collect();
    let mut written = Vec::new();
    for files in per_sheet {
        written.extend(files?);
    }
    Ok(written)
}
