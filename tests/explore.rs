//! `buoyant explore` end to end: the waterline sweep against closed forms on a box, its intervals
//! on Spot confirmed by full-resolution designs, the orientation ranking, the chart, bad input.

mod common;

use common::{data, err, json, run_here as run, write_box};

/// `--scale` that gives Spot 3,700 cm3 (its file holds 0.71826 mm3 of material).
fn spot_scale() -> String {
    let o = run(&[
        "analyze",
        data("spot.stl").to_str().unwrap(),
        "--waterline",
        "50%",
        "--json",
    ]);
    let v = json(&o)["material_volume_mm3"].as_f64().unwrap();
    format!("{}", (3_700_000.0 / v).cbrt())
}

/// `design` of Spot on its side at `scale`, waterline `pct` %, loading `load`, into `out`.
fn design_spot(scale: &str, pct: f64, load: &str, out: &std::path::Path) -> std::process::Output {
    design_spot_with(scale, pct, load, out, &[])
}

/// The mass in "... weighs at most X g ..." of a too-light-for-bolts reason.
fn heaviest_said(reason: &str) -> &str {
    let after = reason.split("at most ").nth(1).expect("a heaviest mass");
    after.split(" g").next().unwrap()
}

/// [`design_spot`] with `extra` flags.
fn design_spot_with(
    scale: &str,
    pct: f64,
    load: &str,
    out: &std::path::Path,
    extra: &[&str],
) -> std::process::Output {
    let spot = data("spot.stl");
    let waterline = format!("{pct}%");
    let mut args = vec![
        "design",
        spot.to_str().unwrap(),
        "--up",
        "1,0,0",
        "--scale",
        scale,
        "--waterline",
        &waterline,
        "--load",
        load,
        "--out",
        out.to_str().unwrap(),
        "--no-verify",
        "--json",
    ];
    args.extend_from_slice(extra);
    run(&args)
}

