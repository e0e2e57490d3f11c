//! Nesting invariants checked with an independent polygon check (geom2d distances, not the engine).

use std::time::Duration;

use buoyant::layout::nest::{
    NestOptions, NestOrder, NestPart, RotationMode, SheetLayouts, demo_parts, nest,
};
use buoyant::profiles::SheetSize;
use buoyant::util::geom2d::{Polygon, ring_contains, ring_distance};

fn square(x0: f64, y0: f64, s: f64) -> Vec<[f64; 2]> {
    vec![[x0, y0], [x0 + s, y0], [x0 + s, y0 + s], [x0, y0 + s]]
}

fn frame(outer: f64, hole: f64) -> Polygon {
    let o = (outer - hole) / 2.0;
    let mut h = square(o, o, hole);
    h.reverse();
    Polygon {
        outer: square(0.0, 0.0, outer),
        holes: vec![h],
    }
}

fn part(id: &str, group: usize, polygon: Polygon) -> NestPart {
    NestPart {
        id: id.into(),
        group,
        polygon,
    }
}

fn options(w: f64, h: f64, margin: f64) -> NestOptions {
    let mut o = NestOptions::new(SheetSize {
        width_mm: w,
        height_mm: h,
        margin_mm: margin,
    });
    o.improve_iterations = 0;
    o
}

/// Every outline inside the sheet minus margin; every pair at least `spacing` apart; a part that
/// overlaps another's outline lies inside one of its holes, at least `spacing` from that hole.
fn check_layout(parts: &[NestPart], out: &SheetLayouts, spacing: f64) {
    let m = out.margin_mm;
    let mut seen = vec![false; parts.len()];
    for sheet in &out.sheets {
        let placed: Vec<Polygon> = sheet
            .placements
            .iter()
            .map(|p| p.placed(&parts[p.part].polygon))
            .collect();
        for (k, poly) in placed.iter().enumerate() {
            let id = &parts[sheet.placements[k].part].id;
            assert!(!seen[sheet.placements[k].part], "{id} placed twice");
            seen[sheet.placements[k].part] = true;
            for p in &poly.outer {
                assert!(
                    p[0] >= m - 1e-6
                        && p[1] >= m - 1e-6
                        && p[0] <= out.width_mm - m + 1e-6
                        && p[1] <= out.height_mm - m + 1e-6,
                    "sheet {}: {id} vertex {p:?} outside the usable area",
                    sheet.index
                );
            }
        }
        for i in 0..placed.len() {
            for j in 0..placed.len() {
                if i == j {
                    continue;
                }
                let (a, b) = (&placed[i], &placed[j]);
                let d = ring_distance(&a.outer, &b.outer);
                let (ia, ib) = (
                    &parts[sheet.placements[i].part].id,
                    &parts[sheet.placements[j].part].id,
                );
                assert!(
                    d >= spacing - 1e-6,
                    "sheet {}: {ia} and {ib} {d} mm apart",
                    sheet.index
                );
                if ring_contains(&b.outer, a.outer[0]) {
                    let hole = b
                        .holes
                        .iter()
                        .find(|h| ring_contains(h, a.outer[0]))
                        .unwrap_or_else(|| panic!("{ia} overlaps {ib} outside its holes"));
                    assert!(
                        a.outer.iter().all(|p| ring_contains(hole, *p)),
                        "{ia} leaves {ib}'s hole"
                    );
                    let dh = ring_distance(&a.outer, hole);
                    assert!(dh >= spacing - 1e-6, "{ia} is {dh} mm from {ib}'s hole");
                }
            }
        }
    }
    assert!(seen.iter().all(|s| *s), "every part placed");
}

#[test]
fn random_layers_keep_spacing_and_margins() {
    for seed in [7u64, 11] {
        println!("seed {seed}");
        let parts = demo_parts(24, seed);
        let mut o = options(400.0, 300.0, 5.0);
        o.spacing_mm = 2.5;
        o.seed = seed;
        let out = nest(&parts, &o).unwrap();
        check_layout(&parts, &out, o.spacing_mm);
        assert!(out.report.sheets_used >= out.report.lower_bound);
        assert!(
            out.report.parts_in_holes > 0,
            "seed {seed}: hollow layers should host small parts"
        );
    }
}

#[test]
fn free_rotation_and_bed_clipping_keep_the_invariants() {
    let seed = 3;
    println!("seed {seed}");
    let parts = demo_parts(10, seed);
    let mut o = options(600.0, 400.0, 4.0);
    o.bed_mm = Some([350.0, 300.0]);
    o.rotation = RotationMode::Free { step_deg: 15.0 };
    let out = nest(&parts, &o).unwrap();
    assert_eq!((out.width_mm, out.height_mm), (350.0, 300.0));
    check_layout(&parts, &out, o.spacing_mm);
}

#[test]
fn part_in_part_fills_a_big_cut_out() {
    let mut parts = vec![part("L001-A", 1, frame(260.0, 220.0))];
    for k in 0..4 {
        parts.push(part(
            &format!("L{:03}-A", k + 2),
            k + 2,
            Polygon {
                outer: square(0.0, 0.0, 90.0),
                holes: vec![],
            },
        ));
    }
    let mut o = options(280.0, 280.0, 5.0);
    let with = nest(&parts, &o).unwrap();
    check_layout(&parts, &with, o.spacing_mm);
    assert_eq!(with.report.sheets_used, 1);
    assert_eq!(with.report.parts_in_holes, 4);
    for p in with.sheets[0].placements.iter().filter(|p| p.part != 0) {
        assert_eq!((p.host, p.host_hole, p.nest_depth), (Some(0), Some(0), 1));
    }
    o.part_in_part = false;
    let without = nest(&parts, &o).unwrap();
    check_layout(&parts, &without, o.spacing_mm);
    assert_eq!(without.report.parts_in_holes, 0);
    assert_eq!(without.report.sheets_used, 2);
}

