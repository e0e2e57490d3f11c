//! Up-directions worth trying (`explore --orientations N`): the principal axes of the solid, the
//! faces of the convex hull the model rests on stably, then an even spread over the sphere.
//!
//! A face of the hull is a stable resting face when the solid's centroid, dropped along the face's
//! normal, lands inside it: set down on that face the model stays there. Hull triangles within
//! [`FACET_ANGLE_DEG`] of each other are merged first, so a tessellated flat base is one face.

use std::collections::HashSet;

use serde::Serialize;

use crate::mesh::Mesh;
use crate::mesh::volume6;

/// Hull triangles whose normals differ by less than this merge into one resting face (deg).
pub const FACET_ANGLE_DEG: f64 = 2.0;
/// Candidates closer than this to an earlier one are dropped (deg).
pub const DISTINCT_DEG: f64 = 5.0;

/// Where a candidate up-direction came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// A principal axis of the solid's second moments (either sense).
    PrincipalAxis,
    /// The model set down on a stable face of its convex hull.
    RestingFace,
    /// An even spread over the sphere (Fibonacci lattice).
    Spread,
}

/// One up-direction to try, in the model frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Candidate {
    /// Unit up-direction (model frame): the `--up` that poses it.
    pub up: [f64; 3],
    /// Where it came from.
    pub source: Source,
    /// Area of the resting face on the mesh as loaded, before `--scale` or `--height` (mm2); 0
    /// for other sources.
    pub face_area_mm2: f64,
}

/// Unit vector of `v`.
fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = dot(v, v).sqrt();
    v.map(|x| x / n)
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Volume, centroid and the covariance `∫ (x - c)(x - c)^T dV` of the closed mesh's solid.
pub fn second_moments(mesh: &Mesh) -> (f64, [f64; 3], [[f64; 3]; 3]) {
    let (mut vol, mut first, mut second) = (0.0, [0.0; 3], [[0.0; 3]; 3]);
    for f in 0..mesh.faces().len() {
        let [a, b, c] = mesh.triangle(f);
        // The tetrahedron (0, a, b, c), signed: the sum over a closed surface is the solid.
        let v = dot(a, cross(b, c)) / 6.0;
        let s = [a[0] + b[0] + c[0], a[1] + b[1] + c[1], a[2] + b[2] + c[2]];
        vol += v;
        for i in 0..3 {
            first[i] += v * s[i] / 4.0;
            for j in 0..3 {
                let pp = a[i] * a[j] + b[i] * b[j] + c[i] * c[j] + s[i] * s[j];
                second[i][j] += v / 20.0 * pp;
            }
        }
    }
    let c = if vol != 0.0 {
        first.map(|x| x / vol)
    } else {
        [0.0; 3]
    };
    for i in 0..3 {
        for j in 0..3 {
            second[i][j] -= vol * c[i] * c[j];
        }
    }
    (vol, c, second)
}

/// Eigenvectors of a symmetric 3x3 matrix (columns of the result, as rows here), largest
/// eigenvalue first, by Jacobi rotations.
pub fn eigenvectors(m: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut a = m;
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..50 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        if off <= 1e-15 * (a[0][0].abs() + a[1][1].abs() + a[2][2].abs()).max(1e-300) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let (c, s) = (1.0 / (t * t + 1.0).sqrt(), t / (t * t + 1.0).sqrt());
            for k in 0..3 {
                let (akp, akq) = (a[k][p], a[k][q]);
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let (apk, aqk) = (a[p][k], a[q][k]);
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| a[j][j].total_cmp(&a[i][i]));
    order.map(|k| [v[0][k], v[1][k], v[2][k]])
}

/// Directions the hull's points are picked along (see [`convex_hull`]).
pub const HULL_DIRECTIONS: usize = 512;

