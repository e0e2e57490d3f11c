//! `buoyant design`: decide which part of each plywood layer to cut away so the stack floats as
//! asked and stays watertight (paper Sec. 4, 7.1-7.3), and write `design.json`.
//!
//! Stages: posed mesh -> [`Slices`] (mid-plane sections) -> hydrostatics of the sliced object (the
//! stack of prisms as a closed mesh, so cavities and tilted layers are exact) -> [`Regions`]
//! (Eq. 10) -> [`FillGrid`](pixels::FillGrid) (pixels of C_i) -> the LP -> rounding -> cut-outs and parts per layer.
//!
//! In: a [`crate::mesh::pose::PosedMesh`], a waterline and a material. Out: a [`DesignFile`]
//! (every layer's outline, cuttable region, cut-outs, loading and the report), written as
//! `design.json`. Owns the plywood stages: [`mod@slice`], [`regions`] (Eq. 10), [`pixels`] (fill
//! variables and cut contours), [`load`] (what a loading adds) with its strategies [`bolts`]
//! (Sec. 8.1) and [`cast`] (Sec. 8.2).

pub mod bolts;
pub mod cast;
pub mod load;
pub mod pixels;
pub mod prepare;
pub mod regions;
pub mod slice;

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::design::load::{DesignContext, LoadKind, LoadReport, MassSum, Plan};
use crate::design::pixels::{LayerCut, cut_layers_with};
pub use crate::design::prepare::DesignOptions;
use crate::design::prepare::Prepared;
use crate::design::regions::Regions;
use crate::design::slice::Slices;
use crate::physics::hydrostatics::{Hydrostatics, hydrostatics};
use crate::physics::lp::Infeasible;
use crate::physics::report::{DesignReport, Process, explain};
use crate::profiles::Catalog;
use crate::util::geom2d::{MultiPolygon, ring_moments};
use crate::util::timings::Timings;
use crate::{Error, Result};

/// Format version of `design.json`.
pub const DESIGN_VERSION: u32 = 1;

/// One layer of the design, in its layer frame (mm).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LayerDesign {
    /// 0 = bottom of the stack.
    pub index: usize,
    /// The layer spans s in `[s_mm[0], s_mm[1]]` along the slice direction (mm).
    pub s_mm: [f64; 2],
    /// A_i: the section at the mid-plane.
    pub outline: MultiPolygon,
    /// C_i: where cutting keeps the object watertight.
    pub region: MultiPolygon,
    /// The cut-outs (closed contours inside C_i).
    pub cutout: MultiPolygon,
    /// What is left: A_i minus the cut-outs; each polygon is one piece of wood.
    pub parts: MultiPolygon,
    /// Loose islands removed with the cut-out (mm2).
    pub removed_island_mm2: f64,
    /// Mass of the layer's wood as cut (g).
    pub mass_g: f64,
    /// Holes the loading cut (bolt holes, the pour channel), already in `parts` (mm, layer frame).
    #[serde(default)]
    pub load_holes: MultiPolygon,
    /// Cast material in this layer (mm, layer frame): where the pour fills.
    #[serde(default)]
    pub cast: MultiPolygon,
}

/// The slicing frame, so later stages can map layer coordinates to the posed world frame.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SliceFrame {
    /// Slice direction n (unit, posed frame).
    pub n: [f64; 3],
    /// First layer axis u (unit, posed frame).
    pub u: [f64; 3],
    /// Second layer axis v (unit, posed frame).
    pub v: [f64; 3],
    /// Start of the stack along n (mm).
    pub s0_mm: f64,
    /// Layer thickness (mm).
    pub thickness_mm: f64,
}

