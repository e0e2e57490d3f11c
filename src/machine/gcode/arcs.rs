//! Fitting `G2`/`G3` arcs to runs of a path's vertices that lie on a circle within a tolerance,
//! inside GRBL 1.1's arc limits (points on the writer's 0.001 mm grid, mm).
//!
//! A run of at least [`MIN_ARC_SEGMENTS`] segments from vertex `i` to `j` becomes one arc when,
//! with the centre rounded to the grid as the file will state it: every vertex and the midpoint of
//! every chord lies within the half tolerance of the circle, every piece of arc lies within it of
//! its chord (checked at a quarter, half and three quarters of the piece), the vertices turn one way
//! by less than a quarter turn each, and GRBL would read the same sweep from the rounded numbers.
//! Runs whose chord already holds every vertex are straight and stay `G1`. (GRBL then cuts each
//! arc into chords within its own `$12`, 0.002 mm by default, on top of this tolerance.)

use crate::machine::motion::arc_sweep_rad;

/// Smallest arc radius (mm) emitted: below it GRBL's segments and float32 centres get unreliable.
pub const MIN_ARC_RADIUS_MM: f64 = 0.05;
/// Largest arc radius (mm) emitted: flatter runs are as good as straight and GRBL's float32
/// arithmetic loses the centre.
pub const MAX_ARC_RADIUS_MM: f64 = 1000.0;
/// Fewest segments of the path one arc replaces.
pub const MIN_ARC_SEGMENTS: usize = 3;
/// Largest difference (mm) of start and end radius after rounding; GRBL answers error:33 above
/// 0.005 mm (and 0.1 % of the radius), this keeps a margin for its float32 arithmetic.
pub const MAX_RADIUS_MISMATCH_MM: f64 = 0.004;
/// Shortest chord (mm) of an arc, so GRBL's float32 sweep never mistakes it for a full circle.
const MIN_CHORD_MM: f64 = 0.01;
/// The grid coordinates are printed on (mm).
pub const GRID_MM: f64 = 0.001;

/// One arc over vertices `from..=to` of a path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arc {
    /// Index of the start vertex.
    pub from: usize,
    /// Index of the end vertex.
    pub to: usize,
    /// Centre (mm), on the grid.
    pub centre: [f64; 2],
    /// Clockwise seen from +Z with x right and y up (`G2`), else `G3`.
    pub clockwise: bool,
}

