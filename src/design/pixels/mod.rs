//! Fill variables and cut-outs (paper Sec. 7.2; issue 3 points 5 and 7).
//!
//! Each cuttable region `C_i` is divided into square pixels on a grid aligned with the layer
//! frame's origin, so pixel `(col, row)` covers `[col p, (col + 1) p] x [row p, (row + 1) p]` in
//! (u, v) on every layer (bolts spanning layers can rely on that). Every pixel carries the exact
//! area and centroid of `pixel square ∩ C_i` (partial pixels included, not rounded to full ones).
//! After the optimiser decides which pixels go, [`cut_layers`] turns them into cut contours.

mod cut;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::design::regions::Regions;
use crate::design::slice::Slices;
use crate::util::geom2d::{self, BoolOp, MultiPolygon, Polygon};
use crate::{Error, Result};

/// Pixels whose covered area is below this fraction of a full pixel are dropped as rounding noise.
pub const MIN_PIXEL_FRACTION: f64 = 1e-9;

/// Largest number of pixel cells the grid may span before a pixel size is rejected as too fine.
const MAX_CELLS: f64 = 5e7;

/// One fill variable: the part of a pixel square inside a layer's cuttable region.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pixel {
    /// Layer index (0 = bottom).
    pub layer: u32,
    /// Column: the pixel spans u in `[col p, (col + 1) p]` (mm).
    pub col: i32,
    /// Row: the pixel spans v in `[row p, (row + 1) p]` (mm).
    pub row: i32,
    /// Area of pixel square ∩ C_i (mm2), in `(0, p^2]`.
    pub area_mm2: f64,
    /// Centroid of that area in the layer frame (mm).
    pub centroid_uv_mm: [f64; 2],
    /// Centroid in the world frame (mm), on the layer's mid-plane.
    pub centroid_mm: [f64; 3],
    /// Mass of that piece of wood (g): area times thickness times density.
    pub mass_g: f64,
}

/// All fill variables of a design, ordered by layer, then row, then column.
///
/// Guarantees: per layer, the pixel areas sum to the area of `C_i` and their area-weighted
/// centroids to its centroid (to rounding); no pixel has an area below
/// `MIN_PIXEL_FRACTION * p^2`; `(layer, col, row)` is unique.
#[derive(Debug, Clone)]
pub struct FillGrid {
    pixel_mm: f64,
    thickness_mm: f64,
    density_g_cm3: f64,
    pixels: Vec<Pixel>,
    layer_start: Vec<usize>,
}

impl FillGrid {
    /// Divides every `C_i` of `regions` into pixels of `pixel_mm` at `density_g_cm3`.
    pub fn new(
        slices: &Slices,
        regions: &Regions,
        pixel_mm: f64,
        density_g_cm3: f64,
    ) -> Result<FillGrid> {
        if !(pixel_mm.is_finite() && pixel_mm > 0.0) {
            return Err(Error::Invalid(format!(
                "--pixel must be a positive size in mm, got {pixel_mm}"
            )));
        }
        if !(density_g_cm3.is_finite() && density_g_cm3 > 0.0) {
            return Err(Error::Invalid(format!(
                "the material density must be positive, got {density_g_cm3} g/cm3"
            )));
        }
        if regions.len() != slices.len() {
            return Err(Error::Invalid(format!(
                "regions have {} layers but the slices have {}",
                regions.len(),
                slices.len()
            )));
        }
        let cells: f64 = (0..regions.len())
            .map(|i| {
                let b = multi_bbox(regions.cuttable(i));
                if b[0] > b[2] {
                    0.0
                } else {
                    ((b[2] - b[0]) / pixel_mm + 2.0) * ((b[3] - b[1]) / pixel_mm + 2.0)
                }
            })
            .sum();
        if cells > MAX_CELLS {
            return Err(Error::Invalid(format!(
                "--pixel {pixel_mm} mm would span about {cells:.0} pixel cells; use a larger pixel"
            )));
        }
        let t = slices.thickness_mm();
        let g_per_mm3 = density_g_cm3 / 1000.0;
        let per_layer: Vec<Vec<Pixel>> = (0..slices.len())
            .into_par_iter()
            .map(|i| {
                let s = slices.mid_mm(i);
                pixelize(regions.cuttable(i), pixel_mm)
                    .into_iter()
                    .map(|c| Pixel {
                        layer: i as u32,
                        col: c.col,
                        row: c.row,
                        area_mm2: c.area_mm2,
                        centroid_uv_mm: c.centroid_mm,
                        centroid_mm: slices.frame().to_world(c.centroid_mm, s),
                        mass_g: c.area_mm2 * t * g_per_mm3,
                    })
                    .collect()
            })
            .collect();
        let mut layer_start = Vec::with_capacity(per_layer.len() + 1);
        let mut pixels = Vec::with_capacity(per_layer.iter().map(Vec::len).sum());
        for l in per_layer {
            layer_start.push(pixels.len());
            pixels.extend(l);
        }
        layer_start.push(pixels.len());
        Ok(FillGrid {
            pixel_mm,
            thickness_mm: t,
            density_g_cm3,
            pixels,
            layer_start,
        })
    }

