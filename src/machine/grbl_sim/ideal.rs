//! An ideal host streaming a program into the simulator in simulated time: character counting,
//! zero latency, no wall clock and no threads, so a run is exact and repeatable. It measures what
//! the machine does when the wire is the only limit (starved time per sheet, say).

use std::collections::VecDeque;

use crate::machine::grbl_sim::{Grbl, LaserCut, SimConfig, SimStats};

/// What [`simulate_stream`] saw.
#[derive(Debug, Clone, PartialEq)]
pub struct SimRun {
    /// The simulator's statistics at the end.
    pub stats: SimStats,
    /// Every piece of motion run with the beam on.
    pub laser_log: Vec<LaserCut>,
    /// Lines sent.
    pub lines: u64,
    /// Bytes sent, newlines included.
    pub bytes: u64,
    /// `ok` and `error:N` replies read.
    pub replies: u64,
    /// Simulated seconds from the first byte until the machine is idle with every line answered.
    pub sim_s: f64,
}

/// Stream `gcode` (each non-blank line, trimmed, newline-terminated) into a simulator built from
/// `cfg` with character counting: a line goes out as soon as it fits in the `rx_buffer_bytes - 1`
/// usable bytes beside the lines not yet answered (a line longer than that goes out alone), and
/// each `ok` or `error:N` frees its line's bytes the moment it arrives. Runs to the end of the
/// program and of the motion, entirely in simulated time; `cfg.speedup` plays no part. It stops
/// early only if nothing more can happen (a reply that never comes, a hold).
pub fn simulate_stream(cfg: SimConfig, gcode: &str) -> SimRun {
    let usable = cfg.rx_buffer_bytes.saturating_sub(1).max(1);
    let lines: Vec<&str> = gcode
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    let mut g = Grbl::new(cfg);
    let mut t = 0.0_f64;
    let mut in_flight: VecDeque<usize> = VecDeque::new();
    let (mut used, mut next, mut bytes, mut replies) = (0usize, 0usize, 0u64, 0u64);
    let mut partial: Vec<u8> = Vec::new();
    let mut out: Vec<u8> = Vec::new();
    let mut wire = Vec::new();
    loop {
        while let Some(l) = lines.get(next) {
            let len = l.len() + 1;
            if used + len > usable && !in_flight.is_empty() {
                break;
            }
            wire.clear();
            wire.extend_from_slice(l.as_bytes());
            wire.push(b'\n');
            g.host_write(t, &wire);
            used += len;
            bytes += len as u64;
            in_flight.push_back(len);
            next += 1;
        }
        if next == lines.len() && in_flight.is_empty() {
            break;
        }
        let Some(te) = g.next_event_s() else { break };
        t = t.max(te);
        g.advance(t);
        out.clear();
        g.host_read(t, &mut out);
        for &b in &out {
            if b != b'\n' {
                partial.push(b);
                continue;
            }
            if partial.starts_with(b"ok") || partial.starts_with(b"error") {
                replies += 1;
                used -= in_flight.pop_front().unwrap_or(0);
            }
            partial.clear();
        }
    }
    g.run_until_quiet(1e9);
    SimRun {
        stats: g.stats(),
        laser_log: g.laser_log().to_vec(),
        lines: next as u64,
        bytes,
        replies,
        sim_s: g.now_s().max(t),
    }
}

#[cfg(test)]
mod tests {
    use super::simulate_stream;
    use crate::machine::grbl_sim::SimConfig;

    /// A zig-zag of `n` moves of about `step_mm` at 3000 mm/min, beam on, folding back every 60.
    fn zigzag(n: usize, step_mm: f64) -> String {
        let mut s = String::from("G21G90\nG0X10Y10\nM4S600\nG1F3000\n");
        for i in 1..=n {
            let k = (i % 120) as f64;
            let x = 10.0 + step_mm * if k <= 60.0 { k } else { 120.0 - k };
            let y = 10.0 + step_mm * if i % 2 == 0 { 0.0 } else { 0.2 };
            s += &format!("G1X{x:.4}Y{y:.4}\n");
        }
        s + "M5\n"
    }

    #[test]
    fn deterministic_and_complete() {
        let text = zigzag(300, 0.5);
        let a = simulate_stream(SimConfig::default(), &text);
        let b = simulate_stream(SimConfig::default(), &text);
        assert_eq!(a, b);
        assert_eq!(a.lines, 305);
        assert_eq!(a.replies, 305);
        assert_eq!(a.stats.errors, 0);
        assert_eq!(a.laser_log.len(), 300);
        assert!(a.sim_s >= a.stats.motion_s && a.stats.motion_s > 0.0);
        assert!(!a.stats.laser_on);
    }

    #[test]
    fn tiny_moves_starve_the_planner_long_ones_do_not() {
        let mut cfg = SimConfig::default();
        // Fine steps so 0.005 mm moves are not dropped as zero-step moves.
        cfg.settings.insert(100, 1000.0);
        cfg.settings.insert(101, 1000.0);
        let tiny = simulate_stream(cfg.clone(), &zigzag(3000, 0.005));
        let long = simulate_stream(cfg, &zigzag(300, 5.0));
        assert_eq!(tiny.stats.zero_step_moves, 0);
        println!("tiny {:?}\nlong {:?}", tiny.stats, long.stats);
        assert!(
            tiny.stats.starved_percent() > 20.0,
            "tiny moves: {:?}",
            tiny.stats
        );
        assert!(
            long.stats.starved_percent() < 0.1,
            "long moves: {:?}",
            long.stats
        );
    }
}
