// buoyant ui: the page's logic. Previews (analyze + feasibility) go out at most once per
// animation frame, each aborting the one before (the server also drops this page's superseded
// ones); the sweep bar follows pose changes; Design, Make and Send are jobs polled until they end.
"use strict";

const $ = (id) => document.getElementById(id);
const PLYWOOD_G_CM3 = 0.63; // density of the solid model for its equilibrium waterline
const ui = {
  mesh: null,
  up: [0, 0, 1],
  waterlinePct: 40,
  view: null,
  inflight: {},
  changedAt: 0,
  sweep: null,
};
window.buoyantFeasibilityMs = [];
window.buoyantLastFeasibilityMs = null;

function showError(msg) {
  const e = $("error");
  e.textContent = msg;
  e.hidden = false;
}
function clearError() {
  $("error").hidden = true;
  $("error").textContent = "";
}
window.addEventListener("error", (ev) => showError("page error: " + ev.message));
window.addEventListener("unhandledrejection", (ev) => showError(String(ev.reason && ev.reason.message || ev.reason)));

// This page's id, drawn once per load: the server's "latest wins" drops only this page's own
// older previews, never another tab's.
const CLIENT_ID = Array.from(crypto.getRandomValues(new Uint8Array(16)), (b) => b.toString(16).padStart(2, "0")).join("");

// fetch JSON; a non-2xx answer throws its {"error"} message.
async function api(path, body, signal) {
  const headers = { "X-Buoyant-Client": CLIENT_ID };
  const opts = body === undefined ? { signal, headers } : { method: "POST", body: body instanceof Blob ? body : JSON.stringify(body), signal, headers };
  const r = await fetch(path, opts);
  let j;
  try {
    j = await r.json();
  } catch (_) {
    throw new Error(`${path}: HTTP ${r.status} without JSON`);
  }
  if (!r.ok) {
    const err = new Error(j.error || `${path}: HTTP ${r.status}`);
    err.status = r.status;
    throw err;
  }
  return j;
}

const fmt = (x, d = 1) => (x === null || x === undefined ? "-" : Number(x).toFixed(d));
const vec = (v, d = 1) => (v ? "(" + v.map((x) => fmt(x, d)).join(", ") + ")" : "-");

// The pose part of every request: orientation, size, fluid.
function poseBody() {
  const b = { up: ui.up.map((x) => +x.toFixed(6)) };
  const size = parseFloat($("size").value);
  if ($("size-mode").value === "height") b.height_mm = size;
  else if (ui.mesh && ui.mesh.volume_mm3 > 0) {
    // A mesh already at the asked volume (to the digits the field shows) keeps its size: no
    // --scale 0.999999999865 on the command line.
    const s = Math.cbrt((size * 1000) / ui.mesh.volume_mm3);
    if (Math.abs(s - 1) > 1e-6) b.scale = +s.toPrecision(12);
  }
  const fluid = parseFloat($("fluid").value);
  if (fluid !== 1) b.fluid_density_g_cm3 = fluid;
  return b;
}
function waterBody() {
  return Object.assign(poseBody(), { waterline_pct: ui.waterlinePct });
}

function setUp(up, why) {
  const l = Math.hypot(...up);
  if (!(l > 0)) return showError("the up direction needs a length: e.g. 0,0,1");
  ui.up = up.map((x) => x / l);
  if (why !== "drag") ui.view && ui.view.setPose(BuoyantM3.toUp(ui.up), currentScale());
  $("up").value = ui.up.map((x) => +x.toFixed(4)).join(",");
  poseChanged();
}

// The display scale (model mm -> posed mm) the size control asks for.
function currentScale() {
  if (!ui.view || !ui.view.hi) return 1;
  const size = parseFloat($("size").value);
  if (!(size > 0)) return 1;
  if ($("size-mode").value === "height") {
    const h = ui.view.heightMm() / ui.view.scale;
    return h > 0 ? size / h : 1;
  }
  return ui.mesh && ui.mesh.volume_mm3 > 0 ? Math.cbrt((size * 1000) / ui.mesh.volume_mm3) : 1;
}

function updateWaterText() {
  const h = ui.view ? ui.view.heightMm() : 0;
  const mm = (h * ui.waterlinePct) / 100;
  $("waterline-text").textContent = `${fmt(ui.waterlinePct, 1)} % = ${fmt(mm, 1)} mm`;
  ui.view && ui.view.setWaterline(mm);
}

