//! The jobs behind Design, Make and Send: full-resolution design and verify into `DIR`, the sheet
//! layout with its SVG and G-code, and streaming a sheet to the simulated GRBL with live progress.

use std::io;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, MutexGuard};
use std::time::Duration;

use serde_json::{Value, json};

use crate::design::{DesignFile, DesignOptions, load_name};
use crate::machine::MachineCatalog;
use crate::machine::grbl_sim::{SimConfig, SimPort};
use crate::machine::port::Port;
use crate::machine::stream::{self, Program, SendOptions};
use crate::ui::State;
use crate::ui::api::{ApiResult, analyze_options, make_command, material};
use crate::ui::jobs::JobHandle;
use crate::ui::request::{self, ApiError, DEFAULT_TIME_BUDGET_S, to_json};
use crate::util::timings::Timings;

/// Default simulator speed-up of Send: a sheet of some minutes streams in seconds.
pub const DEFAULT_SPEEDUP: f64 = 50.0;

/// Monte Carlo samples of the verdict after Design (as `buoyant design` prints it).
const VERIFY_SAMPLES: usize = 200;

/// What the last make wrote, so sheets are served by number and never by a path.
#[derive(Debug, Clone)]
pub struct Made {
    /// The sheets' SVG files, sheet 1 first.
    svgs: Vec<PathBuf>,
    /// The sheets' G-code files, sheet 1 first.
    gcodes: Vec<PathBuf>,
    /// The machine profile the G-code is for.
    machine: String,
}

fn lock_work(state: &State) -> MutexGuard<'_, ()> {
    state.work.lock().unwrap_or_else(|e| e.into_inner())
}

/// `POST /api/design`: checks the request now (400 at once for a bad one), then designs and
/// verifies in a job; answers `{job: id}`. An infeasible request fails the job with the
/// library's explanation and `status` 422.
pub fn design(state: &Arc<State>, body: &[u8]) -> ApiResult {
    let b = request::parse(body)?;
    let mut model = analyze_options(state, &b)?;
    model.density_g_cm3 = None;
    b.required_waterline()?;
    let cur = state.current()?;
    let load = b.load.unwrap_or_default();
    let mut opts = DesignOptions::new(model, &state.opts.out);
    opts.material = material(&b);
    opts.load = load;
    let command = make_command(state, &b, load_name(load))?;
    let st = state.clone();
    let id = state.jobs.start("design", move |h| {
        let _w = lock_work(&st);
        if h.cancelled() {
            return Ok(Value::Null);
        }
        h.stage("design");
        h.progress(0, 2);
        // Designed into a folder of its own and moved into DIR only when it succeeded and was
        // not cancelled meanwhile: DIR/design.json (what Make lays out) is always the last design
        // that finished.
        let staging = st.opts.out.join(".design-staging");
        let _ = std::fs::remove_dir_all(&staging);
        std::fs::create_dir_all(&staging).map_err(|e| {
            crate::Error::Invalid(format!("cannot create {}: {e}", staging.display()))
        })?;
        let mut opts = opts;
        opts.out = staging.clone();
        // Stops between solves once cancelled: the worker is free for the next request.
        let got =
            crate::design::design_cancellable(&cur.path, &opts, &mut Timings::start(), &|| {
                h.cancelled()
            });
        let moved = match (&got, h.cancelled()) {
            (Ok(_), false) => {
                std::fs::rename(staging.join("design.json"), st.opts.out.join("design.json"))
                    .map_err(|e| {
                        crate::Error::Invalid(format!("cannot move the design into place: {e}"))
                    })
            }
            _ => Ok(()),
        };
        let _ = std::fs::remove_dir_all(&staging);
        let d = got?;
        moved?;
        if h.cancelled() {
            return Ok(Value::Null);
        }
        // A new design makes the old sheets stale.
        *st.made.lock().unwrap_or_else(|e| e.into_inner()) = None;
        h.stage("verify");
        h.progress(1, 2);
        let v = crate::verify::verify(
            &d,
            &crate::verify::VerifyOptions {
                monte_carlo: VERIFY_SAMPLES,
                ..Default::default()
            },
        )?;
        h.progress(2, 2);
        Ok(json!({
            "summary": to_json(&d.summary())?,
            "verdict": v.verdict(),
            "verify": to_json(&v)?,
            "layers": layer_drawings(&d),
            "bolts": to_json(&d.load.bolts)?,
            "frame": to_json(&d.frame)?,
            "command": command,
        }))
    });
    Ok(json!({ "job": id }))
}

