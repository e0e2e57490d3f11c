//! The G-code streamer: talks GRBL 1.1 over a [`Port`] the way a laser owner can trust.
//!
//! It waits for the banner (soft reset if none), reads `$$` and `$I`, refuses to cut unless laser
//! mode and `$30` match the machine profile (unless forced), optionally runs the file in check mode
//! first, then streams with character counting inside GRBL's receive buffer (`$` lines one at a
//! time), polls status at about 5 Hz and shows progress. Every way out that is not a clean finish
//! (GRBL error, alarm, Ctrl-C, lost or garbled link, missing `ok`) ends with a feed hold, a wait for
//! the hold to complete and a soft reset, which turns the laser off, and an error naming the last
//! acknowledged line and the `--from-line` to resume from.

use std::collections::VecDeque;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::machine::Machine;
use crate::machine::port::Port;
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
}

/// Remove `( ... )` and `; ...` comments and all whitespace from one line.
pub fn strip_line(raw: &str) -> String {
    let mut out = String::new();
    let mut paren = false;
    for c in raw.chars() {
        if paren {
            if c == ')' {
                paren = false;
            }
            continue;
        }
        match c {
            '(' => paren = true,
            ';' => break,
            c if c.is_whitespace() => {}
            c => out.push(c),
        }
    }
    out
}

impl Program {
    /// Parse G-code text.
    pub fn parse(text: &str) -> Program {
        let lines = text
            .lines()
            .enumerate()
            .filter_map(|(i, raw)| {
                let t = strip_line(raw);
                (!t.is_empty()).then_some(ProgramLine {
                    number: i + 1,
                    text: t,
                })
            })
            .collect();
        Program { lines }
    }

    /// Read and parse a G-code file.
    pub fn read(path: &Path) -> Result<Program> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Ok(Program::parse(&text))
    }

    /// Bytes on the wire, newlines included.
    pub fn wire_bytes(&self) -> usize {
        self.lines.iter().map(|l| l.text.len() + 1).sum()
    }

    /// The program from file line `from` on, preceded by lines that restore the modal state
    /// (units, distance mode, position, power mode and S, air, feed and motion mode) that the
    /// lines before it had set. The laser is off while travelling to the resume point.
    pub fn resume_from(&self, from: usize) -> Result<Program> {
        if !self.lines.iter().any(|l| l.number >= from) {
            return Err(Error::Invalid(format!(
                "--from-line {from} is past the last G-code line of the file"
            )));
        }
        let mut m = ModalTracker::default();
        for l in self.lines.iter().filter(|l| l.number < from) {
            m.apply(&l.text);
        }
        let mut pre = vec![
            format!("{}G90G17G94", if m.inches { "G20" } else { "G21" }),
            "M5S0".to_string(),
            format!("G0X{}Y{}", fmt(m.pos[0]), fmt(m.pos[1])),
        ];
        if m.coolant != 9 {
            pre.push(format!("M{}", m.coolant));
        }
        if m.spindle != 5 {
            pre.push(format!("M{}S{}", m.spindle, fmt(m.s)));
        } else if m.s > 0.0 {
            pre.push(format!("S{}", fmt(m.s)));
        }
        let mut motion = if m.rapid {
            "G0".to_string()
        } else {
            "G1".to_string()
        };
        if m.feed > 0.0 {
            motion += &format!("F{}", fmt(m.feed));
        }
        pre.push(motion);
        if !m.absolute {
            pre.push("G91".into());
        }
        let mut lines: Vec<ProgramLine> = pre
            .into_iter()
            .map(|text| ProgramLine { number: 0, text })
            .collect();
        lines.extend(self.lines.iter().filter(|l| l.number >= from).cloned());
        Ok(Program { lines })
    }
}

fn fmt(v: f64) -> String {
    let mut s = format!("{v:.3}");
    while s.contains('.') && (s.ends_with('0') || s.ends_with('.')) {
        s.pop();
    }
    if s == "-0" { "0".into() } else { s }
}

/// The modal state a G-code prefix leaves behind (for resuming).
#[derive(Debug, Clone, PartialEq)]
struct ModalTracker {
    rapid: bool,
    absolute: bool,
    inches: bool,
    feed: f64,
    s: f64,
    spindle: u8,
    coolant: u8,
    pos: [f64; 2],
    laser_on_moves: Vec<[f64; 2]>,
}

