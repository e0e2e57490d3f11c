//! Streaming throughput against the simulated GRBL at true 115200-baud wire speed.
//!
//! Run: `cargo run --release --example stream_bench [LINES]`. Prints, for character counting and
//! for send-response, the G-code bytes per second over the stream and that as a fraction of the
//! wire limit (115200 baud / 10 bits = 11,520 bytes/s). The file is short zig-zag moves (about 16
//! bytes a line). The simulator's motion runs 1000x faster than real so the numbers measure the
//! serial link and the streamer, not the machine.

use std::time::Instant;

use buoyant::machine::MachineCatalog;
use buoyant::machine::grbl_sim::{SimConfig, SimPort};
use buoyant::machine::stream::{Program, Protocol, SendOptions, send};

fn main() -> anyhow::Result<()> {
    let n: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(3000);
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
    Ok(())
}
