//! `buoyant print`: hollow a model for 3D printing so it floats as asked (paper Sec. 6).
//!
//! The posed mesh's interior is voxelised; voxels whose every point is at least T_wall from the
//! surface are fill variables (the exact point-to-triangle distance of the voxel centre must be at
//! least T_wall + sqrt(3) * voxel, which also keeps the smooth void surface, built within one voxel
//! diagonal of the emptied voxels, at least T_wall from the outside). The LP of [`crate::physics::lp`]
//! decides which voxels to empty; rounded, the emptied voxels are wrapped in a smooth closed
//! surface (marching tetrahedra) enclosing exactly their volume, and the output STL is the outer
//! surface plus those void surfaces, facing inward. The report is computed from the output geometry.
//!
//! In: a [`crate::mesh::pose::PosedMesh`], a waterline and a printing material. Out:
//! `hollowed.stl` and `report.json`. Owns the voxel grid ([`voxel`]) and the void surfaces
//! ([`mctet`]).

pub mod mctet;
pub mod voxel;

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::mesh::pose;
use crate::mesh::{self, Mesh};
use crate::physics::analyze::AnalyzeOptions;
use crate::physics::hydrostatics::{hydrostatics, solid_mass};
use crate::physics::lp::{self, FillProblem, FillVar, PointMass, Target};
use crate::physics::report::{DesignReport, Process, solve_explained};
use crate::print::mctet::VoxelSurface;
use crate::print::voxel::VoxelGrid;
use crate::profiles::Catalog;
use crate::util::timings::Timings;
use crate::{Error, Result};

/// What to print and how.
#[derive(Debug, Clone)]
pub struct PrintOptions {
    /// Mesh units, pose, waterline and fluid density (`density_g_cm3` is ignored).
    pub model: AnalyzeOptions,
    /// Printing material profile name.
    pub material: String,
    /// Voxel edge (mm).
    pub voxel_mm: f64,
    /// Minimum wall thickness kept solid under the surface (mm).
    pub wall_mm: f64,
    /// Output folder.
    pub out: PathBuf,
}

/// The outcome of `print`, as printed and written to `report.json`.
#[derive(Debug, Clone, Serialize)]
pub struct PrintReport {
    /// The mesh file.
    pub mesh: String,
    /// What reading the mesh fixed or noticed (welds, unions, dropped faces).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub mesh_warnings: Vec<String>,
    /// Printing material.
    pub material: String,
    /// Its density (g/cm3).
    pub density_g_cm3: f64,
    /// Fluid density (g/cm3).
    pub fluid_density_g_cm3: f64,
    /// Waterline above the lowest point (mm).
    pub waterline_mm: f64,
    /// Voxel edge (mm).
    pub voxel_mm: f64,
    /// Minimum wall (mm).
    pub wall_mm: f64,
    /// Voxels inside the model.
    pub voxels_inside: usize,
    /// Separate voids in the output.
    pub voids: usize,
    /// Volume emptied (mm3).
    pub void_volume_mm3: f64,
    /// Material volume of the output (mm3).
    pub material_volume_mm3: f64,
    /// The design's figures (mass, C_G, GM, heel, LP).
    #[serde(flatten)]
    pub design: DesignReport,
    /// The hollowed STL.
    pub output_stl: String,
}

/// Run the print pipeline; writes `OUT/hollowed.stl` and `OUT/report.json` atomically.
pub fn print(path: &Path, opts: &PrintOptions, timings: &mut Timings) -> Result<PrintReport> {
    check_sizes(opts)?;
    let material = Catalog::new(None).print(&opts.material)?;
    let rho = material.density_g_cm3;
    let m = &opts.model;
    let loaded = mesh::load(path, &m.load)?;
    let posed = pose::pose_file(&loaded.mesh, &m.pose, path)?;
    let mesh = posed.mesh();
    timings.lap("load + pose");
    let Some(w) = m.waterline else {
        return Err(Error::Invalid("give --waterline (e.g. 50% or 30mm)".into()));
    };
    let h = w.resolve_mm(posed.height_mm());
    let hs = hydrostatics(mesh, h);
    let target = Target {
        mass_g: hs.displaced_volume_mm3 * m.fluid_density_g_cm3 / 1000.0,
        center_xy_mm: [hs.center_of_buoyancy_mm[0], hs.center_of_buoyancy_mm[1]],
        metacenter_z_mm: hs.metacenter_z_mm,
    };
    timings.lap("hydrostatics");
    let s = opts.voxel_mm;
    check_voxel_count(mesh, s, posed.height_mm())?;
    let grid = VoxelGrid::of_mesh(mesh, s);
    let cands = grid.clear_of_surface(mesh, opts.wall_mm + 3f64.sqrt() * s);
    timings.lap("voxelise + wall");
    let problem = fill_problem(mesh, rho, &grid, &cands, s, target);
    let sol = solve_explained(&problem, path, Process::Print)?;
    timings.lap("LP");
    let keep = lp::round(&sol.values);
    let emptied: Vec<[usize; 3]> = cands
        .iter()
        .zip(&keep)
        .filter(|(_, k)| !**k)
        .map(|(c, _)| *c)
        .collect();
    let surface = mctet::surround(&emptied, grid.center(0, 0, 0), s);
    timings.lap("void surface");
    let out_mesh = with_voids(mesh, &surface)?;
    let (vol, cg) = out_mesh.volume_and_centroid();
    let mass = vol * rho / 1000.0;
    let design = DesignReport::new(&target, hs.center_of_buoyancy_mm, mass, cg, &sol);
    let out_stl = opts.out.join("hollowed.stl");
    out_mesh.write_stl(&out_stl)?;
    let report = PrintReport {
        mesh: path.display().to_string(),
        mesh_warnings: loaded.warnings.clone(),
        material: material.name.clone(),
        density_g_cm3: rho,
        fluid_density_g_cm3: m.fluid_density_g_cm3,
        waterline_mm: h,
        voxel_mm: s,
        wall_mm: opts.wall_mm,
        voxels_inside: grid.inside_count(),
        voids: out_mesh.shell_count() - mesh.shell_count(),
        void_volume_mm3: surface.volume_mm3,
        material_volume_mm3: vol,
        design,
        output_stl: out_stl.display().to_string(),
    };
    let json = serde_json::to_string_pretty(&report).map_err(|e| Error::Invalid(e.to_string()))?;
    crate::util::fsutil::write_atomic(&opts.out.join("report.json"), json.as_bytes())?;
    timings.lap("write");
    Ok(report)
}

