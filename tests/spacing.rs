//! `make --spacing` through the binary: every pair of cut paths on a sheet at least the spacing
//! apart (an independent polygon check on job.json), parts in cut-outs inside their host's hole
//! with the spacing, inner parts cut before their host in the G-code, the same files with 1 and 2
//! threads, and a spacing below kerf + 0.5 mm refused.

mod common;

use std::path::Path;

use buoyant::mesh::shapes::cuboid;
use serde_json::Value;

type Ring = Vec<[f64; 2]>;

/// A wide flat tray with a small tower on it: hollowed tray layers, tower layers that fit their
/// cut-outs (written to `dir/tray.stl`).
fn tray(dir: &Path) -> String {
    let p = dir.join("tray.stl");
    cuboid([0.0; 3], [200.0, 150.0, 12.0])
        .join(cuboid([85.0, 60.0, 12.0], [115.0, 90.0, 36.0]))
        .into_mesh()
        .unwrap()
        .write_stl(&p)
        .unwrap();
    p.to_string_lossy().into_owned()
}

/// `make` of the tray into `out` with `extra` flags and `threads` rayon threads.
fn make(stl: &str, out: &Path, extra: &[&str], threads: &str) -> std::process::Output {
    let mut args = vec![
        "make",
        stl,
        "--waterline",
        "5",
        "--wall",
        "5",
        "--overlap",
        "3",
        "--pixel",
        "2",
        "--machine",
        "generic-grbl-diode",
        "--time-budget",
        "30",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    common::bin()
        .args(&args)
        .env("RAYON_NUM_THREADS", threads)
        .output()
        .unwrap()
}

fn points(line: &Value) -> Ring {
    line["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect()
}

/// Whether segments a-b and c-d cross properly (touching shows as distance 0 anyway).
fn cross(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let o = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| {
        (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
    };
    let (d1, d2) = (o(c, d, a), o(c, d, b));
    let (d3, d4) = (o(a, b, c), o(a, b, d));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

/// Least distance between two closed rings' boundaries (0 when they cross).
fn ring_gap(a: &Ring, b: &Ring) -> f64 {
    let mut d = f64::INFINITY;
    for i in 0..a.len() {
        let (p, q) = (a[i], a[(i + 1) % a.len()]);
        for j in 0..b.len() {
            let (r, s) = (b[j], b[(j + 1) % b.len()]);
            if cross(p, q, r, s) {
                return 0.0;
            }
            d = d
                .min(common::seg_dist(p, r, s))
                .min(common::seg_dist(q, r, s))
                .min(common::seg_dist(r, p, q))
                .min(common::seg_dist(s, p, q));
        }
    }
    d
}

/// Even-odd point-in-ring test.
fn in_ring(r: &Ring, p: [f64; 2]) -> bool {
    let mut inside = false;
    for i in 0..r.len() {
        let (a, b) = (r[i], r[(i + 1) % r.len()]);
        if (a[1] > p[1]) != (b[1] > p[1])
            && p[0] < a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0])
        {
            inside = !inside;
        }
    }
    inside
}

/// Every pair of parts on every sheet: outer cut paths at least `spacing` apart, or one inside an
/// inner cut path of the other at least `spacing` from it; returns the pairs (sheet, inner part,
/// host part) of parts in cut-outs.
fn check_spacing(job: &Value, spacing: f64) -> Vec<(usize, usize, usize)> {
    let mut nested = Vec::new();
    for (si, sheet) in job["sheets"].as_array().unwrap().iter().enumerate() {
        let parts = sheet["parts"].as_array().unwrap();
        let outer: Vec<Ring> = parts.iter().map(|p| points(&p["outer"][0])).collect();
        for a in 0..parts.len() {
            for b in 0..parts.len() {
                if a == b {
                    continue;
                }
                let host_hole = parts[b]["inner"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(points)
                    .find(|h| in_ring(h, outer[a][0]));
                if let Some(h) = host_hole.filter(|_| in_ring(&outer[b], outer[a][0])) {
                    let d = ring_gap(&outer[a], &h);
                    assert!(
                        d >= spacing - 1e-6,
                        "sheet {si}: {a} is {d} mm from {b}'s hole"
                    );
                    assert!(
                        parts[a]["nest_depth"].as_u64() > parts[b]["nest_depth"].as_u64(),
                        "sheet {si}: {a} in {b}'s hole without a deeper nest depth"
                    );
                    nested.push((si, a, b));
                } else if a < b {
                    let d = ring_gap(&outer[a], &outer[b]);
                    assert!(
                        d >= spacing - 1e-6,
                        "sheet {si}: parts {a}, {b} {d} mm apart"
                    );
                    assert!(!in_ring(&outer[b], outer[a][0]), "{a} inside {b}'s wood");
                }
            }
        }
    }
    nested
}

/// Index of the first and last G-code line whose X Y lies within 0.02 mm of `ring`.
fn gcode_span(lines: &[&str], ring: &Ring) -> Option<(usize, usize)> {
    let mut span: Option<(usize, usize)> = None;
    for (i, l) in lines.iter().enumerate() {
        if !l.starts_with("G1") {
            continue;
        }
        let (mut x, mut y) = (None, None);
        for w in l.split_whitespace() {
            if let Some(v) = w.strip_prefix('X') {
                x = v.parse::<f64>().ok();
            } else if let Some(v) = w.strip_prefix('Y') {
                y = v.parse::<f64>().ok();
            }
        }
        let (Some(x), Some(y)) = (x, y) else { continue };
        let near = (0..ring.len())
            .any(|k| common::seg_dist([x, y], ring[k], ring[(k + 1) % ring.len()]) < 0.02);
        if near {
            span = Some(span.map_or((i, i), |(a, _)| (a, i)));
        }
    }
    span
}

#[test]
fn spacing_holds_between_every_pair_and_inside_cut_outs_and_inner_parts_are_cut_first() {
    let dir = tempfile::tempdir().unwrap();
    let stl = tray(dir.path());
    for spacing in [1.0, 3.0] {
        let out = dir.path().join(format!("job-{spacing}"));
        let s = spacing.to_string();
        let o = make(&stl, &out, &["--spacing", &s], "2");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let summary: Value =
            serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["spacing_mm"].as_f64(), Some(spacing));
        let job: Value =
            serde_json::from_slice(&std::fs::read(out.join("job.json")).unwrap()).unwrap();
        let nested = check_spacing(&job, spacing);
        assert!(!nested.is_empty(), "no part in a cut-out at {spacing} mm");
        assert_eq!(
            nested.len() as u64,
            summary["parts_in_holes"].as_u64().unwrap()
        );
        // G-code (lower-left origin: sheet coordinates): the inner part's outer cut ends before
        // the host's paths start.
        for (si, a, b) in nested {
            let g = std::fs::read_to_string(out.join(format!("tray-sheet-{:02}.gcode", si + 1)))
                .unwrap();
            let lines: Vec<&str> = g.lines().collect();
            let parts = job["sheets"][si]["parts"].as_array().unwrap();
            let inner = gcode_span(&lines, &points(&parts[a]["outer"][0])).unwrap();
            let host = gcode_span(&lines, &points(&parts[b]["outer"][0])).unwrap();
            assert!(
                inner.1 < host.0,
                "sheet {si}: part {a} cut after its host {b}"
            );
        }
    }
}

/// `v` without its wall-time fields (`*_s` of nesting, `*_ms` of solvers) and output folders.
fn strip_timings(v: &mut Value) {
    match v {
        Value::Object(m) => {
            m.retain(|k, _| !(k.ends_with("_ms") || k == "nesting_s" || k == "out" || k == "dir"));
            m.values_mut().for_each(strip_timings);
        }
        Value::Array(a) => a.iter_mut().for_each(strip_timings),
        _ => {}
    }
}

#[test]
fn one_and_two_threads_write_the_same_files() {
    let dir = tempfile::tempdir().unwrap();
    let stl = tray(dir.path());
    let (a, b) = (dir.path().join("t1"), dir.path().join("t2"));
    for (out, threads) in [(&a, "1"), (&b, "2")] {
        let o = make(&stl, out, &[], threads);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let mut names: Vec<_> = std::fs::read_dir(&a)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    assert!(names.len() > 5, "{names:?}");
    for n in names {
        let (x, y) = (
            std::fs::read(a.join(&n)).unwrap(),
            std::fs::read(b.join(&n)).unwrap(),
        );
        if n == "summary.json" || n == "design.json" {
            // Wall times are the fields allowed to differ; the paths differ by the folder name.
            let strip = |t: &[u8]| {
                let mut v: Value = serde_json::from_slice(t).unwrap();
                strip_timings(&mut v);
                v["files"] = Value::Null;
                v
            };
            assert_eq!(strip(&x), strip(&y), "{n:?}");
        } else {
            assert!(x == y, "{n:?} differs between 1 and 2 threads");
        }
    }
}

#[test]
fn spacing_below_kerf_plus_half_a_millimetre_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let stl = tray(dir.path());
    let o = make(&stl, &dir.path().join("j"), &["--spacing", "0.6"], "2");
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    for want in [
        "--spacing 0.6",
        "0.65",
        "generic-grbl-diode",
        "use --spacing 0.65",
    ] {
        assert!(e.contains(want), "{want:?} missing from: {e}");
    }
}
