//! Path quality of the job (issue 14): on the README sample, no G-code move shorter than the path
//! tolerance except where its whole contour is that short, no zero-length move, and the simplified
//! contours within the tolerance of the exact ones (an independent Hausdorff distance).

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use buoyant::design::DesignFile;
use buoyant::layout::job::Polyline;
use buoyant::layout::parts::{self, PartsOptions};
use buoyant::util::simplify::GCODE_ROUNDING_MM;
use common::{err, run_here as run, seg_dist};

/// The default path tolerance (mm).
const TOL: f64 = 0.01;

/// The README sample made once with fast layout flags: (its folder, its design).
fn sample() -> &'static (tempfile::TempDir, PathBuf, DesignFile) {
    static S: OnceLock<(tempfile::TempDir, PathBuf, DesignFile)> = OnceLock::new();
    S.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("spot-job");
        let spot = common::data("spot.stl");
        let o = run(&[
            "make",
            spot.to_str().unwrap(),
            "--up",
            "1,0,0",
            "--height",
            "100",
            "--waterline",
            "40%",
            "--strip-side",
            "0",
            "--time-budget",
            "0",
            "--no-verify",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "make failed: {}", err(&o));
        let d = buoyant::verify::read_design(&out).unwrap();
        (dir, out, d)
    })
}

/// The `G1` runs of a G-code file: every maximal sequence of cutting moves between travels, as
/// the points visited (start included), parsed here from the text.
fn cut_runs(text: &str) -> Vec<Vec<[f64; 2]>> {
    let (mut pos, mut runs) = ([0.0f64; 2], Vec::new());
    let mut run: Vec<[f64; 2]> = Vec::new();
    for line in text.lines() {
        let words: Vec<&str> = line
            .split(';')
            .next()
            .unwrap_or("")
            .split_whitespace()
            .collect();
        let Some(&g) = words.first() else { continue };
        if g != "G0" && g != "G1" {
            continue;
        }
        let mut to = pos;
        for w in &words[1..] {
            let (axis, v) = w.split_at(1);
            match axis {
                "X" => to[0] = v.parse().unwrap(),
                "Y" => to[1] = v.parse().unwrap(),
                _ => {}
            }
        }
        if g == "G1" {
            if run.is_empty() {
                run.push(pos);
            }
            run.push(to);
        } else if !run.is_empty() {
            runs.push(std::mem::take(&mut run));
        }
        pos = to;
    }
    if !run.is_empty() {
        runs.push(run);
    }
    runs
}

fn len(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

#[test]
fn no_gcode_move_is_shorter_than_the_tolerance_nor_zero() {
    let (_, out, _) = sample();
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["tolerance_mm"].as_f64(), Some(TOL));
    let mut files: Vec<PathBuf> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "gcode"))
        .collect();
    files.sort();
    assert!(!files.is_empty());
    // The job's own segments shorter than the tolerance: the simplifier keeps one only where
    // dropping either end would move the path beyond its share of the tolerance (a feature that
    // short). The diode's origin is the sheet's lower-left corner, so sheet and G-code frames agree.
    let job = buoyant::machine::gcode::read_job_json(&out.join("job.json")).unwrap();
    let kept: Vec<Vec<([f64; 2], [f64; 2])>> = job
        .sheets
        .iter()
        .map(|sh| {
            let mut v = Vec::new();
            for part in &sh.parts {
                for op in buoyant::layout::job::Operation::ORDER {
                    for l in part.paths(op) {
                        let n = l.points.len();
                        let segs = if l.closed { n } else { n.saturating_sub(1) };
                        for i in 0..segs {
                            let (a, b) = (l.points[i], l.points[(i + 1) % n]);
                            if len(a, b) < TOL + GCODE_ROUNDING_MM {
                                v.push((a, b));
                            }
                        }
                    }
                }
            }
            v
        })
        .collect();
    let is_kept = |sheet: usize, a: [f64; 2], b: [f64; 2]| {
        kept[sheet].iter().any(|&(p, q)| {
            (len(p, a) < 0.002 && len(q, b) < 0.002) || (len(p, b) < 0.002 && len(q, a) < 0.002)
        })
    };
    for (sheet, f) in files.iter().enumerate() {
        let text = std::fs::read_to_string(f).unwrap();
        let mut kept_short = 0;
        let (mut moves, mut short, mut tiny_contours) = (0, 0, 0);
        for r in cut_runs(&text) {
            // The run's extent: a contour (all its passes) that is itself shorter than the
            // tolerance fits in a box of that diagonal.
            let xs = r.iter().map(|p| p[0]);
            let ys = r.iter().map(|p| p[1]);
            let w = xs.clone().fold(f64::MIN, f64::max) - xs.fold(f64::MAX, f64::min);
            let h = ys.clone().fold(f64::MIN, f64::max) - ys.fold(f64::MAX, f64::min);
            let whole_is_short = w.hypot(h) < TOL + 0.003;
            tiny_contours += usize::from(whole_is_short);
            for s in r.windows(2) {
                moves += 1;
                let l = len(s[0], s[1]);
                assert!(l > 0.0, "{}: zero-length G1 to {:?}", f.display(), s[1]);
                if l < TOL && !whole_is_short {
                    if is_kept(sheet, s[0], s[1]) {
                        kept_short += 1;
                        continue;
                    }
                    short += 1;
                    eprintln!("{}: G1 of {l:.4} mm to {:?}", f.display(), s[1]);
                }
            }
        }
        println!(
            "{}: {moves} G1 moves, {short} shorter than {TOL} mm, {tiny_contours} contours that short, \
             {kept_short} features that short kept by the simplifier",
            f.display()
        );
        assert!(
            kept_short * 1000 <= moves,
            "{}: {kept_short} kept",
            f.display()
        );
        assert_eq!(
            short,
            0,
            "{}: moves shorter than the tolerance",
            f.display()
        );
    }
}

