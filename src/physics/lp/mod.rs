//! The buoyancy LP (paper Eqs. 4-8): which fill variables to keep so the object floats as asked.
//!
//! Variables 0 <= v_i <= 1 scale fill elements of mass m_i at centroid c_i (pixels of wood, later
//! bolts or cast material). Constraints: total mass = displaced mass (Eq. 5), x_G = x_B and
//! y_G = y_B (Eq. 6 for vertical gravity). Objective: maximise z_M - z_G, i.e. minimise the
//! first moment sum(m_i z_i v_i) since the mass is fixed. Eq. 7 (z_M > z_G) is checked on the result.
//!
//! Solving: with three equality rows, a vertex optimum keeps the elements below a plane
//! z < a + b x + c y and has at most three fractional variables. Large problems are solved at
//! several resolutions (as Spin-It does): an interior-point solve (clarabel) over coarse cells gives
//! the plane from its duals; each finer level re-solves only the cells in a band around the current
//! plane, the rest fixed by it; finally an exact simplex (microlp) over the elements nearest the plane
//! gives the vertex solution, and the plane through its fractional elements certifies every fixed
//! element (each on its side), else the band grows. Small problems go straight to the simplex. Both
//! solvers are pure Rust (good_lp without default features). The multi-resolution path is in
//! `band`.

mod band;

use std::time::Instant;

use good_lp::ResolutionError;
use good_lp::solvers::clarabel::clarabel;
use good_lp::solvers::microlp::microlp;
use good_lp::{Expression, ProblemVariables, Solution, SolverModel, variable};
use rustc_hash::FxHashMap;
use serde::Serialize;

use crate::{Error, Result};

/// One fill element: a pixel, voxel, bolt or cast cell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FillVar {
    /// Mass when kept (g).
    pub mass_g: f64,
    /// Centroid (mm, posed frame).
    pub centroid_mm: [f64; 3],
}

/// A mass at a point, e.g. the fixed shell.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PointMass {
    /// Mass (g).
    pub mass_g: f64,
    /// Centroid (mm).
    pub centroid_mm: [f64; 3],
}

/// What the design must achieve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Target {
    /// Total mass = displaced fluid mass (g).
    pub mass_g: f64,
    /// x and y of the centre of buoyancy (mm): C_G must lie on the vertical through it.
    pub center_xy_mm: [f64; 2],
    /// Metacentre height z_M (mm).
    pub metacenter_z_mm: f64,
}

/// An extra linear row over the fill variables: sum(coef * v) <= rhs (e.g. bolt collisions, Eq. 11).
#[derive(Debug, Clone, PartialEq)]
pub struct ExtraRow {
    /// (variable index, coefficient).
    pub terms: Vec<(usize, f64)>,
    /// Right-hand side.
    pub rhs: f64,
}

/// The LP to solve.
#[derive(Debug, Clone)]
pub struct FillProblem {
    /// The fill elements.
    pub vars: Vec<FillVar>,
    /// Mass that is always there (the shell, fixed parts).
    pub fixed: PointMass,
    /// The target.
    pub target: Target,
    /// Extra rows; with any, the problem is solved directly by the simplex (no band reduction).
    pub extra: Vec<ExtraRow>,
}

impl FillProblem {
    /// The problem for a solid of `solid` mass and centroid whose fill elements `vars` may be
    /// removed: the fixed part is the solid minus every element.
    pub fn from_solid(solid: PointMass, vars: Vec<FillVar>, target: Target) -> FillProblem {
        let fill: f64 = vars.iter().map(|v| v.mass_g).sum();
        let mut moment = [0.0; 3];
        for v in &vars {
            for k in 0..3 {
                moment[k] += v.mass_g * v.centroid_mm[k];
            }
        }
        let mass_g = solid.mass_g - fill;
        let centroid_mm =
            [0, 1, 2].map(|k| (solid.mass_g * solid.centroid_mm[k] - moment[k]) / mass_g);
        FillProblem {
            vars,
            fixed: PointMass {
                mass_g,
                centroid_mm,
            },
            target,
            extra: vec![],
        }
    }
}

/// Which path solved the LP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Strategy {
    /// One simplex solve over every variable.
    Direct,
    /// Coarse interior-point solve, then an exact simplex over the band near the optimal plane.
    CoarseThenBand,
}

