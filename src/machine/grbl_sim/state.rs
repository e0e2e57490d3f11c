//! Machine state: the state GRBL reports, the laser output as it drives it, feed hold (with its
//! deceleration along the queued path) and cycle start, soft reset, alarms and the soft-limit box.

use std::collections::VecDeque;

use crate::machine::OriginCorner;
use crate::machine::grbl_sim::{BANNER, Block, Grbl, Modal, SimState, Spindle};

impl Grbl {
    /// The state GRBL would report.
    pub fn state(&self) -> SimState {
        if self.alarm.is_some() {
            SimState::Alarm
        } else if self.hold {
            SimState::Hold(self.exec.is_none())
        } else if self.check {
            SimState::Check
        } else if self.stalled {
            // What a stalled board was seen to say, with blocks still in its planner.
            SimState::Idle
        } else if self.exec.is_some() || !self.queue.is_empty() {
            SimState::Run
        } else {
            SimState::Idle
        }
    }

    /// Whether the beam is on while block `b` runs: M3/M4 with S>0, and in laser mode not for G0.
    pub(super) fn beam_on(&self, b: &Block) -> bool {
        let laser_mode = self.setting(32) != 0.0;
        b.spindle.mode != 5 && b.spindle.s > 0.0 && !(laser_mode && b.rapid)
    }

    /// Whether the laser is emitting, as GRBL drives it.
    pub fn laser_on(&self) -> bool {
        let laser_mode = self.setting(32) != 0.0;
        if self.check || self.alarm.is_some() {
            return false;
        }
        match &self.exec {
            // Also while a hold decelerates: GRBL turns the laser off once the hold is complete.
            Some(e) => self.beam_on(&e.block),
            None if laser_mode && self.hold => false,
            None => {
                let sp = self.modal.spindle;
                // In laser mode M4 is off without motion; M3 keeps burning.
                sp.mode != 5 && sp.s > 0.0 && !(laser_mode && sp.mode == 4)
            }
        }
    }

