//! A piece's cut: its wood and scaffolding (struts, strip) unioned into one outline, the
//! kerf-compensated cut path, the score lines, every path simplified to the tolerance, and the move
//! back to the layer frame.

use crate::layout::job::Polyline;
use crate::layout::parts::geom::clip_rings_inside;
use crate::layout::parts::{Builder, Joint, LayerPlan, Piece, part_letter};
use crate::util::geom2d::{self, BoolOp, Fill, Grid, MultiPolygon, Polygon, Ring};
use crate::util::simplify::{self, GCODE_ROUNDING_MM, Tolerance};
use crate::{Error, Result};

impl Builder<'_> {
    /// Piece `k` of layer `li` (its `parts`, strip frame, joined by `plan` and the strip by
    /// `joint`), in the layer frame.
    pub(super) fn piece(
        &self,
        li: usize,
        k: usize,
        parts: &[Polygon],
        plan: &LayerPlan,
        joint: &Joint,
    ) -> Result<Piece> {
        let strip_piece = plan.piece_of[joint.part];
        let members: Vec<usize> = (0..parts.len())
            .filter(|&i| plan.piece_of[i] == k)
            .collect();
        let wood: MultiPolygon = members.iter().map(|&i| parts[i].clone()).collect();
        let mut scaffold: Vec<Ring> = plan.bars[k].clone();
        if k == strip_piece {
            scaffold.push(joint.ring.clone());
            if let Some(b) = &joint.bar {
                scaffold.push(b.clone());
            }
        }
        let scaffold_mp: MultiPolygon = scaffold
            .iter()
            .map(|r| Polygon {
                outer: r.clone(),
                holes: vec![],
            })
            .collect();
        let id = if plan.pieces == 1 {
            format!("L{li:03}")
        } else {
            format!("L{li:03}-{}", part_letter(k))
        };
        let grid = &self.grid;
        let joined = geom2d::boolean(grid, &wood, &scaffold_mp, BoolOp::Union);
        if joined.len() != 1 {
            return Err(Error::Invalid(format!(
                "layer {li}, piece {id}: struts and strip left {} separate pieces of wood; \
                 try a wider --strut-width",
                joined.len()
            )));
        }
        let outline = joined.into_iter().next().unwrap_or_default();
        let tol = self.opts.tolerance_mm;
        let cut = outset(grid, &outline, 0.5 * self.opts.kerf_mm, tol)?;
        let wood_rings = geom2d::rings(&wood);
        let scaffold_rings: Vec<&[[f64; 2]]> = scaffold.iter().map(Vec::as_slice).collect();
        let score = simplify_lines(clip_rings_inside(grid, &wood_rings, &scaffold_rings), tol);
        let strip_end = (k == strip_piece).then_some(joint.free_end);
        let engrave = simplify_lines(self.engrave(li, &id, &wood, &wood_rings, strip_end), tol);
        // Back to the layer frame (quarter turns are exact).
        let back = -90.0 * self.strip.quarter_turns as f64;
        let lines_back = |ls: Vec<Polyline>| -> Vec<Polyline> {
            ls.into_iter()
                .map(|l| Polyline {
                    points: geom2d::transform_ring(&l.points, back, [0.0, 0.0]),
                    closed: l.closed,
                })
                .collect()
        };
        Ok(Piece {
            id,
            layer: li,
            outline: outline.transformed(back, [0.0, 0.0]),
            cut: cut.transformed(back, [0.0, 0.0]),
            score: lines_back(score),
            engrave: lines_back(engrave),
            face_down: self.face_down(li),
        })
    }
}

/// The share of `--tolerance` the layout stage uses; the G-code writer's merges and arcs keep the
/// cut within the other half of the job's paths, so the cut stays within the whole tolerance of
/// the exact paths.
pub const LAYOUT_SHARE: f64 = 0.5;

