//! Parts: every designed layer turned into the pieces that are actually cut (paper Sec. 7.4).
//!
//! For each layer of a [`DesignFile`], the disconnected parts are joined by struts (a spade Delaunay
//! triangulation over one point inside each part, reduced to its minimum spanning tree by default,
//! minus the struts the user drops), every layer gets the alignment strip at the same layer-plane
//! coordinates, reaching from a common registration line `u = u_reg_mm` to the wood, and each
//! piece gets its label, optional glue guide and kerf-compensated cut path. The registration edge
//! is on whichever of the four sides, and the band at whichever height, gives the smallest
//! pieces (sum of bounding boxes), preferring choices where every piece fits the sheet.
//!
//! Guarantees of [`Parts`]: every piece's `outline` is one polygon (parts, struts and strip unioned
//! by i_overlay on one grid); the strip band `v in [v0_mm, v0_mm + width_mm]` from `u_reg_mm` is
//! inside one piece of every layer with wood (strip frame, [`StripInfo`]); each strut joins the nearest boundary points of the
//! two parts it connects; score lines are the parts' boundaries inside the scaffolding, so breaking
//! the scaffolding off along them restores the designed parts; labels lie on the strip's run up to
//! the piece's wood when they fit there, else on a face glued to a neighbouring layer. Struts and strip are
//! scaffolding: they are not part of the design's mass. All in the layer frame, mm.

use std::fmt;
use std::str::FromStr;

use crate::design::DesignFile;
use crate::layout::job::{JobPart, Polyline};
use crate::util::dsu::Dsu;
use crate::util::geom2d::{self, BoolOp, Fill, Grid, MultiPolygon, Polygon, Ring};
use crate::{Error, Result};

/// Which triangulation edges become struts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StrutMode {
    /// The minimum spanning tree of the Delaunay graph, weighted by the gap between parts.
    #[default]
    Mst,
    /// Every Delaunay edge (stiffer, more scaffolding).
    Delaunay,
}

impl FromStr for StrutMode {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "mst" => Ok(StrutMode::Mst),
            "delaunay" => Ok(StrutMode::Delaunay),
            _ => Err(Error::Invalid(format!(
                "--struts {s:?}: expected mst or delaunay"
            ))),
        }
    }
}

/// A strut the user removes: between parts `a` and `b` (0 = part A) of layer `layer`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct DropStrut {
    /// Layer index (0 = bottom).
    pub layer: usize,
    /// First part (index into the layer's parts).
    pub a: usize,
    /// Second part.
    pub b: usize,
}

impl FromStr for DropStrut {
    type Err = Error;
    /// Parses `LAYER:A-B`, e.g. `12:A-C` (part letters as in the piece ids).
    fn from_str(s: &str) -> Result<Self> {
        let bad = || {
            Error::Invalid(format!(
                "--drop-strut {s:?}: expected LAYER:A-B, e.g. 12:A-B (layer number, two part letters)"
            ))
        };
        let (layer, pair) = s.split_once(':').ok_or_else(bad)?;
        let (a, b) = pair.split_once('-').ok_or_else(bad)?;
        let layer = layer.trim().parse::<usize>().map_err(|_| bad())?;
        let a = letter_index(a.trim()).ok_or_else(bad)?;
        let b = letter_index(b.trim()).ok_or_else(bad)?;
        if a == b {
            return Err(bad());
        }
        Ok(DropStrut { layer, a, b })
    }
}

impl fmt::Display for DropStrut {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}-{}",
            self.layer,
            part_letter(self.a),
            part_letter(self.b)
        )
    }
}

/// How the pieces are made.
#[derive(Debug, Clone, PartialEq)]
pub struct PartsOptions {
    /// Which Delaunay edges become struts.
    pub struts: StrutMode,
    /// Strut width (mm).
    pub strut_width_mm: f64,
    /// Struts to leave out.
    pub drop_struts: Vec<DropStrut>,
    /// Alignment strip width (mm).
    pub strip_width_mm: f64,
    /// Laser kerf (mm); 0 when the machine compensates kerf itself.
    pub kerf_mm: f64,
    /// Cap height of engraved labels (mm); shrunk where the space is smaller.
    pub label_height_mm: f64,
    /// Engrave the outline of layer i+1 on layer i.
    pub glue_guide: bool,
    /// The largest piece the sheet takes, `[width, height]` (mm, e.g. the usable sheet): the
    /// strip's side and band are chosen so every piece fits when some choice allows it.
    pub fit_mm: Option<[f64; 2]>,
    /// Forces the registration edge's side: quarter turns (0..=3) from the layer frame to the
    /// strip frame (0: low x, 1: high y, 2: high x, 3: low y); `None` chooses.
    pub strip_side: Option<u32>,
    /// Length of the strip's free end beyond all wood (mm); at least (and by default) the clearance
    /// max(3, strut width / 2 + 1).
    pub strip_free_mm: Option<f64>,
}

