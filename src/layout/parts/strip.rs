//! The alignment strip: the side of its registration edge and the height of its band (the choice
//! with the smallest pieces, preferring ones where every piece fits the sheet), and how it joins
//! each layer: running on into the wood the band meets, or a strut when the band misses the layer.

use crate::design::{DesignFile, LayerDesign};
use crate::layout::parts::geom::{bar, nearest_points, rect};
use crate::layout::parts::{Builder, Joint, PartsOptions, StripInfo, StrutInfo, StrutKind};
use crate::util::geom2d::{self, BoolOp, Grid, MultiPolygon, Polygon};
use crate::{Error, Result};

impl<'a> Builder<'a> {
    /// Chooses the strip frame and band for `design` and the grid the pieces are built on.
    pub(super) fn new(design: &'a DesignFile, opts: &'a PartsOptions) -> Result<Self> {
        let w = opts.strip_width_mm;
        let sw = opts.strut_width_mm;
        // The strip's free end only has to clear the wood of every layer (the registration edge must
        // not touch wood); a layer whose own wood starts farther in carries its label there.
        let margin = (0.15 * w).min(1.0);
        let clearance = (3.0f64).max(0.5 * sw + 1.0);
        let free_length_mm = opts.strip_free_mm.map_or(clearance, |f| f.max(clearance));
        let Some((turns, v0, turned, ext)) = choose_frame(&design.layers, opts, free_length_mm)
        else {
            return Err(Error::Invalid("no strip frame".into()));
        };
        let u_reg = ext[0] - free_length_mm;
        let strip = StripInfo {
            quarter_turns: turns,
            u_reg_mm: u_reg,
            v0_mm: v0,
            width_mm: w,
            free_length_mm,
        };
        let max_abs = [
            u_reg.abs(),
            ext[1].abs() + w + sw,
            ext[2].abs() + w + sw,
            ext[3].abs() + w + sw,
            (v0 + w).abs(),
            v0.abs(),
        ]
        .into_iter()
        .fold(0.0, f64::max)
            + 4.0 * (sw + w + opts.kerf_mm);
        Ok(Builder {
            name: &design.name,
            opts,
            strip,
            turned,
            ext,
            clearance,
            margin,
            ext_mm: (0.5 * sw).min(1.0),
            grid: Grid::covering(max_abs),
            pivot: 0,
        })
    }

    /// How the strip joins layer `li` (its `parts`, strip frame): it runs on into the wood it meets
    /// first, or, when the band misses the layer, a strut (pushed onto `struts`) bridges to the
    /// nearest part. `None` for a layer without a vertex.
    pub(super) fn joint(
        &self,
        li: usize,
        parts: &[Polygon],
        struts: &mut Vec<StrutInfo>,
    ) -> Option<Joint> {
        match self.strip_hit(parts) {
            Some((u_hit, pi)) => Some(self.run_on(&parts[pi], u_hit, pi)),
            None => self.strip_strut(li, parts, struts),
        }
    }

    /// Which part the strip meets first (leftmost wood in the band), and where (u, mm).
    fn strip_hit(&self, parts: &[Polygon]) -> Option<(f64, usize)> {
        let StripInfo {
            u_reg_mm: u_reg,
            v0_mm: v0,
            width_mm: w,
            ..
        } = self.strip;
        let band_far = rect(u_reg - 1.0, v0, self.ext[2] + 1.0, v0 + w);
        let mut hit: Option<(f64, usize)> = None;
        for (pi, p) in parts.iter().enumerate() {
            let inter = geom2d::boolean(
                &self.grid,
                std::slice::from_ref(p),
                &[Polygon {
                    outer: band_far.clone(),
                    holes: vec![],
                }],
                BoolOp::Intersection,
            );
            let umin = inter
                .iter()
                .flat_map(|q| q.outer.iter())
                .map(|p| p[0])
                .fold(f64::INFINITY, f64::min);
            if umin.is_finite() && hit.is_none_or(|(u, _)| umin < u) {
                hit = Some((umin, pi));
            }
        }
        hit
    }

    /// The strip running into `part` (number `pi`), met at `u_hit`.
    fn run_on(&self, part: &Polygon, u_hit: f64, pi: usize) -> Joint {
        let StripInfo {
            u_reg_mm: u_reg,
            v0_mm: v0,
            width_mm: w,
            ..
        } = self.strip;
        // Run on until the wood spans the band's width (capped), for a sturdy joint.
        let mut u_end = u_hit;
        for k in 0..9 {
            let y = v0 + w * (k as f64 + 0.5) / 9.0;
            if let Some(x) = first_crossing(part, y, u_reg)
                && x > u_end
            {
                u_end = x;
            }
        }
        let u_end = u_end.min(u_hit + w) + self.ext_mm;
        Joint {
            ring: rect(u_reg, v0, u_end, v0 + w),
            part: pi,
            free_end: u_hit,
            bar: None,
        }
    }

