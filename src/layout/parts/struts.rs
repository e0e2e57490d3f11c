//! Struts between the parts of a layer: a spade Delaunay triangulation over one interior point per
//! part, reduced to its minimum spanning tree (or kept whole), without the branches that end in
//! parts placed on a glue guide (by default), minus the struts the user drops.

use spade::{DelaunayTriangulation, Point2, Triangulation};

use crate::layout::parts::geom::{bar, interior_point, nearest_points};
use crate::layout::parts::{LayerPlan, PartsOptions, StrutInfo, StrutKind, StrutMode, part_letter};
use crate::util::dsu::Dsu;
use crate::util::geom2d::Polygon;
use crate::{Error, Result};

/// A candidate strut: gap (mm), parts a < b, nearest points on a and on b.
pub(super) type Candidate = (f64, usize, usize, [f64; 2], [f64; 2]);

/// The candidate struts of layer `li` (its `parts`): the Delaunay edges with their gaps and
/// nearest points, sorted by gap.
pub(super) fn candidates(li: usize, parts: &[Polygon]) -> Result<Vec<Candidate>> {
    let centres: Vec<[f64; 2]> = parts.iter().map(interior_point).collect();
    let edges = candidate_edges(li, &centres)?;
    let mut weighted: Vec<Candidate> = edges
        .iter()
        .map(|&(a, b)| {
            let (g, p, q) = nearest_points(&parts[a], &parts[b]);
            (g, a, b, p, q)
        })
        .collect();
    weighted.sort_by(|x, y| x.0.total_cmp(&y.0).then((x.1, x.2).cmp(&(y.1, y.2))));
    Ok(weighted)
}

/// The struts `mode` keeps of the sorted `weighted` candidates over `n` parts, before the user's
/// drops: `held` is the part the strip holds and which parts sit on a glue guide.
pub(super) fn kept(
    weighted: &[Candidate],
    mode: StrutMode,
    n: usize,
    held: (usize, &[bool]),
) -> Vec<Candidate> {
    let mut chosen = choose(weighted, mode, n);
    if mode == StrutMode::Guided {
        let mut roots = vec![false; n];
        roots[held.0] = true;
        prune_guided(&mut chosen, &roots, held.1);
    }
    chosen
}

/// The parts that keep their struts in the forest `chosen` (after the user's drops): the one the
/// strip holds, and in every group the drops cut off from it its largest guided part, which then
/// places the group on its guide.
fn roots_after_drops(parts: &[Polygon], chosen: &[Candidate], held: (usize, &[bool])) -> Vec<bool> {
    let n = parts.len();
    let mut dsu = Dsu::new(n);
    for e in chosen {
        dsu.union(e.1 as u32, e.2 as u32);
    }
    let strip_group = dsu.find(held.0 as u32);
    let mut best: std::collections::BTreeMap<u32, (f64, usize)> = Default::default();
    for i in (0..n).filter(|&i| held.1[i]) {
        let g = dsu.find(i as u32);
        let a = parts[i].area();
        if g != strip_group && best.get(&g).is_none_or(|&(ba, _)| a > ba) {
            best.insert(g, (a, i));
        }
    }
    let mut roots = vec![false; n];
    roots[held.0] = true;
    for (_, i) in best.into_values() {
        roots[i] = true;
    }
    roots
}

