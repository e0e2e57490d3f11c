//! Loading plywood designs with dense material (paper Sec. 8): what a loaded design places, and the
//! plan a loading strategy hands back to `design` (which pixels go, extra holes, fixed masses).
//!
//! Strategies live in [`crate::design::bolts`] (embedded steel bolts, Sec. 8.1) and [`crate::design::cast`] (cast
//! pockets with an integrated mold, Sec. 8.2). Both build on [`DesignContext`], the shared state of
//! one design request: slices, watertight regions, pixels, the solid and the target.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::design::pixels::{FillGrid, LayerExtra};
use crate::design::regions::Regions;
use crate::design::slice::Slices;
use crate::physics::lp::{self, FillProblem, FillSolution, FillVar, Infeasible, PointMass, Target};
use crate::util::geom2d::MultiPolygon;
use crate::{Error, Result};

/// Which loading a design uses (`--load`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum LoadKind {
    /// Hollowing only.
    #[default]
    None,
    /// Embedded steel bolts.
    Bolts,
    /// Material cast into a pocket with an integrated mold.
    Cast,
    /// The first feasible of none, bolts, cast (only as a request, never in a design).
    Auto,
}

/// How the bolt placement was solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BoltSolver {
    /// Exact mixed-integer solve (branch and bound) to optimality, or an integral LP optimum.
    Milp,
    /// The best integer solution branch and bound found within its node budget (not proven optimal).
    MilpNodeLimit,
    /// LP relaxation rounded at 0.5 (the paper's method), used when the MILP is too big or its
    /// node budget ran out.
    LpRounded,
}

/// One embedded bolt.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoltPlacement {
    /// Bottom layer of the bolt (its head sits there).
    pub layer_start: usize,
    /// Number of layers it spans, k = ceil(d_z / T_slice).
    pub layers: usize,
    /// Axis position in the layer frame (mm).
    pub center_uv_mm: [f64; 2],
    /// Centre of mass of the bolt (mm, posed frame).
    pub center_mm: [f64; 3],
    /// Mass of the bolt (g).
    pub mass_g: f64,
}

/// Everything a loaded design adds beyond its wood, as written to `design.json`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LoadReport {
    /// Which loading was used.
    pub load: LoadKind,
    /// Bolt profile name, when bolts are used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bolt: Option<String>,
    /// How the bolt placement was solved, when bolts are used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bolt_solver: Option<BoltSolver>,
    /// The placed bolts.
    #[serde(default)]
    pub bolts: Vec<BoltPlacement>,
    /// Casting material name, when casting is used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cast: Option<String>,
    /// Casting material density (g/cm3).
    #[serde(default)]
    pub cast_density_g_cm3: f64,
    /// Volume of material to pour, pour channel included (mm3).
    #[serde(default)]
    pub cast_volume_mm3: f64,
    /// Mass of the poured material (g).
    #[serde(default)]
    pub cast_mass_g: f64,
    /// Centre of mass of the poured material (mm, posed frame).
    #[serde(default)]
    pub cast_centroid_mm: [f64; 3],
    /// Mold iterations until casting and mold agreed (0 without casting).
    #[serde(default)]
    pub mold_iterations: usize,
}

impl LoadReport {
    /// Total mass (g) and centre of mass (mm, posed frame) of the bolts and the cast material.
    pub fn dense_mass(&self) -> PointMass {
        let mut acc = MassSum::default();
        for b in &self.bolts {
            acc.add(b.mass_g, b.center_mm);
        }
        acc.add(self.cast_mass_g, self.cast_centroid_mm);
        acc.point()
    }
}

/// A running sum of masses and first moments.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MassSum {
    /// Total mass (g).
    pub mass_g: f64,
    /// First moment (g mm).
    pub moment_g_mm: [f64; 3],
}

impl MassSum {
    /// Add `mass_g` at `at_mm` (negative masses subtract).
    pub fn add(&mut self, mass_g: f64, at_mm: [f64; 3]) {
        self.mass_g += mass_g;
        for k in 0..3 {
            self.moment_g_mm[k] += mass_g * at_mm[k];
        }
    }
    /// The sum as a point mass (centroid at the origin for zero mass).
    pub fn point(&self) -> PointMass {
        PointMass {
            mass_g: self.mass_g,
            centroid_mm: if self.mass_g != 0.0 {
                self.moment_g_mm.map(|m| m / self.mass_g)
            } else {
                [0.0; 3]
            },
        }
    }
}

/// Removed pixels per layer, as `(col, row)`.
pub type Removed = Vec<Vec<(i32, i32)>>;

/// What a pixel of `C_i` is while a loading strategy builds its problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelState {
    /// A fill variable: the LP decides wood or void.
    Free,
    /// Fixed wood (a mounting grid, a mold wall).
    Wood,
    /// Fixed void: cut away (a bolt hole's block is handled by `holes`; cast cells are cut).
    Void,
}

