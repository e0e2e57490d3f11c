//! The page in a real browser: headless Chromium driven over WebDriver (chromedriver) against the
//! real `buoyant ui`. The model renders, a click lays a face down, the waterline slider updates
//! the panel within 1 s, the preview latency over 20 changes is measured, Design shows the layer
//! stack, Make the sheets and Send the simulator's progress. Screenshots of
//! each step go to `target/ui-browser/`. Skips (with a message) only when no browser can be had.

mod ui_common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use ui_common::{KillOnDrop, Server, data};

const CHROMIUM: &str = "/usr/bin/chromium";
const CHROMEDRIVER: &str = "/usr/bin/chromedriver";

/// chromedriver and one browser session; both end on drop.
struct Browser {
    /// Killed when the browser drops, after the session is closed.
    _driver: KillOnDrop,
    base: String,
    session: String,
    agent: ureq::Agent,
    _profile: tempfile::TempDir,
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self
            .agent
            .delete(format!("{}/session/{}", self.base, self.session))
            .call();
        // The driver is killed when its guard drops, after this.
    }
}

/// Whether chromium and chromedriver are there, installing them once with apt-get when root.
fn have_browser() -> bool {
    let present = || Path::new(CHROMIUM).exists() && Path::new(CHROMEDRIVER).exists();
    if present() {
        return true;
    }
    let root = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| o.stdout.trim_ascii() == b"0");
    if root {
        // A fresh machine's package lists are empty: update first.
        for args in [
            &["update", "-q"][..],
            &["install", "-y", "-q", "chromium", "chromium-driver"],
        ] {
            let _ = Command::new("apt-get")
                .args(args)
                .env("DEBIAN_FRONTEND", "noninteractive")
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status();
        }
    }
    present()
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

impl Browser {
    fn start() -> Browser {
        let port = free_port();
        let mut driver = KillOnDrop(
            Command::new(CHROMEDRIVER)
                .arg(format!("--port={port}"))
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .expect("start chromedriver"),
        );
        let base = format!("http://127.0.0.1:{port}");
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_global(Some(Duration::from_secs(120)))
            .build()
            .into();
        let t = Instant::now();
        while agent.get(format!("{base}/status")).call().is_err() {
            // A driver that exited (its port taken between free_port and its start) says so.
            let gone = driver.0.try_wait().ok().flatten();
            assert!(gone.is_none(), "chromedriver exited: {gone:?}");
            assert!(t.elapsed() < Duration::from_secs(20), "chromedriver not up");
            std::thread::sleep(Duration::from_millis(100));
        }
        let profile = tempfile::tempdir().unwrap();
        let args = [
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--use-gl=angle",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--window-size=1400,1000",
            &format!("--user-data-dir={}", profile.path().display()),
        ];
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {"binary": CHROMIUM, "args": args},
        }}});
        let mut r = agent
            .post(format!("{base}/session"))
            .send_json(&caps)
            .expect("new session");
        let v: Value = r.body_mut().read_json().unwrap();
        let session = v["value"]["sessionId"]
            .as_str()
            .unwrap_or_else(|| panic!("no session: {v}"))
            .to_string();
        Browser {
            _driver: driver,
            base,
            session,
            agent,
            _profile: profile,
        }
    }

    fn cmd(&self, method: &str, path: &str, body: Value) -> Value {
        let url = format!("{}/session/{}{path}", self.base, self.session);
        let r = match method {
            "GET" => self.agent.get(&url).call(),
            _ => self.agent.post(&url).send_json(&body),
        };
        let mut r = r.expect("chromedriver answers");
        let v: Value = r
            .body_mut()
            .with_config()
            .limit(64 << 20)
            .read_json()
            .unwrap();
        assert!(
            v["value"].get("error").is_none(),
            "{method} {path}: {}",
            v["value"]
        );
        v["value"].clone()
    }

    /// Run `script` (a function body; `return` gives the value) in the page.
    fn js(&self, script: &str) -> Value {
        self.cmd(
            "POST",
            "/execute/sync",
            json!({"script": script, "args": []}),
        )
    }

    /// Poll `script` until it returns something truthy, at most `limit`; returns it.
    fn wait_for(&self, script: &str, limit: Duration, what: &str) -> Value {
        let t = Instant::now();
        loop {
            let v = self.js(script);
            if !(v.is_null() || v == false || v == "" || v == 0) {
                return v;
            }
            let err = self.js("return document.getElementById('error').textContent");
            assert!(
                t.elapsed() < limit,
                "{what}: not within {limit:?} (page error box: {err})"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn screenshot(&self, dir: &Path, name: &str) {
        let b64 = self.cmd("GET", "/screenshot", Value::Null);
        let png = base64_decode(b64.as_str().unwrap());
        assert!(png.starts_with(b"\x89PNG"), "{name}: not a PNG");
        std::fs::write(dir.join(name), png).unwrap();
    }
}

/// Standard base64 (what WebDriver screenshots are).
fn base64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        _ => 63,
    };
    let digits: Vec<u8> = s
        .bytes()
        .filter(|c| c.is_ascii_alphanumeric() || *c == b'+' || *c == b'/')
        .map(val)
        .collect();
    let mut out = Vec::with_capacity(digits.len() * 3 / 4);
    for chunk in digits.chunks(4) {
        let n = chunk
            .iter()
            .enumerate()
            .fold(0u32, |a, (i, d)| a | (*d as u32) << (18 - 6 * i));
        let bytes = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
        out.extend_from_slice(&bytes[..chunk.len().saturating_sub(1)]);
    }
    out
}

