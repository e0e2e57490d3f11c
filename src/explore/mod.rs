//! `buoyant explore`: where a model can float. For one orientation it sweeps the waterline and says,
//! per waterline, how light hollowing can make the object, whether plywood alone, bolts or casting
//! meet the request, the best GM and why nothing works; with `--orientations` it ranks up-directions.
//!
//! The pose is prepared once ([`Prepared`]: mesh, slices, regions, pixels) and every waterline only
//! re-runs the hydrostatics of the sliced object and the LPs, at coarse pixels (default 8 mm: on
//! Spot at 3,700 cm3 and 40 % the GM is 18.1342 mm against the 2 mm design's 18.1353 mm).

pub mod chart;
pub mod orient;
pub mod rank;

use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::design::bolts::{self, BoltCandidates};
use crate::design::load::{DesignContext, LoadKind, Plan};
use crate::design::pixels::FillGrid;
use crate::design::prepare::Prepared;
use crate::design::{DesignOptions, plan_kind};
use crate::mesh::LoadedMesh;
use crate::physics::lp::Infeasible;
use crate::physics::report::{Process, explain};
use crate::profiles::{BoltType, Catalog};
use crate::util::timings::Timings;
use crate::{Error, Result};

/// Default pixel size of the sweep (mm).
pub const DEFAULT_PIXEL_MM: f64 = 8.0;
/// Largest pixel the bolt strategy is asked at (mm): a bolt needs whole pixels around its hole
/// in every layer it spans, and 8 mm pixels along Spot's walls leave no such room where 4 mm and
/// `design`'s 2 mm do.
pub const BOLT_PIXEL_MM: f64 = 4.0;

/// Pixel size (mm) at which a "no" of the sweep is confirmed: `design`'s default `--pixel`, so
/// explore never says a loading fails where `design --load KIND` succeeds.
pub const CONFIRM_PIXEL_MM: f64 = crate::design::prepare::DESIGN_PIXEL_MM;

/// The waterlines of a sweep, in percent of the posed height: `from..=to` by `step`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sweep {
    /// First waterline (% of the height).
    pub from_pct: f64,
    /// Last waterline (% of the height), included when the steps land on it.
    pub to_pct: f64,
    /// Step (% of the height).
    pub step_pct: f64,
}

impl Default for Sweep {
    /// 5 % to 95 % in 5 % steps: 19 waterlines.
    fn default() -> Sweep {
        Sweep {
            from_pct: 5.0,
            to_pct: 95.0,
            step_pct: 5.0,
        }
    }
}

impl Sweep {
    /// Parse `A..B/STEP` (percent of the height; `%` signs allowed), e.g. `10..90/2.5`.
    pub fn parse(text: &str) -> Result<Sweep> {
        let bad = |why: &str| {
            Error::Invalid(format!(
                "--waterlines {text:?}: {why}; write FROM..TO/STEP in percent of the height, e.g. 5..95/5"
            ))
        };
        let t = text.replace('%', "");
        let (range, step) = t.split_once('/').ok_or_else(|| bad("no /STEP"))?;
        let (a, b) = range.split_once("..").ok_or_else(|| bad("no FROM..TO"))?;
        let num = |s: &str| s.trim().parse::<f64>().map_err(|_| bad("not a number"));
        let sweep = Sweep {
            from_pct: num(a)?,
            to_pct: num(b)?,
            step_pct: num(step)?,
        };
        let ok_pct = |v: f64| v.is_finite() && v > 0.0 && v < 100.0;
        if !(ok_pct(sweep.from_pct) && ok_pct(sweep.to_pct)) {
            return Err(bad("FROM and TO must lie strictly between 0 and 100"));
        }
        if sweep.to_pct < sweep.from_pct {
            return Err(bad("TO is below FROM"));
        }
        if !(sweep.step_pct.is_finite() && sweep.step_pct > 0.0) {
            return Err(bad("STEP must be positive"));
        }
        if sweep.values().len() > 1000 {
            return Err(bad("more than 1000 waterlines"));
        }
        Ok(sweep)
    }

