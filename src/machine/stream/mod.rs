//! The G-code streamer: talks GRBL 1.1 over a [`Port`] the way a laser owner can trust.
//!
//! It waits for the banner (soft reset if none), reads `$$` and `$I`, refuses to cut unless laser
//! mode and `$30` match the machine profile (unless forced), optionally runs the file in check mode
//! first, then streams with character counting inside GRBL's receive buffer (`$` lines one at a
//! time), polls status at about 5 Hz and shows progress. Every way out that is not a clean finish
//! (GRBL error, alarm, Ctrl-C, lost or garbled link, missing `ok`) ends with a feed hold, a wait for
//! the hold to complete and a soft reset, which turns the laser off, and an error naming the last
//! acknowledged line and the `--from-line` to resume from.

mod counting;
mod link;
mod modal;
mod program;
mod progress;
mod recovery;
mod resume;

pub use crate::machine::wire::strip_line;
use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use crate::machine::Machine;
use crate::machine::budget::{self, BudgetReport};
use crate::machine::port::Port;
use crate::machine::stream::modal::{ModalTracker, fmt};
use crate::{Error, Result};

/// GRBL 1.1's meaning of `error:N`.
pub fn error_meaning(code: u32) -> &'static str {
    match code {
        1 => "G-code words consist of a letter and a value; the letter was not found",
        2 => "numeric value format is not valid or missing an expected value",
        3 => "Grbl '$' system command was not recognized or supported",
        4 => "negative value received for an expected positive value",
        5 => "homing cycle is not enabled via settings",
        6 => "minimum step pulse time must be greater than 3 usec",
        7 => "EEPROM read failed; reset and restored to default values",
        8 => "Grbl '$' command cannot be used unless Grbl is idle",
        9 => "G-code locked out during alarm or jog state",
        10 => "soft limits cannot be enabled without homing also enabled",
        11 => "max characters per line exceeded; the line was not processed",
        12 => "Grbl '$' setting value exceeds the maximum step rate supported",
        13 => "safety door detected as opened and door state initiated",
        14 => "build info or startup line exceeded EEPROM line length limit",
        15 => "jog target exceeds machine travel; command ignored",
        16 => "jog command with no '=' or contains prohibited g-code",
        17 => "laser mode requires PWM output",
        20 => "unsupported or invalid g-code command found in block",
        21 => "more than one g-code command from the same modal group found in block",
        22 => "feed rate has not yet been set or is undefined",
        23 => "g-code command in block requires an integer value",
        24 => "two g-code commands that both require the use of the XYZ axis words were detected",
        25 => "a g-code word was repeated in the block",
        26 => "a g-code command requires XYZ axis words in the block, but none were detected",
        27 => "N line number value is not within the valid range of 1 - 9,999,999",
        28 => "a g-code command was sent, but is missing some required P or L value words",
        29 => "Grbl supports six work coordinate systems G54-G59; G59.1-G59.3 are not supported",
        30 => "the G53 command requires either a G0 seek or G1 feed motion mode to be active",
        31 => "there are unused axis words in the block and G80 motion mode cancel is active",
        32 => "a G2 or G3 arc was commanded but there are no XYZ axis words in the selected plane",
        33 => "the motion command has an invalid target",
        34 => "a G2 or G3 arc, traced with the radius definition, had a mathematical error",
        35 => "a G2 or G3 arc, traced with the offset definition, is missing the IJK offset word",
        36 => {
            "there are unused, leftover g-code words that aren't used by any command in the block"
        }
        37 => "the G43.1 dynamic tool length offset command cannot apply an offset to that axis",
        38 => "tool number greater than max supported value",
        _ => "unknown error code",
    }
}

