//! A simulated GRBL 1.1 laser controller, for dry runs (`--port sim`) and tests.
//!
//! The model, in simulated seconds: a serial wire that carries one byte per 10 bit times each way;
//! a receive buffer of `rx_buffer_bytes - 1` usable bytes that drops bytes on overflow as the board's
//! interrupt handler does (and counts them); realtime characters `?`, `!`, `~` and 0x18 taken out of
//! the stream on arrival; a main loop that pulls characters into an 80-byte line buffer, parses the
//! G-code subset a laser uses (G0 G1 G2 G3 G4 G17 G18 G19 G20 G21 G90 G91 G94 G54, M2 M3 M4 M5 M7
//! M8 M9 M30, F S P N T X Y Z I J K R) and answers `ok` or `error:N`.
//!
//! Motion as GRBL plans it: targets rounded to whole steps (`$100`, `$101`), a move of zero steps
//! on every axis dropped (answered `ok`, no block); a 15-block planner whose blocks run the
//! trapezoidal profiles GRBL's junction-deviation planner gives them; arcs (G2/G3, XY plane only,
//! centre `I J` or radius `R`) cut into chords by the `$12` tolerance as GRBL's arc generator does,
//! the line answered once its last chord is queued (see `arc.rs` for the errors modelled); a feed
//! hold that decelerates along the queued path (through later blocks if need be) and stops where
//! the planner says; a soft reset that discards the queued blocks and the line being parsed, the
//! machine resting where motion stopped. Soft limits (ALARM:2), check mode and cycle start too.
//!
//! The laser output as GRBL drives it in laser mode (`$32=1`): on during G1/G2/G3 motion with M3/M4
//! and S>0, off for G0, M3 stays on at rest and M4 does not; in a hold the beam follows the
//! decelerating motion and goes off once the hold is complete (GRBL's `DISABLE_LASER_DURING_HOLD`).
//! Every piece of motion run with the beam on goes to the laser log ([`LaserCut`]), the piece of a
//! block cut short by a hold, reset or alarm only as far as it really went. Starved time
//! ([`SimStats::starved_s`]) is the planner waiting for the wire with too few blocks queued to
//! keep the machine at speed, or none at all.
//!
//! Probing and jogging are not modelled: they answer `error:20` / `error:3`. Fault injection (see
//! [`Faults`]) covers a dropped link, a delayed or lost `ok`, a garbled reply, and an error or
//! alarm at a given program line.
//!
//! Program lines are numbered from 1 at power-up over the G-code lines the simulator receives (not
//! `$` commands, not empty lines) and keep counting across soft resets, so a number names one line
//! of one session: [`Faults`], [`LaserCut::line`] and [`SimStats::stopped_at_line`] all use it.
//!
//! [`Grbl`] is driven by explicit times, so it is deterministic; [`simulate_stream`] streams a
//! program into it in simulated time; [`SimPort`] drives it from the wall clock (times a speed-up)
//! as a [`Port`], and [`serve_pty`] serves it on a pseudo-terminal.
//!
//! [`Port`]: crate::machine::port::Port

mod arc;
mod config;
mod faults;
mod ideal;
mod log;
mod parser;
mod planner;
mod port;
mod profile;
mod protocol;
mod state;

pub use ideal::{SimRun, simulate_stream};
pub use log::{LaserCut, format_laser_log, parse_laser_log};

use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use crate::Result;
use crate::machine::OriginCorner;

/// The banner GRBL prints after a reset.
pub const BANNER: &str = "Grbl 1.1h ['$' for help]";

