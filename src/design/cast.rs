//! Casting dense material into a pocket with an integrated mold (paper Sec. 8.2).
//!
//! The pocket is a set `S` of pixels of the regions `C_i` that are cut away and filled with the
//! casting material; the mold is wood of the layers themselves: every pixel closer than `T_wall` to
//! a cast pixel of its own layer, or to the footprint of a cast pixel of the layer just below or
//! above, is fixed wood, so the pocket is closed below (floor), above (lid) and around. Each 3D
//! connected pocket gets a pour channel: a square column of pixels from its casting straight up
//! through every layer above to the outside (cut as pixels inside `C_j`, as a hole through the
//! shell elsewhere); the channel is filled by the pour too.
//!
//! Method: iteration 0 solves the LP with every pixel a cast-or-void variable (no mold). Each
//! iteration then builds the mold and channels around the current pocket, fixes them, and solves
//! again with cast variables over the pocket (it can only shrink) and wood variables over every
//! other free pixel, so hollowing and loading are optimised together. The mismatch is the change in
//! F_G and C_G between "the pocket the mold was built for, full" and the new solution; below
//! [`MASS_TOLERANCE_FRACTION`] of the target and [`CG_TOLERANCE_MM`] the pocket is final. A last
//! wood-only LP (band method) with the casting fixed makes the rounded design meet the mass and
//! C_G to pixel precision.

use rustc_hash::FxHashSet;

use crate::design::load::{DesignContext, LoadKind, LoadReport, MassSum, PixelState, Plan};
use crate::design::pixels::LayerExtra;
use crate::physics::lp::{self, FillVar, Infeasible};
use crate::profiles::CastMaterial;
use crate::util::geom2d::{self, BoolOp, Fill, MultiPolygon, Polygon};
use crate::{Error, Result};

/// Smallest upward component of the slice direction for casting: the layers must stack upward so
/// the pocket's floor is below it and the pour runs down the channel.
pub const MIN_SLICE_UP: f64 = 0.7;
/// Smallest side of the pour channel (mm); the channel is a square of whole pixels at least this wide.
pub const CHANNEL_MM: f64 = 8.0;
/// Most mold iterations before the pocket is taken as it is.
pub const MAX_MOLD_ITERATIONS: usize = 10;
/// Converged when the mass mismatch is below this fraction of the target mass.
pub const MASS_TOLERANCE_FRACTION: f64 = 5e-4;
/// Converged when the C_G mismatch is below this (mm).
pub const CG_TOLERANCE_MM: f64 = 0.05;
/// Channel positions tried per pocket, best first, before the pocket is given up.
const CHANNEL_CANDIDATES: usize = 400;
/// A value at least this is a full cast pixel (the pocket is rounded down, see [`plan`]).
const FULL_VALUE: f64 = 1.0 - 1e-6;
/// A pixel covering at least this fraction of its square counts as full.
const FULL_PIXEL: f64 = 1.0 - 1e-9;

/// Plan a cast pocket and its mold for `ctx` with `material`: `Ok(Err(..))` explains why no cast
/// design meets the request; errors are bad input (slice direction, material density).
///
/// The pocket is rounded down (only pixels the LP fills completely are cast): the rounding then
/// only makes the object lighter, which the free wood of the last LP can make up, whereas a
/// rounded-up pocket could be too heavy for any hollowing.
pub fn plan(
    ctx: &DesignContext,
    material: &CastMaterial,
) -> Result<std::result::Result<Plan, Infeasible>> {
    let n = ctx.slices.frame().n();
    if n[2] < MIN_SLICE_UP {
        return Err(Error::Invalid(format!(
            "{}: casting needs the layers stacked upward (slice direction with z >= {MIN_SLICE_UP}), \
             but the slice direction is [{:.3}, {:.3}, {:.3}]; slice along +z or pose the model so",
            ctx.path.display(),
            n[0],
            n[1],
            n[2]
        )));
    }
    if !(material.density_g_cm3.is_finite() && material.density_g_cm3 > ctx.wood_density_g_cm3) {
        return Err(Error::Invalid(format!(
            "casting material {} ({} g/cm3) must be denser than the wood ({} g/cm3) to load it",
            material.name, material.density_g_cm3, ctx.wood_density_g_cm3
        )));
    }
    let cells = Cells::new(ctx);
    let ratio = material.density_g_cm3 / ctx.wood_density_g_cm3;
    let npx = ctx.grid.len();
    // Iteration 0: every pixel cast or void, no mold yet.
    let mut pocket = vec![true; npx];
    let layout0 = Layout {
        state: vec![PixelState::Void; npx],
        channels: Vec::new(),
        fixed_net: MassSum::default(),
        released: 0,
    };
    let (values, _) = match solve_with_pocket(ctx, &layout0, &pocket, ratio)? {
        Ok(r) => r,
        Err(why) => return Ok(Err(why)),
    };
    round_down(&mut pocket, &values);
    let mut iterations = 0;
    let mut converged = false;
    loop {
        let layout = build_layout(ctx, &cells, &mut pocket, ratio);
        if layout.released > 0 && !pocket.iter().any(|&x| x) {
            return Err(Error::Invalid(format!(
                "{}: no pour channel fits: no square of {CHANNEL_MM} mm over the casting runs straight \
                 up to the outside inside the walls (T_wall {} mm) of every layer above; try another pose \
                 or thinner walls",
                ctx.path.display(),
                ctx.wall_mm
            )));
        }
        if (converged && layout.released == 0) || iterations >= MAX_MOLD_ITERATIONS {
            return finish(ctx, &cells, &pocket, &layout, material, iterations);
        }
        iterations += 1;
        let (values, mismatch) = match solve_with_pocket(ctx, &layout, &pocket, ratio)? {
            Ok(r) => r,
            Err(why) => return Ok(Err(why)),
        };
        converged = mismatch.mass_g <= MASS_TOLERANCE_FRACTION * ctx.target.mass_g
            && mismatch.cg_mm <= CG_TOLERANCE_MM;
        round_down(&mut pocket, &values);
    }
}

