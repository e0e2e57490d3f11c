//! Exact hydrostatics of a closed mesh at a waterline, with the paper's cavity rule (Eq. 9).
//!
//! The mesh is clipped by the plane z = h. The water-free space below the plane that is not
//! connected to the surrounding water (a cup's dry interior, a sealed void) counts as displaced,
//! the hole of a ring lying flat does not. How: the clipped faces are joined across edges into
//! surface components, and the plane regions outside the waterline section are joined to the
//! components along the waterline loops they touch. The component holding the open water surface
//! bounds the surrounding water; a closed component that encloses its water side is a dry cavity;
//! a closed component with water outside it (a submerged part) borders the surrounding water
//! unless a cavity encloses it. The displaced region D is then bounded by the faces bordering the
//! surrounding water plus the waterplane, and every integral is exact for the polyhedron
//! (divergence theorem over clipped triangles, Green's theorem over the waterline loops).

use serde::Serialize;

use crate::mesh::{Mesh, add, bounds_of, det3, sub, winding_number_below};
use crate::util::dsu::Dsu;

/// The waterplane: the section of the displaced region at the water surface, cavity openings included.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Waterplane {
    /// Area (mm2).
    pub area_mm2: f64,
    /// Centroid, the centre of roll (mm, posed frame x, y).
    pub center_of_roll_mm: [f64; 2],
    /// Second moment about the x-parallel axis through the centre of roll, integral of y^2 (mm4).
    pub ixx_mm4: f64,
    /// Second moment about the y-parallel axis through the centre of roll, integral of x^2 (mm4).
    pub iyy_mm4: f64,
    /// Product of area, integral of x*y about the centre of roll (mm4).
    pub ixy_mm4: f64,
    /// Smallest principal second moment (mm4).
    pub i_min_mm4: f64,
    /// Largest principal second moment (mm4).
    pub i_max_mm4: f64,
    /// Unit direction (x, y) of the axis with the smallest second moment: heeling about it is the
    /// least stable.
    pub i_min_axis: [f64; 2],
}

/// Hydrostatic properties of a shape at one waterline (posed frame, mm).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Hydrostatics {
    /// The waterline height z = h (mm).
    pub waterline_mm: f64,
    /// Whether the whole shape is below the waterline.
    pub submerged: bool,
    /// Displaced volume D of Eq. 9 (mm3): material below the waterline plus dry cavities.
    pub displaced_volume_mm3: f64,
    /// Centre of buoyancy, the centroid of D (mm).
    pub center_of_buoyancy_mm: [f64; 3],
    /// Volume of material below the waterline only, ignoring cavities (mm3): the naive displacement.
    pub material_below_volume_mm3: f64,
    /// Dry water-free volume below the waterline counted in D (mm3).
    pub cavity_volume_mm3: f64,
    /// Number of dry cavity regions found.
    pub cavities: usize,
    /// The waterplane (all zero when submerged).
    pub waterplane: Waterplane,
    /// BM_min = I_min / D (mm).
    pub bm_min_mm: f64,
    /// Height of the metacentre z_M = z_B + I_min / D (mm); z_B when submerged.
    pub metacenter_z_mm: f64,
}

/// Volume and first moments accumulated about a reference point.
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    v: f64,
    m: [f64; 3],
}

impl Moments {
    fn add_tet(&mut self, a: [f64; 3], b: [f64; 3], c: [f64; 3]) {
        let v = det3(a, b, c) / 6.0;
        let s = add(add(a, b), c);
        self.v += v;
        for k in 0..3 {
            self.m[k] += v * s[k] / 4.0;
        }
    }
    fn add(&mut self, o: &Moments) {
        self.v += o.v;
        for k in 0..3 {
            self.m[k] += o.m[k];
        }
    }
}

/// Area moments of a plane region about a reference point: A, Sx, Sy, Sxx, Syy, Sxy.
#[derive(Debug, Clone, Copy, Default)]
struct AreaMoments([f64; 6]);