#[test]
fn nested_holes_recurse() {
    // A frame in a frame in a frame: depth 0, 1, 2.
    let parts = vec![
        part("L001-A", 1, frame(260.0, 200.0)),
        part("L002-A", 2, frame(180.0, 120.0)),
        part(
            "L003-A",
            3,
            Polygon {
                outer: square(0.0, 0.0, 100.0),
                holes: vec![],
            },
        ),
    ];
    let o = options(280.0, 280.0, 5.0);
    let out = nest(&parts, &o).unwrap();
    check_layout(&parts, &out, o.spacing_mm);
    let depth: Vec<u32> = (0..3)
        .map(|i| {
            out.sheets[0]
                .placements
                .iter()
                .find(|p| p.part == i)
                .unwrap()
                .nest_depth
        })
        .collect();
    assert_eq!(depth, vec![0, 1, 2]);
}

fn consecutive_on_same_sheet(out: &SheetLayouts, n: usize) -> usize {
    let mut sheet_of = vec![0; n];
    for s in &out.sheets {
        for p in &s.placements {
            sheet_of[p.part] = s.index;
        }
    }
    sheet_of.windows(2).filter(|w| w[0] == w[1]).count()
}

#[test]
fn interleave_spreads_consecutive_layers() {
    let parts: Vec<NestPart> = (0..8)
        .map(|g| {
            part(
                &format!("L{:03}-A", g + 1),
                g + 1,
                Polygon {
                    outer: square(0.0, 0.0, 120.0),
                    holes: vec![],
                },
            )
        })
        .collect();
    let mut o = options(300.0, 300.0, 5.0);
    let seq = nest(&parts, &o).unwrap();
    check_layout(&parts, &seq, o.spacing_mm);
    assert_eq!(seq.report.sheets_used, 2);
    assert!(consecutive_on_same_sheet(&seq, 8) >= 5);
    o.order = NestOrder::Interleave;
    let il = nest(&parts, &o).unwrap();
    check_layout(&parts, &il, o.spacing_mm);
    assert_eq!(il.report.sheets_used, 2);
    assert_eq!(consecutive_on_same_sheet(&il, 8), 0);
}

#[test]
fn oversize_part_is_named_with_its_size() {
    let parts = vec![
        part(
            "L001-A",
            1,
            Polygon {
                outer: square(0.0, 0.0, 50.0),
                holes: vec![],
            },
        ),
        part(
            "L002-B",
            2,
            Polygon {
                outer: square(0.0, 0.0, 295.0),
                holes: vec![],
            },
        ),
    ];
    let err = nest(&parts, &options(300.0, 300.0, 5.0))
        .unwrap_err()
        .to_string();
    assert!(err.contains("L002-B"), "{err}");
    assert!(
        err.contains("295.0 x 295.0 mm") && err.contains("290.0 x 290.0 mm"),
        "{err}"
    );
}

#[test]
fn same_seed_same_layout_and_budget_caps_iterations() {
    let seed = 5;
    println!("seed {seed}");
    let parts = demo_parts(14, seed);
    // Small sheets: more than the lower bound, so that the loop runs.
    let mut o = options(200.0, 200.0, 5.0);
    o.improve_iterations = 4;
    // No stop by staleness here: the iteration count is what is checked.
    o.improve_patience = usize::MAX;
    o.seed = seed;
    o.time_budget = Duration::from_secs(600);
    let a = nest(&parts, &o).unwrap();
    let b = nest(&parts, &o).unwrap();
    assert_eq!(a.sheets, b.sheets);
    println!("{:?}", a.report);
    assert!(a.report.sheets_used > a.report.lower_bound);
    assert_eq!(a.report.iterations, 4);
    assert!(!a.report.budget_exhausted);
    check_layout(&parts, &a, o.spacing_mm);
    o.time_budget = Duration::ZERO;
    let c = nest(&parts, &o).unwrap();
    assert_eq!(c.report.iterations, 0);
    assert!(c.report.budget_exhausted);
}

#[test]
fn improvement_stops_after_stale_tries_or_at_the_lower_bound() {
    let parts = demo_parts(14, 5);
    let mut o = options(200.0, 200.0, 5.0);
    o.improve_iterations = 50;
    o.improve_patience = 2;
    o.time_budget = Duration::from_secs(600);
    let a = nest(&parts, &o).unwrap();
    assert!(!a.report.budget_exhausted);
    assert!(a.report.iterations < 50, "{:?}", a.report);
    // Two small squares fit one sheet at once: the lower bound, no reordering tried.
    let sq: Vec<NestPart> = (0..2)
        .map(|i| {
            part(
                &format!("S{i}"),
                i,
                Polygon {
                    outer: square(0.0, 0.0, 20.0),
                    holes: vec![],
                },
            )
        })
        .collect();
    let b = nest(&sq, &o).unwrap();
    assert_eq!((b.report.sheets_used, b.report.iterations), (1, 0));
}
