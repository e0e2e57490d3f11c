//! `buoyant verify`: how the design as built will float, before anything is cut.
//!
//! The body is the stack of layer outlines (a closed mesh: the cut-outs are sealed inside, so they
//! count as displacement, Eq. 9) with the mass and centre of gravity of the parts as cut (struts and
//! strips are removed scaffolding and not part of it) plus the bolts and cast material of the
//! design's loading. From the target pose it settles to the nearest stable equilibrium
//! ([`crate::physics::stability::equilibrium`]). Sensitivity: central differences of the achieved pose in the
//! material density (the wood only: bolts and casting do not change with it) and the fluid density;
//! a seeded Monte Carlo over densities drawn from the profile's standard deviation, one per sheet
//! when the folder holds the `job.json` of a layout (a layer split over sheets takes the
//! area-weighted mix), else one per layer, through the linearised equilibrium (the first samples are
//! re-solved in full and the largest difference reported). Righting-arm curves about the
//! least-stable axis of the target waterplane and the perpendicular axis.

use std::path::Path;

use rand::{RngExt, SeedableRng};
use rayon::prelude::*;
use serde::Serialize;

use crate::design::DesignFile;
use crate::design::load::MassSum;
use crate::design::slice::Slices;
use crate::layout::job::{Job, Polyline};
use crate::mesh::Mesh;
use crate::physics::lp::PointMass;
use crate::physics::stability::{Body, Equilibrium, GzCurve, gz_curve, heel_trim};
use crate::util::timings::Timings;
use crate::{Error, Result};

/// Options of `verify`.
#[derive(Debug, Clone, Copy)]
pub struct VerifyOptions {
    /// Monte Carlo samples (0 to skip).
    pub monte_carlo: usize,
    /// Seed of the Monte Carlo draws.
    pub seed: u64,
    /// Heel step of the righting-arm curves (deg).
    pub gz_step_deg: f64,
}

impl Default for VerifyOptions {
    fn default() -> Self {
        VerifyOptions {
            monte_carlo: 1000,
            seed: 1,
            gz_step_deg: 5.0,
        }
    }
}

/// What `verify` finds (deg, mm, g).
#[derive(Debug, Clone, Serialize)]
pub struct VerifyReport {
    /// Mass as built (g).
    pub mass_g: f64,
    /// Centre of gravity as built (mm, posed frame).
    pub center_of_gravity_mm: [f64; 3],
    /// Of the mass, bolts and cast material (g).
    pub dense_mass_g: f64,
    /// Heel of the achieved equilibrium about x (deg).
    pub achieved_heel_deg: f64,
    /// Trim of the achieved equilibrium about y (deg).
    pub achieved_trim_deg: f64,
    /// Angle between the achieved and the target up direction (deg).
    pub orientation_error_deg: f64,
    /// Achieved minus target waterline, measured on the model at the target centre of roll (mm).
    pub waterline_error_mm: f64,
    /// GM about the least-stable axis at the achieved pose (mm).
    pub gm_mm: f64,
    /// GM about the most-stable axis at the achieved pose (mm).
    pub gm_max_mm: f64,
    /// Whether the achieved equilibrium is stable.
    pub stable: bool,
    /// Tilt per percent of material density error (deg / %).
    pub tilt_per_density_pct_deg: f64,
    /// Waterline change per percent of material density (mm / %).
    pub waterline_per_density_pct_mm: f64,
    /// Tilt per percent of fluid density error (deg / %).
    pub tilt_per_fluid_density_pct_deg: f64,
    /// Monte Carlo samples drawn.
    pub mc_samples: usize,
    /// Seed of the draws.
    pub mc_seed: u64,
    /// Density standard deviation of one draw (g/cm3).
    pub mc_density_std_g_cm3: f64,
    /// What one draw stands for: a sheet (job.json found) or a layer.
    pub mc_density_unit: DensityUnit,
    /// Sheets drawn, when per sheet.
    pub mc_sheets: Option<usize>,
    /// Median orientation error over the samples (deg).
    pub mc_median_orientation_error_deg: f64,
    /// 95th-percentile orientation error (deg).
    pub mc_p95_orientation_error_deg: f64,
    /// Median |waterline error| (mm).
    pub mc_median_waterline_error_mm: f64,
    /// 95th-percentile |waterline error| (mm).
    pub mc_p95_waterline_error_mm: f64,
    /// Largest difference between the linearised and the fully solved tilt on the checked samples (deg).
    pub mc_linearization_error_deg: f64,
    /// Angle of vanishing stability about the least-stable axis (deg); absent if GZ stays positive.
    pub vanishing_stability_deg: Option<f64>,
    /// Righting-arm curve about the least-stable axis.
    pub gz_least_stable: GzCurve,
    /// Righting-arm curve about the perpendicular axis.
    pub gz_other: GzCurve,
}

