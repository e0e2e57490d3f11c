//! `buoyant analyze`: how a model floats in a given pose, before any cutting.

use std::path::Path;

use serde::Serialize;

use crate::mesh::pose::{self, PoseSpec, PosedMesh, Waterline};
use crate::mesh::{self, LoadOptions, LoadedMesh};
use crate::physics::hydrostatics::{self, Hydrostatics, SolidMass};
use crate::util::timings::Timings;
use crate::{Error, Result};

/// What to analyze: units, pose, waterline, densities.
#[derive(Debug, Clone, Default)]
pub struct AnalyzeOptions {
    /// How to read the mesh file: units, weld tolerance, union of intersecting shells, size limit.
    pub load: LoadOptions,
    /// Orientation and size.
    pub pose: PoseSpec,
    /// Requested waterline; with `None`, the waterline where the solid of `density_g_cm3` floats.
    pub waterline: Option<Waterline>,
    /// Fluid density (g/cm3).
    pub fluid_density_g_cm3: f64,
    /// Density of the model as a uniform solid (g/cm3), if known.
    pub density_g_cm3: Option<f64>,
}

/// The analysis, as printed by `analyze` (posed frame, mm, mm2, mm3, mm4, g).
#[derive(Debug, Clone, Serialize)]
pub struct AnalyzeReport {
    /// The mesh file.
    pub mesh: String,
    /// Triangles of the mesh analyzed: after degenerate ones are dropped (and after a union of
    /// intersecting shells, which re-triangulates them).
    pub triangles: usize,
    /// Triangles in the file.
    pub triangles_read: usize,
    /// Triangles dropped because two corners were the same vertex (in the file or after welding).
    pub degenerate_dropped: usize,
    /// Vertices after welding.
    pub vertices: usize,
    /// Vertices merged into a neighbour closer than the weld tolerance.
    pub welded_vertices: usize,
    /// Closed shells.
    pub shells: usize,
    /// What the reader fixed or noticed.
    pub warnings: Vec<String>,
    /// Height of the posed model (mm).
    pub posed_height_mm: f64,
    /// Waterline above the lowest point (mm).
    pub waterline_mm: f64,
    /// Whether the model is entirely under water.
    pub submerged: bool,
    /// Displaced volume, cavities included (Eq. 9) (mm3).
    pub displaced_volume_mm3: f64,
    /// Centre of buoyancy (mm).
    pub center_of_buoyancy_mm: [f64; 3],
    /// Waterplane area, cavity openings included (mm2).
    pub waterplane_area_mm2: f64,
    /// Centre of roll, the waterplane centroid (mm).
    pub center_of_roll_mm: [f64; 2],
    /// Integral of y^2 over the waterplane about the centre of roll (mm4).
    pub ixx_mm4: f64,
    /// Integral of x^2 over the waterplane about the centre of roll (mm4).
    pub iyy_mm4: f64,
    /// Integral of x*y over the waterplane about the centre of roll (mm4).
    pub ixy_mm4: f64,
    /// Smallest principal second moment of the waterplane (mm4).
    pub i_min_mm4: f64,
    /// Direction of the least-stable heel axis (unit x, y).
    pub i_min_axis: [f64; 2],
    /// I_min / V (mm).
    pub bm_min_mm: f64,
    /// Ixx / V, transverse for a hull along x (mm).
    pub bm_t_mm: f64,
    /// Iyy / V, longitudinal for a hull along x (mm).
    pub bm_l_mm: f64,
    /// Metacentre height z_M = z_B + I_min / V (mm).
    pub metacenter_z_mm: f64,
    /// Mass of the displaced fluid (g).
    pub displaced_mass_g: f64,
    /// Volume of the material of the whole model, sealed voids excluded (mm3).
    pub material_volume_mm3: f64,
    /// Material below the waterline only, the naive displacement without cavities (mm3).
    pub material_below_volume_mm3: f64,
    /// Dry cavity volume counted in the displacement (mm3).
    pub cavity_volume_mm3: f64,
    /// Fluid density (g/cm3).
    pub fluid_density_g_cm3: f64,
    /// Model density as a uniform solid (g/cm3).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub density_g_cm3: Option<f64>,
    /// Mass of the uniform solid (g).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mass_g: Option<f64>,
    /// Its centre of gravity (mm).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub center_of_gravity_mm: Option<[f64; 3]>,
    /// Metacentric height z_M - z_G about the least-stable axis (mm); positive is stable.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gm_min_mm: Option<f64>,
    /// (mass - displaced mass) / displaced mass, in percent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mass_excess_pct: Option<f64>,
    /// Horizontal distance from C_G to the vertical through C_B (mm).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cg_offset_mm: Option<f64>,
    /// Whether the uniform solid is in stable equilibrium at this pose: mass within 0.1 % of the
    /// displaced mass, C_G within 0.1 % of the model height of the vertical through C_B, GM > 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stable_equilibrium: Option<bool>,
    /// Waterline (mm) at which the uniform solid floats in this orientation; absent if it sinks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub equilibrium_waterline_mm: Option<f64>,
}

