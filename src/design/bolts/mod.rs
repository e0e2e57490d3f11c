//! Embedded steel bolts as ballast (paper Sec. 8.1): where bolts may go, which to place, and the
//! holes and mounting grid they need.
//!
//! A bolt of overall length d_z (head included) stands along the slice direction and spans
//! k = ceil(d_z / T_slice) layers; a bolt starting at layer i may stand where its cell lies in
//! E_i = ∩_{j=i..i+k-1} C_j. Cells are square blocks of pixels (pitch = head hole + two ribs), so
//! the grid is the same on every layer. The wood of a used cell (the mounting grid, Fig. 10) is kept
//! on the bolt's k layers and on the layer under its head, which holds it during assembly; the head
//! and shank holes are cut through those k layers.
//!
//! Solving happens in two stages. Stage 1 places the bolts: an LP over the bolt candidates, the
//! wood of every cell a bolt may use (one variable per cell and layer) and the remaining wood in
//! coarse cells, with Eq. 11 written as "the bolts covering a cell in a layer <= the wood of that
//! cell" (so at most one bolt, and only where the mounting grid stays). An integral relaxation is
//! the exact MILP optimum; otherwise a small problem goes to microlp's branch and bound with a node
//! budget (deterministic, unlike a time limit) and a large one is rounded at 0.5, keeping Eq. 11.
//! Stage 2 fixes the bolts and their mounting grid and re-solves the wood at full pixel resolution,
//! so the rounding error of the bolts is absorbed by the hollowing (hollowing and loading together).

mod place;

use std::f64::consts::PI;

use rustc_hash::FxHashMap;

use crate::Result;
use crate::design::load::{
    BoltPlacement, BoltSolver, DesignContext, LoadKind, LoadReport, MassSum, PixelState, Plan,
};
use crate::design::pixels::LayerExtra;
use crate::physics::lp::{Infeasible, PointMass};
use crate::profiles::BoltType;
use crate::util::geom2d::Polygon;

/// A pixel counts as wholly inside C_i from this fraction of its area: the regions' offsets sit a few
/// micrometres off the pixel lines; a cell may overhang C by 1 % of a pixel (its hole never does).
const FULL_FRACTION: f64 = 1.0 - 1e-2;
/// Sides of the polygon cut for a round hole (circumscribed, so the bolt always fits).
const HOLE_SIDES: usize = 32;
/// Fractional bolts added back one by one when the wood alone cannot absorb the rounding.
const MAX_REPAIRS: usize = 8;

/// The geometry of one bolt type on one design's layers.
#[derive(Debug, Clone, Copy)]
struct BoltGeometry {
    /// Layers a bolt spans.
    k: usize,
    /// Of those, layers (from the bottom) that get the head hole.
    head_layers: usize,
    /// Cell side in pixels.
    n: i32,
    /// Pixel size (mm).
    p: f64,
    /// Centre of mass above the bottom of the bolt's first layer (mm).
    s_center_mm: f64,
    /// Offset of the cell grid from the pixel grid (pixels), chosen to fit the most bolts.
    offset: (i32, i32),
}

impl BoltGeometry {
    fn new(b: &BoltType, t: f64, p: f64) -> BoltGeometry {
        let k = ((b.overall_length_mm() / t) - 1e-9).ceil().max(1.0) as usize;
        let head_layers = ((b.head_height_mm / t) - 1e-9).ceil().clamp(1.0, k as f64) as usize;
        let n = ((b.pitch_mm() / p) - 1e-9).ceil().max(1.0) as i32;
        // Head: a hexagon (3 sqrt(3) / 8 e^2 in area); shank: a cylinder.
        let vh = 3.0 * 3f64.sqrt() / 8.0 * b.head_across_corners_mm.powi(2) * b.head_height_mm;
        let vs = PI / 4.0 * b.shank_diameter_mm.powi(2) * b.length_mm;
        let s_center_mm =
            (vh * 0.5 * b.head_height_mm + vs * (b.head_height_mm + 0.5 * b.length_mm)) / (vh + vs);
        BoltGeometry {
            k,
            head_layers,
            n,
            p,
            s_center_mm,
            offset: (0, 0),
        }
    }
    /// The cell holding pixel `(col, row)`.
    fn cell_of(&self, col: i32, row: i32) -> (i32, i32) {
        (
            (col - self.offset.0).div_euclid(self.n),
            (row - self.offset.1).div_euclid(self.n),
        )
    }
    /// Centre of cell `(bc, br)` in the layer frame (mm).
    fn center(&self, cell: (i32, i32)) -> [f64; 2] {
        let n = self.n as f64;
        [
            ((cell.0 as f64 + 0.5) * n + self.offset.0 as f64) * self.p,
            ((cell.1 as f64 + 0.5) * n + self.offset.1 as f64) * self.p,
        ]
    }
}

