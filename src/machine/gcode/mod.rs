//! GRBL 1.1 laser G-code from a [`Job`] sheet, with its running time estimated by
//! [`crate::machine::motion`] and its wire load kept by [`crate::machine::budget`].
//!
//! Guarantees of [`write_sheet`]: header `G21 G90 G17 G94`, `M5 S0`, the machine's power mode and
//! air assist; parts ordered deepest `nest_depth` first, then nearest neighbour; per part engrave,
//! score, every inner contour (all passes), then the outer contour (all passes); G0 travel (laser off
//! in laser mode); S scaled to the machine's `$30`; feeds in mm/min; every line at most 80
//! characters; no `$` setting writes (the required settings are stated in a comment); footer
//! `M9 M5 S0`, `G0 X0 Y0`, `M2`; every move inside the bed, else an error naming sheet, part and point.
//! Kerf is not applied here: the layout stage offsets paths.
//!
//! Coordinates are printed on a 0.001 mm grid and no move has zero length on it. Where a window of
//! 15 moves needs more bytes per second than the wire carries, the writer merges moves of that
//! window (every vertex of the job within half its tolerance of the result) until it does not; the
//! windows it cannot fix are counted in [`SheetGcode::overloaded_windows`] and the header. With
//! [`GcodeOptions::arcs`], runs of vertices on a circle become `G2`/`G3` ([`arcs`]).

pub mod arcs;
mod emit;
mod plan;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::layout::job::{Job, JobPart, Operation, Polyline, Sheet};
use crate::machine::Machine;
use crate::machine::budget::{BudgetReport, windows};
use crate::machine::motion::{Move, estimate_time_s};
use crate::profiles::{Catalog, LaserPass, LaserSettings};
use crate::{Error, Result};
use emit::{Body, costs_of, emit, keep_budget};
use plan::{PathPlan, dist, num};

/// Longest line the writer emits (characters); GRBL's line buffer holds 80.
pub const MAX_LINE_CHARS: usize = 80;
/// Default writer tolerance (mm): merges and arcs keep the job's vertices within half of it.
pub const DEFAULT_TOLERANCE_MM: f64 = 0.01;

/// The writer's choices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GcodeOptions {
    /// Tolerance t (mm): merged moves and arcs keep every vertex of the job's paths within t / 2.
    pub tolerance_mm: f64,
    /// Fit `G2`/`G3` arcs where at least 3 segments lie on a circle within t / 2.
    pub arcs: bool,
    /// Merge moves where a window of 15 moves needs more bytes/s than the wire carries.
    pub keep_budget: bool,
}

impl Default for GcodeOptions {
    fn default() -> Self {
        GcodeOptions {
            tolerance_mm: DEFAULT_TOLERANCE_MM,
            arcs: false,
            keep_budget: true,
        }
    }
}

impl GcodeOptions {
    /// An error unless the tolerance is a length in mm from 0 to 1.
    pub fn validate(&self) -> Result<()> {
        if !(0.0..=1.0).contains(&self.tolerance_mm) {
            return Err(Error::Invalid(format!(
                "G-code tolerance {} mm must be from 0 to 1 mm",
                self.tolerance_mm
            )));
        }
        Ok(())
    }
}

/// The G-code of one sheet and what it will take.
#[derive(Debug, Clone, PartialEq)]
pub struct SheetGcode {
    /// 1-based sheet number.
    pub sheet_index: usize,
    /// The program text (lines end in `\n`).
    pub text: String,
    /// Estimated run time (s) from feeds and acceleration.
    pub estimated_time_s: f64,
    /// Length cut or marked with the laser on (mm), all passes.
    pub laser_length_mm: f64,
    /// Length of G0 travel (mm).
    pub travel_length_mm: f64,
    /// Windows of 15 moves still needing more bytes/s than the machine's wire carries.
    pub overloaded_windows: usize,
    /// Highest bytes/s of a window over the wire's `baud / 10` (0 without windows).
    pub worst_window_ratio: f64,
    /// `G2`/`G3` lines in the program.
    pub arc_count: usize,
}

/// `h:mm:ss` for a duration in seconds.
pub fn format_duration(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, (s / 60) % 60, s % 60)
}

