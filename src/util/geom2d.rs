//! Plane polygons shared by the slicing, region, layout and output stages.
//!
//! Orientation rule (as in i_overlay): outer rings counter-clockwise, holes clockwise, rings open
//! (the last point is not a copy of the first). Coordinates in millimetres.

use serde::{Deserialize, Serialize};

/// A closed ring of points (mm), open form: the closing edge is implied.
pub type Ring = Vec<[f64; 2]>;

/// A polygon with holes: one counter-clockwise outer ring and clockwise hole rings.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Polygon {
    /// Outer boundary, counter-clockwise.
    pub outer: Ring,
    /// Holes, each clockwise, each inside `outer`.
    pub holes: Vec<Ring>,
}

/// Several disjoint polygons (islands, disconnected parts).
pub type MultiPolygon = Vec<Polygon>;

/// Signed area of a ring (mm2): positive when counter-clockwise.
pub fn ring_signed_area(ring: &[[f64; 2]]) -> f64 {
    let n = ring.len();
    if n < 3 {
        return 0.0;
    }
    // Shoelace about the first point, which keeps the sum well conditioned far from the origin.
    let o = ring[0];
    let mut s = 0.0;
    for i in 1..n - 1 {
        let a = [ring[i][0] - o[0], ring[i][1] - o[1]];
        let b = [ring[i + 1][0] - o[0], ring[i + 1][1] - o[1]];
        s += a[0] * b[1] - a[1] * b[0];
    }
    0.5 * s
}

/// Area (mm2, signed by orientation) and centroid (mm) of a ring; the centroid is the first point for zero area.
pub fn ring_moments(ring: &[[f64; 2]]) -> (f64, [f64; 2]) {
    let n = ring.len();
    if n < 3 {
        return (0.0, [0.0, 0.0]);
    }
    let o = ring[0];
    let (mut a2, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for i in 1..n - 1 {
        let p = [ring[i][0] - o[0], ring[i][1] - o[1]];
        let q = [ring[i + 1][0] - o[0], ring[i + 1][1] - o[1]];
        let c = p[0] * q[1] - p[1] * q[0];
        a2 += c;
        cx += c * (p[0] + q[0]);
        cy += c * (p[1] + q[1]);
    }
    if a2 == 0.0 {
        return (0.0, o);
    }
    (0.5 * a2, [o[0] + cx / (3.0 * a2), o[1] + cy / (3.0 * a2)])
}

impl Polygon {
    /// The axis-aligned rectangle `[x0, x1] x [y0, y1]` (mm), counter-clockwise.
    pub fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Polygon {
        Polygon {
            outer: vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]],
            holes: vec![],
        }
    }

    /// Area (mm2): outer minus holes.
    pub fn area(&self) -> f64 {
        ring_signed_area(&self.outer).abs()
            - self
                .holes
                .iter()
                .map(|h| ring_signed_area(h).abs())
                .sum::<f64>()
    }

    /// Whether `p` lies inside the polygon (outside every hole). Points on the boundary may go either way.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        ring_contains(&self.outer, p) && !self.holes.iter().any(|h| ring_contains(h, p))
    }

    /// Axis-aligned bounding box `[min_x, min_y, max_x, max_y]` (mm) of the outer ring.
    pub fn bbox(&self) -> [f64; 4] {
        ring_bbox(&self.outer)
    }
}

/// Total area (mm2) of a multipolygon.
pub fn multi_area(mp: &[Polygon]) -> f64 {
    mp.iter().map(Polygon::area).sum()
}

