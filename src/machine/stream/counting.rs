//! Character counting inside GRBL's receive buffer: the streaming loop of one pass over the
//! program (cutting, the laser-off tail, or check mode), and the answers it matches to lines.

use std::collections::VecDeque;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use crate::machine::stream::progress::new_bar;
use crate::machine::stream::{
    BoardInfo, LineError, Link, MachineState, OnError, Program, Protocol, Reply, Run, SendOptions,
    Stop, alarm_meaning, error_meaning, parse_reply,
};

/// Whether the Ctrl-C flag (if any) is set.
fn interrupted(opts: &SendOptions) -> bool {
    opts.interrupt
        .as_ref()
        .is_some_and(|f| f.load(Ordering::SeqCst))
}

impl<'p> Run<'p> {
    /// A pass over `program` for the board `info`; `check` when GRBL is in check mode.
    pub(super) fn new(
        program: &'p Program,
        info: &BoardInfo,
        opts: &'p SendOptions,
        check: bool,
    ) -> Self {
        let bar = new_bar(program.lines.len() as u64, check, opts.progress);
        let now = Instant::now();
        Run {
            lines: &program.lines,
            check,
            // The board's ring buffer holds one byte less than its size.
            limit: info.rx_buffer.saturating_sub(1).max(1),
            planner_blocks: info.planner_blocks,
            opts,
            next: 0,
            inflight: VecDeque::new(),
            inflight_bytes: 0,
            acked: 0,
            settings: info.settings.clone(),
            error_index: None,
            rejected: vec![false; program.lines.len()],
            last_ack_at: now,
            last_status: None,
            still_since: None,
            last_poll: now - opts.status_interval,
            started: now,
            stream_s: 0.0,
            bytes_sent: 0,
            errors: Vec::new(),
            bar,
        }
    }
}

