//! The files `make` writes, as a user of a shared PC meets them: modes that follow the umask like
//! any program's, no progress bar when stderr is not a terminal or with `--quiet`, and the same
//! bytes whatever the number of threads.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;

use common::{grid_job, write_box};

/// Run the binary with `args` in `dir` under `umask` and `RAYON_NUM_THREADS=threads`; the shell
/// sets the umask of the child only, never of the test process.
fn run_with(dir: &Path, umask: &str, threads: usize, args: &[&str]) -> Output {
    std::process::Command::new("sh")
        .arg("-c")
        .arg(format!("umask {umask}; exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_buoyant"))
        .args(args)
        .current_dir(dir)
        .env("RAYON_NUM_THREADS", threads.to_string())
        .output()
        .expect("run buoyant under sh")
}

/// Every file under `dir` (relative path -> bytes).
fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let rel = p.strip_prefix(dir).unwrap().to_path_buf();
        out.insert(rel, std::fs::read(&p).unwrap());
    }
    out
}

/// Permission bits of `p`.
#[cfg(unix)]
fn mode(p: &Path) -> u32 {
    std::os::unix::fs::PermissionsExt::mode(&std::fs::metadata(p).unwrap().permissions()) & 0o777
}

/// One `make` of a small box: its folder (kept alive), its stderr and the umask it ran under.
struct Made {
    dir: tempfile::TempDir,
    stderr: String,
    umask: u32,
}

impl Made {
    fn out(&self) -> PathBuf {
        self.dir.path().join("job")
    }
}

/// `make` on a 120 x 80 x 30 box, relative paths only so two runs can be compared byte for byte.
fn make(umask: u32, threads: usize, quiet: bool) -> Made {
    let dir = tempfile::tempdir().unwrap();
    write_box(dir.path(), "crate.stl", [120.0, 80.0, 30.0]);
    let mut args = vec![
        "make",
        "crate.stl",
        "--waterline",
        "12",
        "--wall",
        "5",
        "--overlap",
        "3",
        "--time-budget",
        "2",
        "--out",
        "job",
    ];
    if quiet {
        args.push("--quiet");
    }
    let o = run_with(dir.path(), &format!("{umask:03o}"), threads, &args);
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "make failed: {stderr}");
    Made { dir, stderr, umask }
}

/// The two runs the tests share: one thread under umask 027, two threads under 077 with --quiet.
fn runs() -> &'static (Made, Made) {
    static R: OnceLock<(Made, Made)> = OnceLock::new();
    R.get_or_init(|| (make(0o027, 1, false), make(0o077, 2, true)))
}

#[cfg(unix)]
#[test]
fn every_file_make_writes_has_the_mode_of_a_plain_create() {
    for m in [&runs().0, &runs().1] {
        let all = files(&m.out());
        assert!(all.len() >= 8, "{:?}", all.keys());
        for f in all.keys() {
            assert_eq!(
                mode(&m.out().join(f)),
                0o666 & !m.umask,
                "{} under umask {:03o}",
                f.display(),
                m.umask
            );
        }
        // No temporary file is left next to the outputs.
        assert!(
            all.keys()
                .all(|f| !f.to_string_lossy().starts_with(".buoyant-"))
        );
    }
}