    /// The band misses this layer: a strut from the strip to the nearest part.
    fn strip_strut(
        &self,
        li: usize,
        parts: &[Polygon],
        struts: &mut Vec<StrutInfo>,
    ) -> Option<Joint> {
        let StripInfo {
            u_reg_mm: u_reg,
            v0_mm: v0,
            width_mm: w,
            ..
        } = self.strip;
        let sw = self.opts.strut_width_mm;
        let ext_mm = self.ext_mm;
        let mut best: Option<(f64, [f64; 2], usize)> = None;
        for (pi, p) in parts.iter().enumerate() {
            for r in std::iter::once(&p.outer).chain(&p.holes) {
                for &q in r {
                    let dv = if q[1] > v0 + w {
                        q[1] - v0 - w
                    } else {
                        v0 - q[1]
                    };
                    if best.is_none_or(|(d, _, _)| dv < d) {
                        best = Some((dv, q, pi));
                    }
                }
            }
        }
        let (_, q, pi) = best?;
        let ring = rect(u_reg, v0, q[0] + 0.5 * sw + ext_mm, v0 + w);
        let strip_poly = Polygon {
            outer: ring.clone(),
            holes: vec![],
        };
        let (_, a, b) = nearest_points(&strip_poly, &parts[pi]);
        let dir = [0.0, if q[1] > v0 { 1.0 } else { -1.0 }];
        let bar_ring = bar(a, b, sw, ext_mm, dir);
        struts.push(StrutInfo {
            layer: li,
            a: pi,
            b: pi,
            kind: StrutKind::Strip,
            ends_mm: [a, b],
        });
        Some(Joint {
            ring,
            part: pi,
            free_end: a[0] - 0.5 * sw,
            bar: Some(bar_ring),
        })
    }
}

/// The side of the registration edge and the band: the frame (a quarter turn of the layer frame)
/// and band with the smallest pieces, preferring those where every piece fits the sheet. Returns
/// the quarter turns, the band's v0, the layers turned into the frame and their wood extent.
fn choose_frame(
    layers: &[LayerDesign],
    opts: &PartsOptions,
    free_length_mm: f64,
) -> Option<(u32, f64, Vec<MultiPolygon>, [f64; 4])> {
    let w = opts.strip_width_mm;
    // (quarter turns, band v0, its score, the turned layers, their wood extent)
    type Frame = (u32, f64, BandScore, Vec<MultiPolygon>, [f64; 4]);
    let mut best: Option<Frame> = None;
    for turns in 0..4u32 {
        if opts.strip_side.is_some_and(|t| t % 4 != turns) {
            continue;
        }
        let turned: Vec<MultiPolygon> = layers
            .iter()
            .map(|l| {
                l.parts
                    .iter()
                    .map(|p| p.transformed(90.0 * turns as f64, [0.0, 0.0]))
                    .collect()
            })
            .collect();
        let ext = wood_extent(&turned);
        let (v0, score) = choose_band(&turned, w, ext, ext[0] - free_length_mm, opts);
        if best.as_ref().is_none_or(|b| score.better_than(&b.2)) {
            best = Some((turns, v0, score, turned, ext));
        }
    }
    best.map(|(turns, v0, _, turned, ext)| (turns, v0, turned, ext))
}

/// The bounding box of all wood of `layers` (mm); infinite when there is none.
fn wood_extent(layers: &[MultiPolygon]) -> [f64; 4] {
    let mut ext = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for b in layers.iter().flatten().map(Polygon::bbox) {
        ext = [
            ext[0].min(b[0]),
            ext[1].min(b[1]),
            ext[2].max(b[2]),
            ext[3].max(b[3]),
        ];
    }
    ext
}

/// Smallest u >= `from` where the line v = `y` enters `p`, if it does.
fn first_crossing(p: &Polygon, y: f64, from: f64) -> Option<f64> {
    let mut best: Option<f64> = None;
    for r in std::iter::once(&p.outer).chain(&p.holes) {
        let n = r.len();
        for i in 0..n {
            let (s, t) = (r[i], r[(i + 1) % n]);
            if (s[1] > y) != (t[1] > y) {
                let x = s[0] + (y - s[1]) * (t[0] - s[0]) / (t[1] - s[1]);
                if x >= from && best.is_none_or(|b| x < b) {
                    best = Some(x);
                }
            }
        }
    }
    best
}

