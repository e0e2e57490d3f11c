//! Floating equilibrium and large-angle stability of a body with a known mass distribution.
//!
//! A [`Body`] is a closed mesh (posed frame, mm) with its mass (g) and centre of gravity (mm).
//! Turning it about its centre of gravity and finding the waterline where it displaces its own
//! mass gives, with the exact hydrostatics, the righting arm GZ: the horizontal distance between
//! the centre of gravity and the centre of buoyancy, positive when the pair turns the body back.
//! [`equilibrium`] finds the heel and trim where both horizontal arms vanish, preferring the stable
//! equilibrium nearest the start; [`gz::gz_curve`] sweeps one heel axis from 0 to 180 degrees
//! (trim held).

pub mod gz;

use serde::Serialize;

use crate::mesh::Mesh;
use crate::mesh::pose::{apply, mat_mul};
use crate::physics::hydrostatics::{Hydrostatics, equilibrium_waterline_near_mm, hydrostatics};

/// A floating body: shape, mass and centre of gravity.
#[derive(Debug, Clone, Copy)]
pub struct Body<'a> {
    /// The outer shape (closed mesh, posed frame, mm).
    pub mesh: &'a Mesh,
    /// Total mass (g).
    pub mass_g: f64,
    /// Centre of gravity (mm, posed frame).
    pub cg_mm: [f64; 3],
    /// Fluid density (g/cm3).
    pub fluid_density_g_cm3: f64,
    /// A waterline to start the search from (mm), e.g. the design waterline.
    pub draft_guess_mm: Option<f64>,
}

/// How the body floats once turned by a rotation about its centre of gravity.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Floating {
    /// Waterline height in the turned frame (mm).
    pub waterline_mm: f64,
    /// Hydrostatics of the turned shape at that waterline.
    pub hydrostatics: Hydrostatics,
    /// Centre of buoyancy minus centre of gravity, world frame (mm).
    pub arm_mm: [f64; 3],
    /// z_M - z_G about the least-stable axis of the waterplane (mm).
    pub gm_min_mm: f64,
    /// z_M - z_G about the most-stable axis (mm).
    pub gm_max_mm: f64,
}

/// Rotation by `heel_deg` about x, then `trim_deg` about y (both through the centre of gravity).
pub fn heel_trim(heel_deg: f64, trim_deg: f64) -> [[f64; 3]; 3] {
    let (sh, ch) = heel_deg.to_radians().sin_cos();
    let (st, ct) = trim_deg.to_radians().sin_cos();
    let rx = [[1.0, 0.0, 0.0], [0.0, ch, -sh], [0.0, sh, ch]];
    let ry = [[ct, 0.0, st], [0.0, 1.0, 0.0], [-st, 0.0, ct]];
    mat_mul(ry, rx)
}

/// Rotation by `angle_deg` about the horizontal axis `(ax, ay)`.
pub fn about_axis(axis: [f64; 2], angle_deg: f64) -> [[f64; 3]; 3] {
    let l = (axis[0] * axis[0] + axis[1] * axis[1]).sqrt();
    let (x, y) = (axis[0] / l, axis[1] / l);
    let (s, c) = angle_deg.to_radians().sin_cos();
    let t = 1.0 - c;
    [
        [t * x * x + c, t * x * y, s * y],
        [t * x * y, t * y * y + c, -s * x],
        [-s * y, s * x, c],
    ]
}

/// Float the body turned by `rot` about its centre of gravity; `None` if it sinks.
pub fn float_turned(body: &Body, rot: [[f64; 3]; 3]) -> Option<Floating> {
    float_turned_near(body, rot, body.draft_guess_mm)
}

/// As [`float_turned`], starting the waterline search from `guess_mm` (e.g. the waterline of a
/// nearby heel angle).
pub fn float_turned_near(
    body: &Body,
    rot: [[f64; 3]; 3],
    guess_mm: Option<f64>,
) -> Option<Floating> {
    let g = body.cg_mm;
    let turned = body.mesh.map_vertices(|p| {
        let q = apply(rot, [p[0] - g[0], p[1] - g[1], p[2] - g[2]]);
        [q[0] + g[0], q[1] + g[1], q[2] + g[2]]
    });
    // Turning about C_G keeps C_G in place, so the unturned waterline is a good first guess.
    let hs = match waterline_newton(&turned, body, guess_mm) {
        Some(hs) => hs,
        None => {
            let h = equilibrium_waterline_near_mm(
                &turned,
                body.mass_g,
                body.fluid_density_g_cm3,
                guess_mm,
            )?;
            hydrostatics(&turned, h)
        }
    };
    let b = hs.center_of_buoyancy_mm;
    let v = hs.displaced_volume_mm3;
    let (imin, imax) = (hs.waterplane.i_min_mm4, hs.waterplane.i_max_mm4);
    let (gm_min, gm_max) = if v > 0.0 {
        (b[2] + imin / v - g[2], b[2] + imax / v - g[2])
    } else {
        (b[2] - g[2], b[2] - g[2])
    };
    Some(Floating {
        waterline_mm: hs.waterline_mm,
        arm_mm: [b[0] - g[0], b[1] - g[1], b[2] - g[2]],
        hydrostatics: hs,
        gm_min_mm: gm_min,
        gm_max_mm: gm_max,
    })
}

