//! `buoyant send`, `gcode`, `frame`, `machines` and `ports`, run as the real binary against the
//! simulated GRBL (`--port sim`, sped up with the hidden `--sim speedup=F`).

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use common::{err, out, run, write_file};

fn send(dir: &Path, gcode: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["send", gcode, "--port", "sim"];
    args.extend_from_slice(extra);
    run(dir, &args)
}

/// A folder holding `job.json` (a grid of `n` squares) and its `job.gcode` for
/// generic-grbl-diode, and the output of the `gcode` run that wrote it.
fn grid_gcode(n: usize) -> (tempfile::TempDir, std::process::Output) {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(
        d.path().join("job.json"),
        serde_json::to_string(&common::grid_job(n)).unwrap(),
    )
    .unwrap();
    let o = run(
        d.path(),
        &[
            "gcode",
            "job.json",
            "--machine",
            "generic-grbl-diode",
            "--out",
            "job.gcode",
        ],
    );
    assert!(o.status.success(), "{}", err(&o));
    (d, o)
}

/// The simulator's closing account printed by `--port sim`.
fn assert_laser_off(stderr: &str) {
    assert!(
        stderr.contains("sim: laser off"),
        "laser not off at the end:\n{stderr}"
    );
}

#[test]
fn full_job_streams_clean_through_the_binary() {
    let (d, o) = grid_gcode(24);
    assert!(out(&o).contains("estimated time"), "{}", out(&o));
    let o = send(d.path(), "job.gcode", &["--sim", "speedup=200"]);
    let e = err(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("rx overflows 0") && e.contains("errors 0"),
        "{e}"
    );
    assert_laser_off(&e);
    assert!(out(&o).contains("done:"), "{}", out(&o));
}

#[test]
fn every_fault_ends_with_laser_off_message_and_failure() {
    let d = tempfile::tempdir().unwrap();
    let g = write_file(d.path(), "short.gcode", common::short_lines(600));
    let cases: &[(&[&str], &str)] = &[
        (&["--sim", "drop-after=3000"], "lost the serial link"),
        (
            &["--sim", "lose-ok=100", "--ack-timeout-s", "0.5"],
            "never answered",
        ),
        (
            &["--sim", "delay-ok=100:300", "--ack-timeout-s", "0.5"],
            "never answered",
        ),
        (
            &["--sim", "stall=100", "--ack-timeout-s", "0.5"],
            "never answered",
        ),
        (&["--sim", "garble=100"], "unreadable reply"),
        (&["--sim", "error=100:20"], "unsupported or invalid g-code"),
        (&["--sim", "alarm=100:1"], "ALARM:1"),
    ];
    for (args, want) in cases {
        let mut a = vec!["--sim", "speedup=50"];
        a.extend_from_slice(args);
        let o = send(d.path(), &g, &a);
        let e = err(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert!(e.contains(want), "{args:?}: want '{want}' in\n{e}");
        assert!(
            e.contains("last acknowledged line") && e.contains("--from-line"),
            "{args:?}: {e}"
        );
        assert_laser_off(&e);
        if !args[1].starts_with("drop") {
            assert!(e.contains("reset: the laser is off"), "{args:?}: {e}");
        }
    }
}

#[test]
fn error_names_line_text_and_meaning() {
    let d = tempfile::tempdir().unwrap();
    let mut text = common::short_lines(200);
    text = text.replacen(
        "G1 X10.300 Y10.000\n",
        "G1 X10.300 Y10.000\nG1 X10 Y10 S-4\n",
        1,
    );
    let g = write_file(d.path(), "bad.gcode", &text);
    let bad_line = text.lines().position(|l| l.contains("S-4")).unwrap() + 1;
    let o = send(d.path(), &g, &["--sim", "speedup=50"]);
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains(&format!("line {bad_line}: G1X10Y10S-4: error:4")),
        "{e}"
    );
    assert!(e.contains("negative value"), "{e}");
    assert_laser_off(&e);
    // With --on-error continue the job runs to the end but still fails.
    let o = send(
        d.path(),
        &g,
        &["--sim", "speedup=50", "--on-error", "continue"],
    );
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("ran to the end with 1 GRBL error"), "{e}");
    assert!(
        e.contains(&format!(
            "program lines {}",
            text.lines().filter(|l| !l.starts_with(';')).count()
        )),
        "{e}"
    );
    assert_laser_off(&e);
}

