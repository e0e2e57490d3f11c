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

use crate::mesh::{Mesh, add, bounds_of, det3, sub, vertical_winding};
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

/// Hydrostatics of `mesh` (posed frame) with the water surface at z = `waterline_mm`.
///
/// A vertex exactly on the plane counts as above it (the answer is that of h - 0, which keeps the
/// loops closed); the geometry itself uses the exact plane.
pub fn hydrostatics(mesh: &Mesh, waterline_mm: f64) -> Hydrostatics {
    let h = waterline_mm;
    let verts = mesh.vertices();
    let faces = mesh.faces();
    let nbrs = mesh.neighbors();
    let nf = faces.len();
    let (lo, hi) = bounds_of(verts);
    // Reference point on the water plane: caps contribute nothing to volume integrals about it.
    let o = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), h];
    let below: Vec<bool> = verts.iter().map(|p| p[2] < h).collect();
    let rel: Vec<[f64; 3]> = verts.iter().map(|&p| sub(p, o)).collect();
    let cross_pt = |a: u32, b: u32| -> [f64; 3] {
        let (l, u) = if below[a as usize] { (a, b) } else { (b, a) };
        let (pl, pu) = (rel[l as usize], rel[u as usize]);
        let t = (0.0 - pl[2]) / (pu[2] - pl[2]);
        [
            pl[0] + t * (pu[0] - pl[0]),
            pl[1] + t * (pu[1] - pl[1]),
            0.0,
        ]
    };

    // Per-face clipped moments, surface unions, and the waterline segment of mixed faces.
    let mut face_m = vec![Moments::default(); nf];
    let mut active = vec![false; nf];
    let open_water = nf as u32;
    // For mixed faces: (entry point, face across the exit edge).
    let mut seg: Vec<Option<([f64; 2], u32)>> = vec![None; nf];
    let mut any_mixed = false;
    for f in 0..nf {
        let t = faces[f];
        let b = [
            below[t[0] as usize],
            below[t[1] as usize],
            below[t[2] as usize],
        ];
        let nb = b.iter().filter(|&&x| x).count();
        if nb == 0 {
            continue;
        }
        active[f] = true;
        let mut m = Moments::default();
        if nb == 3 {
            m.add_tet(rel[t[0] as usize], rel[t[1] as usize], rel[t[2] as usize]);
        } else {
            any_mixed = true;
            let mut poly: Vec<[f64; 3]> = Vec::with_capacity(4);
            let mut entry = [0.0; 2];
            let mut exit_nb = u32::MAX;
            for k in 0..3 {
                let (a, c) = (t[k], t[(k + 1) % 3]);
                if b[k] {
                    poly.push(rel[a as usize]);
                }
                if b[k] != b[(k + 1) % 3] {
                    let p = cross_pt(a, c);
                    poly.push(p);
                    if b[k] {
                        exit_nb = nbrs[f][k];
                    } else {
                        entry = [p[0], p[1]];
                    }
                }
            }
            for i in 1..poly.len() - 1 {
                m.add_tet(poly[0], poly[i], poly[i + 1]);
            }
            seg[f] = Some((entry, exit_nb));
        }
        face_m[f] = m;
    }

    // Chain segments into loops.
    let mut loops: Vec<Loop> = Vec::new();
    if any_mixed {
        let mut seen = vec![false; nf];
        for f0 in 0..nf {
            if seen[f0] || seg[f0].is_none() {
                continue;
            }
            let mut pts = Vec::new();
            let mut f = f0;
            while !seen[f] {
                seen[f] = true;
                let (p, next) =
                    seg[f].expect("a mixed face's neighbour across its exit edge is mixed");
                pts.push(p);
                f = next as usize;
            }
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
            loops.push(Loop {
                pts,
                face: f0 as u32,
                area,
                bbox,
            });
        }
    }

    // The plane region outside the section that each loop borders: the open water, or the
    // inside of the nearest enclosing clockwise (hole) loop.
    let mut region_node: Vec<u32> = Vec::with_capacity(loops.len());
    let mut hole_node = vec![u32::MAX; loops.len()];
    let mut extra = 0u32;
    for (i, l) in loops.iter().enumerate() {
        if l.area.0[0] < 0.0 {
            hole_node[i] = open_water + 1 + extra;
            extra += 1;
        }
    }
    // Nodes: faces, the open water, one per hole region. Faces join across edges with a
    // below-water part.
    let mut dsu = Dsu::new(nf + 1 + extra as usize);
    for f in 0..nf {
        if !active[f] {
            continue;
        }
        let t = faces[f];
        for k in 0..3 {
            if below[t[k] as usize] || below[t[(k + 1) % 3] as usize] {
                dsu.union(f as u32, nbrs[f][k]);
            }
        }
    }
    for (i, l) in loops.iter().enumerate() {
        let node = if hole_node[i] != u32::MAX {
            hole_node[i]
        } else {
            match enclosing_loop(&loops, i) {
                Some(e) if hole_node[e] != u32::MAX => hole_node[e],
                _ => open_water,
            }
        };
        region_node.push(node);
        dsu.union(l.face, node);
    }
    let (labels, ncomp) = dsu.labels();

    // Classify components.
    let mut comp_m = vec![Moments::default(); ncomp];
    for f in 0..nf {
        if active[f] {
            comp_m[labels[f] as usize].add(&face_m[f]);
        }
    }
    let water_label = labels[open_water as usize] as usize;
    let has_face = {
        let mut v = vec![false; ncomp];
        for f in 0..nf {
            if active[f] {
                v[labels[f] as usize] = true;
            }
        }
        v
    };
    // Negative volume about the water side: the component encloses water-free space of its own.
    let is_cavity: Vec<bool> = (0..ncomp)
        .map(|c| c != water_label && has_face[c] && comp_m[c].v < 0.0)
        .collect();
    let mut borders_water = vec![false; ncomp];
    borders_water[water_label] = true;
    let cavity_tris = |c: usize| -> Vec<[[f64; 3]; 3]> {
        let mut out = Vec::new();
        for f in 0..nf {
            if active[f] && labels[f] as usize == c {
                clipped_triangles(faces[f], &rel, &below, &mut out);
            }
        }
        out
    };
    let cavity_list: Vec<usize> = (0..ncomp).filter(|&c| is_cavity[c]).collect();
    let mut cavity_cache: Vec<Option<Vec<[[f64; 3]; 3]>>> = vec![None; ncomp];
    for c in 0..ncomp {
        if c == water_label || !has_face[c] || is_cavity[c] {
            continue;
        }
        // A closed part with water around it: does a dry cavity enclose it?
        let probe = (0..nf)
            .find(|&f| active[f] && labels[f] as usize == c)
            .map(|f| {
                let mut tris = Vec::new();
                clipped_triangles(faces[f], &rel, &below, &mut tris);
                let t = tris[0];
                [
                    (t[0][0] + t[1][0] + t[2][0]) / 3.0,
                    (t[0][1] + t[1][1] + t[2][1]) / 3.0,
                    (t[0][2] + t[1][2] + t[2][2]) / 3.0,
                ]
            })
            .expect("component has a face");
        let mut enclosed = false;
        for &cv in &cavity_list {
            let tris = cavity_cache[cv].get_or_insert_with(|| cavity_tris(cv));
            // Downward rays never meet the cavity's cap, which lies on the water plane above.
            if vertical_winding(tris.iter().copied(), probe, false) != 0 {
                enclosed = true;
                break;
            }
        }
        borders_water[c] = !enclosed;
    }

    let mut disp = Moments::default();
    let mut naive = Moments::default();
    for f in 0..nf {
        if !active[f] {
            continue;
        }
        naive.add(&face_m[f]);
        if borders_water[labels[f] as usize] {
            disp.add(&face_m[f]);
        }
    }

    let mut wp = AreaMoments::default();
    for (i, l) in loops.iter().enumerate() {
        if borders_water[labels[region_node[i] as usize] as usize] {
            for k in 0..6 {
                wp.0[k] += l.area.0[k];
            }
        }
    }
    let waterplane = principal(wp, o);
    let v = disp.v;
    let cb = if v > 0.0 {
        [
            o[0] + disp.m[0] / v,
            o[1] + disp.m[1] / v,
            o[2] + disp.m[2] / v,
        ]
    } else {
        [o[0], o[1], h]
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
        cavities: cavity_list.len(),
        waterplane,
        bm_min_mm: bm,
        metacenter_z_mm: cb[2] + bm,
    }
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
