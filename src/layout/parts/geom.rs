//! Polygon helpers of the parts builder: nearest boundary points, horizontal spans, strut bars,
//! and rings clipped to the inside of a shape.

use crate::layout::job::Polyline;
use crate::util::geom2d::{self, Grid, Polygon, Ring};

/// Distance between two points (mm).
pub(super) fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
}

/// Closest points `(on a, on b)` of two segments that do not cross, and their distance (mm).
fn segment_closest(
    a: [f64; 2],
    b: [f64; 2],
    c: [f64; 2],
    d: [f64; 2],
) -> (f64, [f64; 2], [f64; 2]) {
    let proj = |p: [f64; 2], s0: [f64; 2], s1: [f64; 2]| {
        let e = [s1[0] - s0[0], s1[1] - s0[1]];
        let l2 = e[0] * e[0] + e[1] * e[1];
        let t = if l2 > 0.0 {
            (((p[0] - s0[0]) * e[0] + (p[1] - s0[1]) * e[1]) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        [s0[0] + t * e[0], s0[1] + t * e[1]]
    };
    let cands = [
        (a, proj(a, c, d)),
        (b, proj(b, c, d)),
        (proj(c, a, b), c),
        (proj(d, a, b), d),
    ];
    let mut best = (f64::INFINITY, a, c);
    for (p, q) in cands {
        let l = dist(p, q);
        if l < best.0 {
            best = (l, p, q);
        }
    }
    best
}

/// Nearest boundary points between two disjoint polygons (all rings), and the gap (mm).
pub(super) fn nearest_points(a: &Polygon, b: &Polygon) -> (f64, [f64; 2], [f64; 2]) {
    let ra: Vec<&Ring> = std::iter::once(&a.outer).chain(&a.holes).collect();
    let rb: Vec<&Ring> = std::iter::once(&b.outer).chain(&b.holes).collect();
    let mut best = (f64::INFINITY, [0.0; 2], [0.0; 2]);
    for r in &ra {
        for s in &rb {
            let (n, m) = (r.len(), s.len());
            for i in 0..n {
                let (p, q) = (r[i], r[(i + 1) % n]);
                let bx = [
                    p[0].min(q[0]),
                    p[1].min(q[1]),
                    p[0].max(q[0]),
                    p[1].max(q[1]),
                ];
                for j in 0..m {
                    let (u, w) = (s[j], s[(j + 1) % m]);
                    // Boxes already farther apart than the best gap cannot improve it.
                    let gx = (u[0].min(w[0]) - bx[2]).max(bx[0] - u[0].max(w[0]));
                    let gy = (u[1].min(w[1]) - bx[3]).max(bx[1] - u[1].max(w[1]));
                    if gx.max(gy) >= best.0 {
                        continue;
                    }
                    let c = segment_closest(p, q, u, w);
                    if c.0 < best.0 {
                        best = c;
                    }
                }
            }
        }
    }
    best
}

/// The widest horizontal run inside `p` on `lines - 1` evenly spaced scanlines: `(x0, x1, y)` (mm).
/// The first widest run wins ties.
pub(super) fn widest_span(p: &Polygon, lines: usize) -> Option<(f64, f64, f64)> {
    let b = p.bbox();
    let mut best: Option<(f64, (f64, f64, f64))> = None;
    for k in 1..lines {
        let y = b[1] + (b[3] - b[1]) * k as f64 / lines as f64;
        let mut xs = Vec::new();
        for r in std::iter::once(&p.outer).chain(&p.holes) {
            let n = r.len();
            for i in 0..n {
                let (s, t) = (r[i], r[(i + 1) % n]);
                if (s[1] > y) != (t[1] > y) {
                    xs.push(s[0] + (y - s[1]) * (t[0] - s[0]) / (t[1] - s[1]));
                }
            }
        }
        xs.sort_by(f64::total_cmp);
        for w in xs.chunks_exact(2) {
            let len = w[1] - w[0];
            if best.is_none_or(|(l, _)| len > l) {
                best = Some((len, (w[0], w[1], y)));
            }
        }
    }
    best.map(|(_, s)| s)
}

/// A point strictly inside `p`: the middle of the widest span of a horizontal line through it.
pub(super) fn interior_point(p: &Polygon) -> [f64; 2] {
    let b = p.bbox();
    // A few lines, so a thin waist at mid-height does not decide alone.
    widest_span(p, 8)
        .map(|(x0, x1, y)| [0.5 * (x0 + x1), y])
        .unwrap_or([0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3])])
}

/// The rectangle of width `w` along `p`-`q`, extended by `ext` beyond both ends (CCW ring).
pub(super) fn bar(p: [f64; 2], q: [f64; 2], w: f64, ext: f64, fallback_dir: [f64; 2]) -> Ring {
    let l = dist(p, q);
    let d = if l > 1e-9 {
        [(q[0] - p[0]) / l, (q[1] - p[1]) / l]
    } else {
        let fl = (fallback_dir[0].hypot(fallback_dir[1])).max(1e-300);
        [fallback_dir[0] / fl, fallback_dir[1] / fl]
    };
    let n = [-d[1] * 0.5 * w, d[0] * 0.5 * w];
    let a = [p[0] - d[0] * ext, p[1] - d[1] * ext];
    let b = [q[0] + d[0] * ext, q[1] + d[1] * ext];
    let ring = vec![
        [a[0] - n[0], a[1] - n[1]],
        [b[0] - n[0], b[1] - n[1]],
        [b[0] + n[0], b[1] + n[1]],
        [a[0] + n[0], a[1] + n[1]],
    ];
    ccw(ring)
}

