//! Righting-arm curves: GZ(phi) of a [`Body`] turned about one horizontal axis from 0 to 180
//! degrees (trim held), with every zero crossing (an equilibrium about that axis) refined and
//! classified, and the angle of vanishing stability.

use serde::Serialize;

use crate::physics::stability::{Body, about_axis, d_arm, float_turned_near};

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
    gz_sample(body, axis, phi_deg, guess_mm).map(|s| (s.gz_mm, s.waterline_mm))
}

/// The righting arm at one heel, with its slope and the waterline's, from the hydrostatics there.
#[derive(Debug, Clone, Copy)]
struct GzSample {
    gz_mm: f64,
    /// dGZ / dphi (mm per degree).
    slope_mm: f64,
    waterline_mm: f64,
    /// Predicted dh / dphi (mm per degree): the centre of roll is carried with the body.
    waterline_slope_mm: f64,
}

impl GzSample {
    /// The waterline predicted at heel `phi_deg` from this sample at `at_deg`.
    fn waterline_at(&self, at_deg: f64, phi_deg: f64) -> f64 {
        self.waterline_mm + self.waterline_slope_mm * (phi_deg - at_deg)
    }
}

fn gz_sample(body: &Body, axis: [f64; 2], phi_deg: f64, guess_mm: Option<f64>) -> Option<GzSample> {
    let f = float_turned_near(body, about_axis(axis, phi_deg), guess_mm)?;
    let l = axis[0].hypot(axis[1]);
    let a = [axis[0] / l, axis[1] / l];
    // Moment of buoyancy about G per unit weight: r x z = (r_y, -r_x, 0); restoring opposes +phi.
    let gz = |r: [f64; 2]| -(r[1] * a[0] - r[0] * a[1]);
    let deg = 1f64.to_radians();
    let w = [a[0] * deg, a[1] * deg, 0.0];
    let cr = f.hydrostatics.waterplane.center_of_roll_mm;
    let g = body.cg_mm;
    Some(GzSample {
        gz_mm: gz([f.arm_mm[0], f.arm_mm[1]]),
        slope_mm: gz(d_arm(&f, w)),
        waterline_mm: f.waterline_mm,
        waterline_slope_mm: w[0] * (cr[1] - g[1]) - w[1] * (cr[0] - g[0]),
    })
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

/// The heel (deg) where GZ crosses zero between the samples `lo` and `hi` (GZ of opposite signs):
/// Newton with the hydrostatic slope from the better end, kept inside the bracket (bisection when a
/// step would leave it, e.g. across a deck edge).
fn refine_crossing(
    body: &Body,
    axis: [f64; 2],
    lo: (GzPoint, GzSample),
    hi: (GzPoint, GzSample),
    zero: f64,
) -> f64 {
    let ((p, s_lo), (q, s_hi)) = (lo, hi);
    let (mut l, mut r) = (p.heel_deg, q.heel_deg);
    let gl = p.gz_mm;
    let (mut at, mut best) = if p.gz_mm.abs() <= q.gz_mm.abs() {
        (l, s_lo)
    } else {
        (r, s_hi)
    };
    let mut m = at;
    for _ in 0..60 {
        let step = -best.gz_mm / best.slope_mm;
        if best.gz_mm.abs() < zero || step.abs() < 1e-10 || (r - l) < 1e-10 {
            m = if (at + step) > l && (at + step) < r {
                at + step
            } else {
                at
            };
            break;
        }
        m = if step.is_finite() && at + step > l && at + step < r {
            at + step
        } else {
            0.5 * (l + r)
        };
        let Some(s) = gz_sample(body, axis, m, Some(best.waterline_at(at, m))) else {
            break;
        };
        if (s.gz_mm < 0.0) == (gl < 0.0) {
            l = m;
        } else {
            r = m;
        }
        at = m;
        best = s;
    }
    m
}

/// GZ from 0 to 180 degrees in `step_deg` steps about `axis` (trim held fixed), with the zero
/// crossings refined by regula falsi.
pub fn gz_curve(body: &Body, axis: [f64; 2], step_deg: f64) -> GzCurve {
    let steps = (180.0 / step_deg).round().max(1.0) as usize;
    // In heel order, each waterline search starts from the one predicted by the previous sample.
    let mut points: Vec<GzPoint> = Vec::with_capacity(steps + 1);
    let mut samples: Vec<GzSample> = Vec::with_capacity(steps + 1);
    for i in 0..=steps {
        let phi = 180.0 * i as f64 / steps as f64;
        let guess = match (points.last(), samples.last()) {
            (Some(p), Some(s)) => Some(s.waterline_at(p.heel_deg, phi)),
            _ => body.draft_guess_mm,
        };
        if let Some(s) = gz_sample(body, axis, phi, guess) {
            points.push(GzPoint {
                heel_deg: phi,
                gz_mm: s.gz_mm,
            });
            samples.push(s);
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
            let m = refine_crossing(
                body,
                axis,
                (p, samples[i]),
                (points[i + 1], samples[i + 1]),
                zero,
            );
            equilibria.push(GzEquilibrium {
                heel_deg: m,
                stable: sp < 0.0,
            });
        }
    }
    // An equilibrium just below 0 (the design's own, when it floats a hair off the target) has no
    // sample on its far side: its root from the slope at 0, if within one step.
    if let (Some(p), Some(s)) = (points.first(), samples.first())
        && p.heel_deg == 0.0
        && sign(p.gz_mm) != 0.0
    {
        let root = -s.gz_mm / s.slope_mm;
        if root.is_finite() && root < 0.0 && root > -step_deg {
            equilibria.insert(
                0,
                GzEquilibrium {
                    heel_deg: root,
                    stable: s.slope_mm > 0.0,
                },
            );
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
    use crate::mesh::shapes::cuboid;
    use crate::physics::stability::equilibrium;
    use crate::physics::stability::tests::body;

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
    fn gz_curve_finds_vanishing_angle_of_the_barge() {
        let m = cuboid([0.0; 3], [10.0, 4.0, 2.0]).into_mesh().unwrap();
        let c = gz_curve(&body(&m, 0.5), [1.0, 0.0], 5.0);
        assert!(c.equilibria[0].stable && c.equilibria[0].heel_deg == 0.0);
        let v = c.vanishing_stability_deg.expect("capsizes somewhere");
        assert!(v > 30.0 && v < 180.0, "{v}");
        // Upside down is the symmetric equilibrium of a box; it is found near 180 or as a crossing.
        assert!(c.points.iter().any(|p| p.gz_mm < 0.0));
    }

    #[test]
    fn gz_curve_crossings_of_the_square_bar_match_the_closed_form() {
        // Relative density 0.24: upright and corner-down (45 deg) are unstable, the stable heel
        // satisfies tan(theta) = sqrt(12 s (1 - s) - 2), and by symmetry 90 - theta too.
        let m = cuboid([0.0; 3], [200.0, 10.0, 10.0]).into_mesh().unwrap();
        let s = 0.24f64;
        let want = (12.0 * s * (1.0 - s) - 2.0).sqrt().atan().to_degrees();
        let c = gz_curve(&body(&m, s), [1.0, 0.0], 5.0);
        for (at, stable) in [(want, true), (45.0, false), (90.0 - want, true)] {
            let e = c
                .equilibria
                .iter()
                .find(|e| (e.heel_deg - at).abs() < 1.0)
                .unwrap_or_else(|| panic!("no equilibrium near {at}: {:?}", c.equilibria));
            assert!((e.heel_deg - at).abs() < 1e-6, "{} vs {at}", e.heel_deg);
            assert_eq!(e.stable, stable, "at {at}");
        }
        let v = c.vanishing_stability_deg.unwrap();
        assert!((v - 45.0).abs() < 1e-6, "{v}");
    }

    #[test]
    fn gz_curve_reports_an_equilibrium_just_below_zero_heel() {
        // C_G 0.05 mm to +y: the box settles at a small negative heel, below the first sample.
        let m = cuboid([0.0; 3], [100.0, 60.0, 40.0]).into_mesh().unwrap();
        let mut b = body(&m, 0.4);
        b.cg_mm[1] += 0.05;
        let eq = equilibrium(&b, [0.0, 0.0]).unwrap();
        assert!(eq.heel_deg < -0.01 && eq.stable, "{eq:?}");
        let c = gz_curve(&b, [1.0, 0.0], 5.0);
        let first = c.equilibria[0];
        assert!(first.stable, "{:?}", c.equilibria);
        assert!(
            (first.heel_deg - eq.heel_deg).abs() < 1e-4,
            "{} vs {}",
            first.heel_deg,
            eq.heel_deg
        );
        assert!(c.vanishing_stability_deg.is_some_and(|v| v > 30.0));
    }
}