/// Read `DIR/design.json`.
pub fn read_design(dir: &Path) -> Result<DesignFile> {
    let path = dir.join("design.json");
    let text = std::fs::read_to_string(&path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            Error::Invalid(format!(
                "{}: not found; run `buoyant design MESH ... --out {}` first",
                path.display(),
                dir.display()
            ))
        } else {
            Error::io(&path, e)
        }
    })?;
    serde_json::from_str(&text).map_err(|e| {
        Error::Invalid(format!(
            "{}: not a design file (line {}, column {}): {e}; re-run `buoyant design`",
            path.display(),
            e.line(),
            e.column()
        ))
    })
}

/// Wood volume (mm3) and its centroid (mm, posed frame) of one layer as cut.
pub type LayerWood = (f64, [f64; 3]);

/// The design as built: what floats and what it weighs.
#[derive(Debug, Clone)]
pub struct AsBuilt {
    /// The envelope: the stack of layer outlines as a closed mesh (posed frame, mm); cut-outs are
    /// sealed inside it, so they displace water.
    pub mesh: Mesh,
    /// Each layer's wood as cut (struts and strips excluded: they are removed after gluing).
    pub layers: Vec<LayerWood>,
    /// Bolts and cast material (g, mm): fixed, whatever the plywood density.
    pub dense: PointMass,
}

impl AsBuilt {
    /// Total mass (g) and centre of gravity (mm) with layer `i`'s wood at `density(i)` (g/cm3),
    /// plus the dense loading.
    pub fn mass_at(&self, density: impl Fn(usize) -> f64) -> (f64, [f64; 3]) {
        let mut acc = MassSum::default();
        for (i, (v, c)) in self.layers.iter().enumerate() {
            acc.add(v * density(i) / 1000.0, *c);
        }
        acc.add(self.dense.mass_g, self.dense.centroid_mm);
        let p = acc.point();
        (p.mass_g, p.centroid_mm)
    }
}

/// The as-built envelope mesh, each layer's wood and the dense loading of `d.load`.
pub fn as_built(d: &DesignFile) -> Result<AsBuilt> {
    let f = &d.frame;
    let outlines = d.layers.iter().map(|l| l.outline.clone()).collect();
    let slices = Slices::from_outlines(f.n, f.s0_mm, f.thickness_mm, outlines)?;
    let (v, faces) = slices.to_mesh()?;
    let (mesh, _) = Mesh::from_indexed(v, faces, Path::new("<design stack>"))?;
    let frame = slices.frame();
    let layers = d
        .layers
        .iter()
        .enumerate()
        .map(|(i, l)| {
            crate::design::wood_of(
                &l.parts,
                frame,
                f.s0_mm + (i as f64 + 0.5) * f.thickness_mm,
                f.thickness_mm,
            )
        })
        .collect();
    Ok(AsBuilt {
        mesh,
        layers,
        dense: d.load.dense_mass(),
    })
}

/// What one Monte Carlo density draw stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DensityUnit {
    /// One density per layer (no job.json: the sheets are not known yet).
    Layer,
    /// One density per sheet of the job; a layer takes the area-weighted mix of its sheets.
    Sheet,
}

/// Which sheets each layer's wood comes from, read from a job.
#[derive(Debug, Clone, PartialEq)]
pub struct SheetShares {
    /// Sheets in the job.
    pub sheets: usize,
    /// Per layer: `(sheet position, share of the layer's cut area)`, shares summing to 1; empty
    /// for a layer without wood.
    pub layers: Vec<Vec<(usize, f64)>>,
}

/// Area (mm2) enclosed by a closed polyline, whatever its orientation.
fn polyline_area_mm2(p: &Polyline) -> f64 {
    let n = p.points.len();
    let mut s = 0.0;
    for i in 0..n {
        let (a, b) = (p.points[i], p.points[(i + 1) % n]);
        s += a[0] * b[1] - b[0] * a[1];
    }
    (0.5 * s).abs()
}