/// A regular polygon around a circle of `diameter_mm` at `c`, counter-clockwise.
fn hole(c: [f64; 2], diameter_mm: f64) -> Polygon {
    let r = 0.5 * diameter_mm / (PI / HOLE_SIDES as f64).cos();
    Polygon {
        outer: (0..HOLE_SIDES)
            .map(|q| {
                let a = 2.0 * PI * q as f64 / HOLE_SIDES as f64;
                [c[0] + r * a.cos(), c[1] + r * a.sin()]
            })
            .collect(),
        holes: vec![],
    }
}

/// One possible bolt.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    layer: usize,
    cell: (i32, i32),
    /// Bolt mass minus the wood of its holes (g) and where that net mass sits (mm).
    net: PointMass,
}

/// Plan bolts of type `bolt` for `ctx`.
pub fn plan(ctx: &DesignContext, bolt: &BoltType) -> Result<std::result::Result<Plan, Infeasible>> {
    match candidates(ctx, bolt) {
        Ok(c) => plan_from(ctx, bolt, &c),
        Err(why) => Ok(Err(why)),
    }
}

/// Where bolts of one type can go in one stack on one placement of the mounting grid: the cell
/// grid and every candidate with its net mass. Given the grid's offset it depends on the pixels
/// and layers only, not on the target, so a waterline sweep builds it once per offset.
#[derive(Debug, Clone)]
pub struct BoltCandidates {
    g: BoltGeometry,
    candidates: Vec<Candidate>,
}

/// The [`BoltCandidates`] of `bolt` in `ctx`'s stack, or why no bolt fits it.
pub fn candidates(
    ctx: &DesignContext,
    bolt: &BoltType,
) -> std::result::Result<BoltCandidates, Infeasible> {
    candidates_at(ctx, bolt, grid_offset(ctx, bolt)?)
}

/// Where the mounting grid goes (pixels, each axis in `0..n`): the offset with the most
/// candidates, ties to the one centred nearest the target's centre of buoyancy (so it may move
/// with the waterline); or why no bolt fits the stack.
pub fn grid_offset(
    ctx: &DesignContext,
    bolt: &BoltType,
) -> std::result::Result<(i32, i32), Infeasible> {
    let g = BoltGeometry::new(bolt, ctx.thickness_mm, ctx.grid.pixel_mm());
    spans_stack(ctx, bolt, &g)?;
    Ok(best_offset(ctx, &g))
}

/// `NoRoom` when the bolt spans more layers than the stack has.
fn spans_stack(
    ctx: &DesignContext,
    bolt: &BoltType,
    g: &BoltGeometry,
) -> std::result::Result<(), Infeasible> {
    let nl = ctx.slices.len();
    if g.k > nl {
        return Err(Infeasible::NoRoom {
            what: format!(
                "a {} bolt: it is {:.1} mm long and spans {} layers, but the stack has {nl}",
                bolt.name,
                bolt.overall_length_mm(),
                g.k
            ),
        });
    }
    Ok(())
}

