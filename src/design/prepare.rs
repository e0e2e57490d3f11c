//! A design request ([`DesignOptions`]) and the part of it that does not depend on the waterline
//! ([`Prepared`]): the mesh loaded and posed, its slices, the sliced object as a mesh, the
//! watertight regions, the pixels and the solid. A waterline sweep (`buoyant explore`) prepares
//! once and asks many waterlines.

use std::path::{Path, PathBuf};

use crate::design::load::{DesignContext, LoadKind};
use crate::design::pixels::FillGrid;
use crate::design::regions::Regions;
use crate::design::slice::{self, Slices};
use crate::mesh::pose::{self, PosedMesh};
use crate::mesh::{self, LoadedMesh, Mesh};
use crate::physics::analyze::AnalyzeOptions;
use crate::physics::hydrostatics::{Hydrostatics, hydrostatics, solid_mass};
use crate::physics::lp::{PointMass, Target};
use crate::profiles::{Catalog, SheetMaterial};
use crate::util::timings::Timings;
use crate::{Error, Result};

/// What to design.
#[derive(Debug, Clone)]
pub struct DesignOptions {
    /// Mesh units, pose, waterline and fluid density (`density_g_cm3` is ignored).
    pub model: AnalyzeOptions,
    /// Sheet material profile name.
    pub material: String,
    /// Measured sheet thickness overriding the profile's (mm).
    pub thickness_mm: Option<f64>,
    /// Slice direction in the posed frame (need not be unit).
    pub slice_dir: [f64; 3],
    /// Minimum side wall T_wall (mm).
    pub wall_mm: f64,
    /// Minimum overlap between neighbouring layers T_overlap (mm), <= T_wall.
    pub overlap_mm: f64,
    /// Pixel size of the fill variables (mm).
    pub pixel_mm: f64,
    /// Dense loading to use (`--load`).
    pub load: LoadKind,
    /// Bolt profile for `--load bolts` (`--bolt`).
    pub bolt: String,
    /// Casting material profile for `--load cast` (`--cast`).
    pub cast: String,
    /// Output folder for design.json.
    pub out: PathBuf,
}

/// `design`'s default pixel size (mm), the resolution its verdicts are decided at.
pub const DESIGN_PIXEL_MM: f64 = 2.0;

impl DesignOptions {
    /// The command's defaults for `model`, writing to `out`: 1/8 in plywood sliced along z, 6 mm
    /// walls, 4 mm overlaps, 2 mm pixels, no loading (M8x40 bolts and cement when asked).
    pub fn new(model: AnalyzeOptions, out: &Path) -> DesignOptions {
        DesignOptions {
            model,
            material: "plywood-3mm".into(),
            thickness_mm: None,
            slice_dir: [0.0, 0.0, 1.0],
            wall_mm: 6.0,
            overlap_mm: 4.0,
            pixel_mm: DESIGN_PIXEL_MM,
            load: LoadKind::None,
            bolt: "M8x40".into(),
            cast: "cement".into(),
            out: out.to_path_buf(),
        }
    }
}

/// The sheet material of `opts` and its layer thickness (mm), with the thickness and wall checks.
fn sheet_and_thickness(opts: &DesignOptions) -> Result<(SheetMaterial, f64)> {
    let sheet = Catalog::new(None).sheet(&opts.material)?;
    let t = opts.thickness_mm.unwrap_or(sheet.thickness_mm);
    if !(t > 0.0 && t.is_finite()) {
        return Err(Error::Invalid(format!(
            "--thickness {t} must be a positive thickness in mm"
        )));
    }
    crate::design::regions::validate_thicknesses(opts.wall_mm, opts.overlap_mm)?;
    Ok((sheet, t))
}

/// One pose of one mesh, sliced and divided into fill pixels, ready for any waterline.
pub struct Prepared {
    /// Mesh file, for messages.
    pub path: PathBuf,
    /// The mesh as read, with what reading it fixed.
    pub loaded: LoadedMesh,
    /// The mesh in the posed frame (mm, lowest point at z = 0).
    pub posed: PosedMesh,
    /// Mid-plane sections.
    pub slices: Slices,
    /// The stack of prisms as a closed mesh (its hydrostatics are the sliced object's).
    pub stack: Mesh,
    /// Watertight regions (Eq. 10).
    pub regions: Regions,
    /// Pixels of every C_i.
    pub grid: FillGrid,
    /// The solid sliced object in plywood (g, mm).
    pub solid: PointMass,
    /// The sheet material.
    pub sheet: SheetMaterial,
    /// Layer thickness (mm).
    pub thickness_mm: f64,
    /// T_wall (mm).
    pub wall_mm: f64,
    /// T_overlap (mm).
    pub overlap_mm: f64,
    /// Fluid density (g/cm3).
    pub fluid_density_g_cm3: f64,
}

