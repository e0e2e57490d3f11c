//! The design report shared by `design` (plywood) and `print` (3D printing): how well the rounded
//! design meets the request, and plain-language explanations when no design exists.

use serde::Serialize;

use crate::physics::lp::{FillSolution, Infeasible, Strategy, Target};

/// How the design came out, after rounding (mm, g).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct DesignReport {
    /// Whether a design exists (always true for a written design).
    pub feasible: bool,
    /// Fill variables in the LP.
    pub variables: usize,
    /// Variables strictly between 0 and 1 before rounding.
    pub fractional: usize,
    /// Variables in the exact simplex solve.
    pub exact_variables: usize,
    /// Which path solved the LP.
    pub lp_strategy: Strategy,
    /// Mass the object must have: the displaced fluid (g).
    pub target_mass_g: f64,
    /// Mass as built (g).
    pub mass_g: f64,
    /// mass - target (g).
    pub mass_error_g: f64,
    /// (mass - target) / target, in percent.
    pub mass_error_pct: f64,
    /// Centre of gravity as built (mm).
    pub center_of_gravity_mm: [f64; 3],
    /// Centre of buoyancy at the requested pose (mm).
    pub center_of_buoyancy_mm: [f64; 3],
    /// Horizontal distance from C_G to the vertical through C_B (mm).
    pub cg_offset_mm: f64,
    /// Metacentre height z_M (mm).
    pub metacenter_z_mm: f64,
    /// GM = z_M - z_G (mm); positive is stable.
    pub gm_mm: f64,
    /// Heel the offset causes, atan(offset / GM) (deg).
    pub predicted_heel_deg: f64,
    /// LP wall time (ms).
    pub solve_ms: f64,
}

impl DesignReport {
    /// The report of a design with mass `mass_g` at `cg`, for `target` with buoyancy centre `cb`.
    pub fn new(
        target: &Target,
        cb: [f64; 3],
        mass_g: f64,
        cg: [f64; 3],
        lp: &FillSolution,
    ) -> Self {
        let off = ((cg[0] - cb[0]).powi(2) + (cg[1] - cb[1]).powi(2)).sqrt();
        let gm = target.metacenter_z_mm - cg[2];
        DesignReport {
            feasible: true,
            variables: lp.values.len(),
            fractional: lp.fractional,
            exact_variables: lp.exact_vars,
            lp_strategy: lp.strategy,
            target_mass_g: target.mass_g,
            mass_g,
            mass_error_g: mass_g - target.mass_g,
            mass_error_pct: 100.0 * (mass_g - target.mass_g) / target.mass_g,
            center_of_gravity_mm: cg,
            center_of_buoyancy_mm: cb,
            cg_offset_mm: off,
            metacenter_z_mm: target.metacenter_z_mm,
            gm_mm: gm,
            predicted_heel_deg: if gm > 0.0 {
                off.atan2(gm).to_degrees()
            } else {
                90.0
            },
            solve_ms: lp.solve_ms,
        }
    }

    /// A few readable lines.
    pub fn render(&self) -> String {
        let v3 = |p: [f64; 3]| format!("({:.3}, {:.3}, {:.3})", p[0], p[1], p[2]);
        let mut s = String::new();
        let mut row = |k: &str, v: String| s += &format!("  {k:<28} {v}\n");
        row(
            "fill variables",
            format!(
                "{} ({} fractional before rounding; exact simplex over {}, {:?})",
                self.variables, self.fractional, self.exact_variables, self.lp_strategy
            ),
        );
        row(
            "mass",
            format!(
                "{:.3} g (target {:.3} g, error {:+.4} g = {:+.4} %)",
                self.mass_g, self.target_mass_g, self.mass_error_g, self.mass_error_pct
            ),
        );
        row(
            "centre of gravity",
            format!("{} mm", v3(self.center_of_gravity_mm)),
        );
        row(
            "centre of buoyancy",
            format!("{} mm", v3(self.center_of_buoyancy_mm)),
        );
        row(
            "C_G off the vertical of C_B",
            format!("{:.4} mm", self.cg_offset_mm),
        );
        row("GM = z_M - z_G", format!("{:.3} mm", self.gm_mm));
        row(
            "predicted heel",
            format!("{:.3} deg", self.predicted_heel_deg),
        );
        row("LP solve", format!("{:.1} ms", self.solve_ms));
        s
    }
}