/// Triangles of the convex hull of `points` (outward, counter-clockwise seen from outside), as
/// indices into `points`, or `None` when the points are flat.
///
/// Only the points extreme along [`HULL_DIRECTIONS`] even directions (and the six axes) are
/// hulled: the hull's big faces keep their corners, a scanned mesh of 400k vertices costs one pass,
/// and the incremental hull stays small. Visibility uses exact orientation tests, so nearly
/// coplanar points (a flat base exported through f32) cannot tear the hull.
pub fn convex_hull(points: &[[f64; 3]]) -> Option<Vec<[usize; 3]>> {
    let mut dirs = spread(HULL_DIRECTIONS);
    for k in 0..3 {
        for sign in [1.0, -1.0] {
            let mut d = [0.0; 3];
            d[k] = sign;
            dirs.push(d);
        }
    }
    let mut picked: Vec<usize> = dirs
        .iter()
        .filter_map(|d| {
            (0..points.len()).max_by(|&a, &b| dot(*d, points[a]).total_cmp(&dot(*d, points[b])))
        })
        .collect();
    picked.sort_unstable();
    picked.dedup_by(|a, b| points[*a] == points[*b]);
    let sub_pts: Vec<[f64; 3]> = picked.iter().map(|&i| points[i]).collect();
    let hull = hull_of(&sub_pts)?;
    Some(hull.into_iter().map(|t| t.map(|i| picked[i])).collect())
}

/// The incremental hull of `points` (all of them), exact predicates.
fn hull_of(points: &[[f64; 3]]) -> Option<Vec<[usize; 3]>> {
    let n = points.len();
    if n < 4 {
        return None;
    }
    let i0 = (0..n).min_by(|&a, &b| points[a].partial_cmp(&points[b]).expect("finite"))?;
    let far = |f: &dyn Fn(usize) -> f64| (0..n).max_by(|&a, &b| f(a).total_cmp(&f(b)));
    let i1 = far(&|i| dot(sub(points[i], points[i0]), sub(points[i], points[i0])))?;
    let d01 = sub(points[i1], points[i0]);
    let i2 = far(&|i| {
        let c = cross(d01, sub(points[i], points[i0]));
        dot(c, c)
    })?;
    let i3 = far(&|i| volume6(points[i0], points[i1], points[i2], points[i]).abs())?;
    if volume6(points[i0], points[i1], points[i2], points[i3]) == 0.0 {
        return None;
    }
    // Faces are kept outward by orienting each against a point of the first tetrahedron that is
    // not on it: the tetrahedron's vertex opposite, or for later faces the apex's horizon side.
    let mut faces: Vec<Option<[usize; 3]>> = Vec::new();
    let orient = |f: [usize; 3], inside: usize| -> [usize; 3] {
        if volume6(points[f[0]], points[f[1]], points[f[2]], points[inside]) > 0.0 {
            [f[0], f[2], f[1]]
        } else {
            f
        }
    };
    faces.push(Some(orient([i0, i1, i2], i3)));
    faces.push(Some(orient([i0, i1, i3], i2)));
    faces.push(Some(orient([i0, i2, i3], i1)));
    faces.push(Some(orient([i1, i2, i3], i0)));
    let inside =
        [0, 1, 2].map(|k| (points[i0][k] + points[i1][k] + points[i2][k] + points[i3][k]) / 4.0);
    // Far points first: the hull grows quickly and most inner points are rejected early.
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| {
        let da = sub(points[a], inside);
        let db = sub(points[b], inside);
        dot(db, db).total_cmp(&dot(da, da)).then(a.cmp(&b))
    });
    for p in order {
        let q = points[p];
        let visible: Vec<usize> = (0..faces.len())
            .filter(|&f| {
                faces[f].is_some_and(|t| volume6(points[t[0]], points[t[1]], points[t[2]], q) > 0.0)
            })
            .collect();
        if visible.is_empty() {
            continue;
        }
        let mut edges: HashSet<(usize, usize)> = HashSet::new();
        for &f in &visible {
            let t = faces[f].expect("visible faces are live");
            for k in 0..3 {
                edges.insert((t[k], t[(k + 1) % 3]));
            }
        }
        let mut horizon: Vec<(usize, usize)> = edges
            .iter()
            .copied()
            .filter(|&(a, b)| !edges.contains(&(b, a)))
            .collect();
        horizon.sort_unstable();
        for &f in &visible {
            faces[f] = None;
        }
        // The horizon edges keep the orientation they had in the visible faces, so (a, b, p) is
        // outward.
        for (a, b) in horizon {
            faces.push(Some([a, b, p]));
        }
        faces.retain(Option::is_some);
    }
    Some(faces.into_iter().flatten().collect())
}