/// The LP's answer.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FillSolution {
    /// v_i in [0, 1] per variable.
    pub values: Vec<f64>,
    /// Variables strictly between 0 and 1 (1e-6 tolerance).
    pub fractional: usize,
    /// Variables in the exact (simplex) solve.
    pub exact_vars: usize,
    /// Which path solved it.
    pub strategy: Strategy,
    /// Band widenings needed before the plane certified every fixed variable.
    pub band_rounds: usize,
    /// Wall time of the solve (ms).
    pub solve_ms: f64,
    /// GM = z_M - z_G of the LP optimum before rounding (mm): the best this problem allows.
    pub gm_mm: f64,
}

/// Why there is no design.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum Infeasible {
    /// Even with every fill element removed it is heavier than the displaced fluid.
    TooHeavy {
        /// Lightest possible mass (g).
        lightest_g: f64,
        /// Target (g).
        target_g: f64,
    },
    /// Even solid it is lighter than the displaced fluid.
    TooLight {
        /// Heaviest possible mass (g).
        heaviest_g: f64,
        /// Target (g).
        target_g: f64,
    },
    /// The mass can be met but the centre of gravity cannot be put under the centre of buoyancy.
    CannotCenter {
        /// Target mass (g).
        target_g: f64,
    },
    /// The best design has its centre of gravity above the metacentre.
    Unstable {
        /// Best GM = z_M - z_G (mm), not positive.
        best_gm_mm: f64,
    },
    /// The loading does not fit in the object at all.
    NoRoom {
        /// What does not fit, and why.
        what: String,
    },
}

/// Tolerance for calling a value fractional.
const FRAC_EPS: f64 = 1e-6;
/// Problems up to this size go straight to the simplex.
const DIRECT_MAX: usize = 4000;

/// Solve the LP; `Ok(Err(..))` is a well-posed request with no solution, explained.
pub fn solve(p: &FillProblem) -> Result<std::result::Result<FillSolution, Infeasible>> {
    let start = Instant::now();
    let total: f64 = p.vars.iter().map(|v| v.mass_g).sum();
    let lightest = p.fixed.mass_g;
    let heaviest = lightest + total;
    let target = p.target.mass_g;
    let tol = 1e-9 * target.abs().max(1.0);
    if lightest > target + tol {
        return Ok(Err(Infeasible::TooHeavy {
            lightest_g: lightest,
            target_g: target,
        }));
    }
    if heaviest < target - tol {
        return Ok(Err(Infeasible::TooLight {
            heaviest_g: heaviest,
            target_g: target,
        }));
    }
    let frame = Frame::new(p);
    let all: Vec<usize> = (0..p.vars.len()).collect();
    let (values, exact_vars, strategy, rounds) =
        if p.vars.len() <= DIRECT_MAX || !p.extra.is_empty() {
            match simplex(p, &frame, &all, &vec![0.0; p.vars.len()])? {
                Some(v) => (v, p.vars.len(), Strategy::Direct, 0),
                None => return Ok(Err(Infeasible::CannotCenter { target_g: target })),
            }
        } else {
            match p.coarse_then_band(&frame)? {
                Some(r) => r,
                None => return Ok(Err(Infeasible::CannotCenter { target_g: target })),
            }
        };
    let fractional = values
        .iter()
        .filter(|&&v| v > FRAC_EPS && v < 1.0 - FRAC_EPS)
        .count();
    let (_, g) = mass_properties(p, &values);
    let gm = p.target.metacenter_z_mm - g[2];
    if gm <= 0.0 {
        return Ok(Err(Infeasible::Unstable { best_gm_mm: gm }));
    }
    let sol = FillSolution {
        values,
        fractional,
        exact_vars,
        strategy,
        band_rounds: rounds,
        solve_ms: start.elapsed().as_secs_f64() * 1e3,
        gm_mm: gm,
    };
    Ok(Ok(sol))
}

/// Total mass (g) and centre of gravity (mm) of the fixed mass plus the fill at `values`.
pub fn mass_properties(p: &FillProblem, values: &[f64]) -> (f64, [f64; 3]) {
    let mut m = p.fixed.mass_g;
    let mut s = [
        p.fixed.mass_g * p.fixed.centroid_mm[0],
        p.fixed.mass_g * p.fixed.centroid_mm[1],
        p.fixed.mass_g * p.fixed.centroid_mm[2],
    ];
    for (v, x) in p.vars.iter().zip(values) {
        let w = v.mass_g * x;
        m += w;
        for k in 0..3 {
            s[k] += w * v.centroid_mm[k];
        }
    }
    if m == 0.0 {
        return (0.0, p.fixed.centroid_mm);
    }
    (m, [s[0] / m, s[1] / m, s[2] / m])
}

