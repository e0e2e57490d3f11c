//! A simulated GRBL 1.1 laser controller, for dry runs (`--port sim`) and tests.
//!
//! The model, in simulated seconds: a serial wire that carries one byte per 10 bit times each way;
//! a receive buffer of `rx_buffer_bytes - 1` usable bytes that drops bytes on overflow as the board's
//! interrupt handler does (and counts them); realtime characters `?`, `!`, `~` and 0x18 taken out of
//! the stream on arrival; a main loop that pulls characters into an 80-byte line buffer, parses the
//! G-code subset a laser uses (G0 G1 G4 G17 G20 G21 G90 G91 G94 G54, M2 M3 M4 M5 M7 M8 M9 M30, F S
//! P N T X Y Z) and answers `ok` or `error:N`; a 15-block planner whose blocks run for the time
//! GRBL's junction-deviation planner gives them; soft limits (ALARM:2), check mode, feed hold,
//! resume and soft reset; the laser output as GRBL drives it in laser mode (M3 stays on at rest, M4
//! and G0 off, off during a hold). Arcs (G2/G3), probing and jogging are not modelled: they answer
//! `error:20` / `error:3`. Fault injection (see [`Faults`]) covers a dropped link, a delayed or lost
//! `ok`, a garbled reply, and an error or alarm at a given program line.
//!
//! [`Grbl`] is driven by explicit times, so it is deterministic; [`SimPort`] drives it from the
//! wall clock (times a speed-up) as a [`Port`], and [`serve_pty`] serves it on a pseudo-terminal.

use std::collections::{BTreeMap, VecDeque};
use std::io;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::machine::gcode::{PlanBlock, block_time_s, junction_speed_mm_s, plan_speeds};
use crate::machine::port::Port;
use crate::machine::{Machine, OriginCorner};
use crate::{Error, Result};

/// The banner GRBL prints after a reset.
pub const BANNER: &str = "Grbl 1.1h ['$' for help]";

/// GRBL's line buffer (characters, including the terminator).
const LINE_BUFFER_SIZE: usize = 80;

/// Faults to inject. Program lines are counted from 1 over the G-code lines the simulator receives
/// (not `$` commands, not empty lines).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults {
    /// Drop the link (as if the cable were pulled) after this many bytes from the host.
    pub drop_link_after_bytes: Option<u64>,
    /// Stall before answering `ok` to this program line, for this many simulated seconds.
    pub delay_ok: Option<(u64, f64)>,
    /// Never answer `ok` to this program line (it still executes).
    pub lose_ok_at_line: Option<u64>,
    /// Garble the reply to this program line.
    pub garble_reply_at_line: Option<u64>,
    /// Answer `error:N` to this program line: (line, N).
    pub error_at_line: Option<(u64, u32)>,
    /// Raise `ALARM:N` at this program line: (line, N).
    pub alarm_at_line: Option<(u64, u32)>,
}

/// Simulator configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// Wire speed (baud); a byte takes 10 bit times.
    pub baud: u32,
    /// How many times faster than the wall clock simulated time runs (for [`SimPort`], [`serve_pty`]).
    pub speedup: f64,
    /// Extra factor by which motion alone runs faster (to benchmark the serial link, not the machine).
    pub motion_speedup: f64,
    /// Receive buffer size (bytes) reported in `[OPT:...]`; one byte less is usable, as on the board.
    pub rx_buffer_bytes: usize,
    /// Planner blocks.
    pub planner_blocks: usize,
    /// Bed corner of X0 Y0, for the soft-limit box.
    pub origin: OriginCorner,
    /// `$` settings.
    pub settings: BTreeMap<u16, f64>,
    /// Injected faults.
    pub faults: Faults,
}

impl Default for SimConfig {
    fn default() -> Self {
        // GRBL 1.1 defaults, with laser mode, soft limits and homing on and Bf in status reports.
        let settings: BTreeMap<u16, f64> = [
            (0, 10.0),
            (1, 25.0),
            (2, 0.0),
            (3, 0.0),
            (4, 0.0),
            (5, 0.0),
            (6, 0.0),
            (10, 3.0),
            (11, 0.010),
            (12, 0.002),
            (13, 0.0),
            (20, 1.0),
            (21, 0.0),
            (22, 1.0),
            (23, 0.0),
            (24, 25.0),
            (25, 500.0),
            (26, 250.0),
            (27, 1.0),
            (30, 1000.0),
            (31, 0.0),
            (32, 1.0),
            (100, 80.0),
            (101, 80.0),
            (102, 250.0),
            (110, 6000.0),
            (111, 6000.0),
            (112, 500.0),
            (120, 1000.0),
            (121, 1000.0),
            (122, 10.0),
            (130, 400.0),
            (131, 400.0),
            (132, 200.0),
        ]
        .into_iter()
        .collect();
        SimConfig {
            baud: 115_200,
            speedup: 1.0,
            motion_speedup: 1.0,
            rx_buffer_bytes: 128,
            planner_blocks: 15,
            origin: OriginCorner::LowerLeft,
            settings,
            faults: Faults::default(),
        }
    }
}

