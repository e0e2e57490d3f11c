//! Emitting the planned paths of a sheet as G-code lines, and keeping the byte budget: merging
//! moves of every overloaded window and re-checking until none is left or no merge helps.

use crate::machine::Machine;
use crate::machine::budget::{LineCost, Window, line_costs, windows};
use crate::machine::gcode::plan::{PathPlan, Step, dist, num};
use crate::machine::motion::{Move, arc_moves, arc_sweep_rad};

/// Most rounds of merging and re-checking the budget of one sheet.
const MAX_BUDGET_ROUNDS: usize = 60;

/// Travels shorter than this (mm) are not emitted: below one motor step of a hobby laser (80-100
/// steps/mm), a G0 there moves nothing and only toggles the beam between two cuts.
pub(super) const MIN_TRAVEL_MM: f64 = 0.01;

/// The emitted body of a program (between header and footer).
#[derive(Debug, Default)]
pub(super) struct Body {
    pub(super) lines: Vec<String>,
    /// For each straight cut line, the (plan, vertex) it ends at: what a merge may drop.
    pub(super) origin: Vec<Option<(usize, usize)>>,
    pub(super) moves: Vec<Move>,
    pub(super) laser_mm: f64,
    pub(super) travel_mm: f64,
    pub(super) arcs: usize,
}

/// Mutable state while emitting one body.
struct Emitter<'a> {
    machine: &'a Machine,
    body: Body,
    pos: [f64; 2],
    feed: Option<f64>,
    power: Option<i64>,
}

impl Emitter<'_> {
    fn travel(&mut self, to: [f64; 2]) {
        if dist(self.pos, to) < MIN_TRAVEL_MM {
            return;
        }
        let b = &mut self.body;
        b.lines.push(format!("G0 X{} Y{}", num(to[0]), num(to[1])));
        b.origin.push(None);
        b.moves.push(Move {
            from: self.pos,
            to,
            feed_mm_min: self.machine.travel_feed_mm_min,
        });
        b.travel_mm += dist(self.pos, to);
        self.pos = to;
    }

    /// One move of plan `index` to `step`, straight or along its arc.
    fn cut(&mut self, plan: &PathPlan, index: usize, step: Step) {
        let pass = &plan.pass;
        let to = plan.pts[step.to];
        let s = (pass.power_pct / 100.0 * self.machine.s_max).round() as i64;
        let feed = pass.speed_mm_min.min(self.machine.max_feed_mm_min);
        let b = &mut self.body;
        let mut line = match step.arc {
            None => {
                b.moves.push(Move {
                    from: self.pos,
                    to,
                    feed_mm_min: feed,
                });
                b.laser_mm += dist(self.pos, to);
                b.origin.push(Some((index, step.to)));
                format!("G1 X{} Y{}", num(to[0]), num(to[1]))
            }
            Some((c, cw)) => {
                let (i, j) = (c[0] - self.pos[0], c[1] - self.pos[1]);
                let sweep = arc_sweep_rad([-i, -j], [to[0] - c[0], to[1] - c[1]], cw);
                b.laser_mm += i.hypot(j) * sweep.abs();
                b.moves.extend(arc_moves(self.pos, to, c, cw, feed));
                b.origin.push(None);
                b.arcs += 1;
                let g = if cw { "G2" } else { "G3" };
                format!(
                    "{g} X{} Y{} I{} J{}",
                    num(to[0]),
                    num(to[1]),
                    num(i),
                    num(j)
                )
            }
        };
        if self.feed != Some(feed) {
            line += &format!(" F{}", num(feed));
            self.feed = Some(feed);
        }
        if self.power != Some(s) {
            line += &format!(" S{s}");
            self.power = Some(s);
        }
        b.lines.push(line);
        self.pos = to;
    }
}

/// The body of `plans`, all passes of each, on `machine`.
pub(super) fn emit(plans: &[PathPlan], machine: &Machine) -> Body {
    let mut e = Emitter {
        machine,
        body: Body::default(),
        pos: [0.0, 0.0],
        feed: None,
        power: None,
    };
    for (index, p) in plans.iter().enumerate() {
        e.travel(p.pts[0]);
        let forward = p.steps(true);
        let backward = if p.closed { Vec::new() } else { p.steps(false) };
        for k in 0..p.pass.passes {
            let steps = if p.closed || k % 2 == 0 {
                &forward
            } else {
                &backward
            };
            for &s in steps {
                e.cut(p, index, s);
            }
        }
    }
    e.body
}

