//! `buoyant ui`: a small HTTP server on the loopback interface serving one page (embedded in the
//! binary) to choose a pose and waterline by looking, then design, make and send from it.
//!
//! On top of the pipeline: the JSON endpoints call the same library functions as the CLI
//! commands and answer the same objects (`analyze --json`, `explore --json`, `design --json`).
//! Safety: the server opens only the mesh it was started with or the file it wrote for an upload
//! (its name chosen here, never taken from a request), writes only under its output folder, limits
//! every body, and keeps running after any error (panics in workers included). Each request runs
//! in its own thread; design, make and send are jobs ([`jobs`]) the page polls.
//!
//! Modules: [`request`] (bodies and their checks), [`jobs`] (background work), [`latest`] (which
//! preview is a page's latest), [`uploads`] (which upload files are kept), `api` (the preview
//! endpoints), `work` (design, make, send), `http` (admission, routing, answers), `server` (connections: bounded heads and bodies); the page is in
//! `src/ui/page/`.

mod api;
mod http;
pub mod jobs;
pub mod latest;
pub mod request;
mod server;
pub mod uploads;
mod work;

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::mesh::LoadOptions;
use crate::{Error, Result};

/// Default largest upload (bytes): 64 MiB, about 1.3 M binary STL triangles.
pub const DEFAULT_MAX_UPLOAD_BYTES: u64 = 64 << 20;

/// How to run the server.
#[derive(Debug, Clone)]
pub struct UiOptions {
    /// The mesh to start with (the page can upload another).
    pub mesh: Option<PathBuf>,
    /// Output folder: uploads, design.json, the sheets and G-code go here.
    pub out: PathBuf,
    /// Address to listen on (loopback by default).
    pub listen: IpAddr,
    /// Port; 0 picks a free one.
    pub port: u16,
    /// Largest upload accepted (bytes).
    pub max_upload_bytes: u64,
    /// How meshes are read (units, weld tolerance, union, file size limit).
    pub load: LoadOptions,
    /// Set (by a Ctrl-C handler) to stop the server.
    pub stop: Arc<AtomicBool>,
}

/// The mesh the page works on.
#[derive(Debug, Clone)]
struct Current {
    /// The file: the one given on the command line or the server's own upload file.
    path: PathBuf,
    /// Bumped at every upload, so cached explorers of the old mesh are not reused.
    version: u64,
}

/// The server's shared state.
struct State {
    opts: UiOptions,
    /// The port the server listens on (the `Host` it answers to).
    port: u16,
    mesh: Mutex<Option<Current>>,
    jobs: jobs::Jobs,
    /// Latest request per client and preview kind: a superseded request skips its heavy part.
    latest: latest::Latest,
    /// Held while a preview of that kind computes: one at a time, so a drag's requests queue
    /// here and all but the latest give up instead of sharing the cores.
    running: [Mutex<()>; 3],
    /// Uploads so far (names the next upload file).
    uploads: std::sync::atomic::AtomicU64,
    /// The upload files kept on disk and the ones in use.
    upload_files: uploads::Uploads,
    /// The explorer of the latest pose, reused while only the waterline changes.
    explorer: Mutex<Option<api::CachedExplorer>>,
    /// Held by jobs that write design.json or the sheets, so two never write at once.
    work: Mutex<()>,
    /// What the last make wrote: the sheets' SVG and G-code files and the machine.
    made: Mutex<Option<work::Made>>,
}

/// The current mesh as a request or job reads it: its upload file stays on disk while held.
struct Held {
    cur: Current,
    _pin: uploads::Pin,
}

impl std::ops::Deref for Held {
    type Target = Current;
    fn deref(&self) -> &Current {
        &self.cur
    }
}

impl State {
    /// The server's state before its first request.
    fn new(opts: UiOptions, port: u16, mesh: Option<Current>) -> State {
        State {
            port,
            opts,
            mesh: Mutex::new(mesh),
            jobs: jobs::Jobs::default(),
            latest: Default::default(),
            running: Default::default(),
            uploads: Default::default(),
            upload_files: Default::default(),
            explorer: Mutex::new(None),
            work: Mutex::new(()),
            made: Mutex::new(None),
        }
    }

    /// The current mesh, held for the caller, or an error asking for one.
    fn current(&self) -> std::result::Result<Held, request::ApiError> {
        let guard = self.mesh.lock().unwrap_or_else(|e| e.into_inner());
        let cur = guard.clone().ok_or_else(|| {
            request::ApiError::new(
                409,
                "no mesh loaded: upload an STL, 3MF, OBJ or PLY file (or start `buoyant ui MESH`)",
            )
        })?;
        // Pinned under the mesh lock, which an upload's clean-up also holds.
        let pin = self.upload_files.pin(&cur.path);
        Ok(Held { cur, _pin: pin })
    }
}

/// Run the server until `opts.stop` is set: prints `buoyant ui: http://ADDR:PORT/` on stdout
/// first, then serves. Returns when stopped (running jobs are cancelled first).
pub fn serve(opts: UiOptions) -> Result<()> {
    let uploads = opts.out.join("uploads");
    std::fs::create_dir_all(&uploads).map_err(|e| Error::io(&uploads, e))?;
    // A bad mesh on the command line fails now, with the reader's message.
    let mesh = match &opts.mesh {
        Some(p) => {
            crate::mesh::load(p, &opts.load)?;
            Some(Current {
                path: p.clone(),
                version: 0,
            })
        }
        None => None,
    };
    let addr = SocketAddr::new(opts.listen, opts.port);
    let listener = std::net::TcpListener::bind(addr).map_err(|e| {
        Error::Invalid(format!(
            "cannot listen on {addr}: {e}; pick another --port (0 picks a free one)"
        ))
    })?;
    let bound = listener.local_addr().map_err(|e| {
        Error::Invalid(format!(
            "cannot read the address the server listens on: {e}"
        ))
    })?;
    let shown = match bound.ip() {
        IpAddr::V6(ip) => format!("[{ip}]"),
        IpAddr::V4(ip) => ip.to_string(),
    };
    println!("buoyant ui: http://{shown}:{}/", bound.port());
    use std::io::Write;
    let _ = std::io::stdout().flush();
    let state = Arc::new(State::new(opts, bound.port(), mesh));
    server::run(
        &listener,
        &Arc::new(http::App(state.clone())),
        &state.opts.stop,
    )
    .map_err(|e| Error::Invalid(format!("the server on {addr} stopped: {e}")))?;
    state.jobs.cancel_all();
    let t = Instant::now();
    while state.jobs.any_running() && t.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}
