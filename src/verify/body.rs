//! The body as built: the envelope and wood of a design, the sheets a job cut its layers from,
//! and how the body floats (its equilibrium and righting-arm curves).

use std::path::Path;

use crate::design::DesignFile;
use crate::design::load::MassSum;
use crate::design::slice::Slices;
use crate::layout::job::{Job, Polyline};
use crate::mesh::Mesh;
use crate::physics::stability::gz::{GzCurve, gz_curve};
use crate::physics::stability::{self, Body, Equilibrium, heel_trim};
use crate::verify::{Afloat, AsBuilt, SheetShares};
use crate::{Error, Result};

impl AsBuilt {
    /// Total mass (g) and centre of gravity (mm) with layer `i`'s wood at `density(i)` (g/cm3),
    /// plus the dense loading.
    pub fn mass_at(&self, density: impl Fn(usize) -> f64) -> (f64, [f64; 3]) {
        let mut acc = MassSum::default();
        for (i, (v, c)) in self.layers.iter().enumerate() {
            acc.add(v * density(i) / 1000.0, *c);
        }
        acc.add(self.dense.mass_g, self.dense.centroid_mm);
        let p = acc.point();
        (p.mass_g, p.centroid_mm)
    }

    /// The as-built envelope mesh, each layer's wood and the dense loading of `d.load`.
    pub(super) fn of_design(d: &DesignFile) -> Result<AsBuilt> {
        let f = &d.frame;
        let outlines = d.layers.iter().map(|l| l.outline.clone()).collect();
        let slices = Slices::from_outlines(f.n, f.s0_mm, f.thickness_mm, outlines)?;
        let (v, faces) = slices.to_mesh()?;
        let (mesh, _) = Mesh::from_indexed(v, faces, Path::new("<design stack>"))?;
        let frame = slices.frame();
        let layers = d
            .layers
            .iter()
            .enumerate()
            .map(|(i, l)| {
                crate::design::wood_of(
                    &l.parts,
                    frame,
                    f.s0_mm + (i as f64 + 0.5) * f.thickness_mm,
                    f.thickness_mm,
                )
            })
            .collect();
        Ok(AsBuilt {
            mesh,
            layers,
            dense: d.load.dense_mass(),
        })
    }
}

impl SheetShares {
    /// Which sheets each layer of `d` was laid out on, by the cut area of its pieces in `job`
    /// (`source` names the job file in errors).
    pub(super) fn of_job(d: &DesignFile, job: &Job, source: &Path) -> Result<SheetShares> {
        let stale = |why: String| {
            Error::Invalid(format!(
                "{}: {why}; it was laid out from another design: re-run `buoyant layout` on this folder",
                source.display()
            ))
        };
        let mut area = vec![vec![0.0; job.sheets.len()]; d.layers.len()];
        for (s, sheet) in job.sheets.iter().enumerate() {
            for part in &sheet.parts {
                let layer = layer_of_piece(&part.id).ok_or_else(|| {
                    stale(format!(
                        "sheet {}: piece id '{}' names no layer",
                        sheet.index, part.id
                    ))
                })?;
                let row = area.get_mut(layer).ok_or_else(|| {
                    stale(format!(
                        "sheet {}: piece {} is on layer {layer}, the design has {} layers",
                        sheet.index,
                        part.id,
                        d.layers.len()
                    ))
                })?;
                let outer: f64 = part.outer.iter().map(polyline_area_mm2).sum();
                let inner: f64 = part.inner.iter().map(polyline_area_mm2).sum();
                row[s] += (outer - inner).max(0.0);
            }
        }
        let mut layers = Vec::with_capacity(d.layers.len());
        for (i, (row, l)) in area.iter().zip(&d.layers).enumerate() {
            let total: f64 = row.iter().sum();
            if l.parts.is_empty() {
                layers.push(Vec::new());
                continue;
            }
            if !(total > 0.0) {
                return Err(stale(format!(
                    "layer {i} has wood but no piece on any sheet"
                )));
            }
            layers.push(
                row.iter()
                    .enumerate()
                    .filter(|(_, a)| **a > 0.0)
                    .map(|(s, a)| (s, a / total))
                    .collect(),
            );
        }
        Ok(SheetShares {
            sheets: job.sheets.len(),
            layers,
        })
    }
}

/// Area (mm2) enclosed by a closed polyline, whatever its orientation.
fn polyline_area_mm2(p: &Polyline) -> f64 {
    let n = p.points.len();
    let mut s = 0.0;
    for i in 0..n {
        let (a, b) = (p.points[i], p.points[(i + 1) % n]);
        s += a[0] * b[1] - b[0] * a[1];
    }
    (0.5 * s).abs()
}

