//! A piece's cut: its wood and scaffolding (struts, strip) unioned into one outline, the
//! kerf-compensated cut path, the score lines, and the move back to the layer frame.

use crate::layout::job::Polyline;
use crate::layout::parts::geom::clip_rings_inside;
use crate::layout::parts::{Builder, Joint, LayerPlan, Piece, part_letter};
use crate::util::geom2d::{self, BoolOp, Fill, Grid, MultiPolygon, Polygon, Ring};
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
        let cut = outset(grid, &outline, 0.5 * self.opts.kerf_mm)?;
        let wood_rings = geom2d::rings(&wood);
        let scaffold_rings: Vec<&[[f64; 2]]> = scaffold.iter().map(Vec::as_slice).collect();
        let score = clip_rings_inside(grid, &wood_rings, &scaffold_rings);
        let strip_end = (k == strip_piece).then_some(joint.free_end);
        let engrave = self.engrave(li, &id, &wood, &wood_rings, strip_end);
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
        })
    }
}

/// `p` grown by `d` mm (outer ring out, holes in) with round joins, on `grid`; `p` itself for d = 0.
fn outset(grid: &Grid, p: &Polygon, d: f64) -> Result<Polygon> {
    use i_overlay::mesh::float::outline::offset::OutlineOffset;
    use i_overlay::mesh::float::style::{LineJoin, OutlineStyle};
    if d <= 0.0 {
        return Ok(p.clone());
    }
    let contours: Vec<Vec<[f64; 2]>> = geom2d::rings(std::slice::from_ref(p))
        .into_iter()
        .map(<[_]>::to_vec)
        .collect();
    let style = OutlineStyle::new(d)
        .line_join(LineJoin::Round(geom2d::ROUND_JOIN_STEP_RAD))
        .math(i_overlay::mesh::math::MathMode::Float);
    let shapes = contours.outline(&style);
    let flat: Vec<Vec<[f64; 2]>> = shapes.into_iter().flatten().collect();
    let refs: Vec<&[[f64; 2]]> = flat.iter().map(Vec::as_slice).collect();
    let mut mp = geom2d::normalize(grid, &refs, Fill::NonZero);
    // Growing a connected polygon keeps it connected; the largest piece is the cut path.
    mp.sort_by(|a, b| b.area().total_cmp(&a.area()));
    mp.into_iter()
        .next()
        .ok_or_else(|| Error::Invalid("kerf offset produced an empty cut path".into()))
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
        let c = outset(&grid, &p, d).unwrap();
        let outer = geom2d::ring_signed_area(&c.outer).abs();
        // Straight sides move out by d, the four round corners add a disc of radius d.
        let want = (40.0f64).powi(2) + 4.0 * 40.0 * d + std::f64::consts::PI * d * d;
        assert!((outer - want).abs() < 0.01, "{outer} vs {want}");
        assert_eq!(c.holes.len(), 1);
        let hole = geom2d::ring_signed_area(&c.holes[0]).abs();
        // Concave corners of the polygon stay sharp: the hole is exactly (20 - 2d)^2.
        assert!((hole - (20.0 - 2.0 * d).powi(2)).abs() < 0.01, "{hole}");
        assert_eq!(outset(&grid, &p, 0.0).unwrap(), p);
    }
}
