//! The simulated GRBL as a model of the machine: its laser log through `--sim laser-log=PATH`, and
//! a stop followed by a resume at the line where motion really stopped cutting every segment.

mod common;

use buoyant::machine::MachineCatalog;
use buoyant::machine::grbl_sim::{LaserCut, SimConfig, SimPort, parse_laser_log};
use buoyant::machine::stream::{Program, SendOptions, send};

use common::{err, run, seg_dist, write_file};

/// The cut segments of a program as the file states them (laser on, G1 with S>0), mm.
fn file_cuts(program: &Program) -> Vec<([f64; 2], [f64; 2])> {
    let (mut pos, mut on, mut rapid, mut s) = ([0.0, 0.0], false, true, 0.0);
    let mut out = Vec::new();
    for l in &program.lines {
        let t = l.text.to_ascii_uppercase();
        let word = |c: char| -> Option<f64> {
            let i = t.find(c)?;
            let rest = &t[i + 1..];
            let end = rest
                .find(|ch: char| !(ch.is_ascii_digit() || ch == '.' || ch == '-'))
                .unwrap_or(rest.len());
            rest[..end].parse().ok()
        };
        if let Some(m) = word('M') {
            on = m == 3.0 || m == 4.0 || (on && m != 5.0 && m != 2.0);
        }
        if let Some(v) = word('S') {
            s = v;
        }
        if let Some(g) = word('G') {
            rapid = g == 0.0 || (rapid && g != 1.0);
        }
        let mut to = pos;
        if let Some(x) = word('X') {
            to[0] = x;
        }
        if let Some(y) = word('Y') {
            to[1] = y;
        }
        if to != pos && on && !rapid && s > 0.0 {
            out.push((pos, to));
        }
        pos = to;
    }
    out
}

/// Distance from `p` to the nearest laser cut (mm).
fn distance_to_log(p: [f64; 2], log: &[LaserCut]) -> f64 {
    log.iter()
        .map(|c| seg_dist(p, c.from_mm, c.to_mm))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn laser_log_option_writes_a_square_through_the_binary() {
    let d = tempfile::tempdir().unwrap();
    let g = write_file(
        d.path(),
        "square.gcode",
        "G21G90\nG0X10Y10\nM4S300\nG1X30F3000\nY30\nX10\nY10\nM5S0\nG0X0Y0\n",
    );
    let o = run(
        d.path(),
        &[
            "send",
            &g,
            "--port",
            "sim",
            "--sim",
            "speedup=50",
            "--sim",
            "laser-log=out/cuts.txt",
        ],
    );
    let e = err(&o);
    assert!(o.status.success(), "{e}");
    assert!(e.contains("starved") && e.contains("motion"), "{e}");
    let log =
        parse_laser_log(&std::fs::read_to_string(d.path().join("out/cuts.txt")).unwrap()).unwrap();
    let ends: Vec<_> = log
        .iter()
        .map(|c| (c.line, c.from_mm, c.to_mm, c.s))
        .collect();
    assert_eq!(
        ends,
        [
            (4, [10.0, 10.0], [30.0, 10.0], 300.0),
            (5, [30.0, 10.0], [30.0, 30.0], 300.0),
            (6, [30.0, 30.0], [10.0, 30.0], 300.0),
            (7, [10.0, 30.0], [10.0, 10.0], 300.0),
        ]
    );
}

#[test]
fn resume_at_the_stopped_line_cuts_every_segment() {
    let m = MachineCatalog::new(None).get("generic-grbl-diode").unwrap();
    let program = Program::parse(&common::short_lines(800));
    let mut cfg = SimConfig::for_machine(&m);
    cfg.speedup = 20.0;
    cfg.faults.error_at_line = Some((500, 20));
    let mut port = SimPort::new(cfg.clone());
    assert!(send(&mut port, &program, &m, &SendOptions::default()).is_err());
    let first = port.finish(60.0);
    let stopped = first.stopped_at_line.expect("a stop mid-job");
    assert!(stopped > 100, "{stopped}");
    let mut log = port.laser_log();
    assert_eq!(
        log.last().unwrap().line,
        stopped,
        "log ends in the stopped line"
    );
    // Every program line is a G-code line, so the simulator's line k is the file's k-th line.
    let file_line = program.lines[stopped as usize - 1].number;
    let resumed = program.resume_from(file_line).unwrap();
    cfg.faults.error_at_line = None;
    let mut port = SimPort::new(cfg);
    send(&mut port, &resumed, &m, &SendOptions::default()).unwrap();
    port.finish(60.0);
    log.extend(port.laser_log());
    // Step rounding (80 steps/mm) moves points by at most half a step diagonal.
    let cuts = file_cuts(&program);
    assert!(cuts.len() > 700);
    for (a, b) in cuts {
        for f in [0.05, 0.5, 0.95] {
            let p = [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])];
            let dist = distance_to_log(p, &log);
            assert!(dist < 0.01, "{p:?} of {a:?}-{b:?} uncut ({dist} mm)");
        }
    }
}
