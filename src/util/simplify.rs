//! Polyline simplification to a tolerance (mm): Douglas–Peucker, then the removal of segments too
//! short for a laser controller's planner.
//!
//! Contract of [`simplify`] for a tolerance `t > 0` (mm), open or closed polylines:
//! - every input point is within `t / 2` of the output and every output point within `t / 2` of
//!   the input, except where the short-segment pass removed a vertex: there both bounds are `t`;
//! - no duplicate consecutive point (so no zero-length segment); a closed ring does not repeat its
//!   first point at the end;
//! - no segment shorter than `t + GCODE_ROUNDING_MM`, unless removing either of its ends would move
//!   some original point more than `t` from the result (such segments are counted in
//!   [`Simplified::short_kept`]); open polylines keep both ends;
//! - closed rings keep at least 3 points and their orientation; one that would collapse (fewer than
//!   3 points, or its signed area would vanish or flip) is returned as it was, minus duplicates.
//!
//! `t = 0` returns the input unchanged. Deterministic (no hashing, fixed tie-breaks), iterative
//! (explicit stacks and queues, no recursion), O(n log n) on smooth contours.

use std::collections::VecDeque;

use crate::util::geom2d::{point_segment_distance, ring_signed_area};

/// Rounding of the G-code's 3-decimal coordinates: both ends of a move rounded by up to 0.0005 mm
/// per axis change its length by less than this (mm).
pub const GCODE_ROUNDING_MM: f64 = 0.0015;

/// The two limits of a simplification (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// Largest distance (mm) between input and output, either way; Douglas–Peucker uses half.
    pub deviation_mm: f64,
    /// Segments shorter than this (mm) lose an endpoint where the deviation allows it.
    pub min_segment_mm: f64,
}

impl Tolerance {
    /// The contract's limits for tolerance `t_mm`: deviation `t`, segments at least
    /// `t + GCODE_ROUNDING_MM`, so that no written move is shorter than `t`.
    pub fn new(t_mm: f64) -> Tolerance {
        Tolerance {
            deviation_mm: t_mm,
            min_segment_mm: t_mm + GCODE_ROUNDING_MM,
        }
    }
}

/// A simplified polyline.
#[derive(Debug, Clone, PartialEq)]
pub struct Simplified {
    /// The vertices (mm); closed rings do not repeat the first one.
    pub points: Vec<[f64; 2]>,
    /// Segments still shorter than the minimum (neither end could go within the deviation).
    pub short_kept: usize,
}

/// `points` (a ring when `closed`) simplified to tolerance `t_mm` (see the module contract).
pub fn simplify(points: &[[f64; 2]], closed: bool, t_mm: f64) -> Simplified {
    simplify_with(points, closed, Tolerance::new(t_mm))
}

/// `points` simplified with separate deviation and segment limits; identity when the deviation
/// is not positive.
pub fn simplify_with(points: &[[f64; 2]], closed: bool, tol: Tolerance) -> Simplified {
    if tol.deviation_mm.is_nan() || tol.deviation_mm <= 0.0 {
        return Simplified {
            points: points.to_vec(),
            short_kept: 0,
        };
    }
    let pts = dedup(points, closed);
    let min_points = if closed { 3 } else { 2 };
    if pts.len() <= min_points {
        return finish(pts, closed, tol);
    }
    let kept = douglas_peucker(&pts, closed, 0.5 * tol.deviation_mm);
    let shortened = drop_short(&pts, &kept, closed, tol);
    if !closed {
        return finish(pick(&pts, &shortened), closed, tol);
    }
    // Closed: keep the first candidate that neither collapses nor flips the ring.
    let area = ring_signed_area(&pts);
    for cand in [&shortened, &kept] {
        let ring = pick(&pts, cand);
        let a = ring_signed_area(&ring);
        if ring.len() >= 3 && a != 0.0 && a.signum() == area.signum() {
            return finish(ring, closed, tol);
        }
    }
    finish(pts, closed, tol)
}