#[test]
fn check_mode_reports_planted_error_with_its_line() {
    let d = tempfile::tempdir().unwrap();
    let mut lines: Vec<String> = common::short_lines(300).lines().map(String::from).collect();
    lines.insert(120, "G7 X1".into());
    lines.insert(200, "M62".into());
    let g = write_file(d.path(), "planted.gcode", &(lines.join("\n") + "\n"));
    let o = send(d.path(), &g, &["--check", "--sim", "speedup=50"]);
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("check mode found 2 error(s); nothing was cut"),
        "{e}"
    );
    assert!(e.contains("line 121: G7X1: error:20"), "{e}");
    assert!(e.contains("line 201: M62: error:20"), "{e}");
    // Nothing moved: check mode lines are not motion.
    assert_laser_off(&e);
    // A clean file passes check mode and is then cut.
    let g = write_file(d.path(), "clean.gcode", common::short_lines(300));
    let o = send(d.path(), &g, &["--check", "--sim", "speedup=50"]);
    assert!(o.status.success(), "{}", err(&o));
    let code_lines = common::short_lines(300)
        .lines()
        .filter(|l| !l.starts_with(';'))
        .count();
    // Every line checked, then every line cut.
    assert!(
        err(&o).contains(&format!("program lines {}", 2 * code_lines)),
        "{}",
        err(&o)
    );
}

#[test]
fn refuses_wrong_laser_settings_unless_forced() {
    let d = tempfile::tempdir().unwrap();
    let g = write_file(d.path(), "s.gcode", common::short_lines(50));
    let o = send(d.path(), &g, &["--sim", "speedup=50", "--sim", "set=32:0"]);
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        e.contains("refusing to cut") && e.contains("$32=0") && e.contains("--force"),
        "{e}"
    );
    assert!(e.contains("program lines 0"), "nothing sent: {e}");
    let o = send(
        d.path(),
        &g,
        &["--sim", "speedup=50", "--sim", "set=30:255"],
    );
    assert!(
        err(&o).contains("$30=255") && err(&o).contains("expects $30=1000"),
        "{}",
        err(&o)
    );
    let o = send(
        d.path(),
        &g,
        &["--sim", "speedup=50", "--sim", "set=30:255", "--force"],
    );
    assert!(o.status.success(), "{}", err(&o));
    assert!(
        err(&o).contains("warning: ignored with --force: GRBL has $30=255"),
        "{}",
        err(&o)
    );
}

#[test]
fn lines_that_legitimately_wait_do_not_time_out() {
    let d = tempfile::tempdir().unwrap();
    // A 30 s move (3 s wall at speedup 10) then M5, which GRBL answers only when the move is done,
    // and a 2 s dwell: both wait far longer than the 0.5 s answer timeout.
    let text = "G21 G90\nM4 S500\nG1 X300 Y0 F600\nM5 S0\nG4 P2\nG0 X0 Y0\nM2\n";
    let g = write_file(d.path(), "wait.gcode", text);
    let t = Instant::now();
    let o = send(
        d.path(),
        &g,
        &["--sim", "speedup=10", "--ack-timeout-s", "0.5"],
    );
    assert!(o.status.success(), "{}", err(&o));
    assert!(t.elapsed() > Duration::from_secs(3), "the move really ran");
    assert_laser_off(&err(&o));
}

#[test]
fn a_short_stall_is_waited_out() {
    let d = tempfile::tempdir().unwrap();
    let g = write_file(d.path(), "s.gcode", common::short_lines(300));
    // A 2 s (simulated) stall at speedup 10 is 0.2 s: shorter than the 1 s answer timeout.
    let o = send(
        d.path(),
        &g,
        &[
            "--sim",
            "speedup=10",
            "--sim",
            "delay-ok=50:2",
            "--ack-timeout-s",
            "1",
        ],
    );
    assert!(o.status.success(), "{}", err(&o));
    assert_laser_off(&err(&o));
}

#[test]
fn a_file_that_leaves_m3_on_is_turned_off() {
    let d = tempfile::tempdir().unwrap();
    let g = write_file(d.path(), "m3.gcode", "G21 G90\nM3 S500\nG1 X10 Y0 F600\n");
    let o = send(d.path(), &g, &["--sim", "speedup=10"]);
    let e = err(&o);
    assert!(o.status.success(), "{e}");
    assert!(e.contains("ends with M3 still on"), "{e}");
    assert_laser_off(&e);
}

#[test]
fn resume_from_line_restores_state_first() {
    let d = tempfile::tempdir().unwrap();
    let text = common::short_lines(400);
    let g = write_file(d.path(), "r.gcode", &text);
    let total = text.lines().filter(|l| !l.starts_with(';')).count();
    let o = send(d.path(), &g, &["--sim", "speedup=50", "--from-line", "200"]);
    let e = err(&o);
    assert!(o.status.success(), "{e}");
    // Five restore lines (units, laser off, travel, M4 S600, G1 F3000), then file lines 200...
    let sent = text.lines().skip(199).count() + 5;
    assert!(
        e.contains(&format!("program lines {sent}")),
        "{e} (file has {total} code lines)"
    );
    let o = send(
        d.path(),
        &g,
        &["--sim", "speedup=50", "--from-line", "9999"],
    );
    assert!(err(&o).contains("past the last"), "{}", err(&o));
}

