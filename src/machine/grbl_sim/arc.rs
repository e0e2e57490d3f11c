//! Arcs (G2/G3) in the XY plane as GRBL 1.1 runs them: the centre from `I J` offsets (incremental,
//! GRBL's default) or from a radius `R` (negative for more than half a turn), checked by GRBL's
//! rules, then cut into chords by the `$12` arc tolerance as its arc generator does.
//!
//! Errors modelled, in GRBL's order (the caller checks the first two): 26 no axis word, 32 no X or
//! Y word, then here 33 `R` with the target at the current point, 34 a radius too small to reach
//! the target, 35 centre format without `I` or `J`, 33 the radii to the start and the target
//! differing by more than 0.005 mm and either 0.5 mm or 0.1 % of the radius. A start equal to the
//! target in centre format is a full circle. Arcs in the XZ or YZ plane (G18, G19) are not
//! modelled and answer error 20.

use std::f64::consts::TAU;

/// How GRBL's arc generator tells a full turn from none (rad).
const ANGULAR_EPSILON: f64 = 5e-7;
/// GRBL counts chords in 16 bits.
const MAX_CHORDS: f64 = 65_535.0;

/// How an arc's centre is given (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Centre {
    /// `R`: radius, negative for the long way round.
    Radius(f64),
    /// `I J`: offset of the centre from the start; `None` when the line has neither word.
    Offset(Option<[f64; 2]>),
}

/// The centre offset from `from` (mm) of the arc to `to`, clockwise if `cw`; GRBL's error code
/// if the arc is not well defined.
fn centre_offset(from: [f64; 2], to: [f64; 2], cw: bool, centre: Centre) -> Result<[f64; 2], u32> {
    let d = [to[0] - from[0], to[1] - from[1]];
    match centre {
        Centre::Radius(r) => {
            if from == to {
                return Err(33);
            }
            // The centre lies on the chord's perpendicular bisector, h from its middle.
            let h2 = 4.0 * r * r - d[0] * d[0] - d[1] * d[1];
            if h2 < 0.0 {
                return Err(34);
            }
            let mut k = -h2.sqrt() / d[0].hypot(d[1]);
            if !cw {
                k = -k;
            }
            if r < 0.0 {
                k = -k;
            }
            Ok([0.5 * (d[0] - d[1] * k), 0.5 * (d[1] + d[0] * k)])
        }
        Centre::Offset(None) => Err(35),
        Centre::Offset(Some(o)) => {
            let r_start = o[0].hypot(o[1]);
            let r_end = (d[0] - o[0]).hypot(d[1] - o[1]);
            let dr = (r_end - r_start).abs();
            if dr > 0.005 && (dr > 0.5 || dr > 0.001 * r_start) {
                return Err(33);
            }
            Ok(o)
        }
    }
}

