//! The preview endpoints: the mesh, uploads, analyze, feasibility, the explore sweep and the
//! ranking of up-directions. They answer the CLI's `--json` objects; a preview overtaken by a
//! newer one of its kind from the same client answers 409 without doing its heavy part ("latest
//! wins", [`crate::ui::latest`]).

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use serde_json::{Value, json};

use crate::design::DesignOptions;
use crate::explore::orient::{Source, candidates};
use crate::explore::{DEFAULT_PIXEL_MM, ExploreOptions, Explorer};
use crate::mesh::pose::{PoseSpec, Waterline};
use crate::physics::analyze::AnalyzeOptions;
use crate::ui::latest::{Preview, Ticket};
use crate::ui::request::{self, ApiError, Body, shell_quote, to_json};
use crate::ui::{Current, State};
use crate::util::timings::Timings;

/// Pixel size of the previews' fill LP (mm): coarse, as explore sweeps.
pub const PREVIEW_PIXEL_MM: f64 = DEFAULT_PIXEL_MM;

/// Up directions offered as snap buttons: the six principal-axis senses and the largest resting
/// faces.
const CANDIDATES: usize = 14;

/// Up-directions the page's ranking tries.
const DEFAULT_ORIENTATIONS: usize = 8;

/// Result of an endpoint: a JSON object or an error for the page.
pub type ApiResult = std::result::Result<Value, ApiError>;

/// The prepared explorer of one pose of one mesh.
pub struct CachedExplorer {
    key: ExplorerKey,
    explorer: Arc<Explorer>,
}

/// What an explorer was prepared for.
#[derive(Debug, Clone, PartialEq)]
struct ExplorerKey {
    version: u64,
    pose: PoseSpec,
    fluid_density_g_cm3: f64,
    material: String,
}

fn superseded() -> ApiError {
    ApiError::new(
        409,
        "superseded by a newer request of the same kind (latest wins)",
    )
}

/// `GET /api/mesh`: the mesh in the model frame (flat f32 vertex and u32 triangle arrays, mm),
/// its name, bounding box and the up directions worth trying (principal axes, resting faces).
pub fn mesh(state: &State) -> ApiResult {
    let cur = state.current()?;
    let loaded = crate::mesh::load(&cur.path, &state.opts.load)?;
    let m = &loaded.mesh;
    let vertices: Vec<f32> = m
        .vertices()
        .iter()
        .flat_map(|v| v.map(|x| x as f32))
        .collect();
    let triangles: Vec<u32> = m.faces().iter().flatten().copied().collect();
    let (lo, hi) = m.bounds();
    // The principal axes and the resting faces; the even spread is for explore's ranking.
    let candidates: Vec<_> = candidates(m, CANDIDATES)
        .into_iter()
        .filter(|c| c.source != Source::Spread)
        .collect();
    Ok(json!({
        "name": model_name(&cur.path),
        "mesh": cur.path.display().to_string(),
        "version": cur.version,
        "vertices": vertices,
        "triangles": triangles,
        "bbox_mm": { "min": lo, "max": hi },
        "volume_mm3": m.volume_and_centroid().0,
        "candidates": candidates,
        "warnings": loaded.warnings,
    }))
}

/// The model's name: the file's stem.
fn model_name(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".into())
}

