//! The cut-out of each layer: removed pixels merged into rectangles, clipped to the cuttable
//! region, with the islands that would rattle loose found and cut away too.

use rustc_hash::FxHashSet;

use crate::design::pixels::{LayerCut, LayerExtra, multi_bbox};
use crate::design::regions::Regions;
use crate::design::slice::Slices;
use crate::util::geom2d::{self, BoolOp, Fill, Grid, Polygon};

/// Islands whose area outside `C_i` is below this (mm2) count as entirely inside it.
const ISLAND_TOLERANCE_MM2: f64 = 1e-6;

/// The first cut of layer `i`: the removed pixels `removed` (pixel side `p` mm) and the holes of
/// `ex` cut from `A_i`; returns it with the pieces left that lie wholly inside `C_i` and are not
/// kept, which stay only if glued to a held neighbour.
pub(super) fn cut_layer(
    slices: &Slices,
    regions: &Regions,
    i: usize,
    removed: &[(i32, i32)],
    ex: &LayerExtra,
    p: f64,
) -> (LayerCut, Vec<Polygon>) {
    let g = slices.grid();
    let a = slices.layer(i);
    let c = regions.cuttable(i);
    let mut cells = removed.to_vec();
    cells.sort_unstable_by_key(|&(col, row)| (row, col));
    cells.dedup();
    if ex.holes.is_empty() && (cells.is_empty() || c.is_empty()) {
        let cut = LayerCut {
            cutout: Vec::new(),
            parts: a.clone(),
            removed_island_mm2: 0.0,
        };
        return (cut, Vec::new());
    }
    let rects = row_rects(&cells, multi_bbox(c), p);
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
    let (parts, islands) = split_held(g, a, c, &cutout, ex);
    let cut = LayerCut {
        cutout,
        parts,
        removed_island_mm2: 0.0,
    };
    (cut, islands)
}

/// One rectangle per run of consecutive columns in a row of `cells` (sorted by row, then column),
/// clamped to the box `bb`.
fn row_rects(cells: &[(i32, i32)], bb: [f64; 4], p: f64) -> Vec<Vec<[f64; 2]>> {
    // Merge each row's runs of consecutive columns into one rectangle, clamped to C's box
    // (the clip in `cut_layer` does not change, and the grid is only sure to cover the model).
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
    rects
}

/// The pieces of `A_i` (`a`) less `cutout` that stay (on the wall, or holding a keep point of
/// `ex`), and the islands lying wholly inside `C_i` (`c`).
fn split_held(
    g: &Grid,
    a: &[Polygon],
    c: &[Polygon],
    cutout: &[Polygon],
    ex: &LayerExtra,
) -> (Vec<Polygon>, Vec<Polygon>) {
    let remaining = geom2d::boolean(g, a, cutout, BoolOp::Difference);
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
        let outside = geom2d::boolean(g, std::slice::from_ref(&comp), c, BoolOp::Difference);
        if geom2d::multi_area(&outside) < ISLAND_TOLERANCE_MM2 {
            islands.push(comp);
        } else {
            parts.push(comp);
        }
    }
    (parts, islands)
}

/// Grows the held pieces: a loose piece glued (overlap at least `glue` mm2, or half its area when
/// smaller) to a held piece of the layer below or above joins that layer's parts, until nothing
/// changes.
pub(super) fn hold_glued(g: &Grid, glue: f64, cuts: &mut [LayerCut], loose: &mut [Vec<Polygon>]) {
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
}

#[cfg(test)]
mod tests {
    use crate::design::pixels::tests::{rect, spot_design};
    use crate::design::pixels::{FillGrid, LayerCut, cut_layers};
    use crate::design::regions::{Regions, boundary_distance_mm};
    use crate::design::slice::Slices;
    use crate::util::geom2d::{self, BoolOp, Polygon};
    use rand::{RngExt, SeedableRng};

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
