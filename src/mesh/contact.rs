//! Where the triangles of a mesh meet beyond the edges and corners they share: crossings,
//! touches, coplanar overlaps and coincident faces, within a shell or between shells.
//!
//! Every pair of triangles whose bounding boxes overlap is decided by
//! [`super::exact::triangles_meet`] (exact predicates); the pairs come from a bounding-volume
//! hierarchy over the triangles in Morton order, traversed against itself in parallel. The tree
//! and the order of its traversal depend only on the mesh, so the answer (and which contacts are
//! kept as examples) is the same on any thread count. Degenerate triangles (collinear corners)
//! bound no area and take no part.

use rayon::prelude::*;

use super::exact::{fan_is_flat_enough, projection_axis, triangles_meet};

/// Two triangles that meet beyond what they share, and a point (mm) near where they do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Contact {
    /// The two faces, the lower index first.
    pub faces: [u32; 2],
    /// The middle of the overlap of the two triangles' bounding boxes (mm): near the contact.
    pub near: [f64; 3],
}

/// What a scan found: how many pairs meet, and the first few of them (in face order).
#[derive(Debug, Clone, Default)]
pub(crate) struct Contacts {
    /// Pairs of triangles that meet.
    pub count: usize,
    /// Up to [`SAMPLES`] of them, sorted by face indices.
    pub samples: Vec<Contact>,
}

/// How many contacts a scan keeps as examples.
pub(crate) const SAMPLES: usize = 256;

impl Contacts {
    fn merge(mut self, other: Contacts) -> Contacts {
        self.count += other.count;
        self.samples.extend(other.samples);
        self.samples.sort_by_key(|c| c.faces);
        self.samples.truncate(SAMPLES);
        self
    }
}

/// A triangle's box, rounded outward to `f32` (half the memory traffic; never misses a pair).
#[derive(Clone, Copy)]
struct Item {
    lo: [f32; 3],
    hi: [f32; 3],
    face: u32,
}

/// A node of the hierarchy: a box over a run of the sorted items, and its two halves unless it
/// is a leaf.
struct Node {
    lo: [f32; 3],
    hi: [f32; 3],
    start: u32,
    end: u32,
    kids: Option<(u32, u32)>,
}

/// What the traversal reads.
struct Ctx<'a> {
    vertices: &'a [[f64; 3]],
    faces: &'a [[u32; 3]],
    items: &'a [Item],
    nodes: &'a [Node],
    /// Per vertex: its fan is certified flat, so pairs meeting there need no test.
    flat: &'a [bool],
}

/// Items per leaf.
const LEAF: usize = 4;

fn overlap(alo: &[f32; 3], ahi: &[f32; 3], blo: &[f32; 3], bhi: &[f32; 3]) -> bool {
    (0..3).all(|k| alo[k] <= bhi[k] && blo[k] <= ahi[k])
}

/// `x` rounded down (`up` false) or up to an `f32`.
fn round_f32(x: f64, up: bool) -> f32 {
    let r = x as f32;
    if up && (r as f64) < x {
        r.next_up()
    } else if !up && (r as f64) > x {
        r.next_down()
    } else {
        r
    }
}

/// Spreads the low 21 bits of `x` to every third bit (for a 63-bit Morton code).
fn spread(mut x: u64) -> u64 {
    x &= 0x1f_ffff;
    x = (x | x << 32) & 0x1f00000000ffff;
    x = (x | x << 16) & 0x1f0000ff0000ff;
    x = (x | x << 8) & 0x100f00f00f00f00f;
    x = (x | x << 4) & 0x10c30c30c30c30c3;
    (x | x << 2) & 0x1249249249249249
}