/// Per layer what the page draws: outline, cut-out, bolt holes and cast pocket (mm, layer frame).
fn layer_drawings(d: &DesignFile) -> Value {
    let layers: Vec<Value> = d
        .layers
        .iter()
        .map(|l| {
            json!({
                "index": l.index,
                "s_mm": l.s_mm,
                "mass_g": l.mass_g,
                "outline": l.outline,
                "cutout": l.cutout,
                "load_holes": l.load_holes,
                "cast": l.cast,
            })
        })
        .collect();
    Value::Array(layers)
}

/// `POST /api/make`: lays out the design in `DIR` (from Design) into sheets, SVG, DXF, PNG and
/// G-code, in a job; its result is `make`'s summary and the sheets' URLs.
pub fn make(state: &Arc<State>, body: &[u8]) -> ApiResult {
    let b = request::parse(body)?;
    let budget = b.time_budget_s(DEFAULT_TIME_BUDGET_S)?;
    let machine = b
        .machine
        .clone()
        .unwrap_or_else(|| "generic-grbl-diode".into());
    let dir = state.opts.out.clone();
    if !dir.join("design.json").exists() {
        return Err(ApiError::new(409, "no design yet: run Design first"));
    }
    let opts = crate::make::MakeOptions {
        machine: machine.clone(),
        layout: crate::layout::LayoutOptions {
            parts: Default::default(),
            rotation: "quarter".parse()?,
            part_in_part: true,
            order: "sequential".parse()?,
            seed: 1,
            time_budget: Duration::from_secs_f64(budget),
        },
        png_px_per_mm: 2.0,
        gcode: Default::default(),
        progress: false,
    };
    let m = MachineCatalog::new(None).get(&machine)?;
    crate::make::check_tolerance(&opts, &m)?;
    let st = state.clone();
    let id = state.jobs.start("make", move |h| {
        let _w = lock_work(&st);
        h.stage("layout");
        let d = crate::verify::read_design(&dir)?;
        let s = crate::make::write_job(&dir, &d, &opts)?;
        let of = |ext: &str| -> Vec<PathBuf> {
            s.files
                .iter()
                .map(PathBuf::from)
                .filter(|p| p.extension().is_some_and(|e| e == ext))
                .collect()
        };
        let made = Made {
            svgs: of("svg"),
            gcodes: of("gcode"),
            machine,
        };
        let sheets: Vec<Value> = (1..=made.svgs.len())
            .map(|n| json!({ "sheet": n, "svg": format!("/api/sheet/{n}.svg") }))
            .collect();
        *st.made.lock().unwrap_or_else(|e| e.into_inner()) = Some(made);
        Ok(json!({ "summary": to_json(&s)?, "sheets": sheets }))
    });
    Ok(json!({ "job": id }))
}

/// The last make's output, or a 409 asking for Make.
fn made(state: &State) -> Result<Made, ApiError> {
    state
        .made
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .clone()
        .ok_or_else(|| ApiError::new(409, "no sheets yet: run Make first"))
}

/// `GET /api/sheet/N.svg`: the N-th sheet (from 1) that the last make wrote.
pub fn sheet_svg(state: &State, n: usize) -> Result<Vec<u8>, ApiError> {
    let m = made(state)?;
    let path = n
        .checked_sub(1)
        .and_then(|i| m.svgs.get(i))
        .ok_or_else(|| {
            ApiError::new(
                404,
                format!(
                    "no sheet {n}: the last make wrote {} sheet(s)",
                    m.svgs.len()
                ),
            )
        })?;
    std::fs::read(path).map_err(|e| ApiError::new(500, format!("{}: {e}", path.display())))
}

