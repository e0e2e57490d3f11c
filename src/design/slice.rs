//! Slicing: cut a closed, posed mesh into plywood layers of one sheet thickness (paper Sec. 7.2).
//!
//! The stack is built along a unit direction `n` (world frame, default +z). Layer `i` occupies
//! `s = p . n` in `[s0 + i t, s0 + (i + 1) t]`, `s0` being the lowest vertex, and its outline is the
//! mesh cross-section at the layer's mid-plane `s0 + (i + 1/2) t`, in the layer frame (u, v) in mm.
//! [`Slices::to_mesh`] turns the stack of prisms back into one closed, oriented triangle mesh, so
//! the hydrostatics can be run on the object that is actually built rather than on the input mesh.

use rustc_hash::FxHashMap;

use crate::util::geom2d::{self, BoolOp, Fill, Grid, MultiPolygon, Polygon};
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

/// One directed piece of a cross-section, keyed by the mesh edges it starts and ends on.
struct Seg {
    start_key: (u32, u32),
    end_key: (u32, u32),
    from: [f64; 2],
}

/// Slices a closed, outward-oriented triangle mesh (mm) into layers of `thickness_mm` along `dir`.
///
/// `vertices` and `faces` are in the posed world frame. Errors: a non-finite or out-of-range input,
/// a non-positive thickness, a flat mesh, or a cross-section that does not close (the mesh is open;
/// the message names the layer and the mesh edge).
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
    let s0 = s.iter().copied().fold(f64::INFINITY, f64::min);
    let s1 = s.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let extent = s1 - s0;
    if extent.is_nan() || extent <= 0.0 {
        return Err(Error::Invalid(
            "the mesh is flat along the slice direction: nothing to slice".into(),
        ));
    }
    let n_layers = ((extent / thickness_mm) * (1.0 - 1e-9)).ceil().max(1.0);
    if n_layers > MAX_LAYERS as f64 {
        return Err(Error::Invalid(format!(
            "a {extent:.1} mm tall model in {thickness_mm} mm layers needs {n_layers:.0} layers \
             (more than {MAX_LAYERS}); check --thickness and the model's units"
        )));
    }
    let n_layers = n_layers as usize;
    let grid = Grid::covering(max_abs);
    let mid = |i: usize| s0 + (i as f64 + 0.5) * thickness_mm;

    // Bucket the cross-section pieces of every face by layer.
    let mut segs: Vec<Vec<Seg>> = (0..n_layers).map(|_| Vec::new()).collect();
    let edge_point = |a: u32, b: u32, h: f64| -> [f64; 2] {
        // Canonical order so both faces of an edge compute bit-identical points.
        let (lo, hi) = if a < b {
            (a as usize, b as usize)
        } else {
            (b as usize, a as usize)
        };
        if s[lo] == h {
            return uv[lo];
        }
        if s[hi] == h {
            return uv[hi];
        }
        let t = (h - s[lo]) / (s[hi] - s[lo]);
        [
            uv[lo][0] + t * (uv[hi][0] - uv[lo][0]),
            uv[lo][1] + t * (uv[hi][1] - uv[lo][1]),
        ]
    };
    for f in faces {
        let fs = [s[f[0] as usize], s[f[1] as usize], s[f[2] as usize]];
        let lo = fs[0].min(fs[1]).min(fs[2]);
        let hi = fs[0].max(fs[1]).max(fs[2]);
        // Layers whose mid-plane h satisfies lo < h <= hi (a vertex at h counts as above).
        let mut i0 = (((lo - s0) / thickness_mm) - 0.5).floor().max(0.0) as usize;
        while i0 < n_layers && mid(i0) <= lo {
            i0 += 1;
        }
        let mut i = i0;
        while i < n_layers && mid(i) <= hi {
            let h = mid(i);
            let above = [fs[0] >= h, fs[1] >= h, fs[2] >= h];
            let (mut start, mut end) = (None, None);
            for e in 0..3 {
                let (a, b) = (e, (e + 1) % 3);
                if above[a] && !above[b] {
                    start = Some((f[a], f[b]));
                } else if !above[a] && above[b] {
                    end = Some((f[a], f[b]));
                }
            }
            if let (Some((a, b)), Some((c, d))) = (start, end) {
                // The face on the far side of the end edge traverses it d -> c as its start edge.
                segs[i].push(Seg {
                    start_key: (a, b),
                    end_key: (d, c),
                    from: edge_point(a, b, h),
                });
            }
            i += 1;
        }
    }

    let mut layers = Vec::with_capacity(n_layers);
    for (i, layer_segs) in segs.iter().enumerate() {
        let loops = chain(layer_segs).map_err(|(a, b)| {
            Error::Invalid(format!(
                "layer {i} (mid-plane s = {:.4} mm): the cross-section does not close at mesh edge {a}-{b}; \
                 the mesh is not closed",
                mid(i)
            ))
        })?;
        let refs: Vec<&[[f64; 2]]> = loops.iter().map(Vec::as_slice).collect();
        layers.push(geom2d::normalize(&grid, &refs, Fill::NonZero));
    }
    Ok(Slices {
        frame,
        s0_mm: s0,
        thickness_mm,
        grid,
        layers,
    })
}