/// Coordinates centred on the target and scaled, so the rows are well conditioned.
struct Frame {
    origin: [f64; 3],
    scale: f64,
    mass_scale: f64,
}

impl Frame {
    fn new(p: &FillProblem) -> Frame {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for v in &p.vars {
            for k in 0..3 {
                lo[k] = lo[k].min(v.centroid_mm[k]);
                hi[k] = hi[k].max(v.centroid_mm[k]);
            }
        }
        let span = (0..3).map(|k| hi[k] - lo[k]).fold(1e-9, f64::max);
        Frame {
            origin: [
                p.target.center_xy_mm[0],
                p.target.center_xy_mm[1],
                0.5 * (lo[2] + hi[2]),
            ],
            scale: 1.0 / span,
            mass_scale: 1.0 / p.target.mass_g.max(1e-12),
        }
    }
    /// (mass, x, y, z) of an element in the LP's units.
    fn coords(&self, v: &FillVar) -> [f64; 4] {
        let c = v.centroid_mm;
        [
            v.mass_g * self.mass_scale,
            (c[0] - self.origin[0]) * self.scale,
            (c[1] - self.origin[1]) * self.scale,
            (c[2] - self.origin[2]) * self.scale,
        ]
    }
    /// Right-hand sides of the three rows: what the fill must contribute.
    fn rhs(&self, p: &FillProblem) -> [f64; 3] {
        let m = (p.target.mass_g - p.fixed.mass_g) * self.mass_scale;
        let fm = p.fixed.mass_g * self.mass_scale;
        [
            m,
            -fm * (p.fixed.centroid_mm[0] - self.origin[0]) * self.scale,
            -fm * (p.fixed.centroid_mm[1] - self.origin[1]) * self.scale,
        ]
    }
}

/// Exact simplex over `free` variables; every other variable is held at `base[i]`.
fn simplex(p: &FillProblem, f: &Frame, free: &[usize], base: &[f64]) -> Result<Option<Vec<f64>>> {
    let mut rhs = f.rhs(p);
    let is_free = {
        let mut v = vec![false; p.vars.len()];
        for &i in free {
            v[i] = true;
        }
        v
    };
    for (i, v) in p.vars.iter().enumerate() {
        if !is_free[i] && base[i] != 0.0 {
            let c = f.coords(v);
            rhs[0] -= c[0] * base[i];
            rhs[1] -= c[0] * c[1] * base[i];
            rhs[2] -= c[0] * c[2] * base[i];
        }
    }
    // microlp can hit a numerically singular basis on degenerate problems (the casting LP has
    // wood and cast columns at the same pixels). Retrying with every cost nudged by at most
    // 1e-9 x attempt (absolute, in the LP's scaled units: about 1e-5 to 1e-3 of a cost; it moves z_G
    // by ~0.01 mm at most), deterministically, takes another pivot path. The first try is the
    // unperturbed problem, so whatever solved before solves the same. When every pivot path fails,
    // the interior-point backend (no basis to go singular) solves the same rows: a solution that is
    // not a vertex is still a valid fill, and its verdict is never "infeasible" by accident.
    let mut errors = Vec::new();
    for attempt in 0..SIMPLEX_ATTEMPTS {
        match solve_rows(p, f, free, base, rhs, attempt, Backend::Simplex) {
            Ok(v) => return Ok(Some(v)),
            Err(ResolutionError::Infeasible) => return Ok(None),
            Err(e) => errors.push(e.to_string()),
        }
    }
    match solve_rows(p, f, free, base, rhs, 0, Backend::InteriorPoint) {
        Ok(v) => Ok(Some(v)),
        Err(ResolutionError::Infeasible) => Ok(None),
        Err(e) => Err(solver_failure(
            "fill LP",
            free.len(),
            &format!("microlp: {}; clarabel: {e}", errors.join(", ")),
        )),
    }
}

/// Simplex tries (the first unperturbed, the rest with [`jitter`]) before the interior-point one.
pub const SIMPLEX_ATTEMPTS: u64 = 4;

/// The error for an LP that every backend and perturbation failed on numerically: buoyant's
/// fault, never a verdict on the request.
pub fn solver_failure(what: &str, vars: usize, errors: &str) -> Error {
    Error::internal(
        format!("{what} over {vars} variables"),
        format!("every LP backend failed numerically ({errors})"),
    )
}

/// Which good_lp backend solves the rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Backend {
    /// microlp: an exact vertex (at most three fractional values).
    Simplex,
    /// clarabel: interior point, the fallback when every simplex pivot path fails.
    InteriorPoint,
}