/// Everything later stages need, as written to `design.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DesignFile {
    /// Format version.
    pub version: u32,
    /// Model name (the mesh file's stem).
    pub name: String,
    /// Mesh file as given.
    pub mesh: String,
    /// What reading the mesh fixed or noticed (welds, unions, dropped faces).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mesh_warnings: Vec<String>,
    /// Material profile name.
    pub material: String,
    /// Material density (g/cm3).
    pub density_g_cm3: f64,
    /// Its standard deviation between sheets (g/cm3).
    pub density_std_g_cm3: f64,
    /// Fluid density (g/cm3).
    pub fluid_density_g_cm3: f64,
    /// Rotation from the model frame to the posed frame (row-major).
    pub rotation: [[f64; 3]; 3],
    /// Scale applied after unit conversion.
    pub scale: f64,
    /// Height of the posed model (mm).
    pub posed_height_mm: f64,
    /// Waterline above the lowest point (mm).
    pub waterline_mm: f64,
    /// Slicing frame.
    pub frame: SliceFrame,
    /// T_wall (mm).
    pub wall_mm: f64,
    /// T_overlap (mm).
    pub overlap_mm: f64,
    /// Pixel size (mm).
    pub pixel_mm: f64,
    /// Hydrostatics of the sliced object at the waterline.
    pub hydrostatics: Hydrostatics,
    /// Displaced volume of the input mesh itself, for comparison (mm3).
    pub mesh_displaced_volume_mm3: f64,
    /// The layers.
    pub layers: Vec<LayerDesign>,
    /// Bolts and cast material placed (none for hollowing only).
    #[serde(default)]
    pub load: LoadReport,
    /// The report.
    pub report: DesignReport,
}

/// Run the design; writes `OUT/design.json` atomically and returns its content.
pub fn design(path: &Path, opts: &DesignOptions, timings: &mut Timings) -> Result<DesignFile> {
    design_cancellable(path, opts, timings, &load::never)
}

/// [`design`], polling `cancel` before each loading it plans (`auto` tries up to three), per
/// casting mold iteration and after the plan: a poll that sees it true stops the design with
/// [`Error::Cancelled`] before anything is written.
pub fn design_cancellable(
    path: &Path,
    opts: &DesignOptions,
    timings: &mut Timings,
    cancel: &(dyn Fn() -> bool + Sync),
) -> Result<DesignFile> {
    let m = &opts.model;
    let Some(w) = m.waterline else {
        return Err(Error::Invalid("give --waterline (e.g. 40% or 35mm)".into()));
    };
    let prep = Prepared::new(path, opts, timings)?;
    let (sheet, t, rho) = (&prep.sheet, prep.thickness_mm, prep.sheet.density_g_cm3);
    let (slices, regions, grid) = (&prep.slices, &prep.regions, &prep.grid);
    let h = w.resolve_mm(prep.posed.height_mm());
    let (hs, target) = prep.target_at(h)?;
    let mesh_hs = hydrostatics(prep.posed.mesh(), h);
    timings.lap("sliced hydrostatics");
    let ctx = DesignContext {
        cancel,
        ..prep.context(target)
    };
    let plan = plan_load(&ctx, opts)?;
    timings.lap("LP");
    ctx.check_cancel()?;
    let sol = &plan.solution;
    let cuts = cut_layers_with(slices, regions, grid, &plan.removed, &plan.extra)?;
    timings.lap("round + cut-outs");
    let frame = slices.frame();
    let (layers, total) = layer_designs(slices, regions, cuts, &plan, rho, t);
    let (mass, cg) = (total.mass_g, total.point().centroid_mm);
    let report = DesignReport::new(&target, hs.center_of_buoyancy_mm, mass, cg, sol);
    let file = DesignFile {
        version: DESIGN_VERSION,
        name: model_name(path),
        mesh: path.display().to_string(),
        mesh_warnings: prep.loaded.warnings.clone(),
        material: sheet.name.clone(),
        density_g_cm3: rho,
        density_std_g_cm3: sheet.density_std_g_cm3,
        fluid_density_g_cm3: m.fluid_density_g_cm3,
        rotation: prep.posed.rotation(),
        scale: prep.posed.scale(),
        posed_height_mm: prep.posed.height_mm(),
        waterline_mm: h,
        frame: SliceFrame {
            n: frame.n(),
            u: frame.u(),
            v: frame.v(),
            s0_mm: slices.s0_mm(),
            thickness_mm: t,
        },
        wall_mm: opts.wall_mm,
        overlap_mm: opts.overlap_mm,
        pixel_mm: opts.pixel_mm,
        hydrostatics: hs,
        mesh_displaced_volume_mm3: mesh_hs.displaced_volume_mm3,
        layers,
        load: plan.load,
        report,
    };
    let json = serde_json::to_string(&file).map_err(|e| Error::Invalid(e.to_string()))?;
    crate::util::fsutil::write_atomic(&opts.out.join("design.json"), json.as_bytes())?;
    timings.lap("write design.json");
    Ok(file)
}

