//! The planner: blocks and their timing (GRBL's junction-deviation planner), starting and finishing
//! motion, and the protocol main loop that feeds parsed lines into it.

use crate::machine::grbl_sim::{Block, Exec, Grbl, Modal, Pending};
use crate::machine::motion::{PlanBlock, block_time_s, junction_speed_mm_s, plan_speeds};

impl Block {
    fn len(&self) -> f64 {
        ((self.to[0] - self.from[0]).powi(2) + (self.to[1] - self.from[1]).powi(2)).sqrt()
    }
}

impl Exec {
    /// Where the block's motion is at time `t` (at its ends outside its run).
    pub(super) fn position_at(&self, t: f64) -> [f64; 2] {
        let f = ((t - self.t_start) / (self.t_end - self.t_start).max(1e-12)).clamp(0.0, 1.0);
        let b = &self.block;
        [
            b.from[0] + f * (b.to[0] - b.from[0]),
            b.from[1] + f * (b.to[1] - b.from[1]),
        ]
    }
}

impl Grbl {
    pub(super) fn handle_events(&mut self) {
        let t = self.t;
        while let Some(&(a, b)) = self.wire_in.front() {
            if a > t {
                break;
            }
            self.wire_in.pop_front();
            self.receive_byte(b);
        }
        if let Some(e) = self.exec
            && e.t_end <= t
        {
            self.exec = None;
            self.rest_pos = e.block.to;
            self.v_current = e.v_exit;
            self.stats.blocks_done += 1;
            if self.queue.is_empty() {
                self.v_current = 0.0;
                self.last_dir = None;
            }
        }
        if let Some(Pending::Until(u, r)) = self.pending.clone()
            && u <= t
        {
            self.pending = None;
            self.send_reply(r);
        }
    }

    pub(super) fn start_motion(&mut self) {
        if self.exec.is_some() || self.hold.is_some() || self.queue.is_empty() {
            return;
        }
        let accel = self.setting(120).max(1.0);
        let blocks: Vec<PlanBlock> = self
            .queue
            .iter()
            .map(|b| PlanBlock {
                length_mm: b.len(),
                nominal_mm_s: b.nominal_mm_s,
                max_entry_mm_s: b.max_entry_mm_s,
            })
            .collect();
        let speeds = plan_speeds(&blocks, self.v_current, accel);
        let b = self.queue.pop_front().unwrap();
        let (v0, v1) = speeds[0];
        let dt = block_time_s(b.len(), v0, b.nominal_mm_s, v1, accel) / self.cfg.motion_speedup;
        self.exec = Some(Exec {
            block: b,
            t_start: self.t,
            t_end: self.t + dt,
            v_exit: v1,
        });
    }

    fn planner_full(&self) -> bool {
        usize::from(self.exec.is_some()) + self.queue.len() >= self.cfg.planner_blocks
    }

    fn motion_done(&self) -> bool {
        self.exec.is_none() && self.queue.is_empty()
    }

    /// The protocol main loop: resolve a waiting line, then pull characters and execute lines.
    pub(super) fn main_loop(&mut self) {
        loop {
            match self.pending.clone() {
                Some(Pending::Room(b, r)) => {
                    if self.planner_full() {
                        return;
                    }
                    self.queue.push_back(b);
                    self.pending = None;
                    self.send_reply(r);
                }
                Some(Pending::Sync {
                    dwell_s,
                    end_program,
                    reply,
                }) => {
                    if !self.motion_done() || self.hold.is_some() {
                        return;
                    }
                    if end_program {
                        let pos = self.rest_pos;
                        self.modal = Modal::default();
                        self.target = pos;
                    }
                    if dwell_s > 0.0 {
                        self.pending = Some(Pending::Until(
                            self.t + dwell_s / self.cfg.motion_speedup,
                            reply,
                        ));
                        return;
                    }
                    self.pending = None;
                    self.send_reply(reply);
                }
                Some(Pending::Until(..)) => return,
                None => {}
            }
            let Some(c) = self.rx.pop_front() else { return };
            self.take_char(c);
        }
    }

    /// The planner block for a move from where queued motion ends to `target` under the modes `m`,
    /// or `None` for a move too short to plan; a planned move sets the direction for the next
    /// junction.
    pub(super) fn plan_block(&mut self, target: [f64; 2], m: &Modal) -> Option<Block> {
        let from = self
            .queue
            .back()
            .map(|b| b.to)
            .or(self.exec.map(|e| e.block.to))
            .unwrap_or(self.rest_pos);
        let d = [target[0] - from[0], target[1] - from[1]];
        let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
        if len > 1e-9 {
            let max_rate = self.setting(110).min(self.setting(111)).max(1.0);
            let feed = if m.rapid {
                max_rate
            } else {
                m.feed_mm_min.min(max_rate)
            };
            let dir = [d[0] / len, d[1] / len];
            let accel = self.setting(120).max(1.0);
            let max_entry = self
                .last_dir
                .map_or(0.0, |p| junction_speed_mm_s(p, dir, accel));
            self.last_dir = Some(dir);
            Some(Block {
                from,
                to: target,
                nominal_mm_s: feed / 60.0,
                max_entry_mm_s: max_entry,
                rapid: m.rapid,
                spindle: m.spindle,
            })
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::machine::grbl_sim::tests::talk;
    use crate::machine::grbl_sim::{Grbl, SimConfig, SimState};

    #[test]
    fn motion_time_follows_feed() {
        let mut g = Grbl::new(SimConfig::default());
        let _ = talk(&mut g, 0.0, "G1 X100 F3000\n", 0.1);
        assert_eq!(g.state(), SimState::Run);
        // 100 mm at 50 mm/s with 1000 mm/s2: 2.05 s.
        g.advance(2.0);
        assert_eq!(g.state(), SimState::Run);
        g.advance(2.2);
        assert_eq!(g.state(), SimState::Idle);
        assert!((g.position_mm()[0] - 100.0).abs() < 1e-9);
    }

    #[test]
    fn dwell_and_m5_wait_for_motion() {
        let mut g = Grbl::new(SimConfig::default());
        let out = talk(&mut g, 0.0, "M4 S100\nG1 X100 F3000\nM5\n", 1.0);
        // M4 (sync on idle machine) and G1 answered, M5 waits for the 2 s move.
        assert_eq!(out.matches("ok").count(), 3 - 1, "{out}");
        g.advance(2.5);
        let mut o = Vec::new();
        g.host_read(2.5, &mut o);
        assert_eq!(String::from_utf8_lossy(&o), "ok\r\n");
    }
}
