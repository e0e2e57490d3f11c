//! Part-in-part: every hole of a placed part becomes a bin of its own (sheet coordinates, nest
//! depth one more than its host's), tried smallest first before any open sheet area.

use jagua_rs::entities::Layout;
use jagua_rs::io::ext_repr::{ExtContainer, ExtShape};

use crate::layout::nest::engine::to_ext;
use crate::layout::nest::{Bin, Nester, Placement, SheetState};
use crate::util::geom2d::{ring_bbox, ring_signed_area, transform_ring};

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
        let ring = transform_ring(
            &self.parts[pl.part].polygon.holes[hole],
            pl.rotation_deg,
            pl.translation_mm,
        );
        let area = ring_signed_area(&ring).abs();
        if area < self.min_part_area_mm2 {
            return None;
        }
        let container = self
            .importer
            .import_container(&ExtContainer {
                id: 1,
                // The hole as cut, not simplified: jagua-rs's own container preparation trips its
                // shape-validity assertion on some simplified holes.
                shape: ExtShape::SimplePolygon(to_ext(&ring)),
                zones: vec![],
            })
            // A hole too narrow to survive the spacing offset holds nothing: not an error.
            .ok()?;
        let b = ring_bbox(&ring);
        let min_side = (b[2] - b[0]).min(b[3] - b[1]);
        let inscribed_mm = f64::from(container.outer_cd().poi().radius);
        Some(Bin {
            inscribed_mm,
            layout: Layout::new(container),
            free_box: b,
            free_area_mm2: area,
            host: Some((pl.part, hole)),
            depth: pl.nest_depth + 1,
            step_mm: (min_side / 30.0).clamp(1.0, 5.0),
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
