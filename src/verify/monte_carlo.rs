//! How the achieved pose varies: sensitivities to the material and fluid densities by central
//! differences, and a seeded Monte Carlo over the densities through the linearised equilibrium.

use rand::{RngExt, SeedableRng};
use rayon::prelude::*;

use crate::physics::stability::{Equilibrium, Linearized, heel_trim};
use crate::verify::{Afloat, Sensitivity, SheetShares, Spread, VerifyOptions};

impl Afloat<'_> {
    /// Central differences of full solves from the achieved pose, one percent either side. The
    /// material density scales the wood only.
    pub(super) fn sensitivities(&self) -> Sensitivity {
        let (rho, fluid) = (self.d.density_g_cm3, self.d.fluid_density_g_cm3);
        let (mass, cg) = (self.mass, self.cg);
        let wood = |k: f64| self.built.mass_at(|_| rho * k);
        let bodies = [wood(1.01), wood(0.99), (mass, cg), (mass, cg)];
        let fl = [fluid, fluid, fluid * 1.01, fluid * 0.99];
        let eqs: Vec<Option<Equilibrium>> = (0..4)
            .into_par_iter()
            .map(|i| self.solve(&self.body(bodies[i].0, bodies[i].1, fl[i])))
            .collect();
        let (tilt_rho, wl_rho) = match (&eqs[0], &eqs[1]) {
            (Some(p), Some(m)) => (
                angle_between(p, m) / 2.0,
                (self.wl_err(p, bodies[0].1) - self.wl_err(m, bodies[1].1)) / 2.0,
            ),
            _ => (f64::NAN, f64::NAN),
        };
        let tilt_fluid = match (&eqs[2], &eqs[3]) {
            (Some(p), Some(m)) => angle_between(p, m) / 2.0,
            _ => f64::NAN,
        };
        Sensitivity {
            tilt_rho,
            wl_rho,
            tilt_fluid,
        }
    }

    /// The Monte Carlo: `opts.monte_carlo` density draws (per sheet of `sheets`, else per layer)
    /// through the linearised response; the first few solved in full bound its error.
    pub(super) fn monte_carlo(&self, sheets: Option<&SheetShares>, opts: &VerifyOptions) -> Spread {
        let fluid = self.d.fluid_density_g_cm3;
        let samples = self.draw_masses(sheets, opts);
        // Linearised response of the arms at the achieved pose (implicit function theorem).
        let lin = Linearized::at(&self.nominal(), &self.eq);
        let area = self.eq.floating.hydrostatics.waterplane.area_mm2.max(1e-9);
        let linear = |m: f64, g: [f64; 3]| -> ([f64; 2], f64) {
            let angles = lin.angles(m, g);
            let wl = self.base_wl + (m - self.mass) * 1000.0 / (fluid * area);
            (angles, wl)
        };
        let mut tilts = Vec::with_capacity(samples.len());
        let mut wls = Vec::with_capacity(samples.len());
        for &(m, g) in &samples {
            let (angles, wl) = linear(m, g);
            let r = heel_trim(angles[0], angles[1]);
            tilts.push(r[2][2].clamp(-1.0, 1.0).acos().to_degrees());
            wls.push(wl.abs());
        }
        // The first few samples solved in full bound the linearisation error.
        let lin_err = samples
            .par_iter()
            .zip(&tilts)
            .take(3)
            .filter_map(|(&(m, g), &tilt)| {
                self.solve(&self.body(m, g, fluid))
                    .map(|full| (full.tilt_deg - tilt).abs())
            })
            .reduce(|| 0.0, f64::max);
        Spread {
            median_tilt: percentile(&mut tilts, 0.5),
            p95_tilt: percentile(&mut tilts, 0.95),
            median_wl: percentile(&mut wls, 0.5),
            p95_wl: percentile(&mut wls, 0.95),
            lin_err,
        }
    }

    /// Mass and C_G of each sample: one density drawn per sheet of `sheets` (a layer takes the
    /// area-weighted mix of its sheets), else one per layer.
    fn draw_masses(
        &self,
        sheets: Option<&SheetShares>,
        opts: &VerifyOptions,
    ) -> Vec<(f64, [f64; 3])> {
        let d = self.d;
        let (rho, sigma) = (d.density_g_cm3, d.density_std_g_cm3);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(opts.seed);
        // The draws stay sequential (one stream per seed); only the cheap linear model runs per sample.
        let units = sheets.map_or(d.layers.len(), |s| s.sheets);
        let mut draws = vec![0.0; units];
        let mut samples: Vec<(f64, [f64; 3])> = Vec::with_capacity(opts.monte_carlo);
        let mut layer_rho = vec![rho; d.layers.len()];
        for _ in 0..opts.monte_carlo {
            for x in draws.iter_mut() {
                *x = (rho + sigma * normal(&mut rng)).max(1e-6);
            }
            match sheets {
                Some(s) => {
                    for (r, shares) in layer_rho.iter_mut().zip(&s.layers) {
                        *r = shares.iter().map(|&(k, w)| w * draws[k]).sum();
                    }
                }
                None => layer_rho.copy_from_slice(&draws),
            }
            samples.push(self.built.mass_at(|i| layer_rho[i]));
        }
        samples
    }
}

/// Angle (deg) between the up directions of two equilibria.
fn angle_between(a: &Equilibrium, b: &Equilibrium) -> f64 {
    let (ra, rb) = (
        heel_trim(a.heel_deg, a.trim_deg),
        heel_trim(b.heel_deg, b.trim_deg),
    );
    let dot: f64 = (0..3).map(|k| ra[2][k] * rb[2][k]).sum();
    dot.clamp(-1.0, 1.0).acos().to_degrees()
}

/// A standard normal draw (Box-Muller), so the stream depends only on the seed.
fn normal(rng: &mut rand_pcg::Pcg64) -> f64 {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The `q` quantile of `v` (sorted in place, nearest rank); 0 for no samples.
fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let i = ((v.len() - 1) as f64 * q).round() as usize;
    v[i]
}