/// GRBL 1.1's meaning of `ALARM:N`.
pub fn alarm_meaning(code: u32) -> &'static str {
    match code {
        1 => "hard limit triggered; machine position is likely lost, re-homing is recommended",
        2 => {
            "G-code motion target exceeds machine travel (soft limit); position retained, \
              unlock with $X"
        }
        3 => "reset while in motion; position may be lost, re-homing is recommended",
        4 => "probe fail: the probe is not in the expected initial state",
        5 => "probe fail: the probe did not contact the workpiece within the programmed travel",
        6 => "homing fail: reset during active homing cycle",
        7 => "homing fail: safety door was opened during active homing cycle",
        8 => "homing fail: cycle failed to clear limit switch when pulling off",
        9 => "homing fail: could not find limit switch within search distance",
        10 => "homing fail: could not find the second limit switch for self-squaring",
        _ => "unknown alarm code",
    }
}

/// One line to send: its 1-based number in the file (0 for lines buoyant adds) and its text with
/// comments and whitespace removed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProgramLine {
    /// 1-based line number in the source file; 0 for generated lines.
    pub number: usize,
    /// What is sent (without the newline).
    pub text: String,
}

/// A G-code file ready to stream: comments, whitespace and empty lines removed.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Program {
    /// The lines, in order.
    pub lines: Vec<ProgramLine>,
    /// The machine its header says it was written for (buoyant's `; machine NAME`), if any.
    pub machine: Option<String>,
}

/// Bounding box `[min_x, min_y, max_x, max_y]` (mm) of the moves made with the laser on, or of all
/// moves if none is; `None` for a file without moves.
pub fn program_bbox_mm(program: &Program) -> Option<[f64; 4]> {
    let mut m = ModalTracker::default();
    let mut all: Vec<[f64; 2]> = Vec::new();
    for l in &program.lines {
        let before = m.pos;
        m.apply(&l.text);
        if m.pos != before {
            all.push(before);
            all.push(m.pos);
        }
    }
    let pts = if m.laser_on_moves.is_empty() {
        all
    } else {
        m.laser_on_moves
    };
    let first = pts.first()?;
    let mut b = [first[0], first[1], first[0], first[1]];
    for p in &pts {
        b = [
            b[0].min(p[0]),
            b[1].min(p[1]),
            b[2].max(p[0]),
            b[3].max(p[1]),
        ];
    }
    Some(b)
}

/// A program that traces `bbox_mm` with the laser off (G0), or with M4 at `power_pct` of `$30`.
pub fn frame_program(
    bbox_mm: [f64; 4],
    machine: &Machine,
    power_pct: Option<f64>,
) -> Result<Program> {
    let b = machine.bed_bounds_mm();
    let eps = 1e-6;
    if bbox_mm[0] < b[0] - eps
        || bbox_mm[1] < b[1] - eps
        || bbox_mm[2] > b[2] + eps
        || bbox_mm[3] > b[3] + eps
    {
        return Err(Error::Invalid(format!(
            "frame X {}..{} Y {}..{} mm leaves the bed of machine '{}' (X {}..{} Y {}..{} mm)",
            fmt(bbox_mm[0]),
            fmt(bbox_mm[2]),
            fmt(bbox_mm[1]),
            fmt(bbox_mm[3]),
            machine.name,
            fmt(b[0]),
            fmt(b[2]),
            fmt(b[1]),
            fmt(b[3])
        )));
    }
    let [x0, y0, x1, y1] = bbox_mm.map(fmt);
    let mut t = vec![
        "G21G90G17G94".to_string(),
        "M5S0".to_string(),
        format!("G0X{x0}Y{y0}"),
    ];
    let corners = [
        format!("X{x1}Y{y0}"),
        format!("X{x1}Y{y1}"),
        format!("X{x0}Y{y1}"),
        format!("X{x0}Y{y0}"),
    ];
    match power_pct {
        Some(p) => {
            if !(0.0..=10.0).contains(&p) {
                return Err(Error::Invalid(format!(
                    "--power {p} %: framing power must be 0..10 % of $30, enough to see the dot, not to mark"
                )));
            }
            let s = (p / 100.0 * machine.s_max).round();
            t.push(format!("M4S{s}"));
            for (i, c) in corners.iter().enumerate() {
                if i == 0 {
                    t.push(format!("G1{c}F{}", fmt(machine.travel_feed_mm_min / 2.0)));
                } else {
                    t.push(format!("G1{c}"));
                }
            }
        }
        None => t.extend(corners.iter().map(|c| format!("G0{c}"))),
    }
    t.push("M5S0".into());
    Ok(Program {
        machine: None,
        lines: t
            .into_iter()
            .map(|text| ProgramLine { number: 0, text })
            .collect(),
    })
}

