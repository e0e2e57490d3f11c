//! The G-code parser: a line's words, sorted into GRBL's modal groups and checked by its error
//! rules, then executed: modal state, soft limits, and the move or wait the line asks for.

use std::collections::{BTreeMap, VecDeque};

use crate::machine::grbl_sim::arc::{Centre, chords};
use crate::machine::grbl_sim::{Grbl, Modal, Motion, Pending, Reply};

/// One line's words: the modal-group words it has, and its value words by letter.
struct Words {
    /// Motion mode (G0 G1 G2 G3).
    motion: Option<Motion>,
    /// Plane (G17 G18 G19).
    plane: Option<u8>,
    /// G4.
    dwell: bool,
    /// Units: `Some(true)` = G20 (inches).
    units: Option<bool>,
    /// Distance mode: `Some(true)` = G90 (absolute).
    distance: Option<bool>,
    /// M3, M4 or M5.
    spindle: Option<u8>,
    /// M7, M8 or M9.
    coolant: Option<u8>,
    /// M2 or M30.
    end_program: bool,
    /// X Y Z F S P N T I J K R values.
    seen: BTreeMap<char, f64>,
}

/// Claim modal group `g` for this line; a second word of one group is error 21.
fn group(groups: &mut Vec<u8>, g: u8) -> Result<(), u32> {
    if groups.contains(&g) {
        return Err(21);
    }
    groups.push(g);
    Ok(())
}

impl Words {
    /// Sort `words` into modal groups and value words, in line order; GRBL's errors 20, 21, 25.
    fn sort(words: &[(char, f64)]) -> Result<Self, u32> {
        let mut w = Words {
            motion: None,
            plane: None,
            dwell: false,
            units: None,
            distance: None,
            spindle: None,
            coolant: None,
            end_program: false,
            seen: BTreeMap::new(),
        };
        let mut groups: Vec<u8> = Vec::new();
        for &(letter, value) in words {
            match letter {
                'G' => w.g_word(value, &mut groups)?,
                'M' => w.m_word(value, &mut groups)?,
                'X' | 'Y' | 'Z' | 'F' | 'S' | 'P' | 'N' | 'T' | 'I' | 'J' | 'K' | 'R' => {
                    if w.seen.insert(letter, value).is_some() {
                        return Err(25);
                    }
                }
                _ => return Err(20),
            }
        }
        Ok(w)
    }

    /// A G word of the supported subset.
    fn g_word(&mut self, value: f64, groups: &mut Vec<u8>) -> Result<(), u32> {
        let code = (value * 10.0).round() as i64;
        match code {
            0 | 10 | 20 | 30 => {
                group(groups, 1)?;
                self.motion = Some(match code {
                    0 => Motion::Rapid,
                    10 => Motion::Line,
                    20 => Motion::Cw,
                    _ => Motion::Ccw,
                });
            }
            40 => {
                group(groups, 0)?;
                self.dwell = true;
            }
            170 | 180 | 190 => {
                group(groups, 2)?;
                self.plane = Some((code / 10) as u8);
            }
            200 | 210 => {
                group(groups, 6)?;
                self.units = Some(code == 200);
            }
            900 | 910 => {
                group(groups, 3)?;
                self.distance = Some(code == 900);
            }
            940 => group(groups, 5)?,
            540 => group(groups, 12)?,
            _ => return Err(20),
        }
        Ok(())
    }

    /// An M word of the supported subset.
    fn m_word(&mut self, value: f64, groups: &mut Vec<u8>) -> Result<(), u32> {
        let code = (value * 10.0).round() as i64;
        match code {
            20 | 300 => {
                group(groups, 4)?;
                self.end_program = true;
            }
            30 | 40 | 50 => {
                group(groups, 7)?;
                self.spindle = Some((code / 10) as u8);
            }
            70 | 80 | 90 => {
                group(groups, 8)?;
                self.coolant = Some((code / 10) as u8);
            }
            _ => return Err(20),
        }
        Ok(())
    }

    /// Whether the line has an axis word.
    fn has_axis(&self) -> bool {
        self.seen.contains_key(&'X') || self.seen.contains_key(&'Y') || self.seen.contains_key(&'Z')
    }

    /// Whether the line moves in the plane (an X or Y word).
    fn moving(&self) -> bool {
        self.has_axis() && (self.seen.contains_key(&'X') || self.seen.contains_key(&'Y'))
    }

    /// Whether the line has any arc word (I J K R).
    fn has_arc_word(&self) -> bool {
        ['I', 'J', 'K', 'R']
            .iter()
            .any(|l| self.seen.contains_key(l))
    }

    /// GRBL's value checks, in its order: errors 4, 27, 36, 28, 24.
    fn check(&self) -> Result<(), u32> {
        let seen = &self.seen;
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
        if seen.contains_key(&'P') && !self.dwell {
            return Err(36);
        }
        if self.dwell && !seen.contains_key(&'P') {
            return Err(28);
        }
        if self.dwell && self.has_axis() && self.motion.is_none() {
            return Err(24);
        }
        Ok(())
    }
}

