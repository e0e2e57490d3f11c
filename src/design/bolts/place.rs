//! Stage 1 of bolt loading: choose the bolts with an LP over the candidates and aggregated wood,
//! exact when the relaxation is integral, else by bounded branch and bound or rounding.

use microlp::{ComparisonOp, OptimizationDirection, Problem, SolutionStatus, SolveOptions};
use rustc_hash::FxHashMap;

use crate::design::bolts::{BoltGeometry, Candidate};
use crate::design::load::{BoltSolver, DesignContext, MassSum};
use crate::physics::lp::{self, Infeasible, PointMass};
use crate::{Error, Result};

/// Target number of coarse wood cells in stage 1.
const STAGE1_WOOD_CELLS: usize = 1000;
/// Bolt candidates up to which a fractional relaxation goes to branch and bound.
const MILP_MAX_BOLTS: usize = 1500;
/// Branch-and-bound node budget (deterministic).
const MILP_NODES: u64 = 300;

/// The bolts chosen in stage 1 and how.
pub(super) struct Placement {
    pub(super) chosen: Vec<usize>,
    /// Fractional candidates left out, best first, to add back if the wood cannot absorb the rounding.
    pub(super) spare: Vec<usize>,
    pub(super) solver: BoltSolver,
}

/// Stage 1: choose the bolts.
pub(super) fn place(
    ctx: &DesignContext,
    g: &BoltGeometry,
    cands: &[Candidate],
) -> Result<std::result::Result<Placement, Infeasible>> {
    let wood = stage1_wood(ctx, g, cands);
    let scale = Scale::new(ctx);
    let tgt = ctx.target;
    let ms = scale.ms;
    let fx = scale.coords(wood.fixed.point());
    let rhs = [
        (tgt.mass_g - wood.fixed.mass_g) * ms,
        -fx[0] * fx[1],
        -fx[0] * fx[2],
    ];
    let stage1 = Stage1 {
        g,
        cands,
        wood,
        scale,
        rhs,
    };
    choose(ctx, &stage1)
}

/// The heaviest the object can be with these candidates (g): every bolt the mounting grid holds
/// and the wood left solid (the LP relaxation). It does not depend on the target.
pub(super) fn heaviest_g(
    ctx: &DesignContext,
    g: &BoltGeometry,
    cands: &[Candidate],
) -> Result<f64> {
    let wood = stage1_wood(ctx, g, cands);
    let fixed_g = wood.fixed.mass_g;
    let stage1 = Stage1 {
        g,
        cands,
        wood,
        scale: Scale::new(ctx),
        rhs: [0.0; 3],
    };
    heaviest_of(ctx, fixed_g, &|i, m, a| stage1.problem(i, m, a))
}

/// A stage-1 problem builder: (bolts integer, objective the mass, retry attempt).
type Build<'a> = dyn Fn(bool, bool, u64) -> (Problem, Vec<microlp::Variable>) + 'a;

/// Solve the stage-1 problem `build(integer, objective_mass, attempt)` for its bolt values
/// (`Ok(None)`: infeasible) and objective. microlp can hit a numerically singular basis (bolt
/// columns next to the wood of their own cells are nearly dependent): each retry nudges the costs
/// (see [`lp::jitter`]) for another pivot path, so the first try is the problem as built. A
/// failure on every try is `Err` with the solver's messages.
fn solve_stage1(
    build: &Build,
    objective_mass: bool,
) -> std::result::Result<Option<(Vec<f64>, f64)>, String> {
    let mut errors = Vec::new();
    for attempt in 0..STAGE1_ATTEMPTS {
        let (pr, bv) = build(false, objective_mass, attempt);
        if lp::forced_failure(attempt, lp::Backend::Simplex) {
            errors.push("forced failure (test)".to_string());
            continue;
        }
        match pr.solve() {
            Ok(out) => match out.into_solution() {
                Ok(s) => {
                    return Ok(Some((
                        bv.iter().map(|&b| s.var_value(b)).collect(),
                        s.objective(),
                    )));
                }
                Err(_) => errors.push("interrupted".to_string()),
            },
            Err(microlp::Error::Infeasible) => return Ok(None),
            Err(e) => errors.push(e.to_string()),
        }
    }
    Err(errors.join(", "))
}