/// Newton on the waterline of `turned` from `guess_mm` (dV/dh = waterplane area), to the same
/// tolerance as [`equilibrium_waterline_near_mm`], keeping the hydrostatics of the last step so
/// the caller need not evaluate them again; `None` when it does not converge from there.
fn waterline_newton(turned: &Mesh, body: &Body, guess_mm: Option<f64>) -> Option<Hydrostatics> {
    let target = body.mass_g * 1000.0 / body.fluid_density_g_cm3; // mm3
    let (lo, hi) = turned.bounds();
    let mut h = guess_mm.filter(|g| *g > lo[2] && *g < hi[2])?;
    for _ in 0..8 {
        let hs = hydrostatics(turned, h);
        let r = target - hs.displaced_volume_mm3;
        if r.abs() <= 1e-13 * target {
            return Some(hs);
        }
        let a = hs.waterplane.area_mm2;
        if !(a > 0.0) {
            return None;
        }
        h += r / a;
        if !(h > lo[2] && h < hi[2]) {
            return None;
        }
    }
    None
}

/// Derivative of the horizontal arms (mm per degree) with respect to (heel, trim) at `x`, from
/// the hydrostatics at that pose: a small extra turn `w` (rad, world frame) about C_G carries C_B
/// with the body (`w x arm`) and tilts the water plane about the centre of roll, which moves C_B
/// by the waterplane's second moments over the displaced volume (the metacentric formula). Exact to
/// first order; wall-sided layers keep it exact until the waterline reaches a layer edge.
pub fn arm_jacobian(f: &Floating, x: [f64; 2]) -> [[f64; 2]; 2] {
    let deg = 1f64.to_radians();
    let (st, ct) = x[1].to_radians().sin_cos();
    // R = Ry(trim) Rx(heel): a heel step turns about Ry(trim) x, a trim step about y.
    let dh = d_arm(f, [ct * deg, 0.0, -st * deg]);
    let dt = d_arm(f, [0.0, deg, 0.0]);
    [[dh[0], dt[0]], [dh[1], dt[1]]]
}

/// Change of the horizontal arms (mm) for a small extra turn `w` (rad, world frame) about C_G.
pub(super) fn d_arm(f: &Floating, w: [f64; 3]) -> [f64; 2] {
    let wp = &f.hydrostatics.waterplane;
    let v = f.hydrostatics.displaced_volume_mm3.max(1e-300);
    let r = f.arm_mm;
    // In the body frame the water plane tilts by (w_y, -w_x) about the centre of roll.
    [
        (w[1] * wp.iyy_mm4 - w[0] * wp.ixy_mm4) / v + w[1] * r[2] - w[2] * r[1],
        (w[1] * wp.ixy_mm4 - w[0] * wp.ixx_mm4) / v + w[2] * r[0] - w[0] * r[2],
    ]
}

/// The equilibrium's response to small changes of mass and centre of gravity, linearised at it:
/// for the Monte Carlo, where each sample would otherwise need a full solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linearized {
    angles: [f64; 2],
    mass_g: f64,
    cg_mm: [f64; 3],
    rot: [[f64; 3]; 3],
    jac: [[f64; 2]; 2],
    arm_per_g: [f64; 2],
}

impl Linearized {
    /// Linearise `body` about its equilibrium `eq`.
    pub fn at(body: &Body, eq: &Equilibrium) -> Self {
        let f = &eq.floating;
        let hs = &f.hydrostatics;
        let v = hs.displaced_volume_mm3.max(1e-300);
        let b = hs.center_of_buoyancy_mm;
        let cr = hs.waterplane.center_of_roll_mm;
        // One more gram sinks the body by a slab at the waterplane: C_B moves toward its centroid.
        let dv = 1000.0 / body.fluid_density_g_cm3;
        Linearized {
            angles: [eq.heel_deg, eq.trim_deg],
            mass_g: body.mass_g,
            cg_mm: body.cg_mm,
            rot: heel_trim(eq.heel_deg, eq.trim_deg),
            jac: arm_jacobian(f, [eq.heel_deg, eq.trim_deg]),
            arm_per_g: [dv * (cr[0] - b[0]) / v, dv * (cr[1] - b[1]) / v],
        }
    }

