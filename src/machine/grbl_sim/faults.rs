//! Fault injection as the simulator acts on [`Faults`]: the dropped link, the error or alarm at a
//! program line, the lost or garbled reply, and the stall before an `ok`.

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

    /// The fault due after program line `n` ran: a stall before its reply.
    pub(super) fn fault_after_line(&mut self, f: &Faults, n: u64) {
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