/// [`heaviest_g`] from the problem builder of stage 1.
fn heaviest_of(ctx: &DesignContext, fixed_g: f64, build: &Build) -> Result<f64> {
    let objective = match solve_stage1(build, true) {
        Ok(Some((_, o))) => o,
        // Bounds 0..1 and no balance rows: never infeasible, so this is the solver's fault too.
        Ok(None) => return Err(lp::solver_failure("bolt mass bound LP", 0, "infeasible")),
        Err(e) => return Err(lp::solver_failure("bolt mass bound LP", 0, &e)),
    };
    // The objective is the fill mass in units of the target, on top of the fixed shell.
    Ok(fixed_g + objective * ctx.target.mass_g)
}

/// Tries of a stage-1 solve before it is a solver failure.
const STAGE1_ATTEMPTS: u64 = 6;
/// Scale of the balance rows per try (the first as built).
const ROW_SCALES: [f64; 6] = [1.0, 1.0, 10.0, 0.1, 100.0, 0.01];

/// Stage 1's wood: a variable per cell-layer a bolt may use, coarse cells for the rest.
struct Stage1Wood {
    /// Variable index of each (layer, cell) a bolt may use: its k layers and the floor under it.
    cell_var: FxHashMap<(usize, (i32, i32)), usize>,
    /// The wood of each such cell-layer.
    cell_mass: Vec<MassSum>,
    /// The rest of the wood, in coarse cells.
    coarse_mass: Vec<MassSum>,
    /// The fixed mass: the solid less every pixel (the shell).
    fixed: MassSum,
}

/// Aggregate the wood: cell-layer variables and coarse cells for the rest.
fn stage1_wood(ctx: &DesignContext, g: &BoltGeometry, cands: &[Candidate]) -> Stage1Wood {
    let pixels = ctx.grid.pixels();
    // Cell-layers a bolt may use: its k layers and the floor under it.
    let mut cell_var: FxHashMap<(usize, (i32, i32)), usize> = FxHashMap::default();
    let mut cell_list: Vec<(usize, (i32, i32))> = Vec::new();
    for c in cands {
        for j in c.layer.saturating_sub(1)..c.layer + g.k {
            cell_var.entry((j, c.cell)).or_insert_with(|| {
                cell_list.push((j, c.cell));
                cell_list.len() - 1
            });
        }
    }
    // Aggregate the wood: cell-layer variables and coarse cells for the rest.
    let mut cell_mass = vec![MassSum::default(); cell_list.len()];
    let free: usize = pixels.len();
    let m = ((free as f64 / STAGE1_WOOD_CELLS as f64).sqrt().ceil() as i32).max(1);
    let mut coarse: FxHashMap<(u32, i32, i32), usize> = FxHashMap::default();
    let mut coarse_mass: Vec<MassSum> = Vec::new();
    let mut fixed = MassSum::default();
    fixed.add(ctx.solid.mass_g, ctx.solid.centroid_mm);
    for px in pixels {
        fixed.add(-px.mass_g, px.centroid_mm);
        let cell = g.cell_of(px.col, px.row);
        if let Some(&v) = cell_var.get(&(px.layer as usize, cell)) {
            cell_mass[v].add(px.mass_g, px.centroid_mm);
        } else {
            let key = (px.layer, px.col.div_euclid(m), px.row.div_euclid(m));
            let v = *coarse.entry(key).or_insert_with(|| {
                coarse_mass.push(MassSum::default());
                coarse_mass.len() - 1
            });
            coarse_mass[v].add(px.mass_g, px.centroid_mm);
        }
    }
    Stage1Wood {
        cell_var,
        cell_mass,
        coarse_mass,
        fixed,
    }
}

/// Well-conditioned rows: masses in units of the target, lengths in units of the model size.
struct Scale {
    /// 1 / target mass (1/g).
    ms: f64,
    /// 1 / model size (1/mm).
    ls: f64,
    /// Origin of the lengths: the target centre at mid-height (mm).
    origin: [f64; 3],
}