    /// Seconds of the time from now to `until` during which the planner's look-ahead (the rest
    /// of the running block and the queued ones) is shorter than the distance to stop from the
    /// running block's feed, or nothing runs. The queue does not change before `until` (an
    /// event), so only the running block's rest shrinks: one crossing at most, found by bisection.
    fn lookahead_short_s(&self, until: f64) -> f64 {
        let Some(e) = &self.exec else {
            return until - self.t;
        };
        let queued: f64 = self.queue.iter().map(Block::len).sum();
        let v = e.block.nominal_mm_s;
        let need = v * v / (2.0 * self.setting(120).max(1.0));
        let short = |t: f64| {
            let p = e.position_at(t);
            (e.block.to[0] - p[0]).hypot(e.block.to[1] - p[1]) + queued < need
        };
        if short(self.t) {
            return until - self.t;
        }
        if !short(until) {
            return 0.0;
        }
        let (mut lo, mut hi) = (self.t, until);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if short(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        until - hi
    }

    /// Account for the time from now to `until`: laser at rest, and a planner starved by the
    /// wire (counted once the next block starts, so the end of a job is not).
    pub(super) fn account_time(&mut self, until: f64) {
        let dt = until - self.t;
        if dt <= 0.0 {
            return;
        }
        if self.exec.is_none() && self.laser_on() {
            self.stats.laser_on_at_rest_s += dt;
        }
        // The parser idle: only the wire can bring the next block.
        let waiting_for_wire =
            !self.hold && self.pending.is_none() && self.alarm.is_none() && !self.check;
        if self.starve_armed && waiting_for_wire {
            self.gap_s += self.lookahead_short_s(until);
            if self.exec.is_none() {
                self.empty_gap_s += dt;
            }
        }
    }

    /// Drop the open starvation gap: what follows is not waiting for the wire.
    pub(super) fn forget_gap(&mut self) {
        self.gap_s = 0.0;
        self.empty_gap_s = 0.0;
    }

    /// Stop whatever runs at the current time: log the part travelled, rest there.
    fn stop_motion_now(&mut self) {
        if let Some(e) = self.exec.take() {
            self.log_piece(&e, self.t);
            self.rest_pos = e.position_at(self.t);
            self.stats.stopped_at_line = Some(e.block.line);
            self.last_motion_end_s = self.t;
        }
        self.decel.clear();
        self.queue.clear();
        self.pending = None;
        self.v_current = 0.0;
        self.last_dir = None;
        self.forget_gap();
        self.starve_armed = false;
        self.sync_planner();
        self.target = self.rest_pos;
    }

    pub(super) fn feed_hold(&mut self) {
        if self.alarm.is_some() || self.check || self.hold {
            return;
        }
        self.hold = true;
        // Idle: the hold is complete at once.
        let Some(e) = self.exec.take() else { return };
        let t = self.t;
        let v = e.speed_at(t);
        let p = e.position_at(t);
        self.log_piece(&e, t);
        let mut rest = e.block;
        rest.from = p;
        self.decel = self.hold_pieces(rest, e.ends_block, v);
        self.v_current = 0.0;
        self.start_motion();
    }

    /// The deceleration of a hold from speed `v` (mm/s) at the start of `rest` (the unrun part of
    /// the running block), on through the queued blocks until it stops, as pieces (block, entry
    /// and exit speed, whether it ends its block). What is left of the block it stops in goes back
    /// to the front of the queue, to start from rest on cycle start.
    fn hold_pieces(
        &mut self,
        rest: Block,
        rest_ends_block: bool,
        v: f64,
    ) -> VecDeque<(Block, f64, f64, bool)> {
        let a = self.setting(120).max(1.0);
        let mut left = v * v / (2.0 * a);
        let mut v_in = v;
        let mut pieces = VecDeque::new();
        let mut next = Some((rest, rest_ends_block));
        while let Some((b, ends)) = next.take() {
            let len = b.len();
            // The planner keeps every queue stoppable by its end, so the last block always stops.
            if left <= len || self.queue.is_empty() {
                let d = left.min(len);
                let stop = b.point_at(d);
                let mut piece = b;
                piece.to = stop;
                let done = d >= len;
                if !done {
                    let mut remainder = b;
                    remainder.from = stop;
                    remainder.max_entry_mm_s = 0.0;
                    self.queue.push_front(remainder);
                }
                pieces.push_back((piece, v_in, 0.0, done && ends));
                break;
            }
            let v_out = (v_in * v_in - 2.0 * a * len).max(0.0).sqrt();
            pieces.push_back((b, v_in, v_out, ends));
            left -= len;
            v_in = v_out;
            next = self.queue.pop_front().map(|q| (q, true));
        }
        pieces
    }

    pub(super) fn cycle_start(&mut self) {
        // As GRBL: a resume counts only once the hold is complete.
        if self.hold && self.exec.is_none() {
            self.hold = false;
        }
    }

    /// Ctrl-X: motion stops where it is, the queued blocks and the line being parsed are gone.
    pub(super) fn soft_reset(&mut self) {
        self.stats.resets += 1;
        // A reset while anything moves (a hold still decelerating too) loses the position.
        let moving = self.exec.is_some();
        self.stop_motion_now();
        self.rx.clear();
        self.line.clear();
        self.line_overflow = false;
        self.in_paren = false;
        self.in_semicolon = false;
        self.hold = false;
        self.check = false;
        self.stalled = false;
        self.modal = Modal::default();
        if moving {
            self.raise_alarm(3);
        }
        self.reply_text(&format!("\r\n{BANNER}\r\n"));
        if self.alarm.is_some() {
            self.reply_text("[MSG:'$H'|'$X' to unlock]\r\n");
        }
    }

    pub(super) fn raise_alarm(&mut self, code: u32) {
        self.stats.alarms += 1;
        self.stop_motion_now();
        self.hold = false;
        self.modal.spindle = Spindle { mode: 5, s: 0.0 };
        self.alarm = Some(code);
        self.reply_text(&format!("ALARM:{code}\r\n"));
    }

    pub(super) fn inside_bed(&self, p: [f64; 2]) -> bool {
        let (w, h) = (self.setting(130), self.setting(131));
        let b = match self.cfg.origin {
            OriginCorner::LowerLeft => [0.0, 0.0, w, h],
            OriginCorner::UpperLeft => [0.0, -h, w, 0.0],
            OriginCorner::LowerRight => [-w, 0.0, 0.0, h],
            OriginCorner::UpperRight => [-w, -h, 0.0, 0.0],
        };
        let eps = 1e-6;
        p[0] >= b[0] - eps && p[1] >= b[1] - eps && p[0] <= b[2] + eps && p[1] <= b[3] + eps
    }
}

#[cfg(test)]
mod tests {
    use crate::machine::grbl_sim::tests::talk;
    use crate::machine::grbl_sim::{BANNER, Grbl, SimConfig, SimState};