    /// The waterlines (% of the height), rounded to 1e-9 so steps of 0.1 land on their ends.
    pub fn values(&self) -> Vec<f64> {
        let n = ((self.to_pct - self.from_pct) / self.step_pct + 1e-9).floor() as usize;
        (0..=n.min(100_000))
            .map(|k| {
                let v = self.from_pct + k as f64 * self.step_pct;
                (v * 1e9).round() / 1e9
            })
            .collect()
    }
}

/// What to explore: the design settings (pose, material, walls, bolt and cast profiles, and
/// `pixel_mm`, the sweep's resolution); their waterline, load and output folder are not used.
#[derive(Debug, Clone)]
pub struct ExploreOptions {
    /// Design settings.
    pub design: DesignOptions,
}

/// One waterline of a sweep. Masses in g, lengths in mm.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WaterlineVerdict {
    /// Waterline (% of the posed height).
    pub waterline_pct: f64,
    /// Waterline above the lowest point (mm).
    pub waterline_mm: f64,
    /// Mass with every cuttable pixel removed: the lightest hollowing makes it (g).
    pub min_mass_g: f64,
    /// Mass of the solid plywood object (g).
    pub solid_mass_g: f64,
    /// Mass it must have: the displaced fluid (g).
    pub target_mass_g: f64,
    /// Whether hollowing alone meets the request.
    pub plywood: bool,
    /// Whether embedded bolts make it work where plywood alone does not (not tried where
    /// plywood alone works).
    pub bolts: bool,
    /// Whether a cast pocket makes it work where plywood alone and bolts do not (not tried where
    /// either works).
    pub cast: bool,
    /// The best GM over the loadings that work (mm); `None` when none does.
    pub gm_mm: Option<f64>,
    /// Why nothing works (one clause per loading); `None` when something does.
    pub reason: Option<String>,
    /// The loading `design --load auto` would take: the first that works of none, bolts, cast.
    pub load: Option<LoadKind>,
    /// Best GM per loading (mm), `None` where it does not work.
    pub gm_plywood_mm: Option<f64>,
    /// See `gm_plywood_mm`.
    pub gm_bolts_mm: Option<f64>,
    /// See `gm_plywood_mm`.
    pub gm_cast_mm: Option<f64>,
    /// Bolts the bolt design embeds (0 when bolts do not work).
    pub bolt_count: usize,
    /// Their mass (g).
    pub bolt_mass_g: f64,
    /// Mass of material the cast design pours (g; 0 when casting does not work).
    pub cast_mass_g: f64,
    /// Why each loading does not work (`None` where it does).
    pub reasons: Reasons,
}

/// Why each loading fails at one waterline: the text `design` would print (`None`: it works).
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Reasons {
    /// Plywood alone.
    pub plywood: Option<String>,
    /// Embedded bolts.
    pub bolts: Option<String>,
    /// A cast pocket.
    pub cast: Option<String>,
    /// Short codes of the same (`too_heavy`, `too_light`, `cannot_center`, `unstable`,
    /// `no_room`, `refused` when the strategy refused the pose, `solver_error` when every LP
    /// backend failed (an internal error to report, not a verdict), and
    /// `not_needed` for a loading not tried because a simpler one works), in the
    /// order plywood, bolts, cast; empty where a loading works.
    pub codes: [String; 3],
}

impl WaterlineVerdict {
    /// The GM of the loading this waterline needs (`load`), mm; `None` when nothing works.
    pub fn needed_gm_mm(&self) -> Option<f64> {
        match self.load {
            Some(LoadKind::Bolts) => self.gm_bolts_mm,
            Some(LoadKind::Cast) => self.gm_cast_mm,
            Some(_) => self.gm_plywood_mm,
            None => None,
        }
    }
}