/// Keep in the pocket only the pixels whose cast value is full; `values` are per pocket pixel in
/// pixel order.
fn round_down(pocket: &mut [bool], values: &[f64]) {
    for (k, p) in pocket.iter_mut().filter(|p| **p).enumerate() {
        *p = values[k] >= FULL_VALUE;
    }
}

/// How far the pocket the mold was built for, full, is from the solution (paper Fig. 12's gap).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Mismatch {
    /// Cast mass the solution left out of the pocket (g).
    mass_g: f64,
    /// Distance between the two centres of gravity (mm).
    cg_mm: f64,
}

/// Solve the LP with cast variables over `pocket` (mass `ratio` times the pixel's wood) and wood
/// variables over the `Free` pixels of `layout`; returns the cast values (pocket pixels in pixel
/// order) and the mismatch with the full pocket.
fn solve_with_pocket(
    ctx: &DesignContext,
    layout: &Layout,
    pocket: &[bool],
    ratio: f64,
) -> Result<std::result::Result<(Vec<f64>, Mismatch), Infeasible>> {
    let (mut problem, _) = ctx.wood_problem(&layout.state, layout.fixed_net.point());
    let first_cast = problem.vars.len();
    for (p, _) in ctx.grid.pixels().iter().zip(pocket).filter(|(_, s)| **s) {
        problem.vars.push(FillVar {
            mass_g: p.mass_g * ratio,
            centroid_mm: p.centroid_mm,
        });
    }
    let sol = match lp::solve(&problem)? {
        Ok(s) => s,
        Err(why) => return Ok(Err(why)),
    };
    let (m, g) = lp::mass_properties(&problem, &sol.values);
    let mut gap = MassSum::default();
    for (v, x) in problem.vars[first_cast..]
        .iter()
        .zip(&sol.values[first_cast..])
    {
        gap.add(v.mass_g * (1.0 - x), v.centroid_mm);
    }
    let full_m = m + gap.mass_g;
    let cg_mm = if full_m > 0.0 {
        (0..3)
            .map(|k| ((m * g[k] + gap.moment_g_mm[k]) / full_m - g[k]).powi(2))
            .sum::<f64>()
            .sqrt()
    } else {
        0.0
    };
    let values = sol.values[first_cast..].to_vec();
    Ok(Ok((
        values,
        Mismatch {
            mass_g: gap.mass_g,
            cg_mm,
        },
    )))
}

/// Dense index of every pixel cell of every layer over the grid's column and row range.
struct Cells {
    c0: i32,
    r0: i32,
    nc: usize,
    nr: usize,
    /// Pixel index per cell (`u32::MAX`: no pixel of C there).
    pixel: Vec<u32>,
}