/// Faults to inject. Program lines are counted from 1 at power-up over the G-code lines the simulator
/// receives (not `$` commands, not empty lines), across soft resets.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults {
    /// Drop the link (as if the cable were pulled) after this many bytes from the host.
    pub drop_link_after_bytes: Option<u64>,
    /// Stall before answering `ok` to this program line, for this many simulated seconds.
    pub delay_ok: Option<(u64, f64)>,
    /// Never answer `ok` to this program line (it still executes).
    pub lose_ok_at_line: Option<u64>,
    /// Stall at this program line, as a real board was seen to: from then on nothing starts
    /// moving, nothing more is read or answered (this line included), and the board reports
    /// Idle although its planner still holds blocks (`Bf` shows them). A soft reset ends it.
    pub stall_at_line: Option<u64>,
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
    /// Where [`SimPort::save_laser_log`] writes the laser log (`--sim laser-log=PATH`).
    pub laser_log_path: Option<std::path::PathBuf>,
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
    /// Moves dropped by the planner because they round to zero steps on every axis (still `ok`).
    pub zero_step_moves: u64,
    /// Program line of the block in which motion last came to rest short of the queued path's end
    /// (a feed hold, soft reset or alarm): the first line whose motion had not completed.
    pub stopped_at_line: Option<u64>,
    /// Simulated seconds the planner was starved while the program was still coming: its
    /// look-ahead (the rest of the running block and the queued ones) shorter than the distance
    /// to stop from the running block's feed, so the machine slows for want of blocks, or no block
    /// at all; and the parser waiting for the wire, not in a hold, a dwell or a line that waits
    /// for motion to end (M5, M2, G4 wait by design). Counted only once a later block starts, so
    /// the job's end is not. Under [`SimPort`] at a speed-up the host's own latency is sped up
    /// with the machine and shows here too; [`simulate_stream`] has none.
    pub starved_s: f64,
    /// The part of [`SimStats::starved_s`] with no block at all, the machine standing still.
    pub planner_empty_s: f64,
    /// Simulated seconds from the first block's start to the last block's end.
    pub motion_s: f64,
}

impl SimStats {
    /// Starved time as a share of motion time (%), 0 without motion.
    pub fn starved_percent(&self) -> f64 {
        if self.motion_s > 0.0 {
            100.0 * self.starved_s / self.motion_s
        } else {
            0.0
        }
    }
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

/// The motion mode (modal group 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Motion {
    /// G0.
    Rapid,
    /// G1.
    Line,
    /// G2, clockwise seen from +Z.
    Cw,
    /// G3, counter-clockwise.
    Ccw,
}

/// A planner block (mm, mm/s), in whole steps.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Block {
    from: [f64; 2],
    to: [f64; 2],
    nominal_mm_s: f64,
    max_entry_mm_s: f64,
    rapid: bool,
    spindle: Spindle,
    /// Program line the block came from.
    line: u64,
}

/// A piece of motion being run: a whole block, or part of one in a hold.
#[derive(Debug, Clone, Copy)]
struct Exec {
    block: Block,
    profile: profile::Profile,
    t_start: f64,
    t_end: f64,
    /// Whether the piece ends where its planner block ends.
    ends_block: bool,
}

/// Why the main loop is stuck on a parsed line.
#[derive(Debug, Clone)]
enum Pending {
    /// A line's motion blocks (several for an arc) waiting for free planner slots.
    Room(VecDeque<Block>, Reply),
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
    motion: Motion,
    /// 17, 18 or 19.
    plane: u8,
    absolute: bool,
    inches: bool,
    feed_mm_min: f64,
    spindle: Spindle,
    coolant: u8,
}

