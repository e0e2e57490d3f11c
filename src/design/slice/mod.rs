//! Slicing: cut a closed, posed mesh into plywood layers of one sheet thickness (paper Sec. 7.2).
//!
//! The stack is built along a unit direction `n` (world frame, default +z). Layer `i` occupies
//! `s = p . n` in `[s0 + i t, s0 + (i + 1) t]`, `s0` being the lowest vertex, and its outline is the
//! mesh cross-section at the layer's mid-plane `s0 + (i + 1/2) t`, in the layer frame (u, v) in mm.
//! [`Slices::to_mesh`] turns the stack of prisms back into one closed, oriented triangle mesh, so
//! the hydrostatics can be run on the object that is actually built rather than on the input mesh.

mod manifold;
mod refine;
mod section;

use crate::util::geom2d::{self, Fill, Grid, MultiPolygon};
use crate::{Error, Result};

/// A triangle mesh: vertex positions (mm, world frame) and faces (counter-clockwise seen from outside).
pub type TriMesh = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// A right-handed orthonormal frame of the layer stack: `u x v = n`, `n` the slice direction.
///
/// For `n = +z` exactly, `u = +x` and `v = +y` exactly, so layer coordinates equal world x, y.
/// Otherwise (u, v) is the image of (x, y) under the smallest rotation taking +z to `n`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    u: [f64; 3],
    v: [f64; 3],
    n: [f64; 3],
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn unit(a: [f64; 3]) -> [f64; 3] {
    let l = dot(a, a).sqrt();
    [a[0] / l, a[1] / l, a[2] / l]
}

impl Frame {
    /// The frame whose normal is `dir` (normalised here). Fails on a zero or non-finite direction.
    pub fn new(dir: [f64; 3]) -> Result<Frame> {
        let len = dot(dir, dir).sqrt();
        if !len.is_finite() || len < 1e-12 {
            return Err(Error::Invalid(format!(
                "--slice-dir {},{},{} is not a direction: give three numbers, not all zero",
                dir[0], dir[1], dir[2]
            )));
        }
        let n = [dir[0] / len, dir[1] / len, dir[2] / len];
        if n == [0.0, 0.0, 1.0] {
            return Ok(Frame {
                u: [1.0, 0.0, 0.0],
                v: [0.0, 1.0, 0.0],
                n,
            });
        }
        let c = n[2];
        let u = if c < -1.0 + 1e-12 {
            // Straight down: the minimal rotation is not unique; turn half a turn about x.
            [1.0, 0.0, 0.0]
        } else {
            // Rodrigues: R = I + [k]x + [k]x^2 / (1 + c), k = z x n; u = R x.
            let k = [-n[1], n[0], 0.0];
            let f = 1.0 / (1.0 + c);
            [1.0 - f * k[1] * k[1], f * k[0] * k[1], -k[1]]
        };
        let u = unit(u);
        let u = unit([
            u[0] - dot(u, n) * n[0],
            u[1] - dot(u, n) * n[1],
            u[2] - dot(u, n) * n[2],
        ]);
        let v = cross(n, u);
        Ok(Frame { u, v, n })
    }

    /// First in-layer axis (unit, world frame).
    pub fn u(&self) -> [f64; 3] {
        self.u
    }

    /// Second in-layer axis (unit, world frame).
    pub fn v(&self) -> [f64; 3] {
        self.v
    }

    /// Slice direction, the layer normal (unit, world frame).
    pub fn n(&self) -> [f64; 3] {
        self.n
    }

    /// World point (mm) to layer coordinates `[u, v, s]` (mm).
    pub fn to_layer(&self, p: [f64; 3]) -> [f64; 3] {
        [dot(p, self.u), dot(p, self.v), dot(p, self.n)]
    }

    /// Layer coordinates (u, v) at height `s_mm` along `n` to a world point (mm).
    pub fn to_world(&self, uv: [f64; 2], s_mm: f64) -> [f64; 3] {
        let (u, v, n) = (self.u, self.v, self.n);
        [
            uv[0] * u[0] + uv[1] * v[0] + s_mm * n[0],
            uv[0] * u[1] + uv[1] * v[1] + s_mm * n[1],
            uv[0] * u[2] + uv[1] * v[2] + s_mm * n[2],
        ]
    }
}

