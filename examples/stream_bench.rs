//! Streaming against the simulated GRBL at true 115200-baud wire speed.
//!
//! Run: `cargo run --release --example stream_bench [LINES] [JOB_DIR]`.
//!
//! 1. The streamer itself (`send` over the in-process simulator, wall clock): for character
//!    counting and for send-response, the G-code bytes per second and that as a fraction of the wire
//!    limit (115200 baud / 10 bits = 11,520 bytes/s), on LINES (default 3000) short zig-zag moves
//!    (about 16 bytes a line), motion 1000x faster than real so the link is the limit.
//! 2. Every sheet of the README sample (made here with the README's `make` flags, or the
//!    `*-sheet-NN.gcode` files of JOB_DIR, e.g. an older build's output): lines, bytes, windows of 15
//!    moves that outrun the wire, and two runs of the ideal streamer in simulated time
//!    (`simulate_stream`, deterministic): with motion 1000x faster, the lines/s and bytes/s the wire
//!    carries; with motion at real speed, the sheet's run time, the time the planner starved and the
//!    moves GRBL dropped as shorter than a step.

mod common;

use std::path::PathBuf;
use std::time::Instant;

use buoyant::machine::budget::{overloaded_windows, wire_bytes_per_s};
use buoyant::machine::grbl_sim::{SimConfig, SimPort, simulate_stream};
use buoyant::machine::stream::{Program, Protocol, SendOptions, send};
use buoyant::machine::{Machine, MachineCatalog};

fn main() -> anyhow::Result<()> {
    let n: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(3000);
    let job_dir = std::env::args().nth(2).map(std::path::PathBuf::from);
    let machine = MachineCatalog::new(None).get("generic-grbl-diode")?;
    let mut text = String::from("G21G90G17G94\nM4S0\nG1X10Y10F3000S600\n");
    for i in 0..n {
        let x = 10.0 + (i % 300) as f64 * 0.37;
        let y = 10.0 + (i / 300) as f64 * 0.5 + if i % 2 == 0 { 0.21 } else { 0.0 };
        text += &format!("G1X{x:.3}Y{y:.3}\n");
    }
    text += "M5S0\nG0X0Y0\n";
    let program = Program::parse(&text);
    let wire_limit = machine.baud as f64 / 10.0;
    println!(
        "stream_bench: {} lines, {} bytes, {:.1} bytes/line, {} baud (wire limit {:.0} bytes/s)",
        program.lines.len(),
        program.wire_bytes(),
        program.wire_bytes() as f64 / program.lines.len() as f64,
        machine.baud,
        wire_limit
    );
    for (name, protocol) in [
        ("character counting", Protocol::CharacterCounting),
        ("send-response", Protocol::SendResponse),
    ] {
        let mut cfg = SimConfig::for_machine(&machine);
        cfg.speedup = 1.0;
        cfg.motion_speedup = 1000.0;
        let mut port = SimPort::new(cfg);
        let opts = SendOptions {
            protocol,
            ..SendOptions::default()
        };
        let t = Instant::now();
        let r = send(&mut port, &program, &machine, &opts)?;
        let wall = t.elapsed().as_secs_f64();
        let stats = port.finish(60.0);
        let rate = r.bytes_sent as f64 / r.stream_s;
        println!(
            "{name:<19}: {:>6.0} bytes/s = {:>5.1} % of wire limit ({:.2} s streaming, {:.2} s with connect; rx overflows {}, max rx used {} bytes)",
            rate,
            100.0 * rate / wire_limit,
            r.stream_s,
            wall,
            stats.rx_overflow_bytes,
            stats.rx_max_used
        );
    }
    sheets(&machine, job_dir)
}

/// Part 2: the README sample's sheets through the ideal streamer.
fn sheets(machine: &Machine, job_dir: Option<PathBuf>) -> anyhow::Result<()> {
    let made;
    let dir = match job_dir {
        Some(d) => d,
        None => {
            made = tempfile::tempdir()?;
            let t = Instant::now();
            common::make_readme_sample(made.path());
            println!(
                "README sample made in {:.1} s into a temporary folder",
                t.elapsed().as_secs_f64()
            );
            made.path().to_path_buf()
        }
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "gcode"))
        .collect();
    files.sort();
    let wire = wire_bytes_per_s(machine.baud);
    for f in files {
        let text = std::fs::read_to_string(&f)?;
        let lines: Vec<&str> = text.lines().collect();
        let budget = overloaded_windows(&lines, machine.baud, machine.travel_feed_mm_min);
        let mut fast = SimConfig::for_machine(machine);
        fast.motion_speedup = 1000.0;
        let t = Instant::now();
        let link = simulate_stream(fast, &text);
        let real = simulate_stream(SimConfig::for_machine(machine), &text);
        let wall = t.elapsed().as_secs_f64();
        let s = &real.stats;
        println!(
            "{}: {} lines, {} bytes, {} of {} windows overloaded (worst {:.2} x wire); wire-limited \
             stream {:.0} lines/s, {:.0} bytes/s = {:.1} % of {:.0}; real motion {:.0} s, starved \
             {:.0} ms = {:.3} %, planner empty {:.0} ms, {} moves under a step; simulated in {:.2} s",
            f.file_name().unwrap_or_default().to_string_lossy(),
            link.lines,
            link.bytes,
            budget.overloaded,
            budget.windows,
            budget.worst_ratio,
            link.lines as f64 / link.sim_s,
            link.bytes as f64 / link.sim_s,
            100.0 * link.bytes as f64 / link.sim_s / wire,
            wire,
            real.sim_s,
            s.starved_s * 1e3,
            s.starved_percent(),
            s.planner_empty_s * 1e3,
            s.zero_step_moves,
            wall
        );
    }
    Ok(())
}
