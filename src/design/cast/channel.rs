//! Pour channels: a square column of pixel cells from each pocket straight up to the outside, and
//! the mouth where it breaks through a sloping outline.

use rustc_hash::FxHashSet;

use crate::design::cast::{Cells, FULL_PIXEL};
use crate::design::load::DesignContext;
use crate::util::geom2d::{self, BoolOp, MultiPolygon, Polygon};

/// Channel positions tried per pocket, best first, before the pocket is given up.
const CHANNEL_CANDIDATES: usize = 400;

/// A pour channel: a square column of `side` x `side` pixel cells with lower-left cell
/// `(col, row)` above the casting it feeds (cast full in layer `from - 1`). Layers `from..=to`
/// hold the square wholly inside `W(A_j)` and are poured full; layers `to + 1..=top` are its mouth,
/// where the square breaks through a sloping outline: cut (square ∩ A_j) but not poured, since the
/// pour spills out of the first opening.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Channel {
    pub(super) col: i32,
    pub(super) row: i32,
    pub(super) side: i32,
    pub(super) from: usize,
    pub(super) to: usize,
    pub(super) top: usize,
}

impl Channel {
    /// The channel's square in the layer frame `[u0, v0, u1, v1]` (mm).
    pub(super) fn square(&self, p: f64) -> [f64; 4] {
        [
            self.col as f64 * p,
            self.row as f64 * p,
            (self.col + self.side) as f64 * p,
            (self.row + self.side) as f64 * p,
        ]
    }
    /// Its cells `(col, row)`.
    pub(super) fn cells(&self) -> impl Iterator<Item = (i32, i32)> + '_ {
        (0..self.side)
            .flat_map(move |dr| (0..self.side).map(move |dc| (self.col + dc, self.row + dr)))
    }
}

/// The square `sq` as a polygon.
pub(super) fn square_polygon(sq: [f64; 4]) -> Polygon {
    Polygon {
        outer: vec![
            [sq[0], sq[1]],
            [sq[2], sq[1]],
            [sq[2], sq[3]],
            [sq[0], sq[3]],
        ],
        holes: vec![],
    }
}

/// The part of the square `sq` inside layer `j`'s outline, with its area (mm2) and centroid (mm,
/// layer frame).
pub(super) fn mouth_piece(
    ctx: &DesignContext,
    sq: [f64; 4],
    j: usize,
) -> (MultiPolygon, f64, [f64; 2]) {
    let piece = geom2d::boolean(
        ctx.slices.grid(),
        ctx.slices.layer(j),
        &[square_polygon(sq)],
        BoolOp::Intersection,
    );
    let (mut a, mut m) = (0.0, [0.0, 0.0]);
    for poly in &piece {
        for (k, ring) in std::iter::once(&poly.outer).chain(&poly.holes).enumerate() {
            let (ra, rc) = geom2d::ring_moments(ring);
            // Outer rings add, holes subtract, whatever their stored orientation.
            let ra = if k == 0 { ra.abs() } else { -ra.abs() };
            a += ra;
            m[0] += ra * rc[0];
            m[1] += ra * rc[1];
        }
    }
    let c = if a > 0.0 {
        [m[0] / a, m[1] / a]
    } else {
        [0.0, 0.0]
    };
    (piece, a, c)
}

/// Where an axis-aligned square lies relative to a multipolygon.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Inside,
    Outside,
    Crossing,
}

/// Whether the square `sq = [u0, v0, u1, v1]` lies wholly inside `mp`, wholly outside it, or
/// crosses its boundary (touching counts as crossing).
fn square_side(mp: &[Polygon], sq: [f64; 4]) -> Side {
    let corners = [
        [sq[0], sq[1]],
        [sq[2], sq[1]],
        [sq[2], sq[3]],
        [sq[0], sq[3]],
    ];
    for ring in geom2d::rings(mp) {
        let m = ring.len();
        for j in 0..m {
            let (a, b) = (ring[j], ring[(j + 1) % m]);
            if a[0].max(b[0]) < sq[0]
                || a[0].min(b[0]) > sq[2]
                || a[1].max(b[1]) < sq[1]
                || a[1].min(b[1]) > sq[3]
            {
                continue;
            }
            if a[0] >= sq[0] && a[0] <= sq[2] && a[1] >= sq[1] && a[1] <= sq[3] {
                return Side::Crossing;
            }
            for e in 0..4 {
                if geom2d::segments_intersect(a, b, corners[e], corners[(e + 1) % 4]) {
                    return Side::Crossing;
                }
            }
        }
    }
    if mp.iter().any(|p| p.contains(corners[0])) {
        Side::Inside
    } else {
        Side::Outside
    }
}