function poseChanged() {
  // The bar of the old pose would mislead: it comes back with the new pose's sweep, and a sweep
  // still coming for the old pose is dropped.
  ui.sweep = null;
  if (ui.inflight.explore) {
    ui.inflight.explore.abort();
    ui.inflight.explore = null;
  }
  $("bar").innerHTML = "<small>sweeping the waterlines of this pose...</small>";
  if (ui.view) ui.view.setPose(ui.view.R, currentScale());
  updateWaterText();
  schedulePreview();
  scheduleSweep();
}

// The panels whose answer depends on the pose and waterline: out of date from a change until
// the answer to the request made after it is drawn.
const PREVIEW_PANELS = ["panel", "feasibility", "command"];
function markComputing() {
  for (const id of PREVIEW_PANELS) $(id).classList.add("computing");
}

let framePending = false;
function schedulePreview() {
  ui.changedAt = performance.now();
  markComputing();
  if (framePending) return;
  framePending = true;
  requestAnimationFrame(() => {
    framePending = false;
    preview();
  });
}

// One request per kind in flight: a new one aborts the old, and a late answer is ignored;
// `onSuperseded` runs when the server dropped it for a newer request, `onError` (after the
// error box) when it failed.
function request(kind, path, body, onAnswer, onSuperseded, onError) {
  if (ui.inflight[kind]) ui.inflight[kind].abort();
  const ctl = new AbortController();
  ui.inflight[kind] = ctl;
  const started = ui.changedAt;
  return api(path, body, ctl.signal)
    .then((j) => {
      if (ui.inflight[kind] !== ctl) return;
      ui.inflight[kind] = null;
      onAnswer(j, started);
    })
    .catch((e) => {
      if (e.name === "AbortError" || ui.inflight[kind] !== ctl) return;
      ui.inflight[kind] = null;
      if (e.status === 409) return onSuperseded && onSuperseded();
      showError(e.message);
      onError && onError(e, started);
    });
}

function preview() {
  if (!ui.mesh) return;
  const a = Object.assign(waterBody(), { density_g_cm3: PLYWOOD_G_CM3 });
  request("analyze", "/api/analyze", a, showAnalysis);
  request("feasibility", "/api/feasibility", Object.assign(waterBody(), { load: $("load").value }), showFeasibility, null, feasibilityFailed);
}

function showAnalysis(r, started) {
  // An answer to a request made before the latest change: a newer one is on its way.
  if (started !== ui.changedAt) return;
  clearError();
  $("panel").classList.remove("computing");
  const rows = [
    ["displaced volume", `${fmt(r.displaced_volume_mm3 / 1000, 1)} cm³ (${fmt(r.displaced_mass_g, 0)} g of fluid)`],
    ["C_B", vec(r.center_of_buoyancy_mm) + " mm"],
    ["waterplane area", `${fmt(r.waterplane_area_mm2 / 100, 1)} cm²`],
    ["z_M (metacentre)", `${fmt(r.metacenter_z_mm, 1)} mm`],
    ["waterline", `${fmt(r.waterline_mm, 1)} mm of ${fmt(r.posed_height_mm, 1)} mm`],
    ["solid at 0.63 g/cm³ floats at", r.equilibrium_waterline_mm === undefined ? "sinks" : `${fmt(r.equilibrium_waterline_mm, 1)} mm (${fmt((100 * r.equilibrium_waterline_mm) / r.posed_height_mm, 0)} %)`],
  ];
  $("panel").innerHTML = "<table>" + rows.map(([k, v]) => `<tr><th>${k}</th><td>${v}</td></tr>`).join("") + "</table>";
  if (r.posed_height_mm && ui.view) {
    // The server's posed height is the truth for the waterline in mm.
    $("waterline-text").textContent = `${fmt(ui.waterlinePct, 1)} % = ${fmt(r.waterline_mm, 1)} mm`;
  }
}

function verdictText(v) {
  if (v.plywood) return ["plywood", "plywood alone works"];
  if (v.bolts) return ["bolts", "needs bolts"];
  if (v.cast) return ["cast", "needs casting"];
  return ["none", "no design"];
}

// The time from the change to its feasibility answer (ms), kept for tests and benchmarks.
function feasibilityAnswered(started) {
  const ms = performance.now() - started;
  window.buoyantLastFeasibilityMs = ms;
  window.buoyantFeasibilityMs.push(ms);
}

