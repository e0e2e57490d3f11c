//! The stack of prisms back into one closed, outward-oriented triangle mesh: side walls, caps, and
//! the split of edges and vertices where layers touch into a 2-manifold.

use rayon::prelude::*;
use rustc_hash::FxHashMap;

use crate::design::slice::refine::{self, IPt, IRings, Plane, SUB};
use crate::design::slice::{Frame, Slices, TriMesh, cross, dot, unit};
use crate::util::geom2d;
use crate::{Error, Result};

/// The stage named in internal errors of [`Slices::to_mesh`].
const STAGE: &str = "building the layer stack";

impl Slices {
    /// The stack of prisms as one closed, outward-oriented triangle mesh in the world frame (mm).
    ///
    /// Built from the outlines alone. At each interface plane the rings of the layer below and
    /// of the layer above are split wherever they meet (exactly; see `refine`), and the exposed
    /// caps (below only: facing +n; above only: facing -n) are triangulated with every split
    /// edge kept. Each ring edge's wall then runs from its split at its layer's bottom plane to
    /// its split at the top, so walls and caps share every edge: each edge has two faces with
    /// opposite directions, or four where layers touch along an edge from opposite sides, which
    /// are paired into a 2-manifold. The enclosed volume equals [`Slices::volume_mm3`] to the
    /// rounding of crossing points (a fine grid 1024 times finer than the outlines').
    ///
    /// Every failure here is buoyant's own: an internal error naming the plane.
    pub fn to_mesh(&self) -> Result<TriMesh> {
        let n = self.len();
        let unit_mm = self.grid.resolution_mm() / SUB as f64;
        let rings: Vec<IRings> = self
            .layers
            .iter()
            .enumerate()
            .map(|(i, mp)| {
                to_fine(mp, unit_mm).map_err(|m| Error::internal(STAGE, format!("layer {i}: {m}")))
            })
            .collect::<Result<_>>()?;
        let empty: IRings = Vec::new();
        let planes: Vec<Plane> = (0..=n)
            .into_par_iter()
            .map(|k| {
                let below = if k > 0 { &rings[k - 1] } else { &empty };
                let above = if k < n { &rings[k] } else { &empty };
                refine::arrange(below, above).map_err(|m| {
                    Error::internal(
                        STAGE,
                        format!("interface plane {k} (s = {:.4} mm): {m}", self.plane_mm(k)),
                    )
                })
            })
            .collect::<Result<_>>()?;
        let mut mesh = MeshBuilder {
            frame: self.frame,
            unit_mm,
            index: FxHashMap::default(),
            vertices: Vec::new(),
            faces: Vec::new(),
        };
        // Side walls: layer i's edge e from its split at plane i up to its split at plane i + 1.
        for i in 0..n {
            let (sb, st) = (self.plane_mm(i), self.plane_mm(i + 1));
            let mut e = 0;
            for ring in &rings[i] {
                for j in 0..ring.len() {
                    let (a, b) = (ring[j], ring[(j + 1) % ring.len()]);
                    let bottom: Vec<IPt> = planes[i].above.chain(e).collect();
                    let top: Vec<IPt> = planes[i + 1].below.chain(e).collect();
                    let bi: Vec<u32> = bottom.iter().map(|p| mesh.vertex(i, *p, sb)).collect();
                    let ti: Vec<u32> = top.iter().map(|p| mesh.vertex(i + 1, *p, st)).collect();
                    ladder(&bottom, &bi, &top, &ti, a, b, &mut mesh.faces);
                    e += 1;
                }
            }
        }
        // Caps.
        for (k, plane) in planes.iter().enumerate() {
            let s = self.plane_mm(k);
            for &(t, facing_up) in &plane.caps {
                let idx = t.map(|p| mesh.vertex(k, p, s));
                mesh.faces.push(if facing_up {
                    idx
                } else {
                    [idx[0], idx[2], idx[1]]
                });
            }
        }
        make_manifold(&mesh.vertices, &mesh.faces).map_err(|m| Error::internal(STAGE, m))
    }
}

