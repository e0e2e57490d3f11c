//! One path as the writer cuts it: its vertices on the 0.001 mm grid the file prints, which of
//! them are emitted, the arcs that replace runs of them, and the vertices the byte budget may drop.
//!
//! Every check keeps the job's own vertices within half the writer tolerance of what is cut: it
//! runs on the rounded vertices against a half tolerance less [`ROUNDING_SLACK_MM`], the most
//! rounding moves a vertex. A vertex is only dropped between two emitted ones that differ on the
//! grid, so no merge creates a zero-length move.

use crate::machine::gcode::arcs::{fit_arcs, point_segment_mm, snap_mm};
use crate::profiles::LaserPass;

/// How far (mm) rounding to the 0.001 mm grid moves a point at most (half a step on both axes).
pub const ROUNDING_SLACK_MM: f64 = 0.000_75;
/// Most vertices one merged move may stand for, so a check never scans an unbounded run.
const MAX_MERGE_SPAN: usize = 4096;

/// The centre (mm) and direction (clockwise = `G2`) of an arc, kept at the arc's end vertex.
type ArcEnd = ([f64; 2], bool);

/// One move of a pass: to vertex `to`, straight or along an arc.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// Target vertex index.
    pub to: usize,
    /// For an arc, its centre (mm) and whether it runs clockwise.
    pub arc: Option<ArcEnd>,
}

/// A path ready to emit (machine coordinates, mm).
#[derive(Debug, Clone)]
pub struct PathPlan {
    /// Grid vertices, no two consecutive equal; a closed path repeats its first at the end.
    pub pts: Vec<[f64; 2]>,
    /// Closed contour (all passes start and end at `pts[0]`) or open path (passes go back and forth).
    pub closed: bool,
    /// Laser settings of the path's operation.
    pub pass: LaserPass,
    keep: Vec<bool>,
    arc_end: Vec<Option<ArcEnd>>,
    half_tol_mm: f64,
}

impl PathPlan {
    /// The plan of `points` (machine coordinates, entry first) within `tolerance_mm`, with arcs
    /// fitted if `arcs`; `None` when fewer than two distinct grid points remain.
    pub fn new(
        points: &[[f64; 2]],
        closed: bool,
        pass: LaserPass,
        tolerance_mm: f64,
        arcs: bool,
    ) -> Option<PathPlan> {
        let mut pts: Vec<[f64; 2]> = Vec::with_capacity(points.len() + 1);
        for p in points {
            let q = [snap_mm(p[0]), snap_mm(p[1])];
            if pts.last() != Some(&q) {
                pts.push(q);
            }
        }
        if closed {
            while pts.len() > 1 && pts.last() == pts.first() {
                pts.pop();
            }
        }
        if pts.len() < 2 {
            return None;
        }
        if closed {
            pts.push(pts[0]);
        }
        let half_tol_mm = tolerance_mm / 2.0 - ROUNDING_SLACK_MM;
        let mut keep = vec![true; pts.len()];
        let mut arc_end = vec![None; pts.len()];
        if arcs {
            for a in fit_arcs(&pts, half_tol_mm) {
                keep[a.from + 1..a.to].fill(false);
                arc_end[a.to] = Some((a.centre, a.clockwise));
            }
        }
        Some(PathPlan {
            pts,
            closed,
            pass,
            keep,
            arc_end,
            half_tol_mm,
        })
    }

    /// Index of the last vertex.
    pub fn last(&self) -> usize {
        self.pts.len() - 1
    }

    /// The moves of one pass, forward from `pts[0]` or backward from the last vertex.
    pub fn steps(&self, forward: bool) -> Vec<Step> {
        let kept: Vec<usize> = (0..self.pts.len()).filter(|&k| self.keep[k]).collect();
        if forward {
            kept[1..]
                .iter()
                .map(|&k| Step {
                    to: k,
                    arc: self.arc_end[k],
                })
                .collect()
        } else {
            // Backward, an arc keeps its centre and turns the other way.
            kept.windows(2)
                .rev()
                .map(|w| Step {
                    to: w[0],
                    arc: self.arc_end[w[1]].map(|(c, cw)| (c, !cw)),
                })
                .collect()
        }
    }

    /// The emitted neighbours of emitted vertex `k` (0 < k < last).
    fn neighbours(&self, k: usize) -> (usize, usize) {
        let p = (0..k).rev().find(|&i| self.keep[i]).unwrap_or(0);
        let q = (k + 1..self.pts.len())
            .find(|&i| self.keep[i])
            .unwrap_or(self.last());
        (p, q)
    }

