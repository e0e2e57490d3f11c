//! Choosing the `--from-line` after a stop so that no cut is ever skipped.
//!
//! GRBL answers `ok` once a line is parsed into its planner, not once it has run, and a soft reset
//! throws away every block still queued. So the first line whose motion had not completed is found
//! by walking back from the newest acknowledged line over the blocks that were still queued:
//! - with a status report taken once the feed hold had completed, whose `Bf:` field gives the free
//!   planner blocks, exactly that many blocks (planner size minus free);
//! - otherwise (alarm, lost link, a reset by the board, no `Bf:` field), every block the planner
//!   could hold plus the stepper's segment buffer (blocks already out of the planner that may not
//!   have run after an abrupt stop), and then further back over as many lines as GRBL's receive
//!   buffer could hold, a margin for firmware that answers a line before it is planned.
//!
//! Only lines that surely made a block are counted: GRBL drops a move shorter than a step, and a
//! line that made no block must not be mistaken for one still queued (that was how the old hint
//! skipped cuts). A move counts when it spans at least 1.5 steps on some axis, so the board's own
//! rounding cannot have made it zero; arcs count as no block (GRBL cuts them into many, so counting
//! none only steps back further). Every doubt rounds the resume line down: re-cutting a few
//! millimetres is harmless on a laser, skipping a cut leaves the part attached.

use std::collections::BTreeMap;

use crate::machine::stream::ProgramLine;
use crate::machine::stream::modal::ModalTracker;

/// Step segments GRBL's stepper buffer holds beyond the planner (its segment buffer of 6, one
/// kept free): after an abrupt stop they may belong to blocks already gone from the planner that
/// never ran.
const SEGMENT_BLOCKS: u32 = 5;

/// Steps per mm assumed when the board did not report `$100`/`$101` (coarse, so that fewer
/// moves count as blocks and the resume line only moves earlier).
const FALLBACK_STEPS_PER_MM: f64 = 10.0;

/// How many planner blocks were still queued when GRBL stopped, as far as it is known.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Queued {
    /// Counted from the `Bf:` field of a status report taken with motion held or finished.
    Reported(u32),
    /// Not reported: at most the planner's size, plus what the receive buffer held.
    Unknown,
}

/// Where to resume and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct ResumePoint {
    /// Index into the streamed lines of the first line to send again.
    pub(super) index: usize,
    /// The file line number to pass as `--from-line` (never a line buoyant added).
    pub(super) from_line: usize,
    /// How the line was chosen, in words.
    pub(super) reason: String,
}

/// For every line of `lines`, how many planner blocks it surely made (0 or 1), given the board's
/// `$100`/`$101` steps per mm in `settings`; `rejected[i]` marks a line GRBL answered with
/// `error:N`: it discarded the whole line, which made no block and changed no mode.
pub(super) fn sure_blocks(
    lines: &[ProgramLine],
    rejected: &[bool],
    settings: &BTreeMap<u16, f64>,
) -> Vec<u32> {
    let steps = |n: u16| {
        settings
            .get(&n)
            .copied()
            .filter(|v| v.is_finite() && *v > 0.0)
            .unwrap_or(FALLBACK_STEPS_PER_MM)
    };
    let (sx, sy) = (steps(100), steps(101));
    let mut m = ModalTracker::default();
    lines
        .iter()
        .enumerate()
        .map(|(i, l)| {
            if rejected.get(i).copied().unwrap_or(false) {
                return 0;
            }
            let from = m.pos;
            let words = ModalTracker::words(&l.text);
            m.apply(&l.text);
            // Dwells and the non-motion commands that take axis words (G10, G28, G30, G92) move
            // nothing through the planner that can be counted on.
            let no_motion = words
                .iter()
                .any(|&(c, v)| c == 'G' && [4.0, 10.0, 28.0, 30.0, 92.0].contains(&v.trunc()));
            let moved = words.iter().any(|&(c, _)| c == 'X' || c == 'Y');
            if l.text.starts_with('$') || no_motion || !moved || m.arc {
                return 0;
            }
            let mm = if m.inches { 25.4 } else { 1.0 };
            let dx = (m.pos[0] - from[0]).abs() * mm * sx;
            let dy = (m.pos[1] - from[1]).abs() * mm * sy;
            u32::from(dx.max(dy) >= 1.5)
        })
        .collect()
}