/// The state shared by every loading strategy for one design request.
pub struct DesignContext<'a> {
    /// Mesh file, for messages.
    pub path: &'a Path,
    /// Mid-plane sections.
    pub slices: &'a Slices,
    /// Watertight regions (Eq. 10).
    pub regions: &'a Regions,
    /// Pixels of every C_i.
    pub grid: &'a FillGrid,
    /// The solid sliced object in plywood (g, mm).
    pub solid: PointMass,
    /// What the design must achieve.
    pub target: Target,
    /// Plywood density (g/cm3).
    pub wood_density_g_cm3: f64,
    /// Layer thickness (mm).
    pub thickness_mm: f64,
    /// T_wall (mm).
    pub wall_mm: f64,
    /// T_overlap (mm).
    pub overlap_mm: f64,
    /// Polled between solves: `true` stops the design with [`Error::Cancelled`].
    pub cancel: &'a (dyn Fn() -> bool + Sync),
}

/// The `cancel` of a design nobody can cancel.
pub fn never() -> bool {
    false
}

impl DesignContext<'_> {
    /// `Err(Cancelled)` once the caller asked to stop.
    pub fn check_cancel(&self) -> Result<()> {
        if (self.cancel)() {
            Err(Error::Cancelled("design"))
        } else {
            Ok(())
        }
    }
}

/// What a strategy decided: the pixels to remove and what else to cut and count.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Removed pixels per layer, `(col, row)`.
    pub removed: Removed,
    /// Extra holes and kept wood per layer (empty: none).
    pub extra: Vec<LayerExtra>,
    /// Cast material per layer, in the layer frame (empty: none).
    pub cast: Vec<MultiPolygon>,
    /// The loading placed.
    pub load: LoadReport,
    /// The final LP solution (over the wood that stayed free).
    pub solution: FillSolution,
}

impl DesignContext<'_> {
    /// The wood LP with pixels in `state` (one per pixel of the grid): `Free` ones are the
    /// variables, `Wood` ones fixed wood, `Void` ones cut; `dense` is added to the fixed mass.
    /// Returns the problem and, per variable, its pixel index.
    pub fn wood_problem(
        &self,
        state: &[PixelState],
        dense: PointMass,
    ) -> (FillProblem, Vec<usize>) {
        let mut fixed = MassSum::default();
        fixed.add(self.solid.mass_g, self.solid.centroid_mm);
        fixed.add(dense.mass_g, dense.centroid_mm);
        let mut vars = Vec::new();
        let mut index = Vec::new();
        for (i, (p, s)) in self.grid.pixels().iter().zip(state).enumerate() {
            match s {
                PixelState::Free => {
                    fixed.add(-p.mass_g, p.centroid_mm);
                    vars.push(FillVar {
                        mass_g: p.mass_g,
                        centroid_mm: p.centroid_mm,
                    });
                    index.push(i);
                }
                PixelState::Void => fixed.add(-p.mass_g, p.centroid_mm),
                PixelState::Wood => {}
            }
        }
        let problem = FillProblem {
            vars,
            fixed: fixed.point(),
            target: self.target,
            extra: vec![],
        };
        (problem, index)
    }

    /// Solve the wood LP of `state` and `dense`; on success the removed pixels per layer (fixed
    /// voids and free pixels rounded away) and the solution.
    pub fn solve_wood(
        &self,
        state: &[PixelState],
        dense: PointMass,
    ) -> Result<std::result::Result<(Removed, FillSolution), Infeasible>> {
        let (problem, index) = self.wood_problem(state, dense);
        let sol = match lp::solve(&problem)? {
            Ok(s) => s,
            Err(why) => return Ok(Err(why)),
        };
        let keep = lp::round(&sol.values);
        let mut removed: Removed = vec![Vec::new(); self.slices.len()];
        let pixels = self.grid.pixels();
        for (i, s) in state.iter().enumerate() {
            if *s == PixelState::Void {
                let p = &pixels[i];
                removed[p.layer as usize].push((p.col, p.row));
            }
        }
        for (&i, k) in index.iter().zip(&keep) {
            if !*k {
                let p = &pixels[i];
                removed[p.layer as usize].push((p.col, p.row));
            }
        }
        Ok(Ok((removed, sol)))
    }

    /// The plan without loading: every pixel free.
    pub fn hollow_only(&self) -> Result<std::result::Result<Plan, Infeasible>> {
        let state = vec![PixelState::Free; self.grid.len()];
        Ok(self
            .solve_wood(&state, PointMass::default())?
            .map(|(removed, solution)| Plan {
                removed,
                extra: vec![],
                cast: vec![],
                load: LoadReport::default(),
                solution,
            }))
    }
}
