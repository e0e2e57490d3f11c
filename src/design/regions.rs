//! Watertight regions (paper Sec. 7.3, Eq. 10): the part `C_i` of each layer that may be cut away
//! while the stacked object stays watertight.
//!
//! `W(A_i)` is `A_i` inset by `T_wall`, `L(A_i)` is `A_i` inset by `T_overlap`, and
//! `C_i = L(A_{i-1}) ∩ W(A_i) ∩ L(A_{i+1})` with `A_{-1} = A_n = ∅`, so the bottom and top layers
//! are never cut. Insets are exact polygon offsets with round joins and booleans are exact on the
//! stack's grid (i_overlay), not a rasterised distance field.

use rayon::prelude::*;

use crate::design::slice::Slices;
use crate::util::geom2d::{self, BoolOp, MultiPolygon};
use crate::{Error, Result};

/// The cuttable region of every layer, with the insets it was built from.
///
/// Guarantees (all in the layer frame, mm): every point of `cuttable(i)` lies inside `A_i` at a
/// distance of at least `wall_mm` from its boundary, and inside `A_{i-1}` and `A_{i+1}` at a
/// distance of at least `overlap_mm` from theirs; the first and last layers' regions are empty.
/// Round joins are built slightly conservative (see [`geom2d::inset`]), never the other way.
#[derive(Debug, Clone)]
pub struct Regions {
    wall_mm: f64,
    overlap_mm: f64,
    wall: Vec<MultiPolygon>,
    overlap: Vec<MultiPolygon>,
    cuttable: Vec<MultiPolygon>,
}

/// Checks the `--wall` and `--overlap` thicknesses (mm): both positive, overlap not above wall.
pub fn validate_thicknesses(wall_mm: f64, overlap_mm: f64) -> Result<()> {
    for (flag, v) in [("--wall", wall_mm), ("--overlap", overlap_mm)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::Invalid(format!(
                "{flag} must be a positive thickness in mm, got {v}"
            )));
        }
    }
    if overlap_mm > wall_mm {
        return Err(Error::Invalid(format!(
            "--overlap {overlap_mm} mm is larger than --wall {wall_mm} mm: the glued overlap between layers cannot be \
             thicker than the side wall (paper Sec. 7.3 needs T_wall >= T_overlap); lower --overlap or raise --wall"
        )));
    }
    Ok(())
}

impl Regions {
    /// Builds `W`, `L` and `C` for every layer of `slices`. Fails on invalid thicknesses.
    pub fn new(slices: &Slices, wall_mm: f64, overlap_mm: f64) -> Result<Regions> {
        validate_thicknesses(wall_mm, overlap_mm)?;
        let grid = slices.grid();
        let n = slices.len();
        let insets: Vec<(MultiPolygon, MultiPolygon)> = (0..n)
            .into_par_iter()
            .map(|i| {
                let a = slices.layer(i);
                (
                    geom2d::inset(grid, a, wall_mm),
                    geom2d::inset(grid, a, overlap_mm),
                )
            })
            .collect();
        let (wall, overlap): (Vec<_>, Vec<_>) = insets.into_iter().unzip();
        let cuttable: Vec<MultiPolygon> = (0..n)
            .into_par_iter()
            .map(|i| {
                if i == 0 || i + 1 >= n || wall[i].is_empty() {
                    return Vec::new();
                }
                let c = geom2d::boolean(grid, &wall[i], &overlap[i - 1], BoolOp::Intersection);
                if c.is_empty() {
                    return c;
                }
                geom2d::boolean(grid, &c, &overlap[i + 1], BoolOp::Intersection)
            })
            .collect();
        Ok(Regions {
            wall_mm,
            overlap_mm,
            wall,
            overlap,
            cuttable,
        })
    }

    /// Minimum side-wall thickness `T_wall` (mm).
    pub fn wall_mm(&self) -> f64 {
        self.wall_mm
    }

