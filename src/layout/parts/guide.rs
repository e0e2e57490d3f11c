//! Loose parts and the face each layer is cut on: which parts sit on a glue guide (and so need no
//! strut), and the pivot layer the stack is glued out from. Layers above the pivot go onto the
//! guide engraved on the top face of the layer below, as the paper stacks them; layers below it are
//! cut face down (mirrored on the sheet), so the guide lands on their bottom face and the layer
//! under them goes onto it with the stack turned over. A model that widens upward then gets its
//! lower parts loose too.

use crate::layout::job::path_length_mm;
use crate::layout::parts::geom::clip_rings_inside;
use crate::layout::parts::struts::{self, Candidate};
use crate::layout::parts::{Builder, GUIDE_FLUSH_MM, GUIDE_MIN_SHARE, Joint, LayerPlan, StrutMode};
use crate::util::dsu::Dsu;
use crate::util::geom2d::{self, BoolOp, MultiPolygon, Polygon, Ring};

/// What the pivot choice and the struts need of one layer with wood.
pub(super) struct LayerInput {
    /// Layer index.
    pub(super) li: usize,
    /// Its candidate struts, sorted by gap.
    pub(super) weighted: Vec<Candidate>,
    /// How the strip joins it.
    pub(super) joint: Joint,
    /// The strut from the strip, if the band misses the layer (listed after the layer's own).
    pub(super) strip_strut: Vec<crate::layout::parts::StrutInfo>,
    /// Which parts sit on a guide: with none, on the layer below, on the layer above.
    pub(super) guided: [Vec<bool>; 3],
}

impl LayerInput {
    /// Which parts sit on the guide of layer `by` (`None`: no guide), for this layer at `li`.
    pub(super) fn guided_by(&self, by: Option<usize>) -> &[bool] {
        &self.guided[guide_slot(self.li, by)]
    }
}

/// Where layer `li`'s flags (and costs) for the guide of layer `by` are kept: 0 for none, 1 for
/// the layer below, 2 for the layer above.
fn guide_slot(li: usize, by: Option<usize>) -> usize {
    match by {
        None => 0,
        Some(g) if g < li => 1,
        Some(_) => 2,
    }
}

/// The layer whose engraving guides layer `li`'s parts when the stack is glued out from `pivot`:
/// the one below for layers above the pivot, the one above for layers under `pivot - 1` (both
/// cut face down); none for the pivot and the layer under it, which meet engraving-free faces.
pub(super) fn guide_layer(li: usize, pivot: usize) -> Option<usize> {
    if li > pivot {
        Some(li - 1)
    } else if li + 1 < pivot {
        Some(li + 1)
    } else {
        None
    }
}

