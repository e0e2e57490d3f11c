//! `explore`'s per-loading verdicts against `design --load KIND` (2 mm pixels) at every waterline
//! of a sweep, on shipped meshes in two poses each: no miss (explore says no, design succeeds), no
//! false positive (explore says yes, design fails) and no solver failure shown as a verdict.

mod common;

use common::{data, err, json, run_here as run};

/// One pose of a shipped mesh, scaled to a height small enough for a quick sweep yet big enough
/// for every loading to matter somewhere.
struct Case {
    mesh: &'static str,
    up: &'static str,
    height_mm: &'static str,
}

const CASES: &[Case] = &[
    Case {
        mesh: "spot.stl",
        up: "1,0,0",
        height_mm: "90",
    },
    Case {
        mesh: "spot.stl",
        up: "0,0,1",
        height_mm: "120",
    },
    Case {
        mesh: "blub.stl",
        up: "0,0,1",
        height_mm: "100",
    },
    Case {
        mesh: "blub.stl",
        up: "0,1,0",
        height_mm: "100",
    },
    Case {
        mesh: "teapot_solid.stl",
        up: "0,0,1",
        height_mm: "90",
    },
    Case {
        mesh: "wigley_hull.stl",
        up: "0,0,1",
        height_mm: "60",
    },
];

/// The waterlines of every sweep (% of the height).
const SWEEP: &str = "10..90/10";

/// Whether `design --load kind` succeeds for `c` at `pct` %, and its error text.
fn design_ok(c: &Case, pct: f64, kind: &str, out: &std::path::Path) -> (bool, String) {
    let mesh = data(c.mesh);
    let o = run(&[
        "design",
        mesh.to_str().unwrap(),
        "--up",
        c.up,
        "--height",
        c.height_mm,
        "--waterline",
        &format!("{pct}%"),
        "--load",
        kind,
        "--out",
        out.to_str().unwrap(),
        "--no-verify",
        "--json",
    ]);
    (o.status.success(), err(&o))
}

#[test]
fn explore_verdicts_agree_with_design_at_every_waterline() {
    let dir = tempfile::tempdir().unwrap();
    let (mut checked, mut wrong) = (0, Vec::new());
    for c in CASES {
        let mesh = data(c.mesh);
        let o = run(&[
            "explore",
            mesh.to_str().unwrap(),
            "--up",
            c.up,
            "--height",
            c.height_mm,
            "--waterlines",
            SWEEP,
            "--out",
            dir.path().to_str().unwrap(),
            "--json",
        ]);
        let r = json(&o);
        for w in r["waterlines"].as_array().unwrap() {
            let pct = w["waterline_pct"].as_f64().unwrap();
            let codes = w["reasons"]["codes"].as_array().unwrap();
            for (k, (kind, key)) in [("none", "plywood"), ("bolts", "bolts"), ("cast", "cast")]
                .into_iter()
                .enumerate()
            {
                let code = codes[k].as_str().unwrap();
                let why = w["reasons"][key].as_str().unwrap_or("");
                let case = format!("{} up {} {pct} % {kind}", c.mesh, c.up);
                if code == "solver_error" || why.contains("Singular") {
                    wrong.push(format!("{case}: solver failure shown: {why}"));
                }
                if code == "not_needed" {
                    continue;
                }
                let said = w[key].as_bool().unwrap();
                let (ok, e) = design_ok(c, pct, kind, &dir.path().join("d"));
                checked += 1;
                if said != ok {
                    let what = if ok { "miss" } else { "false positive" };
                    wrong.push(format!(
                        "{case}: {what}: explore {code:?} {why}; design {e}"
                    ));
                }
            }
        }
    }
    println!("{checked} verdicts checked against design");
    assert!(checked >= 60, "only {checked} verdicts checked");
    assert!(
        wrong.is_empty(),
        "{} wrong:\n{}",
        wrong.len(),
        wrong.join("\n")
    );
}
