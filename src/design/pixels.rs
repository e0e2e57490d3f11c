//! Fill variables and cut-outs (paper Sec. 7.2; issue 3 points 5 and 7).
//!
//! Each cuttable region `C_i` is divided into square pixels on a grid aligned with the layer
//! frame's origin, so pixel `(col, row)` covers `[col p, (col + 1) p] x [row p, (row + 1) p]` in
//! (u, v) on every layer (bolts spanning layers can rely on that). Every pixel carries the exact
//! area and centroid of `pixel square ∩ C_i` (partial pixels included, not rounded to full ones).
//! After the optimiser decides which pixels go, [`cut_layers`] turns them into cut contours.

use rayon::prelude::*;
use rustc_hash::FxHashSet;
use serde::{Deserialize, Serialize};

use crate::design::regions::Regions;
use crate::design::slice::Slices;
use crate::util::geom2d::{self, BoolOp, Fill, MultiPolygon, Polygon};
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

/// Islands whose area outside `C_i` is below this (mm2) count as entirely inside it.
const ISLAND_TOLERANCE_MM2: f64 = 1e-6;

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
            let a = slices.layer(i);
            let c = regions.cuttable(i);
            let mut cells = removed[i].clone();
            cells.sort_unstable_by_key(|&(col, row)| (row, col));
            cells.dedup();
            let no_extra = LayerExtra::default();
            let ex = extra.get(i).unwrap_or(&no_extra);
            if ex.holes.is_empty() && (cells.is_empty() || c.is_empty()) {
                let cut = LayerCut {
                    cutout: Vec::new(),
                    parts: a.clone(),
                    removed_island_mm2: 0.0,
                };
                return (cut, Vec::new());
            }
            // Merge each row's runs of consecutive columns into one rectangle, clamped to C's box
            // (the clip below does not change, and the grid is only sure to cover the model).
            let bb = multi_bbox(c);
            let mut rects: Vec<Vec<[f64; 2]>> = Vec::new();
            let mut k = 0;
            while k < cells.len() {
                let (col0, row) = cells[k];
                let mut col1 = col0;
                while k + 1 < cells.len() && cells[k + 1] == (col1 + 1, row) {
                    col1 += 1;
                    k += 1;
                }
                k += 1;
                let x0 = (col0 as f64 * p).max(bb[0]);
                let x1 = ((col1 + 1) as f64 * p).min(bb[2]);
                let y0 = (row as f64 * p).max(bb[1]);
                let y1 = ((row + 1) as f64 * p).min(bb[3]);
                if x0 < x1 && y0 < y1 {
                    rects.push(vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]);
                }
            }
            let rect_refs: Vec<&[[f64; 2]]> = rects.iter().map(Vec::as_slice).collect();
            // Clip to C shrunk by a few grid steps: rounded crossing points then stay strictly
            // inside C, so the cut-out is contained in C exactly, not just up to snapping.
            let mut cutout = if rects.is_empty() || c.is_empty() {
                Vec::new()
            } else {
                let clip = geom2d::inset(g, c, 2.0 * g.resolution_mm());
                geom2d::boolean_rings(
                    g,
                    &rect_refs,
                    &geom2d::rings(&clip),
                    BoolOp::Intersection,
                    Fill::NonZero,
                )
            };
            if !ex.holes.is_empty() {
                cutout = geom2d::boolean(g, &cutout, &ex.holes, BoolOp::Union);
            }
            let remaining = geom2d::boolean(g, a, &cutout, BoolOp::Difference);
            // The cut never reaches A's boundary, so a component attached to the wall keeps whole
            // rings of A, vertices included; only the others need the exact containment test.
            let a_vertices: FxHashSet<(u64, u64)> = geom2d::rings(a)
                .iter()
                .flat_map(|r| r.iter())
                .map(|p| (p[0].to_bits(), p[1].to_bits()))
                .collect();
            let (mut parts, mut islands) = (Vec::new(), Vec::new());
            for comp in remaining {
                let on_wall = geom2d::rings(std::slice::from_ref(&comp))
                    .iter()
                    .flat_map(|r| r.iter())
                    .any(|p| a_vertices.contains(&(p[0].to_bits(), p[1].to_bits())));
                let kept = ex.keep_uv_mm.iter().any(|&q| comp.contains(q));
                if on_wall || kept {
                    parts.push(comp);
                    continue;
                }
                let outside =
                    geom2d::boolean(g, std::slice::from_ref(&comp), c, BoolOp::Difference);
                if geom2d::multi_area(&outside) < ISLAND_TOLERANCE_MM2 {
                    islands.push(comp);
                } else {
                    parts.push(comp);
                }
            }
            let cut = LayerCut {
                cutout,
                parts,
                removed_island_mm2: 0.0,
            };
            (cut, islands)
        })
        .collect();
    // A piece inside C_i stays when it is glued (overlap >= T_overlap^2, or half its area when
    // smaller) to a held piece of the layer below or above; held pieces start with the ones on the
    // wall and grow until nothing changes. The rest would rattle loose in a cavity: cut away.
    let glue = regions.overlap_mm().powi(2);
    let (mut cuts, mut loose): (Vec<LayerCut>, Vec<Vec<Polygon>>) = first.into_iter().unzip();
    let n = cuts.len();
    let mut changed = loose.iter().any(|l| !l.is_empty());
    while changed {
        changed = false;
        for i in 0..n {
            if loose[i].is_empty() {
                continue;
            }
            let mut k = 0;
            while k < loose[i].len() {
                let piece = std::slice::from_ref(&loose[i][k]);
                let need = glue.min(0.5 * geom2d::multi_area(piece));
                let held = [i.wrapping_sub(1), i + 1].into_iter().any(|j| {
                    j < n
                        && !cuts[j].parts.is_empty()
                        && geom2d::multi_area(&geom2d::boolean(
                            g,
                            piece,
                            &cuts[j].parts,
                            BoolOp::Intersection,
                        )) >= need
                });
                if held {
                    let p = loose[i].swap_remove(k);
                    cuts[i].parts.push(p);
                    changed = true;
                } else {
                    k += 1;
                }
            }
        }
    }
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
    use crate::design::regions::boundary_distance_mm;
    use rand::{RngExt, SeedableRng};

    fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Polygon {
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

    fn spot_design(t: f64) -> (Slices, Regions) {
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

    /// Five 60 x 40 layers; every pixel removed except a 3 x 3 block in the middle of `block_layer`
    /// and, when `solid` is given, every pixel of that layer.
    fn block_case(block_layer: usize, solid: Option<usize>) -> (Vec<LayerCut>, Regions) {
        let layers = vec![vec![rect(0.0, 0.0, 60.0, 40.0)]; 5];
        let s = Slices::from_outlines([0.0, 0.0, 1.0], 0.0, 3.0, layers).unwrap();
        let r = Regions::new(&s, 4.0, 2.0).unwrap();
        let g = FillGrid::new(&s, &r, 2.0, 0.63).unwrap();
        let keep = |c: i32, w: i32| (14..17).contains(&c) && (9..12).contains(&w);
        let removed: Vec<Vec<(i32, i32)>> = (0..5)
            .map(|i| {
                g.layer_pixels(i)
                    .iter()
                    .filter(|p| Some(i) != solid && !(i == block_layer && keep(p.col, p.row)))
                    .map(|p| (p.col, p.row))
                    .collect()
            })
            .collect();
        assert!(cut_layers(&s, &r, &g, &removed[..2]).is_err());
        (cut_layers(&s, &r, &g, &removed).unwrap(), r)
    }

    #[test]
    fn a_block_glued_to_nothing_is_removed() {
        let (cuts, r) = block_case(2, None);
        let l = &cuts[2];
        assert!(
            (l.removed_island_mm2 - 36.0).abs() < 1e-6,
            "{}",
            l.removed_island_mm2
        );
        // The whole of C_2 goes, less the clip's few-grid-step safety margin along its boundary.
        let (cut, c) = (
            geom2d::multi_area(&l.cutout),
            geom2d::multi_area(r.cuttable(2)),
        );
        assert!(cut <= c && c - cut < 1e-3, "cut {cut} vs C {c}");
        assert_eq!(l.parts.len(), 1, "only the frame remains");
        assert!(cuts[0].cutout.is_empty() && cuts[4].cutout.is_empty());
    }

    #[test]
    fn a_block_glued_to_a_held_layer_stays() {
        // Layer 1 keeps all its wood, so the block on layer 2 sits on it and is glued.
        let (cuts, _) = block_case(2, Some(1));
        assert_eq!(cuts[2].removed_island_mm2, 0.0);
        assert_eq!(cuts[2].parts.len(), 2, "frame and block");
        let block = cuts[2]
            .parts
            .iter()
            .map(Polygon::area)
            .fold(f64::MAX, f64::min);
        assert!((block - 36.0).abs() < 1e-6, "{block}");
    }

    #[test]
    fn random_cutouts_stay_inside_regions_and_keep_walls() {
        let seed: u64 = 0x5EED_0007;
        println!("random_cutouts_stay_inside_regions_and_keep_walls seed = {seed:#x}");
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let (s, r) = spot_design(6.35);
        let g = FillGrid::new(&s, &r, 3.0, 0.63).unwrap();
        let removed: Vec<Vec<(i32, i32)>> = (0..s.len())
            .map(|i| {
                let frac = rng.random_range(0.2..1.0);
                g.layer_pixels(i)
                    .iter()
                    .filter(|_| rng.random_bool(frac))
                    .map(|p| (p.col, p.row))
                    .collect()
            })
            .collect();
        let cuts = cut_layers(&s, &r, &g, &removed).unwrap();
        let mut cut_layers_seen = 0;
        for (i, l) in cuts.iter().enumerate() {
            if l.cutout.is_empty() {
                continue;
            }
            cut_layers_seen += 1;
            let outside = geom2d::boolean(s.grid(), &l.cutout, r.cuttable(i), BoolOp::Difference);
            assert!(
                geom2d::multi_area(&outside) < 1e-9,
                "seed {seed:#x}: layer {i} cut-out leaves C_i by {} mm2",
                geom2d::multi_area(&outside)
            );
            let d = boundary_distance_mm(&l.cutout, s.layer(i));
            assert!(
                d >= r.wall_mm() - 1e-6,
                "seed {seed:#x}: layer {i} wall {d} mm"
            );
            for j in [i - 1, i + 1] {
                let d = boundary_distance_mm(&l.cutout, s.layer(j));
                assert!(
                    d >= r.overlap_mm() - 1e-6,
                    "seed {seed:#x}: layer {i} overlap with {j} is {d} mm"
                );
            }
            // Parts plus cut-out tile the layer.
            let total = geom2d::multi_area(&l.parts) + geom2d::multi_area(&l.cutout);
            assert!(
                (total - s.area_mm2(i)).abs() < 1e-6 * s.area_mm2(i),
                "seed {seed:#x}: layer {i}"
            );
        }
        assert!(
            cut_layers_seen > 5,
            "seed {seed:#x}: only {cut_layers_seen} layers cut"
        );
    }
}