/// The layer stack of a sliced mesh.
///
/// Guarantees:
/// - `len() = ceil(extent / t)` layers (extent = max - min of `p . n` over the vertices, with a
///   1e-9 relative tolerance so an exact multiple does not gain an empty layer); layer `i` spans
///   `[s0 + i t, s0 + (i + 1) t]`. The top layer may stick out above the model by up to `t / 2`
///   (when the model's remainder above the last full layer is at least `t / 2`), and when that
///   remainder is thinner than `t / 2` the top layer's mid-plane lies above the model: that layer is
///   empty and the sliver of model above `s0 + (len - 1) t` is dropped. Both are the slicing error
///   of mid-plane sampling; the bottom behaves the same way (the lowest `t / 2` is represented by
///   the first layer's mid-plane section).
/// - Each outline is the cross-section at the layer's mid-plane, normalised by i_overlay on the
///   stack's [`Grid`]: outer rings counter-clockwise, holes clockwise, no self-intersections,
///   overlapping shells merged (non-zero winding), coordinates exact grid values in mm.
/// - A vertex lying exactly on a mid-plane counts as above it, so faces lying in a mid-plane and
///   vertices on it never break a loop: the outline is the limit of sections just below the plane.
#[derive(Debug, Clone)]
pub struct Slices {
    frame: Frame,
    s0_mm: f64,
    thickness_mm: f64,
    grid: Grid,
    layers: Vec<MultiPolygon>,
}

/// Most layers a stack may have; more means a unit mistake, and would exhaust memory.
const MAX_LAYERS: usize = 100_000;

/// Slices a closed, outward-oriented triangle mesh (mm) into layers of `thickness_mm` along `dir`.
///
/// `vertices` and `faces` are in the posed world frame. Errors: a non-finite or out-of-range input,
/// a non-positive thickness, a flat mesh, or a cross-section that does not close (an internal
/// error: meshes reach the slicer closed; the message names the layer and the mesh edge).
pub fn slice(
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
    dir: [f64; 3],
    thickness_mm: f64,
) -> Result<Slices> {
    if !(thickness_mm.is_finite() && thickness_mm > 0.0) {
        return Err(Error::Invalid(format!(
            "--thickness must be a positive length in mm, got {thickness_mm}"
        )));
    }
    if faces.is_empty() {
        return Err(Error::Invalid(
            "cannot slice an empty mesh (no faces)".into(),
        ));
    }
    let frame = Frame::new(dir)?;
    let nv = vertices.len();
    for (fi, f) in faces.iter().enumerate() {
        if let Some(&bad) = f.iter().find(|&&k| k as usize >= nv) {
            return Err(Error::Invalid(format!(
                "face {fi} refers to vertex {bad}, but the mesh has {nv} vertices"
            )));
        }
    }
    let (s, uv, max_abs) = project(&frame, vertices)?;
    let s0 = s.iter().copied().fold(f64::INFINITY, f64::min);
    let s1 = s.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let extent = s1 - s0;
    if extent.is_nan() || extent <= 0.0 {
        return Err(Error::Invalid(
            "the mesh is flat along the slice direction: nothing to slice".into(),
        ));
    }
    // Layer i is its section at its mid-plane s0 + (i + 1/2) t: the stack holds the layers whose
    // mid-plane is at or under the top (one through the top face still cuts the full section),
    // so it never ends in an empty layer. extent > 0, so this is 0 or more.
    let n_layers = (extent / thickness_mm - 0.5 + 1e-9).floor() + 1.0;
    if n_layers < 1.0 {
        return Err(Error::Invalid(format!(
            "the posed model is {extent:.3} mm tall along the up direction, less than half a \
             {thickness_mm} mm layer: there is nothing to cut. Give the size it should have \
             (--height MM or --scale F) or the unit its file is in (--units mm|cm|m|in)"
        )));
    }
    if n_layers > MAX_LAYERS as f64 {
        return Err(Error::Invalid(format!(
            "a {extent:.1} mm tall model in {thickness_mm} mm layers needs {n_layers:.0} layers \
             (more than {MAX_LAYERS}); check --thickness and the model's units"
        )));
    }
    let n_layers = n_layers as usize;
    let grid = Grid::covering(max_abs);
    let planes = section::MidPlanes {
        s0,
        t: thickness_mm,
        n: n_layers,
    };
    let layers = section::sections(faces, &s, &uv, planes, &grid)?;
    Ok(Slices {
        frame,
        s0_mm: s0,
        thickness_mm,
        grid,
        layers,
    })
}