impl Default for ModalTracker {
    fn default() -> Self {
        ModalTracker {
            rapid: true,
            absolute: true,
            inches: false,
            feed: 0.0,
            s: 0.0,
            spindle: 5,
            coolant: 9,
            pos: [0.0, 0.0],
            laser_on_moves: Vec::new(),
        }
    }
}

impl ModalTracker {
    /// Words of a stripped line, (letter, value); unparsable words are skipped.
    fn words(text: &str) -> Vec<(char, f64)> {
        let up = text.to_ascii_uppercase();
        let b = up.as_bytes();
        let mut out = Vec::new();
        let mut i = 0;
        while i < b.len() {
            let c = b[i] as char;
            i += 1;
            let s = i;
            while i < b.len()
                && (b[i].is_ascii_digit() || b[i] == b'.' || b[i] == b'-' || b[i] == b'+')
            {
                i += 1;
            }
            if let Ok(v) = up[s..i].parse::<f64>() {
                out.push((c, v));
            }
        }
        out
    }

    fn apply(&mut self, text: &str) {
        if text.starts_with('$') {
            return;
        }
        let words = Self::words(text);
        let (mut x, mut y) = (None, None);
        for &(c, v) in &words {
            match (c, (v * 10.0).round() as i64) {
                ('G', 0) => self.rapid = true,
                ('G', 10) => self.rapid = false,
                ('G', 200) => self.inches = true,
                ('G', 210) => self.inches = false,
                ('G', 900) => self.absolute = true,
                ('G', 910) => self.absolute = false,
                ('M', 30) | ('M', 40) | ('M', 50) => self.spindle = (v.round()) as u8,
                ('M', 70) | ('M', 80) | ('M', 90) => self.coolant = (v.round()) as u8,
                ('M', 20) | ('M', 300) => {
                    let pos = self.pos;
                    *self = ModalTracker {
                        pos,
                        laser_on_moves: std::mem::take(&mut self.laser_on_moves),
                        ..Default::default()
                    };
                }
                ('F', _) => self.feed = v,
                ('S', _) => self.s = v,
                ('X', _) => x = Some(v),
                ('Y', _) => y = Some(v),
                _ => {}
            }
        }
        let dwell = words
            .iter()
            .any(|&(c, v)| c == 'G' && (v - 4.0).abs() < 1e-9);
        if (x.is_some() || y.is_some()) && !dwell {
            let from = self.pos;
            if self.absolute {
                self.pos = [x.unwrap_or(self.pos[0]), y.unwrap_or(self.pos[1])];
            } else {
                self.pos = [
                    self.pos[0] + x.unwrap_or(0.0),
                    self.pos[1] + y.unwrap_or(0.0),
                ];
            }
            if !self.rapid && self.spindle != 5 && self.s > 0.0 {
                self.laser_on_moves.push(from);
                self.laser_on_moves.push(self.pos);
            }
        }
    }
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
    /// Cut even if `$32` / `$30` do not match the machine profile.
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

struct Link<'a> {
    port: &'a mut dyn Port,
    buf: Vec<u8>,
    lines: VecDeque<String>,
    last_rx: Instant,
    lost: Option<String>,
}