    #[test]
    fn laser_state_like_grbl() {
        let mut g = Grbl::new(SimConfig::default());
        let _ = talk(&mut g, 0.0, "M4 S500\nG1 X10 F600\n", 0.1);
        assert!(g.laser_on(), "M4 on while cutting");
        g.advance(5.0);
        assert!(!g.laser_on(), "M4 off at rest");
        let _ = talk(&mut g, 5.0, "M3 S500\n", 5.1);
        assert!(g.laser_on(), "M3 stays on at rest");
        let _ = talk(&mut g, 5.1, "G0 X50\n", 5.12);
        assert!(!g.laser_on(), "G0 off in laser mode");
        let _ = talk(&mut g, 5.2, "M5\n", 8.0);
        assert!(!g.laser_on());
    }

    #[test]
    fn soft_limit_alarm_and_lockout() {
        let mut g = Grbl::new(SimConfig::default());
        let out = talk(&mut g, 0.0, "G0 X500\nG0 X1\n", 1.0);
        assert!(out.contains("ALARM:2") && out.contains("error:9"), "{out}");
        let out = talk(&mut g, 1.0, "$X\nG0 X1\n", 2.0);
        assert!(out.contains("Unlocked") && out.ends_with("ok\r\n"), "{out}");
    }

    #[test]
    fn hold_then_reset_leaves_no_alarm_but_reset_in_motion_does() {
        let mut g = Grbl::new(SimConfig::default());
        let _ = talk(&mut g, 0.0, "M3 S1000\nG1 X100 F600\n", 0.5);
        assert!(g.laser_on());
        let _ = talk(&mut g, 0.5, "!", 1.0);
        assert_eq!(g.state(), SimState::Hold(true));
        assert!(!g.laser_on());
        let out = talk(&mut g, 1.0, "\x18", 1.1);
        assert!(out.contains(BANNER) && !out.contains("ALARM"), "{out}");
        assert!(!g.laser_on());
        let _ = talk(&mut g, 1.1, "G1 X200 F600\n", 1.2);
        let out = talk(&mut g, 1.2, "\x18", 1.3);
        assert!(out.contains("ALARM:3"), "{out}");
    }

    #[test]
    fn cycle_start_resumes_a_hold() {
        let mut g = Grbl::new(SimConfig::default());
        let _ = talk(&mut g, 0.0, "G1 X100 F3000\n", 0.5);
        let _ = talk(&mut g, 0.5, "!", 0.7);
        let held_at = g.position_mm()[0];
        g.advance(5.0);
        assert_eq!(g.state(), SimState::Hold(true));
        assert_eq!(g.position_mm()[0], held_at, "no motion while held");
        let _ = talk(&mut g, 5.0, "~", 5.1);
        assert_eq!(g.state(), SimState::Run);
        g.advance(8.0);
        assert_eq!(g.state(), SimState::Idle);
        assert!((g.position_mm()[0] - 100.0).abs() < 1e-9);
    }

    /// Laser on, 40 straight 1 mm moves at 100 mm/s: stopping takes 5 mm, several blocks.
    fn straight_run(g: &mut Grbl) {
        let mut text = String::from("M3 S100\nG1 F6000\n");
        for i in 1..=40 {
            text += &format!("G1 X{i}\n");
        }
        g.host_write(0.0, text.as_bytes());
    }

