//! `explore --orientations N`: N candidate up-directions (see [`crate::explore::orient`]) tried at
//! one waterline and ranked: those where some loading works first, by best GM, then the rest.

use std::path::Path;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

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
    /// Height of the model posed this way (mm).
    pub posed_height_mm: f64,
    /// The verdict at the waterline.
    pub verdict: WaterlineVerdict,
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

/// Try `n` up-directions at `waterline` with the settings of `opts` (its orientation is replaced;
/// with `--height` each pose is scaled to that height, with `--scale` all share the size).
pub fn rank_orientations(
    path: &Path,
    opts: &ExploreOptions,
    n: usize,
    waterline: Waterline,
) -> Result<OrientationReport> {
    let start = Instant::now();
    if n == 0 || n > 500 {
        return Err(Error::Invalid(format!(
            "--orientations {n}: give between 1 and 500 directions to try"
        )));
    }
    let loaded = mesh::load(path, &opts.design.model.load)?;
    let cands = orient::candidates(&loaded.mesh, n);
    let tried: Vec<Result<(orient::Candidate, f64, WaterlineVerdict)>> = cands
        .into_par_iter()
        .map(|c| {
            let mut o = opts.clone();
            o.design.model.pose.orientation = Orientation::Up(c.up);
            let ex = Explorer::new(path, &o)?;
            let h = ex.posed_height_mm();
            let v = ex.at(waterline.resolve_mm(h))?;
            Ok((c, h, v))
        })
        .collect();
    let mut rows: Vec<RankedOrientation> = tried
        .into_iter()
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .map(|(c, h, verdict)| RankedOrientation {
            rank: 0,
            up: c.up,
            source: c.source,
            posed_height_mm: h,
            verdict,
        })
        .collect();
    // Stable sort: candidates that tie keep the stated order (principal axes, faces, spread).
    rows.sort_by(|a, b| {
        let key = |r: &RankedOrientation| r.verdict.gm_mm.unwrap_or(f64::NEG_INFINITY);
        key(b).total_cmp(&key(a))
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
        s += "  rank  --up                      from            height mm  works with          best GM mm\n";
        for r in &self.orientations {
            let v = &r.verdict;
            let works: Vec<&str> = [(v.plywood, "plywood"), (v.bolts, "bolts"), (v.cast, "cast")]
                .into_iter()
                .filter(|(ok, _)| *ok)
                .map(|(_, n)| n)
                .collect();
            // `+ 0.0` prints -0 as 0.
            let up = format!(
                "{:.4},{:.4},{:.4}",
                r.up[0] + 0.0,
                r.up[1] + 0.0,
                r.up[2] + 0.0
            );
            let from = match r.source {
                Source::PrincipalAxis => "principal axis",
                Source::RestingFace => "resting face",
                Source::Spread => "spread",
            };
            s += &format!(
                "  {:>4}  {:<25} {:<15} {:>9.1}  {:<19} {:>10}\n",
                r.rank,
                up,
                from,
                r.posed_height_mm,
                if works.is_empty() {
                    format!("none: {}", v.reasons.codes[0].replace('_', " "))
                } else {
                    works.join(", ")
                },
                v.gm_mm.map_or("-".into(), |g| format!("{g:.2}"))
            );
        }
        s += &format!("wall time {:.0} ms\n", self.wall_ms);
        s
    }
}
