//! The planner-aware byte budget of a G-code program: does the serial wire deliver the lines as
//! fast as GRBL executes them?
//!
//! Model: GRBL plans [`PLANNER_WINDOW_MOVES`] blocks ahead and the wire carries `baud / 10` bytes/s
//! (8N1: ten bits a byte). A *window* is a run of 15 consecutive motion lines (G0/G1/G2/G3 with a
//! displacement); its bytes are those of every line from its first to its last motion line,
//! newlines and the non-motion lines in between included; its time is the sum of the 15 moves'
//! times at their programmed feeds (length / feed; arcs by arc length, helix included; G0 at the
//! machine's travel rate). A window is *overloaded* when bytes / time exceeds `baud / 10`: the
//! planner would drain faster than the wire refills it, and motion stalls.
//!
//! The check errs on the safe side: nominal feeds ignore acceleration, so real moves take longer
//! than the model says and a window it accepts is accepted a fortiori. A `G1`/`G2`/`G3` before any
//! `F` is timed at the travel rate (GRBL rejects it anyway), which can only flag more windows.
//! Bytes are counted as the streamer sends each line ([`wire_len`]: comments and whitespace
//! removed, a line left empty not sent), so the G-code header and `send` count the same windows
//! of the same file (at the same baud and travel rate).

use crate::machine::motion::arc_sweep_rad;
use crate::machine::wire::wire_len;

/// Motion blocks GRBL's planner holds ahead of the running one (its buffer is 16 blocks).
pub const PLANNER_WINDOW_MOVES: usize = 15;

/// What [`overloaded_windows`] found.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BudgetReport {
    /// Windows of [`PLANNER_WINDOW_MOVES`] consecutive motion lines checked.
    pub windows: usize,
    /// Windows needing more bytes per second than the wire carries.
    pub overloaded: usize,
    /// Highest ratio of a window's bytes/s to the wire's `baud / 10` (above 1 is overloaded; 0
    /// without windows).
    pub worst_ratio: f64,
    /// 1-based number of the first line of the worst window (`None` without windows).
    pub worst_line: Option<usize>,
}

/// One line's share of the budget.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineCost {
    /// Bytes on the wire, newline included (0 for a line the streamer does not send).
    pub bytes: usize,
    /// Execution time (s) at the programmed feed if the line moves, else `None`.
    pub motion_s: Option<f64>,
}

/// One window of 15 motion lines: its line span (0-based, inclusive) and load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Index of its first motion line.
    pub first_line: usize,
    /// Index of its last motion line.
    pub last_line: usize,
    /// Bytes of the span, newlines included.
    pub bytes: usize,
    /// Execution time (s) of its moves.
    pub time_s: f64,
    /// `bytes / time_s` over the wire's `baud / 10` bytes/s.
    pub ratio: f64,
}

/// Bytes per second a serial line at `baud` carries (8N1).
pub fn wire_bytes_per_s(baud: u32) -> f64 {
    f64::from(baud) / 10.0
}

/// Count the overloaded windows of the G-code `lines` (no newlines) sent at `baud`, G0 timed at
/// `travel_mm_min` (the machine's `$110`/`$111`, mm/min).
pub fn overloaded_windows(lines: &[&str], baud: u32, travel_mm_min: f64) -> BudgetReport {
    report(&windows(&line_costs(lines, travel_mm_min), baud))
}

/// Summary of `windows`.
pub fn report(windows: &[Window]) -> BudgetReport {
    let mut r = BudgetReport {
        windows: windows.len(),
        ..Default::default()
    };
    for w in windows {
        if w.ratio > 1.0 {
            r.overloaded += 1;
        }
        if r.worst_line.is_none() || w.ratio > r.worst_ratio {
            r.worst_ratio = w.ratio;
            r.worst_line = Some(w.first_line + 1);
        }
    }
    r
}