    /// Pixel side (mm).
    pub fn pixel_mm(&self) -> f64 {
        self.pixel_mm
    }

    /// Layer thickness (mm) the masses were computed with.
    pub fn thickness_mm(&self) -> f64 {
        self.thickness_mm
    }

    /// Material density (g/cm3) the masses were computed with.
    pub fn density_g_cm3(&self) -> f64 {
        self.density_g_cm3
    }

    /// Every pixel, by layer, row, column.
    pub fn pixels(&self) -> &[Pixel] {
        &self.pixels
    }

    /// Number of pixels (fill variables).
    pub fn len(&self) -> usize {
        self.pixels.len()
    }

    /// Whether there are no pixels (nothing may be cut).
    pub fn is_empty(&self) -> bool {
        self.pixels.is_empty()
    }

    /// The pixels of layer `i`.
    pub fn layer_pixels(&self, i: usize) -> &[Pixel] {
        &self.pixels[self.layer_start[i]..self.layer_start[i + 1]]
    }

    /// Index in [`FillGrid::pixels`] of pixel `(col, row)` of `layer`, if it exists.
    pub fn find(&self, layer: usize, col: i32, row: i32) -> Option<usize> {
        if layer + 1 >= self.layer_start.len() {
            return None;
        }
        let base = self.layer_start[layer];
        let l = self.layer_pixels(layer);
        l.binary_search_by(|p| (p.row, p.col).cmp(&(row, col)))
            .ok()
            .map(|k| base + k)
    }

    /// Total mass of all pixels (g): the most that cutting can remove.
    pub fn total_mass_g(&self) -> f64 {
        self.pixels.iter().map(|p| p.mass_g).sum()
    }
}

/// Bounding box `[min_u, min_v, max_u, max_v]` of a multipolygon (inverted when empty).
fn multi_bbox(mp: &[Polygon]) -> [f64; 4] {
    mp.iter().map(Polygon::bbox).fold(
        [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ],
        |b, q| {
            [
                b[0].min(q[0]),
                b[1].min(q[1]),
                b[2].max(q[2]),
                b[3].max(q[3]),
            ]
        },
    )
}

/// The covered part of one pixel cell.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Cell {
    col: i32,
    row: i32,
    area_mm2: f64,
    centroid_mm: [f64; 2],
}