fn shots_dir() -> PathBuf {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/ui-browser");
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Change the page (a waterline or an `--up`), then wait for the feasibility answer to it; the
/// page's own measure (change to updated feasibility, ms).
fn change_and_wait(b: &Browser, script: &str) -> f64 {
    let before = b
        .js("return window.buoyantFeasibilityMs.length")
        .as_u64()
        .unwrap();
    b.js(script);
    let n = format!(
        "return window.buoyantFeasibilityMs.length > {before} && window.buoyantLastFeasibilityMs"
    );
    // A bound against a hang, not a speed check: a "no" that explore confirms at design's 2 mm
    // pixels can take minutes beside a CPU-bound process (speed is measured and printed).
    b.wait_for(&n, Duration::from_secs(600), "a feasibility answer")
        .as_f64()
        .unwrap()
}

// Long because: one browser session walks the page step by step; each step's checks read in order.
/// `n` waterline changes (from `pct0` % in steps of 3) and `n` pose changes (up tilted by
/// multiples of `tilt`), alternating: each one's time to its drawn feasibility (ms).
fn latency_series(b: &Browser, n: usize, pct0: f64, tilt: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut wl, mut pose) = (Vec::new(), Vec::new());
    for i in 0..n {
        let pct = pct0 + 3.0 * i as f64;
        wl.push(change_and_wait(
            b,
            &format!("const w = document.getElementById('waterline'); w.value = {pct}; w.dispatchEvent(new Event('input'));"),
        ));
        let t = tilt * (i + 1) as f64;
        pose.push(change_and_wait(
            b,
            &format!("document.getElementById('up').value = '1,{t},0'; document.getElementById('up-btn').click();"),
        ));
    }
    (wl, pose)
}