/// The chord end points (mm) of the arc from `from` to `to`, clockwise (G2) if `cw` seen from +Z
/// with y up, each chord within about `tolerance_mm` of the circle; the last point is exactly `to`.
pub(super) fn chords(
    from: [f64; 2],
    to: [f64; 2],
    cw: bool,
    centre: Centre,
    tolerance_mm: f64,
) -> Result<Vec<[f64; 2]>, u32> {
    let o = centre_offset(from, to, cw, centre)?;
    let radius = o[0].hypot(o[1]);
    let c = [from[0] + o[0], from[1] + o[1]];
    let r0 = [-o[0], -o[1]];
    let rt = [to[0] - c[0], to[1] - c[1]];
    let mut travel = (r0[0] * rt[1] - r0[1] * rt[0]).atan2(r0[0] * rt[0] + r0[1] * rt[1]);
    if cw {
        if travel >= -ANGULAR_EPSILON {
            travel -= TAU;
        }
    } else if travel <= ANGULAR_EPSILON {
        travel += TAU;
    }
    // GRBL's count: arc length over the chord whose sagitta is the tolerance.
    let tol = tolerance_mm;
    let n = ((0.5 * travel * radius).abs() / (tol * (2.0 * radius - tol)).sqrt()).floor();
    let n = if n.is_finite() {
        n.clamp(0.0, MAX_CHORDS) as u32
    } else {
        0
    };
    let mut out = Vec::with_capacity(n as usize + 1);
    for k in 1..n {
        let (s, co) = (travel * f64::from(k) / f64::from(n)).sin_cos();
        out.push([c[0] + r0[0] * co - r0[1] * s, c[1] + r0[0] * s + r0[1] * co]);
    }
    out.push(to);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::{Centre, chords};
    use crate::machine::grbl_sim::tests::talk;
    use crate::machine::grbl_sim::{Grbl, SimConfig};

    #[test]
    fn quarter_circles_turn_the_right_way() {
        // From (10,0) to (0,10) about the origin: G3 the short way (up), G2 the long way (down).
        let ccw = chords(
            [10.0, 0.0],
            [0.0, 10.0],
            false,
            Centre::Offset(Some([-10.0, 0.0])),
            0.01,
        )
        .unwrap();
        let cw = chords(
            [10.0, 0.0],
            [0.0, 10.0],
            true,
            Centre::Offset(Some([-10.0, 0.0])),
            0.01,
        )
        .unwrap();
        assert!(
            ccw[0][1] > 0.0 && cw[0][1] < 0.0,
            "{:?} {:?}",
            ccw[0],
            cw[0]
        );
        assert!(cw.len() > 2 * ccw.len(), "three quarters against one");
        assert_eq!(*ccw.last().unwrap(), [0.0, 10.0]);
        for p in ccw.iter().chain(&cw) {
            assert!((p[0].hypot(p[1]) - 10.0).abs() < 1e-9);
        }
        // R format: +R the short way, -R the long way.
        let short = chords([10.0, 0.0], [0.0, 10.0], false, Centre::Radius(10.0), 0.01).unwrap();
        let long = chords([10.0, 0.0], [0.0, 10.0], false, Centre::Radius(-10.0), 0.01).unwrap();
        assert_eq!(short.len(), ccw.len());
        assert_eq!(long.len(), cw.len());
        assert!(short[0][1] > 0.0 && long[0][0] > 10.0, "{:?}", long[0]);
    }

    #[test]
    fn bad_arcs_get_grbl_errors() {
        let o = |i, j| Centre::Offset(Some([i, j]));
        assert_eq!(
            chords([0.0; 2], [0.0; 2], true, Centre::Radius(5.0), 0.01),
            Err(33)
        );
        assert_eq!(
            chords([0.0; 2], [20.0, 0.0], true, Centre::Radius(5.0), 0.01),
            Err(34)
        );
        assert_eq!(
            chords([0.0; 2], [20.0, 0.0], true, Centre::Offset(None), 0.01),
            Err(35)
        );
        assert_eq!(
            chords([0.0; 2], [20.0, 0.0], true, o(10.0, 1.0), 0.01)
                .ok()
                .map(|_| ()),
            Some(())
        );
        assert_eq!(
            chords([0.0; 2], [21.0, 0.0], true, o(10.0, 0.0), 0.01),
            Err(33)
        );
        // A full circle in centre format.
        let full = chords([0.0; 2], [0.0; 2], false, o(5.0, 0.0), 0.01).unwrap();
        assert_eq!(full.len(), 49, "floor(15.7 mm / 0.316 mm)");
    }

    /// A simulator with 1000 steps/mm (so step rounding stays far below the tolerance), `$12`.
    fn fine_grbl(tolerance_mm: f64) -> Grbl {
        let mut cfg = SimConfig::default();
        for (k, v) in [(100, 1000.0), (101, 1000.0), (12, tolerance_mm)] {
            cfg.settings.insert(k, v);
        }
        Grbl::new(cfg)
    }

    #[test]
    fn a_full_circle_is_cut_within_the_tolerance_and_answered_when_queued() {
        for (g_word, up) in [("G2", true), ("G3", false)] {
            let mut g = fine_grbl(0.01);
            let text = format!("G0 X50 Y50\nM4 S200\n{g_word} X50 Y50 I10 J0 F3000\nM5\n");
            let out = talk(&mut g, 0.0, &text, 1.2);
            // 70 chords, 15 planner blocks: the arc's ok waits until its last chord is queued.
            assert_eq!(out.matches("ok").count(), 2, "{out}");
            let out = talk(&mut g, 1.2, "", 10.0);
            assert_eq!(out.matches("ok").count(), 2, "{out}");
            let log = g.laser_log();
            assert_eq!(log.len(), 70);
            assert!(log.iter().all(|c| c.line == 3 && c.s == 200.0));
            assert_eq!(log[0].from_mm, [50.0, 50.0]);
            assert_eq!(log[69].to_mm, [50.0, 50.0]);
            assert_eq!(log[0].to_mm[1] > 50.0, up, "{g_word} turns the right way");
            let r = |p: [f64; 2]| (p[0] - 60.0).hypot(p[1] - 50.0);
            for c in log {
                assert!((r(c.to_mm) - 10.0).abs() < 1e-3, "{c:?}");
                let mid = [
                    (c.from_mm[0] + c.to_mm[0]) / 2.0,
                    (c.from_mm[1] + c.to_mm[1]) / 2.0,
                ];
                assert!(10.0 - r(mid) < 0.01 * 1.01 + 1e-3, "{c:?}");
            }
            assert_eq!(g.position_mm(), [50.0, 50.0]);
        }
    }

    #[test]
    fn radius_format_and_errors_through_the_parser() {
        let mut g = fine_grbl(0.002);
        let out = talk(
            &mut g,
            0.0,
            "G0 X10 Y0\nM3 S100\nG3 X0 Y10 R10 F3000\nM5\n",
            5.0,
        );
        assert_eq!(out.matches("ok").count(), 4, "{out}");
        let log = g.laser_log();
        assert!(log.len() > 10);
        for c in log {
            assert!(
                c.to_mm[0] >= -1e-3 && c.to_mm[1] >= -1e-3,
                "the short way: {c:?}"
            );
            assert!((c.to_mm[0].hypot(c.to_mm[1]) - 10.0).abs() < 1e-3);
        }
        // Both ends on the bed, the way round through x = -10 is not.
        let out = talk(&mut g, 5.0, "G3 X0 Y30 I0 J10\nG0 X0 Y10\n", 8.0);
        assert!(!out.contains("ALARM"), "{out}");
        let out = talk(&mut g, 8.0, "G2 X0 Y30 I0 J10\n", 9.0);
        assert!(out.contains("ALARM:2"), "a chord outside the bed: {out}");
    }
}