impl AreaMoments {
    fn of_ring(pts: &[[f64; 2]]) -> Self {
        let mut s = [0.0; 6];
        let n = pts.len();
        for i in 0..n {
            let (p, q) = (pts[i], pts[(i + 1) % n]);
            let c = p[0] * q[1] - q[0] * p[1];
            s[0] += c;
            s[1] += (p[0] + q[0]) * c;
            s[2] += (p[1] + q[1]) * c;
            s[3] += (p[0] * p[0] + p[0] * q[0] + q[0] * q[0]) * c;
            s[4] += (p[1] * p[1] + p[1] * q[1] + q[1] * q[1]) * c;
            s[5] += (p[0] * q[1] + 2.0 * p[0] * p[1] + 2.0 * q[0] * q[1] + q[0] * p[1]) * c;
        }
        AreaMoments([
            s[0] / 2.0,
            s[1] / 6.0,
            s[2] / 6.0,
            s[3] / 12.0,
            s[4] / 12.0,
            s[5] / 24.0,
        ])
    }
}

/// One waterline loop: the section boundary at z = h, counter-clockwise around material.
struct Loop {
    pts: Vec<[f64; 2]>,
    face: u32,
    area: AreaMoments,
    bbox: [f64; 4],
}

impl Loop {
    /// The loop through `pts`, starting at the segment of `face`.
    fn new(pts: Vec<[f64; 2]>, face: u32) -> Loop {
        let area = AreaMoments::of_ring(&pts);
        let mut bbox = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for p in &pts {
            bbox[0] = bbox[0].min(p[0]);
            bbox[1] = bbox[1].min(p[1]);
            bbox[2] = bbox[2].max(p[0]);
            bbox[3] = bbox[3].max(p[1]);
        }
        Loop {
            pts,
            face,
            area,
            bbox,
        }
    }
}

/// A mixed face's waterline segment: (entry point, face across the exit edge).
type Segment = ([f64; 2], u32);

/// The mesh cut by the water plane: vertices relative to the reference point, and which lie below.
struct Cut<'a> {
    faces: &'a [[u32; 3]],
    nbrs: &'a [[u32; 3]],
    below: Vec<bool>,
    rel: Vec<[f64; 3]>,
}

/// The faces clipped to their below-water part.
struct Clipped {
    /// Per-face moments of the clipped part about the reference point.
    face_m: Vec<Moments>,
    /// Faces with a part below the water.
    active: Vec<bool>,
    /// For mixed faces: (entry point, face across the exit edge).
    seg: Vec<Option<Segment>>,
    /// Whether any face crosses the plane (so there are waterline loops).
    any_mixed: bool,
}

/// Surface components: faces joined across edges, the plane regions joined along the loops.
struct Components {
    /// Component label per node (faces, the open water, one per hole region).
    labels: Vec<u32>,
    /// Number of components.
    count: usize,
    /// Per loop: the node of the plane region outside the section it borders.
    region_node: Vec<u32>,
    /// Label of the component holding the open water surface.
    water: usize,
}

/// Which components bound the surrounding water.
struct Classes {
    /// Per component: whether its faces border the surrounding water (so they bound D).
    borders_water: Vec<bool>,
    /// Number of dry cavity components.
    cavities: usize,
}