/// The [`BoltCandidates`] of `bolt` with the mounting grid at `offset` (from [`grid_offset`]).
pub fn candidates_at(
    ctx: &DesignContext,
    bolt: &BoltType,
    offset: (i32, i32),
) -> std::result::Result<BoltCandidates, Infeasible> {
    let mut g = BoltGeometry::new(bolt, ctx.thickness_mm, ctx.grid.pixel_mm());
    spans_stack(ctx, bolt, &g)?;
    g.offset = offset;
    let nl = ctx.slices.len();
    let pixels = ctx.grid.pixels();
    let full = ctx.grid.pixel_mm().powi(2) * FULL_FRACTION;
    // Cells whose every pixel lies wholly inside C_j, per layer.
    let mut whole: Vec<FxHashMap<(i32, i32), i32>> = vec![FxHashMap::default(); nl];
    for px in pixels {
        if px.area_mm2 >= full {
            *whole[px.layer as usize]
                .entry(g.cell_of(px.col, px.row))
                .or_default() += 1;
        }
    }
    let cells_in = |j: usize| -> Vec<(i32, i32)> {
        let mut v: Vec<(i32, i32)> = whole[j]
            .iter()
            .filter(|&(_, &c)| c == g.n * g.n)
            .map(|(&k, _)| k)
            .collect();
        v.sort_unstable();
        v
    };
    let frame = ctx.slices.frame();
    let t = ctx.thickness_mm;
    let rho = ctx.wood_density_g_cm3;
    let mut candidates = Vec::new();
    for i in 0..=(nl - g.k) {
        for cell in cells_in(i) {
            if !(i + 1..i + g.k).all(|j| whole[j].get(&cell) == Some(&(g.n * g.n))) {
                continue;
            }
            let c = g.center(cell);
            let mut net = MassSum::default();
            net.add(
                bolt.mass_g,
                frame.to_world(c, ctx.slices.span_mm(i)[0] + g.s_center_mm),
            );
            for j in i..i + g.k {
                let d = if j - i < g.head_layers {
                    bolt.head_hole_mm()
                } else {
                    bolt.shank_hole_mm()
                };
                let a = hole(c, d).area();
                net.add(
                    -a * t * rho / 1000.0,
                    frame.to_world(c, ctx.slices.mid_mm(j)),
                );
            }
            candidates.push(Candidate {
                layer: i,
                cell,
                net: net.point(),
            });
        }
    }
    if candidates.is_empty() {
        return Err(Infeasible::NoRoom {
            what: format!(
                "a {} bolt: no {:.1} mm cell lies inside the cuttable region of {} consecutive \
                 layers (E_i is empty); use a shorter or thinner bolt, thinner walls or smaller \
                 pixels",
                bolt.name,
                g.n as f64 * g.p,
                g.k
            ),
        });
    }
    Ok(BoltCandidates { g, candidates })
}

/// The heaviest the object can be with bolts at these candidates and the wood left solid (g;
/// the LP bound behind "too light even with bolts"), the same for every target.
pub fn heaviest_g(ctx: &DesignContext, c: &BoltCandidates) -> Result<f64> {
    place::heaviest_g(ctx, &c.g, &c.candidates)
}

/// The bolt plan for `ctx`'s target from candidates built by [`candidates`] for the same stack.
pub fn plan_from(
    ctx: &DesignContext,
    bolt: &BoltType,
    c: &BoltCandidates,
) -> Result<std::result::Result<Plan, Infeasible>> {
    let placed = match place::place(ctx, &c.g, &c.candidates)? {
        Ok(p) => p,
        Err(why) => return Ok(Err(why)),
    };
    finish(ctx, bolt, &c.g, &c.candidates, placed)
}