impl Grbl {
    /// Parse and run program line `n`; `Err(code)` is GRBL's error number.
    pub(super) fn gcode(&mut self, line: &str, n: u64, reply: Reply) -> Result<(), u32> {
        let w = Words::sort(&parse_words(line)?)?;
        w.check()?;
        let (m, target, spindle_changed) = self.modal_after(&w)?;
        let points = self.move_points(&w, &m, target)?;
        let moving = !points.is_empty();
        let laser_mode = self.setting(32) != 0.0;
        // Soft limits are checked even in check mode (every chord end of an arc, as GRBL does).
        if moving && self.setting(20) != 0.0 && !points.iter().all(|&p| self.inside_bed(p)) {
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
        let sync = w.dwell || w.end_program || (spindle_changed && !(laser_mode && moving));
        // Moves of zero steps make no block (GRBL drops them), but the line is still answered.
        let blocks: VecDeque<_> = points
            .iter()
            .filter_map(|&p| self.plan_block(p, &m, n))
            .collect();
        if !blocks.is_empty() {
            if sync {
                // Motion and a wait in one line: queue the motion, then wait for it.
                self.queue.extend(blocks);
            } else {
                self.pending = Some(Pending::Room(blocks, reply));
                return Ok(());
            }
        }
        if sync {
            let dwell_s = if w.dwell {
                w.seen.get(&'P').copied().unwrap_or(0.0)
            } else {
                0.0
            };
            self.pending = Some(Pending::Sync {
                dwell_s,
                end_program: w.end_program,
                reply,
            });
            // The planner drains here by design: the wait before was not for the wire.
            self.forget_gap();
            return Ok(());
        }
        self.send_reply(reply);
        Ok(())
    }

    /// The end points (mm) of the line's move under the modes `m`: none, the target, or an arc's
    /// chords; GRBL's arc errors (26, 32, 33, 34, 35; 20 outside the XY plane) and 36 for arc
    /// words the line does not use.
    fn move_points(&self, w: &Words, m: &Modal, target: [f64; 2]) -> Result<Vec<[f64; 2]>, u32> {
        let arc =
            matches!(m.motion, Motion::Cw | Motion::Ccw) && (w.motion.is_some() || w.has_axis());
        if !arc {
            if w.has_arc_word() {
                return Err(36);
            }
            return Ok(if w.moving() { vec![target] } else { Vec::new() });
        }
        if m.plane != 17 {
            return Err(20);
        }
        if !w.has_axis() {
            return Err(26);
        }
        if !w.moving() {
            return Err(32);
        }
        let scale = if m.inches { 25.4 } else { 1.0 };
        let seen = &w.seen;
        let centre = match seen.get(&'R') {
            Some(r) => Centre::Radius(r * scale),
            None => {
                let (i, j) = (seen.get(&'I'), seen.get(&'J'));
                Centre::Offset((i.is_some() || j.is_some()).then(|| {
                    [
                        i.copied().unwrap_or(0.0) * scale,
                        j.copied().unwrap_or(0.0) * scale,
                    ]
                }))
            }
        };
        let points = chords(
            self.target,
            target,
            m.motion == Motion::Cw,
            centre,
            self.setting(12).max(1e-6),
        )?;
        // In radius format the offsets are not used (and K never is in the XY plane there).
        if matches!(centre, Centre::Radius(_))
            && ['I', 'J', 'K'].iter().any(|l| seen.contains_key(l))
        {
            return Err(36);
        }
        Ok(points)
    }

    /// The modal state and the target after line `w`, and whether it changes the spindle mode;
    /// error 22 for a feed move without a feed rate. Nothing is changed yet.
    fn modal_after(&self, w: &Words) -> Result<(Modal, [f64; 2], bool), u32> {
        let seen = &w.seen;
        // Modal updates in GRBL's order of execution.
        let mut m = self.modal;
        if let Some(i) = w.units {
            m.inches = i;
        }
        if let Some(a) = w.distance {
            m.absolute = a;
        }
        let scale = if m.inches { 25.4 } else { 1.0 };
        if let Some(&f) = seen.get(&'F') {
            m.feed_mm_min = f * scale;
        }
        if let Some(&s) = seen.get(&'S') {
            m.spindle.s = s;
        }
        if let Some(r) = w.motion {
            m.motion = r;
        }
        if let Some(p) = w.plane {
            m.plane = p;
        }
        // A motion word or an axis word commands the motion mode; all but G0 need a feed.
        let commanded = w.motion.is_some() || w.has_axis();
        if commanded && m.motion != Motion::Rapid && m.feed_mm_min <= 0.0 {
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
        let spindle_changed = w.spindle.is_some_and(|s| s != m.spindle.mode);
        if let Some(s) = w.spindle {
            m.spindle.mode = s;
        }
        if let Some(c) = w.coolant {
            m.coolant = c;
        }
        Ok((m, target, spindle_changed))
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

#[cfg(test)]
mod tests {
    use crate::machine::grbl_sim::tests::talk;
    use crate::machine::grbl_sim::{Grbl, SimConfig};

    #[test]
    fn parser_errors() {
        let cases = [
            ("G1 X1\n", "error:22"),              // no feed yet
            ("G7\n", "error:20"),                 // unsupported G
            ("G2 X1 F100\n", "error:35"),         // no offsets
            ("G3 F100\n", "error:26"),            // no axis words
            ("G2 Z1 I1 F100\n", "error:32"),      // no axis word in the plane
            ("G2 X30 R5 F100\n", "error:34"),     // radius too small
            ("G2 X0 R5 F100\n", "error:33"),      // R with the target at the start
            ("G2 X10 I4 F100\n", "error:33"),     // radii differ
            ("G2 X10 R5 I5 F100\n", "error:36"),  // I unused in R format
            ("G1 X10 R5 F100\n", "error:36"),     // R without an arc
            ("G18 G2 X10 I5 F100\n", "error:20"), // arcs only in XY
            ("G2 X10 I5\n", "error:22"),          // no feed
            ("M62\n", "error:20"),                // unsupported M
            ("S-5\n", "error:4"),                 // negative S
            ("G1 X1.2.3 F100\n", "error:2"),      // bad number
            ("12 X1\n", "error:1"),               // no letter
            ("G0 G1 X1\n", "error:21"),           // two motion words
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
}
