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

use crate::job::{Job, Operation, Sheet};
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

/// The drawing of one sheet.
pub fn sheet_drawing(sheet: &Sheet) -> Drawing {
    let mut d = Drawing::new();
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
    for &i in &crate::svg_out::cut_order(sheet) {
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

/// The DXF bytes of one sheet.
pub fn sheet_dxf(sheet: &Sheet) -> Result<Vec<u8>> {
    let mut buf = Vec::new();
    sheet_drawing(sheet)
        .save(&mut buf)
        .map_err(|e| Error::Invalid(format!("DXF of sheet {}: {e}", sheet.index)))?;
    Ok(buf)
}

/// Writes one sheet's DXF to `path` (atomically).
pub fn write_sheet_dxf(path: &Path, _job: &Job, sheet: &Sheet) -> Result<()> {
    crate::fsutil::write_atomic(path, &sheet_dxf(sheet)?)
}
