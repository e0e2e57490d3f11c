//! The mold around the casting: the channels placed over each pocket and every pixel closer than
//! `T_wall` to a cast cell kept as wood, so the pocket is closed below, above and around.

use crate::design::cast::channel::{Channel, find_channel, mouth_piece};
use crate::design::cast::{CHANNEL_MM, Cells};
use crate::design::load::{DesignContext, MassSum, PixelState};

/// The mold and channels built around one pocket.
pub(super) struct Layout {
    /// Per pixel, for the wood LP: pocket and channel pixels `Void`, mold `Wood`, the rest `Free`.
    pub(super) state: Vec<PixelState>,
    /// The pour channels, one per pocket component.
    pub(super) channels: Vec<Channel>,
    /// Fixed mass the channels add beyond their pixels: cast material in them, less the shell wood
    /// their holes cut (g, posed frame).
    pub(super) fixed_net: MassSum,
    /// Pocket components given up for want of a channel (their pixels left the pocket).
    pub(super) released: usize,
}

/// Build the channels and the mold around `pocket`; components of the pocket with no possible
/// channel leave it (counted in `released`).
pub(super) fn build_layout(
    ctx: &DesignContext,
    cells: &Cells,
    pocket: &mut [bool],
    ratio: f64,
) -> Layout {
    let px = ctx.grid.pixels();
    let (channels, released) = place_channels(ctx, cells, pocket);
    let mut fixed = Fixed {
        cast: pocket_cells(ctx, cells, pocket),
        state: vec![PixelState::Free; px.len()],
        net: MassSum::default(),
    };
    for ch in &channels {
        fix_poured(ctx, cells, pocket, ratio, ch, &mut fixed);
        fix_mouth(ctx, cells, pocket, ch, &mut fixed);
    }
    let Fixed {
        cast,
        mut state,
        net: fixed_net,
    } = fixed;
    mark_mold(ctx, cells, pocket, &cast, &mut state);
    Layout {
        state,
        channels,
        fixed_net,
        released,
    }
}

/// A channel for every 3D component of `pocket`; components with none leave the pocket. Returns the
/// channels and how many components were given up.
fn place_channels(
    ctx: &DesignContext,
    cells: &Cells,
    pocket: &mut [bool],
) -> (Vec<Channel>, usize) {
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
    (channels, released)
}

/// What the channels fix while the layout is built.
struct Fixed {
    /// Per cell of [`Cells`]: cast (pocket or channel).
    cast: Vec<bool>,
    /// Per pixel, as in [`Layout::state`].
    state: Vec<PixelState>,
    /// As [`Layout::fixed_net`].
    net: MassSum,
}

/// Cast cells, per cell of [`Cells`]: the pocket's to start with (the channels add theirs).
fn pocket_cells(ctx: &DesignContext, cells: &Cells, pocket: &[bool]) -> Vec<bool> {
    let px = ctx.grid.pixels();
    let per_layer = cells.nc * cells.nr;
    let nl = ctx.slices.len();
    let mut cast = vec![false; nl * per_layer];
    for (i, q) in px.iter().enumerate() {
        if pocket[i] {
            cast[cells.at(q.layer as usize, q.col, q.row).expect("own cell")] = true;
        }
    }
    cast
}

/// The poured part of channel `ch` (layers `from..=to`): its cells cast, its pixels `Void`, and
/// into `fixed_net` the cast it holds beyond the pocket less the shell wood its hole cuts.
fn fix_poured(
    ctx: &DesignContext,
    cells: &Cells,
    pocket: &[bool],
    ratio: f64,
    ch: &Channel,
    fixed: &mut Fixed,
) {
    let Fixed {
        cast,
        state,
        net: fixed_net,
    } = fixed;
    let px = ctx.grid.pixels();
    let p = ctx.grid.pixel_mm();
    let t = ctx.thickness_mm;
    let rho_cast = ctx.wood_density_g_cm3 * ratio / 1000.0;
    let rho_wood = ctx.wood_density_g_cm3 / 1000.0;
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
}

/// The mouth of channel `ch` (layers `to + 1..=top`): cut, not poured; its cells still count as
/// cast so it gets a mold and no hollow opens into it. Removes the shell wood it cuts from
/// `fixed_net`.
fn fix_mouth(ctx: &DesignContext, cells: &Cells, pocket: &[bool], ch: &Channel, fixed: &mut Fixed) {
    let Fixed {
        cast,
        state,
        net: fixed_net,
    } = fixed;
    let px = ctx.grid.pixels();
    let p = ctx.grid.pixel_mm();
    let t = ctx.thickness_mm;
    let rho_wood = ctx.wood_density_g_cm3 / 1000.0;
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

/// Mold: 2D dilation by T_wall of each layer's cast cells, then every non-cast pixel within it
/// in its own layer or the layers just below and above is `Wood`; pocket pixels are `Void`.
fn mark_mold(
    ctx: &DesignContext,
    cells: &Cells,
    pocket: &[bool],
    cast: &[bool],
    state: &mut [PixelState],
) {
    let px = ctx.grid.pixels();
    let p = ctx.grid.pixel_mm();
    let per_layer = cells.nc * cells.nr;
    let nl = ctx.slices.len();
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::cast::tests::{boxed, ctx};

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
}