/// GRBL's machine state in a status report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MachineState {
    /// Ready.
    Idle,
    /// Running a program.
    Run,
    /// Feed hold: 0 = complete, 1 = decelerating.
    Hold(u8),
    /// Jogging.
    Jog,
    /// Locked by an alarm.
    Alarm,
    /// Safety door open (sub-state as reported).
    Door(u8),
    /// Check mode.
    Check,
    /// Homing.
    Home,
    /// Sleeping.
    Sleep,
}

impl MachineState {
    /// Name as in the report.
    pub fn name(self) -> String {
        match self {
            MachineState::Idle => "Idle".into(),
            MachineState::Run => "Run".into(),
            MachineState::Hold(n) => format!("Hold:{n}"),
            MachineState::Jog => "Jog".into(),
            MachineState::Alarm => "Alarm".into(),
            MachineState::Door(n) => format!("Door:{n}"),
            MachineState::Check => "Check".into(),
            MachineState::Home => "Home".into(),
            MachineState::Sleep => "Sleep".into(),
        }
    }
}

/// A parsed GRBL 1.1 status report `<...>`; optional fields are `None` when absent.
#[derive(Debug, Clone, PartialEq)]
pub struct Status {
    /// Machine state.
    pub state: MachineState,
    /// Machine position (mm), when reported.
    pub mpos_mm: Option<[f64; 3]>,
    /// Work position (mm), when reported.
    pub wpos_mm: Option<[f64; 3]>,
    /// Planner blocks free and receive-buffer bytes free (`Bf`).
    pub buffer: Option<(u32, u32)>,
    /// Feed (mm/min) and spindle/laser S (`FS`, or `F` alone).
    pub feed_spindle: Option<(f64, f64)>,
    /// Feed, rapid and spindle overrides (%).
    pub overrides: Option<[u32; 3]>,
    /// Work coordinate offset (mm).
    pub wco_mm: Option<[f64; 3]>,
}

fn floats<const N: usize>(s: &str) -> Option<[f64; N]> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse().ok())
        .collect::<Option<_>>()?;
    if v.len() < N {
        return None;
    }
    let mut out = [0.0; N];
    out.copy_from_slice(&v[..N]);
    Some(out)
}

/// Parse a status report line such as `<Run|MPos:1.000,2.000,0.000|Bf:15,127|FS:500,1000>`.
pub fn parse_status(line: &str) -> Option<Status> {
    let inner = line.trim().strip_prefix('<')?.strip_suffix('>')?;
    let mut fields = inner.split('|');
    let st = fields.next()?;
    let (name, sub) = match st.split_once(':') {
        Some((n, s)) => (n, s.parse::<u8>().ok()),
        None => (st, None),
    };
    let state = match name {
        "Idle" => MachineState::Idle,
        "Run" => MachineState::Run,
        "Hold" => MachineState::Hold(sub.unwrap_or(0)),
        "Jog" => MachineState::Jog,
        "Alarm" => MachineState::Alarm,
        "Door" => MachineState::Door(sub.unwrap_or(0)),
        "Check" => MachineState::Check,
        "Home" => MachineState::Home,
        "Sleep" => MachineState::Sleep,
        _ => return None,
    };
    let mut s = Status {
        state,
        mpos_mm: None,
        wpos_mm: None,
        buffer: None,
        feed_spindle: None,
        overrides: None,
        wco_mm: None,
    };
    for f in fields {
        let (k, v) = f.split_once(':')?;
        match k {
            "MPos" => s.mpos_mm = Some(floats::<3>(v)?),
            "WPos" => s.wpos_mm = Some(floats::<3>(v)?),
            "WCO" => s.wco_mm = Some(floats::<3>(v)?),
            "Bf" => {
                let b = floats::<2>(v)?;
                s.buffer = Some((b[0] as u32, b[1] as u32));
            }
            "FS" => {
                let b = floats::<2>(v)?;
                s.feed_spindle = Some((b[0], b[1]));
            }
            "F" => s.feed_spindle = Some((floats::<1>(v)?[0], 0.0)),
            "Ov" => {
                let b = floats::<3>(v)?;
                s.overrides = Some([b[0] as u32, b[1] as u32, b[2] as u32]);
            }
            _ => {} // Pn, Ln, A and future fields carry nothing the streamer needs
        }
    }
    Some(s)
}

