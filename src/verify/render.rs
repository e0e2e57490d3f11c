//! The text report of `verify` and its `gz.png` plot of the righting-arm curves.

use tiny_skia::{Color, Pixmap};

use crate::output::plot::{line, nice_step, text, trim, width};

use crate::physics::stability::gz::GzCurve;
use crate::verify::VerifyReport;
use crate::{Error, Result};

impl VerifyReport {
    /// The one-line verdict that `design` and `make` print too.
    pub fn verdict(&self) -> String {
        format!(
            "verify: {} at heel {:.2} deg, trim {:.2} deg (off by {:.2} deg), waterline {:+.2} mm, GM {:.1} mm; \
             95 % of builds within {:.2} deg and {:.2} mm",
            if self.stable {
                "floats stably"
            } else {
                "UNSTABLE"
            },
            self.achieved_heel_deg,
            self.achieved_trim_deg,
            self.orientation_error_deg,
            self.waterline_error_mm,
            self.gm_mm,
            self.mc_p95_orientation_error_deg,
            self.mc_p95_waterline_error_mm
        )
    }

    /// Readable lines.
    pub fn render(&self) -> String {
        let mut s = String::new();
        self.render_float(&mut s);
        self.render_spread(&mut s);
        s
    }

    /// The rows of the achieved float and its sensitivities.
    fn render_float(&self, s: &mut String) {
        let mut row = |k: &str, v: String| *s += &format!("  {k:<34} {v}\n");
        row(
            "mass as built",
            format!(
                "{:.2} g ({:.2} g bolts and cast)",
                self.mass_g, self.dense_mass_g
            ),
        );
        row(
            "achieved heel / trim",
            format!(
                "{:.3} / {:.3} deg (orientation error {:.3} deg)",
                self.achieved_heel_deg, self.achieved_trim_deg, self.orientation_error_deg
            ),
        );
        row(
            "waterline error",
            format!("{:+.3} mm", self.waterline_error_mm),
        );
        row(
            "GM min / max",
            format!(
                "{:.2} / {:.2} mm ({})",
                self.gm_mm,
                self.gm_max_mm,
                if self.stable { "stable" } else { "unstable" }
            ),
        );
        row(
            "tilt per % material density",
            format!(
                "{:.3} deg (waterline {:.3} mm)",
                self.tilt_per_density_pct_deg, self.waterline_per_density_pct_mm
            ),
        );
        row(
            "tilt per % fluid density",
            format!("{:.3} deg", self.tilt_per_fluid_density_pct_deg),
        );
    }

    /// The rows of the Monte Carlo spread and the large-angle stability.
    fn render_spread(&self, s: &mut String) {
        let mut row = |k: &str, v: String| *s += &format!("  {k:<34} {v}\n");
        row(
            "Monte Carlo",
            format!(
                "{} samples (seed {}, sigma {} g/cm3 per {}): orientation median {:.3} / p95 {:.3} deg, \
                 waterline median {:.3} / p95 {:.3} mm",
                self.mc_samples,
                self.mc_seed,
                self.mc_density_std_g_cm3,
                match self.mc_sheets {
                    Some(n) => format!("sheet, {n} sheets"),
                    None => "layer".into(),
                },
                self.mc_median_orientation_error_deg,
                self.mc_p95_orientation_error_deg,
                self.mc_median_waterline_error_mm,
                self.mc_p95_waterline_error_mm
            ),
        );
        row(
            "angle of vanishing stability",
            self.vanishing_stability_deg
                .map_or("none below 180 deg".into(), |v| format!("{v:.1} deg")),
        );
        for (name, c) in [
            ("least-stable axis", &self.gz_least_stable),
            ("other axis", &self.gz_other),
        ] {
            let eqs: Vec<String> = c
                .equilibria
                .iter()
                .map(|e| {
                    format!(
                        "{:.1} deg {}",
                        e.heel_deg,
                        if e.stable { "stable" } else { "unstable" }
                    )
                })
                .collect();
            row(&format!("equilibria, {name}"), eqs.join(", "));
        }
    }

