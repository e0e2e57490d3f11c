//! Stopping safely: feed hold, wait for the hold to complete and soft reset (laser off) on an
//! error, alarm, Ctrl-C or lost link; the laser-off tail after a file that leaves it on; the
//! error message with the last acknowledged line and the `--from-line` to resume from.

use std::time::{Duration, Instant};

use crate::machine::stream::modal::ModalTracker;
use crate::machine::stream::{
    BoardInfo, Link, MachineState, Program, ProgramLine, Reply, Run, SendOptions, Status, Stop,
    alarm_meaning, parse_reply,
};
use crate::{Error, Result};

impl Link<'_> {
    /// A file that ends with the laser enabled (M3 burns at rest) is finished off here with
    /// `M5 S0` (stopping safely if that fails); returns the warning to report, if any.
    pub(super) fn laser_off_at_end(
        &mut self,
        program: &Program,
        info: &BoardInfo,
        opts: &SendOptions,
    ) -> Result<Option<String>> {
        let mut modal = ModalTracker::default();
        for l in &program.lines {
            modal.apply(&l.text);
        }
        if modal.spindle == 5 {
            return Ok(None);
        }
        let off = Program {
            lines: vec![ProgramLine {
                number: 0,
                text: "M5S0".into(),
            }],
        };
        let quiet = SendOptions {
            progress: false,
            ..opts.clone()
        };
        let mut tail = Run::new(&off, info, &quiet, false);
        if let Err(stop) = tail.stream(self) {
            return Err(self.stop_safely(stop, None, opts));
        }
        Ok(Some(format!(
            "the file ends with M{} still on; buoyant sent M5 S0 to turn the laser off",
            modal.spindle
        )))
    }

    /// Feed hold, wait for the hold to complete, soft reset (laser off); build the error to return.
    pub(super) fn stop_safely(
        &mut self,
        stop: Stop,
        run: Option<(&Run, Option<usize>)>,
        opts: &SendOptions,
    ) -> Error {
        if let Some((r, _)) = &run {
            r.bar.abandon();
        }
        let hold = !matches!(stop, Stop::Alarm(..) | Stop::Lost(_));
        let mut reset_ok = false;
        if self.lost.is_none() {
            if hold && self.send(b"!").is_ok() {
                self.wait_hold_complete();
            }
            if self.send(&[0x18]).is_ok() {
                reset_ok = self
                    .wait_for(opts.connect_timeout, "the banner", |r| {
                        matches!(r, Reply::Banner(_))
                    })
                    .is_ok();
            }
        }
        let safety = self.safety_note(reset_ok, hold);
        let mut msg = format!("{}; {safety}", stop.reason());
        if let Some((r, resume)) = run {
            msg += &resume_hint(r, resume);
        }
        Error::Stream(msg)
    }

    /// Poll status (20 Hz, at most 10 s) until the feed hold has completed or GRBL stopped anyway.
    fn wait_hold_complete(&mut self) {
        let deadline = Instant::now() + Duration::from_secs(10);
        let mut last_poll = Instant::now() - Duration::from_secs(1);
        while Instant::now() < deadline {
            if last_poll.elapsed() >= Duration::from_millis(50) {
                if self.send(b"?").is_err() {
                    break;
                }
                last_poll = Instant::now();
            }
            match self.line(Duration::from_millis(50)) {
                Ok(Some(l)) => {
                    if let Some(Reply::Status(s)) = parse_reply(&l)
                        && held(&s)
                    {
                        break;
                    }
                }
                Ok(None) => {}
                Err(_) => break,
            }
        }
    }

    /// What the user must know about the laser after the stop.
    fn safety_note(&self, reset_ok: bool, hold: bool) -> String {
        if reset_ok && hold {
            "GRBL was held and reset: the laser is off".to_string()
        } else if reset_ok {
            "GRBL was reset: the laser is off".to_string()
        } else if self.lost.is_some() {
            "the link is gone, so buoyant could not reset GRBL: check that the laser is off and \
             switch the machine off if in doubt"
                .to_string()
        } else {
            "GRBL did not confirm the reset: check that the laser is off".to_string()
        }
    }
}

/// Whether a status says motion has stopped: hold complete, idle, alarm, check or door parked.
fn held(s: &Status) -> bool {
    matches!(
        s.state,
        MachineState::Hold(0)
            | MachineState::Idle
            | MachineState::Alarm
            | MachineState::Check
            | MachineState::Door(0)
    )
}

/// The last acknowledged line of `r` and, if known, the `--from-line` to resume from.
fn resume_hint(r: &Run, resume: Option<usize>) -> String {
    let mut msg = String::new();
    match r.last_acked_line() {
        Some((n, t)) => msg += &format!(".\nlast acknowledged line: {n} ({t})"),
        None => msg += ".\nno line was acknowledged",
    }
    if let Some(n) = resume {
        msg += &format!(
            ".\nto resume, fix the cause and run the same command with --from-line {n} \
             (lines GRBL had queued but not run are sent again)"
        );
    }
    msg
}

impl Stop {
    /// Why the run stopped, in words.
    fn reason(&self) -> String {
        match self {
            Stop::Error(e) => format!("GRBL rejected {e}"),
            Stop::Alarm(c, at) => {
                let place = at
                    .as_ref()
                    .map_or(String::new(), |(n, t)| format!(" at line {n} ({t})"));
                if *c == 0 {
                    "GRBL entered the alarm state".to_string()
                } else {
                    format!("GRBL raised ALARM:{c}{place}: {}", alarm_meaning(*c))
                }
            }
            Stop::Interrupted => "interrupted (Ctrl-C)".to_string(),
            Stop::Lost(m) => format!("lost the serial link ({m})"),
            Stop::Garbled(l) => format!(
                "unreadable reply from GRBL '{}': the link is unreliable",
                l.escape_debug()
            ),
            Stop::Silent(m) => m.clone(),
            Stop::Reset => {
                "GRBL reset itself unexpectedly (power dip, or another program sent a reset)".into()
            }
        }
    }
}

impl Run<'_> {
    /// The first file line that may not have run: acknowledged lines still in the planner are
    /// flushed by the reset, so step back over as many as the last status said were queued.
    pub(super) fn resume_line(&self) -> Option<usize> {
        let queued = match &self.last_status {
            Some((
                _,
                Status {
                    buffer: Some((free, _)),
                    ..
                },
            )) => self.planner_blocks.saturating_sub(*free) as usize,
            _ => self.planner_blocks as usize,
        };
        let hist: Vec<usize> = self
            .acked_history
            .iter()
            .copied()
            .filter(|&n| n > 0)
            .collect();
        if hist.is_empty() {
            return self.lines.iter().map(|l| l.number).find(|&n| n > 0);
        }
        let k = hist.len().saturating_sub(queued + 1);
        let back = hist[k];
        // Resume at the line after the last one known done (or at the oldest maybe-flushed one).
        if queued == 0 {
            self.lines
                .iter()
                .map(|l| l.number)
                .find(|&n| n > back)
                .or(Some(back))
        } else {
            Some(back)
        }
    }

    /// The newest acknowledged file line and its text.
    fn last_acked_line(&self) -> Option<(usize, &str)> {
        let n = *self.acked_history.back()?;
        self.lines
            .iter()
            .find(|l| l.number == n)
            .map(|l| (n, l.text.as_str()))
    }
}