/// Printable ASCII only, at most `max` characters, so comments never break a line.
fn clean(text: &str, max: usize) -> String {
    text.chars()
        .map(|c| {
            if c.is_ascii_graphic() || c == ' ' {
                c
            } else {
                '_'
            }
        })
        .filter(|&c| c != '(' && c != ')')
        .take(max)
        .collect()
}

/// Orders the paths of a sheet and plans them, checking every point against the bed.
struct Planner<'a> {
    machine: &'a Machine,
    opts: GcodeOptions,
    pos: [f64; 2],
    plans: Vec<PathPlan>,
    context: String,
}

impl Planner<'_> {
    fn check(&self, p: [f64; 2], part: &str, op: Operation) -> Result<()> {
        let b = self.machine.bed_bounds_mm();
        let eps = 1e-6;
        if p[0] < b[0] - eps || p[1] < b[1] - eps || p[0] > b[2] + eps || p[1] > b[3] + eps {
            return Err(Error::Invalid(format!(
                "{}, part {part}, {}: point ({}, {}) mm lies outside the bed of machine '{}' \
                 (x {}..{}, y {}..{} mm); use a smaller sheet or another machine",
                self.context,
                op.name(),
                num(p[0]),
                num(p[1]),
                self.machine.name,
                num(b[0]),
                num(b[2]),
                num(b[1]),
                num(b[3])
            )));
        }
        Ok(())
    }

    /// Plan one path (machine coordinates, entry first); the head ends where its last pass ends.
    fn path(&mut self, pts: &[[f64; 2]], closed: bool, pass: &LaserPass) {
        let o = &self.opts;
        if let Some(p) = PathPlan::new(pts, closed, *pass, o.tolerance_mm, o.arcs) {
            // Open paths go back and forth, so an even number of passes ends at the entry.
            self.pos = if closed || pass.passes.is_multiple_of(2) {
                p.pts[0]
            } else {
                p.pts[p.last()]
            };
            self.plans.push(p);
        }
    }
}

/// The best entry into `p` from `from`: (distance, vertex index, reversed). Closed paths may start
/// at any vertex; open ones at either end.
fn best_entry(p: &Polyline, off: [f64; 2], from: [f64; 2]) -> (f64, usize, bool) {
    let m = |q: [f64; 2]| [q[0] + off[0], q[1] + off[1]];
    if p.points.is_empty() {
        return (f64::INFINITY, 0, false);
    }
    if p.closed {
        let mut best = (f64::INFINITY, 0, false);
        for (i, &q) in p.points.iter().enumerate() {
            let d = dist(from, m(q));
            if d < best.0 {
                best = (d, i, false);
            }
        }
        best
    } else {
        let d0 = dist(from, m(p.points[0]));
        let d1 = dist(from, m(*p.points.last().unwrap()));
        if d1 < d0 {
            (d1, p.points.len() - 1, true)
        } else {
            (d0, 0, false)
        }
    }
}

/// The points of `p` in machine coordinates, starting at the chosen entry.
fn oriented(p: &Polyline, off: [f64; 2], start: usize, reversed: bool) -> Vec<[f64; 2]> {
    let m = |q: &[f64; 2]| [q[0] + off[0], q[1] + off[1]];
    if p.closed {
        p.points[start..]
            .iter()
            .chain(&p.points[..start])
            .map(m)
            .collect()
    } else if reversed {
        p.points.iter().rev().map(m).collect()
    } else {
        p.points.iter().map(m).collect()
    }
}

fn settings_for(op: Operation, laser: &LaserSettings) -> LaserPass {
    match op {
        Operation::Engrave => laser.engrave,
        Operation::Score => laser.score,
        Operation::InnerCut | Operation::OuterCut => laser.cut,
    }
}

/// Distance from `from` to the nearest entry of `part`'s first operation that has paths.
fn part_entry_distance(part: &JobPart, off: [f64; 2], from: [f64; 2]) -> f64 {
    for op in Operation::ORDER {
        let paths = part.paths(op);
        if !paths.is_empty() {
            return paths
                .iter()
                .map(|p| best_entry(p, off, from).0)
                .fold(f64::INFINITY, f64::min);
        }
    }
    f64::INFINITY
}

