//! Parts: every designed layer turned into the pieces that are actually cut (paper Sec. 7.4).
//!
//! For each layer of a [`DesignFile`], the disconnected parts are joined by struts (a spade Delaunay
//! triangulation over one point inside each part, reduced to its minimum spanning tree, minus the
//! struts the user drops, and by default minus the branches to parts that sit on a glue guide: those
//! are cut loose, and layers below a pivot are cut face down, mirrored on the sheet, so that this
//! works downward too; see `guide`), every layer gets the alignment strip at the same layer-plane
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
//!
//! Here: the public types and [`build`]. `strip`: the strip's frame, band and joints; `struts`: the
//! struts of a layer; `guide`: loose parts and the face-down layers; `cut`: a piece's outline,
//! kerf and score lines; `label`: labels and glue
//! guides; `geom`: the polygon helpers they share.

mod cut;
mod geom;
mod guide;
mod label;
mod strip;
mod struts;

use std::fmt;
use std::str::FromStr;

use crate::design::DesignFile;
use crate::layout::job::{JobPart, Polyline};
use crate::layout::parts::geom::dist;
use crate::util::geom2d::{self, Grid, MultiPolygon, Polygon, Ring};
use crate::{Error, Result};

/// Which triangulation edges become struts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StrutMode {
    /// The minimum spanning tree without its branches that end in parts placed on a glue guide: a
    /// part whose outline lies at least [`GUIDE_MIN_SHARE`] on the wood of the layer it is glued
    /// to (where the glue guide engraves it) or flush with its edge ([`GUIDE_FLUSH_MM`]) is cut
    /// as a piece of its own unless a strut through it holds a part that needs one. Layers below
    /// a pivot layer are cut face down so that this works downward too (see `guide`). Falls back
    /// to [`StrutMode::Mst`] without glue guides.
    #[default]
    Guided,
    /// The minimum spanning tree of the Delaunay graph, weighted by the gap between parts (the
    /// paper's scaffolding: every layer one piece).
    Mst,
    /// Every Delaunay edge (stiffer, more scaffolding).
    Delaunay,
}

/// The share of a part's outline (outer ring and holes, by length) that must lie on the wood of
/// the layer it is glued to (below it; above it on a face-down layer) for the part to be placed
/// on its glue guide instead of held by a strut: with half its outline engraved, a part can only
/// sit one way on it.
pub const GUIDE_MIN_SHARE: f64 = 0.5;

/// The smallest label cap height (mm) a part must have room for to be cut loose: a loose piece
/// carries its own label, and below this a laser's engraving is hard to read.
pub const LOOSE_LABEL_MIN_MM: f64 = 2.0;

/// How far outside the wood of the layer it is glued to a part's outline still counts as on it
/// (mm): an edge flush with the edge there, which the engraving leaves out, lines up by touch.
pub const GUIDE_FLUSH_MM: f64 = 0.25;