/// The points at indices `idx`.
fn pick(pts: &[[f64; 2]], idx: &[usize]) -> Vec<[f64; 2]> {
    idx.iter().map(|&i| pts[i]).collect()
}

/// The result with its count of segments still below the minimum length.
fn finish(points: Vec<[f64; 2]>, closed: bool, tol: Tolerance) -> Simplified {
    let n = points.len();
    let segs = if closed && n >= 2 {
        n
    } else {
        n.saturating_sub(1)
    };
    let short_kept = (0..segs)
        .filter(|&i| dist(points[i], points[(i + 1) % n]) < tol.min_segment_mm)
        .count();
    Simplified { points, short_kept }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

/// `points` without consecutive repeats (nor, when `closed`, a last point equal to the first).
fn dedup(points: &[[f64; 2]], closed: bool) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = Vec::with_capacity(points.len());
    for &p in points {
        if out.last() != Some(&p) {
            out.push(p);
        }
    }
    while closed && out.len() > 1 && out.last() == out.first() {
        out.pop();
    }
    out
}

/// Indices (ascending) of the vertices Douglas–Peucker keeps at deviation `eps` (mm). A ring is
/// split at two vertices every simplification keeps in spirit: its lowest-leftmost point (a convex
/// hull corner) and the point farthest from it.
fn douglas_peucker(pts: &[[f64; 2]], closed: bool, eps: f64) -> Vec<usize> {
    let n = pts.len();
    let mut keep = vec![false; n];
    // Spans (i, j) of positions along the walk; position k is vertex (start + k) % n.
    let mut stack: Vec<(usize, usize)> = Vec::new();
    let start = if closed {
        let a = (0..n)
            .min_by(|&i, &j| {
                pts[i]
                    .partial_cmp(&pts[j])
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
            .unwrap_or(0);
        let far = (0..n)
            .map(|k| (k, dist(pts[a], pts[(a + k) % n])))
            .fold((0, -1.0), |b, c| if c.1 > b.1 { c } else { b })
            .0;
        keep[(a + far) % n] = true;
        stack.push((far, n));
        stack.push((0, far));
        a
    } else {
        keep[n - 1] = true;
        stack.push((0, n - 1));
        0
    };
    keep[start] = true;
    let at = |k: usize| pts[(start + k) % n];
    while let Some((i, j)) = stack.pop() {
        let (a, b) = (at(i), at(j));
        let mut worst = (0, eps);
        for k in i + 1..j {
            let d = point_segment_distance(at(k), a, b);
            if d > worst.1 {
                worst = (k, d);
            }
        }
        if worst.0 > 0 {
            keep[(start + worst.0) % n] = true;
            stack.push((worst.0, j));
            stack.push((i, worst.0));
        }
    }
    (0..n).filter(|&i| keep[i]).collect()
}

/// The vertices of a linked list over the kept vertices, with removal checks against the
/// original points.
struct Chain<'a> {
    pts: &'a [[f64; 2]],
    /// Original index of each kept vertex.
    orig: Vec<usize>,
    prev: Vec<usize>,
    next: Vec<usize>,
    alive: Vec<bool>,
    count: usize,
    closed: bool,
}

impl Chain<'_> {
    /// Largest distance (mm) of the original points strictly between kept vertices `u` and `w`
    /// from the segment joining them.
    fn span_deviation(&self, u: usize, w: usize) -> f64 {
        let n = self.pts.len();
        let (a, b) = (self.pts[self.orig[u]], self.pts[self.orig[w]]);
        let len = (self.orig[w] + n - self.orig[u]) % n;
        (1..len)
            .map(|k| point_segment_distance(self.pts[(self.orig[u] + k) % n], a, b))
            .fold(0.0, f64::max)
    }

    /// The deviation if kept vertex `v` were removed; `None` where it may not go.
    fn removal_cost(&self, v: usize) -> Option<f64> {
        let ends = !self.closed && (self.prev[v] == usize::MAX || self.next[v] == usize::MAX);
        let floor = if self.closed { 3 } else { 2 };
        if ends || self.count <= floor {
            return None;
        }
        Some(self.span_deviation(self.prev[v], self.next[v]))
    }

    fn remove(&mut self, v: usize) {
        let (p, q) = (self.prev[v], self.next[v]);
        self.next[p] = q;
        self.prev[q] = p;
        self.alive[v] = false;
        self.count -= 1;
    }

    fn seg_len(&self, i: usize) -> f64 {
        dist(self.pts[self.orig[i]], self.pts[self.orig[self.next[i]]])
    }
}

