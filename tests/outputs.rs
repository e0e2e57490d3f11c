//! Output writers read back with real libraries: usvg for SVG, the dxf crate for DXF, tiny-skia for
//! PNG; plus an independent spacing check on the written DXF and a golden SVG.

use std::path::PathBuf;

use buoyant::layout::job::cut_job_part;
use buoyant::layout::job::{Job, JobPart, Operation, Polyline, Sheet};
use buoyant::layout::labels::{part_label, text_polylines};
use buoyant::layout::nest::{NestOptions, demo_parts, job_sheets, nest};
use buoyant::output::dxf::write_sheet_dxf;
use buoyant::output::png::{OverviewLayer, overview_png, sheet_png_size, write_sheet_png};
use buoyant::output::svg::{sheet_svg, write_sheet_svg};
use buoyant::profiles::SheetSize;
use buoyant::util::geom2d::{Polygon, ring_contains, ring_distance};

const SPACING: f64 = 2.0;
const MARGIN: f64 = 5.0;

/// A nested job of labelled hollow layers, with one open score mark per part.
fn nested_job(seed: u64) -> Job {
    println!("seed {seed}");
    let parts = demo_parts(12, seed);
    let mut o = NestOptions::new(SheetSize {
        width_mm: 300.0,
        height_mm: 250.0,
        margin_mm: MARGIN,
    });
    o.spacing_mm = SPACING;
    o.improve_iterations = 0;
    let layouts = nest(&parts, &o).unwrap();
    let job_parts: Vec<JobPart> = parts
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let mut jp = cut_job_part(&p.id, &p.polygon);
            let b = p.polygon.bbox();
            let o = [0.5 * (b[0] + b[2]) - 4.0, b[1] + 2.0];
            jp.engrave = text_polylines(&part_label("demo", i + 1, 'A'), 2.0, o);
            jp.score = vec![Polyline {
                points: vec![
                    [b[0] + 1.0, 0.5 * (b[1] + b[3])],
                    [b[0] + 3.0, 0.5 * (b[1] + b[3])],
                ],
                closed: false,
            }];
            jp
        })
        .collect();
    Job {
        name: "demo".into(),
        material: "plywood-3mm".into(),
        sheets: job_sheets(&layouts, &job_parts).unwrap(),
    }
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

#[test]
fn svg_has_physical_size_and_a_group_per_part_and_operation() {
    let job = nested_job(21);
    let dir = tmp();
    for sheet in &job.sheets {
        let path = dir.path().join(format!("s{}.svg", sheet.index));
        write_sheet_svg(&path, &job, sheet).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let tree = usvg::Tree::from_str(&text, &usvg::Options::default()).unwrap();
        // usvg reports the size in CSS pixels: 96 per inch.
        let px = |mm: f64| mm * 96.0 / 25.4;
        assert!((f64::from(tree.size().width()) - px(sheet.width_mm)).abs() < 0.01);
        assert!((f64::from(tree.size().height()) - px(sheet.height_mm)).abs() < 0.01);
        for op in Operation::ORDER {
            assert!(tree.node_by_id(op.name()).is_some(), "group {}", op.name());
        }
        for part in &sheet.parts {
            for op in [Operation::OuterCut, Operation::Engrave, Operation::Score] {
                let id = format!("{}-{}", part.id, op.name());
                assert!(
                    tree.node_by_id(&id).is_some(),
                    "sheet {}: group {id}",
                    sheet.index
                );
            }
        }
        assert!(text.contains("stroke=\"#FF0000\"") && text.contains("stroke=\"#00E000\""));
    }
}

