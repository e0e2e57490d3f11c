//! The multi-resolution path of the LP for large problems: interior-point solves (clarabel) over
//! ever finer cells in a band around the optimal plane, then an exact simplex over the band,
//! certified by the plane through its fractional elements.

use good_lp::solvers::clarabel::clarabel;
use good_lp::{
    DualValues, Expression, ProblemVariables, ResolutionError, Solution, SolutionWithDual,
    SolverModel, variable,
};
use rustc_hash::FxHashMap;

use crate::Result;
use crate::physics::lp::{FRAC_EPS, FillProblem, Frame, Strategy, simplex};

/// Times the exact band may be re-centred on its own vertex's plane before it only widens.
const MAX_RECENTRE: usize = 3;
/// Target number of cells of the first, coarsest interior-point solve.
const COARSE_CELLS: usize = 2000;

/// The band path's answer: values, variables in the exact solve, strategy, band rounds.
pub(super) type BandResult = Option<(Vec<f64>, usize, Strategy, usize)>;

/// The three equality rows' right-hand sides after moving the fixed elements (`base`) over.
fn reduced_rhs(
    p: &FillProblem,
    f: &Frame,
    coords: &[[f64; 4]],
    free: &[bool],
    base: &[f64],
) -> [f64; 3] {
    let mut rhs = f.rhs(p);
    for (i, c) in coords.iter().enumerate() {
        if !free[i] && base[i] != 0.0 {
            rhs[0] -= c[0] * base[i];
            rhs[1] -= c[0] * c[1] * base[i];
            rhs[2] -= c[0] * c[2] * base[i];
        }
    }
    rhs
}

/// What an interior-point solve of [`clarabel_groups`] came to.
enum Groups {
    /// Solved: the optimal plane.
    Solved([f64; 3]),
    /// Proven infeasible (with the rest fixed as it was given).
    Infeasible,
    /// Failed numerically on every try: says nothing about feasibility.
    Failed,
}

/// Interior-point solve with one variable per group of elements (all of a group share its value);
/// returns the group values and the optimal plane z = a + b x + c y from the duals. A numerical
/// failure (no progress, iteration limit) is retried with the costs nudged (see [`super::jitter`])
/// and is [`Groups::Failed`], never taken for infeasibility.
fn clarabel_groups(
    p: &FillProblem,
    f: &Frame,
    coords: &[[f64; 4]],
    groups: &[Vec<usize>],
    base: &[f64],
) -> Groups {
    for attempt in 0..3 {
        match clarabel_groups_once(p, f, coords, groups, base, attempt) {
            Ok((_, pl)) => return Groups::Solved(pl),
            Err(ResolutionError::Infeasible) => return Groups::Infeasible,
            Err(_) => {}
        }
    }
    Groups::Failed
}