/// The layers of the design from their cuts, and the mass properties of the object as cut (the
/// plan's dense load plus the wood of every layer's parts: `t` mm thick, `rho` g/cm3).
fn layer_designs(
    slices: &Slices,
    regions: &Regions,
    cuts: Vec<LayerCut>,
    plan: &Plan,
    rho: f64,
    t: f64,
) -> (Vec<LayerDesign>, MassSum) {
    let frame = slices.frame();
    // Mass properties of the object as cut, from the parts themselves.
    let mut total = MassSum::default();
    let dense = plan.load.dense_mass();
    total.add(dense.mass_g, dense.centroid_mm);
    let mut layers = Vec::with_capacity(slices.len());
    for (i, cut) in cuts.into_iter().enumerate() {
        let (vol, c) = wood_of(&cut.parts, frame, slices.mid_mm(i), t);
        let lm = vol * rho / 1000.0;
        total.add(lm, c);
        let span = slices.span_mm(i);
        layers.push(LayerDesign {
            index: i,
            s_mm: span,
            outline: slices.layer(i).clone(),
            region: regions.cuttable(i).clone(),
            cutout: cut.cutout,
            parts: cut.parts,
            removed_island_mm2: cut.removed_island_mm2,
            mass_g: lm,
            load_holes: plan
                .extra
                .get(i)
                .map(|e| e.holes.clone())
                .unwrap_or_default(),
            cast: plan.cast.get(i).cloned().unwrap_or_default(),
        });
    }
    (layers, total)
}

/// The model's name: the mesh file's stem, or "model".
fn model_name(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".into())
}

/// Run the loading strategy `opts.load` asks for; `auto` takes the first feasible of none, bolts,
/// cast. A request no strategy meets becomes an error explaining each.
fn plan_load(ctx: &DesignContext, opts: &DesignOptions) -> Result<Plan> {
    let catalog = Catalog::new(None);
    let kinds: &[LoadKind] = match opts.load {
        LoadKind::Auto => &[LoadKind::None, LoadKind::Bolts, LoadKind::Cast],
        LoadKind::None => &[LoadKind::None],
        LoadKind::Bolts => &[LoadKind::Bolts],
        LoadKind::Cast => &[LoadKind::Cast],
    };
    let mut why: Vec<(LoadKind, Infeasible)> = Vec::new();
    for &kind in kinds {
        ctx.check_cancel()?;
        match plan_kind(ctx, kind, &catalog, opts)? {
            Ok(plan) => return Ok(plan),
            Err(w) => why.push((kind, w)),
        }
    }
    let text: Vec<String> = why
        .iter()
        .map(|(kind, w)| {
            let process = match kind {
                LoadKind::Bolts => Process::Bolts,
                LoadKind::Cast => Process::Cast,
                _ => Process::Plywood,
            };
            let msg = explain(w, process);
            if why.len() > 1 {
                format!("with --load {}: {msg}", load_name(*kind))
            } else {
                msg
            }
        })
        .collect();
    Err(Error::Infeasible(format!(
        "{}: no design: {}",
        ctx.path.display(),
        text.join("; ")
    )))
}

/// The plan of one loading strategy (`Auto` and `None` both mean hollowing only), with the bolt
/// and casting profiles `opts` names.
pub fn plan_kind(
    ctx: &DesignContext,
    kind: LoadKind,
    catalog: &Catalog,
    opts: &DesignOptions,
) -> Result<std::result::Result<Plan, Infeasible>> {
    match kind {
        LoadKind::None | LoadKind::Auto => ctx.hollow_only(),
        LoadKind::Bolts => crate::design::bolts::plan(ctx, &catalog.bolt(&opts.bolt)?),
        LoadKind::Cast => crate::design::cast::plan(ctx, &catalog.cast(&opts.cast)?),
    }
}

