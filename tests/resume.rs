//! Stopping and resuming a job on the simulated GRBL: the status mask `send` needs, and the
//! printed `--from-line` never skipping a cut.

mod common;

use std::time::{Duration, Instant};

use buoyant::machine::MachineCatalog;
use buoyant::machine::grbl_sim::{SimConfig, SimPort, parse_laser_log};
use buoyant::machine::port::Port;
use buoyant::machine::stream::{OnError, Program, SendOptions, send};
use common::seg_dist;

fn machine() -> buoyant::machine::Machine {
    MachineCatalog::new(None).get("generic-grbl-diode").unwrap()
}

/// Everything the simulator sends back within `wait` after `line`.
fn ask(port: &mut SimPort, line: &str, wait: Duration) -> String {
    port.write_all(line.as_bytes()).unwrap();
    let mut buf = Vec::new();
    let end = Instant::now() + wait;
    while Instant::now() < end {
        port.read(&mut buf, Duration::from_millis(20)).unwrap();
    }
    String::from_utf8_lossy(&buf).into_owned()
}

#[test]
fn a_status_mask_without_planner_counts_is_set_for_the_run_and_put_back() {
    let m = machine();
    let mut cfg = SimConfig::for_machine(&m);
    cfg.speedup = 100.0;
    cfg.settings.insert(10, 1.0);
    let mut port = SimPort::new(cfg);
    let program = Program::parse("G21G90\nM4S0\nG1X10Y10F3000S500\nG1X20Y10\nM5S0\n");
    let r = send(&mut port, &program, &m, &SendOptions::default()).unwrap();
    assert!(
        r.warnings
            .iter()
            .any(|w| w.contains("$10=1") && w.contains("$10=3")),
        "{:?}",
        r.warnings
    );
    let settings = ask(&mut port, "$$\n", Duration::from_millis(300));
    assert!(settings.contains("$10=1\r\n"), "{settings}");

    // Also when GRBL stops the run: the reset comes first, then the mask goes back.
    let mut cfg = SimConfig::for_machine(&m);
    cfg.speedup = 100.0;
    cfg.settings.insert(10, 1.0);
    cfg.faults.error_at_line = Some((4, 20));
    let mut port = SimPort::new(cfg);
    let e = send(&mut port, &program, &m, &SendOptions::default())
        .unwrap_err()
        .to_string();
    assert!(from_line(&e) <= 4, "{e}");
    let settings = ask(&mut port, "$$\n", Duration::from_millis(300));
    assert!(settings.contains("$10=1\r\n"), "{settings}");

    // A mask that already reports the buffers is left alone.
    let mut cfg = SimConfig::for_machine(&m);
    cfg.speedup = 100.0;
    let mut port = SimPort::new(cfg);
    let r = send(&mut port, &program, &m, &SendOptions::default()).unwrap();
    assert!(
        r.warnings.iter().all(|w| !w.contains("$10")),
        "{:?}",
        r.warnings
    );
}

/// A program like the old writer's output: squares whose corners are kerf-sized arcs of 0.003 mm
/// chords with zero-length repeats (moves GRBL drops: they take no planner block), joined by
/// long sides.
fn micro_segment_program(squares: usize) -> String {
    let mut t = String::from("G21 G90 G17 G94\nM5 S0\nM4 S0\n");
    let r = 0.075;
    for k in 0..squares {
        let (x0, y0) = (10.0 + 12.0 * k as f64, 10.0);
        let corners = [
            [x0 + 8.0, y0],
            [x0 + 8.0, y0 + 8.0],
            [x0, y0 + 8.0],
            [x0, y0],
        ];
        let start = [x0 - r, y0];
        t += &format!("G0 X{:.3} Y{:.3}\n", start[0], start[1]);
        let mut first = true;
        for (c, corner) in corners.iter().enumerate() {
            // Quarter arc around each corner, starting a quarter turn after the previous side.
            let a0 = std::f64::consts::FRAC_PI_2 * (c as f64 + 2.0);
            for i in 0..=40 {
                let a = a0 + std::f64::consts::FRAC_PI_2 * i as f64 / 40.0;
                let (x, y) = (corner[0] + r * a.cos(), corner[1] + r * a.sin());
                let feed = if first { " F1200 S800" } else { "" };
                first = false;
                t += &format!("G1 X{x:.3} Y{y:.3}{feed}\n");
                if i % 13 == 0 {
                    t += &format!("G1 X{x:.3} Y{y:.3}\n");
                }
            }
        }
        t += &format!("G1 X{:.3} Y{:.3}\n", start[0], start[1]);
    }
    t + "M5 S0\nG0 X0 Y0\nM2\n"
}