/// `p` grown by `d` mm (outer ring out, holes in) with round joins, on `grid`, then simplified
/// to `tol_mm` ([`simplify`]); `p` itself, simplified, for d = 0. `tol_mm = 0` is the unsimplified
/// offset with joins of step [`geom2d::ROUND_JOIN_STEP_RAD`].
///
/// Why the result stays within half of `tol_mm` ([`LAYOUT_SHARE`], written `h` below) of that
/// exact-join contour (Hausdorff distance): both
/// offsets share their straight edges and differ only on the joins, where each is a chain of
/// chords with its vertices on the same arc of radius `d`; a chord of angle `s` stays within its
/// sagitta `d (1 - cos(s / 2))` of the arc, so the two joins are within the sum of both sagittas
/// of each other, plus the snap of each vertex to the grid (under one grid step each). The join
/// step of [`join_step_rad`] keeps the coarse sagitta at most `h / 4`, and the simplifier
/// gets only what is left ([`cut_deviation_mm`], about three quarters of `h`): the sum stays
/// within `h` (checked on the README sample by tests/path_quality.rs). Segments shorter than
/// `tol_mm + GCODE_ROUNDING_MM` go wherever that budget allows.
fn outset(grid: &Grid, p: &Polygon, d: f64, tol_mm: f64) -> Result<Polygon> {
    use i_overlay::mesh::float::outline::offset::OutlineOffset;
    use i_overlay::mesh::float::style::{LineJoin, OutlineStyle};
    let share = LAYOUT_SHARE * tol_mm;
    let step = join_step_rad(share, d);
    let tol = Tolerance {
        deviation_mm: cut_deviation_mm(grid, share, d, step),
        min_segment_mm: tol_mm + GCODE_ROUNDING_MM,
    };
    if d <= 0.0 {
        return Ok(simplify_polygon(p, tol));
    }
    let contours: Vec<Vec<[f64; 2]>> = geom2d::rings(std::slice::from_ref(p))
        .into_iter()
        .map(<[_]>::to_vec)
        .collect();
    let style = OutlineStyle::new(d)
        .line_join(LineJoin::Round(step))
        .math(i_overlay::mesh::math::MathMode::Float);
    let shapes = contours.outline(&style);
    let flat: Vec<Vec<[f64; 2]>> = shapes.into_iter().flatten().collect();
    let refs: Vec<&[[f64; 2]]> = flat.iter().map(Vec::as_slice).collect();
    let mut mp = geom2d::normalize(grid, &refs, Fill::NonZero);
    // Growing a connected polygon keeps it connected; the largest piece is the cut path.
    mp.sort_by(|a, b| b.area().total_cmp(&a.area()));
    mp.into_iter()
        .next()
        .map(|c| simplify_polygon(&c, tol))
        .ok_or_else(|| Error::Invalid("kerf offset produced an empty cut path".into()))
}

/// Angular step (rad) of round joins of radius `r_mm` whose chords stay within `tol_mm / 4` of
/// the arc (sagitta `r (1 - cos(step / 2))`), never finer than [`geom2d::ROUND_JOIN_STEP_RAD`] (the
/// step for `tol_mm = 0`) nor coarser than a quarter turn.
fn join_step_rad(tol_mm: f64, r_mm: f64) -> f64 {
    let fine = geom2d::ROUND_JOIN_STEP_RAD;
    if tol_mm.is_nan() || tol_mm <= 0.0 || r_mm <= 0.0 {
        return fine;
    }
    let c = 1.0 - 0.25 * tol_mm / r_mm;
    let step = if c <= -1.0 {
        std::f64::consts::PI
    } else {
        2.0 * c.acos()
    };
    step.clamp(fine, std::f64::consts::FRAC_PI_2)
}

/// What of `tol_mm` the simplifier may use on a cut offset by `d_mm` with joins of `step_rad`:
/// all of it when the joins are the exact-join ones, else what both joins' sagittas and two grid
/// steps leave (see [`outset`]).
fn cut_deviation_mm(grid: &Grid, tol_mm: f64, d_mm: f64, step_rad: f64) -> f64 {
    if d_mm <= 0.0 || step_rad <= geom2d::ROUND_JOIN_STEP_RAD {
        return tol_mm;
    }
    let sagitta = |s: f64| d_mm * (1.0 - (0.5 * s).cos());
    let left = tol_mm - sagitta(step_rad) - sagitta(geom2d::ROUND_JOIN_STEP_RAD);
    (left - 2.0 * grid.resolution_mm()).max(0.0)
}

/// `p` with its outer ring and holes simplified with `tol`.
fn simplify_polygon(p: &Polygon, tol: Tolerance) -> Polygon {
    let ring = |r: &Ring| simplify::simplify_with(r, true, tol).points;
    Polygon {
        outer: ring(&p.outer),
        holes: p.holes.iter().map(ring).collect(),
    }
}