    /// Minimum overlap between adjacent layers `T_overlap` (mm).
    pub fn overlap_mm(&self) -> f64 {
        self.overlap_mm
    }

    /// Number of layers.
    pub fn len(&self) -> usize {
        self.cuttable.len()
    }

    /// Whether there are no layers.
    pub fn is_empty(&self) -> bool {
        self.cuttable.is_empty()
    }

    /// `C_i`: the region of layer `i` that may be cut (mm, layer frame).
    pub fn cuttable(&self, i: usize) -> &MultiPolygon {
        &self.cuttable[i]
    }

    /// `W(A_i)`: layer `i` inset by the wall thickness.
    pub fn wall_inset(&self, i: usize) -> &MultiPolygon {
        &self.wall[i]
    }

    /// `L(A_i)`: layer `i` inset by the overlap thickness.
    pub fn overlap_inset(&self, i: usize) -> &MultiPolygon {
        &self.overlap[i]
    }

    /// Total cuttable area over all layers (mm2).
    pub fn cuttable_area_mm2(&self) -> f64 {
        self.cuttable.iter().map(|c| geom2d::multi_area(c)).sum()
    }
}

/// Shortest distance (mm) from any vertex of `a` to the boundary of `b` and from any vertex of
/// `b` to the boundary of `a`: the distance between the two boundaries. Used by tests as an
/// independent check of wall and overlap thickness.
pub fn boundary_distance_mm(a: &[geom2d::Polygon], b: &[geom2d::Polygon]) -> f64 {
    let ra = geom2d::rings(a);
    let rb = geom2d::rings(b);
    let one_way = |from: &[&[[f64; 2]]], to: &[&[[f64; 2]]]| {
        let mut best = f64::INFINITY;
        for r in from {
            for &p in r.iter() {
                for s in to {
                    for j in 0..s.len() {
                        best = best.min(geom2d::point_segment_distance(
                            p,
                            s[j],
                            s[(j + 1) % s.len()],
                        ));
                    }
                }
            }
        }
        best
    };
    one_way(&ra, &rb).min(one_way(&rb, &ra))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::util::geom2d::Polygon;
    use rand::{RngExt, SeedableRng};

    fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Polygon {
        Polygon::rect(x0, y0, x1, y1)
    }

    #[test]
    fn thickness_validation_names_both_flags() {
        let e = validate_thicknesses(2.0, 3.0).unwrap_err().to_string();
        assert!(
            e.contains("--overlap 3 mm") && e.contains("--wall 2 mm"),
            "{e}"
        );
        assert!(
            validate_thicknesses(0.0, 0.0)
                .unwrap_err()
                .to_string()
                .contains("--wall")
        );
        assert!(
            validate_thicknesses(2.0, -1.0)
                .unwrap_err()
                .to_string()
                .contains("--overlap")
        );
        assert!(validate_thicknesses(f64::NAN, 1.0).is_err());
        assert!(validate_thicknesses(2.0, 2.0).is_ok());
    }

    #[test]
    fn box_stack_regions_are_exact_rectangles() {
        // Five identical 40 x 20 layers: W is 40-2w x 20-2w, C empty on the end layers.
        let layers = vec![vec![rect(0.0, 0.0, 40.0, 20.0)]; 5];
        let s = Slices::from_outlines([0.0, 0.0, 1.0], 0.0, 3.0, layers).unwrap();
        let r = Regions::new(&s, 3.0, 1.5).unwrap();
        assert!(r.cuttable(0).is_empty() && r.cuttable(4).is_empty());
        for i in 1..4 {
            let a = geom2d::multi_area(r.cuttable(i));
            // Straight edges offset exactly; corners are convex, so no arcs: (40 - 2w')(20 - 2w').
            let w = 3.0 / (0.5 * geom2d::ROUND_JOIN_STEP_RAD).cos();
            assert!(
                (a - (40.0 - 2.0 * w) * (20.0 - 2.0 * w)).abs() < 1e-3,
                "layer {i}: {a}"
            );
            let d = boundary_distance_mm(r.cuttable(i), s.layer(i));
            assert!((3.0 - 1e-6..3.01).contains(&d), "layer {i}: wall {d}");
        }
    }

    #[test]
    fn step_limits_region_by_the_neighbour_overlap() {
        // A small layer on top of a big one: C of the big layer is limited to L(small).
        let layers = vec![
            vec![rect(0.0, 0.0, 60.0, 60.0)],
            vec![rect(0.0, 0.0, 60.0, 60.0)],
            vec![rect(20.0, 20.0, 40.0, 40.0)],
        ];
        let s = Slices::from_outlines([0.0, 0.0, 1.0], 0.0, 3.0, layers).unwrap();
        let r = Regions::new(&s, 4.0, 2.0).unwrap();
        let c = r.cuttable(1);
        let bb = c.iter().map(|p| p.bbox()).fold(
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
        );
        assert!(
            (bb[0] - 22.0).abs() < 1e-3 && (bb[2] - 38.0).abs() < 1e-3,
            "{bb:?}"
        );
    }

    /// A random star-shaped polygon around `c` with `k` vertices and radii in [r0, r1].
    fn random_star(rng: &mut rand_pcg::Pcg64, c: [f64; 2], k: usize, r0: f64, r1: f64) -> Polygon {
        let mut outer = Vec::new();
        for j in 0..k {
            let a = std::f64::consts::TAU * (j as f64 + rng.random_range(0.0..0.8)) / k as f64;
            let r = rng.random_range(r0..r1);
            outer.push([c[0] + r * a.cos(), c[1] + r * a.sin()]);
        }
        Polygon {
            outer,
            holes: vec![],
        }
    }

    #[test]
    fn random_stacks_keep_walls_and_overlaps() {
        let seed: u64 = 0x5EED_0003;
        println!("random_stacks_keep_walls_and_overlaps seed = {seed:#x}");
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let mut checked = 0;
        for case in 0..20 {
            let n = rng.random_range(3..7);
            let layers: Vec<MultiPolygon> = (0..n)
                .map(|_| {
                    let k = rng.random_range(5..40);
                    let mut mp = vec![random_star(&mut rng, [0.0, 0.0], k, 20.0, 50.0)];
                    if rng.random_bool(0.5) {
                        // A hole (clockwise) and a separate island.
                        let mut h = random_star(&mut rng, [0.0, 0.0], 12, 4.0, 9.0);
                        h.outer.reverse();
                        mp[0].holes.push(h.outer);
                        mp.push(random_star(&mut rng, [80.0, 0.0], 9, 10.0, 20.0));
                    }
                    mp
                })
                .collect();
            let (wall, overlap) = (rng.random_range(1.0..4.0), rng.random_range(0.3..1.0));
            let s = Slices::from_outlines([0.0, 0.0, 1.0], 0.0, 3.175, layers).unwrap();
            let r = Regions::new(&s, wall, overlap).unwrap();
            for i in 0..n {
                let c = r.cuttable(i);
                if c.is_empty() {
                    continue;
                }
                assert!(
                    i > 0 && i + 1 < n,
                    "seed {seed:#x} case {case}: end layer {i} has a region"
                );
                for (j, t) in [(i, wall), (i - 1, overlap), (i + 1, overlap)] {
                    let outside = geom2d::boolean(s.grid(), c, s.layer(j), BoolOp::Difference);
                    assert!(
                        geom2d::multi_area(&outside) < 1e-9,
                        "seed {seed:#x} case {case}: C_{i} leaves A_{j}"
                    );
                    let d = boundary_distance_mm(c, s.layer(j));
                    assert!(
                        d >= t - 1e-6,
                        "seed {seed:#x} case {case}: C_{i} is {d} mm from A_{j}, needs {t}"
                    );
                }
                checked += 1;
            }
        }
        assert!(
            checked > 20,
            "seed {seed:#x}: only {checked} non-empty regions exercised"
        );
    }
}
