//! Parsing a G-code file into the lines to send, and resuming it part way.

use std::path::Path;

use crate::machine::stream::modal::{ModalTracker, fmt};
use crate::machine::stream::{Program, ProgramLine, strip_line};
use crate::{Error, Result};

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
        // buoyant's header names the machine in its first comment lines.
        let machine = text
            .lines()
            .take(40)
            .find_map(|l| l.trim().strip_prefix("; machine "))
            .map(|m| m.trim().to_string())
            .filter(|m| !m.is_empty());
        Program { lines, machine }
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
        // In laser mode an S change on a line without motion takes effect at once: M3 (constant
        // power) would burn at rest at the resume point. So M3 comes back at S0 and its power
        // rides on the first cutting move.
        let m3_power = (m.spindle == 3 && m.s > 0.0).then(|| fmt(m.s));
        if m3_power.is_some() {
            pre.push("M3S0".to_string());
        } else if m.spindle != 5 {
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
        let mut after = m.clone();
        let mut power = m3_power;
        for l in self.lines.iter().filter(|l| l.number >= from) {
            let mut l = l.clone();
            after.apply(&l.text);
            let moves = ModalTracker::words(&l.text)
                .iter()
                .any(|&(c, _)| c == 'X' || c == 'Y');
            if moves
                && !after.rapid
                && let Some(s) = power.take()
                && !l.text.to_ascii_uppercase().contains('S')
            {
                l.text += &format!("S{s}");
            }
            lines.push(l);
        }
        Ok(Program {
            lines,
            machine: self.machine.clone(),
        })
    }
}

#[cfg(test)]
mod tests {
    use crate::machine::stream::Program;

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
        // Constant power comes back at S0; the power rides on the first cutting move.
        let p =
            Program::parse("G21\nM3 S0\nG0 X10 Y10\nG1 X20 F250 S800\nG0 X30\nG1 X40\nG1 X50\n");
        let r = p.resume_from(5).unwrap();
        let texts: Vec<&str> = r.lines.iter().map(|l| l.text.as_str()).collect();
        assert!(texts.contains(&"M3S0"), "{texts:?}");
        assert!(!texts.iter().any(|t| t.starts_with("M3S8")), "{texts:?}");
        assert_eq!(&texts[texts.len() - 3..], ["G0X30", "G1X40S800", "G1X50"]);
    }
}
