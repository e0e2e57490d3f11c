//! The text report of `verify` and its `gz.png` plot of the righting-arm curves.

use tiny_skia::{Color, Paint, PathBuilder, Pixmap, Stroke, Transform};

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

    /// The PNG of [`crate::verify::gz_png`].
    pub(super) fn plot_png(&self) -> Result<Vec<u8>> {
        let (w, h) = (900u32, 500u32);
        let mut pm =
            Pixmap::new(w, h).ok_or_else(|| Error::Invalid("cannot allocate the plot".into()))?;
        pm.fill(Color::WHITE);
        let curves = [&self.gz_least_stable, &self.gz_other];
        let gmax = curves
            .iter()
            .flat_map(|c| c.points.iter().map(|p| p.gz_mm.abs()))
            .fold(1e-9, f64::max);
        let plot = Plot {
            x0: 60.0,
            x1: w as f32 - 20.0,
            y0: 20.0,
            y1: h as f32 - 40.0,
            gmax,
        };
        plot.axes(&mut pm);
        for (c, color) in curves.iter().zip([
            Color::from_rgba8(220, 30, 30, 255),
            Color::from_rgba8(30, 60, 220, 255),
        ]) {
            plot.curve(&mut pm, c, color);
        }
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

    /// Grey lines every 30 deg, the GZ = 0 line and the GZ axis.
    fn axes(&self, pm: &mut Pixmap) {
        let (x0, x1, y0, y1) = (self.x0, self.x1, self.y0, self.y1);
        let grey = Color::from_rgba8(200, 200, 200, 255);
        for deg in (0..=180).step_by(30) {
            stroke(
                pm,
                &[(self.px(deg as f64), y0), (self.px(deg as f64), y1)],
                grey,
                1.0,
            );
        }
        stroke(
            pm,
            &[(x0, self.py(0.0)), (x1, self.py(0.0))],
            Color::BLACK,
            1.0,
        );
        stroke(pm, &[(x0, y0), (x0, y1)], Color::BLACK, 1.0);
    }

    /// Curve `c` in `color`, a cross on each of its equilibria.
    fn curve(&self, pm: &mut Pixmap, c: &GzCurve, color: Color) {
        let pts: Vec<(f32, f32)> = c
            .points
            .iter()
            .map(|p| (self.px(p.heel_deg), self.py(p.gz_mm)))
            .collect();
        stroke(pm, &pts, color, 2.0);
        for e in &c.equilibria {
            let (x, y) = (self.px(e.heel_deg), self.py(0.0));
            let col = if e.stable {
                Color::from_rgba8(0, 160, 0, 255)
            } else {
                Color::BLACK
            };
            stroke(pm, &[(x - 4.0, y - 4.0), (x + 4.0, y + 4.0)], col, 2.5);
            stroke(pm, &[(x - 4.0, y + 4.0), (x + 4.0, y - 4.0)], col, 2.5);
        }
    }
}

/// A polyline through `pts` of `width` pixels, anti-aliased.
fn stroke(pm: &mut Pixmap, pts: &[(f32, f32)], color: Color, width: f32) {
    let mut pb = PathBuilder::new();
    for (i, &(x, y)) in pts.iter().enumerate() {
        if i == 0 {
            pb.move_to(x, y)
        } else {
            pb.line_to(x, y)
        }
    }
    if let Some(path) = pb.finish() {
        let mut paint = Paint::default();
        paint.set_color(color);
        paint.anti_alias = true;
        pm.stroke_path(
            &path,
            &paint,
            &Stroke {
                width,
                ..Stroke::default()
            },
            Transform::identity(),
            None,
        );
    }
}