/// Load, pose and analyze a mesh file.
pub fn analyze(path: &Path, opts: &AnalyzeOptions, timings: &mut Timings) -> Result<AnalyzeReport> {
    let loaded = mesh::load(path, &opts.load)?;
    timings.lap("load + weld + validate");
    let posed = pose::pose_file(&loaded.mesh, &opts.pose, path)?;
    timings.lap("pose");
    check_densities(opts)?;
    let m = posed.mesh();
    let solid = opts.density_g_cm3.map(|d| hydrostatics::solid_mass(m, d));
    let eq_h = solid.and_then(|s| {
        hydrostatics::equilibrium_waterline_mm(m, s.mass_g, opts.fluid_density_g_cm3)
    });
    let h = waterline_to_analyze(path, opts, &posed, solid, eq_h)?;
    let hs: Hydrostatics = hydrostatics::hydrostatics(m, h);
    timings.lap("hydrostatics");
    let mut r = AnalyzeReport::of_hydrostatics(path, opts, loaded, &posed, &hs, eq_h);
    if let Some(s) = solid {
        r.add_solid(&s, &hs);
    }
    Ok(r)
}

/// Refuse a fluid or model density that is not a positive number.
fn check_densities(opts: &AnalyzeOptions) -> Result<()> {
    if !(opts.fluid_density_g_cm3 > 0.0 && opts.fluid_density_g_cm3.is_finite()) {
        return Err(Error::Invalid(format!(
            "--fluid-density {} must be a positive density in g/cm3",
            opts.fluid_density_g_cm3
        )));
    }
    if let Some(d) = opts.density_g_cm3
        && !(d > 0.0 && d.is_finite())
    {
        return Err(Error::Invalid(format!(
            "--density {d} must be a positive density in g/cm3"
        )));
    }
    Ok(())
}

/// The waterline (mm): the one requested, else where the uniform `solid` floats (`eq_h`); an
/// error when it sinks or neither is given.
fn waterline_to_analyze(
    path: &Path,
    opts: &AnalyzeOptions,
    posed: &PosedMesh,
    solid: Option<SolidMass>,
    eq_h: Option<f64>,
) -> Result<f64> {
    match (opts.waterline, eq_h, solid) {
        (Some(w), _, _) => Ok(w.resolve_mm(posed.height_mm())),
        (None, Some(h), _) => Ok(h),
        (None, None, Some(s)) => Err(Error::Invalid(format!(
            "{}: as a uniform solid of {} g/cm3 ({:.1} g) it sinks: fully submerged it displaces only \
             {:.1} g of fluid; give --waterline to analyze a pose anyway",
            path.display(),
            opts.density_g_cm3.unwrap_or_default(),
            s.mass_g,
            hydrostatics::hydrostatics(posed.mesh(), posed.height_mm() * 2.0).displaced_volume_mm3
                * opts.fluid_density_g_cm3
                / 1000.0
        ))),
        (None, _, None) => Err(Error::Invalid(
            "give --waterline (e.g. 35mm or 40%), or --density to find where the model floats"
                .into(),
        )),
    }
}

