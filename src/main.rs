//! The `buoyant` command line: parses flags with clap and calls the library.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::Context;
use clap::{CommandFactory, Parser};

mod cli;

use cli::*;

use buoyant::machine::gcode;
use buoyant::machine::grbl_sim::{SimConfig, SimPort};
use buoyant::machine::port::{self, Port};
use buoyant::machine::stream::{self, OnError, Program, Protocol, SendOptions};
use buoyant::machine::{Machine, MachineCatalog};
use buoyant::make::{MAKE_STAGES, Progress};
use buoyant::profiles::Catalog;
use buoyant::util::fsutil::check_out_folder;

use buoyant::mesh::pose::Waterline;
use buoyant::util::timings::Timings;

/// Print each warning on stderr.
fn warn(warnings: &[String]) {
    warnings.iter().for_each(|w| eprintln!("warning: {w}"));
}

fn main() -> ExitCode {
    let args: Vec<_> = std::env::args_os().collect();
    if let Some(why) = cli::missing_value(&Cli::command(), &args) {
        // A malformed command line, like the missing values clap reports itself (exit 2).
        eprintln!("error: {why}");
        return ExitCode::from(2);
    }
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        // A value a flag's parser refused (cli::values) is bad input like any the library
        // refuses: exit 1 as those do; clap keeps 2 for malformed command lines.
        Err(e) if e.kind() == clap::error::ErrorKind::ValueValidation => {
            let _ = e.print();
            return ExitCode::from(1);
        }
        Err(e) => e.exit(),
    };
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Analyze(a) => analyze(a),
        Command::Machines { machines } => list_machines(machines),
        Command::Gcode {
            job,
            machine,
            out,
            machines,
            profiles,
            arcs,
            tolerance,
        } => {
            buoyant::layout::parts::check_tolerance_value(tolerance)?;
            let opts = gcode::GcodeOptions {
                tolerance_mm: tolerance,
                ..arcs.gcode_options()
            };
            write_gcode(&job, &machine, &out, machines, profiles, &opts)
        }
        Command::Send {
            file,
            link,
            check,
            from_line,
            on_error,
            send_response,
        } => {
            let program = Program::read(&file)?;
            let mut opts = send_options(&link)?;
            opts.check = check;
            opts.from_line = from_line;
            opts.on_error = match on_error {
                OnErrorArg::Stop => OnError::Stop,
                OnErrorArg::Continue => OnError::Continue,
            };
            if send_response {
                opts.protocol = Protocol::SendResponse;
            }
            stream_to(&link, &program, &opts)
                .with_context(|| format!("sending {}", file.display()))?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Frame {
            input,
            link,
            sheet,
            power,
        } => frame(&input, &link, sheet, power),
        Command::Ports => list_ports(),
        Command::Print(a) => {
            check_out_folder(&a.out)?;
            print(a)
        }
        Command::Explore(a) => {
            check_out_folder(&a.out)?;
            explore(a)
        }
        Command::Design(a) => {
            check_out_folder(&a.out)?;
            design(a, &Progress::new(false, 0))
        }
        Command::Verify(a) => verify(a),
        Command::Make(a) => {
            check_out_folder(&a.design.out)?;
            make(a)
        }
        Command::Layout(a) => layout(a),
        Command::Ui(a) => {
            check_out_folder(&a.out)?;
            ui(a)
        }
    }
}

