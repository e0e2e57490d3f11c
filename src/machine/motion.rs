//! The motion-time model of GRBL's planner, shared by the G-code writer's time estimate and the
//! simulated GRBL: junction speeds by the junction-deviation rule, forward and backward passes over
//! planned blocks, and each block's time under trapezoidal acceleration (mm, s). Arcs (`G2`/`G3`)
//! enter the model as GRBL executes them: cut into chords within `$12` ([`ARC_TOLERANCE_MM`]),
//! each chord a planner block.

/// GRBL's default junction deviation `$11` (mm), used by the time model.
pub const JUNCTION_DEVIATION_MM: f64 = 0.01;

/// Speed (mm/s) at which the planner may pass from direction `prev` to direction `next` (unit
/// vectors), GRBL's junction-deviation rule; infinite for a straight continuation.
pub fn junction_speed_mm_s(prev: [f64; 2], next: [f64; 2], accel_mm_s2: f64) -> f64 {
    // GRBL's convention: cos of the angle between the reversed previous direction and the next one.
    let cos = -(prev[0] * next[0] + prev[1] * next[1]);
    if cos > 0.999_999 {
        return 0.0;
    }
    if cos < -0.999_999 {
        return f64::INFINITY;
    }
    let sin_half = (0.5 * (1.0 - cos)).sqrt();
    (accel_mm_s2 * JUNCTION_DEVIATION_MM * sin_half / (1.0 - sin_half)).sqrt()
}

/// One block for the planner: length (mm), nominal speed (mm/s) and the junction limit (mm/s) at its entry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanBlock {
    /// Block length (mm).
    pub length_mm: f64,
    /// Programmed speed (mm/s).
    pub nominal_mm_s: f64,
    /// Maximum entry speed from the junction with the previous block (mm/s).
    pub max_entry_mm_s: f64,
}

/// Entry and exit speeds (mm/s) of every block, starting at `v_start_mm_s` and ending at rest, by
/// GRBL's backward and forward passes.
pub fn plan_speeds(blocks: &[PlanBlock], v_start_mm_s: f64, accel_mm_s2: f64) -> Vec<(f64, f64)> {
    let n = blocks.len();
    let mut entry: Vec<f64> = blocks
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let prev_nominal = if i == 0 {
                f64::INFINITY
            } else {
                blocks[i - 1].nominal_mm_s
            };
            b.max_entry_mm_s.min(b.nominal_mm_s).min(prev_nominal)
        })
        .collect();
    if n > 0 {
        entry[0] = v_start_mm_s.min(blocks[0].nominal_mm_s);
    }
    // Backward: each block must be able to decelerate to the next block's entry (rest at the end).
    let mut next_entry = 0.0_f64;
    for i in (0..n).rev() {
        let reach = (next_entry * next_entry + 2.0 * accel_mm_s2 * blocks[i].length_mm).sqrt();
        if i > 0 {
            entry[i] = entry[i].min(reach);
        }
        next_entry = entry[i];
    }
    // Forward: each block can only accelerate so much from its entry.
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let reach = (entry[i] * entry[i] + 2.0 * accel_mm_s2 * blocks[i].length_mm).sqrt();
        let exit = if i + 1 < n {
            entry[i + 1].min(reach)
        } else {
            0.0
        };
        if i + 1 < n {
            entry[i + 1] = exit;
        }
        out.push((entry[i], exit));
    }
    out
}

/// Time (s) of a trapezoidal move of `len_mm` from `v0` through at most `vn` to `v1` (mm/s).
pub fn block_time_s(len_mm: f64, v0: f64, vn: f64, v1: f64, accel_mm_s2: f64) -> f64 {
    if len_mm <= 0.0 || vn <= 0.0 {
        return 0.0;
    }
    let a = accel_mm_s2;
    let d_acc = ((vn * vn - v0 * v0) / (2.0 * a)).max(0.0);
    let d_dec = ((vn * vn - v1 * v1) / (2.0 * a)).max(0.0);
    if d_acc + d_dec <= len_mm {
        (vn - v0).max(0.0) / a + (vn - v1).max(0.0) / a + (len_mm - d_acc - d_dec) / vn
    } else {
        let vp = ((2.0 * a * len_mm + v0 * v0 + v1 * v1) / 2.0)
            .sqrt()
            .max(v0.max(v1));
        (vp - v0) / a + (vp - v1) / a
    }
}

/// A straight move for the time estimate (mm, mm/min).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Move {
    /// Start (mm).
    pub from: [f64; 2],
    /// End (mm).
    pub to: [f64; 2],
    /// Feed (mm/min).
    pub feed_mm_min: f64,
}

/// Planner blocks for a chain of moves (zero-length moves dropped), with junction limits.
pub fn plan_blocks(moves: &[Move], accel_mm_s2: f64) -> Vec<PlanBlock> {
    let mut out = Vec::with_capacity(moves.len());
    let mut prev_dir: Option<[f64; 2]> = None;
    for m in moves {
        let d = [m.to[0] - m.from[0], m.to[1] - m.from[1]];
        let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
        if len < 1e-9 {
            continue;
        }
        let dir = [d[0] / len, d[1] / len];
        let max_entry = match prev_dir {
            Some(p) => junction_speed_mm_s(p, dir, accel_mm_s2),
            None => 0.0,
        };
        out.push(PlanBlock {
            length_mm: len,
            nominal_mm_s: m.feed_mm_min / 60.0,
            max_entry_mm_s: max_entry,
        });
        prev_dir = Some(dir);
    }
    out
}

/// GRBL's default arc tolerance `$12` (mm): the chord error of its arc segments.
pub const ARC_TOLERANCE_MM: f64 = 0.002;