/// Exact area and centroid of `mp ∩ square` for every pixel square of side `p` that `mp` covers.
///
/// One pass over the ring edges: each edge is split at the grid lines, and each piece adds, by
/// Green's theorem, its exact share to its own cell and a full-width strip to every cell to its
/// right in the same row; a prefix sum along each row then gives every cell's area and first
/// moments (interior cells come out as full pixels without being visited). Rows and columns are
/// absolute (`floor(u / p)`, `floor(v / p)`).
fn pixelize(mp: &[Polygon], p: f64) -> Vec<Cell> {
    let b = multi_bbox(mp);
    if mp.is_empty() || b[0] > b[2] {
        return Vec::new();
    }
    let (c0, r0) = ((b[0] / p).floor() as i64, (b[1] / p).floor() as i64);
    let (c1, r1) = ((b[2] / p).floor() as i64, (b[3] / p).floor() as i64);
    let ncols = (c1 - c0 + 1) as usize;
    let nrows = (r1 - r0 + 1) as usize;
    // Per cell: local area, local moments about the cell's lower-left corner, and the carry
    // (area and v-moment about the row's bottom) handed to every cell further right.
    let mut la = vec![0.0; ncols * nrows];
    let mut lmx = vec![0.0; ncols * nrows];
    let mut lmy = vec![0.0; ncols * nrows];
    let mut ca = vec![0.0; ncols * nrows];
    let mut cmy = vec![0.0; ncols * nrows];
    let mut ts: Vec<f64> = Vec::new();
    for ring in geom2d::rings(mp) {
        let m = ring.len();
        for j in 0..m {
            let (a, e) = (ring[j], ring[(j + 1) % m]);
            let d = [e[0] - a[0], e[1] - a[1]];
            if d[1] == 0.0 {
                continue; // horizontal edges add nothing to a horizontal-strip integral
            }
            ts.clear();
            ts.push(0.0);
            for (axis, lo, hi) in [
                (1, a[1].min(e[1]), a[1].max(e[1])),
                (0, a[0].min(e[0]), a[0].max(e[0])),
            ] {
                if d[axis] == 0.0 {
                    continue;
                }
                let mut k = (lo / p).ceil();
                while k * p < hi {
                    let t = (k * p - a[axis]) / d[axis];
                    if t > 0.0 && t < 1.0 {
                        ts.push(t);
                    }
                    k += 1.0;
                }
            }
            ts.push(1.0);
            ts.sort_by(f64::total_cmp);
            let at = |t: f64| {
                if t == 1.0 {
                    e
                } else {
                    [a[0] + t * d[0], a[1] + t * d[1]]
                }
            };
            for w in ts.windows(2) {
                if w[1] <= w[0] {
                    continue;
                }
                let (pa, pb) = (at(w[0]), at(w[1]));
                let mid = [0.5 * (pa[0] + pb[0]), 0.5 * (pa[1] + pb[1])];
                let col = ((mid[0] / p).floor() as i64).clamp(c0, c1);
                let row = ((mid[1] / p).floor() as i64).clamp(r0, r1);
                let (ox, oy) = (col as f64 * p, row as f64 * p);
                let (xa, ya, xb, yb) = (pa[0] - ox, pa[1] - oy, pb[0] - ox, pb[1] - oy);
                let dy = yb - ya;
                let k = (row - r0) as usize * ncols + (col - c0) as usize;
                la[k] -= dy * (p - 0.5 * (xa + xb));
                lmx[k] -= 0.5 * dy * (p * p - (xa * xa + xa * xb + xb * xb) / 3.0);
                lmy[k] -= p * dy * 0.5 * (ya + yb)
                    - dy * (ya * (2.0 * xa + xb) + yb * (xa + 2.0 * xb)) / 6.0;
                ca[k] -= p * dy;
                cmy[k] -= p * dy * 0.5 * (ya + yb);
            }
        }
    }
    let min_area = MIN_PIXEL_FRACTION * p * p;
    let mut out = Vec::new();
    for r in 0..nrows {
        let (mut run_a, mut run_my) = (0.0, 0.0);
        for c in 0..ncols {
            let k = r * ncols + c;
            let area = la[k] + run_a;
            let mx = lmx[k] + run_a * 0.5 * p;
            let my = lmy[k] + run_my;
            run_a += ca[k];
            run_my += cmy[k];
            if area > min_area {
                let (col, row) = (c0 + c as i64, r0 + r as i64);
                out.push(Cell {
                    col: col as i32,
                    row: row as i32,
                    area_mm2: area,
                    centroid_mm: [col as f64 * p + mx / area, row as f64 * p + my / area],
                });
            }
        }
    }
    out
}

/// The cut of one layer after rounding.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LayerCut {
    /// Closed cut contours (mm, layer frame): removed pixels merged and clipped to `C_i`, plus any
    /// loose island of wood they enclosed.
    pub cutout: MultiPolygon,
    /// What remains of the layer: `A_i` minus the cut-out. Several components become separate
    /// parts (joined by struts later); one entirely inside `C_i` is glued to a neighbour layer.
    pub parts: MultiPolygon,
    /// Area (mm2) of loose islands removed: entirely inside `C_i` and held by no neighbour layer.
    pub removed_island_mm2: f64,
}

/// Builds each layer's cut-out from its removed pixels, `removed[i]` listing `(col, row)` pairs
/// of layer `i` (pixels that are not fill variables of that layer cut nothing).
///
/// The cut-out is the union of the removed pixel squares clipped to `C_i` (shrunk by a few grid
/// steps, about 1e-6 mm, so that rounding cannot push it out), so it lies inside `C_i` exactly and
/// keeps every wall and overlap of [`Regions`]. A component of `A_i` minus the cut-out that
/// lies entirely inside `C_i` stays only when it is glued to a held piece of the layer below or
/// above (held pieces reach the wall through such chains); otherwise it would rattle loose in a
/// cavity, so it is added to the cut-out and its area reported.
pub fn cut_layers(
    slices: &Slices,
    regions: &Regions,
    grid: &FillGrid,
    removed: &[Vec<(i32, i32)>],
) -> Result<Vec<LayerCut>> {
    cut_layers_with(slices, regions, grid, removed, &[])
}

