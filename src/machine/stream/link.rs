//! The link protocol: reading reply lines from the port, waiting for answers, the banner (soft
//! reset if none), `$$` and `$I` at connect time, and the settings checks before cutting.

use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};

use crate::machine::Machine;
use crate::machine::port::Port;
use crate::machine::stream::modal::fmt;
use crate::machine::stream::{
    BoardInfo, Link, Reply, SendOptions, Stop, alarm_meaning, error_meaning, parse_reply,
};
use crate::{Error, Result};

impl<'a> Link<'a> {
    /// A link over `port`, with nothing read yet.
    pub(super) fn new(port: &'a mut dyn Port) -> Self {
        Link {
            port,
            buf: Vec::new(),
            lines: VecDeque::new(),
            lost: None,
        }
    }
}

impl Link<'_> {
    /// Write `bytes`; a failed write marks the link lost for good.
    pub(super) fn send(&mut self, bytes: &[u8]) -> std::result::Result<(), Stop> {
        if let Some(l) = &self.lost {
            return Err(Stop::Lost(l.clone()));
        }
        self.port.write_all(bytes).map_err(|e| {
            let m = format!("writing to {}: {e}", self.port.name());
            self.lost = Some(m.clone());
            Stop::Lost(m)
        })
    }

    /// The next complete reply line, waiting at most `timeout`.
    pub(super) fn line(&mut self, timeout: Duration) -> std::result::Result<Option<String>, Stop> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(l) = self.lines.pop_front() {
                return Ok(Some(l));
            }
            if let Some(l) = &self.lost {
                return Err(Stop::Lost(l.clone()));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            match self.port.read(&mut self.buf, left) {
                Ok(0) => {}
                Ok(_) => {
                    while let Some(i) = self.buf.iter().position(|&b| b == b'\n') {
                        let raw: Vec<u8> = self.buf.drain(..=i).collect();
                        let s = String::from_utf8_lossy(&raw)
                            .trim_end_matches(['\r', '\n'])
                            .to_string();
                        if !s.trim().is_empty() {
                            self.lines.push_back(s);
                        }
                    }
                }
                Err(e) => {
                    let m = format!("reading from {}: {e}", self.port.name());
                    self.lost = Some(m.clone());
                    return Err(Stop::Lost(m));
                }
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
        }
    }

    /// Wait for a reply line satisfying `done`, failing on anything alarming; returns what came before it.
    pub(super) fn wait_for(
        &mut self,
        timeout: Duration,
        what: &str,
        mut done: impl FnMut(&Reply) -> bool,
    ) -> std::result::Result<Vec<Reply>, Stop> {
        let deadline = Instant::now() + timeout;
        let mut seen = Vec::new();
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(Stop::Silent(format!(
                    "no answer from GRBL while waiting for {what}"
                )));
            }
            if let Some(l) = self.line(left)? {
                let Some(r) = parse_reply(&l) else { continue };
                if done(&r) {
                    seen.push(r);
                    return Ok(seen);
                }
                if let Reply::Alarm(c) = r {
                    return Err(Stop::Alarm(c, None));
                }
                seen.push(r);
            }
        }
    }

    /// The port error for a lost link.
    pub(super) fn lost_port(&self) -> Error {
        Error::Port {
            port: self.port.name(),
            message: self.lost.clone().unwrap_or_else(|| "link lost".into()),
        }
    }

    /// Wait for the banner (soft reset if none), check it is GRBL 1.1, then read `$$` and `$I`.
    pub(super) fn connect(&mut self, machine: &Machine, opts: &SendOptions) -> Result<BoardInfo> {
        let b = self.banner(machine, opts)?;
        if !b.starts_with("Grbl 1.1") {
            return Err(Error::Port {
                port: self.port.name(),
                message: format!("board says '{b}'; buoyant drives GRBL 1.1 only"),
            });
        }
        let settings = self.read_settings(opts)?;
        let (firmware, rx_buffer, planner_blocks) = self.read_build_info(&b, machine, opts)?;
        Ok(BoardInfo {
            firmware,
            rx_buffer,
            planner_blocks,
            settings,
        })
    }

    /// The banner line, after a soft reset if the board did not send one by itself.
    fn banner(&mut self, machine: &Machine, opts: &SendOptions) -> Result<String> {
        let banner = |r: &Reply| matches!(r, Reply::Banner(_));
        let got = match self.wait_for(opts.connect_timeout, "the banner", banner) {
            Ok(v) => v,
            Err(Stop::Lost(m)) => {
                return Err(Error::Port {
                    port: self.port.name(),
                    message: m,
                });
            }
            Err(_) => {
                // No banner (the board was already running, or its reset line is not wired): soft reset.
                self.send(&[0x18]).map_err(|_| self.lost_port())?;
                self.wait_for(opts.connect_timeout, "the banner", banner)
                    .map_err(|_| Error::Port {
                        port: self.port.name(),
                        message: format!(
                            "no GRBL banner within {:.1} s, even after a soft reset; check the port, \
                         the baud rate (--baud, profile says {}) and that the board runs GRBL 1.1",
                            opts.connect_timeout.as_secs_f64(),
                            machine.baud
                        ),
                    })?
            }
        };
        let Some(Reply::Banner(b)) = got.last() else {
            unreachable!("wait_for returned its match")
        };
        Ok(b.clone())
    }

    /// Send the query `cmd` and collect the replies up to its `ok` or `error:N`; `what` names it
    /// in the error.
    fn query(
        &mut self,
        cmd: &[u8],
        wait_what: &str,
        what: &str,
        opts: &SendOptions,
    ) -> Result<Vec<Reply>> {
        self.send(cmd).map_err(|_| self.lost_port())?;
        self.wait_for(opts.connect_timeout, wait_what, |r| {
            matches!(r, Reply::Ok | Reply::Error(_))
        })
        .map_err(|s| self.query_error(s, what))
    }

    /// The error for a query that got no complete answer.
    fn query_error(&self, s: Stop, what: &str) -> Error {
        match s {
            Stop::Alarm(c, _) => Error::Stream(format!(
                "GRBL raised ALARM:{c} while reading {what}: {}",
                alarm_meaning(c)
            )),
            Stop::Lost(m) => Error::Port {
                port: self.port.name(),
                message: m,
            },
            _ => Error::Port {
                port: self.port.name(),
                message: format!("no complete answer to {what}"),
            },
        }
    }

    /// The settings from `$$`.
    fn read_settings(&mut self, opts: &SendOptions) -> Result<BTreeMap<u16, f64>> {
        let replies = self.query(b"$$\n", "$$", "the settings ($$)", opts)?;
        let mut settings = BTreeMap::new();
        for r in &replies {
            match r {
                Reply::Setting(k, v) => {
                    settings.insert(*k, *v);
                }
                Reply::Error(c) => {
                    return Err(Error::Stream(format!(
                        "GRBL refused $$: error:{c} ({})",
                        error_meaning(*c)
                    )));
                }
                _ => {}
            }
        }
        Ok(settings)
    }

    /// Firmware version, receive buffer size and planner blocks from `$I` (the banner and the
    /// profile's buffer size where it says nothing).
    fn read_build_info(
        &mut self,
        banner: &str,
        machine: &Machine,
        opts: &SendOptions,
    ) -> Result<(String, usize, u32)> {
        let replies = self.query(b"$I\n", "$I", "the build info ($I)", opts)?;
        let mut firmware = banner.to_string();
        let mut rx_buffer = machine.rx_buffer_bytes;
        let mut planner_blocks = 15;
        for r in &replies {
            if let Reply::Feedback(f) = r {
                if let Some(v) = f.strip_prefix("VER:") {
                    firmware = format!("GRBL {}", v.trim_end_matches(':'));
                }
                if let Some(o) = f.strip_prefix("OPT:") {
                    let parts: Vec<&str> = o.split(',').collect();
                    if parts.len() >= 3 {
                        if let Ok(p) = parts[1].parse() {
                            planner_blocks = p;
                        }
                        if let Ok(n) = parts[2].parse::<usize>() {
                            rx_buffer = n;
                        }
                    }
                }
            }
        }
        Ok((firmware, rx_buffer, planner_blocks))
    }
}