impl Scale {
    fn new(ctx: &DesignContext) -> Scale {
        let pixels = ctx.grid.pixels();
        let tgt = ctx.target;
        let ms = 1.0 / tgt.mass_g.max(1e-12);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for px in pixels {
            for q in 0..3 {
                lo = lo.min(px.centroid_mm[q]);
                hi = hi.max(px.centroid_mm[q]);
            }
        }
        let ls = 1.0 / (hi - lo).max(1e-9);
        let origin = [tgt.center_xy_mm[0], tgt.center_xy_mm[1], 0.5 * (lo + hi)];
        Scale { ms, ls, origin }
    }

    /// Mass and centroid of `p` in the scaled units: `[mass, u, v, w]`.
    fn coords(&self, p: PointMass) -> [f64; 4] {
        let (ms, ls, origin) = (self.ms, self.ls, self.origin);
        [
            p.mass_g * ms,
            (p.centroid_mm[0] - origin[0]) * ls,
            (p.centroid_mm[1] - origin[1]) * ls,
            (p.centroid_mm[2] - origin[2]) * ls,
        ]
    }
}

/// Stage 1's problem data: the candidates, the aggregated wood and the scaled equality rows.
struct Stage1<'a> {
    g: &'a BoltGeometry,
    cands: &'a [Candidate],
    wood: Stage1Wood,
    scale: Scale,
    /// Right-hand sides of the mass and moment rows.
    rhs: [f64; 3],
}

impl Stage1<'_> {
    /// The LP (`integer`: bolts binary) balancing mass and centre; `objective_mass` instead asks
    /// for the heaviest fill, without the balance rows.
    fn problem(
        &self,
        integer: bool,
        objective_mass: bool,
        attempt: u64,
    ) -> (Problem, Vec<microlp::Variable>) {
        let dir = if objective_mass {
            OptimizationDirection::Maximize
        } else {
            OptimizationDirection::Minimize
        };
        let mut pr = Problem::new(dir);
        let mut rows = [Vec::new(), Vec::new(), Vec::new()];
        let mut column = 0;
        let mut add = |pr: &mut Problem, pm: PointMass, int: bool| {
            let c = self.scale.coords(pm);
            let obj = if objective_mass { c[0] } else { c[0] * c[3] };
            let obj = obj + lp::jitter(column, attempt);
            column += 1;
            let v = if int {
                pr.add_integer_var(obj, (0, 1))
            } else {
                pr.add_var(obj, (0.0, 1.0))
            };
            rows[0].push((v, c[0]));
            rows[1].push((v, c[0] * c[1]));
            rows[2].push((v, c[0] * c[2]));
            v
        };
        for w in &self.wood.coarse_mass {
            add(&mut pr, w.point(), false);
        }
        let wv: Vec<_> = self
            .wood
            .cell_mass
            .iter()
            .map(|w| add(&mut pr, w.point(), false))
            .collect();
        let bv: Vec<_> = self
            .cands
            .iter()
            .map(|c| add(&mut pr, c.net, integer))
            .collect();
        if !objective_mass {
            // Later retries also rescale the balance rows against the unit Eq. 11 rows: the
            // same LP, another pivot order and conditioning.
            let k = ROW_SCALES[attempt as usize % ROW_SCALES.len()];
            for (r, b) in rows.into_iter().zip(self.rhs) {
                let r: Vec<_> = r.into_iter().map(|(v, c)| (v, c * k)).collect();
                pr.add_constraint(r, ComparisonOp::Eq, b * k);
            }
        }
        // Eq. 11 with the mounting grid: the bolts covering a cell in a layer <= its wood.
        let mut cover: Vec<Vec<(microlp::Variable, f64)>> =
            vec![Vec::new(); self.wood.cell_mass.len()];
        for (c, &b) in self.cands.iter().zip(&bv) {
            for j in c.layer..c.layer + self.g.k {
                cover[self.wood.cell_var[&(j, c.cell)]].push((b, 1.0));
            }
            if c.layer > 0 {
                let floor = self.wood.cell_var[&(c.layer - 1, c.cell)];
                pr.add_constraint([(b, 1.0), (wv[floor], -1.0)], ComparisonOp::Le, 0.0);
            }
        }
        for (row, &w) in cover.into_iter().zip(&wv) {
            if !row.is_empty() {
                let mut row = row;
                row.push((w, -1.0));
                pr.add_constraint(row, ComparisonOp::Le, 0.0);
            }
        }
        (pr, bv)
    }
}