/// Chains the pieces of one section into closed loops; on failure returns the open mesh edge.
fn chain(segs: &[Seg]) -> std::result::Result<Vec<Vec<[f64; 2]>>, (u32, u32)> {
    // Start keys sorted once; a binary search finds the successor (deterministic, no hashing order).
    let mut starts: Vec<((u32, u32), usize)> = segs
        .iter()
        .enumerate()
        .map(|(k, g)| (g.start_key, k))
        .collect();
    starts.sort_unstable();
    let mut next_free: Vec<usize> = vec![0; starts.len()];
    for (j, _) in starts.iter().enumerate() {
        next_free[j] = j;
    }
    let mut used = vec![false; segs.len()];
    let mut loops = Vec::new();
    for first in 0..segs.len() {
        if used[first] {
            continue;
        }
        let mut ring: Vec<[f64; 2]> = Vec::new();
        let mut cur = first;
        loop {
            used[cur] = true;
            let p = segs[cur].from;
            if ring.last() != Some(&p) {
                ring.push(p);
            }
            let key = segs[cur].end_key;
            if key == segs[first].start_key {
                break;
            }
            let lo = starts.partition_point(|e| e.0 < key);
            let mut found = None;
            let mut j = lo;
            while j < starts.len() && starts[j].0 == key {
                if !used[starts[j].1] {
                    found = Some(starts[j].1);
                    break;
                }
                j += 1;
            }
            match found {
                Some(k) => cur = k,
                None => return Err(key),
            }
        }
        while ring.len() > 1 && ring.first() == ring.last() {
            ring.pop();
        }
        if ring.len() >= 3 {
            loops.push(ring);
        }
    }
    Ok(loops)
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

    /// The stack of prisms as one closed, outward-oriented triangle mesh in the world frame (mm).
    ///
    /// Side walls for every ring of every layer; at each interface plane the exposed caps
    /// `A_i \ A_{i+1}` (facing +n) and `A_{i+1} \ A_i` (facing -n), triangulated by a constrained
    /// Delaunay triangulation. Every edge of a wall or cap is split at every vertex of its plane
    /// lying on it, so there are no T-junctions: each edge is shared by exactly two faces with
    /// opposite directions. (The one exception is two layers touching only along an edge from
    /// opposite sides, a non-manifold solid; there the edge has four faces, two each way.)
    /// The enclosed volume equals [`Slices::volume_mm3`] to rounding.
    pub fn to_mesh(&self) -> Result<TriMesh> {
        let n = self.len();
        let mut mesh = MeshBuilder::default();
        // Plane k's cap polygons and every 2D vertex lying in it.
        let mut plane_points: Vec<PlanePoints> = Vec::with_capacity(n + 1);
        let mut caps: Vec<(MultiPolygon, MultiPolygon)> = Vec::with_capacity(n + 1);
        let empty: MultiPolygon = Vec::new();
        for k in 0..=n {
            let below = if k > 0 { &self.layers[k - 1] } else { &empty };
            let above = if k < n { &self.layers[k] } else { &empty };
            // The fine grid keeps new crossing points within a hair of both edges they split.
            let up = geom2d::boolean_fine(&self.grid, below, above, BoolOp::Difference);
            let down = geom2d::boolean_fine(&self.grid, above, below, BoolOp::Difference);
            let mut pts = Vec::new();
            for mp in [below, above, &up, &down] {
                for r in geom2d::rings(mp) {
                    pts.extend_from_slice(r);
                }
            }
            plane_points.push(PlanePoints::new(pts, 4.0 * self.grid.fine_resolution_mm()));
            caps.push((up, down));
        }
        // Side walls.
        for (i, layer) in self.layers.iter().enumerate() {
            let (sb, st) = (self.plane_mm(i), self.plane_mm(i + 1));
            for ring in geom2d::rings(layer) {
                for j in 0..ring.len() {
                    let (a, b) = (ring[j], ring[(j + 1) % ring.len()]);
                    let bottom = plane_points[i].split(a, b);
                    let top = plane_points[i + 1].split(a, b);
                    let bi: Vec<u32> = bottom
                        .iter()
                        .map(|p| mesh.vertex(&self.frame, i, *p, sb))
                        .collect();
                    let ti: Vec<u32> = top
                        .iter()
                        .map(|p| mesh.vertex(&self.frame, i + 1, *p, st))
                        .collect();
                    ladder(&bottom, &bi, &top, &ti, a, b, &mut mesh.faces);
                }
            }
        }
        // Caps.
        for (k, (up, down)) in caps.iter().enumerate() {
            if up.is_empty() && down.is_empty() {
                continue;
            }
            let s = self.plane_mm(k);
            let tris = triangulate_caps(up, down, &plane_points[k])
                .map_err(|m| Error::Invalid(format!("interface plane {k} (s = {s:.4} mm): {m}")))?;
            for (t, facing_up) in tris {
                let idx = t.map(|p| mesh.vertex(&self.frame, k, p, s));
                mesh.faces.push(if facing_up {
                    idx
                } else {
                    [idx[0], idx[2], idx[1]]
                });
            }
        }
        make_manifold(&mesh.vertices, &mesh.faces)
    }
}