/// The layer a piece id (`L012`, `L012-B`) belongs to.
fn layer_of_piece(id: &str) -> Option<usize> {
    let rest = id.strip_prefix('L')?;
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    let tail = &rest[digits.len()..];
    (!digits.is_empty() && (tail.is_empty() || tail.starts_with('-')))
        .then(|| digits.parse().ok())
        .flatten()
}

/// Which sheets each layer of `d` was laid out on, by the cut area of its pieces in `job`.
/// `source` names the job file in errors. Errors when the job does not belong to the design (a
/// piece of a layer the design lacks, or a layer with wood and no piece).
pub fn sheet_shares(d: &DesignFile, job: &Job, source: &Path) -> Result<SheetShares> {
    let stale = |why: String| {
        Error::Invalid(format!(
            "{}: {why}; it was laid out from another design: re-run `buoyant layout` on this folder",
            source.display()
        ))
    };
    let mut area = vec![vec![0.0; job.sheets.len()]; d.layers.len()];
    for (s, sheet) in job.sheets.iter().enumerate() {
        for part in &sheet.parts {
            let layer = layer_of_piece(&part.id).ok_or_else(|| {
                stale(format!(
                    "sheet {}: piece id '{}' names no layer",
                    sheet.index, part.id
                ))
            })?;
            let row = area.get_mut(layer).ok_or_else(|| {
                stale(format!(
                    "sheet {}: piece {} is on layer {layer}, the design has {} layers",
                    sheet.index,
                    part.id,
                    d.layers.len()
                ))
            })?;
            let outer: f64 = part.outer.iter().map(polyline_area_mm2).sum();
            let inner: f64 = part.inner.iter().map(polyline_area_mm2).sum();
            row[s] += (outer - inner).max(0.0);
        }
    }
    let mut layers = Vec::with_capacity(d.layers.len());
    for (i, (row, l)) in area.iter().zip(&d.layers).enumerate() {
        let total: f64 = row.iter().sum();
        if l.parts.is_empty() {
            layers.push(Vec::new());
            continue;
        }
        if !(total > 0.0) {
            return Err(stale(format!(
                "layer {i} has wood but no piece on any sheet"
            )));
        }
        layers.push(
            row.iter()
                .enumerate()
                .filter(|(_, a)| **a > 0.0)
                .map(|(s, a)| (s, a / total))
                .collect(),
        );
    }
    Ok(SheetShares {
        sheets: job.sheets.len(),
        layers,
    })
}

/// Read `DIR/job.json` if `buoyant make` or `layout` wrote one.
pub fn read_job(dir: &Path) -> Result<Option<Job>> {
    let path = dir.join("job.json");
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(Error::io(&path, e)),
    };
    serde_json::from_str(&text).map(Some).map_err(|e| {
        Error::Invalid(format!(
            "{}: not a job file (line {}, column {}): {e}; re-run `buoyant layout`",
            path.display(),
            e.line(),
            e.column()
        ))
    })
}

/// Verify a design, drawing one density per layer in the Monte Carlo.
pub fn verify(d: &DesignFile, opts: &VerifyOptions) -> Result<VerifyReport> {
    verify_timed(d, None, opts, &mut Timings::start())
}