impl FromStr for StrutMode {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "guided" => Ok(StrutMode::Guided),
            "mst" => Ok(StrutMode::Mst),
            "delaunay" => Ok(StrutMode::Delaunay),
            _ => Err(Error::Invalid(format!(
                "--struts {s:?}: expected guided, mst or delaunay"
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
    /// Engrave the outline of the layer glued to a layer's engraved face on it as a glue guide
    /// (layer i+1 on layer i; i-1 on a face-down layer i). Without it no part is cut loose.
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
    /// Path tolerance (mm): cut, score and engrave paths are simplified to within it of the exact
    /// ones, with no segment shorter than it where that allows; 0 keeps them as computed. At most
    /// a quarter of `kerf_mm` ([`max_tolerance_mm`]).
    pub tolerance_mm: f64,
    /// Gap between neighbouring cut paths on the sheet, and between a part and the cut-out it sits
    /// in (mm); at least `kerf_mm` + [`MIN_BRIDGE_MM`] ([`check_spacing`]).
    pub spacing_mm: f64,
}

impl Default for PartsOptions {
    fn default() -> Self {
        PartsOptions {
            struts: StrutMode::Guided,
            strut_width_mm: 4.0,
            drop_struts: Vec::new(),
            strip_width_mm: 8.0,
            kerf_mm: 0.15,
            label_height_mm: 5.0,
            glue_guide: true,
            fit_mm: None,
            strip_side: None,
            strip_free_mm: None,
            tolerance_mm: DEFAULT_TOLERANCE_MM,
            spacing_mm: DEFAULT_SPACING_MM,
        }
    }
}

/// Default gap between neighbouring cut paths (mm): what laser users nest at, on every shipped machine.
pub const DEFAULT_SPACING_MM: f64 = 2.0;

/// The least wood left between two neighbouring kerfs (mm): thinner bridges char or break off.
pub const MIN_BRIDGE_MM: f64 = 0.5;

/// Checks `--spacing` (mm) against the kerf `kerf_mm` of `machine` (named when given): at least
/// kerf + [`MIN_BRIDGE_MM`].
pub fn check_spacing(spacing_mm: f64, kerf_mm: f64, machine: Option<&str>) -> Result<()> {
    // Rounded to a micrometre so that the message shows 0.65, not 0.6499999999999999.
    let min = ((kerf_mm + MIN_BRIDGE_MM) * 1e6).round() / 1e6;
    if spacing_mm.is_finite() && spacing_mm >= min - 1e-9 {
        return Ok(());
    }
    let of = machine
        .map(|m| format!(" of machine {m}"))
        .unwrap_or_default();
    Err(Error::Invalid(format!(
        "--spacing {spacing_mm}: below {min} mm, the kerf ({kerf_mm} mm){of} plus a {MIN_BRIDGE_MM} mm \
         bridge of wood between neighbouring cuts; use --spacing {min} or more (default \
         {DEFAULT_SPACING_MM})"
    )))
}

/// Default path tolerance (mm): well below a kerf, and far above the 0.002 mm chords that stall a
/// GRBL planner.
pub const DEFAULT_TOLERANCE_MM: f64 = 0.01;

/// Tolerance cap (mm) when the machine compensates the kerf itself (kerf 0).
pub const MAX_TOLERANCE_NO_KERF_MM: f64 = 0.05;

/// The largest path tolerance (mm) for a kerf of `kerf_mm`: a quarter of it, or
/// [`MAX_TOLERANCE_NO_KERF_MM`] for 0 (a machine that compensates the kerf).
pub fn max_tolerance_mm(kerf_mm: f64) -> f64 {
    if kerf_mm > 0.0 {
        0.25 * kerf_mm
    } else {
        MAX_TOLERANCE_NO_KERF_MM
    }
}

/// Checks a `--tolerance` value on its own: a length in mm >= 0.
pub fn check_tolerance_value(tolerance_mm: f64) -> Result<()> {
    if tolerance_mm >= 0.0 && tolerance_mm.is_finite() {
        return Ok(());
    }
    Err(Error::Invalid(format!(
        "--tolerance {tolerance_mm}: must be a length in mm >= 0 (0 keeps the paths as computed); \
         the default is {DEFAULT_TOLERANCE_MM}"
    )))
}

/// Checks `--tolerance` against the kerf `kerf_mm` of `machine` (named in the message when given):
/// a length >= 0 and at most [`max_tolerance_mm`].
pub fn check_tolerance(tolerance_mm: f64, kerf_mm: f64, machine: Option<&str>) -> Result<()> {
    check_tolerance_value(tolerance_mm)?;
    let cap = max_tolerance_mm(kerf_mm);
    if tolerance_mm <= cap {
        return Ok(());
    }
    let of = machine
        .map(|m| format!(" of machine {m}"))
        .unwrap_or_default();
    let why = if kerf_mm > 0.0 {
        format!("a quarter of the kerf ({kerf_mm} mm){of}")
    } else {
        format!("the cap for a machine that compensates the kerf itself (kerf 0){of}")
    };
    Err(Error::Invalid(format!(
        "--tolerance {tolerance_mm}: above {cap} mm, {why}; use --tolerance {cap} or less"
    )))
}

impl PartsOptions {
    /// Checks the widths, kerf, label height, tolerance and spacing.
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
        check_tolerance(self.tolerance_mm, self.kerf_mm, None)?;
        check_spacing(self.spacing_mm, self.kerf_mm, None)
    }
}

/// One piece to cut: the layer's wood plus its scaffolding, in the layer frame (mm).
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    /// `L012` when the layer is one piece, `L012-B` when loose parts or dropped struts leave
    /// several (lettered by piece, not by part).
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
    /// Cut face down: the laser engraves the layer's bottom face (the guide for the layer glued
    /// under it), so the piece lies on the sheet mirrored ([`Piece::sheet_cut`]) and is turned over
    /// to be glued. Its label is mirrored here so that it reads right on the sheet.
    pub face_down: bool,
}

impl Piece {
    /// The cut path as it lies on the sheet before nesting moves it: `cut`, mirrored (x -> -x)
    /// when the piece is cut face down.
    pub fn sheet_cut(&self) -> Polygon {
        if self.face_down {
            geom::mirror_x(&self.cut)
        } else {
            self.cut.clone()
        }
    }