/// Score or engrave strokes simplified to the layout's share of `tol_mm`, with no segment shorter
/// than `tol_mm` where that share allows; strokes that shrink to one point (zero length) are
/// dropped. `tol_mm = 0` keeps them as they are.
fn simplify_lines(lines: Vec<Polyline>, tol_mm: f64) -> Vec<Polyline> {
    if tol_mm.is_nan() || tol_mm <= 0.0 {
        return lines;
    }
    let tol = Tolerance {
        deviation_mm: LAYOUT_SHARE * tol_mm,
        min_segment_mm: tol_mm + GCODE_ROUNDING_MM,
    };
    lines
        .into_iter()
        .filter_map(|l| {
            let points = simplify::simplify_with(&l.points, l.closed, tol).points;
            (points.len() >= 2).then_some(Polyline {
                points,
                closed: l.closed,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::parts::geom::tests::square;

    #[test]
    fn outset_grows_the_outer_ring_and_shrinks_the_hole() {
        let mut hole = square(10.0, 10.0, 20.0);
        hole.reverse();
        let p = Polygon {
            outer: square(0.0, 0.0, 40.0),
            holes: vec![hole],
        };
        let grid = Grid::covering(100.0);
        let d = 0.25;
        let c = outset(&grid, &p, d, 0.0).unwrap();
        let outer = geom2d::ring_signed_area(&c.outer).abs();
        // Straight sides move out by d, the four round corners add a disc of radius d.
        let want = (40.0f64).powi(2) + 4.0 * 40.0 * d + std::f64::consts::PI * d * d;
        assert!((outer - want).abs() < 0.01, "{outer} vs {want}");
        assert_eq!(c.holes.len(), 1);
        let hole = geom2d::ring_signed_area(&c.holes[0]).abs();
        // Concave corners of the polygon stay sharp: the hole is exactly (20 - 2d)^2.
        assert!((hole - (20.0 - 2.0 * d).powi(2)).abs() < 0.01, "{hole}");
        assert_eq!(outset(&grid, &p, 0.0, 0.0).unwrap(), p);
    }

    #[test]
    fn coarse_joins_and_simplification_stay_within_the_tolerance() {
        let (d, t) = (0.075, 0.01);
        let step = join_step_rad(t, d);
        assert!(d * (1.0 - (0.5 * step).cos()) <= 0.25 * t + 1e-15);
        assert!(step > 10.0 * geom2d::ROUND_JOIN_STEP_RAD, "{step}");
        assert_eq!(join_step_rad(0.0, d), geom2d::ROUND_JOIN_STEP_RAD);
        assert_eq!(join_step_rad(1e-7, d), geom2d::ROUND_JOIN_STEP_RAD);
        // A star with sharp convex and concave corners and a finely sampled round hole.
        let outer: Ring = (0..40)
            .map(|k| {
                let a = k as f64 / 40.0 * std::f64::consts::TAU;
                let r = if k % 2 == 0 { 30.0 } else { 22.0 };
                [r * a.cos(), r * a.sin()]
            })
            .collect();
        let hole: Ring = (0..2000)
            .map(|k| {
                let a = -(k as f64) / 2000.0 * std::f64::consts::TAU;
                [5.0 * a.cos(), 5.0 * a.sin()]
            })
            .collect();
        let p = Polygon {
            outer,
            holes: vec![hole],
        };
        let grid = Grid::covering(100.0);
        let exact = outset(&grid, &p, d, 0.0).unwrap();
        let new = outset(&grid, &p, d, t).unwrap();
        assert!(
            new.outer.len() < exact.outer.len(),
            "{} vs {}",
            new.outer.len(),
            exact.outer.len()
        );
        assert!(new.holes[0].len() * 4 < exact.holes[0].len());
        for (a, b) in [(&exact.outer, &new.outer), (&exact.holes[0], &new.holes[0])] {
            let h = crate::util::simplify::tests::hausdorff(a, b, true);
            assert!(h <= t + 1e-9, "Hausdorff {h}");
            let n = b.len();
            for i in 0..n {
                let l = (b[(i + 1) % n][0] - b[i][0]).hypot(b[(i + 1) % n][1] - b[i][1]);
                assert!(l >= t + GCODE_ROUNDING_MM, "segment {i} of {l} mm");
            }
        }
    }
}
