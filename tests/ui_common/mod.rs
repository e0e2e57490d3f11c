//! Helpers of the `buoyant ui` tests: the real binary serving on a free loopback port (killed
//! when dropped) and a real HTTP client that reads every status as an answer.

#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use serde_json::Value;

/// A child process killed (and reaped) when dropped, a test's panic included.
pub struct KillOnDrop(pub Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A `buoyant ui` child process; killed on drop.
pub struct Server {
    child: KillOnDrop,
    /// Its base URL, from its first stdout line (`http://127.0.0.1:PORT/`).
    pub url: String,
    /// Its output folder.
    pub out: PathBuf,
    agent: ureq::Agent,
}

/// A mesh of the repository's test data.
pub fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// The binary under test; `BUOYANT_UI_BIN` names another build of it (a release build, to
/// measure the preview latency as users get it).
pub fn bin() -> Command {
    match std::env::var_os("BUOYANT_UI_BIN") {
        Some(b) => Command::new(b),
        None => Command::new(env!("CARGO_BIN_EXE_buoyant")),
    }
}

/// An HTTP answer: status and body text.
pub struct Answer {
    pub status: u16,
    pub text: String,
}

impl Answer {
    /// The body as JSON (panics with the text when it is not).
    pub fn json(&self) -> Value {
        serde_json::from_str(&self.text).unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.text))
    }
}

impl Server {
    /// Start `buoyant ui ARGS --out OUT --port 0` and read its URL.
    pub fn start(out: &Path, args: &[&str]) -> Server {
        // Guarded from the start: a failed check below must not leave the server running.
        let mut child = KillOnDrop(
            bin()
                .arg("ui")
                .args(args)
                .arg("--out")
                .arg(out)
                .args(["--port", "0"])
                .stdout(Stdio::piped())
                .stderr(Stdio::inherit())
                .spawn()
                .expect("start buoyant ui"),
        );
        let mut lines = BufReader::new(child.0.stdout.take().unwrap());
        let mut first = String::new();
        lines.read_line(&mut first).expect("read the first line");
        // Keep draining stdout so the server never blocks on a full pipe.
        std::thread::spawn(move || {
            let _ = std::io::copy(&mut lines, &mut std::io::sink());
        });
        let url = first
            .trim()
            .strip_prefix("buoyant ui: ")
            .unwrap_or_else(|| panic!("first line is not the URL: {first:?}"))
            .to_string();
        assert!(url.starts_with("http://127.0.0.1:"), "{url}");
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_global(Some(Duration::from_secs(600)))
            .build()
            .into();
        Server {
            child,
            url,
            out: out.to_path_buf(),
            agent,
        }
    }

    /// The server's process id.
    pub fn pid(&self) -> u32 {
        self.child.0.id()
    }

    /// `host:port` of the server.
    pub fn host(&self) -> String {
        self.url
            .trim_start_matches("http://")
            .trim_end_matches('/')
            .to_string()
    }

    fn at(&self, path: &str) -> String {
        format!("{}{}", self.url.trim_end_matches('/'), path)
    }

    fn answer(r: Result<ureq::http::Response<ureq::Body>, ureq::Error>) -> Answer {
        let mut r = r.expect("the server answers");
        let status = r.status().as_u16();
        let text = r
            .body_mut()
            .with_config()
            .limit(256 << 20)
            .read_to_string()
            .expect("read the body");
        Answer { status, text }
    }

    /// GET `path`.
    pub fn get(&self, path: &str) -> Answer {
        Self::answer(self.agent.get(self.at(path)).call())
    }

    /// POST `body` (JSON text) to `path`.
    pub fn post(&self, path: &str, body: &str) -> Answer {
        Self::answer(
            self.agent
                .post(self.at(path))
                .content_type("application/json")
                .send(body),
        )
    }

    /// POST `body` (JSON text) to `path` as the page whose id is `client` (its
    /// `X-Buoyant-Client` header).
    pub fn post_as(&self, client: &str, path: &str, body: &str) -> Answer {
        Self::answer(
            self.agent
                .post(self.at(path))
                .header("X-Buoyant-Client", client)
                .content_type("application/json")
                .send(body),
        )
    }

    /// POST raw bytes to `path`.
    pub fn post_bytes(&self, path: &str, body: &[u8]) -> Answer {
        Self::answer(
            self.agent
                .post(self.at(path))
                .content_type("application/octet-stream")
                .send(body),
        )
    }

    /// Send `raw` as the whole request over a plain socket (for paths no client would send
    /// as they are, like `..`), and read the answer's status line and body.
    pub fn raw(&self, raw: &str) -> Answer {
        let host = self.url.trim_start_matches("http://").trim_end_matches('/');
        let mut s = std::net::TcpStream::connect(host).unwrap();
        use std::io::Write;
        s.write_all(raw.as_bytes()).unwrap();
        let mut text = String::new();
        s.read_to_string(&mut text).unwrap();
        let status = text
            .split_whitespace()
            .nth(1)
            .and_then(|c| c.parse().ok())
            .unwrap_or_else(|| panic!("no status line: {text}"));
        let body = text
            .split_once("\r\n\r\n")
            .map_or("", |(_, b)| b)
            .to_string();
        Answer { status, text: body }
    }

    /// Poll job `id` until it ends (at most `limit`); returns its last status object.
    pub fn wait_job(&self, id: &Value, limit: Duration) -> Value {
        let t = std::time::Instant::now();
        loop {
            let s = self.get(&format!("/api/job/{id}")).json();
            if s["state"] != "running" {
                return s;
            }
            assert!(t.elapsed() < limit, "job {id} still running: {s}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}