/// Signed sweep (rad, negative clockwise) of the arc from `start` to `end`, both relative to the
/// centre, as GRBL 1.1 reads `G2`/`G3` with `I J`: the turn in the arc's direction, in (0, 2 pi],
/// so a start equal to the end is a full circle.
pub fn arc_sweep_rad(start: [f64; 2], end: [f64; 2], clockwise: bool) -> f64 {
    let tau = std::f64::consts::TAU;
    let mut ang =
        (start[0] * end[1] - start[1] * end[0]).atan2(start[0] * end[0] + start[1] * end[1]);
    // GRBL's ARC_ANGULAR_TRAVEL_EPSILON decides when a tiny turn is a full circle instead.
    if clockwise {
        if ang >= -5e-7 {
            ang -= tau;
        }
    } else if ang <= 5e-7 {
        ang += tau;
    }
    ang
}

/// The chords GRBL cuts the arc from `from` to `to` around `centre` into (mm), as moves at
/// `feed_mm_min`: as many as `$12` = [`ARC_TOLERANCE_MM`] asks, the last one ending exactly at `to`.
pub fn arc_moves(
    from: [f64; 2],
    to: [f64; 2],
    centre: [f64; 2],
    clockwise: bool,
    feed_mm_min: f64,
) -> Vec<Move> {
    let s = [from[0] - centre[0], from[1] - centre[1]];
    let e = [to[0] - centre[0], to[1] - centre[1]];
    let r = s[0].hypot(s[1]);
    let sweep = arc_sweep_rad(s, e, clockwise);
    let tol = ARC_TOLERANCE_MM.min(r);
    // GRBL's segment count (mc_arc): floor(|sweep| r / 2 / sqrt(tol (2 r - tol))).
    let n = ((0.5 * sweep.abs() * r) / (tol * (2.0 * r - tol)).sqrt().max(1e-12)).floor();
    let n = (n as usize).max(1);
    let mut out = Vec::with_capacity(n);
    let mut prev = from;
    for k in 1..=n {
        let p = if k == n {
            to
        } else {
            let (sin, cos) = (sweep * k as f64 / n as f64).sin_cos();
            [
                centre[0] + s[0] * cos - s[1] * sin,
                centre[1] + s[0] * sin + s[1] * cos,
            ]
        };
        out.push(Move {
            from: prev,
            to: p,
            feed_mm_min,
        });
        prev = p;
    }
    out
}

/// Estimated time (s) to run `moves` from rest to rest with acceleration `accel_mm_s2`.
pub fn estimate_time_s(moves: &[Move], accel_mm_s2: f64) -> f64 {
    let blocks = plan_blocks(moves, accel_mm_s2);
    let speeds = plan_speeds(&blocks, 0.0, accel_mm_s2);
    blocks
        .iter()
        .zip(&speeds)
        .map(|(b, &(v0, v1))| block_time_s(b.length_mm, v0, b.nominal_mm_s, v1, accel_mm_s2))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_model_closed_forms() {
        // A long straight move: cruise dominates; 100 mm at 60 mm/s with a=1000: ramps 0.06 s each.
        let t = estimate_time_s(
            &[Move {
                from: [0.0, 0.0],
                to: [100.0, 0.0],
                feed_mm_min: 3600.0,
            }],
            1000.0,
        );
        let exact = 2.0 * 0.06 + (100.0 - 2.0 * 1.8) / 60.0;
        assert!((t - exact).abs() < 1e-9, "{t} vs {exact}");
        // Collinear split moves take the same time as one move.
        let split: Vec<Move> = (0..10)
            .map(|i| Move {
                from: [i as f64 * 10.0, 0.0],
                to: [(i + 1) as f64 * 10.0, 0.0],
                feed_mm_min: 3600.0,
            })
            .collect();
        assert!((estimate_time_s(&split, 1000.0) - exact).abs() < 1e-6);
        // A reversal stops at the junction: two separate ramps.
        let back = [
            Move {
                from: [0.0, 0.0],
                to: [100.0, 0.0],
                feed_mm_min: 3600.0,
            },
            Move {
                from: [100.0, 0.0],
                to: [0.0, 0.0],
                feed_mm_min: 3600.0,
            },
        ];
        assert!((estimate_time_s(&back, 1000.0) - 2.0 * exact).abs() < 1e-6);
    }

    #[test]
    fn arcs_as_grbl_segments_them() {
        // Quarter circle of radius 10 mm, counter-clockwise from (10, 0) to (0, 10).
        let m = arc_moves([10.0, 0.0], [0.0, 10.0], [0.0, 0.0], false, 600.0);
        let expect = (0.25 * std::f64::consts::TAU * 10.0 / 2.0 / (0.002f64 * 19.998).sqrt())
            .floor() as usize;
        assert_eq!(m.len(), expect);
        assert_eq!(m.last().unwrap().to, [0.0, 10.0]);
        for mv in &m {
            // Every chord end on the circle, every chord about $12 from it (GRBL rounds down).
            assert!((mv.to[0].hypot(mv.to[1]) - 10.0).abs() < 1e-9);
            let mid = [(mv.from[0] + mv.to[0]) / 2.0, (mv.from[1] + mv.to[1]) / 2.0];
            assert!(10.0 - mid[0].hypot(mid[1]) <= 1.5 * ARC_TOLERANCE_MM);
        }
        // Clockwise the other way round is three quarters; start = end is a full turn.
        let cw = arc_sweep_rad([10.0, 0.0], [0.0, 10.0], true);
        assert!((cw + 0.75 * std::f64::consts::TAU).abs() < 1e-12);
        let full = arc_sweep_rad([10.0, 0.0], [10.0, 0.0], false);
        assert!((full - std::f64::consts::TAU).abs() < 1e-12);
    }
}