/// One line GRBL sent.
#[derive(Debug, Clone, PartialEq)]
pub enum Reply {
    /// `ok`.
    Ok,
    /// `error:N`.
    Error(u32),
    /// `ALARM:N`.
    Alarm(u32),
    /// `<...>`.
    Status(Status),
    /// The `Grbl X.Y...` banner (after a reset).
    Banner(String),
    /// `[...]` feedback (messages, version, options).
    Feedback(String),
    /// `$N=V` setting.
    Setting(u16, f64),
    /// Anything else: a garbled or foreign line.
    Unknown(String),
}

/// Classify one reply line (without its line ending).
pub fn parse_reply(line: &str) -> Option<Reply> {
    let l = line.trim();
    if l.is_empty() {
        return None;
    }
    if l == "ok" {
        return Some(Reply::Ok);
    }
    if let Some(n) = l.strip_prefix("error:") {
        return Some(
            n.parse()
                .map(Reply::Error)
                .unwrap_or(Reply::Unknown(l.into())),
        );
    }
    if let Some(n) = l.strip_prefix("ALARM:") {
        return Some(
            n.parse()
                .map(Reply::Alarm)
                .unwrap_or(Reply::Unknown(l.into())),
        );
    }
    if l.starts_with('<') {
        return Some(
            parse_status(l)
                .map(Reply::Status)
                .unwrap_or(Reply::Unknown(l.into())),
        );
    }
    if l.starts_with("Grbl ") {
        return Some(Reply::Banner(l.into()));
    }
    if l.starts_with('[') && l.ends_with(']') {
        return Some(Reply::Feedback(l[1..l.len() - 1].into()));
    }
    if let Some(rest) = l.strip_prefix('$')
        && let Some((k, v)) = rest.split_once('=')
        && let (Ok(k), Ok(v)) = (k.parse::<u16>(), v.parse::<f64>())
    {
        return Some(Reply::Setting(k, v));
    }
    if l.starts_with("$N") {
        return Some(Reply::Feedback(l.into()));
    }
    Some(Reply::Unknown(l.into()))
}

/// What to do after `error:N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OnError {
    /// Hold, reset and stop (the default).
    #[default]
    Stop,
    /// Report and go on; the run still fails at the end.
    Continue,
}

/// Flow control.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Protocol {
    /// Keep GRBL's receive buffer as full as it safely can be (the default).
    #[default]
    CharacterCounting,
    /// Send one line, wait for its answer (slow on short segments; for comparison).
    SendResponse,
}

/// Options of one run.
#[derive(Debug, Clone)]
pub struct SendOptions {
    /// Run the whole file in check mode (`$C`) first; cut only if it has no errors.
    pub check: bool,
    /// Cut even if `$32` / `$30` do not match the machine profile, or the file's header names
    /// another machine.
    pub force: bool,
    /// Resume from this file line (1-based), restoring the modal state first.
    pub from_line: Option<usize>,
    /// Behaviour on `error:N`.
    pub on_error: OnError,
    /// Flow control.
    pub protocol: Protocol,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// How long an answer may be missing while GRBL is idle (or silent) before giving up.
    pub ack_timeout: Duration,
    /// How long to wait for the banner, before and after a soft reset.
    pub connect_timeout: Duration,
    /// Status poll period (GRBL advises at most 5 Hz).
    pub status_interval: Duration,
    /// Set (e.g. by a Ctrl-C handler) to stop the run safely.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// The wire's baud rate, for the byte-budget check of the report; the machine's when `None`.
    pub baud: Option<u32>,
}