function feasibilityFailed(e, started) {
  if (started !== ui.changedAt) return;
  feasibilityAnswered(started);
  for (const id of ["feasibility", "command"]) $(id).classList.remove("computing");
  $("feasibility").className = "verdict none";
  $("feasibility").textContent = "could not decide: " + e.message;
}

// The reasons no loading works, each text once with the loadings it holds for.
function reasonText(v) {
  if (!v.reason) return "";
  const r = v.reasons || {};
  const byText = new Map();
  for (const k of ["plywood", "bolts", "cast"]) {
    if (!r[k]) continue;
    if (!byText.has(r[k])) byText.set(r[k], []);
    byText.get(r[k]).push(k);
  }
  if (!byText.size) return v.reason;
  return [...byText].map(([t, ks]) => `${ks.join(", ")}: ${t}`).join("; ");
}

function showFeasibility(v, started) {
  if (started !== ui.changedAt) return;
  feasibilityAnswered(started);
  const [cls, text] = verdictText(v);
  const gm = v.gm_mm === null || v.gm_mm === undefined ? "" : `, GM ${fmt(v.gm_mm, 1)} mm`;
  const reason = reasonText(v);
  const why = reason ? `<div class=reason>${escapeHtml(reason)}</div>` : "";
  $("command").classList.remove("computing");
  $("feasibility").className = "verdict " + cls;
  $("feasibility").innerHTML =
    `<b>${text}</b>${gm} <small>(at ${fmt(v.pixel_mm, 0)} mm pixels; mass ${fmt(v.min_mass_g, 0)}-${fmt(v.solid_mass_g, 0)} g reachable, ${fmt(v.target_mass_g, 0)} g needed)</small>${why}`;
  if (v.command) $("command").textContent = v.command;
  drawBar();
}

function escapeHtml(s) {
  return String(s).replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" })[c]);
}

let sweepTimer = null;
function scheduleSweep() {
  clearTimeout(sweepTimer);
  sweepTimer = setTimeout(() => {
    if (!ui.mesh) return;
    // The server drops the sweep for any newer preview: ask again when the changes pause.
    request("explore", "/api/explore", poseBody(), (r) => {
      ui.sweep = r;
      drawBar();
    }, scheduleSweep);
  }, 700);
}

// The sweep across waterlines as coloured cells, the slider's waterline marked.
function drawBar() {
  const bar = $("bar");
  const r = ui.sweep;
  if (!r || !r.waterlines) return;
  // One cell marks the slider: the nearest (the lower one at a tie, e.g. 42.5 %).
  let nearest = null;
  for (const w of r.waterlines)
    if (!nearest || Math.abs(w.waterline_pct - ui.waterlinePct) < Math.abs(nearest.waterline_pct - ui.waterlinePct) - 1e-9) nearest = w;
  const cells = r.waterlines.map((w) => {
    const [cls, text] = verdictText(w);
    const here = w === nearest ? " here" : "";
    return `<span class="cell ${cls}${here}" title="${fmt(w.waterline_pct, 0)} %: ${text}${w.reason ? " - " + escapeHtml(w.reason) : ""}" data-pct="${w.waterline_pct}"></span>`;
  });
  bar.innerHTML = `<div class=cells>${cells.join("")}</div><small>waterline 5-95 % across; green plywood, blue bolts, orange cast, grey none (${fmt(r.pixel_mm, 0)} mm pixels, ${fmt(r.wall_ms, 0)} ms)</small>`;
  bar.querySelectorAll(".cell").forEach((c) =>
    c.addEventListener("click", () => {
      $("waterline").value = c.dataset.pct;
      onWaterline();
    })
  );
}

// Buttons for the up directions worth trying: the mesh's candidates and the sweep's ranking.
function showSnaps(cands) {
  const box = $("snaps");
  box.innerHTML = "";
  for (const c of cands || []) {
    const b = document.createElement("button");
    const kind = { principal_axis: "axis", resting_face: "resting face" }[c.source] || c.source || "";
    b.textContent = `${kind} ${c.up.map((x) => +x.toFixed(2)).join(",")}`;
    b.title = "up = " + vec(c.up, 3);
    b.addEventListener("click", () => setUp(c.up));
    box.appendChild(b);
  }
}