/// The resume point after a stop: `acked` lines of `lines` (a prefix) had been acknowledged,
/// `blocks[i]` is what line `i` surely queued, `queued` what GRBL still held, `planner_blocks` its
/// size and `rx_limit` the usable bytes of its receive buffer. `None` when every line was
/// acknowledged and nothing was left queued: the job had run to its end.
pub(super) fn resume_point(
    lines: &[ProgramLine],
    blocks: &[u32],
    acked: usize,
    queued: Queued,
    planner_blocks: u32,
    rx_limit: usize,
) -> Option<ResumePoint> {
    let acked = acked.min(lines.len());
    let need = match queued {
        Queued::Reported(n) => n,
        Queued::Unknown => planner_blocks + SEGMENT_BLOCKS,
    };
    // Walk back until `need` blocks are covered: the oldest of them had not completed.
    let mut index = acked;
    let mut covered = 0u32;
    while covered < need && index > 0 {
        index -= 1;
        covered += blocks[index];
    }
    if queued == Queued::Unknown {
        // A further margin of a receive buffer's worth of lines, for firmware that answers a
        // line before it is planned.
        let mut bytes = 0;
        while index > 0 && bytes + lines[index - 1].text.len() < rx_limit {
            bytes += lines[index - 1].text.len() + 1;
            index -= 1;
        }
    }
    if index >= lines.len() {
        return None;
    }
    // Lines buoyant added (the resume preamble) are not file lines: start at the first file line.
    let from_line = lines[index..].iter().map(|l| l.number).find(|&n| n > 0)?;
    let reason = match queued {
        Queued::Reported(0) => "GRBL reported an empty planner when it stopped".to_string(),
        Queued::Reported(n) => format!(
            "GRBL reported {n} planner block(s) still queued when it stopped; the reset discarded them"
        ),
        Queued::Unknown => format!(
            "GRBL did not report its planner at the stop, so buoyant stepped back over all \
             {planner_blocks} planner blocks, {SEGMENT_BLOCKS} step segments and a full receive buffer"
        ),
    };
    Some(ResumePoint {
        index,
        from_line,
        reason,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::machine::stream::Program;

    fn settings(steps: f64) -> BTreeMap<u16, f64> {
        [(100, steps), (101, steps)].into_iter().collect()
    }

    #[test]
    fn moves_shorter_than_a_step_make_no_block() {
        let p = Program::parse(
            "G21G90\nM4S0\nG0X10Y10\nG1X10.004Y10F600S500\nG1X10.004Y10\nG1X11Y10\nG4P0.5\nS200\n\
             G2X12Y10I0.5J0\nG1X12.02Y10\n",
        );
        let none = vec![false; p.lines.len()];
        let b = sure_blocks(&p.lines, &none, &settings(80.0));
        // 0.004 mm is a third of a step at 80 steps/mm; 0.02 mm is 1.6 steps.
        assert_eq!(b, [0, 0, 1, 0, 0, 1, 0, 0, 0, 1]);
        // At 10 steps/mm (unknown settings) 0.02 mm no longer surely makes a block.
        let b = sure_blocks(&p.lines, &none, &BTreeMap::new());
        assert_eq!(b, [0, 0, 1, 0, 0, 1, 0, 0, 0, 0]);
        // Inches scale the move.
        let p = Program::parse("G20\nG1X0.001F10\n");
        assert_eq!(sure_blocks(&p.lines, &[false; 2], &settings(80.0)), [0, 1]);
        // A rejected line made no block, and its G91 did not take effect; G92 moves nothing.
        let p = Program::parse("G0X10\nG91G1X5F100\nG1X10\nG92X0Y0\nG1X1\n");
        let b = sure_blocks(
            &p.lines,
            &[false, true, false, false, false],
            &settings(80.0),
        );
        assert_eq!(b, [1, 0, 0, 0, 1]);
    }

    fn numbered(n: usize) -> Vec<ProgramLine> {
        (1..=n)
            .map(|i| ProgramLine {
                number: i,
                text: format!("G1X{i}"),
            })
            .collect()
    }

    #[test]
    fn reported_blocks_are_walked_back_over_lines_that_made_blocks() {
        let lines = numbered(40);
        // Lines 31..=40 made no block (too short): 3 queued blocks are lines 28, 29 and 30.
        let blocks: Vec<u32> = (1..=40).map(|i| u32::from(i <= 30)).collect();
        let r = resume_point(&lines, &blocks, 40, Queued::Reported(3), 15, 127).unwrap();
        assert_eq!(r.from_line, 28);
        // Nothing queued: the next line not yet acknowledged.
        let r = resume_point(&lines, &blocks, 35, Queued::Reported(0), 15, 127).unwrap();
        assert_eq!(r.from_line, 36);
        assert_eq!(
            resume_point(&lines, &blocks, 40, Queued::Reported(0), 15, 127),
            None
        );
        // More queued than lines known: the start.
        let r = resume_point(&lines, &blocks, 2, Queued::Reported(5), 15, 127).unwrap();
        assert_eq!(r.from_line, 1);
    }

    #[test]
    fn unknown_queue_steps_back_over_the_planner_and_the_receive_buffer() {
        let lines = numbered(60);
        let blocks = vec![1; 60];
        // 15 + 5 blocks back from line 50 is line 31; then lines of 4-5 bytes fill 127 bytes.
        let r = resume_point(&lines, &blocks, 50, Queued::Unknown, 15, 127).unwrap();
        let bytes: usize = lines[r.index..30].iter().map(|l| l.text.len() + 1).sum();
        assert!(bytes <= 127 && bytes + lines[r.index - 1].text.len() + 1 > 127);
        assert!(r.from_line < 31);
    }

    #[test]
    fn added_lines_are_never_the_resume_line() {
        let mut lines = vec![
            ProgramLine {
                number: 0,
                text: "G0X5".into(),
            },
            ProgramLine {
                number: 0,
                text: "G1F100".into(),
            },
        ];
        lines.extend(numbered(3).into_iter().map(|mut l| {
            l.number += 20;
            l
        }));
        let blocks = vec![1; lines.len()];
        let r = resume_point(&lines, &blocks, 5, Queued::Reported(9), 15, 127).unwrap();
        assert_eq!((r.index, r.from_line), (0, 21));
    }
}