/// The offset of the cell grid (in pixels, each axis in 0..n) that gives the most bolt
/// candidates: cells whose n x n pixels are all wholly inside C_j for k consecutive layers.
fn best_offset(ctx: &DesignContext, g: &BoltGeometry) -> (i32, i32) {
    let pixels = ctx.grid.pixels();
    let nl = ctx.slices.len();
    let full = g.p * g.p * FULL_FRACTION;
    let (mut c0, mut r0, mut c1, mut r1) = (i32::MAX, i32::MAX, i32::MIN, i32::MIN);
    for px in pixels {
        c0 = c0.min(px.col);
        r0 = r0.min(px.row);
        c1 = c1.max(px.col);
        r1 = r1.max(px.row);
    }
    if c0 > c1 {
        return (0, 0);
    }
    let (w, h) = ((c1 - c0 + 1) as usize, (r1 - r0 + 1) as usize);
    // run[j][pixel]: consecutive layers up to j where the pixel is wholly inside C.
    let mut run = vec![vec![0u16; w * h]; nl];
    let mut full_at = vec![vec![false; w * h]; nl];
    for px in pixels {
        if px.area_mm2 >= full {
            full_at[px.layer as usize][(px.row - r0) as usize * w + (px.col - c0) as usize] = true;
        }
    }
    for j in 0..nl {
        for q in 0..w * h {
            if full_at[j][q] {
                run[j][q] = if j > 0 { run[j - 1][q] + 1 } else { 1 };
            }
        }
    }
    let n = g.n as usize;
    let mut counts = vec![0usize; n * n];
    // Sum of candidate cell centres per offset (pixels), to prefer a grid centred on C_B.
    let mut sums = vec![[0.0f64; 2]; n * n];
    let mut sat = vec![0u32; (w + 1) * (h + 1)];
    for top in g.k - 1..nl {
        // Summed-area table of the pixels inside C on all k layers ending at `top`.
        for y in 0..h {
            let mut row_sum = 0u32;
            for x in 0..w {
                row_sum += u32::from(run[top][y * w + x] as usize >= g.k);
                sat[(y + 1) * (w + 1) + x + 1] = sat[y * (w + 1) + x + 1] + row_sum;
            }
        }
        let area = |x: usize, y: usize| -> u32 {
            sat[(y + n) * (w + 1) + x + n] + sat[y * (w + 1) + x]
                - sat[y * (w + 1) + x + n]
                - sat[(y + n) * (w + 1) + x]
        };
        for oy in 0..n {
            for ox in 0..n {
                // Offsets are taken modulo n in absolute pixel coordinates.
                let sx = (ox as i32 - c0).rem_euclid(n as i32) as usize;
                let sy = (oy as i32 - r0).rem_euclid(n as i32) as usize;
                let mut y = sy;
                while y + n <= h {
                    let mut x = sx;
                    while x + n <= w {
                        if area(x, y) == (n * n) as u32 {
                            counts[oy * n + ox] += 1;
                            sums[oy * n + ox][0] += (c0 + x as i32) as f64 + 0.5 * n as f64;
                            sums[oy * n + ox][1] += (r0 + y as i32) as f64 + 0.5 * n as f64;
                        }
                        x += n;
                    }
                    y += n;
                }
            }
        }
    }
    // Most candidates first; among those, the grid whose candidates centre nearest C_B (in
    // pixels), so a symmetric model gets a symmetric grid.
    let cb = ctx.target.center_xy_mm;
    let cb = ctx.slices.frame().to_layer([cb[0], cb[1], 0.0]);
    let off_centre = |q: usize| {
        let k = counts[q].max(1) as f64;
        let (du, dv) = (sums[q][0] / k - cb[0] / g.p, sums[q][1] / k - cb[1] / g.p);
        du * du + dv * dv
    };
    let most = counts.iter().copied().max().unwrap_or(0);
    let best = (0..n * n)
        .filter(|&q| counts[q] == most)
        .min_by(|&a, &b| off_centre(a).total_cmp(&off_centre(b)).then(a.cmp(&b)))
        .unwrap_or(0);
    ((best % n) as i32, (best / n) as i32)
}

/// Stage 2: fix the chosen bolts and their mounting grid, re-solve the wood, build the plan.
fn finish(
    ctx: &DesignContext,
    bolt: &BoltType,
    g: &BoltGeometry,
    cands: &[Candidate],
    placed: place::Placement,
) -> Result<std::result::Result<Plan, Infeasible>> {
    let mut chosen = placed.chosen;
    let mut spare = placed.spare.into_iter();
    let mut repairs = 0;
    loop {
        let mut grid_cells: FxHashMap<(usize, (i32, i32)), ()> = FxHashMap::default();
        let mut dense = MassSum::default();
        for &i in &chosen {
            let c = &cands[i];
            for j in c.layer.saturating_sub(1)..c.layer + g.k {
                grid_cells.insert((j, c.cell), ());
            }
            dense.add(c.net.mass_g, c.net.centroid_mm);
        }
        let state: Vec<PixelState> = ctx
            .grid
            .pixels()
            .iter()
            .map(|px| {
                let cell = g.cell_of(px.col, px.row);
                if grid_cells.contains_key(&(px.layer as usize, cell)) {
                    PixelState::Wood
                } else {
                    PixelState::Free
                }
            })
            .collect();
        match ctx.solve_wood(&state, dense.point())? {
            Ok((removed, solution)) => {
                return Ok(Ok(build_plan(
                    ctx,
                    bolt,
                    g,
                    cands,
                    &chosen,
                    removed,
                    solution,
                    placed.solver,
                )));
            }
            Err(why) => {
                // Rounding down left it too light: add the best fractional bolt that fits.
                let next = spare.by_ref().find(|&i| {
                    let c = &cands[i];
                    chosen.iter().all(|&o| {
                        let d = &cands[o];
                        d.cell != c.cell || d.layer + g.k <= c.layer || c.layer + g.k <= d.layer
                    })
                });
                match (why, next) {
                    (Infeasible::TooLight { .. }, Some(i)) if repairs < MAX_REPAIRS => {
                        chosen.push(i);
                        repairs += 1;
                    }
                    (why, _) => return Ok(Err(why)),
                }
            }
        }
    }
}

