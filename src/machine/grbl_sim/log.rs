//! The laser log: every piece of motion the simulated machine ran with the beam on, and its text
//! form (`line x0 y0 x1 y1 s`, mm, 4 decimals) for `--sim laser-log=PATH`.

use crate::machine::grbl_sim::{Exec, Grbl};
use crate::{Error, Result};

/// A straight piece of motion run with the beam on (mm), from the program line it came from
/// (numbered as [`crate::machine::grbl_sim::Faults`] counts lines) at power `s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaserCut {
    /// Program line, from 1 at power-up, across soft resets.
    pub line: u64,
    /// Start (mm).
    pub from_mm: [f64; 2],
    /// End (mm).
    pub to_mm: [f64; 2],
    /// Spindle value S the piece was cut with.
    pub s: f64,
}

impl LaserCut {
    /// Length (mm).
    pub fn len_mm(&self) -> f64 {
        (self.to_mm[0] - self.from_mm[0]).hypot(self.to_mm[1] - self.from_mm[1])
    }
}

/// The log as text, one cut a line: `line x0 y0 x1 y1 s` (mm, 4 decimals).
pub fn format_laser_log(cuts: &[LaserCut]) -> String {
    let mut out = String::with_capacity(cuts.len() * 48);
    for c in cuts {
        out += &format!(
            "{} {:.4} {:.4} {:.4} {:.4} {:.4}\n",
            c.line, c.from_mm[0], c.from_mm[1], c.to_mm[0], c.to_mm[1], c.s
        );
    }
    out
}

/// Read a log written by [`format_laser_log`].
pub fn parse_laser_log(text: &str) -> Result<Vec<LaserCut>> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            let bad = || {
                Error::Invalid(format!(
                    "laser log line {}: '{l}' is not 'line x0 y0 x1 y1 s'",
                    i + 1
                ))
            };
            let f: Vec<&str> = l.split_whitespace().collect();
            if f.len() != 6 {
                return Err(bad());
            }
            let num = |k: usize| f[k].parse::<f64>().map_err(|_| bad());
            Ok(LaserCut {
                line: f[0].parse().map_err(|_| bad())?,
                from_mm: [num(1)?, num(2)?],
                to_mm: [num(3)?, num(4)?],
                s: num(5)?,
            })
        })
        .collect()
}

impl Grbl {
    /// Log the part of piece `e` run up to time `t`, if the beam was on for it.
    pub(super) fn log_piece(&mut self, e: &Exec, t: f64) {
        if !self.beam_on(&e.block) {
            return;
        }
        let to = e.position_at(t);
        let from = e.block.from;
        if to == from {
            return;
        }
        self.laser_log.push(LaserCut {
            line: e.block.line,
            from_mm: from,
            to_mm: to,
            s: e.block.spindle.s,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::{LaserCut, format_laser_log, parse_laser_log};
    use crate::machine::grbl_sim::tests::talk;
    use crate::machine::grbl_sim::{Grbl, SimConfig};

    #[test]
    fn a_square_is_logged_edge_by_edge() {
        let mut g = Grbl::new(SimConfig::default());
        let text = "G0 X10 Y10\nM4 S500\nG1 X20 F3000\nY20\nX10\nY10\nM5\n";
        let out = talk(&mut g, 0.0, text, 10.0);
        assert_eq!(out.matches("ok").count(), 7, "{out}");
        let log = g.laser_log();
        let want = [
            (3, [10.0, 10.0], [20.0, 10.0]),
            (4, [20.0, 10.0], [20.0, 20.0]),
            (5, [20.0, 20.0], [10.0, 20.0]),
            (6, [10.0, 20.0], [10.0, 10.0]),
        ];
        assert_eq!(log.len(), 4, "{log:?}");
        for (c, (line, a, b)) in log.iter().zip(want) {
            assert_eq!((c.line, c.from_mm, c.to_mm, c.s), (line, a, b, 500.0));
        }
        let text = format_laser_log(log);
        assert!(
            text.starts_with("3 10.0000 10.0000 20.0000 10.0000 500.0000\n"),
            "{text}"
        );
        assert_eq!(parse_laser_log(&text).unwrap(), log);
        assert!(parse_laser_log("1 2 3").is_err());
        let c = LaserCut {
            line: 1,
            from_mm: [0.0, 0.0],
            to_mm: [3.0, 4.0],
            s: 1.0,
        };
        assert_eq!(c.len_mm(), 5.0);
    }
}
