// buoyant ui: the 3D view. Hand-written WebGL 1: a few mat4/mat3 helpers, one Lambert shader,
// an orbit camera, the translucent water plane, and a ray cast to pick the face to lay down.
// The posed frame is the library's: z up, the model rotated, scaled, lowest point at z = 0.
"use strict";

const M3 = {
  // Row-major 3x3 matrices as arrays of 9 numbers.
  ident: () => [1, 0, 0, 0, 1, 0, 0, 0, 1],
  mul(a, b) {
    const r = new Array(9).fill(0);
    for (let i = 0; i < 3; i++)
      for (let j = 0; j < 3; j++)
        for (let k = 0; k < 3; k++) r[3 * i + j] += a[3 * i + k] * b[3 * k + j];
    return r;
  },
  apply: (m, v) => [
    m[0] * v[0] + m[1] * v[1] + m[2] * v[2],
    m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
    m[6] * v[0] + m[7] * v[1] + m[8] * v[2],
  ],
  transpose: (m) => [m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8]],
  // Rotation by `angle` (rad) about the unit `axis` (Rodrigues).
  axisAngle(axis, angle) {
    const [x, y, z] = V3.unit(axis);
    const c = Math.cos(angle), s = Math.sin(angle), t = 1 - c;
    return [
      t * x * x + c, t * x * y - s * z, t * x * z + s * y,
      t * x * y + s * z, t * y * y + c, t * y * z - s * x,
      t * x * z - s * y, t * y * z + s * x, t * z * z + c,
    ];
  },
  // The smallest rotation taking the model-frame direction `up` to +z (what --up asks).
  toUp(up) {
    const u = V3.unit(up);
    const d = Math.max(-1, Math.min(1, u[2]));
    const axis = [u[1], -u[0], 0]; // u x z
    if (V3.len(axis) < 1e-12) return d > 0 ? M3.ident() : M3.axisAngle([1, 0, 0], Math.PI);
    return M3.axisAngle(axis, Math.acos(d));
  },
};

const V3 = {
  sub: (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]],
  add: (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]],
  scale: (a, s) => [a[0] * s, a[1] * s, a[2] * s],
  dot: (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2],
  cross: (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]],
  len: (a) => Math.hypot(a[0], a[1], a[2]),
  unit(a) {
    const l = V3.len(a);
    return l > 0 ? [a[0] / l, a[1] / l, a[2] / l] : [0, 0, 1];
  },
};