    /// The job part in the sheet's orientation ([`Piece::sheet_cut`]): the cut path as outer and
    /// inner cuts, plus score and engrave.
    pub fn to_job_part(&self) -> JobPart {
        let mut p = crate::layout::job::cut_job_part(&self.id, &self.sheet_cut());
        let lines = |ls: &[Polyline]| -> Vec<Polyline> {
            if self.face_down {
                ls.iter().map(geom::mirror_x_line).collect()
            } else {
                ls.to_vec()
            }
        };
        p.score = lines(&self.score);
        p.engrave = lines(&self.engrave);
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

/// The layers of `pieces` (in layer order, as [`build`] gives them) cut face down, ascending.
pub fn face_down_layers(pieces: &[Piece]) -> Vec<usize> {
    let mut v: Vec<usize> = pieces
        .iter()
        .filter(|p| p.face_down)
        .map(|p| p.layer)
        .collect();
    v.dedup();
    v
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

/// Per-layer result of the strut stage.
struct LayerPlan {
    /// Piece label (0..k) of each part.
    piece_of: Vec<usize>,
    pieces: usize,
    /// Strut bars per piece.
    bars: Vec<Vec<Ring>>,
}

/// What the pieces of every layer share: the options, the strip frame chosen for the design with
/// the layers turned into it, and the grid every boolean runs on.
struct Builder<'a> {
    /// The design's name: every label on a strip's piece starts with it.
    name: &'a str,
    opts: &'a PartsOptions,
    strip: StripInfo,
    /// Every layer's parts in the strip frame.
    turned: Vec<MultiPolygon>,
    /// Bounding box of all wood in the strip frame (mm).
    ext: [f64; 4],
    /// How far labels on the strip stay from wood (mm).
    clearance: f64,
    /// Inset of a label on the strip from the strip's edges (mm).
    margin: f64,
    /// How far struts and the strip run into the wood they join (mm).
    ext_mm: f64,
    grid: Grid,
    /// The layer the stack is glued out from: layers below it are cut face down (`guide`).
    pivot: usize,
}

/// How the strip joins one layer (strip frame).
struct Joint {
    /// The strip rectangle.
    ring: Ring,
    /// The part it joins, directly or through `bar`.
    part: usize,
    /// Where the strip's wood-free run ends (u, mm).
    free_end: f64,
    /// The strut from the strip to `part` when the band misses the layer.
    bar: Option<Ring>,
}

/// Builds every piece of every layer of `design`.
pub fn build(design: &DesignFile, opts: &PartsOptions) -> Result<Parts> {
    check(design, opts)?;
    let mut b = Builder::new(design, opts)?;
    let grown = b.grown_wood();
    let mut layers = Vec::new();
    for (li, parts) in b.turned.iter().enumerate() {
        if parts.is_empty() {
            continue;
        }
        let weighted = struts::candidates(li, parts)?;
        let mut strip_strut = Vec::new();
        let Some(joint) = b.joint(li, parts, &mut strip_strut) else {
            continue;
        };
        let guided = b.guide_flags(li, parts, &grown);
        layers.push(guide::LayerInput {
            li,
            weighted,
            joint,
            strip_strut,
            guided,
        });
    }
    b.pivot = b.choose_pivot(&layers);
    let mut pieces = Vec::new();
    let mut struts = Vec::new();
    for mut l in layers {
        let (li, parts) = (l.li, &b.turned[l.li]);
        let mut guided = l.guided_by(guide::guide_layer(li, b.pivot)).to_vec();
        // A loose part that another piece's scaffolding runs over would not fit in its place:
        // it stays held, and the tree is pruned again.
        let plan = loop {
            let mut own = Vec::new();
            let held = (l.joint.part, guided.as_slice());
            let plan = LayerPlan::new(li, parts, &l.weighted, opts, b.ext_mm, held, &mut own)?;
            let clashing = b.clashes(parts, &guided, &plan, &l.joint);
            if clashing.is_empty() {
                struts.append(&mut own);
                break plan;
            }
            for i in clashing {
                guided[i] = false;
            }
        };
        struts.append(&mut l.strip_strut);
        for k in 0..plan.pieces {
            pieces.push(b.piece(li, k, parts, &plan, &l.joint)?);
        }
    }
    for s in &mut struts {
        s.ends_mm = s.ends_mm.map(|p| b.strip.to_layer_frame(p));
    }
    Ok(Parts {
        pieces,
        struts,
        strip: b.strip,
    })
}

/// Checks the options, the dropped struts' layers, and that some layer has wood.
fn check(design: &DesignFile, opts: &PartsOptions) -> Result<()> {
    opts.validate()?;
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
    Ok(())
}

/// `--strip-side`: `auto` (`None`, the layout chooses) or a quarter-turn count 0-3.
pub fn parse_strip_side(s: &str) -> Result<Option<u32>> {
    match s {
        "auto" => Ok(None),
        n => match n.parse::<u32>() {
            Ok(t) if t < 4 => Ok(Some(t)),
            _ => Err(Error::Invalid(format!(
                "--strip-side '{n}': use auto or 0, 1, 2, 3"
            ))),
        },
    }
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
}