/// Verify a design; with `sheets` (from [`sheet_shares`]) the Monte Carlo draws one density per
/// sheet. Each stage's wall time goes to `t`.
pub fn verify_timed(
    d: &DesignFile,
    sheets: Option<&SheetShares>,
    opts: &VerifyOptions,
    t: &mut Timings,
) -> Result<VerifyReport> {
    let built = as_built(d)?;
    let mesh = &built.mesh;
    t.lap("as built");
    let rho = d.density_g_cm3;
    let (mass, cg) = built.mass_at(|_| rho);
    let body = |mass_g: f64, cg_mm: [f64; 3], fluid: f64| Body {
        mesh,
        mass_g,
        cg_mm,
        fluid_density_g_cm3: fluid,
        draft_guess_mm: Some(d.waterline_mm),
    };
    let fluid = d.fluid_density_g_cm3;
    let b0 = body(mass, cg, fluid);
    let sinks = || {
        Error::Invalid(
            "the design as built sinks: it is heavier than the fluid it can displace".into(),
        )
    };
    let eq = crate::physics::stability::equilibrium(&b0, [0.0, 0.0]).ok_or_else(sinks)?;
    t.lap("equilibrium");
    let cr = d.hydrostatics.waterplane.center_of_roll_mm;
    let wl_err = |e: &Equilibrium, g: [f64; 3]| waterline_on_model(e, g, cr) - d.waterline_mm;
    let base_wl = wl_err(&eq, cg);
    let solve = |b: &Body| crate::physics::stability::equilibrium_near(b, &eq);

    // Sensitivities by central differences of full solves from the achieved pose, in parallel
    // with the righting-arm curves. The material density scales the wood only.
    let axis = d.hydrostatics.waterplane.i_min_axis;
    let wood = |k: f64| built.mass_at(|_| rho * k);
    let (sens, (c1, c2)) = rayon::join(
        || {
            let bodies = [wood(1.01), wood(0.99), (mass, cg), (mass, cg)];
            let fl = [fluid, fluid, fluid * 1.01, fluid * 0.99];
            let eqs: Vec<Option<Equilibrium>> = (0..4)
                .into_par_iter()
                .map(|i| solve(&body(bodies[i].0, bodies[i].1, fl[i])))
                .collect();
            (eqs, bodies)
        },
        || {
            rayon::join(
                || gz_curve(&b0, axis, opts.gz_step_deg),
                || gz_curve(&b0, [-axis[1], axis[0]], opts.gz_step_deg),
            )
        },
    );
    let (eqs, bodies) = sens;
    let (tilt_rho, wl_rho) = match (&eqs[0], &eqs[1]) {
        (Some(p), Some(m)) => (
            angle_between(p, m) / 2.0,
            (wl_err(p, bodies[0].1) - wl_err(m, bodies[1].1)) / 2.0,
        ),
        _ => (f64::NAN, f64::NAN),
    };
    let tilt_fluid = match (&eqs[2], &eqs[3]) {
        (Some(p), Some(m)) => angle_between(p, m) / 2.0,
        _ => f64::NAN,
    };
    t.lap("sensitivity and GZ curves");

    // Linearised response of the arms at the achieved pose (implicit function theorem).
    let lin = crate::physics::stability::Linearized::at(&b0, &eq);
    let area = eq.floating.hydrostatics.waterplane.area_mm2.max(1e-9);
    let linear = |m: f64, g: [f64; 3]| -> ([f64; 2], f64) {
        let angles = lin.angles(m, g);
        let wl = base_wl + (m - mass) * 1000.0 / (fluid * area);
        (angles, wl)
    };
    let sigma = d.density_std_g_cm3;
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
        samples.push(built.mass_at(|i| layer_rho[i]));
    }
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
            solve(&body(m, g, fluid)).map(|full| (full.tilt_deg - tilt).abs())
        })
        .reduce(|| 0.0, f64::max);
    t.lap("monte carlo");
    Ok(VerifyReport {
        mass_g: mass,
        center_of_gravity_mm: cg,
        dense_mass_g: built.dense.mass_g,
        achieved_heel_deg: eq.heel_deg,
        achieved_trim_deg: eq.trim_deg,
        orientation_error_deg: eq.tilt_deg,
        waterline_error_mm: base_wl,
        gm_mm: eq.floating.gm_min_mm,
        gm_max_mm: eq.floating.gm_max_mm,
        stable: eq.stable,
        tilt_per_density_pct_deg: tilt_rho,
        waterline_per_density_pct_mm: wl_rho,
        tilt_per_fluid_density_pct_deg: tilt_fluid,
        mc_samples: opts.monte_carlo,
        mc_seed: opts.seed,
        mc_density_std_g_cm3: sigma,
        mc_density_unit: if sheets.is_some() {
            DensityUnit::Sheet
        } else {
            DensityUnit::Layer
        },
        mc_sheets: sheets.map(|s| s.sheets),
        mc_median_orientation_error_deg: percentile(&mut tilts, 0.5),
        mc_p95_orientation_error_deg: percentile(&mut tilts, 0.95),
        mc_median_waterline_error_mm: percentile(&mut wls, 0.5),
        mc_p95_waterline_error_mm: percentile(&mut wls, 0.95),
        mc_linearization_error_deg: lin_err,
        vanishing_stability_deg: c1.vanishing_stability_deg,
        gz_least_stable: c1,
        gz_other: c2,
    })
}