/// The command-line name of a load kind.
pub fn load_name(kind: LoadKind) -> &'static str {
    match kind {
        LoadKind::None => "none",
        LoadKind::Bolts => "bolts",
        LoadKind::Cast => "cast",
        LoadKind::Auto => "auto",
    }
}

/// Volume (mm3) and centroid (mm, posed frame) of a layer's wood: `parts` in the layer frame, the
/// layer's mid-plane at `s_mid_mm` along the slice direction, `t_mm` thick.
pub fn wood_of(
    parts: &[crate::util::geom2d::Polygon],
    frame: &slice::Frame,
    s_mid_mm: f64,
    t_mm: f64,
) -> (f64, [f64; 3]) {
    let (mut vol, mut m) = (0.0, [0.0; 3]);
    for part in parts {
        for (k, ring) in std::iter::once(&part.outer).chain(&part.holes).enumerate() {
            let (a, c) = ring_moments(ring);
            // Outer rings count positive and holes negative whatever their stored orientation.
            let a = if k == 0 { a.abs() } else { -a.abs() };
            let dv = a * t_mm;
            let p = frame.to_world(c, s_mid_mm);
            vol += dv;
            for q in 0..3 {
                m[q] += dv * p[q];
            }
        }
    }
    (
        vol,
        if vol > 0.0 {
            m.map(|x| x / vol)
        } else {
            [0.0; 3]
        },
    )
}

/// The report as printed by `design --json`: the design report plus the layer count.
#[derive(Debug, Clone, Serialize)]
pub struct DesignSummary {
    /// Layers in the stack.
    pub layers: usize,
    /// Layers with a cut-out.
    pub layers_cut: usize,
    /// Waterline (mm).
    pub waterline_mm: f64,
    /// Displaced volume of the sliced object (mm3).
    pub displaced_volume_mm3: f64,
    /// Displaced volume of the input mesh (mm3).
    pub mesh_displaced_volume_mm3: f64,
    /// The design figures.
    #[serde(flatten)]
    pub report: DesignReport,
    /// Which loading was used.
    pub load: LoadKind,
    /// The bolts placed.
    pub bolts: BoltsSummary,
    /// Casting material, when casting is used.
    pub cast: Option<String>,
    /// Volume of material to pour (mm3).
    pub cast_volume_mm3: f64,
    /// Mass of material to pour (g).
    pub cast_mass_g: f64,
    /// Iterations of the mold/casting loop (0 without casting).
    pub mold_iterations: usize,
}

/// The bolts of a design, as printed by `design --json`.
#[derive(Debug, Clone, Serialize)]
pub struct BoltsSummary {
    /// Number of bolts placed.
    pub count: usize,
    /// Bolt profile name.
    pub bolt: Option<String>,
    /// How the placement was solved.
    pub solver: Option<crate::design::load::BoltSolver>,
    /// Total mass of the bolts (g).
    pub mass_g: f64,
    /// Every bolt: its layers and position.
    pub positions: Vec<crate::design::load::BoltPlacement>,
}

impl DesignFile {
    /// The summary printed by the command.
    pub fn summary(&self) -> DesignSummary {
        DesignSummary {
            layers: self.layers.len(),
            layers_cut: self.layers.iter().filter(|l| !l.cutout.is_empty()).count(),
            waterline_mm: self.waterline_mm,
            displaced_volume_mm3: self.hydrostatics.displaced_volume_mm3,
            mesh_displaced_volume_mm3: self.mesh_displaced_volume_mm3,
            report: self.report.clone(),
            load: self.load.load,
            bolts: BoltsSummary {
                count: self.load.bolts.len(),
                bolt: self.load.bolt.clone(),
                solver: self.load.bolt_solver,
                mass_g: self.load.bolts.iter().map(|b| b.mass_g).sum(),
                positions: self.load.bolts.clone(),
            },
            cast: self.load.cast.clone(),
            cast_volume_mm3: self.load.cast_volume_mm3,
            cast_mass_g: self.load.cast_mass_g,
            mold_iterations: self.load.mold_iterations,
        }
    }
}