/// An outline's rings on the fine grid of `unit_mm` steps; its points are outline-grid points,
/// so the conversion is exact (checked).
fn to_fine(mp: &[geom2d::Polygon], unit_mm: f64) -> std::result::Result<IRings, String> {
    let mut out = Vec::new();
    for r in geom2d::rings(mp) {
        let mut ring = Vec::with_capacity(r.len());
        for p in r {
            let q = p.map(|c| (c / unit_mm).round() as i64);
            if q.iter().any(|c| c.abs() > refine::MAX_COORD)
                || q[0] as f64 * unit_mm != p[0]
                || q[1] as f64 * unit_mm != p[1]
            {
                return Err(format!("outline point {p:?} mm is not on the stack's grid"));
            }
            ring.push(q);
        }
        out.push(ring);
    }
    Ok(out)
}

/// Resolves edges shared by more than two faces (layers touching along an edge, rings touching at a
/// vertex) into a 2-manifold: faces around such an edge are sorted by angle and paired across the
/// solid wedges they bound, then every vertex is split into one copy per fan of faces that the
/// pairing connects around it. Copies share their position; the solid is unchanged.
fn make_manifold(
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
) -> std::result::Result<TriMesh, String> {
    let partner = glue_edges(vertices, faces)?;
    split_vertices(vertices, faces, &partner)
}

/// `a - b`.
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Whether edge slot `j` of face `f` runs from the lower to the higher vertex index.
fn forward(faces: &[[u32; 3]], f: usize, j: usize) -> bool {
    faces[f][j] < faces[f][(j + 1) % 3]
}

/// Pairs the face slots of every edge: `partner[3 f + j]` is the (face, edge slot) glued to edge
/// slot j of face f. Fails where an edge has an odd number of faces or faces that cannot pair.
fn glue_edges(
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
) -> std::result::Result<Vec<usize>, String> {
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
    let mut keys: Vec<&(u32, u32)> = edges.keys().collect();
    keys.sort_unstable();
    for key in keys {
        let list = &edges[key];
        let open = || {
            let (a, b) = (vertices[key.0 as usize], vertices[key.1 as usize]);
            format!(
                "the layer stack is not closed at edge {}-{} ({:?}-{:?} mm, {} faces)",
                key.0,
                key.1,
                a,
                b,
                list.len()
            )
        };
        if list.len() == 2 {
            let ((f, i), (g, j)) = (list[0], list[1]);
            if forward(faces, f, i) == forward(faces, g, j) {
                return Err(open());
            }
            partner[3 * f + i] = 3 * g + j;
            partner[3 * g + j] = 3 * f + i;
            continue;
        }
        if !list.len().is_multiple_of(2) {
            return Err(open());
        }
        if !pair_around_edge(vertices, faces, *key, list, &mut partner) {
            return Err(open());
        }
    }
    Ok(partner)
}

/// Pairs the faces `list` of edge `key` shared by more than two: sorted by angle around the edge,
/// each face with material towards increasing angle glues to the next one. False if they do not
/// alternate so.
fn pair_around_edge(
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
    key: (u32, u32),
    list: &[(usize, usize)],
    partner: &mut [usize],
) -> bool {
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
            if ccw_next || forward(faces, f, i) == forward(faces, g, j) {
                return false;
            }
            partner[3 * f + i] = 3 * g + j;
            partner[3 * g + j] = 3 * f + i;
        }
    }
    true
}

/// Splits every vertex into one copy per fan of corners that `partner` glues together around it.
fn split_vertices(
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
    partner: &[usize],
) -> std::result::Result<TriMesh, String> {
    let nf = faces.len();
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
                return Err("the layer stack has an unpaired edge".into());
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
    let out_f = separate_edges(&mut out_v, out_f, partner)?;
    Ok((out_v, out_f))
}