/// Height on the model (posed frame) of the achieved water surface above the point `at` (x, y).
fn waterline_on_model(e: &Equilibrium, g: [f64; 3], at: [f64; 2]) -> f64 {
    let r = heel_trim(e.heel_deg, e.trim_deg);
    let h = e.floating.waterline_mm;
    // A model point p is at world height r[2] . (p - g) + g_z; solve that = h for p_z.
    g[2] + (h - g[2] - r[2][0] * (at[0] - g[0]) - r[2][1] * (at[1] - g[1])) / r[2][2]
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

fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let i = ((v.len() - 1) as f64 * q).round() as usize;
    v[i]
}

impl VerifyReport {
    /// The one-line verdict that `design` and `make` print too.
    pub fn verdict(&self) -> String {
        format!(
            "verify: {} at heel {:.2} deg, trim {:.2} deg (off by {:.2} deg), waterline {:+.2} mm, GM {:.1} mm; \
             95 % of builds within {:.2} deg and {:.2} mm",
            if self.stable {
                "floats stably"
            } else {
                "UNSTABLE"
            },
            self.achieved_heel_deg,
            self.achieved_trim_deg,
            self.orientation_error_deg,
            self.waterline_error_mm,
            self.gm_mm,
            self.mc_p95_orientation_error_deg,
            self.mc_p95_waterline_error_mm
        )
    }

    /// Readable lines.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let mut row = |k: &str, v: String| s += &format!("  {k:<34} {v}\n");
        row(
            "mass as built",
            format!(
                "{:.2} g ({:.2} g bolts and cast)",
                self.mass_g, self.dense_mass_g
            ),
        );
        row(
            "achieved heel / trim",
            format!(
                "{:.3} / {:.3} deg (orientation error {:.3} deg)",
                self.achieved_heel_deg, self.achieved_trim_deg, self.orientation_error_deg
            ),
        );
        row(
            "waterline error",
            format!("{:+.3} mm", self.waterline_error_mm),
        );
        row(
            "GM min / max",
            format!(
                "{:.2} / {:.2} mm ({})",
                self.gm_mm,
                self.gm_max_mm,
                if self.stable { "stable" } else { "unstable" }
            ),
        );
        row(
            "tilt per % material density",
            format!(
                "{:.3} deg (waterline {:.3} mm)",
                self.tilt_per_density_pct_deg, self.waterline_per_density_pct_mm
            ),
        );
        row(
            "tilt per % fluid density",
            format!("{:.3} deg", self.tilt_per_fluid_density_pct_deg),
        );
        row(
            "Monte Carlo",
            format!(
                "{} samples (seed {}, sigma {} g/cm3 per {}): orientation median {:.3} / p95 {:.3} deg, \
                 waterline median {:.3} / p95 {:.3} mm",
                self.mc_samples,
                self.mc_seed,
                self.mc_density_std_g_cm3,
                match self.mc_sheets {
                    Some(n) => format!("sheet, {n} sheets"),
                    None => "layer".into(),
                },
                self.mc_median_orientation_error_deg,
                self.mc_p95_orientation_error_deg,
                self.mc_median_waterline_error_mm,
                self.mc_p95_waterline_error_mm
            ),
        );
        row(
            "angle of vanishing stability",
            self.vanishing_stability_deg
                .map_or("none below 180 deg".into(), |v| format!("{v:.1} deg")),
        );
        for (name, c) in [
            ("least-stable axis", &self.gz_least_stable),
            ("other axis", &self.gz_other),
        ] {
            let eqs: Vec<String> = c
                .equilibria
                .iter()
                .map(|e| {
                    format!(
                        "{:.1} deg {}",
                        e.heel_deg,
                        if e.stable { "stable" } else { "unstable" }
                    )
                })
                .collect();
            row(&format!("equilibria, {name}"), eqs.join(", "));
        }
        s
    }
}

