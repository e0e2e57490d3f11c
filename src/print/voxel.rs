//! Voxels of a closed mesh's interior, and which of them lie at least a given distance from the surface.
//!
//! A [`VoxelGrid`] covers the mesh's bounding box with cubes of edge `size_mm`; a voxel is inside when
//! its centre is (winding number along its vertical column, exact for the polyhedron). The clearance
//! test uses the exact point-to-triangle distance, not a distance-field estimate.

use rayon::prelude::*;

use crate::mesh::Mesh;

/// A regular grid of cubic voxels over a box, with an inside flag per voxel.
#[derive(Debug, Clone)]
pub struct VoxelGrid {
    origin: [f64; 3],
    size_mm: f64,
    dims: [usize; 3],
    inside: Vec<bool>,
}

impl VoxelGrid {
    /// Voxelise the interior of `mesh` with cubes of `size_mm`.
    pub fn of_mesh(mesh: &Mesh, size_mm: f64) -> VoxelGrid {
        let (lo, hi) = mesh.bounds();
        let dims = [0, 1, 2].map(|k| (((hi[k] - lo[k]) / size_mm).ceil() as usize).max(1));
        // Centre the grid on the box so the leftover is split evenly.
        let origin = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]) - 0.5 * dims[k] as f64 * size_mm);
        let (nx, ny, nz) = (dims[0], dims[1], dims[2]);
        // Crossings of each vertical column (through voxel centres) with the surface: (z, +-1).
        let mut crossings: Vec<Vec<(f64, i32)>> = vec![Vec::new(); nx * ny];
        for f in 0..mesh.faces().len() {
            let t = mesh.triangle(f);
            let d = (t[1][0] - t[0][0]) * (t[2][1] - t[0][1])
                - (t[1][1] - t[0][1]) * (t[2][0] - t[0][0]);
            if d == 0.0 {
                continue;
            }
            let (x0, x1) = (
                t[0][0].min(t[1][0]).min(t[2][0]),
                t[0][0].max(t[1][0]).max(t[2][0]),
            );
            let (y0, y1) = (
                t[0][1].min(t[1][1]).min(t[2][1]),
                t[0][1].max(t[1][1]).max(t[2][1]),
            );
            let i0 = (((x0 - origin[0]) / size_mm - 0.5).ceil().max(0.0)) as usize;
            let i1 = (((x1 - origin[0]) / size_mm - 0.5).floor()).min(nx as f64 - 1.0);
            let j0 = (((y0 - origin[1]) / size_mm - 0.5).ceil().max(0.0)) as usize;
            let j1 = (((y1 - origin[1]) / size_mm - 0.5).floor()).min(ny as f64 - 1.0);
            if i1 < 0.0 || j1 < 0.0 {
                continue;
            }
            for i in i0..=i1 as usize {
                for j in j0..=j1 as usize {
                    let q = [
                        origin[0] + (i as f64 + 0.5) * size_mm,
                        origin[1] + (j as f64 + 0.5) * size_mm,
                    ];
                    let xy = t.map(|v| [v[0], v[1]]);
                    let s = crate::mesh::covers_perturbed(xy[0], xy[1], xy[2], q) as i32;
                    if s == 0 {
                        continue;
                    }
                    let z = plane_z(t, q);
                    // A face seen counter-clockwise from above faces up: leaving the solid upward.
                    crossings[i * ny + j].push((z, -s));
                }
            }
        }
        let columns: Vec<Vec<bool>> = crossings
            .into_par_iter()
            .map(|mut c| {
                c.sort_by(|a, b| a.0.total_cmp(&b.0));
                let mut col = vec![false; nz];
                let mut w = 0;
                let mut k = 0;
                for (iz, cell) in col.iter_mut().enumerate() {
                    let z = origin[2] + (iz as f64 + 0.5) * size_mm;
                    while k < c.len() && c[k].0 < z {
                        w += c[k].1;
                        k += 1;
                    }
                    *cell = w > 0;
                }
                col
            })
            .collect();
        let mut inside = vec![false; nx * ny * nz];
        for (ij, col) in columns.into_iter().enumerate() {
            inside[ij * nz..(ij + 1) * nz].copy_from_slice(&col);
        }
        VoxelGrid {
            origin,
            size_mm,
            dims,
            inside,
        }
    }

    /// Corner of voxel (0, 0, 0) (mm).
    pub fn origin(&self) -> [f64; 3] {
        self.origin
    }
    /// Voxel edge (mm).
    pub fn size_mm(&self) -> f64 {
        self.size_mm
    }
    /// Voxels along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }
    /// Linear index of voxel (i, j, k): z fastest.
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (i * self.dims[1] + j) * self.dims[2] + k
    }
    /// Centre of voxel (i, j, k) (mm).
    pub fn center(&self, i: usize, j: usize, k: usize) -> [f64; 3] {
        let s = self.size_mm;
        [
            self.origin[0] + (i as f64 + 0.5) * s,
            self.origin[1] + (j as f64 + 0.5) * s,
            self.origin[2] + (k as f64 + 0.5) * s,
        ]
    }
    /// Whether voxel (i, j, k)'s centre is inside the mesh.
    pub fn is_inside(&self, i: usize, j: usize, k: usize) -> bool {
        self.inside[self.index(i, j, k)]
    }
    /// Number of inside voxels.
    pub fn inside_count(&self) -> usize {
        self.inside.iter().filter(|&&b| b).count()
    }

    /// Inside voxels whose centre is at least `clearance_mm` from every triangle of `mesh`, as
    /// (i, j, k) in index order.
    pub fn clear_of_surface(&self, mesh: &Mesh, clearance_mm: f64) -> Vec<[usize; 3]> {
        let [nx, ny, nz] = self.dims;
        let s = self.size_mm;
        // Mark voxels near any triangle: for each triangle, the voxels in its box grown by the clearance.
        let near: Vec<std::sync::atomic::AtomicBool> = (0..nx * ny * nz)
            .map(|_| std::sync::atomic::AtomicBool::new(false))
            .collect();
        let r2 = clearance_mm * clearance_mm;
        (0..mesh.faces().len()).into_par_iter().for_each(|f| {
            let t = mesh.triangle(f);
            let mut lo = [0usize; 3];
            let mut hi = [0usize; 3];
            for k in 0..3 {
                let a = t[0][k].min(t[1][k]).min(t[2][k]) - clearance_mm;
                let b = t[0][k].max(t[1][k]).max(t[2][k]) + clearance_mm;
                lo[k] = (((a - self.origin[k]) / s - 0.5).ceil().max(0.0)) as usize;
                let h = ((b - self.origin[k]) / s - 0.5).floor();
                if h < 0.0 {
                    return;
                }
                hi[k] = (h as usize).min(self.dims[k] - 1);
                if lo[k] > hi[k] {
                    return;
                }
            }
            for i in lo[0]..=hi[0] {
                for j in lo[1]..=hi[1] {
                    for k in lo[2]..=hi[2] {
                        let idx = self.index(i, j, k);
                        if !self.inside[idx] || near[idx].load(std::sync::atomic::Ordering::Relaxed)
                        {
                            continue;
                        }
                        if point_triangle_dist2(self.center(i, j, k), t) < r2 {
                            near[idx].store(true, std::sync::atomic::Ordering::Relaxed);
                        }
                    }
                }
            }
        });
        let mut out = Vec::new();
        for i in 0..nx {
            for j in 0..ny {
                for k in 0..nz {
                    let idx = self.index(i, j, k);
                    if self.inside[idx] && !near[idx].load(std::sync::atomic::Ordering::Relaxed) {
                        out.push([i, j, k]);
                    }
                }
            }
        }
        out
    }
}