/// Contiguous waterline intervals where a loading works, `[from_pct, to_pct]` (the sweep's
/// waterlines at both ends).
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Intervals {
    /// Plywood alone (no loading).
    pub none: Vec<[f64; 2]>,
    /// Embedded bolts.
    pub bolts: Vec<[f64; 2]>,
    /// A cast pocket.
    pub cast: Vec<[f64; 2]>,
}

/// The sweep as `explore --json` prints it.
#[derive(Debug, Clone, Serialize)]
pub struct ExploreReport {
    /// The mesh file.
    pub mesh: String,
    /// The up-direction in the model frame (unit), when the pose gave one.
    pub up: Option<[f64; 3]>,
    /// Height of the posed model (mm).
    pub posed_height_mm: f64,
    /// One entry per waterline, bottom to top.
    pub waterlines: Vec<WaterlineVerdict>,
    /// Where each loading works.
    pub intervals: Intervals,
    /// Pixel size of the LPs (mm).
    pub pixel_mm: f64,
    /// Pixel size of the bolt strategy's LPs (mm): [`BOLT_PIXEL_MM`] when `pixel_mm` is coarser.
    pub bolt_pixel_mm: f64,
    /// Wall time of the sweep, preparation included (ms).
    pub wall_ms: f64,
}

/// What bolts can do on one placement of the mounting grid.
struct BoltEntry {
    /// Where bolts can go, or why none fits.
    candidates: std::result::Result<BoltCandidates, Infeasible>,
    /// The heaviest bolts can make the object (g); `None` when the bound LP failed.
    heaviest_g: Option<f64>,
}

/// One pose, prepared: ask it any waterline.
pub struct Explorer {
    prep: Prepared,
    /// Pixels for the bolt strategy, when finer than the sweep's.
    bolt_grid: Option<FillGrid>,
    /// Where bolts can go, per offset of the mounting grid (the offset moves with the waterline
    /// on ties; what it holds does not), built when a waterline first needs it.
    bolt_candidates: Mutex<HashMap<(i32, i32), Arc<BoltEntry>>>,
    /// Pixels at [`CONFIRM_PIXEL_MM`], built when a verdict first needs confirming (`None`: the
    /// sweep's own pixels are that fine already).
    fine_grid: OnceLock<std::result::Result<Option<FillGrid>, String>>,
    opts: DesignOptions,
    catalog: Catalog,
    prepare_ms: f64,
}

impl Explorer {
    /// Load, pose, slice and pixelate the mesh at `opts.design.pixel_mm`; checks the bolt and
    /// casting profiles exist.
    pub fn new(path: &Path, opts: &ExploreOptions) -> Result<Explorer> {
        Explorer::build(path, opts, None)
    }

    /// [`Explorer::new`] for a mesh already read from `path` (the ranking poses one file many
    /// ways).
    pub fn from_mesh(path: &Path, loaded: LoadedMesh, opts: &ExploreOptions) -> Result<Explorer> {
        Explorer::build(path, opts, Some(loaded))
    }

    /// Prepare the pose, reading the mesh unless `loaded` holds it.
    fn build(path: &Path, opts: &ExploreOptions, loaded: Option<LoadedMesh>) -> Result<Explorer> {
        let start = Instant::now();
        let catalog = Catalog::new(None);
        catalog.bolt(&opts.design.bolt)?;
        catalog.cast(&opts.design.cast)?;
        let mut t = Timings::start();
        let prep = match loaded {
            Some(l) => Prepared::from_mesh(path, l, &opts.design, &mut t)?,
            None => Prepared::new(path, &opts.design, &mut t)?,
        };
        let bolt_grid = if opts.design.pixel_mm > BOLT_PIXEL_MM {
            Some(FillGrid::new(
                &prep.slices,
                &prep.regions,
                BOLT_PIXEL_MM,
                prep.sheet.density_g_cm3,
            )?)
        } else {
            None
        };
        Ok(Explorer {
            prep,
            bolt_grid,
            bolt_candidates: Mutex::default(),
            fine_grid: OnceLock::new(),
            opts: opts.design.clone(),
            catalog,
            prepare_ms: start.elapsed().as_secs_f64() * 1e3,
        })
    }

