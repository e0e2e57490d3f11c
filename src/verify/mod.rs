//! `buoyant verify`: how the design as built will float, before anything is cut.
//!
//! In: a design folder (its [`crate::design::DesignFile`] and, after a layout, the
//! [`crate::layout::job::Job`]). Out: a [`VerifyReport`] (equilibrium, errors, sensitivities, GZ
//! curves), written as `verify.json` and `gz.png`. On top of the pipeline: it reads the values of
//! the design and layout stages and floats them with [`crate::physics`].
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
//!
//! This module holds the public types and the sequence of steps; `body` builds the body from the
//! design (and job) and floats it, `monte_carlo` varies the densities, `render` writes the text
//! report and the `gz.png` plot.

mod body;
mod monte_carlo;
mod render;

use std::path::Path;

use serde::Serialize;

use crate::design::DesignFile;
use crate::layout::job::Job;
use crate::mesh::Mesh;
use crate::physics::lp::PointMass;
use crate::physics::stability::Equilibrium;
use crate::physics::stability::gz::GzCurve;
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

/// The as-built envelope mesh, each layer's wood and the dense loading of `d.load`.
pub fn as_built(d: &DesignFile) -> Result<AsBuilt> {
    AsBuilt::of_design(d)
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

/// Which sheets each layer of `d` was laid out on, by the cut area of its pieces in `job`.
/// `source` names the job file in errors. Errors when the job does not belong to the design (a
/// piece of a layer the design lacks, or a layer with wood and no piece).
pub fn sheet_shares(d: &DesignFile, job: &Job, source: &Path) -> Result<SheetShares> {
    SheetShares::of_job(d, job, source)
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
/// sheet. Each stage's wall time goes to `t`.
pub fn verify_timed(
    d: &DesignFile,
    sheets: Option<&SheetShares>,
    opts: &VerifyOptions,
    t: &mut Timings,
) -> Result<VerifyReport> {
    let built = as_built(d)?;
    t.lap("as built");
    let afloat = Afloat::settle(d, &built)?;
    t.lap("equilibrium");
    // Sensitivities by central differences of full solves from the achieved pose, in parallel
    // with the righting-arm curves.
    let (sens, (c1, c2)) = rayon::join(
        || afloat.sensitivities(),
        || afloat.gz_curves(opts.gz_step_deg),
    );
    t.lap("sensitivity and GZ curves");
    let mc = afloat.monte_carlo(sheets, opts);
    t.lap("monte carlo");
    let eq = &afloat.eq;
    Ok(VerifyReport {
        mass_g: afloat.mass,
        center_of_gravity_mm: afloat.cg,
        dense_mass_g: built.dense.mass_g,
        achieved_heel_deg: eq.heel_deg,
        achieved_trim_deg: eq.trim_deg,
        orientation_error_deg: eq.tilt_deg,
        waterline_error_mm: afloat.base_wl,
        gm_mm: eq.floating.gm_min_mm,
        gm_max_mm: eq.floating.gm_max_mm,
        stable: eq.stable,
        tilt_per_density_pct_deg: sens.tilt_rho,
        waterline_per_density_pct_mm: sens.wl_rho,
        tilt_per_fluid_density_pct_deg: sens.tilt_fluid,
        mc_samples: opts.monte_carlo,
        mc_seed: opts.seed,
        mc_density_std_g_cm3: d.density_std_g_cm3,
        mc_density_unit: if sheets.is_some() {
            DensityUnit::Sheet
        } else {
            DensityUnit::Layer
        },
        mc_sheets: sheets.map(|s| s.sheets),
        mc_median_orientation_error_deg: mc.median_tilt,
        mc_p95_orientation_error_deg: mc.p95_tilt,
        mc_median_waterline_error_mm: mc.median_wl,
        mc_p95_waterline_error_mm: mc.p95_wl,
        mc_linearization_error_deg: mc.lin_err,
        vanishing_stability_deg: c1.vanishing_stability_deg,
        gz_least_stable: c1,
        gz_other: c2,
    })
}

/// The design as built, floating at its achieved equilibrium: what the sensitivities, the
/// righting-arm curves and the Monte Carlo start from.
struct Afloat<'a> {
    /// The design.
    d: &'a DesignFile,
    /// Its body as built.
    built: &'a AsBuilt,
    /// Mass as built at the nominal density (g).
    mass: f64,
    /// Centre of gravity as built (mm).
    cg: [f64; 3],
    /// The achieved equilibrium.
    eq: Equilibrium,
    /// Achieved minus target waterline at the target centre of roll (mm).
    base_wl: f64,
}

/// Change of the achieved pose per percent of density, by central differences.
struct Sensitivity {
    /// Tilt per percent of material density (deg).
    tilt_rho: f64,
    /// Waterline change per percent of material density (mm).
    wl_rho: f64,
    /// Tilt per percent of fluid density (deg).
    tilt_fluid: f64,
}

/// How the Monte Carlo samples spread.
struct Spread {
    /// Median orientation error (deg).
    median_tilt: f64,
    /// 95th-percentile orientation error (deg).
    p95_tilt: f64,
    /// Median |waterline error| (mm).
    median_wl: f64,
    /// 95th-percentile |waterline error| (mm).
    p95_wl: f64,
    /// Largest difference between the linearised and the fully solved tilt (deg).
    lin_err: f64,
}

/// A PNG plot (tiny-skia) of both righting-arm curves: heel 0-180 deg across, GZ up; red is the
/// least-stable axis, blue the other; dots mark equilibria (green stable, black unstable).
pub fn gz_png(r: &VerifyReport) -> Result<Vec<u8>> {
    r.plot_png()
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
    use crate::mesh::pose::{PoseSpec, Waterline};
    use crate::mesh::shapes::cuboid;
    use crate::physics::analyze::AnalyzeOptions;

    /// A 200 x 120 x 60 box designed (hollow only) to float at 25 mm, made once.
    pub(crate) fn box_design() -> &'static DesignFile {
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
                load: Default::default(),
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
}