    #[test]
    fn hold_decelerates_into_later_blocks_and_the_log_ends_at_the_stop() {
        let mut g = Grbl::new(SimConfig::default());
        straight_run(&mut g);
        g.advance(0.2);
        let t_hold = 0.2 + 10.0 / 115_200.0;
        g.host_write(0.2, b"!");
        g.advance(t_hold);
        assert_eq!(g.state(), SimState::Hold(false));
        assert!(g.laser_on(), "the beam follows the deceleration");
        let (p, v) = (g.position_mm(), g.speed_mm_s());
        let line_at_hold = g.laser_log().last().unwrap().line;
        assert!(v > 90.0, "at speed: {v}");
        g.advance(2.0);
        assert_eq!(g.state(), SimState::Hold(true));
        assert!(!g.laser_on(), "off once the hold is complete");
        let stop = g.position_mm();
        assert!(
            (stop[0] - p[0] - v * v / 2000.0).abs() < 1e-6,
            "{p:?} {stop:?} {v}"
        );
        let s = g.stats();
        let line = s.stopped_at_line.unwrap();
        assert!(
            line >= line_at_hold + 3,
            "stopped in a later block: {line} vs {line_at_hold}"
        );
        assert_eq!(
            line,
            stop[0].ceil() as u64 + 2,
            "the line whose move holds the stop"
        );
        let last = *g.laser_log().last().unwrap();
        assert_eq!((last.line, last.to_mm), (line, stop));
        // A reset in a complete hold: no alarm, the queue and the waiting line are gone.
        let n_log = g.laser_log().len();
        let out = talk(&mut g, 2.0, "\x18", 2.1);
        assert!(!out.contains("ALARM"), "{out}");
        g.advance(10.0);
        assert_eq!(g.state(), SimState::Idle);
        assert_eq!(g.position_mm(), stop);
        assert_eq!(g.laser_log().len(), n_log);
        assert_eq!(g.stats().blocks_done, s.blocks_done);
    }

    #[test]
    fn reset_in_motion_stops_at_once_and_discards_the_queue() {
        let mut g = Grbl::new(SimConfig::default());
        straight_run(&mut g);
        let out = talk(&mut g, 0.0, "", 0.25);
        assert!(
            out.matches("ok").count() < 42,
            "the parser waits for room: {out}"
        );
        assert_eq!(g.state(), SimState::Run);
        let out = talk(&mut g, 0.25, "\x18", 0.3);
        assert!(out.contains("ALARM:3"), "{out}");
        let here = g.position_mm();
        let s = g.stats();
        let last = *g.laser_log().last().unwrap();
        assert_eq!(last.to_mm, here, "the log ends where motion stopped");
        assert_eq!(s.stopped_at_line, Some(last.line));
        assert_eq!(last.line, here[0].ceil() as u64 + 2);
        let _ = talk(&mut g, 0.3, "$X\n", 5.0);
        assert_eq!(g.state(), SimState::Idle);
        assert_eq!(g.position_mm(), here, "nothing queued ran after the reset");
        assert_eq!(
            g.stats().program_lines,
            s.program_lines,
            "the unread lines are gone"
        );
    }

    #[test]
    fn starvation_is_waiting_for_the_wire_not_dwelling() {
        // 10 mm at 50 mm/s take 0.25 s, short of look-ahead for the last 1.25 mm (0.05 s); the
        // next line comes only at 1 s.
        let mut g = Grbl::new(SimConfig::default());
        let _ = talk(&mut g, 0.0, "G1 X10 F3000\n", 1.0);
        assert_eq!(
            g.stats().starved_s,
            0.0,
            "not counted until a block follows"
        );
        let _ = talk(&mut g, 1.0, "X20\n", 2.0);
        let s = g.stats();
        assert!(s.starved_s > 0.79 && s.starved_s < 0.81, "{s:?}");
        assert!(
            s.planner_empty_s > 0.74 && s.planner_empty_s < 0.76,
            "{s:?}"
        );
        assert!(s.motion_s > 1.2 && s.starved_percent() > 50.0, "{s:?}");
        // A dwell between the moves is a wait by design.
        let mut g = Grbl::new(SimConfig::default());
        let _ = talk(&mut g, 0.0, "G1 X10 F3000\nG4 P0.5\nX20\n", 2.0);
        assert_eq!(g.stats().starved_s, 0.0);
        assert_eq!(g.stats().blocks_done, 2);
    }
}