/// A port that counts the lines written through it (the job's progress).
struct CountingPort<'a> {
    inner: &'a mut dyn Port,
    lines: &'a AtomicU64,
}

impl Port for CountingPort<'_> {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        let n = bytes.iter().filter(|&&b| b == b'\n').count() as u64;
        self.lines.fetch_add(n, Ordering::SeqCst);
        self.inner.write_all(bytes)
    }
    fn read(&mut self, buf: &mut Vec<u8>, timeout: Duration) -> io::Result<usize> {
        self.inner.read(buf, timeout)
    }
    fn name(&self) -> String {
        self.inner.name()
    }
}

/// `POST /api/send {sheet: N}`: streams sheet N's G-code to the simulated GRBL in a job; its
/// progress is lines sent of the program's lines.
pub fn send(state: &Arc<State>, body: &[u8]) -> ApiResult {
    let b = request::parse(body)?;
    let speedup = b.speedup(DEFAULT_SPEEDUP)?;
    let m = made(state)?;
    let n = b.sheet.unwrap_or(1);
    let path = n
        .checked_sub(1)
        .and_then(|i| m.gcodes.get(i))
        .cloned()
        .ok_or_else(|| {
            ApiError::bad(format!(
                "sheet {n}: the last make wrote {} sheet(s), numbered from 1",
                m.gcodes.len()
            ))
        })?;
    let machine = MachineCatalog::new(None).get(&m.machine)?;
    let program = Program::read(&path)?;
    let id = state.jobs.start("send", move |h| {
        h.stage(&format!("sheet {n} to the simulated GRBL"));
        stream_sim(h, &program, &machine, speedup)
    });
    Ok(json!({ "job": id }))
}

/// Stream `program` to a fresh simulator of `machine`, reporting lines sent to `h`.
fn stream_sim(
    h: &JobHandle,
    program: &Program,
    machine: &crate::machine::Machine,
    speedup: f64,
) -> ApiResult {
    let mut cfg = SimConfig::for_machine(machine);
    cfg.speedup = speedup;
    let mut sim = SimPort::new(cfg);
    let total = program.lines.len() as u64;
    let lines = AtomicU64::new(0);
    let opts = SendOptions {
        interrupt: Some(h.cancel_flag()),
        ..SendOptions::default()
    };
    let done = std::sync::atomic::AtomicBool::new(false);
    let result = std::thread::scope(|s| {
        s.spawn(|| {
            while !done.load(Ordering::SeqCst) {
                h.progress(lines.load(Ordering::SeqCst).min(total), total);
                std::thread::sleep(Duration::from_millis(50));
            }
        });
        // Set on every way out, a panic included: the scope waits for the progress thread, so
        // it must stop before the panic can reach the job's catch_unwind.
        let _stop = StopOnDrop(&done);
        let mut port = CountingPort {
            inner: &mut sim,
            lines: &lines,
        };
        stream::send(&mut port, program, machine, &opts)
    });
    let stats = sim.finish(24.0 * 3600.0);
    let r = result?;
    h.progress(total, total);
    Ok(json!({
        "lines_acked": r.lines_acked,
        "bytes_sent": r.bytes_sent,
        "stream_s": r.stream_s,
        "elapsed_s": r.elapsed_s,
        "firmware": r.firmware,
        "warnings": r.warnings,
        "errors": r.errors.iter().map(|e| e.to_string()).collect::<Vec<_>>(),
        "overloaded_windows": r.budget.overloaded,
        "sim": {
            "speedup": speedup,
            "laser_on_at_end": stats.laser_on,
            "oks": stats.oks,
            "errors": stats.errors,
            "alarms": stats.alarms,
            "rx_overflow_bytes": stats.rx_overflow_bytes,
        },
    }))
}

/// Sets its flag when dropped.
struct StopOnDrop<'a>(&'a std::sync::atomic::AtomicBool);

impl Drop for StopOnDrop<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::SeqCst);
    }
}