/// How good a strip frame and band are; see [`BandScore::better_than`].
#[derive(Debug, Clone, Copy)]
struct BandScore {
    /// Pieces whose bounding box (plus the kerf) fits no orientation of `PartsOptions::fit_mm`.
    misfits: usize,
    /// Sum of the pieces' bounding-box areas (mm2): long strips and bands outside a layer cost.
    bbox_area_mm2: f64,
    /// Layers with wood across the band (on three lines in it, summed).
    crossings: usize,
    /// Distance of the band from the middle of the wood (mm).
    off_middle_mm: f64,
}

impl BandScore {
    /// Fewer misfits, then a smaller bounding-box sum (beyond rounding), then more crossings, then
    /// nearer the middle.
    fn better_than(&self, o: &BandScore) -> bool {
        if self.misfits != o.misfits {
            return self.misfits < o.misfits;
        }
        let tol = 1e-9 * self.bbox_area_mm2.max(o.bbox_area_mm2);
        if (self.bbox_area_mm2 - o.bbox_area_mm2).abs() > tol {
            return self.bbox_area_mm2 < o.bbox_area_mm2;
        }
        if self.crossings != o.crossings {
            return self.crossings > o.crossings;
        }
        self.off_middle_mm < o.off_middle_mm - 1e-9
    }
}

/// The strip band's lower edge in a frame with the registration line at `u = u_reg`, and its
/// score: every piece's bounding box runs from the registration line to its far wood and spans
/// its wood and the band (a band missing a layer costs the strut bridging the gap).
fn choose_band(
    layers: &[MultiPolygon],
    w: f64,
    ext: [f64; 4],
    u_reg: f64,
    opts: &PartsOptions,
) -> (f64, BandScore) {
    let costs = BandCosts {
        boxes: layers
            .iter()
            .filter(|l| !l.is_empty())
            .map(|l| wood_extent(std::slice::from_ref(l)))
            .collect(),
        spans: layers
            .iter()
            .map(|l| {
                l.iter()
                    .map(|p| {
                        let b = p.bbox();
                        [b[1], b[3]]
                    })
                    .collect()
            })
            .collect(),
        w,
        u_reg,
        mid: 0.5 * (ext[1] + ext[3] - w),
        opts,
    };
    let (lo, hi) = (ext[1], (ext[3] - w).max(ext[1]));
    let n = (((hi - lo) / (0.25 * w)).ceil() as usize).clamp(1, 400);
    let mut best: Option<(f64, BandScore)> = None;
    for k in 0..=n {
        let v0 = lo + (hi - lo) * k as f64 / n as f64;
        let score = costs.score(v0);
        if best.as_ref().is_none_or(|b| score.better_than(&b.1)) {
            best = Some((v0, score));
        }
    }
    best.unwrap_or((
        lo,
        BandScore {
            misfits: 0,
            bbox_area_mm2: 0.0,
            crossings: 0,
            off_middle_mm: 0.0,
        },
    ))
}

/// What a band's score is computed from.
struct BandCosts<'a> {
    /// Bounding box of each layer with wood (mm).
    boxes: Vec<[f64; 4]>,
    /// Per layer: the v range of each part (mm).
    spans: Vec<Vec<[f64; 2]>>,
    /// Band width (mm).
    w: f64,
    /// The registration line (mm).
    u_reg: f64,
    /// The band's v0 in the middle of the wood (mm).
    mid: f64,
    opts: &'a PartsOptions,
}

impl BandCosts<'_> {
    /// The score of the band with lower edge `v0`.
    fn score(&self, v0: f64) -> BandScore {
        let w = self.w;
        // The cut path adds half the kerf on each side; struts stay within the wood's bounding box.
        let pad = self.opts.kerf_mm;
        let fits = |du: f64, dv: f64| match self.opts.fit_mm {
            None => true,
            Some([fw, fh]) => (du <= fw && dv <= fh) || (dv <= fw && du <= fh),
        };
        let mut score = BandScore {
            misfits: 0,
            bbox_area_mm2: 0.0,
            crossings: 0,
            off_middle_mm: (v0 - self.mid).abs(),
        };
        for b in &self.boxes {
            let du = b[2] - self.u_reg + pad;
            let dv = b[3].max(v0 + w) - b[1].min(v0) + pad;
            score.bbox_area_mm2 += du * dv;
            if !fits(du, dv) {
                score.misfits += 1;
            }
        }
        // A connected part's outline crosses every horizontal line within its v range.
        score.crossings = [0.1, 0.5, 0.9]
            .iter()
            .map(|f| {
                let y = v0 + f * w;
                self.spans
                    .iter()
                    .filter(|s| s.iter().any(|r| r[0] < y && y < r[1]))
                    .count()
            })
            .sum();
        score
    }
}