/// Even-odd point-in-ring test.
pub fn ring_contains(ring: &[[f64; 2]], p: [f64; 2]) -> bool {
    let n = ring.len();
    let mut inside = false;
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (a, b) = (ring[i], ring[j]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
            if p[0] < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

/// Axis-aligned bounding box `[min_x, min_y, max_x, max_y]` (mm) of a ring.
pub fn ring_bbox(ring: &[[f64; 2]]) -> [f64; 4] {
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in ring {
        b[0] = b[0].min(p[0]);
        b[1] = b[1].min(p[1]);
        b[2] = b[2].max(p[0]);
        b[3] = b[3].max(p[1]);
    }
    b
}

/// Rotates `p` by `rotation_deg` (counter-clockwise, about the origin) and then translates it by `t` (mm).
pub fn rotate_translate(p: [f64; 2], rotation_deg: f64, t: [f64; 2]) -> [f64; 2] {
    let (s, c) = rotation_sin_cos(rotation_deg);
    [c * p[0] - s * p[1] + t[0], s * p[0] + c * p[1] + t[1]]
}

/// Sine and cosine of an angle in degrees, exact for multiples of 90 degrees so quarter turns keep
/// coordinates bit-exact.
pub fn rotation_sin_cos(rotation_deg: f64) -> (f64, f64) {
    let r = rotation_deg.rem_euclid(360.0);
    if r == 0.0 {
        (0.0, 1.0)
    } else if r == 90.0 {
        (1.0, 0.0)
    } else if r == 180.0 {
        (0.0, -1.0)
    } else if r == 270.0 {
        (-1.0, 0.0)
    } else {
        r.to_radians().sin_cos()
    }
}

/// A ring rotated by `rotation_deg` about the origin and then translated by `t` (mm).
pub fn transform_ring(ring: &[[f64; 2]], rotation_deg: f64, t: [f64; 2]) -> Ring {
    ring.iter()
        .map(|&p| rotate_translate(p, rotation_deg, t))
        .collect()
}

impl Polygon {
    /// The polygon rotated by `rotation_deg` about the origin and then translated by `t` (mm).
    pub fn transformed(&self, rotation_deg: f64, t: [f64; 2]) -> Polygon {
        Polygon {
            outer: transform_ring(&self.outer, rotation_deg, t),
            holes: self
                .holes
                .iter()
                .map(|h| transform_ring(h, rotation_deg, t))
                .collect(),
        }
    }
}

/// Whether the closed segments `a`-`b` and `c`-`d` share a point.
pub fn segments_intersect(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let orient = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| {
        (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
    };
    let (d1, d2) = (orient(c, d, a), orient(c, d, b));
    let (d3, d4) = (orient(a, b, c), orient(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    // Collinear and touching cases: a zero distance from an endpoint decides.
    point_segment_distance(a, c, d) == 0.0
        || point_segment_distance(b, c, d) == 0.0
        || point_segment_distance(c, a, b) == 0.0
        || point_segment_distance(d, a, b) == 0.0
}

/// Distance (mm) between the segments `a`-`b` and `c`-`d` (0 when they cross or touch).
pub fn segment_distance(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> f64 {
    if segments_intersect(a, b, c, d) {
        return 0.0;
    }
    point_segment_distance(a, c, d)
        .min(point_segment_distance(b, c, d))
        .min(point_segment_distance(c, a, b))
        .min(point_segment_distance(d, a, b))
}

/// Minimum distance (mm) between the boundaries of two closed rings (0 when they cross or touch).
///
/// Brute force over all edge pairs, pruned by bounding boxes: meant for checks and tests, not for
/// inner loops.
pub fn ring_distance(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    let mut best = f64::INFINITY;
    let (na, nb) = (a.len(), b.len());
    for i in 0..na {
        let (p, q) = (a[i], a[(i + 1) % na]);
        let seg_box = [
            p[0].min(q[0]),
            p[1].min(q[1]),
            p[0].max(q[0]),
            p[1].max(q[1]),
        ];
        for j in 0..nb {
            let (r, s) = (b[j], b[(j + 1) % nb]);
            // Skip pairs whose boxes are already farther apart than the best distance found.
            let gx = (r[0].min(s[0]) - seg_box[2]).max(seg_box[0] - r[0].max(s[0]));
            let gy = (r[1].min(s[1]) - seg_box[3]).max(seg_box[1] - r[1].max(s[1]));
            if gx.max(gy) >= best {
                continue;
            }
            best = best.min(segment_distance(p, q, r, s));
            if best == 0.0 {
                return 0.0;
            }
        }
    }
    best
}

/// Minimum distance (mm) from point `p` to the segment `a`-`b`.
pub fn point_segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let w = [p[0] - a[0], p[1] - a[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    let t = if l2 > 0.0 {
        ((w[0] * d[0] + w[1] * d[1]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = [a[0] + t * d[0] - p[0], a[1] + t * d[1] - p[1]];
    (q[0] * q[0] + q[1] * q[1]).sqrt()
}

/// Every ring of a multipolygon (outers and holes, orientation kept), for fill-rule based operations.
pub fn rings(mp: &[Polygon]) -> Vec<&[[f64; 2]]> {
    let mut out = Vec::new();
    for p in mp {
        out.push(p.outer.as_slice());
        out.extend(p.holes.iter().map(Vec::as_slice));
    }
    out
}

/// A fixed snapping grid shared by every polygon boolean of one model.
///
/// i_overlay computes exactly on integers; this grid maps millimetres to them with its origin at
/// (0, 0) and a power-of-two spacing, so every snapped coordinate is an exact `f64` and the same
/// point always snaps to the same value, whichever operation produced it. That is what lets
/// stages share vertices bit for bit (the slice stack's caps meet its walls exactly).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    radius_mm: f64,
}

impl Grid {
    /// A grid covering every point with |x|, |y| <= `max_abs_mm` (plus a margin).
    pub fn covering(max_abs_mm: f64) -> Grid {
        let need = (max_abs_mm.abs() * 1.0625 + 1.0).max(1.0);
        Grid {
            radius_mm: 2f64.powi(need.log2().ceil() as i32),
        }
    }

    /// Half the side (mm) of the square the grid covers, centred on the origin (a power of two).
    pub fn radius_mm(&self) -> f64 {
        self.radius_mm
    }

    /// Spacing (mm) between grid points.
    pub fn resolution_mm(&self) -> f64 {
        self.adapter().inv_scale()
    }

    /// The i_overlay adapter for this grid (i32 engine, conservative coordinate budget).
    pub(crate) fn adapter(&self) -> i_overlay::i_float::adapter::FloatPointAdapter<[f64; 2], i32> {
        let r = self.radius_mm;
        let rect = i_overlay::i_float::float::rect::FloatRect::new(-r, r, -r, r)
            .expect("finite grid radius");
        i_overlay::i_float::adapter::FloatPointAdapter::new_conservative(rect)
    }

    /// The fine grid (2^23 times finer, i64 engine, still exact in `f64`) used where new crossing
    /// points must lie almost exactly on both edges they split.
    pub(crate) fn fine_adapter(
        &self,
    ) -> i_overlay::i_float::adapter::FloatPointAdapter<[f64; 2], i64> {
        let r = self.radius_mm;
        let rect = i_overlay::i_float::float::rect::FloatRect::new(-r, r, -r, r)
            .expect("finite grid radius");
        // 52 bits keep every integer coordinate exactly representable as an f64.
        i_overlay::i_float::adapter::FloatPointAdapter::with_coordinate_bits(rect, 52)
    }

    /// Spacing (mm) of the fine grid.
    pub fn fine_resolution_mm(&self) -> f64 {
        self.fine_adapter().inv_scale()
    }

    /// The grid point nearest to `p`.
    pub fn snap(&self, p: [f64; 2]) -> [f64; 2] {
        self.adapter().snap_to_grid(&p)
    }

    /// Whether `p` lies inside the square the grid covers.
    pub fn covers(&self, p: [f64; 2]) -> bool {
        p[0].abs() <= self.radius_mm && p[1].abs() <= self.radius_mm
    }
}

/// How a set of rings is filled before a boolean operation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fill {
    /// Inside where the winding number is not zero (oriented rings; overlaps merge).
    NonZero,
    /// Inside where an odd number of rings enclose the point (orientation ignored).
    EvenOdd,
    /// Inside where the winding number is positive: the solid rule for sections of a solid.
    Positive,
}

impl Fill {
    fn rule(self) -> i_overlay::core::fill_rule::FillRule {
        match self {
            Fill::NonZero => i_overlay::core::fill_rule::FillRule::NonZero,
            Fill::EvenOdd => i_overlay::core::fill_rule::FillRule::EvenOdd,
            Fill::Positive => i_overlay::core::fill_rule::FillRule::Positive,
        }
    }
}

/// A polygon boolean operation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoolOp {
    /// Points in either operand.
    Union,
    /// Points in both operands.
    Intersection,
    /// Points in the first operand and not in the second.
    Difference,
}

/// Boolean of two ring sets on `grid`, both read with `fill`; the result is normalised
/// (outer rings CCW, holes CW, no self-intersections, collinear points removed).
pub fn boolean_rings(
    grid: &Grid,
    a: &[&[[f64; 2]]],
    b: &[&[[f64; 2]]],
    op: BoolOp,
    fill: Fill,
) -> MultiPolygon {
    use i_overlay::core::overlay::ShapeType;
    use i_overlay::core::overlay_rule::OverlayRule;
    use i_overlay::float::overlay::{FloatOverlay, OverlayOptions};
    let capacity = a.iter().chain(b).map(|r| r.len()).sum();
    let mut ov = FloatOverlay::new_custom(
        grid.adapter(),
        OverlayOptions::default(),
        Default::default(),
        capacity,
    );
    for r in a.iter().filter(|r| r.len() >= 3) {
        ov = ov.unsafe_add_contour(r, ShapeType::Subject);
    }
    for r in b.iter().filter(|r| r.len() >= 3) {
        ov = ov.unsafe_add_contour(r, ShapeType::Clip);
    }
    let rule = match op {
        BoolOp::Union => OverlayRule::Union,
        BoolOp::Intersection => OverlayRule::Intersect,
        BoolOp::Difference => OverlayRule::Difference,
    };
    from_shapes(ov.overlay(rule, fill.rule()))
}

/// Boolean of two multipolygons on the fine version of `grid` (non-zero fill). Inputs on `grid`
/// are exact on the fine grid too; crossing points are rounded 2^23 times more finely.
pub fn boolean_fine(grid: &Grid, a: &[Polygon], b: &[Polygon], op: BoolOp) -> MultiPolygon {
    use i_overlay::core::fill_rule::FillRule;
    use i_overlay::core::overlay::ShapeType;
    use i_overlay::core::overlay_rule::OverlayRule;
    use i_overlay::float::overlay::{FloatOverlay, OverlayOptions};
    let (ra, rb) = (rings(a), rings(b));
    let capacity = ra.iter().chain(&rb).map(|r| r.len()).sum();
    // Keep every output vertex exactly as the integer engine produced it (no float-side cleanup).
    let mut options: OverlayOptions<f64, i64> = OverlayOptions::default();
    options.clean_result = false;
    let mut ov: FloatOverlay<[f64; 2], i64> =
        FloatOverlay::new_custom(grid.fine_adapter(), options, Default::default(), capacity);
    for r in ra.iter().filter(|r| r.len() >= 3) {
        ov = ov.unsafe_add_contour(r, ShapeType::Subject);
    }
    for r in rb.iter().filter(|r| r.len() >= 3) {
        ov = ov.unsafe_add_contour(r, ShapeType::Clip);
    }
    let rule = match op {
        BoolOp::Union => OverlayRule::Union,
        BoolOp::Intersection => OverlayRule::Intersect,
        BoolOp::Difference => OverlayRule::Difference,
    };
    from_shapes(ov.overlay(rule, FillRule::NonZero))
}

/// Boolean of two multipolygons on `grid` (non-zero fill).
pub fn boolean(grid: &Grid, a: &[Polygon], b: &[Polygon], op: BoolOp) -> MultiPolygon {
    boolean_rings(grid, &rings(a), &rings(b), op, Fill::NonZero)
}

/// The region enclosed by `rings` under `fill`, snapped to `grid` and normalised.
pub fn normalize(grid: &Grid, rings: &[&[[f64; 2]]], fill: Fill) -> MultiPolygon {
    boolean_rings(grid, rings, &[], BoolOp::Union, fill)
}

/// Angular step (rad) of the chords approximating round joins in [`inset`].
pub const ROUND_JOIN_STEP_RAD: f64 = std::f64::consts::PI / 64.0;

/// The points of `mp` at distance at least `distance_mm` from its boundary (a morphological erosion),
/// computed by i_overlay's polygon offset with round joins, then snapped to `grid`.
///
/// Round joins are chords of the true arcs, which would cut up to `d (1 - cos(step / 2))` into the
/// wall; the offset is enlarged by that factor plus a few grid steps so that the guarantee holds
/// exactly: every point of the result is at least `distance_mm` from the boundary of `mp`, and at
/// most `distance_mm / cos(step / 2) + 4 grid steps` (about 1.0003 times) on the arcs.
/// The offset is built with i_overlay's float construction math (its integer mode keeps only
/// ~14 bits of edge direction); results are deterministic on one platform.
pub fn inset(grid: &Grid, mp: &[Polygon], distance_mm: f64) -> MultiPolygon {
    if mp.is_empty() || distance_mm <= 0.0 {
        return mp.to_vec();
    }
    let d = distance_mm / (0.5 * ROUND_JOIN_STEP_RAD).cos() + 4.0 * grid.resolution_mm();
    offset(grid, mp, -d)
}

/// `mp` grown by `distance_mm` (outer rings out, holes in) with round joins, on `grid`; `mp`
/// itself for a distance of 0 or less. Float construction math, as [`inset`].
pub fn grow(grid: &Grid, mp: &[Polygon], distance_mm: f64) -> MultiPolygon {
    if mp.is_empty() || distance_mm <= 0.0 {
        return mp.to_vec();
    }
    offset(grid, mp, distance_mm)
}

/// i_overlay's outline offset of `mp` by `d` mm (negative: inward) with round joins of step
/// [`ROUND_JOIN_STEP_RAD`], snapped back onto `grid`.
fn offset(grid: &Grid, mp: &[Polygon], d: f64) -> MultiPolygon {
    use i_overlay::mesh::float::outline::offset::OutlineOffset;
    use i_overlay::mesh::float::style::{LineJoin, OutlineStyle};
    let contours: Vec<Vec<[f64; 2]>> = rings(mp)
        .into_iter()
        .filter(|r| r.len() >= 3)
        .map(<[_]>::to_vec)
        .collect();
    // Float construction math: the integer mode's fast normalisation keeps only ~14 bits of
    // direction, which moves offset edges by up to ~3e-4 of the distance.
    let style = OutlineStyle::new(d)
        .line_join(LineJoin::Round(ROUND_JOIN_STEP_RAD))
        .math(i_overlay::mesh::math::MathMode::Float);
    let shapes = contours.outline(&style);
    // Re-snap onto the model's grid so later booleans see the same coordinates everywhere.
    let snapped: Vec<Vec<[f64; 2]>> = shapes.into_iter().flatten().collect();
    let refs: Vec<&[[f64; 2]]> = snapped.iter().map(Vec::as_slice).collect();
    normalize(grid, &refs, Fill::NonZero)
}

/// Converts i_overlay output (shapes: outer contour then holes) into a multipolygon.
fn from_shapes(shapes: Vec<Vec<Vec<[f64; 2]>>>) -> MultiPolygon {
    shapes
        .into_iter()
        .filter_map(|shape| {
            let mut it = shape.into_iter();
            let outer = it.next()?;
            Some(Polygon {
                outer,
                holes: it.collect(),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x0: f64, y0: f64, s: f64) -> Ring {
        vec![[x0, y0], [x0 + s, y0], [x0 + s, y0 + s], [x0, y0 + s]]
    }

    #[test]
    fn area_centroid_and_containment() {
        let mut hole = square(1.0, 1.0, 1.0);
        hole.reverse();
        let p = Polygon {
            outer: square(0.0, 0.0, 3.0),
            holes: vec![hole],
        };
        assert_eq!(p.area(), 8.0);
        assert!(p.contains([0.5, 0.5]));
        assert!(!p.contains([1.5, 1.5]));
        let (a, c) = ring_moments(&square(2.0, 4.0, 2.0));
        assert_eq!(a, 4.0);
        assert_eq!(c, [3.0, 5.0]);
    }

    #[test]
    fn quarter_turns_are_exact_and_distances_measure_gaps() {
        assert_eq!(rotate_translate([1.0, 2.0], 90.0, [10.0, 0.0]), [8.0, 1.0]);
        assert_eq!(
            rotate_translate([1.0, 2.0], 180.0, [0.0, 0.0]),
            [-1.0, -2.0]
        );
        let a = square(0.0, 0.0, 1.0);
        let b = square(3.0, 0.5, 1.0);
        assert!((ring_distance(&a, &b) - 2.0).abs() < 1e-12);
        let c = square(0.5, 0.5, 1.0);
        assert_eq!(ring_distance(&a, &c), 0.0);
        // Diagonal gap between corners (1,1) and (2,2).
        let d = square(2.0, 2.0, 1.0);
        assert!((ring_distance(&a, &d) - 2f64.sqrt()).abs() < 1e-12);
    }
}