impl Default for PartsOptions {
    fn default() -> Self {
        PartsOptions {
            struts: StrutMode::Mst,
            strut_width_mm: 4.0,
            drop_struts: Vec::new(),
            strip_width_mm: 8.0,
            kerf_mm: 0.15,
            label_height_mm: 5.0,
            glue_guide: true,
            fit_mm: None,
            strip_side: None,
            strip_free_mm: None,
        }
    }
}

impl PartsOptions {
    /// Checks the widths, kerf and label height.
    pub fn validate(&self) -> Result<()> {
        let positive = |v: f64, flag: &str| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(Error::Invalid(format!(
                    "{flag} {v}: must be a positive length in mm"
                )))
            }
        };
        positive(self.strut_width_mm, "--strut-width")?;
        positive(self.strip_width_mm, "--strip-width")?;
        positive(self.label_height_mm, "--label-height")?;
        if !(self.kerf_mm >= 0.0 && self.kerf_mm.is_finite()) {
            return Err(Error::Invalid(format!(
                "--kerf {}: must be 0 or a positive width in mm",
                self.kerf_mm
            )));
        }
        Ok(())
    }
}

/// One piece to cut: the layer's wood plus its scaffolding, in the layer frame (mm).
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    /// `L012` when the layer is one piece, `L012-B` when dropped struts leave several.
    pub id: String,
    /// Layer index (0 = bottom).
    pub layer: usize,
    /// The piece as designed: parts + struts + strip (layer frame, mm).
    pub outline: Polygon,
    /// Kerf-compensated cut path: `outline` offset by kerf/2 (outer ring out, holes in).
    pub cut: Polygon,
    /// Score marks where struts and the strip meet the parts.
    pub score: Vec<Polyline>,
    /// Label and glue guide strokes.
    pub engrave: Vec<Polyline>,
}

impl Piece {
    /// The job part in the layer frame: the cut path as outer and inner cuts, plus score and engrave.
    pub fn to_job_part(&self) -> JobPart {
        let mut p = crate::layout::job::cut_job_part(&self.id, &self.cut);
        p.score = self.score.clone();
        p.engrave = self.engrave.clone();
        p
    }
}

/// What a strut connects.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StrutKind {
    /// Between parts `a` and `b` of the layer.
    Parts,
    /// From the alignment strip to part `a` (a layer the strip band misses); `b == a`.
    Strip,
}

/// One strut as built.
#[derive(Debug, Clone, PartialEq)]
pub struct StrutInfo {
    /// Layer index.
    pub layer: usize,
    /// First part (index into the layer's parts).
    pub a: usize,
    /// Second part (equal to `a` for a strip strut).
    pub b: usize,
    /// What it connects.
    pub kind: StrutKind,
    /// The nearest boundary points it joins (mm, layer frame): on `a` (or the strip) and on `b`.
    pub ends_mm: [[f64; 2]; 2],
}

impl StrutInfo {
    /// Length between the joined boundary points (mm): the gap it bridges.
    pub fn length_mm(&self) -> f64 {
        dist(self.ends_mm[0], self.ends_mm[1])
    }
}

/// The alignment strip's fixed place, shared by every layer, in the strip frame (mm): the layer
/// frame turned counter-clockwise by `quarter_turns` x 90 degrees, so that the registration edge
/// is the line `u = u_reg_mm` on the low-u side of all wood, whichever side of the layer it is on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StripInfo {
    /// Quarter turns (0..=3, counter-clockwise) from the layer frame to the strip frame.
    pub quarter_turns: u32,
    /// The registration line `u = u_reg_mm` (strip frame): every strip starts there.
    pub u_reg_mm: f64,
    /// Lower edge of the band (mm).
    pub v0_mm: f64,
    /// Band width (mm): the strip spans `v in [v0_mm, v0_mm + width_mm]`.
    pub width_mm: f64,
    /// Length of the strip's free end (mm) kept clear of wood on every layer.
    pub free_length_mm: f64,
}

impl StripInfo {
    /// A layer-frame point in the strip frame (mm).
    pub fn to_strip_frame(&self, p: [f64; 2]) -> [f64; 2] {
        geom2d::rotate_translate(p, 90.0 * self.quarter_turns as f64, [0.0, 0.0])
    }

    /// A strip-frame point in the layer frame (mm).
    pub fn to_layer_frame(&self, p: [f64; 2]) -> [f64; 2] {
        geom2d::rotate_translate(p, -90.0 * self.quarter_turns as f64, [0.0, 0.0])
    }
}

/// Every piece of every layer.
#[derive(Debug, Clone, PartialEq)]
pub struct Parts {
    /// Pieces, by layer, then by letter.
    pub pieces: Vec<Piece>,
    /// Struts, by layer.
    pub struts: Vec<StrutInfo>,
    /// The alignment strip.
    pub strip: StripInfo,
}