/// The laser-on segments of a G-code text, from its own words (an independent reading).
fn cut_segments(text: &str) -> Vec<([f64; 2], [f64; 2])> {
    let (mut pos, mut on, mut s, mut g1) = ([0.0, 0.0], false, 0.0, false);
    let mut out = Vec::new();
    for line in text.lines() {
        let words: Vec<(char, f64)> = line
            .split_whitespace()
            .filter_map(|w| Some((w.chars().next()?, w[1..].parse().ok()?)))
            .collect();
        let mut to = pos;
        for &(c, v) in &words {
            match c {
                'G' if v == 0.0 => g1 = false,
                'G' if v == 1.0 => g1 = true,
                'M' if v == 3.0 || v == 4.0 => on = true,
                'M' if v == 5.0 || v == 2.0 => on = false,
                'S' => s = v,
                'X' => to[0] = v,
                'Y' => to[1] = v,
                _ => {}
            }
        }
        if g1 && on && s > 0.0 && to != pos {
            out.push((pos, to));
        }
        pos = to;
    }
    out
}

/// Points of `segments` (every 0.05 mm and the ends) farther than `eps` mm from every cut of `log`.
fn uncovered(
    segments: &[([f64; 2], [f64; 2])],
    log: &[buoyant::machine::grbl_sim::LaserCut],
    eps: f64,
) -> Vec<[f64; 2]> {
    let mut missing = Vec::new();
    for &(a, b) in segments {
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let n = (len / 0.05).ceil().max(1.0) as usize;
        for i in 0..=n {
            let f = i as f64 / n as f64;
            let p = [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])];
            if !log.iter().any(|c| seg_dist(p, c.from_mm, c.to_mm) <= eps) {
                missing.push(p);
            }
        }
    }
    missing
}

/// The `--from-line N` of a stop message.
fn from_line(msg: &str) -> usize {
    let i = msg.rfind("--from-line ").unwrap_or_else(|| panic!("{msg}")) + 12;
    msg[i..]
        .split(|c: char| !c.is_ascii_digit())
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

/// Stop the job with `stop` applied to the simulator (and `interrupt_after` wall seconds, if
/// any), resume from the printed line on a fresh simulator, and check that the two laser logs
/// together cut every segment of the file.
fn stop_and_resume(stop: impl Fn(&mut SimConfig), interrupt_after: Option<f64>, what: &str) {
    stop_and_resume_text(
        &micro_segment_program(6),
        stop,
        interrupt_after,
        OnError::Stop,
        what,
    );
}

/// [`stop_and_resume`] on the G-code `text`, with `on_error` for the first run.
fn stop_and_resume_text(
    text: &str,
    stop: impl Fn(&mut SimConfig),
    interrupt_after: Option<f64>,
    on_error: OnError,
    what: &str,
) {
    let m = machine();
    let text = text.to_string();
    let mut probe = SimConfig::default();
    stop(&mut probe);
    let rejected = probe.faults.error_at_line.map(|(l, _)| l);
    let program = Program::parse(&text);
    let mut cfg = SimConfig::for_machine(&m);
    cfg.speedup = 10.0;
    stop(&mut cfg);
    let mut port = SimPort::new(cfg);
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    if let Some(s) = interrupt_after {
        let f = flag.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_secs_f64(s));
            f.store(true, std::sync::atomic::Ordering::SeqCst);
        });
    }
    let opts = SendOptions {
        interrupt: Some(flag),
        on_error,
        ..SendOptions::default()
    };
    let e = send(&mut port, &program, &m, &opts)
        .expect_err(what)
        .to_string();
    let stats = port.finish(600.0);
    let first_log = port.sim().lock().unwrap().laser_log().to_vec();

    let resume = from_line(&e);
    // The resume line is no later than the line GRBL was running when it stopped.
    if let Some(k) = stats.stopped_at_line {
        let running = program.lines[k as usize - 1].number;
        assert!(
            resume <= running,
            "{what}: resume {resume} after the running line {running}\n{e}"
        );
    }

    let mut cfg = SimConfig::for_machine(&m);
    cfg.speedup = 10.0;
    let mut port = SimPort::new(cfg);
    let opts = SendOptions {
        from_line: Some(resume),
        ..SendOptions::default()
    };
    send(&mut port, &program, &m, &opts).unwrap_or_else(|e| panic!("{what}: resume: {e}"));
    port.finish(600.0);
    let mut log = first_log;
    log.extend_from_slice(port.sim().lock().unwrap().laser_log());

    // With --on-error continue a rejected line is reported and never runs: it is not to be cut.
    let skip = match (on_error, rejected) {
        (OnError::Continue, Some(k)) => Some(program.lines[k as usize - 1].number),
        _ => None,
    };
    let ran: String = text
        .lines()
        .enumerate()
        .filter(|(i, _)| skip != Some(i + 1))
        .map(|(_, l)| format!("{l}\n"))
        .collect();
    let segments = cut_segments(&ran);
    // One step at 80 steps/mm: GRBL cuts to the nearest step.
    let missing = uncovered(&segments, &log, 0.0125);
    assert!(
        missing.is_empty(),
        "{what}: resuming at line {resume} left {} point(s) uncut, first {:?}\n{e}",
        missing.len(),
        missing.first()
    );
}

