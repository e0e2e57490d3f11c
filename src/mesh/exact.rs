//! Exact geometric predicates on `f64` points (Shewchuk's adaptive orient2d/orient3d from the
//! `robust` crate): the sign of every answer is right, whatever the rounding of the inputs'
//! arithmetic would say. Everything that decides inside/outside or touching/apart in [`super`]
//! goes through here.
//!
//! - [`triangles_meet`]: whether two triangles of a mesh meet anywhere beyond the corners and
//!   edge they share (crossing, touching, overlapping in a plane, coinciding).
//! - [`winding_number`]: the winding number of a closed triangle set around a point, counted
//!   along a vertical ray with the point symbolically perturbed, so rays through edges and
//!   vertices need no special case.

/// Six times the signed volume of (a, b, c, d): positive when d lies on the side the normal
/// (b - a) x (c - a) points to. Exact in sign.
pub fn volume6(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> f64 {
    // robust::orient3d is positive when d lies below the plane of a, b, c (the other side).
    -robust::orient3d(c3(a), c3(b), c3(c), c3(d))
}

fn c3(p: [f64; 3]) -> robust::Coord3D<f64> {
    robust::Coord3D {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

/// Sign (-1, 0, 1) of `x`.
fn sign(x: f64) -> i8 {
    if x > 0.0 {
        1
    } else if x < 0.0 {
        -1
    } else {
        0
    }
}

/// Sign of the orientation of (a, b, p) in the plane: 1 when p lies left of a -> b.
fn orient2(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> i8 {
    let k = |q: [f64; 2]| robust::Coord { x: q[0], y: q[1] };
    sign(robust::orient2d(k(a), k(b), k(p)))
}

/// `p` without coordinate `axis` (the projection along that axis), keeping a right-handed order.
fn drop_axis(p: [f64; 3], axis: usize) -> [f64; 2] {
    match axis {
        0 => [p[1], p[2]],
        1 => [p[2], p[0]],
        _ => [p[0], p[1]],
    }
}

/// The axis along which triangle `t` projects with the largest area, and that projection's
/// orientation sign; `None` when the triangle is degenerate (its corners are collinear), which is
/// decided exactly: a triangle is degenerate iff all three projections are.
pub(crate) fn projection_axis(t: &[[f64; 3]; 3]) -> Option<(usize, i8)> {
    let mut best: Option<(usize, i8, f64)> = None;
    for axis in [2, 0, 1] {
        let (a, b, c) = (
            drop_axis(t[0], axis),
            drop_axis(t[1], axis),
            drop_axis(t[2], axis),
        );
        let k = |q: [f64; 2]| robust::Coord { x: q[0], y: q[1] };
        let o = robust::orient2d(k(a), k(b), k(c));
        if o != 0.0 && best.is_none_or(|(_, _, m)| o.abs() > m) {
            best = Some((axis, sign(o), o.abs()));
        }
    }
    best.map(|(axis, s, _)| (axis, s))
}

/// Whether triangle `t` bounds any area (its corners are not collinear), exactly: whether one
/// of its projections does, the first that does ending the search (cheaper than
/// [`projection_axis`], which weighs all three).
pub(crate) fn bounds_area(t: &[[f64; 3]; 3]) -> bool {
    [2, 0, 1].into_iter().any(|axis| {
        let [a, b, c] = t.map(|p| drop_axis(p, axis));
        orient2(a, b, c) != 0
    })
}

/// Whether the triangles around one vertex `v` can meet only along the edges they share: true
/// when, projected along the axis of their summed normal, every one keeps its orientation and
/// their edges opposite `v` wind exactly once around it, so the fan covers the plane around `v`
/// once and no two of its triangles overlap. Exact; false is "not proven", not "they meet".
/// Triangle `i` of the `n` is given by `opposite(i)`: its two corners after `v` in its order.
/// Sound only when those edges close up (every corner starts as many as it ends, as around any
/// vertex of a closed mesh): the winding is counted along one ray.
pub(crate) fn fan_is_flat_enough(
    v: [f64; 3],
    n: usize,
    opposite: impl Fn(usize) -> ([f64; 3], [f64; 3]),
) -> bool {
    let mut normal = [0.0f64; 3];
    for i in 0..n {
        let (a, b) = opposite(i);
        let (u, w) = (
            [0, 1, 2].map(|k| a[k] - v[k]),
            [0, 1, 2].map(|k| b[k] - v[k]),
        );
        normal[0] += u[1] * w[2] - u[2] * w[1];
        normal[1] += u[2] * w[0] - u[0] * w[2];
        normal[2] += u[0] * w[1] - u[1] * w[0];
    }
    let axis = (0..3)
        .max_by(|&i, &j| normal[i].abs().total_cmp(&normal[j].abs()))
        .unwrap_or(2);
    let s = sign(normal[axis]);
    if s == 0 {
        return false;
    }
    let mut winding = 0i32;
    for i in 0..n {
        let (a, b) = opposite(i);
        match fan_corner(v, a, b, (axis, s)) {
            Some(w) => winding += w as i32,
            None => return false,
        }
    }
    winding == s as i32
}

/// One triangle's share of a fan certificate ([`fan_is_flat_enough`]) for the projection along
/// `axis` with orientation sign `s` (non-zero): `None` when the triangle (v, a, b) projects with
/// another orientation, else how its edge a -> b crosses the ray from `v` towards +x (+1 going
/// up, -1 going down, 0 not at all; half-open in y). The fan is certified iff no triangle says
/// `None` and the crossings add up to `s`, whatever way the axis was chosen.
pub(crate) fn fan_corner(
    v: [f64; 3],
    a: [f64; 3],
    b: [f64; 3],
    (axis, s): (usize, i8),
) -> Option<i8> {
    let (c, a, b) = (drop_axis(v, axis), drop_axis(a, axis), drop_axis(b, axis));
    if orient2(c, a, b) != s {
        return None;
    }
    if (a[1] <= c[1]) == (b[1] <= c[1]) {
        return Some(0);
    }
    let up = b[1] > c[1];
    let left = orient2(a, b, c);
    Some(if up && left > 0 {
        1
    } else if !up && left < 0 {
        -1
    } else {
        0
    })
}

/// Whether two closed plane segments p-q and r-s share a point.
fn segments_meet_2d(p: [f64; 2], q: [f64; 2], r: [f64; 2], s: [f64; 2]) -> bool {
    let (d1, d2) = (orient2(p, q, r), orient2(p, q, s));
    let (d3, d4) = (orient2(r, s, p), orient2(r, s, q));
    if d1 * d2 < 0 && d3 * d4 < 0 {
        return true;
    }
    let within = |a: [f64; 2], b: [f64; 2], x: [f64; 2]| {
        a[0].min(b[0]) <= x[0]
            && x[0] <= a[0].max(b[0])
            && a[1].min(b[1]) <= x[1]
            && x[1] <= a[1].max(b[1])
    };
    (d1 == 0 && within(p, q, r))
        || (d2 == 0 && within(p, q, s))
        || (d3 == 0 && within(r, s, p))
        || (d4 == 0 && within(r, s, q))
}

/// Whether `x` lies in the closed plane triangle (a, b, c) of orientation sign `o` (non-zero).
fn in_triangle_2d(a: [f64; 2], b: [f64; 2], c: [f64; 2], o: i8, x: [f64; 2]) -> bool {
    orient2(a, b, x) * o >= 0 && orient2(b, c, x) * o >= 0 && orient2(c, a, x) * o >= 0
}

/// Whether the closed segment p-q meets the closed triangle t (non-degenerate, projecting best
/// along `axis` with orientation `o`), given the signs `sp`, `sq` of p and q against t's plane.
fn segment_meets_triangle(
    p: [f64; 3],
    q: [f64; 3],
    t: &[[f64; 3]; 3],
    (axis, o): (usize, i8),
    (sp, sq): (i8, i8),
) -> bool {
    if sp == sq && sp != 0 {
        return false;
    }
    if sp == 0 && sq == 0 {
        // In the triangle's plane: a plane question in its best projection.
        let [a, b, c] = t.map(|v| drop_axis(v, axis));
        let (p2, q2) = (drop_axis(p, axis), drop_axis(q, axis));
        return in_triangle_2d(a, b, c, o, p2)
            || segments_meet_2d(p2, q2, a, b)
            || segments_meet_2d(p2, q2, b, c)
            || segments_meet_2d(p2, q2, c, a);
    }
    // The line p-q pierces the plane once, inside the segment: it passes through the closed
    // triangle iff the three tetrahedra it spans with t's edges are not of mixed sign.
    let s1 = sign(volume6(p, q, t[0], t[1]));
    let s2 = sign(volume6(p, q, t[1], t[2]));
    let s3 = sign(volume6(p, q, t[2], t[0]));
    !((s1 > 0 || s2 > 0 || s3 > 0) && (s1 < 0 || s2 < 0 || s3 < 0))
}

/// Whether two closed non-degenerate triangles meet beyond what the corners they share (by
/// index, `ia` and `ib` being their vertex indices) make them share: two triangles with a
/// common edge meet beyond it only when they lie in one plane on the same side of it (a fold);
/// with one common corner, when either's opposite edge meets the other triangle; with none,
/// when they meet at all (crossing, touching or overlapping). Triangles with all three corners
/// in common coincide. `pa` / `pb` are [`projection_axis`] of each.
pub(crate) fn triangles_meet(
    a: &[[f64; 3]; 3],
    ia: [u32; 3],
    pa: (usize, i8),
    b: &[[f64; 3]; 3],
    ib: [u32; 3],
    pb: (usize, i8),
) -> bool {
    let mut shared = [(0usize, 0usize); 3];
    let mut n = 0;
    for i in 0..3 {
        for j in 0..3 {
            if ia[i] == ib[j] && n < 3 {
                shared[n] = (i, j);
                n += 1;
            }
        }
    }
    match n {
        0 => {}
        1 => {
            let (i, j) = shared[0];
            let (a1, a2) = (a[(i + 1) % 3], a[(i + 2) % 3]);
            let (b1, b2) = (b[(j + 1) % 3], b[(j + 2) % 3]);
            let sa = (
                sign(volume6(b[0], b[1], b[2], a1)),
                sign(volume6(b[0], b[1], b[2], a2)),
            );
            let sb = (
                sign(volume6(a[0], a[1], a[2], b1)),
                sign(volume6(a[0], a[1], a[2], b2)),
            );
            return segment_meets_triangle(a1, a2, b, pb, sa)
                || segment_meets_triangle(b1, b2, a, pa, sb);
        }
        2 => {
            // The corners left over: the one of a not shared, the one of b not shared.
            let ka = (0..3)
                .find(|&i| shared[..2].iter().all(|s| s.0 != i))
                .unwrap_or(0);
            let kb = (0..3)
                .find(|&j| shared[..2].iter().all(|s| s.1 != j))
                .unwrap_or(0);
            if volume6(a[0], a[1], a[2], b[kb]) != 0.0 {
                return false;
            }
            let (e0, e1) = (a[shared[0].0], a[shared[1].0]);
            let axis = pa.0;
            let side =
                |p: [f64; 3]| orient2(drop_axis(e0, axis), drop_axis(e1, axis), drop_axis(p, axis));
            return side(a[ka]) == side(b[kb]);
        }
        _ => return true,
    }
    let sb = b.map(|v| sign(volume6(a[0], a[1], a[2], v)));
    if sb[0] == sb[1] && sb[1] == sb[2] && sb[0] != 0 {
        return false;
    }
    let sa = a.map(|v| sign(volume6(b[0], b[1], b[2], v)));
    if sa[0] == sa[1] && sa[1] == sa[2] && sa[0] != 0 {
        return false;
    }
    (0..3).any(|k| {
        let l = (k + 1) % 3;
        segment_meets_triangle(a[k], a[l], b, pb, (sa[k], sa[l]))
            || segment_meets_triangle(b[k], b[l], a, pa, (sb[k], sb[l]))
    })
}

/// Whether the projected triangle (a, b, c) covers `q` perturbed by (eps, eps^2), eps -> 0+, and
/// with which sign (+1 counter-clockwise, -1 clockwise, 0 not covered). The perturbation puts
/// `q` on no edge or corner, so triangles sharing an edge never both or neither count it.
pub(crate) fn covers_perturbed(a: [f64; 2], b: [f64; 2], c: [f64; 2], q: [f64; 2]) -> i8 {
    let k = |p: [f64; 2]| robust::Coord { x: p[0], y: p[1] };
    let o = sign(robust::orient2d(k(a), k(b), k(c)));
    if o == 0 {
        return 0;
    }
    // Side of the perturbed q against u -> v: the exact sign, else the eps term -(v_y - u_y),
    // else the eps^2 term (v_x - u_x).
    let side = |u: [f64; 2], v: [f64; 2]| {
        let s = sign(robust::orient2d(k(u), k(v), k(q)));
        if s != 0 {
            s
        } else if v[1] != u[1] {
            sign(u[1] - v[1])
        } else {
            sign(v[0] - u[0])
        }
    };
    if side(a, b) == o && side(b, c) == o && side(c, a) == o {
        o
    } else {
        0
    }
}

/// Winding number of the closed triangle set `tris` around `p`, which must lie on none of them:
/// the signed count of triangles above `p` along the vertical through `p` (perturbed
/// symbolically in x and y, so shared edges and corners count once), counter-clockwise seen
/// from above counting +1. For an outward-oriented closed surface it is 1 inside, 0 outside.
pub(crate) fn winding_number<'a>(
    tris: impl Iterator<Item = &'a [[f64; 3]; 3]>,
    p: [f64; 3],
) -> i32 {
    let q = [p[0], p[1]];
    let mut w = 0;
    for t in tris {
        let xy = t.map(|v| [v[0], v[1]]);
        let o = covers_perturbed(xy[0], xy[1], xy[2], q);
        if o == 0 {
            continue;
        }
        // Above: p on the side of the plane opposite the normal of the up-facing orientation.
        let s = sign(volume6(t[0], t[1], t[2], p));
        if s != 0 && s == -o {
            w += o as i32;
        }
    }
    w
}

/// [`winding_number`] counted along the downward ray from `p` instead: for a set closed except
/// on a plane above `p` (a cavity without its cap on the water plane), whose triangles the
/// downward ray never meets.
pub(crate) fn winding_number_below<'a>(
    tris: impl Iterator<Item = &'a [[f64; 3]; 3]>,
    p: [f64; 3],
) -> i32 {
    // Mirrored in z (and so turned over), the downward ray is the upward one.
    let m = |v: [f64; 3]| [v[0], v[1], -v[2]];
    let mirrored: Vec<[[f64; 3]; 3]> = tris.map(|t| [m(t[0]), m(t[2]), m(t[1])]).collect();
    winding_number(mirrored.iter(), m(p))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meet(a: [[f64; 3]; 3], b: [[f64; 3]; 3], ia: [u32; 3], ib: [u32; 3]) -> bool {
        let (pa, pb) = (projection_axis(&a).unwrap(), projection_axis(&b).unwrap());
        let x = triangles_meet(&a, ia, pa, &b, ib, pb);
        assert_eq!(x, triangles_meet(&b, ib, pb, &a, ia, pa), "{a:?} {b:?}");
        x
    }

    const NONE_A: [u32; 3] = [0, 1, 2];
    const NONE_B: [u32; 3] = [3, 4, 5];

    #[test]
    fn crossing_touching_and_apart_triangles() {
        let t = [[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 4.0, 0.0]];
        // Pierces t.
        assert!(meet(
            t,
            [[1.0, 1.0, -1.0], [1.0, 1.0, 1.0], [2.0, 0.5, 1.0]],
            NONE_A,
            NONE_B
        ));
        // A corner resting on t's interior; an edge resting on t's edge.
        assert!(meet(
            t,
            [[1.0, 1.0, 0.0], [1.0, 1.0, 1.0], [2.0, 0.5, 1.0]],
            NONE_A,
            NONE_B
        ));
        assert!(meet(
            t,
            [[1.0, 0.0, 0.0], [3.0, 0.0, 0.0], [2.0, 0.0, 2.0]],
            NONE_A,
            NONE_B
        ));
        // Just above, and beside the hypotenuse.
        assert!(!meet(
            t,
            [[1.0, 1.0, 1e-300], [1.0, 1.0, 1.0], [2.0, 0.5, 1.0]],
            NONE_A,
            NONE_B
        ));
        assert!(!meet(
            t,
            [[2.0, 2.0 + 1e-15, -1.0], [3.0, 3.0, 1.0], [2.5, 2.5, 1.0]],
            NONE_A,
            NONE_B
        ));
        // Coplanar: overlapping, touching at a corner, apart.
        assert!(meet(
            t,
            [[1.0, 1.0, 0.0], [5.0, 1.0, 0.0], [1.0, 5.0, 0.0]],
            NONE_A,
            NONE_B
        ));
        assert!(meet(
            t,
            [[4.0, 0.0, 0.0], [6.0, 0.0, 0.0], [6.0, 2.0, 0.0]],
            NONE_A,
            NONE_B
        ));
        assert!(!meet(
            t,
            [[4.1, 0.0, 0.0], [6.0, 0.0, 0.0], [6.0, 2.0, 0.0]],
            NONE_A,
            NONE_B
        ));
    }

    #[test]
    fn shared_corners_and_edges_count_only_when_they_fold_over() {
        let t = [[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 4.0, 0.0]];
        // Sharing edge 0-1: a proper fold, a flat continuation, a flat fold over t.
        let up = [[4.0, 0.0, 0.0], [0.0, 0.0, 0.0], [2.0, -1.0, 3.0]];
        assert!(!meet(t, up, [0, 1, 2], [1, 0, 9]));
        let flat = [[4.0, 0.0, 0.0], [0.0, 0.0, 0.0], [2.0, -3.0, 0.0]];
        assert!(!meet(t, flat, [0, 1, 2], [1, 0, 9]));
        let over = [[4.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 1.0, 0.0]];
        assert!(meet(t, over, [0, 1, 2], [1, 0, 9]));
        // Sharing corner 0: a fan neighbour, and one whose far edge passes through t.
        let fan = [[0.0, 0.0, 0.0], [0.0, -4.0, 0.0], [4.0, -4.0, 1.0]];
        assert!(!meet(t, fan, [0, 1, 2], [0, 8, 9]));
        let through = [[0.0, 0.0, 0.0], [2.0, 1.0, -1.0], [1.0, 2.0, 1.0]];
        assert!(meet(t, through, [0, 1, 2], [0, 8, 9]));
        // The same corner position without a shared index is a touch.
        assert!(meet(t, fan, [0, 1, 2], [7, 8, 9]));
        assert!(meet(t, t, [0, 1, 2], [0, 2, 1]));
    }

    #[test]
    fn fans_that_cover_their_vertex_once_are_certified() {
        let ring = |n: usize, z: &dyn Fn(usize) -> f64| -> Vec<([f64; 3], [f64; 3])> {
            let p = |k: usize| {
                let a = std::f64::consts::TAU * (k % n) as f64 / n as f64;
                [a.cos(), a.sin(), z(k % n)]
            };
            (0..n).map(|k| (p(k), p(k + 1))).collect()
        };
        let v = [0.0; 3];
        let flat = |fan: &[([f64; 3], [f64; 3])]| fan_is_flat_enough(v, fan.len(), |i| fan[i]);
        assert!(flat(&ring(6, &|_| 0.0)));
        assert!(flat(&ring(7, &|k| 0.3 * (k as f64).sin())));
        // A fan winding twice around its vertex (a screw) is not.
        let twice: Vec<_> = ring(7, &|_| 0.0)
            .into_iter()
            .chain(ring(7, &|_| 0.5))
            .collect();
        assert!(!flat(&twice));
        // A cube corner projects with a degenerate triangle: not certified, tested pairwise.
        let corner = [
            ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
            ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
            ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
        ];
        assert!(!flat(&corner));
    }

    #[test]
    fn degenerate_triangles_have_no_projection() {
        assert!(projection_axis(&[[0.0; 3], [1.0, 1.0, 1.0], [3.0, 3.0, 3.0]]).is_none());
        assert_eq!(
            projection_axis(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
            Some((1, -1))
        );
    }

    #[test]
    fn winding_is_exact_through_edges_and_corners() {
        let s = crate::mesh::shapes::cuboid([0.0; 3], [1.0; 3]);
        let tris: Vec<[[f64; 3]; 3]> = s
            .faces
            .iter()
            .map(|f| f.map(|v| s.vertices[v as usize]))
            .collect();
        // Verticals through the faces' diagonals, edges and corners.
        for (p, w) in [
            ([0.5, 0.5, 0.5], 1),
            ([0.25, 0.75, 0.5], 1),
            ([0.0, 0.5, 2.0], 0),
            ([1.0, 1.0, -3.0], 0),
            ([0.5, 0.5, 1.5], 0),
            ([1.5, 0.5, 0.5], 0),
        ] {
            assert_eq!(winding_number(tris.iter(), p), w, "{p:?}");
        }
        let flipped: Vec<[[f64; 3]; 3]> = tris.iter().map(|t| [t[0], t[2], t[1]]).collect();
        assert_eq!(winding_number(flipped.iter(), [0.5, 0.5, 0.5]), -1);
    }
}