impl DesignSummary {
    /// Readable lines.
    pub fn render(&self) -> String {
        let mut s = format!(
            "  {:<28} {} ({} with cut-outs)\n  {:<28} {:.3} mm; displaced {:.1} mm3 sliced vs {:.1} mm3 mesh\n",
            "layers",
            self.layers,
            self.layers_cut,
            "waterline",
            self.waterline_mm,
            self.displaced_volume_mm3,
            self.mesh_displaced_volume_mm3
        );
        match self.load {
            LoadKind::Bolts => {
                s += &format!(
                    "  {:<28} {} x {} ({:.1} g, {})\n",
                    "bolts",
                    self.bolts.count,
                    self.bolts.bolt.as_deref().unwrap_or("?"),
                    self.bolts.mass_g,
                    match self.bolts.solver {
                        Some(crate::design::load::BoltSolver::Milp) => "exact MILP",
                        Some(crate::design::load::BoltSolver::MilpNodeLimit) => {
                            "MILP, best within its node budget"
                        }
                        _ => "LP relaxation rounded at 0.5",
                    }
                );
            }
            LoadKind::Cast => {
                s += &format!(
                    "  {:<28} {:.1} cm3 of {} = {:.1} g to pour; mold converged in {} iterations\n",
                    "casting",
                    self.cast_volume_mm3 / 1000.0,
                    self.cast.as_deref().unwrap_or("?"),
                    self.cast_mass_g,
                    self.mold_iterations
                );
            }
            _ => {}
        }
        s += &self.report.render();
        s
    }
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicUsize, Ordering};

    use super::*;
    use crate::mesh::pose::{Orientation, PoseSpec, Waterline};
    use crate::physics::analyze::AnalyzeOptions;

    /// Spot 60 mm high on its side at 80 %: too light for plywood, so `auto` plans several
    /// loadings, each a cancellation point.
    fn heavy_request(out: &Path) -> DesignOptions {
        let model = AnalyzeOptions {
            load: Default::default(),
            pose: PoseSpec {
                orientation: Orientation::Up([1.0, 0.0, 0.0]),
                scale: None,
                height_mm: Some(60.0),
            },
            waterline: Some(Waterline::Fraction(0.80)),
            fluid_density_g_cm3: 1.0,
            density_g_cm3: None,
        };
        DesignOptions {
            load: LoadKind::Auto,
            pixel_mm: 4.0,
            ..DesignOptions::new(model, out)
        }
    }

    #[test]
    fn a_cancelled_design_stops_between_solves_and_writes_nothing() {
        let spot = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/spot.stl");
        let dir = tempfile::tempdir().unwrap();
        let opts = heavy_request(dir.path());
        // Uncancelled: it polls more than twice (before each loading, per mold iteration, after).
        let polls = AtomicUsize::new(0);
        let count = || {
            polls.fetch_add(1, Ordering::SeqCst);
            false
        };
        design_cancellable(&spot, &opts, &mut Timings::start(), &count).unwrap();
        let total = polls.load(Ordering::SeqCst);
        assert!(total > 2, "{total} polls");
        std::fs::remove_file(dir.path().join("design.json")).unwrap();
        // Cancelled at every poll before the last: it stops there and writes nothing.
        for k in 0..total {
            let polls = AtomicUsize::new(0);
            let stop = || polls.fetch_add(1, Ordering::SeqCst) >= k;
            let e = design_cancellable(&spot, &opts, &mut Timings::start(), &stop).unwrap_err();
            assert!(matches!(e, Error::Cancelled(_)), "poll {k}: {e}");
            assert_eq!(
                polls.load(Ordering::SeqCst),
                k + 1,
                "stopped at the poll that said so"
            );
            assert!(!dir.path().join("design.json").exists());
        }
    }
}