/// The costs of the body and footer lines (the header moves nothing, so no window spans it).
pub(super) fn costs_of(body: &Body, footer: &[String], machine: &Machine) -> Vec<LineCost> {
    let lines: Vec<&str> = body
        .lines
        .iter()
        .chain(footer)
        .map(String::as_str)
        .collect();
    line_costs(&lines, machine.travel_feed_mm_min)
}

/// Emit `plans`, merging moves of overloaded windows and re-checking until none is left or no
/// merge helps any more.
pub(super) fn keep_budget(plans: &mut [PathPlan], machine: &Machine, footer: &[String]) -> Body {
    for _ in 0..MAX_BUDGET_ROUNDS {
        let body = emit(plans, machine);
        let costs = costs_of(&body, footer, machine);
        let over: Vec<Window> = windows(&costs, machine.baud)
            .into_iter()
            .filter(|w| w.ratio > 1.0)
            .collect();
        if over.is_empty() || !relieve(plans, &body, &costs, &over, machine.baud) {
            return body;
        }
    }
    emit(plans, machine)
}

/// Drop vertices of the straight cuts in each overloaded window of `over`, shortest moves first,
/// until the window's remaining bytes fit its time at `baud` (the next round re-checks exactly);
/// whether any was dropped.
fn relieve(
    plans: &mut [PathPlan],
    body: &Body,
    costs: &[LineCost],
    over: &[Window],
    baud: u32,
) -> bool {
    let wire = crate::machine::budget::wire_bytes_per_s(baud);
    let mut saved = vec![0usize; costs.len()];
    let mut any = false;
    for w in over {
        let span = w.first_line..=w.last_line;
        let mut bytes = w.bytes - saved[span.clone()].iter().sum::<usize>();
        let mut cands: Vec<(f64, usize, usize, usize)> = span
            .filter(|&l| l < body.origin.len())
            .filter_map(|l| body.origin[l].map(|(p, k)| (l, p, k)))
            .filter(|&(_, p, k)| plans[p].is_kept(k))
            .map(|(l, p, k)| (plans[p].local_length_mm(k), l, p, k))
            .collect();
        cands.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for (_, l, p, k) in cands {
            if bytes as f64 <= w.time_s * wire {
                break;
            }
            if plans[p].drop_vertex(k) {
                bytes -= costs[l].bytes;
                saved[l] = costs[l].bytes;
                any = true;
            }
        }
    }
    any
}

#[cfg(test)]
mod tests {
    use super::{MIN_TRAVEL_MM, dist};
    use crate::layout::job::{JobPart, Polyline, Sheet};
    use crate::machine::gcode::{GcodeOptions, SheetGcode, write_sheet_with};
    use crate::machine::{Machine, MachineCatalog};
    use crate::profiles::Catalog;
    use std::f64::consts::TAU;

    fn machine() -> Machine {
        MachineCatalog::new(None).get("generic-grbl-diode").unwrap()
    }

    /// A sheet with one part whose outer contour is `outer` and engraving `engrave`.
    fn write(outer: Vec<Polyline>, engrave: Vec<Polyline>, opts: &GcodeOptions) -> SheetGcode {
        let sheet = Sheet {
            index: 1,
            width_mm: 300.0,
            height_mm: 200.0,
            parts: vec![JobPart {
                id: "A".into(),
                nest_depth: 0,
                engrave,
                score: vec![],
                inner: vec![],
                outer,
            }],
        };
        let laser = Catalog::new(None).sheet("plywood-3mm").unwrap().laser["diode"];
        write_sheet_with("t", "p", &sheet, 1, &machine(), &laser, opts).unwrap()
    }