/// Write the G-code of one sheet of job `job_name` (material `material`, `sheet_count` sheets in
/// all) for `machine` with `laser` settings and the default [`GcodeOptions`].
pub fn write_sheet(
    job_name: &str,
    material: &str,
    sheet: &Sheet,
    sheet_count: usize,
    machine: &Machine,
    laser: &LaserSettings,
) -> Result<SheetGcode> {
    let opts = GcodeOptions::default();
    write_sheet_with(
        job_name,
        material,
        sheet,
        sheet_count,
        machine,
        laser,
        &opts,
    )
}

/// [`write_sheet`] with the writer's options `opts`.
pub fn write_sheet_with(
    job_name: &str,
    material: &str,
    sheet: &Sheet,
    sheet_count: usize,
    machine: &Machine,
    laser: &LaserSettings,
    opts: &GcodeOptions,
) -> Result<SheetGcode> {
    opts.validate()?;
    let off = machine.sheet_offset_mm(sheet.width_mm, sheet.height_mm);
    let mut planner = Planner {
        machine,
        opts: *opts,
        pos: [0.0, 0.0],
        plans: Vec::new(),
        context: format!("sheet {}", sheet.index),
    };
    planner.parts(sheet, off, laser)?;
    let footer = footer_lines(machine);
    let body = if opts.keep_budget {
        keep_budget(&mut planner.plans, machine, &footer)
    } else {
        emit(&planner.plans, machine)
    };
    let budget =
        crate::machine::budget::report(&windows(&costs_of(&body, &footer, machine), machine.baud));
    let body_end = body.moves.last().map_or([0.0, 0.0], |m| m.to);
    let home = Move {
        from: body_end,
        to: [0.0, 0.0],
        feed_mm_min: machine.travel_feed_mm_min,
    };
    let estimated = estimate_time_s(&body.moves, machine.acceleration_mm_s2)
        + estimate_time_s(&[home], machine.acceleration_mm_s2);
    let info = HeaderInfo {
        estimated_s: estimated,
        body: &body,
        budget: &budget,
        opts,
    };
    let header = header_lines(job_name, material, sheet, sheet_count, machine, &info);
    let mut text = String::new();
    for l in header.iter().chain(&body.lines).chain(&footer) {
        debug_assert!(l.len() <= MAX_LINE_CHARS, "line too long: {l}");
        text.push_str(l);
        text.push('\n');
    }
    Ok(SheetGcode {
        sheet_index: sheet.index,
        text,
        estimated_time_s: estimated,
        laser_length_mm: body.laser_mm,
        travel_length_mm: body.travel_mm + dist(body_end, [0.0, 0.0]),
        overloaded_windows: budget.overloaded,
        worst_window_ratio: budget.worst_ratio,
        arc_count: body.arcs,
    })
}

/// What the header states about the body.
struct HeaderInfo<'a> {
    estimated_s: f64,
    body: &'a Body,
    budget: &'a BudgetReport,
    opts: &'a GcodeOptions,
}

/// The header of a sheet program: comments (job, sheet, machine, required settings, the
/// estimate, lengths and budget of `info`), then units and modes, laser off, the power mode at S0
/// and air assist on.
fn header_lines(
    job_name: &str,
    material: &str,
    sheet: &Sheet,
    sheet_count: usize,
    machine: &Machine,
    info: &HeaderInfo,
) -> Vec<String> {
    let mut est = String::new();
    let _ = write!(
        est,
        "; estimated time {} ({} s), laser {} mm, travel {} mm",
        format_duration(info.estimated_s),
        info.estimated_s.round(),
        info.body.laser_mm.round(),
        info.body.travel_mm.round()
    );
    let mut lines = vec![
        format!("; buoyant job {}", clean(job_name, 60)),
        format!(
            "; sheet {} of {sheet_count}, material {}",
            sheet.index,
            clean(material, 40)
        ),
        format!("; machine {}", clean(&machine.name, 60)),
        format!(
            "; requires GRBL settings $32={} (laser mode), $30={} (S max)",
            u8::from(machine.laser_mode_required),
            num(machine.s_max)
        ),
        format!(
            "; G0 runs at $110/$111 = {} mm/min; kerf applied by layout",
            num(machine.travel_feed_mm_min)
        ),
        est,
        format!(
            "; tolerance {} mm, arcs {} ({} G2/G3)",
            num(info.opts.tolerance_mm),
            if info.opts.arcs { "on" } else { "off" },
            info.body.arcs
        ),
        format!(
            "; overloaded windows {} of {} (15 moves over {} baud)",
            info.budget.overloaded, info.budget.windows, machine.baud
        ),
        "G21 G90 G17 G94".to_string(),
        "M5 S0".to_string(),
        format!("{} S0", machine.power_mode.word()),
    ];
    if let Some(a) = &machine.air_assist {
        lines.push(a.on.trim().to_string());
    }
    lines
}