impl Default for SendOptions {
    fn default() -> Self {
        SendOptions {
            check: false,
            force: false,
            from_line: None,
            on_error: OnError::Stop,
            protocol: Protocol::CharacterCounting,
            progress: false,
            ack_timeout: Duration::from_secs(10),
            connect_timeout: Duration::from_secs(3),
            status_interval: Duration::from_millis(200),
            interrupt: None,
            baud: None,
        }
    }
}

/// An `error:N` answered to a line.
#[derive(Debug, Clone, PartialEq)]
pub struct LineError {
    /// File line number (0 for lines buoyant added).
    pub line: usize,
    /// The line as sent.
    pub text: String,
    /// GRBL's error code (an alarm code for alarms in check mode).
    pub code: u32,
    /// GRBL's meaning.
    pub meaning: String,
}

impl std::fmt::Display for LineError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "line {}: {}: error:{} ({})",
            self.line, self.text, self.code, self.meaning
        )
    }
}

/// What a finished run did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SendReport {
    /// Firmware version from `$I` (or the banner).
    pub firmware: String,
    /// Receive buffer size used for character counting (bytes).
    pub rx_buffer_bytes: usize,
    /// Lines sent and acknowledged in the cutting run.
    pub lines_acked: usize,
    /// Bytes of G-code sent in the cutting run (newlines included, status polls not).
    pub bytes_sent: u64,
    /// Seconds from the first to the last acknowledged line.
    pub stream_s: f64,
    /// Seconds until the machine was idle again.
    pub elapsed_s: f64,
    /// Errors met (only with `OnError::Continue`, or found by `--check`).
    pub errors: Vec<LineError>,
    /// Warnings (settings overridden by `--force`).
    pub warnings: Vec<String>,
    /// Windows of 15 moves that need more bytes per second than the wire carries (the planner
    /// would starve there), of the lines streamed.
    pub budget: BudgetReport,
}

/// Why a run stopped early.
enum Stop {
    Error(LineError),
    Alarm(u32, Option<(usize, String)>),
    Interrupted,
    Lost(String),
    Garbled(String),
    Silent(String),
    Reset,
}

/// The serial link: the port plus what was read from it but not yet consumed.
struct Link<'a> {
    port: &'a mut dyn Port,
    buf: Vec<u8>,
    lines: VecDeque<String>,
    lost: Option<String>,
}

/// What the board told us at connect time.
struct BoardInfo {
    firmware: String,
    rx_buffer: usize,
    planner_blocks: u32,
    settings: BTreeMap<u16, f64>,
}

/// Streaming state of one pass over the program.
struct Run<'p> {
    lines: &'p [ProgramLine],
    check: bool,
    limit: usize,
    planner_blocks: u32,
    opts: &'p SendOptions,
    next: usize,
    inflight: VecDeque<(usize, usize)>,
    inflight_bytes: usize,
    acked: usize,
    /// The board's `$$` (steps per mm decide which lines made planner blocks).
    settings: BTreeMap<u16, f64>,
    /// The line GRBL rejected, which stopped the run: it never ran, so resuming starts no later.
    error_index: Option<usize>,
    /// Lines GRBL answered with `error:N` (by index): they made no planner block.
    rejected: Vec<bool>,
    last_ack_at: Instant,
    last_status: Option<(Instant, Status)>,
    /// Since when the reports say Idle (or Check) at one unchanged position, and that position.
    still_since: Option<(Instant, [f64; 3])>,
    last_poll: Instant,
    started: Instant,
    stream_s: f64,
    bytes_sent: u64,
    errors: Vec<LineError>,
    bar: indicatif::ProgressBar,
}