const M4 = {
  // Column-major 4x4 matrices (as WebGL reads them) in Float32Arrays.
  mul(a, b) {
    const r = new Float32Array(16);
    for (let c = 0; c < 4; c++)
      for (let rr = 0; rr < 4; rr++) {
        let s = 0;
        for (let k = 0; k < 4; k++) s += a[k * 4 + rr] * b[c * 4 + k];
        r[c * 4 + rr] = s;
      }
    return r;
  },
  perspective(fovy, aspect, near, far) {
    const f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
    return new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1, 0, 0, 2 * far * near * nf, 0]);
  },
  lookAt(eye, target, up) {
    const z = V3.unit(V3.sub(eye, target));
    const x = V3.unit(V3.cross(up, z));
    const y = V3.cross(z, x);
    return new Float32Array([
      x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0,
      -V3.dot(x, eye), -V3.dot(y, eye), -V3.dot(z, eye), 1,
    ]);
  },
  // Posed position = s * R * v + t, as a column-major matrix.
  model(R, s, t) {
    return new Float32Array([
      s * R[0], s * R[3], s * R[6], 0, s * R[1], s * R[4], s * R[7], 0,
      s * R[2], s * R[5], s * R[8], 0, t[0], t[1], t[2], 1,
    ]);
  },
  invert(m) {
    // Cofactor expansion (the classic gluInvertMatrix).
    const inv = new Float32Array(16);
    inv[0] = m[5] * m[10] * m[15] - m[5] * m[11] * m[14] - m[9] * m[6] * m[15] + m[9] * m[7] * m[14] + m[13] * m[6] * m[11] - m[13] * m[7] * m[10];
    inv[4] = -m[4] * m[10] * m[15] + m[4] * m[11] * m[14] + m[8] * m[6] * m[15] - m[8] * m[7] * m[14] - m[12] * m[6] * m[11] + m[12] * m[7] * m[10];
    inv[8] = m[4] * m[9] * m[15] - m[4] * m[11] * m[13] - m[8] * m[5] * m[15] + m[8] * m[7] * m[13] + m[12] * m[5] * m[11] - m[12] * m[7] * m[9];
    inv[12] = -m[4] * m[9] * m[14] + m[4] * m[10] * m[13] + m[8] * m[5] * m[14] - m[8] * m[6] * m[13] - m[12] * m[5] * m[10] + m[12] * m[6] * m[9];
    inv[1] = -m[1] * m[10] * m[15] + m[1] * m[11] * m[14] + m[9] * m[2] * m[15] - m[9] * m[3] * m[14] - m[13] * m[2] * m[11] + m[13] * m[3] * m[10];
    inv[5] = m[0] * m[10] * m[15] - m[0] * m[11] * m[14] - m[8] * m[2] * m[15] + m[8] * m[3] * m[14] + m[12] * m[2] * m[11] - m[12] * m[3] * m[10];
    inv[9] = -m[0] * m[9] * m[15] + m[0] * m[11] * m[13] + m[8] * m[1] * m[15] - m[8] * m[3] * m[13] - m[12] * m[1] * m[11] + m[12] * m[3] * m[9];
    inv[13] = m[0] * m[9] * m[14] - m[0] * m[10] * m[13] - m[8] * m[1] * m[14] + m[8] * m[2] * m[13] + m[12] * m[1] * m[10] - m[12] * m[2] * m[9];
    inv[2] = m[1] * m[6] * m[15] - m[1] * m[7] * m[14] - m[5] * m[2] * m[15] + m[5] * m[3] * m[14] + m[13] * m[2] * m[7] - m[13] * m[3] * m[6];
    inv[6] = -m[0] * m[6] * m[15] + m[0] * m[7] * m[14] + m[4] * m[2] * m[15] - m[4] * m[3] * m[14] - m[12] * m[2] * m[7] + m[12] * m[3] * m[6];
    inv[10] = m[0] * m[5] * m[15] - m[0] * m[7] * m[13] - m[4] * m[1] * m[15] + m[4] * m[3] * m[13] + m[12] * m[1] * m[7] - m[12] * m[3] * m[5];
    inv[14] = -m[0] * m[5] * m[14] + m[0] * m[6] * m[13] + m[4] * m[1] * m[14] - m[4] * m[2] * m[13] - m[12] * m[1] * m[6] + m[12] * m[2] * m[5];
    inv[3] = -m[1] * m[6] * m[11] + m[1] * m[7] * m[10] + m[5] * m[2] * m[11] - m[5] * m[3] * m[10] - m[9] * m[2] * m[7] + m[9] * m[3] * m[6];
    inv[7] = m[0] * m[6] * m[11] - m[0] * m[7] * m[10] - m[4] * m[2] * m[11] + m[4] * m[3] * m[10] + m[8] * m[2] * m[7] - m[8] * m[3] * m[6];
    inv[11] = -m[0] * m[5] * m[11] + m[0] * m[7] * m[9] + m[4] * m[1] * m[11] - m[4] * m[3] * m[9] - m[8] * m[1] * m[7] + m[8] * m[3] * m[5];
    inv[15] = m[0] * m[5] * m[10] - m[0] * m[6] * m[9] - m[4] * m[1] * m[10] + m[4] * m[2] * m[9] + m[8] * m[1] * m[6] - m[8] * m[2] * m[5];
    let det = m[0] * inv[0] + m[1] * inv[4] + m[2] * inv[8] + m[3] * inv[12];
    if (det === 0) return null;
    det = 1 / det;
    for (let i = 0; i < 16; i++) inv[i] *= det;
    return inv;
  },
  xform(m, p) {
    const x = m[0] * p[0] + m[4] * p[1] + m[8] * p[2] + m[12];
    const y = m[1] * p[0] + m[5] * p[1] + m[9] * p[2] + m[13];
    const z = m[2] * p[0] + m[6] * p[1] + m[10] * p[2] + m[14];
    const w = m[3] * p[0] + m[7] * p[1] + m[11] * p[2] + m[15];
    return [x / w, y / w, z / w];
  },
};