/// One solve of [`simplex`]'s problem on `backend`, the costs perturbed by `attempt` (0: none).
fn solve_rows(
    p: &FillProblem,
    f: &Frame,
    free: &[usize],
    base: &[f64],
    rhs: [f64; 3],
    attempt: u64,
    backend: Backend,
) -> std::result::Result<Vec<f64>, ResolutionError> {
    if forced_failure(attempt, backend) {
        return Err(ResolutionError::Str("forced failure (test)".into()));
    }
    match backend {
        Backend::Simplex => solve_with(p, f, free, base, rhs, attempt, microlp),
        Backend::InteriorPoint => solve_with(p, f, free, base, rhs, attempt, clarabel),
    }
}

/// Whether a unit test asked this attempt to fail as a singular basis would (never outside tests).
#[cfg(not(test))]
pub(crate) fn forced_failure(_attempt: u64, _backend: Backend) -> bool {
    false
}

/// Whether a unit test asked this attempt to fail: `tests::FORCE_FAIL` counts the simplex tries
/// to fail, over 100 the interior-point one too.
#[cfg(test)]
pub(crate) fn forced_failure(attempt: u64, backend: Backend) -> bool {
    let n = tests::FORCE_FAIL.with(|c| c.get());
    match backend {
        Backend::Simplex => n > attempt,
        Backend::InteriorPoint => n > 100,
    }
}

/// [`solve_rows`] on the good_lp solver `solver`.
fn solve_with<S: good_lp::Solver>(
    p: &FillProblem,
    f: &Frame,
    free: &[usize],
    base: &[f64],
    rhs: [f64; 3],
    attempt: u64,
    solver: S,
) -> std::result::Result<Vec<f64>, ResolutionError>
where
    S::Model: SolverModel<Error = ResolutionError>,
{
    let mut vars = ProblemVariables::new();
    let xs: Vec<_> = free
        .iter()
        .map(|_| vars.add(variable().min(0.0).max(1.0)))
        .collect();
    let mut obj = Expression::default();
    let mut rows = [
        Expression::default(),
        Expression::default(),
        Expression::default(),
    ];
    for (j, &i) in free.iter().enumerate() {
        let c = f.coords(&p.vars[i]);
        obj.add_mul(c[0] * c[3] + jitter(j, attempt), xs[j]);
        rows[0].add_mul(c[0], xs[j]);
        rows[1].add_mul(c[0] * c[1], xs[j]);
        rows[2].add_mul(c[0] * c[2], xs[j]);
    }
    let [r0, r1, r2] = rows;
    let mut model = vars.minimise(obj).using(solver);
    model.add_constraint(r0.eq(rhs[0]));
    model.add_constraint(r1.eq(rhs[1]));
    model.add_constraint(r2.eq(rhs[2]));
    let slot: FxHashMap<usize, usize> = free.iter().enumerate().map(|(j, &i)| (i, j)).collect();
    for row in &p.extra {
        let mut e = Expression::default();
        let mut rhs = row.rhs;
        for &(i, c) in &row.terms {
            match slot.get(&i) {
                Some(&j) => e.add_mul(c, xs[j]),
                None => rhs -= c * base[i],
            }
        }
        model.add_constraint(e.leq(rhs));
    }
    let s = model.solve()?;
    let mut out = base.to_vec();
    for (j, &i) in free.iter().enumerate() {
        out[i] = s.value(xs[j]).clamp(0.0, 1.0);
    }
    Ok(out)
}