/// Hydrostatics of `mesh` (posed frame) with the water surface at z = `waterline_mm`.
///
/// A vertex exactly on the plane counts as above it (the answer is that of h - 0, which keeps the
/// loops closed); the geometry itself uses the exact plane.
pub fn hydrostatics(mesh: &Mesh, waterline_mm: f64) -> Hydrostatics {
    let h = waterline_mm;
    let (lo, hi) = bounds_of(mesh.vertices());
    // A waterline far above the model would cancel every digit of the moments about the plane:
    // integrate at the top (just over it, as vertices on the plane count as above) instead.
    let top = hi[2] + 1e-9 * (hi[2] - lo[2]).max(1.0);
    let h_cut = h.min(top);
    // Reference point on the water plane: caps contribute nothing to volume integrals about it.
    let o = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), h_cut];
    let cut = Cut::new(mesh, o);
    let clip = cut.clip_faces();
    let loops = if clip.any_mixed {
        chain_loops(&clip.seg)
    } else {
        Vec::new()
    };
    let comps = cut.components(&clip, &loops);
    let classes = cut.classify(&clip, &comps);
    let (disp, naive) = displaced_moments(&clip, &comps, &classes);
    let waterplane = principal(waterplane_moments(&loops, &comps, &classes), o);
    let v = disp.v;
    let cb = if v > 0.0 {
        [
            o[0] + disp.m[0] / v,
            o[1] + disp.m[1] / v,
            o[2] + disp.m[2] / v,
        ]
    } else {
        [o[0], o[1], h_cut]
    };
    let submerged = lo[2] < h && hi[2] < h;
    let bm = if v > 0.0 {
        waterplane.i_min_mm4 / v
    } else {
        0.0
    };
    Hydrostatics {
        waterline_mm: h,
        submerged,
        displaced_volume_mm3: v,
        center_of_buoyancy_mm: cb,
        material_below_volume_mm3: naive.v,
        cavity_volume_mm3: v - naive.v,
        cavities: classes.cavities,
        waterplane,
        bm_min_mm: bm,
        metacenter_z_mm: cb[2] + bm,
    }
}

