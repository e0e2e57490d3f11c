//! Negative, scientific and non-finite numbers on the command line reach buoyant's own checks:
//! the real binary names the flag, the value and what is allowed, and exits 1, where clap used to
//! say "unexpected argument '-1e-3' found" (its negative numbers are `-1` and `-1.5` only).

mod common;

use common::{err, run_here as run, short_lines, write_box, write_file};

/// Runs buoyant with `args`: it must refuse them with exit 1, say every needle, and neither panic
/// nor blame clap's parsing.
fn refused(args: &[&str], needles: &[&str]) {
    let o = run(args);
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "exit code for {args:?}: {e}");
    assert!(!e.contains("unexpected argument"), "{args:?}: {e}");
    assert!(!e.contains("panicked"), "{args:?}: {e}");
    for n in needles {
        assert!(e.contains(n), "stderr of {args:?} lacks {n:?}:\n{e}");
    }
}

/// Runs `cmd` with each "FLAG VALUE" of `cases` added, expecting each refused with its needle.
fn refused_each(cmd: &[&str], cases: &[(&str, &str)]) {
    for (flag_value, needle) in cases {
        let (flag, value) = flag_value.split_once(' ').unwrap();
        let mut args = cmd.to_vec();
        args.extend([flag, value]);
        refused(&args, &[flag, needle]);
    }
}

#[test]
fn analyze_refuses_negative_scientific_values_with_its_own_message() {
    let dir = tempfile::tempdir().unwrap();
    let m = write_box(dir.path(), "box.stl", [60.0, 40.0, 20.0]);
    let cmd = ["analyze", &m, "--waterline", "50%"];
    refused_each(
        &cmd,
        &[
            ("--scale -1e-3", "--scale -0.001 must be a positive number"),
            (
                "--density -1e-3",
                "--density -0.001 must be a positive density",
            ),
            ("--fluid-density -1e-3", "-0.001 must be a positive density"),
            ("--weld-tolerance -1e-6", "-0.000001 must be a fraction"),
            ("--max-file-size -1", "'-1': give a size of at least 1 byte"),
            (
                "--max-file-size -1K",
                "'-1K': give a size of at least 1 byte",
            ),
            (
                "--height -2E+1",
                "--height -20 must be a positive length in mm",
            ),
            // -0 is 0, refused as 0 is.
            ("--scale -0", "--scale 0 must be a positive number"),
            ("--scale inf", "--scale 'inf' must be a finite number"),
            ("--height NaN", "--height 'NaN' must be a finite number"),
            ("--density -inf", "'-inf' must be a finite number"),
            ("--scale abc", "'abc' must be a finite number"),
        ],
    );
    refused_each(
        &["analyze", &m],
        &[
            (
                "--waterline -5%",
                "--waterline '-5%' must be above the lowest point",
            ),
            (
                "--waterline -1e1mm",
                "'-1e1mm' must be above the lowest point",
            ),
        ],
    );
}

#[test]
fn positive_scientific_values_are_still_accepted() {
    let dir = tempfile::tempdir().unwrap();
    let m = write_box(dir.path(), "box.stl", [60.0, 40.0, 20.0]);
    for extra in [
        &["--scale", "1e0"][..],
        &["--scale=1E+0"],
        &["--height", "2E+1"],
        &["--weld-tolerance", "1e-6", "--density", "5e-1"],
        &["--max-file-size", "1e1M"],
    ] {
        let mut args = vec!["analyze", &m, "--waterline", "5e0", "--json"];
        args.extend(extra);
        let v = common::json(&run(&args));
        assert!(
            (v["posed_height_mm"].as_f64().unwrap() - 20.0).abs() < 1e-9,
            "{extra:?}: {v}"
        );
    }
}

#[test]
fn a_flag_missing_its_value_is_not_taken_as_the_value() {
    let dir = tempfile::tempdir().unwrap();
    let m = write_box(dir.path(), "box.stl", [60.0, 40.0, 20.0]);
    for (args, needle) in [
        (
            vec![
                "analyze",
                &m,
                "--waterline",
                "50%",
                "--scale",
                "--height",
                "5",
            ],
            "--scale needs a value, but the next word is the flag --height",
        ),
        (
            vec!["analyze", &m, "--waterline", "--json"],
            "--waterline needs a value, but the next word is the flag --json",
        ),
    ] {
        let o = run(&args);
        let e = err(&o);
        // A malformed command line, like the missing values clap itself reports.
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(e.contains(needle), "{args:?}: {e}");
    }
}