/// Per vertex, whether its triangles are proven to meet only along their shared edges
/// ([`fan_is_flat_enough`]): on a smooth surface nearly all are, which spares the exact test of
/// every pair of neighbours.
fn flat_fans(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Vec<bool> {
    let n = vertices.len();
    let mut start = vec![0u32; n + 1];
    for f in faces {
        for &v in f {
            start[v as usize + 1] += 1;
        }
    }
    for v in 0..n {
        start[v + 1] += start[v];
    }
    let mut fill = start.clone();
    let mut around = vec![0u32; 3 * faces.len()];
    for (fi, f) in faces.iter().enumerate() {
        for &v in f {
            around[fill[v as usize] as usize] = fi as u32;
            fill[v as usize] += 1;
        }
    }
    (0..n)
        .into_par_iter()
        .with_min_len(1024)
        .map_init(Vec::new, |fan, v| {
            fan.clear();
            fan.extend(
                around[start[v] as usize..start[v + 1] as usize]
                    .iter()
                    .map(|&f| {
                        let t = faces[f as usize];
                        let k = t.iter().position(|&x| x as usize == v).unwrap_or(0);
                        (
                            vertices[t[(k + 1) % 3] as usize],
                            vertices[t[(k + 2) % 3] as usize],
                        )
                    }),
            );
            fan.len() >= 3 && fan_is_flat_enough(vertices[v], fan)
        })
        .collect()
}

/// Every pair of triangles of `faces` (over `vertices`, mm) that meet beyond shared corners and
/// edges.
pub(crate) fn scan(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Contacts {
    let items = sorted_items(vertices, faces);
    if items.len() < 2 {
        return Contacts::default();
    }
    let flat = flat_fans(vertices, faces);
    let mut nodes = Vec::with_capacity(2 * items.len() / LEAF + 2);
    build(&items, 0, items.len(), &mut nodes);
    let cx = Ctx {
        vertices,
        faces,
        items: &items,
        nodes: &nodes,
        flat: &flat,
    };
    let root = (nodes.len() - 1) as u32;
    // One query per leaf against the leaves after it; each task keeps its smallest samples, so
    // the merged samples are the globally smallest whatever the split.
    let leaves: Vec<u32> = (0..nodes.len() as u32)
        .filter(|&n| nodes[n as usize].kids.is_none())
        .collect();
    let mut found = leaves
        .par_iter()
        .with_min_len(256)
        .fold(Contacts::default, |mut acc, &leaf| {
            query(&cx, root, leaf, &mut acc);
            if acc.samples.len() > 2 * SAMPLES {
                acc.samples.sort_by_key(|c| c.faces);
                acc.samples.truncate(SAMPLES);
            }
            acc
        })
        .reduce(Contacts::default, Contacts::merge);
    found.samples.sort_by_key(|c| c.faces);
    found.samples.truncate(SAMPLES);
    found
}

/// The boxes of the non-degenerate triangles, sorted along a Morton curve through their
/// centres (ties by face), so that runs of them are compact in space.
fn sorted_items(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Vec<Item> {
    let items: Vec<Item> = faces
        .par_iter()
        .enumerate()
        .filter_map(|(f, idx)| {
            let p = idx.map(|v| vertices[v as usize]);
            projection_axis(&p)?;
            let lo = [0, 1, 2].map(|k| round_f32(p[0][k].min(p[1][k]).min(p[2][k]), false));
            let hi = [0, 1, 2].map(|k| round_f32(p[0][k].max(p[1][k]).max(p[2][k]), true));
            Some(Item {
                lo,
                hi,
                face: f as u32,
            })
        })
        .collect();
    let (lo, hi) = items.iter().fold(
        ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]),
        |(lo, hi), t| {
            (
                [0, 1, 2].map(|k| lo[k].min(t.lo[k])),
                [0, 1, 2].map(|k| hi[k].max(t.hi[k])),
            )
        },
    );
    let scale = [0, 1, 2].map(|k| {
        let d = hi[k] as f64 - lo[k] as f64;
        if d > 0.0 {
            ((1u64 << 21) - 1) as f64 / d
        } else {
            0.0
        }
    });
    let mut keyed: Vec<(u64, Item)> = items
        .into_par_iter()
        .map(|t| {
            let c = |k: usize| {
                let mid = 0.5 * (t.lo[k] as f64 + t.hi[k] as f64);
                spread(((mid - lo[k] as f64) * scale[k]) as u64)
            };
            (c(0) | c(1) << 1 | c(2) << 2, t)
        })
        .collect();
    // Faces are unique, so the order is total: the same on every run.
    keyed.par_sort_unstable_by_key(|(c, t)| (*c, t.face));
    keyed.into_iter().map(|(_, t)| t).collect()
}

/// Appends the hierarchy over `items[start..end]` to `nodes` (children first); returns its
/// index.
fn build(items: &[Item], start: usize, end: usize, nodes: &mut Vec<Node>) -> u32 {
    let node = if end - start <= LEAF {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for t in &items[start..end] {
            for k in 0..3 {
                lo[k] = lo[k].min(t.lo[k]);
                hi[k] = hi[k].max(t.hi[k]);
            }
        }
        Node {
            lo,
            hi,
            start: start as u32,
            end: end as u32,
            kids: None,
        }
    } else {
        let mid = start + (end - start) / 2;
        let l = build(items, start, mid, nodes);
        let r = build(items, mid, end, nodes);
        let (a, b) = (&nodes[l as usize], &nodes[r as usize]);
        Node {
            lo: [0, 1, 2].map(|k| a.lo[k].min(b.lo[k])),
            hi: [0, 1, 2].map(|k| a.hi[k].max(b.hi[k])),
            start: start as u32,
            end: end as u32,
            kids: Some((l, r)),
        }
    };
    nodes.push(node);
    (nodes.len() - 1) as u32
}

/// The pair test, with the contact recorded into `out`.
fn test(cx: &Ctx, a: &Item, b: &Item, out: &mut Contacts) {
    if !overlap(&a.lo, &a.hi, &b.lo, &b.hi) {
        return;
    }
    let (ia, ib) = (cx.faces[a.face as usize], cx.faces[b.face as usize]);
    // Neighbours around a certified vertex meet only along what they share.
    if ia.iter().any(|v| cx.flat[*v as usize] && ib.contains(v)) {
        return;
    }
    let (pa, pb) = (
        ia.map(|v| cx.vertices[v as usize]),
        ib.map(|v| cx.vertices[v as usize]),
    );
    let (Some(xa), Some(xb)) = (projection_axis(&pa), projection_axis(&pb)) else {
        return;
    };
    if triangles_meet(&pa, ia, xa, &pb, ib, xb) {
        out.count += 1;
        let near =
            [0, 1, 2].map(|k| 0.5 * (a.lo[k].max(b.lo[k]) as f64 + a.hi[k].min(b.hi[k]) as f64));
        out.samples.push(Contact {
            faces: [a.face.min(b.face), a.face.max(b.face)],
            near,
        });
    }
}

/// Contacts of the triangles of leaf `leaf` with each other and with those of the leaves after
/// it (by sorted position), found by descending from `root` with an explicit stack.
fn query(cx: &Ctx, root: u32, leaf: u32, out: &mut Contacts) {
    let me = &cx.nodes[leaf as usize];
    let mine = &cx.items[me.start as usize..me.end as usize];
    for i in 0..mine.len() {
        for j in i + 1..mine.len() {
            test(cx, &mine[i], &mine[j], out);
        }
    }
    let mut stack = [0u32; 64];
    stack[0] = root;
    let mut top = 1;
    while top > 0 {
        top -= 1;
        let n = &cx.nodes[stack[top] as usize];
        if n.end <= me.end || !overlap(&n.lo, &n.hi, &me.lo, &me.hi) {
            continue;
        }
        match n.kids {
            Some((l, r)) => {
                stack[top] = r;
                stack[top + 1] = l;
                top += 2;
            }
            None => {
                for x in mine {
                    for y in &cx.items[n.start as usize..n.end as usize] {
                        test(cx, x, y, out);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::shapes::{Soup, cuboid, torus, uv_sphere};

    fn count(s: &Soup) -> usize {
        scan(&s.vertices, &s.faces).count
    }

    #[test]
    fn closed_surfaces_have_no_contacts() {
        assert_eq!(count(&cuboid([0.0; 3], [1.0, 2.0, 3.0])), 0);
        assert_eq!(count(&uv_sphere([0.0; 3], 5.0, 40, 80)), 0);
        assert_eq!(count(&torus([0.0; 3], 10.0, 3.0, 120, 40)), 0);
    }

    #[test]
    fn overlapping_touching_and_nested_bodies() {
        let c = |x: f64, y: f64, z: f64| cuboid([x, y, z], [x + 10.0, y + 10.0, z + 10.0]);
        // Shifted along one axis: the faces y = 0, 10 and z = 0, 10 overlap in their planes.
        assert!(count(&c(0.0, 0.0, 0.0).join(c(5.0, 0.0, 0.0))) > 0);
        assert!(
            count(&c(0.0, 0.0, 0.0).join(c(10.0, 0.0, 0.0))) > 0,
            "touching faces"
        );
        assert!(
            count(&c(0.0, 0.0, 0.0).join(c(10.0, 10.0, 10.0))) > 0,
            "touching corners"
        );
        assert_eq!(count(&c(0.0, 0.0, 0.0).join(c(10.5, 0.0, 0.0))), 0);
        let nested = cuboid([0.0; 3], [20.0; 3]).join(cuboid([8.0; 3], [12.0; 3]));
        assert_eq!(count(&nested), 0);
        let dup = c(0.0, 0.0, 0.0).join(c(0.0, 0.0, 0.0));
        assert!(count(&dup) >= 12, "every face coincides with its copy");
    }

    #[test]
    #[ignore]
    fn bench_scan_torus() {
        let s = torus([0.0; 3], 200.0, 60.0, 1000, 500);
        for _ in 0..3 {
            let t = std::time::Instant::now();
            let c = scan(&s.vertices, &s.faces);
            println!("scan 1M: {:?} count {}", t.elapsed(), c.count);
        }
    }

    #[test]
    fn a_surface_pushed_through_itself_is_found() {
        // A sphere whose north cap is pushed down through the south cap.
        let mut s = uv_sphere([0.0; 3], 10.0, 24, 48);
        for p in &mut s.vertices {
            if p[2] > 6.0 {
                p[2] -= 30.0;
            }
        }
        assert!(count(&s) > 0);
    }
}
