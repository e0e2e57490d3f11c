//! The planner: blocks in whole steps and their timing (GRBL's junction-deviation planner),
//! starting and finishing pieces of motion, and the protocol main loop that feeds parsed lines in.

use crate::machine::grbl_sim::profile::Profile;
use crate::machine::grbl_sim::{Block, Exec, Grbl, Modal, Motion, Pending};
use crate::machine::motion::{PlanBlock, junction_speed_mm_s, plan_speeds};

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
            self.finish_piece(e);
        }
        if let Some(Pending::Until(u, r)) = &self.pending
            && *u <= t
            && !self.stalled
        {
            let r = *r;
            self.pending = None;
            self.send_reply(r);
        }
    }

    /// A piece of motion has run to its end.
    fn finish_piece(&mut self, e: Exec) {
        self.exec = None;
        self.log_piece(&e, e.t_end);
        self.rest_pos = e.block.to;
        self.last_motion_end_s = e.t_end;
        if e.ends_block {
            self.stats.blocks_done += 1;
        }
        if self.hold {
            self.v_current = 0.0;
            if self.decel.is_empty() {
                // Hold complete: the first line not done is the rest of this block, or the next.
                self.stats.stopped_at_line =
                    Some(self.queue.front().map_or(e.block.line, |b| b.line));
                if self.queue.is_empty() {
                    self.last_dir = None;
                }
            }
        } else {
            self.v_current = e.profile.v_exit();
            if self.queue.is_empty() {
                self.v_current = 0.0;
                self.last_dir = None;
            }
        }
    }

    pub(super) fn start_motion(&mut self) {
        if self.exec.is_some() || self.stalled {
            return;
        }
        let accel = self.setting(120).max(1.0);
        let speedup = self.cfg.motion_speedup;
        if self.hold {
            // A hold runs only the deceleration it planned, then waits for cycle start.
            if let Some((b, v0, v1, ends)) = self.decel.pop_front() {
                let p = Profile::new(b.len(), v0, v0, v1, accel);
                self.exec = Some(Exec::new(b, p, self.t, speedup, ends));
            }
            return;
        }
        if self.queue.is_empty() {
            return;
        }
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
        let p = Profile::new(b.len(), v0, b.nominal_mm_s, v1, accel);
        // The planner waited for this block: that wait was starvation (see `account_time`).
        if self.starve_armed {
            self.stats.starved_s += self.gap_s;
            self.stats.planner_empty_s += self.empty_gap_s;
        }
        self.forget_gap();
        self.starve_armed = true;
        self.first_motion_s.get_or_insert(self.t);
        self.exec = Some(Exec::new(b, p, self.t, speedup, true));
    }

    /// Blocks in the planner buffer: the running one, those a hold decelerates through, the queue.
    pub(super) fn blocks_in_planner(&self) -> usize {
        usize::from(self.exec.is_some()) + self.decel.len() + self.queue.len()
    }

    fn planner_full(&self) -> bool {
        self.blocks_in_planner() >= self.cfg.planner_blocks
    }

    pub(super) fn motion_done(&self) -> bool {
        self.exec.is_none() && self.queue.is_empty()
    }

    /// The protocol main loop: resolve a waiting line, then pull characters and execute lines.
    pub(super) fn main_loop(&mut self) {
        loop {
            if self.stalled {
                return;
            }
            if matches!(self.pending, Some(Pending::Room(..))) && !self.queue_pending_blocks() {
                return;
            }
            match &mut self.pending {
                Some(Pending::Sync {
                    dwell_s,
                    end_program,
                    reply,
                }) => {
                    let (dwell_s, end_program, reply) = (*dwell_s, *end_program, *reply);
                    if !self.motion_done() || self.hold {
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
                Some(Pending::Room(..)) | None => {}
            }
            let Some(c) = self.rx.pop_front() else { return };
            self.take_char(c);
        }
    }

    /// Queue the waiting line's blocks while the planner has room; its reply goes out as soon as
    /// the last one is queued, even if that filled the planner (GRBL answers right after
    /// `plan_buffer_line`; an arc's `ok` waits for its last chord). Returns whether the line is done.
    fn queue_pending_blocks(&mut self) -> bool {
        loop {
            let Some(Pending::Room(blocks, reply)) = &mut self.pending else {
                return true;
            };
            if blocks.is_empty() {
                let r = *reply;
                self.pending = None;
                self.send_reply(r);
                return true;
            }
            if self.planner_full() {
                return false;
            }
            if let Some(Pending::Room(blocks, _)) = &mut self.pending
                && let Some(b) = blocks.pop_front()
            {
                self.queue.push_back(b);
            }
        }
    }

    /// Steps per mm of X and Y (`$100`, `$101`).
    fn steps_per_mm(&self) -> [f64; 2] {
        [self.setting(100).max(1e-3), self.setting(101).max(1e-3)]
    }

    /// Put the planner where the machine rests, in whole steps (after a reset, alarm or homing),
    /// as GRBL syncs its planner position to the step counters. The machine position itself is
    /// left where motion stopped (a hold may stop between steps here, never on the real board).
    pub(super) fn sync_planner(&mut self) {
        let spm = self.steps_per_mm();
        self.pl_steps = [
            (self.rest_pos[0] * spm[0]).round() as i64,
            (self.rest_pos[1] * spm[1]).round() as i64,
        ];
    }

    /// The planner block for program line `line`, a move from where queued motion ends to
    /// `target` under the modes `m`, both rounded to whole steps; `None` for a move of zero steps,
    /// which GRBL drops. A planned move sets the direction for the next junction.
    pub(super) fn plan_block(&mut self, target: [f64; 2], m: &Modal, line: u64) -> Option<Block> {
        let spm = self.steps_per_mm();
        let steps = [
            (target[0] * spm[0]).round() as i64,
            (target[1] * spm[1]).round() as i64,
        ];
        if steps == self.pl_steps {
            self.stats.zero_step_moves += 1;
            return None;
        }
        let from = [
            self.pl_steps[0] as f64 / spm[0],
            self.pl_steps[1] as f64 / spm[1],
        ];
        let to = [steps[0] as f64 / spm[0], steps[1] as f64 / spm[1]];
        self.pl_steps = steps;
        let d = [to[0] - from[0], to[1] - from[1]];
        let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
        let rapid = m.motion == Motion::Rapid;
        let max_rate = self.setting(110).min(self.setting(111)).max(1.0);
        let feed = if rapid {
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
            to,
            nominal_mm_s: feed / 60.0,
            max_entry_mm_s: max_entry,
            rapid,
            spindle: m.spindle,
            line,
        })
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

    #[test]
    fn zero_step_moves_are_dropped_but_answered() {
        // 80 steps/mm: 0.004 mm is 0.32 steps (dropped), 0.007 mm rounds to one step.
        let mut g = Grbl::new(SimConfig::default());
        let out = talk(&mut g, 0.0, "G1 F3000\nG1 X0.004\nG1 Y0.004\n", 0.5);
        assert_eq!(out.matches("ok").count(), 3, "{out}");
        let s = g.stats();
        assert_eq!((s.zero_step_moves, s.blocks_done), (2, 0));
        assert_eq!(g.state(), SimState::Idle);
        // The parser keeps the exact target: the next 0.003 mm reaches 0.007 mm, one step.
        let _ = talk(&mut g, 0.5, "G1 X0.007\n", 1.0);
        assert_eq!(g.stats().blocks_done, 1);
        assert_eq!(g.position_mm(), [0.0125, 0.0]);
        // Incremental moves too: 0.006 then 0.006 mm is one step, not zero twice.
        let _ = talk(&mut g, 1.0, "G91 G1 X0.006\nX0.006\nG90\n", 1.5);
        assert_eq!(g.position_mm(), [0.025, 0.0]);
        assert_eq!(g.stats().zero_step_moves, 3);
    }
}