#[test]
fn resuming_after_a_rejected_line_cuts_everything() {
    for line in [150, 420, 777] {
        stop_and_resume(
            |c| c.faults.error_at_line = Some((line, 20)),
            None,
            &format!("error at line {line}"),
        );
    }
}

#[test]
fn resuming_after_ctrl_c_cuts_everything() {
    for (mask, after) in [(3.0, 0.4), (1.0, 0.7), (2.0, 1.0)] {
        stop_and_resume(
            |c| {
                c.settings.insert(10, mask);
            },
            Some(after),
            &format!("Ctrl-C after {after} s with $10={mask}"),
        );
    }
}

#[test]
fn resuming_after_an_alarm_or_a_lost_link_cuts_everything() {
    stop_and_resume(
        |c| c.faults.alarm_at_line = Some((500, 1)),
        None,
        "alarm at line 500",
    );
    stop_and_resume(
        |c| c.faults.drop_link_after_bytes = Some(9000),
        None,
        "link lost after 9000 bytes",
    );
}

/// The wire budget in `send`'s report: how many windows of 15 moves outrun the wire.
fn budget_line(stdout: &str) -> (usize, usize) {
    let l = stdout
        .lines()
        .find(|l| l.starts_with("wire budget: "))
        .unwrap_or_else(|| panic!("no wire budget in:\n{stdout}"));
    let nums: Vec<usize> = l
        .split(|c: char| !c.is_ascii_digit())
        .filter_map(|w| w.parse().ok())
        .collect();
    (nums[0], nums[1])
}

#[test]
fn the_binary_reports_the_wire_budget_and_resumes_from_its_hint() {
    let d = tempfile::tempdir().unwrap();
    let micro = common::write_file(d.path(), "micro.gcode", micro_segment_program(2));
    let long = common::write_file(d.path(), "long.gcode", common::short_lines(200));
    let o = common::run(
        d.path(),
        &["send", &long, "--port", "sim", "--sim", "speedup=1000"],
    );
    assert!(o.status.success(), "{}", common::err(&o));
    let (over, windows) = budget_line(&common::out(&o));
    assert!(
        windows > 150 && over == 0,
        "0.3-0.6 mm moves at 3000 mm/min: {over} of {windows}"
    );

    // Stopped by an error: the hint names a line, and the run from it plus the first run cut it all.
    let log1 = d.path().join("first.log");
    let o = common::run(
        d.path(),
        &[
            "send",
            &micro,
            "--port",
            "sim",
            "--sim",
            "speedup=10",
            "--sim",
            "error=200:20",
            "--sim",
            &format!("laser-log={}", log1.display()),
        ],
    );
    assert!(!o.status.success());
    let e = common::err(&o);
    let resume = from_line(&e).to_string();
    let log2 = d.path().join("second.log");
    let o = common::run(
        d.path(),
        &[
            "send",
            &micro,
            "--port",
            "sim",
            "--sim",
            "speedup=10",
            "--from-line",
            &resume,
            "--sim",
            &format!("laser-log={}", log2.display()),
        ],
    );
    assert!(o.status.success(), "{}", common::err(&o));
    let (over, windows) = budget_line(&common::out(&o));
    assert!(
        over > 0 && over <= windows,
        "0.003 mm arcs outrun the wire: {over} of {windows}"
    );
    let mut log = Vec::new();
    for p in [&log1, &log2] {
        log.extend(parse_laser_log(&std::fs::read_to_string(p).unwrap()).unwrap());
    }
    let text = std::fs::read_to_string(&micro).unwrap();
    let missing = uncovered(&cut_segments(&text), &log, 0.0125);
    assert!(
        missing.is_empty(),
        "resume at {resume}: {} uncut\n{e}",
        missing.len()
    );
}

/// Half-millimetre zig-zag moves at 600 mm/min: every line makes a planner block, so the planner
/// is full when GRBL rejects a line and goes on planning the ones after it.
fn long_move_program(n: usize) -> String {
    let mut t = String::from("G21 G90 G17 G94\nM5 S0\nM4 S0\nG0 X10 Y10\nG1 X10.5 Y10 F600 S800\n");
    for i in 0..n {
        let x = 10.5 + 0.5 * (i + 1) as f64;
        let y = if i % 2 == 0 { 10.2 } else { 10.0 };
        t += &format!("G1 X{x:.3} Y{y:.3}\n");
    }
    t + "M5 S0\nG0 X0 Y0\nM2\n"
}

#[test]
fn a_rejected_line_among_queued_blocks_is_not_counted_as_one() {
    let text = long_move_program(300);
    for line in [100, 180] {
        stop_and_resume_text(
            &text,
            |c| c.faults.error_at_line = Some((line, 20)),
            None,
            OnError::Stop,
            &format!("long moves, error at line {line}"),
        );
    }
    // Errors passed over with --on-error continue, then Ctrl-C: the rejected line is in the walk.
    stop_and_resume_text(
        &text,
        |c| c.faults.error_at_line = Some((60, 20)),
        Some(1.2),
        OnError::Continue,
        "long moves, error at line 60 continued, then Ctrl-C",
    );
}