impl<'a> Cut<'a> {
    /// The cut of `mesh` by the horizontal plane through the reference point `o`.
    fn new(mesh: &'a Mesh, o: [f64; 3]) -> Cut<'a> {
        let h = o[2];
        let verts = mesh.vertices();
        Cut {
            faces: mesh.faces(),
            nbrs: mesh.neighbors(),
            below: verts.iter().map(|p| p[2] < h).collect(),
            rel: verts.iter().map(|&p| sub(p, o)).collect(),
        }
    }

    /// Where the edge between vertices `a` and `b` (one below, one not) crosses the plane.
    fn cross_pt(&self, a: u32, b: u32) -> [f64; 3] {
        let (l, u) = if self.below[a as usize] {
            (a, b)
        } else {
            (b, a)
        };
        let (pl, pu) = (self.rel[l as usize], self.rel[u as usize]);
        let t = (0.0 - pl[2]) / (pu[2] - pl[2]);
        [
            pl[0] + t * (pu[0] - pl[0]),
            pl[1] + t * (pu[1] - pl[1]),
            0.0,
        ]
    }

    /// Per-face clipped moments, and the waterline segment of mixed faces.
    fn clip_faces(&self) -> Clipped {
        let nf = self.faces.len();
        let mut clip = Clipped {
            face_m: vec![Moments::default(); nf],
            active: vec![false; nf],
            seg: vec![None; nf],
            any_mixed: false,
        };
        for f in 0..nf {
            if let Some((m, seg)) = self.clip_face(f) {
                clip.active[f] = true;
                if seg.is_some() {
                    clip.any_mixed = true;
                    clip.seg[f] = seg;
                }
                clip.face_m[f] = m;
            }
        }
        clip
    }

    /// Face `f`'s clipped moments and, when it crosses the plane, its waterline segment; `None`
    /// when it lies wholly above.
    fn clip_face(&self, f: usize) -> Option<(Moments, Option<Segment>)> {
        let t = self.faces[f];
        let (below, rel) = (&self.below, &self.rel);
        let b = [
            below[t[0] as usize],
            below[t[1] as usize],
            below[t[2] as usize],
        ];
        let nb = b.iter().filter(|&&x| x).count();
        if nb == 0 {
            return None;
        }
        let mut m = Moments::default();
        if nb == 3 {
            m.add_tet(rel[t[0] as usize], rel[t[1] as usize], rel[t[2] as usize]);
            return Some((m, None));
        }
        let mut poly: Vec<[f64; 3]> = Vec::with_capacity(4);
        let mut entry = [0.0; 2];
        let mut exit_nb = u32::MAX;
        for k in 0..3 {
            let (a, c) = (t[k], t[(k + 1) % 3]);
            if b[k] {
                poly.push(rel[a as usize]);
            }
            if b[k] != b[(k + 1) % 3] {
                let p = self.cross_pt(a, c);
                poly.push(p);
                if b[k] {
                    exit_nb = self.nbrs[f][k];
                } else {
                    entry = [p[0], p[1]];
                }
            }
        }
        for i in 1..poly.len() - 1 {
            m.add_tet(poly[0], poly[i], poly[i + 1]);
        }
        Some((m, Some((entry, exit_nb))))
    }

    /// Join the faces across edges with a below-water part, and each loop's face to the plane
    /// region outside the section that the loop borders: the open water, or the inside of the
    /// nearest enclosing clockwise (hole) loop.
    fn components(&self, clip: &Clipped, loops: &[Loop]) -> Components {
        let nf = self.faces.len();
        let open_water = nf as u32;
        let (hole_node, extra) = hole_nodes(loops, open_water);
        // Nodes: faces, the open water, one per hole region.
        let mut dsu = Dsu::new(nf + 1 + extra as usize);
        self.join_faces(&mut dsu, &clip.active);
        let mut region_node: Vec<u32> = Vec::with_capacity(loops.len());
        for (i, l) in loops.iter().enumerate() {
            let node = if hole_node[i] != u32::MAX {
                hole_node[i]
            } else {
                match enclosing_loop(loops, i) {
                    Some(e) if hole_node[e] != u32::MAX => hole_node[e],
                    _ => open_water,
                }
            };
            region_node.push(node);
            dsu.union(l.face, node);
        }
        let (labels, count) = dsu.labels();
        Components {
            water: labels[open_water as usize] as usize,
            labels,
            count,
            region_node,
        }
    }

    /// Union each active face with its neighbours across edges with a below-water part.
    fn join_faces(&self, dsu: &mut Dsu, active: &[bool]) {
        for f in 0..self.faces.len() {
            if !active[f] {
                continue;
            }
            let t = self.faces[f];
            for k in 0..3 {
                if self.below[t[k] as usize] || self.below[t[(k + 1) % 3] as usize] {
                    dsu.union(f as u32, self.nbrs[f][k]);
                }
            }
        }
    }

    /// Find the dry cavities, and the components that border the surrounding water: the open
    /// water's, and each closed part with water around it that no cavity encloses.
    fn classify(&self, clip: &Clipped, comps: &Components) -> Classes {
        let ncomp = comps.count;
        let labels = &comps.labels;
        let water_label = comps.water;
        let (comp_m, has_face) = component_moments(clip, comps);
        // Negative volume about the water side: the component encloses water-free space of its own.
        let is_cavity: Vec<bool> = (0..ncomp)
            .map(|c| c != water_label && has_face[c] && comp_m[c].v < 0.0)
            .collect();
        let mut borders_water = vec![false; ncomp];
        borders_water[water_label] = true;
        let cavity_list: Vec<usize> = (0..ncomp).filter(|&c| is_cavity[c]).collect();
        let mut cavity_cache: Vec<Option<Vec<[[f64; 3]; 3]>>> = vec![None; ncomp];
        for c in 0..ncomp {
            if c == water_label || !has_face[c] || is_cavity[c] {
                continue;
            }
            // A closed part with water around it: does a dry cavity enclose it?
            let probe = self.probe_point(clip, labels, c);
            let mut enclosed = false;
            for &cv in &cavity_list {
                let tris =
                    cavity_cache[cv].get_or_insert_with(|| self.component_tris(clip, labels, cv));
                // Downward rays never meet the cavity's cap, which lies on the water plane above.
                if winding_number_below(tris.iter(), probe) != 0 {
                    enclosed = true;
                    break;
                }
            }
            borders_water[c] = !enclosed;
        }
        Classes {
            borders_water,
            cavities: cavity_list.len(),
        }
    }

    /// The below-water triangles of component `c`'s faces.
    fn component_tris(&self, clip: &Clipped, labels: &[u32], c: usize) -> Vec<[[f64; 3]; 3]> {
        let mut out = Vec::new();
        for f in 0..self.faces.len() {
            if clip.active[f] && labels[f] as usize == c {
                clipped_triangles(self.faces[f], &self.rel, &self.below, &mut out);
            }
        }
        out
    }

    /// A point on component `c`'s surface: the centroid of its first face's first clipped triangle.
    fn probe_point(&self, clip: &Clipped, labels: &[u32], c: usize) -> [f64; 3] {
        (0..self.faces.len())
            .find(|&f| clip.active[f] && labels[f] as usize == c)
            .map(|f| {
                let mut tris = Vec::new();
                clipped_triangles(self.faces[f], &self.rel, &self.below, &mut tris);
                let t = tris[0];
                [
                    (t[0][0] + t[1][0] + t[2][0]) / 3.0,
                    (t[0][1] + t[1][1] + t[2][1]) / 3.0,
                    (t[0][2] + t[1][2] + t[2][2]) / 3.0,
                ]
            })
            .expect("component has a face")
    }
}

/// Chain the mixed faces' segments into loops, each followed across its exit edges.
fn chain_loops(seg: &[Option<Segment>]) -> Vec<Loop> {
    let nf = seg.len();
    let mut loops: Vec<Loop> = Vec::new();
    let mut seen = vec![false; nf];
    for f0 in 0..nf {
        if seen[f0] || seg[f0].is_none() {
            continue;
        }
        let mut pts = Vec::new();
        let mut f = f0;
        while !seen[f] {
            seen[f] = true;
            let (p, next) = seg[f].expect("a mixed face's neighbour across its exit edge is mixed");
            pts.push(p);
            f = next as usize;
        }
        loops.push(Loop::new(pts, f0 as u32));
    }
    loops
}

/// A node per clockwise (hole) loop, numbered after the open water's node; `u32::MAX` for the
/// other loops. Also returns how many.
fn hole_nodes(loops: &[Loop], open_water: u32) -> (Vec<u32>, u32) {
    let mut hole_node = vec![u32::MAX; loops.len()];
    let mut extra = 0u32;
    for (i, l) in loops.iter().enumerate() {
        if l.area.0[0] < 0.0 {
            hole_node[i] = open_water + 1 + extra;
            extra += 1;
        }
    }
    (hole_node, extra)
}

/// Per component: the sum of its faces' clipped moments, and whether it has a face at all.
fn component_moments(clip: &Clipped, comps: &Components) -> (Vec<Moments>, Vec<bool>) {
    let nf = clip.active.len();
    let mut comp_m = vec![Moments::default(); comps.count];
    for f in 0..nf {
        if clip.active[f] {
            comp_m[comps.labels[f] as usize].add(&clip.face_m[f]);
        }
    }
    let mut has_face = vec![false; comps.count];
    for f in 0..nf {
        if clip.active[f] {
            has_face[comps.labels[f] as usize] = true;
        }
    }
    (comp_m, has_face)
}

/// Moments of the displaced region D (faces bordering the surrounding water) and of all the
/// material below the water, in face order.
fn displaced_moments(clip: &Clipped, comps: &Components, classes: &Classes) -> (Moments, Moments) {
    let mut disp = Moments::default();
    let mut naive = Moments::default();
    for f in 0..clip.active.len() {
        if !clip.active[f] {
            continue;
        }
        naive.add(&clip.face_m[f]);
        if classes.borders_water[comps.labels[f] as usize] {
            disp.add(&clip.face_m[f]);
        }
    }
    (disp, naive)
}

/// Area moments of the waterplane: the loops whose outside region borders the surrounding water.
fn waterplane_moments(loops: &[Loop], comps: &Components, classes: &Classes) -> AreaMoments {
    let mut wp = AreaMoments::default();
    for (i, l) in loops.iter().enumerate() {
        if classes.borders_water[comps.labels[comps.region_node[i] as usize] as usize] {
            for k in 0..6 {
                wp.0[k] += l.area.0[k];
            }
        }
    }
    wp
}

/// The loop immediately enclosing loop `i` (smallest enclosing area), if any.
fn enclosing_loop(loops: &[Loop], i: usize) -> Option<usize> {
    let li = &loops[i];
    let p = li.pts[0];
    let mut best: Option<(usize, f64)> = None;
    for (j, lj) in loops.iter().enumerate() {
        if j == i {
            continue;
        }
        let b = lj.bbox;
        if !(b[0] <= li.bbox[0] && b[1] <= li.bbox[1] && b[2] >= li.bbox[2] && b[3] >= li.bbox[3]) {
            continue;
        }
        let a = lj.area.0[0].abs();
        if best.is_some_and(|(_, ba)| ba <= a) {
            continue;
        }
        if crate::util::geom2d::ring_contains(&lj.pts, p) {
            best = Some((j, a));
        }
    }
    best.map(|(j, _)| j)
}

/// The below-water part of a face as triangles (coordinates relative to the reference point).
fn clipped_triangles(t: [u32; 3], rel: &[[f64; 3]], below: &[bool], out: &mut Vec<[[f64; 3]; 3]>) {
    let b = [
        below[t[0] as usize],
        below[t[1] as usize],
        below[t[2] as usize],
    ];
    let mut poly: Vec<[f64; 3]> = Vec::with_capacity(4);
    for k in 0..3 {
        let (a, c) = (t[k] as usize, t[(k + 1) % 3] as usize);
        if b[k] {
            poly.push(rel[a]);
        }
        if b[k] != b[(k + 1) % 3] {
            let (l, u) = if b[k] { (a, c) } else { (c, a) };
            let (pl, pu) = (rel[l], rel[u]);
            let s = -pl[2] / (pu[2] - pl[2]);
            poly.push([
                pl[0] + s * (pu[0] - pl[0]),
                pl[1] + s * (pu[1] - pl[1]),
                0.0,
            ]);
        }
    }
    for i in 1..poly.len().saturating_sub(1) {
        out.push([poly[0], poly[i], poly[i + 1]]);
    }
}

/// Centroid and principal second moments from area moments about the reference point `o`.
fn principal(a: AreaMoments, o: [f64; 3]) -> Waterplane {
    let [area, sx, sy, sxx, syy, sxy] = a.0;
    if area.abs() < 1e-300 {
        return Waterplane {
            area_mm2: 0.0,
            center_of_roll_mm: [o[0], o[1]],
            ixx_mm4: 0.0,
            iyy_mm4: 0.0,
            ixy_mm4: 0.0,
            i_min_mm4: 0.0,
            i_max_mm4: 0.0,
            i_min_axis: [1.0, 0.0],
        };
    }
    let (cx, cy) = (sx / area, sy / area);
    let ixx = syy - area * cy * cy; // integral of y^2
    let iyy = sxx - area * cx * cx; // integral of x^2
    let ixy = sxy - area * cx * cy;
    let mean = 0.5 * (ixx + iyy);
    let r = (0.25 * (ixx - iyy).powi(2) + ixy * ixy).sqrt();
    let (i_min, i_max) = (mean - r, mean + r);
    // The heel axis n = (cos t, sin t) has I(n) = n^T [[ixx, -ixy], [-ixy, iyy]] n.
    let axis = if r == 0.0 {
        [1.0, 0.0]
    } else {
        let (ex, ey) = if (ixx - i_min).abs() > (iyy - i_min).abs() {
            (ixy, ixx - i_min)
        } else {
            (iyy - i_min, ixy)
        };
        let l = (ex * ex + ey * ey).sqrt();
        let (mut ex, mut ey) = (ex / l, ey / l);
        // A deterministic sign: x component positive (or y when x is zero).
        if ex < 0.0 || (ex == 0.0 && ey < 0.0) {
            ex = -ex;
            ey = -ey;
        }
        [ex, ey]
    };
    Waterplane {
        area_mm2: area,
        center_of_roll_mm: [o[0] + cx, o[1] + cy],
        ixx_mm4: ixx,
        iyy_mm4: iyy,
        ixy_mm4: ixy,
        i_min_mm4: i_min,
        i_max_mm4: i_max,
        i_min_axis: axis,
    }
}

/// Mass properties of the shape as a uniform solid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SolidMass {
    /// Material volume (mm3), sealed voids excluded.
    pub volume_mm3: f64,
    /// Mass (g).
    pub mass_g: f64,
    /// Centre of gravity (mm).
    pub center_of_gravity_mm: [f64; 3],
}