/// `v` (mm) rounded to the 0.001 mm grid.
pub fn snap_mm(v: f64) -> f64 {
    (v / GRID_MM).round() * GRID_MM
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn norm(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}

/// Distance (mm) from `p` to the segment `a b`.
pub fn point_segment_mm(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = sub(b, a);
    let l2 = d[0] * d[0] + d[1] * d[1];
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    norm(sub(p, [a[0] + t * d[0], a[1] + t * d[1]]))
}

/// Disjoint arcs over runs of `pts` (grid points, no two consecutive equal) within `half_tol_mm`,
/// longest first from the start.
pub fn fit_arcs(pts: &[[f64; 2]], half_tol_mm: f64) -> Vec<Arc> {
    let mut out = Vec::new();
    if half_tol_mm <= 0.0 || pts.len() < 2 {
        return out;
    }
    let last = pts.len() - 1;
    let mut i = 0;
    while i + MIN_ARC_SEGMENTS <= last {
        match longest_from(pts, i, half_tol_mm) {
            Some(a) => {
                i = a.to;
                out.push(a);
            }
            None => i += 1,
        }
    }
    out
}

/// The longest arc starting at vertex `i`: grow by doubling steps, then narrow down after a
/// failure (a fit that holds over a run nearly always holds over its sub-runs).
fn longest_from(pts: &[[f64; 2]], i: usize, h: f64) -> Option<Arc> {
    let last = pts.len() - 1;
    let mut ok = i + MIN_ARC_SEGMENTS;
    let mut best = fit(pts, i, ok, h)?;
    let (mut step, mut fail) = (1, last + 1);
    while ok + 1 < fail {
        let j = (ok + step).min(fail - 1);
        match fit(pts, i, j, h) {
            Some(a) => {
                ok = j;
                best = a;
                step *= 2;
            }
            None => {
                fail = j;
                step = 1;
            }
        }
    }
    Some(best)
}

/// The arc over vertices `i..=j` if they lie on one within `h` (mm).
fn fit(pts: &[[f64; 2]], i: usize, j: usize, h: f64) -> Option<Arc> {
    let (a, b) = (pts[i], pts[j]);
    let chord = sub(b, a);
    let len = norm(chord);
    if len < MIN_CHORD_MM || (i + 1..j).all(|k| point_segment_mm(pts[k], a, b) <= h) {
        return None;
    }
    let centre = grid_centre(least_squares_centre(pts, i, j)?, a, b, h)?;
    let r = norm(sub(a, centre));
    if !(MIN_ARC_RADIUS_MM..=MAX_ARC_RADIUS_MM).contains(&r) {
        return None;
    }
    let mut sweep = 0.0;
    for k in i..j {
        let step = piece(pts[k], pts[k + 1], centre, r, h, k + 1 == j)?;
        // Every step turns the same way as the first.
        if k > i && (step > 0.0) != (sweep > 0.0) {
            return None;
        }
        sweep += step;
    }
    let clockwise = sweep < 0.0;
    let grbl = arc_sweep_rad(sub(a, centre), sub(b, centre), clockwise);
    if sweep.abs() > std::f64::consts::TAU - 0.05 || (grbl - sweep).abs() > 1e-6 {
        return None;
    }
    Some(Arc {
        from: i,
        to: j,
        centre,
        clockwise,
    })
}

/// The centre on the perpendicular bisector of `pts[i] pts[j]` that best fits the vertices in
/// between (linear least squares on the squared radii).
fn least_squares_centre(pts: &[[f64; 2]], i: usize, j: usize) -> Option<[f64; 2]> {
    let (a, b) = (pts[i], pts[j]);
    let chord = sub(b, a);
    let len = norm(chord);
    let m = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
    let n = [-chord[1] / len, chord[0] / len];
    let half2 = len * len / 4.0;
    let (mut num, mut den) = (0.0, 0.0);
    for p in &pts[i + 1..j] {
        // |p - (m + s n)|^2 = |a - (m + s n)|^2 is linear in s.
        let d = sub(*p, m);
        let w = 2.0 * (n[0] * d[0] + n[1] * d[1]);
        num += (d[0] * d[0] + d[1] * d[1] - half2) * w;
        den += w * w;
    }
    if den <= 1e-24 {
        return None;
    }
    let s = num / den;
    Some([m[0] + s * n[0], m[1] + s * n[1]])
}

/// The grid point near `c` whose start and end radii to `a` and `b` differ least, if that
/// difference passes GRBL's check with margin and stays well inside `h`.
fn grid_centre(c: [f64; 2], a: [f64; 2], b: [f64; 2], h: f64) -> Option<[f64; 2]> {
    let base = [snap_mm(c[0]), snap_mm(c[1])];
    let mut best: Option<([f64; 2], f64)> = None;
    for dx in -1..=1 {
        for dy in -1..=1 {
            let q = [
                snap_mm(base[0] + f64::from(dx) * GRID_MM),
                snap_mm(base[1] + f64::from(dy) * GRID_MM),
            ];
            let miss = (norm(sub(a, q)) - norm(sub(b, q))).abs();
            if best.is_none_or(|(_, m)| miss < m - 1e-12) {
                best = Some((q, miss));
            }
        }
    }
    let (q, miss) = best?;
    (miss <= MAX_RADIUS_MISMATCH_MM.min(h / 2.0)).then_some(q)
}

/// The signed turn (rad) from `p` to `q` around `c` if the piece of the circle of radius `r`
/// between them and the chord `p q` lie within `h` of each other (`q`'s own radius checked unless
/// it is the arc's end, whose mismatch [`grid_centre`] bounds).
fn piece(p: [f64; 2], q: [f64; 2], c: [f64; 2], r: f64, h: f64, end: bool) -> Option<f64> {
    let (u, v) = (sub(p, c), sub(q, c));
    let step = (u[0] * v[1] - u[1] * v[0]).atan2(u[0] * v[0] + u[1] * v[1]);
    if step.abs() < 1e-12 || step.abs() > std::f64::consts::FRAC_PI_2 {
        return None;
    }
    if !end && (norm(v) - r).abs() > h {
        return None;
    }
    let mid = [(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0];
    if (norm(sub(mid, c)) - r).abs() > h {
        return None;
    }
    let base = u[1].atan2(u[0]);
    for f in [0.25, 0.5, 0.75] {
        let (sin, cos) = (base + step * f).sin_cos();
        if point_segment_mm([c[0] + r * cos, c[1] + r * sin], p, q) > h {
            return None;
        }
    }
    Some(step)
}
