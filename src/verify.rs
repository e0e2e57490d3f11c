//! `buoyant verify`: how the design as built will float, before anything is cut.
//!
//! The body is the stack of layer outlines (a closed mesh: the cut-outs are sealed inside, so they
//! count as displacement, Eq. 9) with the mass and centre of gravity of the parts as cut (struts and
//! strips are removed scaffolding and not part of it). From the target pose it settles to the
//! nearest stable equilibrium ([`crate::stability::equilibrium`]). Sensitivity: central differences
//! of the achieved pose in the material and fluid densities; a seeded Monte Carlo over per-layer
//! densities drawn from the profile's standard deviation, through the linearised equilibrium (the
//! first samples are re-solved in full and the largest difference reported). Righting-arm curves
//! about the least-stable axis of the target waterplane and the perpendicular axis.

use std::path::Path;

use rand::{RngExt, SeedableRng};
use serde::Serialize;

use crate::design::DesignFile;
use crate::mesh::Mesh;
use crate::slice::Slices;
use crate::stability::{Body, Equilibrium, GzCurve, float_turned, gz_curve, heel_trim};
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
    /// Density standard deviation used per layer (g/cm3).
    pub mc_density_std_g_cm3: f64,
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

/// The as-built envelope mesh, and each layer's wood.
pub fn as_built(d: &DesignFile) -> Result<(Mesh, Vec<LayerWood>)> {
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
    Ok((mesh, layers))
}

/// Mass (g) and centre of gravity (mm) of layers of `(volume mm3, centroid)` at per-layer densities.
fn mass_of(layers: &[LayerWood], density: impl Fn(usize) -> f64) -> (f64, [f64; 3]) {
    let (mut m, mut s) = (0.0, [0.0; 3]);
    for (i, (v, c)) in layers.iter().enumerate() {
        let dm = v * density(i) / 1000.0;
        m += dm;
        for k in 0..3 {
            s[k] += dm * c[k];
        }
    }
    (m, if m > 0.0 { s.map(|x| x / m) } else { [0.0; 3] })
}