    /// `n` vertices of a circle of radius `r` around `c`, counter-clockwise unless `cw`.
    fn ring(c: [f64; 2], r: f64, n: usize, cw: bool) -> Polyline {
        let s = if cw { -1.0 } else { 1.0 };
        Polyline {
            points: (0..n)
                .map(|k| {
                    let a = s * TAU * k as f64 / n as f64 + 0.3;
                    [c[0] + r * a.cos(), c[1] + r * a.sin()]
                })
                .collect(),
            closed: true,
        }
    }

    fn seg_dist(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
        let d = [b[0] - a[0], b[1] - a[1]];
        let l2 = d[0] * d[0] + d[1] * d[1];
        let t = if l2 == 0.0 {
            0.0
        } else {
            (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0)
        };
        (p[0] - a[0] - t * d[0]).hypot(p[1] - a[1] - t * d[1])
    }

    /// The laser-on path of a program as dense points, read independently of the writer: G1
    /// vertices, G2/G3 arcs as GRBL draws them (centre from I J, radius from the start) every
    /// 0.002 mm; and each arc's (start, end, I, J).
    fn cut_path(text: &str) -> (Vec<Vec<[f64; 2]>>, Vec<[f64; 6]>) {
        let (mut pos, mut runs, mut arcs) = ([0.0f64; 2], Vec::<Vec<[f64; 2]>>::new(), vec![]);
        let mut on = false;
        for l in text.lines().filter(|l| !l.starts_with(';')) {
            let w = |c: char| {
                l.split(' ')
                    .find(|t| t.starts_with(c))
                    .map(|t| t[1..].parse::<f64>().unwrap())
            };
            let g = l.split(' ').next().unwrap();
            if !matches!(g, "G0" | "G1" | "G2" | "G3") {
                continue;
            }
            let to = [w('X').unwrap_or(pos[0]), w('Y').unwrap_or(pos[1])];
            if g == "G0" {
                on = false;
                pos = to;
                continue;
            }
            if !on {
                runs.push(vec![pos]);
                on = true;
            }
            let run = runs.last_mut().unwrap();
            if g == "G1" {
                run.push(to);
            } else {
                let (i, j) = (w('I').unwrap(), w('J').unwrap());
                arcs.push([pos[0], pos[1], to[0], to[1], i, j]);
                let c = [pos[0] + i, pos[1] + j];
                let r = i.hypot(j);
                let a0 = (-j).atan2(-i);
                let mut sweep = (to[1] - c[1]).atan2(to[0] - c[0]) - a0;
                if g == "G3" {
                    while sweep <= 0.0 {
                        sweep += TAU;
                    }
                } else {
                    while sweep >= 0.0 {
                        sweep -= TAU;
                    }
                }
                let n = ((r * sweep.abs() / 0.002).ceil() as usize).max(1);
                for k in 1..n {
                    let a = a0 + sweep * k as f64 / n as f64;
                    run.push([c[0] + r * a.cos(), c[1] + r * a.sin()]);
                }
                run.push(to);
            }
            pos = to;
        }
        (runs, arcs)
    }