/// Each vertex's height `s` along `n` and layer coordinates (u, v), and the largest |u| or |v|
/// (mm); fails on a non-finite coordinate.
fn project(frame: &Frame, vertices: &[[f64; 3]]) -> Result<(Vec<f64>, Vec<[f64; 2]>, f64)> {
    let nv = vertices.len();
    let mut s = Vec::with_capacity(nv);
    let mut uv = Vec::with_capacity(nv);
    let mut max_abs: f64 = 0.0;
    for (k, p) in vertices.iter().enumerate() {
        if !p.iter().all(|c| c.is_finite()) {
            return Err(Error::Invalid(format!(
                "vertex {k} has a non-finite coordinate {p:?}"
            )));
        }
        let l = frame.to_layer(*p);
        max_abs = max_abs.max(l[0].abs()).max(l[1].abs());
        uv.push([l[0], l[1]]);
        s.push(l[2]);
    }
    Ok((s, uv, max_abs))
}

impl Slices {
    /// A stack from given outlines (layer coordinates, mm), normalised as [`slice()`] does; for
    /// synthetic stacks and tests. Fails on a bad direction, thickness or coordinate.
    pub fn from_outlines(
        dir: [f64; 3],
        s0_mm: f64,
        thickness_mm: f64,
        outlines: Vec<MultiPolygon>,
    ) -> Result<Slices> {
        if !(thickness_mm.is_finite() && thickness_mm > 0.0 && s0_mm.is_finite()) {
            return Err(Error::Invalid(format!(
                "a layer stack needs a positive thickness and a finite start, got {thickness_mm} mm and {s0_mm} mm"
            )));
        }
        let frame = Frame::new(dir)?;
        let mut max_abs: f64 = 0.0;
        for (i, mp) in outlines.iter().enumerate() {
            for r in geom2d::rings(mp) {
                for p in r {
                    if !(p[0].is_finite() && p[1].is_finite()) {
                        return Err(Error::Invalid(format!(
                            "layer {i}: non-finite outline point {p:?}"
                        )));
                    }
                    max_abs = max_abs.max(p[0].abs()).max(p[1].abs());
                }
            }
        }
        let grid = Grid::covering(max_abs);
        let layers = outlines
            .iter()
            .map(|mp| geom2d::normalize(&grid, &geom2d::rings(mp), Fill::NonZero))
            .collect();
        Ok(Slices {
            frame,
            s0_mm,
            thickness_mm,
            grid,
            layers,
        })
    }

    /// The layer frame.
    pub fn frame(&self) -> &Frame {
        &self.frame
    }

    /// Start of the stack along `n` (mm): the lowest vertex's `p . n`.
    pub fn s0_mm(&self) -> f64 {
        self.s0_mm
    }

    /// Layer thickness (mm).
    pub fn thickness_mm(&self) -> f64 {
        self.thickness_mm
    }

    /// The snapping grid every polygon of this stack (and of the stages built on it) lives on.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// Number of layers.
    pub fn len(&self) -> usize {
        self.layers.len()
    }

    /// Whether the stack has no layers.
    pub fn is_empty(&self) -> bool {
        self.layers.is_empty()
    }

    /// Outline of layer `i` (mm, layer frame). Panics if `i >= len()`.
    pub fn layer(&self, i: usize) -> &MultiPolygon {
        &self.layers[i]
    }

    /// All outlines, bottom to top.
    pub fn layers(&self) -> &[MultiPolygon] {
        &self.layers
    }

    /// `[bottom, top]` of layer `i` along `n` (mm).
    pub fn span_mm(&self, i: usize) -> [f64; 2] {
        [self.plane_mm(i), self.plane_mm(i + 1)]
    }

    /// Mid-plane of layer `i` along `n` (mm), where its outline was taken.
    pub fn mid_mm(&self, i: usize) -> f64 {
        self.s0_mm + (i as f64 + 0.5) * self.thickness_mm
    }

    /// Interface plane `k` along `n` (mm): `k = 0` is the bottom of layer 0, `k = len()` the top.
    pub fn plane_mm(&self, k: usize) -> f64 {
        self.s0_mm + k as f64 * self.thickness_mm
    }

