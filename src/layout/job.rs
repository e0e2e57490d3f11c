//! The job: every path the laser follows, per sheet, grouped by part and operation.
//!
//! Coordinates are in the *sheet frame*: millimetres, origin at the sheet's lower-left corner, x to
//! the right, y up. Machine frames (origin corner, bed offset) are applied only by the G-code writer.
//! This is the one value the layout stage hands to the output writers (SVG, DXF, PNG, G-code).

use serde::{Deserialize, Serialize};

use crate::util::geom2d::{Polygon, Ring};

/// What the laser does along a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Operation {
    /// Engraved text and glue guides: low power, never through.
    Engrave,
    /// Score lines (where struts and strips meet a part): marked, not cut through.
    Score,
    /// Through cuts of holes and cut-outs inside a part.
    InnerCut,
    /// The through cut of a part's outline.
    OuterCut,
}

impl Operation {
    /// All operations in the order a part is processed: engrave, score, inner cuts, outer cut.
    pub const ORDER: [Operation; 4] = [
        Operation::Engrave,
        Operation::Score,
        Operation::InnerCut,
        Operation::OuterCut,
    ];

    /// Short lowercase name, used for layer names and ids.
    pub fn name(self) -> &'static str {
        match self {
            Operation::Engrave => "engrave",
            Operation::Score => "score",
            Operation::InnerCut => "inner_cut",
            Operation::OuterCut => "outer_cut",
        }
    }
}

/// A polyline in the sheet frame (mm). A closed one returns to its first point implicitly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Polyline {
    /// Vertices (mm, sheet frame).
    pub points: Vec<[f64; 2]>,
    /// Whether the path closes back to its first point.
    pub closed: bool,
}

/// Length (mm) of the path through `points`, with the closing segment when `closed`.
pub fn path_length_mm(points: &[[f64; 2]], closed: bool) -> f64 {
    let n = points.len();
    if n < 2 {
        return 0.0;
    }
    let seg = |a: [f64; 2], b: [f64; 2]| ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    let open: f64 = points.windows(2).map(|w| seg(w[0], w[1])).sum();
    if closed {
        open + seg(points[n - 1], points[0])
    } else {
        open
    }
}

impl Polyline {
    /// Length of the path (mm), including the closing segment when closed.
    pub fn length_mm(&self) -> f64 {
        path_length_mm(&self.points, self.closed)
    }
}

/// Bounding box `[min_x, min_y, max_x, max_y]` (mm) of polylines; infinite (empty) for none.
pub fn polylines_bbox(ls: &[Polyline]) -> [f64; 4] {
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in ls.iter().flat_map(|l| &l.points) {
        b = [
            b[0].min(p[0]),
            b[1].min(p[1]),
            b[2].max(p[0]),
            b[3].max(p[1]),
        ];
    }
    b
}

/// One physical piece on a sheet with its paths, by operation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobPart {
    /// Stable id, e.g. `L012-A` (layer 12, part A) or `L012-strut-3`.
    pub id: String,
    /// How deep the part sits in other parts' cut-outs (part-in-part): 0 on the bare sheet, 1 inside
    /// a cut-out of a depth-0 part, and so on. Deeper parts are cut first, so a part is never cut
    /// from a slug that has already dropped out.
    pub nest_depth: u32,
    /// Engraved labels and glue guides.
    pub engrave: Vec<Polyline>,
    /// Score lines.
    pub score: Vec<Polyline>,
    /// Holes and cut-outs (closed).
    pub inner: Vec<Polyline>,
    /// Outline (closed; usually one).
    pub outer: Vec<Polyline>,
}

impl JobPart {
    /// The paths of one operation.
    pub fn paths(&self, op: Operation) -> &[Polyline] {
        match op {
            Operation::Engrave => &self.engrave,
            Operation::Score => &self.score,
            Operation::InnerCut => &self.inner,
            Operation::OuterCut => &self.outer,
        }
    }
}

/// One stock sheet and the parts laid out on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sheet {
    /// 1-based sheet number.
    pub index: usize,
    /// Sheet width (mm).
    pub width_mm: f64,
    /// Sheet height (mm).
    pub height_mm: f64,
    /// Parts, in no particular order (the G-code writer orders them).
    pub parts: Vec<JobPart>,
}

/// A whole job: what to cut on every sheet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// Model or job name (used in file names and labels).
    pub name: String,
    /// Material profile name, which selects the laser settings.
    pub material: String,
    /// Sheets, in cutting order.
    pub sheets: Vec<Sheet>,
}

/// A job part with the polygon's outer ring as outer cut and its holes as inner cuts (part frame),
/// no engraving or scoring yet.
pub fn cut_job_part(id: &str, polygon: &Polygon) -> JobPart {
    let closed = |r: &Ring| Polyline {
        points: r.clone(),
        closed: true,
    };
    JobPart {
        id: id.to_string(),
        nest_depth: 0,
        engrave: vec![],
        score: vec![],
        inner: polygon.holes.iter().map(closed).collect(),
        outer: vec![closed(&polygon.outer)],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_square_length() {
        let p = Polyline {
            points: vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]],
            closed: true,
        };
        assert_eq!(p.length_mm(), 40.0);
        assert_eq!(path_length_mm(&p.points, false), 30.0);
        assert_eq!(path_length_mm(&p.points[..1], true), 0.0);
        let open = Polyline { closed: false, ..p };
        assert_eq!(open.length_mm(), 30.0);
    }
}