    /// Height of the posed model (mm).
    pub fn posed_height_mm(&self) -> f64 {
        self.prep.posed.height_mm()
    }

    /// The prepared pose (mesh, slices, regions, pixels).
    pub fn prepared(&self) -> &Prepared {
        &self.prep
    }

    /// The verdict at waterline `h_mm` above the lowest point.
    pub fn at(&self, h_mm: f64) -> Result<WaterlineVerdict> {
        let height = self.posed_height_mm();
        if !(h_mm.is_finite() && h_mm > 0.0 && h_mm < height) {
            return Err(Error::Invalid(format!(
                "waterline {h_mm} mm must lie strictly between 0 and the posed height {height:.3} mm"
            )));
        }
        let (_, target) = self.prep.target_at(h_mm)?;
        let ctx = self.prep.context(target);
        let plywood = Outcome::of(plan_kind(&ctx, LoadKind::None, &self.catalog, &self.opts));
        let plywood = self.confirmed(LoadKind::None, plywood, &ctx)?;
        // Loading only adds mass (steel and cement are denser than the wood they replace), so a
        // request too heavy for plywood is too heavy for every loading; and where plywood alone
        // works no loading is needed. Only the rest pays for the bolt and casting plans.
        let (bolts, cast) = match &plywood {
            Outcome::Works(_) => (
                Outcome::NotTried("plywood alone works here"),
                Outcome::NotTried("plywood alone works here"),
            ),
            Outcome::Fails(w @ Infeasible::TooHeavy { .. }) => {
                (Outcome::Fails(w.clone()), Outcome::Fails(w.clone()))
            }
            _ => {
                let bolt_ctx = DesignContext {
                    grid: self.bolt_grid.as_ref().unwrap_or(&self.prep.grid),
                    ..self.prep.context(target)
                };
                // Casting only where bolts fail too, as `--load auto` tries them.
                let b = Outcome::of(self.bolt_plan(&bolt_ctx));
                let b = self.confirmed(LoadKind::Bolts, b, &ctx)?;
                let c = match b {
                    Outcome::Works(_) => Outcome::NotTried("bolts work here"),
                    _ => {
                        let c = plan_kind(&ctx, LoadKind::Cast, &self.catalog, &self.opts);
                        self.confirmed(LoadKind::Cast, Outcome::of(c), &ctx)?
                    }
                };
                (b, c)
            }
        };
        let outcome = [
            (LoadKind::None, plywood),
            (LoadKind::Bolts, bolts),
            (LoadKind::Cast, cast),
        ];
        Ok(verdict(
            h_mm,
            height,
            self.prep.lightest_g(),
            self.prep.solid.mass_g,
            target.mass_g,
            &outcome,
        ))
    }

    /// `outcome` of `kind` at the sweep's pixels, or, where it says no for a reason finer pixels
    /// can change, the outcome `design --load KIND` reaches at [`CONFIRM_PIXEL_MM`]: a coarse grid
    /// centres and balances less freely (and bolts get fewer mounting cells), so its "cannot
    /// centre", "unstable" or "no room" is only a guess. Mass bounds of plywood and casting do not
    /// depend on the pixels (partial pixels are exact), so "too heavy" and their "too light" stand.
    fn confirmed(&self, kind: LoadKind, outcome: Outcome, ctx: &DesignContext) -> Result<Outcome> {
        let settled = match &outcome {
            Outcome::Works(_) | Outcome::NotTried(_) => true,
            Outcome::Fails(Infeasible::TooHeavy { .. }) => true,
            Outcome::Fails(Infeasible::TooLight { .. }) => kind != LoadKind::Bolts,
            Outcome::Fails(_) => false,
            // A solver failure is never a verdict: the finer problem decides, or is the error.
            Outcome::Refused(_) | Outcome::Internal(_) => false,
        };
        // Settled first: the 2 mm grid is built only for an outcome that needs it.
        if settled {
            return Ok(outcome);
        }
        let grid = match self.fine_grid() {
            Ok(Some(g)) => g,
            // The sweep already runs at design's pixels: only the bolt grid can be coarser.
            Ok(None) if kind == LoadKind::Bolts && self.bolt_grid.is_some() => &self.prep.grid,
            Ok(None) => return Ok(outcome),
            Err(e) => return Err(Error::Invalid(e.clone())),
        };
        let fine = DesignContext { grid, ..*ctx };
        Ok(Outcome::of(plan_kind(
            &fine,
            kind,
            &self.catalog,
            &self.opts,
        )))
    }

