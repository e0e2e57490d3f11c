//! Struts between the parts of a layer: a spade Delaunay triangulation over one interior point per
//! part, reduced to its minimum spanning tree (or kept whole), minus the struts the user drops.

use spade::{DelaunayTriangulation, Point2, Triangulation};

use crate::layout::parts::geom::{bar, interior_point, nearest_points};
use crate::layout::parts::{LayerPlan, PartsOptions, StrutInfo, StrutKind, StrutMode, part_letter};
use crate::util::dsu::Dsu;
use crate::util::geom2d::Polygon;
use crate::{Error, Result};

/// A candidate strut: gap (mm), parts a < b, nearest points on a and on b.
type Candidate = (f64, usize, usize, [f64; 2], [f64; 2]);

impl LayerPlan {
    /// Struts of one layer: Delaunay over the parts, MST or all edges, minus the dropped ones.
    /// Every strut built is pushed onto `struts`.
    pub(super) fn new(
        li: usize,
        parts: &[Polygon],
        opts: &PartsOptions,
        ext_mm: f64,
        struts: &mut Vec<StrutInfo>,
    ) -> Result<LayerPlan> {
        let n = parts.len();
        let centres: Vec<[f64; 2]> = parts.iter().map(interior_point).collect();
        let edges = candidate_edges(li, &centres)?;
        // Gap and nearest points of every candidate edge.
        let mut weighted: Vec<Candidate> = edges
            .iter()
            .map(|&(a, b)| {
                let (g, p, q) = nearest_points(&parts[a], &parts[b]);
                (g, a, b, p, q)
            })
            .collect();
        weighted.sort_by(|x, y| x.0.total_cmp(&y.0).then((x.1, x.2).cmp(&(y.1, y.2))));
        let mut chosen = choose(&weighted, opts.struts, n);
        check_dropped(li, &chosen, opts)?;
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
        StrutMode::Mst => {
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