/// Resolves edges shared by more than two faces (layers touching along an edge, rings touching at a
/// vertex) into a 2-manifold: faces around such an edge are sorted by angle and paired across the
/// solid wedges they bound, then every vertex is split into one copy per fan of faces that the
/// pairing connects around it. Copies share their position; the solid is unchanged.
fn make_manifold(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Result<TriMesh> {
    let nf = faces.len();
    let mut edges: FxHashMap<(u32, u32), Vec<(usize, usize)>> = FxHashMap::default();
    for (f, t) in faces.iter().enumerate() {
        for j in 0..3 {
            let (a, b) = (t[j], t[(j + 1) % 3]);
            edges.entry((a.min(b), a.max(b))).or_default().push((f, j));
        }
    }
    // partner[3 f + j]: the (face, edge slot) glued to edge slot j of face f.
    let mut partner = vec![usize::MAX; 3 * nf];
    let forward = |f: usize, j: usize| faces[f][j] < faces[f][(j + 1) % 3];
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let mut keys: Vec<&(u32, u32)> = edges.keys().collect();
    keys.sort_unstable();
    for key in keys {
        let list = &edges[key];
        let open = || {
            Error::Invalid(format!(
                "the layer stack is not closed at edge {}-{}",
                key.0, key.1
            ))
        };
        if list.len() == 2 {
            let ((f, i), (g, j)) = (list[0], list[1]);
            if forward(f, i) == forward(g, j) {
                return Err(open());
            }
            partner[3 * f + i] = 3 * g + j;
            partner[3 * g + j] = 3 * f + i;
            continue;
        }
        if !list.len().is_multiple_of(2) {
            return Err(open());
        }
        let (a, b) = (vertices[key.0 as usize], vertices[key.1 as usize]);
        let axis = unit(sub(b, a));
        let helper = if axis[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let x = unit(cross(axis, helper));
        let y = cross(axis, x);
        // (angle of the face around the edge, material lies towards increasing angle, slot)
        let mut around: Vec<(f64, bool, usize, usize)> = list
            .iter()
            .map(|&(f, j)| {
                let t = faces[f];
                let c = vertices[t[(j + 2) % 3] as usize];
                let w = sub(c, a);
                let theta = dot(w, y).atan2(dot(w, x));
                let normal = cross(
                    sub(vertices[t[1] as usize], vertices[t[0] as usize]),
                    sub(vertices[t[2] as usize], vertices[t[0] as usize]),
                );
                let tangent = cross(axis, w);
                (theta, dot(normal, tangent) < 0.0, f, j)
            })
            .collect();
        around.sort_by(|p, q| p.0.total_cmp(&q.0));
        let m = around.len();
        for k in 0..m {
            let (_, ccw, f, i) = around[k];
            if ccw {
                let (_, ccw_next, g, j) = around[(k + 1) % m];
                if ccw_next || forward(f, i) == forward(g, j) {
                    return Err(open());
                }
                partner[3 * f + i] = 3 * g + j;
                partner[3 * g + j] = 3 * f + i;
            }
        }
    }
    // Union the corners that meet at one vertex across glued edges.
    let mut parent: Vec<usize> = (0..3 * nf).collect();
    fn find(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    for f in 0..nf {
        for j in 0..3 {
            let p = partner[3 * f + j];
            if p == usize::MAX {
                return Err(Error::Invalid(
                    "the layer stack has an unpaired edge".into(),
                ));
            }
            let (g, k) = (p / 3, p % 3);
            // Edge slot j of f runs corner j -> j+1; slot k of g runs the other way.
            for (cf, cg) in [
                (3 * f + j, 3 * g + (k + 1) % 3),
                (3 * f + (j + 1) % 3, 3 * g + k),
            ] {
                let (rf, rg) = (find(&mut parent, cf), find(&mut parent, cg));
                if rf != rg {
                    parent[rf.max(rg)] = rf.min(rg);
                }
            }
        }
    }
    let mut new_index = vec![u32::MAX; 3 * nf];
    let mut out_v = Vec::with_capacity(vertices.len());
    let mut out_f = Vec::with_capacity(nf);
    for f in 0..nf {
        let mut t = [0u32; 3];
        for j in 0..3 {
            let r = find(&mut parent, 3 * f + j);
            if new_index[r] == u32::MAX {
                new_index[r] = out_v.len() as u32;
                out_v.push(vertices[faces[f][j] as usize]);
            }
            t[j] = new_index[r];
        }
        out_f.push(t);
    }
    Ok((out_v, out_f))
}

/// Deduplicating vertex store for [`Slices::to_mesh`]: one vertex per (plane, exact 2D point).
#[derive(Default)]
struct MeshBuilder {
    index: FxHashMap<(usize, u64, u64), u32>,
    vertices: Vec<[f64; 3]>,
    faces: Vec<[u32; 3]>,
}

impl MeshBuilder {
    fn vertex(&mut self, frame: &Frame, plane: usize, p: [f64; 2], s: f64) -> u32 {
        let key = (plane, p[0].to_bits(), p[1].to_bits());
        let vertices = &mut self.vertices;
        *self.index.entry(key).or_insert_with(|| {
            vertices.push(frame.to_world(p, s));
            (vertices.len() - 1) as u32
        })
    }
}

/// The distinct 2D vertices of one interface plane, sorted by x for range queries.
struct PlanePoints {
    pts: Vec<[f64; 2]>,
    tol_mm: f64,
}

impl PlanePoints {
    fn new(mut pts: Vec<[f64; 2]>, tol_mm: f64) -> Self {
        pts.sort_unstable_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
        pts.dedup();
        PlanePoints { pts, tol_mm }
    }

    /// `a`, then every plane vertex within `tol_mm` of the open segment a-b in order, then `b`.
    fn split(&self, a: [f64; 2], b: [f64; 2]) -> Vec<[f64; 2]> {
        let tol = self.tol_mm;
        let (x0, x1) = (a[0].min(b[0]) - tol, a[0].max(b[0]) + tol);
        let (y0, y1) = (a[1].min(b[1]) - tol, a[1].max(b[1]) + tol);
        let d = [b[0] - a[0], b[1] - a[1]];
        let l2 = d[0] * d[0] + d[1] * d[1];
        let mut inner: Vec<(f64, [f64; 2])> = Vec::new();
        if l2 > 0.0 {
            let start = self.pts.partition_point(|p| p[0] < x0);
            for p in &self.pts[start..] {
                if p[0] > x1 {
                    break;
                }
                if p[1] < y0 || p[1] > y1 || *p == a || *p == b {
                    continue;
                }
                let w = [p[0] - a[0], p[1] - a[1]];
                let t = (w[0] * d[0] + w[1] * d[1]) / l2;
                let c = w[0] * d[1] - w[1] * d[0];
                if t > 0.0 && t < 1.0 && c * c <= tol * tol * l2 {
                    inner.push((t, *p));
                }
            }
        }
        inner.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut out = Vec::with_capacity(inner.len() + 2);
        out.push(a);
        out.extend(inner.into_iter().map(|(_, p)| p));
        out.push(b);
        out
    }
}

/// Triangulates one wall strip: bottom chain and top chain both run from `a` to `b`.
fn ladder(
    bottom: &[[f64; 2]],
    bi: &[u32],
    top: &[[f64; 2]],
    ti: &[u32],
    a: [f64; 2],
    b: [f64; 2],
    faces: &mut Vec<[u32; 3]>,
) {
    let d = [b[0] - a[0], b[1] - a[1]];
    let param = |p: [f64; 2]| (p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1];
    let (mut i, mut j) = (0, 0);
    while i + 1 < bottom.len() || j + 1 < top.len() {
        let advance_bottom = if i + 1 >= bottom.len() {
            false
        } else if j + 1 >= top.len() {
            true
        } else {
            param(bottom[i + 1]) <= param(top[j + 1])
        };
        if advance_bottom {
            faces.push([bi[i], bi[i + 1], ti[j]]);
            i += 1;
        } else {
            faces.push([bi[i], ti[j + 1], ti[j]]);
            j += 1;
        }
    }
}

type CapTriangles = Vec<([[f64; 2]; 3], bool)>;

/// Triangulates the up-facing and down-facing caps of one plane together (constrained Delaunay),
/// with every ring edge split at the plane's vertices, and labels each triangle by flood fill
/// from the ring edges (the region left of a ring edge is inside its cap).
fn triangulate_caps(
    up: &[Polygon],
    down: &[Polygon],
    points: &PlanePoints,
) -> std::result::Result<CapTriangles, String> {
    use spade::handles::FixedVertexHandle;
    use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};
    let mut cdt: ConstrainedDelaunayTriangulation<Point2<f64>> =
        ConstrainedDelaunayTriangulation::new();
    let mut constraints: Vec<(FixedVertexHandle, FixedVertexHandle, i8)> = Vec::new();
    for (mp, label) in [(up, 1i8), (down, -1i8)] {
        for ring in geom2d::rings(mp) {
            let mut chain: Vec<[f64; 2]> = Vec::new();
            for j in 0..ring.len() {
                let piece = points.split(ring[j], ring[(j + 1) % ring.len()]);
                chain.extend_from_slice(&piece[..piece.len() - 1]);
            }
            let mut handles = Vec::with_capacity(chain.len());
            for p in &chain {
                let h = cdt
                    .insert(Point2::new(p[0], p[1]))
                    .map_err(|e| format!("triangulation failed: {e:?}"))?;
                handles.push(h);
            }
            for j in 0..handles.len() {
                let (h0, h1) = (handles[j], handles[(j + 1) % handles.len()]);
                if h0 != h1 {
                    constraints.push((h0, h1, label));
                }
            }
        }
    }
    for &(h0, h1, _) in &constraints {
        if !cdt.exists_constraint(h0, h1) && cdt.try_add_constraint(h0, h1).is_empty() {
            let (p, q) = (cdt.vertex(h0).position(), cdt.vertex(h1).position());
            return Err(format!(
                "cap edges cross near ({}, {})-({}, {}) mm",
                p.x, p.y, q.x, q.y
            ));
        }
    }
    let mut label = vec![0i8; cdt.num_all_faces()];
    let mut stack = Vec::new();
    for &(h0, h1, l) in &constraints {
        let Some(e) = cdt.get_edge_from_neighbors(h0, h1) else {
            return Err("a cap edge was split by the triangulation".into());
        };
        if let Some(f) = e.face().as_inner() {
            let fi = f.fix().index();
            if label[fi] == 0 {
                label[fi] = l;
                stack.push(f.fix());
            } else if label[fi] != l {
                return Err("a triangle lies in both an up- and a down-facing cap".into());
            }
        }
    }
    while let Some(f) = stack.pop() {
        let l = label[f.index()];
        for e in cdt.face(f).adjacent_edges() {
            if cdt.is_constraint_edge(e.as_undirected().fix()) {
                continue;
            }
            if let Some(g) = e.rev().face().as_inner() {
                let gi = g.fix().index();
                if label[gi] == 0 {
                    label[gi] = l;
                    stack.push(g.fix());
                } else if label[gi] != l {
                    return Err("up- and down-facing caps meet without a boundary".into());
                }
            }
        }
    }
    let mut out = Vec::new();
    for f in cdt.inner_faces() {
        let l = label[f.fix().index()];
        if l != 0 {
            let p = f.positions();
            out.push((
                [[p[0].x, p[0].y], [p[1].x, p[1].y], [p[2].x, p[2].y]],
                l > 0,
            ));
        }
    }
    Ok(out)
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
    fn exact_multiple_gains_no_empty_layer_and_thin_remainder_is_empty() {
        let (v, f) = box_mesh(2.0, 2.0, 3.0);
        assert_eq!(slice(&v, &f, [0.0, 0.0, 1.0], 1.0).unwrap().len(), 3);
        let (v, f) = box_mesh(2.0, 2.0, 3.2);
        let s = slice(&v, &f, [0.0, 0.0, 1.0], 1.0).unwrap();
        assert_eq!(s.len(), 4);
        assert_eq!(s.area_mm2(3), 0.0, "mid-plane 3.5 is above the top at 3.2");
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

    fn check_stack(
        v: &[[f64; 3]],
        f: &[[u32; 3]],
        dir: [f64; 3],
        t: f64,
        what: &str,
    ) -> (f64, f64) {
        let s = slice(v, f, dir, t).unwrap();
        let (mv, mf) = s.to_mesh().unwrap();
        assert_closed_oriented(&mf, what);
        let vol = mesh_volume(&mv, &mf);
        let stack = s.volume_mm3();
        assert!(
            ((vol - stack) / stack).abs() < 1e-9,
            "{what}: mesh volume {vol} vs stack {stack}"
        );
        (vol, mesh_volume(v, f))
    }

    #[test]
    fn box_stack_is_exact() {
        let (v, f) = box_mesh(100.0, 40.0, 20.0);
        let (vol, exact) = check_stack(&v, &f, [0.0, 0.0, 1.0], 3.175, "box");
        // 20 / 3.175 = 6.3 -> 7 layers; the 7th mid-plane (20.64 mm) is above the top: 6 solid layers.
        assert!(
            (vol - 100.0 * 40.0 * 6.0 * 3.175).abs() < 1e-6,
            "{vol} vs {exact}"
        );
    }

    #[test]
    fn sphere_spot_teapot_cup_stacks_are_closed_and_match_the_mesh() {
        for (name, scale, tol) in [
            ("sphere_r1_ico5.stl", 50.0, 0.01),
            ("spot.stl", 100.0, 0.02),
            ("teapot_solid.stl", 10.0, 0.02),
            ("cup_open.stl", 10.0, 0.05),
        ] {
            let (v, f) = load_stl(name, scale);
            for dir in [[0.0, 0.0, 1.0], [0.3, -0.2, 1.0], [1.0, 0.5, 0.2]] {
                let (vol, exact) = check_stack(&v, &f, dir, 3.175, name);
                assert!(
                    ((vol - exact) / exact).abs() < tol,
                    "{name} {dir:?}: {vol} vs mesh {exact}"
                );
            }
        }
    }

    #[test]
    fn random_directions_give_closed_stacks() {
        use rand::{RngExt, SeedableRng};
        let seed: u64 = 0x5EED_0001;
        println!("random_directions_give_closed_stacks seed = {seed:#x}");
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        for (name, scale) in [
            ("spot.stl", 120.0),
            ("teapot_solid.stl", 12.0),
            ("cup_open.stl", 12.0),
        ] {
            let (v, f) = load_stl(name, scale);
            for _ in 0..4 {
                let dir = [
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                ];
                let t = rng.random_range(2.0..7.0);
                let what = format!("seed {seed:#x} {name} dir {dir:?} t {t}");
                let (vol, exact) = check_stack(&v, &f, dir, t, &what);
                assert!(
                    ((vol - exact) / exact).abs() < 0.06,
                    "{what}: {vol} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn random_polygon_stacks_with_touching_layers_are_closed() {
        use rand::{RngExt, SeedableRng};
        let seed: u64 = 0x5EED_0002;
        println!("random_polygon_stacks_with_touching_layers_are_closed seed = {seed:#x}");
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let mut split_vertices = 0;
        for case in 0..40 {
            // Unions of axis-aligned squares on a coarse lattice: layers share edges, touch at
            // corners and pinch at vertices, the hard cases for a closed stack.
            let n = rng.random_range(1..6);
            let layers: Vec<MultiPolygon> = (0..n)
                .map(|_| {
                    (0..rng.random_range(1..8))
                        .map(|_| {
                            let (x, y) = (
                                rng.random_range(0..6) as f64 * 5.0,
                                rng.random_range(0..6) as f64 * 5.0,
                            );
                            let w = rng.random_range(1..3) as f64 * 5.0;
                            Polygon {
                                outer: vec![[x, y], [x + w, y], [x + w, y + w], [x, y + w]],
                                holes: vec![],
                            }
                        })
                        .collect()
                })
                .collect();
            let dir = if case % 2 == 0 {
                [0.0, 0.0, 1.0]
            } else {
                [0.2, 0.1, 1.0]
            };
            let s = Slices::from_outlines(dir, 1.5, 3.0, layers).unwrap();
            let what = format!("seed {seed:#x} case {case}");
            let (mv, mf) = s.to_mesh().unwrap_or_else(|e| panic!("{what}: {e}"));
            assert_closed_oriented(&mf, &what);
            // Vertices split to resolve pinches and edge contacts share a position.
            let mut pos: Vec<[u64; 3]> = mv.iter().map(|p| p.map(f64::to_bits)).collect();
            pos.sort_unstable();
            split_vertices += pos.windows(2).filter(|w| w[0] == w[1]).count();
            let vol = mesh_volume(&mv, &mf);
            assert!(
                (vol - s.volume_mm3()).abs() < 1e-9 * s.volume_mm3().max(1.0),
                "{what}: {vol} vs {}",
                s.volume_mm3()
            );
        }
        assert!(
            split_vertices > 0,
            "seed {seed:#x}: no touching case was exercised"
        );
    }

    #[test]
    fn sliced_stack_runs_through_the_hydrostatics_like_the_mesh() {
        use crate::mesh::Mesh;
        use crate::physics::hydrostatics::hydrostatics;
        let (v, f) = load_stl("spot.stl", 100.0);
        let src = std::path::Path::new("spot.stl");
        let (mesh, _) = Mesh::from_indexed(v.clone(), f.clone(), src).unwrap();
        let h = 0.4 * v.iter().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max);
        let exact = hydrostatics(&mesh, h);
        for dir in [[0.0, 0.0, 1.0], [0.3, -0.2, 1.0]] {
            let s = slice(&v, &f, dir, 3.175).unwrap();
            let (mv, mf) = s.to_mesh().unwrap();
            let (stack, warnings) = Mesh::from_indexed(mv, mf, src).unwrap();
            assert!(warnings.is_empty(), "{dir:?}: {warnings:?}");
            let hs = hydrostatics(&stack, h);
            let rel =
                (hs.displaced_volume_mm3 - exact.displaced_volume_mm3) / exact.displaced_volume_mm3;
            assert!(rel.abs() < 0.02, "{dir:?}: displaced volume off by {rel}");
            for k in 0..3 {
                let d = hs.center_of_buoyancy_mm[k] - exact.center_of_buoyancy_mm[k];
                assert!(d.abs() < 1.0, "{dir:?}: C_B[{k}] off by {d} mm");
            }
        }
    }
}
