//! `buoyant ui`'s HTTP API end to end: the real binary on a free loopback port and a real HTTP
//! client. The previews equal the CLI's `--json`, bad requests are 4xx with a message, and the
//! server answers after every one of them.

mod ui_common;

use std::time::Duration;

use serde_json::Value;
use ui_common::{KillOnDrop, Server, bin, data};

/// Run the CLI with `args` and parse its JSON stdout.
fn cli_json(args: &[&str]) -> Value {
    let o = bin().args(args).output().unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

/// `a` and `b` hold the same keys and values, numbers within 1e-9 relative (wall times aside).
fn same(a: &Value, b: &Value, at: &str) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!(
                (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1e-300),
                "{at}: {x} != {y}"
            );
        }
        (Value::Object(x), Value::Object(y)) => {
            let kx: Vec<_> = x.keys().collect();
            let ky: Vec<_> = y.keys().collect();
            assert_eq!(kx, ky, "{at}: keys differ");
            // Wall times (`..._ms`) differ from run to run.
            for (k, v) in x.iter().filter(|(k, _)| !k.ends_with("_ms")) {
                same(v, &y[k], &format!("{at}.{k}"));
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}: lengths differ");
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                same(p, q, &format!("{at}[{i}]"));
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

/// A server on the shipped Spot in a fresh folder; the folder, the server and Spot's path.
fn spot_server() -> (tempfile::TempDir, Server, String) {
    let dir = tempfile::tempdir().unwrap();
    let spot = data("spot.stl").to_str().unwrap().to_string();
    let s = Server::start(dir.path(), &[&spot]);
    (dir, s, spot)
}

/// The server still answers a preview.
fn alive(s: &Server) {
    let a = s.post("/api/analyze", r#"{"height_mm": 50, "waterline_pct": 30}"#);
    assert_eq!(a.status, 200, "{}", a.text);
}

#[test]
fn analyze_equals_the_cli_for_each_pose() {
    let (_dir, s, spot) = spot_server();
    let spot = spot.as_str();
    let cases = [
        (
            r#"{"up": [1, 0, 0], "height_mm": 100, "waterline_pct": 40, "density_g_cm3": 0.63}"#,
            "--up 1,0,0 --height 100 --waterline 40% --density 0.63",
        ),
        (
            r#"{"rotate": [0, 90, 30], "scale": 2.5, "waterline_mm": 12.5, "fluid_density_g_cm3": 1.025}"#,
            "--rotate 0,90,30 --scale 2.5 --waterline 12.5 --fluid-density 1.025",
        ),
        (
            r#"{"up": [0, -1, 0.5], "density_g_cm3": 0.5}"#,
            "--up 0,-1,0.5 --density 0.5",
        ),
    ];
    for (body, flags) in cases {
        let a = s.post("/api/analyze", body);
        assert_eq!(a.status, 200, "{body}: {}", a.text);
        let mut args = vec!["analyze", spot, "--json"];
        args.extend(flags.split_whitespace());
        same(&a.json(), &cli_json(&args), body);
    }
    let m = s.get("/api/mesh").json();
    assert_eq!(m["name"], "spot");
    let tris = m["triangles"].as_array().unwrap().len();
    assert!(tris > 1000 && tris.is_multiple_of(3), "{tris}");
    assert_eq!(
        m["vertices"].as_array().unwrap().len() % 3,
        0,
        "flat x, y, z"
    );
    let axes = m["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["source"] == "principal_axis")
        .count();
    assert_eq!(
        axes, 6,
        "both senses of the three principal axes: {}",
        m["candidates"]
    );
    let page = s.get("/");
    assert_eq!(page.status, 200);
    for id in [
        "view",
        "waterline",
        "panel",
        "feasibility",
        "design-btn",
        "layers",
    ] {
        assert!(page.text.contains(&format!("id=\"{id}\"")), "#{id}");
    }
    assert_eq!(s.get("/app.js").status, 200);
}

#[test]
fn bad_requests_are_4xx_with_a_message_and_the_server_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let s = Server::start(
        dir.path(),
        &[data("spot.stl").to_str().unwrap(), "--max-upload", "1"],
    );
    let cases: &[(&str, &str, u16, &str)] = &[
        ("/api/analyze", r#"{"height_mm": NaN}"#, 400, "no NaN"),
        (
            "/api/analyze",
            r#"{"height_mm": "abc"}"#,
            400,
            "invalid type",
        ),
        ("/api/analyze", r#"{"height_mm": -3}"#, 400, "height_mm -3"),
        (
            "/api/analyze",
            r#"{"waterline_pct": 150}"#,
            400,
            "at most 100",
        ),
        (
            "/api/analyze",
            r#"{"mesh": "/etc/passwd"}"#,
            400,
            "unknown field `mesh`",
        ),
        (
            "/api/feasibility",
            r#"{"up": [1, 0, 0]}"#,
            400,
            "give waterline_pct",
        ),
        (
            "/api/design",
            r#"{"up": [0, 0, 0], "waterline_pct": 40}"#,
            400,
            "no direction",
        ),
        // A bad value whose text says "no design" is still a bad value, not an infeasible one.
        (
            "/api/feasibility",
            r#"{"waterline_pct": 40, "material": "no design"}"#,
            400,
            "no profile named 'no design'",
        ),
        ("/api/make", "{}", 409, "run Design first"),
        ("/api/send", r#"{"sheet": 1}"#, 409, "run Make first"),
        ("/api/nothing", "{}", 404, "the API is under /api/"),
    ];
    for (path, body, status, needle) in cases {
        let a = s.post(path, body);
        assert_eq!(a.status, *status, "{path} {body}: {}", a.text);
        let msg = a.json()["error"].as_str().unwrap().to_string();
        assert!(msg.contains(needle), "{path} {body}: {msg}");
        alive(&s);
    }
    // A path where a sheet number belongs opens nothing.
    for p in [
        "/api/sheet/../../etc/passwd",
        "/api/sheet/%2e%2e%2fpasswd.svg",
    ] {
        let host = s.url.trim_start_matches("http://").trim_end_matches('/');
        let a = s.raw(&format!(
            "GET {p} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"
        ));
        // 400 or 404 from the router, not the host check's 421.
        assert!(
            matches!(a.status, 400 | 404),
            "{p}: {} {}",
            a.status,
            a.text
        );
        assert!(!a.text.contains("root:"), "{p}: {}", a.text);
        alive(&s);
    }
    assert_eq!(s.get("/api/sheet/1.svg").status, 409);
    // Garbage is not a mesh: the reader's message, and the old mesh stays.
    let a = s.post_bytes("/api/upload", b"\x00\x01garbage\xff\xfe not a mesh at all");
    assert_eq!(a.status, 400, "{}", a.text);
    let msg = a.json()["error"].as_str().unwrap().to_string();
    assert!(msg.contains("not a mesh buoyant can use"), "{msg}");
    assert_eq!(s.get("/api/mesh").json()["name"], "spot");
    alive(&s);
    let big = vec![b'x'; 2 << 20];
    let a = s.post_bytes("/api/upload", &big);
    assert_eq!(a.status, 413, "{}", a.text);
    assert!(a.json()["error"].as_str().unwrap().contains("1 MiB"));
    alive(&s);
    // OBJ text is read as OBJ.
    let obj = "# a 10 mm cube\nv 0 0 0\nv 10 0 0\nv 10 10 0\nv 0 10 0\nv 0 0 10\nv 10 0 10\n\
               v 10 10 10\nv 0 10 10\nf 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 4 8 7 3\nf 1 5 8 4\n\
               f 2 3 7 6\n";
    let a = s.post_bytes("/api/upload", obj.as_bytes());
    assert_eq!(a.status, 200, "{}", a.text);
    assert!(
        a.json()["mesh"].as_str().unwrap().ends_with(".obj"),
        "{}",
        a.text
    );
    assert_eq!(
        s.get("/api/mesh").json()["triangles"]
            .as_array()
            .unwrap()
            .len(),
        36
    );
    // A good upload replaces the mesh; its file name is the server's.
    let cube = std::fs::read(data("cube_unit.stl")).unwrap();
    let a = s.post_bytes("/api/upload", &cube);
    assert_eq!(a.status, 200, "{}", a.text);
    let m = s.get("/api/mesh").json();
    assert!(m["name"].as_str().unwrap().starts_with("upload-"), "{m}");
    assert!(dir.path().join("uploads").read_dir().unwrap().count() >= 1);
}

/// Spot's scale for a volume of 3,700 cm3 (its file is in mm).
fn spot_scale_3700() -> f64 {
    let v = buoyant::mesh::load(&data("spot.stl"), &Default::default())
        .unwrap()
        .mesh
        .volume_and_centroid()
        .0;
    (3.7e6 / v).cbrt()
}

/// The middle of the longest interval of `ivs` ([[from_pct, to_pct], ...]), if any.
fn middle_of_longest(ivs: &Value) -> Option<f64> {
    ivs.as_array()?
        .iter()
        .map(|i| (i[0].as_f64().unwrap(), i[1].as_f64().unwrap()))
        .max_by(|a, b| (a.1 - a.0).total_cmp(&(b.1 - b.0)))
        .map(|(a, b)| ((a + b) / 2.0 / 5.0).round() * 5.0)
}

#[test]
fn feasibility_agrees_with_design_on_spot_on_its_side_at_3700_cm3() {
    let (dir, s, spot) = spot_server();
    let scale = spot_scale_3700();
    let pose = format!(r#""up": [1, 0, 0], "scale": {scale}"#);
    let sweep = s.post("/api/explore", &format!("{{{pose}}}"));
    assert_eq!(sweep.status, 200, "{}", sweep.text);
    let sweep = sweep.json();
    let cli_out = dir.path().join("explore");
    let mut args = vec!["explore", &spot, "--up", "1,0,0", "--json", "--out"];
    args.push(cli_out.to_str().unwrap());
    let scale_text = scale.to_string();
    args.extend(["--scale", &scale_text]);
    same(&sweep, &cli_json(&args), "explore");
    let ws = sweep["waterlines"].as_array().unwrap();
    assert_eq!(ws.len(), 19);
    // The ranking of up-directions equals `explore --orientations`.
    let ranked = s.post(
        "/api/orientations",
        &format!(r#"{{"scale": {scale}, "waterline_pct": 40, "orientations": 6}}"#),
    );
    assert_eq!(ranked.status, 200, "{}", ranked.text);
    let mut args = vec![
        "explore",
        &spot,
        "--orientations",
        "6",
        "--waterline",
        "40%",
    ];
    args.extend(["--json", "--scale", &scale_text, "--out"]);
    args.push(cli_out.to_str().unwrap());
    same(&ranked.json(), &cli_json(&args), "orientations");
    // One waterline in the middle of plywood's longest feasible interval, one where nothing
    // works or plywood alone does not (the sweep's lowest such waterline).
    // Plywood alone in the middle of its longest interval and at the lowest and highest
    // waterlines where it fails; bolts in the middle of theirs. Each `--load` as the CLI names it
    // with the verdict's key.
    let mut picks: Vec<(f64, &str, &str)> = Vec::new();
    for (kind, key) in [("none", "plywood"), ("bolts", "bolts")] {
        if let Some(p) = middle_of_longest(&sweep["intervals"][kind]) {
            picks.push((p, kind, key));
        }
    }
    let failing: Vec<f64> = ws
        .iter()
        .filter(|w| w["plywood"] == false)
        .map(|w| w["waterline_pct"].as_f64().unwrap().round())
        .collect();
    for p in [failing.first(), failing.last()].into_iter().flatten() {
        picks.push((*p, "none", "plywood"));
    }
    assert!(picks.len() >= 3, "{picks:?} from {}", sweep["intervals"]);
    for (pct, load, key) in picks {
        let v = s.post(
            "/api/feasibility",
            &format!(r#"{{{pose}, "waterline_pct": {pct}, "load": "{load}"}}"#),
        );
        assert_eq!(v.status, 200, "{}", v.text);
        let v = v.json();
        let out = dir.path().join(format!("design-{pct}-{load}"));
        let o = bin()
            .args(["design", &spot, "--up", "1,0,0", "--no-verify"])
            .args(["--load", load, "--scale", &scale.to_string()])
            .arg("--out")
            .arg(&out)
            .arg(format!("--waterline={pct}%"))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(
            v[key] == true,
            o.status.success(),
            "waterline {pct} % with --load {load}: the preview says {v}, design says {stderr}"
        );
        println!("waterline {pct} %, --load {load}: {key} {}", v[key]);
        let cmd = v["command"].as_str().unwrap();
        assert!(cmd.contains(&format!("--waterline {pct}%")), "{cmd}");
    }
}

#[test]
fn concurrent_previews_are_answered_or_superseded() {
    let (_dir, s, _) = spot_server();
    let s = std::sync::Arc::new(s);
    let answers: Vec<(u16, Value)> = std::thread::scope(|scope| {
        let hs: Vec<_> = (0..8)
            .map(|i| {
                let s = s.clone();
                scope.spawn(move || {
                    let body = format!(
                        r#"{{"up": [1, 0, 0], "height_mm": 100, "waterline_pct": {}}}"#,
                        30 + i
                    );
                    let a = s.post(
                        if i % 2 == 0 {
                            "/api/feasibility"
                        } else {
                            "/api/analyze"
                        },
                        &body,
                    );
                    (a.status, a.json())
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (status, v) in &answers {
        match status {
            200 => {}
            409 => assert!(v["error"].as_str().unwrap().contains("superseded"), "{v}"),
            _ => panic!("{status}: {v}"),
        }
    }
    assert!(answers.iter().any(|(st, _)| *st == 200), "none answered");
    alive(&s);
}

#[test]
fn the_latest_preview_is_always_answered_and_each_answer_is_its_own() {
    let (_dir, s, _) = spot_server();
    let s = std::sync::Arc::new(s);
    // A drag: each request a new pose, sent 40 ms after the one before, so they arrive in order.
    let n = 6;
    let answers: Vec<(u16, Value)> = std::thread::scope(|scope| {
        let hs: Vec<_> = (0..n)
            .map(|i| {
                let s = s.clone();
                scope.spawn(move || {
                    std::thread::sleep(Duration::from_millis(40 * i as u64));
                    let body = format!(
                        r#"{{"up": [1, {}, 0], "height_mm": 100, "waterline_pct": {}}}"#,
                        0.02 * i as f64,
                        35 + i
                    );
                    let a = s.post("/api/feasibility", &body);
                    (a.status, a.json())
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (i, (status, v)) in answers.iter().enumerate() {
        match status {
            // An answer is for its own request, never a neighbour's.
            200 => assert_eq!(
                v["waterline_pct"].as_f64().unwrap().round(),
                (35 + i) as f64,
                "{v}"
            ),
            409 => assert!(i + 1 < n, "the latest request was superseded: {v}"),
            _ => panic!("{status}: {v}"),
        }
    }
    assert_eq!(answers[n - 1].0, 200, "the latest request is answered");
}

#[test]
fn two_pages_dragging_at_once_each_get_their_latest_answered() {
    let (_dir, s, _) = spot_server();
    let s = std::sync::Arc::new(s);
    // Two tabs dragging at once, their requests interleaved 40 ms apart (a0, b0, a1, b1, ...):
    // each tab's older requests may give way to its newer ones, never to the other tab's.
    let n = 3;
    let answers: Vec<(usize, usize, u16, Value)> = std::thread::scope(|scope| {
        let hs: Vec<_> = (0..2 * n)
            .map(|k| {
                let s = s.clone();
                let (tab, i) = (k % 2, k / 2);
                scope.spawn(move || {
                    std::thread::sleep(Duration::from_millis(40 * k as u64));
                    let up = if tab == 0 {
                        "[1, {d}, 0]"
                    } else {
                        "[0, 1, {d}]"
                    };
                    let up = up.replace("{d}", &(0.02 * i as f64).to_string());
                    let pct = 30 + 10 * tab + i;
                    let body =
                        format!(r#"{{"up": {up}, "height_mm": 100, "waterline_pct": {pct}}}"#);
                    let a = s.post_as(["tab-a", "tab-b"][tab], "/api/feasibility", &body);
                    (tab, i, a.status, a.json())
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (tab, i, status, v) in &answers {
        match status {
            200 => assert_eq!(
                v["waterline_pct"].as_f64().unwrap().round(),
                (30 + 10 * tab + i) as f64,
                "tab {tab} request {i}: {v}"
            ),
            409 => assert!(i + 1 < n, "tab {tab}'s latest was superseded: {v}"),
            _ => panic!("tab {tab} request {i}: {status}: {v}"),
        }
    }
    // A client id is a short plain word; a bad one is refused and says so.
    let a = s.post_as("no spaces", "/api/analyze", "{}");
    assert_eq!(a.status, 400, "{}", a.text);
    assert!(a.text.contains("X-Buoyant-Client"), "{}", a.text);
    alive(&s);
}

#[test]
fn only_the_latest_finished_jobs_and_uploads_are_kept() {
    let dir = tempfile::tempdir().unwrap();
    let s = Server::start(dir.path(), &[data("cube_unit.stl").to_str().unwrap()]);
    let cube = std::fs::read(data("cube_unit.stl")).unwrap();
    for _ in 0..7 {
        assert_eq!(s.post_bytes("/api/upload", &cube).status, 200);
    }
    let mut kept: Vec<String> = std::fs::read_dir(dir.path().join("uploads"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    kept.sort();
    let want: Vec<String> = (3..=7).map(|n| format!("upload-{n}.stl")).collect();
    assert_eq!(kept, want, "the current upload and the 4 before it");
    assert_eq!(s.get("/api/mesh").json()["name"], "upload-7");
    // Jobs that fail at once (no such material): 34 of them, more than the 32 kept.
    let body = r#"{"waterline_pct": 40, "material": "no-such-sheet"}"#;
    let ids: Vec<Value> = (0..34)
        .map(|_| {
            let id = s.post("/api/design", body).json()["job"].clone();
            assert_eq!(s.wait_job(&id, Duration::from_secs(60))["state"], "failed");
            id
        })
        .collect();
    for id in &ids[..2] {
        let a = s.get(&format!("/api/job/{id}"));
        assert_eq!(a.status, 404, "{}", a.text);
        assert!(a.text.contains("forgotten"), "{}", a.text);
        assert_eq!(s.post(&format!("/api/job/{id}/cancel"), "").status, 404);
    }
    for id in &ids[2..] {
        assert_eq!(s.get(&format!("/api/job/{id}")).status, 200, "job {id}");
    }
    let a = s.get("/api/job/999");
    assert_eq!(a.status, 404);
    assert!(a.text.contains("no job 999"), "{}", a.text);
}

#[test]
fn design_make_and_send_run_as_jobs() {
    let (dir, s, spot) = spot_server();
    let spot = spot.as_str();
    let long = Duration::from_secs(900);
    // Too low a waterline for plywood alone: the job fails with the library's explanation.
    let a = s.post(
        "/api/design",
        r#"{"up": [1, 0, 0], "height_mm": 100, "waterline_pct": 3}"#,
    );
    assert_eq!(a.status, 200, "{}", a.text);
    let j = s.wait_job(&a.json()["job"], long);
    assert_eq!(j["state"], "failed", "{j}");
    assert_eq!(j["status"], 422, "{j}");
    assert!(j["error"].as_str().unwrap().contains("no design"), "{j}");
    alive(&s);
    let body = r#"{"up": [1, 0, 0], "height_mm": 100, "waterline_pct": 40}"#;
    let j = s.wait_job(&s.post("/api/design", body).json()["job"], long);
    assert_eq!(j["state"], "done", "{j}");
    let r = &j["result"];
    let cli_out = dir.path().join("cli");
    let mut args = vec!["design", spot, "--json", "--no-verify", "--out"];
    args.push(cli_out.to_str().unwrap());
    args.extend("--up 1,0,0 --height 100 --waterline 40%".split_whitespace());
    let cli = cli_json(&args);
    same(&r["summary"], &cli, "summary");
    assert!(
        r["verdict"].as_str().unwrap().starts_with("verify:"),
        "{}",
        r["verdict"]
    );
    let layers = r["layers"].as_array().unwrap();
    assert_eq!(layers.len() as u64, cli["layers"].as_u64().unwrap());
    let drawn = layers
        .iter()
        .filter(|l| !l["outline"].as_array().unwrap().is_empty())
        .count();
    assert!(
        drawn > layers.len() / 2,
        "{drawn} of {} layers",
        layers.len()
    );
    assert!(
        r["verify"]["gz_least_stable"]["points"]
            .as_array()
            .unwrap()
            .len()
            > 10
    );
    assert!(
        r["command"]
            .as_str()
            .unwrap()
            .contains("--up 1,0,0 --height 100 --waterline 40%")
    );
    assert!(dir.path().join("design.json").exists());

    let j = s.wait_job(
        &s.post("/api/make", r#"{"time_budget_s": 2}"#).json()["job"],
        long,
    );
    assert_eq!(j["state"], "done", "{j}");
    let sheets = j["result"]["summary"]["sheets"].as_u64().unwrap();
    assert!(sheets >= 1);
    assert_eq!(
        j["result"]["sheets"].as_array().unwrap().len() as u64,
        sheets
    );
    let svg = s.get("/api/sheet/1.svg");
    assert_eq!(svg.status, 200);
    assert!(
        svg.text.contains("<svg"),
        "{}",
        &svg.text[..200.min(svg.text.len())]
    );
    assert_eq!(s.get(&format!("/api/sheet/{}.svg", sheets + 1)).status, 404);

    let id = s
        .post("/api/send", r#"{"sheet": 1, "speedup": 1000}"#)
        .json()["job"]
        .clone();
    let j = s.wait_job(&id, long);
    assert_eq!(j["state"], "done", "{j}");
    let p = &j["progress"];
    assert!(
        p["total"].as_u64().unwrap() > 100 && p["done"] == p["total"],
        "{p}"
    );
    assert!(j["result"]["lines_acked"].as_u64().unwrap() > 100, "{j}");
    assert_eq!(j["result"]["sim"]["laser_on_at_end"], false);
    // A send cancelled at once stops safely.
    let id = s.post("/api/send", r#"{"sheet": 1, "speedup": 1}"#).json()["job"].clone();
    assert_eq!(s.post(&format!("/api/job/{id}/cancel"), "").status, 200);
    assert_eq!(s.wait_job(&id, long)["state"], "cancelled");
    assert_eq!(s.post("/api/send", r#"{"sheet": 99}"#).status, 400);
    alive(&s);
}

/// `buoyant ui ARGS --port 0 --out DIR` with stdout and stderr piped, and its first line; the
/// child is guarded from the start, so a failed check anywhere after kills it.
fn spawn_ui(args: &[&str], dir: &std::path::Path) -> (KillOnDrop, String) {
    let mut child = KillOnDrop(
        bin()
            .arg("ui")
            .args(args)
            .args(["--port", "0", "--out"])
            .arg(dir)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let mut first = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.0.stdout.as_mut().unwrap()),
        &mut first,
    )
    .unwrap();
    (child, first)
}

#[test]
fn ctrl_c_stops_the_server_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let (mut child, first) = spawn_ui(&[], dir.path());
    assert!(
        first.starts_with("buoyant ui: http://127.0.0.1:"),
        "{first}"
    );
    let pid = child.0.id().to_string();
    assert!(
        bin_kill(&pid),
        "could not send SIGINT to the server (pid {pid})"
    );
    let t = std::time::Instant::now();
    loop {
        // Once reaped here, the guard's kill on drop is a no-op (the handle knows it exited).
        if let Some(st) = child.0.try_wait().unwrap() {
            assert!(st.success(), "exit status {st}");
            break;
        }
        assert!(t.elapsed() < Duration::from_secs(10), "still running");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn listening_beyond_loopback_warns() {
    let dir = tempfile::tempdir().unwrap();
    let (mut child, first) = spawn_ui(&["--listen", "0.0.0.0"], dir.path());
    let _ = child.0.kill();
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.0.stderr.take().unwrap(), &mut err).unwrap();
    assert!(first.starts_with("buoyant ui: http://0.0.0.0:"), "{first}");
    assert!(
        err.contains("warning: --listen 0.0.0.0 is not loopback"),
        "{err}"
    );
}

/// `kill -INT pid`.
fn bin_kill(pid: &str) -> bool {
    std::process::Command::new("kill")
        .args(["-INT", pid])
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn other_sites_cannot_use_the_server() {
    let (dir, s, _) = spot_server();
    let host = s
        .url
        .trim_start_matches("http://")
        .trim_end_matches('/')
        .to_string();
    let port = host.rsplit(':').next().unwrap().to_string();
    // DNS rebinding: a foreign name pointed at 127.0.0.1 must not read the model.
    let a = s.raw(&format!(
        "GET /api/mesh HTTP/1.1\r\nHost: evil.example:{port}\r\nConnection: close\r\n\r\n"
    ));
    assert_eq!(a.status, 421, "{}", a.text);
    assert!(!a.text.contains("vertices"), "{}", a.text);
    // A foreign page posting (browsers send its Origin even in no-cors mode): no upload, no job.
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    let a = s.raw(&format!(
        "POST /api/upload HTTP/1.1\r\nHost: {host}\r\nOrigin: http://evil.example\r\n\
         Content-Type: text/plain\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{obj}",
        obj.len()
    ));
    assert_eq!(a.status, 403, "{}", a.text);
    let uploads = dir.path().join("uploads");
    let n = std::fs::read_dir(&uploads).map_or(0, |d| d.count());
    assert_eq!(n, 0, "a refused upload wrote a file");
    assert_eq!(s.get("/api/mesh").json()["name"], "spot");
    let body = r#"{"up":[1,0,0],"height_mm":100,"waterline_pct":40}"#;
    let a = s.raw(&format!(
        "POST /api/design HTTP/1.1\r\nHost: {host}\r\nOrigin: http://evil.example\r\n\
         Content-Type: text/plain\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    ));
    assert_eq!(a.status, 403, "{}", a.text);
    // The page's own origin is served.
    let body = r#"{"up":[1,0,0],"height_mm":100,"waterline_pct":40}"#;
    let a = s.raw(&format!(
        "POST /api/analyze HTTP/1.1\r\nHost: {host}\r\nOrigin: http://{host}\r\n\
         Content-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    ));
    assert_eq!(a.status, 200, "{}", a.text);
    alive(&s);
}

#[test]
fn a_model_too_big_for_a_live_preview_is_refused_at_once() {
    let (_dir, s, _) = spot_server();
    let t = std::time::Instant::now();
    let a = s.post(
        "/api/feasibility",
        r#"{"up":[0,1,0],"height_mm":1500,"waterline_pct":40}"#,
    );
    assert_eq!(a.status, 422, "{}", a.text);
    let msg = a.json()["error"].as_str().unwrap().to_string();
    assert!(msg.contains("too big for a live preview"), "{msg}");
    assert!(t.elapsed().as_secs_f64() < 10.0, "{:?}", t.elapsed());
    // The next, ordinary preview is answered.
    let a = s.post(
        "/api/feasibility",
        r#"{"up":[1,0,0],"height_mm":100,"waterline_pct":40}"#,
    );
    assert_eq!(a.status, 200, "{}", a.text);
    assert_eq!(a.json()["plywood"], true, "{}", a.text);
}

/// A `/proc/PID/status` field in KiB (`VmRSS`, `VmHWM`).
fn proc_kib(pid: u32, field: &str) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    status
        .lines()
        .find_map(|l| l.strip_prefix(field)?.strip_prefix(':'))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or_else(|| panic!("no {field} in {status}"))
}

#[test]
fn oversized_requests_are_refused_from_their_head() {
    let dir = tempfile::tempdir().unwrap();
    let spot = data("spot.stl");
    let s = Server::start(dir.path(), &[spot.to_str().unwrap(), "--max-upload", "1"]);
    let host = s.host();
    // A Content-Length beyond the limit is answered 413 from the head alone: the body it
    // announces is never waited for nor allocated.
    for (path, length, limit) in [
        ("/api/analyze", 100_000_000_000u64, "1 MiB"),
        ("/api/upload", 100_000_000_000, "1 MiB"),
        ("/api/upload", 10_737_418_240, "1 MiB"),
    ] {
        let t = std::time::Instant::now();
        let a = s.raw(&format!(
            "POST {path} HTTP/1.1\r\nHost: {host}\r\nContent-Length: {length}\r\n\r\n{{}}"
        ));
        assert_eq!(a.status, 413, "{path} {length}: {}", a.text);
        let msg = a.json()["error"].as_str().unwrap().to_string();
        assert!(msg.contains(limit) && msg.contains("GiB"), "{msg}");
        assert!(t.elapsed().as_secs_f64() < 5.0, "{:?}", t.elapsed());
        alive(&s);
    }
    // A chunked body cannot be sized before reading: refused, not read.
    let a = s.raw(&format!(
        "POST /api/analyze HTTP/1.1\r\nHost: {host}\r\nTransfer-Encoding: chunked\r\n\r\n2\r\n{{}}\r\n0\r\n\r\n"
    ));
    assert_eq!(a.status, 411, "{}", a.text);
    // Headers over the 64 KiB cap: 431.
    let a = s.raw(&format!(
        "GET /api/mesh HTTP/1.1\r\nHost: {host}\r\nX-Big: {}\r\n\r\n",
        "a".repeat(100 << 10)
    ));
    assert_eq!(a.status, 431, "{}", a.text);
    assert!(a.text.contains("64 KiB"), "{}", a.text);
    alive(&s);
    // A 100 MB header streamed at the server does not grow it: it stops reading at the cap.
    let hwm = proc_kib(s.pid(), "VmHWM");
    {
        use std::io::Write;
        let mut c = std::net::TcpStream::connect(&host).unwrap();
        let _ = c.write_all(format!("GET / HTTP/1.1\r\nHost: {host}\r\nX-Big: ").as_bytes());
        let chunk = vec![b'a'; 1 << 20];
        for _ in 0..100 {
            if c.write_all(&chunk).is_err() {
                break;
            }
        }
    }
    alive(&s);
    let grown_mib = (proc_kib(s.pid(), "VmHWM") - hwm) as f64 / 1024.0;
    assert!(grown_mib < 16.0, "the server grew by {grown_mib:.1} MiB");
}