// explore's ranking of up-directions at the current size and waterline, as buttons, best first.
async function onRank() {
  const body = poseBody();
  delete body.up;
  body.waterline_pct = ui.waterlinePct;
  $("rank-btn").disabled = true;
  $("ranking").textContent = "ranking (a few seconds)...";
  try {
    const r = await api("/api/orientations", body);
    const box = $("ranking");
    box.innerHTML = "";
    for (const o of r.orientations) {
      const b = document.createElement("button");
      const v = o.verdict;
      const what = v ? verdictText(v)[1] + (v.gm_mm === null ? "" : `, GM ${fmt(v.gm_mm, 1)} mm`) : o.error;
      b.textContent = `${o.rank}. ${o.up.map((x) => +x.toFixed(2)).join(",")}: ${what}`;
      b.className = "rank " + (v ? verdictText(v)[0] : "none");
      b.addEventListener("click", () => setUp(o.up));
      box.appendChild(b);
    }
  } catch (e) {
    $("ranking").textContent = "";
    showError(e.message);
  } finally {
    $("rank-btn").disabled = false;
  }
}

function onWaterline() {
  ui.waterlinePct = parseFloat($("waterline").value);
  updateWaterText();
  drawBar();
  schedulePreview();
}

async function loadMesh() {
  const m = await api("/api/mesh");
  ui.mesh = m;
  $("mesh-name").textContent = m.name;
  document.title = "buoyant ui: " + m.name;
  if (ui.view) ui.view.setMesh(Float32Array.from(m.vertices), Uint32Array.from(m.triangles));
  showSnaps(m.candidates);
  setUp(ui.up);
}

function pollJob(id, onProgress) {
  return new Promise((resolve, reject) => {
    const tick = async () => {
      try {
        const s = await api("/api/job/" + id);
        onProgress && onProgress(s);
        if (s.state === "running") return setTimeout(tick, 300);
        if (s.state === "done") return resolve(s.result);
        reject(new Error(s.state === "cancelled" ? "cancelled" : s.error));
      } catch (e) {
        reject(e);
      }
    };
    tick();
  });
}

async function runJob(btn, path, body, status, onProgress) {
  btn.disabled = true;
  clearError();
  status.textContent = "starting...";
  const cancel = document.createElement("button");
  cancel.textContent = "cancel";
  try {
    const { job } = await api(path, body);
    cancel.addEventListener("click", () => api(`/api/job/${job}/cancel`, {}).catch((e) => showError(e.message)));
    status.after(cancel);
    const r = await pollJob(job, (s) => {
      status.textContent = `${s.state} ${s.progress.stage} ${s.progress.done}/${s.progress.total}`;
      onProgress && onProgress(s);
    });
    status.textContent = "done";
    return r;
  } catch (e) {
    status.textContent = "failed";
    showError(e.message);
    return null;
  } finally {
    cancel.remove();
    btn.disabled = false;
  }
}

async function onDesign() {
  const body = Object.assign(waterBody(), { load: $("load").value });
  const r = await runJob($("design-btn"), "/api/design", body, $("design-status"));
  if (!r) return;
  $("verdict").textContent = r.verdict;
  $("design-summary").textContent = designSummary(r.summary);
  $("command").textContent = r.command;
  $("layers").innerHTML = BuoyantDraw.layers(r.layers, r.bolts);
  $("gz").innerHTML = BuoyantDraw.gz(r.verify);
}

// What the design asks the maker to put in: layers, bolts, the cast and how much to pour.
function designSummary(s) {
  if (!s) return "";
  const parts = [`${s.layers} layers (${s.layers_cut} with cut-outs)`];
  if (s.bolts && s.bolts.count) parts.push(`${s.bolts.count} × ${s.bolts.bolt} (${fmt(s.bolts.mass_g, 0)} g)`);
  if (s.cast) parts.push(`cast: pour ${fmt(s.cast_mass_g, 0)} g of ${s.cast} (${fmt(s.cast_volume_mm3 / 1000, 1)} cm³)`);
  return parts.join("; ");
}