/// Part letters: A..Z, then AA, AB, ...
pub fn part_letter(i: usize) -> String {
    let mut n = i + 1;
    let mut s = Vec::new();
    while n > 0 {
        n -= 1;
        s.push(b'A' + (n % 26) as u8);
        n /= 26;
    }
    s.reverse();
    String::from_utf8(s).unwrap_or_default()
}

fn letter_index(s: &str) -> Option<usize> {
    if s.is_empty() || !s.bytes().all(|c| c.is_ascii_uppercase()) {
        return None;
    }
    let mut n = 0usize;
    for c in s.bytes() {
        n = n.checked_mul(26)?.checked_add((c - b'A') as usize + 1)?;
    }
    Some(n - 1)
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
}

/// Closest points `(on a, on b)` of two segments that do not cross, and their distance (mm).
fn segment_closest(
    a: [f64; 2],
    b: [f64; 2],
    c: [f64; 2],
    d: [f64; 2],
) -> (f64, [f64; 2], [f64; 2]) {
    let proj = |p: [f64; 2], s0: [f64; 2], s1: [f64; 2]| {
        let e = [s1[0] - s0[0], s1[1] - s0[1]];
        let l2 = e[0] * e[0] + e[1] * e[1];
        let t = if l2 > 0.0 {
            (((p[0] - s0[0]) * e[0] + (p[1] - s0[1]) * e[1]) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        [s0[0] + t * e[0], s0[1] + t * e[1]]
    };
    let cands = [
        (a, proj(a, c, d)),
        (b, proj(b, c, d)),
        (proj(c, a, b), c),
        (proj(d, a, b), d),
    ];
    let mut best = (f64::INFINITY, a, c);
    for (p, q) in cands {
        let l = dist(p, q);
        if l < best.0 {
            best = (l, p, q);
        }
    }
    best
}

/// Nearest boundary points between two disjoint polygons (all rings), and the gap (mm).
fn nearest_points(a: &Polygon, b: &Polygon) -> (f64, [f64; 2], [f64; 2]) {
    let ra: Vec<&Ring> = std::iter::once(&a.outer).chain(&a.holes).collect();
    let rb: Vec<&Ring> = std::iter::once(&b.outer).chain(&b.holes).collect();
    let mut best = (f64::INFINITY, [0.0; 2], [0.0; 2]);
    for r in &ra {
        for s in &rb {
            let (n, m) = (r.len(), s.len());
            for i in 0..n {
                let (p, q) = (r[i], r[(i + 1) % n]);
                let bx = [
                    p[0].min(q[0]),
                    p[1].min(q[1]),
                    p[0].max(q[0]),
                    p[1].max(q[1]),
                ];
                for j in 0..m {
                    let (u, w) = (s[j], s[(j + 1) % m]);
                    // Boxes already farther apart than the best gap cannot improve it.
                    let gx = (u[0].min(w[0]) - bx[2]).max(bx[0] - u[0].max(w[0]));
                    let gy = (u[1].min(w[1]) - bx[3]).max(bx[1] - u[1].max(w[1]));
                    if gx.max(gy) >= best.0 {
                        continue;
                    }
                    let c = segment_closest(p, q, u, w);
                    if c.0 < best.0 {
                        best = c;
                    }
                }
            }
        }
    }
    best
}

/// The widest horizontal run inside `p` on `lines - 1` evenly spaced scanlines: `(x0, x1, y)` (mm).
/// The first widest run wins ties.
fn widest_span(p: &Polygon, lines: usize) -> Option<(f64, f64, f64)> {
    let b = p.bbox();
    let mut best: Option<(f64, (f64, f64, f64))> = None;
    for k in 1..lines {
        let y = b[1] + (b[3] - b[1]) * k as f64 / lines as f64;
        let mut xs = Vec::new();
        for r in std::iter::once(&p.outer).chain(&p.holes) {
            let n = r.len();
            for i in 0..n {
                let (s, t) = (r[i], r[(i + 1) % n]);
                if (s[1] > y) != (t[1] > y) {
                    xs.push(s[0] + (y - s[1]) * (t[0] - s[0]) / (t[1] - s[1]));
                }
            }
        }
        xs.sort_by(f64::total_cmp);
        for w in xs.chunks_exact(2) {
            let len = w[1] - w[0];
            if best.is_none_or(|(l, _)| len > l) {
                best = Some((len, (w[0], w[1], y)));
            }
        }
    }
    best.map(|(_, s)| s)
}

/// A point strictly inside `p`: the middle of the widest span of a horizontal line through it.
fn interior_point(p: &Polygon) -> [f64; 2] {
    let b = p.bbox();
    // A few lines, so a thin waist at mid-height does not decide alone.
    widest_span(p, 8)
        .map(|(x0, x1, y)| [0.5 * (x0 + x1), y])
        .unwrap_or([0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3])])
}