    /// Heel and trim (deg) of the equilibrium with mass `mass_g` and centre of gravity `cg_mm`.
    pub fn angles(&self, mass_g: f64, cg_mm: [f64; 3]) -> [f64; 2] {
        let dg = [
            cg_mm[0] - self.cg_mm[0],
            cg_mm[1] - self.cg_mm[1],
            cg_mm[2] - self.cg_mm[2],
        ];
        // Moving C_G by dg (body frame) moves it by R dg in the world; the arm is C_B - C_G.
        let rdg = apply(self.rot, dg);
        let dm = mass_g - self.mass_g;
        let dr = [
            self.arm_per_g[0] * dm - rdg[0],
            self.arm_per_g[1] * dm - rdg[1],
        ];
        let j = self.jac;
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        [
            self.angles[0] - (j[1][1] * dr[0] - j[0][1] * dr[1]) / det,
            self.angles[1] - (-j[1][0] * dr[0] + j[0][0] * dr[1]) / det,
        ]
    }
}

/// An equilibrium found by [`equilibrium`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Equilibrium {
    /// Heel about x (deg).
    pub heel_deg: f64,
    /// Trim about y (deg).
    pub trim_deg: f64,
    /// Total tilt from the start pose (deg).
    pub tilt_deg: f64,
    /// How it floats there.
    pub floating: Floating,
    /// Whether it is stable (both GMs positive).
    pub stable: bool,
    /// Newton iterations used.
    pub iterations: usize,
}

/// Newton on the horizontal arms over (heel, trim) from `start` with the hydrostatic Jacobian,
/// each waterline search starting from the last; steps capped at 10 degrees and backtracked.
fn newton(
    body: &Body,
    start: [f64; 2],
    guess_mm: Option<f64>,
    tol_mm: f64,
) -> Option<([f64; 2], Floating, usize)> {
    let mut x = start;
    let mut f = float_turned_near(body, heel_trim(x[0], x[1]), guess_mm)?;
    let residual = |f: &Floating| f.arm_mm[0].hypot(f.arm_mm[1]);
    for it in 0..40 {
        let r = [f.arm_mm[0], f.arm_mm[1]];
        if r[0].abs().max(r[1].abs()) < tol_mm {
            return Some((x, f, it));
        }
        let j = arm_jacobian(&f, x);
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        if !(det.abs() > 1e-300) {
            return None;
        }
        let mut step = [
            (-r[0] * j[1][1] + r[1] * j[0][1]) / det,
            (-r[1] * j[0][0] + r[0] * j[1][0]) / det,
        ];
        let norm = step[0].hypot(step[1]);
        if norm > 10.0 {
            step = [step[0] * 10.0 / norm, step[1] * 10.0 / norm];
        }
        // Backtrack until the residual shrinks.
        let mut a = 1.0;
        loop {
            let y = [x[0] + a * step[0], x[1] + a * step[1]];
            if let Some(fy) = float_turned_near(body, heel_trim(y[0], y[1]), Some(f.waterline_mm))
                && (residual(&fy) < residual(&f) || a < 1e-3)
            {
                x = y;
                f = fy;
                break;
            }
            a *= 0.5;
            if a < 1e-4 {
                return None;
            }
        }
    }
    (f.arm_mm[0].abs().max(f.arm_mm[1].abs()) < 10.0 * tol_mm).then_some((x, f, 40))
}

/// The equilibrium nearest `start` (heel, trim in degrees), stable if one is reachable: from an
/// unstable equilibrium the body is nudged about its least-stable axis and followed until the
/// righting arm turns restoring, as it would roll over in the water.
pub fn equilibrium(body: &Body, start: [f64; 2]) -> Option<Equilibrium> {
    settle(body, start, body.draft_guess_mm)
}

/// As [`equilibrium`], starting from a nearby equilibrium `from` (its pose and its waterline):
/// for a body changed a little, e.g. a percent denser.
pub fn equilibrium_near(body: &Body, from: &Equilibrium) -> Option<Equilibrium> {
    settle(
        body,
        [from.heel_deg, from.trim_deg],
        Some(from.floating.waterline_mm),
    )
}

