//! The line protocol: the serial interrupt (receive buffer, realtime characters), the line buffer
//! and its comments, replies, `$` system commands and status reports.

use crate::machine::grbl_sim::{Grbl, Motion, Reply, SimState};

/// GRBL's line buffer (characters, including the terminator).
const LINE_BUFFER_SIZE: usize = 80;

fn word_num(v: f64) -> String {
    format!("{v:.3}")
}

impl Grbl {
    pub(super) fn reply_text(&mut self, text: &str) {
        self.reply_bytes(text.as_bytes());
    }

    fn reply_bytes(&mut self, bytes: &[u8]) {
        if !self.link_up {
            return;
        }
        let bt = self.byte_time();
        let mut t = self.wire_out_last.max(self.t);
        for &b in bytes {
            t += bt;
            self.wire_out.push_back((t, b));
        }
        self.wire_out_last = t;
    }

    pub(super) fn send_reply(&mut self, r: Reply) {
        match r {
            Reply::Ok => {
                self.stats.oks += 1;
                self.reply_text("ok\r\n");
            }
            Reply::Lost => {}
            Reply::Garbled => self.reply_bytes(b"o\xffk%\r\n"),
        }
    }

    pub(super) fn send_error(&mut self, code: u32) {
        self.stats.errors += 1;
        self.reply_text(&format!("error:{code}\r\n"));
    }

    /// The serial interrupt: realtime characters act at once, others go to the receive buffer.
    pub(super) fn receive_byte(&mut self, b: u8) {
        if !self.link_up {
            return;
        }
        self.stats.bytes_received += 1;
        if self.drop_link_due() {
            return;
        }
        match b {
            b'?' => self.status_report(),
            b'!' => self.feed_hold(),
            b'~' => self.cycle_start(),
            0x18 => self.soft_reset(),
            0x80..=0xff => {} // overrides and other extended realtime commands: accepted, no effect
            _ => {
                if self.rx.len() + 1 < self.cfg.rx_buffer_bytes {
                    self.rx.push_back(b);
                    self.stats.rx_max_used = self.stats.rx_max_used.max(self.rx.len());
                } else {
                    self.stats.rx_overflow_bytes += 1;
                }
            }
        }
    }

    fn status_report(&mut self) {
        let state = match self.state() {
            SimState::Idle => "Idle".to_string(),
            SimState::Run => "Run".to_string(),
            SimState::Hold(done) => format!("Hold:{}", if done { 0 } else { 1 }),
            SimState::Alarm => "Alarm".to_string(),
            SimState::Check => "Check".to_string(),
        };
        let p = self.position_mm();
        let mask = self.setting(10) as u32;
        let pos_key = if mask & 1 != 0 { "MPos" } else { "WPos" };
        let mut s = format!(
            "<{state}|{pos_key}:{},{},0.000",
            word_num(p[0]),
            word_num(p[1])
        );
        if mask & 2 != 0 {
            let used = self.blocks_in_planner();
            let free_blocks = self.cfg.planner_blocks.saturating_sub(used);
            let free_rx = self.cfg.rx_buffer_bytes - 1 - self.rx.len();
            s += &format!("|Bf:{free_blocks},{free_rx}");
        }
        let (feed, sp) = match &self.exec {
            Some(e) => (
                e.block.nominal_mm_s * 60.0,
                if self.laser_on() {
                    e.block.spindle.s
                } else {
                    0.0
                },
            ),
            None => (
                0.0,
                if self.laser_on() {
                    self.modal.spindle.s
                } else {
                    0.0
                },
            ),
        };
        s += &format!("|FS:{},{}", feed.round(), sp.round());
        // GRBL adds overrides and the work offset only every few reports.
        if self.status_count.is_multiple_of(10) {
            s += "|Ov:100,100,100";
        } else if self.status_count % 10 == 1 {
            s += "|WCO:0.000,0.000,0.000";
        }
        self.status_count += 1;
        s += ">\r\n";
        self.reply_text(&s);
    }

