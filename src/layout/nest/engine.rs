//! The jagua-rs side of the nester: options checked, parts imported as engine items with their
//! rotations, sheet containers, and the pose queries ("does this pose collide?").

use std::cell::RefCell;
use std::collections::BTreeMap;

use jagua_rs::collision_detection::CDEConfig;
use jagua_rs::collision_detection::hazards::filter::NoFilter;
use jagua_rs::entities::Layout;
use jagua_rs::geometry::DTransformation;
use jagua_rs::geometry::fail_fast::SPSurrogateConfig;
use jagua_rs::geometry::geo_traits::TransformableFrom;
use jagua_rs::io::ext_repr::{
    ExtContainer, ExtItem, ExtOrientation, ExtRotation, ExtSPolygon, ExtShape,
};
use jagua_rs::io::import::Importer;

use crate::layout::nest::cache::{self, NestCache};
use crate::layout::nest::{
    Bin, ENGINE_SIMPLIFY_MM, NestOptions, NestPart, Nester, Prepared, SheetState, engine_gap_mm,
    engine_ring, slack_mm,
};
use crate::util::geom2d::{Ring, ring_bbox, ring_signed_area, transform_ring};
use crate::{Error, Result};

impl<'a> Nester<'a> {
    /// Checks the options and prepares every part for the engine.
    pub(super) fn new(
        parts: &'a [NestPart],
        opts: &'a NestOptions,
        cache: &'a NestCache,
    ) -> Result<Self> {
        let usable = check_sheet(opts)?;
        let angles = opts.rotation.angles_deg()?;
        let importer = importer(opts.spacing_mm)?;
        let mut prepared = Vec::with_capacity(parts.len());
        for (idx, part) in parts.iter().enumerate() {
            prepared.push(prepare(idx, part, &angles, &importer, usable, opts, cache)?);
        }
        let group_rank = group_ranks(parts);
        let min_part_area_mm2 = prepared
            .iter()
            .map(|p| p.footprint_mm2)
            .fold(f64::INFINITY, f64::min);
        Ok(Nester {
            parts,
            opts,
            cache,
            prepared,
            importer,
            usable,
            group_rank,
            min_part_area_mm2,
            memo: Default::default(),
        })
    }