impl SimConfig {
    /// A simulator set up as `machine` should be: $30, $32, rates, acceleration, travel, baud.
    pub fn for_machine(machine: &Machine) -> Self {
        let mut c = SimConfig {
            baud: machine.baud,
            origin: machine.origin,
            ..SimConfig::default()
        };
        c.rx_buffer_bytes = machine.rx_buffer_bytes;
        let s = &mut c.settings;
        s.insert(30, machine.s_max);
        s.insert(
            32,
            if machine.laser_mode_required {
                1.0
            } else {
                0.0
            },
        );
        s.insert(110, machine.max_feed_mm_min);
        s.insert(111, machine.max_feed_mm_min);
        s.insert(120, machine.acceleration_mm_s2);
        s.insert(121, machine.acceleration_mm_s2);
        s.insert(130, machine.bed.width_mm);
        s.insert(131, machine.bed.height_mm);
        c
    }

    /// Apply one `key=value` option: `speedup=F`, `motion-speedup=F`, `baud=N`, `set=N:V` (a `$`
    /// setting), `drop-after=BYTES`, `delay-ok=LINE:SECONDS`, `lose-ok=LINE`, `garble=LINE`,
    /// `error=LINE:CODE`, `alarm=LINE:CODE`.
    pub fn apply(&mut self, opt: &str) -> Result<()> {
        let bad = || {
            Error::Invalid(format!(
                "simulator option '{opt}' is not KEY=VALUE with a known key and number(s)"
            ))
        };
        let (key, val) = opt.split_once('=').ok_or_else(bad)?;
        let pair = |v: &str| -> Result<(f64, f64)> {
            let (a, b) = v.split_once(':').ok_or_else(bad)?;
            Ok((
                a.trim().parse().map_err(|_| bad())?,
                b.trim().parse().map_err(|_| bad())?,
            ))
        };
        let one = |v: &str| -> Result<f64> { v.trim().parse().map_err(|_| bad()) };
        match key.trim() {
            "speedup" => self.speedup = one(val)?,
            "motion-speedup" => self.motion_speedup = one(val)?,
            "baud" => self.baud = one(val)? as u32,
            "set" => {
                let (n, v) = pair(val)?;
                self.settings.insert(n as u16, v);
            }
            "drop-after" => self.faults.drop_link_after_bytes = Some(one(val)? as u64),
            "delay-ok" => {
                let (l, s) = pair(val)?;
                self.faults.delay_ok = Some((l as u64, s));
            }
            "lose-ok" => self.faults.lose_ok_at_line = Some(one(val)? as u64),
            "garble" => self.faults.garble_reply_at_line = Some(one(val)? as u64),
            "error" => {
                let (l, c) = pair(val)?;
                self.faults.error_at_line = Some((l as u64, c as u32));
            }
            "alarm" => {
                let (l, c) = pair(val)?;
                self.faults.alarm_at_line = Some((l as u64, c as u32));
            }
            _ => return Err(bad()),
        }
        if !(self.speedup > 0.0 && self.motion_speedup > 0.0 && self.baud > 0) {
            return Err(bad());
        }
        Ok(())
    }
}

/// What happened during a simulation, for tests and the `--port sim` summary.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SimStats {
    /// Bytes received from the host (realtime characters included).
    pub bytes_received: u64,
    /// Bytes dropped because the receive buffer was full.
    pub rx_overflow_bytes: u64,
    /// Most bytes ever waiting in the receive buffer.
    pub rx_max_used: usize,
    /// Program (G-code) lines received.
    pub program_lines: u64,
    /// `ok` replies sent.
    pub oks: u64,
    /// `error:N` replies sent.
    pub errors: u64,
    /// Alarms raised.
    pub alarms: u64,
    /// Motion blocks completed.
    pub blocks_done: u64,
    /// Soft resets received.
    pub resets: u64,
    /// Whether the link was dropped by fault injection.
    pub link_dropped: bool,
    /// Laser output at the time of the last update.
    pub laser_on: bool,
    /// Simulated seconds the laser was on while the machine stood still.
    pub laser_on_at_rest_s: f64,
}