#[test]
fn dxf_reads_back_r2000_mm_with_the_same_polylines() {
    let job = nested_job(22);
    let dir = tmp();
    let sheet = &job.sheets[0];
    let path = dir.path().join("s1.dxf");
    write_sheet_dxf(&path, &job, sheet).unwrap();
    let d = dxf::Drawing::load_file(&path).unwrap();
    assert_eq!(d.header.version, dxf::enums::AcadVersion::R2000);
    assert_eq!(
        d.header.default_drawing_units,
        dxf::enums::Units::Millimeters
    );
    assert_eq!(d.header.drawing_units, dxf::enums::DrawingUnits::Metric);
    let layers: Vec<String> = d.layers().map(|l| l.name.clone()).collect();
    for op in Operation::ORDER {
        assert!(
            layers.contains(&op.name().to_string()),
            "layer {} in {layers:?}",
            op.name()
        );
    }
    let mut back: Vec<(String, bool, Vec<[f64; 2]>)> = Vec::new();
    for e in d.entities() {
        match &e.specific {
            dxf::entities::EntityType::LwPolyline(p) => back.push((
                e.common.layer.clone(),
                p.is_closed(),
                p.vertices.iter().map(|v| [v.x, v.y]).collect(),
            )),
            other => panic!("unexpected entity {other:?}"),
        }
    }
    let mut expected = Vec::new();
    for &i in &buoyant::output::style::cut_order(sheet) {
        for op in Operation::ORDER {
            for pl in sheet.parts[i].paths(op) {
                expected.push((op.name().to_string(), pl.closed, pl.points.clone()));
            }
        }
    }
    assert_eq!(back.len(), expected.len());
    for (b, e) in back.iter().zip(&expected) {
        assert_eq!((&b.0, b.1), (&e.0, e.1));
        assert_eq!(b.2.len(), e.2.len());
        for (p, q) in b.2.iter().zip(&e.2) {
            assert!(
                (p[0] - q[0]).abs() < 1e-6 && (p[1] - q[1]).abs() < 1e-6,
                "{p:?} vs {q:?}"
            );
        }
    }
    assert!(back.iter().any(|b| b.0 == "engrave" && !b.1));
    assert!(
        back.iter()
            .filter(|b| b.0 == "outer_cut" || b.0 == "inner_cut")
            .all(|b| b.1)
    );
}

/// Independent check on the written file: parts are read back as runs of inner-cut rings closed by
/// an outer-cut ring (the writer's order), then spacing and margins are measured with geom2d.
#[test]
fn written_dxf_keeps_spacing_and_margins() {
    let job = nested_job(23);
    let dir = tmp();
    let mut nested = 0;
    for sheet in &job.sheets {
        let path = dir.path().join(format!("s{}.dxf", sheet.index));
        write_sheet_dxf(&path, &job, sheet).unwrap();
        let d = dxf::Drawing::load_file(&path).unwrap();
        let mut parts: Vec<Polygon> = Vec::new();
        let mut holes = Vec::new();
        for e in d.entities() {
            let dxf::entities::EntityType::LwPolyline(p) = &e.specific else {
                continue;
            };
            let ring: Vec<[f64; 2]> = p.vertices.iter().map(|v| [v.x, v.y]).collect();
            match e.common.layer.as_str() {
                "inner_cut" => holes.push(ring),
                "outer_cut" => parts.push(Polygon {
                    outer: ring,
                    holes: std::mem::take(&mut holes),
                }),
                _ => {}
            }
        }
        assert_eq!(parts.len(), sheet.parts.len());
        for a in &parts {
            for p in &a.outer {
                assert!(p[0] >= MARGIN - 1e-6 && p[1] >= MARGIN - 1e-6);
                assert!(
                    p[0] <= sheet.width_mm - MARGIN + 1e-6
                        && p[1] <= sheet.height_mm - MARGIN + 1e-6
                );
            }
        }
        for (i, a) in parts.iter().enumerate() {
            for (j, b) in parts.iter().enumerate() {
                if i == j {
                    continue;
                }
                let d = ring_distance(&a.outer, &b.outer);
                assert!(
                    d >= SPACING - 1e-6,
                    "sheet {}: outlines {i} and {j} {d} mm apart",
                    sheet.index
                );
                if ring_contains(&b.outer, a.outer[0]) {
                    nested += 1;
                    let h = b
                        .holes
                        .iter()
                        .find(|h| ring_contains(h, a.outer[0]))
                        .expect("inside a hole");
                    assert!(ring_distance(&a.outer, h) >= SPACING - 1e-6);
                }
            }
        }
    }
    assert!(nested > 0, "the demo set nests small parts in hollow ones");
}

#[test]
fn png_previews_have_the_right_size() {
    let job = nested_job(24);
    let dir = tmp();
    let sheet = &job.sheets[0];
    let path = dir.path().join("s1.png");
    write_sheet_png(&path, &job, sheet, 2.0).unwrap();
    let pm = tiny_skia::Pixmap::decode_png(&std::fs::read(&path).unwrap()).unwrap();
    assert_eq!((pm.width(), pm.height()), sheet_png_size(sheet, 2.0));
    assert_eq!((pm.width(), pm.height()), (600, 500));
    // The margin corner shows bare sheet; some pixels show wood.
    let c = pm.pixel(1, 1).unwrap();
    assert_eq!((c.red(), c.green(), c.blue()), (0xF2, 0xF2, 0xF2));
    let wood = pm
        .pixels()
        .iter()
        .filter(|p| (p.red(), p.green(), p.blue()) == (0xE8, 0xC9, 0x9A))
        .count();
    assert!(wood > 1000, "{wood} wood pixels");

    let layers: Vec<OverviewLayer> = demo_parts(5, 3)
        .into_iter()
        .map(|p| OverviewLayer {
            label: p.id.clone(),
            polygons: vec![p.polygon],
        })
        .collect();
    let png = overview_png(&layers, 1.0).unwrap();
    let ov = tiny_skia::Pixmap::decode_png(&png).unwrap();
    assert!(
        ov.width() > 200 && ov.height() > 200,
        "{} x {}",
        ov.width(),
        ov.height()
    );
    assert!(overview_png(&[], 1.0).is_err());
}

