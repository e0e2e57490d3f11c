//! The streamer against the simulated GRBL in-process and over a real pseudo-terminal.

mod common;

use std::time::Duration;

use buoyant::machine::MachineCatalog;
use buoyant::machine::gcode;
use buoyant::machine::grbl_sim::{SimConfig, SimPort, serve_pty};
use buoyant::machine::port::{Port, open_serial};
use buoyant::machine::stream::{Program, SendOptions, send};
use buoyant::profiles::Catalog;

fn machine() -> buoyant::machine::Machine {
    MachineCatalog::new(None).get("generic-grbl-diode").unwrap()
}

#[test]
fn ten_thousand_short_lines_without_overflow() {
    let m = machine();
    let mut cfg = SimConfig::for_machine(&m);
    cfg.speedup = 100.0;
    let mut port = SimPort::new(cfg);
    let program = Program::parse(&common::short_lines(10_000));
    let r = send(&mut port, &program, &m, &SendOptions::default()).unwrap();
    assert_eq!(r.lines_acked, program.lines.len());
    let s = port.finish(60.0);
    assert_eq!(s.rx_overflow_bytes, 0, "{s:?}");
    assert_eq!(s.errors, 0);
    assert_eq!(s.program_lines as usize, program.lines.len());
    assert_eq!(
        s.oks as usize,
        program.lines.len() + 2,
        "every line and $$ $I answered"
    );
    assert!(
        s.rx_max_used > 100,
        "character counting keeps the buffer full: {}",
        s.rx_max_used
    );
    assert!(!s.laser_on);
}

#[test]
fn every_shipped_machine_job_passes_the_simulator() {
    let job = common::grid_job(24);
    for m in MachineCatalog::new(None).all().unwrap() {
        let g = gcode::write_job(&job, &m, &Catalog::new(None)).unwrap();
        let program = Program::parse(&g[0].text);
        let mut cfg = SimConfig::for_machine(&m);
        cfg.speedup = 1000.0;
        let mut port = SimPort::new(cfg);
        let r = send(&mut port, &program, &m, &SendOptions::default())
            .unwrap_or_else(|e| panic!("{}: {e}", m.name));
        let s = port.finish(3600.0);
        assert_eq!(s.errors, 0, "{}", m.name);
        assert_eq!(s.alarms, 0, "{}", m.name);
        assert_eq!(s.rx_overflow_bytes, 0, "{}", m.name);
        assert_eq!(r.lines_acked, program.lines.len(), "{}", m.name);
        assert_eq!(
            s.laser_on_at_rest_s, 0.0,
            "{}: M4 never burns at rest",
            m.name
        );
        assert!(!s.laser_on);
    }
}

#[test]
fn estimate_is_close_to_simulated_run_time() {
    // The writer's estimate and the simulator use the same planner model; with a full planner
    // they should agree within a few percent.
    let m = machine();
    let job = common::grid_job(8);
    let g = gcode::write_job(&job, &m, &Catalog::new(None)).unwrap();
    let mut cfg = SimConfig::for_machine(&m);
    cfg.speedup = 400.0;
    let mut port = SimPort::new(cfg);
    let program = Program::parse(&g[0].text);
    let r = send(&mut port, &program, &m, &SendOptions::default()).unwrap();
    let sim_s = r.elapsed_s * 400.0;
    let est = g[0].estimated_time_s;
    assert!(
        (sim_s - est).abs() / est < 0.10,
        "simulated {sim_s:.1} s vs estimate {est:.1} s"
    );
}

#[test]
fn real_port_code_path_over_a_pseudo_terminal() {
    let m = machine();
    let mut cfg = SimConfig::for_machine(&m);
    cfg.speedup = 50.0;
    let pty = serve_pty(cfg).unwrap();
    let mut port = open_serial(&pty.path, 115_200).unwrap();
    assert_eq!(port.name(), pty.path);
    let program = Program::parse(&common::short_lines(2_000));
    let r = send(
        &mut port as &mut dyn Port,
        &program,
        &m,
        &SendOptions::default(),
    )
    .unwrap();
    assert_eq!(r.lines_acked, program.lines.len());
    assert_eq!(r.rx_buffer_bytes, 128, "size taken from [OPT:...]");
    drop(port);
    let s = pty.finish();
    assert_eq!(s.rx_overflow_bytes, 0);
    assert_eq!(s.program_lines as usize, program.lines.len());
    assert!(!s.laser_on);
}

#[test]
fn pseudo_terminal_hang_up_is_a_lost_port() {
    let m = machine();
    let mut cfg = SimConfig::for_machine(&m);
    cfg.speedup = 50.0;
    cfg.faults.drop_link_after_bytes = Some(4_000);
    let pty = serve_pty(cfg).unwrap();
    let mut port = open_serial(&pty.path, 115_200).unwrap();
    let program = Program::parse(&common::short_lines(2_000));
    let opts = SendOptions {
        ack_timeout: Duration::from_secs(3),
        ..Default::default()
    };
    let e = send(&mut port as &mut dyn Port, &program, &m, &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("lost the serial link"), "{e}");
    assert!(e.contains("--from-line"), "{e}");
    let s = pty.finish();
    assert!(s.link_dropped);
    assert!(!s.laser_on, "M4 is off once the queued moves have run");
}

