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

mod channel;
mod finish;
mod mold;

use crate::design::load::{DesignContext, MassSum, PixelState, Plan};
use crate::physics::lp::{self, FillVar, Infeasible};
use crate::profiles::CastMaterial;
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
/// Extra mold iterations after a final LP found the full pocket too heavy or off-centre.
const MAX_REFITS: usize = 3;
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
    let layout0 = mold::Layout {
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
    let mut refits = 0;
    loop {
        let layout = mold::build_layout(ctx, &cells, &mut pocket, ratio);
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
            match finish::finish(ctx, &cells, &pocket, &layout, material, iterations)? {
                // The mold rebuilt for the rounded pocket can leave the full pocket a hair too
                // heavy or off-centre (within the convergence tolerance) with no free wood left
                // to make up for it: one more iteration against this mold lets the LP shrink the
                // pocket instead of calling a castable request infeasible.
                Err(Infeasible::TooHeavy { .. } | Infeasible::CannotCenter { .. })
                    if refits < MAX_REFITS =>
                {
                    refits += 1;
                }
                done => return Ok(done),
            }
        }
        iterations += 1;
        ctx.check_cancel()?;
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
    layout: &mold::Layout,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::load::LoadKind;
    use crate::design::pixels::FillGrid;
    use crate::design::regions::Regions;
    use crate::design::slice::Slices;
    use crate::physics::lp::Target;
    use crate::util::geom2d::{self, Polygon};

    pub(super) fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Polygon {
        Polygon::rect(x0, y0, x1, y1)
    }

    /// A box of `n` layers of `w` x `d` mm, 3 mm thick, slices along `dir`.
    pub(super) fn boxed(n: usize, w: f64, d: f64, dir: [f64; 3]) -> (Slices, Regions, FillGrid) {
        let s = Slices::from_outlines(dir, 0.0, 3.0, vec![vec![rect(0.0, 0.0, w, d)]; n]).unwrap();
        let r = Regions::new(&s, 6.0, 4.0).unwrap();
        let g = FillGrid::new(&s, &r, 2.0, 0.63).unwrap();
        (s, r, g)
    }

    pub(super) fn ctx<'a>(
        s: &'a Slices,
        r: &'a Regions,
        g: &'a FillGrid,
        frac: f64,
    ) -> DesignContext<'a> {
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
            cancel: &crate::design::load::never,
        }
    }

    pub(super) fn cement() -> CastMaterial {
        CastMaterial {
            name: "cement".into(),
            description: String::new(),
            density_g_cm3: 2.37,
        }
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