/// A tiny fixed sheet: a square frame and a triangle nested in its hole, with a label.
fn small_job() -> Job {
    let frame = JobPart {
        id: "L001-A".into(),
        nest_depth: 0,
        engrave: text_polylines("1A", 3.0, [12.0, 12.0]),
        score: vec![Polyline {
            points: vec![[10.0, 30.0], [14.0, 30.0]],
            closed: false,
        }],
        inner: vec![Polyline {
            points: vec![[20.0, 20.0], [20.0, 50.0], [50.0, 50.0], [50.0, 20.0]],
            closed: true,
        }],
        outer: vec![Polyline {
            points: vec![[10.0, 10.0], [60.0, 10.0], [60.0, 60.0], [10.0, 60.0]],
            closed: true,
        }],
    };
    let tri = JobPart {
        id: "L002-A".into(),
        nest_depth: 1,
        engrave: vec![],
        score: vec![],
        inner: vec![],
        outer: vec![Polyline {
            points: vec![[25.0, 25.0], [45.0, 25.0], [35.0, 42.5]],
            closed: true,
        }],
    };
    Job {
        name: "small".into(),
        material: "plywood-3mm".into(),
        sheets: vec![Sheet {
            index: 1,
            width_mm: 80.0,
            height_mm: 70.0,
            parts: vec![frame, tri],
        }],
    }
}

/// Splits text into numbers and the rest, so goldens compare numbers within a tolerance.
fn tokens(s: &str) -> Vec<Result<f64, String>> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut num = false;
    for ch in s.chars() {
        let is_num = ch.is_ascii_digit() || ch == '.' || (ch == '-' && !num);
        if is_num != num && !cur.is_empty() {
            out.push(if num {
                cur.parse().map_err(|_| cur.clone())
            } else {
                Err(cur.clone())
            });
            cur.clear();
        }
        num = is_num;
        cur.push(ch);
    }
    if !cur.is_empty() {
        out.push(if num {
            cur.parse().map_err(|_| cur.clone())
        } else {
            Err(cur)
        });
    }
    out
}

#[test]
fn small_sheet_svg_matches_golden() {
    let job = small_job();
    let got = sheet_svg(&job, &job.sheets[0]);
    let golden: PathBuf = [
        env!("CARGO_MANIFEST_DIR"),
        "tests",
        "golden",
        "small_sheet.svg",
    ]
    .iter()
    .collect();
    if std::env::var_os("BUOYANT_BLESS").is_some() {
        std::fs::write(&golden, &got).unwrap();
    }
    let want = std::fs::read_to_string(&golden).expect("golden missing: run with BUOYANT_BLESS=1");
    let (g, w) = (tokens(&got), tokens(&want));
    assert_eq!(g.len(), w.len(), "token count differs:\n{got}");
    for (a, b) in g.iter().zip(&w) {
        match (a, b) {
            (Ok(x), Ok(y)) => assert!((x - y).abs() <= 1e-3, "{x} vs {y}"),
            _ => assert_eq!(a, b, "\n{got}"),
        }
    }
    // The nested triangle is cut before the frame around it.
    let tri = got.find("L002-A-outer_cut").unwrap();
    let frame = got.find("L001-A-outer_cut").unwrap();
    assert!(tri < frame);
    // y flipped: the frame's lower-left (10, 10) is written as (10, 60) in a 70 mm tall sheet.
    assert!(got.contains("M10 60 L60 60 L60 10 L10 10 Z"), "{got}");
}

#[test]
fn sheet_outputs_are_named_per_sheet_and_byte_identical_on_rerun() {
    let job = nested_job(25);
    let (a, b) = (tmp(), tmp());
    let wa = buoyant::output::write_sheet_outputs(a.path(), &job, 1.0).unwrap();
    let wb = buoyant::output::write_sheet_outputs(b.path(), &job, 1.0).unwrap();
    assert_eq!(wa.len(), 3 * job.sheets.len());
    assert!(wa[0].ends_with("demo-sheet-01.svg") && wa[1].ends_with("demo-sheet-01.dxf"));
    for (x, y) in wa.iter().zip(&wb) {
        assert_eq!(
            std::fs::read(x).unwrap(),
            std::fs::read(y).unwrap(),
            "{}",
            x.display()
        );
    }
}