/// The kept vertices `kept` (indices into `pts`) after removing an end of every segment shorter
/// than `tol.min_segment_mm` where all original points of the merged span stay within
/// `tol.deviation_mm` of the new segment; of the two ends, the one that deviates less goes.
fn drop_short(pts: &[[f64; 2]], kept: &[usize], closed: bool, tol: Tolerance) -> Vec<usize> {
    let m = kept.len();
    let none = usize::MAX;
    let mut c = Chain {
        pts,
        orig: kept.to_vec(),
        prev: (0..m)
            .map(|i| {
                if i > 0 {
                    i - 1
                } else if closed {
                    m - 1
                } else {
                    none
                }
            })
            .collect(),
        next: (0..m)
            .map(|i| {
                if i + 1 < m {
                    i + 1
                } else if closed {
                    0
                } else {
                    none
                }
            })
            .collect(),
        alive: vec![true; m],
        count: m,
        closed,
    };
    // Segment starts to look at, in order; re-queued when a neighbour changes.
    let mut queue: VecDeque<usize> = (0..m).collect();
    while let Some(i) = queue.pop_front() {
        if !c.alive[i] || c.next[i] == none || c.seg_len(i) >= tol.min_segment_mm {
            continue;
        }
        let j = c.next[i];
        let cost = |v: usize| c.removal_cost(v).filter(|&d| d <= tol.deviation_mm);
        let v = match (cost(i), cost(j)) {
            (Some(a), Some(b)) => Some(if b < a { j } else { i }),
            (Some(_), None) => Some(i),
            (None, Some(_)) => Some(j),
            (None, None) => None,
        };
        let Some(v) = v else { continue };
        let (p, q) = (c.prev[v], c.next[v]);
        c.remove(v);
        // The new segment, and the neighbours whose removal spans changed.
        for s in [c.prev[p], p, q] {
            if s != none {
                queue.push_back(s);
            }
        }
    }
    let mut out: Vec<usize> = (0..m).filter(|&i| c.alive[i]).map(|i| c.orig[i]).collect();
    out.sort_unstable();
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// Distance (mm) from `p` to the polyline `q` (closing segment included when `closed`),
    /// computed here independently of the module.
    fn to_line(p: [f64; 2], q: &[[f64; 2]], closed: bool) -> f64 {
        let seg = |a: [f64; 2], b: [f64; 2]| {
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let l2 = dx * dx + dy * dy;
            let s = if l2 == 0.0 {
                0.0
            } else {
                (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
            };
            ((a[0] + s * dx - p[0]).powi(2) + (a[1] + s * dy - p[1]).powi(2)).sqrt()
        };
        let n = q.len();
        let segs = if closed { n } else { n - 1 };
        if n == 1 {
            return seg(q[0], q[0]);
        }
        (0..segs)
            .map(|i| seg(q[i], q[(i + 1) % n]))
            .fold(f64::INFINITY, f64::min)
    }

    /// Hausdorff distance (mm) between two polylines, both ways, on vertices and 8 samples per
    /// segment.
    pub(crate) fn hausdorff(a: &[[f64; 2]], b: &[[f64; 2]], closed: bool) -> f64 {
        let one_way = |x: &[[f64; 2]], y: &[[f64; 2]]| {
            let n = x.len();
            let segs = if closed { n } else { n - 1 };
            let mut worst: f64 = 0.0;
            for i in 0..segs {
                let (p, q) = (x[i], x[(i + 1) % n]);
                for k in 0..8 {
                    let s = k as f64 / 8.0;
                    let r = [p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1])];
                    worst = worst.max(to_line(r, y, closed));
                }
            }
            worst.max(to_line(x[n - 1], y, closed))
        };
        one_way(a, b).max(one_way(b, a))
    }

    /// Checks the contract's structural rules on `s` (from `input`, tolerance `t`).
    fn check_rules(input: &[[f64; 2]], s: &Simplified, closed: bool, t: f64) {
        let p = &s.points;
        let n = p.len();
        assert!(n >= if closed { 3 } else { 2 }, "{n} points");
        for i in 0..(if closed { n } else { n - 1 }) {
            assert_ne!(p[i], p[(i + 1) % n], "duplicate point at {i}");
        }
        let short = (0..(if closed { n } else { n - 1 }))
            .filter(|&i| dist(p[i], p[(i + 1) % n]) < t + GCODE_ROUNDING_MM)
            .count();
        assert_eq!(short, s.short_kept);
        if closed {
            let (a, b) = (ring_signed_area(input), ring_signed_area(p));
            assert_eq!(a.signum(), b.signum(), "orientation kept");
        }
        let h = hausdorff(input, p, closed);
        assert!(h <= t + 1e-12, "Hausdorff {h} > {t}");
    }

    fn circle(n: usize, r: f64) -> Vec<[f64; 2]> {
        (0..n)
            .map(|k| {
                let a = k as f64 / n as f64 * std::f64::consts::TAU;
                [r * a.cos(), r * a.sin()]
            })
            .collect()
    }

    #[test]
    fn zero_tolerance_is_the_identity() {
        let p = vec![[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [1.0, 1e-9], [0.0, 0.0]];
        for closed in [false, true] {
            assert_eq!(simplify(&p, closed, 0.0).points, p);
        }
    }

    #[test]
    fn duplicates_and_collinear_runs_go() {
        let open = vec![
            [0.0, 0.0],
            [0.0, 0.0],
            [1.0, 0.0],
            [2.0, 0.0],
            [2.0, 0.0],
            [3.0, 0.0],
            [3.0, 2.0],
        ];
        let s = simplify(&open, false, 0.01);
        assert_eq!(s.points, vec![[0.0, 0.0], [3.0, 0.0], [3.0, 2.0]]);
        check_rules(&open, &s, false, 0.01);
        // A square with a repeated closing point and mid-edge points.
        let ring = vec![
            [0.0, 0.0],
            [5.0, 0.0],
            [10.0, 0.0],
            [10.0, 10.0],
            [0.0, 10.0],
            [0.0, 5.0],
            [0.0, 0.0],
        ];
        let s = simplify(&ring, true, 0.01);
        assert_eq!(
            s.points,
            vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]
        );
        check_rules(&ring, &s, true, 0.01);
    }

    #[test]
    fn a_finely_sampled_circle_keeps_few_points_within_the_tolerance() {
        let ring = circle(100_000, 50.0);
        let t0 = std::time::Instant::now();
        let s = simplify(&ring, true, 0.01);
        let took = t0.elapsed();
        // Chords of sagitta t/2 on r = 50: about 2 pi / sqrt(8 * 0.005 / 50) = 222 of them.
        assert!(s.points.len() < 400, "{} points", s.points.len());
        assert!(took.as_secs_f64() < 2.0, "{took:?} on 100k points");
        let r = |p: [f64; 2]| p[0].hypot(p[1]);
        assert!(s.points.iter().all(|&p| (r(p) - 50.0).abs() < 1e-9));
        // Every chord midpoint is within t/2 of the circle.
        let n = s.points.len();
        for i in 0..n {
            let (a, b) = (s.points[i], s.points[(i + 1) % n]);
            let m = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
            assert!(50.0 - r(m) <= 0.005 + 1e-9);
        }
        assert_eq!(s.short_kept, 0);
        // A small, coarse circle: the offset join of a kerf.
        let small = circle(128, 0.075);
        let s = simplify(&small, true, 0.01);
        assert!(s.points.len() < 20);
        check_rules(&small, &s, true, 0.01);
    }

    #[test]
    fn zigzag_noise_below_the_tolerance_goes_and_a_spike_above_it_stays() {
        let mut line: Vec<[f64; 2]> = (0..=1000)
            .map(|k| [k as f64 * 0.01, if k % 2 == 0 { 0.002 } else { -0.002 }])
            .collect();
        let s = simplify(&line, false, 0.01);
        assert_eq!(s.points.len(), 2, "{:?}", s.points);
        check_rules(&line, &s, false, 0.01);
        line[500][1] = 0.5;
        let s = simplify(&line, false, 0.01);
        assert!(s.points.contains(&[5.0, 0.5]), "{:?}", s.points);
        check_rules(&line, &s, false, 0.01);
    }

    #[test]
    fn short_segments_lose_an_end_only_within_the_tolerance() {
        let t = 0.01;
        // A corner cut by a 0.005 mm chamfer: one end of the chamfer goes (deviation 0.0035).
        let ring = vec![
            [0.0, 0.0],
            [10.0, 0.0],
            [10.0, 9.995],
            [9.995, 10.0],
            [0.0, 10.0],
        ];
        let s = simplify(&ring, true, t);
        assert_eq!(s.points.len(), 4, "{:?}", s.points);
        assert_eq!(s.short_kept, 0);
        check_rules(&ring, &s, true, t);
        // A 0.011 mm step that is 1 mm tall on both sides: neither end can go.
        let open = vec![[0.0, 0.0], [0.0, 1.0], [0.011, 1.0], [0.011, 0.0]];
        let s = simplify(&open, false, t);
        assert_eq!(s.points, open);
        assert_eq!(s.short_kept, 1);
        // A whole ring shorter than the minimum segment stays as it is.
        let tiny = vec![[0.0, 0.0], [0.002, 0.0], [0.0, 0.002]];
        let s = simplify(&tiny, true, t);
        assert_eq!(s.points, tiny);
        assert_eq!(s.short_kept, 3);
        // Open ends stay even when the last segment is short.
        let open = vec![[0.0, 0.0], [5.0, 0.0], [5.0, 0.004]];
        let s = simplify(&open, false, t);
        assert_eq!(s.points, vec![[0.0, 0.0], [5.0, 0.004]]);
    }

    #[test]
    fn random_wiggly_rings_and_lines_stay_within_the_bound() {
        let seed: u64 = std::env::var("SIMPLIFY_SEED")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(0x5eed_2026);
        println!("simplify random test seed {seed} (set SIMPLIFY_SEED to replay)");
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        for case in 0..60 {
            let t = [0.002, 0.01, 0.03, 0.1][case % 4];
            let n = rng.random_range(3..400);
            let r0 = rng.random_range(0.05..20.0);
            let noise = rng.random_range(0.0..4.0) * t;
            let ring: Vec<[f64; 2]> = (0..n)
                .map(|k| {
                    let a = k as f64 / n as f64 * std::f64::consts::TAU;
                    let r = r0 + rng.random_range(-noise..=noise);
                    // Snap to 1e-4 mm, so duplicates and collinear runs happen.
                    let q = |v: f64| (v * 1e4).round() / 1e4;
                    [q(r * a.cos()), q(r * a.sin())]
                })
                .collect();
            let closed = case % 3 != 0;
            let s = simplify(&ring, closed, t);
            if ring_signed_area(&s.points) == 0.0 && closed {
                continue;
            }
            let mut input = ring.clone();
            input.dedup();
            if closed && input.len() < 3 {
                continue;
            }
            check_rules(&input, &s, closed, t);
        }
    }
}
