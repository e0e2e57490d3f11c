//! Loose parts and face-down layers (`--struts guided`, the default) on a model that widens upward:
//! two spheres side by side, designed by the real binary. The lower halves can only be lined up on
//! the layer above, so the stack is glued out from a pivot and the layers below it are cut face
//! down: mirrored on the sheet, engraved with the layer under them, labels reading right.

mod common;

use std::sync::OnceLock;

use buoyant::design::DesignFile;
use buoyant::layout::job::Polyline;
use buoyant::layout::parts::{self, PartsOptions, Piece, StrutMode};
use buoyant::mesh::shapes::uv_sphere;

/// Two spheres of radius 30 mm, 80 mm apart, designed at a 50 % waterline.
fn two_spheres_design() -> &'static DesignFile {
    static D: OnceLock<(tempfile::TempDir, DesignFile)> = OnceLock::new();
    &D.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let stl = dir.path().join("pair.stl");
        uv_sphere([0.0, 0.0, 30.0], 30.0, 24, 32)
            .join(uv_sphere([80.0, 0.0, 30.0], 30.0, 24, 32))
            .into_mesh()
            .unwrap()
            .write_stl(&stl)
            .unwrap();
        let d = common::design_of(&stl, "50%", &dir.path().join("d"));
        (dir, d)
    })
    .1
}

/// Handedness of the first `n` strokes of `engrave`: the sign of the sum of the areas each
/// stroke encloses with its closing chord. Rigid motions and scaling keep it, a mirror flips it.
fn handedness(engrave: &[Polyline], n: usize) -> f64 {
    assert!(engrave.len() >= n, "a label of {n} strokes");
    let area: f64 = engrave[..n]
        .iter()
        .map(|l| buoyant::util::geom2d::ring_signed_area(&l.points))
        .sum();
    assert!(area.abs() > 1e-6, "strokes enclose no area");
    area.signum()
}

/// The label a piece gets: the model and id on the strip's piece, the short id (`12B` for
/// `L012-B`) on a loose one.
fn label_text(x: &Piece, strip_piece: bool) -> String {
    if strip_piece {
        return format!("pair {}", x.id);
    }
    let rest = x.id.trim_start_matches('L');
    let (num, letter) = rest.split_once('-').unwrap_or((rest, ""));
    let num = num.trim_start_matches('0');
    format!("{}{letter}", if num.is_empty() { "0" } else { num })
}

/// How many engraved points of `piece` lie on the outline of layer `li` (within 0.05 mm).
fn points_on_layer(piece: &Piece, d: &DesignFile, li: usize) -> usize {
    let Some(l) = d.layers.get(li) else { return 0 };
    piece
        .engrave
        .iter()
        .flat_map(|e| &e.points)
        .filter(|&&q| common::boundary_dist(q, &l.parts) < 0.05)
        .count()
}

#[test]
fn a_model_that_widens_upward_is_glued_out_from_a_pivot_with_the_layers_below_face_down() {
    let d = two_spheres_design();
    let p = parts::build(d, &PartsOptions::default()).unwrap();
    let down = parts::face_down_layers(&p.pieces);
    let pivot = down.len();
    assert!(pivot >= 3, "face-down layers {down:?}");
    assert_eq!(
        down,
        (0..pivot).collect::<Vec<_>>(),
        "a run from the bottom"
    );
    for (li, layer) in d.layers.iter().enumerate() {
        let mine: Vec<&Piece> = p.pieces.iter().filter(|x| x.layer == li).collect();
        assert!(
            mine.iter().all(|x| x.face_down == (li < pivot)),
            "layer {li}"
        );
        // The pivot and the layer under it meet faces without engraving: held whole by the strut.
        // Below them each half sphere sits inside the one above and comes loose.
        if li + 1 == pivot || li == pivot {
            assert_eq!(mine.len(), 1, "layer {li}");
        } else if li < pivot {
            assert_eq!(mine.len(), layer.parts.len(), "layer {li}");
        }
        let loose = mine.len() > 1;
        for x in &mine {
            // The glue guide is the layer glued to the engraved face: the smaller neighbour, below
            // when face down (engraving the other one would leave nothing: it overhangs).
            let guide = if x.face_down {
                li.checked_sub(1)
            } else {
                Some(li + 1)
            };
            // Checked where the parts sit on it (held parts may overhang their neighbour).
            let on = |g: &usize| loose && *g < d.layers.len() && !d.layers[*g].parts.is_empty();
            if let Some(g) = guide.filter(on) {
                assert!(
                    points_on_layer(x, d, g) > 10,
                    "{}: guide of layer {g}",
                    x.id
                );
            }
        }
    }
    // On the sheet a face-down piece is its mirror image, rings still counter-clockwise, and its
    // label reads the same way round as a face-up one's.
    let st = p.strip;
    let on_strip = st.to_layer_frame([st.u_reg_mm + 1.0, st.v0_mm + 0.5 * st.width_mm]);
    for x in p.pieces.iter().filter(|x| x.face_down) {
        let j = x.to_job_part();
        let mirrored: Vec<[f64; 2]> = x.cut.outer.iter().rev().map(|q| [-q[0], q[1]]).collect();
        assert_eq!(j.outer[0].points, mirrored, "{}", x.id);
        assert!(buoyant::util::geom2d::ring_signed_area(&j.outer[0].points) > 0.0);
        // The label's strokes come first; on the sheet they read as the text itself does.
        let text = label_text(x, x.outline.contains(on_strip));
        let want = buoyant::layout::labels::text_polylines(&text, 5.0, [0.0, 0.0]);
        if !x.outline.contains(on_strip) {
            // A loose piece's short id (digits and capitals: its height is the cap height) stays
            // readable.
            let b = buoyant::layout::job::polylines_bbox(&j.engrave[..want.len()]);
            assert!(
                b[3] - b[1] >= 0.95 * parts::LOOSE_LABEL_MIN_MM,
                "{}: label {text:?} {b:?}",
                x.id
            );
        }
        assert_eq!(
            handedness(&j.engrave, want.len()),
            handedness(&want, want.len()),
            "{}: label {text:?} mirrored on the sheet",
            x.id
        );
    }
    // The paper's tree keeps every layer one piece, face up.
    let mst = PartsOptions {
        struts: StrutMode::Mst,
        ..PartsOptions::default()
    };
    let q = parts::build(d, &mst).unwrap();
    assert!(q.pieces.iter().all(|x| !x.face_down));
    assert_eq!(
        q.pieces.len(),
        d.layers.iter().filter(|l| !l.parts.is_empty()).count()
    );
}

#[test]
fn make_names_the_face_down_layers() {
    let d = two_spheres_design();
    let dir = tempfile::tempdir().unwrap();
    let design = dir.path().join("design.json");
    std::fs::write(&design, serde_json::to_vec(d).unwrap()).unwrap();
    let o = common::run_here(&["layout", dir.path().to_str().unwrap(), "--time-budget", "1"]);
    assert!(o.status.success(), "{}", common::err(&o));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    let down: Vec<u64> = summary["face_down_layers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    let last = *down.last().expect("face-down layers");
    let text = common::out(&o);
    assert!(
        text.contains(&format!("layers 0-{last} are cut face down"))
            && text.contains(&format!("out from layer {last} and the one above")),
        "{text}"
    );
}