impl Link<'_> {
    /// Make GRBL's status reports carry the planner and receive-buffer counts (`Bf:`, bit 1 of
    /// `$10`) that tell where to resume after a stop; returns the owner's `$10` to restore, and
    /// says what it did in `warnings`.
    pub(super) fn request_buffer_counts(
        &mut self,
        info: &BoardInfo,
        opts: &SendOptions,
        warnings: &mut Vec<String>,
    ) -> Option<f64> {
        let old = *info.settings.get(&10)?;
        let mask = old as u32;
        if mask & 2 != 0 {
            return None;
        }
        let new = mask | 2;
        match self.write_setting(10, f64::from(new), opts) {
            Ok(()) => {
                warnings.push(format!(
                    "GRBL's status reports had no planner counts ($10={}); buoyant set $10={new} \
                     for this run, to know exactly where to resume after a stop, and puts $10={} \
                     back at the end",
                    fmt(old),
                    fmt(old)
                ));
                Some(old)
            }
            Err(m) => {
                warnings.push(format!(
                    "{m}; after a stop the resume line will step back over a full planner"
                ));
                None
            }
        }
    }

    /// Put setting `n` back to `v`; the error says how to do it by hand.
    pub(super) fn restore_setting(
        &mut self,
        n: u16,
        v: f64,
        opts: &SendOptions,
    ) -> std::result::Result<(), String> {
        self.write_setting(n, v, opts)
            .map_err(|m| format!("{m}; send `${n}={}` in a GRBL terminal", fmt(v)))
    }

    /// Send `$n=v` and wait for its answer.
    fn write_setting(
        &mut self,
        n: u16,
        v: f64,
        opts: &SendOptions,
    ) -> std::result::Result<(), String> {
        let line = format!("${n}={}\n", fmt(v));
        let failed = |why: String| format!("could not set ${n}={}: {why}", fmt(v));
        self.send(line.as_bytes())
            .map_err(|_| failed("the link is gone".into()))?;
        let replies = self
            .wait_for(opts.connect_timeout, "a setting write", |r| {
                matches!(r, Reply::Ok | Reply::Error(_))
            })
            .map_err(|_| failed("GRBL did not answer".into()))?;
        match replies.last() {
            Some(Reply::Error(c)) => Err(failed(format!("error:{c} ({})", error_meaning(*c)))),
            _ => Ok(()),
        }
    }
}