/// Verify a design.
pub fn verify(d: &DesignFile, opts: &VerifyOptions) -> Result<VerifyReport> {
    let (mesh, layers) = as_built(d)?;
    let rho = d.density_g_cm3;
    let (mass, cg) = mass_of(&layers, |_| rho);
    let body = |mass_g: f64, cg_mm: [f64; 3], fluid: f64| Body {
        mesh: &mesh,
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
    let eq = crate::stability::equilibrium(&b0, [0.0, 0.0]).ok_or_else(sinks)?;
    let cr = d.hydrostatics.waterplane.center_of_roll_mm;
    let wl_err = |e: &Equilibrium, g: [f64; 3]| waterline_on_model(e, g, cr) - d.waterline_mm;
    let base_wl = wl_err(&eq, cg);
    // Sensitivities by central differences, starting from the achieved pose.
    let start = [eq.heel_deg, eq.trim_deg];
    let solve = |b: &Body| crate::stability::equilibrium(b, start);
    let tilt_between = |a: &Equilibrium, b: &Equilibrium| angle_between(a, b);
    let (dp, dm) = (
        solve(&body(mass * 1.01, cg, fluid)),
        solve(&body(mass * 0.99, cg, fluid)),
    );
    let (tilt_rho, wl_rho) = match (&dp, &dm) {
        (Some(p), Some(m)) => (
            tilt_between(p, m) / 2.0,
            (wl_err(p, cg) - wl_err(m, cg)) / 2.0,
        ),
        _ => (f64::NAN, f64::NAN),
    };
    let (fp, fm) = (
        solve(&body(mass, cg, fluid * 1.01)),
        solve(&body(mass, cg, fluid * 0.99)),
    );
    let tilt_fluid = match (&fp, &fm) {
        (Some(p), Some(m)) => tilt_between(p, m) / 2.0,
        _ => f64::NAN,
    };

    // Linearised response of the arms at the achieved pose.
    let arms = |b: &Body, x: [f64; 2]| {
        float_turned(b, heel_trim(x[0], x[1])).map(|f| [f.arm_mm[0], f.arm_mm[1]])
    };
    let r0 = [eq.floating.arm_mm[0], eq.floating.arm_mm[1]];
    let h = 1e-3;
    let jac = match (
        arms(&b0, [start[0] + h, start[1]]),
        arms(&b0, [start[0], start[1] + h]),
    ) {
        (Some(a), Some(b)) => [
            [(a[0] - r0[0]) / h, (b[0] - r0[0]) / h],
            [(a[1] - r0[1]) / h, (b[1] - r0[1]) / h],
        ],
        _ => [[f64::NAN; 2]; 2],
    };
    let dm_rel = 1e-4;
    let dr_dm = arms(&body(mass * (1.0 + dm_rel), cg, fluid), start)
        .map(|a| {
            [
                (a[0] - r0[0]) / (mass * dm_rel),
                (a[1] - r0[1]) / (mass * dm_rel),
            ]
        })
        .unwrap_or([0.0; 2]);
    let area = eq.floating.hydrostatics.waterplane.area_mm2.max(1e-9);
    let rot = heel_trim(start[0], start[1]);
    let det = jac[0][0] * jac[1][1] - jac[0][1] * jac[1][0];
    let linear = |m: f64, g: [f64; 3]| -> ([f64; 2], f64) {
        let dg = [g[0] - cg[0], g[1] - cg[1], g[2] - cg[2]];
        let rdg = crate::pose::apply(rot, dg);
        let dr = [
            dr_dm[0] * (m - mass) - rdg[0],
            dr_dm[1] * (m - mass) - rdg[1],
        ];
        let dx = [
            -(jac[1][1] * dr[0] - jac[0][1] * dr[1]) / det,
            -(-jac[1][0] * dr[0] + jac[0][0] * dr[1]) / det,
        ];
        let angles = [start[0] + dx[0], start[1] + dx[1]];
        let wl = base_wl + (m - mass) * 1000.0 / (fluid * area);
        (angles, wl)
    };
    let sigma = d.density_std_g_cm3;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(opts.seed);
    let mut tilts = Vec::with_capacity(opts.monte_carlo);
    let mut wls = Vec::with_capacity(opts.monte_carlo);
    let mut lin_err: f64 = 0.0;
    for s in 0..opts.monte_carlo {
        let dens: Vec<f64> = (0..layers.len())
            .map(|_| (rho + sigma * normal(&mut rng)).max(1e-6))
            .collect();
        let (m, g) = mass_of(&layers, |i| dens[i]);
        let (angles, wl) = linear(m, g);
        let r = heel_trim(angles[0], angles[1]);
        let tilt = r[2][2].clamp(-1.0, 1.0).acos().to_degrees();
        if s < 3
            && let Some(full) = crate::stability::equilibrium(&body(m, g, fluid), start)
        {
            lin_err = lin_err.max((full.tilt_deg - tilt).abs());
        }
        tilts.push(tilt);
        wls.push(wl.abs());
    }
    let axis = d.hydrostatics.waterplane.i_min_axis;
    let (c1, c2) = rayon::join(
        || gz_curve(&b0, axis, opts.gz_step_deg),
        || gz_curve(&b0, [-axis[1], axis[0]], opts.gz_step_deg),
    );
    Ok(VerifyReport {
        mass_g: mass,
        center_of_gravity_mm: cg,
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
        row("mass as built", format!("{:.2} g", self.mass_g));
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
                "{} samples (seed {}, sigma {} g/cm3 per layer): orientation median {:.3} / p95 {:.3} deg, \
                 waterline median {:.3} / p95 {:.3} mm",
                self.mc_samples,
                self.mc_seed,
                self.mc_density_std_g_cm3,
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

/// Verify the design in `dir` and write `dir/verify.json` and `dir/gz.png`.
pub fn verify_dir(dir: &Path, opts: &VerifyOptions) -> Result<VerifyReport> {
    let d = read_design(dir)?;
    let r = verify(&d, opts)?;
    let json = serde_json::to_string_pretty(&r).map_err(|e| Error::Invalid(e.to_string()))?;
    crate::fsutil::write_atomic(&dir.join("verify.json"), json.as_bytes())?;
    crate::fsutil::write_atomic(&dir.join("gz.png"), &gz_png(&r)?)?;
    Ok(r)
}