/// Every window of `costs` at `baud`, in order.
pub fn windows(costs: &[LineCost], baud: u32) -> Vec<Window> {
    let motion: Vec<usize> = (0..costs.len())
        .filter(|&i| costs[i].motion_s.is_some())
        .collect();
    if motion.len() < PLANNER_WINDOW_MOVES {
        return Vec::new();
    }
    // Prefix sums of bytes over lines and of time over motion lines.
    let mut bytes_before = Vec::with_capacity(costs.len() + 1);
    bytes_before.push(0usize);
    for c in costs {
        bytes_before.push(bytes_before.last().unwrap() + c.bytes);
    }
    let mut time_before = Vec::with_capacity(motion.len() + 1);
    time_before.push(0.0f64);
    for &i in &motion {
        time_before.push(time_before.last().unwrap() + costs[i].motion_s.unwrap_or(0.0));
    }
    let wire = wire_bytes_per_s(baud);
    (0..=motion.len() - PLANNER_WINDOW_MOVES)
        .map(|w| {
            let (first, last) = (motion[w], motion[w + PLANNER_WINDOW_MOVES - 1]);
            let bytes = bytes_before[last + 1] - bytes_before[first];
            let time_s = time_before[w + PLANNER_WINDOW_MOVES] - time_before[w];
            let ratio = if time_s > 0.0 {
                bytes as f64 / time_s / wire
            } else {
                f64::INFINITY
            };
            Window {
                first_line: first,
                last_line: last,
                bytes,
                time_s,
                ratio,
            }
        })
        .collect()
}

/// The modal state the time model needs.
struct State {
    pos: [f64; 3],
    /// Motion mode 0..3, `None` after G80.
    motion: Option<u8>,
    absolute: bool,
    mm_per_unit: f64,
    /// Feed (mm/min), or inverse-time feed (1/min) under G93.
    feed: Option<f64>,
    inverse_time: bool,
    /// Arc plane axes (first, second, linear): G17 = (X, Y, Z).
    plane: [usize; 3],
}

/// The cost of every line of `lines` (G21 G90 G17 G94 at the start, as GRBL after reset).
pub fn line_costs(lines: &[&str], travel_mm_min: f64) -> Vec<LineCost> {
    let mut st = State {
        pos: [0.0; 3],
        motion: Some(0),
        absolute: true,
        mm_per_unit: 1.0,
        feed: None,
        inverse_time: false,
        plane: [0, 1, 2],
    };
    lines
        .iter()
        .map(|l| {
            let sent = wire_len(l);
            LineCost {
                bytes: if sent == 0 { 0 } else { sent + 1 },
                motion_s: st.apply(l, travel_mm_min),
            }
        })
        .collect()
}

/// (letter, value) words of one line, upper-cased; `( )` and `;` comments skipped.
fn words(line: &str) -> Vec<(char, f64)> {
    let mut out = Vec::new();
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            ';' => break,
            '(' => {
                for d in chars.by_ref() {
                    if d == ')' {
                        break;
                    }
                }
            }
            c if c.is_ascii_alphabetic() => {
                let mut num = String::new();
                while let Some(&d) = chars.peek() {
                    if d.is_ascii_digit() || matches!(d, '.' | '-' | '+') {
                        num.push(d);
                    } else if !d.is_whitespace() {
                        break;
                    }
                    chars.next();
                }
                if let Ok(v) = num.parse::<f64>() {
                    out.push((c.to_ascii_uppercase(), v));
                }
            }
            _ => {}
        }
    }
    out
}