    /// A copy with shape buffers of its own, for a greedy pass on another thread.
    pub(super) fn fork(&self) -> Nester<'a> {
        Nester {
            prepared: self.prepared.clone(),
            group_rank: self.group_rank.clone(),
            memo: self.memo.clone(),
            ..*self
        }
    }

    /// An empty sheet: one bin, the usable rectangle.
    pub(super) fn new_sheet(&self) -> Result<SheetState> {
        // The engine deflates containers by half the separation and inflates items by the other half;
        // growing the rectangle by the separation minus half the slack keeps outlines inside the
        // usable area with half the slack to spare.
        // The simplified outlines may lie ENGINE_SIMPLIFY_MM inside the real ones: keep them that
        // much further in.
        let sep = engine_gap_mm(self.opts.spacing_mm);
        let e = sep - 0.5 * slack_mm(self.opts.spacing_mm) - ENGINE_SIMPLIFY_MM;
        let u = self.usable;
        let container = self
            .importer
            .import_container(&ExtContainer {
                id: 0,
                shape: ExtShape::Rectangle {
                    x_min: (u[0] - e) as f32,
                    y_min: (u[1] - e) as f32,
                    width: (u[2] - u[0] + 2.0 * e) as f32,
                    height: (u[3] - u[1] + 2.0 * e) as f32,
                },
                zones: vec![],
            })
            .map_err(|err| Error::Invalid(format!("sheet container rejected: {err}")))?;
        let min_side = (u[2] - u[0]).min(u[3] - u[1]);
        Ok(SheetState {
            bins: vec![Bin {
                layout: Layout::new(container),
                origin_mm: [0.0, 0.0],
                free_box: u,
                free_area_mm2: self.usable_area(),
                host: None,
                depth: 0,
                // About 10 mm on common sheets: the slide after the scan finds the exact spot,
                // and a 5 mm grid packed no sheet fewer on any benchmark case in twice the time.
                step_mm: (min_side / 40.0).clamp(1.0, 10.0),
                inscribed_mm: f64::INFINITY,
            }],
            placements: Vec::new(),
        })
    }

    /// The engine pose in `bin`'s frame for rotation `rot` (deg) and our translation `t` (mm,
    /// sheet frame).
    pub(super) fn engine_pose(
        &self,
        bin: &Bin,
        part: usize,
        rot: f64,
        t: [f64; 2],
    ) -> DTransformation {
        let t = [t[0] - bin.origin_mm[0], t[1] - bin.origin_mm[1]];
        // Engine shape = part - centre, so R(p - c) + (t + R c) = R p + t.
        let c = crate::util::geom2d::rotate_translate(self.prepared[part].centre, rot, t);
        DTransformation::new(rot.to_radians() as f32, (c[0] as f32, c[1] as f32))
    }

    /// Whether `part` at rotation `rot` and translation `t` collides with nothing in `bin`.
    pub(super) fn feasible(&self, bin: &Bin, part: usize, rot: f64, t: [f64; 2]) -> bool {
        let dt = self.engine_pose(bin, part, rot, t);
        let prep = &self.prepared[part];
        let tf = dt.compose();
        let cde = bin.layout.cde();
        // The engine's fail-fast poles reject most colliding poses before any edge test.
        if cde.detect_surrogate_collision(prep.item.shape_cd().surrogate(), &tf, &NoFilter) {
            return false;
        }
        // Reuse one shape buffer per part: a fresh clone per query would dominate the run time.
        let mut buf = prep.buffer.borrow_mut();
        buf.transform_from(prep.item.shape_cd(), &tf);
        !cde.detect_poly_collision(&buf, &NoFilter)
    }
}

/// Checks the spacing and that the margin leaves room; the usable rectangle.
fn check_sheet(opts: &NestOptions) -> Result<[f64; 4]> {
    let spacing = opts.spacing_mm;
    if !(spacing.is_finite() && spacing >= 0.0) {
        return Err(Error::Invalid(format!("spacing {spacing} mm must be >= 0")));
    }
    let usable = opts.usable_rect_mm();
    if !(opts.sheet.margin_mm >= 0.0 && usable[2] > usable[0] && usable[3] > usable[1]) {
        return Err(Error::Invalid(format!(
            "sheet {} x {} mm with margin {} mm leaves no usable area",
            opts.sheet_size_mm()[0],
            opts.sheet_size_mm()[1],
            opts.sheet.margin_mm
        )));
    }
    Ok(usable)
}

/// The engine's importer, keeping items the spacing plus the slack apart.
fn importer(spacing: f64) -> Result<Importer> {
    let sep = engine_gap_mm(spacing);
    Importer::new(
        CDEConfig {
            // Few fail-fast poles: generating many costs more than they save here.
            item_surrogate_config: SPSurrogateConfig {
                n_pole_limits: [(4, 0.0), (4, 0.75), (4, 0.90)],
                ff_pole_area_ratio: 0.5,
            },
        },
        // No simplification by the engine: its greedy vertex removal costs more than all the
        // placement queries of a pass, and the rings it gets are already simplified
        // (`engine_ring`); queries on the unsimplified offsets measured no slower.
        None,
        None,
    )
    .with_min_item_separation(sep as f32)
    .map_err(|e| Error::Invalid(format!("spacing {spacing} mm: {e}")))
}