/// The footer: air assist off, laser off, back to the origin, program end.
fn footer_lines(machine: &Machine) -> Vec<String> {
    let mut lines = Vec::new();
    match &machine.air_assist {
        Some(a) if a.off.trim() != "M9" => {
            lines.push(a.off.trim().to_string());
            lines.push("M9 M5 S0".to_string());
        }
        _ => lines.push("M9 M5 S0".to_string()),
    }
    lines.push("G0 X0 Y0".to_string());
    lines.push("M2".to_string());
    lines
}

impl Planner<'_> {
    /// Every part of `sheet` (offset `off` into machine coordinates): deeper parts first
    /// (part-in-part), then nearest neighbour within a depth.
    fn parts(&mut self, sheet: &Sheet, off: [f64; 2], laser: &LaserSettings) -> Result<()> {
        let mut remaining: Vec<&JobPart> = sheet.parts.iter().collect();
        remaining.sort_by(|a, b| b.nest_depth.cmp(&a.nest_depth).then(a.id.cmp(&b.id)));
        while !remaining.is_empty() {
            let depth = remaining[0].nest_depth;
            let (k, _) = remaining
                .iter()
                .enumerate()
                .take_while(|(_, p)| p.nest_depth == depth)
                .map(|(i, p)| (i, part_entry_distance(p, off, self.pos)))
                .fold(
                    (0, f64::INFINITY),
                    |best, c| if c.1 < best.1 { c } else { best },
                );
            let part = remaining.remove(k);
            self.part(part, off, laser)?;
        }
        Ok(())
    }

    /// The paths of one part, operation by operation, each time the nearest path next; every
    /// point is checked against the bed first.
    fn part(&mut self, part: &JobPart, off: [f64; 2], laser: &LaserSettings) -> Result<()> {
        for op in Operation::ORDER {
            let pass = settings_for(op, laser);
            let mut todo: Vec<&Polyline> = part
                .paths(op)
                .iter()
                .filter(|p| p.points.len() >= 2)
                .collect();
            while !todo.is_empty() {
                let (i, (_, start, rev)) = todo
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (i, best_entry(p, off, self.pos)))
                    .fold((0, (f64::INFINITY, 0, false)), |best, c| {
                        if c.1.0 < best.1.0 { c } else { best }
                    });
                let p = todo.remove(i);
                let pts = oriented(p, off, start, rev);
                for &q in &pts {
                    self.check(q, &part.id, op)?;
                }
                self.path(&pts, p.closed, &pass);
            }
        }
        Ok(())
    }
}

/// G-code for every sheet of `job` on `machine`, with laser settings from the job's material in
/// `catalog` and the default [`GcodeOptions`].
pub fn write_job(job: &Job, machine: &Machine, catalog: &Catalog) -> Result<Vec<SheetGcode>> {
    write_job_with(job, machine, catalog, &GcodeOptions::default())
}

/// [`write_job`] with the writer's options `opts`.
pub fn write_job_with(
    job: &Job,
    machine: &Machine,
    catalog: &Catalog,
    opts: &GcodeOptions,
) -> Result<Vec<SheetGcode>> {
    let material = catalog.sheet(&job.material)?;
    let laser = machine.laser_settings(&material)?;
    let n = job.sheets.len();
    job.sheets
        .iter()
        .map(|s| write_sheet_with(&job.name, &job.material, s, n, machine, &laser, opts))
        .collect()
}