fn settle(body: &Body, start: [f64; 2], guess_mm: Option<f64>) -> Option<Equilibrium> {
    let (lo, hi) = body.mesh.bounds();
    let size = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
    let tol = 1e-9 * size.max(1.0);
    let finish = |x: [f64; 2], f: Floating, it: usize| {
        let r = heel_trim(x[0], x[1]);
        // Tilt: angle between the body's up axis and the vertical.
        let tilt = r[2][2].clamp(-1.0, 1.0).acos().to_degrees();
        Equilibrium {
            heel_deg: x[0],
            trim_deg: x[1],
            tilt_deg: tilt,
            stable: f.gm_min_mm > 0.0,
            floating: f,
            iterations: it,
        }
    };
    // From each unstable equilibrium, roll about its weakest axis (both senses) until GZ restores,
    // and settle again: a few rounds reach a stable pose (a cube may go edge-down, then corner-down).
    let mut guess = start;
    let mut guess_h = guess_mm;
    let mut last: Option<Equilibrium> = None;
    for _ in 0..4 {
        let Some((x, f, it)) = newton(body, guess, guess_h, tol) else {
            break;
        };
        let e = finish(x, f, it);
        if e.stable {
            return Some(e);
        }
        let ax = e.floating.hydrostatics.waterplane.i_min_axis;
        let here = heel_trim(x[0], x[1]);
        let h0 = e.floating.waterline_mm;
        last = Some(e);
        let mut next: Option<(f64, [f64; 2], f64)> = None;
        for sense in [1.0, -1.0] {
            let mut prev_gz: Option<f64> = None;
            let mut h = Some(h0);
            let mut phi = 0.0;
            while phi < 180.0 {
                phi += 1.0;
                let rot = mat_mul(about_axis(ax, sense * phi), here);
                let Some(f) = float_turned_near(body, rot, h) else {
                    break;
                };
                h = Some(f.waterline_mm);
                let r = f.arm_mm;
                let gz = -(r[1] * ax[0] - r[0] * ax[1]) * sense;
                if prev_gz.is_some_and(|p| p < 0.0) && gz >= 0.0 {
                    if next.is_none_or(|(p, _, _)| phi < p) {
                        next = Some((phi, angles_of(rot), f.waterline_mm));
                    }
                    break;
                }
                prev_gz = Some(gz);
            }
        }
        match next {
            Some((_, g, h)) => {
                guess = g;
                guess_h = Some(h);
            }
            None => break,
        }
    }
    last
}