/// The layer a piece id (`L012`, `L012-B`) belongs to.
fn layer_of_piece(id: &str) -> Option<usize> {
    let rest = id.strip_prefix('L')?;
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    let tail = &rest[digits.len()..];
    (!digits.is_empty() && (tail.is_empty() || tail.starts_with('-')))
        .then(|| digits.parse().ok())
        .flatten()
}

/// The body of `built` with `mass_g` at `cg_mm` in a fluid of `fluid` g/cm3, searched from the
/// design waterline of `d`.
fn body<'a>(
    built: &'a AsBuilt,
    d: &DesignFile,
    mass_g: f64,
    cg_mm: [f64; 3],
    fluid: f64,
) -> Body<'a> {
    Body {
        mesh: &built.mesh,
        mass_g,
        cg_mm,
        fluid_density_g_cm3: fluid,
        draft_guess_mm: Some(d.waterline_mm),
    }
}

impl<'a> Afloat<'a> {
    /// The body of `built` at the nominal densities of `d`, settled from the target pose to the
    /// nearest stable equilibrium; an error when it sinks.
    pub(super) fn settle(d: &'a DesignFile, built: &'a AsBuilt) -> Result<Afloat<'a>> {
        let rho = d.density_g_cm3;
        let (mass, cg) = built.mass_at(|_| rho);
        let b0 = body(built, d, mass, cg, d.fluid_density_g_cm3);
        let sinks = || {
            Error::Invalid(
                "the design as built sinks: it is heavier than the fluid it can displace".into(),
            )
        };
        let eq = stability::equilibrium(&b0, [0.0, 0.0]).ok_or_else(sinks)?;
        let mut afloat = Afloat {
            d,
            built,
            mass,
            cg,
            eq,
            base_wl: 0.0,
        };
        afloat.base_wl = afloat.wl_err(&afloat.eq, cg);
        Ok(afloat)
    }

    /// The body with `mass_g` at `cg_mm` in a fluid of `fluid` g/cm3.
    pub(super) fn body(&self, mass_g: f64, cg_mm: [f64; 3], fluid: f64) -> Body<'a> {
        body(self.built, self.d, mass_g, cg_mm, fluid)
    }

    /// The body as built at the nominal densities.
    pub(super) fn nominal(&self) -> Body<'a> {
        self.body(self.mass, self.cg, self.d.fluid_density_g_cm3)
    }

    /// Achieved minus target waterline of equilibrium `e` of a body with its C_G at `g`, at the
    /// target centre of roll (mm).
    pub(super) fn wl_err(&self, e: &Equilibrium, g: [f64; 3]) -> f64 {
        let cr = self.d.hydrostatics.waterplane.center_of_roll_mm;
        waterline_on_model(e, g, cr) - self.d.waterline_mm
    }

    /// The equilibrium of body `b` nearest the achieved one.
    pub(super) fn solve(&self, b: &Body) -> Option<Equilibrium> {
        stability::equilibrium_near(b, &self.eq)
    }

    /// Righting-arm curves about the least-stable axis of the target waterplane and the
    /// perpendicular axis, in parallel.
    pub(super) fn gz_curves(&self, step_deg: f64) -> (GzCurve, GzCurve) {
        let axis = self.d.hydrostatics.waterplane.i_min_axis;
        let b0 = self.nominal();
        rayon::join(
            || gz_curve(&b0, axis, step_deg),
            || gz_curve(&b0, [-axis[1], axis[0]], step_deg),
        )
    }
}

