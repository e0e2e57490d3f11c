//! A piece of motion in time: the trapezoidal speed profile GRBL's stepper runs over a block (or
//! part of one), where the machine is and how fast it goes at a given time (mm, mm/s, s).

use crate::machine::grbl_sim::{Block, Exec};

/// Accelerate, cruise, decelerate over `len_mm`, in machine seconds (before any motion speed-up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Profile {
    len_mm: f64,
    v0: f64,
    vp: f64,
    v1: f64,
    accel: f64,
    t_acc: f64,
    t_cruise: f64,
    t_dec: f64,
}

impl Profile {
    /// The profile from `v0` through at most `vn` to `v1` (mm/s); the same times as
    /// [`crate::machine::motion::block_time_s`], so the estimate and the simulator agree.
    pub(super) fn new(len_mm: f64, v0: f64, vn: f64, v1: f64, accel: f64) -> Self {
        let mut p = Profile {
            len_mm,
            v0,
            vp: vn,
            v1,
            accel,
            t_acc: 0.0,
            t_cruise: 0.0,
            t_dec: 0.0,
        };
        if len_mm <= 0.0 || vn <= 0.0 {
            return p;
        }
        let a = accel;
        let d_acc = ((vn * vn - v0 * v0) / (2.0 * a)).max(0.0);
        let d_dec = ((vn * vn - v1 * v1) / (2.0 * a)).max(0.0);
        if d_acc + d_dec <= len_mm {
            p.t_acc = (vn - v0).max(0.0) / a;
            p.t_dec = (vn - v1).max(0.0) / a;
            p.t_cruise = (len_mm - d_acc - d_dec) / vn;
        } else {
            p.vp = ((2.0 * a * len_mm + v0 * v0 + v1 * v1) / 2.0)
                .sqrt()
                .max(v0.max(v1));
            p.t_acc = (p.vp - v0) / a;
            p.t_dec = (p.vp - v1) / a;
        }
        p
    }

    /// Duration (machine s).
    pub(super) fn time_s(&self) -> f64 {
        self.t_acc + self.t_cruise + self.t_dec
    }

    /// Exit speed (mm/s).
    pub(super) fn v_exit(&self) -> f64 {
        self.v1
    }

    /// Distance the profile's formulas give after `tau` machine seconds (mm).
    fn raw_distance(&self, tau: f64) -> f64 {
        let a = self.accel;
        let ta = tau.clamp(0.0, self.t_acc);
        let mut d = self.v0 * ta + 0.5 * a * ta * ta;
        let v_acc = self.v0 + a * self.t_acc;
        let tc = (tau - self.t_acc).clamp(0.0, self.t_cruise);
        d += v_acc * tc;
        let td = (tau - self.t_acc - self.t_cruise).clamp(0.0, self.t_dec);
        d + v_acc * td - 0.5 * a * td * td
    }

    /// Distance along the piece after `tau` machine seconds (mm), exactly its length at the end
    /// (the formulas are scaled onto the length so rounding never leaves a gap).
    pub(super) fn distance_at(&self, tau: f64) -> f64 {
        let total = self.raw_distance(self.time_s());
        if total <= 0.0 {
            let t = self.time_s();
            return if t > 0.0 {
                self.len_mm * (tau / t).clamp(0.0, 1.0)
            } else {
                self.len_mm
            };
        }
        self.len_mm * (self.raw_distance(tau) / total).clamp(0.0, 1.0)
    }

    /// Speed after `tau` machine seconds (mm/s).
    pub(super) fn speed_at(&self, tau: f64) -> f64 {
        let a = self.accel;
        if tau <= 0.0 {
            self.v0
        } else if tau < self.t_acc {
            self.v0 + a * tau
        } else if tau < self.t_acc + self.t_cruise {
            self.v0 + a * self.t_acc
        } else if tau < self.time_s() {
            (self.v0 + a * self.t_acc - a * (tau - self.t_acc - self.t_cruise)).max(0.0)
        } else {
            self.v1
        }
    }
}

impl Block {
    /// Length (mm).
    pub(super) fn len(&self) -> f64 {
        ((self.to[0] - self.from[0]).powi(2) + (self.to[1] - self.from[1]).powi(2)).sqrt()
    }

    /// The point `d_mm` along the block from its start.
    pub(super) fn point_at(&self, d_mm: f64) -> [f64; 2] {
        let len = self.len();
        let f = if len > 0.0 {
            (d_mm / len).clamp(0.0, 1.0)
        } else {
            1.0
        };
        [
            self.from[0] + f * (self.to[0] - self.from[0]),
            self.from[1] + f * (self.to[1] - self.from[1]),
        ]
    }
}

impl Exec {
    /// A piece starting at `t_start` (simulated s), motion running `speedup` times faster.
    pub(super) fn new(
        block: Block,
        profile: Profile,
        t_start: f64,
        speedup: f64,
        ends_block: bool,
    ) -> Self {
        Exec {
            block,
            profile,
            t_start,
            t_end: t_start + profile.time_s() / speedup,
            ends_block,
        }
    }

    /// Machine seconds into the piece at simulated time `t`.
    fn tau(&self, t: f64) -> f64 {
        let span = self.t_end - self.t_start;
        if span <= 0.0 {
            return self.profile.time_s();
        }
        (t - self.t_start).clamp(0.0, span) / span * self.profile.time_s()
    }

    /// Where the piece's motion is at time `t` (at its ends outside its run).
    pub(super) fn position_at(&self, t: f64) -> [f64; 2] {
        if t >= self.t_end {
            return self.block.to;
        }
        self.block.point_at(self.profile.distance_at(self.tau(t)))
    }

    /// Speed at time `t` (mm/s).
    pub(super) fn speed_at(&self, t: f64) -> f64 {
        self.profile.speed_at(self.tau(t))
    }
}

#[cfg(test)]
mod tests {
    use super::Profile;
    use crate::machine::motion::block_time_s;

    #[test]
    fn profile_matches_the_time_model_and_ends_at_its_length() {
        for &(len, v0, vn, v1) in &[
            (100.0, 0.0, 50.0, 0.0),
            (0.5, 10.0, 100.0, 5.0),
            (3.0, 20.0, 20.0, 0.0),
        ] {
            let p = Profile::new(len, v0, vn, v1, 1000.0);
            assert!((p.time_s() - block_time_s(len, v0, vn, v1, 1000.0)).abs() < 1e-12);
            assert!((p.distance_at(p.time_s()) - len).abs() < 1e-12);
            assert_eq!(p.distance_at(0.0), 0.0);
            let mid = p.distance_at(p.time_s() / 2.0);
            assert!(mid > 0.0 && mid < len);
        }
        // Pure deceleration to rest covers v^2 / 2a.
        let p = Profile::new(1.25, 50.0, 50.0, 0.0, 1000.0);
        assert!((p.time_s() - 0.05).abs() < 1e-9);
        assert!((p.speed_at(0.025) - 25.0).abs() < 1e-9);
    }
}
