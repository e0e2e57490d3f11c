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
}
