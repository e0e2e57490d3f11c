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

/// Distance (mm) from point `p` to the segment `a`-`b`.
pub fn point_segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let len2 = d[0] * d[0] + d[1] * d[1];
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = [a[0] + t * d[0] - p[0], a[1] + t * d[1] - p[1]];
    (q[0] * q[0] + q[1] * q[1]).sqrt()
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