#[test]
fn box_sweep_matches_the_closed_form_mass_window() {
    let dir = tempfile::tempdir().unwrap();
    let b = write_box(dir.path(), "box.stl", [200.0, 120.0, 60.0]);
    let out = dir.path().join("out");
    let o = run(&[
        "explore",
        &b,
        "--waterlines",
        "5..95/10",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let r = json(&o);
    assert_eq!(r["pixel_mm"], 8.0);
    let ws = r["waterlines"].as_array().unwrap();
    assert_eq!(ws.len(), 10);
    let mut plywood = 0;
    for w in ws {
        let h = w["waterline_mm"].as_f64().unwrap();
        let pct = w["waterline_pct"].as_f64().unwrap();
        assert!((h - pct / 100.0 * 60.0).abs() < 1e-9, "{w}");
        // The sliced box displaces 200 x 120 x h mm3 of water: h * 24 g.
        let target = w["target_mass_g"].as_f64().unwrap();
        assert!((target - 24.0 * h).abs() < 1e-6 * target, "{w}");
        let (min, solid) = (
            w["min_mass_g"].as_f64().unwrap(),
            w["solid_mass_g"].as_f64().unwrap(),
        );
        // The stack is whole 1/8 in layers: 19 of them, 60.325 mm.
        let stack_mm = (60.0f64 / 3.175).ceil() * 3.175;
        let closed = 0.63 * 200.0 * 120.0 * stack_mm / 1000.0;
        assert!((solid - closed).abs() < 1e-6 * solid, "{w}");
        assert!(min < solid);
        // A box is symmetric and, this shallow, stable: plywood works exactly when the target lies
        // in the window hollowing can reach.
        let inside = min <= target && target <= solid;
        assert_eq!(w["plywood"].as_bool().unwrap(), inside, "{w}");
        if inside {
            plywood += 1;
            assert!(w["gm_mm"].as_f64().unwrap() > 0.0);
            assert!(w["reason"].is_null());
        } else if target < min {
            assert_eq!(w["reasons"]["codes"][0], "too_heavy", "{w}");
            assert!(!w["bolts"].as_bool().unwrap() && !w["cast"].as_bool().unwrap());
            assert!(w["reason"].as_str().unwrap().contains("too heavy"));
        }
    }
    assert!(plywood >= 2, "{r}");
    for key in ["none", "bolts", "cast"] {
        assert!(r["intervals"][key].is_array(), "{key}");
    }
    assert!(r["wall_ms"].as_f64().unwrap() > 0.0);
    let png = std::fs::read(out.join("explore.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    assert!(out.join("explore.json").exists());
}

#[test]
fn spot_intervals_are_confirmed_by_full_designs_at_their_ends() {
    let dir = tempfile::tempdir().unwrap();
    let scale = spot_scale();
    let spot = data("spot.stl");
    let spot = spot.to_str().unwrap();
    let out = dir.path().join("explore");
    let o = run(&[
        "explore",
        spot,
        "--up",
        "1,0,0",
        "--scale",
        &scale,
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let r = json(&o);
    assert_eq!(r["waterlines"].as_array().unwrap().len(), 19);
    println!("intervals {} in {} ms", r["intervals"], r["wall_ms"]);
    let mut checked = 0;
    for (kind, load) in [("none", "none"), ("bolts", "bolts"), ("cast", "cast")] {
        let ivs = r["intervals"][kind].as_array().unwrap();
        assert!(
            !ivs.is_empty(),
            "Spot on its side has a {kind} interval: {r}"
        );
        for iv in ivs {
            for end in [iv[0].as_f64().unwrap(), iv[1].as_f64().unwrap()] {
                let d = dir.path().join(format!("{kind}-{end}"));
                let o = design_spot(&scale, end, load, &d);
                let s = json(&o);
                assert_eq!(s["feasible"], true, "{kind} at {end} %: {s}");
                checked += 1;
            }
        }
    }
    assert!(checked >= 6);
    // Just outside plywood's interval, design agrees that plywood alone does not work.
    let none = &r["intervals"]["none"][0];
    for pct in [
        none[0].as_f64().unwrap() - 5.0,
        none[1].as_f64().unwrap() + 5.0,
    ] {
        let o = design_spot(&scale, pct, "none", &dir.path().join(format!("out-{pct}")));
        assert!(!o.status.success(), "plywood alone at {pct} %");
        assert!(err(&o).contains("no design"), "{}", err(&o));
    }
    // Where the sweep says bolts are too light (a bound it computes once per pose, confirmed at
    // design's pixels), design with bolts says so too, with the same heaviest mass.
    let w = r["waterlines"]
        .as_array()
        .unwrap()
        .iter()
        .find(|w| w["reasons"]["codes"][1] == "too_light")
        .expect("Spot on its side is too light for bolts high up");
    let said = w["reasons"]["bolts"].as_str().unwrap();
    let at_most = heaviest_said(said);
    let pct = w["waterline_pct"].as_f64().unwrap();
    let o = design_spot(&scale, pct, "bolts", &dir.path().join("bolts-too-light"));
    assert!(!o.status.success(), "bolts at {pct} %");
    assert!(
        err(&o).contains("too light even with bolts")
            && err(&o).contains(&format!("at most {at_most} g")),
        "explore: {said}\ndesign: {}",
        err(&o)
    );
}

#[test]
fn the_same_request_gives_the_same_answer() {
    let dir = tempfile::tempdir().unwrap();
    let spot = data("spot.stl");
    let args = |out: &str| {
        vec![
            "explore".to_string(),
            spot.to_str().unwrap().to_string(),
            "--up".into(),
            "1,0,0".into(),
            "--height".into(),
            "100".into(),
            "--waterlines".into(),
            "30..70/10".into(),
            "--out".into(),
            dir.path().join(out).to_str().unwrap().to_string(),
            "--json".into(),
        ]
    };
    let strip = |a: Vec<String>| {
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let mut v = json(&run(&a));
        v["wall_ms"] = serde_json::Value::Null;
        v
    };
    let (a, b) = (strip(args("a")), strip(args("b")));
    assert_eq!(a, b);
    let pa = std::fs::read(dir.path().join("a/explore.png")).unwrap();
    let pb = std::fs::read(dir.path().join("b/explore.png")).unwrap();
    assert_eq!(pa, pb, "the chart is byte-identical");
}

#[test]
fn orientations_are_ranked_by_gm() {
    let spot = data("spot.stl");
    let ranked = tempfile::tempdir().unwrap();
    let o = run(&[
        "explore",
        spot.to_str().unwrap(),
        "--height",
        "100",
        "--orientations",
        "10",
        "--out",
        ranked.path().to_str().unwrap(),
        "--json",
    ]);
    assert!(ranked.path().join("explore.json").exists());
    let r = json(&o);
    let rows = r["orientations"].as_array().unwrap();
    assert_eq!(rows.len(), 10);
    assert_eq!(r["waterline"], "40 %");
    // The simplest loading that works comes first (plywood, bolts, cast, nothing), then its GM.
    let key = |v: &serde_json::Value| {
        let w = &v["verdict"];
        let (k, g) = match w["load"].as_str() {
            Some("none") => (0, &w["gm_plywood_mm"]),
            Some("bolts") => (1, &w["gm_bolts_mm"]),
            Some("cast") => (2, &w["gm_cast_mm"]),
            _ => (3, &w["gm_mm"]),
        };
        (k, g.as_f64().unwrap_or(f64::NEG_INFINITY))
    };
    for pair in rows.windows(2) {
        let (a, b) = (key(&pair[0]), key(&pair[1]));
        assert!(
            a.0 < b.0 || (a.0 == b.0 && a.1 >= b.1),
            "ranked: {a:?} before {b:?}"
        );
    }
    assert_eq!(
        key(&rows[0]).0,
        0,
        "Spot on its side needs no loading at 40 %: {r}"
    );
    let sources: Vec<&str> = rows.iter().map(|r| r["source"].as_str().unwrap()).collect();
    assert_eq!(
        sources.iter().filter(|s| **s == "principal_axis").count(),
        6
    );
    assert!(sources.contains(&"resting_face"), "{sources:?}");
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row["rank"], i + 1);
        let up: Vec<f64> = row["up"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!((up.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-9);
    }
    // The best one, posed with its --up, gives the same verdict in a sweep at that waterline.
    let best = &rows[0];
    let up: Vec<String> = best["up"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.to_string())
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let o = run(&[
        "explore",
        spot.to_str().unwrap(),
        "--height",
        "100",
        "--up",
        &up.join(","),
        "--waterlines",
        "40..40/1",
        "--out",
        dir.path().to_str().unwrap(),
        "--json",
    ]);
    let s = json(&o);
    assert_eq!(s["waterlines"][0]["gm_mm"], best["verdict"]["gm_mm"]);
    assert!(dir.path().join("explore.json").exists());
}

#[test]
fn bad_input_is_refused_with_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let spot = data("spot.stl");
    let spot = spot.to_str().unwrap();
    let out = dir.path().to_str().unwrap();
    for (args, needle) in [
        (
            vec!["explore", spot, "--waterlines", "5-95", "--out", out],
            "FROM..TO/STEP",
        ),
        (
            vec!["explore", spot, "--waterlines", "0..100/5", "--out", out],
            "strictly between 0 and 100",
        ),
        (
            vec!["explore", spot, "--orientations", "0", "--out", out],
            "from 1 to 500",
        ),
        (
            vec!["explore", spot, "--pixel", "0", "--out", out],
            "--pixel",
        ),
        (vec!["explore", "no-such.stl", "--out", out], "no-such.stl"),
        (vec!["explore", spot, "--bolt", "M99", "--out", out], "M99"),
        (
            vec!["explore", spot, "--waterline", "40%", "--out", out],
            "--waterlines FROM..TO/STEP",
        ),
    ] {
        let o = run(&args);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(err(&o).contains(needle), "{args:?}: {}", err(&o));
    }
    assert!(
        !dir.path().join("explore.png").exists(),
        "nothing written on a refused request"
    );
}

#[test]
fn a_loading_that_refuses_the_pose_is_a_reason_not_the_end_of_the_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let b = write_box(dir.path(), "box.stl", [40.0, 120.0, 60.0]);
    // Layers stacked sideways: casting needs them stacked upward and refuses. At 85 % solid
    // plywood (0.63 g/cm3) is too light, and the 40 mm stack is shorter than a bolt (which
    // `design` confirms at 2 mm), so both loadings are tried.
    let o = run(&[
        "explore",
        &b,
        "--slice-dir",
        "1,0,0",
        "--waterlines",
        "85..85/1",
        "--out",
        dir.path().to_str().unwrap(),
        "--json",
    ]);
    let r = json(&o);
    let w = &r["waterlines"][0];
    assert_eq!(w["reasons"]["codes"][0], "too_light", "{w}");
    assert_eq!(w["reasons"]["codes"][2], "refused", "{w}");
    assert!(
        w["reasons"]["cast"]
            .as_str()
            .unwrap()
            .contains("stacked upward"),
        "{w}"
    );
    assert!(!w["cast"].as_bool().unwrap());
}

#[test]
fn bolt_verdicts_do_not_depend_on_the_thread_count_where_the_mounting_grid_moves() {
    // Spot at 1,000 cm3 upright on its back: the mounting grid's best offset ties between
    // placements and moves with the centre of buoyancy along the sweep, and the grid's bound
    // ("at most ... g with a bolt at every position") differs between them.
    let dir = tempfile::tempdir().unwrap();
    let spot = data("spot.stl");
    let scale = "111.66224379787263";
    let sweep = |threads: &str| {
        let o = common::bin()
            .args([
                "explore",
                spot.to_str().unwrap(),
                "--up",
                "0,1,0",
                "--scale",
                scale,
                "--waterlines",
                "60..80/5",
                "--json",
                "--out",
                dir.path().join(format!("t{threads}")).to_str().unwrap(),
            ])
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        let mut r = json(&o);
        r.as_object_mut().unwrap().remove("wall_ms");
        r
    };
    let one = sweep("1");
    assert_eq!(one, sweep("2"), "1 and 2 threads");
    // And what the sweep says at 70 % is what design with bolts says: a "no" of the sweep is
    // confirmed at design's pixels.
    let w = &one["waterlines"][2];
    assert_eq!(w["waterline_pct"], 70.0);
    let said = w["reasons"]["bolts"].as_str().unwrap();
    assert_eq!(w["reasons"]["codes"][1], "too_light", "{said}");
    let at_most = heaviest_said(said);
    let o = run(&[
        "design",
        spot.to_str().unwrap(),
        "--up",
        "0,1,0",
        "--scale",
        scale,
        "--waterline",
        "70%",
        "--load",
        "bolts",
        "--no-verify",
        "--out",
        dir.path().join("design").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        err(&o).contains(&format!("at most {at_most} g")),
        "explore: {said}\ndesign: {}",
        err(&o)
    );
}