#[test]
fn ctrl_c_stops_safely() {
    let d = tempfile::tempdir().unwrap();
    let g = write_file(d.path(), "long.gcode", common::short_lines(20_000));
    let child = common::bin()
        .current_dir(d.path())
        .args(["send", &g, "--port", "sim", "--sim", "speedup=1"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let k = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(k.success());
    let o = child.wait_with_output().unwrap();
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("interrupted (Ctrl-C)") && e.contains("the laser is off"),
        "{e}"
    );
    assert!(
        e.contains("last acknowledged line") && e.contains("--from-line"),
        "{e}"
    );
    assert!(e.contains("resets 1"), "one soft reset: {e}");
    assert_laser_off(&e);
}

#[test]
fn frame_traces_bbox_with_laser_off() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(
        d.path().join("job.json"),
        serde_json::to_string(&common::grid_job(4)).unwrap(),
    )
    .unwrap();
    let o = run(
        d.path(),
        &["frame", "job.json", "--port", "sim", "--sim", "speedup=50"],
    );
    assert!(o.status.success(), "{}", err(&o));
    assert!(
        out(&o).contains("framing X 5.500..96.500 Y 5.500..24.500"),
        "{}",
        out(&o)
    );
    assert!(err(&o).contains("program lines 8"), "{}", err(&o));
    let g = write_file(d.path(), "f.gcode", common::short_lines(50));
    let o = run(
        d.path(),
        &[
            "frame",
            &g,
            "--port",
            "sim",
            "--power",
            "1",
            "--sim",
            "speedup=50",
        ],
    );
    assert!(o.status.success(), "{}", err(&o));
    let o = run(d.path(), &["frame", &g, "--port", "sim", "--power", "40"]);
    assert!(err(&o).contains("framing power"), "{}", err(&o));
}

#[test]
fn machines_ports_and_bad_inputs() {
    let d = tempfile::tempdir().unwrap();
    let o = run(d.path(), &["machines"]);
    let s = out(&o);
    assert!(
        s.contains("generic-grbl-diode") && s.contains("k40-grbl") && s.contains("ortur-lm2"),
        "{s}"
    );
    let o = run(d.path(), &["ports"]);
    assert!(o.status.success());
    let o = run(d.path(), &["send", "missing.gcode", "--port", "sim"]);
    assert!(err(&o).contains("missing.gcode"), "{}", err(&o));
    let o = run(
        d.path(),
        &["send", "x.gcode", "--port", "/dev/nonexistent-buoyant-port"],
    );
    assert_eq!(o.status.code(), Some(1));
    std::fs::write(d.path().join("bad.json"), "{\"name\": 3}").unwrap();
    let o = run(
        d.path(),
        &[
            "gcode",
            "bad.json",
            "--machine",
            "k40-grbl",
            "--out",
            "x.gcode",
        ],
    );
    assert!(
        err(&o).contains("bad.json") && err(&o).contains("line 1"),
        "{}",
        err(&o)
    );
    let o = run(
        d.path(),
        &["gcode", "bad.json", "--machine", "nope", "--out", "x.gcode"],
    );
    assert!(err(&o).contains("known: generic-grbl-diode"), "{}", err(&o));
    // A user machine folder with a broken profile names the file and key.
    std::fs::create_dir(d.path().join("m")).unwrap();
    std::fs::write(d.path().join("m/x.yaml"), "name: x\nlasers: 2\n").unwrap();
    let o = run(d.path(), &["machines", "--machines", "m"]);
    assert!(
        err(&o).contains("x.yaml") && err(&o).contains("lasers"),
        "{}",
        err(&o)
    );
}

#[test]
fn gcode_for_another_machine_is_refused_before_streaming() {
    let (d, _) = grid_gcode(6);
    let o = send(
        d.path(),
        "job.gcode",
        &["--machine", "k40-grbl", "--sim", "speedup=200"],
    );
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("written for machine generic-grbl-diode") && e.contains("--force"),
        "{e}"
    );
    // Nothing reached the board.
    assert!(e.contains("program lines 0"), "{e}");
    assert_laser_off(&e);
    // --force sends it, with a warning; the file's own machine sends it cleanly.
    let o = send(
        d.path(),
        "job.gcode",
        &["--machine", "k40-grbl", "--force", "--sim", "speedup=200"],
    );
    let e = err(&o);
    assert!(!e.contains("program lines 0"), "{e}");
    assert_laser_off(&e);
    let o = send(d.path(), "job.gcode", &["--sim", "speedup=200"]);
    assert!(o.status.success(), "{}", err(&o));
}