/// One try of [`clarabel_groups`], the costs nudged by `attempt` (0: none).
fn clarabel_groups_once(
    p: &FillProblem,
    f: &Frame,
    coords: &[[f64; 4]],
    groups: &[Vec<usize>],
    base: &[f64],
    attempt: u64,
) -> std::result::Result<(Vec<f64>, [f64; 3]), ResolutionError> {
    if super::forced_failure(attempt, super::Backend::InteriorPoint) {
        return Err(ResolutionError::Str("forced failure (test)".into()));
    }
    let mut free = vec![false; coords.len()];
    for g in groups {
        for &i in g {
            free[i] = true;
        }
    }
    let rhs = reduced_rhs(p, f, coords, &free, base);
    let agg: Vec<[f64; 4]> = groups
        .iter()
        .map(|g| {
            let mut a = [0.0; 4];
            for &i in g {
                let c = coords[i];
                a[0] += c[0];
                a[1] += c[0] * c[1];
                a[2] += c[0] * c[2];
                a[3] += c[0] * c[3];
            }
            a
        })
        .collect();
    let mut vars = ProblemVariables::new();
    let xs: Vec<_> = agg
        .iter()
        .map(|_| vars.add(variable().min(0.0).max(1.0)))
        .collect();
    let mut obj = Expression::default();
    let mut rows = [
        Expression::default(),
        Expression::default(),
        Expression::default(),
    ];
    for (j, a) in agg.iter().enumerate() {
        obj.add_mul(a[3] + super::jitter(j, attempt), xs[j]);
        rows[0].add_mul(a[0], xs[j]);
        rows[1].add_mul(a[1], xs[j]);
        rows[2].add_mul(a[2], xs[j]);
    }
    let [r0, r1, r2] = rows;
    let mut model = vars.minimise(obj).using(clarabel);
    let c0 = model.add_constraint(r0.eq(rhs[0]));
    let c1 = model.add_constraint(r1.eq(rhs[1]));
    let c2 = model.add_constraint(r2.eq(rhs[2]));
    let mut sol = model.solve()?;
    let vals: Vec<f64> = xs.iter().map(|&x| sol.value(x)).collect();
    let d = sol.compute_dual();
    let lam = [d.dual(c0), d.dual(c1), d.dual(c2)];
    // Kept iff z < plane; take the dual sign that agrees with the primal.
    let agree = |s: f64| {
        agg.iter()
            .zip(&vals)
            .filter(|(a, v)| {
                let (x, y, z) = (a[1] / a[0], a[2] / a[0], a[3] / a[0]);
                (z < s * (lam[0] + lam[1] * x + lam[2] * y)) == (**v > 0.5)
            })
            .count()
    };
    let s = if agree(1.0) >= agree(-1.0) { 1.0 } else { -1.0 };
    Ok((vals, [s * lam[0], s * lam[1], s * lam[2]]))
}

impl FillProblem {
    /// Multi-resolution solve: interior-point solves over ever finer cells in a band around the
    /// current optimal plane, then an exact simplex over the elements nearest the final plane.
    pub(super) fn coarse_then_band(&self, f: &Frame) -> Result<BandResult> {
        let coords: Vec<[f64; 4]> = self.vars.iter().map(|v| f.coords(v)).collect();
        match coarse_plane(self, f, &coords) {
            Some((plane, active, rounds)) => exact_band(self, f, &coords, plane, &active, rounds),
            None => Ok(None),
        }
    }
}

/// Signed height of an element (LP units) above the plane `pl`.
fn dist(pl: &[f64; 3], c: &[f64; 4]) -> f64 {
    c[3] - (pl[0] + pl[1] * c[1] + pl[2] * c[2])
}

/// Every element fixed by the plane `pl` (kept below it, removed above), the `free` ones at 0.
fn fixed_by(coords: &[[f64; 4]], pl: &[f64; 3], free: &[usize]) -> Vec<f64> {
    let mut base: Vec<f64> = coords
        .iter()
        .map(|c| if dist(pl, c) < 0.0 { 1.0 } else { 0.0 })
        .collect();
    for &i in free {
        base[i] = 0.0;
    }
    base
}

/// Sort `order` by distance from the plane `pl`, nearest first (ties by index).
fn sort_by_plane(coords: &[[f64; 4]], pl: &[f64; 3], order: &mut [usize]) {
    order.sort_by(|&a, &b| {
        dist(pl, &coords[a])
            .abs()
            .total_cmp(&dist(pl, &coords[b]).abs())
            .then(a.cmp(&b))
    })
}