/// The stable resting faces of the mesh's convex hull as up-directions (model frame), largest
/// face first.
pub fn resting_faces(mesh: &Mesh) -> Vec<Candidate> {
    let pts = mesh.vertices();
    let Some(hull) = convex_hull(pts) else {
        return Vec::new();
    };
    let (_, centroid, _) = second_moments(mesh);
    let tri: Vec<([f64; 3], f64)> = hull
        .iter()
        .map(|t| {
            let c = cross(sub(pts[t[1]], pts[t[0]]), sub(pts[t[2]], pts[t[0]]));
            let a = dot(c, c).sqrt();
            (c.map(|x| x / a), a / 2.0)
        })
        .collect();
    // Group triangles into facets, largest first, each facet taking the triangles near its seed.
    let mut by_area: Vec<usize> = (0..hull.len()).collect();
    by_area.sort_by(|&a, &b| tri[b].1.total_cmp(&tri[a].1).then(a.cmp(&b)));
    let cos_tol = FACET_ANGLE_DEG.to_radians().cos();
    let mut taken = vec![false; hull.len()];
    let mut out = Vec::new();
    for &seed in &by_area {
        if taken[seed] {
            continue;
        }
        let n0 = tri[seed].0;
        let members: Vec<usize> = (0..hull.len())
            .filter(|&t| !taken[t] && dot(tri[t].0, n0) >= cos_tol)
            .collect();
        for &t in &members {
            taken[t] = true;
        }
        let mut nsum = [0.0; 3];
        let mut area = 0.0;
        for &t in &members {
            area += tri[t].1;
            for k in 0..3 {
                nsum[k] += tri[t].0[k] * tri[t].1;
            }
        }
        let n = unit(nsum);
        let tris: Vec<[[f64; 3]; 3]> = members.iter().map(|&t| hull[t].map(|i| pts[i])).collect();
        if lands_inside(centroid, n, &tris, 1e-9 * area.sqrt()) {
            out.push(Candidate {
                up: n.map(|x| -x),
                source: Source::RestingFace,
                face_area_mm2: area,
            });
        }
    }
    out.sort_by(|a, b| b.face_area_mm2.total_cmp(&a.face_area_mm2));
    out
}

/// Whether `p` dropped along `n` lands inside the facet made of triangles `tris`, farther than
/// `eps` from its outline: balanced on an edge is not resting. Edges shared by two of the facet's
/// triangles are inside, so the centre of a square split along its diagonal lands inside.
fn lands_inside(p: [f64; 3], n: [f64; 3], tris: &[[[f64; 3]; 3]], eps: f64) -> bool {
    let side = |a: [f64; 3], b: [f64; 3]| {
        let e = sub(b, a);
        dot(cross(e, sub(p, a)), n) / dot(e, e).sqrt()
    };
    let in_one = tris
        .iter()
        .any(|t| (0..3).all(|k| side(t[k], t[(k + 1) % 3]) >= -eps));
    if !in_one {
        return false;
    }
    // The outline: edges no other triangle of the facet has (reversed).
    let key = |a: [f64; 3]| a.map(f64::to_bits);
    let mut edges: Vec<([f64; 3], [f64; 3])> = Vec::new();
    for t in tris {
        for k in 0..3 {
            edges.push((t[k], t[(k + 1) % 3]));
        }
    }
    let set: HashSet<([u64; 3], [u64; 3])> =
        edges.iter().map(|(a, b)| (key(*a), key(*b))).collect();
    edges
        .iter()
        .filter(|(a, b)| !set.contains(&(key(*b), key(*a))))
        .all(|&(a, b)| seg_distance(p, n, a, b) > eps)
}