impl Builder<'_> {
    /// Whether layer `li` is cut face down: below the pivot.
    pub(super) fn face_down(&self, li: usize) -> bool {
        li < self.pivot
    }

    /// The layer whose outline is engraved on layer `li` as its glue guide: the next one on the
    /// face that gets engraved (above for a face-up layer, below for a face-down one).
    pub(super) fn guide_of(&self, li: usize) -> Option<usize> {
        if self.face_down(li) {
            li.checked_sub(1)
        } else {
            Some(li + 1)
        }
    }

    /// Which of layer `li`'s `parts` sit on a guide: with none, on the layer below, on the layer
    /// above (see [`Self::guided_by`]); a part without room for a readable label of its own
    /// ([`LOOSE_LABEL_MIN_MM`]) stays held.
    pub(super) fn guide_flags(
        &self,
        li: usize,
        parts: &[Polygon],
        grown: &[MultiPolygon],
    ) -> [Vec<bool>; 3] {
        let mut flags =
            [None, li.checked_sub(1), Some(li + 1)].map(|by| self.guided_by(by, parts, grown));
        if flags[1..].iter().flatten().any(|&g| g) {
            // The widest label a loose piece of this layer can get.
            let text = super::label::short_id(&format!("L{li:03}-WW"));
            for (i, p) in parts.iter().enumerate() {
                if (flags[1][i] || flags[2][i])
                    && self.label_height_on(&text, std::slice::from_ref(p))
                        < self.loose_label_min_mm()
                {
                    flags[1][i] = false;
                    flags[2][i] = false;
                }
            }
        }
        flags
    }

    /// The `guided` parts among `parts` that the scaffolding of another piece of their layer
    /// (struts of `plan`, or the strip of `joint` and its strut) runs over.
    pub(super) fn clashes(
        &self,
        parts: &[Polygon],
        guided: &[bool],
        plan: &LayerPlan,
        joint: &Joint,
    ) -> Vec<usize> {
        let strip_piece = plan.piece_of[joint.part];
        let overlaps =
            |a: [f64; 4], b: [f64; 4]| a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3];
        let mut out = Vec::new();
        for (i, p) in parts.iter().enumerate().filter(|&(i, _)| guided[i]) {
            let (k, pb) = (plan.piece_of[i], p.bbox());
            let mut rings: Vec<&Ring> = plan
                .bars
                .iter()
                .enumerate()
                .filter(|&(kk, _)| kk != k)
                .flat_map(|(_, r)| r)
                .collect();
            if k != strip_piece {
                rings.push(&joint.ring);
                rings.extend(&joint.bar);
            }
            let hit = rings.iter().any(|r| {
                overlaps(geom2d::ring_bbox(r), pb) && {
                    let bar = [Polygon {
                        outer: (*r).clone(),
                        holes: vec![],
                    }];
                    let common = geom2d::boolean(
                        &self.grid,
                        std::slice::from_ref(p),
                        &bar,
                        BoolOp::Intersection,
                    );
                    geom2d::multi_area(&common) > 1e-6
                }
            });
            if hit {
                out.push(i);
            }
        }
        out
    }

    /// Every layer's wood grown by [`GUIDE_FLUSH_MM`] (strip frame): an outline flush with the
    /// edge there lines up by touch as well as on an engraving. Empty without glue guides or
    /// outside the guided mode, so that no part is guided.
    pub(super) fn grown_wood(&self) -> Vec<MultiPolygon> {
        if !self.opts.glue_guide || self.opts.struts != StrutMode::Guided {
            return Vec::new();
        }
        let grow = |w: &MultiPolygon| geom2d::grow(&self.grid, w, GUIDE_FLUSH_MM);
        self.turned.iter().map(grow).collect()
    }

    /// Which of `parts` (strip frame) sit on the glue guide engraved on layer `by`: at least
    /// [`GUIDE_MIN_SHARE`] of the part's outline lies on that layer's wood or flush with its edge
    /// (`grown`, from [`Self::grown_wood`]). None without a guiding layer or grown wood.
    pub(super) fn guided_by(
        &self,
        by: Option<usize>,
        parts: &[Polygon],
        grown: &[MultiPolygon],
    ) -> Vec<bool> {
        let wood = match by.and_then(|i| grown.get(i)) {
            Some(w) if !w.is_empty() => geom2d::rings(w),
            _ => return vec![false; parts.len()],
        };
        parts
            .iter()
            .map(|p| {
                let rings = geom2d::rings(std::slice::from_ref(p));
                let all: f64 = rings.iter().map(|r| path_length_mm(r, true)).sum();
                let on: f64 = clip_rings_inside(&self.grid, &rings, &wood)
                    .iter()
                    .map(|l| l.length_mm())
                    .sum();
                all > 0.0 && on >= GUIDE_MIN_SHARE * all
            })
            .collect()
    }

    /// The pivot for `layers`: the layer the stack is glued out from that gives the smallest sum
    /// of piece bounding boxes (the strip's run aside), the lowest on ties, so 0 (nothing face
    /// down) unless turning layers over frees more wood from struts. Always 0 outside the guided
    /// mode or without glue guides.
    pub(super) fn choose_pivot(&self, layers: &[LayerInput]) -> usize {
        if self.opts.struts != StrutMode::Guided || !self.opts.glue_guide {
            return 0;
        }
        // Per layer: the pieces' bounding-box sum guided by nothing, by the layer below, above.
        let costs: Vec<[f64; 3]> = layers
            .iter()
            .map(|l| {
                let parts = &self.turned[l.li];
                l.guided.each_ref().map(|guided| {
                    let held = (l.joint.part, guided.as_slice());
                    let tree = struts::kept(&l.weighted, StrutMode::Guided, parts.len(), held);
                    pieces_bbox_mm2(parts, &tree)
                })
            })
            .collect();
        let total = |p: usize| -> f64 {
            layers
                .iter()
                .zip(&costs)
                .map(|(l, c)| c[guide_slot(l.li, guide_layer(l.li, p))])
                .sum()
        };
        let mut best = (0, total(0));
        for p in 1..self.turned.len() {
            let t = total(p);
            if t < best.1 - 1e-9 * best.1.abs() {
                best = (p, t);
            }
        }
        best.0
    }
}

/// Sum of the bounding-box areas (mm2) of the pieces that the struts `tree` make of `parts`.
fn pieces_bbox_mm2(parts: &[Polygon], tree: &[Candidate]) -> f64 {
    let mut dsu = Dsu::new(parts.len());
    for e in tree {
        dsu.union(e.1 as u32, e.2 as u32);
    }
    let (labels, k) = dsu.labels();
    let mut boxes = vec![
        [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY
        ];
        k
    ];
    for (p, &l) in parts.iter().zip(&labels) {
        let (b, a) = (p.bbox(), &mut boxes[l as usize]);
        *a = [
            a[0].min(b[0]),
            a[1].min(b[1]),
            a[2].max(b[2]),
            a[3].max(b[3]),
        ];
    }
    boxes
        .iter()
        .filter(|b| b[2] >= b[0])
        .map(|b| (b[2] - b[0]) * (b[3] - b[1]))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layers_above_the_pivot_use_the_one_below_and_layers_under_it_the_one_above() {
        // Pivot 0: nothing face down, every layer but the first on the one below.
        assert_eq!(guide_layer(0, 0), None);
        assert_eq!(guide_layer(3, 0), Some(2));
        // Pivot 4: 4 and 3 meet bare faces; 0-2 go onto the layer above, 5 up onto the one below.
        assert_eq!(
            (0..7).map(|li| guide_layer(li, 4)).collect::<Vec<_>>(),
            [Some(1), Some(2), Some(3), None, None, Some(4), Some(5)]
        );
    }

    #[test]
    fn piece_boxes_follow_the_tree() {
        let sq = |x: f64| Polygon {
            outer: vec![[x, 0.0], [x + 10.0, 0.0], [x + 10.0, 10.0], [x, 10.0]],
            holes: vec![],
        };
        let parts = [sq(0.0), sq(20.0), sq(40.0)];
        assert_eq!(pieces_bbox_mm2(&parts, &[]), 300.0);
        let e: Candidate = (10.0, 0, 1, [10.0, 5.0], [20.0, 5.0]);
        assert_eq!(pieces_bbox_mm2(&parts, &[e]), 300.0 + 100.0);
    }
}
