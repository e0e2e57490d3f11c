//! Stopping safely: feed hold, wait for the hold to complete and soft reset (laser off) on an
//! error, alarm, Ctrl-C or lost link; the laser-off tail after a file that leaves it on; the
//! error message with the last acknowledged line and the `--from-line` to resume from.

use std::time::{Duration, Instant};

use crate::machine::stream::modal::ModalTracker;
use crate::machine::stream::resume::{Queued, resume_point, sure_blocks};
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
            machine: None,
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

    /// Feed hold, wait for the hold to complete, soft reset (laser off); build the error to return,
    /// with the line to resume from when a cutting `run` was stopped.
    pub(super) fn stop_safely(
        &mut self,
        stop: Stop,
        run: Option<&Run>,
        opts: &SendOptions,
    ) -> Error {
        if let Some(r) = &run {
            r.bar.abandon();
        }
        let hold = !matches!(stop, Stop::Alarm(..) | Stop::Lost(_) | Stop::Reset);
        let mut reset_ok = false;
        let mut held = Held::default();
        if self.lost.is_none() {
            if hold && self.send(b"!").is_ok() {
                held = self.wait_hold_complete();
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
        if let Some(r) = run {
            msg += &r.resume_hint(&held);
        }
        Error::Stream(msg)
    }

    /// Poll status (20 Hz, at most 10 s) until the feed hold has completed or GRBL stopped anyway;
    /// returns that status and how many line answers came before it.
    fn wait_hold_complete(&mut self) -> Held {
        let deadline = Instant::now() + Duration::from_secs(10);
        let mut last_poll = Instant::now() - Duration::from_secs(1);
        let mut out = Held::default();
        while Instant::now() < deadline {
            if last_poll.elapsed() >= Duration::from_millis(50) {
                if self.send(b"?").is_err() {
                    break;
                }
                last_poll = Instant::now();
            }
            match self.line(Duration::from_millis(50)) {
                Ok(Some(l)) => match parse_reply(&l) {
                    Some(Reply::Status(s)) if held(&s) => {
                        out.status = Some(s);
                        break;
                    }
                    Some(Reply::Ok) => out.answers += 1,
                    Some(Reply::Error(_)) => {
                        out.errors.push(out.answers);
                        out.answers += 1;
                    }
                    _ => {}
                },
                Ok(None) => {}
                Err(_) => break,
            }
        }
        out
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
    /// How many lines were answered once `held` is counted: answers come in the order lines
    /// were sent, so they are a prefix of the lines.
    fn answered(&self, held: &Held) -> usize {
        self.inflight
            .get(held.answers)
            .map_or(self.next, |&(i, _)| i)
    }

    /// The planner blocks GRBL still held, from a status taken with motion stopped by our hold.
    fn queued(&self, held: &Held) -> Queued {
        match &held.status {
            Some(Status {
                state: MachineState::Hold(0) | MachineState::Idle | MachineState::Door(0),
                buffer: Some((free, _)),
                ..
            }) => Queued::Reported(self.planner_blocks.saturating_sub(*free)),
            _ => Queued::Unknown,
        }
    }

    /// The last answered line and the `--from-line` to resume from (see [`resume`]).
    ///
    /// [`resume`]: crate::machine::stream::resume
    fn resume_hint(&self, held: &Held) -> String {
        let acked = self.answered(held);
        let mut msg = match acked.checked_sub(1).map(|i| &self.lines[i]) {
            Some(l) => format!(".\nlast acknowledged line: {} ({})", l.number, l.text),
            None => ".\nno line was acknowledged".to_string(),
        };
        if self.check {
            return msg;
        }
        let mut rejected = self.rejected.clone();
        for &k in &held.errors {
            if let Some(&(i, _)) = self.inflight.get(k) {
                rejected[i] = true;
            }
        }
        let blocks = sure_blocks(self.lines, &rejected, &self.settings);
        let point = resume_point(
            self.lines,
            &blocks,
            acked,
            self.queued(held),
            self.planner_blocks,
            self.limit,
        );
        // A rejected line never ran: never resume after it.
        let point = match (point, self.error_index) {
            (Some(p), Some(e)) if e < p.index => {
                resume_point(self.lines, &blocks, e, Queued::Reported(0), 0, 0)
            }
            (None, Some(e)) => resume_point(self.lines, &blocks, e, Queued::Reported(0), 0, 0),
            (p, _) => p,
        };
        match point {
            Some(p) => {
                msg += &format!(
                    ".\nthe first line that may not have run to its end is line {} ({}: {}).\n\
                     to resume, fix the cause and run the same command with --from-line {} \
                     (buoyant restores the modal state and moves there with the laser off)",
                    p.from_line, self.lines[p.index].text, p.reason, p.from_line
                );
            }
            None => msg += ".\nevery line had run: there is nothing to resume",
        }
        msg
    }
}

/// What was seen while waiting for a feed hold to complete.
#[derive(Debug, Default)]
pub(super) struct Held {
    /// The status report that showed motion stopped, if one came.
    status: Option<Status>,
    /// Line answers (`ok` / `error:N`) read before it.
    answers: usize,
    /// Which of those answers (0-based, in order) were `error:N`.
    errors: Vec<usize>,
}