/// The axis-aligned rectangle `[u0, u1] x [v0, v1]` (counter-clockwise for u0 < u1, v0 < v1).
pub(super) fn rect(u0: f64, v0: f64, u1: f64, v1: f64) -> Ring {
    vec![[u0, v0], [u1, v0], [u1, v1], [u0, v1]]
}

/// `r` turned counter-clockwise if it is not.
fn ccw(mut r: Ring) -> Ring {
    if geom2d::ring_signed_area(&r) < 0.0 {
        r.reverse();
    }
    r
}

/// The parts of the closed `rings` strictly inside `shape` (non-zero fill), as open polylines.
pub(super) fn clip_rings_inside(
    grid: &Grid,
    rings: &[&[[f64; 2]]],
    shape: &[&[[f64; 2]]],
) -> Vec<Polyline> {
    use i_overlay::core::fill_rule::FillRule;
    use i_overlay::float::string_overlay::FloatStringOverlay;
    use i_overlay::string::clip::ClipRule;
    if rings.is_empty() || shape.is_empty() {
        return Vec::new();
    }
    let cap = rings.iter().chain(shape).map(|r| r.len() + 1).sum();
    let mut ov: FloatStringOverlay<[f64; 2], i32> =
        FloatStringOverlay::with_adapter(grid.adapter(), cap);
    for r in shape.iter().filter(|r| r.len() >= 3) {
        ov = ov.unsafe_add_shape_contour(r);
    }
    for r in rings.iter().filter(|r| r.len() >= 2) {
        let mut closed = r.to_vec();
        closed.push(r[0]);
        ov = ov.unsafe_add_string_line(&closed);
    }
    let rule = ClipRule {
        invert: false,
        boundary_included: false,
    };
    ov.clip_string_lines_with_solver(FillRule::NonZero, rule, Default::default())
        .into_iter()
        .filter(|p| p.len() >= 2)
        .map(|points| Polyline {
            points,
            closed: false,
        })
        .collect()
}

/// `p` mirrored across the y axis (x -> -x), its rings reversed so they keep their orientation.
pub(super) fn mirror_x(p: &Polygon) -> Polygon {
    let ring = |r: &Ring| -> Ring { r.iter().rev().map(|q| [-q[0], q[1]]).collect() };
    Polygon {
        outer: ring(&p.outer),
        holes: p.holes.iter().map(ring).collect(),
    }
}

/// `l` mirrored across the y axis (x -> -x), its points in the same order.
pub(super) fn mirror_x_line(l: &Polyline) -> Polyline {
    Polyline {
        points: l.points.iter().map(|q| [-q[0], q[1]]).collect(),
        closed: l.closed,
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    /// An axis-aligned square ring (counter-clockwise) with its lower-left corner at (x0, y0).
    pub(in crate::layout::parts) fn square(x0: f64, y0: f64, side: f64) -> Ring {
        rect(x0, y0, x0 + side, y0 + side)
    }

    #[test]
    fn mirroring_keeps_ring_orientation() {
        let p = Polygon {
            outer: vec![[0.0, 0.0], [4.0, 0.0], [4.0, 2.0]],
            holes: vec![],
        };
        let m = mirror_x(&p);
        assert_eq!(m.outer, vec![[-4.0, 2.0], [-4.0, 0.0], [0.0, 0.0]]);
        assert!(geom2d::ring_signed_area(&m.outer) > 0.0);
        let l = mirror_x_line(&Polyline {
            points: vec![[1.0, 2.0], [3.0, 4.0]],
            closed: false,
        });
        assert_eq!(l.points, vec![[-1.0, 2.0], [-3.0, 4.0]]);
    }

    #[test]
    fn nearest_points_of_offset_squares() {
        let a = Polygon {
            outer: square(0.0, 0.0, 10.0),
            holes: vec![],
        };
        let b = Polygon {
            outer: square(13.0, 4.0, 10.0),
            holes: vec![],
        };
        let (g, p, q) = nearest_points(&a, &b);
        assert!((g - 3.0).abs() < 1e-12, "{g}");
        assert_eq!(p[0], 10.0);
        assert_eq!(q[0], 13.0);
        assert!(p[1] >= 4.0 && p[1] <= 10.0 && (p[1] - q[1]).abs() < 1e-12);
        // A bar along p-q overlaps both squares by its extension.
        let r = bar(p, q, 4.0, 1.0, [1.0, 0.0]);
        let bb = geom2d::ring_bbox(&r);
        assert!(
            (bb[0] - 9.0).abs() < 1e-12 && (bb[2] - 14.0).abs() < 1e-12,
            "{bb:?}"
        );
        assert!((geom2d::ring_signed_area(&r) - 20.0).abs() < 1e-9);
    }

    #[test]
    fn interior_points_are_inside_non_convex_parts() {
        // An L shape whose bounding-box centre is outside it.
        let l = Polygon {
            outer: vec![
                [0.0, 0.0],
                [30.0, 0.0],
                [30.0, 5.0],
                [5.0, 5.0],
                [5.0, 30.0],
                [0.0, 30.0],
            ],
            holes: vec![],
        };
        assert!(!l.contains([15.0, 15.0]));
        assert!(l.contains(interior_point(&l)));
    }
}