#[test]
fn the_page_renders_previews_and_designs_in_a_real_browser() {
    if !have_browser() {
        let msg = format!(
            "SKIP ui_browser: no {CHROMIUM} / {CHROMEDRIVER} and apt-get could not install them\n"
        );
        // .ci/run installs the browser first: there a missing browser is a failure, not a skip.
        assert!(
            std::env::var_os("BUOYANT_REQUIRE_BROWSER").is_none(),
            "{msg}"
        );
        // Straight to the process's stderr: the test harness captures println!, so the skip
        // would not show.
        use std::io::Write;
        let _ = std::io::stderr().write_all(msg.as_bytes());
        return;
    }
    let shots = shots_dir();
    println!("screenshots in {}", shots.display());
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(dir.path(), &[data("spot.stl").to_str().unwrap()]);
    let b = Browser::start();
    let url = format!("{}?up=1,0,0&volume=3700&waterline=40", server.url);
    b.cmd("POST", "/url", json!({ "url": url }));
    b.wait_for(
        "return window.buoyantView && window.buoyantView.count > 0",
        Duration::from_secs(30),
        "the mesh in the view",
    );
    let painted = b
        .js("return window.buoyantView.paintedPixels()")
        .as_u64()
        .unwrap();
    assert!(painted > 500, "only {painted} painted pixels");
    b.wait_for(
        "return document.getElementById('panel').textContent.includes('displaced volume')",
        Duration::from_secs(120),
        "the first analysis",
    );
    b.screenshot(&shots, "1-loaded.png");

    // The ranking of up-directions: buttons, best first.
    b.js("document.getElementById('rank-btn').click()");
    let ranked = b.wait_for(
        "return document.querySelectorAll('#ranking button').length",
        Duration::from_secs(300),
        "the ranking of up-directions",
    );
    assert_eq!(ranked, 8, "ranked up-directions");

    // "Lay this face down": a click on the model in face mode sets up = -normal of the face hit.
    let up = b.js(
        "document.querySelector('input[name=mode][value=face]').checked = true; \
         const c = document.getElementById('view'), r = c.getBoundingClientRect(); \
         const at = { clientX: r.left + r.width / 2, clientY: r.top + r.height / 2, pointerId: 1, bubbles: true }; \
         c.dispatchEvent(new PointerEvent('pointerdown', at)); \
         c.dispatchEvent(new PointerEvent('pointerup', at)); \
         document.querySelector('input[name=mode][value=orbit]').checked = true; \
         return document.getElementById('up').value",
    );
    assert_ne!(
        up, "1,0,0",
        "a click on the model's middle lays a face down"
    );
    println!("the face under the middle of the view gives --up {up}");
    change_and_wait(
        &b,
        "document.getElementById('up').value = '1,0,0'; document.getElementById('up-btn').click();",
    );

    // The slider: every panel whose answer is out of date says so at once, and the panel
    // follows within a second.
    let before = b.js("return document.getElementById('panel').textContent");
    let marked = b.js(
        "const w = document.getElementById('waterline'); w.value = 55; w.dispatchEvent(new Event('input')); \
         return ['panel', 'feasibility', 'command'].map((id) => document.getElementById(id).classList.contains('computing'))",
    );
    assert_eq!(
        marked,
        json!([true, true, true]),
        "panels not marked out of date"
    );
    let t = Instant::now();
    b.wait_for(
        &format!(
            "return document.getElementById('panel').textContent !== {}",
            before
        ),
        Duration::from_secs(1),
        "the panel after moving the waterline",
    );
    println!(
        "panel updated {:.0} ms after the slider moved",
        t.elapsed().as_secs_f64() * 1e3
    );
    b.screenshot(&shots, "2-waterline.png");
    b.wait_for(
        "return !document.getElementById('feasibility').classList.contains('computing')",
        Duration::from_secs(120),
        "the feasibility after moving the waterline",
    );
    // No request for a favicon (a 404 in the server's log and the browser's console).
    assert_eq!(
        b.js("return document.querySelector('link[rel=icon]').getAttribute('href')"),
        json!("data:,")
    );

    // Preview latency: 10 waterline changes and 10 pose changes.
    let (wl, pose) = latency_series(&b, 10, 30.0, 0.05);
    let all: Vec<f64> = wl.iter().chain(&pose).copied().collect();
    println!(
        "preview latency (change to updated feasibility, Spot at 3,700 cm3): median {:.0} ms over 20 changes; waterline changes {:.0} ms, pose changes {:.0} ms",
        median(all),
        median(wl),
        median(pose)
    );

    // The same under a second CPU-bound process (a shell spinning), as on a machine doing other
    // work: figures printed for the README, not asserted (speed is a benchmark's business).
    {
        let _hog = KillOnDrop(
            Command::new("sh")
                .args(["-c", "while :; do :; done"])
                .spawn()
                .expect("start a CPU-bound process"),
        );
        let (wl, pose) = latency_series(&b, 5, 33.0, 0.07);
        let worst = wl.iter().chain(&pose).copied().fold(0.0, f64::max);
        println!(
            "preview latency under a second CPU-bound process: waterline changes {:.0} ms, pose changes {:.0} ms (median of 5 each), worst {worst:.0} ms",
            median(wl),
            median(pose)
        );
    }

    // Design: the layer stack, the verdict and the GZ curve, on its side at 40 %.
    change_and_wait(
        &b,
        "const w = document.getElementById('waterline'); w.value = 40; w.dispatchEvent(new Event('input'));",
    );
    change_and_wait(
        &b,
        "document.getElementById('up').value = '1,0,0'; document.getElementById('up-btn').click();",
    );
    let feas = b.js("return document.getElementById('feasibility').textContent");
    assert!(feas.as_str().unwrap().contains("mm pixels"), "{feas}");
    let bar = b.wait_for(
        "return document.querySelectorAll('#bar .cell').length",
        Duration::from_secs(120),
        "the feasibility bar",
    );
    assert_eq!(bar, 19, "cells of the sweep");
    // Between two cells (42.5 %) one is marked as the slider's.
    let here = b.js(
        "const w = document.getElementById('waterline'); w.value = 42.5; w.dispatchEvent(new Event('input')); \
         return [...document.querySelectorAll('#bar .cell.here')].map((c) => +c.dataset.pct)",
    );
    assert_eq!(here.as_array().map(Vec::len), Some(1), "{here}");
    change_and_wait(
        &b,
        "const w = document.getElementById('waterline'); w.value = 40; w.dispatchEvent(new Event('input'));",
    );
    b.screenshot(&shots, "3-previews.png");
    b.js("document.getElementById('design-btn').click()");
    let layers = b.wait_for(
        "return document.querySelectorAll('#layers figure.layer svg path').length",
        Duration::from_secs(900),
        "the layer stack after Design",
    );
    assert!(layers.as_u64().unwrap() > 20, "{layers}");
    let cmd = b.js("return document.getElementById('command').textContent");
    assert!(cmd.as_str().unwrap().contains("--up 1,0,0"), "{cmd}");
    // The mesh is asked at its own volume: no --scale 0.99999... on the command line.
    assert!(!cmd.as_str().unwrap().contains("--scale 0.9999"), "{cmd}");
    let summary = b.js("return document.getElementById('design-summary').textContent");
    assert!(summary.as_str().unwrap().contains("layers ("), "{summary}");
    // Each layer in its own box at one scale: the largest 110 px across, smaller ones smaller.
    let widths = b.js(
        "return [...document.querySelectorAll('#layers figure.layer svg')].map((s) => Math.max(+s.getAttribute('width'), +s.getAttribute('height')))",
    );
    let widths: Vec<f64> = widths
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_f64().unwrap())
        .collect();
    let (lo, hi) = widths
        .iter()
        .fold((f64::MAX, 0.0f64), |(a, b), &w| (a.min(w), b.max(w)));
    assert!((hi - 110.0).abs() <= 1.0 && lo < 0.8 * hi, "{widths:?}");
    b.js("document.getElementById('verdict').scrollIntoView()");
    b.screenshot(&shots, "4-design.png");

    // Make: every sheet's SVG on the page with the summary; Send: the simulator's progress.
    b.js("document.getElementById('make-btn').click()");
    let loaded = "const imgs = [...document.querySelectorAll('#sheets img')]; \
                  return imgs.length > 0 && imgs.every((i) => i.complete && i.naturalWidth > 0) && imgs.length";
    let sheets = b.wait_for(loaded, Duration::from_secs(900), "the sheets after Make");
    let summary = b.js("return document.getElementById('make-summary').textContent");
    assert!(
        summary
            .as_str()
            .unwrap()
            .contains(&format!("{sheets} sheet(s)")),
        "{summary}"
    );
    // Every sheet preview opens at full size.
    let links = b.js("return document.querySelectorAll('#sheets a[target=_blank] img').length");
    assert_eq!(links, sheets, "sheet previews without a full-size link");
    // Spot on its side widens upward below its middle: the page says which layers are face down.
    assert!(
        summary.as_str().unwrap().contains("cut face down"),
        "{summary}"
    );
    b.js("document.getElementById('sheets').scrollIntoView()");
    b.screenshot(&shots, "5-make.png");
    b.js("document.getElementById('send-speedup').value = 1000; document.getElementById('send-btn').click()");
    let done = b.wait_for(
        "const t = document.getElementById('send-status').textContent; return t.startsWith('done:') && t",
        Duration::from_secs(900),
        "the simulator run after Send",
    );
    let bar = b.js("const p = document.getElementById('send-progress'); return [p.value, p.max]");
    assert_eq!(bar[0], bar[1], "the progress bar ends full: {bar}");
    println!("{sheets} sheet(s); send: {done}");
    b.js("document.getElementById('send-btn').scrollIntoView()");
    b.screenshot(&shots, "6-send.png");
}
