//! A seeded fuzz-style test of mesh reading: the shipped small meshes, as binary STL and as an
//! ASCII STL and an OBJ rendering of them, are mutated (truncated, bytes flipped, faces duplicated
//! or dropped, junk inserted, numbers replaced) and each is analysed by the real binary. Every run
//! must succeed or exit 1 with a message naming the file: never a panic (exit 101), a signal or a
//! hang.
//!
//! The seed is printed; `BUOYANT_FUZZ_SEED=N cargo test --test fuzz -- --nocapture` runs another.

mod common;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{ExitStatus, Stdio};
use std::time::{Duration, Instant};

use buoyant::mesh::load;
use common::{bin, data};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

/// The seed used unless `BUOYANT_FUZZ_SEED` is set.
const DEFAULT_SEED: u64 = 0x00b0_0a47;
/// Mutated files per rendering of each mesh.
const CASES_PER_FILE: usize = 40;
/// Longest one run may take before it counts as hung.
const HANG: Duration = Duration::from_secs(20);

/// The shipped meshes fuzzed (all small).
const MESHES: [&str; 5] = [
    "cube_unit.stl",
    "box_barge_10x4x2.stl",
    "cylinder_r1_h2.stl",
    "cup_open.stl",
    "spot.stl",
];

/// `buoyant analyze FILE` with a kill after [`HANG`]: exit status, stderr and time taken.
fn analyze(file: &Path) -> (ExitStatus, String, Duration) {
    let mut child = bin()
        .args(["analyze", file.to_str().unwrap(), "--waterline", "40%"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run buoyant");
    let mut pipe = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = pipe.read_to_string(&mut s);
        s
    });
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > HANG {
            let _ = child.kill();
            let _ = child.wait();
            // Keep the file for the report (the test's folder goes with the panic).
            let keep = std::env::temp_dir().join(format!(
                "buoyant-fuzz-hung-{}",
                file.file_name().unwrap_or_default().to_string_lossy()
            ));
            let _ = std::fs::copy(file, &keep);
            panic!(
                "{} hung: killed after {HANG:?}, kept as {}",
                file.display(),
                keep.display()
            );
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    (status, reader.join().unwrap(), start.elapsed())
}

/// An ASCII STL and an OBJ rendering of a mesh (f64 coordinates, as Rust prints them).
fn renderings(path: &Path) -> (Vec<u8>, Vec<u8>) {
    let m = load(path, &Default::default()).unwrap().mesh;
    let (v, f) = (m.vertices(), m.faces());
    let mut stl = String::from("solid fuzz\n");
    for t in f {
        stl += " facet normal 0 0 0\n  outer loop\n";
        for &i in t {
            let p = v[i as usize];
            stl += &format!("   vertex {} {} {}\n", p[0], p[1], p[2]);
        }
        stl += "  endloop\n endfacet\n";
    }
    stl += "endsolid fuzz\n";
    let mut obj = String::from("# fuzz\no fuzz\n");
    for p in v {
        obj += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for (k, t) in f.iter().enumerate() {
        // Mix the reference forms and relative indices.
        let n = v.len() as i64;
        let r = |i: u32| match k % 3 {
            0 => format!("{}", i + 1),
            1 => format!("{}//{}", i + 1, 1),
            _ => format!("{}", i as i64 - n),
        };
        obj += &format!("f {} {} {}\n", r(t[0]), r(t[1]), r(t[2]));
    }
    (stl.into_bytes(), obj.into_bytes())
}

/// The kinds of file a mutation works on.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Binary,
    AsciiStl,
    Obj,
}

/// Byte ranges of the faces: 50-byte records, facet blocks (7 lines) or `f` lines.
fn face_ranges(bytes: &[u8], kind: Kind) -> Vec<(usize, usize)> {
    if kind == Kind::Binary {
        return (84..bytes.len().saturating_sub(49))
            .step_by(50)
            .map(|s| (s, s + 50))
            .collect();
    }
    let mut starts = vec![0];
    starts.extend(
        bytes
            .iter()
            .enumerate()
            .filter(|(_, b)| **b == b'\n')
            .map(|(i, _)| i + 1),
    );
    let lines: Vec<(usize, usize)> = starts.windows(2).map(|w| (w[0], w[1])).collect();
    match kind {
        Kind::Obj => lines
            .into_iter()
            .filter(|&(s, _)| bytes[s..].starts_with(b"f "))
            .collect(),
        _ => lines
            .iter()
            .enumerate()
            .filter(|(_, (s, _))| bytes[*s..].starts_with(b" facet"))
            .filter_map(|(i, &(s, _))| lines.get(i + 6).map(|&(_, e)| (s, e)))
            .collect(),
    }
}

/// Number tokens' byte ranges (text files).
fn number_ranges(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i].is_ascii_digit() || bytes[i] == b'-' {
            let s = i;
            while i < bytes.len() && !bytes[i].is_ascii_whitespace() {
                i += 1;
            }
            out.push((s, i));
        }
        i += 1;
    }
    out
}