/// Squared distance from `p` to the triangle `t` (closest point by Voronoi regions of the triangle).
pub fn point_triangle_dist2(p: [f64; 3], t: [[f64; 3]; 3]) -> f64 {
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let (a, b, c) = (t[0], t[1], t[2]);
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let (d1, d2) = (dot(ab, ap), dot(ac, ap));
    let at = |q: [f64; 3]| {
        let d = sub(p, q);
        dot(d, d)
    };
    let lerp =
        |u: [f64; 3], v: [f64; 3], s: f64| [u[0] + s * v[0], u[1] + s * v[1], u[2] + s * v[2]];
    if d1 <= 0.0 && d2 <= 0.0 {
        return at(a);
    }
    let bp = sub(p, b);
    let (d3, d4) = (dot(ab, bp), dot(ac, bp));
    if d3 >= 0.0 && d4 <= d3 {
        return at(b);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return at(lerp(a, ab, d1 / (d1 - d3)));
    }
    let cp = sub(p, c);
    let (d5, d6) = (dot(ab, cp), dot(ac, cp));
    if d6 >= 0.0 && d5 <= d6 {
        return at(c);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return at(lerp(a, ac, d2 / (d2 - d6)));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return at(lerp(b, sub(c, b), w));
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    at([
        a[0] + ab[0] * v + ac[0] * w,
        a[1] + ab[1] * v + ac[1] * w,
        a[2] + ab[2] * v + ac[2] * w,
    ])
}

/// Height over `q` (mm) of the plane through triangle `t`, which covers `q` seen from above.
fn plane_z(t: [[f64; 3]; 3], q: [f64; 2]) -> f64 {
    let o = |a: [f64; 3], b: [f64; 3], p: [f64; 2]| {
        (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
    };
    let d = o(t[0], t[1], [t[2][0], t[2][1]]);
    let (wa, wb, wc) = (
        o(t[1], t[2], q) / d,
        o(t[2], t[0], q) / d,
        o(t[0], t[1], q) / d,
    );
    wa * t[0][2] + wb * t[1][2] + wc * t[2][2]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::shapes::{cuboid, uv_sphere};

    #[test]
    fn distance_regions() {
        let t = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        assert_eq!(point_triangle_dist2([0.2, 0.2, 3.0], t), 9.0);
        assert_eq!(point_triangle_dist2([-1.0, -1.0, 0.0], t), 2.0);
        assert!((point_triangle_dist2([1.0, 1.0, 0.0], t) - 0.5).abs() < 1e-15);
        assert_eq!(point_triangle_dist2([0.5, -2.0, 0.0], t), 4.0);
    }

    #[test]
    fn box_voxels_and_clearance() {
        let m = cuboid([0.0; 3], [10.0, 6.0, 4.0]).into_mesh().unwrap();
        let g = VoxelGrid::of_mesh(&m, 1.0);
        assert_eq!(g.inside_count(), 240);
        // Centres 1.5 or more from every face: x in 1.5..8.5, y 1.5..4.5, z 1.5..2.5.
        assert_eq!(g.clear_of_surface(&m, 1.5).len(), 8 * 4 * 2);
    }

    #[test]
    fn sphere_voxel_volume() {
        let m = uv_sphere([0.0; 3], 10.0, 64, 128).into_mesh().unwrap();
        let g = VoxelGrid::of_mesh(&m, 0.5);
        let v = g.inside_count() as f64 * 0.125;
        let exact = m.volume_and_centroid().0;
        assert!((v - exact).abs() / exact < 0.01, "{v} vs {exact}");
    }
}
