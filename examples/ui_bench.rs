//! Preview latency of `buoyant ui` over HTTP without a browser: Spot on its side at 3,700 cm3,
//! 10 waterline changes and 10 pose changes, each timed from the request to the feasibility
//! answer (and the analysis beside it); then one explore sweep. Run with
//! `cargo run --release --example ui_bench`.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let spot = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/spot.stl");
    let out = tempfile::tempdir().unwrap();
    // A free port for the in-process server (released just before it binds again).
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let stop = Arc::new(AtomicBool::new(false));
    let opts = buoyant::ui::UiOptions {
        mesh: Some(spot.clone()),
        out: out.path().to_path_buf(),
        listen: "127.0.0.1".parse().unwrap(),
        port,
        max_upload_bytes: buoyant::ui::DEFAULT_MAX_UPLOAD_BYTES,
        load: Default::default(),
        stop: stop.clone(),
    };
    let server = std::thread::spawn(move || buoyant::ui::serve(opts));
    let base = format!("http://127.0.0.1:{port}");
    let agent: ureq::Agent = ureq::Agent::config_builder()
        .http_status_as_error(false)
        .build()
        .into();
    let t = Instant::now();
    while agent.get(format!("{base}/api/mesh")).call().is_err() {
        assert!(t.elapsed() < Duration::from_secs(30), "server not up");
        std::thread::sleep(Duration::from_millis(20));
    }
    let v = buoyant::mesh::load(&spot, &Default::default())
        .unwrap()
        .mesh
        .volume_and_centroid()
        .0;
    let scale = (3.7e6 / v).cbrt();
    let post = |path: &str, body: String| -> (f64, serde_json::Value) {
        let t = Instant::now();
        let mut r = agent
            .post(format!("{base}{path}"))
            .send(body.as_str())
            .unwrap();
        let status = r.status().as_u16();
        let v: serde_json::Value = r.body_mut().read_json().unwrap();
        let ms = t.elapsed().as_secs_f64() * 1e3;
        // A library error is an answer too (the page shows it): timed, and said.
        if status != 200 {
            println!("  {path} answered {status} in {ms:.0} ms: {}", v["error"]);
        }
        (ms, v)
    };
    let body = |up: [f64; 3], pct: f64| {
        format!(
            r#"{{"up": [{}, {}, {}], "scale": {scale}, "waterline_pct": {pct}}}"#,
            up[0], up[1], up[2]
        )
    };
    // The first pose prepares its explorer: reported apart.
    let (first, _) = post("/api/feasibility", body([1.0, 0.0, 0.0], 40.0));
    println!("first feasibility (prepares the pose): {first:.0} ms");
    let (mut wl, mut pose, mut an) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..10 {
        let up = [1.0, 0.05 * i as f64, 0.0];
        let (ms, v) = post("/api/feasibility", body(up, 30.0 + 3.0 * i as f64));
        wl.push(ms);
        let (a, _) = post("/api/analyze", body(up, 30.0 + 3.0 * i as f64));
        an.push(a);
        let (ms2, _) = post(
            "/api/feasibility",
            body([1.0, 0.05 * (i + 1) as f64, 0.0], 40.0),
        );
        pose.push(ms2);
        println!(
            "  change {i}: waterline {ms:.0} ms ({}), pose {ms2:.0} ms, analyze {a:.0} ms",
            if v["plywood"] == true {
                "plywood"
            } else {
                "not plywood"
            }
        );
    }
    let all: Vec<f64> = wl.iter().chain(&pose).copied().collect();
    println!(
        "feasibility, median over 20 changes: {:.0} ms (waterline changes {:.0} ms, pose changes {:.0} ms); analyze {:.0} ms",
        median(all),
        median(wl),
        median(pose),
        median(an)
    );
    let (ms, r) = post(
        "/api/explore",
        body([1.0, 0.0, 0.0], 40.0).replace(r#", "waterline_pct": 40"#, ""),
    );
    println!(
        "explore sweep over HTTP: {ms:.0} ms ({} waterlines, {} ms inside)",
        r["waterlines"].as_array().map_or(0, |w| w.len()),
        r["wall_ms"]
    );
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    server.join().unwrap().unwrap();
}