/// A PNG plot (tiny-skia) of both righting-arm curves: heel 0-180 deg across, GZ up; red is the
/// least-stable axis, blue the other; dots mark equilibria (green stable, black unstable).
pub fn gz_png(r: &VerifyReport) -> Result<Vec<u8>> {
    use tiny_skia::{Color, Paint, PathBuilder, Pixmap, Stroke, Transform};
    let (w, h) = (900u32, 500u32);
    let mut pm =
        Pixmap::new(w, h).ok_or_else(|| Error::Invalid("cannot allocate the plot".into()))?;
    pm.fill(Color::WHITE);
    let curves = [&r.gz_least_stable, &r.gz_other];
    let gmax = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.gz_mm.abs()))
        .fold(1e-9, f64::max);
    let (x0, x1, y0, y1) = (60.0f32, w as f32 - 20.0, 20.0f32, h as f32 - 40.0);
    let px = |deg: f64| x0 + (x1 - x0) * (deg / 180.0) as f32;
    let py = |gz: f64| (y0 + y1) / 2.0 - ((y1 - y0) / 2.0) * (gz / gmax) as f32;
    let stroke = |pm: &mut Pixmap, pts: &[(f32, f32)], color: Color, width: f32| {
        let mut pb = PathBuilder::new();
        for (i, &(x, y)) in pts.iter().enumerate() {
            if i == 0 {
                pb.move_to(x, y)
            } else {
                pb.line_to(x, y)
            }
        }
        if let Some(path) = pb.finish() {
            let mut paint = Paint::default();
            paint.set_color(color);
            paint.anti_alias = true;
            pm.stroke_path(
                &path,
                &paint,
                &Stroke {
                    width,
                    ..Stroke::default()
                },
                Transform::identity(),
                None,
            );
        }
    };
    let grey = Color::from_rgba8(200, 200, 200, 255);
    for deg in (0..=180).step_by(30) {
        stroke(
            &mut pm,
            &[(px(deg as f64), y0), (px(deg as f64), y1)],
            grey,
            1.0,
        );
    }
    stroke(&mut pm, &[(x0, py(0.0)), (x1, py(0.0))], Color::BLACK, 1.0);
    stroke(&mut pm, &[(x0, y0), (x0, y1)], Color::BLACK, 1.0);
    for (c, color) in curves.iter().zip([
        Color::from_rgba8(220, 30, 30, 255),
        Color::from_rgba8(30, 60, 220, 255),
    ]) {
        let pts: Vec<(f32, f32)> = c
            .points
            .iter()
            .map(|p| (px(p.heel_deg), py(p.gz_mm)))
            .collect();
        stroke(&mut pm, &pts, color, 2.0);
        for e in &c.equilibria {
            let (x, y) = (px(e.heel_deg), py(0.0));
            let col = if e.stable {
                Color::from_rgba8(0, 160, 0, 255)
            } else {
                Color::BLACK
            };
            stroke(&mut pm, &[(x - 4.0, y - 4.0), (x + 4.0, y + 4.0)], col, 2.5);
            stroke(&mut pm, &[(x - 4.0, y + 4.0), (x + 4.0, y - 4.0)], col, 2.5);
        }
    }
    pm.encode_png()
        .map_err(|e| Error::Invalid(format!("cannot encode the plot: {e}")))
}

/// Verify the design in `dir` and write `dir/verify.json` and `dir/gz.png`; when the folder holds
/// a `job.json`, the Monte Carlo draws one density per sheet of it.
pub fn verify_dir(dir: &Path, opts: &VerifyOptions) -> Result<VerifyReport> {
    let d = read_design(dir)?;
    let shares = match read_job(dir)? {
        Some(job) => Some(sheet_shares(&d, &job, &dir.join("job.json"))?),
        None => None,
    };
    let r = verify_timed(&d, shares.as_ref(), opts, &mut Timings::start())?;
    let json = serde_json::to_string_pretty(&r).map_err(|e| Error::Invalid(e.to_string()))?;
    crate::util::fsutil::write_atomic(&dir.join("verify.json"), json.as_bytes())?;
    crate::util::fsutil::write_atomic(&dir.join("gz.png"), &gz_png(&r)?)?;
    Ok(r)
}

#[cfg(test)]
mod tests {
    use std::sync::OnceLock;

    use super::*;
    use crate::design::load::{BoltPlacement, LoadKind, LoadReport};
    use crate::design::{DesignOptions, design};
    use crate::layout::job::{JobPart, Sheet};
    use crate::mesh::Units;
    use crate::mesh::pose::{PoseSpec, Waterline};
    use crate::mesh::shapes::cuboid;
    use crate::physics::analyze::AnalyzeOptions;

