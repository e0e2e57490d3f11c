//! The caps of the layer stack: at each interface plane, the exposed parts of the layers below and
//! above, triangulated together with every edge split at the plane's vertices.

use crate::util::geom2d::{self, Polygon};

/// The distinct 2D vertices of one interface plane, sorted by x for range queries; walls and caps
/// split their edges at them, so the two meet without T-junctions.
pub(super) struct PlanePoints {
    pts: Vec<[f64; 2]>,
    tol_mm: f64,
}

impl PlanePoints {
    pub(super) fn new(mut pts: Vec<[f64; 2]>, tol_mm: f64) -> Self {
        pts.sort_unstable_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
        pts.dedup();
        PlanePoints { pts, tol_mm }
    }

    /// `a`, then every plane vertex within `tol_mm` of the open segment a-b in order, then `b`.
    pub(super) fn split(&self, a: [f64; 2], b: [f64; 2]) -> Vec<[f64; 2]> {
        let tol = self.tol_mm;
        let (x0, x1) = (a[0].min(b[0]) - tol, a[0].max(b[0]) + tol);
        let (y0, y1) = (a[1].min(b[1]) - tol, a[1].max(b[1]) + tol);
        let d = [b[0] - a[0], b[1] - a[1]];
        let l2 = d[0] * d[0] + d[1] * d[1];
        let mut inner: Vec<(f64, [f64; 2])> = Vec::new();
        if l2 > 0.0 {
            let start = self.pts.partition_point(|p| p[0] < x0);
            for p in &self.pts[start..] {
                if p[0] > x1 {
                    break;
                }
                if p[1] < y0 || p[1] > y1 || *p == a || *p == b {
                    continue;
                }
                let w = [p[0] - a[0], p[1] - a[1]];
                let t = (w[0] * d[0] + w[1] * d[1]) / l2;
                let c = w[0] * d[1] - w[1] * d[0];
                if t > 0.0 && t < 1.0 && c * c <= tol * tol * l2 {
                    inner.push((t, *p));
                }
            }
        }
        inner.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut out = Vec::with_capacity(inner.len() + 2);
        out.push(a);
        out.extend(inner.into_iter().map(|(_, p)| p));
        out.push(b);
        out
    }
}

/// The closed chain without repeated points and without there-and-back spikes (`p, q, p`), which
/// splitting a sliver's edges at its own vertices leaves; such a spike would label both sides of
/// its edge as inside the cap.
fn without_spikes(chain: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = Vec::with_capacity(chain.len());
    for p in chain {
        if out.last() == Some(&p) {
            continue;
        }
        if out.len() >= 2 && out[out.len() - 2] == p {
            out.pop();
            continue;
        }
        out.push(p);
    }
    // The same across the closing point, until nothing changes.
    loop {
        let n = out.len();
        if n >= 2 && out[0] == out[n - 1] {
            out.pop();
        } else if n >= 3 && out[n - 2] == out[0] {
            out.pop();
            out.pop();
        } else if n >= 3 && out[1] == out[n - 1] {
            out.remove(0);
            out.pop();
        } else {
            break;
        }
    }
    out
}

/// Cap triangles (layer frame, mm), each with whether it faces +n.
pub(super) type CapTriangles = Vec<([[f64; 2]; 3], bool)>;