    /// Length (mm) of the two moves meeting at emitted vertex `k`: the shortest go first.
    pub fn local_length_mm(&self, k: usize) -> f64 {
        let (p, q) = self.neighbours(k);
        dist(self.pts[p], self.pts[k]) + dist(self.pts[k], self.pts[q])
    }

    /// Whether vertex `k` is emitted.
    pub fn is_kept(&self, k: usize) -> bool {
        self.keep.get(k).copied().unwrap_or(false)
    }

    /// Drop emitted vertex `k` (merge its two straight moves into one) if every vertex the merged
    /// move stands for stays within the tolerance and it has a length on the grid; whether it did.
    pub fn drop_vertex(&mut self, k: usize) -> bool {
        if k == 0 || k >= self.last() || !self.keep[k] || self.arc_end[k].is_some() {
            return false;
        }
        let (p, q) = self.neighbours(k);
        let (a, b) = (self.pts[p], self.pts[q]);
        let fits = self.arc_end[q].is_none()
            && a != b
            && q - p <= MAX_MERGE_SPAN
            && (p + 1..q).all(|i| point_segment_mm(self.pts[i], a, b) <= self.half_tol_mm);
        if fits {
            self.keep[k] = false;
        }
        fits
    }
}

/// Format a coordinate (mm) with 3 decimals, trailing zeros trimmed.
pub fn num(v: f64) -> String {
    let mut s = format!("{v:.3}");
    while s.contains('.') && (s.ends_with('0') || s.ends_with('.')) {
        s.pop();
    }
    if s == "-0" {
        s = "0".into();
    }
    s
}

/// Distance (mm) between two points.
pub fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pass() -> LaserPass {
        LaserPass {
            power_pct: 100.0,
            speed_mm_min: 250.0,
            passes: 1,
        }
    }

    #[test]
    fn grid_dedup_and_closing() {
        let p = PathPlan::new(
            &[
                [0.0, 0.0],
                [0.0004, 0.0],
                [1.0, 0.0],
                [1.0, 1.0],
                [0.0001, 0.0],
            ],
            true,
            pass(),
            0.01,
            false,
        )
        .unwrap();
        assert_eq!(p.pts, vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 0.0]]);
        assert!(PathPlan::new(&[[0.0, 0.0], [0.0004, 0.0]], false, pass(), 0.01, false).is_none());
    }

    #[test]
    fn drops_only_within_tolerance_and_never_to_zero_length() {
        // 0.003 mm off the chord: within t/2 - slack = 0.00425; 0.006 mm is not.
        let mut p = PathPlan::new(
            &[
                [0.0, 0.0],
                [1.0, 0.003],
                [2.0, 0.0],
                [3.0, 0.006],
                [4.0, 0.0],
            ],
            false,
            pass(),
            0.01,
            false,
        )
        .unwrap();
        assert!(p.drop_vertex(1));
        assert!(!p.drop_vertex(3));
        assert!(!p.drop_vertex(0) && !p.drop_vertex(4), "ends stay");
        let to: Vec<usize> = p.steps(true).iter().map(|s| s.to).collect();
        assert_eq!(to, [2, 3, 4]);
        let back: Vec<usize> = p.steps(false).iter().map(|s| s.to).collect();
        assert_eq!(back, [3, 2, 0]);
        // A spike back to its start: merging it would leave a zero-length move.
        let mut q = PathPlan::new(
            &[[0.0, 0.0], [0.003, 0.0], [0.0, 0.0], [0.0, 1.0]],
            false,
            pass(),
            0.01,
            false,
        )
        .unwrap();
        assert!(!q.drop_vertex(1));
    }

    #[test]
    fn backward_passes_run_arcs_the_other_way_round_the_same_centre() {
        // Half of a 2 mm circle, counter-clockwise, as an open path.
        let pts: Vec<[f64; 2]> = (0..=32)
            .map(|k| {
                let a = std::f64::consts::PI * k as f64 / 32.0;
                [10.0 + 2.0 * a.cos(), 10.0 + 2.0 * a.sin()]
            })
            .collect();
        let p = PathPlan::new(&pts, false, pass(), 0.01, true).unwrap();
        let fwd = p.steps(true);
        let back = p.steps(false);
        assert_eq!(fwd.len(), back.len());
        assert_eq!(back.last().unwrap().to, 0);
        let (c, cw) = fwd[0].arc.unwrap();
        assert!(!cw && (c[0] - 10.0).abs() < 0.002 && (c[1] - 10.0).abs() < 0.002);
        let (cb, cwb) = back.last().unwrap().arc.unwrap();
        assert_eq!((cb, cwb), (c, true));
    }
}