/// `POST /api/upload`: the body is a mesh file; it is written as `DIR/uploads/upload-N.stl`
/// (`.3mf` for a ZIP, `.ply` for a PLY header, `.obj` for other text that is not an ASCII STL),
/// read like any mesh file and, when it is a good
/// mesh, becomes the current one. A bad one leaves the current mesh as it was. Older uploads
/// beyond the few kept are deleted ([`crate::ui::uploads`]).
pub fn upload(state: &State, body: &[u8]) -> ApiResult {
    if body.is_empty() {
        return Err(ApiError::bad(
            "the upload is empty: send the bytes of an STL, 3MF, OBJ or PLY file as the request body",
        ));
    }
    let n = state.uploads.fetch_add(1, Ordering::SeqCst) + 1;
    let ext = upload_extension(body);
    let path = state
        .opts
        .out
        .join("uploads")
        .join(format!("upload-{n}.{ext}"));
    crate::util::fsutil::write_atomic(&path, body)?;
    let loaded = crate::mesh::load(&path, &state.opts.load).map_err(|e| {
        // A refused upload is not kept.
        let _ = std::fs::remove_file(&path);
        ApiError::bad(format!(
            "the uploaded file is not a mesh buoyant can use: {e}"
        ))
    })?;
    let version = {
        let mut cur = state.mesh.lock().unwrap_or_else(|e| e.into_inner());
        let version = cur.as_ref().map_or(1, |c| c.version + 1);
        *cur = Some(Current {
            path: path.clone(),
            version,
        });
        // Under the mesh lock, so no request can take up a file while it is deleted.
        state.upload_files.added(path.clone(), &path);
        version
    };
    Ok(json!({
        "mesh": path.display().to_string(),
        "version": version,
        "triangles": loaded.mesh.faces().len(),
        "warnings": loaded.warnings,
    }))
}

/// The extension an upload is saved under, from its first bytes (the reader checks the rest).
fn upload_extension(body: &[u8]) -> &'static str {
    if body.starts_with(b"PK\x03\x04") {
        "3mf"
    } else if body.starts_with(b"ply") && body.get(3).is_some_and(u8::is_ascii_whitespace) {
        "ply"
    } else if looks_like_obj(body) {
        "obj"
    } else {
        "stl"
    }
}

/// Whether an upload reads as OBJ text: no binary bytes in its first KiB and not `solid`.
fn looks_like_obj(body: &[u8]) -> bool {
    let head = &body[..body.len().min(1024)];
    let text = head
        .iter()
        .all(|&b| b >= 0x20 || matches!(b, b'\t' | b'\n' | b'\r'));
    let start = head.trim_ascii_start();
    text && !start.starts_with(b"solid") && !start.starts_with(b"facet")
}

/// The analyze options of a request: what `buoyant analyze` makes of the same flags.
pub fn analyze_options(state: &State, b: &Body) -> Result<AnalyzeOptions, ApiError> {
    Ok(AnalyzeOptions {
        load: state.opts.load,
        pose: b.pose()?,
        waterline: b.waterline()?,
        fluid_density_g_cm3: b.fluid_density()?,
        density_g_cm3: b.density()?,
    })
}

/// `POST /api/analyze`: exactly `buoyant analyze --json` for the same pose, waterline and
/// densities.
pub fn analyze(state: &State, client: &str, body: &[u8]) -> ApiResult {
    let b = request::parse(body)?;
    let opts = analyze_options(state, &b)?;
    let cur = state.current()?;
    let t = state.latest.begin(client, Preview::Analyze);
    let report = exclusive(state, &t, || {
        Ok(crate::physics::analyze::analyze(
            &cur.path,
            &opts,
            &mut Timings::start(),
        )?)
    })?;
    to_json(&report)
}

/// The explorer for the pose of `b` (built unless the cached one has that pose), or `None`
/// when request `t` was overtaken while waiting for it.
fn explorer_for(state: &State, b: &Body, t: &Ticket) -> Result<Option<Arc<Explorer>>, ApiError> {
    let cur = state.current()?;
    let key = ExplorerKey {
        version: cur.version,
        pose: b.pose()?,
        fluid_density_g_cm3: b.fluid_density()?,
        material: material(b),
    };
    {
        let cache = state.explorer.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(c) = cache.as_ref().filter(|c| c.key == key) {
            return Ok(Some(c.explorer.clone()));
        }
    }
    if state.latest.superseded(t) {
        return Ok(None);
    }
    let loaded = check_preview_size(state, &cur.path, &key)?;
    // Built without holding the cache, so a slow pose never blocks the previews of the next one;
    // it is kept only if no newer request came while it was built.
    let opts = explore_options(state, &key, &cur.path);
    let explorer = Arc::new(Explorer::from_mesh(&cur.path, loaded, &opts)?);
    if state.latest.superseded(t) {
        return Ok(None);
    }
    let mut cache = state.explorer.lock().unwrap_or_else(|e| e.into_inner());
    *cache = Some(CachedExplorer {
        key,
        explorer: explorer.clone(),
    });
    Ok(Some(explorer))
}