impl Link<'_> {
    fn send(&mut self, bytes: &[u8]) -> std::result::Result<(), Stop> {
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
    fn line(&mut self, timeout: Duration) -> std::result::Result<Option<String>, Stop> {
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
                    self.last_rx = Instant::now();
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
}

/// What the board told us at connect time.
struct BoardInfo {
    firmware: String,
    rx_buffer: usize,
    planner_blocks: u32,
    settings: std::collections::BTreeMap<u16, f64>,
}

fn interrupted(opts: &SendOptions) -> bool {
    opts.interrupt
        .as_ref()
        .is_some_and(|f| f.load(Ordering::SeqCst))
}

/// Wait for a reply line satisfying `done`, failing on anything alarming; returns what came before it.
fn wait_for(
    link: &mut Link,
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
        if let Some(l) = link.line(left)? {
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

fn connect(link: &mut Link, machine: &Machine, opts: &SendOptions) -> Result<BoardInfo> {
    let banner = |r: &Reply| matches!(r, Reply::Banner(_));
    let got = match wait_for(link, opts.connect_timeout, "the banner", banner) {
        Ok(v) => v,
        Err(Stop::Lost(m)) => {
            return Err(Error::Port {
                port: link.port.name(),
                message: m,
            });
        }
        Err(_) => {
            // No banner (the board was already running, or its reset line is not wired): soft reset.
            link.send(&[0x18]).map_err(|_| lost_port(link))?;
            wait_for(link, opts.connect_timeout, "the banner", banner).map_err(|_| Error::Port {
                port: link.port.name(),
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
    if !b.starts_with("Grbl 1.1") {
        return Err(Error::Port {
            port: link.port.name(),
            message: format!("board says '{b}'; buoyant drives GRBL 1.1 only"),
        });
    }
    let to_err = |link: &Link, s: Stop, what: &str| match s {
        Stop::Alarm(c, _) => Error::Stream(format!(
            "GRBL raised ALARM:{c} while reading {what}: {}",
            alarm_meaning(c)
        )),
        Stop::Lost(m) => Error::Port {
            port: link.port.name(),
            message: m,
        },
        _ => Error::Port {
            port: link.port.name(),
            message: format!("no complete answer to {what}"),
        },
    };
    link.send(b"$$\n").map_err(|_| lost_port(link))?;
    let replies = wait_for(link, opts.connect_timeout, "$$", |r| {
        matches!(r, Reply::Ok | Reply::Error(_))
    })
    .map_err(|s| to_err(link, s, "the settings ($$)"))?;
    let mut settings = std::collections::BTreeMap::new();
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
    link.send(b"$I\n").map_err(|_| lost_port(link))?;
    let replies = wait_for(link, opts.connect_timeout, "$I", |r| {
        matches!(r, Reply::Ok | Reply::Error(_))
    })
    .map_err(|s| to_err(link, s, "the build info ($I)"))?;
    let mut firmware = b.clone();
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
    Ok(BoardInfo {
        firmware,
        rx_buffer,
        planner_blocks,
        settings,
    })
}

fn lost_port(link: &Link) -> Error {
    Error::Port {
        port: link.port.name(),
        message: link.lost.clone().unwrap_or_else(|| "link lost".into()),
    }
}

/// The settings checks: laser mode and $30 must match the profile.
fn check_settings(info: &BoardInfo, machine: &Machine, force: bool) -> Result<Vec<String>> {
    let mut problems = Vec::new();
    let laser_mode = info.settings.get(&32).copied();
    if machine.laser_mode_required && laser_mode != Some(1.0) {
        problems.push(format!(
            "GRBL has $32={} but machine '{}' needs laser mode ($32=1): without it GRBL stops at \
             every power change and the laser burns at the corners",
            laser_mode.map_or("?".into(), fmt),
            machine.name
        ));
    }
    let s_max = info.settings.get(&30).copied();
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
    let mut link = Link {
        port,
        buf: Vec::new(),
        lines: VecDeque::new(),
        last_rx: Instant::now(),
        lost: None,
    };
    let info = connect(&mut link, machine, opts)?;
    let warnings = check_settings(&info, machine, opts.force)?;
    let mut report = SendReport {
        firmware: info.firmware.clone(),
        rx_buffer_bytes: info.rx_buffer,
        warnings,
        ..Default::default()
    };
    if opts.check {
        let errors = match check_run(&mut link, &program, &info, opts) {
            Ok(e) => e,
            Err(stop) => return Err(stop_safely(&mut link, stop, None, opts)),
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
    let mut run = Run::new(&program, &info, opts, false);
    match run.stream(&mut link) {
        Ok(()) => {
            // A file that ends with the laser enabled (M3 burns at rest) is finished off here.
            let mut modal = ModalTracker::default();
            for l in &program.lines {
                modal.apply(&l.text);
            }
            if modal.spindle != 5 {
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
                let mut tail = Run::new(&off, &info, &quiet, false);
                if let Err(stop) = tail.stream(&mut link) {
                    return Err(stop_safely(&mut link, stop, None, opts));
                }
                report.warnings.push(format!(
                    "the file ends with M{} still on; buoyant sent M5 S0 to turn the laser off",
                    modal.spindle
                ));
            }
            report.lines_acked = run.acked;
            report.bytes_sent = run.bytes_sent;
            report.stream_s = run.stream_s;
            report.elapsed_s = run.started.elapsed().as_secs_f64();
            report.errors = run.errors;
            if !report.errors.is_empty() {
                let list: Vec<String> = report.errors.iter().map(|e| format!("  {e}")).collect();
                return Err(Error::Stream(format!(
                    "the job ran to the end with {} GRBL error(s) (--on-error continue):\n{}",
                    report.errors.len(),
                    list.join("\n")
                )));
            }
            Ok(report)
        }
        Err(stop) => {
            let resume = run.resume_line();
            Err(stop_safely(&mut link, stop, Some((&run, resume)), opts))
        }
    }
}

/// Run the program in check mode; returns the errors with their lines.
fn check_run(
    link: &mut Link,
    program: &Program,
    info: &BoardInfo,
    opts: &SendOptions,
) -> std::result::Result<Vec<LineError>, Stop> {
    link.send(b"$C\n")?;
    let r = wait_for(link, opts.connect_timeout, "check mode ($C)", |r| {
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
    let res = run.stream(link);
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
            link.send(&[0x18])?;
            let _ = wait_for(link, opts.connect_timeout, "the banner", |r| {
                matches!(r, Reply::Banner(_))
            });
            return Ok(errors);
        }
        Err(s) => return Err(s),
    }
    // Leaving check mode resets GRBL.
    link.send(b"$C\n")?;
    wait_for(
        link,
        opts.connect_timeout,
        "the reset after check mode",
        |r| matches!(r, Reply::Banner(_)),
    )?;
    Ok(errors)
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
    acked_history: VecDeque<usize>,
    last_ack_at: Instant,
    last_status: Option<(Instant, Status)>,
    last_poll: Instant,
    started: Instant,
    stream_s: f64,
    bytes_sent: u64,
    errors: Vec<LineError>,
    bar: indicatif::ProgressBar,
}

impl<'p> Run<'p> {
    fn new(program: &'p Program, info: &BoardInfo, opts: &'p SendOptions, check: bool) -> Self {
        let bar = if opts.progress {
            let b = indicatif::ProgressBar::new(program.lines.len() as u64);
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
        };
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
            acked_history: VecDeque::new(),
            last_ack_at: now,
            last_status: None,
            last_poll: now - opts.status_interval,
            started: now,
            stream_s: 0.0,
            bytes_sent: 0,
            errors: Vec::new(),
            bar,
        }
    }

    /// The first file line that may not have run: acknowledged lines still in the planner are
    /// flushed by the reset, so step back over as many as the last status said were queued.
    fn resume_line(&self) -> Option<usize> {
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

    fn last_acked_line(&self) -> Option<(usize, &str)> {
        let n = *self.acked_history.back()?;
        self.lines
            .iter()
            .find(|l| l.number == n)
            .map(|l| (n, l.text.as_str()))
    }

    fn stream(&mut self, link: &mut Link) -> std::result::Result<(), Stop> {
        let total = self.lines.len();
        let mut done_at: Option<Instant> = None;
        loop {
            if interrupted(self.opts) {
                return Err(Stop::Interrupted);
            }
            // Send what fits.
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
            let now = Instant::now();
            if now.duration_since(self.last_poll) >= self.opts.status_interval {
                link.send(b"?")?;
                self.last_poll = now;
            }
            // Finished when everything is answered and the machine is idle again.
            if self.next == total && self.inflight.is_empty() {
                let t = *done_at.get_or_insert_with(|| {
                    self.stream_s = self.started.elapsed().as_secs_f64();
                    now
                });
                if let Some((at, s)) = &self.last_status
                    && *at > t
                    && matches!(s.state, MachineState::Idle | MachineState::Check)
                {
                    self.bar.finish_and_clear();
                    return Ok(());
                }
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
            match reply {
                Reply::Ok | Reply::Error(_) => {
                    let Some((i, len)) = self.inflight.pop_front() else {
                        return Err(Stop::Garbled(format!(
                            "an answer '{line}' for no line sent"
                        )));
                    };
                    self.inflight_bytes -= len;
                    self.acked += 1;
                    self.last_ack_at = Instant::now();
                    let number = self.lines[i].number;
                    self.acked_history.push_back(number);
                    if self.acked_history.len() > 64 {
                        self.acked_history.pop_front();
                    }
                    self.bar.inc(1);
                    if let Reply::Error(code) = reply {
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
                            return Err(Stop::Error(e));
                        }
                    }
                }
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
                    self.last_status = Some((Instant::now(), s));
                }
                Reply::Banner(_) => return Err(Stop::Reset),
                Reply::Feedback(_) | Reply::Setting(..) => {}
                Reply::Unknown(u) => return Err(Stop::Garbled(u)),
            }
        }
    }

    fn check_timeouts(&self) -> std::result::Result<(), Stop> {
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
        // Only give up when GRBL is idle with nothing queued: then no answer is coming.
        let idle = match &self.last_status {
            Some((at, s)) => {
                *at > self.last_ack_at
                    && matches!(s.state, MachineState::Idle | MachineState::Check)
                    && s.buffer.is_none_or(|(free, _)| free >= self.planner_blocks)
            }
            None => false,
        };
        if idle {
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
}

fn dwell_s(text: &str) -> f64 {
    let w = ModalTracker::words(text);
    if w.iter().any(|&(c, v)| c == 'G' && (v - 4.0).abs() < 1e-9) {
        w.iter()
            .find(|&&(c, _)| c == 'P')
            .map_or(0.0, |&(_, v)| v.max(0.0))
    } else {
        0.0
    }
}

/// Feed hold, wait for the hold to complete, soft reset (laser off); build the error to return.
fn stop_safely(
    link: &mut Link,
    stop: Stop,
    run: Option<(&Run, Option<usize>)>,
    opts: &SendOptions,
) -> Error {
    if let Some((r, _)) = &run {
        r.bar.abandon();
    }
    let hold = !matches!(stop, Stop::Alarm(..) | Stop::Lost(_));
    let mut reset_ok = false;
    if link.lost.is_none() {
        if hold && link.send(b"!").is_ok() {
            let deadline = Instant::now() + Duration::from_secs(10);
            let mut last_poll = Instant::now() - Duration::from_secs(1);
            while Instant::now() < deadline {
                if last_poll.elapsed() >= Duration::from_millis(50) {
                    if link.send(b"?").is_err() {
                        break;
                    }
                    last_poll = Instant::now();
                }
                match link.line(Duration::from_millis(50)) {
                    Ok(Some(l)) => {
                        if let Some(Reply::Status(s)) = parse_reply(&l)
                            && matches!(
                                s.state,
                                MachineState::Hold(0)
                                    | MachineState::Idle
                                    | MachineState::Alarm
                                    | MachineState::Check
                                    | MachineState::Door(0)
                            )
                        {
                            break;
                        }
                    }
                    Ok(None) => {}
                    Err(_) => break,
                }
            }
        }
        if link.send(&[0x18]).is_ok() {
            reset_ok = wait_for(link, opts.connect_timeout, "the banner", |r| {
                matches!(r, Reply::Banner(_))
            })
            .is_ok();
        }
    }
    let safety = if reset_ok && hold {
        "GRBL was held and reset: the laser is off".to_string()
    } else if reset_ok {
        "GRBL was reset: the laser is off".to_string()
    } else if link.lost.is_some() {
        "the link is gone, so buoyant could not reset GRBL: check that the laser is off and \
         switch the machine off if in doubt"
            .to_string()
    } else {
        "GRBL did not confirm the reset: check that the laser is off".to_string()
    };
    let why = match &stop {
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
    };
    let mut msg = format!("{why}; {safety}");
    if let Some((r, resume)) = run {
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
    }
    Error::Stream(msg)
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
    fn program_strips_comments_and_keeps_file_lines() {
        let p = Program::parse("; header\nG21 G90\n\n(note) G0 X1 Y2 ; go\nG1 X3 (mid) Y4 F100\n");
        let got: Vec<(usize, &str)> = p
            .lines
            .iter()
            .map(|l| (l.number, l.text.as_str()))
            .collect();
        assert_eq!(got, [(2, "G21G90"), (4, "G0X1Y2"), (5, "G1X3Y4F100")]);
        assert_eq!(p.wire_bytes(), 7 + 7 + 11);
    }

    #[test]
    fn resume_restores_modal_state() {
        let p = Program::parse(
            "G21 G90\nM4 S0\nM8\nG0 X10 Y10\nG1 X20 Y10 F250 S800\nG1 X20 Y20\nG1 X10 Y20\n",
        );
        let r = p.resume_from(6).unwrap();
        let pre: Vec<&str> = r
            .lines
            .iter()
            .take_while(|l| l.number == 0)
            .map(|l| l.text.as_str())
            .collect();
        assert_eq!(
            pre,
            ["G21G90G17G94", "M5S0", "G0X20Y10", "M8", "M4S800", "G1F250"]
        );
        assert_eq!(r.lines[pre.len()].number, 6);
        assert!(p.resume_from(99).is_err());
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

    #[test]
    fn dwell_seconds() {
        assert_eq!(dwell_s("G4P2.5"), 2.5);
        assert_eq!(dwell_s("G1X4"), 0.0);
    }
}