/// Mass and centre of gravity of `mesh` as a uniform solid of `density_g_cm3`.
pub fn solid_mass(mesh: &Mesh, density_g_cm3: f64) -> SolidMass {
    let (v, c) = mesh.volume_and_centroid();
    SolidMass {
        volume_mm3: v,
        mass_g: v * density_g_cm3 / 1000.0,
        center_of_gravity_mm: c,
    }
}

/// The waterline (mm) at which the displaced fluid mass equals `mass_g`, searching from the lowest
/// point upward; `None` when even the fully submerged shape displaces less (it sinks).
pub fn equilibrium_waterline_mm(mesh: &Mesh, mass_g: f64, fluid_density_g_cm3: f64) -> Option<f64> {
    equilibrium_waterline_near_mm(mesh, mass_g, fluid_density_g_cm3, None)
}

/// As [`equilibrium_waterline_mm`], starting from a guess: Newton steps with the exact derivative
/// dV/dh = waterplane area converge in a few evaluations; a bracketing search takes over when they
/// do not (a cavity flooding makes V jump).
pub fn equilibrium_waterline_near_mm(
    mesh: &Mesh,
    mass_g: f64,
    fluid_density_g_cm3: f64,
    guess_mm: Option<f64>,
) -> Option<f64> {
    let target = mass_g * 1000.0 / fluid_density_g_cm3; // mm3
    let (lo, hi) = mesh.bounds();
    let tol = 1e-12 * (hi[2] - lo[2]).max(1e-9);
    if let Some(mut h) = guess_mm.filter(|g| *g > lo[2] && *g < hi[2]) {
        for _ in 0..8 {
            let hs = hydrostatics(mesh, h);
            let a = hs.waterplane.area_mm2;
            let r = target - hs.displaced_volume_mm3;
            if r.abs() <= 1e-13 * target {
                return Some(h);
            }
            if a <= 0.0 {
                break;
            }
            let next = h + r / a;
            if !(next > lo[2] && next < hi[2]) {
                break;
            }
            if (next - h).abs() < tol {
                return Some(next);
            }
            h = next;
        }
    }
    let f = |h: f64| hydrostatics(mesh, h).displaced_volume_mm3 - target;
    let (mut a, mut b) = (lo[2], hi[2]);
    let (mut fa, mut fb) = (-target, f(b));
    if fb < 0.0 {
        // The top itself: vertices on the plane count as above, so test just over the top.
        let over = hi[2] + 1e-9 * (hi[2] - lo[2]).max(1.0);
        if f(over) < 0.0 {
            return None;
        }
        return Some(over);
    }
    // Illinois regula falsi: bracketing like bisection, but converging in a few dozen evaluations.
    let mut side = 0;
    for _ in 0..200 {
        let c = if fb != fa {
            (a * fb - b * fa) / (fb - fa)
        } else {
            0.5 * (a + b)
        };
        let c = if c <= a || c >= b { 0.5 * (a + b) } else { c };
        let fc = f(c);
        if fc == 0.0 || (b - a) < tol {
            return Some(c);
        }
        if (fc < 0.0) == (fa < 0.0) {
            a = c;
            fa = fc;
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        } else {
            b = c;
            fb = fc;
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        }
    }
    Some(0.5 * (a + b))
}