impl State {
    /// Apply one line; its motion time (s) if it moves.
    fn apply(&mut self, line: &str, travel_mm_min: f64) -> Option<f64> {
        let w = words(line);
        let mut axes: [Option<f64>; 3] = [None; 3];
        let mut offsets = [0.0f64; 3];
        let mut radius = None;
        let mut feed = None;
        // Non-modal G10/G28/G30/G92 use the axis words for something else than a move.
        let mut non_motion = false;
        let mut set_position = false;
        for &(c, v) in &w {
            match c {
                'G' => match (v * 10.0).round() as i64 {
                    g @ (0 | 10 | 20 | 30) => self.motion = Some((g / 10) as u8),
                    800 => self.motion = None,
                    170 => self.plane = [0, 1, 2],
                    180 => self.plane = [2, 0, 1],
                    190 => self.plane = [1, 2, 0],
                    200 => self.mm_per_unit = 25.4,
                    210 => self.mm_per_unit = 1.0,
                    900 => self.absolute = true,
                    910 => self.absolute = false,
                    930 => self.inverse_time = true,
                    940 => self.inverse_time = false,
                    40 | 100 | 280 | 300 => non_motion = true,
                    920 => set_position = true,
                    _ => {}
                },
                'X' => axes[0] = Some(v),
                'Y' => axes[1] = Some(v),
                'Z' => axes[2] = Some(v),
                'I' => offsets[0] = v,
                'J' => offsets[1] = v,
                'K' => offsets[2] = v,
                'R' => radius = Some(v),
                'F' => feed = Some(v),
                _ => {}
            }
        }
        let unit = self.mm_per_unit;
        if let Some(f) = feed {
            self.feed = Some(if self.inverse_time { f } else { f * unit });
        }
        if axes.iter().all(Option::is_none) || non_motion {
            return None;
        }
        let from = self.pos;
        let mut to = from;
        for k in 0..3 {
            if let Some(v) = axes[k] {
                to[k] = if self.absolute || set_position {
                    v * unit
                } else {
                    from[k] + v * unit
                };
            }
        }
        self.pos = to;
        let mode = self.motion?;
        if set_position {
            return None;
        }
        let length = match mode {
            2 | 3 => arc_length_mm(
                from,
                to,
                offsets.map(|o| o * unit),
                radius.map(|r| r * unit),
                mode == 2,
                self.plane,
            ),
            _ => dist3(from, to),
        };
        if length <= 1e-9 {
            return None;
        }
        Some(match (mode, self.feed) {
            (0, _) | (_, None) => length / travel_mm_min.max(1e-9) * 60.0,
            (_, Some(f)) if self.inverse_time => 60.0 / f.max(1e-9),
            (_, Some(f)) => length / f.max(1e-9) * 60.0,
        })
    }
}

fn dist3(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt()
}