impl Prepared {
    /// Load, pose, slice and pixelate `path` as `opts` asks (its waterline and load are not used).
    pub fn new(path: &Path, opts: &DesignOptions, timings: &mut Timings) -> Result<Prepared> {
        // The settings are checked before the (possibly long) read of the mesh.
        sheet_and_thickness(opts)?;
        let loaded = mesh::load(path, &opts.model.load)?;
        Prepared::from_mesh(path, loaded, opts, timings)
    }

    /// [`Prepared::new`] for a mesh already read from `path` (several poses of one file read it
    /// once).
    pub fn from_mesh(
        path: &Path,
        loaded: LoadedMesh,
        opts: &DesignOptions,
        timings: &mut Timings,
    ) -> Result<Prepared> {
        let (sheet, t) = sheet_and_thickness(opts)?;
        let m = &opts.model;
        let posed = pose::pose_file(&loaded.mesh, &m.pose, path)?;
        timings.lap("load + pose");
        let slices = slice::slice(
            posed.mesh().vertices(),
            posed.mesh().faces(),
            opts.slice_dir,
            t,
        )?;
        timings.lap("slice");
        let (sv, sf) = slices.to_mesh()?;
        // The stack is built from the outlines alone, so a failure here is buoyant's own.
        let (stack, _) = Mesh::from_indexed(sv, sf, Path::new("<sliced object>"))
            .map_err(|e| Error::internal("building the sliced object", e.to_string()))?;
        timings.lap("sliced object");
        let regions = Regions::new(&slices, opts.wall_mm, opts.overlap_mm)?;
        timings.lap("watertight regions");
        let rho = sheet.density_g_cm3;
        let grid = FillGrid::new(&slices, &regions, opts.pixel_mm, rho)?;
        timings.lap("pixels");
        let s = solid_mass(&stack, rho);
        Ok(Prepared {
            path: path.to_path_buf(),
            loaded,
            posed,
            slices,
            stack,
            regions,
            grid,
            solid: PointMass {
                mass_g: s.mass_g,
                centroid_mm: s.center_of_gravity_mm,
            },
            sheet,
            thickness_mm: t,
            wall_mm: opts.wall_mm,
            overlap_mm: opts.overlap_mm,
            fluid_density_g_cm3: m.fluid_density_g_cm3,
        })
    }

    /// Hydrostatics of the sliced object at waterline `h_mm` and the target it sets (mass of the
    /// displaced fluid, C_B under C_G, the metacentre). Fails when nothing is under water.
    pub fn target_at(&self, h_mm: f64) -> Result<(Hydrostatics, Target)> {
        let hs = hydrostatics(&self.stack, h_mm);
        if hs.displaced_volume_mm3 <= 0.0 {
            return Err(Error::Invalid(format!(
                "--waterline {h_mm:.3} mm leaves nothing of the sliced object under water"
            )));
        }
        let target = Target {
            mass_g: hs.displaced_volume_mm3 * self.fluid_density_g_cm3 / 1000.0,
            center_xy_mm: [hs.center_of_buoyancy_mm[0], hs.center_of_buoyancy_mm[1]],
            metacenter_z_mm: hs.metacenter_z_mm,
        };
        Ok((hs, target))
    }

    /// The state every loading strategy shares, for `target`.
    pub fn context(&self, target: Target) -> DesignContext<'_> {
        DesignContext {
            path: &self.path,
            slices: &self.slices,
            regions: &self.regions,
            grid: &self.grid,
            solid: self.solid,
            target,
            wood_density_g_cm3: self.sheet.density_g_cm3,
            thickness_mm: self.thickness_mm,
            wall_mm: self.wall_mm,
            overlap_mm: self.overlap_mm,
            cancel: &crate::design::load::never,
        }
    }

    /// Mass of the object with every pixel cut away (g): the lightest hollowing can make it.
    pub fn lightest_g(&self) -> f64 {
        self.solid.mass_g - self.grid.pixels().iter().map(|p| p.mass_g).sum::<f64>()
    }
}
