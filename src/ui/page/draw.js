// buoyant ui: the design's drawings as small SVGs: each layer's outline, cut-outs, bolt holes
// and cast pocket (each in its own box at one shared scale, so layers compare), and the
// righting-arm (GZ) curves.
"use strict";

const BuoyantDraw = {
  // SVG path data of a MultiPolygon ([{outer, holes}]) with y flipped (layer frame is y up).
  path(mp) {
    const ring = (r) => "M" + r.map((p) => `${p[0].toFixed(2)} ${(-p[1]).toFixed(2)}`).join("L") + "Z";
    return (mp || []).map((p) => ring(p.outer) + (p.holes || []).map(ring).join("")).join("");
  },

  layers(layers, bolts) {
    if (!layers || !layers.length) return "<p>no layers</p>";
    // Each layer drawn in its own box at one scale shared by all (so layers compare): the
    // largest layer is 110 px across, a small one is small.
    const boxOf = (l) => {
      let lo = [Infinity, Infinity], hi = [-Infinity, -Infinity];
      for (const p of l.outline || [])
        for (const q of p.outer) {
          lo = [Math.min(lo[0], q[0]), Math.min(lo[1], -q[1])];
          hi = [Math.max(hi[0], q[0]), Math.max(hi[1], -q[1])];
        }
      return lo[0] <= hi[0] ? { lo, hi } : { lo: [0, 0], hi: [1, 1] };
    };
    const pad = 2;
    const boxes = layers.map(boxOf);
    const span = Math.max(...boxes.map((b) => Math.max(b.hi[0] - b.lo[0], b.hi[1] - b.lo[1]))) + 2 * pad;
    const px = 110 / span, sw = (span / 150).toFixed(2);
    const bolt = (bolts || []).length;
    const items = layers.map((l, i) => {
      const { lo, hi } = boxes[i];
      const w = hi[0] - lo[0] + 2 * pad, h = hi[1] - lo[1] + 2 * pad;
      const vb = `${(lo[0] - pad).toFixed(1)} ${(lo[1] - pad).toFixed(1)} ${w.toFixed(1)} ${h.toFixed(1)}`;
      const parts = [
        `<path d="${this.path(l.outline)}" fill="#d9a86c" stroke="#7a5520" stroke-width="${sw}" fill-rule="evenodd"/>`,
        `<path d="${this.path(l.cutout)}" fill="#fff" stroke="#c00" stroke-width="${sw}" stroke-dasharray="${sw * 3}" fill-rule="evenodd"/>`,
        `<path d="${this.path(l.cast)}" fill="#888" fill-rule="evenodd"/>`,
        `<path d="${this.path(l.load_holes)}" fill="#223" fill-rule="evenodd"/>`,
      ];
      return `<figure class=layer><svg viewBox="${vb}" width=${Math.max(8, Math.round(w * px))} height=${Math.max(8, Math.round(h * px))}>${parts.join("")}</svg><figcaption>${l.index}: ${l.mass_g.toFixed(0)} g</figcaption></figure>`;
    });
    return `<p>${layers.length} layers${bolt ? `, ${bolt} bolt(s)` : ""}; red: cut-outs, grey: cast, dark: bolt holes</p>` + items.join("");
  },

  // Both GZ curves (heel 0-180 deg across, GZ mm up): red least stable, blue the other.
  gz(v) {
    if (!v || !v.gz_least_stable) return "";
    const curves = [[v.gz_least_stable, "#c22"], [v.gz_other, "#24c"]].filter((c) => c[0]);
    let g = 1e-9;
    for (const [c] of curves) for (const p of c.points) g = Math.max(g, Math.abs(p.gz_mm));
    const W = 360, H = 140, x = (d) => (d / 180) * W, y = (z) => H / 2 - (z / g) * (H / 2 - 6);
    const lines = curves.map(([c, col]) => `<polyline fill=none stroke="${col}" stroke-width=1.5 points="${c.points.map((p) => `${x(p.heel_deg).toFixed(1)},${y(p.gz_mm).toFixed(1)}`).join(" ")}"/>`);
    return `<svg class=gz viewBox="0 0 ${W} ${H}" width=${W} height=${H}><rect width=${W} height=${H} fill=#fff stroke=#ccc /><line x1=0 x2=${W} y1=${H / 2} y2=${H / 2} stroke=#999 />${lines.join("")}<text x=4 y=12 font-size=10>GZ (max ${g.toFixed(1)} mm) over heel 0-180 deg</text></svg>`;
  },
};
window.BuoyantDraw = BuoyantDraw;