const VERT = `
attribute vec3 a_pos; attribute vec3 a_nrm;
uniform mat4 u_mvp; uniform mat4 u_model; uniform mat3 u_nrm;
varying vec3 v_n; varying float v_z;
void main() {
  vec4 w = u_model * vec4(a_pos, 1.0);
  v_z = w.z; v_n = u_nrm * a_nrm;
  gl_Position = u_mvp * vec4(a_pos, 1.0);
}`;
const FRAG = `
precision mediump float;
uniform vec4 u_color; uniform vec3 u_light; uniform float u_lit; uniform float u_wl;
varying vec3 v_n; varying float v_z;
void main() {
  float d = max(dot(normalize(v_n), u_light), 0.0);
  vec3 c = u_color.rgb;
  if (u_lit > 0.5 && v_z < u_wl) c = mix(c, vec3(0.25, 0.45, 0.75), 0.45);
  float shade = u_lit > 0.5 ? 0.3 + 0.7 * d : 1.0;
  gl_FragColor = vec4(c * shade, u_color.a);
}`;

class View {
  constructor(canvas) {
    this.canvas = canvas;
    const gl = canvas.getContext("webgl", { preserveDrawingBuffer: true, antialias: true });
    if (!gl) throw new Error("this browser has no WebGL: the 3D view is off (the panels still work)");
    this.gl = gl;
    this.prog = this.program(VERT, FRAG);
    this.R = M3.ident();
    this.scale = 1;
    this.waterlineMm = 0;
    this.yaw = -0.9;
    this.pitch = 0.35;
    this.dist = 3;
    this.count = 0;
    this.dirty = true;
    const loop = () => {
      if (this.dirty) this.draw();
      this.dirty = false;
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
  }

  program(vs, fs) {
    const gl = this.gl;
    const sh = (type, src) => {
      const s = gl.createShader(type);
      gl.shaderSource(s, src);
      gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
      return s;
    };
    const p = gl.createProgram();
    gl.attachShader(p, sh(gl.VERTEX_SHADER, vs));
    gl.attachShader(p, sh(gl.FRAGMENT_SHADER, fs));
    gl.linkProgram(p);
    if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
    return p;
  }

  // The mesh in the model frame: flat vertex (mm) and triangle index arrays from /api/mesh.
  setMesh(vertices, triangles) {
    const gl = this.gl;
    this.vertices = vertices;
    this.triangles = triangles;
    const n = triangles.length;
    const pos = new Float32Array(n * 3), nrm = new Float32Array(n * 3);
    for (let t = 0; t < n; t += 3) {
      const p = [0, 1, 2].map((k) => {
        const i = 3 * triangles[t + k];
        return [vertices[i], vertices[i + 1], vertices[i + 2]];
      });
      const fn = V3.unit(V3.cross(V3.sub(p[1], p[0]), V3.sub(p[2], p[0])));
      for (let k = 0; k < 3; k++) {
        pos.set(p[k], 3 * (t + k));
        nrm.set(fn, 3 * (t + k));
      }
    }
    this.count = n;
    this.posBuf = this.buffer(pos);
    this.nrmBuf = this.buffer(nrm);
    this.setPose(this.R, this.scale);
  }

  buffer(data) {
    const gl = this.gl;
    const b = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, b);
    gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
    return b;
  }

