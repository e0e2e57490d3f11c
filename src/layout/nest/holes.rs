//! Part-in-part: every hole of a placed part becomes a bin of its own (nest depth one more than
//! its host's), tried smallest first before any open sheet area. The hole's engine container is
//! prepared once in its host's frame (turned, not moved) and the bin shifts queries by the host's
//! translation.

use std::sync::Arc;

use jagua_rs::entities::Layout;
use jagua_rs::io::ext_repr::{ExtContainer, ExtShape};

use crate::layout::nest::cache::{self, HoleTemplate};
use crate::layout::nest::engine::to_ext;
use crate::layout::nest::{Bin, Nester, Placement, SheetState, engine_ring};
use crate::util::geom2d::{Ring, ring_bbox, ring_signed_area, transform_ring};

impl Nester<'_> {
    /// Adds a bin for every hole of the part placed as `pl` that could hold a part.
    pub(super) fn add_hole_bins(&self, sheet: &mut SheetState, pl: &Placement) {
        for h in 0..self.parts[pl.part].polygon.holes.len() {
            if let Some(hb) = self.hole_bin(pl, h) {
                sheet.bins.push(hb);
            }
        }
    }

    /// A bin for hole `hole` of the part placed as `pl`, or `None` when no part could fit in it.
    fn hole_bin(&self, pl: &Placement, hole: usize) -> Option<Bin> {
        let t = self.hole_template(pl.part, hole, pl.rotation_deg)?;
        let o = pl.translation_mm;
        let b = t.bbox_mm;
        let min_side = (b[2] - b[0]).min(b[3] - b[1]);
        Some(Bin {
            inscribed_mm: t.inscribed_mm,
            layout: t.layout.clone(),
            origin_mm: o,
            free_box: [b[0] + o[0], b[1] + o[1], b[2] + o[0], b[3] + o[1]],
            free_area_mm2: t.area_mm2,
            host: Some((pl.part, hole)),
            depth: pl.nest_depth + 1,
            step_mm: (min_side / 30.0).clamp(1.0, 5.0),
        })
    }

    /// Hole `hole` of `part` turned by `rot_deg` as a container, from the cache when it was
    /// prepared before; `None` when no part could fit in it.
    fn hole_template(&self, part: usize, hole: usize, rot_deg: f64) -> Option<Arc<HoleTemplate>> {
        let ring = transform_ring(&self.parts[part].polygon.holes[hole], rot_deg, [0.0, 0.0]);
        let area = ring_signed_area(&ring).abs();
        if area < self.min_part_area_mm2 {
            return None;
        }
        let key = cache::key(&[self.opts.spacing_mm], &ring);
        self.cache.hole(key, || {
            let import = |r: &Ring| {
                self.importer.import_container(&ExtContainer {
                    id: 1,
                    shape: ExtShape::SimplePolygon(to_ext(r)),
                    zones: vec![],
                })
            };
            // Simplified like the parts (the gap covers it); as cut when the engine rejects that.
            let container = import(&engine_ring(&ring))
                .or_else(|_| import(&ring))
                // A hole too narrow to survive the spacing offset holds nothing: not an error.
                .ok()?;
            Some(HoleTemplate {
                inscribed_mm: f64::from(container.outer_cd().poi().radius),
                layout: Layout::new(container),
                bbox_mm: ring_bbox(&ring),
                area_mm2: area,
            })
        })
    }
}

impl SheetState {
    /// The sheet's hole bins by increasing free area, ties by creation order.
    pub(super) fn holes_smallest_first(&self) -> Vec<usize> {
        let mut holes: Vec<usize> = (1..self.bins.len()).collect();
        holes.sort_by(|&a, &b| {
            self.bins[a]
                .free_area_mm2
                .total_cmp(&self.bins[b].free_area_mm2)
                .then(a.cmp(&b))
        });
        holes
    }
}