#[test]
fn no_banner_gets_a_soft_reset_then_connects() {
    // Swallow the power-on banner, as when the port opens on an already running board.
    let m = machine();
    let mut cfg = SimConfig::for_machine(&m);
    cfg.speedup = 20.0;
    let mut port = SimPort::new(cfg);
    let mut junk = Vec::new();
    std::thread::sleep(Duration::from_millis(10));
    port.read(&mut junk, Duration::from_millis(50)).unwrap();
    assert!(String::from_utf8_lossy(&junk).contains("Grbl 1.1"));
    let opts = SendOptions {
        connect_timeout: Duration::from_millis(300),
        ..Default::default()
    };
    let program = Program::parse("G21\nG0 X1 Y1\n");
    send(&mut port, &program, &m, &opts).unwrap();
    assert_eq!(port.finish(10.0).resets, 1);
}

#[test]
fn send_response_keeps_one_line_in_flight() {
    let m = machine();
    let mut cfg = SimConfig::for_machine(&m);
    cfg.speedup = 50.0;
    let mut port = SimPort::new(cfg);
    let program = Program::parse(&common::short_lines(300));
    let opts = SendOptions {
        protocol: buoyant::machine::stream::Protocol::SendResponse,
        ..Default::default()
    };
    let r = send(&mut port, &program, &m, &opts).unwrap();
    assert_eq!(r.lines_acked, program.lines.len());
    let longest = program
        .lines
        .iter()
        .map(|l| l.text.len() + 1)
        .max()
        .unwrap();
    let s = port.finish(60.0);
    assert!(s.rx_max_used <= longest, "{} > {longest}", s.rx_max_used);
    assert_eq!(s.rx_overflow_bytes, 0);
}

#[test]
fn seeded_random_faults_always_end_safely() {
    use rand::{RngExt, SeedableRng};
    let m = machine();
    let program = Program::parse(&common::short_lines(400));
    for seed in 0..10u64 {
        println!("seed {seed}");
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let mut cfg = SimConfig::for_machine(&m);
        cfg.speedup = 100.0;
        let line = rng.random_range(5..400u64);
        let kind = rng.random_range(0..6u32);
        let f = &mut cfg.faults;
        match kind {
            0 => f.drop_link_after_bytes = Some(rng.random_range(100..6000)),
            1 => f.lose_ok_at_line = Some(line),
            2 => f.garble_reply_at_line = Some(line),
            3 => f.error_at_line = Some((line, rng.random_range(20..38))),
            4 => f.alarm_at_line = Some((line, rng.random_range(1..10))),
            _ => f.delay_ok = Some((line, 1000.0)),
        }
        let mut port = SimPort::new(cfg.clone());
        let opts = SendOptions {
            ack_timeout: Duration::from_millis(300),
            ..Default::default()
        };
        let e = send(&mut port, &program, &m, &opts)
            .expect_err("a fault must fail the run")
            .to_string();
        assert!(
            e.contains("last acknowledged line") || e.contains("no line was acknowledged"),
            "seed {seed}: {e}"
        );
        let s = port.finish(3600.0);
        assert!(!s.laser_on, "seed {seed} {:?}: laser left on", cfg.faults);
        assert_eq!(s.rx_overflow_bytes, 0, "seed {seed}");
    }
}

#[test]
fn a_board_idle_with_blocks_left_and_nothing_moving_is_a_stall() {
    let m = machine();
    let program = Program::parse(&common::short_lines(400));
    // With planner counts in the reports ($10=3: they show blocks left, so only the position
    // tells) and without ($10=1: buoyant sets $10 for the run and must put it back).
    for mask in [3.0, 1.0] {
        let mut cfg = SimConfig::for_machine(&m);
        cfg.speedup = 100.0;
        cfg.settings.insert(10, mask);
        cfg.faults.stall_at_line = Some(120);
        let port = SimPort::new(cfg);
        let opts = SendOptions {
            ack_timeout: Duration::from_millis(300),
            ..Default::default()
        };
        let t = std::time::Instant::now();
        // In a thread: a streamer that misses the stall waits forever, and the test must fail.
        let (tx, rx) = std::sync::mpsc::channel();
        let (mut p, prog, mach) = (port.clone(), program.clone(), m.clone());
        std::thread::spawn(move || {
            let _ = tx.send(send(&mut p, &prog, &mach, &opts).map(|_| ()));
        });
        let e = rx
            .recv_timeout(Duration::from_secs(60))
            .expect("send did not stop on a stalled board")
            .expect_err("a stall must fail the run")
            .to_string();
        assert!(
            e.contains("never answered") && e.contains("last acknowledged line"),
            "$10={mask}: {e}"
        );
        assert!(t.elapsed() < Duration::from_secs(20), "{:?}", t.elapsed());
        let s = port.finish(60.0);
        assert!(!s.laser_on, "$10={mask}: laser left on");
        let sim = port.sim();
        let g = sim.lock().unwrap();
        assert_eq!(g.settings().get(&10), Some(&mask), "$10 not restored");
    }
}