impl Run<'_> {
    /// Send every line and wait until all are answered and the machine is idle again.
    pub(super) fn stream(&mut self, link: &mut Link) -> std::result::Result<(), Stop> {
        let mut done_at: Option<Instant> = None;
        loop {
            if interrupted(self.opts) {
                return Err(Stop::Interrupted);
            }
            self.send_what_fits(link)?;
            let now = Instant::now();
            self.poll_status(link, now)?;
            if self.finished(&mut done_at, now) {
                self.bar.finish_and_clear();
                return Ok(());
            }
            self.check_timeouts()?;
            let wait = self
                .opts
                .status_interval
                .saturating_sub(now.duration_since(self.last_poll));
            let Some(line) = link.line(wait.max(Duration::from_millis(1)))? else {
                continue;
            };
            let Some(reply) = parse_reply(&line) else {
                continue;
            };
            self.on_reply(&line, reply)?;
        }
    }

    /// Send the next lines while they fit into GRBL's receive buffer.
    fn send_what_fits(&mut self, link: &mut Link) -> std::result::Result<(), Stop> {
        let total = self.lines.len();
        while self.next < total {
            let l = &self.lines[self.next];
            let len = l.text.len() + 1;
            let system = l.text.starts_with('$');
            let fits = match self.opts.protocol {
                _ if system => self.inflight.is_empty(),
                Protocol::SendResponse => self.inflight.is_empty(),
                Protocol::CharacterCounting => {
                    self.inflight.is_empty() || self.inflight_bytes + len <= self.limit
                }
            };
            // A `$` line waits alone, and nothing follows it until it is answered.
            if !fits
                || self
                    .inflight
                    .front()
                    .is_some_and(|&(i, _)| self.lines[i].text.starts_with('$'))
            {
                break;
            }
            let mut bytes = Vec::with_capacity(len);
            bytes.extend_from_slice(l.text.as_bytes());
            bytes.push(b'\n');
            link.send(&bytes)?;
            self.bytes_sent += len as u64;
            self.inflight.push_back((self.next, len));
            self.inflight_bytes += len;
            self.next += 1;
        }
        Ok(())
    }

    /// Finished when everything is answered and the machine is idle again (by a status report
    /// newer than the last answer, first seen at `done_at`).
    fn finished(&mut self, done_at: &mut Option<Instant>, now: Instant) -> bool {
        if self.next == self.lines.len() && self.inflight.is_empty() {
            let t = *done_at.get_or_insert_with(|| {
                self.stream_s = self.started.elapsed().as_secs_f64();
                now
            });
            if let Some((at, s)) = &self.last_status
                && *at > t
                && matches!(s.state, MachineState::Idle | MachineState::Check)
            {
                return true;
            }
        }
        false
    }

    /// Act on one reply `line` (parsed as `reply`).
    fn on_reply(&mut self, line: &str, reply: Reply) -> std::result::Result<(), Stop> {
        match reply {
            Reply::Ok | Reply::Error(_) => self.on_answer(line, reply)?,
            Reply::Alarm(c) => {
                let at = self
                    .inflight
                    .front()
                    .map(|&(i, _)| (self.lines[i].number, self.lines[i].text.clone()));
                return Err(Stop::Alarm(c, at));
            }
            Reply::Status(s) => {
                self.bar.set_message(s.state.name());
                if s.state == MachineState::Alarm {
                    return Err(Stop::Alarm(0, None));
                }
                let now = Instant::now();
                self.note_stillness(&s, now);
                self.last_status = Some((now, s));
            }
            Reply::Banner(_) => return Err(Stop::Reset),
            Reply::Feedback(_) | Reply::Setting(..) => {}
            Reply::Unknown(u) => return Err(Stop::Garbled(u)),
        }
        Ok(())
    }

    /// `ok` or `error:N` for the oldest line in flight: free its bytes, and record the error.
    fn on_answer(&mut self, line: &str, reply: Reply) -> std::result::Result<(), Stop> {
        let Some((i, len)) = self.inflight.pop_front() else {
            return Err(Stop::Garbled(format!(
                "an answer '{line}' for no line sent"
            )));
        };
        self.inflight_bytes -= len;
        self.acked += 1;
        self.last_ack_at = Instant::now();
        let number = self.lines[i].number;
        self.bar.inc(1);
        if let Reply::Error(code) = reply {
            self.rejected[i] = true;
            let e = LineError {
                line: number,
                text: self.lines[i].text.clone(),
                code,
                meaning: error_meaning(code).into(),
            };
            if self.check || self.opts.on_error == OnError::Continue {
                if !self.check {
                    self.bar.suspend(|| eprintln!("warning: {e}"));
                }
                self.errors.push(e);
            } else {
                self.error_index = Some(i);
                return Err(Stop::Error(e));
            }
        }
        Ok(())
    }
}

impl Link<'_> {
    /// Run the program in check mode; returns the errors with their lines.
    pub(super) fn check_run(
        &mut self,
        program: &Program,
        info: &BoardInfo,
        opts: &SendOptions,
    ) -> std::result::Result<Vec<LineError>, Stop> {
        self.send(b"$C\n")?;
        let r = self.wait_for(opts.connect_timeout, "check mode ($C)", |r| {
            matches!(r, Reply::Ok | Reply::Error(_))
        })?;
        if let Some(Reply::Error(c)) = r.last() {
            return Err(Stop::Error(LineError {
                line: 0,
                text: "$C".into(),
                code: *c,
                meaning: error_meaning(*c).into(),
            }));
        }
        let mut run = Run::new(program, info, opts, true);
        let res = run.stream(self);
        let mut errors = std::mem::take(&mut run.errors);
        match res {
            Ok(()) => {}
            Err(Stop::Alarm(c, at)) => {
                let (line, text) = at.unwrap_or((0, String::new()));
                errors.push(LineError {
                    line,
                    text,
                    code: c,
                    meaning: format!("ALARM:{c}: {}", alarm_meaning(c)),
                });
                // An alarm leaves GRBL locked; a reset ends check mode and the alarm keeps it locked.
                self.send(&[0x18])?;
                let _ = self.wait_for(opts.connect_timeout, "the banner", |r| {
                    matches!(r, Reply::Banner(_))
                });
                return Ok(errors);
            }
            Err(s) => return Err(s),
        }
        // Leaving check mode resets GRBL.
        self.send(b"$C\n")?;
        self.wait_for(opts.connect_timeout, "the reset after check mode", |r| {
            matches!(r, Reply::Banner(_))
        })?;
        Ok(errors)
    }
}