/// The interior-point stage: from the coarsest cells to single elements, each level over the band
/// around the previous level's plane. Returns the final plane, the elements of its band and the
/// band widenings; `None` when even the solve over every element is infeasible.
fn coarse_plane(
    p: &FillProblem,
    f: &Frame,
    coords: &[[f64; 4]],
) -> Option<([f64; 3], Vec<usize>, usize)> {
    let n = coords.len();
    let mut plane: Option<[f64; 3]> = None;
    let mut cell = (1.0 / COARSE_CELLS as f64).cbrt();
    let mut active: Vec<usize> = (0..n).collect();
    let mut widen = 1.0;
    let mut rounds = 0;
    loop {
        if let Some(pl) = plane {
            let slope = (1.0 + pl[1] * pl[1] + pl[2] * pl[2]).sqrt();
            let w = 1.5 * cell * slope * widen;
            active = (0..n)
                .filter(|&i| dist(&pl, &coords[i]).abs() <= w)
                .collect();
        }
        let mut groups = cell_groups(coords, &active, cell);
        // Once cells no longer merge elements, solve the elements themselves.
        let last = groups.len() * 10 > active.len() * 7;
        if last {
            groups = active.iter().map(|&i| vec![i]).collect();
        }
        let base = plane.map_or_else(|| vec![0.0; n], |pl| fixed_by(coords, &pl, &active));
        match clarabel_groups(p, f, coords, &groups, &base) {
            Groups::Solved(pl) => {
                plane = Some(pl);
                widen = 1.0;
            }
            Groups::Infeasible | Groups::Failed if plane.is_some() && widen < 8.0 => {
                widen *= 2.0;
                rounds += 1;
                continue;
            }
            Groups::Infeasible | Groups::Failed => {
                // Coarse cells or a band may be too restrictive: one interior-point solve over every
                // element decides feasibility (an interior-point solve stays fast at this size,
                // unlike the simplex). Where it fails numerically, the exact band over every
                // element decides, from the last plane found.
                let singles: Vec<Vec<usize>> = (0..n).map(|i| vec![i]).collect();
                let pl = match clarabel_groups(p, f, coords, &singles, &vec![0.0; n]) {
                    Groups::Solved(pl) => pl,
                    Groups::Infeasible => return None,
                    Groups::Failed => plane.unwrap_or([0.0; 3]),
                };
                return Some((pl, (0..n).collect(), rounds));
            }
        }
        if last {
            return Some((plane.expect("set by the loop"), active, rounds));
        }
        cell *= 0.5;
    }
}

/// The `active` elements grouped by cubic cells of edge `cell` (LP units), in order of first element.
fn cell_groups(coords: &[[f64; 4]], active: &[usize], cell: f64) -> Vec<Vec<usize>> {
    let mut map: FxHashMap<[i64; 3], usize> = FxHashMap::default();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for &i in active {
        let c = coords[i];
        let key = [
            (c[1] / cell).floor() as i64,
            (c[2] / cell).floor() as i64,
            (c[3] / cell).floor() as i64,
        ];
        let next = groups.len();
        let g = *map.entry(key).or_insert(next);
        if g == groups.len() {
            groups.push(Vec::new());
        }
        groups[g].push(i);
    }
    groups
}

/// Exact vertex: simplex over the elements of `active` nearest the plane, the rest fixed by it,
/// the band re-centred on the vertex's own plane or widened until that plane certifies every
/// fixed element.
fn exact_band(
    p: &FillProblem,
    f: &Frame,
    coords: &[[f64; 4]],
    plane: [f64; 3],
    active: &[usize],
    mut rounds: usize,
) -> Result<BandResult> {
    let n = coords.len();
    let mut pl = plane;
    let mut order: Vec<usize> = active.to_vec();
    sort_by_plane(coords, &pl, &mut order);
    let mut k = 256.min(order.len());
    let mut recentred = 0;
    loop {
        let mut thin: Vec<usize> = order[..k].to_vec();
        thin.sort_unstable();
        let base = fixed_by(coords, &pl, &thin);
        // A numerical failure of the simplex on one band is retried on a wider band; on the
        // whole problem (nothing fixed) it is the error.
        let whole = k == n;
        let got = match simplex(p, f, &thin, &base) {
            Err(e) if whole => return Err(e),
            got => got.ok().flatten(),
        };
        if let Some(vals) = got {
            let frac: Vec<usize> = thin
                .iter()
                .copied()
                .filter(|&i| vals[i] > FRAC_EPS && vals[i] < 1.0 - FRAC_EPS)
                .collect();
            let through = plane_through(&frac, coords);
            if certifies(coords, &thin, &vals, through) || k == order.len() {
                return Ok(Some((vals, k, Strategy::CoarseThenBand, rounds)));
            }
            // The exact vertex's plane is a better guess than the interior-point one: centre the
            // band on it before widening (a few times; the widening alone always ends).
            if let Some(cp) = through
                && recentred < MAX_RECENTRE
            {
                pl = cp;
                order = (0..n).collect();
                sort_by_plane(coords, &pl, &mut order);
                recentred += 1;
                rounds += 1;
                continue;
            }
        }
        if whole {
            // Every element free and still infeasible: the request has no solution.
            return Ok(None);
        }
        if k == order.len() {
            // The whole band is free and infeasible with the rest fixed by the plane: that says
            // nothing about the problem, so the band grows to every element.
            order = (0..n).collect();
            sort_by_plane(coords, &pl, &mut order);
        }
        k = (k * 4).min(order.len());
        rounds += 1;
    }
}

