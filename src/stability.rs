//! Floating equilibrium and large-angle stability of a body with a known mass distribution.
//!
//! A [`Body`] is a closed mesh (posed frame, mm) with its mass (g) and centre of gravity (mm).
//! Turning it about its centre of gravity and finding the waterline where it displaces its own
//! mass gives, with the exact hydrostatics, the righting arm GZ: the horizontal distance between
//! the centre of gravity and the centre of buoyancy, positive when the pair turns the body back.
//! [`equilibrium`] finds the heel and trim where both horizontal arms vanish, preferring the stable
//! equilibrium nearest the start; [`gz_curve`] sweeps one heel axis from 0 to 180 degrees (trim held).

use serde::Serialize;

use crate::hydrostatics::{Hydrostatics, equilibrium_waterline_near_mm, hydrostatics};
use crate::mesh::Mesh;
use crate::pose::{apply, mat_mul};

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
    let h =
        equilibrium_waterline_near_mm(&turned, body.mass_g, body.fluid_density_g_cm3, guess_mm)?;
    let hs = hydrostatics(&turned, h);
    let b = hs.center_of_buoyancy_mm;
    let v = hs.displaced_volume_mm3;
    let (imin, imax) = (hs.waterplane.i_min_mm4, hs.waterplane.i_max_mm4);
    let (gm_min, gm_max) = if v > 0.0 {
        (b[2] + imin / v - g[2], b[2] + imax / v - g[2])
    } else {
        (b[2] - g[2], b[2] - g[2])
    };
    Some(Floating {
        waterline_mm: h,
        arm_mm: [b[0] - g[0], b[1] - g[1], b[2] - g[2]],
        hydrostatics: hs,
        gm_min_mm: gm_min,
        gm_max_mm: gm_max,
    })
}

/// The righting arm (mm) at heel `phi_deg` about the horizontal `axis`: positive when buoyancy and
/// weight turn the body back toward zero heel.
pub fn righting_arm(body: &Body, axis: [f64; 2], phi_deg: f64) -> Option<f64> {
    righting_arm_near(body, axis, phi_deg, body.draft_guess_mm).map(|(gz, _)| gz)
}