/// Gives each glued pair of faces beyond the first along an edge still used by more than two
/// faces its own copy of the edge, through a new vertex at the edge's midpoint that splits both
/// faces of the pair. Such an edge is left where layers touch along it and the fans at both of
/// its ends are one (prisms pinching on a slab): the surface is a 2-manifold there, but its
/// faces share the ends, so only a vertex inside the edge can tell the copies apart.
fn separate_edges(
    vertices: &mut Vec<[f64; 3]>,
    faces: Vec<[u32; 3]>,
    partner: &[usize],
) -> std::result::Result<Vec<[u32; 3]>, String> {
    let mut uses: FxHashMap<(u32, u32), Vec<usize>> = FxHashMap::default();
    for (f, t) in faces.iter().enumerate() {
        for j in 0..3 {
            let (a, b) = (t[j], t[(j + 1) % 3]);
            uses.entry((a.min(b), a.max(b)))
                .or_default()
                .push(3 * f + j);
        }
    }
    let mut crowded: Vec<(&(u32, u32), &Vec<usize>)> =
        uses.iter().filter(|(_, l)| l.len() > 2).collect();
    if crowded.is_empty() {
        return Ok(faces);
    }
    crowded.sort_unstable_by_key(|(k, _)| **k);
    // mid[3 f + j]: the vertex splitting edge slot j of face f, if any.
    let mut mid = vec![u32::MAX; 3 * faces.len()];
    for (key, list) in crowded {
        let mut slots = list.clone();
        slots.sort_unstable();
        let mut first = true;
        for &s in &slots {
            let p = partner[s];
            if s > p {
                continue;
            }
            if !slots.contains(&p) {
                return Err(format!(
                    "an edge glued to a face off its own edge at {:?} mm",
                    vertices[key.0 as usize]
                ));
            }
            if std::mem::take(&mut first) {
                continue;
            }
            let (a, b) = (vertices[key.0 as usize], vertices[key.1 as usize]);
            vertices.push(std::array::from_fn(|k| 0.5 * (a[k] + b[k])));
            let m = (vertices.len() - 1) as u32;
            mid[s] = m;
            mid[p] = m;
        }
    }
    let mut out = Vec::with_capacity(faces.len() + 8);
    for (f, t) in faces.iter().enumerate() {
        let m = [mid[3 * f], mid[3 * f + 1], mid[3 * f + 2]];
        match m.iter().filter(|&&x| x != u32::MAX).count() {
            0 => out.push(*t),
            1 => {
                let j = (0..3).find(|&j| m[j] != u32::MAX).unwrap_or(0);
                let (a, b, c) = (t[j], t[(j + 1) % 3], t[(j + 2) % 3]);
                out.push([a, m[j], c]);
                out.push([m[j], b, c]);
            }
            2 => {
                // Slots j and j + 1 split: corner b between them.
                let j = (0..3)
                    .find(|&j| m[j] != u32::MAX && m[(j + 1) % 3] != u32::MAX)
                    .unwrap_or(0);
                let (a, b, c) = (t[j], t[(j + 1) % 3], t[(j + 2) % 3]);
                let (m1, m2) = (m[j], m[(j + 1) % 3]);
                out.push([m1, b, m2]);
                out.push([a, m1, m2]);
                out.push([a, m2, c]);
            }
            _ => {
                let (a, b, c) = (t[0], t[1], t[2]);
                let (mab, mbc, mca) = (m[0], m[1], m[2]);
                out.push([a, mab, mca]);
                out.push([mab, b, mbc]);
                out.push([mca, mbc, c]);
                out.push([mab, mbc, mca]);
            }
        }
    }
    Ok(out)
}

/// Deduplicating vertex store for [`Slices::to_mesh`]: one vertex per (plane, fine-grid point).
struct MeshBuilder {
    frame: Frame,
    unit_mm: f64,
    index: FxHashMap<(usize, i64, i64), u32>,
    vertices: Vec<[f64; 3]>,
    faces: Vec<[u32; 3]>,
}

impl MeshBuilder {
    fn vertex(&mut self, plane: usize, p: IPt, s: f64) -> u32 {
        let (frame, unit_mm) = (self.frame, self.unit_mm);
        let vertices = &mut self.vertices;
        *self.index.entry((plane, p[0], p[1])).or_insert_with(|| {
            let uv = [p[0] as f64 * unit_mm, p[1] as f64 * unit_mm];
            vertices.push(frame.to_world(uv, s));
            (vertices.len() - 1) as u32
        })
    }
}

/// Triangulates one wall strip: bottom chain and top chain both run from `a` to `b`.
fn ladder(
    bottom: &[IPt],
    bi: &[u32],
    top: &[IPt],
    ti: &[u32],
    a: IPt,
    b: IPt,
    faces: &mut Vec<[u32; 3]>,
) {
    let d = [(b[0] - a[0]) as i128, (b[1] - a[1]) as i128];
    let param = |p: IPt| (p[0] - a[0]) as i128 * d[0] + (p[1] - a[1]) as i128 * d[1];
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::slice::slice;
    use crate::design::slice::tests::{assert_closed_oriented, box_mesh, load_stl, mesh_volume};
    use crate::util::geom2d::{MultiPolygon, Polygon};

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