/// Most fill cells a live preview prepares, counted at the bolt strategy's pixel: about a
/// 30-litre model on 1/8 in plywood; Spot at 3,700 cm3 has 73,000. Beyond it a preview would
/// take minutes and gigabytes.
pub const MAX_PREVIEW_CELLS: f64 = 600_000.0;

/// Refuse (422) a pose whose model is too big for a live preview, with the way out; otherwise
/// the mesh as read, for the explorer to prepare.
fn check_preview_size(
    state: &State,
    path: &Path,
    key: &ExplorerKey,
) -> Result<crate::mesh::LoadedMesh, ApiError> {
    let loaded = crate::mesh::load(path, &state.opts.load)?;
    let posed = crate::mesh::pose::pose_file(&loaded.mesh, &key.pose, path)?;
    let volume_mm3 = posed.mesh().volume_and_centroid().0;
    let t_mm = crate::profiles::Catalog::new(None)
        .sheet(&key.material)?
        .thickness_mm;
    let pixel_mm = crate::explore::BOLT_PIXEL_MM;
    let cells = volume_mm3 / (t_mm * pixel_mm * pixel_mm);
    if cells > MAX_PREVIEW_CELLS {
        return Err(ApiError::new(
            422,
            format!(
                "the model posed this way is {:.0} cm3, {cells:.0} fill cells of {pixel_mm} mm: too big \
                 for a live preview (at most {MAX_PREVIEW_CELLS:.0}); make it smaller on the page, or \
                 run `buoyant explore` with a coarser --pixel",
                volume_mm3 / 1000.0
            ),
        ));
    }
    Ok(loaded)
}

/// Run `work` for request `t` once no other request of its kind computes (from any client: they
/// share the cores), unless a newer one from its client came while it waited (409).
fn exclusive<T>(
    state: &State,
    t: &Ticket,
    work: impl FnOnce() -> Result<T, ApiError>,
) -> Result<T, ApiError> {
    let _one = state.running[t.kind as usize]
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    if state.latest.superseded(t) {
        return Err(superseded());
    }
    work()
}

/// A new request of `kind` from `client` and the explorer of its pose, or 409 when a newer
/// request came while it waited for one.
fn prepared(
    state: &State,
    client: &str,
    b: &Body,
    kind: Preview,
) -> Result<(Arc<Explorer>, Ticket), ApiError> {
    let t = state.latest.begin(client, kind);
    match explorer_for(state, b, &t)? {
        Some(ex) => Ok((ex, t)),
        None => Err(superseded()),
    }
}

/// The sheet material of a request: 1/8 in plywood unless given.
pub fn material(b: &Body) -> String {
    b.material.clone().unwrap_or_else(|| "plywood-3mm".into())
}

/// Explore's options for a pose: the design defaults at the preview's coarse pixels.
fn explore_options(state: &State, key: &ExplorerKey, _path: &Path) -> ExploreOptions {
    let model = AnalyzeOptions {
        load: state.opts.load,
        pose: key.pose,
        waterline: None,
        fluid_density_g_cm3: key.fluid_density_g_cm3,
        density_g_cm3: None,
    };
    let mut design = DesignOptions::new(model, &state.opts.out);
    design.material = key.material.clone();
    design.pixel_mm = PREVIEW_PIXEL_MM;
    ExploreOptions { design }
}

/// `POST /api/feasibility`: explore's verdict at one waterline (coarse pixels), with the
/// command line that makes it.
pub fn feasibility(state: &State, client: &str, body: &[u8]) -> ApiResult {
    let b = request::parse(body)?;
    let w = b.required_waterline()?;
    let (ex, ticket) = prepared(state, client, &b, Preview::Feasibility)?;
    let t = std::time::Instant::now();
    let verdict = exclusive(state, &ticket, || {
        Ok(ex.at(w.resolve_mm(ex.posed_height_mm()))?)
    })?;
    let mut v = to_json(&verdict)?;
    v["pixel_mm"] = json!(PREVIEW_PIXEL_MM);
    v["wall_ms"] = json!(t.elapsed().as_secs_f64() * 1e3);
    let load = b.load.map_or("auto", crate::design::load_name);
    v["command"] = json!(make_command(state, &b, load)?);
    Ok(v)
}