#[test]
fn design_explore_and_print_refuse_negative_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let m = write_box(dir.path(), "box.stl", [60.0, 40.0, 20.0]);
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    let design = [
        "design",
        &m,
        "--waterline",
        "50%",
        "--no-verify",
        "--out",
        out,
    ];
    refused_each(
        &design,
        &[
            (
                "--thickness -3.175",
                "--thickness -3.175 must be a positive thickness",
            ),
            ("--wall -6e0", "must be a positive thickness in mm, got -6"),
            (
                "--overlap -4e0",
                "must be a positive thickness in mm, got -4",
            ),
            ("--pixel -2e0", "must be a positive size in mm, got -2"),
            ("--slice-dir -0e0,0,0", "is not a direction"),
        ],
    );
    refused_each(
        &["explore", &m, "--out", out],
        &[
            ("--pixel -1e0", "must be a positive size in mm, got -1"),
            ("--waterlines -5..95/5", "strictly between 0 and 100"),
            (
                "--orientations -3",
                "'-3' must be a whole number from 1 to 500",
            ),
        ],
    );
    refused_each(
        &["print", &m, "--waterline", "50%", "--out", out],
        &[
            (
                "--voxel -1e-1",
                "--voxel -0.1 must be a positive size in mm",
            ),
            (
                "--wall -1.5e0",
                "--wall -1.5 must be a positive thickness in mm",
            ),
        ],
    );
}

#[test]
fn make_and_layout_refuse_negative_layout_values_before_designing() {
    let dir = tempfile::tempdir().unwrap();
    let m = write_box(dir.path(), "box.stl", [60.0, 40.0, 20.0]);
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    let make = [
        "make",
        &m,
        "--waterline",
        "50%",
        "--no-verify",
        "--quiet",
        "--out",
        out,
    ];
    refused_each(
        &make,
        &[
            (
                "--strut-width -1e-3",
                "-0.001: must be a positive length in mm",
            ),
            ("--strip-width -8e0", "-8: must be a positive length in mm"),
            (
                "--label-height -5e-1",
                "-0.5: must be a positive length in mm",
            ),
            (
                "--strip-free -1e0",
                "--strip-free -1 must be a length in mm >= 0",
            ),
            ("--tolerance -1e-3", "-0.001: must be a length in mm >= 0"),
            ("--spacing -1e0", "--spacing -1: below 0.65 mm"),
            (
                "--time-budget -1e1",
                "-10.0 must be a number of seconds from 0",
            ),
            (
                "--seed -1",
                "'-1' must be a whole number from 0 to 18446744073709551615",
            ),
            ("--strip-side -1", "'-1': use auto or 0, 1, 2, 3"),
            ("--drop-strut -1:A-B", "expected LAYER:A-B"),
        ],
    );
    // The flags are checked first: no design has run, so the folder was not written.
    assert!(!std::path::Path::new(out).join("design.json").exists());
    // A budget beyond what a Duration holds is refused, not a panic.
    refused_each(
        &["layout", out],
        &[(
            "--time-budget 1e300",
            "1e300 must be a number of seconds from 0",
        )],
    );
}

#[test]
fn verify_gcode_and_ui_refuse_negative_counts_and_seeds() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    refused_each(
        &["verify", d],
        &[
            ("--seed -1", "'-1' must be a whole number from 0"),
            ("--monte-carlo -1e3", "'-1e3' must be a whole number from 0"),
            (
                "--gz-step -5e0",
                "--gz-step -5 must be between 0 and 45 degrees",
            ),
        ],
    );
    refused_each(
        &[
            "gcode",
            "job.json",
            "--machine",
            "generic-grbl-diode",
            "--out",
            d,
        ],
        &[("--tolerance -1e-3", "-0.001: must be a length in mm >= 0")],
    );
    // Refused while parsing: no server starts.
    refused_each(
        &["ui"],
        &[
            ("--port -1", "'-1' must be a whole number from 0 to 65535"),
            (
                "--port 70000",
                "'70000' must be a whole number from 0 to 65535",
            ),
            (
                "--max-upload -1",
                "'-1' must be a whole number from 1 to 4096",
            ),
            (
                "--max-upload 0",
                "'0' must be a whole number from 1 to 4096",
            ),
        ],
    );
}

#[test]
fn send_and_frame_refuse_negative_link_values() {
    let dir = tempfile::tempdir().unwrap();
    let g = write_file(dir.path(), "short.gcode", short_lines(20));
    refused_each(
        &["send", &g, "--port", "sim"],
        &[
            (
                "--baud -1",
                "'-1' must be a whole number from 1 to 4294967295",
            ),
            ("--baud 0", "'0' must be a whole number from 1"),
            ("--from-line -1", "'-1' must be a whole number from 1"),
            ("--from-line 0", "'0' must be a whole number from 1"),
            (
                "--ack-timeout-s -1e-3",
                "-0.001 must be a positive number of seconds",
            ),
            (
                "--ack-timeout-s 1e300",
                "1e300 must be a number of seconds from 0",
            ),
        ],
    );
    refused_each(
        &["frame", &g, "--port", "sim"],
        &[
            (
                "--power -1e-3",
                "--power -0.001 %: framing power must be 0..10 %",
            ),
            ("--sheet -1", "'-1' must be a whole number from 1"),
        ],
    );
}