impl Cells {
    fn new(ctx: &DesignContext) -> Cells {
        let px = ctx.grid.pixels();
        let (mut c0, mut r0, mut c1, mut r1) = (i32::MAX, i32::MAX, i32::MIN, i32::MIN);
        for p in px {
            c0 = c0.min(p.col);
            r0 = r0.min(p.row);
            c1 = c1.max(p.col);
            r1 = r1.max(p.row);
        }
        if px.is_empty() {
            (c0, r0, c1, r1) = (0, 0, 0, 0);
        }
        let (nc, nr) = ((c1 - c0 + 1) as usize, (r1 - r0 + 1) as usize);
        let mut pixel = vec![u32::MAX; ctx.slices.len() * nc * nr];
        for (i, p) in px.iter().enumerate() {
            let k = p.layer as usize * nc * nr + (p.row - r0) as usize * nc + (p.col - c0) as usize;
            pixel[k] = i as u32;
        }
        Cells {
            c0,
            r0,
            nc,
            nr,
            pixel,
        }
    }

    /// Cell index of `(layer, col, row)` if inside the range.
    fn at(&self, layer: usize, col: i32, row: i32) -> Option<usize> {
        let (c, r) = (col - self.c0, row - self.r0);
        if c < 0 || r < 0 || c as usize >= self.nc || r as usize >= self.nr {
            return None;
        }
        Some(layer * self.nc * self.nr + r as usize * self.nc + c as usize)
    }

    /// Pixel index at `(layer, col, row)`, if that cell is a pixel of `C_layer`.
    fn pixel(&self, layer: usize, col: i32, row: i32) -> Option<usize> {
        self.at(layer, col, row)
            .map(|k| self.pixel[k])
            .filter(|&p| p != u32::MAX)
            .map(|p| p as usize)
    }
}

/// A pour channel: a square column of `side` x `side` pixel cells with lower-left cell
/// `(col, row)` above the casting it feeds (cast full in layer `from - 1`). Layers `from..=to`
/// hold the square wholly inside `W(A_j)` and are poured full; layers `to + 1..=top` are its mouth,
/// where the square breaks through a sloping outline: cut (square ∩ A_j) but not poured, since the
/// pour spills out of the first opening.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Channel {
    col: i32,
    row: i32,
    side: i32,
    from: usize,
    to: usize,
    top: usize,
}

impl Channel {
    /// The channel's square in the layer frame `[u0, v0, u1, v1]` (mm).
    fn square(&self, p: f64) -> [f64; 4] {
        [
            self.col as f64 * p,
            self.row as f64 * p,
            (self.col + self.side) as f64 * p,
            (self.row + self.side) as f64 * p,
        ]
    }
    /// Its cells `(col, row)`.
    fn cells(&self) -> impl Iterator<Item = (i32, i32)> + '_ {
        (0..self.side)
            .flat_map(move |dr| (0..self.side).map(move |dc| (self.col + dc, self.row + dr)))
    }
}