    /// Largest distance (mm) from a point of `pts` to the polylines `runs`.
    fn farthest(pts: &[[f64; 2]], runs: &[Vec<[f64; 2]>]) -> f64 {
        pts.iter()
            .map(|&p| {
                runs.iter()
                    .flat_map(|r| r.windows(2))
                    .map(|s| seg_dist(p, s[0], s[1]))
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max)
    }

    /// Machine coordinates of a closed `ring` as a polyline (its sheet offset is 0 here).
    fn closed_run(p: &Polyline) -> Vec<[f64; 2]> {
        let mut v = p.points.clone();
        v.push(p.points[0]);
        v
    }

    #[test]
    fn merging_removes_the_overload_within_half_the_tolerance() {
        // A 1 mm circle of 2000 vertices (0.003 mm moves) at the cut feed overloads the wire.
        let dense = ring([50.0, 50.0], 1.0, 2000, false);
        let off = GcodeOptions {
            keep_budget: false,
            ..Default::default()
        };
        let before = write(vec![dense.clone()], vec![], &off);
        assert!(
            before.overloaded_windows > 1000,
            "{}",
            before.overloaded_windows
        );
        let after = write(vec![dense.clone()], vec![], &GcodeOptions::default());
        assert_eq!(
            after.overloaded_windows, 0,
            "worst {}",
            after.worst_window_ratio
        );
        assert!(after.text.contains("; overloaded windows 0 of "));
        assert!(after.text.lines().count() * 2 < before.text.lines().count());
        let (runs, arcs) = cut_path(&after.text);
        assert!(arcs.is_empty());
        assert!(farthest(&dense.points, &runs) <= 0.005);
        assert!(farthest(&runs.concat(), &[closed_run(&dense)]) <= 0.005);
        // Three passes round the circle: merging drops the grid's jitter, not the shape.
        let circle = 3.0 * TAU;
        assert!((after.laser_length_mm - circle).abs() < 0.01 * circle);
        assert!(before.laser_length_mm > after.laser_length_mm);
        // The writer's count agrees with the check on the text.
        let lines: Vec<&str> = after.text.lines().collect();
        let m = machine();
        let r = crate::machine::budget::overloaded_windows(&lines, m.baud, m.travel_feed_mm_min);
        assert_eq!(r.overloaded, 0);
    }

    #[test]
    fn what_cannot_be_merged_is_counted_and_stated() {
        // A zig-zag of 0.02 mm teeth 0.01 mm apart: every vertex is needed.
        let zig = Polyline {
            points: (0..400)
                .map(|k| [20.0 + k as f64 * 0.01, 20.0 + 0.02 * (k % 2) as f64])
                .collect(),
            closed: false,
        };
        let g = write(vec![], vec![zig.clone()], &GcodeOptions::default());
        assert!(g.overloaded_windows > 0);
        assert!(g.text.contains(&format!(
            "; overloaded windows {} of ",
            g.overloaded_windows
        )));
        let (runs, _) = cut_path(&g.text);
        assert!(farthest(&zig.points, &runs) <= 0.005);
        // `send` counts the same windows in the same file: the lines as they go on the wire.
        let program = crate::machine::stream::Program::parse(&g.text);
        let lines: Vec<&str> = program.lines.iter().map(|l| l.text.as_str()).collect();
        let m = machine();
        let sent = crate::machine::budget::overloaded_windows(&lines, m.baud, m.travel_feed_mm_min);
        assert_eq!(sent.overloaded, g.overloaded_windows);
    }

    #[test]
    fn no_travel_shorter_than_a_step() {
        let a = Polyline {
            points: vec![[10.0, 10.0], [20.0, 10.0]],
            closed: false,
        };
        let b = Polyline {
            points: vec![[20.0014, 10.0], [30.0, 10.0]],
            closed: false,
        };
        let g = write(vec![], vec![a, b], &GcodeOptions::default());
        let mut pos = [0.0f64; 2];
        for l in g.text.lines().filter(|l| l.starts_with('G')) {
            let w = |c: char| {
                l.split(' ')
                    .find(|t| t.starts_with(c))
                    .and_then(|t| t[1..].parse::<f64>().ok())
            };
            if let (Some(x), Some(y)) = (w('X'), w('Y')) {
                let d = dist(pos, [x, y]);
                assert!(
                    !l.starts_with("G0") || d >= MIN_TRAVEL_MM || [x, y] == [0.0, 0.0],
                    "a {d} mm travel: {l}"
                );
                pos = [x, y];
            }
        }
    }

    #[test]
    fn no_zero_length_move_after_rounding() {
        // Vertices closer than the grid and a dense ring: every printed move has a length.
        let mut near = ring([80.0, 40.0], 0.5, 3000, true);
        near.points.insert(5, near.points[5]);
        let dup = Polyline {
            points: vec![
                [10.0, 10.0],
                [10.0002, 10.0001],
                [12.0, 10.0],
                [12.0003, 10.0],
            ],
            closed: false,
        };
        for arcs in [false, true] {
            let opts = GcodeOptions {
                arcs,
                ..Default::default()
            };
            let g = write(vec![near.clone()], vec![dup.clone()], &opts);
            let mut pos = [0.0; 2];
            for l in g.text.lines().filter(|l| l.starts_with('G')) {
                let w = |c: char| {
                    l.split(' ')
                        .find(|t| t.starts_with(c))
                        .map(|t| t[1..].to_string())
                };
                if let (Some(x), Some(y)) = (w('X'), w('Y')) {
                    let to = [x.parse::<f64>().unwrap(), y.parse::<f64>().unwrap()];
                    assert!(to != pos || l.starts_with("G0 X0 Y0"), "zero-length: {l}");
                    pos = to;
                }
            }
        }
    }

    #[test]
    fn a_64_gon_becomes_a_few_arcs_within_half_the_tolerance() {
        for cw in [false, true] {
            let gon = ring([60.0, 70.0], 2.5, 64, cw);
            let opts = GcodeOptions {
                arcs: true,
                ..Default::default()
            };
            let g = write(vec![gon.clone()], vec![], &opts);
            let (runs, arcs) = cut_path(&g.text);
            let cut: Vec<&str> = g.text.lines().filter(|l| l.starts_with("G1")).collect();
            // Three passes of the same few arcs.
            assert!(arcs.len() % 3 == 0, "{}", g.text);
            assert!((1..=4).contains(&(arcs.len() / 3)), "{}", g.text);
            assert!(cut.len() <= 3 * 3, "{cut:?}");
            assert_eq!(g.arc_count, arcs.len());
            let word = if cw { "G2 " } else { "G3 " };
            let other = if cw { "G3 " } else { "G2 " };
            assert!(
                g.text.contains(word) && !g.text.contains(other),
                "{}",
                g.text
            );
            assert!(farthest(&gon.points, &runs) <= 0.005);
            assert!(farthest(&runs.concat(), &[closed_run(&gon)]) <= 0.005);
            // Laser length is the arcs' length: between the polygon's and the circle's.
            let poly = 3.0 * 64.0 * 2.0 * 2.5 * (TAU / 128.0).sin();
            let circle = 3.0 * TAU * 2.5;
            assert!(g.laser_length_mm >= poly - 0.01 && g.laser_length_mm <= circle + 0.01);
        }
    }

    #[test]
    fn near_straight_runs_stay_g1() {
        let opts = GcodeOptions {
            arcs: true,
            ..Default::default()
        };
        // Within tolerance of straight, and bowed on a 5 m radius: neither is an arc.
        let flat = Polyline {
            points: (0..=10)
                .map(|k| [10.0 + 5.0 * k as f64, 10.0 + 0.002 * (k % 2) as f64])
                .collect(),
            closed: false,
        };
        let bow = Polyline {
            points: (0..=10)
                .map(|k| {
                    let x = 5.0 * k as f64 - 25.0;
                    [40.0 + x, 50.0 + (5000.0f64.powi(2) - x * x).sqrt() - 5000.0]
                })
                .collect(),
            closed: false,
        };
        let g = write(vec![], vec![flat, bow], &opts);
        assert_eq!(g.arc_count, 0, "{}", g.text);
    }

    #[test]
    fn arc_centres_pass_grbls_radius_check() {
        // Rings at off-grid centres and many radii: I J from the rounded start, the rounded end
        // within GRBL's 0.005 mm (or 0.1 %) of the same radius.
        let opts = GcodeOptions {
            arcs: true,
            ..Default::default()
        };
        let rings: Vec<Polyline> = (0..12)
            .map(|k| {
                let r = 0.2 * 1.9f64.powi(k);
                let r = r.min(90.0);
                // Chords with a 0.002 mm sagitta.
                let n = ((TAU / (0.016 / r).sqrt()).ceil() as usize).max(12);
                ring(
                    [150.0 + 0.37 * k as f64, 100.0 + 0.123_4 * k as f64],
                    r,
                    n,
                    k % 2 == 0,
                )
            })
            .collect();
        let g = write(rings, vec![], &opts);
        let (_, arcs) = cut_path(&g.text);
        assert!(arcs.len() >= 12, "{}", arcs.len());
        for a in arcs {
            let r = a[4].hypot(a[5]);
            let target = (a[2] - a[0] - a[4]).hypot(a[3] - a[1] - a[5]);
            let delta = (target - r).abs();
            assert!(delta <= 0.005 || delta <= 0.001 * r, "{a:?}: {delta}");
            assert!((0.05..=1000.0).contains(&r));
        }
        assert!(g.text.lines().all(|l| l.len() <= 80));
    }
}