impl LayerPlan {
    /// Struts of layer `li` (its `parts` and their sorted candidates `weighted`): MST or all edges,
    /// minus the dropped ones, then without the guided branches (`held` = the part the strip holds
    /// and which parts sit on a glue guide). Every strut built is pushed onto `struts`.
    pub(super) fn new(
        li: usize,
        parts: &[Polygon],
        weighted: &[Candidate],
        opts: &PartsOptions,
        ext_mm: f64,
        held: (usize, &[bool]),
        struts: &mut Vec<StrutInfo>,
    ) -> Result<LayerPlan> {
        let n = parts.len();
        let centres: Vec<[f64; 2]> = parts.iter().map(interior_point).collect();
        // Drops name struts of the whole tree (what `--struts mst` builds), whichever strip side
        // and pivot the layout picks; the guided branches come off what is left.
        let mut chosen = choose(weighted, opts.struts, n);
        check_dropped(li, &chosen, opts)?;
        chosen.retain(|e| {
            !opts
                .drop_struts
                .iter()
                .any(|d| d.layer == li && (d.a.min(d.b), d.a.max(d.b)) == (e.1, e.2))
        });
        if opts.struts == StrutMode::Guided {
            let roots = roots_after_drops(parts, &chosen, held);
            prune_guided(&mut chosen, &roots, held.1);
        }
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
}

/// The Delaunay edges between the parts with interior points `centres` (a < b, sorted); the one
/// edge of two parts; none for one.
fn candidate_edges(li: usize, centres: &[[f64; 2]]) -> Result<Vec<(usize, usize)>> {
    let n = centres.len();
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
    Ok(edges)
}

/// The candidates (sorted by gap) that become struts: all of them, or the minimum spanning tree
/// over the `n` parts.
fn choose(weighted: &[Candidate], mode: StrutMode, n: usize) -> Vec<Candidate> {
    let mut chosen = Vec::new();
    match mode {
        StrutMode::Delaunay => chosen = weighted.to_vec(),
        StrutMode::Mst | StrutMode::Guided => {
            let mut dsu = Dsu::new(n);
            for e in weighted {
                if dsu.find(e.1 as u32) != dsu.find(e.2 as u32) {
                    dsu.union(e.1 as u32, e.2 as u32);
                    chosen.push(*e);
                }
            }
        }
    }
    chosen
}

/// Removes from the forest `chosen` every branch that ends in guided parts: a leaf that is not one
/// of the `roots` (the part the strip holds, see [`roots_after_drops`]) and is `guided` loses its
/// strut, until no such leaf is left. What stays holds every unguided part to a root, through
/// guided parts where the tree runs so.
fn prune_guided(chosen: &mut Vec<Candidate>, roots: &[bool], guided: &[bool]) {
    loop {
        let mut degree = vec![0usize; guided.len()];
        for e in chosen.iter() {
            degree[e.1] += 1;
            degree[e.2] += 1;
        }
        let loose = |p: usize| !roots[p] && degree[p] == 1 && guided[p];
        let before = chosen.len();
        chosen.retain(|e| !loose(e.1) && !loose(e.2));
        if chosen.len() == before {
            return;
        }
    }
}

/// Errors when a strut dropped on layer `li` is not among the `chosen` ones, listing those.
fn check_dropped(li: usize, chosen: &[Candidate], opts: &PartsOptions) -> Result<()> {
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
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tree edge between parts `a` < `b`.
    fn e(a: usize, b: usize) -> Candidate {
        (1.0, a, b, [0.0, 0.0], [1.0, 0.0])
    }

    #[test]
    fn guided_leaves_lose_their_struts_but_connectors_stay() {
        // A chain 0 - 1 - 2 held at 0: a guided end comes loose, then a guided part before it.
        let root = [true, false, false];
        let mut t = vec![e(0, 1), e(1, 2)];
        prune_guided(&mut t, &root, &[false, true, true]);
        assert!(t.is_empty());
        // A guided part that holds an unguided one keeps both struts.
        let mut t = vec![e(0, 1), e(1, 2)];
        prune_guided(&mut t, &root, &[false, true, false]);
        assert_eq!(t.len(), 2);
        // The part the strip holds never comes loose, guided or not.
        let mut t = vec![e(0, 1), e(0, 2)];
        prune_guided(&mut t, &root, &[true, false, true]);
        assert_eq!(t.iter().map(|x| (x.1, x.2)).collect::<Vec<_>>(), [(0, 1)]);
        // The other modes keep the whole tree.
        let w = vec![e(0, 1), e(1, 2), e(0, 2)];
        assert_eq!(kept(&w, StrutMode::Mst, 3, (0, &[true; 3])).len(), 2);
        assert_eq!(kept(&w, StrutMode::Delaunay, 3, (0, &[true; 3])).len(), 3);
        assert!(kept(&w, StrutMode::Guided, 3, (0, &[true; 3])).is_empty());
    }

    #[test]
    fn a_group_cut_off_by_a_drop_keeps_its_largest_guided_part_as_root() {
        let sq = |x: f64, s: f64| Polygon {
            outer: vec![[x, 0.0], [x + s, 0.0], [x + s, s], [x, s]],
            holes: vec![],
        };
        // Parts 0 (the strip's), then 1 - 2 - 3 cut off from it: 2 is the largest guided one.
        let parts = [sq(0.0, 10.0), sq(20.0, 5.0), sq(30.0, 8.0), sq(50.0, 4.0)];
        let guided = [false, false, true, true];
        let forest = vec![e(1, 2), e(2, 3)];
        let roots = roots_after_drops(&parts, &forest, (0, &guided));
        assert_eq!(roots, [true, false, true, false]);
        let mut t = forest.clone();
        prune_guided(&mut t, &roots, &guided);
        // 3 comes off; 1 (unguided) stays held by 2, which sits on its guide.
        assert_eq!(t.iter().map(|x| (x.1, x.2)).collect::<Vec<_>>(), [(1, 2)]);
    }
}
