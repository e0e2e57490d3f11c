//! Benchmark of `analyze` on a generated 1,000,000-triangle closed mesh: load + weld + validate +
//! pose + hydrostatics wall time and peak memory.
//!
//! Run: `cargo run --release --example analyze_bench` (optionally a triangle count as argument).
//! The measurement runs in a fresh child process so its peak memory is the analysis alone.

use std::path::Path;
use std::time::Instant;

use buoyant::mesh::pose::{PoseSpec, pose};
use buoyant::mesh::shapes::torus;
use buoyant::mesh::{LoadOptions, load};
use buoyant::physics::hydrostatics::hydrostatics;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() == 4 && args[1] == "--measure" {
        measure(Path::new(&args[2]), args[3].parse().unwrap());
        return;
    }
    let tris: usize = args
        .get(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1_000_000);
    // A torus tilted so the waterline cuts it in a long wavy loop; nu * nv * 2 triangles.
    let nv = ((tris as f64 / 2.0 / 2.0).sqrt()) as usize;
    let nu = tris / 2 / nv;
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("torus.stl");
    let t0 = Instant::now();
    let mesh = torus([0.0, 0.0, 0.0], 200.0, 60.0, nu, nv)
        .into_mesh()
        .unwrap()
        .map_vertices(|p| [p[0], p[1] * 0.9 + p[2] * 0.3, p[2] * 0.9 - p[1] * 0.3]);
    mesh.write_stl(&file).unwrap();
    println!(
        "generated {} triangles ({} MB STL) in {:.2} s",
        mesh.faces().len(),
        std::fs::metadata(&file).unwrap().len() / 1_000_000,
        t0.elapsed().as_secs_f64()
    );
    drop(mesh);
    let exe = std::env::current_exe().unwrap();
    // The default tolerant weld three times, then exact welding once for comparison.
    let tolerance = buoyant::mesh::DEFAULT_WELD_TOLERANCE.to_string();
    for weld in [tolerance.as_str(), &tolerance, &tolerance, "0"] {
        let out = std::process::Command::new(&exe)
            .arg("--measure")
            .arg(&file)
            .arg(weld)
            .output()
            .unwrap();
        print!("{}", String::from_utf8_lossy(&out.stdout));
    }
}

/// Time one load (weld tolerance `weld`, fraction of the diagonal) and analysis; print a line.
fn measure(file: &Path, weld: f64) {
    let t = Instant::now();
    let opts = LoadOptions {
        weld_tolerance: weld,
        ..Default::default()
    };
    let loaded = load(file, &opts).unwrap();
    let t_load = t.elapsed();
    let posed = pose(&loaded.mesh, &PoseSpec::default()).unwrap();
    let t_pose = t.elapsed();
    let hs = hydrostatics(posed.mesh(), posed.height_mm() * 0.5);
    let t_all = t.elapsed();
    let peak = buoyant::util::timings::peak_rss_kib().unwrap_or(0) as f64 / 1024.0;
    println!(
        "{} triangles, weld tolerance {weld:e} ({} merged): load+weld+validate {:.0} ms, pose {:.0} ms, hydrostatics {:.0} ms, total {:.0} ms, \
         peak memory {:.0} MiB (V = {:.4e} mm3, waterplane {:.4e} mm2)",
        loaded.triangles_read,
        loaded.welded_vertices,
        t_load.as_secs_f64() * 1e3,
        (t_pose - t_load).as_secs_f64() * 1e3,
        (t_all - t_pose).as_secs_f64() * 1e3,
        t_all.as_secs_f64() * 1e3,
        peak,
        hs.displaced_volume_mm3,
        hs.waterplane.area_mm2
    );
}