    pub(super) fn take_char(&mut self, c: u8) {
        if c == b'\n' || c == b'\r' {
            let line = std::mem::take(&mut self.line);
            let overflow = std::mem::replace(&mut self.line_overflow, false);
            self.in_paren = false;
            self.in_semicolon = false;
            if overflow {
                self.count_program_line(&line);
                self.send_error(11);
            } else if line.is_empty() {
                // Empty and comment-only lines are answered for syncing purposes.
                self.send_reply(Reply::Ok);
            } else {
                self.execute_line(&String::from_utf8_lossy(&line));
            }
            return;
        }
        if self.in_paren {
            if c == b')' {
                self.in_paren = false;
            }
            return;
        }
        if self.in_semicolon {
            return;
        }
        match c {
            b'(' => self.in_paren = true,
            b';' => self.in_semicolon = true,
            b' ' | b'\t' => {}
            _ if c < 0x20 || c == 0x7f => {}
            _ => {
                if self.line.len() >= LINE_BUFFER_SIZE - 1 {
                    self.line_overflow = true;
                } else {
                    self.line.push(c.to_ascii_uppercase());
                }
            }
        }
    }

    fn count_program_line(&mut self, line: &[u8]) {
        if line.first() != Some(&b'$') {
            self.stats.program_lines += 1;
        }
    }

    fn execute_line(&mut self, line: &str) {
        if line.starts_with('$') {
            self.system_command(line);
            return;
        }
        self.stats.program_lines += 1;
        let n = self.stats.program_lines;
        if self.alarm.is_some() {
            self.send_error(9);
            return;
        }
        let f = self.cfg.faults.clone();
        let Some(reply) = self.fault_before_line(&f, n) else {
            return;
        };
        match self.gcode(line, n, reply) {
            Ok(()) => {}
            Err(code) => {
                self.send_error(code);
                return;
            }
        }
        self.fault_after_line(&f, n);
    }

    fn system_command(&mut self, line: &str) {
        let busy = matches!(self.state(), SimState::Run | SimState::Hold(_));
        match line {
            "$" => {
                self.reply_text(
                    "[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]\r\n",
                );
                self.send_reply(Reply::Ok);
            }
            "$$" => self.report_settings(busy),
            "$I" => {
                let text = format!(
                    "[VER:1.1h.20190825:]\r\n[OPT:V,{},{}]\r\n",
                    self.cfg.planner_blocks, self.cfg.rx_buffer_bytes
                );
                self.reply_text(&text);
                self.send_reply(Reply::Ok);
            }
            "$G" => self.report_modes(),
            "$#" => {
                self.reply_text("[G54:0.000,0.000,0.000]\r\n[G92:0.000,0.000,0.000]\r\n[TLO:0.000]\r\n[PRB:0.000,0.000,0.000:0]\r\n");
                self.send_reply(Reply::Ok);
            }
            "$N" => {
                self.reply_text("$N0=\r\n$N1=\r\n");
                self.send_reply(Reply::Ok);
            }
            "$C" => self.toggle_check_mode(),
            "$X" => {
                if self.alarm.take().is_some() {
                    self.reply_text("[MSG:Caution: Unlocked]\r\n");
                }
                self.send_reply(Reply::Ok);
            }
            "$H" => self.home(busy),
            _ => self.write_setting(line, busy),
        }
    }

    /// `$$`: the settings, not while moving.
    fn report_settings(&mut self, busy: bool) {
        if busy {
            return self.send_error(8);
        }
        let mut out = String::new();
        for (k, v) in &self.settings {
            let v = if v.fract() == 0.0 {
                format!("{}", *v as i64)
            } else {
                word_num(*v)
            };
            out += &format!("${k}={v}\r\n");
        }
        self.reply_text(&out);
        self.send_reply(Reply::Ok);
    }