/// Distance (mm) from `p` to the polyline `q`.
fn to_line(p: [f64; 2], q: &[[f64; 2]], closed: bool) -> f64 {
    let n = q.len();
    let mut d = len(p, q[0]);
    for i in 0..if closed { n } else { n - 1 } {
        d = d.min(seg_dist(p, q[i], q[(i + 1) % n]));
    }
    d
}

/// Hausdorff distance (mm) of two polylines: the worst of the vertices and of 3 points inside
/// every segment of each, measured to the other.
fn hausdorff(a: &[[f64; 2]], b: &[[f64; 2]], closed: bool) -> f64 {
    let one_way = |x: &[[f64; 2]], y: &[[f64; 2]]| {
        let n = x.len();
        let mut worst = to_line(x[n - 1], y, closed);
        for i in 0..if closed { n } else { n - 1 } {
            let (p, q) = (x[i], x[(i + 1) % n]);
            for s in [0.0, 0.25, 0.5, 0.75] {
                let r = [p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1])];
                worst = worst.max(to_line(r, y, closed));
            }
        }
        worst
    };
    one_way(a, b).max(one_way(b, a))
}

/// Strokes of positive length (the simplifier drops the others).
fn strokes(ls: &[Polyline]) -> Vec<&Polyline> {
    ls.iter().filter(|l| l.length_mm() > 0.0).collect()
}

#[test]
fn simplified_contours_stay_within_the_tolerance_of_the_exact_ones() {
    let (_, _, d) = sample();
    let opts = |tolerance_mm| PartsOptions {
        strip_side: Some(0),
        tolerance_mm,
        ..PartsOptions::default()
    };
    let exact = parts::build(d, &opts(0.0)).unwrap();
    let simple = parts::build(d, &opts(TOL)).unwrap();
    assert_eq!(exact.pieces.len(), simple.pieces.len());
    let (mut worst, mut before, mut after) = (0.0f64, 0, 0);
    let mut check = |a: &[[f64; 2]], b: &[[f64; 2]], closed: bool, what: &str| {
        let h = hausdorff(a, b, closed);
        // The layout keeps half the tolerance; the G-code writer's merges and arcs the other half.
        assert!(
            h <= 0.5 * TOL + 1e-9,
            "{what}: Hausdorff {h} mm > {}",
            0.5 * TOL
        );
        worst = worst.max(h);
        before += a.len();
        after += b.len();
    };
    for (e, s) in exact.pieces.iter().zip(&simple.pieces) {
        assert_eq!(e.id, s.id);
        let id = &e.id;
        check(&e.cut.outer, &s.cut.outer, true, &format!("{id} outer cut"));
        assert_eq!(e.cut.holes.len(), s.cut.holes.len(), "{id} holes");
        for (k, (a, b)) in e.cut.holes.iter().zip(&s.cut.holes).enumerate() {
            check(a, b, true, &format!("{id} hole {k}"));
        }
        for (what, x, y) in [
            ("score", &e.score, &s.score),
            ("engrave", &e.engrave, &s.engrave),
        ] {
            let (x, y) = (strokes(x), strokes(y));
            assert_eq!(x.len(), y.len(), "{id} {what} strokes");
            for (k, (a, b)) in x.iter().zip(&y).enumerate() {
                assert_eq!(a.closed, b.closed);
                check(&a.points, &b.points, a.closed, &format!("{id} {what} {k}"));
            }
        }
    }
    println!(
        "{} pieces: {before} vertices exact, {after} simplified, worst Hausdorff {worst:.5} mm",
        exact.pieces.len()
    );
    assert!(after * 2 < before, "{after} of {before} vertices left");
}