/// The righting arm (mm) and the waterline (mm) found, starting the search from `guess_mm`.
fn righting_arm_near(
    body: &Body,
    axis: [f64; 2],
    phi_deg: f64,
    guess_mm: Option<f64>,
) -> Option<(f64, f64)> {
    let f = float_turned_near(body, about_axis(axis, phi_deg), guess_mm)?;
    let r = f.arm_mm;
    // Moment of buoyancy about G per unit weight: r x z = (r_y, -r_x, 0); restoring opposes +phi.
    let l = (axis[0] * axis[0] + axis[1] * axis[1]).sqrt();
    Some((-(r[1] * axis[0] - r[0] * axis[1]) / l, f.waterline_mm))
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

fn arms(body: &Body, heel: f64, trim: f64) -> Option<([f64; 2], Floating)> {
    let f = float_turned(body, heel_trim(heel, trim))?;
    Some(([f.arm_mm[0], f.arm_mm[1]], f))
}

/// Newton on the horizontal arms over (heel, trim) from `start`, steps capped at `max_step` degrees.
fn newton(body: &Body, start: [f64; 2], tol_mm: f64) -> Option<([f64; 2], Floating, usize)> {
    let mut x = start;
    let (mut r, mut f) = arms(body, x[0], x[1])?;
    let d = 1e-3; // degrees, for the finite-difference Jacobian
    for it in 0..40 {
        if r[0].abs().max(r[1].abs()) < tol_mm {
            return Some((x, f, it));
        }
        let (rh, _) = arms(body, x[0] + d, x[1])?;
        let (rt, _) = arms(body, x[0], x[1] + d)?;
        let j = [
            [(rh[0] - r[0]) / d, (rt[0] - r[0]) / d],
            [(rh[1] - r[1]) / d, (rt[1] - r[1]) / d],
        ];
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        let mut step = if det.abs() > 1e-300 {
            [
                (-r[0] * j[1][1] + r[1] * j[0][1]) / det,
                (-r[1] * j[0][0] + r[0] * j[1][0]) / det,
            ]
        } else {
            return None;
        };
        let norm = (step[0] * step[0] + step[1] * step[1]).sqrt();
        if norm > 10.0 {
            step = [step[0] * 10.0 / norm, step[1] * 10.0 / norm];
        }
        // Backtrack until the residual shrinks.
        let mut a = 1.0;
        loop {
            let y = [x[0] + a * step[0], x[1] + a * step[1]];
            if let Some((ry, fy)) = arms(body, y[0], y[1])
                && (ry[0].hypot(ry[1]) < r[0].hypot(r[1]) || a < 1e-3)
            {
                x = y;
                r = ry;
                f = fy;
                break;
            }
            a *= 0.5;
            if a < 1e-4 {
                return None;
            }
        }
    }
    (r[0].abs().max(r[1].abs()) < 10.0 * tol_mm).then_some((x, f, 40))
}

/// The equilibrium nearest `start` (heel, trim in degrees), stable if one is reachable: from an
/// unstable equilibrium the body is nudged about its least-stable axis and followed until the
/// righting arm turns restoring, as it would roll over in the water.
pub fn equilibrium(body: &Body, start: [f64; 2]) -> Option<Equilibrium> {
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
    let mut last: Option<Equilibrium> = None;
    for _ in 0..4 {
        let Some((x, f, it)) = newton(body, guess, tol) else {
            break;
        };
        let e = finish(x, f, it);
        if e.stable {
            return Some(e);
        }
        let ax = e.floating.hydrostatics.waterplane.i_min_axis;
        let here = heel_trim(x[0], x[1]);
        last = Some(e);
        let mut next: Option<(f64, [f64; 2])> = None;
        for sense in [1.0, -1.0] {
            let mut prev_gz: Option<f64> = None;
            let mut phi = 0.0;
            while phi < 180.0 {
                phi += 1.0;
                let rot = mat_mul(about_axis(ax, sense * phi), here);
                let Some(f) = float_turned(body, rot) else {
                    break;
                };
                let r = f.arm_mm;
                let gz = -(r[1] * ax[0] - r[0] * ax[1]) * sense;
                if prev_gz.is_some_and(|p| p < 0.0) && gz >= 0.0 {
                    if next.is_none_or(|(p, _)| phi < p) {
                        next = Some((phi, angles_of(rot)));
                    }
                    break;
                }
                prev_gz = Some(gz);
            }
        }
        match next {
            Some((_, g)) => guess = g,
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

/// One point of a righting-arm curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GzPoint {
    /// Heel (deg).
    pub heel_deg: f64,
    /// Righting arm (mm); positive turns the body back.
    pub gz_mm: f64,
}

/// An equilibrium on a righting-arm curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GzEquilibrium {
    /// Heel (deg).
    pub heel_deg: f64,
    /// Stable (GZ rising through zero) or not.
    pub stable: bool,
}

/// A righting-arm curve about one horizontal axis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GzCurve {
    /// The heel axis (unit, x, y).
    pub axis: [f64; 2],
    /// GZ at every step.
    pub points: Vec<GzPoint>,
    /// First heel above 0 where GZ falls to zero from positive: the angle of vanishing stability (deg).
    pub vanishing_stability_deg: Option<f64>,
    /// Every zero crossing of GZ, with its stability.
    pub equilibria: Vec<GzEquilibrium>,
}

/// GZ from 0 to 180 degrees in `step_deg` steps about `axis` (trim held fixed), with the zero
/// crossings refined by regula falsi.
pub fn gz_curve(body: &Body, axis: [f64; 2], step_deg: f64) -> GzCurve {
    let steps = (180.0 / step_deg).round().max(1.0) as usize;
    // In heel order, each waterline search starts from the previous one: a few Newton steps each.
    let mut points: Vec<GzPoint> = Vec::with_capacity(steps + 1);
    let mut waterlines: Vec<f64> = Vec::with_capacity(steps + 1);
    let mut guess = body.draft_guess_mm;
    for i in 0..=steps {
        let phi = 180.0 * i as f64 / steps as f64;
        if let Some((gz, h)) = righting_arm_near(body, axis, phi, guess) {
            points.push(GzPoint {
                heel_deg: phi,
                gz_mm: gz,
            });
            waterlines.push(h);
            guess = Some(h);
        }
    }
    let (lo, hi) = body.mesh.bounds();
    let size = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
    let zero = 1e-9 * size.max(1.0);
    let sign = |g: f64| if g.abs() < zero { 0.0 } else { g.signum() };
    let mut equilibria = Vec::new();
    for i in 0..points.len() {
        let (p, sp) = (points[i], sign(points[i].gz_mm));
        let next = points.get(i + 1).map(|q| sign(q.gz_mm));
        let prev = if i > 0 {
            Some(sign(points[i - 1].gz_mm))
        } else {
            None
        };
        if sp == 0.0 {
            // An equilibrium on a sample (upright, or a symmetric pose): stable when GZ rises through it.
            let before = prev.unwrap_or(-next.unwrap_or(0.0));
            let after = next.unwrap_or(-before);
            equilibria.push(GzEquilibrium {
                heel_deg: p.heel_deg,
                stable: before <= 0.0 && after > 0.0,
            });
            continue;
        }
        let Some(sn) = next else { continue };
        if sn != 0.0 && sn != sp {
            // Illinois regula falsi on the bracket, each search starting between its ends' waterlines.
            let near = Some(0.5 * (waterlines[i] + waterlines[i + 1]));
            let (mut l, mut r) = (p.heel_deg, points[i + 1].heel_deg);
            let (mut gl, mut gr) = (p.gz_mm, points[i + 1].gz_mm);
            let mut m = 0.5 * (l + r);
            for _ in 0..30 {
                m = if gr != gl {
                    (l * gr - r * gl) / (gr - gl)
                } else {
                    0.5 * (l + r)
                };
                let gm = righting_arm_near(body, axis, m, near).map_or(0.0, |(g, _)| g);
                if gm.abs() < zero || (r - l) < 1e-9 {
                    break;
                }
                if (gm < 0.0) == (gl < 0.0) {
                    l = m;
                    gl = gm;
                    gr *= 0.5;
                } else {
                    r = m;
                    gr = gm;
                    gl *= 0.5;
                }
            }
            equilibria.push(GzEquilibrium {
                heel_deg: m,
                stable: sp < 0.0,
            });
        }
    }
    let vanishing = equilibria
        .iter()
        .find(|e| !e.stable && e.heel_deg > 0.0)
        .map(|e| e.heel_deg);
    GzCurve {
        axis,
        points,
        vanishing_stability_deg: vanishing,
        equilibria,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::cuboid;

    fn body(mesh: &Mesh, s: f64) -> Body<'_> {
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
    fn box_barge_gz_follows_the_wall_sided_formula() {
        // 10 x 4 x 2 barge (mm) at half density: draft 1, KG 1, GM = 0.5 + 16/12 - 1.
        let m = cuboid([0.0; 3], [10.0, 4.0, 2.0]).into_mesh().unwrap();
        let b = body(&m, 0.5);
        let (gm, bm) = (0.5 + 4.0 / 3.0 - 1.0, 4.0 / 3.0);
        // Deck edge immersion at tan(phi) = 1 / 2, about 26.6 deg.
        for phi in [2.0f64, 5.0, 10.0, 15.0, 20.0, 25.0] {
            let gz = righting_arm(&b, [1.0, 0.0], phi).unwrap();
            let t = phi.to_radians();
            let want = t.sin() * (gm + bm / 2.0 * t.tan().powi(2));
            assert!(
                (gz - want).abs() <= 1e-6 * want.abs(),
                "phi {phi}: {gz} vs {want}"
            );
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

    #[test]
    fn gz_curve_finds_vanishing_angle_of_the_barge() {
        let m = cuboid([0.0; 3], [10.0, 4.0, 2.0]).into_mesh().unwrap();
        let c = gz_curve(&body(&m, 0.5), [1.0, 0.0], 5.0);
        assert!(c.equilibria[0].stable && c.equilibria[0].heel_deg == 0.0);
        let v = c.vanishing_stability_deg.expect("capsizes somewhere");
        assert!(v > 30.0 && v < 180.0, "{v}");
        // Upside down is the symmetric equilibrium of a box; it is found near 180 or as a crossing.
        assert!(c.points.iter().any(|p| p.gz_mm < 0.0));
    }
}