    /// The PNG of [`crate::verify::gz_png`]: both GZ curves over heel 0-180 deg with a title,
    /// ticked and labelled axes, the equilibria marked, and a legend.
    pub(super) fn plot_png(&self) -> Result<Vec<u8>> {
        let (w, h) = (900u32, 520u32);
        let mut pm =
            Pixmap::new(w, h).ok_or_else(|| Error::Invalid("cannot allocate the plot".into()))?;
        pm.fill(Color::WHITE);
        let curves = [&self.gz_least_stable, &self.gz_other];
        let peak = curves
            .iter()
            .flat_map(|c| c.points.iter().map(|p| p.gz_mm.abs()))
            .fold(1e-9, f64::max);
        // Symmetric about GZ = 0, to a round tick.
        let step = nice_step(peak / 3.0);
        let gmax = (peak / step).ceil().max(1.0) * step;
        let plot = Plot {
            x0: 80.0,
            x1: w as f32 - 20.0,
            y0: 70.0,
            y1: h as f32 - 60.0,
            gmax,
        };
        plot.axes(&mut pm, step);
        let colours = [
            Color::from_rgba8(220, 30, 30, 255),
            Color::from_rgba8(30, 60, 220, 255),
        ];
        for (c, color) in curves.iter().zip(colours) {
            plot.curve(&mut pm, c, color);
        }
        let ink = Color::BLACK;
        text(
            &mut pm,
            &format!(
                "Righting arm GZ over heel (GM {:.1} mm; vanishing stability {})",
                self.gm_mm,
                self.vanishing_stability_deg
                    .map_or("none below 180 deg".into(), |v| format!("at {v:.1} deg"))
            ),
            (plot.x0, 24.0),
            13.0,
            ink,
            false,
        );
        let axis = |c: &GzCurve| format!("({:.2}, {:.2})", c.axis[0], c.axis[1]);
        let legend = [
            (
                format!("least-stable axis {}", axis(&self.gz_least_stable)),
                colours[0],
            ),
            (format!("other axis {}", axis(&self.gz_other)), colours[1]),
        ];
        let mut lx = plot.x0;
        for (name, c) in &legend {
            line(&mut pm, &[(lx, 46.0), (lx + 24.0, 46.0)], *c, 2.5);
            text(&mut pm, name, (lx + 30.0, 50.5), 10.0, ink, false);
            lx += 50.0 + width(name, 10.0);
        }
        for (name, stable) in [("stable equilibrium", true), ("unstable", false)] {
            cross(&mut pm, (lx + 5.0, 46.0), stable);
            text(&mut pm, name, (lx + 14.0, 50.5), 10.0, ink, false);
            lx += 34.0 + width(name, 10.0);
        }
        text(
            &mut pm,
            "heel, deg",
            ((plot.x0 + plot.x1) / 2.0, h as f32 - 14.0),
            11.0,
            ink,
            true,
        );
        text(&mut pm, "GZ, mm", (8.0, plot.y0 - 8.0), 11.0, ink, false);
        pm.encode_png()
            .map_err(|e| Error::Invalid(format!("cannot encode the plot: {e}")))
    }
}

/// The plot area in pixels (heel 0-180 deg from `x0` to `x1`, GZ +-`gmax` from `y1` to `y0`).
struct Plot {
    x0: f32,
    x1: f32,
    y0: f32,
    y1: f32,
    gmax: f64,
}

impl Plot {
    /// Pixel column of a heel (deg).
    fn px(&self, deg: f64) -> f32 {
        self.x0 + (self.x1 - self.x0) * (deg / 180.0) as f32
    }

    /// Pixel row of a righting arm (mm).
    fn py(&self, gz: f64) -> f32 {
        (self.y0 + self.y1) / 2.0 - ((self.y1 - self.y0) / 2.0) * (gz / self.gmax) as f32
    }

    /// Grey lines and tick values every 30 deg and every `step` mm of GZ, the GZ = 0 line and
    /// the GZ axis.
    fn axes(&self, pm: &mut Pixmap, step: f64) {
        let (x0, x1, y0, y1) = (self.x0, self.x1, self.y0, self.y1);
        let grey = Color::from_rgba8(210, 210, 210, 255);
        let ink = Color::BLACK;
        for deg in (0..=180).step_by(30) {
            let x = self.px(deg as f64);
            line(pm, &[(x, y0), (x, y1)], grey, 1.0);
            text(pm, &deg.to_string(), (x, y1 + 18.0), 10.0, ink, true);
        }
        let n = (self.gmax / step).round() as i64;
        for k in -n..=n {
            let g = k as f64 * step;
            let y = self.py(g);
            line(pm, &[(x0, y), (x1, y)], grey, 1.0);
            let t = trim(g);
            text(
                pm,
                &t,
                (x0 - 8.0 - width(&t, 10.0), y + 5.0),
                10.0,
                ink,
                false,
            );
        }
        line(pm, &[(x0, self.py(0.0)), (x1, self.py(0.0))], ink, 1.0);
        line(pm, &[(x0, y0), (x0, y1)], ink, 1.0);
    }

    /// Curve `c` in `color`, a cross on each of its equilibria.
    fn curve(&self, pm: &mut Pixmap, c: &GzCurve, color: Color) {
        let pts: Vec<(f32, f32)> = c
            .points
            .iter()
            .map(|p| (self.px(p.heel_deg), self.py(p.gz_mm)))
            .collect();
        line(pm, &pts, color, 2.0);
        for e in &c.equilibria {
            cross(pm, (self.px(e.heel_deg), self.py(0.0)), e.stable);
        }
    }
}

/// The mark of an equilibrium: a green cross when stable, black when not.
fn cross(pm: &mut Pixmap, (x, y): (f32, f32), stable: bool) {
    let col = if stable {
        Color::from_rgba8(0, 160, 0, 255)
    } else {
        Color::BLACK
    };
    line(pm, &[(x - 4.0, y - 4.0), (x + 4.0, y + 4.0)], col, 2.5);
    line(pm, &[(x - 4.0, y + 4.0), (x + 4.0, y - 4.0)], col, 2.5);
}