/// What loading adds to one layer's cut: holes cut anywhere in the layer (bolt holes, a pour
/// channel through the shell) and points whose enclosing piece of wood must stay even when it lies
/// entirely inside `C_i` (a mounting grid, a mold wall: held by the layers it is glued to).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LayerExtra {
    /// Closed contours cut in addition to the removed pixels (mm, layer frame).
    pub holes: MultiPolygon,
    /// Points (mm, layer frame) inside wood that must be kept.
    pub keep_uv_mm: Vec<[f64; 2]>,
}

/// [`cut_layers`] with per-layer [`LayerExtra`]; `extra` may be empty (nothing added) or have one
/// entry per layer.
pub fn cut_layers_with(
    slices: &Slices,
    regions: &Regions,
    grid: &FillGrid,
    removed: &[Vec<(i32, i32)>],
    extra: &[LayerExtra],
) -> Result<Vec<LayerCut>> {
    if !extra.is_empty() && extra.len() != slices.len() {
        return Err(Error::Invalid(format!(
            "loading given for {} layers, but the design has {} layers",
            extra.len(),
            slices.len()
        )));
    }
    if removed.len() != slices.len() || regions.len() != slices.len() {
        return Err(Error::Invalid(format!(
            "removed pixels given for {} layers, regions for {}, but the design has {} layers",
            removed.len(),
            regions.len(),
            slices.len()
        )));
    }
    let p = grid.pixel_mm();
    let g = slices.grid();
    let first: Vec<(LayerCut, Vec<Polygon>)> = (0..slices.len())
        .into_par_iter()
        .map(|i| {
            let no_extra = LayerExtra::default();
            let ex = extra.get(i).unwrap_or(&no_extra);
            cut::cut_layer(slices, regions, i, &removed[i], ex, p)
        })
        .collect();
    // A piece inside C_i stays when it is glued (overlap >= T_overlap^2, or half its area when
    // smaller) to a held piece of the layer below or above; held pieces start with the ones on the
    // wall and grow until nothing changes. The rest would rattle loose in a cavity: cut away.
    let glue = regions.overlap_mm().powi(2);
    let (mut cuts, mut loose): (Vec<LayerCut>, Vec<Vec<Polygon>>) = first.into_iter().unzip();
    cut::hold_glued(g, glue, &mut cuts, &mut loose);
    for (cut, islands) in cuts.iter_mut().zip(loose) {
        if !islands.is_empty() {
            cut.removed_island_mm2 = geom2d::multi_area(&islands);
            cut.cutout = geom2d::boolean(g, &cut.cutout, &islands, BoolOp::Union);
        }
    }
    Ok(cuts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::util::geom2d::Fill;
    use rand::{RngExt, SeedableRng};

    pub(super) fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Polygon {
        Polygon::rect(x0, y0, x1, y1)
    }

    #[test]
    fn partial_and_full_pixels_of_a_square() {
        let cells = pixelize(&[rect(0.5, 0.5, 3.5, 3.5)], 1.0);
        assert_eq!(cells.len(), 16);
        let at = |c: i32, r: i32| *cells.iter().find(|x| (x.col, x.row) == (c, r)).unwrap();
        let corner = at(0, 0);
        assert!((corner.area_mm2 - 0.25).abs() < 1e-12);
        assert!(
            (corner.centroid_mm[0] - 0.75).abs() < 1e-12
                && (corner.centroid_mm[1] - 0.75).abs() < 1e-12
        );
        let inner = at(1, 2);
        assert!((inner.area_mm2 - 1.0).abs() < 1e-12);
        assert!(
            (inner.centroid_mm[0] - 1.5).abs() < 1e-12
                && (inner.centroid_mm[1] - 2.5).abs() < 1e-12
        );
        let edge = at(3, 1);
        assert!((edge.area_mm2 - 0.5).abs() < 1e-12 && (edge.centroid_mm[0] - 3.25).abs() < 1e-12);
        // Negative coordinates: the grid is absolute, pixel (-1, -1) spans [-1, 0]^2.
        let cells = pixelize(&[rect(-0.5, -0.5, 0.5, 0.5)], 1.0);
        assert_eq!(cells.len(), 4);
        assert!(cells.iter().all(|c| (c.area_mm2 - 0.25).abs() < 1e-12));
        assert!(cells.iter().any(|c| (c.col, c.row) == (-1, -1)));
    }

    #[test]
    fn random_polygons_match_clipped_squares() {
        let seed: u64 = 0x5EED_0005;
        println!("random_polygons_match_clipped_squares seed = {seed:#x}");
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let grid = geom2d::Grid::covering(100.0);
        for case in 0..30 {
            // A random (possibly self-intersecting) ring, normalised first.
            let k = rng.random_range(3..25);
            let ring: Vec<[f64; 2]> = (0..k)
                .map(|_| [rng.random_range(-40.0..40.0), rng.random_range(-40.0..40.0)])
                .collect();
            let mp = geom2d::normalize(&grid, &[ring.as_slice()], Fill::EvenOdd);
            let p = rng.random_range(0.7..6.0);
            let cells = pixelize(&mp, p);
            let total: f64 = cells.iter().map(|c| c.area_mm2).sum();
            let area = geom2d::multi_area(&mp);
            assert!(
                (total - area).abs() <= 1e-9 * area.max(1.0),
                "seed {seed:#x} case {case}: {total} vs {area}"
            );
            for c in cells.iter().step_by(7) {
                let (x0, y0) = (c.col as f64 * p, c.row as f64 * p);
                let sq = [[x0, y0], [x0 + p, y0], [x0 + p, y0 + p], [x0, y0 + p]];
                let clip = geom2d::boolean_rings(
                    &grid,
                    &geom2d::rings(&mp),
                    &[&sq[..]],
                    BoolOp::Intersection,
                    Fill::NonZero,
                );
                let mut a = 0.0;
                let mut m = [0.0, 0.0];
                for r in geom2d::rings(&clip) {
                    let (ra, rc) = geom2d::ring_moments(r);
                    a += ra;
                    m[0] += ra * rc[0];
                    m[1] += ra * rc[1];
                }
                // The reference clip snaps the square's corners to the grid: allow that much.
                let tol = 8.0 * p * grid.resolution_mm();
                assert!(
                    (a - c.area_mm2).abs() < tol,
                    "seed {seed:#x} case {case} pixel {c:?}: area {a}"
                );
                for (mk, ck) in m.iter().zip(c.centroid_mm) {
                    assert!(
                        (mk / a - ck).abs() < 1e-5,
                        "seed {seed:#x} case {case} pixel {c:?}"
                    );
                }
            }
        }
    }

    pub(super) fn spot_design(t: f64) -> (Slices, Regions) {
        let (v, f) = crate::design::slice::tests::load_stl("spot.stl", 100.0);
        let s = crate::design::slice::slice(&v, &f, [0.0, 0.0, 1.0], t).unwrap();
        let r = Regions::new(&s, 4.0, 2.0).unwrap();
        (s, r)
    }

    #[test]
    fn spot_pixels_sum_to_regions_and_sit_on_mid_planes() {
        let (s, r) = spot_design(3.175);
        let g = FillGrid::new(&s, &r, 2.0, 0.63).unwrap();
        assert!(g.len() > 1000);
        for i in 0..s.len() {
            let c = r.cuttable(i);
            let a: f64 = g.layer_pixels(i).iter().map(|p| p.area_mm2).sum();
            assert!(
                (a - geom2d::multi_area(c)).abs() < 1e-9 * a.max(1.0),
                "layer {i}"
            );
            for px in g.layer_pixels(i) {
                assert!(
                    px.area_mm2 <= 4.0 + 1e-9 && (px.centroid_mm[2] - s.mid_mm(i)).abs() < 1e-12
                );
                assert_eq!(g.find(i, px.col, px.row).map(|k| g.pixels()[k]), Some(*px));
            }
        }
        let m: f64 = g.total_mass_g();
        assert!((m - r.cuttable_area_mm2() * 3.175 * 0.63e-3).abs() < 1e-6 * m);
        assert!(g.layer_pixels(0).is_empty() && g.layer_pixels(s.len() - 1).is_empty());
        assert!(
            FillGrid::new(&s, &r, 0.0, 0.63).is_err() && FillGrid::new(&s, &r, 1e-4, 0.63).is_err()
        );
    }
}