    /// The pixels at [`CONFIRM_PIXEL_MM`], built on first use; `None` when the sweep's are as fine.
    fn fine_grid(&self) -> std::result::Result<Option<&FillGrid>, &String> {
        let got = self.fine_grid.get_or_init(|| {
            let px = CONFIRM_PIXEL_MM;
            if self.opts.pixel_mm <= px {
                return Ok(None);
            }
            let p = &self.prep;
            FillGrid::new(&p.slices, &p.regions, px, p.sheet.density_g_cm3)
                .map(Some)
                .map_err(|e| e.to_string())
        });
        got.as_ref().map(Option::as_ref)
    }

    /// The candidates and mass bound of the mounting grid at `offset`, from the cache or built
    /// now. Both depend on the offset, not on the waterline asking (the bound is solved at
    /// mid-height), so the first waterline to build an entry does not change what it holds.
    fn bolt_entry(
        &self,
        ctx: &DesignContext,
        bolt: &BoltType,
        offset: (i32, i32),
    ) -> Arc<BoltEntry> {
        let lock = || {
            self.bolt_candidates
                .lock()
                .unwrap_or_else(|e| e.into_inner())
        };
        if let Some(e) = lock().get(&offset) {
            return e.clone();
        }
        // Built outside the lock (an LP): a second thread may build the same entry meanwhile.
        let candidates = bolts::candidates_at(ctx, bolt, offset);
        let heaviest_g = candidates.as_ref().ok().and_then(|c| {
            let (_, mid) = self.prep.target_at(0.5 * self.posed_height_mm()).ok()?;
            bolts::heaviest_g(
                &DesignContext {
                    target: mid,
                    ..*ctx
                },
                c,
            )
            .ok()
        });
        let e = Arc::new(BoltEntry {
            candidates,
            heaviest_g,
        });
        lock().entry(offset).or_insert(e).clone()
    }

    /// `plan_kind(ctx, Bolts)`, from the candidates built once per grid offset for this pose.
    fn bolt_plan(&self, ctx: &DesignContext) -> Result<std::result::Result<Plan, Infeasible>> {
        let bolt = self.catalog.bolt(&self.opts.bolt)?;
        let offset = match bolts::grid_offset(ctx, &bolt) {
            Ok(o) => o,
            Err(why) => return Ok(Err(why)),
        };
        let entry = self.bolt_entry(ctx, &bolt, offset);
        let c = match &entry.candidates {
            Ok(c) => c,
            Err(why) => return Ok(Err(why.clone())),
        };
        // Too light for every choice of bolts: the verdict the LP would reach, without its two
        // solves (a margin keeps borderline targets for the LP itself).
        if let Some(h) = entry.heaviest_g
            && ctx.target.mass_g > h * (1.0 + 1e-6)
        {
            return Ok(Err(Infeasible::TooLight {
                heaviest_g: h,
                target_g: ctx.target.mass_g,
            }));
        }
        bolts::plan_from(ctx, &bolt, c)
    }