/// A deterministic cost nudge of about 1e-9 for column `j` on retry `attempt` (0 on the first try).
pub fn jitter(j: usize, attempt: u64) -> f64 {
    if attempt == 0 {
        return 0.0;
    }
    let mut h = (j as u64 ^ (attempt << 32)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    h ^= h >> 29;
    (h % 1000) as f64 * 1e-12 * attempt as f64
}

/// Round each value at 0.5 (Eq. 11 survives: at most one of a set summing to <= 1 exceeds 0.5).
pub fn round(values: &[f64]) -> Vec<bool> {
    values.iter().map(|&v| v > 0.5).collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    thread_local! {
        /// Simplex tries [`solve_rows`] fails on purpose in this thread (over 100: every backend).
        pub(crate) static FORCE_FAIL: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
    }

    /// Runs `f` with the first `n` solver tries failing numerically, then resets.
    pub(crate) fn failing<T>(n: u64, f: impl FnOnce() -> T) -> T {
        FORCE_FAIL.with(|c| c.set(n));
        let out = f();
        FORCE_FAIL.with(|c| c.set(0));
        out
    }

    #[test]
    fn a_numerical_failure_is_retried_and_then_an_internal_error() {
        let p = cube_problem(6, 0.3, 0.0);
        let clean = solve(&p).unwrap().unwrap();
        // Two singular pivot paths: the perturbed third try solves it, a vertex as before.
        let s = failing(2, || solve(&p)).unwrap().unwrap();
        check(&p, &s);
        assert!(
            (s.gm_mm - clean.gm_mm).abs() < 1e-3,
            "{} vs {}",
            s.gm_mm,
            clean.gm_mm
        );
        // Every simplex try failing: the interior-point backend gives the same optimum.
        let s = failing(SIMPLEX_ATTEMPTS, || solve(&p)).unwrap().unwrap();
        assert!(
            (s.gm_mm - clean.gm_mm).abs() < 1e-3,
            "{} vs {}",
            s.gm_mm,
            clean.gm_mm
        );
        // Every backend failing: an internal error asking for a report, never a verdict.
        let e = failing(1000, || solve(&p)).unwrap_err();
        assert!(matches!(e, Error::Internal { .. }), "{e}");
        let text = e.to_string();
        assert!(
            text.contains("please report") && text.contains("forced failure"),
            "{text}"
        );
        // An infeasible request stays a verdict when the solver works.
        let mut q = cube_problem(4, 0.5, 40.0);
        q.target.center_xy_mm[0] = 40.0;
        assert!(matches!(
            failing(2, || solve(&q)).unwrap(),
            Err(Infeasible::CannotCenter { .. })
        ));
    }

    /// A cube of unit pixels; target mass fraction `frac` of the fill, centred.
    pub(crate) fn cube_problem(n: usize, frac: f64, dx: f64) -> FillProblem {
        let mut vars = Vec::new();
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    vars.push(FillVar {
                        mass_g: 1.0,
                        centroid_mm: [i as f64, j as f64, k as f64],
                    });
                }
            }
        }
        let c = (n as f64 - 1.0) / 2.0;
        FillProblem {
            vars,
            fixed: PointMass {
                mass_g: 10.0,
                centroid_mm: [c, c, c],
            },
            target: Target {
                mass_g: 10.0 + frac * (n * n * n) as f64,
                center_xy_mm: [c + dx, c],
                metacenter_z_mm: 1e6,
            },
            extra: vec![],
        }
    }

    pub(crate) fn check(p: &FillProblem, s: &FillSolution) {
        let (m, g) = mass_properties(p, &s.values);
        assert!(
            (m - p.target.mass_g).abs() < 1e-6 * m,
            "mass {m} vs {}",
            p.target.mass_g
        );
        assert!((g[0] - p.target.center_xy_mm[0]).abs() < 1e-6, "x {g:?}");
        assert!((g[1] - p.target.center_xy_mm[1]).abs() < 1e-6, "y {g:?}");
        assert!(s.fractional <= 3, "{} fractional", s.fractional);
    }

    #[test]
    fn direct_fills_the_bottom() {
        let p = cube_problem(10, 0.3, 0.0);
        let s = solve(&p).unwrap().unwrap();
        assert_eq!(s.strategy, Strategy::Direct);
        check(&p, &s);
        // The lowest three layers are full, the rest empty.
        for (v, x) in p.vars.iter().zip(&s.values) {
            assert_eq!(*x > 0.5, v.centroid_mm[2] < 2.5, "{v:?} {x}");
        }
    }

    #[test]
    fn infeasible_cases_are_named() {
        let mut p = cube_problem(4, 0.5, 0.0);
        p.target.mass_g = 5.0;
        assert!(matches!(
            solve(&p).unwrap(),
            Err(Infeasible::TooHeavy { .. })
        ));
        p.target.mass_g = 1000.0;
        assert!(matches!(
            solve(&p).unwrap(),
            Err(Infeasible::TooLight { .. })
        ));
        let mut p = cube_problem(4, 0.5, 40.0);
        p.target.center_xy_mm[0] = 40.0;
        assert!(matches!(
            solve(&p).unwrap(),
            Err(Infeasible::CannotCenter { .. })
        ));
        let mut p = cube_problem(4, 0.5, 0.0);
        p.target.metacenter_z_mm = -5.0;
        assert!(matches!(
            solve(&p).unwrap(),
            Err(Infeasible::Unstable { .. })
        ));
    }
}
