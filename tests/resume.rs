//! Stopping and resuming a job on the simulated GRBL: the status mask `send` needs, and the
//! printed `--from-line` never skipping a cut.

mod common;

use std::time::{Duration, Instant};

use buoyant::machine::MachineCatalog;
use buoyant::machine::grbl_sim::{SimConfig, SimPort};
use buoyant::machine::port::Port;
use buoyant::machine::stream::{Program, SendOptions, send};

fn machine() -> buoyant::machine::Machine {
    MachineCatalog::new(None).get("generic-grbl-diode").unwrap()
}

/// Everything the simulator sends back within `wait` after `line`.
fn ask(port: &mut SimPort, line: &str, wait: Duration) -> String {
    port.write_all(line.as_bytes()).unwrap();
    let mut buf = Vec::new();
    let end = Instant::now() + wait;
    while Instant::now() < end {
        port.read(&mut buf, Duration::from_millis(20)).unwrap();
    }
    String::from_utf8_lossy(&buf).into_owned()
}

#[test]
fn a_status_mask_without_planner_counts_is_set_for_the_run_and_put_back() {
    let m = machine();
    let mut cfg = SimConfig::for_machine(&m);
    cfg.speedup = 100.0;
    cfg.settings.insert(10, 1.0);
    let mut port = SimPort::new(cfg);
    let program = Program::parse("G21G90\nM4S0\nG1X10Y10F3000S500\nG1X20Y10\nM5S0\n");
    let r = send(&mut port, &program, &m, &SendOptions::default()).unwrap();
    assert!(
        r.warnings
            .iter()
            .any(|w| w.contains("$10=1") && w.contains("$10=3")),
        "{:?}",
        r.warnings
    );
    let settings = ask(&mut port, "$$\n", Duration::from_millis(300));
    assert!(settings.contains("$10=1\r\n"), "{settings}");

    // Also when GRBL stops the run: the reset comes first, then the mask goes back.
    let mut cfg = SimConfig::for_machine(&m);
    cfg.speedup = 100.0;
    cfg.settings.insert(10, 1.0);
    cfg.faults.error_at_line = Some((4, 20));
    let mut port = SimPort::new(cfg);
    let e = send(&mut port, &program, &m, &SendOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("--from-line 4"), "{e}");
    let settings = ask(&mut port, "$$\n", Duration::from_millis(300));
    assert!(settings.contains("$10=1\r\n"), "{settings}");

    // A mask that already reports the buffers is left alone.
    let mut cfg = SimConfig::for_machine(&m);
    cfg.speedup = 100.0;
    let mut port = SimPort::new(cfg);
    let r = send(&mut port, &program, &m, &SendOptions::default()).unwrap();
    assert!(
        r.warnings.iter().all(|w| !w.contains("$10")),
        "{:?}",
        r.warnings
    );
}