async function onMake() {
  const r = await runJob($("make-btn"), "/api/make", {}, $("make-status"));
  if (!r) return;
  const s = r.summary;
  const down = s.face_down_layers || [];
  // Face-down layers change how the stack is glued: say so where the sheets are shown.
  const span = down.length > 1 ? `layers ${down[0]}-${down[down.length - 1]}` : `layer ${down[0]}`;
  const assembly = down.length ? `; ${span} cut face down (engraving underneath): glue the stack out from layer ${down[down.length - 1]} and the one above it` : "";
  $("make-summary").textContent = `${s.sheets} sheet(s) (lower bound ${s.sheets_lower_bound}), ${s.parts} parts, laser time ${fmt(s.estimated_time_s / 60, 1)} min on ${s.machine}${assembly}`;
  const t = Date.now();
  // Each preview opens the sheet's SVG at full size.
  $("sheets").innerHTML = r.sheets.map((x) => `<figure><a href="${x.svg}?t=${t}" target="_blank" title="open sheet ${x.sheet} at full size"><img src="${x.svg}?t=${t}" alt="sheet ${x.sheet}"></a><figcaption>sheet ${x.sheet}</figcaption></figure>`).join("");
  // A busy server can drop one of many image requests made at once: ask again, a few times.
  for (const img of $("sheets").querySelectorAll("img")) {
    let tries = 0;
    img.addEventListener("error", () => {
      if (tries++ < 5) setTimeout(() => { img.src = `${img.src.split("?")[0]}?t=${Date.now()}`; }, 300 * tries);
    });
  }
}

async function onSend() {
  const sheet = parseInt($("send-sheet").value, 10) || 1;
  const speedup = parseFloat($("send-speedup").value) || 50;
  const bar = $("send-progress");
  const r = await runJob($("send-btn"), "/api/send", { sheet, speedup }, $("send-status"), (s) => {
    bar.max = Math.max(1, s.progress.total);
    bar.value = s.progress.done;
  });
  if (r) $("send-status").textContent = `done: ${r.lines_acked} lines in ${fmt(r.stream_s, 1)} s (simulator at ${r.sim.speedup}x)`;
}

function wireView() {
  const c = $("view");
  let drag = null;
  c.addEventListener("pointerdown", (e) => {
    drag = { x: e.clientX, y: e.clientY, moved: 0, rotate: e.shiftKey || mode() === "rotate" };
    try {
      c.setPointerCapture(e.pointerId);
    } catch (_) {
      // A synthetic event (a script's) has no pointer to capture: dragging still works.
    }
  });
  c.addEventListener("pointermove", (e) => {
    if (!drag || !ui.view) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX;
    drag.y = e.clientY;
    drag.moved += Math.abs(dx) + Math.abs(dy);
    if (drag.rotate) setUp(ui.view.rotateBy(dx, dy), "drag");
    else ui.view.orbit(dx, dy);
  });
  c.addEventListener("pointerup", (e) => {
    if (drag && drag.moved < 4 && mode() === "face" && ui.view) {
      const r = c.getBoundingClientRect();
      const hit = ui.view.pick(e.clientX - r.left, e.clientY - r.top);
      if (hit) setUp(hit.normal.map((x) => -x));
    }
    drag = null;
  });
  c.addEventListener("wheel", (e) => {
    e.preventDefault();
    ui.view && ui.view.zoom(e.deltaY > 0 ? 1.1 : 1 / 1.1);
  }, { passive: false });
}
const mode = () => document.querySelector("input[name=mode]:checked").value;

async function onUpload(ev) {
  const f = ev.target.files[0];
  if (!f) return;
  try {
    clearError();
    await api("/api/upload", f);
    await loadMesh();
  } catch (e) {
    showError(e.message);
  }
}

function init() {
  try {
    ui.view = new BuoyantView($("view"));
    window.buoyantView = ui.view;
  } catch (e) {
    showError(e.message);
  }
  wireView();
  $("waterline").addEventListener("input", onWaterline);
  $("load").addEventListener("change", schedulePreview);
  $("up-btn").addEventListener("click", () => setUp($("up").value.split(",").map(Number)));
  for (const id of ["size", "size-mode", "fluid"]) $(id).addEventListener("change", poseChanged);
  $("design-btn").addEventListener("click", onDesign);
  $("rank-btn").addEventListener("click", onRank);
  $("make-btn").addEventListener("click", onMake);
  $("send-btn").addEventListener("click", onSend);
  $("upload").addEventListener("change", onUpload);
  const q = new URLSearchParams(location.search);
  if (q.get("up")) ui.up = q.get("up").split(",").map(Number);
  if (q.get("height")) { $("size-mode").value = "height"; $("size").value = q.get("height"); }
  if (q.get("volume")) { $("size-mode").value = "volume"; $("size").value = q.get("volume"); }
  if (q.get("waterline")) $("waterline").value = q.get("waterline");
  ui.waterlinePct = parseFloat($("waterline").value);
  loadMesh().catch((e) => showError(e.message));
}
init();