/// The rectangle of width `w` along `p`-`q`, extended by `ext` beyond both ends (CCW ring).
fn bar(p: [f64; 2], q: [f64; 2], w: f64, ext: f64, fallback_dir: [f64; 2]) -> Ring {
    let l = dist(p, q);
    let d = if l > 1e-9 {
        [(q[0] - p[0]) / l, (q[1] - p[1]) / l]
    } else {
        let fl = (fallback_dir[0].hypot(fallback_dir[1])).max(1e-300);
        [fallback_dir[0] / fl, fallback_dir[1] / fl]
    };
    let n = [-d[1] * 0.5 * w, d[0] * 0.5 * w];
    let a = [p[0] - d[0] * ext, p[1] - d[1] * ext];
    let b = [q[0] + d[0] * ext, q[1] + d[1] * ext];
    let ring = vec![
        [a[0] - n[0], a[1] - n[1]],
        [b[0] - n[0], b[1] - n[1]],
        [b[0] + n[0], b[1] + n[1]],
        [a[0] + n[0], a[1] + n[1]],
    ];
    ccw(ring)
}

fn rect(u0: f64, v0: f64, u1: f64, v1: f64) -> Ring {
    vec![[u0, v0], [u1, v0], [u1, v1], [u0, v1]]
}

fn ccw(mut r: Ring) -> Ring {
    if geom2d::ring_signed_area(&r) < 0.0 {
        r.reverse();
    }
    r
}

/// The parts of the closed `rings` strictly inside `shape` (non-zero fill), as open polylines.
fn clip_rings_inside(grid: &Grid, rings: &[&[[f64; 2]]], shape: &[&[[f64; 2]]]) -> Vec<Polyline> {
    use i_overlay::core::fill_rule::FillRule;
    use i_overlay::float::string_overlay::FloatStringOverlay;
    use i_overlay::string::clip::ClipRule;
    if rings.is_empty() || shape.is_empty() {
        return Vec::new();
    }
    let cap = rings.iter().chain(shape).map(|r| r.len() + 1).sum();
    let mut ov: FloatStringOverlay<[f64; 2], i32> =
        FloatStringOverlay::with_adapter(grid.adapter(), cap);
    for r in shape.iter().filter(|r| r.len() >= 3) {
        ov = ov.unsafe_add_shape_contour(r);
    }
    for r in rings.iter().filter(|r| r.len() >= 2) {
        let mut closed = r.to_vec();
        closed.push(r[0]);
        ov = ov.unsafe_add_string_line(&closed);
    }
    let rule = ClipRule {
        invert: false,
        boundary_included: false,
    };
    ov.clip_string_lines_with_solver(FillRule::NonZero, rule, Default::default())
        .into_iter()
        .filter(|p| p.len() >= 2)
        .map(|points| Polyline {
            points,
            closed: false,
        })
        .collect()
}

/// `p` grown by `d` mm (outer ring out, holes in) with round joins, on `grid`; `p` itself for d = 0.
fn outset(grid: &Grid, p: &Polygon, d: f64) -> Result<Polygon> {
    use i_overlay::mesh::float::outline::offset::OutlineOffset;
    use i_overlay::mesh::float::style::{LineJoin, OutlineStyle};
    if d <= 0.0 {
        return Ok(p.clone());
    }
    let contours: Vec<Vec<[f64; 2]>> = geom2d::rings(std::slice::from_ref(p))
        .into_iter()
        .map(<[_]>::to_vec)
        .collect();
    let style = OutlineStyle::new(d)
        .line_join(LineJoin::Round(geom2d::ROUND_JOIN_STEP_RAD))
        .math(i_overlay::mesh::math::MathMode::Float);
    let shapes = contours.outline(&style);
    let flat: Vec<Vec<[f64; 2]>> = shapes.into_iter().flatten().collect();
    let refs: Vec<&[[f64; 2]]> = flat.iter().map(Vec::as_slice).collect();
    let mut mp = geom2d::normalize(grid, &refs, Fill::NonZero);
    // Growing a connected polygon keeps it connected; the largest piece is the cut path.
    mp.sort_by(|a, b| b.area().total_cmp(&a.area()));
    mp.into_iter()
        .next()
        .ok_or_else(|| Error::Invalid("kerf offset produced an empty cut path".into()))
}

/// The strokes of `text` scaled down (never up) to fit the box `[u0, v0, u1, v1]` and centred in it;
/// empty when the box is degenerate.
fn fit_text(text: &str, height_mm: f64, bx: [f64; 4], left_align: bool) -> Vec<Polyline> {
    let probe = crate::layout::labels::text_polylines(text, height_mm, [0.0, 0.0]);
    let b = crate::layout::job::polylines_bbox(&probe);
    let (bw, bh) = (b[2] - b[0], b[3] - b[1]);
    let (aw, ah) = (bx[2] - bx[0], bx[3] - bx[1]);
    if !(bw > 0.0 && bh > 0.0 && aw > 0.0 && ah > 0.0) {
        return Vec::new();
    }
    let s = (aw / bw).min(ah / bh).min(1.0);
    let lines = crate::layout::labels::text_polylines(text, height_mm * s, [0.0, 0.0]);
    let b = crate::layout::job::polylines_bbox(&lines);
    let (w, h) = (b[2] - b[0], b[3] - b[1]);
    let u = if left_align {
        bx[0]
    } else {
        0.5 * (bx[0] + bx[2] - w)
    };
    let t = [u - b[0], 0.5 * (bx[1] + bx[3] - h) - b[1]];
    lines
        .into_iter()
        .map(|l| Polyline {
            points: l
                .points
                .iter()
                .map(|p| [p[0] + t[0], p[1] + t[1]])
                .collect(),
            closed: false,
        })
        .collect()
}