/// Length (mm) of the arc from `from` to `to` in `plane` (axes first, second, linear) with centre
/// offsets `ijk` or radius `r` (negative: more than half a turn), as GRBL interprets them.
fn arc_length_mm(
    from: [f64; 3],
    to: [f64; 3],
    ijk: [f64; 3],
    r: Option<f64>,
    clockwise: bool,
    plane: [usize; 3],
) -> f64 {
    let [a, b, lin] = plane;
    let (dx, dy) = (to[a] - from[a], to[b] - from[b]);
    let chord = dx.hypot(dy);
    let (radius, sweep) = match r {
        Some(r) => {
            let r_abs = r.abs();
            if r_abs < 1e-9 || chord > 2.0 * r_abs {
                // GRBL rejects it (error:33); time it as the straight chord.
                return dist3(from, to);
            }
            let short = 2.0 * (chord / (2.0 * r_abs)).asin();
            (
                r_abs,
                if r < 0.0 {
                    std::f64::consts::TAU - short
                } else {
                    short
                },
            )
        }
        None => {
            let (ci, cj) = (ijk[a], ijk[b]);
            // Start and end as seen from the centre.
            let sweep = arc_sweep_rad([-ci, -cj], [dx - ci, dy - cj], clockwise);
            (ci.hypot(cj), sweep.abs())
        }
    };
    (radius * sweep).hypot(to[lin] - from[lin])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(lines: &[String], baud: u32) -> BudgetReport {
        let refs: Vec<&str> = lines.iter().map(String::as_str).collect();
        overloaded_windows(&refs, baud, 6000.0)
    }

    /// `n` moves of `step` mm along x at `feed` mm/min.
    fn moves(n: usize, step: f64, feed: f64) -> Vec<String> {
        (1..=n)
            .map(|i| format!("G1 X{:.3} Y0 F{feed}", i as f64 * step))
            .collect()
    }

    #[test]
    fn tiny_fast_moves_overload_long_ones_do_not() {
        // 15 moves of 0.01 mm at 1000 mm/min: 0.009 s for ~300 bytes, 2.5x the 11520 B/s wire.
        let r = run(&moves(15, 0.01, 1000.0), 115_200);
        assert_eq!((r.windows, r.overloaded), (1, 1));
        assert!(r.worst_ratio > 2.0, "{r:?}");
        assert_eq!(r.worst_line, Some(1));
        // 15 moves of 5 mm: 4.5 s for ~300 bytes.
        let r = run(&moves(15, 5.0, 1000.0), 115_200);
        assert_eq!((r.windows, r.overloaded), (1, 0));
        assert!(r.worst_ratio < 0.01, "{r:?}");
        // 14 moves are no window at all; 20 are 6.
        assert_eq!(run(&moves(14, 0.01, 1000.0), 115_200).windows, 0);
        assert_eq!(run(&moves(20, 5.0, 1000.0), 115_200).windows, 6);
    }

    #[test]
    fn non_motion_lines_in_the_span_count() {
        // Just under the limit without comments ...
        let mut lines = moves(15, 0.03, 1000.0);
        let base = run(&lines, 115_200);
        assert_eq!(base.overloaded, 0, "{base:?}");
        // Comments never go on the wire: they change nothing.
        let comment = format!("; {}", "x".repeat(70));
        let commented: Vec<String> = lines
            .iter()
            .flat_map(|l| [l.clone(), comment.clone()])
            .collect();
        assert_eq!(run(&commented, 115_200).overloaded, 0);
        // ... over it with long non-motion lines between the moves; the ones before the first
        // move and after the last do not count.
        let pad = "M3S1000".repeat(10);
        let mut padded = vec![pad.clone(), pad.clone()];
        for l in lines.drain(..) {
            padded.push(l);
            padded.push(pad.clone());
        }
        let r = run(&padded, 115_200);
        assert_eq!(r.overloaded, 1, "{r:?}");
        let costs = line_costs(
            &padded.iter().map(String::as_str).collect::<Vec<_>>(),
            6000.0,
        );
        let w = windows(&costs, 115_200)[0];
        assert_eq!((w.first_line, w.last_line), (2, 30));
        // Zero-length moves are not motion lines.
        assert!(costs[0].motion_s.is_none());
        let same = line_costs(&["G0 X1", "G1 X1 F100"], 6000.0);
        assert!(same[1].motion_s.is_none());
    }

    #[test]
    fn times_of_lines_arcs_units_and_modes() {
        let c = line_costs(
            &[
                "G21 G90 (mm)",
                "G0 X100",                    // 100 mm at 6000 mm/min: 1 s
                "G1 X110 F600",               // 10 mm at 600 mm/min: 1 s
                "X120",                       // modal G1
                "G91 G1 X-10",                // incremental
                "G90 G20 G1 X4.7244 F23.622", // inches: back to 120 mm at 600 mm/min
                "G21 G4 P1",                  // a dwell is no move
                "G92 X0 Y0",                  // setting the position is no move
            ],
            6000.0,
        );
        let t: Vec<Option<f64>> = c.iter().map(|c| c.motion_s).collect();
        assert_eq!(t[0], None);
        for (i, &ti) in t.iter().enumerate().take(6).skip(1) {
            assert!((ti.unwrap() - 1.0).abs() < 1e-4, "line {i}: {t:?}");
        }
        assert_eq!((t[6], t[7]), (None, None));
        // A clean half circle: r 5 from (0,0) to (10,0), centre (5,0), clockwise: 5*pi mm at 600.
        let h = line_costs(&["G1 X0 Y0 F600", "G2 X10 Y0 I5 J0", "G3 X0 Y0 R5"], 6000.0);
        let half = 5.0 * std::f64::consts::PI / 10.0;
        assert!((h[1].motion_s.unwrap() - half).abs() < 1e-9);
        assert!((h[2].motion_s.unwrap() - half).abs() < 1e-9);
        // A full circle (start = end with I J).
        let f = line_costs(&["G1 X0 Y0 F600", "G3 X0 Y0 I5 J0"], 6000.0);
        assert!((f[1].motion_s.unwrap() - 2.0 * half).abs() < 1e-9);
    }
}
