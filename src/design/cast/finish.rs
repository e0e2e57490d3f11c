//! The last step of casting: the pour's volume, the final wood LP with the casting fixed, and the
//! cast polygons and holes of every layer.

use crate::Result;
use crate::design::cast::channel::{mouth_piece, square_polygon};
use crate::design::cast::mold::Layout;
use crate::design::cast::{Cells, FULL_PIXEL};
use crate::design::load::{DesignContext, LoadKind, LoadReport, MassSum, PixelState, Plan};
use crate::design::pixels::LayerExtra;
use crate::physics::lp::Infeasible;
use crate::profiles::CastMaterial;
use crate::util::geom2d::{self, BoolOp, Fill, MultiPolygon};

/// The last step: the pocket fixed full with its mold and channels, the wood LP over the rest.
pub(super) fn finish(
    ctx: &DesignContext,
    cells: &Cells,
    pocket: &[bool],
    layout: &Layout,
    material: &CastMaterial,
    iterations: usize,
) -> Result<std::result::Result<Plan, Infeasible>> {
    let px = ctx.grid.pixels();
    let t = ctx.thickness_mm;
    let rho_cast = material.density_g_cm3 / 1000.0;
    let pour = poured(ctx, cells, pocket, layout);
    let volume = pour.volume.point();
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
    let (cast, extra) = cast_polygons(ctx, cells, pocket, layout, &pour);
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

/// What is poured, and where the channels cut.
struct Pour {
    /// Pocket pixels and channel squares (mm3, moments in mm4).
    volume: MassSum,
    /// Per layer, the squares of the channels poured there (layer frame, mm).
    squares: Vec<Vec<[f64; 4]>>,
    /// Per layer, the channel mouths cut there (layer frame, mm).
    mouths: Vec<MultiPolygon>,
}

/// The pour of `pocket` and the channels of `layout`.
fn poured(ctx: &DesignContext, cells: &Cells, pocket: &[bool], layout: &Layout) -> Pour {
    let px = ctx.grid.pixels();
    let p = ctx.grid.pixel_mm();
    let t = ctx.thickness_mm;
    let nl = ctx.slices.len();
    let frame = ctx.slices.frame();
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
    Pour {
        volume: pour,
        squares,
        mouths,
    }
}

/// Per layer, the cast polygons (the pocket's pixels clipped to `C_j`, with the channel squares)
/// and what the loading adds to the cut (channel squares and mouths as holes, the mold's keep
/// points).
fn cast_polygons(
    ctx: &DesignContext,
    cells: &Cells,
    pocket: &[bool],
    layout: &Layout,
    pour: &Pour,
) -> (Vec<MultiPolygon>, Vec<LayerExtra>) {
    let p = ctx.grid.pixel_mm();
    let nl = ctx.slices.len();
    let (squares, mouths) = (&pour.squares, &pour.mouths);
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
    (cast, extra)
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
