//! Closed shapes generated in code (boxes, spheres, tori), for tests, samples and benchmarks.
//!
//! Each generator returns an indexed triangle soup that is closed and outward-oriented (or inward
//! with `inward`, for voids); [`Mesh::from_indexed`] validates it.

use std::path::Path;

use crate::Result;
use crate::mesh::Mesh;

/// Indexed triangles: positions (mm) and faces.
#[derive(Debug, Clone, Default)]
pub struct Soup {
    /// Positions (mm).
    pub vertices: Vec<[f64; 3]>,
    /// Triangles, counter-clockwise seen from outside.
    pub faces: Vec<[u32; 3]>,
}

impl Soup {
    /// Append another soup (a further shell).
    pub fn join(mut self, other: Soup) -> Soup {
        let off = self.vertices.len() as u32;
        self.vertices.extend(other.vertices);
        self.faces.extend(
            other
                .faces
                .into_iter()
                .map(|f| [f[0] + off, f[1] + off, f[2] + off]),
        );
        self
    }

    /// Reverse every face (turn a solid into a void).
    pub fn inverted(mut self) -> Soup {
        for f in &mut self.faces {
            f.swap(1, 2);
        }
        self
    }

    /// Validate into a mesh.
    pub fn into_mesh(self) -> Result<Mesh> {
        Ok(Mesh::from_indexed(self.vertices, self.faces, Path::new("<generated>"))?.0)
    }
}

/// An axis-aligned box from `lo` to `hi` (mm).
pub fn cuboid(lo: [f64; 3], hi: [f64; 3]) -> Soup {
    let vertices = (0..8)
        .map(|i| {
            [
                if i & 1 == 0 { lo[0] } else { hi[0] },
                if i & 2 == 0 { lo[1] } else { hi[1] },
                if i & 4 == 0 { lo[2] } else { hi[2] },
            ]
        })
        .collect();
    let faces = vec![
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    Soup { vertices, faces }
}

/// A UV sphere of radius `r` (mm) with `rings` latitude bands and `segments` longitudes.
pub fn uv_sphere(center: [f64; 3], r: f64, rings: usize, segments: usize) -> Soup {
    let (rings, segments) = (rings.max(2), segments.max(3));
    let mut v = vec![[center[0], center[1], center[2] - r]];
    for i in 1..rings {
        let th = std::f64::consts::PI * i as f64 / rings as f64;
        let (z, s) = (-th.cos(), th.sin());
        for j in 0..segments {
            let ph = std::f64::consts::TAU * j as f64 / segments as f64;
            v.push([
                center[0] + r * s * ph.cos(),
                center[1] + r * s * ph.sin(),
                center[2] + r * z,
            ]);
        }
    }
    v.push([center[0], center[1], center[2] + r]);
    let top = (v.len() - 1) as u32;
    let at = |i: usize, j: usize| (1 + (i - 1) * segments + j % segments) as u32;
    let mut f = Vec::new();
    for j in 0..segments {
        f.push([0, at(1, j + 1), at(1, j)]);
        f.push([top, at(rings - 1, j), at(rings - 1, j + 1)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segments {
            let (a, b, c, d) = (at(i, j), at(i, j + 1), at(i + 1, j), at(i + 1, j + 1));
            f.push([a, b, d]);
            f.push([a, d, c]);
        }
    }
    Soup {
        vertices: v,
        faces: f,
    }
}

/// A torus around the vertical axis through `center`: ring radius `big_r`, tube radius `small_r`
/// (mm), `nu` steps around the ring and `nv` around the tube.
pub fn torus(center: [f64; 3], big_r: f64, small_r: f64, nu: usize, nv: usize) -> Soup {
    let (nu, nv) = (nu.max(3), nv.max(3));
    let mut v = Vec::with_capacity(nu * nv);
    for i in 0..nu {
        let u = std::f64::consts::TAU * i as f64 / nu as f64;
        for j in 0..nv {
            let w = std::f64::consts::TAU * j as f64 / nv as f64;
            let rr = big_r + small_r * w.cos();
            v.push([
                center[0] + rr * u.cos(),
                center[1] + rr * u.sin(),
                center[2] + small_r * w.sin(),
            ]);
        }
    }
    let at = |i: usize, j: usize| ((i % nu) * nv + j % nv) as u32;
    let mut f = Vec::with_capacity(2 * nu * nv);
    for i in 0..nu {
        for j in 0..nv {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1));
            f.push([a, b, d]);
            f.push([a, d, c]);
        }
    }
    Soup {
        vertices: v,
        faces: f,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_shapes_are_closed_with_expected_volume() {
        let b = cuboid([0.0; 3], [2.0, 3.0, 4.0]).into_mesh().unwrap();
        assert!((b.volume_and_centroid().0 - 24.0).abs() < 1e-12);
        let s = uv_sphere([0.0; 3], 1.0, 64, 128).into_mesh().unwrap();
        let v = s.volume_and_centroid().0;
        assert!(
            (v / (4.0 / 3.0 * std::f64::consts::PI) - 1.0).abs() < 2e-3,
            "{v}"
        );
        let t = torus([0.0; 3], 3.0, 1.0, 128, 64).into_mesh().unwrap();
        let v = t.volume_and_centroid().0;
        let exact = 2.0 * std::f64::consts::PI.powi(2) * 3.0;
        assert!((v - exact).abs() / exact < 3e-3, "{v}");
    }
}
