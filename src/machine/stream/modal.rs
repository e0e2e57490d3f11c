//! The modal state a G-code prefix leaves behind (for resuming, framing and the laser-off check),
//! dwell times, and the number format of the lines buoyant adds.

/// `v` with 3 decimals, trailing zeros trimmed (`-0` as `0`).
pub(super) fn fmt(v: f64) -> String {
    let mut s = format!("{v:.3}");
    while s.contains('.') && (s.ends_with('0') || s.ends_with('.')) {
        s.pop();
    }
    if s == "-0" { "0".into() } else { s }
}

/// The modal state a G-code prefix leaves behind (for resuming).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct ModalTracker {
    pub(super) rapid: bool,
    /// G2/G3 active (GRBL cuts an arc line into many planner blocks).
    pub(super) arc: bool,
    pub(super) absolute: bool,
    pub(super) inches: bool,
    pub(super) feed: f64,
    pub(super) s: f64,
    pub(super) spindle: u8,
    pub(super) coolant: u8,
    pub(super) pos: [f64; 2],
    pub(super) laser_on_moves: Vec<[f64; 2]>,
}

impl Default for ModalTracker {
    fn default() -> Self {
        ModalTracker {
            rapid: true,
            arc: false,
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
    pub(super) fn words(text: &str) -> Vec<(char, f64)> {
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

    /// Update the state with one stripped line (`$` lines change nothing).
    pub(super) fn apply(&mut self, text: &str) {
        if text.starts_with('$') {
            return;
        }
        let words = Self::words(text);
        let (mut x, mut y) = (None, None);
        for &(c, v) in &words {
            match (c, (v * 10.0).round() as i64) {
                ('G', 0) => (self.rapid, self.arc) = (true, false),
                ('G', 10) => (self.rapid, self.arc) = (false, false),
                ('G', 20) | ('G', 30) => (self.rapid, self.arc) = (false, true),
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

/// Seconds a `G4 P..` dwell line waits (0 for any other line).
pub(super) fn dwell_s(text: &str) -> f64 {
    let w = ModalTracker::words(text);
    if w.iter().any(|&(c, v)| c == 'G' && (v - 4.0).abs() < 1e-9) {
        w.iter()
            .find(|&&(c, _)| c == 'P')
            .map_or(0.0, |&(_, v)| v.max(0.0))
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dwell_seconds() {
        assert_eq!(dwell_s("G4P2.5"), 2.5);
        assert_eq!(dwell_s("G1X4"), 0.0);
    }
}
