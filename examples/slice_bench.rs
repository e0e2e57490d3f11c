//! Benchmark of the planar-piece geometry: spot scaled to 3,700 cm3, 1/8 in layers, 2 mm pixels.
//!
//! Run with `cargo run --release --example slice_bench [MESH.stl]`. Prints the median wall time of
//! each stage over several runs, the layer count and the pixel count.

use std::time::Instant;

use buoyant::design::pixels::{FillGrid, cut_layers};
use buoyant::design::regions::Regions;
use buoyant::design::slice::slice;
use buoyant::mesh::shapes::cad_plate;

const TARGET_VOLUME_MM3: f64 = 3.7e6;
const THICKNESS_MM: f64 = 3.175;
const PIXEL_MM: f64 = 2.0;
const WALL_MM: f64 = 4.0;
const OVERLAP_MM: f64 = 2.0;
const DENSITY_G_CM3: f64 = 0.63;
const RUNS: usize = 7;

fn median_ms(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> anyhow::Result<()> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| format!("{}/tests/data/spot.stl", env!("CARGO_MANIFEST_DIR")));
    let mut file = std::fs::File::open(&path)?;
    let m = stl_io::read_stl(&mut file)?;
    let raw: Vec<[f64; 3]> = m
        .vertices
        .iter()
        .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64])
        .collect();
    let faces: Vec<[u32; 3]> = m
        .faces
        .iter()
        .map(|t| t.vertices.map(|k| k as u32))
        .collect();
    // Scale uniformly so the mesh encloses the target volume (divergence theorem).
    let vol: f64 = faces
        .iter()
        .map(|t| {
            let (a, b, c) = (raw[t[0] as usize], raw[t[1] as usize], raw[t[2] as usize]);
            a[0] * (b[1] * c[2] - b[2] * c[1])
                + a[1] * (b[2] * c[0] - b[0] * c[2])
                + a[2] * (b[0] * c[1] - b[1] * c[0])
        })
        .sum::<f64>()
        / 6.0;
    let k = (TARGET_VOLUME_MM3 / vol).cbrt();
    let verts: Vec<[f64; 3]> = raw.iter().map(|p| [p[0] * k, p[1] * k, p[2] * k]).collect();
    let height = verts.iter().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max)
        - verts.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
    println!(
        "mesh {path}: {} triangles, scaled x{k:.3} to {:.0} cm3, {height:.1} mm tall",
        faces.len(),
        TARGET_VOLUME_MM3 / 1000.0
    );
    println!(
        "layers {THICKNESS_MM} mm, wall {WALL_MM} mm, overlap {OVERLAP_MM} mm, pixel {PIXEL_MM} mm, {RUNS} runs (median)"
    );

    let (mut t_slice, mut t_regions, mut t_pixels, mut t_total) = (vec![], vec![], vec![], vec![]);
    let (mut t_cut, mut t_mesh) = (vec![], vec![]);
    let (mut layers, mut pixels, mut stack_cm3, mut mesh_faces) = (0, 0, 0.0, 0);
    for _ in 0..RUNS {
        let t0 = Instant::now();
        let s = slice(&verts, &faces, [0.0, 0.0, 1.0], THICKNESS_MM)?;
        let t1 = Instant::now();
        let r = Regions::new(&s, WALL_MM, OVERLAP_MM)?;
        let t2 = Instant::now();
        let g = FillGrid::new(&s, &r, PIXEL_MM, DENSITY_G_CM3)?;
        let t3 = Instant::now();
        // Not part of the budget: cut-outs for an LP-like removal (everything above a tilted
        // plane goes), and the prism-stack mesh.
        let removed: Vec<Vec<(i32, i32)>> = (0..s.len())
            .map(|i| {
                g.layer_pixels(i)
                    .iter()
                    .filter(|p| p.centroid_mm[2] > 0.35 * height + 0.1 * p.centroid_mm[0])
                    .map(|p| (p.col, p.row))
                    .collect()
            })
            .collect();
        let t4 = Instant::now();
        let _cuts = cut_layers(&s, &r, &g, &removed)?;
        let t5 = Instant::now();
        let (_, mf) = s.to_mesh()?;
        let t6 = Instant::now();
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
        t_slice.push(ms(t0, t1));
        t_regions.push(ms(t1, t2));
        t_pixels.push(ms(t2, t3));
        t_total.push(ms(t0, t3));
        t_cut.push(ms(t4, t5));
        t_mesh.push(ms(t5, t6));
        layers = s.len();
        pixels = g.len();
        stack_cm3 = s.volume_mm3() / 1000.0;
        mesh_faces = mf.len();
    }
    println!("layers: {layers}");
    println!("pixels (fill variables): {pixels}");
    println!("stack volume: {stack_cm3:.1} cm3");
    println!("slice:   {:8.2} ms", median_ms(t_slice));
    println!("regions: {:8.2} ms", median_ms(t_regions));
    println!("pixels:  {:8.2} ms", median_ms(t_pixels));
    println!(
        "total (slice + regions + pixels): {:8.2} ms",
        median_ms(t_total)
    );
    println!(
        "cut-outs (pixels above a tilted plane removed): {:8.2} ms",
        median_ms(t_cut)
    );
    println!(
        "to_mesh ({mesh_faces} triangles): {:8.2} ms",
        median_ms(t_mesh)
    );
    cad_case()
}

/// A CAD-like plate (vertical holes and bosses, f32 vertices as in an STL) at 3.1 mm: its walls
/// make consecutive outlines coincide, the case of issue 13.
fn cad_case() -> anyhow::Result<()> {
    let plate = cad_plate()?;
    let verts: Vec<[f64; 3]> = plate
        .vertices
        .iter()
        .map(|p| p.map(|c| c as f32 as f64))
        .collect();
    let (mut t_slice, mut t_mesh, mut faces) = (vec![], vec![], 0);
    for _ in 0..RUNS {
        let t0 = Instant::now();
        let s = slice(&verts, &plate.faces, [0.0, 0.0, 1.0], 3.1)?;
        let t1 = Instant::now();
        faces = s.to_mesh()?.1.len();
        let t2 = Instant::now();
        t_slice.push((t1 - t0).as_secs_f64() * 1e3);
        t_mesh.push((t2 - t1).as_secs_f64() * 1e3);
    }
    println!(
        "cad plate ({} triangles, 3.1 mm): slice {:.2} ms, to_mesh ({faces} triangles) {:.2} ms",
        plate.faces.len(),
        median_ms(t_slice),
        median_ms(t_mesh)
    );
    Ok(())
}