/// The plan of the chosen bolts: holes, kept mounting grid, placements.
#[allow(clippy::too_many_arguments)]
fn build_plan(
    ctx: &DesignContext,
    bolt: &BoltType,
    g: &BoltGeometry,
    cands: &[Candidate],
    chosen: &[usize],
    removed: crate::design::load::Removed,
    solution: crate::physics::lp::FillSolution,
    solver: BoltSolver,
) -> Plan {
    let nl = ctx.slices.len();
    let frame = ctx.slices.frame();
    let mut extra = vec![LayerExtra::default(); nl];
    let mut order: Vec<usize> = chosen.to_vec();
    order.sort_by_key(|&i| (cands[i].layer, cands[i].cell));
    let side = g.n as f64 * g.p;
    let mut bolts = Vec::with_capacity(order.len());
    for &i in &order {
        let c = &cands[i];
        let center = g.center(c.cell);
        // A point of the mounting grid outside the hole: near the cell's corner.
        let corner = [center[0] - 0.45 * side, center[1] - 0.45 * side];
        for j in c.layer.saturating_sub(1)..c.layer + g.k {
            extra[j].keep_uv_mm.push(corner);
            if j >= c.layer {
                let d = if j - c.layer < g.head_layers {
                    bolt.head_hole_mm()
                } else {
                    bolt.shank_hole_mm()
                };
                extra[j].holes.push(hole(center, d));
            }
        }
        bolts.push(BoltPlacement {
            layer_start: c.layer,
            layers: g.k,
            center_uv_mm: center,
            center_mm: frame.to_world(center, ctx.slices.span_mm(c.layer)[0] + g.s_center_mm),
            mass_g: bolt.mass_g,
        });
    }
    Plan {
        removed,
        extra,
        cast: vec![],
        load: LoadReport {
            load: LoadKind::Bolts,
            bolt: Some(bolt.name.clone()),
            bolt_solver: Some(solver),
            bolts,
            ..LoadReport::default()
        },
        solution,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m8() -> BoltType {
        crate::profiles::Catalog::new(None).bolt("M8x40").unwrap()
    }

    #[test]
    fn geometry_of_an_m8_on_eighth_inch_plywood() {
        let g = BoltGeometry::new(&m8(), 3.175, 2.0);
        // 45.3 mm over 3.175 mm layers: 14.3 -> 15 layers; the 5.3 mm head takes 2.
        assert_eq!(g.k, 15);
        assert_eq!(g.head_layers, 2);
        // Pitch 14.98 + 6 = 20.98 mm -> 11 pixels of 2 mm.
        assert_eq!(g.n, 11);
        assert!(g.s_center_mm > 5.3 && g.s_center_mm < 25.3);
    }

    #[test]
    fn holes_contain_their_circle() {
        let h = hole([1.0, 2.0], 10.0);
        for p in &h.outer {
            let r = ((p[0] - 1.0).powi(2) + (p[1] - 2.0).powi(2)).sqrt();
            assert!(r >= 5.0);
        }
        // Edge midpoints (the closest points to the centre) are on the circle.
        let (a, b) = (h.outer[0], h.outer[1]);
        let mid = [(a[0] + b[0]) / 2.0 - 1.0, (a[1] + b[1]) / 2.0 - 2.0];
        assert!(((mid[0].powi(2) + mid[1].powi(2)).sqrt() - 5.0).abs() < 1e-9);
    }
}