/// Solve stage 1: the relaxation, then branch and bound or rounding if it is fractional.
fn choose(
    ctx: &DesignContext,
    stage1: &Stage1,
) -> Result<std::result::Result<Placement, Infeasible>> {
    let cands = stage1.cands;
    let build = |integer: bool, objective_mass: bool, attempt: u64| {
        stage1.problem(integer, objective_mass, attempt)
    };
    let values = match solve_stage1(&build, false) {
        Ok(Some((values, _))) => values,
        Ok(None) => {
            return Ok(Err(explain_infeasible(
                ctx,
                stage1.wood.fixed.mass_g,
                &build,
            )?));
        }
        Err(e) => {
            // A numerical failure next to infeasibility: the mass bound (its own LP) proves a
            // request too light; anything else is the solver's fault, not a verdict.
            return match explain_infeasible(ctx, stage1.wood.fixed.mass_g, &build)? {
                why @ Infeasible::TooLight { .. } => Ok(Err(why)),
                _ => Err(Error::internal(
                    format!("bolt placement LP for {}", ctx.path.display()),
                    format!(
                        "every try failed numerically ({e}) over {} bolt candidates",
                        cands.len()
                    ),
                )),
            };
        }
    };
    let fractional: Vec<usize> = (0..cands.len())
        .filter(|&i| values[i] > 1e-6 && values[i] < 1.0 - 1e-6)
        .collect();
    if fractional.is_empty() {
        // An integral relaxation optimum is the MILP optimum.
        let chosen = (0..cands.len()).filter(|&i| values[i] > 0.5).collect();
        return Ok(Ok(Placement {
            chosen,
            spare: vec![],
            solver: BoltSolver::Milp,
        }));
    }
    if cands.len() <= MILP_MAX_BOLTS {
        let (milp, bv) = build(true, false, 0);
        let mut opts = SolveOptions::default();
        opts.node_limit = Some(MILP_NODES);
        if let Ok(microlp::SolveOutcome::Solution(s)) = milp.solve_with(opts) {
            let chosen = (0..cands.len())
                .filter(|&i| s.var_value(bv[i]) > 0.5)
                .collect();
            let solver = if s.status() == SolutionStatus::Optimal {
                BoltSolver::Milp
            } else {
                BoltSolver::MilpNodeLimit
            };
            return Ok(Ok(Placement {
                chosen,
                spare: vec![],
                solver,
            }));
        }
    }
    let (chosen, spare) = round_keeping_eq11(&values, cands, stage1.g.k);
    Ok(Ok(Placement {
        chosen,
        spare,
        solver: BoltSolver::LpRounded,
    }))
}

/// Round a relaxation at 0.5, from the largest value down, skipping a bolt that would share a
/// cell and layer with one already chosen (two bolts at exactly 0.5 in one Eq. 11 row would both
/// round up). Returns the chosen bolts and, best first, the fractional ones below 0.5.
fn round_keeping_eq11(values: &[f64], cands: &[Candidate], k: usize) -> (Vec<usize>, Vec<usize>) {
    let mut order: Vec<usize> = (0..cands.len()).collect();
    order.sort_by(|&a, &b| values[b].total_cmp(&values[a]).then(a.cmp(&b)));
    let mut used: FxHashMap<(usize, (i32, i32)), ()> = FxHashMap::default();
    let (mut chosen, mut spare) = (Vec::new(), Vec::new());
    for i in order {
        let c = &cands[i];
        if values[i] <= 1e-6 {
            break;
        }
        let free = (c.layer..c.layer + k).all(|j| !used.contains_key(&(j, c.cell)));
        if values[i] > 0.5 - 1e-9 && free {
            for j in c.layer..c.layer + k {
                used.insert((j, c.cell), ());
            }
            chosen.push(i);
        } else if values[i] < 0.5 {
            spare.push(i);
        }
    }
    (chosen, spare)
}

