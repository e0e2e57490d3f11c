//! Hostile mesh files: makes each (sparse, never written out) in a temporary folder and reads it in
//! a fresh child process, printing the child's wall time and peak memory (VmHWM) and the message.
//! Each must be refused in under 1 s and 100 MB.
//!
//! Run: `cargo run --release --example hostile_bench`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use buoyant::mesh::load;

/// Longest a child may take before it is killed (a hang).
const KILL_AFTER: Duration = Duration::from_secs(30);

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() == 3 && args[1] == "--read" {
        read(Path::new(&args[2]));
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let files = make_files(dir.path());
    let exe = std::env::current_exe().unwrap();
    println!(
        "{:<34} {:>9} {:>9}  {:<4}  message",
        "file", "wall ms", "peak MiB", "ok"
    );
    let mut all_ok = true;
    for (what, file) in &files {
        let t = Instant::now();
        let mut child = Command::new(&exe)
            .arg("--read")
            .arg(file)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break Some(s);
            }
            if t.elapsed() > KILL_AFTER {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            std::thread::sleep(Duration::from_millis(1));
        };
        let wall = t.elapsed();
        let out = child.wait_with_output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        let (peak_kib, message) = match status {
            None => (0, format!("HUNG: killed after {KILL_AFTER:?}")),
            Some(_) => {
                let mut parts = text.trim_end().splitn(2, ' ');
                let kib: u64 = parts.next().unwrap_or("0").parse().unwrap_or(0);
                (kib, parts.next().unwrap_or("(no output)").to_string())
            }
        };
        let mib = peak_kib as f64 / 1024.0;
        let ok = status.is_some_and(|s| s.success())
            && wall < Duration::from_secs(1)
            && mib < 100.0
            && message.starts_with("refused: ");
        all_ok &= ok;
        let message: String = message.chars().take(150).collect();
        println!(
            "{what:<34} {:>9.1} {mib:>9.1}  {:<4}  {message}",
            wall.as_secs_f64() * 1e3,
            if ok { "yes" } else { "NO" }
        );
    }
    println!(
        "{}",
        if all_ok {
            "every hostile file refused in under 1 s and 100 MB"
        } else {
            "SOME HOSTILE FILE WAS NOT REFUSED QUICKLY AND CHEAPLY"
        }
    );
}

/// The child: read `file`, print peak memory (KiB) and the outcome on one line.
fn read(file: &Path) {
    let r = load(file, &Default::default());
    let peak = buoyant::util::timings::peak_rss_kib().unwrap_or(0);
    match r {
        Ok(m) => println!("{peak} READ {} triangles", m.triangles_read),
        Err(e) => println!("{peak} refused: {e}"),
    }
}

/// A file of `len` bytes that starts with `bytes` (the rest is a hole: no disk used).
fn sparse(dir: &Path, name: &str, bytes: &[u8], len: u64) -> PathBuf {
    let p = dir.join(name);
    let mut f = std::fs::File::create(&p).unwrap();
    f.write_all(bytes).unwrap();
    f.set_len(len).unwrap();
    p
}

fn header(n: u32) -> Vec<u8> {
    let mut h = vec![0u8; 80];
    h.extend(n.to_le_bytes());
    h
}

/// The hostile files of issue 13, and a few more.
fn make_files(d: &Path) -> Vec<(&'static str, PathBuf)> {
    let cube_obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\n\
                    f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";
    let mut files = vec![
        (
            "2 GiB sparse, header 100 M tris",
            sparse(d, "claims100m.stl", &header(100_000_000), 2 << 30),
        ),
        (
            "5 GB of 100 M zero triangles",
            sparse(
                d,
                "zeros5g.stl",
                &header(100_000_000),
                84 + 50 * 100_000_000,
            ),
        ),
        (
            "'solid x' + 1 GiB of zeros",
            sparse(d, "solidzeros.stl", b"solid x", 7 + (1 << 30)),
        ),
        (
            "1 GiB of zeros named .obj",
            sparse(d, "zeros.obj", b"", 1 << 30),
        ),
        ("10 MB line in an OBJ", {
            let p = d.join("longline.obj");
            std::fs::write(&p, format!("v 1 2 {}\n", "7".repeat(10 << 20))).unwrap();
            p
        }),
        ("OBJ named .stl", {
            let p = d.join("obj.stl");
            std::fs::write(&p, cube_obj).unwrap();
            p
        }),
        ("UTF-16 OBJ", {
            let p = d.join("utf16.obj");
            let b: Vec<u8> = [0xFF, 0xFE]
                .into_iter()
                .chain(cube_obj.encode_utf16().flat_map(|u| u.to_le_bytes()))
                .collect();
            std::fs::write(&p, b).unwrap();
            p
        }),
        ("directory named .stl", {
            let p = d.join("folder.stl");
            std::fs::create_dir(&p).unwrap();
            p
        }),
    ];
    #[cfg(unix)]
    {
        let zero = d.join("zero.stl");
        std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
        files.push(("symlink .stl -> /dev/zero", zero));
        let fifo = d.join("fifo.stl");
        let made = Command::new("mkfifo").arg(&fifo).status();
        if made.is_ok_and(|s| s.success()) {
            files.push(("FIFO named .stl", fifo));
        }
    }
    files
}
