//! Closed shapes generated in code (boxes, spheres, tori, terraced CAD-like parts), for tests,
//! samples and benchmarks.
//!
//! Each generator returns an indexed triangle soup that is closed and outward-oriented (or inward
//! with `inward`, for voids); [`Mesh::from_indexed`] validates it.

use std::path::Path;

use std::collections::BTreeMap;

use crate::mesh::Mesh;
use crate::util::geom2d::ring_contains;
use crate::{Error, Result};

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

/// One region of a terraced (2.5D) CAD-like part: a closed ring and the height of the part's top
/// face over it. The part stands on z = 0; its height field is `top_mm` inside `ring` and outside
/// every `inner` region. A height of 0 is a through-hole.
#[derive(Debug, Clone, PartialEq)]
pub struct Terrace {
    /// Boundary (mm), counter-clockwise seen from above, at least 3 points.
    pub ring: Vec<[f64; 2]>,
    /// Height of the top face over the region (mm); 0 makes the region a through-hole.
    pub top_mm: f64,
    /// Regions strictly inside `ring` and disjoint from each other, with their own heights
    /// (a boss or step when higher, a pocket or hole when lower). A hole has none.
    pub inner: Vec<Terrace>,
}

impl Terrace {
    /// A region with no inner regions.
    pub fn new(ring: Vec<[f64; 2]>, top_mm: f64) -> Terrace {
        Terrace {
            ring,
            top_mm,
            inner: Vec::new(),
        }
    }

    /// This region with `inner` added inside it.
    pub fn with(mut self, inner: Terrace) -> Terrace {
        self.inner.push(inner);
        self
    }
}

/// A counter-clockwise axis-aligned rectangle ring from `(x0, y0)` to `(x1, y1)` (mm).
pub fn rect_ring(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<[f64; 2]> {
    vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
}

/// A counter-clockwise regular `segments`-gon inscribed in the circle of radius `r` (mm) around
/// `center`, its first vertex at angle `phase_deg`: how CAD exports a cylinder's outline.
pub fn circle_ring(center: [f64; 2], r: f64, segments: usize, phase_deg: f64) -> Vec<[f64; 2]> {
    let n = segments.max(3);
    (0..n)
        .map(|k| {
            let a = phase_deg.to_radians() + std::f64::consts::TAU * k as f64 / n as f64;
            [center[0] + r * a.cos(), center[1] + r * a.sin()]
        })
        .collect()
}

/// The closed, outward-oriented solid of a terraced part standing on z = 0, as a CAD exporter
/// writes it: every vertical wall one quad (two long triangles) per ring edge from the lower to the
/// higher neighbouring face, every flat face a constrained Delaunay triangulation of its rings.
/// Fails on a non-finite coordinate or a triangulation error; crossing or touching rings give a
/// mesh that [`Mesh::from_indexed`] rejects.
pub fn terraced(root: &Terrace) -> Result<Soup> {
    let mut b = TerraceBuilder::default();
    let mut holes = Vec::new();
    collect_holes(root, &mut holes);
    // Bottom face: everything under the part except the through-holes, facing down.
    b.face(&root.ring, &holes, 0.0, false)?;
    b.region(root, 0.0)?;
    Ok(Soup {
        vertices: b.vertices,
        faces: b.faces,
    })
}

/// The rings of every through-hole (height 0) among the regions inside `t`.
fn collect_holes<'a>(t: &'a Terrace, out: &mut Vec<&'a [[f64; 2]]>) {
    for c in &t.inner {
        if c.top_mm == 0.0 {
            out.push(&c.ring);
        } else {
            collect_holes(c, out);
        }
    }
}

/// Vertex store and faces of [`terraced`]: one vertex per exact position.
#[derive(Default)]
struct TerraceBuilder {
    index: BTreeMap<[u64; 3], u32>,
    vertices: Vec<[f64; 3]>,
    faces: Vec<[u32; 3]>,
}

impl TerraceBuilder {
    fn vertex(&mut self, p: [f64; 2], z: f64) -> u32 {
        let vertices = &mut self.vertices;
        *self
            .index
            .entry([p[0].to_bits(), p[1].to_bits(), z.to_bits()])
            .or_insert_with(|| {
                vertices.push([p[0], p[1], z]);
                (vertices.len() - 1) as u32
            })
    }

    /// The walls of region `t` (its parent's face at `parent_mm`), its top face and its inner
    /// regions, recursively.
    fn region(&mut self, t: &Terrace, parent_mm: f64) -> Result<()> {
        let h = t.top_mm;
        if !h.is_finite() || h < 0.0 {
            return Err(Error::Invalid(format!(
                "a terrace height must be a finite length >= 0 mm, got {h}"
            )));
        }
        let (lo, hi) = (h.min(parent_mm), h.max(parent_mm));
        let n = t.ring.len();
        // A ring level with its surroundings has no wall (the two faces meet along it).
        let walls = if lo < hi && n >= 3 { n } else { 0 };
        for j in 0..walls {
            let (a, c) = (t.ring[j], t.ring[(j + 1) % n]);
            let (a0, c0) = (self.vertex(a, lo), self.vertex(c, lo));
            let (a1, c1) = (self.vertex(a, hi), self.vertex(c, hi));
            // Material is inside the ring when it stands higher than its surroundings.
            if h > parent_mm {
                self.faces.extend([[a0, c0, c1], [a0, c1, a1]]);
            } else {
                self.faces.extend([[a0, c1, c0], [a0, a1, c1]]);
            }
        }
        if h > 0.0 {
            let inner: Vec<&[[f64; 2]]> = t.inner.iter().map(|c| c.ring.as_slice()).collect();
            self.face(&t.ring, &inner, h, true)?;
        }
        for c in &t.inner {
            self.region(c, h)?;
        }
        Ok(())
    }