/// What kind of fabrication, for the advice in infeasibility messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Process {
    /// Laser-cut plywood layers (lighter than water: loading may be needed).
    Plywood,
    /// A 3D print (denser than water).
    Print,
    /// Plywood loaded with embedded bolts.
    Bolts,
    /// Plywood loaded with cast material.
    Cast,
}

/// Solve the LP of a design of `path`; a request with no solution becomes an error explaining it.
pub fn solve_explained(
    problem: &crate::physics::lp::FillProblem,
    path: &std::path::Path,
    process: Process,
) -> crate::Result<FillSolution> {
    match crate::physics::lp::solve(problem)? {
        Ok(s) => Ok(s),
        Err(why) => Err(crate::Error::Infeasible(format!(
            "{}: no design: {}",
            path.display(),
            explain(&why, process)
        ))),
    }
}

/// Explain, with numbers, why no design meets the request, and what to change.
pub fn explain(why: &Infeasible, process: Process) -> String {
    match *why {
        Infeasible::NoRoom { ref what } => format!("no room for {what}"),
        Infeasible::TooHeavy {
            lightest_g,
            target_g,
        } => format!(
            "too heavy: even with every hollowable region removed the object weighs {lightest_g:.2} g, \
             but at this waterline it displaces only {target_g:.2} g of fluid ({:.1} % too heavy). \
             It would float deeper: raise the waterline (let it sit lower in the water), or use \
             thinner walls (--wall{})",
            100.0 * (lightest_g - target_g) / target_g,
            if process == Process::Print {
                ""
            } else {
                ", --overlap"
            }
        ),
        Infeasible::TooLight {
            heaviest_g,
            target_g,
        } => match process {
            Process::Plywood => format!(
                "too light: even left solid the plywood object weighs {heaviest_g:.2} g, but at this \
                 waterline it displaces {target_g:.2} g of fluid ({:.1} % short). It needs loading \
                 (embedded bolts or cast material) or a lower waterline",
                100.0 * (target_g - heaviest_g) / target_g
            ),
            Process::Bolts => format!(
                "too light even with bolts: with a bolt at every position of the mounting grid and \
                 the wood left solid the object weighs at most {heaviest_g:.2} g, but at this \
                 waterline it displaces {target_g:.2} g of fluid ({:.1} % short). Use a heavier bolt \
                 (--bolt), casting (--load cast) or a lower waterline",
                100.0 * (target_g - heaviest_g) / target_g
            ),
            Process::Cast => format!(
                "too light even with casting: with every cuttable pixel cast and its mold the object \
                 weighs at most {heaviest_g:.2} g, but at this waterline it displaces {target_g:.2} g \
                 of fluid ({:.1} % short). Use a denser casting material (--cast) or a lower waterline",
                100.0 * (target_g - heaviest_g) / target_g
            ),
            Process::Print => format!(
                "too light: even printed solid the object weighs {heaviest_g:.2} g, but at this \
                 waterline it displaces {target_g:.2} g of fluid ({:.1} % short). Lower the waterline \
                 or choose a denser material",
                100.0 * (target_g - heaviest_g) / target_g
            ),
        },
        Infeasible::CannotCenter { target_g } => format!(
            "the mass can be {target_g:.2} g, but no choice of hollowing puts the centre of gravity \
             on the vertical through the centre of buoyancy: the fixed walls are too lopsided for \
             this pose. Try another orientation or waterline, or thinner walls"
        ),
        Infeasible::Unstable { best_gm_mm } => format!(
            "no stable design: the best hollowing still leaves the centre of gravity {:.2} mm above \
             the metacentre (z_M <= z_G). Choose a lower waterline or an orientation with a wider \
             waterplane{}",
            -best_gm_mm,
            match process {
                Process::Plywood => ", or add ballast (--load bolts or --load cast)",
                Process::Bolts | Process::Cast => ", or a denser ballast",
                Process::Print => "",
            }
        ),
    }
}