    /// Area of layer `i` (mm2).
    pub fn area_mm2(&self, i: usize) -> f64 {
        geom2d::multi_area(&self.layers[i])
    }

    /// Volume of the stack of prisms (mm3): sum of layer areas times the thickness.
    pub fn volume_mm3(&self) -> f64 {
        (0..self.len()).map(|i| self.area_mm2(i)).sum::<f64>() * self.thickness_mm
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Axis-aligned box [0,a]x[0,b]x[0,c] as 8 vertices and 12 outward faces.
    pub(crate) fn box_mesh(a: f64, b: f64, c: f64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let v = vec![
            [0.0, 0.0, 0.0],
            [a, 0.0, 0.0],
            [a, b, 0.0],
            [0.0, b, 0.0],
            [0.0, 0.0, c],
            [a, 0.0, c],
            [a, b, c],
            [0.0, b, c],
        ];
        let f = vec![
            [0, 2, 1],
            [0, 3, 2],
            [4, 5, 6],
            [4, 6, 7],
            [0, 1, 5],
            [0, 5, 4],
            [1, 2, 6],
            [1, 6, 5],
            [2, 3, 7],
            [2, 7, 6],
            [3, 0, 4],
            [3, 4, 7],
        ];
        (v, f)
    }

    #[test]
    fn frame_is_identity_for_z_and_right_handed_otherwise() {
        let f = Frame::new([0.0, 0.0, 1.0]).unwrap();
        assert_eq!(
            (f.u(), f.v(), f.n()),
            ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0])
        );
        for d in [
            [1.0, 2.0, 3.0],
            [0.0, 0.0, -1.0],
            [1.0, 0.0, 0.0],
            [0.3, -0.2, -0.9],
        ] {
            let f = Frame::new(d).unwrap();
            let c = cross(f.u(), f.v());
            assert!(
                c.iter().zip(f.n()).all(|(a, b)| (a - b).abs() < 1e-12),
                "u x v != n for {d:?}"
            );
            assert!(dot(f.u(), f.n()).abs() < 1e-12 && dot(f.u(), f.u()) - 1.0 < 1e-12);
            let p = [3.0, -4.0, 5.0];
            let l = f.to_layer(p);
            let q = f.to_world([l[0], l[1]], l[2]);
            assert!((0..3).all(|k| (p[k] - q[k]).abs() < 1e-12));
        }
        assert!(Frame::new([0.0, 0.0, 0.0]).is_err());
        assert!(Frame::new([f64::NAN, 0.0, 1.0]).is_err());
    }

    #[test]
    fn box_with_top_on_a_mid_plane_keeps_full_sections() {
        // 10 x 4 x 2.5 with t = 1: mid-planes 0.5, 1.5, 2.5; the top face lies in the last one.
        let (v, f) = box_mesh(10.0, 4.0, 2.5);
        let s = slice(&v, &f, [0.0, 0.0, 1.0], 1.0).unwrap();
        assert_eq!(s.len(), 3);
        for i in 0..3 {
            assert_eq!(s.area_mm2(i), 40.0, "layer {i}");
            assert_eq!(s.layer(i).len(), 1);
            assert!(geom2d::ring_signed_area(&s.layer(i)[0].outer) > 0.0);
        }
    }

    #[test]
    fn no_layer_is_empty_and_a_model_under_half_a_layer_is_refused() {
        let (v, f) = box_mesh(2.0, 2.0, 3.0);
        assert_eq!(slice(&v, &f, [0.0, 0.0, 1.0], 1.0).unwrap().len(), 3);
        // Mid-plane 3.5 is above the top at 3.2: no fourth, empty layer.
        let (v, f) = box_mesh(2.0, 2.0, 3.2);
        let s = slice(&v, &f, [0.0, 0.0, 1.0], 1.0).unwrap();
        assert_eq!(s.len(), 3);
        assert!((0..3).all(|i| s.area_mm2(i) == 4.0));
        let (v, f) = box_mesh(2.0, 2.0, 3.6);
        assert_eq!(slice(&v, &f, [0.0, 0.0, 1.0], 1.0).unwrap().len(), 4);
        // Thinner than half a layer: nothing to cut, and the message says what to give.
        let (v, f) = box_mesh(20.0, 20.0, 0.94);
        let e = slice(&v, &f, [0.0, 0.0, 1.0], 3.175)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("0.940 mm tall") && e.contains("--height") && e.contains("--units"),
            "{e}"
        );
    }

    #[test]
    fn open_mesh_is_an_error_naming_the_layer() {
        let (v, mut f) = box_mesh(1.0, 1.0, 1.0);
        f.remove(6);
        let e = slice(&v, &f, [0.0, 0.0, 1.0], 0.5).unwrap_err().to_string();
        assert!(e.contains("layer 0") && e.contains("not closed"), "{e}");
        assert!(slice(&v, &f, [0.0, 0.0, 1.0], 0.0).is_err());
        assert!(
            slice(&v, &[[0, 1, 99]], [0.0, 0.0, 1.0], 1.0)
                .unwrap_err()
                .to_string()
                .contains("vertex 99")
        );
        let (v, f) = box_mesh(1.0, 1.0, 1.0);
        let e = slice(&v, &f, [0.0, 0.0, 1.0], 1e-6)
            .unwrap_err()
            .to_string();
        assert!(e.contains("--thickness") && e.contains("layers"), "{e}");
        let flat = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        assert!(
            slice(&flat, &[[0, 1, 2], [0, 2, 1]], [0.0, 0.0, 1.0], 1.0)
                .unwrap_err()
                .to_string()
                .contains("flat")
        );
    }

    #[test]
    fn touching_boxes_merge_into_one_section() {
        // Two boxes sharing the face x = 1 (separate vertex sets): one 2 x 1 rectangle.
        let (mut v, mut f) = box_mesh(1.0, 1.0, 1.0);
        let (v2, f2) = box_mesh(1.0, 1.0, 1.0);
        let off = v.len() as u32;
        v.extend(v2.iter().map(|p| [p[0] + 1.0, p[1], p[2]]));
        f.extend(f2.iter().map(|t| [t[0] + off, t[1] + off, t[2] + off]));
        let s = slice(&v, &f, [0.0, 0.0, 1.0], 0.25).unwrap();
        for i in 0..s.len() {
            assert_eq!(s.layer(i).len(), 1, "layer {i}");
            assert!((s.area_mm2(i) - 2.0).abs() < 1e-9);
        }
    }

    /// Loads a shipped test STL, scaled uniformly by `scale` (model units to mm).
    pub(crate) fn load_stl(name: &str, scale: f64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
        let mut file = std::fs::File::open(&path).expect("test mesh present");
        let m = stl_io::read_stl(&mut file).expect("valid STL");
        let v = m
            .vertices
            .iter()
            .map(|p| {
                [
                    p[0] as f64 * scale,
                    p[1] as f64 * scale,
                    p[2] as f64 * scale,
                ]
            })
            .collect();
        let f = m
            .faces
            .iter()
            .map(|t| t.vertices.map(|k| k as u32))
            .collect();
        (v, f)
    }

    /// Signed volume (mm3) of a closed triangle mesh.
    pub(crate) fn mesh_volume(v: &[[f64; 3]], f: &[[u32; 3]]) -> f64 {
        f.iter()
            .map(|t| {
                let (a, b, c) = (v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]);
                dot(a, cross(b, c))
            })
            .sum::<f64>()
            / 6.0
    }

    /// Asserts every directed edge appears exactly once and its reverse exactly once.
    pub(crate) fn assert_closed_oriented(f: &[[u32; 3]], what: &str) {
        let mut count: std::collections::BTreeMap<(u32, u32), i32> = Default::default();
        for t in f {
            assert!(
                t[0] != t[1] && t[1] != t[2] && t[0] != t[2],
                "{what}: degenerate face {t:?}"
            );
            for e in 0..3 {
                *count.entry((t[e], t[(e + 1) % 3])).or_default() += 1;
            }
        }
        for (&(a, b), &c) in &count {
            if c != 1 {
                let faces: Vec<_> = f
                    .iter()
                    .filter(|t| {
                        (0..3).any(|e| {
                            (t[e], t[(e + 1) % 3]) == (a, b) || (t[e], t[(e + 1) % 3]) == (b, a)
                        })
                    })
                    .collect();
                panic!("{what}: directed edge {a}->{b} used {c} times; faces {faces:?}");
            }
            assert_eq!(
                count.get(&(b, a)),
                Some(&1),
                "{what}: edge {a}->{b} has no opposite"
            );
        }
    }
}