/// Whether the plane `through` the band's fractional elements has every element outside the band
/// `thin` on its side (kept below, removed above).
fn certifies(coords: &[[f64; 4]], thin: &[usize], vals: &[f64], through: Option<[f64; 3]>) -> bool {
    match through {
        Some(cp) => {
            let n = coords.len();
            let mut in_thin = vec![false; n];
            for &i in thin {
                in_thin[i] = true;
            }
            (0..n).all(|i| {
                let d = dist(&cp, &coords[i]);
                in_thin[i] || !((d < -1e-9 && vals[i] < 0.5) || (d > 1e-9 && vals[i] > 0.5))
            })
        }
        // A degenerate vertex (fewer than three fractional): the band's own plane holds.
        None => true,
    }
}

/// The plane z = a + b x + c y through exactly three fractional elements, if well defined.
fn plane_through(frac: &[usize], coords: &[[f64; 4]]) -> Option<[f64; 3]> {
    if frac.len() != 3 {
        return None;
    }
    let p: Vec<[f64; 3]> = frac
        .iter()
        .map(|&i| [coords[i][1], coords[i][2], coords[i][3]])
        .collect();
    // Solve [1 x y] [a b c]^T = z for the three points (Cramer).
    let m = [
        [1.0, p[0][0], p[0][1]],
        [1.0, p[1][0], p[1][1]],
        [1.0, p[2][0], p[2][1]],
    ];
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(m);
    if d.abs() < 1e-12 {
        return None;
    }
    let z = [p[0][2], p[1][2], p[2][2]];
    let mut out = [0.0; 3];
    for k in 0..3 {
        let mut mk = m;
        for r in 0..3 {
            mk[r][k] = z[r];
        }
        out[k] = det(mk) / d;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};

    use crate::Error;
    use crate::physics::lp::tests::{check, cube_problem, failing};
    use crate::physics::lp::{Frame, Strategy, mass_properties, simplex, solve};

    #[test]
    fn band_matches_direct_objective() {
        let seed = 7u64;
        println!("seed {seed}");
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let mut p = cube_problem(22, 0.4, 1.3);
        for v in &mut p.vars {
            v.mass_g = rng.random_range(0.5..1.5);
        }
        let s = solve(&p).unwrap().unwrap();
        assert_eq!(s.strategy, Strategy::CoarseThenBand);
        check(&p, &s);
        let all: Vec<usize> = (0..p.vars.len()).collect();
        let f = Frame::new(&p);
        let d = simplex(&p, &f, &all, &vec![0.0; p.vars.len()])
            .unwrap()
            .unwrap();
        let (_, g1) = mass_properties(&p, &s.values);
        let (_, g2) = mass_properties(&p, &d);
        assert!(
            (g1[2] - g2[2]).abs() < 1e-7,
            "band {} vs direct {}",
            g1[2],
            g2[2]
        );
    }

    #[test]
    fn interior_point_failures_are_an_internal_error_not_cannot_center() {
        // Large enough for the band path; every backend failing used to end in "cannot centre".
        let p = cube_problem(22, 0.4, 1.3);
        let e = failing(1000, || solve(&p)).unwrap_err();
        assert!(matches!(e, Error::Internal { .. }), "{e}");
        assert!(e.to_string().contains("please report"), "{e}");
        // With the solvers working the same problem solves.
        check(&p, &solve(&p).unwrap().unwrap());
    }
}