/// Why stage 1 has no solution: too heavy even with no bolt and every pixel cut, too light even
/// fully loaded, or the C_G cannot be centred; `fixed_g` is the shell's mass (the solid less every
/// pixel).
fn explain_infeasible(ctx: &DesignContext, fixed_g: f64, build: &Build) -> Result<Infeasible> {
    if fixed_g > ctx.target.mass_g {
        return Ok(Infeasible::TooHeavy {
            lightest_g: fixed_g,
            target_g: ctx.target.mass_g,
        });
    }
    let heaviest_g = heaviest_of(ctx, fixed_g, build)?;
    Ok(if heaviest_g < ctx.target.mass_g {
        Infeasible::TooLight {
            heaviest_g,
            target_g: ctx.target.mass_g,
        }
    } else {
        Infeasible::CannotCenter {
            target_g: ctx.target.mass_g,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::lp::tests::failing;

    /// x + y = 1 (or = 3, infeasible over 0..1), minimise x: the relaxation of a tiny stage 1.
    fn tiny(rhs: f64) -> impl Fn(bool, bool, u64) -> (Problem, Vec<microlp::Variable>) {
        move |_, _, attempt| {
            let mut pr = Problem::new(OptimizationDirection::Minimize);
            let x = pr.add_var(1.0 + lp::jitter(0, attempt), (0.0, 1.0));
            let y = pr.add_var(2.0 + lp::jitter(1, attempt), (0.0, 1.0));
            pr.add_constraint([(x, 1.0), (y, 1.0)], ComparisonOp::Eq, rhs);
            (pr, vec![x, y])
        }
    }

    #[test]
    fn a_singular_stage_1_is_retried_then_reported_not_taken_for_infeasible() {
        let clean = solve_stage1(&tiny(1.0), false).unwrap().unwrap();
        assert!(
            (clean.0[0] - 1.0).abs() < 1e-9 && clean.0[1].abs() < 1e-9,
            "{clean:?}"
        );
        // Failing pivot paths: the last try (costs nudged) solves the same.
        let again = failing(STAGE1_ATTEMPTS - 1, || solve_stage1(&tiny(1.0), false));
        let again = again.unwrap().unwrap();
        assert!((again.0[0] - clean.0[0]).abs() < 1e-9, "{again:?}");
        // Every try failing: the solver's messages, not a verdict.
        let e = failing(STAGE1_ATTEMPTS, || solve_stage1(&tiny(1.0), false)).unwrap_err();
        assert!(e.contains("forced failure"), "{e}");
        // A truly infeasible stage 1 is still infeasible after a failed try.
        assert!(
            failing(1, || solve_stage1(&tiny(3.0), false))
                .unwrap()
                .is_none()
        );
    }

    #[test]
    fn rounding_keeps_eq_11() {
        let at = |layer: usize, cell: (i32, i32)| Candidate {
            layer,
            cell,
            net: PointMass::default(),
        };
        // k = 4: bolts 0 and 1 share cell (0, 0) on layers 2-4; bolt 2 is elsewhere.
        let cands = [at(0, (0, 0)), at(2, (0, 0)), at(0, (1, 0)), at(6, (0, 0))];
        let (chosen, spare) = round_keeping_eq11(&[0.5, 0.5, 0.9, 0.3], &cands, 4);
        assert_eq!(
            chosen,
            vec![2, 0],
            "one of the two tied bolts, the larger value first"
        );
        assert_eq!(spare, vec![3]);
        let (chosen, _) = round_keeping_eq11(&[0.2, 0.7, 0.0, 1.0], &cands, 4);
        assert_eq!(chosen, vec![3, 1], "layers 2-5 and 6-9 do not collide");
    }
}