    /// Every waterline of `pcts` (% of the height), in parallel; stops early with an error when
    /// `cancel` turns true.
    pub fn sweep(&self, pcts: &[f64], cancel: &(dyn Fn() -> bool + Sync)) -> Result<ExploreReport> {
        let start = Instant::now();
        let height = self.posed_height_mm();
        let got: Vec<Result<WaterlineVerdict>> = pcts
            .par_iter()
            .map(|&p| {
                if cancel() {
                    return Err(Error::Invalid("explore cancelled".into()));
                }
                let mut v = self.at(p / 100.0 * height)?;
                v.waterline_pct = p;
                Ok(v)
            })
            .collect();
        let waterlines = got.into_iter().collect::<Result<Vec<_>>>()?;
        Ok(ExploreReport {
            mesh: self.prep.path.display().to_string(),
            up: match self.opts.model.pose.orientation {
                crate::mesh::pose::Orientation::Up(u) => Some(unit(u)),
                _ => None,
            },
            posed_height_mm: height,
            intervals: intervals(&waterlines),
            waterlines,
            pixel_mm: self.opts.pixel_mm,
            bolt_pixel_mm: self.opts.pixel_mm.min(BOLT_PIXEL_MM),
            wall_ms: self.prepare_ms + start.elapsed().as_secs_f64() * 1e3,
        })
    }
}

/// `v` scaled to unit length (unchanged when zero).
fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if n > 0.0 { v.map(|x| x / n) } else { v }
}

/// What one loading's plan came to at one waterline.
enum Outcome {
    /// A design exists (boxed: a plan is large, the other outcomes small).
    Works(Box<Plan>),
    /// The request is well posed and has no design, explained.
    Fails(Infeasible),
    /// The strategy refused the pose (no pour channel fits, layers not stacked upward) or the
    /// solver failed: the message, kept as this waterline's reason rather than ending the sweep.
    Refused(String),
    /// Not tried: a simpler loading works (which one, for the reason text).
    NotTried(&'static str),
    /// The LP solvers failed on every retry ([`Error::Internal`]): buoyant's fault, reported as
    /// such (code `solver_error`), never as "infeasible".
    Internal(String),
}

impl Outcome {
    fn of(r: Result<std::result::Result<Plan, Infeasible>>) -> Outcome {
        match r {
            Ok(Ok(p)) => Outcome::Works(Box::new(p)),
            Ok(Err(w)) => Outcome::Fails(w),
            Err(e @ Error::Internal { .. }) => Outcome::Internal(e.to_string()),
            Err(e) => Outcome::Refused(e.to_string()),
        }
    }
    fn plan(&self) -> Option<&Plan> {
        match self {
            Outcome::Works(p) => Some(p),
            _ => None,
        }
    }
}

/// The verdict from the three loadings' outcomes.
fn verdict(
    h_mm: f64,
    height_mm: f64,
    min_mass_g: f64,
    solid_mass_g: f64,
    target_mass_g: f64,
    outcome: &[(LoadKind, Outcome)],
) -> WaterlineVerdict {
    let plan_of = |k: LoadKind| {
        outcome
            .iter()
            .find(|(kind, _)| *kind == k)
            .and_then(|(_, r)| r.plan())
    };
    let gm = |k: LoadKind| plan_of(k).map(|p| p.solution.gm_mm);
    let (gp, gb, gc) = (gm(LoadKind::None), gm(LoadKind::Bolts), gm(LoadKind::Cast));
    let why = |(kind, r): &(LoadKind, Outcome)| match r {
        Outcome::Works(_) => None,
        Outcome::NotTried(why) => Some((
            *kind,
            format!("not needed: {why}"),
            "not_needed".to_string(),
        )),
        Outcome::Refused(msg) => Some((*kind, msg.clone(), "refused".to_string())),
        Outcome::Internal(msg) => Some((*kind, msg.clone(), "solver_error".to_string())),
        Outcome::Fails(w) => {
            let process = match kind {
                LoadKind::Bolts => Process::Bolts,
                LoadKind::Cast => Process::Cast,
                _ => Process::Plywood,
            };
            Some((*kind, explain(w, process), code(w)))
        }
    };
    let whys: Vec<(LoadKind, String, String)> = outcome.iter().filter_map(why).collect();
    let text_of = |k: LoadKind| {
        whys.iter()
            .find(|(kind, _, _)| *kind == k)
            .map(|(_, t, _)| t.clone())
    };
    let code_of = |k: LoadKind| {
        whys.iter()
            .find(|(kind, _, _)| *kind == k)
            .map_or(String::new(), |(_, _, c)| c.clone())
    };
    let best = [gp, gb, gc].into_iter().flatten().reduce(f64::max);
    let load = [
        (LoadKind::None, gp),
        (LoadKind::Bolts, gb),
        (LoadKind::Cast, gc),
    ]
    .into_iter()
    .find(|(_, g)| g.is_some())
    .map(|(k, _)| k);
    let bolts = plan_of(LoadKind::Bolts).map(|p| &p.load.bolts);
    WaterlineVerdict {
        waterline_pct: h_mm / height_mm * 100.0,
        waterline_mm: h_mm,
        min_mass_g,
        solid_mass_g,
        target_mass_g,
        plywood: gp.is_some(),
        bolts: gb.is_some(),
        cast: gc.is_some(),
        gm_mm: best,
        reason: best.is_none().then(|| {
            whys.iter()
                .map(|(k, w, _)| format!("{}: {w}", load_label(*k)))
                .collect::<Vec<_>>()
                .join("; ")
        }),
        load,
        gm_plywood_mm: gp,
        gm_bolts_mm: gb,
        gm_cast_mm: gc,
        bolt_count: bolts.map_or(0, |b| b.len()),
        bolt_mass_g: bolts.map_or(0.0, |b| b.iter().map(|b| b.mass_g).sum()),
        cast_mass_g: plan_of(LoadKind::Cast).map_or(0.0, |p| p.load.cast_mass_g),
        reasons: Reasons {
            plywood: text_of(LoadKind::None),
            bolts: text_of(LoadKind::Bolts),
            cast: text_of(LoadKind::Cast),
            codes: [LoadKind::None, LoadKind::Bolts, LoadKind::Cast].map(code_of),
        },
    }
}

/// The short code of a reason: its serde tag.
fn code(w: &Infeasible) -> String {
    match w {
        Infeasible::TooHeavy { .. } => "too_heavy",
        Infeasible::TooLight { .. } => "too_light",
        Infeasible::CannotCenter { .. } => "cannot_center",
        Infeasible::Unstable { .. } => "unstable",
        Infeasible::NoRoom { .. } => "no_room",
    }
    .to_string()
}

/// How a loading is named in the text and the chart.
pub fn load_label(kind: LoadKind) -> &'static str {
    match kind {
        LoadKind::None | LoadKind::Auto => "plywood alone",
        LoadKind::Bolts => "bolts",
        LoadKind::Cast => "cast",
    }
}

