//! `buoyant gcode --arcs / --no-arcs` as the real binary: arcs only when asked, the last flag
//! wins, and every file states its overloaded windows.

mod common;

use buoyant::layout::job::{Job, JobPart, Polyline, Sheet};
use common::{err, out, run};

/// One sheet of small round parts (64-gons of radius 2 mm: within 0.005 mm of their circle).
fn round_job() -> Job {
    let parts = (0..4)
        .map(|i| {
            let c = [20.0 + 10.0 * i as f64, 30.0];
            JobPart {
                id: format!("R{i}"),
                nest_depth: 0,
                engrave: vec![],
                score: vec![],
                inner: vec![],
                outer: vec![Polyline {
                    points: (0..64)
                        .map(|k| {
                            let a = k as f64 / 64.0 * std::f64::consts::TAU;
                            [c[0] + 2.0 * a.cos(), c[1] + 2.0 * a.sin()]
                        })
                        .collect(),
                    closed: true,
                }],
            }
        })
        .collect();
    Job {
        name: "round".into(),
        material: "plywood-3mm".into(),
        sheets: vec![Sheet {
            index: 1,
            width_mm: 100.0,
            height_mm: 60.0,
            parts,
        }],
    }
}

#[test]
fn arcs_only_when_asked_and_the_last_flag_wins() {
    let d = tempfile::tempdir().unwrap();
    let job = serde_json::to_string(&round_job()).unwrap();
    std::fs::write(d.path().join("job.json"), job).unwrap();
    let cases: [(&[&str], bool); 4] = [
        (&[], false),
        (&["--arcs"], true),
        (&["--no-arcs"], false),
        (&["--arcs", "--no-arcs"], false),
    ];
    for (flags, arcs) in cases {
        let mut args = vec![
            "gcode",
            "job.json",
            "--machine",
            "generic-grbl-diode",
            "--out",
            "r.gcode",
        ];
        args.extend_from_slice(flags);
        let o = run(d.path(), &args);
        assert!(o.status.success(), "{}", err(&o));
        assert!(out(&o).contains("overloaded windows"), "{}", out(&o));
        let text = std::fs::read_to_string(d.path().join("r.gcode")).unwrap();
        let g23 = text
            .lines()
            .filter(|l| l.starts_with("G2 ") || l.starts_with("G3 "))
            .count();
        assert_eq!(g23 > 0, arcs, "{flags:?}");
        let state = if arcs { "arcs on" } else { "arcs off" };
        assert!(
            text.contains(state) && text.contains("; overloaded windows "),
            "{flags:?}"
        );
        assert!(text.lines().all(|l| l.len() <= 80));
    }
}