/// Machine state as GRBL names it in status reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimState {
    /// Nothing to do.
    Idle,
    /// Moving.
    Run,
    /// Feed hold; `true` once stopped (`Hold:0`), `false` while decelerating (`Hold:1`).
    Hold(bool),
    /// Locked by an alarm.
    Alarm,
    /// Check mode (`$C`).
    Check,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Spindle {
    /// 3 or 4 when on, 5 when off.
    mode: u8,
    s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Block {
    from: [f64; 2],
    to: [f64; 2],
    nominal_mm_s: f64,
    max_entry_mm_s: f64,
    rapid: bool,
    spindle: Spindle,
}

impl Block {
    fn len(&self) -> f64 {
        ((self.to[0] - self.from[0]).powi(2) + (self.to[1] - self.from[1]).powi(2)).sqrt()
    }
}

#[derive(Debug, Clone, Copy)]
struct Exec {
    block: Block,
    t_start: f64,
    t_end: f64,
    v_exit: f64,
}

/// Why the main loop is stuck on a parsed line.
#[derive(Debug, Clone)]
enum Pending {
    /// A motion block waiting for a free planner slot.
    Room(Block, Reply),
    /// A line that waits until all motion is done (spindle change, M2), then maybe dwells.
    Sync {
        dwell_s: f64,
        end_program: bool,
        reply: Reply,
    },
    /// Dwelling or stalled until the given time.
    Until(f64, Reply),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Reply {
    Ok,
    Lost,
    Garbled,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Modal {
    rapid: bool,
    absolute: bool,
    inches: bool,
    feed_mm_min: f64,
    spindle: Spindle,
    coolant: u8,
}

impl Default for Modal {
    fn default() -> Self {
        Modal {
            rapid: true,
            absolute: true,
            inches: false,
            feed_mm_min: 0.0,
            spindle: Spindle { mode: 5, s: 0.0 },
            coolant: 9,
        }
    }
}

/// The simulated controller. All methods take the current simulated time (s); times never go back.
#[derive(Debug)]
pub struct Grbl {
    cfg: SimConfig,
    settings: BTreeMap<u16, f64>,
    t: f64,
    wire_in: VecDeque<(f64, u8)>,
    wire_in_last: f64,
    wire_out: VecDeque<(f64, u8)>,
    wire_out_last: f64,
    rx: VecDeque<u8>,
    line: Vec<u8>,
    line_overflow: bool,
    in_paren: bool,
    in_semicolon: bool,
    pending: Option<Pending>,
    exec: Option<Exec>,
    queue: VecDeque<Block>,
    v_current: f64,
    last_dir: Option<[f64; 2]>,
    hold: Option<f64>,
    alarm: Option<u32>,
    check: bool,
    modal: Modal,
    /// Parser position (where the last queued move ends), mm.
    target: [f64; 2],
    /// Machine position when not moving, mm.
    rest_pos: [f64; 2],
    stats: SimStats,
    link_up: bool,
    status_count: u64,
}

fn word_num(v: f64) -> String {
    format!("{v:.3}")
}

impl Grbl {
    /// A freshly powered board at time 0, which has printed its banner.
    pub fn new(cfg: SimConfig) -> Self {
        let settings = cfg.settings.clone();
        let mut g = Grbl {
            cfg,
            settings,
            t: 0.0,
            wire_in: VecDeque::new(),
            wire_in_last: 0.0,
            wire_out: VecDeque::new(),
            wire_out_last: 0.0,
            rx: VecDeque::new(),
            line: Vec::new(),
            line_overflow: false,
            in_paren: false,
            in_semicolon: false,
            pending: None,
            exec: None,
            queue: VecDeque::new(),
            v_current: 0.0,
            last_dir: None,
            hold: None,
            alarm: None,
            check: false,
            modal: Modal::default(),
            target: [0.0, 0.0],
            rest_pos: [0.0, 0.0],
            stats: SimStats::default(),
            link_up: true,
            status_count: 0,
        };
        g.reply_text(&format!("\r\n{BANNER}\r\n"));
        g
    }

    fn byte_time(&self) -> f64 {
        10.0 / self.cfg.baud as f64
    }

    fn setting(&self, n: u16) -> f64 {
        self.settings.get(&n).copied().unwrap_or(0.0)
    }

    /// Statistics so far.
    pub fn stats(&self) -> SimStats {
        let mut s = self.stats.clone();
        s.laser_on = self.laser_on();
        s
    }

    /// Whether the link is still up (false after an injected drop).
    pub fn link_up(&self) -> bool {
        self.link_up
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// Current simulated time (s).
    pub fn now_s(&self) -> f64 {
        self.t
    }

    /// The state GRBL would report.
    pub fn state(&self) -> SimState {
        if self.alarm.is_some() {
            SimState::Alarm
        } else if let Some(until) = self.hold {
            SimState::Hold(self.t >= until)
        } else if self.check {
            SimState::Check
        } else if self.exec.is_some() || !self.queue.is_empty() {
            SimState::Run
        } else {
            SimState::Idle
        }
    }

    /// Whether the laser is emitting, as GRBL drives it.
    pub fn laser_on(&self) -> bool {
        let laser_mode = self.setting(32) != 0.0;
        if self.check || self.alarm.is_some() {
            return false;
        }
        if laser_mode && self.hold.is_some() {
            return false;
        }
        match &self.exec {
            Some(e) => {
                let sp = e.block.spindle;
                sp.mode != 5 && sp.s > 0.0 && !(laser_mode && e.block.rapid)
            }
            None => {
                let sp = self.modal.spindle;
                // In laser mode M4 is off without motion; M3 keeps burning.
                sp.mode != 5 && sp.s > 0.0 && !(laser_mode && sp.mode == 4)
            }
        }
    }

    /// Machine position (mm) at the current time.
    pub fn position_mm(&self) -> [f64; 2] {
        match &self.exec {
            Some(e) => {
                let f = ((self.t - e.t_start) / (e.t_end - e.t_start).max(1e-12)).clamp(0.0, 1.0);
                let b = &e.block;
                [
                    b.from[0] + f * (b.to[0] - b.from[0]),
                    b.from[1] + f * (b.to[1] - b.from[1]),
                ]
            }
            None => self.rest_pos,
        }
    }

    /// Whether nothing remains to do (no motion, no waiting line, no unread bytes).
    pub fn is_quiet(&self) -> bool {
        self.exec.is_none()
            && self.queue.is_empty()
            && self.pending.is_none()
            && self.rx.is_empty()
            && self.wire_in.is_empty()
    }

    /// Bytes written by the host at time `now`; they arrive one byte time apart.
    pub fn host_write(&mut self, now: f64, bytes: &[u8]) {
        let bt = self.byte_time();
        let mut t = self.wire_in_last.max(now);
        for &b in bytes {
            t += bt;
            self.wire_in.push_back((t, b));
        }
        self.wire_in_last = t;
    }

    /// Move bytes that have reached the host by `now` into `out`; returns how many.
    pub fn host_read(&mut self, now: f64, out: &mut Vec<u8>) -> usize {
        let mut n = 0;
        while let Some(&(t, b)) = self.wire_out.front() {
            if t > now {
                break;
            }
            self.wire_out.pop_front();
            if self.link_up {
                out.push(b);
                n += 1;
            }
        }
        n
    }

    /// The next time (s) anything happens, if anything is scheduled.
    pub fn next_event_s(&self) -> Option<f64> {
        let mut t = f64::INFINITY;
        if let Some(&(a, _)) = self.wire_in.front() {
            t = t.min(a);
        }
        if let Some(&(a, _)) = self.wire_out.front() {
            t = t.min(a);
        }
        if let Some(e) = &self.exec {
            t = t.min(e.t_end);
        }
        if let Some(h) = self.hold
            && h > self.t
        {
            t = t.min(h);
        }
        if let Some(Pending::Until(u, _)) = &self.pending {
            t = t.min(*u);
        }
        (t.is_finite()).then_some(t)
    }

    fn reply_text(&mut self, text: &str) {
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

    fn send_reply(&mut self, r: Reply) {
        match r {
            Reply::Ok => {
                self.stats.oks += 1;
                self.reply_text("ok\r\n");
            }
            Reply::Lost => {}
            Reply::Garbled => self.reply_bytes(b"o\xffk%\r\n"),
        }
    }

    fn send_error(&mut self, code: u32) {
        self.stats.errors += 1;
        self.reply_text(&format!("error:{code}\r\n"));
    }

    /// Run the simulation up to time `now` (s).
    pub fn advance(&mut self, now: f64) {
        loop {
            self.main_loop();
            self.start_motion();
            let next = self.next_internal_event();
            match next {
                Some(t) if t <= now => {
                    self.account_laser(t);
                    self.t = self.t.max(t);
                    self.handle_events();
                }
                _ => {
                    self.account_laser(now);
                    self.t = self.t.max(now);
                    break;
                }
            }
        }
    }

    /// Run until all motion and waiting lines are done, at most `limit_s` simulated seconds ahead.
    pub fn run_until_quiet(&mut self, limit_s: f64) {
        let end = self.t + limit_s;
        while !self.is_quiet() && self.t < end {
            let next = self.next_internal_event().unwrap_or(end).min(end);
            self.advance(next.max(self.t));
            if self.next_internal_event().is_none() && !self.is_quiet() {
                // Stuck in a hold with work queued: resume is the host's job; stop here.
                break;
            }
        }
    }

    fn account_laser(&mut self, until: f64) {
        if until > self.t && self.exec.is_none() && self.laser_on() {
            self.stats.laser_on_at_rest_s += until - self.t;
        }
    }

    fn next_internal_event(&self) -> Option<f64> {
        let mut t = f64::INFINITY;
        if let Some(&(a, _)) = self.wire_in.front() {
            t = t.min(a);
        }
        if let Some(e) = &self.exec {
            t = t.min(e.t_end);
        }
        if let Some(h) = self.hold
            && h > self.t
        {
            t = t.min(h);
        }
        if let Some(Pending::Until(u, _)) = &self.pending {
            t = t.min(*u);
        }
        t.is_finite().then_some(t)
    }

    fn handle_events(&mut self) {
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

    /// The serial interrupt: realtime characters act at once, others go to the receive buffer.
    fn receive_byte(&mut self, b: u8) {
        if !self.link_up {
            return;
        }
        self.stats.bytes_received += 1;
        if let Some(n) = self.cfg.faults.drop_link_after_bytes
            && self.stats.bytes_received >= n
        {
            self.link_up = false;
            self.stats.link_dropped = true;
            self.wire_out.clear();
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
            let used = usize::from(self.exec.is_some()) + self.queue.len();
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

    fn feed_hold(&mut self) {
        if self.alarm.is_some() || self.check || self.hold.is_some() {
            return;
        }
        let accel = self.setting(120).max(1.0);
        let mut until = self.t;
        if let Some(e) = self.exec.take() {
            // Stop where we are; the rest of the block waits at the front of the queue.
            let p = {
                let f = ((self.t - e.t_start) / (e.t_end - e.t_start).max(1e-12)).clamp(0.0, 1.0);
                let b = &e.block;
                [
                    b.from[0] + f * (b.to[0] - b.from[0]),
                    b.from[1] + f * (b.to[1] - b.from[1]),
                ]
            };
            let mut rest = e.block;
            rest.from = p;
            rest.max_entry_mm_s = 0.0;
            self.queue.push_front(rest);
            self.rest_pos = p;
            until += e.block.nominal_mm_s / accel / self.cfg.motion_speedup;
        }
        self.v_current = 0.0;
        self.hold = Some(until);
    }

    fn cycle_start(&mut self) {
        if self.hold.is_some() {
            self.hold = None;
        }
    }

    fn soft_reset(&mut self) {
        self.stats.resets += 1;
        let moving = self.exec.is_some() && self.hold.is_none();
        if let Some(e) = self.exec.take() {
            let f = ((self.t - e.t_start) / (e.t_end - e.t_start).max(1e-12)).clamp(0.0, 1.0);
            let b = &e.block;
            self.rest_pos = [
                b.from[0] + f * (b.to[0] - b.from[0]),
                b.from[1] + f * (b.to[1] - b.from[1]),
            ];
        }
        self.queue.clear();
        self.pending = None;
        self.rx.clear();
        self.line.clear();
        self.line_overflow = false;
        self.in_paren = false;
        self.in_semicolon = false;
        self.hold = None;
        self.check = false;
        self.v_current = 0.0;
        self.last_dir = None;
        self.modal = Modal::default();
        self.target = self.rest_pos;
        if moving {
            // Reset in motion: GRBL cannot vouch for the position.
            self.raise_alarm(3);
        }
        self.reply_text(&format!("\r\n{BANNER}\r\n"));
        if self.alarm.is_some() {
            self.reply_text("[MSG:'$H'|'$X' to unlock]\r\n");
        }
    }

    fn raise_alarm(&mut self, code: u32) {
        self.stats.alarms += 1;
        self.exec = None;
        self.queue.clear();
        self.pending = None;
        self.hold = None;
        self.v_current = 0.0;
        self.last_dir = None;
        self.modal.spindle = Spindle { mode: 5, s: 0.0 };
        self.target = self.rest_pos;
        self.alarm = Some(code);
        self.reply_text(&format!("ALARM:{code}\r\n"));
    }

    fn start_motion(&mut self) {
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
    fn main_loop(&mut self) {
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

    fn take_char(&mut self, c: u8) {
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
        if let Some((l, code)) = f.error_at_line
            && l == n
        {
            self.send_error(code);
            return;
        }
        if let Some((l, code)) = f.alarm_at_line
            && l == n
        {
            self.raise_alarm(code);
            return;
        }
        let reply = if f.lose_ok_at_line == Some(n) {
            Reply::Lost
        } else if f.garble_reply_at_line == Some(n) {
            Reply::Garbled
        } else {
            Reply::Ok
        };
        match self.gcode(line, reply) {
            Ok(()) => {}
            Err(code) => {
                self.send_error(code);
                return;
            }
        }
        if let Some((l, secs)) = f.delay_ok
            && l == n
        {
            // The board stalls before answering: nothing else is read meanwhile.
            let r = match self.pending.take() {
                Some(Pending::Room(b, r)) => {
                    self.queue.push_back(b);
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

    fn system_command(&mut self, line: &str) {
        let busy = matches!(self.state(), SimState::Run | SimState::Hold(_));
        match line {
            "$" => {
                self.reply_text(
                    "[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]\r\n",
                );
                self.send_reply(Reply::Ok);
            }
            "$$" => {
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
            "$I" => {
                let text = format!(
                    "[VER:1.1h.20190825:]\r\n[OPT:V,{},{}]\r\n",
                    self.cfg.planner_blocks, self.cfg.rx_buffer_bytes
                );
                self.reply_text(&text);
                self.send_reply(Reply::Ok);
            }
            "$G" => {
                let m = &self.modal;
                let text = format!(
                    "[GC:{} G54 G17 {} {} G94 M{} M{} T0 F{} S{}]\r\n",
                    if m.rapid { "G0" } else { "G1" },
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
            "$#" => {
                self.reply_text("[G54:0.000,0.000,0.000]\r\n[G92:0.000,0.000,0.000]\r\n[TLO:0.000]\r\n[PRB:0.000,0.000,0.000:0]\r\n");
                self.send_reply(Reply::Ok);
            }
            "$N" => {
                self.reply_text("$N0=\r\n$N1=\r\n");
                self.send_reply(Reply::Ok);
            }
            "$C" => {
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
            "$X" => {
                if self.alarm.take().is_some() {
                    self.reply_text("[MSG:Caution: Unlocked]\r\n");
                }
                self.send_reply(Reply::Ok);
            }
            "$H" => {
                if self.setting(22) == 0.0 {
                    return self.send_error(5);
                }
                if busy {
                    return self.send_error(8);
                }
                self.alarm = None;
                self.rest_pos = [0.0, 0.0];
                self.target = [0.0, 0.0];
                self.send_reply(Reply::Ok);
            }
            _ => {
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
    }

    /// Parse and run one G-code line; `Err(code)` is GRBL's error number.
    fn gcode(&mut self, line: &str, reply: Reply) -> std::result::Result<(), u32> {
        let words = parse_words(line)?;
        let mut motion: Option<bool> = None; // Some(true) = G0
        let mut dwell = false;
        let mut units: Option<bool> = None;
        let mut distance: Option<bool> = None;
        let mut spindle: Option<u8> = None;
        let mut coolant: Option<u8> = None;
        let mut end_program = false;
        let mut seen: BTreeMap<char, f64> = BTreeMap::new();
        let mut groups: Vec<u8> = Vec::new();
        let mut group = |g: u8| -> std::result::Result<(), u32> {
            if groups.contains(&g) {
                return Err(21);
            }
            groups.push(g);
            Ok(())
        };
        for &(letter, value) in &words {
            match letter {
                'G' => {
                    let code = (value * 10.0).round() as i64;
                    match code {
                        0 | 10 => {
                            group(1)?;
                            motion = Some(code == 0);
                        }
                        40 => {
                            group(0)?;
                            dwell = true;
                        }
                        170 | 180 | 190 => group(2)?,
                        200 | 210 => {
                            group(6)?;
                            units = Some(code == 200);
                        }
                        900 | 910 => {
                            group(3)?;
                            distance = Some(code == 900);
                        }
                        940 => group(5)?,
                        540 => group(12)?,
                        _ => return Err(20),
                    }
                }
                'M' => {
                    let code = (value * 10.0).round() as i64;
                    match code {
                        20 | 300 => {
                            group(4)?;
                            end_program = true;
                        }
                        30 | 40 | 50 => {
                            group(7)?;
                            spindle = Some((code / 10) as u8);
                        }
                        70 | 80 | 90 => {
                            group(8)?;
                            coolant = Some((code / 10) as u8);
                        }
                        _ => return Err(20),
                    }
                }
                'X' | 'Y' | 'Z' | 'F' | 'S' | 'P' | 'N' | 'T' => {
                    if seen.insert(letter, value).is_some() {
                        return Err(25);
                    }
                }
                _ => return Err(20),
            }
        }
        for l in ['F', 'S', 'P', 'N', 'T'] {
            if seen.get(&l).is_some_and(|v| *v < 0.0) {
                return Err(4);
            }
        }
        if let Some(n) = seen.get(&'N')
            && !(1.0..=9_999_999.0).contains(n)
        {
            return Err(27);
        }
        if seen.contains_key(&'P') && !dwell {
            return Err(36);
        }
        if dwell && !seen.contains_key(&'P') {
            return Err(28);
        }
        let has_axis =
            seen.contains_key(&'X') || seen.contains_key(&'Y') || seen.contains_key(&'Z');
        if dwell && has_axis && motion.is_none() {
            return Err(24);
        }
        // Modal updates in GRBL's order of execution.
        let mut m = self.modal;
        if let Some(i) = units {
            m.inches = i;
        }
        if let Some(a) = distance {
            m.absolute = a;
        }
        let scale = if m.inches { 25.4 } else { 1.0 };
        if let Some(&f) = seen.get(&'F') {
            m.feed_mm_min = f * scale;
        }
        if let Some(&s) = seen.get(&'S') {
            m.spindle.s = s;
        }
        if let Some(r) = motion {
            m.rapid = r;
        }
        let moving = has_axis && (seen.contains_key(&'X') || seen.contains_key(&'Y'));
        if moving && !m.rapid && m.feed_mm_min <= 0.0 {
            return Err(22);
        }
        let mut target = self.target;
        if let Some(&x) = seen.get(&'X') {
            target[0] = if m.absolute {
                x * scale
            } else {
                target[0] + x * scale
            };
        }
        if let Some(&y) = seen.get(&'Y') {
            target[1] = if m.absolute {
                y * scale
            } else {
                target[1] + y * scale
            };
        }
        let laser_mode = self.setting(32) != 0.0;
        let spindle_changed = spindle.is_some_and(|s| s != m.spindle.mode);
        if let Some(s) = spindle {
            m.spindle.mode = s;
        }
        if let Some(c) = coolant {
            m.coolant = c;
        }
        // Soft limits are checked even in check mode.
        if moving && self.setting(20) != 0.0 && !self.inside_bed(target) {
            self.modal = m;
            self.raise_alarm(2);
            self.reply_text("[MSG:Reset to continue]\r\n");
            return Ok(());
        }
        self.modal = m;
        self.target = target;
        if self.check {
            self.send_reply(reply);
            return Ok(());
        }
        // Spindle changes without motion wait for motion to finish (M5 at the end of a job waits).
        let sync = dwell || end_program || (spindle_changed && !(laser_mode && moving));
        if moving {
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
                let block = Block {
                    from,
                    to: target,
                    nominal_mm_s: feed / 60.0,
                    max_entry_mm_s: max_entry,
                    rapid: m.rapid,
                    spindle: m.spindle,
                };
                if sync {
                    // Motion and a wait in one block: queue the motion, then wait for it.
                    self.queue.push_back(block);
                } else {
                    self.pending = Some(Pending::Room(block, reply));
                    return Ok(());
                }
            }
        }
        if sync {
            let dwell_s = if dwell {
                seen.get(&'P').copied().unwrap_or(0.0)
            } else {
                0.0
            };
            self.pending = Some(Pending::Sync {
                dwell_s,
                end_program,
                reply,
            });
            return Ok(());
        }
        self.send_reply(reply);
        Ok(())
    }

    fn inside_bed(&self, p: [f64; 2]) -> bool {
        let (w, h) = (self.setting(130), self.setting(131));
        let b = match self.cfg.origin {
            OriginCorner::LowerLeft => [0.0, 0.0, w, h],
            OriginCorner::UpperLeft => [0.0, -h, w, 0.0],
            OriginCorner::LowerRight => [-w, 0.0, 0.0, h],
            OriginCorner::UpperRight => [-w, -h, 0.0, 0.0],
        };
        let eps = 1e-6;
        p[0] >= b[0] - eps && p[1] >= b[1] - eps && p[0] <= b[2] + eps && p[1] <= b[3] + eps
    }
}

/// Split a stripped, upper-case line into (letter, value) words; GRBL's error 1 and 2 rules.
fn parse_words(line: &str) -> std::result::Result<Vec<(char, f64)>, u32> {
    let b = line.as_bytes();
    let mut i = 0;
    let mut out = Vec::new();
    while i < b.len() {
        let letter = b[i] as char;
        if !letter.is_ascii_uppercase() {
            return Err(1);
        }
        i += 1;
        let start = i;
        if i < b.len() && (b[i] == b'-' || b[i] == b'+') {
            i += 1;
        }
        let mut digits = 0;
        let mut dots = 0;
        while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
            if b[i] == b'.' {
                dots += 1;
            } else {
                digits += 1;
            }
            i += 1;
        }
        if digits == 0 || dots > 1 {
            return Err(2);
        }
        let v: f64 = line[start..i].parse().map_err(|_| 2u32)?;
        out.push((letter, v));
    }
    Ok(out)
}

/// The simulator as an in-process [`Port`], its clock the wall clock times the configured speed-up.
#[derive(Debug, Clone)]
pub struct SimPort {
    sim: Arc<Mutex<Grbl>>,
    start: Instant,
    speedup: f64,
}

impl SimPort {
    /// A freshly powered simulator.
    pub fn new(cfg: SimConfig) -> Self {
        let speedup = cfg.speedup;
        SimPort {
            sim: Arc::new(Mutex::new(Grbl::new(cfg))),
            start: Instant::now(),
            speedup,
        }
    }

    fn now(&self) -> f64 {
        self.start.elapsed().as_secs_f64() * self.speedup
    }

    /// The shared simulator, for inspection after a run.
    pub fn sim(&self) -> Arc<Mutex<Grbl>> {
        self.sim.clone()
    }

    /// Bring the simulator up to date and let it finish its work (at most `limit_s` simulated
    /// seconds), as the machine does after the host lets go; returns the statistics.
    pub fn finish(&self, limit_s: f64) -> SimStats {
        let now = self.now();
        let mut g = self.sim.lock().unwrap_or_else(|e| e.into_inner());
        g.advance(now);
        g.run_until_quiet(limit_s);
        g.stats()
    }
}

fn link_down() -> io::Error {
    io::Error::new(io::ErrorKind::BrokenPipe, "simulated link dropped")
}

impl Port for SimPort {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        let now = self.now();
        let mut g = self.sim.lock().unwrap_or_else(|e| e.into_inner());
        g.advance(now);
        if !g.link_up() {
            return Err(link_down());
        }
        g.host_write(now, bytes);
        Ok(())
    }

    fn read(&mut self, buf: &mut Vec<u8>, timeout: Duration) -> io::Result<usize> {
        let deadline = Instant::now() + timeout;
        loop {
            let now = self.now();
            let next = {
                let mut g = self.sim.lock().unwrap_or_else(|e| e.into_inner());
                g.advance(now);
                if !g.link_up() {
                    return Err(link_down());
                }
                let n = g.host_read(now, buf);
                if n > 0 {
                    return Ok(n);
                }
                g.next_event_s()
            };
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(0);
            }
            let wait = match next {
                Some(t) => Duration::from_secs_f64(((t - now) / self.speedup).max(0.0)).min(left),
                None => left,
            };
            std::thread::sleep(wait.max(Duration::from_micros(20)).min(left));
        }
    }

    fn name(&self) -> String {
        "sim".to_string()
    }
}

/// The simulator served on the master side of a pseudo-terminal, in a thread.
pub struct PtySim {
    /// Path of the terminal to open as the serial port (e.g. `/dev/pts/7`).
    pub path: String,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<SimStats>>,
    _slave: serialport::TTYPort,
}

impl PtySim {
    /// Stop serving, let the machine finish, and return the statistics.
    pub fn finish(mut self) -> SimStats {
        self.stop.store(true, Ordering::SeqCst);
        self.thread
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default()
    }
}

/// Serve a simulator on a new pseudo-terminal pair; open [`PtySim::path`] as a real serial port.
pub fn serve_pty(cfg: SimConfig) -> Result<PtySim> {
    use serialport::SerialPort;
    use std::io::{Read, Write};
    let (mut master, slave) = serialport::TTYPort::pair()
        .map_err(|e| Error::Invalid(format!("cannot create a pseudo-terminal pair: {e}")))?;
    let path = slave
        .name()
        .ok_or_else(|| Error::Invalid("pseudo-terminal has no name".into()))?;
    master
        .set_timeout(Duration::from_millis(1))
        .map_err(|e| Error::Invalid(format!("pseudo-terminal: {e}")))?;
    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = stop.clone();
    let speedup = cfg.speedup;
    let thread = std::thread::spawn(move || {
        let start = Instant::now();
        let mut g = Grbl::new(cfg);
        let mut buf = [0u8; 4096];
        let mut out = Vec::new();
        let mut master = Some(master);
        while !stop2.load(Ordering::SeqCst) {
            let now = start.elapsed().as_secs_f64() * speedup;
            if let Some(m) = master.as_mut() {
                match m.read(&mut buf) {
                    Ok(n) if n > 0 => g.host_write(now, &buf[..n]),
                    _ => {}
                }
            } else {
                std::thread::sleep(Duration::from_millis(1));
            }
            g.advance(now);
            out.clear();
            g.host_read(now, &mut out);
            if !g.link_up() {
                // Closing the master hangs up the terminal, as a pulled cable would.
                master = None;
            } else if !out.is_empty()
                && let Some(m) = master.as_mut()
            {
                let _ = m.write_all(&out);
            }
        }
        let now = start.elapsed().as_secs_f64() * speedup;
        g.advance(now);
        g.run_until_quiet(3600.0);
        g.stats()
    });
    Ok(PtySim {
        path,
        stop,
        thread: Some(thread),
        _slave: slave,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Feed `text` at time `t`, run to `until`, return what came back.
    fn talk(g: &mut Grbl, t: f64, text: &str, until: f64) -> String {
        g.advance(t);
        g.host_write(t, text.as_bytes());
        g.advance(until);
        let mut out = Vec::new();
        g.host_read(until, &mut out);
        String::from_utf8_lossy(&out).into_owned()
    }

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
    fn parser_errors() {
        let cases = [
            ("G1 X1\n", "error:22"),         // no feed yet
            ("G7\n", "error:20"),            // unsupported G
            ("M62\n", "error:20"),           // unsupported M
            ("S-5\n", "error:4"),            // negative S
            ("G1 X1.2.3 F100\n", "error:2"), // bad number
            ("12 X1\n", "error:1"),          // no letter
            ("G0 G1 X1\n", "error:21"),      // two motion words
            ("X1 X2\n", "error:25"),
            ("G4\n", "error:28"),
            ("$Q\n", "error:3"),
        ];
        for (line, want) in cases {
            let mut g = Grbl::new(SimConfig::default());
            let out = talk(&mut g, 0.0, line, 1.0);
            assert!(out.contains(want), "{line:?} -> {out:?}");
        }
        let mut g = Grbl::new(SimConfig::default());
        let long = format!("G1 X1 F100 ({})\nG1X{}\n", "c".repeat(100), "1".repeat(90));
        let out = talk(&mut g, 0.0, &long, 1.0);
        assert!(out.contains("ok\r\nerror:11"), "{out:?}");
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
    fn laser_state_like_grbl() {
        let mut g = Grbl::new(SimConfig::default());
        let _ = talk(&mut g, 0.0, "M4 S500\nG1 X10 F600\n", 0.1);
        assert!(g.laser_on(), "M4 on while cutting");
        g.advance(5.0);
        assert!(!g.laser_on(), "M4 off at rest");
        let _ = talk(&mut g, 5.0, "M3 S500\n", 5.1);
        assert!(g.laser_on(), "M3 stays on at rest");
        let _ = talk(&mut g, 5.1, "G0 X50\n", 5.12);
        assert!(!g.laser_on(), "G0 off in laser mode");
        let _ = talk(&mut g, 5.2, "M5\n", 8.0);
        assert!(!g.laser_on());
    }

    #[test]
    fn soft_limit_alarm_and_lockout() {
        let mut g = Grbl::new(SimConfig::default());
        let out = talk(&mut g, 0.0, "G0 X500\nG0 X1\n", 1.0);
        assert!(out.contains("ALARM:2") && out.contains("error:9"), "{out}");
        let out = talk(&mut g, 1.0, "$X\nG0 X1\n", 2.0);
        assert!(out.contains("Unlocked") && out.ends_with("ok\r\n"), "{out}");
    }

    #[test]
    fn hold_then_reset_leaves_no_alarm_but_reset_in_motion_does() {
        let mut g = Grbl::new(SimConfig::default());
        let _ = talk(&mut g, 0.0, "M3 S1000\nG1 X100 F600\n", 0.5);
        assert!(g.laser_on());
        let _ = talk(&mut g, 0.5, "!", 1.0);
        assert_eq!(g.state(), SimState::Hold(true));
        assert!(!g.laser_on());
        let out = talk(&mut g, 1.0, "\x18", 1.1);
        assert!(out.contains(BANNER) && !out.contains("ALARM"), "{out}");
        assert!(!g.laser_on());
        let _ = talk(&mut g, 1.1, "G1 X200 F600\n", 1.2);
        let out = talk(&mut g, 1.2, "\x18", 1.3);
        assert!(out.contains("ALARM:3"), "{out}");
    }

    #[test]
    fn cycle_start_resumes_a_hold() {
        let mut g = Grbl::new(SimConfig::default());
        let _ = talk(&mut g, 0.0, "G1 X100 F3000\n", 0.5);
        let _ = talk(&mut g, 0.5, "!", 0.7);
        let held_at = g.position_mm()[0];
        g.advance(5.0);
        assert_eq!(g.state(), SimState::Hold(true));
        assert_eq!(g.position_mm()[0], held_at, "no motion while held");
        let _ = talk(&mut g, 5.0, "~", 5.1);
        assert_eq!(g.state(), SimState::Run);
        g.advance(8.0);
        assert_eq!(g.state(), SimState::Idle);
        assert!((g.position_mm()[0] - 100.0).abs() < 1e-9);
    }

    #[test]
    fn check_mode_runs_nothing() {
        let mut g = Grbl::new(SimConfig::default());
        let out = talk(&mut g, 0.0, "$C\nG1 X10 F100\nG7\n$C\n", 1.0);
        assert!(
            out.contains("[MSG:Enabled]")
                && out.contains("error:20")
                && out.contains("[MSG:Disabled]")
        );
        assert_eq!(g.stats().blocks_done, 0);
        assert_eq!(g.state(), SimState::Idle);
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
    fn faults_options_parse() {
        let mut c = SimConfig::default();
        for o in [
            "drop-after=100",
            "delay-ok=3:2.5",
            "lose-ok=4",
            "garble=5",
            "error=6:20",
            "alarm=7:1",
            "set=32:0",
            "speedup=10",
        ] {
            c.apply(o).unwrap();
        }
        assert_eq!(c.faults.delay_ok, Some((3, 2.5)));
        assert_eq!(c.settings[&32], 0.0);
        assert!(c.apply("nope=1").is_err());
        assert!(c.apply("speedup=-1").is_err());
    }
}