impl AnalyzeReport {
    /// The report of the mesh and its hydrostatics `hs`, without the uniform solid's figures.
    fn of_hydrostatics(
        path: &Path,
        opts: &AnalyzeOptions,
        loaded: LoadedMesh,
        posed: &PosedMesh,
        hs: &Hydrostatics,
        eq_h: Option<f64>,
    ) -> AnalyzeReport {
        let m = posed.mesh();
        let (vol, _) = m.volume_and_centroid();
        let v = hs.displaced_volume_mm3;
        let wp = hs.waterplane;
        let per_v = |i: f64| if v > 0.0 { i / v } else { 0.0 };
        let displaced_mass_g = v * opts.fluid_density_g_cm3 / 1000.0;
        AnalyzeReport {
            mesh: path.display().to_string(),
            triangles: m.faces().len(),
            triangles_read: loaded.triangles_read,
            degenerate_dropped: loaded.degenerate_dropped,
            vertices: m.vertices().len(),
            welded_vertices: loaded.welded_vertices,
            shells: m.shell_count(),
            warnings: loaded.warnings,
            posed_height_mm: posed.height_mm(),
            waterline_mm: hs.waterline_mm,
            submerged: hs.submerged,
            displaced_volume_mm3: v,
            center_of_buoyancy_mm: hs.center_of_buoyancy_mm,
            waterplane_area_mm2: wp.area_mm2,
            center_of_roll_mm: wp.center_of_roll_mm,
            ixx_mm4: wp.ixx_mm4,
            iyy_mm4: wp.iyy_mm4,
            ixy_mm4: wp.ixy_mm4,
            i_min_mm4: wp.i_min_mm4,
            i_min_axis: wp.i_min_axis,
            bm_min_mm: hs.bm_min_mm,
            bm_t_mm: per_v(wp.ixx_mm4),
            bm_l_mm: per_v(wp.iyy_mm4),
            metacenter_z_mm: hs.metacenter_z_mm,
            displaced_mass_g,
            material_volume_mm3: vol,
            material_below_volume_mm3: hs.material_below_volume_mm3,
            cavity_volume_mm3: hs.cavity_volume_mm3,
            fluid_density_g_cm3: opts.fluid_density_g_cm3,
            density_g_cm3: opts.density_g_cm3,
            mass_g: None,
            center_of_gravity_mm: None,
            gm_min_mm: None,
            mass_excess_pct: None,
            cg_offset_mm: None,
            stable_equilibrium: None,
            equilibrium_waterline_mm: eq_h,
        }
    }

    /// Fill in the uniform solid's mass, C_G, GM and equilibrium check.
    fn add_solid(&mut self, s: &SolidMass, hs: &Hydrostatics) {
        let displaced_mass_g = self.displaced_mass_g;
        let g = s.center_of_gravity_mm;
        let cb = hs.center_of_buoyancy_mm;
        let gm = hs.metacenter_z_mm - g[2];
        let excess = if displaced_mass_g > 0.0 {
            100.0 * (s.mass_g - displaced_mass_g) / displaced_mass_g
        } else {
            f64::INFINITY
        };
        let off = ((g[0] - cb[0]).powi(2) + (g[1] - cb[1]).powi(2)).sqrt();
        self.mass_g = Some(s.mass_g);
        self.center_of_gravity_mm = Some(g);
        self.gm_min_mm = Some(gm);
        self.mass_excess_pct = Some(excess);
        self.cg_offset_mm = Some(off);
        // The conditions are stated once, in `equilibrium_failures`.
        self.stable_equilibrium = Some(self.equilibrium_failures(gm).is_empty());
    }

    /// Which of the equilibrium conditions fail (mass within 0.1 % of the displaced mass, C_G
    /// within 0.1 % of the height of the vertical through C_B, GM > 0), each with its numbers;
    /// `gm` is GM_min (mm). A NaN fails its condition.
    fn equilibrium_failures(&self, gm: f64) -> Vec<String> {
        let mut why = Vec::new();
        if let Some(x) = self.mass_excess_pct
            && !(x.abs() < 0.1)
        {
            why.push(format!(
                "its mass differs from the displaced mass by {x:+.3} % (it floats at this \
                 waterline only within 0.1 %: see \"floats (this orientation) at\")"
            ));
        }
        if let Some(off) = self.cg_offset_mm
            && !(off < 1e-3 * self.posed_height_mm)
        {
            why.push(format!(
                "C_G is {off:.3} mm off the vertical through C_B (it would heel until they line up)"
            ));
        }
        if !(gm > 0.0) {
            why.push(format!("GM_min is {gm:.4} mm, not positive"));
        }
        why
    }

    /// The report as a readable table.
    pub fn render(&self) -> String {
        let mut s = String::new();
        self.render_hydrostatics(&mut s);
        self.render_solid(&mut s);
        for w in &self.warnings {
            s += &format!("warning: {w}\n");
        }
        s
    }