/// Part `idx` as an engine item with its rotations; errors when it has no area, fits the usable
/// rectangle in no allowed rotation, or the engine rejects it.
fn prepare(
    idx: usize,
    part: &NestPart,
    angles: &[f64],
    importer: &Importer,
    usable: [f64; 4],
    opts: &NestOptions,
    cache: &NestCache,
) -> Result<Prepared> {
    let (uw, uh) = (usable[2] - usable[0], usable[3] - usable[1]);
    let outer = &part.polygon.outer;
    if outer.len() < 3 || ring_signed_area(outer).abs() <= 0.0 {
        return Err(Error::Invalid(format!(
            "part {}: outline has no area",
            part.id
        )));
    }
    let rotations: Vec<(f64, [f64; 4])> = angles
        .iter()
        .map(|&a| (a, ring_bbox(&transform_ring(outer, a, [0.0, 0.0]))))
        .collect();
    let fits = rotations
        .iter()
        .any(|(_, b)| b[2] - b[0] <= uw + 1e-9 && b[3] - b[1] <= uh + 1e-9);
    if !fits {
        let b = ring_bbox(outer);
        return Err(Error::Invalid(format!(
            "part {} ({:.1} x {:.1} mm) does not fit the usable sheet {:.1} x {:.1} mm \
             (sheet {} x {} mm minus {} mm margin) in any allowed rotation",
            part.id,
            b[2] - b[0],
            b[3] - b[1],
            uw,
            uh,
            opts.sheet_size_mm()[0],
            opts.sheet_size_mm()[1],
            opts.sheet.margin_mm
        )));
    }
    // The angle count first: the key stays unambiguous whatever the rotation mode.
    let mut head = vec![idx as f64, opts.spacing_mm, angles.len() as f64];
    head.extend_from_slice(angles);
    let item = cache
        .item(cache::key(&head, outer), || {
            import_item(idx, &engine_ring(outer), angles, importer)
                // A simplification the engine rejects (a narrow neck folded over): the outline
                // as cut.
                .or_else(|_| import_item(idx, outer, angles, importer))
        })
        .map_err(|e| Error::Invalid(format!("part {}: outline rejected: {e}", part.id)))?;
    let (cx, cy) = item.shape_orig().pre_transform.translation();
    let buffer = RefCell::new(item.shape_cd().as_ref().clone());
    let inscribed_mm = f64::from(item.shape_cd().poi().radius);
    Ok(Prepared {
        buffer,
        inscribed_mm,
        item,
        centre: [-f64::from(cx), -f64::from(cy)],
        footprint_mm2: ring_signed_area(outer).abs(),
        area_mm2: part.polygon.area(),
        rotations,
    })
}

/// The engine item of outline `outer` with the allowed `angles` (deg).
fn import_item(
    idx: usize,
    outer: &Ring,
    angles: &[f64],
    importer: &Importer,
) -> anyhow::Result<std::sync::Arc<jagua_rs::entities::Item>> {
    let ext = ExtItem {
        id: idx as u64,
        shape: ExtShape::SimplePolygon(to_ext(outer)),
        orientation: ExtOrientation {
            rotation: ExtRotation::Discrete {
                angles: angles.iter().map(|a| *a as f32).collect(),
            },
            reflection_axes: vec![],
        },
        min_quality: None,
    };
    importer.import_item(&ext, idx)
}

/// Rank of each part's group among the distinct groups, in ascending group order.
fn group_ranks(parts: &[NestPart]) -> Vec<usize> {
    let groups: BTreeMap<usize, usize> = {
        let mut g: Vec<usize> = parts.iter().map(|p| p.group).collect();
        g.sort_unstable();
        g.dedup();
        g.into_iter()
            .enumerate()
            .map(|(rank, key)| (key, rank))
            .collect()
    };
    parts.iter().map(|p| groups[&p.group]).collect()
}

/// A ring in the engine's `f32` representation.
pub(super) fn to_ext(ring: &Ring) -> ExtSPolygon {
    ExtSPolygon(ring.iter().map(|p| (p[0] as f32, p[1] as f32)).collect())
}