/// `POST /api/explore`: the sweep over waterlines for the pose (`buoyant explore --json`).
pub fn explore(state: &State, client: &str, body: &[u8]) -> ApiResult {
    let b = request::parse(body)?;
    let pcts = b.waterlines_pct()?;
    // The sweep gives way to any newer preview of its page: the live panel comes first, and the
    // page asks for the sweep again once the changes pause.
    let feasibility = state.latest.now(client, Preview::Feasibility);
    let (ex, t) = prepared(state, client, &b, Preview::Explore)?;
    let default: Vec<f64> = (1..=19).map(|k| 5.0 * k as f64).collect();
    let cancel = || {
        state.latest.superseded(&t)
            || state.latest.superseded(&feasibility)
            || state.opts.stop.load(Ordering::SeqCst)
    };
    let report = exclusive(state, &t, || {
        Ok(ex.sweep(pcts.as_deref().unwrap_or(&default), &cancel)?)
    });
    if cancel() {
        return Err(superseded());
    }
    let report = report?;
    to_json(&report)
}

/// `POST /api/orientations`: `orientations` up-directions (principal axes, resting faces, an
/// even spread) ranked at the waterline (40 % unless given), as `buoyant explore --orientations N
/// --json`.
pub fn orientations(state: &State, body: &[u8]) -> ApiResult {
    let b = request::parse(body)?;
    let n = b.orientations(DEFAULT_ORIENTATIONS)?;
    let w = b.waterline()?.unwrap_or(Waterline::Fraction(0.40));
    let cur = state.current()?;
    let key = ExplorerKey {
        version: cur.version,
        pose: b.pose()?,
        fluid_density_g_cm3: b.fluid_density()?,
        material: material(&b),
    };
    let opts = explore_options(state, &key, &cur.path);
    to_json(&crate::explore::rank::rank_orientations(
        &cur.path, &opts, n, w,
    )?)
}

/// The `buoyant make` line reproducing request `b` on the current mesh with `--load load`.
pub fn make_command(state: &State, b: &Body, load: &str) -> Result<String, ApiError> {
    let cur = state.current()?;
    let mut words = vec![
        "buoyant".to_string(),
        "make".into(),
        shell_quote(&cur.path.display().to_string()),
    ];
    words.extend(b.pose_flags());
    if let Some(m) = &b.material {
        words.push(format!("--material {}", shell_quote(m)));
    }
    if load != "none" {
        words.push(format!("--load {load}"));
    }
    if let Some(m) = &b.machine {
        words.push(format!("--machine {}", shell_quote(m)));
    }
    // The page's Make nests for a few seconds, not the CLI's default 20.
    let budget = b.time_budget_s.unwrap_or(request::DEFAULT_TIME_BUDGET_S);
    words.push(format!("--time-budget {}", request::num(budget)));
    words.push(format!(
        "--out {}",
        shell_quote(&state.opts.out.display().to_string())
    ));
    Ok(words.join(" "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uploads_are_named_by_their_content() {
        assert!(looks_like_obj(b"# made by hand\nv 0 0 0\n"));
        assert!(looks_like_obj(b"v 0 0 0\nf 1 2 3\n"));
        assert!(!looks_like_obj(b"solid cube\nfacet normal 0 0 1\n"));
        assert!(!looks_like_obj(&[0u8, 1, 2, 3, 200, 17]));
        assert_eq!(upload_extension(b"PK\x03\x04\x14\0"), "3mf");
        assert_eq!(upload_extension(b"ply\r\nformat ascii 1.0\r\n"), "ply");
        assert_eq!(upload_extension(b"v 0 0 0\n"), "obj");
        assert_eq!(upload_extension(b"solid x\n"), "stl");
    }
}