    /// The rows of the mesh and its hydrostatics.
    fn render_hydrostatics(&self, s: &mut String) {
        let mut row = |k: &str, v: String| row_to(s, k, v);
        row(
            "mesh",
            format!(
                "{} ({} triangles, {} shell(s))",
                self.mesh, self.triangles, self.shells
            ),
        );
        row("posed height", format!("{:.3} mm", self.posed_height_mm));
        row(
            "waterline",
            format!(
                "{:.4} mm above the lowest point{}",
                self.waterline_mm,
                if self.submerged {
                    " (totally submerged)"
                } else {
                    ""
                }
            ),
        );
        row(
            "displaced volume",
            format!(
                "{:.4} mm3 ({:.3} g of fluid)",
                self.displaced_volume_mm3, self.displaced_mass_g
            ),
        );
        row(
            "  material below waterline",
            format!("{:.4} mm3", self.material_below_volume_mm3),
        );
        row(
            "  dry cavities",
            format!("{:.4} mm3", self.cavity_volume_mm3),
        );
        row(
            "centre of buoyancy",
            format!("{} mm", v3(self.center_of_buoyancy_mm)),
        );
        row(
            "waterplane area",
            format!("{:.4} mm2", self.waterplane_area_mm2),
        );
        row(
            "centre of roll",
            format!(
                "({:.3}, {:.3}) mm",
                self.center_of_roll_mm[0], self.center_of_roll_mm[1]
            ),
        );
        row(
            "Ixx / Iyy / Ixy",
            format!(
                "{:.5e} / {:.5e} / {:.5e} mm4",
                self.ixx_mm4, self.iyy_mm4, self.ixy_mm4
            ),
        );
        row(
            "I_min",
            format!(
                "{:.5e} mm4 about axis ({:.4}, {:.4})",
                self.i_min_mm4, self.i_min_axis[0], self.i_min_axis[1]
            ),
        );
        row(
            "BM_min / BM_T / BM_L",
            format!(
                "{:.4} / {:.4} / {:.4} mm",
                self.bm_min_mm, self.bm_t_mm, self.bm_l_mm
            ),
        );
        row(
            "metacentre height z_M",
            format!("{:.4} mm", self.metacenter_z_mm),
        );
        row(
            "material volume",
            format!("{:.4} mm3", self.material_volume_mm3),
        );
    }

    /// The rows of the uniform solid, when its density is known.
    fn render_solid(&self, s: &mut String) {
        let (Some(d), Some(m), Some(g), Some(gm)) = (
            self.density_g_cm3,
            self.mass_g,
            self.center_of_gravity_mm,
            self.gm_min_mm,
        ) else {
            return;
        };
        let mut row = |k: &str, v: String| row_to(s, k, v);
        row(
            "solid density",
            format!("{d} g/cm3 (fluid {} g/cm3)", self.fluid_density_g_cm3),
        );
        row("mass", format!("{m:.3} g"));
        row("centre of gravity", format!("{} mm", v3(g)));
        row(
            "GM_min = z_M - z_G",
            format!(
                "{gm:.4} mm ({})",
                if gm > 0.0 { "stable" } else { "unstable" }
            ),
        );
        if let (Some(x), Some(off)) = (self.mass_excess_pct, self.cg_offset_mm) {
            row("mass vs displaced", format!("{x:+.3} %"));
            row("C_G off the vertical through C_B", format!("{off:.3} mm"));
        }
        match self.equilibrium_waterline_mm {
            Some(h) => row(
                "floats (this orientation) at",
                format!("waterline {h:.4} mm"),
            ),
            None => row("floats (this orientation) at", "never: it sinks".into()),
        }
        if let Some(ok) = self.stable_equilibrium {
            let text = if ok {
                "yes".to_string()
            } else {
                format!("no: {}", self.equilibrium_failures(gm).join("; "))
            };
            row("stable equilibrium at this pose", text);
        }
    }
}

/// One table row: the key padded to a column, then the value.
fn row_to(s: &mut String, k: &str, v: String) {
    *s += &format!("  {k:<34} {v}\n");
}

/// A point as `(x, y, z)` to three decimals.
fn v3(p: [f64; 3]) -> String {
    format!("({:.3}, {:.3}, {:.3})", p[0], p[1], p[2])
}
