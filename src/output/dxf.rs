//! DXF output: one file per sheet, AutoCAD R2000 (AC1015), millimetres, one layer per operation.
//!
//! The dxf crate defaults to R12, which has no LWPOLYLINE and silently drops them; we set R2000.
//! Header: `$INSUNITS` = 4 (millimetres), `$MEASUREMENT` = 1 (metric). Layers are named after the
//! operations (`engrave`, `score`, `inner_cut`, `outer_cut`) and coloured like the SVG palette
//! (ACI 5 blue, 30 orange, 3 green, 1 red). Closed paths are closed LWPOLYLINEs; engraved strokes
//! are open ones. Coordinates are the sheet frame (y up, as DXF), so nothing is flipped.

use std::path::Path;

use dxf::entities::{Entity, EntityType, LwPolyline};
use dxf::enums::{AcadVersion, DrawingUnits, Units};
use dxf::tables::Layer;
use dxf::{Color, Drawing, LwPolylineVertex};

use crate::layout::job::{Job, Operation, Sheet};
use crate::{Error, Result};

/// AutoCAD colour index of an operation's layer.
pub fn layer_aci(op: Operation) -> u8 {
    match op {
        Operation::OuterCut => 1,
        Operation::InnerCut => 3,
        Operation::Engrave => 5,
        Operation::Score => 30,
    }
}

/// A fixed wall-clock time (2000-01-01 12:00) for the header dates, so files do not change with
/// the clock or the time zone.
fn fixed_local_time() -> chrono::DateTime<chrono::Local> {
    use chrono::TimeZone;
    let naive = chrono::NaiveDate::from_ymd_opt(2000, 1, 1)
        .and_then(|d| d.and_hms_opt(12, 0, 0))
        .unwrap_or_default();
    chrono::Local
        .from_local_datetime(&naive)
        .earliest()
        .unwrap_or_else(|| chrono::Local.timestamp_opt(946_728_000, 0).unwrap())
}

/// A stable GUID for a sheet (FNV-1a of job name and sheet number), in place of the crate's
/// random ones.
fn sheet_guid(job_name: &str, sheet: usize, salt: u8) -> uuid::Uuid {
    let mut h: u128 = 0x6c62_272e_07bb_0142_62b8_2175_6295_c58d;
    for b in job_name.bytes().chain(sheet.to_le_bytes()).chain([salt]) {
        h ^= u128::from(b);
        h = h.wrapping_mul(0x0000_0000_0100_0000_0000_0000_0000_013B);
    }
    uuid::Uuid::from_u128(h)
}

/// The drawing of one sheet of the job called `job_name`.
pub fn sheet_drawing(job_name: &str, sheet: &Sheet) -> Drawing {
    let mut d = Drawing::new();
    // The crate stamps the current time and random GUIDs; fixed values keep output reproducible.
    let t = fixed_local_time();
    d.header.creation_date = t;
    d.header.update_date = t;
    d.header.creation_date_universal = t.with_timezone(&chrono::Utc);
    d.header.update_date_universal = t.with_timezone(&chrono::Utc);
    d.header.time_in_drawing = std::time::Duration::ZERO;
    d.header.user_elapsed_timer = std::time::Duration::ZERO;
    d.header.fingerprint_guid = sheet_guid(job_name, sheet.index, 0);
    d.header.version_guid = sheet_guid(job_name, sheet.index, 1);
    d.header.version = AcadVersion::R2000;
    d.header.default_drawing_units = Units::Millimeters;
    d.header.drawing_units = DrawingUnits::Metric;
    for op in Operation::ORDER {
        d.add_layer(Layer {
            name: op.name().to_string(),
            color: Color::from_index(layer_aci(op)),
            ..Default::default()
        });
    }
    for &i in &crate::output::style::cut_order(sheet) {
        let part = &sheet.parts[i];
        for op in Operation::ORDER {
            for pl in part.paths(op).iter().filter(|pl| pl.points.len() >= 2) {
                let mut lw = LwPolyline {
                    vertices: pl
                        .points
                        .iter()
                        .map(|p| LwPolylineVertex {
                            x: p[0],
                            y: p[1],
                            ..Default::default()
                        })
                        .collect(),
                    ..Default::default()
                };
                lw.set_is_closed(pl.closed);
                let mut e = Entity::new(EntityType::LwPolyline(lw));
                e.common.layer = op.name().to_string();
                d.add_entity(e);
            }
        }
    }
    d
}

/// The DXF bytes of one sheet of the job called `job_name`.
pub fn sheet_dxf(job_name: &str, sheet: &Sheet) -> Result<Vec<u8>> {
    let mut buf = Vec::new();
    sheet_drawing(job_name, sheet)
        .save(&mut buf)
        .map_err(|e| Error::Invalid(format!("DXF of sheet {}: {e}", sheet.index)))?;
    Ok(buf)
}

/// Writes one sheet's DXF to `path` (atomically).
pub fn write_sheet_dxf(path: &Path, job: &Job, sheet: &Sheet) -> Result<()> {
    crate::util::fsutil::write_atomic(path, &sheet_dxf(&job.name, sheet)?)
}
