//! Status polling (about 5 Hz), the watchdog on missing answers and status reports, the progress
//! bar on stderr, and the counts a finished run reports.

use std::time::{Duration, Instant};

use crate::machine::stream::modal::dwell_s;
use crate::machine::stream::{Link, MachineState, Run, SendReport, Status, Stop};

/// The progress bar of a pass of `lines` lines (`check` or cut), hidden unless `show`.
pub(super) fn new_bar(lines: u64, check: bool, show: bool) -> indicatif::ProgressBar {
    if show {
        let b = indicatif::ProgressBar::new(lines);
        let style = indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:30}] {pos}/{len} lines {percent}% {elapsed_precise} ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> ");
        b.set_style(style);
        b.set_prefix(if check { "check" } else { "cut" });
        b
    } else {
        indicatif::ProgressBar::hidden()
    }
}

impl Run<'_> {
    /// Ask for a status report (`?`) when the poll period has passed at `now`.
    pub(super) fn poll_status(
        &mut self,
        link: &mut Link,
        now: Instant,
    ) -> std::result::Result<(), Stop> {
        if now.duration_since(self.last_poll) >= self.opts.status_interval {
            link.send(b"?")?;
            self.last_poll = now;
        }
        Ok(())
    }

    /// Give up on a silent GRBL: no status report for the answer timeout, or lines unanswered
    /// for it while GRBL is idle with an empty planner or idle at one position for it (a stall).
    pub(super) fn check_timeouts(&self) -> std::result::Result<(), Stop> {
        let now = Instant::now();
        let t = self.opts.ack_timeout;
        if let Some((at, _)) = &self.last_status
            && now.duration_since(*at) > t
        {
            return Err(Stop::Silent(format!(
                "no status report for {:.1} s",
                t.as_secs_f64()
            )));
        }
        if self.last_status.is_none() && now.duration_since(self.started) > t {
            return Err(Stop::Silent(format!(
                "no status report for {:.1} s",
                t.as_secs_f64()
            )));
        }
        let Some(&(front, _)) = self.inflight.front() else {
            return Ok(());
        };
        // A dwell legitimately keeps its answer back for its duration.
        let dwell = dwell_s(&self.lines[front].text);
        if now.duration_since(self.last_ack_at) <= t + Duration::from_secs_f64(dwell) {
            return Ok(());
        }
        // Give up when GRBL is idle with nothing queued (no answer is coming), or idle at one
        // position for the whole timeout whatever its planner count says: a board was seen
        // reporting Idle with a block left in its planner while nothing moved for minutes.
        let idle = match &self.last_status {
            Some((at, s)) => {
                *at > self.last_ack_at
                    && matches!(s.state, MachineState::Idle | MachineState::Check)
                    && s.buffer.is_none_or(|(free, _)| free >= self.planner_blocks)
            }
            None => false,
        };
        let still = self
            .still_since
            .is_some_and(|(since, _)| now.duration_since(since) > t);
        if idle || still {
            let l = &self.lines[front];
            return Err(Stop::Silent(format!(
                "GRBL is idle but {} line(s) sent were never answered within {:.1} s (an 'ok' was \
                 lost or GRBL stalled); the oldest unanswered is line {} ({})",
                self.inflight.len(),
                t.as_secs_f64(),
                l.number,
                l.text
            )));
        }
        Ok(())
    }

    /// Follow how long the reports have said Idle (or Check) at one position, given report `s`
    /// received at `now`.
    pub(super) fn note_stillness(&mut self, s: &Status, now: Instant) {
        let idle = matches!(s.state, MachineState::Idle | MachineState::Check);
        let Some(pos) = s.mpos_mm.or(s.wpos_mm).filter(|_| idle) else {
            self.still_since = None;
            return;
        };
        if self.still_since.is_none_or(|(_, p)| p != pos) {
            self.still_since = Some((now, pos));
        }
    }

    /// Copy this finished pass's counts, times and errors into `report`.
    pub(super) fn fill_report(&mut self, report: &mut SendReport) {
        report.lines_acked = self.acked;
        report.bytes_sent = self.bytes_sent;
        report.stream_s = self.stream_s;
        report.elapsed_s = self.started.elapsed().as_secs_f64();
        report.errors = std::mem::take(&mut self.errors);
    }
}