#[test]
fn a_tolerance_out_of_range_is_refused_with_the_fix() {
    let (_, out, _) = sample();
    let dir: &Path = out;
    for (v, want) in [
        ("-0.01", "must be a length in mm >= 0"),
        ("NaN", "must be a finite number"),
        (
            "0.05",
            "above 0.0375 mm, a quarter of the kerf (0.15 mm) of machine generic-grbl-diode",
        ),
    ] {
        let o = run(&["layout", dir.to_str().unwrap(), "--tolerance", v]);
        assert!(!o.status.success(), "--tolerance {v} accepted");
        let e = err(&o);
        // Values that are not numbers are refused by the flag parser, quoting them.
        let named = format!("--tolerance {v}:");
        assert!(
            e.contains(&named) || e.contains(&format!("--tolerance '{v}'")),
            "{e}"
        );
        assert!(e.contains(want), "--tolerance {v}: {e}");
    }
    // `make` refuses before the design stage.
    let o = run(&[
        "make",
        common::data("spot.stl").to_str().unwrap(),
        "--tolerance",
        "0.05",
        "--out",
        dir.join("never").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        err(&o).contains("use --tolerance 0.0375 or less"),
        "{}",
        err(&o)
    );
    assert!(!dir.join("never").exists());
}

/// Every `.gcode` of `dir`, sorted, with its text.
fn gcode_files(dir: &Path) -> Vec<(PathBuf, String)> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "gcode"))
        .collect();
    v.sort();
    v.into_iter()
        .map(|p| {
            let t = std::fs::read_to_string(&p).unwrap();
            (p, t)
        })
        .collect()
}

#[test]
fn the_sample_sheets_keep_the_planner_fed_at_115200_baud() {
    use buoyant::machine::gcode::GcodeOptions;
    let (_, out, d) = sample();
    let machine = buoyant::machine::MachineCatalog::new(None)
        .get("generic-grbl-diode")
        .unwrap();
    assert_eq!(machine.baud, 115_200);
    // Before: the paths as computed and no byte budget, as the writer was before issue 14.
    let before = tempfile::tempdir().unwrap();
    let opts = buoyant::make::MakeOptions {
        machine: machine.name.clone(),
        layout: buoyant::layout::LayoutOptions {
            parts: PartsOptions {
                strip_side: Some(0),
                tolerance_mm: 0.0,
                ..PartsOptions::default()
            },
            rotation: buoyant::layout::nest::RotationMode::Quarter,
            part_in_part: true,
            order: buoyant::layout::nest::NestOrder::Sequential,
            seed: 1,
            time_budget: std::time::Duration::ZERO,
        },
        png_px_per_mm: 0.5,
        gcode: GcodeOptions {
            tolerance_mm: 0.0,
            keep_budget: false,
            ..GcodeOptions::default()
        },
        progress: false,
    };
    buoyant::make::write_job(before.path(), d, &opts).unwrap();
    let old = gcode_files(before.path());
    let new = gcode_files(out);
    assert!(!new.is_empty());
    starvation(&machine, &old, &new);
    // The CO2 profile cuts at 600 and engraves at 6000 mm/min: the same jobs written for it (on
    // a bed the sheets fit).
    let mut k40 = buoyant::machine::MachineCatalog::new(None)
        .get("k40-grbl")
        .unwrap();
    k40.bed = machine.bed;
    let catalog = buoyant::profiles::Catalog::new(None);
    let rewrite = |dir: &Path, g: &GcodeOptions| -> Vec<(PathBuf, String)> {
        let job = buoyant::machine::gcode::read_job_json(&dir.join("job.json")).unwrap();
        buoyant::machine::gcode::write_job_with(&job, &k40, &catalog, g)
            .unwrap()
            .into_iter()
            .map(|s| (dir.join(format!("k40-sheet-{}", s.sheet_index)), s.text))
            .collect()
    };
    let old = rewrite(before.path(), &opts.gcode);
    let new = rewrite(out, &GcodeOptions::default());
    starvation(&k40, &old, &new);
}

/// Stream each sheet of `old` and `new` to the simulated GRBL of `machine` (ideal host, real motion):
/// print the starved time, and require under 1 % of the run and almost no move under a step for
/// `new`.
fn starvation(
    machine: &buoyant::machine::Machine,
    old: &[(PathBuf, String)],
    new: &[(PathBuf, String)],
) {
    use buoyant::machine::grbl_sim::{SimConfig, simulate_stream};
    for (tag, files) in [("before", old), ("after", new)] {
        for (p, text) in files {
            let run = simulate_stream(SimConfig::for_machine(machine), text);
            let s = &run.stats;
            assert_eq!(s.errors, 0, "{}", p.display());
            let pct = 100.0 * s.starved_s / s.motion_s.max(1e-9);
            println!(
                "{} {tag} {}: {} lines, {} bytes, run {:.0} s, starved {:.1} ms = {pct:.4} %, {} moves under a step",
                machine.name,
                p.file_name().unwrap().to_string_lossy(),
                run.lines,
                run.bytes,
                s.motion_s,
                s.starved_s * 1e3,
                s.zero_step_moves
            );
            if tag == "after" {
                assert!(pct < 1.0, "{}: starved {pct} % of the run", p.display());
                // Moves of 0.01-0.0125 mm may still round to no step at 80 steps/mm: a handful.
                assert!(
                    s.zero_step_moves * 1000 <= run.lines,
                    "{}: {} moves under a step",
                    p.display(),
                    s.zero_step_moves
                );
            }
        }
    }
}