  // Rotation R (model -> posed, row-major) and scale: the lowest point goes to z = 0.
  setPose(R, scale) {
    this.R = R;
    this.scale = scale;
    const v = this.vertices;
    if (!v) return;
    const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (let i = 0; i < v.length; i += 3) {
      const p = M3.apply(R, [v[i], v[i + 1], v[i + 2]]);
      for (let k = 0; k < 3; k++) {
        lo[k] = Math.min(lo[k], p[k] * scale);
        hi[k] = Math.max(hi[k], p[k] * scale);
      }
    }
    this.t = [0, 0, -lo[2]];
    this.lo = [lo[0], lo[1], 0];
    this.hi = [hi[0], hi[1], hi[2] - lo[2]];
    this.target = V3.scale(V3.add(this.lo, this.hi), 0.5);
    this.radius = Math.max(1e-6, V3.len(V3.sub(this.hi, this.lo)) / 2);
    this.dirty = true;
  }

  heightMm() {
    return this.hi ? this.hi[2] : 0;
  }

  setWaterline(mm) {
    this.waterlineMm = mm;
    this.dirty = true;
  }

  camera() {
    const w = this.canvas.width, h = this.canvas.height;
    const d = this.radius * this.dist;
    const eye = V3.add(this.target, [
      d * Math.cos(this.pitch) * Math.cos(this.yaw),
      d * Math.cos(this.pitch) * Math.sin(this.yaw),
      d * Math.sin(this.pitch),
    ]);
    const proj = M4.perspective(0.8, w / h, d / 100, d * 10);
    const view = M4.lookAt(eye, this.target, [0, 0, 1]);
    return { eye, vp: M4.mul(proj, view) };
  }

