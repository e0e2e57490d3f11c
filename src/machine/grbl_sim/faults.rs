//! Fault injection as the simulator acts on [`Faults`]: the dropped link, the error or alarm at a
//! program line, the lost or garbled reply, the stall before an `ok`, and the stall for good.

use crate::machine::grbl_sim::{Faults, Grbl, Pending, Reply};

impl Grbl {
    /// Drop the link once the host has sent the configured number of bytes: replies still on the
    /// wire are lost with it. Returns whether the link is now down.
    pub(super) fn drop_link_due(&mut self) -> bool {
        if let Some(n) = self.cfg.faults.drop_link_after_bytes
            && self.stats.bytes_received >= n
        {
            self.link_up = false;
            self.stats.link_dropped = true;
            self.wire_out.clear();
            return true;
        }
        false
    }

    /// The faults due before program line `n` runs: an injected error or alarm answers the line
    /// instead (`None`); otherwise the reply the line will get.
    pub(super) fn fault_before_line(&mut self, f: &Faults, n: u64) -> Option<Reply> {
        if let Some((l, code)) = f.error_at_line
            && l == n
        {
            self.send_error(code);
            return None;
        }
        if let Some((l, code)) = f.alarm_at_line
            && l == n
        {
            self.raise_alarm(code);
            return None;
        }
        let reply = if f.lose_ok_at_line == Some(n) {
            Reply::Lost
        } else if f.garble_reply_at_line == Some(n) {
            Reply::Garbled
        } else {
            Reply::Ok
        };
        Some(reply)
    }

    /// The fault due after program line `n` ran: a stall before its reply, or a stall for good.
    pub(super) fn fault_after_line(&mut self, f: &Faults, n: u64) {
        if f.stall_at_line == Some(n) {
            self.stalled = true;
            if self.pending.is_none() {
                // The ok already went out; take it back from the wire.
                self.unsend_ok();
            }
            return;
        }
        if let Some((l, secs)) = f.delay_ok
            && l == n
        {
            // The board stalls before answering: nothing else is read meanwhile.
            let r = match self.pending.take() {
                Some(Pending::Room(b, r)) => {
                    self.queue.extend(b);
                    r
                }
                Some(Pending::Sync { reply, .. }) | Some(Pending::Until(_, reply)) => reply,
                None => {
                    // The ok already went out; take it back from the wire.
                    self.unsend_ok();
                    Reply::Ok
                }
            };
            self.pending = Some(Pending::Until(self.t + secs, r));
        }
    }

    fn unsend_ok(&mut self) {
        let n = self.wire_out.len();
        if n >= 4 {
            let tail: Vec<u8> = self.wire_out.iter().skip(n - 4).map(|&(_, b)| b).collect();
            if tail == b"ok\r\n" {
                self.wire_out.truncate(n - 4);
                self.stats.oks -= 1;
                self.wire_out_last = self.wire_out.back().map_or(self.t, |&(t, _)| t);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::machine::grbl_sim::{Grbl, SimConfig, tests::talk};

    #[test]
    fn a_stall_reports_idle_with_blocks_left_and_nothing_moves() {
        let mut cfg = SimConfig::default();
        cfg.settings.insert(10, 3.0);
        cfg.faults.stall_at_line = Some(3);
        let mut g = Grbl::new(cfg);
        let lines = "G1 X10 F600\nG1 X20\nG1 X30\nG1 X40\n";
        let out = talk(&mut g, 0.0, lines, 100.0);
        // Two oks: the third line and the fourth are never answered.
        assert_eq!(out.matches("ok").count(), 2, "{out}");
        let at = g.position_mm();
        let out = talk(&mut g, 100.0, "?", 200.0);
        assert!(out.contains("<Idle|"), "{out}");
        let free: usize = out
            .split("Bf:")
            .nth(1)
            .and_then(|r| r.split(',').next())
            .and_then(|n| n.parse().ok())
            .unwrap();
        assert!(free < g.config().planner_blocks, "{out}");
        assert_eq!(g.position_mm(), at);
        // A soft reset ends it.
        let out = talk(&mut g, 200.0, "\u{18}", 300.0);
        assert!(out.contains("Grbl 1.1h"), "{out}");
        let out = talk(&mut g, 300.0, "G1 X0 F600\n", 400.0);
        assert!(out.contains("ok"), "{out}");
    }
}