/// Stream `program` to the GRBL on `port` for `machine`. See the module doc for the guarantees.
pub fn send(
    port: &mut dyn Port,
    program: &Program,
    machine: &Machine,
    opts: &SendOptions,
) -> Result<SendReport> {
    let program = match opts.from_line {
        Some(n) => program.resume_from(n)?,
        None => program.clone(),
    };
    if program.lines.is_empty() {
        return Err(Error::Invalid(
            "the G-code file has no lines to send".into(),
        ));
    }
    // Before anything reaches the board: feeds, power and bed limits are the header machine's.
    if let Some(written) = &program.machine
        && *written != machine.name
        && !opts.force
    {
        return Err(Error::Invalid(format!(
            "the G-code was written for machine {written} (its header says '; machine \
             {written}'), not {}: its feeds, power and bed limits are {written}'s. Write it \
             again for this machine (buoyant gcode JOB --machine {} or make --machine {}), or \
             send with --machine {written}; --force sends it anyway",
            machine.name, machine.name, machine.name
        )));
    }
    let mut link = Link::new(port);
    let info = link.connect(machine, opts)?;
    let warnings = info.check_settings(machine, opts.force)?;
    let mut report = SendReport {
        firmware: info.firmware.clone(),
        rx_buffer_bytes: info.rx_buffer,
        warnings,
        ..Default::default()
    };
    if let Some(written) = program.machine.as_ref().filter(|w| **w != machine.name) {
        report.warnings.push(format!(
            "--force: sending G-code written for machine {written} to {}",
            machine.name
        ));
    }
    report.budget = program_budget(&program, machine, &info, opts);
    let restore = link.request_buffer_counts(&info, opts, &mut report.warnings);
    let result = check_and_cut(&mut link, &program, &info, opts, &mut report);
    // The status mask goes back to what the owner had, whatever happened (unless the link is gone).
    match (result, restore) {
        (Ok(()), Some(v)) => {
            if let Err(m) = link.restore_setting(10, v, opts) {
                report.warnings.push(m);
            }
            Ok(report)
        }
        (Ok(()), None) => Ok(report),
        (Err(Error::Stream(msg)), Some(v)) => {
            Err(Error::Stream(match link.restore_setting(10, v, opts) {
                Ok(()) => msg,
                Err(m) => format!("{msg}.\n{m}"),
            }))
        }
        (Err(e), _) => Err(e),
    }
}

/// The byte budget of the lines to stream, at the wire's baud and the board's rapid rate.
fn program_budget(
    program: &Program,
    machine: &Machine,
    info: &BoardInfo,
    opts: &SendOptions,
) -> BudgetReport {
    let rapid = [110, 111]
        .iter()
        .filter_map(|n| info.settings.get(n).copied())
        .filter(|v| *v > 0.0)
        .reduce(f64::min)
        .unwrap_or(machine.travel_feed_mm_min);
    let lines: Vec<&str> = program.lines.iter().map(|l| l.text.as_str()).collect();
    let mut b = budget::overloaded_windows(&lines, opts.baud.unwrap_or(machine.baud), rapid);
    // Say the window's place as a file line number, as every other message does.
    b.worst_line = b
        .worst_line
        .and_then(|i| program.lines.get(i.checked_sub(1)?))
        .map(|l| l.number);
    b
}