#[cfg(unix)]
#[test]
fn gcode_and_the_sim_laser_log_follow_the_umask() {
    for (umask, want) in [("022", 0o644), ("077", 0o600)] {
        let dir = tempfile::tempdir().unwrap();
        let job = dir.path().join("job.json");
        std::fs::write(&job, serde_json::to_vec(&grid_job(2)).unwrap()).unwrap();
        let args = [
            "gcode",
            "job.json",
            "--machine",
            "generic-grbl-diode",
            "--out",
            "grid.gcode",
        ];
        let o = run_with(dir.path(), umask, 1, &args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(mode(&dir.path().join("grid.gcode")), want, "umask {umask}");
        // Replacing a file of another mode gives the umask's mode again.
        std::fs::set_permissions(
            dir.path().join("grid.gcode"),
            std::os::unix::fs::PermissionsExt::from_mode(0o640),
        )
        .unwrap();
        assert!(run_with(dir.path(), umask, 1, &args).status.success());
        assert_eq!(mode(&dir.path().join("grid.gcode")), want, "umask {umask}");
        let o = run_with(
            dir.path(),
            umask,
            1,
            &[
                "send",
                "grid.gcode",
                "--port",
                "sim",
                "--sim",
                "speedup=1000",
                "--sim",
                "laser-log=laser.log",
            ],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(mode(&dir.path().join("laser.log")), want, "umask {umask}");
    }
}

#[test]
fn no_progress_bar_without_a_terminal_or_with_quiet() {
    for m in [&runs().0, &runs().1] {
        // indicatif draws with ANSI escapes, a braille spinner and block characters.
        let bar_marks = [
            '\u{1b}', '\r', '\u{2588}', '\u{2591}', '\u{280b}', '\u{2819}',
        ];
        assert!(
            !m.stderr.contains(&bar_marks[..]),
            "a bar on a non-terminal stderr: {:?}",
            m.stderr
        );
    }
}

/// Keys of the JSON outputs that hold wall times, which no two runs share.
const TIMING_KEYS: [&str; 2] = ["nesting_s", "solve_ms"];

/// `v` without the timing keys, at any depth.
fn without_timings(v: &serde_json::Value) -> serde_json::Value {
    match v {
        serde_json::Value::Object(o) => o
            .iter()
            .filter(|(k, _)| !TIMING_KEYS.contains(&k.as_str()))
            .map(|(k, x)| (k.clone(), without_timings(x)))
            .collect(),
        serde_json::Value::Array(a) => a.iter().map(without_timings).collect(),
        x => x.clone(),
    }
}

#[test]
fn make_writes_the_same_bytes_with_one_and_two_threads() {
    let (a, b) = runs();
    let (fa, fb) = (files(&a.out()), files(&b.out()));
    assert_eq!(fa.keys().collect::<Vec<_>>(), fb.keys().collect::<Vec<_>>());
    let mut timing_only = Vec::new();
    for (f, bytes) in &fa {
        if *bytes == fb[f] {
            continue;
        }
        let json = |x: &[u8]| serde_json::from_slice::<serde_json::Value>(x).ok();
        let same_but_timings = f.extension().is_some_and(|e| e == "json")
            && json(bytes).map(|v| without_timings(&v))
                == json(&fb[f]).map(|v| without_timings(&v));
        assert!(
            same_but_timings,
            "{} differs between 1 and 2 threads",
            f.display()
        );
        timing_only.push(f.display().to_string());
    }
    // Shown with --nocapture: the files that differ by a wall time only.
    eprintln!("differ by timing fields only: {timing_only:?}");
}

/// `layout` of the first run's design in a fresh folder, on a pseudo-terminal made by `script`
/// (util-linux): everything the terminal received. `None` when `script` is not installed.
fn layout_on_a_terminal(quiet: bool) -> Option<String> {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        runs().0.out().join("design.json"),
        dir.path().join("design.json"),
    )
    .unwrap();
    let quiet = if quiet { " --quiet" } else { "" };
    let cmd = format!(
        "\"{}\" layout . --strip-side 0 --time-budget 0{quiet}",
        env!("CARGO_BIN_EXE_buoyant")
    );
    let o = std::process::Command::new("script")
        .args(["-qec", &cmd, "/dev/null"])
        .current_dir(dir.path())
        .env("TERM", "xterm")
        .output()
        .ok()?;
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    Some(String::from_utf8_lossy(&o.stdout).into_owned())
}

#[test]
fn the_bar_is_drawn_on_a_terminal_unless_quiet() {
    let (Some(shown), Some(quiet)) = (layout_on_a_terminal(false), layout_on_a_terminal(true))
    else {
        eprintln!("skipped: no `script` to make a pseudo-terminal");
        return;
    };
    assert!(shown.contains('\u{1b}'), "no bar on a terminal: {shown:?}");
    assert!(
        !quiet.contains('\u{1b}') && quiet.contains("sheet"),
        "--quiet still draws: {quiet:?}"
    );
}