/// The file name of sheet `index` of `count`: `out` itself for a single sheet, else `out` with
/// `-sheet-NN` (two digits at least, as the SVG, DXF and PNG files) before the extension.
pub fn sheet_path(out: &Path, index: usize, count: usize) -> PathBuf {
    if count <= 1 {
        return out.to_path_buf();
    }
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = out
        .extension()
        .map(|s| format!(".{}", s.to_string_lossy()))
        .unwrap_or_default();
    out.with_file_name(format!("{stem}-sheet-{index:02}{ext}"))
}

/// Read a job saved as JSON (`serde_json` of [`Job`]).
pub fn read_job_json(path: &Path) -> Result<Job> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| {
        Error::Invalid(format!(
            "{} (line {}, column {}): not a buoyant job: {e}",
            path.display(),
            e.line(),
            e.column()
        ))
    })
}

/// Write one G-code file per sheet of `job` with `opts` (atomically) and return the paths with
/// their programs.
pub fn write_job_files(
    job: &Job,
    machine: &Machine,
    catalog: &Catalog,
    opts: &GcodeOptions,
    out: &Path,
) -> Result<Vec<(PathBuf, SheetGcode)>> {
    let n = job.sheets.len();
    write_programs(job, machine, catalog, opts, |i| sheet_path(out, i, n))
}

/// Write one G-code file per sheet of `job` into `dir` (atomically), named like the sheet's SVG,
/// DXF and PNG files: `<job name>-sheet-NN.gcode`, even for a single sheet.
pub fn write_sheet_files(
    job: &Job,
    machine: &Machine,
    catalog: &Catalog,
    opts: &GcodeOptions,
    dir: &Path,
) -> Result<Vec<(PathBuf, SheetGcode)>> {
    write_programs(job, machine, catalog, opts, |i| {
        dir.join(format!("{}-sheet-{i:02}.gcode", job.name))
    })
}