    /// A 200 x 120 x 60 box designed (hollow only) to float at 25 mm, made once.
    fn box_design() -> &'static DesignFile {
        static D: OnceLock<DesignFile> = OnceLock::new();
        D.get_or_init(|| {
            let dir = tempfile::tempdir().unwrap();
            let stl = dir.path().join("box.stl");
            cuboid([0.0; 3], [200.0, 120.0, 60.0])
                .into_mesh()
                .unwrap()
                .write_stl(&stl)
                .unwrap();
            let model = AnalyzeOptions {
                units: Units::Mm,
                pose: PoseSpec::default(),
                waterline: Some(Waterline::Mm(25.0)),
                fluid_density_g_cm3: 1.0,
                density_g_cm3: None,
            };
            let opts = DesignOptions::new(model, dir.path());
            design(&stl, &opts, &mut Timings::start()).unwrap()
        })
    }

    fn no_mc() -> VerifyOptions {
        VerifyOptions {
            monte_carlo: 0,
            ..Default::default()
        }
    }

    #[test]
    fn a_point_mass_offset_sideways_heels_by_its_moment() {
        let plain = box_design();
        let base = verify(plain, &no_mc()).unwrap();
        assert_eq!(base.dense_mass_g, 0.0);
        // A 20 g bolt 40 mm to +y of the centre line, at mid height.
        let mut d = plain.clone();
        let at = [100.0, 60.0 + 40.0, 30.0];
        d.load = LoadReport {
            load: LoadKind::Bolts,
            bolts: vec![BoltPlacement {
                layer_start: 5,
                layers: 10,
                center_uv_mm: [at[0], at[1]],
                center_mm: at,
                mass_g: 20.0,
            }],
            ..Default::default()
        };
        let r = verify(&d, &no_mc()).unwrap();
        assert!((r.mass_g - (base.mass_g + 20.0)).abs() < 1e-9);
        assert_eq!(r.dense_mass_g, 20.0);
        // C_G moves toward the bolt by its moment over the total mass.
        let moment = 20.0 * (at[1] - base.center_of_gravity_mm[1]);
        let dy = r.center_of_gravity_mm[1] - base.center_of_gravity_mm[1];
        assert!((dy - moment / r.mass_g).abs() < 1e-9, "{dy}");
        // The box heels about x (its least-stable axis) until C_B is under C_G: for a wall-sided
        // body at small angles tan(heel) = offset / GM.
        let want = (moment / r.mass_g).atan2(r.gm_mm).to_degrees();
        assert!(
            want > 1.0,
            "the bolt should heel the box noticeably: {want}"
        );
        assert!(
            (r.achieved_heel_deg.abs() - want).abs() < 0.01 * want,
            "heel {} vs {want}",
            r.achieved_heel_deg
        );
        // Heavier side down: the heel turns +y toward the water.
        assert!(r.achieved_heel_deg < 0.0, "{}", r.achieved_heel_deg);
        assert!(r.achieved_trim_deg.abs() < 0.1 * want && r.stable);
        // 20 g sink the box by 20 cm3 over its waterplane.
        let deeper = r.waterline_error_mm - base.waterline_error_mm;
        assert!(
            (deeper - 20_000.0 / (200.0 * 120.0)).abs() < 0.05,
            "{deeper}"
        );
    }

    #[test]
    fn bolts_do_not_vary_with_the_plywood_density() {
        let built = as_built(box_design()).unwrap();
        let mut d = box_design().clone();
        d.load.cast_mass_g = 50.0;
        d.load.cast_centroid_mm = [100.0, 60.0, 10.0];
        let loaded = as_built(&d).unwrap();
        // Wood at density zero leaves only the dense loading.
        let (m, c) = loaded.mass_at(|_| 0.0);
        assert_eq!((m, c), (50.0, [100.0, 60.0, 10.0]));
        let (m0, _) = built.mass_at(|_| 0.63);
        let (m1, _) = loaded.mass_at(|_| 0.63);
        assert!((m1 - m0 - 50.0).abs() < 1e-9);
    }

    fn job_part(id: &str, w: f64, h: f64) -> JobPart {
        let rect = |w: f64, h: f64| Polyline {
            points: vec![[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]],
            closed: true,
        };
        JobPart {
            id: id.into(),
            nest_depth: 0,
            engrave: vec![],
            score: vec![],
            inner: vec![rect(w / 2.0, h / 2.0)],
            outer: vec![rect(w, h)],
        }
    }

    fn job_of(sheets: Vec<Vec<JobPart>>) -> Job {
        Job {
            name: "box".into(),
            material: "plywood-3mm".into(),
            sheets: sheets
                .into_iter()
                .enumerate()
                .map(|(i, parts)| Sheet {
                    index: i + 1,
                    width_mm: 300.0,
                    height_mm: 200.0,
                    parts,
                })
                .collect(),
        }
    }

    #[test]
    fn sheet_shares_weigh_a_split_layer_by_area() {
        let d = box_design();
        let n = d.layers.len();
        // Layer 1 is split 3:1 over sheets 1 and 2; the rest sit on sheet 1 or 2 by parity.
        let mut s1 = vec![job_part("L001-A", 30.0, 20.0)];
        let mut s2 = vec![job_part("L001-B", 10.0, 20.0)];
        for i in (0..n).filter(|&i| i != 1) {
            let p = job_part(&format!("L{i:03}"), 50.0, 50.0);
            if i % 2 == 0 { s1.push(p) } else { s2.push(p) }
        }
        let s = sheet_shares(d, &job_of(vec![s1, s2]), Path::new("job.json")).unwrap();
        assert_eq!(s.sheets, 2);
        assert_eq!(s.layers.len(), n);
        assert_eq!(s.layers[0], vec![(0, 1.0)]);
        assert_eq!(s.layers[3], vec![(1, 1.0)]);
        let l1 = &s.layers[1];
        assert_eq!(l1.len(), 2);
        assert!((l1[0].1 - 0.75).abs() < 1e-12 && (l1[1].1 - 0.25).abs() < 1e-12);
        // One sheet for everything: every layer takes the same draw, so the mass varies as a
        // whole and the waterline spreads more than with independent layers.
        let all: Vec<JobPart> = (0..n)
            .map(|i| job_part(&format!("L{i:03}"), 5.0, 5.0))
            .collect();
        let one = sheet_shares(d, &job_of(vec![all]), Path::new("job.json")).unwrap();
        let opts = VerifyOptions {
            monte_carlo: 200,
            ..Default::default()
        };
        let r = verify_timed(d, Some(&one), &opts, &mut Timings::start()).unwrap();
        assert_eq!(r.mc_density_unit, DensityUnit::Sheet);
        assert_eq!(r.mc_sheets, Some(1));
        let per_layer = verify(d, &opts).unwrap();
        assert_eq!(per_layer.mc_density_unit, DensityUnit::Layer);
        assert_eq!(per_layer.mc_sheets, None);
        // Independent layers average out by about sqrt(layers).
        assert!(r.mc_p95_waterline_error_mm > 2.0 * per_layer.mc_p95_waterline_error_mm);
    }

    #[test]
    fn a_job_of_another_design_is_refused() {
        let d = box_design();
        let n = d.layers.len();
        let mut parts: Vec<JobPart> = (0..n)
            .map(|i| job_part(&format!("L{i:03}"), 5.0, 5.0))
            .collect();
        parts.push(job_part(&format!("L{:03}", n + 4), 5.0, 5.0));
        let e = sheet_shares(d, &job_of(vec![parts]), Path::new("dir/job.json")).unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("dir/job.json") && m.contains("buoyant layout"),
            "{m}"
        );
        let parts: Vec<JobPart> = (1..n)
            .map(|i| job_part(&format!("L{i:03}"), 5.0, 5.0))
            .collect();
        let m = sheet_shares(d, &job_of(vec![parts]), Path::new("job.json"))
            .unwrap_err()
            .to_string();
        assert!(m.contains("layer 0 has wood but no piece"), "{m}");
    }

    #[test]
    fn piece_ids_name_their_layer() {
        assert_eq!(layer_of_piece("L012"), Some(12));
        assert_eq!(layer_of_piece("L007-B"), Some(7));
        assert_eq!(layer_of_piece("L1000-AA"), Some(1000));
        assert_eq!(layer_of_piece("L012B"), None);
        assert_eq!(layer_of_piece("strut"), None);
        assert_eq!(layer_of_piece("L"), None);
    }
}