/// The optional check-mode pass, then the cutting run, then the laser-off tail; `report` gets
/// the run's counts.
fn check_and_cut(
    link: &mut Link,
    program: &Program,
    info: &BoardInfo,
    opts: &SendOptions,
    report: &mut SendReport,
) -> Result<()> {
    if opts.check {
        let errors = match link.check_run(program, info, opts) {
            Ok(e) => e,
            Err(stop) => return Err(link.stop_safely(stop, None, opts)),
        };
        if !errors.is_empty() {
            let list: Vec<String> = errors.iter().map(|e| format!("  {e}")).collect();
            return Err(Error::Stream(format!(
                "check mode found {} error(s); nothing was cut:\n{}",
                errors.len(),
                list.join("\n")
            )));
        }
    }
    let mut run = Run::new(program, info, opts, false);
    match run.stream(link) {
        Ok(()) => {
            // A clean finish must still leave the laser off.
            if let Some(warning) = link.laser_off_at_end(program, info, opts)? {
                report.warnings.push(warning);
            }
            run.fill_report(report);
            if !report.errors.is_empty() {
                let list: Vec<String> = report.errors.iter().map(|e| format!("  {e}")).collect();
                return Err(Error::Stream(format!(
                    "the job ran to the end with {} GRBL error(s) (--on-error continue):\n{}",
                    report.errors.len(),
                    list.join("\n")
                )));
            }
            Ok(())
        }
        Err(stop) => Err(link.stop_safely(stop, Some(&run), opts)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_reports_with_optional_fields() {
        let s = parse_status("<Run|MPos:1.000,2.500,0.000|Bf:15,127|FS:500,1000|Ov:100,100,100|WCO:0.000,0.000,0.000>").unwrap();
        assert_eq!(s.state, MachineState::Run);
        assert_eq!(s.mpos_mm, Some([1.0, 2.5, 0.0]));
        assert_eq!(s.buffer, Some((15, 127)));
        assert_eq!(s.feed_spindle, Some((500.0, 1000.0)));
        assert_eq!(s.overrides, Some([100, 100, 100]));
        assert!(s.wco_mm.is_some());
        let s = parse_status("<Hold:1|WPos:0,0,0|F:300>").unwrap();
        assert_eq!(s.state, MachineState::Hold(1));
        assert_eq!(s.wpos_mm, Some([0.0; 3]));
        assert!(s.buffer.is_none() && s.mpos_mm.is_none());
        for st in ["Idle", "Jog", "Alarm", "Door:2", "Check", "Home", "Sleep"] {
            assert!(
                parse_status(&format!("<{st}|MPos:0,0,0>")).is_some(),
                "{st}"
            );
        }
        assert!(parse_status("<Dance|MPos:0,0,0>").is_none());
        assert!(parse_status("<Idle|MPos:x,0,0>").is_none());
    }

    #[test]
    fn replies_classified() {
        assert_eq!(parse_reply("ok"), Some(Reply::Ok));
        assert_eq!(parse_reply("error:22"), Some(Reply::Error(22)));
        assert_eq!(parse_reply("ALARM:2"), Some(Reply::Alarm(2)));
        assert_eq!(parse_reply("$30=1000"), Some(Reply::Setting(30, 1000.0)));
        assert!(matches!(
            parse_reply("[OPT:V,15,128]"),
            Some(Reply::Feedback(_))
        ));
        assert!(matches!(
            parse_reply("Grbl 1.1h ['$' for help]"),
            Some(Reply::Banner(_))
        ));
        assert!(matches!(
            parse_reply("o\u{fffd}k%"),
            Some(Reply::Unknown(_))
        ));
        assert_eq!(parse_reply("  "), None);
        assert!(error_meaning(22).contains("feed rate"));
        assert!(alarm_meaning(2).contains("soft limit"));
    }

    #[test]
    fn bbox_of_laser_moves() {
        let p = Program::parse("G21\nM4 S0\nG0 X5 Y5\nG1 X50 Y5 F100 S500\nG1 X50 Y40\nG0 X0 Y0\n");
        assert_eq!(program_bbox_mm(&p), Some([5.0, 5.0, 50.0, 40.0]));
    }

    #[test]
    fn frame_stays_off_or_low() {
        let m = crate::machine::MachineCatalog::new(None)
            .get("generic-grbl-diode")
            .unwrap();
        let f = frame_program([5.0, 5.0, 50.0, 40.0], &m, None).unwrap();
        assert!(f.lines.iter().all(|l| !l.text.starts_with("G1")
            && !l.text.starts_with("M3")
            && !l.text.starts_with("M4")));
        let f = frame_program([5.0, 5.0, 50.0, 40.0], &m, Some(1.0)).unwrap();
        assert!(f.lines.iter().any(|l| l.text == "M4S10"));
        assert!(frame_program([5.0, 5.0, 50.0, 40.0], &m, Some(50.0)).is_err());
        assert!(frame_program([5.0, 5.0, 500.0, 40.0], &m, None).is_err());
    }
}