/// The square `sq` as a polygon.
fn square_polygon(sq: [f64; 4]) -> Polygon {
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
fn mouth_piece(ctx: &DesignContext, sq: [f64; 4], j: usize) -> (MultiPolygon, f64, [f64; 2]) {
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

/// The mold and channels built around one pocket.
struct Layout {
    /// Per pixel, for the wood LP: pocket and channel pixels `Void`, mold `Wood`, the rest `Free`.
    state: Vec<PixelState>,
    /// The pour channels, one per pocket component.
    channels: Vec<Channel>,
    /// Fixed mass the channels add beyond their pixels: cast material in them, less the shell wood
    /// their holes cut (g, posed frame).
    fixed_net: MassSum,
    /// Pocket components given up for want of a channel (their pixels left the pocket).
    released: usize,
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

/// Build the channels and the mold around `pocket`; components of the pocket with no possible
/// channel leave it (counted in `released`).
fn build_layout(ctx: &DesignContext, cells: &Cells, pocket: &mut [bool], ratio: f64) -> Layout {
    let px = ctx.grid.pixels();
    let p = ctx.grid.pixel_mm();
    let side = (CHANNEL_MM / p - 1e-9).ceil().max(1.0) as i32;
    let mut channels = Vec::new();
    let mut released = 0;
    for comp in components(ctx, cells, pocket) {
        match find_channel(ctx, cells, pocket, &comp, side) {
            Some(ch) => channels.push(ch),
            None => {
                released += 1;
                for &i in &comp {
                    pocket[i] = false;
                }
            }
        }
    }
    // Cast cells: the pocket plus the channel squares.
    let per_layer = cells.nc * cells.nr;
    let nl = ctx.slices.len();
    let mut cast = vec![false; nl * per_layer];
    for (i, q) in px.iter().enumerate() {
        if pocket[i] {
            cast[cells.at(q.layer as usize, q.col, q.row).expect("own cell")] = true;
        }
    }
    let t = ctx.thickness_mm;
    let rho_cast = ctx.wood_density_g_cm3 * ratio / 1000.0;
    let rho_wood = ctx.wood_density_g_cm3 / 1000.0;
    let mut fixed_net = MassSum::default();
    let mut state = vec![PixelState::Free; px.len()];
    for ch in &channels {
        for j in ch.from..=ch.to {
            let s = ctx.slices.mid_mm(j);
            for (c, r) in ch.cells() {
                cast[cells.at(j, c, r).expect("channel over pixels")] = true;
                let centre = [(c as f64 + 0.5) * p, (r as f64 + 0.5) * p];
                let full = p * p;
                let (pa, pc) = match cells.pixel(j, c, r) {
                    Some(k) => (px[k].area_mm2, px[k].centroid_uv_mm),
                    None => (0.0, centre),
                };
                // The part outside C_j: shell wood cut, cast poured.
                let shell = full - pa;
                if shell > 0.0 {
                    let uv = [
                        (full * centre[0] - pa * pc[0]) / shell,
                        (full * centre[1] - pa * pc[1]) / shell,
                    ];
                    let w = ctx.slices.frame().to_world(uv, s);
                    fixed_net.add(shell * t * (rho_cast - rho_wood), w);
                }
                // The pixel itself, unless the pocket already casts it.
                if let Some(k) = cells.pixel(j, c, r)
                    && !pocket[k]
                {
                    state[k] = PixelState::Void;
                    fixed_net.add(pa * t * rho_cast, px[k].centroid_mm);
                }
            }
        }
        // The mouth: cut, not poured; it still gets a mold so no hollow opens into it.
        for j in ch.to + 1..=ch.top {
            let (_, area, centre) = mouth_piece(ctx, ch.square(p), j);
            let mut shell = MassSum::default();
            shell.add(
                area,
                ctx.slices.frame().to_world(centre, ctx.slices.mid_mm(j)),
            );
            for (c, r) in ch.cells() {
                cast[cells.at(j, c, r).expect("channel over pixels")] = true;
                if let Some(k) = cells.pixel(j, c, r) {
                    shell.add(-px[k].area_mm2, px[k].centroid_mm);
                    if !pocket[k] {
                        state[k] = PixelState::Void;
                    }
                }
            }
            let sp = shell.point();
            fixed_net.add(-sp.mass_g * t * rho_wood, sp.centroid_mm);
        }
    }
    // Mold: 2D dilation by T_wall of each layer's cast cells, then every non-cast pixel within it
    // in its own layer or the layers just below and above.
    let offsets = wall_offsets(ctx.wall_mm, p);
    let mut near = vec![false; nl * per_layer];
    for l in 0..nl {
        for r in 0..cells.nr as i32 {
            for c in 0..cells.nc as i32 {
                let k = l * per_layer + r as usize * cells.nc + c as usize;
                if !cast[k] {
                    continue;
                }
                for &(dc, dr) in &offsets {
                    let (cc, rr) = (c + dc, r + dr);
                    if cc >= 0 && rr >= 0 && (cc as usize) < cells.nc && (rr as usize) < cells.nr {
                        near[l * per_layer + rr as usize * cells.nc + cc as usize] = true;
                    }
                }
            }
        }
    }
    for (i, q) in px.iter().enumerate() {
        let l = q.layer as usize;
        let k = cells.at(l, q.col, q.row).expect("own cell");
        if pocket[i] {
            state[i] = PixelState::Void;
            continue;
        }
        if cast[k] {
            continue; // a channel pixel, set above
        }
        let within =
            near[k] || (l > 0 && near[k - per_layer]) || (l + 1 < nl && near[k + per_layer]);
        if within {
            state[i] = PixelState::Wood;
        }
    }
    Layout {
        state,
        channels,
        fixed_net,
        released,
    }
}

/// Cell offsets `(dc, dr)` whose square lies closer than `wall_mm` to the square at `(0, 0)`
/// (pixel side `p` mm), the square itself included.
fn wall_offsets(wall_mm: f64, p: f64) -> Vec<(i32, i32)> {
    let m = (wall_mm / p).ceil() as i32 + 1;
    let gap = |d: i32| (d.abs() - 1).max(0) as f64 * p;
    let mut out = Vec::new();
    for dr in -m..=m {
        for dc in -m..=m {
            if gap(dc).powi(2) + gap(dr).powi(2) < wall_mm * wall_mm {
                out.push((dc, dr));
            }
        }
    }
    out
}

/// The 3D connected components of the pocket (pixels sharing a side in a layer, or the same cell
/// in neighbouring layers), each sorted, in order of their first pixel.
fn components(ctx: &DesignContext, cells: &Cells, pocket: &[bool]) -> Vec<Vec<usize>> {
    let px = ctx.grid.pixels();
    let nl = ctx.slices.len();
    let mut seen = vec![false; px.len()];
    let mut out = Vec::new();
    for start in 0..px.len() {
        if !pocket[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        let mut comp = vec![start];
        let mut k = 0;
        while k < comp.len() {
            let q = px[comp[k]];
            k += 1;
            let l = q.layer as usize;
            let mut next = [None; 6];
            next[0] = cells.pixel(l, q.col - 1, q.row);
            next[1] = cells.pixel(l, q.col + 1, q.row);
            next[2] = cells.pixel(l, q.col, q.row - 1);
            next[3] = cells.pixel(l, q.col, q.row + 1);
            if l > 0 {
                next[4] = cells.pixel(l - 1, q.col, q.row);
            }
            if l + 1 < nl {
                next[5] = cells.pixel(l + 1, q.col, q.row);
            }
            for j in next.into_iter().flatten() {
                if pocket[j] && !seen[j] {
                    seen[j] = true;
                    comp.push(j);
                }
            }
        }
        comp.sort_unstable();
        out.push(comp);
    }
    out
}

/// The best pour channel for one pocket component: over a square of full pocket pixels as high as
/// possible and nearest the centre of the component's top layer, whose column above lies, layer by
/// layer, wholly inside the wall inset `W(A_j)` (so the shell keeps `T_wall` around it) up to a
/// layer from which it is wholly outside every `A_j` (open to the air).
fn find_channel(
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

/// The last step: the pocket fixed full with its mold and channels, the wood LP over the rest.
fn finish(
    ctx: &DesignContext,
    cells: &Cells,
    pocket: &[bool],
    layout: &Layout,
    material: &CastMaterial,
    iterations: usize,
) -> Result<std::result::Result<Plan, Infeasible>> {
    let px = ctx.grid.pixels();
    let p = ctx.grid.pixel_mm();
    let t = ctx.thickness_mm;
    let nl = ctx.slices.len();
    let frame = ctx.slices.frame();
    let rho_cast = material.density_g_cm3 / 1000.0;
    // What is poured: pocket pixels and channel squares (mm3, moments in mm4).
    let mut pour = MassSum::default();
    for (q, _) in px.iter().zip(pocket).filter(|(_, s)| **s) {
        pour.add(q.area_mm2 * t, q.centroid_mm);
    }
    let mut squares: Vec<Vec<[f64; 4]>> = vec![Vec::new(); nl];
    let mut mouths: Vec<MultiPolygon> = vec![Vec::new(); nl];
    for ch in &layout.channels {
        for (j, sq) in squares.iter_mut().enumerate().take(ch.to + 1).skip(ch.from) {
            let s = ctx.slices.mid_mm(j);
            for (c, r) in ch.cells() {
                let centre = [(c as f64 + 0.5) * p, (r as f64 + 0.5) * p];
                let (pa, pc) = match cells.pixel(j, c, r) {
                    Some(k) => (px[k].area_mm2, px[k].centroid_uv_mm),
                    None => (0.0, centre),
                };
                // Pocket pixels in the channel are counted above; the rest of the square is poured.
                let counted = cells.pixel(j, c, r).is_some_and(|k| pocket[k]);
                let (a, uv) = if counted {
                    let shell = p * p - pa;
                    if shell <= 0.0 {
                        continue;
                    }
                    (
                        shell,
                        [
                            (p * p * centre[0] - pa * pc[0]) / shell,
                            (p * p * centre[1] - pa * pc[1]) / shell,
                        ],
                    )
                } else {
                    (p * p, centre)
                };
                pour.add(a * t, frame.to_world(uv, s));
            }
            sq.push(ch.square(p));
        }
        for (j, m) in mouths
            .iter_mut()
            .enumerate()
            .take(ch.top + 1)
            .skip(ch.to + 1)
        {
            m.extend(mouth_piece(ctx, ch.square(p), j).0);
        }
    }
    let volume = pour.point();
    let cast_mass = volume.mass_g * rho_cast;
    // Dense mass for the wood LP: the pour, less the shell wood the channel holes cut.
    let mut dense = layout.fixed_net;
    for (q, _) in px.iter().zip(pocket).filter(|(_, s)| **s) {
        dense.add(q.area_mm2 * t * rho_cast, q.centroid_mm);
    }
    let (removed, solution) = match ctx.solve_wood(&layout.state, dense.point())? {
        Ok(r) => r,
        Err(why) => return Ok(Err(why)),
    };
    let g = ctx.slices.grid();
    let mut cast = Vec::with_capacity(nl);
    let mut extra = Vec::with_capacity(nl);
    for (j, sqs) in squares.iter().enumerate() {
        let layer_px = ctx.grid.layer_pixels(j);
        let base = if layer_px.is_empty() {
            0
        } else {
            ctx.grid
                .find(j, layer_px[0].col, layer_px[0].row)
                .unwrap_or(0)
        };
        let in_pocket: Vec<(i32, i32)> = layer_px
            .iter()
            .enumerate()
            .filter(|(k, _)| pocket[base + k])
            .map(|(_, q)| (q.col, q.row))
            .collect();
        let rects = row_runs(&in_pocket, p);
        let mut layer_cast: MultiPolygon = if rects.is_empty() {
            Vec::new()
        } else {
            let refs: Vec<&[[f64; 2]]> = rects.iter().map(Vec::as_slice).collect();
            geom2d::boolean_rings(
                g,
                &refs,
                &geom2d::rings(ctx.regions.cuttable(j)),
                BoolOp::Intersection,
                Fill::NonZero,
            )
        };
        let mut holes: MultiPolygon = sqs.iter().map(|&s| square_polygon(s)).collect();
        if !holes.is_empty() {
            layer_cast = geom2d::boolean(g, &layer_cast, &holes, BoolOp::Union);
        }
        holes.extend(mouths[j].iter().cloned());
        cast.push(layer_cast);
        extra.push(LayerExtra {
            holes,
            keep_uv_mm: keep_points(ctx, cells, &layout.state, j),
        });
    }
    let load = LoadReport {
        load: LoadKind::Cast,
        cast: Some(material.name.clone()),
        cast_density_g_cm3: material.density_g_cm3,
        cast_volume_mm3: volume.mass_g,
        cast_mass_g: cast_mass,
        cast_centroid_mm: volume.centroid_mm,
        mold_iterations: iterations,
        ..LoadReport::default()
    };
    Ok(Ok(Plan {
        removed,
        extra,
        cast,
        load,
        solution,
    }))
}

/// One rectangle per run of consecutive columns in a row of `cells` (pixel side `p` mm).
fn row_runs(cells: &[(i32, i32)], p: f64) -> Vec<Vec<[f64; 2]>> {
    let mut sorted = cells.to_vec();
    sorted.sort_unstable_by_key(|&(c, r)| (r, c));
    let mut out = Vec::new();
    let mut k = 0;
    while k < sorted.len() {
        let (c0, r) = sorted[k];
        let mut c1 = c0;
        while k + 1 < sorted.len() && sorted[k + 1] == (c1 + 1, r) {
            c1 += 1;
            k += 1;
        }
        k += 1;
        let (x0, x1, y0, y1) = (
            c0 as f64 * p,
            (c1 + 1) as f64 * p,
            r as f64 * p,
            (r + 1) as f64 * p,
        );
        out.push(vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]);
    }
    out
}

/// One keep point per side-connected group of full mold pixels of `layer` (its first pixel's
/// centre): a mold ring lying wholly inside `C_i` is held by the layers it is glued to, not loose.
/// Partial mold pixels touch the edge of `C_i`, so their wood reaches the shell and stays anyway.
fn keep_points(
    ctx: &DesignContext,
    cells: &Cells,
    state: &[PixelState],
    layer: usize,
) -> Vec<[f64; 2]> {
    let px = ctx.grid.pixels();
    let p = ctx.grid.pixel_mm();
    let layer_px = ctx.grid.layer_pixels(layer);
    let Some(first) = layer_px.first() else {
        return Vec::new();
    };
    let base = ctx
        .grid
        .find(layer, first.col, first.row)
        .expect("own pixel");
    let is_mold = |i: usize| state[i] == PixelState::Wood && px[i].area_mm2 >= FULL_PIXEL * p * p;
    let mut seen = vec![false; layer_px.len()];
    let mut out = Vec::new();
    for k in 0..layer_px.len() {
        if seen[k] || !is_mold(base + k) {
            continue;
        }
        seen[k] = true;
        let q = layer_px[k];
        out.push([(q.col as f64 + 0.5) * p, (q.row as f64 + 0.5) * p]);
        let mut stack = vec![base + k];
        while let Some(i) = stack.pop() {
            let q = px[i];
            for (dc, dr) in [(-1, 0), (1, 0), (0, -1), (0, 1)] {
                if let Some(j) = cells.pixel(layer, q.col + dc, q.row + dr)
                    && !seen[j - base]
                    && is_mold(j)
                {
                    seen[j - base] = true;
                    stack.push(j);
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::pixels::FillGrid;
    use crate::design::regions::Regions;
    use crate::design::slice::Slices;
    use crate::physics::lp::Target;

    fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Polygon {
        Polygon::rect(x0, y0, x1, y1)
    }

    /// A box of `n` layers of `w` x `d` mm, 3 mm thick, slices along `dir`.
    fn boxed(n: usize, w: f64, d: f64, dir: [f64; 3]) -> (Slices, Regions, FillGrid) {
        let s = Slices::from_outlines(dir, 0.0, 3.0, vec![vec![rect(0.0, 0.0, w, d)]; n]).unwrap();
        let r = Regions::new(&s, 6.0, 4.0).unwrap();
        let g = FillGrid::new(&s, &r, 2.0, 0.63).unwrap();
        (s, r, g)
    }

    fn ctx<'a>(s: &'a Slices, r: &'a Regions, g: &'a FillGrid, frac: f64) -> DesignContext<'a> {
        let mut solid = MassSum::default();
        for i in 0..s.len() {
            let a = s.area_mm2(i);
            let (_, c) = geom2d::ring_moments(&s.layer(i)[0].outer);
            solid.add(a * 3.0 * 0.63e-3, s.frame().to_world(c, s.mid_mm(i)));
        }
        let total = s.volume_mm3() * 1e-3;
        let centre = solid.point().centroid_mm;
        DesignContext {
            path: std::path::Path::new("box.stl"),
            slices: s,
            regions: r,
            grid: g,
            solid: solid.point(),
            target: Target {
                mass_g: frac * total,
                center_xy_mm: [centre[0], centre[1]],
                metacenter_z_mm: 1e4,
            },
            wood_density_g_cm3: 0.63,
            thickness_mm: 3.0,
            wall_mm: 6.0,
            overlap_mm: 4.0,
        }
    }

    fn cement() -> CastMaterial {
        CastMaterial {
            name: "cement".into(),
            description: String::new(),
            density_g_cm3: 2.37,
        }
    }

    #[test]
    fn wall_offsets_keep_the_wall_and_no_more() {
        let o = wall_offsets(6.0, 2.0);
        // Cells 3 apart leave a 4 mm gap (mold), 4 apart a 6 mm gap (free: the wall is exactly 6 mm).
        assert!(o.contains(&(3, 0)) && o.contains(&(0, -3)) && !o.contains(&(4, 0)));
        // Diagonal: gaps (4, 4) mm are 5.66 mm apart (mold), (4, 6) mm are not.
        assert!(o.contains(&(3, 3)) && o.contains(&(-3, -3)) && !o.contains(&(3, 4)));
        assert_eq!(o.len(), 49, "every cell within 3 of the centre, no other");
        assert!(o.contains(&(0, 0)));
    }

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
    fn mold_surrounds_the_pocket_and_the_channel_reaches_the_top() {
        let (s, r, g) = boxed(12, 80.0, 60.0, [0.0, 0.0, 1.0]);
        let c = ctx(&s, &r, &g, 0.8);
        let cells = Cells::new(&c);
        // A pocket: a 10 x 8 block of pixels in layers 2..5.
        let mut pocket: Vec<bool> = g
            .pixels()
            .iter()
            .map(|q| {
                (2..5).contains(&q.layer) && (15..25).contains(&q.col) && (11..19).contains(&q.row)
            })
            .collect();
        let before = pocket.iter().filter(|x| **x).count();
        let lay = build_layout(&c, &cells, &mut pocket, 2.37 / 0.63);
        assert_eq!(lay.released, 0);
        assert_eq!(pocket.iter().filter(|x| **x).count(), before);
        assert_eq!(lay.channels.len(), 1);
        let ch = lay.channels[0];
        assert_eq!((ch.from, ch.to, ch.top, ch.side), (5, 11, 11, 4));
        let offs = wall_offsets(6.0, 2.0);
        for (i, q) in g.pixels().iter().enumerate() {
            let l = q.layer as i32;
            let cast_at = |l: i32, c: i32, w: i32| {
                let in_pocket =
                    (2..5).contains(&l) && (15..25).contains(&c) && (11..19).contains(&w);
                let in_ch = (ch.from as i32..=ch.to as i32).contains(&l)
                    && (ch.col..ch.col + 4).contains(&c)
                    && (ch.row..ch.row + 4).contains(&w);
                in_pocket || in_ch
            };
            let here = cast_at(l, q.col, q.row);
            let near = (-1..=1).any(|dl| {
                offs.iter()
                    .any(|&(dc, dr)| cast_at(l + dl, q.col + dc, q.row + dr))
            });
            let want = if here {
                PixelState::Void
            } else if near {
                PixelState::Wood
            } else {
                PixelState::Free
            };
            assert_eq!(lay.state[i], want, "pixel {q:?}");
        }
        // The channel sits over the pocket's top layer, near its centre.
        assert!(
            (15..=21).contains(&ch.col) && (11..=15).contains(&ch.row),
            "{ch:?}"
        );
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

    #[test]
    fn heavy_box_is_cast_with_few_iterations_and_meets_the_target() {
        let (s, r, g) = boxed(12, 80.0, 60.0, [0.0, 0.0, 1.0]);
        // Solid plywood is 0.63 of the displaced water at full submersion; ask for 0.85.
        let c = ctx(&s, &r, &g, 0.85);
        assert!(matches!(
            c.hollow_only().unwrap(),
            Err(Infeasible::TooLight { .. })
        ));
        let plan = plan(&c, &cement()).unwrap().unwrap();
        let l = &plan.load;
        assert_eq!(l.load, LoadKind::Cast);
        assert!(
            l.mold_iterations >= 1 && l.mold_iterations <= MAX_MOLD_ITERATIONS,
            "{} iterations",
            l.mold_iterations
        );
        // Cast mass = volume x density; the cast centroid is below the box's middle (ballast low).
        assert!((l.cast_mass_g - l.cast_volume_mm3 * 2.37e-3).abs() < 1e-9 * l.cast_mass_g);
        assert!(
            l.cast_mass_g > 10.0 && l.cast_centroid_mm[2] < 18.0,
            "{l:?}"
        );
        // The cast polygons' volume is the reported one.
        let poly_vol: f64 = plan.cast.iter().map(|m| geom2d::multi_area(m) * 3.0).sum();
        assert!(
            (poly_vol - l.cast_volume_mm3).abs() < 1e-3 * l.cast_volume_mm3,
            "{poly_vol} vs {}",
            l.cast_volume_mm3
        );
        // The channel cuts the top layer (no pixels there) as a hole.
        assert!(!plan.extra[11].holes.is_empty());
        assert!(plan.extra.iter().any(|e| !e.keep_uv_mm.is_empty()));
        // The final LP plus the cast meets the target mass.
        let want = c.target.mass_g;
        let (mut wood, mut n) = (c.solid.mass_g, 0);
        for (layer, rem) in plan.removed.iter().enumerate() {
            for &(col, row) in rem {
                wood -= g.pixels()[g.find(layer, col, row).unwrap()].mass_g;
                n += 1;
            }
        }
        let holes: f64 = plan
            .extra
            .iter()
            .enumerate()
            .map(|(j, e)| {
                let cut: f64 = plan.removed[j]
                    .iter()
                    .filter(|&&(col, row)| {
                        e.holes.iter().any(|h| {
                            h.contains([(col as f64 + 0.5) * 2.0, (row as f64 + 0.5) * 2.0])
                        })
                    })
                    .map(|&(col, row)| g.pixels()[g.find(j, col, row).unwrap()].area_mm2)
                    .sum();
                (geom2d::multi_area(&e.holes) - cut) * 3.0 * 0.63e-3
            })
            .sum();
        let total = wood - holes + l.cast_mass_g;
        assert!(n > 0);
        assert!(
            (total - want).abs() < 0.01 * want,
            "mass {total} vs target {want}"
        );
    }

    #[test]
    fn sideways_slicing_and_light_materials_are_refused() {
        let (s, r, g) = boxed(6, 40.0, 40.0, [1.0, 0.0, 0.0]);
        let c = ctx(&s, &r, &g, 0.85);
        let e = plan(&c, &cement()).unwrap_err().to_string();
        assert!(e.contains("stacked upward"), "{e}");
        let (s, r, g) = boxed(6, 40.0, 40.0, [0.0, 0.0, 1.0]);
        let c = ctx(&s, &r, &g, 0.85);
        let cork = CastMaterial {
            density_g_cm3: 0.2,
            ..cement()
        };
        assert!(plan(&c, &cork).unwrap_err().to_string().contains("denser"));
    }

    #[test]
    fn too_light_even_cast_full_says_how_heavy_it_can_get() {
        let (s, r, g) = boxed(8, 60.0, 60.0, [0.0, 0.0, 1.0]);
        let mut c = ctx(&s, &r, &g, 0.85);
        c.target.mass_g *= 4.0;
        match plan(&c, &cement()).unwrap() {
            Err(Infeasible::TooLight {
                heaviest_g,
                target_g,
            }) => {
                // Shell plus every pixel cast.
                let shell = c.solid.mass_g - g.total_mass_g();
                let want = shell + g.total_mass_g() * 2.37 / 0.63;
                assert!(
                    (heaviest_g - want).abs() < 1e-6 * want,
                    "{heaviest_g} vs {want}"
                );
                assert!(heaviest_g < target_g);
            }
            other => panic!("expected too light, got {other:?}"),
        }
    }
}