  draw() {
    const gl = this.gl, p = this.prog;
    gl.viewport(0, 0, this.canvas.width, this.canvas.height);
    gl.clearColor(0.96, 0.97, 0.98, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    if (!this.count) return;
    gl.useProgram(p);
    gl.enable(gl.DEPTH_TEST);
    const { vp } = this.camera();
    const model = M4.model(this.R, this.scale, this.t);
    const u = (n) => gl.getUniformLocation(p, n);
    const nm = M3.transpose(this.R); // column-major upload of R
    gl.uniformMatrix3fv(u("u_nrm"), false, new Float32Array(nm));
    gl.uniform3fv(u("u_light"), V3.unit([0.4, -0.5, 0.8]));
    gl.uniform1f(u("u_wl"), this.waterlineMm);
    this.drawArrays(vp, model, [0.85, 0.66, 0.42, 1], 1, this.posBuf, this.nrmBuf, this.count);
    if (this.noWater) return;
    // The water plane, translucent, larger than the model's footprint.
    const r = this.radius * 1.6, c = this.target, z = this.waterlineMm;
    const quad = new Float32Array([
      c[0] - r, c[1] - r, z, c[0] + r, c[1] - r, z, c[0] + r, c[1] + r, z,
      c[0] - r, c[1] - r, z, c[0] + r, c[1] + r, z, c[0] - r, c[1] + r, z,
    ]);
    if (!this.quadBuf) this.quadBuf = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.quadBuf);
    gl.bufferData(gl.ARRAY_BUFFER, quad, gl.DYNAMIC_DRAW);
    if (!this.upBuf) this.upBuf = this.buffer(new Float32Array(18).map((_, i) => (i % 3 === 2 ? 1 : 0)));
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
    gl.depthMask(false);
    const ident = new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);
    this.drawArrays(vp, ident, [0.2, 0.5, 0.9, 0.35], 0, this.quadBuf, this.upBuf, 6);
    gl.depthMask(true);
    gl.disable(gl.BLEND);
  }

  drawArrays(vp, model, color, lit, posBuf, nrmBuf, count) {
    const gl = this.gl, p = this.prog;
    const u = (n) => gl.getUniformLocation(p, n);
    gl.uniformMatrix4fv(u("u_mvp"), false, M4.mul(vp, model));
    gl.uniformMatrix4fv(u("u_model"), false, model);
    gl.uniform4fv(u("u_color"), color);
    gl.uniform1f(u("u_lit"), lit);
    for (const [name, buf] of [["a_pos", posBuf], ["a_nrm", nrmBuf]]) {
      const loc = gl.getAttribLocation(p, name);
      gl.bindBuffer(gl.ARRAY_BUFFER, buf);
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, 3, gl.FLOAT, false, 0, 0);
    }
    gl.drawArrays(gl.TRIANGLES, 0, count);
  }

  // The triangle under canvas pixel (x, y): its index and model-frame unit normal, or null.
  pick(x, y) {
    if (!this.count) return null;
    const { vp } = this.camera();
    const inv = M4.invert(vp);
    if (!inv) return null;
    const nx = (2 * x) / this.canvas.clientWidth - 1, ny = 1 - (2 * y) / this.canvas.clientHeight;
    const a = M4.xform(inv, [nx, ny, -1]), b = M4.xform(inv, [nx, ny, 1]);
    const dir = V3.sub(b, a);
    const v = this.vertices, tri = this.triangles;
    const world = (i) => V3.add(V3.scale(M3.apply(this.R, [v[3 * i], v[3 * i + 1], v[3 * i + 2]]), this.scale), this.t);
    let best = null;
    for (let t = 0; t < tri.length; t += 3) {
      const p0 = world(tri[t]), p1 = world(tri[t + 1]), p2 = world(tri[t + 2]);
      // Moller-Trumbore.
      const e1 = V3.sub(p1, p0), e2 = V3.sub(p2, p0);
      const h = V3.cross(dir, e2), det = V3.dot(e1, h);
      if (Math.abs(det) < 1e-12) continue;
      const s = V3.sub(a, p0), uu = V3.dot(s, h) / det;
      if (uu < 0 || uu > 1) continue;
      const q = V3.cross(s, e1), vv = V3.dot(dir, q) / det;
      if (vv < 0 || uu + vv > 1) continue;
      const d = V3.dot(e2, q) / det;
      if (d > 0 && (!best || d < best.d)) best = { d, t };
    }
    if (!best) return null;
    const m = (k) => { const i = 3 * tri[best.t + k]; return [v[i], v[i + 1], v[i + 2]]; };
    const n = V3.unit(V3.cross(V3.sub(m(1), m(0)), V3.sub(m(2), m(0))));
    return { triangle: best.t / 3, normal: n };
  }

  // Turn the model by a screen drag (dx, dy pixels) about the camera's axes; returns the new
  // model-frame up direction (what --up takes).
  rotateBy(dx, dy) {
    const { eye } = this.camera();
    const fwd = V3.unit(V3.sub(this.target, eye));
    const right = V3.unit(V3.cross(fwd, [0, 0, 1]));
    const up = V3.cross(right, fwd);
    const R = M3.mul(M3.axisAngle(up, dx * 0.01), M3.mul(M3.axisAngle(right, dy * 0.01), this.R));
    this.setPose(R, this.scale);
    return this.upVector();
  }

  // The model-frame direction now pointing up: R^T z.
  upVector() {
    return [this.R[6], this.R[7], this.R[8]];
  }

  orbit(dx, dy) {
    this.yaw -= dx * 0.01;
    this.pitch = Math.max(-1.5, Math.min(1.5, this.pitch + dy * 0.01));
    this.dirty = true;
  }

  zoom(f) {
    this.dist = Math.max(1.2, Math.min(20, this.dist * f));
    this.dirty = true;
  }

  // Pixels that are not the background: how tests see the model was drawn.
  // Pixels the model itself paints (the water plane left out, so a model that fails to draw
  // counts none), for the browser test.
  paintedPixels() {
    const gl = this.gl, w = this.canvas.width, h = this.canvas.height;
    this.noWater = true;
    this.draw();
    this.noWater = false;
    const px = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
    let n = 0;
    for (let i = 0; i < px.length; i += 4) {
      if (Math.abs(px[i] - 245) + Math.abs(px[i + 1] - 247) + Math.abs(px[i + 2] - 250) > 12) n++;
    }
    this.draw();
    return n;
  }
}

window.BuoyantView = View;
window.BuoyantM3 = M3;
