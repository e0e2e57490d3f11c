//! The parts stage on real designs: struts, alignment strip, labels, glue guides and kerf.
//!
//! A three-box model (three disconnected parts on every layer) is designed by the real binary;
//! the tests then build its pieces and check them with independent geometry.

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use buoyant::design::DesignFile;
use buoyant::layout::parts::{self, DropStrut, PartsOptions, StrutKind, StrutMode};
use buoyant::mesh::shapes::cuboid;
use buoyant::util::geom2d::{Polygon, ring_distance, ring_signed_area};

/// Three boxes, 30 mm tall: A and B side by side, C behind them, so every layer has three parts.
fn three_boxes_design() -> &'static DesignFile {
    static D: OnceLock<(tempfile::TempDir, DesignFile)> = OnceLock::new();
    &D.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let stl = dir.path().join("boxes.stl");
        cuboid([0.0, 0.0, 0.0], [60.0, 40.0, 30.0])
            .join(cuboid([75.0, 0.0, 0.0], [135.0, 40.0, 30.0]))
            .join(cuboid([30.0, 52.0, 0.0], [110.0, 92.0, 30.0]))
            .into_mesh()
            .unwrap()
            .write_stl(&stl)
            .unwrap();
        let d = common::design_of(&stl, "14", &dir.path().join("d"));
        (dir, d)
    })
    .1
}

/// The paper's struts: the whole minimum spanning tree, every layer one piece.
fn mst_opts() -> PartsOptions {
    PartsOptions {
        struts: StrutMode::Mst,
        ..PartsOptions::default()
    }
}

/// Indices of the layers that have wood (a cap layer can be empty).
fn wood_layers(d: &DesignFile) -> Vec<usize> {
    (0..d.layers.len())
        .filter(|&i| !d.layers[i].parts.is_empty())
        .collect()
}

fn out_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).to_path_buf()
}

fn gap(a: &Polygon, b: &Polygon) -> f64 {
    let ra: Vec<&Vec<[f64; 2]>> = std::iter::once(&a.outer).chain(&a.holes).collect();
    let rb: Vec<&Vec<[f64; 2]>> = std::iter::once(&b.outer).chain(&b.holes).collect();
    let mut g = f64::INFINITY;
    for r in &ra {
        for s in &rb {
            g = g.min(ring_distance(r, s));
        }
    }
    g
}

#[test]
fn every_layer_is_one_piece_with_struts_at_the_nearest_points() {
    let d = three_boxes_design();
    assert!(d.layers.len() >= 9, "{} layers", d.layers.len());
    let wood = wood_layers(d);
    assert!(wood.len() >= 9, "layers with wood: {wood:?}");
    assert!(
        wood.iter().all(|&i| d.layers[i].parts.len() == 3),
        "parts per layer: {:?}",
        d.layers.iter().map(|l| l.parts.len()).collect::<Vec<_>>()
    );
    let p = parts::build(d, &mst_opts()).unwrap();
    assert_eq!(p.pieces.len(), wood.len(), "one piece per layer with wood");
    for (piece, &i) in p.pieces.iter().zip(&wood) {
        assert_eq!(piece.layer, i);
        assert_eq!(piece.id, format!("L{i:03}"));
        // The outline is one polygon holding every part of its layer.
        for part in &d.layers[i].parts {
            let c = part.outer[0];
            let inner = [c[0] + 0.01 * (part.bbox()[2] - part.bbox()[0]), c[1]];
            assert!(
                part.outer
                    .iter()
                    .all(|&q| piece.outline.contains(q) || near_boundary(&piece.outline, q)),
                "layer {i}: part at {inner:?} is not inside the piece outline"
            );
        }
        assert!(!piece.score.is_empty(), "layer {i} has no score lines");
    }
    // MST over three parts: two struts per layer, each as long as the gap it bridges.
    let part_struts: Vec<_> = p
        .struts
        .iter()
        .filter(|s| s.kind == StrutKind::Parts)
        .collect();
    assert_eq!(part_struts.len(), 2 * wood.len());
    for s in part_struts {
        let parts = &d.layers[s.layer].parts;
        let g = gap(&parts[s.a], &parts[s.b]);
        assert!(
            (s.length_mm() - g).abs() < 1e-6,
            "layer {} strut {}-{}: length {} vs gap {g}",
            s.layer,
            s.a,
            s.b,
            s.length_mm()
        );
        // Its ends lie on the two parts' boundaries.
        assert!(boundary_dist(s.ends_mm[0], &parts[s.a]) < 1e-6);
        assert!(boundary_dist(s.ends_mm[1], &parts[s.b]) < 1e-6);
    }
}