fn list_machines(machines: Option<PathBuf>) -> anyhow::Result<ExitCode> {
    for m in MachineCatalog::new(machines).all()? {
        println!(
            "{:<20} {:<5} {:>4} x {:<4} mm  S max {:<5} {}  {}",
            m.name,
            m.class.key(),
            m.bed.width_mm,
            m.bed.height_mm,
            m.s_max,
            m.power_mode.word(),
            m.description
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn write_gcode(
    job: &Path,
    machine: &str,
    out: &Path,
    machines: Option<PathBuf>,
    profiles: Option<PathBuf>,
    opts: &gcode::GcodeOptions,
) -> anyhow::Result<ExitCode> {
    let m = MachineCatalog::new(machines).get(machine)?;
    let j = gcode::read_job_json(job)?;
    let written = gcode::write_job_files(&j, &m, &Catalog::new(profiles), opts, out)?;
    for (path, g) in written {
        println!(
            "{}: sheet {}, estimated time {} ({:.0} s), {} overloaded windows",
            path.display(),
            g.sheet_index,
            gcode::format_duration(g.estimated_time_s),
            g.estimated_time_s,
            g.overloaded_windows
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn frame(
    input: &Path,
    link: &LinkArgs,
    sheet: usize,
    power: Option<f64>,
) -> anyhow::Result<ExitCode> {
    let machine = MachineCatalog::new(link.machines.clone()).get(&link.machine)?;
    let bbox = if input.extension().is_some_and(|e| e == "json") {
        job_bbox(input, &machine, sheet)?
    } else {
        stream::program_bbox_mm(&Program::read(input)?)
            .with_context(|| format!("{} has no moves to frame", input.display()))?
    };
    println!(
        "framing X {:.3}..{:.3} Y {:.3}..{:.3} mm",
        bbox[0], bbox[2], bbox[1], bbox[3]
    );
    let program = stream::frame_program(bbox, &machine, power)?;
    let opts = send_options(link)?;
    stream_to(link, &program, &opts).context("framing")?;
    Ok(ExitCode::SUCCESS)
}

fn list_ports() -> anyhow::Result<ExitCode> {
    let ports = port::list_ports();
    if ports.is_empty() {
        println!("no serial ports found");
    }
    for p in ports {
        println!("{}  {}  {}", p.path, p.driver, p.usb.unwrap_or_default());
    }
    Ok(ExitCode::SUCCESS)
}

fn analyze(a: AnalyzeArgs) -> anyhow::Result<ExitCode> {
    let opts = a.pose.model(a.density)?;
    let mut t = Timings::start();
    let report = buoyant::physics::analyze::analyze(&a.pose.mesh, &opts, &mut t)?;
    if a.json {
        warn(&report.warnings);
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.render());
    }
    if a.timings {
        eprint!("{}", t.render());
    }
    Ok(ExitCode::SUCCESS)
}

fn send_options(link: &LinkArgs) -> anyhow::Result<SendOptions> {
    anyhow::ensure!(
        link.ack_timeout_s > 0.0,
        "--ack-timeout-s {} must be a positive number of seconds",
        link.ack_timeout_s
    );
    let ack_timeout =
        seconds("--ack-timeout-s", link.ack_timeout_s)?.max(Duration::from_millis(100));
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    // Only the first handler can be installed; one command runs per process.
    let _ = ctrlc::set_handler(move || f.store(true, std::sync::atomic::Ordering::SeqCst));
    Ok(SendOptions {
        force: link.force,
        progress: true,
        ack_timeout,
        interrupt: Some(flag),
        baud: link.baud,
        ..SendOptions::default()
    })
}

/// The bounding box (mm, machine coordinates) of sheet `sheet` of the job file at `path`.
fn job_bbox(path: &Path, machine: &Machine, sheet: usize) -> anyhow::Result<[f64; 4]> {
    let job = gcode::read_job_json(path)?;
    let s = job
        .sheets
        .iter()
        .find(|s| s.index == sheet)
        .with_context(|| format!("{} has no sheet {sheet}", path.display()))?;
    machine
        .sheet_bbox_mm(s)
        .with_context(|| format!("sheet {sheet} of {} has no paths", path.display()))
}

/// Open the port (real or simulated), stream, print the summary (and the simulator's account).
fn stream_to(link: &LinkArgs, program: &Program, opts: &SendOptions) -> anyhow::Result<()> {
    let machine = MachineCatalog::new(link.machines.clone()).get(&link.machine)?;
    let baud = link.baud.unwrap_or(machine.baud);
    if link.port == "sim" {
        let mut cfg = SimConfig::for_machine(&machine);
        cfg.baud = baud;
        for o in &link.sim {
            cfg.apply(o)?;
        }
        let mut port = SimPort::new(cfg);
        let result = stream::send(&mut port, program, &machine, opts);
        let stats = port.finish(24.0 * 3600.0);
        port.save_laser_log()?;
        eprintln!(
            "sim: laser {}, rx overflows {}, program lines {}, ok {}, errors {}, alarms {}, resets {}, motion {:.0} ms, starved {:.0} ms ({:.2} %)",
            if stats.laser_on { "ON" } else { "off" },
            stats.rx_overflow_bytes,
            stats.program_lines,
            stats.oks,
            stats.errors,
            stats.alarms,
            stats.resets,
            stats.motion_s * 1e3,
            stats.starved_s * 1e3,
            stats.starved_percent()
        );
        if let Some(l) = stats.stopped_at_line {
            eprintln!("sim: motion stopped in program line {l} (G-code lines received, from 1)");
        }
        print_report(result?);
    } else {
        let mut port = port::open_serial(&link.port, baud)?;
        let result = stream::send(&mut port as &mut dyn Port, program, &machine, opts);
        print_report(result?);
    }
    Ok(())
}

fn print_report(r: stream::SendReport) {
    warn(&r.warnings);
    println!(
        "done: {} lines, {} bytes in {:.1} s streaming, {:.1} s total ({}, rx buffer {} bytes)",
        r.lines_acked, r.bytes_sent, r.stream_s, r.elapsed_s, r.firmware, r.rx_buffer_bytes
    );
    let b = &r.budget;
    let worst = b.worst_line.map_or(String::new(), |l| {
        format!(", busiest at line {l}: {:.2} x the wire", b.worst_ratio)
    });
    println!(
        "wire budget: {} of {} windows of 15 moves need more bytes/s than the wire carries{worst}",
        b.overloaded, b.windows
    );
}

fn print(a: PrintArgs) -> anyhow::Result<ExitCode> {
    let opts = buoyant::print::PrintOptions {
        model: a.pose.model(None)?,
        material: a.material,
        voxel_mm: a.voxel,
        wall_mm: a.wall,
        out: a.out,
    };
    let mut t = Timings::start();
    let report = buoyant::print::print(&a.pose.mesh, &opts, &mut t)?;
    warn(&report.mesh_warnings);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.render());
    }
    if a.timings {
        eprint!("{}", t.render());
    }
    Ok(ExitCode::SUCCESS)
}

/// `buoyant design`; its printing goes round `progress` (the bar of `make`, hidden otherwise).
fn design(a: DesignArgs, progress: &Progress) -> anyhow::Result<ExitCode> {
    let opts = a
        .stack
        .design_options(a.pose.model(None)?, a.pixel, a.load, &a.out)?;
    let mut t = Timings::start();
    let d = buoyant::design::design(&a.pose.mesh, &opts, &mut t)?;
    let summary = d.summary();
    progress.suspend(|| -> anyhow::Result<()> {
        warn(&d.mesh_warnings);
        if a.json {
            println!("{}", serde_json::to_string_pretty(&summary)?);
        } else {
            print!("{}", summary.render());
            println!("  {:<28} {}", "wrote", a.out.join("design.json").display());
        }
        Ok(())
    })?;
    if !a.no_verify {
        let v = buoyant::verify::verify(
            &d,
            &buoyant::verify::VerifyOptions {
                monte_carlo: 200,
                ..Default::default()
            },
        )?;
        t.lap("verify");
        eprintln!("{}", v.verdict());
    }
    if a.timings {
        eprint!("{}", t.render());
    }
    Ok(ExitCode::SUCCESS)
}

/// `buoyant explore`: the waterline sweep (explore.png, explore.json) or the orientation ranking.
fn explore(a: ExploreArgs) -> anyhow::Result<ExitCode> {
    let design = a.stack.design_options(
        a.pose.model(None)?,
        a.pixel,
        buoyant::design::load::LoadKind::None,
        &a.out,
    )?;
    let opts = buoyant::explore::ExploreOptions { design };
    let mesh = &a.pose.mesh;
    let (json, text, png) = if let Some(n) = a.orientations {
        let w = a.pose.waterline()?.unwrap_or(Waterline::Fraction(0.40));
        let r = buoyant::explore::rank::rank_orientations(mesh, &opts, n, w)?;
        (serde_json::to_string_pretty(&r)?, r.render(), None)
    } else {
        if a.pose.waterline.is_some() {
            anyhow::bail!(
                "--waterline sets where --orientations tries each direction; to sweep, give \
                 --waterlines FROM..TO/STEP (e.g. 40..40/1 for one waterline)"
            );
        }
        let sweep = buoyant::explore::Sweep::parse(&a.waterlines)?;
        let r = buoyant::explore::explore(mesh, &opts, &sweep.values())?;
        let png = buoyant::explore::chart::explore_png(&r)?;
        (serde_json::to_string_pretty(&r)?, r.render(), Some(png))
    };
    // Written only once everything is computed: a refused request leaves the folder as it was.
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create the output folder {}", a.out.display()))?;
    let wrote = if let Some(png) = &png {
        buoyant::util::fsutil::write_atomic(&a.out.join("explore.png"), png)?;
        format!("{} and explore.json", a.out.join("explore.png").display())
    } else {
        a.out.join("explore.json").display().to_string()
    };
    buoyant::util::fsutil::write_atomic(&a.out.join("explore.json"), json.as_bytes())?;
    let text = format!("{text}wrote {wrote}\n");
    if a.json {
        println!("{json}");
    } else {
        print!("{text}");
    }
    Ok(ExitCode::SUCCESS)
}

fn verify(a: VerifyArgs) -> anyhow::Result<ExitCode> {
    let opts = buoyant::verify::VerifyOptions {
        monte_carlo: a.monte_carlo,
        seed: a.seed,
        gz_step_deg: a.gz_step,
    };
    anyhow::ensure!(
        a.gz_step > 0.0 && a.gz_step <= 45.0,
        "--gz-step {} must be between 0 and 45 degrees",
        a.gz_step
    );
    let r = buoyant::verify::verify_dir(&a.dir, &opts)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{}", r.render());
        println!("{}", r.verdict());
    }
    Ok(ExitCode::SUCCESS)
}

fn make(a: MakeArgs) -> anyhow::Result<ExitCode> {
    // Check the layout flags before spending time on the design.
    let opts = a.layout.options()?;
    let machine = buoyant::machine::MachineCatalog::new(None).get(&opts.machine)?;
    buoyant::make::check_tolerance(&opts, &machine)?;
    let dir = a.design.out.clone();
    let check = !a.design.no_verify;
    let stages = MAKE_STAGES.len() - usize::from(!check);
    let progress = Progress::new(opts.progress && !a.quiet, stages);
    progress.stage(MAKE_STAGES[0]);
    // The verdict comes after the layout, so its Monte Carlo draws one density per sheet.
    design(
        DesignArgs {
            no_verify: true,
            ..a.design
        },
        &progress,
    )?;
    let d = buoyant::verify::read_design(&dir)?;
    let mut s = buoyant::make::write_job_with(&dir, &d, &opts, &progress)?;
    let verified = if check {
        progress.stage(MAKE_STAGES[5]);
        let v = buoyant::verify::verify_dir(
            &dir,
            &buoyant::verify::VerifyOptions {
                monte_carlo: 200,
                ..Default::default()
            },
        )?;
        buoyant::make::record_files(&dir, &mut s, &["verify.json", "gz.png"])?;
        Some(v)
    } else {
        None
    };
    progress.finish();
    print!("{}", s.render());
    println!(
        "  {:<28} {} files in {}",
        "wrote",
        s.files.len(),
        dir.display()
    );
    if let Some(v) = verified {
        eprintln!("{}", v.verdict());
    }
    Ok(ExitCode::SUCCESS)
}

fn layout(a: LayoutDirArgs) -> anyhow::Result<ExitCode> {
    let mut opts = a.layout.options()?;
    opts.progress &= !a.quiet;
    let d = buoyant::verify::read_design(&a.dir)?;
    let s = buoyant::make::write_job(&a.dir, &d, &opts)?;
    print!("{}", s.render());
    println!(
        "  {:<28} {} files in {}",
        "wrote",
        // design.json was there before.
        s.files
            .iter()
            .filter(|f| !f.ends_with("design.json"))
            .count(),
        a.dir.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn ui(a: UiArgs) -> anyhow::Result<ExitCode> {
    if !a.listen.is_loopback() {
        eprintln!(
            "warning: --listen {} is not loopback: anyone who reaches this machine can use the \
             page, upload meshes and write files into {}",
            a.listen,
            a.out.display()
        );
    }
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, std::sync::atomic::Ordering::SeqCst))
        .context("installing the Ctrl-C handler")?;
    buoyant::ui::serve(buoyant::ui::UiOptions {
        mesh: a.mesh,
        out: a.out,
        listen: a.listen,
        port: a.port,
        max_upload_bytes: a.max_upload_mb << 20,
        load: buoyant::mesh::LoadOptions {
            units: a.units.parse()?,
            ..Default::default()
        },
        stop,
    })?;
    Ok(ExitCode::SUCCESS)
}