impl Default for Modal {
    fn default() -> Self {
        Modal {
            motion: Motion::Rapid,
            plane: 17,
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
    /// The pieces a hold still decelerates through, after the one running.
    decel: VecDeque<(Block, f64, f64, bool)>,
    v_current: f64,
    last_dir: Option<[f64; 2]>,
    hold: bool,
    /// Stalled by [`Faults::stall_at_line`] until a soft reset.
    stalled: bool,
    alarm: Option<u32>,
    check: bool,
    modal: Modal,
    /// Parser position (where the last queued move ends), mm.
    target: [f64; 2],
    /// Machine position when not moving, mm.
    rest_pos: [f64; 2],
    /// Where the planner's queued path ends, in steps (GRBL's `pl.position`).
    pl_steps: [i64; 2],
    laser_log: Vec<LaserCut>,
    /// Starvation accounting: armed by a block start, the open gaps (starved, empty; s), first
    /// start and last end.
    starve_armed: bool,
    gap_s: f64,
    empty_gap_s: f64,
    first_motion_s: Option<f64>,
    last_motion_end_s: f64,
    stats: SimStats,
    link_up: bool,
    status_count: u64,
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
            decel: VecDeque::new(),
            v_current: 0.0,
            last_dir: None,
            hold: false,
            stalled: false,
            alarm: None,
            check: false,
            modal: Modal::default(),
            target: [0.0, 0.0],
            rest_pos: [0.0, 0.0],
            pl_steps: [0, 0],
            laser_log: Vec::new(),
            starve_armed: false,
            gap_s: 0.0,
            empty_gap_s: 0.0,
            first_motion_s: None,
            last_motion_end_s: 0.0,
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

    /// The `$` settings as they stand now (the host may have changed some).
    pub fn settings(&self) -> &BTreeMap<u16, f64> {
        &self.settings
    }

    fn setting(&self, n: u16) -> f64 {
        self.settings.get(&n).copied().unwrap_or(0.0)
    }

    /// Statistics so far.
    pub fn stats(&self) -> SimStats {
        let mut s = self.stats.clone();
        s.laser_on = self.laser_on();
        s.motion_s = self
            .first_motion_s
            .map_or(0.0, |t0| (self.last_motion_end_s - t0).max(0.0));
        s
    }

    /// Every piece of motion run with the beam on so far, in order.
    pub fn laser_log(&self) -> &[LaserCut] {
        &self.laser_log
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

    /// Machine position (mm) at the current time.
    pub fn position_mm(&self) -> [f64; 2] {
        match &self.exec {
            Some(e) => e.position_at(self.t),
            None => self.rest_pos,
        }
    }

    /// Speed along the path (mm/s) at the current time, 0 at rest.
    pub fn speed_mm_s(&self) -> f64 {
        self.exec.as_ref().map_or(0.0, |e| e.speed_at(self.t))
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
        if let Some(Pending::Until(u, _)) = &self.pending {
            t = t.min(*u);
        }
        (t.is_finite()).then_some(t)
    }

    /// Run the simulation up to time `now` (s).
    pub fn advance(&mut self, now: f64) {
        loop {
            self.main_loop();
            self.start_motion();
            let next = self.next_internal_event();
            match next {
                Some(t) if t <= now => {
                    self.account_time(t);
                    self.t = self.t.max(t);
                    self.handle_events();
                }
                _ => {
                    self.account_time(now);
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

    fn next_internal_event(&self) -> Option<f64> {
        let mut t = f64::INFINITY;
        if let Some(&(a, _)) = self.wire_in.front() {
            t = t.min(a);
        }
        if let Some(e) = &self.exec {
            t = t.min(e.t_end);
        }
        if let Some(Pending::Until(u, _)) = &self.pending {
            t = t.min(*u);
        }
        t.is_finite().then_some(t)
    }
}

/// The simulator as an in-process [`Port`](crate::machine::port::Port), its clock the wall clock
/// times the configured speed-up.
#[derive(Debug, Clone)]
pub struct SimPort {
    sim: Arc<Mutex<Grbl>>,
    start: Instant,
    speedup: f64,
}

/// The simulator served on the master side of a pseudo-terminal, in a thread.
pub struct PtySim {
    /// Path of the terminal to open as the serial port (e.g. `/dev/pts/7`).
    pub path: String,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<SimStats>>,
    _slave: serialport::TTYPort,
}

/// Serve a simulator on a new pseudo-terminal pair; open [`PtySim::path`] as a real serial port.
pub fn serve_pty(cfg: SimConfig) -> Result<PtySim> {
    PtySim::serve(cfg)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Feed `text` at time `t`, run to `until`, return what came back.
    pub(super) fn talk(g: &mut Grbl, t: f64, text: &str, until: f64) -> String {
        g.advance(t);
        g.host_write(t, text.as_bytes());
        g.advance(until);
        let mut out = Vec::new();
        g.host_read(until, &mut out);
        String::from_utf8_lossy(&out).into_owned()
    }
}