impl BoardInfo {
    /// The settings checks: laser mode and $30 must match the profile.
    pub(super) fn check_settings(&self, machine: &Machine, force: bool) -> Result<Vec<String>> {
        let mut problems = Vec::new();
        let laser_mode = self.settings.get(&32).copied();
        if machine.laser_mode_required && laser_mode != Some(1.0) {
            problems.push(format!(
                "GRBL has $32={} but machine '{}' needs laser mode ($32=1): without it GRBL stops at \
                 every power change and the laser burns at the corners",
                laser_mode.map_or("?".into(), fmt),
                machine.name
            ));
        }
        let s_max = self.settings.get(&30).copied();
        if s_max.is_none_or(|s| (s - machine.s_max).abs() > 1e-6) {
            problems.push(format!(
                "GRBL has $30={} but machine '{}' expects $30={}: every power would be scaled wrong",
                s_max.map_or("?".into(), fmt),
                machine.name,
                fmt(machine.s_max)
            ));
        }
        if problems.is_empty() || force {
            return Ok(problems
                .into_iter()
                .map(|p| format!("ignored with --force: {p}"))
                .collect());
        }
        Err(Error::Stream(format!(
            "refusing to cut: {}.\nFix the setting in a GRBL terminal (e.g. send `$32=1`), pick the \
             matching --machine, or pass --force",
            problems.join("; ")
        )))
    }
}