/// Triangulates the up-facing and down-facing caps of one plane together (constrained Delaunay),
/// with every ring edge split at the plane's vertices, and labels each triangle by flood fill
/// from the ring edges (the region left of a ring edge is inside its cap).
pub(super) fn triangulate_caps(
    up: &[Polygon],
    down: &[Polygon],
    points: &PlanePoints,
) -> std::result::Result<CapTriangles, String> {
    use spade::handles::FixedVertexHandle;
    use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};
    let mut cdt: ConstrainedDelaunayTriangulation<Point2<f64>> =
        ConstrainedDelaunayTriangulation::new();
    let mut constraints: Vec<(FixedVertexHandle, FixedVertexHandle, i8)> = Vec::new();
    for (mp, label) in [(up, 1i8), (down, -1i8)] {
        for ring in geom2d::rings(mp) {
            let mut chain: Vec<[f64; 2]> = Vec::new();
            for j in 0..ring.len() {
                let piece = points.split(ring[j], ring[(j + 1) % ring.len()]);
                chain.extend_from_slice(&piece[..piece.len() - 1]);
            }
            let chain = without_spikes(chain);
            if chain.len() < 3 {
                // A sliver thinner than the split tolerance: the walls on both sides were split
                // at the same points, so they meet without it.
                continue;
            }
            let mut handles = Vec::with_capacity(chain.len());
            for p in &chain {
                let h = cdt
                    .insert(Point2::new(p[0], p[1]))
                    .map_err(|e| format!("triangulation failed: {e:?}"))?;
                handles.push(h);
            }
            for j in 0..handles.len() {
                let (h0, h1) = (handles[j], handles[(j + 1) % handles.len()]);
                if h0 != h1 {
                    constraints.push((h0, h1, label));
                }
            }
        }
    }
    for &(h0, h1, _) in &constraints {
        if !cdt.exists_constraint(h0, h1) && cdt.try_add_constraint(h0, h1).is_empty() {
            let (p, q) = (cdt.vertex(h0).position(), cdt.vertex(h1).position());
            return Err(format!(
                "cap edges cross near ({}, {})-({}, {}) mm",
                p.x, p.y, q.x, q.y
            ));
        }
    }
    let mut label = vec![0i8; cdt.num_all_faces()];
    let mut stack = Vec::new();
    for &(h0, h1, l) in &constraints {
        let Some(e) = cdt.get_edge_from_neighbors(h0, h1) else {
            return Err("a cap edge was split by the triangulation".into());
        };
        if let Some(f) = e.face().as_inner() {
            let fi = f.fix().index();
            if label[fi] == 0 {
                label[fi] = l;
                stack.push(f.fix());
            } else if label[fi] != l {
                return Err("a triangle lies in both an up- and a down-facing cap".into());
            }
        }
    }
    while let Some(f) = stack.pop() {
        let l = label[f.index()];
        for e in cdt.face(f).adjacent_edges() {
            if cdt.is_constraint_edge(e.as_undirected().fix()) {
                continue;
            }
            if let Some(g) = e.rev().face().as_inner() {
                let gi = g.fix().index();
                if label[gi] == 0 {
                    label[gi] = l;
                    stack.push(g.fix());
                } else if label[gi] != l {
                    let c = g.center();
                    return Err(format!(
                        "up- and down-facing caps meet without a boundary near ({}, {}) mm",
                        c.x, c.y
                    ));
                }
            }
        }
    }
    let mut out = Vec::new();
    for f in cdt.inner_faces() {
        let l = label[f.fix().index()];
        if l != 0 {
            let p = f.positions();
            out.push((
                [[p[0].x, p[0].y], [p[1].x, p[1].y], [p[2].x, p[2].y]],
                l > 0,
            ));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spikes_and_repeats_are_removed_across_the_closing_point() {
        let (a, b, c, d) = ([0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]);
        let e = [2.0, 0.0];
        assert_eq!(without_spikes(vec![a, b, e, b, c, d]), vec![a, b, c, d]);
        assert_eq!(without_spikes(vec![a, b, b, c, d, a]), vec![a, b, c, d]);
        assert_eq!(without_spikes(vec![e, b, c, d, a, b]), vec![b, c, d, a]);
        assert_eq!(without_spikes(vec![b, c, d, a, b, e]), vec![b, c, d, a]);
        // A sliver collapsed by splitting at its own vertices leaves nothing.
        assert!(without_spikes(vec![a, c, b, c]).len() < 3);
    }
}