/// Distance from `p` to the boundary of one polygon (mm).
fn boundary_dist(p: [f64; 2], poly: &Polygon) -> f64 {
    common::boundary_dist(p, std::slice::from_ref(poly))
}

fn near_boundary(poly: &Polygon, p: [f64; 2]) -> bool {
    boundary_dist(p, poly) < 1e-3
}

/// The low-u edge of all wood in the strip frame (mm).
fn leftmost_in_strip_frame(d: &DesignFile, strip: &parts::StripInfo) -> f64 {
    d.layers
        .iter()
        .flat_map(|l| &l.parts)
        .flat_map(|q| q.outer.iter())
        .map(|&q| strip.to_strip_frame(q)[0])
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn the_strip_is_at_the_same_place_on_every_layer_and_labels_sit_on_strip_or_glued_wood() {
    let d = three_boxes_design();
    let p = parts::build(d, &mst_opts()).unwrap();
    let s = p.strip;
    assert_eq!(s.width_mm, 8.0);
    assert!(s.quarter_turns < 4);
    let leftmost = leftmost_in_strip_frame(d, &s);
    assert!(s.u_reg_mm < leftmost - 2.9, "{s:?} vs wood from {leftmost}");
    let labels_only = parts::build(
        d,
        &PartsOptions {
            glue_guide: false,
            ..mst_opts()
        },
    )
    .unwrap();
    for (piece, lab) in p.pieces.iter().zip(&labels_only.pieces) {
        // The strip's whole free end, registration edge included, is wood of the piece.
        for k in 0..=20 {
            for j in 1..8 {
                let q = [
                    s.u_reg_mm + 0.01 + (leftmost - s.u_reg_mm - 0.02) * k as f64 / 20.0,
                    s.v0_mm + s.width_mm * j as f64 / 8.0,
                ];
                assert!(
                    piece.outline.contains(s.to_layer_frame(q)),
                    "{}: strip point {q:?} (strip frame) outside",
                    piece.id
                );
            }
        }
        // The registration edge is the piece's low-u line in the strip frame.
        let umin = piece
            .outline
            .outer
            .iter()
            .map(|&q| s.to_strip_frame(q)[0])
            .fold(f64::INFINITY, f64::min);
        assert!((umin - s.u_reg_mm).abs() < 1e-3, "{}: {umin}", piece.id);
        // Labels: on the strip's run before the wood, or on wood glued to a neighbouring layer.
        let pts: Vec<[f64; 2]> = lab.engrave.iter().flat_map(|l| l.points.clone()).collect();
        assert!(pts.len() > 10, "{}: no label strokes", piece.id);
        let li = piece.layer;
        for q in &pts {
            let sq = s.to_strip_frame(*q);
            let on_strip = sq[0] > s.u_reg_mm
                && sq[0] < leftmost
                && sq[1] > s.v0_mm
                && sq[1] < s.v0_mm + s.width_mm;
            let on = |l: usize| {
                d.layers
                    .get(l)
                    .is_some_and(|l| l.parts.iter().any(|w| w.contains(*q)))
            };
            let glued = on(li) && (on(li + 1) || (li > 0 && on(li - 1)));
            assert!(
                on_strip || glued,
                "{}: label point {q:?} neither on the strip {s:?} nor on glued wood",
                piece.id
            );
        }
    }
}

#[test]
fn a_small_layer_far_from_the_registration_edge_carries_its_label_on_the_strip() {
    let mut d = three_boxes_design().clone();
    // A small square in the middle of the footprint on the top layer: every side's strip runs
    // a long way to it.
    let top = *wood_layers(&d).last().unwrap();
    let mut c = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for b in d.layers.iter().flat_map(|l| &l.parts).map(Polygon::bbox) {
        c = [
            c[0].min(b[0]),
            c[1].min(b[1]),
            c[2].max(b[2]),
            c[3].max(b[3]),
        ];
    }
    let (cx, cy) = (0.5 * (c[0] + c[2]), 0.5 * (c[1] + c[3]));
    d.layers[top].parts = vec![Polygon {
        outer: vec![
            [cx - 6.0, cy - 6.0],
            [cx + 6.0, cy - 6.0],
            [cx + 6.0, cy + 6.0],
            [cx - 6.0, cy + 6.0],
        ],
        holes: vec![],
    }];
    let o = PartsOptions {
        glue_guide: false,
        ..PartsOptions::default()
    };
    let p = parts::build(&d, &o).unwrap();
    let s = p.strip;
    let piece = p.pieces.iter().find(|x| x.layer == top).unwrap();
    let wood_u =
        s.to_strip_frame([cx - 6.0, cy - 6.0])[0].min(s.to_strip_frame([cx + 6.0, cy + 6.0])[0]);
    assert!(wood_u - s.u_reg_mm > 30.0, "{s:?}");
    let pts: Vec<[f64; 2]> = piece
        .engrave
        .iter()
        .flat_map(|l| l.points.iter().map(|&q| s.to_strip_frame(q)))
        .collect();
    assert!(pts.len() > 10, "no label strokes");
    for q in pts {
        assert!(
            q[0] > s.u_reg_mm && q[0] < wood_u && q[1] > s.v0_mm && q[1] < s.v0_mm + s.width_mm,
            "label point {q:?} off the strip {s:?}"
        );
    }
}

#[test]
fn the_strip_side_is_chosen_so_every_piece_fits_the_sheet() {
    let d = three_boxes_design();
    let mut ext = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for b in d.layers.iter().flat_map(|l| &l.parts).map(Polygon::bbox) {
        ext = [
            ext[0].min(b[0]),
            ext[1].min(b[1]),
            ext[2].max(b[2]),
            ext[3].max(b[3]),
        ];
    }
    let (w, h) = (ext[2] - ext[0], ext[3] - ext[1]);
    assert!(w > h + 10.0, "the boxes are wider than deep: {w} x {h}");
    // A strip along the width (left or right) makes pieces w + 3 long: too long for this sheet;
    // along the depth (front or back) they are w x (h + 3) and fit.
    let fit = [w + 2.0, h + 4.0];
    let p = parts::build(
        d,
        &PartsOptions {
            fit_mm: Some(fit),
            ..PartsOptions::default()
        },
    )
    .unwrap();
    assert_eq!(p.strip.quarter_turns % 2, 1, "{:?}", p.strip);
    // A forced side and free end are kept (the layout search in `make` uses them).
    let forced = parts::build(
        d,
        &PartsOptions {
            strip_side: Some(2),
            strip_free_mm: Some(60.0),
            ..PartsOptions::default()
        },
    )
    .unwrap();
    assert_eq!(forced.strip.quarter_turns, 2);
    assert_eq!(forced.strip.free_length_mm, 60.0);
    assert!(leftmost_in_strip_frame(d, &forced.strip) - forced.strip.u_reg_mm >= 60.0 - 1e-9);
    for piece in &p.pieces {
        let b = piece.cut.bbox();
        let (pw, ph) = (b[2] - b[0], b[3] - b[1]);
        assert!(
            (pw <= fit[0] && ph <= fit[1]) || (ph <= fit[0] && pw <= fit[1]),
            "{}: {pw} x {ph} does not fit {fit:?}",
            piece.id
        );
    }
}

#[test]
fn glue_guides_lie_on_wood_and_only_below_another_layer() {
    let d = three_boxes_design();
    let p = parts::build(d, &mst_opts()).unwrap();
    let labels_only = parts::build(
        d,
        &PartsOptions {
            glue_guide: false,
            ..mst_opts()
        },
    )
    .unwrap();
    let n = d.layers.len();
    for (piece, lab) in p.pieces.iter().zip(&labels_only.pieces) {
        // The guide is what the glue-guide option adds to the labels.
        let guide: Vec<_> = piece
            .engrave
            .iter()
            .filter(|l| !lab.engrave.contains(l))
            .collect();
        let wood = &d.layers[piece.layer].parts;
        for l in &guide {
            for w in l.points.windows(2) {
                let m = [0.5 * (w[0][0] + w[1][0]), 0.5 * (w[0][1] + w[1][1])];
                assert!(
                    wood.iter().any(|q| q.contains(m) || near_boundary(q, m)),
                    "{}: guide point {m:?} off the wood",
                    piece.id
                );
            }
        }
        if piece.layer + 1 == n || d.layers[piece.layer + 1].parts.is_empty() {
            assert!(guide.is_empty(), "top layer has nothing above it");
        }
    }
    let off = PartsOptions {
        glue_guide: false,
        ..mst_opts()
    };
    let q = parts::build(d, &off).unwrap();
    let strokes = |p: &parts::Parts| p.pieces.iter().map(|x| x.engrave.len()).sum::<usize>();
    assert!(strokes(&q) < strokes(&p), "guides add strokes");
}

#[test]
fn dropping_an_mst_strut_splits_the_layer_and_unknown_struts_are_named() {
    let d = three_boxes_design();
    let base = parts::build(d, &mst_opts()).unwrap();
    let s = base.struts.iter().find(|s| s.layer == 4).unwrap().clone();
    let drop = DropStrut {
        layer: 4,
        a: s.a,
        b: s.b,
    };
    let opts = PartsOptions {
        drop_struts: vec![drop],
        ..mst_opts()
    };
    let p = parts::build(d, &opts).unwrap();
    let ids: Vec<&str> = p
        .pieces
        .iter()
        .filter(|x| x.layer == 4)
        .map(|x| x.id.as_str())
        .collect();
    assert_eq!(ids, ["L004-A", "L004-B"]);
    assert_eq!(p.pieces.len(), base.pieces.len() + 1);
    // Both pieces are labelled, with their letter.
    for x in p.pieces.iter().filter(|x| x.layer == 4) {
        assert!(!x.engrave.is_empty(), "{} unlabelled", x.id);
    }
    // An edge that is not a strut.
    let mst: Vec<(usize, usize)> = base
        .struts
        .iter()
        .filter(|s| s.layer == 4)
        .map(|s| (s.a, s.b))
        .collect();
    let missing = [(0, 1), (0, 2), (1, 2)]
        .into_iter()
        .find(|e| !mst.contains(e))
        .unwrap();
    let bad = PartsOptions {
        drop_struts: vec![DropStrut {
            layer: 4,
            a: missing.0,
            b: missing.1,
        }],
        ..mst_opts()
    };
    let e = parts::build(d, &bad).unwrap_err().to_string();
    let name = format!(
        "4:{}-{}",
        parts::part_letter(missing.0),
        parts::part_letter(missing.1)
    );
    assert!(e.contains(&name), "{e}");
    let far = PartsOptions {
        drop_struts: vec!["999:A-B".parse().unwrap()],
        ..mst_opts()
    };
    let e = parts::build(d, &far).unwrap_err().to_string();
    assert!(e.contains("999:A-B"), "{e}");
}

#[test]
fn delaunay_mode_keeps_the_triangle() {
    let d = three_boxes_design();
    let opts = PartsOptions {
        struts: StrutMode::Delaunay,
        ..PartsOptions::default()
    };
    let p = parts::build(d, &opts).unwrap();
    let per_layer = p
        .struts
        .iter()
        .filter(|s| s.layer == 0 && s.kind == StrutKind::Parts)
        .count();
    assert_eq!(
        per_layer, 3,
        "three parts not on a line: three Delaunay edges"
    );
    assert_eq!(p.pieces.len(), wood_layers(d).len());
}

#[test]
fn bad_options_are_rejected_with_the_flag() {
    let d = three_boxes_design();
    for (opts, flag) in [
        (
            PartsOptions {
                strut_width_mm: 0.0,
                ..PartsOptions::default()
            },
            "--strut-width",
        ),
        (
            PartsOptions {
                strip_width_mm: -1.0,
                ..PartsOptions::default()
            },
            "--strip-width",
        ),
        (
            PartsOptions {
                kerf_mm: f64::NAN,
                ..PartsOptions::default()
            },
            "--kerf",
        ),
    ] {
        let e = parts::build(d, &opts).unwrap_err().to_string();
        assert!(e.contains(flag), "{e}");
    }
}

#[test]
fn kerf_grows_outlines_and_shrinks_holes_by_half_the_kerf() {
    let d = three_boxes_design();
    let k = 0.3;
    let opts = PartsOptions {
        kerf_mm: k,
        ..mst_opts()
    };
    let p = parts::build(d, &opts).unwrap();
    let mut holes_seen = 0;
    for piece in &p.pieces {
        let perim = |r: &[[f64; 2]]| {
            (0..r.len())
                .map(|i| {
                    let (a, b) = (r[i], r[(i + 1) % r.len()]);
                    (b[0] - a[0]).hypot(b[1] - a[1])
                })
                .sum::<f64>()
        };
        let (ao, ac) = (
            ring_signed_area(&piece.outline.outer).abs(),
            ring_signed_area(&piece.cut.outer).abs(),
        );
        let want = 0.5 * k * perim(&piece.outline.outer);
        // Round joins add at most a disc of radius k/2 per full turn; concave corners take a little.
        assert!(
            (ac - ao - want).abs() < 0.05 * want + 1.0,
            "{}: outer grew {} mm2, expected {want}",
            piece.id,
            ac - ao
        );
        assert_eq!(piece.cut.holes.len(), piece.outline.holes.len());
        for (h, c) in piece.outline.holes.iter().zip(&piece.cut.holes) {
            let (ah, ahc) = (ring_signed_area(h).abs(), ring_signed_area(c).abs());
            let want = 0.5 * k * perim(h);
            assert!(
                (ah - ahc - want).abs() < 0.05 * want + 1.0,
                "{}: hole shrank {} mm2, expected {want}",
                piece.id,
                ah - ahc
            );
            holes_seen += 1;
        }
    }
    assert!(holes_seen > 0, "the hollowed layers have cut-outs");
    // No kerf and no path tolerance: the cut is the outline itself.
    let zero = PartsOptions {
        kerf_mm: 0.0,
        tolerance_mm: 0.0,
        ..mst_opts()
    };
    let z = parts::build(d, &zero).unwrap();
    assert!(z.pieces.iter().all(|x| x.cut == x.outline));
    // The job part cuts the kerf path.
    let j = p.pieces[0].to_job_part();
    assert_eq!(j.outer[0].points, p.pieces[0].cut.outer);
    assert_eq!(j.inner.len(), p.pieces[0].cut.holes.len());
    assert_eq!(j.score, p.pieces[0].score);
}

#[test]
fn a_layer_the_band_misses_gets_a_strut_from_the_strip() {
    let mut d = three_boxes_design().clone();
    // Move every part of the top layer far away diagonally: no band on any side meets all layers.
    let top = *wood_layers(&d).last().unwrap();
    for part in &mut d.layers[top].parts {
        *part = part.transformed(0.0, [400.0, 400.0]);
    }
    let p = parts::build(&d, &mst_opts()).unwrap();
    let st = p.strip;
    let s = p
        .struts
        .iter()
        .find(|s| s.kind == StrutKind::Strip)
        .expect("a strip strut");
    assert_eq!(s.layer, top);
    let piece = p.pieces.iter().find(|x| x.layer == top).unwrap();
    // In the strip frame the strut leaves the band's edge and reaches the nearest wood.
    let a = st.to_strip_frame(s.ends_mm[0]);
    let (lo, hi) = (st.v0_mm, st.v0_mm + st.width_mm);
    assert!(
        (a[1] - hi).abs() < 1e-6 || (a[1] - lo).abs() < 1e-6,
        "{s:?} starts off the band {st:?}"
    );
    let vs: Vec<f64> = d.layers[top]
        .parts
        .iter()
        .flat_map(|q| q.outer.iter())
        .map(|&q| st.to_strip_frame(q)[1])
        .collect();
    let gap = vs
        .iter()
        .map(|&v| if v > hi { v - hi } else { lo - v })
        .fold(f64::INFINITY, f64::min);
    assert!(gap > 10.0, "band {st:?} meets the moved layer");
    assert!((s.length_mm() - gap).abs() < 1e-6, "{s:?} vs gap {gap}");
    assert!(
        d.layers[top]
            .parts
            .iter()
            .any(|q| boundary_dist(s.ends_mm[1], q) < 1e-6),
        "{s:?} ends off the wood"
    );
    // Still one piece, and the strip is where it is on every other layer.
    assert_eq!(
        p.pieces.iter().filter(|x| x.layer == top).count(),
        1,
        "top layer still one piece"
    );
    let q = st.to_layer_frame([st.u_reg_mm + 1.0, st.v0_mm + 0.5 * st.width_mm]);
    assert!(piece.outline.contains(q));
    for other in p.pieces.iter().filter(|x| x.layer != top) {
        assert!(other.outline.contains(q), "{}", other.id);
    }
}

#[test]
fn the_same_design_gives_the_same_parts() {
    let d = three_boxes_design();
    let a = parts::build(d, &PartsOptions::default()).unwrap();
    let b = parts::build(d, &PartsOptions::default()).unwrap();
    assert_eq!(a, b);
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
    // Written out (as the lead's `make` will), the JSON of the job parts is byte-identical too.
    let ja: Vec<_> = a.pieces.iter().map(|p| p.to_job_part()).collect();
    let jb: Vec<_> = b.pieces.iter().map(|p| p.to_job_part()).collect();
    let (sa, sb) = (
        serde_json::to_string(&ja).unwrap(),
        serde_json::to_string(&jb).unwrap(),
    );
    assert_eq!(sa, sb);
    let f = out_dir().join("parts-determinism.json");
    buoyant::util::fsutil::write_atomic(&f, sa.as_bytes()).unwrap();
    assert_eq!(std::fs::read_to_string(&f).unwrap(), sb);
}

#[test]
fn guided_parts_flush_with_a_neighbour_are_cut_loose_and_held_ones_keep_their_struts() {
    let d = three_boxes_design();
    let wood = wood_layers(d);
    let p = parts::build(d, &PartsOptions::default()).unwrap();
    let s = p.strip;
    let on_strip = s.to_layer_frame([s.u_reg_mm + 1.0, s.v0_mm + 0.5 * s.width_mm]);
    let mut loose_layers = 0;
    for &i in &wood {
        let mine: Vec<_> = p.pieces.iter().filter(|x| x.layer == i).collect();
        // Exactly one piece of the layer carries the strip; the others are loose boxes.
        assert_eq!(
            mine.iter().filter(|x| x.outline.contains(on_strip)).count(),
            1,
            "layer {i}"
        );
        let struts = p
            .struts
            .iter()
            .filter(|x| x.layer == i && x.kind == StrutKind::Parts)
            .count();
        // A tree over three boxes: every strut kept joins one more box to the strip's piece.
        assert_eq!(mine.len() + struts, 3, "layer {i}");
        loose_layers += usize::from(mine.len() == 3);
    }
    // The boxes line up flush from layer to layer: most layers come apart.
    assert!(
        2 * loose_layers > wood.len(),
        "{loose_layers} of {} layers loose",
        wood.len()
    );
    // Face-down layers are the bottom run of the stack, below the pivot.
    let down = parts::face_down_layers(&p.pieces);
    assert_eq!(down, wood[..down.len()], "{down:?}");
    // Without glue guides there is nothing to place a part on: the whole tree again.
    let no_guides = PartsOptions {
        glue_guide: false,
        ..PartsOptions::default()
    };
    let q = parts::build(d, &no_guides).unwrap();
    assert_eq!(q.pieces.len(), wood.len());
    assert!(q.pieces.iter().all(|x| !x.face_down));
    assert_eq!("guided".parse::<StrutMode>().unwrap(), StrutMode::Guided);
}