/// Heel and trim angles (deg) of a rotation of the form Ry(trim) Rx(heel).
fn angles_of(r: [[f64; 3]; 3]) -> [f64; 2] {
    let trim = (-r[2][0]).clamp(-1.0, 1.0).asin();
    let heel = r[2][1].atan2(r[2][2]);
    [heel.to_degrees(), trim.to_degrees()]
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::mesh::shapes::cuboid;

    /// A body of `mesh` at relative density `s`, its centre of gravity at the centroid.
    pub(in crate::physics::stability) fn body(mesh: &Mesh, s: f64) -> Body<'_> {
        let (v, c) = mesh.volume_and_centroid();
        Body {
            mesh,
            mass_g: s * v / 1000.0,
            cg_mm: c,
            fluid_density_g_cm3: 1.0,
            draft_guess_mm: Some(s * 10.0),
        }
    }

    #[test]
    fn square_bar_settles_at_the_closed_form_angle() {
        let m = cuboid([0.0; 3], [200.0, 10.0, 10.0]).into_mesh().unwrap();
        for (s, want) in [(0.22f64, None), (0.24, None), (0.5, Some(45.0))] {
            let b = body(&m, s);
            let e = equilibrium(&b, [0.0, 0.0]).unwrap();
            let want =
                want.unwrap_or_else(|| (12.0 * s * (1.0 - s) - 2.0).sqrt().atan().to_degrees());
            assert!(e.stable, "s = {s}");
            assert!(
                (e.heel_deg.abs() - want).abs() < 1e-3,
                "s = {s}: {} vs {want}",
                e.heel_deg
            );
            assert!(e.trim_deg.abs() < 1e-6);
        }
    }

    #[test]
    fn cube_stability_bounds() {
        let m = cuboid([0.0; 3], [10.0, 10.0, 10.0]).into_mesh().unwrap();
        let upright = |s: f64| {
            float_turned(&body(&m, s), heel_trim(0.0, 0.0))
                .unwrap()
                .gm_min_mm
        };
        // GM = s/2 + 1/(12 s) - 1/2 in units of the side.
        for s in [0.15, 0.5, 0.85] {
            let want = 10.0 * (s / 2.0 + 1.0 / (12.0 * s) - 0.5);
            assert!((upright(s) - want).abs() < 1e-9, "s = {s}");
        }
        assert!(upright(0.15) > 0.0);
        assert!(upright(0.5) < 0.0);
        let e = equilibrium(&body(&m, 0.15), [0.0, 0.0]).unwrap();
        assert!(e.stable && e.tilt_deg < 1e-6);
        let e = equilibrium(&body(&m, 0.5), [0.0, 0.0]).unwrap();
        assert!(
            e.stable && e.tilt_deg > 10.0,
            "a half-density cube does not float face-down: {e:?}"
        );
    }

    /// A 100 x 60 x 40 box at density 0.4 with its C_G moved off the centre.
    fn offset_box(mesh: &Mesh) -> Body<'_> {
        let mut b = body(mesh, 0.4);
        b.cg_mm = [b.cg_mm[0] + 5.0, b.cg_mm[1] - 3.0, b.cg_mm[2] - 2.0];
        b
    }

    #[test]
    fn arm_jacobian_matches_finite_differences() {
        let m = cuboid([0.0; 3], [100.0, 60.0, 40.0]).into_mesh().unwrap();
        let b = offset_box(&m);
        for x in [[0.0, 0.0], [7.0, -4.0], [-12.0, 9.0]] {
            let f = float_turned(&b, heel_trim(x[0], x[1])).unwrap();
            let j = arm_jacobian(&f, x);
            let h = 1e-4;
            let arm = |y: [f64; 2]| float_turned(&b, heel_trim(y[0], y[1])).unwrap().arm_mm;
            for k in 0..2 {
                let (mut p, mut q) = (x, x);
                p[k] += h;
                q[k] -= h;
                let (ap, aq) = (arm(p), arm(q));
                for i in 0..2 {
                    let fd = (ap[i] - aq[i]) / (2.0 * h);
                    assert!(
                        (fd - j[i][k]).abs() < 1e-5 * (1.0 + fd.abs()),
                        "at {x:?}: d arm_{i} / d x_{k}: {} analytic vs {fd} differenced",
                        j[i][k]
                    );
                }
            }
        }
    }

    #[test]
    fn linearized_equilibrium_follows_small_changes() {
        let m = cuboid([0.0; 3], [100.0, 60.0, 40.0]).into_mesh().unwrap();
        let b = body(&m, 0.4);
        let eq = equilibrium(&b, [0.0, 0.0]).unwrap();
        let lin = Linearized::at(&b, &eq);
        // 2 % heavier with C_G 0.3 mm to +y and 0.2 mm to -x: a small heel and trim.
        let changed = Body {
            mass_g: b.mass_g * 1.02,
            cg_mm: [b.cg_mm[0] - 0.2, b.cg_mm[1] + 0.3, b.cg_mm[2]],
            ..b
        };
        let full = equilibrium_near(&changed, &eq).unwrap();
        let a = lin.angles(changed.mass_g, changed.cg_mm);
        assert!(
            full.heel_deg.abs() > 0.1 && full.trim_deg.abs() > 0.05,
            "{full:?}"
        );
        for (l, f) in [(a[0], full.heel_deg), (a[1], full.trim_deg)] {
            assert!((l - f).abs() < 0.03 * f.abs(), "linear {l} vs solved {f}");
        }
        // Mass alone at the centre does not tilt a symmetric box.
        let a = lin.angles(b.mass_g * 1.05, b.cg_mm);
        assert!(a[0].abs() < 1e-9 && a[1].abs() < 1e-9, "{a:?}");
    }

    #[test]
    fn a_warm_start_finds_the_same_equilibrium() {
        let m = cuboid([0.0; 3], [100.0, 60.0, 40.0]).into_mesh().unwrap();
        let b = offset_box(&m);
        let cold = equilibrium(&b, [0.0, 0.0]).unwrap();
        let heavier = Body {
            mass_g: b.mass_g * 1.01,
            ..b
        };
        let warm = equilibrium_near(&heavier, &cold).unwrap();
        let again = equilibrium(&heavier, [0.0, 0.0]).unwrap();
        assert!(warm.stable && again.stable);
        assert!((warm.heel_deg - again.heel_deg).abs() < 1e-7);
        assert!((warm.trim_deg - again.trim_deg).abs() < 1e-7);
        assert!(warm.iterations <= again.iterations);
    }
}