/// Distance from `p` to segment `a`-`b`, both seen along `n` (in the facet's plane).
fn seg_distance(p: [f64; 3], n: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let flat = |q: [f64; 3]| {
        let d = dot(sub(q, a), n);
        sub(q, n.map(|x| x * d))
    };
    let (q, b) = (flat(p), flat(b));
    let e = sub(b, a);
    let t = (dot(sub(q, a), e) / dot(e, e).max(1e-300)).clamp(0.0, 1.0);
    let c = sub(q, [a[0] + t * e[0], a[1] + t * e[1], a[2] + t * e[2]]);
    dot(c, c).sqrt()
}

/// `n` directions evenly over the sphere (a Fibonacci lattice), deterministic.
pub fn spread(n: usize) -> Vec<[f64; 3]> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let a = golden * i as f64;
            [r * a.cos(), r * a.sin(), z]
        })
        .collect()
}

/// The first `n` distinct candidates: the six principal-axis directions, the stable resting faces
/// (largest first), then an even spread.
pub fn candidates(mesh: &Mesh, n: usize) -> Vec<Candidate> {
    let (_, _, cov) = second_moments(mesh);
    let mut all: Vec<Candidate> = Vec::new();
    for axis in eigenvectors(cov) {
        for sign in [1.0, -1.0] {
            all.push(Candidate {
                up: unit(axis.map(|x| x * sign)),
                source: Source::PrincipalAxis,
                face_area_mm2: 0.0,
            });
        }
    }
    all.extend(resting_faces(mesh));
    all.extend(spread(n.max(1) * 2).into_iter().map(|up| Candidate {
        up,
        source: Source::Spread,
        face_area_mm2: 0.0,
    }));
    let cos_tol = DISTINCT_DEG.to_radians().cos();
    let mut out: Vec<Candidate> = Vec::new();
    for c in all {
        if out.len() >= n {
            break;
        }
        if out.iter().all(|o| dot(o.up, c.up) < cos_tol) {
            out.push(c);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::shapes;

    fn box_mesh(a: f64, b: f64, c: f64) -> Mesh {
        shapes::cuboid([0.0; 3], [a, b, c]).into_mesh().unwrap()
    }

    #[test]
    fn second_moments_of_a_box_are_the_closed_form() {
        let m = box_mesh(4.0, 2.0, 1.0);
        let (v, c, cov) = second_moments(&m);
        assert!((v - 8.0).abs() < 1e-9);
        let (lo, hi) = m.bounds();
        for k in 0..3 {
            assert!((c[k] - (lo[k] + hi[k]) / 2.0).abs() < 1e-9);
        }
        // ∫ x^2 dV over a box of sides a, b, c is a^3 b c / 12.
        assert!((cov[0][0] - 64.0 * 2.0 / 12.0).abs() < 1e-9, "{cov:?}");
        assert!((cov[1][1] - 4.0 * 8.0 / 12.0).abs() < 1e-9);
        assert!(cov[0][1].abs() < 1e-9);
        let e = eigenvectors(cov);
        assert!(
            e[0][0].abs() > 1.0 - 1e-9 && e[2][2].abs() > 1.0 - 1e-9,
            "{e:?}"
        );
    }

    #[test]
    fn hull_of_a_box_has_twelve_triangles_and_six_resting_faces() {
        let m = box_mesh(4.0, 2.0, 1.0);
        assert_eq!(convex_hull(m.vertices()).unwrap().len(), 12);
        let faces = resting_faces(&m);
        assert_eq!(faces.len(), 6);
        // Largest faces first: the 4 x 2 ones, up = ±z.
        assert!(faces[0].up[2].abs() > 1.0 - 1e-9, "{faces:?}");
        assert!((faces[0].face_area_mm2 - 8.0).abs() < 1e-9);
    }

    #[test]
    fn a_cube_with_points_inside_keeps_its_hull() {
        let mut pts: Vec<[f64; 3]> = Vec::new();
        for i in 0..8 {
            pts.push([(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64]);
        }
        // Inner points and points on the faces change nothing.
        for k in 0..50 {
            let t = k as f64 / 50.0;
            pts.push([0.2 + 0.6 * t, 0.5, 0.3 + 0.4 * t]);
            pts.push([t, 0.0, 0.5]);
        }
        let hull = convex_hull(&pts).unwrap();
        for t in &hull {
            assert!(t.iter().all(|&i| i < 8), "{t:?}");
        }
        assert!(
            convex_hull(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]]).is_none()
        );
    }

    /// Every edge of `hull` is used once each way, and no point lies `tolerance_mm` outside it.
    fn assert_closed_hull(points: &[[f64; 3]], hull: &[[usize; 3]], tolerance_mm: f64) {
        let mut edges = std::collections::HashMap::new();
        for t in hull {
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        for (&(a, b), &n) in &edges {
            assert_eq!(n, 1, "edge {a}-{b} used {n} times");
            assert_eq!(edges.get(&(b, a)), Some(&1), "edge {a}-{b} has no twin");
        }
        let used: HashSet<usize> = hull.iter().flatten().copied().collect();
        // Euler: V - E + F = 2 for a closed convex polytope.
        assert_eq!(
            used.len() as i64 - (edges.len() / 2) as i64 + hull.len() as i64,
            2
        );
        // Points that are not extreme along any of the directions may poke out of the hull of
        // those that are, by a rounding of a flat face here.
        for t in hull {
            let [a, b, c] = t.map(|i| points[i]);
            let n = cross(sub(b, a), sub(c, a));
            for p in points {
                let out_mm = volume6(a, b, c, *p) / dot(n, n).sqrt();
                assert!(out_mm < tolerance_mm, "{out_mm} mm outside");
            }
        }
    }

    #[test]
    fn nearly_flat_bases_in_f32_keep_a_closed_hull() {
        // A flat face that is not axis-aligned, its points rounded to f32 as a binary STL stores
        // them, plus an apex: the plane test of a tolerance-based hull tears here.
        let mut seed = 12345u64;
        println!("seed {seed}");
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut pts: Vec<[f64; 3]> = (0..3000)
            .map(|_| {
                let (x, y) = (rnd() * 100.0, rnd() * 100.0);
                [x, y, 0.3 * x + 0.2 * y].map(|v| v as f32 as f64)
            })
            .collect();
        pts.push([50.0, 50.0, 80.0]);
        let hull = convex_hull(&pts).unwrap();
        // The base outline is approximated by its points extreme along the sampled directions:
        // within 0.2 % of its size.
        assert_closed_hull(&pts, &hull, 0.2);
        // The tilted base is found as one resting face.
        let idx: Vec<[u32; 3]> = hull.iter().map(|t| t.map(|i| i as u32)).collect();
        let m = Mesh::from_indexed(pts.clone(), idx, std::path::Path::new("hull"))
            .unwrap()
            .0;
        let faces = resting_faces(&m);
        let n = unit([-0.3, -0.2, 1.0]);
        assert!(faces.iter().any(|f| dot(f.up, n) > 0.999), "{faces:?}");
    }

    #[test]
    fn a_big_point_cloud_is_hulled_from_its_extreme_points() {
        let s = spread(200_000);
        let pts: Vec<[f64; 3]> = s.iter().map(|d| d.map(|x| x * 50.0)).collect();
        let t = std::time::Instant::now();
        let hull = convex_hull(&pts).unwrap();
        println!(
            "200k points on a sphere: {} hull triangles in {:?}",
            hull.len(),
            t.elapsed()
        );
        let used: HashSet<usize> = hull.iter().flatten().copied().collect();
        assert!(used.len() <= HULL_DIRECTIONS + 6);
    }

    #[test]
    fn candidates_are_distinct_and_in_the_stated_order() {
        let m = box_mesh(4.0, 2.0, 1.0);
        let c = candidates(&m, 12);
        assert_eq!(c.len(), 12);
        assert!(c[..6].iter().all(|c| c.source == Source::PrincipalAxis));
        // A box's resting faces are its principal axes: all dropped as repeats.
        assert!(c[6..].iter().all(|c| c.source == Source::Spread));
        let cos_tol = DISTINCT_DEG.to_radians().cos();
        for i in 0..c.len() {
            for j in 0..i {
                assert!(dot(c[i].up, c[j].up) < cos_tol);
            }
        }
        let s = spread(100);
        assert!(s.iter().all(|v| (dot(*v, *v) - 1.0).abs() < 1e-12));
    }
}