/// The best pour channel for one pocket component: over a square of full pocket pixels as high as
/// possible and nearest the centre of the component's top layer, whose column above lies, layer by
/// layer, wholly inside the wall inset `W(A_j)` (so the shell keeps `T_wall` around it) up to a
/// layer from which it is wholly outside every `A_j` (open to the air).
pub(super) fn find_channel(
    ctx: &DesignContext,
    cells: &Cells,
    pocket: &[bool],
    comp: &[usize],
    side: i32,
) -> Option<Channel> {
    let px = ctx.grid.pixels();
    let p = ctx.grid.pixel_mm();
    let full = |i: usize| pocket[i] && px[i].area_mm2 >= FULL_PIXEL * p * p;
    let top = comp.iter().map(|&i| px[i].layer).max()? as usize;
    let mut centre = [0.0, 0.0];
    let mut area = 0.0;
    for &i in comp.iter().filter(|&&i| px[i].layer as usize == top) {
        let a = px[i].area_mm2;
        area += a;
        centre[0] += a * px[i].centroid_uv_mm[0];
        centre[1] += a * px[i].centroid_uv_mm[1];
    }
    centre = centre.map(|x| x / area);
    // Candidates: lower-left cells whose block is full pocket in that layer; keep the highest layer.
    let mut best: Vec<(usize, i32, i32)> = Vec::new();
    let mut seen: FxHashSet<(i32, i32)> = FxHashSet::default();
    let mut order: Vec<usize> = comp.to_vec();
    order.sort_by_key(|&i| (std::cmp::Reverse(px[i].layer), i));
    for i in order {
        let q = px[i];
        if seen.contains(&(q.col, q.row)) {
            continue;
        }
        let l = q.layer as usize;
        let ok = (0..side).all(|dr| {
            (0..side).all(|dc| cells.pixel(l, q.col + dc, q.row + dr).is_some_and(&full))
        });
        if ok {
            seen.insert((q.col, q.row));
            best.push((l, q.col, q.row));
        }
    }
    let dist = |c: i32, r: i32| {
        let m = [
            (c as f64 + side as f64 / 2.0) * p,
            (r as f64 + side as f64 / 2.0) * p,
        ];
        (m[0] - centre[0]).powi(2) + (m[1] - centre[1]).powi(2)
    };
    best.sort_by(|a, b| {
        b.0.cmp(&a.0)
            .then(dist(a.1, a.2).total_cmp(&dist(b.1, b.2)))
            .then((a.2, a.1).cmp(&(b.2, b.1)))
    });
    let nl = ctx.slices.len();
    'cand: for &(l, col, row) in best.iter().take(CHANNEL_CANDIDATES) {
        let ch = Channel {
            col,
            row,
            side,
            from: l + 1,
            to: l,
            top: l,
        };
        let sq = ch.square(p);
        let (mut to, mut top) = (l, l);
        let (mut mouth, mut out) = (false, false);
        for j in l + 1..nl {
            if !mouth {
                if square_side(ctx.regions.wall_inset(j), sq) == Side::Inside {
                    (to, top) = (j, j);
                    continue;
                }
                mouth = true;
            }
            // Through the mouth the column may cross the outline until it is wholly outside; it
            // must not meet the object again above that (the pour comes straight down).
            match square_side(ctx.slices.layer(j), sq) {
                Side::Outside => out = true,
                _ if out => continue 'cand,
                _ => top = j,
            }
        }
        if to > l {
            return Some(Channel { to, top, ..ch });
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::cast::Cells;
    use crate::design::cast::mold::build_layout;
    use crate::design::cast::tests::{ctx, rect};
    use crate::design::pixels::FillGrid;
    use crate::design::regions::Regions;
    use crate::design::slice::Slices;

    #[test]
    fn square_side_tells_inside_outside_and_crossing() {
        let mp = vec![Polygon {
            outer: vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]],
            holes: vec![vec![[4.0, 4.0], [6.0, 4.0], [6.0, 6.0], [4.0, 6.0]]],
        }];
        assert_eq!(square_side(&mp, [1.0, 1.0, 3.0, 3.0]), Side::Inside);
        assert_eq!(square_side(&mp, [11.0, 1.0, 13.0, 3.0]), Side::Outside);
        assert_eq!(square_side(&mp, [9.0, 1.0, 11.0, 3.0]), Side::Crossing);
        // Around the hole: crossing; inside the hole: outside.
        assert_eq!(square_side(&mp, [3.0, 3.0, 7.0, 7.0]), Side::Crossing);
        assert_eq!(square_side(&mp, [4.5, 4.5, 5.5, 5.5]), Side::Outside);
    }

    #[test]
    fn channel_breaks_out_through_a_step_as_a_mouth() {
        // Nine full layers, then three covering only the left half: the column over the pocket's
        // centre (u 36..44 mm) crosses the step's edge at u = 40 mm.
        let mut layers = vec![vec![rect(0.0, 0.0, 80.0, 60.0)]; 9];
        layers.extend(vec![vec![rect(0.0, 0.0, 40.0, 60.0)]; 3]);
        let s = Slices::from_outlines([0.0, 0.0, 1.0], 0.0, 3.0, layers).unwrap();
        let r = Regions::new(&s, 6.0, 4.0).unwrap();
        let g = FillGrid::new(&s, &r, 2.0, 0.63).unwrap();
        let c = ctx(&s, &r, &g, 0.8);
        let cells = Cells::new(&c);
        let mut pocket: Vec<bool> = g
            .pixels()
            .iter()
            .map(|q| {
                (2..5).contains(&q.layer) && (15..25).contains(&q.col) && (11..19).contains(&q.row)
            })
            .collect();
        let lay = build_layout(&c, &cells, &mut pocket, 2.37 / 0.63);
        assert_eq!(lay.channels.len(), 1);
        let ch = lay.channels[0];
        assert_eq!((ch.from, ch.to, ch.top), (5, 8, 11), "{ch:?}");
        // Fixed beyond the pocket: layers 5..=7 pour cement into 64 mm2 of pixels of C; layer 8
        // (outside C_8) swaps 64 mm2 of shell wood for cement; the mouth (layers 9..=11) cuts
        // 4 x 8 mm of shell wood each and pours nothing.
        let (t, rc, rw) = (3.0, 2.37e-3, 0.63e-3);
        let want = 3.0 * 64.0 * t * rc + 64.0 * t * (rc - rw) - 3.0 * 32.0 * t * rw;
        assert!(
            (lay.fixed_net.mass_g - want).abs() < 1e-9,
            "{} g vs {want} g",
            lay.fixed_net.mass_g
        );
    }
}