    /// Triangulates the flat face `outer` minus `holes` at height `z` (mm), facing up or down.
    fn face(&mut self, outer: &[[f64; 2]], holes: &[&[[f64; 2]]], z: f64, up: bool) -> Result<()> {
        use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};
        let bad = |e: String| Error::Invalid(format!("terraced face at z = {z} mm: {e}"));
        let mut cdt: ConstrainedDelaunayTriangulation<Point2<f64>> =
            ConstrainedDelaunayTriangulation::new();
        let mut ids: BTreeMap<usize, u32> = BTreeMap::new();
        for ring in std::iter::once(outer).chain(holes.iter().copied()) {
            let mut hs = Vec::with_capacity(ring.len());
            for p in ring {
                let h = cdt
                    .insert(Point2::new(p[0], p[1]))
                    .map_err(|e| bad(format!("{e:?}")))?;
                ids.insert(h.index(), self.vertex(*p, z));
                hs.push(h);
            }
            for j in 0..hs.len() {
                let (h0, h1) = (hs[j], hs[(j + 1) % hs.len()]);
                if h0 != h1 && cdt.try_add_constraint(h0, h1).is_empty() {
                    return Err(bad("rings cross".into()));
                }
            }
        }
        for f in cdt.inner_faces() {
            let p = f.positions();
            let c = [
                (p[0].x + p[1].x + p[2].x) / 3.0,
                (p[0].y + p[1].y + p[2].y) / 3.0,
            ];
            if !ring_contains(outer, c) || holes.iter().any(|h| ring_contains(h, c)) {
                continue;
            }
            let v = f.vertices().map(|h| ids[&h.fix().index()]);
            // spade's faces are counter-clockwise seen from above.
            self.faces.push(if up { v } else { [v[0], v[2], v[1]] });
        }
        Ok(())
    }
}

/// A CAD-like test part in inch dimensions: a 4.5 x 3 in plate 3/8 in thick with six vertical
/// holes, three bored bosses standing on it (one 1.125 in tall overall, 28.575 mm), a raised step
/// and a blind pocket. Heights land on 1/8 in layer interfaces and mid-planes.
pub fn cad_plate() -> Result<Soup> {
    const IN: f64 = 25.4;
    let mut plate = Terrace::new(rect_ring(0.0, 0.0, 4.5 * IN, 3.0 * IN), 0.375 * IN);
    for (k, (x, y)) in [
        (0.25, 0.25),
        (4.25, 0.25),
        (4.25, 2.75),
        (0.25, 2.75),
        (2.0, 0.5),
        (2.5, 2.5),
    ]
    .into_iter()
    .enumerate()
    {
        let ring = circle_ring([x * IN, y * IN], 0.0625 * IN, 24 + 4 * k, 0.0);
        plate = plate.with(Terrace::new(ring, 0.0));
    }
    for (x, y, r, bore, top, n) in [
        (1.0, 1.5, 0.375, 0.125, 1.125, 48),
        (3.5, 1.0, 0.25, 0.0625, 0.875, 40),
        (3.5, 2.0, 0.3125, 0.1875, 0.6875, 64),
    ] {
        let boss = Terrace::new(circle_ring([x * IN, y * IN], r * IN, n, 7.5), top * IN).with(
            Terrace::new(circle_ring([x * IN, y * IN], bore * IN, n / 2, 0.0), 0.0),
        );
        plate = plate.with(boss);
    }
    let step = Terrace::new(
        rect_ring(1.75 * IN, 1.0 * IN, 2.75 * IN, 2.0 * IN),
        0.5 * IN,
    )
    .with(Terrace::new(
        circle_ring([2.25 * IN, 1.5 * IN], 0.125 * IN, 32, 0.0),
        0.0,
    ));
    let pocket = Terrace::new(
        rect_ring(0.5 * IN, 0.5 * IN, 1.25 * IN, 0.875 * IN),
        0.125 * IN,
    );
    terraced(&plate.with(step).with(pocket))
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

    #[test]
    fn terraced_parts_are_closed_with_the_volume_of_their_height_field() {
        // A 10 x 10 x 2 plate, a 2 x 2 hole, a 2 x 2 boss 3 tall overall, a 2 x 2 pocket 1 deep.
        let t = Terrace::new(rect_ring(0.0, 0.0, 10.0, 10.0), 2.0)
            .with(Terrace::new(rect_ring(1.0, 1.0, 3.0, 3.0), 0.0))
            .with(Terrace::new(rect_ring(5.0, 5.0, 7.0, 7.0), 3.0))
            .with(Terrace::new(rect_ring(5.0, 1.0, 7.0, 3.0), 1.0));
        let m = terraced(&t).unwrap().into_mesh().unwrap();
        let v = m.volume_and_centroid().0;
        assert!((v - (200.0 - 8.0 + 4.0 - 4.0)).abs() < 1e-9, "{v}");
        let m = cad_plate().unwrap().into_mesh().unwrap();
        assert_eq!(m.shell_count(), 1);
        let (lo, hi) = m.bounds();
        assert_eq!((lo[2], hi[2]), (0.0, 28.575));
    }
}