/// One random mutation of `bytes` (a file of `kind`), and its name.
fn mutate(rng: &mut Pcg64, bytes: &[u8], kind: Kind) -> (Vec<u8>, String) {
    let mut b = bytes.to_vec();
    let faces = face_ranges(bytes, kind);
    let pick = |rng: &mut Pcg64, r: &[(usize, usize)]| r[rng.random_range(0..r.len())];
    match rng.random_range(0..8) {
        0 => {
            let at = rng.random_range(0..b.len());
            b.truncate(at);
            (b, format!("truncated at {at}"))
        }
        1 => {
            let k = rng.random_range(1..9);
            for _ in 0..k {
                let at = rng.random_range(0..b.len());
                b[at] ^= rng.random_range(1..=255u8);
            }
            (b, format!("{k} bytes flipped"))
        }
        2 => {
            let (s, e) = pick(rng, &faces);
            let face = b[s..e].to_vec();
            let at = pick(rng, &faces).0;
            b.splice(at..at, face);
            fix_count(&mut b, kind, rng, 1);
            (b, format!("face at {s} duplicated at {at}"))
        }
        3 => {
            let (s, e) = pick(rng, &faces);
            b.drain(s..e);
            fix_count(&mut b, kind, rng, -1);
            (b, format!("face at {s} dropped"))
        }
        4 => {
            let k = rng.random_range(1..64);
            let at = rng.random_range(0..=b.len());
            let junk: Vec<u8> = (0..k).map(|_| rng.random::<u8>()).collect();
            b.splice(at..at, junk);
            (b, format!("{k} random bytes at {at}"))
        }
        5 if kind != Kind::Binary => {
            let (s, e) = pick(rng, &number_ranges(bytes));
            let words: [&[u8]; 8] = [
                b"nan", b"inf", b"-0", b"1e400", b"1e308", b"0x10", b"1,5", b"",
            ];
            let w = words[rng.random_range(0..words.len())];
            b.splice(s..e, w.iter().copied());
            (
                b,
                format!("number at {s} replaced by {:?}", String::from_utf8_lossy(w)),
            )
        }
        6 => {
            // A face moved to a random byte (often mid-line).
            let (s, e) = pick(rng, &faces);
            let face = b[s..e].to_vec();
            b.drain(s..e);
            let at = rng.random_range(0..=b.len());
            b.splice(at..at, face);
            (b, format!("face at {s} moved to byte {at}"))
        }
        _ => {
            let k = rng.random_range(1..4);
            for _ in 0..k {
                let faces = face_ranges(&b, kind);
                if faces.len() > 1 {
                    let (s, e) = pick(rng, &faces);
                    b.drain(s..e);
                }
            }
            fix_count(&mut b, kind, rng, -(k as i64));
            (b, format!("{k} faces dropped"))
        }
    }
}

/// After adding or removing `delta` binary records, update the header's count (usually: a
/// wrong count is its own test).
fn fix_count(b: &mut [u8], kind: Kind, rng: &mut Pcg64, delta: i64) {
    if kind == Kind::Binary && b.len() >= 84 && rng.random_range(0..4) > 0 {
        let n = u32::from_le_bytes([b[80], b[81], b[82], b[83]]) as i64 + delta;
        b[80..84].copy_from_slice(&(n.max(0) as u32).to_le_bytes());
    }
}

#[test]
fn mutated_meshes_never_crash_or_hang_the_reader() {
    let seed = std::env::var("BUOYANT_FUZZ_SEED")
        .ok()
        .map(|s| {
            s.trim()
                .parse()
                .expect("BUOYANT_FUZZ_SEED must be an integer")
        })
        .unwrap_or(DEFAULT_SEED);
    println!("fuzz seed {seed} (set BUOYANT_FUZZ_SEED to run another)");
    let mut rng = Pcg64::seed_from_u64(seed);
    let dir = tempfile::tempdir().unwrap();
    let start = Instant::now();
    let (mut ok, mut refused, mut slowest) = (0, 0, (Duration::ZERO, String::new()));
    let mut failures = Vec::new();
    let mut case = 0;
    for mesh in MESHES {
        let path = data(mesh);
        let binary = std::fs::read(&path).unwrap();
        let (stl, obj) = renderings(&path);
        for (kind, bytes, ext) in [
            (Kind::Binary, &binary, "stl"),
            (Kind::AsciiStl, &stl, "stl"),
            (Kind::Obj, &obj, "obj"),
        ] {
            for _ in 0..CASES_PER_FILE {
                case += 1;
                let (mutated, what) = mutate(&mut rng, bytes, kind);
                let name = format!("case-{case:04}.{ext}");
                let file: PathBuf = dir.path().join(&name);
                std::fs::write(&file, &mutated).unwrap();
                let (status, err, took) = analyze(&file);
                let label = format!("{name} ({mesh}, {what})");
                if took > slowest.0 {
                    slowest = (took, label.clone());
                }
                match status.code() {
                    Some(0) => ok += 1,
                    Some(1) if err.contains(&name) => refused += 1,
                    _ => {
                        // Keep the file for the report.
                        let keep = std::env::temp_dir().join(format!("buoyant-fuzz-{seed}-{name}"));
                        let _ = std::fs::copy(&file, &keep);
                        failures.push(format!(
                            "{label}: {status}, kept as {}: {}",
                            keep.display(),
                            err.trim()
                        ));
                    }
                }
            }
        }
    }
    println!(
        "{case} cases in {:.1} s: {ok} read, {refused} refused with the file named; slowest {:.2} s \
         ({})",
        start.elapsed().as_secs_f64(),
        slowest.0.as_secs_f64(),
        slowest.1
    );
    assert!(
        failures.is_empty(),
        "seed {seed}: {} bad run(s):\n{}",
        failures.len(),
        failures.join("\n")
    );
}