/// Writes the programs of every sheet, sheet `i` (1-based) to `path_of(i)`.
fn write_programs(
    job: &Job,
    machine: &Machine,
    catalog: &Catalog,
    opts: &GcodeOptions,
    path_of: impl Fn(usize) -> PathBuf,
) -> Result<Vec<(PathBuf, SheetGcode)>> {
    let programs = write_job_with(job, machine, catalog, opts)?;
    let mut written = Vec::with_capacity(programs.len());
    for (i, g) in programs.into_iter().enumerate() {
        let path = path_of(i + 1);
        crate::util::fsutil::write_atomic(&path, g.text.as_bytes())?;
        written.push((path, g));
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::machine::MachineCatalog;

    fn square(x: f64, y: f64, s: f64) -> Polyline {
        Polyline {
            points: vec![[x, y], [x + s, y], [x + s, y + s], [x, y + s]],
            closed: true,
        }
    }

    fn part(id: &str, depth: u32, x: f64, y: f64) -> JobPart {
        JobPart {
            id: id.into(),
            nest_depth: depth,
            engrave: vec![Polyline {
                points: vec![[x + 2.0, y + 2.0], [x + 4.0, y + 2.0]],
                closed: false,
            }],
            score: vec![],
            inner: vec![square(x + 5.0, y + 5.0, 2.0)],
            outer: vec![square(x, y, 20.0)],
        }
    }

    fn sheet(parts: Vec<JobPart>) -> Sheet {
        Sheet {
            index: 1,
            width_mm: 300.0,
            height_mm: 200.0,
            parts,
        }
    }

    fn laser() -> LaserSettings {
        Catalog::new(None).sheet("plywood-3mm").unwrap().laser["diode"]
    }

    fn machine(name: &str) -> Machine {
        MachineCatalog::new(None).get(name).unwrap()
    }

    #[test]
    fn header_footer_and_line_rules() {
        let m = machine("generic-grbl-diode");
        let g = write_sheet(
            "t",
            "plywood-3mm",
            &sheet(vec![part("A", 0, 10.0, 10.0)]),
            1,
            &m,
            &laser(),
        )
        .unwrap();
        let lines: Vec<&str> = g.text.lines().collect();
        let first_code = lines.iter().position(|l| !l.starts_with(';')).unwrap();
        assert_eq!(
            &lines[first_code..first_code + 4],
            ["G21 G90 G17 G94", "M5 S0", "M4 S0", "M8"]
        );
        assert_eq!(&lines[lines.len() - 3..], ["M9 M5 S0", "G0 X0 Y0", "M2"]);
        assert!(lines.iter().all(|l| l.len() <= MAX_LINE_CHARS));
        assert!(lines.iter().all(|l| !l.starts_with('$')));
        assert!(g.text.contains("$30=1000"));
        // Diode cut: 100 % of S1000 at 250 mm/min; engrave 40 %.
        assert!(g.text.contains("F250 S1000"), "{}", g.text);
        assert!(g.text.contains("S400"));
        assert!(g.estimated_time_s > 0.0);
        assert!(g.text.contains("; estimated time"));
    }

    #[test]
    fn operation_order_and_all_passes() {
        let m = machine("generic-grbl-diode");
        let l = laser();
        let g = write_sheet("t", "p", &sheet(vec![part("A", 0, 10.0, 10.0)]), 1, &m, &l).unwrap();
        let cut_s = format!("S{}", (l.cut.power_pct / 100.0 * m.s_max).round());
        let engrave_at = g.text.find("S400").unwrap();
        let cut_at = g.text.find(&cut_s).unwrap();
        assert!(engrave_at < cut_at);
        // Inner square (x 15..17) is cut, all passes, before the outer square (x 10..30).
        let inner_last = g.text.rfind("X17 Y17").unwrap();
        let outer_first = g.text.find("X30 Y10").unwrap();
        assert!(inner_last < outer_first);
        // Each closed square edge count: 4 segments per pass.
        let outer_hits = g.text.matches("G1 X30 Y30").count();
        assert_eq!(outer_hits as u32, l.cut.passes);
    }

    #[test]
    fn deeper_parts_first_then_nearest() {
        let m = machine("generic-grbl-diode");
        let parts = vec![
            part("far", 0, 260.0, 175.0),
            part("inside", 1, 100.0, 100.0),
            part("near", 0, 5.0, 5.0),
        ];
        let g = write_sheet("t", "p", &sheet(parts), 1, &m, &laser()).unwrap();
        let inside = g.text.find("X120 Y100").unwrap();
        let near = g.text.find("X25 Y5").unwrap();
        let far = g.text.find("X280 Y175").unwrap();
        assert!(inside < near && near < far, "order wrong");
    }

    #[test]
    fn nearest_neighbour_travel_shorter_than_given_order() {
        let m = machine("generic-grbl-diode");
        // A zig-zag given order: far, near, far, near.
        let xs = [250.0, 10.0, 220.0, 40.0, 190.0, 70.0];
        let parts: Vec<JobPart> = xs
            .iter()
            .enumerate()
            .map(|(i, &x)| part(&format!("P{i}"), 0, x, 20.0))
            .collect();
        let g = write_sheet("t", "p", &sheet(parts), 1, &m, &laser()).unwrap();
        // Given order would travel > 900 mm between parts; NN sweeps left to right.
        assert!(g.travel_length_mm < 600.0, "travel {}", g.travel_length_mm);
    }

    #[test]
    fn outside_bed_is_a_clear_error() {
        let m = machine("k40-grbl");
        let s = Sheet {
            index: 2,
            width_mm: 600.0,
            height_mm: 300.0,
            parts: vec![part("B", 0, 400.0, 10.0)],
        };
        let e = write_sheet("t", "p", &s, 2, &m, &laser())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("sheet 2") && e.contains("part B") && e.contains("outside the bed"),
            "{e}"
        );
    }

    #[test]
    fn upper_left_origin_maps_to_negative_y() {
        let m = machine("k40-grbl");
        let s = Sheet {
            index: 1,
            width_mm: 300.0,
            height_mm: 200.0,
            parts: vec![part("A", 0, 10.0, 10.0)],
        };
        let g = write_sheet("t", "p", &s, 1, &m, &laser()).unwrap();
        // Sheet y 10 -> machine y 10 - 200.
        assert!(g.text.contains("X30 Y-190"), "{}", g.text);
    }

    #[test]
    fn sheet_paths_for_many_sheets() {
        assert_eq!(
            sheet_path(Path::new("a/job.gcode"), 1, 1),
            PathBuf::from("a/job.gcode")
        );
        assert_eq!(
            sheet_path(Path::new("a/job.gcode"), 2, 3),
            PathBuf::from("a/job-sheet-02.gcode")
        );
    }
}