/// The runs of consecutive waterlines where each loading works.
pub fn intervals(ws: &[WaterlineVerdict]) -> Intervals {
    let runs = |ok: &dyn Fn(&WaterlineVerdict) -> bool| {
        let mut out: Vec<[f64; 2]> = Vec::new();
        let mut open: Option<[f64; 2]> = None;
        for w in ws {
            if ok(w) {
                let r = open.get_or_insert([w.waterline_pct, w.waterline_pct]);
                r[1] = w.waterline_pct;
            } else if let Some(r) = open.take() {
                out.push(r);
            }
        }
        out.extend(open);
        out
    };
    Intervals {
        none: runs(&|w| w.plywood),
        bolts: runs(&|w| w.bolts),
        cast: runs(&|w| w.cast),
    }
}

impl ExploreReport {
    /// Readable lines: one row per waterline, then the intervals.
    pub fn render(&self) -> String {
        let mut s = format!(
            "{}: waterline sweep, {} mm pixels ({} mm for bolts), posed height {:.1} mm\n",
            self.mesh, self.pixel_mm, self.bolt_pixel_mm, self.posed_height_mm
        );
        s += "  waterline          target g   lightest g    solid g  plywood bolts cast   best GM mm  note\n";
        for w in &self.waterlines {
            let yes = |b: bool| if b { "yes" } else { "-" };
            let note = match (&w.reason, w.load) {
                (Some(_), _) => {
                    let c = &w.reasons.codes;
                    if c.iter().all(|x| x == &c[0]) {
                        c[0].replace('_', " ")
                    } else {
                        format!("plywood {}, bolts {}, cast {}", c[0], c[1], c[2]).replace('_', " ")
                    }
                }
                (None, Some(LoadKind::Bolts)) => {
                    format!("{} bolts, {:.0} g", w.bolt_count, w.bolt_mass_g)
                }
                (None, Some(LoadKind::Cast)) => format!("pour {:.0} g", w.cast_mass_g),
                _ => String::new(),
            };
            s += &format!(
                "  {:>5.1} % {:>7.1} mm {:>10.1} {:>12.1} {:>10.1}  {:<7} {:<5} {:<5} {:>10}  {}\n",
                w.waterline_pct,
                w.waterline_mm,
                w.target_mass_g,
                w.min_mass_g,
                w.solid_mass_g,
                yes(w.plywood),
                yes(w.bolts),
                yes(w.cast),
                w.gm_mm.map_or("-".into(), |g| format!("{g:.2}")),
                note
            );
        }
        let line = |name: &str, iv: &[[f64; 2]]| {
            let text = if iv.is_empty() {
                "nowhere in the sweep".to_string()
            } else {
                iv.iter()
                    .map(|[a, b]| format!("{a}-{b} %"))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            format!("  {name:<14} {text}\n")
        };
        s += "feasible waterlines:\n";
        s += &line("plywood alone", &self.intervals.none);
        s += &line("bolts", &self.intervals.bolts);
        s += &line("cast", &self.intervals.cast);
        s += &format!("sweep wall time {:.0} ms\n", self.wall_ms);
        s
    }
}

/// Sweep `pcts` for the pose in `opts`.
pub fn explore(path: &Path, opts: &ExploreOptions, pcts: &[f64]) -> Result<ExploreReport> {
    // The report's wall time counts the preparation too.
    Explorer::new(path, opts)?.sweep(pcts, &|| false)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweep_parses_and_lists_its_waterlines() {
        assert_eq!(Sweep::default().values().len(), 19);
        let s = Sweep::parse("10%..20%/2.5").unwrap();
        assert_eq!(s.values(), vec![10.0, 12.5, 15.0, 17.5, 20.0]);
        let s = Sweep::parse("0.1..0.3/0.1").unwrap();
        assert_eq!(s.values(), vec![0.1, 0.2, 0.3]);
        for bad in [
            "5..95", "a..b/1", "0..50/5", "50..40/5", "5..95/0", "5..95/-1",
        ] {
            let e = Sweep::parse(bad).unwrap_err().to_string();
            assert!(
                e.contains("--waterlines") && e.contains("5..95/5"),
                "{bad}: {e}"
            );
        }
        assert!(Sweep::parse("1..99/0.001").is_err());
    }

    fn at(pct: f64, plywood: bool, bolts: bool) -> WaterlineVerdict {
        WaterlineVerdict {
            waterline_pct: pct,
            waterline_mm: pct,
            min_mass_g: 0.0,
            solid_mass_g: 0.0,
            target_mass_g: 0.0,
            plywood,
            bolts,
            cast: false,
            gm_mm: None,
            reason: None,
            load: None,
            gm_plywood_mm: None,
            gm_bolts_mm: None,
            gm_cast_mm: None,
            bolt_count: 0,
            bolt_mass_g: 0.0,
            cast_mass_g: 0.0,
            reasons: Reasons::default(),
        }
    }

    #[test]
    fn intervals_are_the_runs_of_working_waterlines() {
        let ws = vec![
            at(5.0, false, true),
            at(10.0, true, true),
            at(15.0, true, false),
            at(20.0, false, false),
            at(25.0, true, true),
        ];
        let iv = intervals(&ws);
        assert_eq!(iv.none, vec![[10.0, 15.0], [25.0, 25.0]]);
        assert_eq!(iv.bolts, vec![[5.0, 10.0], [25.0, 25.0]]);
        assert!(iv.cast.is_empty());
    }
}