    /// `$G`: the parser's modal state.
    fn report_modes(&mut self) {
        let m = &self.modal;
        let text = format!(
            "[GC:{} G54 G{} {} {} G94 M{} M{} T0 F{} S{}]\r\n",
            match m.motion {
                Motion::Rapid => "G0",
                Motion::Line => "G1",
                Motion::Cw => "G2",
                Motion::Ccw => "G3",
            },
            m.plane,
            if m.inches { "G20" } else { "G21" },
            if m.absolute { "G90" } else { "G91" },
            m.spindle.mode,
            m.coolant,
            m.feed_mm_min,
            m.spindle.s
        );
        self.reply_text(&text);
        self.send_reply(Reply::Ok);
    }

    /// `$C`: check mode on from idle; off again by a soft reset that is not counted as one.
    fn toggle_check_mode(&mut self) {
        if self.check {
            self.reply_text("[MSG:Disabled]\r\n");
            self.send_reply(Reply::Ok);
            self.soft_reset();
            self.stats.resets -= 1;
        } else if self.state() != SimState::Idle {
            self.send_error(8);
        } else {
            self.check = true;
            self.reply_text("[MSG:Enabled]\r\n");
            self.send_reply(Reply::Ok);
        }
    }

    /// `$H`: homing (if enabled by $22) clears an alarm and puts the machine at 0,0 at once.
    fn home(&mut self, busy: bool) {
        if self.setting(22) == 0.0 {
            return self.send_error(5);
        }
        if busy {
            return self.send_error(8);
        }
        self.alarm = None;
        self.rest_pos = [0.0, 0.0];
        self.target = [0.0, 0.0];
        self.sync_planner();
        self.send_reply(Reply::Ok);
    }

    /// `$N=V`: write a setting (not while moving); anything else is an unknown command.
    fn write_setting(&mut self, line: &str, busy: bool) {
        if let Some((k, v)) = line[1..].split_once('=')
            && let Ok(k) = k.parse::<u16>()
        {
            if busy {
                return self.send_error(8);
            }
            match v.parse::<f64>() {
                Ok(v) if v >= 0.0 => {
                    self.settings.insert(k, v);
                    self.send_reply(Reply::Ok)
                }
                Ok(_) => self.send_error(4),
                Err(_) => self.send_error(2),
            }
        } else {
            self.send_error(3);
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::machine::grbl_sim::tests::talk;
    use crate::machine::grbl_sim::{BANNER, Grbl, SimConfig, SimState};

    #[test]
    fn banner_settings_and_info() {
        let mut g = Grbl::new(SimConfig::default());
        let out = talk(&mut g, 0.0, "$$\n$I\n", 1.0);
        assert!(out.contains(BANNER), "{out}");
        assert!(out.contains("$32=1") && out.contains("$30=1000"), "{out}");
        assert!(out.contains("[OPT:V,15,128]"), "{out}");
        assert_eq!(out.matches("ok\r\n").count(), 2);
    }

    #[test]
    fn overflow_drops_bytes_and_counts() {
        let mut g = Grbl::new(SimConfig::default());
        // Slow moves fill the planner; then 300 bytes of unread lines overflow the 127 usable bytes.
        let mut text = String::from("G1 F60\n");
        for i in 0..40 {
            text += &format!("G1 X{}\n", i + 1);
        }
        g.host_write(0.0, text.as_bytes());
        g.advance(0.5);
        assert!(g.stats().rx_overflow_bytes > 0);
        assert!(g.stats().rx_max_used <= 127);
    }

    #[test]
    fn check_mode_runs_nothing() {
        let mut g = Grbl::new(SimConfig::default());
        let out = talk(&mut g, 0.0, "$C\nG1 X10 F100\nG2 X20 R5\nG7\n$C\n", 1.0);
        assert_eq!(out.matches("ok").count(), 4, "arcs are checked too: {out}");
        assert!(
            out.contains("[MSG:Enabled]")
                && out.contains("error:20")
                && out.contains("[MSG:Disabled]")
        );
        assert_eq!(g.stats().blocks_done, 0);
        assert_eq!(g.state(), SimState::Idle);
    }
}
