//! Machine state: the state GRBL reports, the laser output as it drives it, feed hold and cycle
//! start, soft reset, alarms and the soft-limit box.

use crate::machine::OriginCorner;
use crate::machine::grbl_sim::{BANNER, Grbl, Modal, SimState, Spindle};

impl Grbl {
    /// The state GRBL would report.
    pub fn state(&self) -> SimState {
        if self.alarm.is_some() {
            SimState::Alarm
        } else if let Some(until) = self.hold {
            SimState::Hold(self.t >= until)
        } else if self.check {
            SimState::Check
        } else if self.exec.is_some() || !self.queue.is_empty() {
            SimState::Run
        } else {
            SimState::Idle
        }
    }

    /// Whether the laser is emitting, as GRBL drives it.
    pub fn laser_on(&self) -> bool {
        let laser_mode = self.setting(32) != 0.0;
        if self.check || self.alarm.is_some() {
            return false;
        }
        if laser_mode && self.hold.is_some() {
            return false;
        }
        match &self.exec {
            Some(e) => {
                let sp = e.block.spindle;
                sp.mode != 5 && sp.s > 0.0 && !(laser_mode && e.block.rapid)
            }
            None => {
                let sp = self.modal.spindle;
                // In laser mode M4 is off without motion; M3 keeps burning.
                sp.mode != 5 && sp.s > 0.0 && !(laser_mode && sp.mode == 4)
            }
        }
    }

    pub(super) fn account_laser(&mut self, until: f64) {
        if until > self.t && self.exec.is_none() && self.laser_on() {
            self.stats.laser_on_at_rest_s += until - self.t;
        }
    }

    pub(super) fn feed_hold(&mut self) {
        if self.alarm.is_some() || self.check || self.hold.is_some() {
            return;
        }
        let accel = self.setting(120).max(1.0);
        let mut until = self.t;
        if let Some(e) = self.exec.take() {
            // Stop where we are; the rest of the block waits at the front of the queue.
            let p = e.position_at(self.t);
            let mut rest = e.block;
            rest.from = p;
            rest.max_entry_mm_s = 0.0;
            self.queue.push_front(rest);
            self.rest_pos = p;
            until += e.block.nominal_mm_s / accel / self.cfg.motion_speedup;
        }
        self.v_current = 0.0;
        self.hold = Some(until);
    }

    pub(super) fn cycle_start(&mut self) {
        if self.hold.is_some() {
            self.hold = None;
        }
    }

    pub(super) fn soft_reset(&mut self) {
        self.stats.resets += 1;
        let moving = self.exec.is_some() && self.hold.is_none();
        if let Some(e) = self.exec.take() {
            self.rest_pos = e.position_at(self.t);
        }
        self.queue.clear();
        self.pending = None;
        self.rx.clear();
        self.line.clear();
        self.line_overflow = false;
        self.in_paren = false;
        self.in_semicolon = false;
        self.hold = None;
        self.check = false;
        self.v_current = 0.0;
        self.last_dir = None;
        self.modal = Modal::default();
        self.target = self.rest_pos;
        if moving {
            // Reset in motion: GRBL cannot vouch for the position.
            self.raise_alarm(3);
        }
        self.reply_text(&format!("\r\n{BANNER}\r\n"));
        if self.alarm.is_some() {
            self.reply_text("[MSG:'$H'|'$X' to unlock]\r\n");
        }
    }

    pub(super) fn raise_alarm(&mut self, code: u32) {
        self.stats.alarms += 1;
        self.exec = None;
        self.queue.clear();
        self.pending = None;
        self.hold = None;
        self.v_current = 0.0;
        self.last_dir = None;
        self.modal.spindle = Spindle { mode: 5, s: 0.0 };
        self.target = self.rest_pos;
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
}
