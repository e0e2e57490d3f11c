//! `explore --orientations N`: N candidate up-directions (see [`crate::explore::orient`]) tried at
//! one waterline and ranked: those where some loading works first, by best GM, then the rest.

use std::path::Path;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::design::load::LoadKind;
use crate::explore::orient::{self, Source};
use crate::explore::{ExploreOptions, Explorer, WaterlineVerdict};
use crate::mesh::pose::{Orientation, Waterline};
use crate::{Error, Result, mesh};

/// One tried up-direction.
#[derive(Debug, Clone, Serialize)]
pub struct RankedOrientation {
    /// 1 = best.
    pub rank: usize,
    /// Unit up-direction in the model frame (the `--up` to pass).
    pub up: [f64; 3],
    /// Where the candidate came from.
    pub source: Source,
    /// Height of the model posed this way (mm); `None` when it could not be posed.
    pub posed_height_mm: Option<f64>,
    /// The verdict at the waterline; `None` when this pose could not be asked (see `error`).
    pub verdict: Option<WaterlineVerdict>,
    /// Why this pose could not be asked (its slicing failed, or the waterline is above it).
    pub error: Option<String>,
}

/// The ranking as `explore --orientations N --json` prints it.
#[derive(Debug, Clone, Serialize)]
pub struct OrientationReport {
    /// The mesh file.
    pub mesh: String,
    /// The waterline every candidate was tried at (% of its posed height, or mm when given so).
    pub waterline: String,
    /// Best first.
    pub orientations: Vec<RankedOrientation>,
    /// Pixel size of the LPs (mm).
    pub pixel_mm: f64,
    /// Wall time (ms).
    pub wall_ms: f64,
}

/// Most up-directions `--orientations` may ask for.
pub const MAX_ORIENTATIONS: usize = 500;

/// Try `n` up-directions at `waterline` with the settings of `opts` (its orientation is replaced;
/// with `--height` each pose is scaled to that height, with `--scale` all share the size).
pub fn rank_orientations(
    path: &Path,
    opts: &ExploreOptions,
    n: usize,
    waterline: Waterline,
) -> Result<OrientationReport> {
    let start = Instant::now();
    if !(1..=MAX_ORIENTATIONS).contains(&n) {
        return Err(Error::Invalid(format!(
            "--orientations {n}: give between 1 and {MAX_ORIENTATIONS} directions to try"
        )));
    }
    let loaded = mesh::load(path, &opts.design.model.load)?;
    let cands = orient::candidates(&loaded.mesh, n);
    // One pose that cannot be asked (too short for a waterline in mm, slicing refused) is a row
    // with its reason, not the end of the ranking.
    let mut rows: Vec<RankedOrientation> = cands
        .into_par_iter()
        .map(|c| {
            let mut o = opts.clone();
            o.design.model.pose.orientation = Orientation::Up(c.up);
            let mut row = RankedOrientation {
                rank: 0,
                up: c.up,
                source: c.source,
                posed_height_mm: None,
                verdict: None,
                error: None,
            };
            let ex = match Explorer::from_mesh(path, loaded.clone(), &o) {
                Ok(ex) => ex,
                Err(e) => {
                    row.error = Some(e.to_string());
                    return row;
                }
            };
            let h = ex.posed_height_mm();
            row.posed_height_mm = Some(h);
            match ex.at(waterline.resolve_mm(h)) {
                Ok(v) => row.verdict = Some(v),
                Err(e) => row.error = Some(format!("--waterline: {e}")),
            }
            row
        })
        .collect();
    // The simplest loading that works first (plywood alone, bolts, cast, nothing), then that
    // loading's GM: a ballasted pose's higher GM does not outrank one that needs no ballast. The
    // sort is stable, so ties keep the stated order (principal axes, faces, spread).
    rows.sort_by(|a, b| {
        let (ka, ga) = rank_key(a);
        let (kb, gb) = rank_key(b);
        ka.cmp(&kb).then(gb.total_cmp(&ga))
    });
    for (i, r) in rows.iter_mut().enumerate() {
        r.rank = i + 1;
    }
    Ok(OrientationReport {
        mesh: path.display().to_string(),
        waterline: match waterline {
            Waterline::Fraction(f) => format!("{} %", f * 100.0),
            Waterline::Mm(mm) => format!("{mm} mm"),
        },
        orientations: rows,
        pixel_mm: opts.design.pixel_mm,
        wall_ms: start.elapsed().as_secs_f64() * 1e3,
    })
}

/// (simplest loading that works: 0 plywood, 1 bolts, 2 cast, 3 none; its GM in mm).
fn rank_key(r: &RankedOrientation) -> (u8, f64) {
    let Some(v) = &r.verdict else {
        return (4, f64::NEG_INFINITY);
    };
    let order = match v.load {
        Some(LoadKind::Bolts) => 1,
        Some(LoadKind::Cast) => 2,
        Some(_) => 0,
        None => 3,
    };
    (order, v.needed_gm_mm().unwrap_or(f64::NEG_INFINITY))
}

impl OrientationReport {
    /// Readable lines, best first.
    pub fn render(&self) -> String {
        let mut s = format!(
            "{}: {} up-directions at waterline {}, {} mm pixels\n",
            self.mesh,
            self.orientations.len(),
            self.waterline,
            self.pixel_mm
        );
        s += "  rank  --up                      from            height mm  works with          GM mm (simplest)\n";
        for r in &self.orientations {
            // Components that round to zero print as 0, not -0.
            let c = |x: f64| if x.abs() < 5e-5 { 0.0 } else { x };
            let up = format!("{:.4},{:.4},{:.4}", c(r.up[0]), c(r.up[1]), c(r.up[2]));
            let from = match r.source {
                Source::PrincipalAxis => "principal axis",
                Source::RestingFace => "resting face",
                Source::Spread => "spread",
            };
            let height = r.posed_height_mm.map_or("-".into(), |h| format!("{h:.1}"));
            let (works, gm) = match (&r.verdict, &r.error) {
                (Some(v), _) => {
                    let w: Vec<&str> =
                        [(v.plywood, "plywood"), (v.bolts, "bolts"), (v.cast, "cast")]
                            .into_iter()
                            .filter(|(ok, _)| *ok)
                            .map(|(_, n)| n)
                            .collect();
                    let works = if w.is_empty() {
                        format!("none: {}", v.reasons.codes[0].replace('_', " "))
                    } else {
                        w.join(", ")
                    };
                    let gm = v.needed_gm_mm();
                    (works, gm.map_or("-".into(), |g| format!("{g:.2}")))
                }
                (None, e) => (format!("error: {}", e.as_deref().unwrap_or("")), "-".into()),
            };
            s += &format!(
                "  {:>4}  {:<25} {:<15} {:>9}  {:<19} {:>10}\n",
                r.rank, up, from, height, works, gm
            );
        }
        s += &format!("wall time {:.0} ms\n", self.wall_ms);
        s
    }
}