/// A label box on the wood of `region` (e.g. a glued face): the widest horizontal span of the
/// region eroded by half the box height, so the whole box stays on wood. `None` if nothing fits.
fn label_box_on(grid: &Grid, region: &[Polygon], height_mm: f64) -> Option<[f64; 4]> {
    let mut h = height_mm;
    for _ in 0..4 {
        // Text with descenders is about 1.45 cap heights tall; keep that band on wood.
        let half = 0.75 * h;
        let core = geom2d::inset(grid, region, half);
        let mut best: Option<(f64, [f64; 4])> = None;
        for p in &core {
            if let Some((x0, x1, y)) = widest_span(p, 16)
                && best.is_none_or(|(l, _)| x1 - x0 > l)
            {
                best = Some((x1 - x0, [x0, y - 0.7 * h, x1, y + 0.7 * h]));
            }
        }
        if let Some((len, bx)) = best
            && len > h
        {
            return Some(bx);
        }
        h *= 0.5;
    }
    None
}

/// Per-layer result of the strut stage.
struct LayerPlan {
    /// Piece label (0..k) of each part.
    piece_of: Vec<usize>,
    pieces: usize,
    /// Strut bars per piece.
    bars: Vec<Vec<Ring>>,
}

/// Builds every piece of every layer of `design`.
pub fn build(design: &DesignFile, opts: &PartsOptions) -> Result<Parts> {
    opts.validate()?;
    let w = opts.strip_width_mm;
    let sw = opts.strut_width_mm;
    let layers = &design.layers;
    for d in &opts.drop_struts {
        if d.layer >= layers.len() {
            return Err(Error::Invalid(format!(
                "--drop-strut {d}: the design has layers 0 to {}",
                layers.len().saturating_sub(1)
            )));
        }
    }
    if layers.iter().all(|l| l.parts.is_empty()) {
        return Err(Error::Invalid(format!(
            "design {:?}: no layer has any wood to cut",
            design.name
        )));
    }
    // The strip's free end only has to clear the wood of every layer (the registration edge must
    // not touch wood); a layer whose own wood starts farther in carries its label there.
    let margin = (0.15 * w).min(1.0);
    let clearance = (3.0f64).max(0.5 * sw + 1.0);
    let free_length_mm = opts.strip_free_mm.map_or(clearance, |f| f.max(clearance));
    // The side of the registration edge and the band: the frame (a quarter turn of the layer
    // frame) and band with the smallest pieces, preferring those where every piece fits the sheet.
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
    let Some((turns, v0, _, turned, ext)) = best else {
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
    let grid = Grid::covering(max_abs);
    let ext_mm = (0.5 * sw).min(1.0);

    let mut pieces = Vec::new();
    let mut struts = Vec::new();
    for (li, parts) in turned.iter().enumerate() {
        if parts.is_empty() {
            continue;
        }
        let plan = plan_struts(li, parts, opts, ext_mm, &mut struts)?;
        // Which piece the strip meets first (leftmost wood in the band).
        let band_far = rect(u_reg - 1.0, v0, ext[2] + 1.0, v0 + w);
        let mut hit: Option<(f64, usize)> = None;
        for (pi, p) in parts.iter().enumerate() {
            let inter = geom2d::boolean(
                &grid,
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
        // The strip rectangle, the piece it joins, and where its free end stops.
        let (strip_ring, strip_part, free_end, strip_bar) = match hit {
            Some((u_hit, pi)) => {
                // Run on until the wood spans the band's width (capped), for a sturdy joint.
                let mut u_end = u_hit;
                for k in 0..9 {
                    let y = v0 + w * (k as f64 + 0.5) / 9.0;
                    if let Some(x) = first_crossing(&parts[pi], y, u_reg)
                        && x > u_end
                    {
                        u_end = x;
                    }
                }
                let u_end = u_end.min(u_hit + w) + ext_mm;
                (rect(u_reg, v0, u_end, v0 + w), pi, u_hit, None)
            }
            None => {
                // The band misses this layer: a strut from the strip to the nearest part.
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
                let Some((_, q, pi)) = best else { continue };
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
                (ring, pi, a[0] - 0.5 * sw, Some(bar_ring))
            }
        };
        let strip_piece = plan.piece_of[strip_part];
        for k in 0..plan.pieces {
            let members: Vec<usize> = (0..parts.len())
                .filter(|&i| plan.piece_of[i] == k)
                .collect();
            let wood: MultiPolygon = members.iter().map(|&i| parts[i].clone()).collect();
            let mut scaffold: Vec<Ring> = plan.bars[k].clone();
            if k == strip_piece {
                scaffold.push(strip_ring.clone());
                if let Some(b) = &strip_bar {
                    scaffold.push(b.clone());
                }
            }
            let scaffold_mp: MultiPolygon = scaffold
                .iter()
                .map(|r| Polygon {
                    outer: r.clone(),
                    holes: vec![],
                })
                .collect();
            let id = if plan.pieces == 1 {
                format!("L{li:03}")
            } else {
                format!("L{li:03}-{}", part_letter(k))
            };
            let joined = geom2d::boolean(&grid, &wood, &scaffold_mp, BoolOp::Union);
            if joined.len() != 1 {
                return Err(Error::Invalid(format!(
                    "layer {li}, piece {id}: struts and strip left {} separate pieces of wood; \
                     try a wider --strut-width",
                    joined.len()
                )));
            }
            let outline = joined.into_iter().next().unwrap_or_default();
            let cut = outset(&grid, &outline, 0.5 * opts.kerf_mm)?;
            let wood_rings = geom2d::rings(&wood);
            let scaffold_rings: Vec<&[[f64; 2]]> = scaffold.iter().map(Vec::as_slice).collect();
            let score = clip_rings_inside(&grid, &wood_rings, &scaffold_rings);
            let text = format!("{} {id}", design.name);
            // The strip's run up to this layer's wood is free of wood: the label goes there when
            // it fits at 60 % of its size or more.
            let label_h = opts.label_height_mm.min(w - 2.0 * margin);
            let strip_box = [
                u_reg + margin,
                v0 + margin,
                free_end - clearance,
                v0 + w - margin,
            ];
            let full = crate::layout::job::polylines_bbox(&crate::layout::labels::text_polylines(
                &text,
                label_h,
                [0.0, 0.0],
            ));
            let on_strip =
                k == strip_piece && strip_box[2] - strip_box[0] >= 0.6 * (full[2] - full[0]);
            let mut engrave = if on_strip {
                fit_text(&text, opts.label_height_mm, strip_box, true)
            } else {
                // No room on a strip: engrave a face that gets glued to a neighbour.
                let mut spot = None;
                for nb in [li + 1, li.wrapping_sub(1)] {
                    if let Some(n) = turned.get(nb) {
                        let glued = geom2d::boolean(&grid, &wood, n, BoolOp::Intersection);
                        spot = label_box_on(&grid, &glued, opts.label_height_mm);
                        if spot.is_some() {
                            break;
                        }
                    }
                }
                let spot = spot.or_else(|| label_box_on(&grid, &wood, opts.label_height_mm));
                match spot {
                    Some(bx) => fit_text(&text, opts.label_height_mm, bx, false),
                    None => Vec::new(),
                }
            };
            if opts.glue_guide
                && let Some(next) = turned.get(li + 1)
            {
                let guide = geom2d::rings(next);
                engrave.extend(clip_rings_inside(&grid, &guide, &wood_rings));
            }
            // Back to the layer frame (quarter turns are exact).
            let back = -90.0 * turns as f64;
            let lines_back = |ls: Vec<Polyline>| -> Vec<Polyline> {
                ls.into_iter()
                    .map(|l| Polyline {
                        points: geom2d::transform_ring(&l.points, back, [0.0, 0.0]),
                        closed: l.closed,
                    })
                    .collect()
            };
            pieces.push(Piece {
                id,
                layer: li,
                outline: outline.transformed(back, [0.0, 0.0]),
                cut: cut.transformed(back, [0.0, 0.0]),
                score: lines_back(score),
                engrave: lines_back(engrave),
            });
        }
    }
    for s in &mut struts {
        s.ends_mm = s.ends_mm.map(|p| strip.to_layer_frame(p));
    }
    Ok(Parts {
        pieces,
        struts,
        strip,
    })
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
    let boxes: Vec<[f64; 4]> = layers
        .iter()
        .filter(|l| !l.is_empty())
        .map(|l| wood_extent(std::slice::from_ref(l)))
        .collect();
    let spans: Vec<Vec<[f64; 2]>> = layers
        .iter()
        .map(|l| {
            l.iter()
                .map(|p| {
                    let b = p.bbox();
                    [b[1], b[3]]
                })
                .collect()
        })
        .collect();
    let (lo, hi) = (ext[1], (ext[3] - w).max(ext[1]));
    let n = (((hi - lo) / (0.25 * w)).ceil() as usize).clamp(1, 400);
    let mid = 0.5 * (ext[1] + ext[3] - w);
    // The cut path adds half the kerf on each side; struts stay within the wood's bounding box.
    let pad = opts.kerf_mm;
    let fits = |du: f64, dv: f64| match opts.fit_mm {
        None => true,
        Some([fw, fh]) => (du <= fw && dv <= fh) || (dv <= fw && du <= fh),
    };
    let mut best: Option<(f64, BandScore)> = None;
    for k in 0..=n {
        let v0 = lo + (hi - lo) * k as f64 / n as f64;
        let mut score = BandScore {
            misfits: 0,
            bbox_area_mm2: 0.0,
            crossings: 0,
            off_middle_mm: (v0 - mid).abs(),
        };
        for b in &boxes {
            let du = b[2] - u_reg + pad;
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
                spans
                    .iter()
                    .filter(|s| s.iter().any(|r| r[0] < y && y < r[1]))
                    .count()
            })
            .sum();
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

/// A candidate strut: gap (mm), parts a < b, nearest points on a and on b.
type Candidate = (f64, usize, usize, [f64; 2], [f64; 2]);

/// Struts of one layer: Delaunay over the parts, MST or all edges, minus the dropped ones.
fn plan_struts(
    li: usize,
    parts: &[Polygon],
    opts: &PartsOptions,
    ext_mm: f64,
    struts: &mut Vec<StrutInfo>,
) -> Result<LayerPlan> {
    use spade::{DelaunayTriangulation, Point2, Triangulation};
    let n = parts.len();
    let centres: Vec<[f64; 2]> = parts.iter().map(interior_point).collect();
    let mut edges: Vec<(usize, usize)> = Vec::new();
    if n == 2 {
        edges.push((0, 1));
    } else if n > 2 {
        let mut t: DelaunayTriangulation<Point2<f64>> = DelaunayTriangulation::new();
        let mut vertex_part = Vec::with_capacity(n);
        for (i, c) in centres.iter().enumerate() {
            let h = t.insert(Point2::new(c[0], c[1])).map_err(|e| {
                Error::Invalid(format!(
                    "layer {li}, part {}: cannot triangulate at {c:?}: {e:?}",
                    part_letter(i)
                ))
            })?;
            // Parts are disjoint, so their interior points are distinct and handles follow insertion.
            if h.index() != vertex_part.len() {
                return Err(Error::Invalid(format!(
                    "layer {li}: parts {} and another share the point {c:?}",
                    part_letter(i)
                )));
            }
            vertex_part.push(i);
        }
        for e in t.undirected_edges() {
            let [a, b] = e.vertices().map(|v| vertex_part[v.fix().index()]);
            edges.push((a.min(b), a.max(b)));
        }
        edges.sort_unstable();
    }
    // Gap and nearest points of every candidate edge.
    let mut weighted: Vec<Candidate> = edges
        .iter()
        .map(|&(a, b)| {
            let (g, p, q) = nearest_points(&parts[a], &parts[b]);
            (g, a, b, p, q)
        })
        .collect();
    weighted.sort_by(|x, y| x.0.total_cmp(&y.0).then((x.1, x.2).cmp(&(y.1, y.2))));
    let mut chosen = Vec::new();
    match opts.struts {
        StrutMode::Delaunay => chosen = weighted.clone(),
        StrutMode::Mst => {
            let mut dsu = Dsu::new(n);
            for e in &weighted {
                if dsu.find(e.1 as u32) != dsu.find(e.2 as u32) {
                    dsu.union(e.1 as u32, e.2 as u32);
                    chosen.push(*e);
                }
            }
        }
    }
    for d in opts.drop_struts.iter().filter(|d| d.layer == li) {
        let (a, b) = (d.a.min(d.b), d.a.max(d.b));
        if !chosen.iter().any(|e| (e.1, e.2) == (a, b)) {
            let list: Vec<String> = chosen
                .iter()
                .map(|e| format!("{}-{}", part_letter(e.1), part_letter(e.2)))
                .collect();
            return Err(Error::Invalid(format!(
                "--drop-strut {d}: layer {li} has no strut between parts {} and {} (its struts: {})",
                part_letter(a),
                part_letter(b),
                if list.is_empty() {
                    "none".to_string()
                } else {
                    list.join(", ")
                }
            )));
        }
    }
    chosen.retain(|e| {
        !opts
            .drop_struts
            .iter()
            .any(|d| d.layer == li && (d.a.min(d.b), d.a.max(d.b)) == (e.1, e.2))
    });
    chosen.sort_by_key(|e| (e.1, e.2));
    let mut dsu = Dsu::new(n);
    for e in &chosen {
        dsu.union(e.1 as u32, e.2 as u32);
    }
    let (labels, k) = dsu.labels();
    let piece_of: Vec<usize> = labels.iter().map(|&l| l as usize).collect();
    let mut bars = vec![Vec::new(); k];
    for &(_, a, b, p, q) in &chosen {
        let dir = [centres[b][0] - centres[a][0], centres[b][1] - centres[a][1]];
        bars[piece_of[a]].push(bar(p, q, opts.strut_width_mm, ext_mm, dir));
        struts.push(StrutInfo {
            layer: li,
            a,
            b,
            kind: StrutKind::Parts,
            ends_mm: [p, q],
        });
    }
    Ok(LayerPlan {
        piece_of,
        pieces: k,
        bars,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn letters_round_trip() {
        for i in [0, 1, 25, 26, 27, 701, 702] {
            assert_eq!(letter_index(&part_letter(i)), Some(i), "{i}");
        }
        assert_eq!(part_letter(0), "A");
        assert_eq!(part_letter(26), "AA");
        let d: DropStrut = "12:A-C".parse().unwrap();
        assert_eq!(
            d,
            DropStrut {
                layer: 12,
                a: 0,
                b: 2
            }
        );
        assert_eq!(d.to_string(), "12:A-C");
        assert!("12:A-A".parse::<DropStrut>().is_err());
        assert!("x:A-B".parse::<DropStrut>().is_err());
        assert!("3:a-b".parse::<DropStrut>().is_err());
        assert_eq!(
            "delaunay".parse::<StrutMode>().unwrap(),
            StrutMode::Delaunay
        );
        assert!("tree".parse::<StrutMode>().is_err());
    }

    fn square(x0: f64, y0: f64, side: f64) -> Ring {
        rect(x0, y0, x0 + side, y0 + side)
    }

    #[test]
    fn nearest_points_of_offset_squares() {
        let a = Polygon {
            outer: square(0.0, 0.0, 10.0),
            holes: vec![],
        };
        let b = Polygon {
            outer: square(13.0, 4.0, 10.0),
            holes: vec![],
        };
        let (g, p, q) = nearest_points(&a, &b);
        assert!((g - 3.0).abs() < 1e-12, "{g}");
        assert_eq!(p[0], 10.0);
        assert_eq!(q[0], 13.0);
        assert!(p[1] >= 4.0 && p[1] <= 10.0 && (p[1] - q[1]).abs() < 1e-12);
        // A bar along p-q overlaps both squares by its extension.
        let r = bar(p, q, 4.0, 1.0, [1.0, 0.0]);
        let bb = geom2d::ring_bbox(&r);
        assert!(
            (bb[0] - 9.0).abs() < 1e-12 && (bb[2] - 14.0).abs() < 1e-12,
            "{bb:?}"
        );
        assert!((geom2d::ring_signed_area(&r) - 20.0).abs() < 1e-9);
    }

    #[test]
    fn outset_grows_the_outer_ring_and_shrinks_the_hole() {
        let mut hole = square(10.0, 10.0, 20.0);
        hole.reverse();
        let p = Polygon {
            outer: square(0.0, 0.0, 40.0),
            holes: vec![hole],
        };
        let grid = Grid::covering(100.0);
        let d = 0.25;
        let c = outset(&grid, &p, d).unwrap();
        let outer = geom2d::ring_signed_area(&c.outer).abs();
        // Straight sides move out by d, the four round corners add a disc of radius d.
        let want = (40.0f64).powi(2) + 4.0 * 40.0 * d + std::f64::consts::PI * d * d;
        assert!((outer - want).abs() < 0.01, "{outer} vs {want}");
        assert_eq!(c.holes.len(), 1);
        let hole = geom2d::ring_signed_area(&c.holes[0]).abs();
        // Concave corners of the polygon stay sharp: the hole is exactly (20 - 2d)^2.
        assert!((hole - (20.0 - 2.0 * d).powi(2)).abs() < 0.01, "{hole}");
        assert_eq!(outset(&grid, &p, 0.0).unwrap(), p);
    }

    #[test]
    fn fitted_text_stays_in_its_box() {
        let bx = [5.0, 2.0, 35.0, 8.0];
        let lines = fit_text("spot L012-B", 5.0, bx, true);
        assert!(!lines.is_empty());
        let b = crate::layout::job::polylines_bbox(&lines);
        assert!(
            b[0] >= bx[0] - 1e-9
                && b[2] <= bx[2] + 1e-9
                && b[1] >= bx[1] - 1e-9
                && b[3] <= bx[3] + 1e-9,
            "{b:?} outside {bx:?}"
        );
        assert!((b[0] - bx[0]).abs() < 1e-9, "left aligned");
        assert!(fit_text("x", 5.0, [0.0, 0.0, 0.0, 1.0], false).is_empty());
    }

    #[test]
    fn interior_points_are_inside_non_convex_parts() {
        // An L shape whose bounding-box centre is outside it.
        let l = Polygon {
            outer: vec![
                [0.0, 0.0],
                [30.0, 0.0],
                [30.0, 5.0],
                [5.0, 5.0],
                [5.0, 30.0],
                [0.0, 30.0],
            ],
            holes: vec![],
        };
        assert!(!l.contains([15.0, 15.0]));
        assert!(l.contains(interior_point(&l)));
    }
}