/// Refuse a voxel edge or wall thickness that is not a positive number.
fn check_sizes(opts: &PrintOptions) -> Result<()> {
    if !(opts.voxel_mm > 0.0 && opts.voxel_mm.is_finite()) {
        return Err(Error::Invalid(format!(
            "--voxel {} must be a positive size in mm",
            opts.voxel_mm
        )));
    }
    if !(opts.wall_mm > 0.0 && opts.wall_mm.is_finite()) {
        return Err(Error::Invalid(format!(
            "--wall {} must be a positive thickness in mm",
            opts.wall_mm
        )));
    }
    Ok(())
}

/// Refuse a voxel edge `s` (mm) that would fill the bounding box with over 200 million voxels.
fn check_voxel_count(mesh: &Mesh, s: f64, height_mm: f64) -> Result<()> {
    let cells = mesh.bounds();
    let n_est = (0..3)
        .map(|k| (cells.1[k] - cells.0[k]) / s)
        .product::<f64>();
    if n_est > 2.0e8 {
        return Err(Error::Invalid(format!(
            "--voxel {s} mm gives about {:.0} million voxels for this {:.0} mm model; use a larger voxel",
            n_est / 1e6,
            height_mm
        )));
    }
    Ok(())
}

/// The LP over the candidate voxels `cands` (edge `s` mm) of a solid of density `rho` (g/cm3).
fn fill_problem(
    mesh: &Mesh,
    rho: f64,
    grid: &VoxelGrid,
    cands: &[[usize; 3]],
    s: f64,
    target: Target,
) -> FillProblem {
    let vm = rho * s * s * s / 1000.0;
    let solid = solid_mass(mesh, rho);
    let vars: Vec<FillVar> = cands
        .iter()
        .map(|&[i, j, k]| FillVar {
            mass_g: vm,
            centroid_mm: grid.center(i, j, k),
        })
        .collect();
    let solid_pm = PointMass {
        mass_g: solid.mass_g,
        centroid_mm: solid.center_of_gravity_mm,
    };
    FillProblem::from_solid(solid_pm, vars, target)
}

/// The output: outer surface plus the void surfaces (already facing into the voids).
fn with_voids(mesh: &Mesh, surface: &VoxelSurface) -> Result<Mesh> {
    let mut verts = mesh.vertices().to_vec();
    let mut faces = mesh.faces().to_vec();
    let off = verts.len() as u32;
    verts.extend(&surface.vertices);
    faces.extend(
        surface
            .faces
            .iter()
            .map(|f| [f[0] + off, f[1] + off, f[2] + off]),
    );
    let (out_mesh, _) = Mesh::from_indexed(verts, faces, Path::new("<hollowed>"))?;
    Ok(out_mesh)
}

impl PrintReport {
    /// Readable lines.
    pub fn render(&self) -> String {
        let mut s = format!(
            "  {:<28} {} ({} g/cm3), voxel {} mm, wall {} mm\n  {:<28} {} inside, {} void(s) of {:.1} mm3\n",
            "material",
            self.material,
            self.density_g_cm3,
            self.voxel_mm,
            self.wall_mm,
            "voxels",
            self.voxels_inside,
            self.voids,
            self.void_volume_mm3
        );
        s += &self.design.render();
        s += &format!("  {:<28} {}\n", "wrote", self.output_stl);
        s
    }
}