/// Height on the model (posed frame) of the achieved water surface above the point `at` (x, y).
fn waterline_on_model(e: &Equilibrium, g: [f64; 3], at: [f64; 2]) -> f64 {
    let r = heel_trim(e.heel_deg, e.trim_deg);
    let h = e.floating.waterline_mm;
    // A model point p is at world height r[2] . (p - g) + g_z; solve that = h for p_z.
    g[2] + (h - g[2] - r[2][0] * (at[0] - g[0]) - r[2][1] * (at[1] - g[1])) / r[2][2]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::job::{JobPart, Sheet};
    use crate::util::timings::Timings;
    use crate::verify::tests::box_design;
    use crate::verify::{DensityUnit, VerifyOptions, as_built, sheet_shares, verify, verify_timed};

    #[test]
    fn bolts_do_not_vary_with_the_plywood_density() {
        let built = as_built(box_design()).unwrap();
        let mut d = box_design().clone();
        d.load.cast_mass_g = 50.0;
        d.load.cast_centroid_mm = [100.0, 60.0, 10.0];
        let loaded = as_built(&d).unwrap();
        // Wood at density zero leaves only the dense loading.
        let (m, c) = loaded.mass_at(|_| 0.0);
        assert_eq!((m, c), (50.0, [100.0, 60.0, 10.0]));
        let (m0, _) = built.mass_at(|_| 0.63);
        let (m1, _) = loaded.mass_at(|_| 0.63);
        assert!((m1 - m0 - 50.0).abs() < 1e-9);
    }

    fn job_part(id: &str, w: f64, h: f64) -> JobPart {
        let rect = |w: f64, h: f64| Polyline {
            points: vec![[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]],
            closed: true,
        };
        JobPart {
            id: id.into(),
            nest_depth: 0,
            engrave: vec![],
            score: vec![],
            inner: vec![rect(w / 2.0, h / 2.0)],
            outer: vec![rect(w, h)],
        }
    }

    fn job_of(sheets: Vec<Vec<JobPart>>) -> Job {
        Job {
            name: "box".into(),
            material: "plywood-3mm".into(),
            sheets: sheets
                .into_iter()
                .enumerate()
                .map(|(i, parts)| Sheet {
                    index: i + 1,
                    width_mm: 300.0,
                    height_mm: 200.0,
                    parts,
                })
                .collect(),
        }
    }

    #[test]
    fn sheet_shares_weigh_a_split_layer_by_area() {
        let d = box_design();
        let n = d.layers.len();
        // Layer 1 is split 3:1 over sheets 1 and 2; the rest sit on sheet 1 or 2 by parity.
        let mut s1 = vec![job_part("L001-A", 30.0, 20.0)];
        let mut s2 = vec![job_part("L001-B", 10.0, 20.0)];
        for i in (0..n).filter(|&i| i != 1) {
            let p = job_part(&format!("L{i:03}"), 50.0, 50.0);
            if i % 2 == 0 { s1.push(p) } else { s2.push(p) }
        }
        let s = sheet_shares(d, &job_of(vec![s1, s2]), Path::new("job.json")).unwrap();
        assert_eq!(s.sheets, 2);
        assert_eq!(s.layers.len(), n);
        assert_eq!(s.layers[0], vec![(0, 1.0)]);
        assert_eq!(s.layers[3], vec![(1, 1.0)]);
        let l1 = &s.layers[1];
        assert_eq!(l1.len(), 2);
        assert!((l1[0].1 - 0.75).abs() < 1e-12 && (l1[1].1 - 0.25).abs() < 1e-12);
        // One sheet for everything: every layer takes the same draw, so the mass varies as a
        // whole and the waterline spreads more than with independent layers.
        let all: Vec<JobPart> = (0..n)
            .map(|i| job_part(&format!("L{i:03}"), 5.0, 5.0))
            .collect();
        let one = sheet_shares(d, &job_of(vec![all]), Path::new("job.json")).unwrap();
        let opts = VerifyOptions {
            monte_carlo: 200,
            ..Default::default()
        };
        let r = verify_timed(d, Some(&one), &opts, &mut Timings::start()).unwrap();
        assert_eq!(r.mc_density_unit, DensityUnit::Sheet);
        assert_eq!(r.mc_sheets, Some(1));
        let per_layer = verify(d, &opts).unwrap();
        assert_eq!(per_layer.mc_density_unit, DensityUnit::Layer);
        assert_eq!(per_layer.mc_sheets, None);
        // Independent layers average out by about sqrt(layers).
        assert!(r.mc_p95_waterline_error_mm > 2.0 * per_layer.mc_p95_waterline_error_mm);
    }

    #[test]
    fn a_job_of_another_design_is_refused() {
        let d = box_design();
        let n = d.layers.len();
        let mut parts: Vec<JobPart> = (0..n)
            .map(|i| job_part(&format!("L{i:03}"), 5.0, 5.0))
            .collect();
        parts.push(job_part(&format!("L{:03}", n + 4), 5.0, 5.0));
        let e = sheet_shares(d, &job_of(vec![parts]), Path::new("dir/job.json")).unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("dir/job.json") && m.contains("buoyant layout"),
            "{m}"
        );
        let parts: Vec<JobPart> = (1..n)
            .map(|i| job_part(&format!("L{i:03}"), 5.0, 5.0))
            .collect();
        let m = sheet_shares(d, &job_of(vec![parts]), Path::new("job.json"))
            .unwrap_err()
            .to_string();
        assert!(m.contains("layer 0 has wood but no piece"), "{m}");
    }

    #[test]
    fn piece_ids_name_their_layer() {
        assert_eq!(layer_of_piece("L012"), Some(12));
        assert_eq!(layer_of_piece("L007-B"), Some(7));
        assert_eq!(layer_of_piece("L1000-AA"), Some(1000));
        assert_eq!(layer_of_piece("L012B"), None);
        assert_eq!(layer_of_piece("strut"), None);
        assert_eq!(layer_of_piece("L"), None);
    }
}
