// Mimika's head in WebGL2: the model is read once (/model.bin, plugins/web/export.py), each
// frame poses the control nets from a few dozen numbers and the GPU tessellates them with
// the GL renderer's own shaders (served at /shaders.json, converted to GLSL ES 3.00).
"use strict";

const DTYPES = {"<f4": Float32Array, "<u4": Uint32Array, "<u1": Uint8Array, "<i2": Int16Array, "<u2": Uint16Array};

export function parseModel(buffer) {
  const bytes = new Uint8Array(buffer);
  const magic = String.fromCharCode(...bytes.subarray(0, 4));
  if (magic !== "MIMK") throw new Error("not a Mimika model");
  const view = new DataView(buffer);
  const length = view.getUint32(8, true);
  const header = JSON.parse(new TextDecoder().decode(bytes.subarray(12, 12 + length)));
  const base = 12 + length;
  header.array = (spec) => {
    if (!spec) return null;
    if (spec.png) return new Blob([bytes.subarray(base + spec.offset, base + spec.offset + spec.bytes)], {type: "image/png"});
    const type = DTYPES[spec.dtype];
    const count = spec.shape.reduce((a, b) => a * b, 1);
    const stored = new type(buffer, base + spec.offset, count);
    // compact on the wire (plugins/nurbs/gpu.py), as the drawing code reads them here:
    // int16 steps of a scale are floats, uint16 indices are uint32, steps (unsigned, or
    // int16 where they go back) are summed
    if (spec.scale !== undefined) return Float32Array.from(stored, (v) => v * spec.scale);
    if (spec.steps) {
      const out = new Uint32Array(count);
      for (let i = 0, sum = 0; i < count; i++) out[i] = sum += stored[i];
      return out;
    }
    if (spec.dtype === "<u2") return Uint32Array.from(stored);
    return stored;
  };
  return header;
}

// --- matrices (column-major Float32Array, as GLSL reads them) -----------------------------
function rotation(axis, angle) {  // 3x3 row-major, Rodrigues, as plugins/nurbs/shaping.py
  const n = Math.hypot(...axis), [x, y, z] = axis.map((a) => a / n);
  const s = Math.sin(angle), c = 1 - Math.cos(angle);
  const k = [[0, -z, y], [z, 0, -x], [-y, x, 0]];
  const r = [];
  for (let i = 0; i < 3; i++) {
    r.push([]);
    for (let j = 0; j < 3; j++) {
      let kk = 0;
      for (let m = 0; m < 3; m++) kk += k[i][m] * k[m][j];
      r[i].push((i === j ? 1 : 0) + s * k[i][j] + c * kk);
    }
  }
  return r;
}
function mul3(a, b) {
  return a.map((row) => [0, 1, 2].map((j) => row[0] * b[0][j] + row[1] * b[1][j] + row[2] * b[2][j]));
}
function mul4(a, b) {  // column-major 4x4 product a b
  const out = new Float32Array(16);
  for (let c = 0; c < 4; c++) {
    for (let r = 0; r < 4; r++) {
      let sum = 0;
      for (let k = 0; k < 4; k++) sum += a[k * 4 + r] * b[c * 4 + k];
      out[c * 4 + r] = sum;
    }
  }
  return out;
}
function about(r, centre) {  // rotate by r about centre: column-major mat4
  const t = [0, 1, 2].map((i) => centre[i] - (r[i][0] * centre[0] + r[i][1] * centre[1] + r[i][2] * centre[2]));
  return new Float32Array([r[0][0], r[1][0], r[2][0], 0, r[0][1], r[1][1], r[2][1], 0,
    r[0][2], r[1][2], r[2][2], 0, t[0], t[1], t[2], 1]);
}
function lookAt(eye, target) {
  const sub = (a, b) => a.map((v, i) => v - b[i]);
  const norm = (a) => { const l = Math.hypot(...a); return a.map((v) => v / l); };
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const f = norm(sub(target, eye));
  let s = cross(f, [0, 1, 0]);
  if (Math.hypot(...s) < 1e-9) s = cross(f, [0, 0, -1]);
  s = norm(s);
  const u = cross(s, f);
  return new Float32Array([s[0], u[0], -f[0], 0, s[1], u[1], -f[1], 0, s[2], u[2], -f[2], 0,
    -dot(s, eye), -dot(u, eye), dot(f, eye), 1]);
}
export function viewMatrix(camera) {
  const yaw = camera.yaw * Math.PI / 180, pitch = camera.pitch * Math.PI / 180;
  const t = camera.target;
  const eye = [t[0] + camera.distance * Math.sin(yaw) * Math.cos(pitch),
    t[1] + camera.distance * Math.sin(pitch), t[2] + camera.distance * Math.cos(yaw) * Math.cos(pitch)];
  return lookAt(eye, t);
}
export function projection(camera, aspect) {
  const f = 1 / Math.tan(camera.fov * Math.PI / 360), n = camera.near, fa = camera.far;
  return new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (fa + n) / (n - fa), -1,
    0, 0, 2 * fa * n / (n - fa), 0]);
}

// --- the head --------------------------------------------------------------------------
const PROGRAMS = new WeakMap();  // per GL context, its compiled programs by their source
const DRAW_INPUTS = ["in_position", "in_normal", "in_uv", "in_occlusion"];  // plugins/gl's vertex inputs
// (every draw sets every uniform it reads, so faces on one context can share them)

export class Face {
  constructor(gl, model, shaders) {
    this.gl = gl;
    this.model = model;
    this.made = [];  // [kind, object] of every GL object it makes (programs are shared), for dispose()
    this.view = model.view;
    if (!gl.getExtension("EXT_color_buffer_float")) { /* not needed: float textures are only read */ }
    // NURBS parts are tessellated once a frame by transform feedback (one evaluation per
    // vertex), then every part is drawn as plugins/gl's scene draws it: its vertex shader,
    // and its plain, trimming or cornea (eyeballs) fragment shader
    this.tessellate = this.program(shaders.tessellate_vertex, shaders.tessellate_fragment, ["tf_position", "tf_normal"]);
    this.drawPrograms = {
      surface: this.program(shaders.surface_vertex, shaders.fragment),
      trimmed: this.program(shaders.surface_vertex, shaders.trimmed_fragment),
      eye: this.program(shaders.surface_vertex, shaders.eye_fragment),
      tooth: this.program(shaders.surface_vertex, shaders.tooth_fragment),
      strands: this.program(shaders.surface_vertex, shaders.strands_fragment),
    };
    this.programs = Object.values(this.drawPrograms);
    this.slots = model.frame;
    this.skinBase = model.array(model.skin_base);
    this.skin = new Float32Array(this.skinBase.length);
    this.targets = model.targets.map((t) => ({
      name: t.name, index: model.array(t.index), delta: model.array(t.delta),
      meshes: Object.fromEntries(Object.entries(t.meshes || {}).map(([k, v]) => [k, {index: model.array(v.index), delta: model.array(v.delta)}])),
    }));
    this.parts = [];
    this.ready = Promise.all(model.parts.map((p, order) => this.part(p, order)));
    this.values = new Float32Array(this.slots.length);
  }

  own(kind, object) { this.made.push([kind, object]); return object; }

  dispose() {  // its GL objects, once another face has replaced it (another look)
    for (const [kind, object] of this.made) this.gl[`delete${kind}`](object);
    this.made = [];
  }

  program(vs, fs, varyings) {  // compiled once per GL context: another look's face reuses them
    const gl = this.gl;
    let programs = PROGRAMS.get(gl);
    if (!programs) PROGRAMS.set(gl, (programs = new Map()));
    const key = [vs, fs, varyings || ""].join("\u0000");
    if (programs.has(key)) return programs.get(key);
    const compile = (type, source) => {
      const shader = gl.createShader(type);
      gl.shaderSource(shader, source);
      gl.compileShader(shader);
      if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) throw new Error("shader: " + gl.getShaderInfoLog(shader));
      return shader;
    };
    const program = gl.createProgram();
    const shaders = [compile(gl.VERTEX_SHADER, vs), compile(gl.FRAGMENT_SHADER, fs)];
    for (const shader of shaders) gl.attachShader(program, shader);
    if (varyings) gl.transformFeedbackVaryings(program, varyings, gl.INTERLEAVED_ATTRIBS);
    // one place for each vertex input in every drawing program, so that a part's one vertex
    // array serves the plain program (its triangles off a cut) and the discarding one
    DRAW_INPUTS.forEach((name, location) => gl.bindAttribLocation(program, location, name));
    gl.linkProgram(program);
    for (const shader of shaders) gl.deleteShader(shader);  // freed with the program
    if (!gl.getProgramParameter(program, gl.LINK_STATUS)) throw new Error("link: " + gl.getProgramInfoLog(program));
    program.uniforms = {};
    for (let i = 0; i < gl.getProgramParameter(program, gl.ACTIVE_UNIFORMS); i++) {
      const name = gl.getActiveUniform(program, i).name;
      program.uniforms[name] = gl.getUniformLocation(program, name);
    }
    programs.set(key, program);
    return program;
  }

  floatTexture(data, width, height) {
    const gl = this.gl, texture = this.own("Texture", gl.createTexture());
    gl.bindTexture(gl.TEXTURE_2D, texture);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA32F, width, height, 0, gl.RGBA, gl.FLOAT, data);
    for (const p of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) gl.texParameteri(gl.TEXTURE_2D, p, gl.NEAREST);
    return texture;
  }

  basisTexture(array, shape) {  // (rows, K, 3) -> K wide, rows high, RGBA
    const [rows, k] = shape, data = new Float32Array(rows * k * 4);
    for (let i = 0; i < rows * k; i++) for (let c = 0; c < 3; c++) data[i * 4 + c] = array[i * 3 + c];
    return this.floatTexture(data, k, rows);
  }

  async part(p, order) {
    const gl = this.gl, model = this.model;
    const part = {spec: p, name: p.name, kind: p.kind, transform: p.transform, order};
    part.vao = this.own("VertexArray", gl.createVertexArray());
    gl.bindVertexArray(part.vao);
    const attribute = (program, name, data, size) => {
      const location = gl.getAttribLocation(program, name);
      if (location < 0) return null;
      const buffer = this.own("Buffer", gl.createBuffer());
      gl.bindBuffer(gl.ARRAY_BUFFER, buffer);
      gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
      gl.enableVertexAttribArray(location);
      gl.vertexAttribPointer(location, size, gl.FLOAT, false, 0, 0);
      return buffer;
    };
    if (p.texture) {
      const image = await createImageBitmap(model.array(p.texture), {premultiplyAlpha: "none", colorSpaceConversion: "none", imageOrientation: "flipY"});
      part.texture = this.own("Texture", gl.createTexture());
      gl.bindTexture(gl.TEXTURE_2D, part.texture);
      gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
      const format = p.channels === 4 ? gl.RGBA : gl.RGB;
      gl.texImage2D(gl.TEXTURE_2D, 0, p.channels === 4 ? gl.RGBA8 : gl.RGB8, format, gl.UNSIGNED_BYTE, image);
      gl.generateMipmap(gl.TEXTURE_2D);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR_MIPMAP_NEAREST);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
      gl.bindVertexArray(part.vao);
    }
    part.trimmed = p.channels === 4;
    part.shell = Boolean(p.shell);  // hair: drawn before the scalp it hides
    part.strands = Boolean(p.strands);  // the lashes, the hairline: short of full coverage blended last, writing no depth
    part.twoSided = Boolean(p.two_sided);  // a long style's curtain, the collar: their insides show
    part.cards = Boolean(p.cards);  // the lash cards: lit without the rim light
    part.program = part.strands ? this.drawPrograms.strands : this.drawPrograms[p.shader] || this.drawPrograms.surface;
    // the triangles off a cut (a trimmed part's away from its openings, a strands part's at
    // full coverage) are drawn with the plain program, whose depth is tested before shading
    part.wholeProgram = part.trimmed ? this.drawPrograms.surface : part.program;
    if (p.kind === "mesh") {
      part.base = model.array(p.positions);
      part.positions = new Float32Array(part.base);
      part.positionBuffer = attribute(part.program, "in_position", part.positions, 3);
      attribute(part.program, "in_normal", model.array(p.normals), 3);
      if (p.uv) attribute(part.program, "in_uv", model.array(p.uv), 2);  // a textured mesh (the lashes)
      else {
        const uv = gl.getAttribLocation(part.program, "in_uv");
        if (uv >= 0) gl.vertexAttrib2f(uv, 0, 0);
      }
      this.occlusion(part, p, part.base.length / 3, attribute);
      this.indices(part, this.opaqueFirst(part, p, model.array(p.indices)));
      this.parts.push(part);
      return;
    }
    const [nu, nv] = p.grid, [n, m] = p.net_shape;
    part.grid = p.grid;
    part.netShape = p.net_shape;
    if (p.net_weights) {  // a skin part: its points are its slice of the skin vector
      part.weights = model.array(p.net_weights);
      part.baseNet = new Float32Array(n * m * 4);
      for (let i = 0, off = p.skin_offset * 3; i < n * m; i++) {
        const w = part.weights[i];
        for (let c = 0; c < 3; c++) part.baseNet[i * 4 + c] = this.skinBase[off + i * 3 + c] * w;
        part.baseNet[i * 4 + 3] = w;
      }
    } else {
      part.baseNet = model.array(p.net);
      part.weights = new Float32Array(n * m);
      for (let i = 0; i < n * m; i++) part.weights[i] = part.baseNet[i * 4 + 3];
    }
    part.netData = new Float32Array(part.baseNet);
    part.net = this.floatTexture(part.netData, m, n);
    part.basisU = this.basisTexture(model.array(p.basis_u), p.basis_u.shape);
    part.basisV = this.basisTexture(model.array(p.basis_v), p.basis_v.shape);
    part.ku = p.basis_u.shape[1];
    part.kv = p.basis_v.shape[1];
    const full = nu * nv, grid = new Float32Array(full * 4);
    for (let i = 0; i < nu; i++) {
      for (let j = 0; j < nv; j++) {
        const row = p.closed_u && i === nu - 1 ? 0 : i, v = (i * nv + j) * 4;
        grid[v] = grid[v + 2] = row;
        grid[v + 1] = grid[v + 3] = j;
      }
    }
    if (p.normal_from) {
      const pairs = model.array(p.normal_from);
      for (let k = 0; k < pairs.length; k += 2) {
        const dst = pairs[k], src = pairs[k + 1];
        grid[dst * 4 + 2] = grid[src * 4];
        grid[dst * 4 + 3] = grid[src * 4 + 1];
      }
    }
    let indices;
    if (p.kept) {
      const bits = model.array(p.kept), list = [];
      for (let i = 0; i < nu - 1; i++) for (let j = 0; j < nv - 1; j++) {
        const a = i * nv + j, cell = (i * (nv - 1) + j) * 2;
        if (bits[cell >> 3] >> (cell & 7) & 1) list.push(a, a + nv, a + nv + 1);
        if (bits[(cell + 1) >> 3] >> ((cell + 1) & 7) & 1) list.push(a, a + nv + 1, a + 1);
      }
      indices = new Uint32Array(list);
    } else indices = model.array(p.indices);
    indices = this.opaqueFirst(part, p, indices);
    // only the grid vertices the triangles use are evaluated (an adaptive part draws a
    // fraction of its grid): `used` lists them, and the triangles are renumbered into it
    const used = this.usedVertices(indices, full), count = used.length;
    const gather = (array, size) => {
      const out = new Float32Array(count * size);
      used.forEach((v, k) => { for (let c = 0; c < size; c++) out[k * size + c] = array[v * size + c]; });
      return out;
    };
    // the tessellation pass reads the grid and weld attributes and writes position and normal
    // into part.vertices, which the draw pass reads as plugins/gl's in_position and in_normal
    part.tessellation = this.own("VertexArray", gl.createVertexArray());
    gl.bindVertexArray(part.tessellation);
    attribute(this.tessellate, "a_grid", gather(grid, 4), 4);
    part.count = count;
    part.vertices = this.own("Buffer", gl.createBuffer());
    gl.bindBuffer(gl.ARRAY_BUFFER, part.vertices);
    gl.bufferData(gl.ARRAY_BUFFER, count * 24, gl.DYNAMIC_COPY);
    part.feedback = this.own("TransformFeedback", gl.createTransformFeedback());
    gl.bindVertexArray(part.vao);
    gl.bindBuffer(gl.ARRAY_BUFFER, part.vertices);
    for (const [name, offset] of [["in_position", 0], ["in_normal", 12]]) {
      const location = gl.getAttribLocation(part.program, name);
      if (location < 0) continue;
      gl.enableVertexAttribArray(location);
      gl.vertexAttribPointer(location, 3, gl.FLOAT, false, 24, offset);
    }
    let uv = p.uv ? model.array(p.uv) : null;
    if (!uv) {
      uv = new Float32Array(full * 2);
      for (let i = 0; i < nu; i++) for (let j = 0; j < nv; j++) {
        uv[(i * nv + j) * 2] = i / (nu - 1);
        uv[(i * nv + j) * 2 + 1] = j / (nv - 1);
      }
    }
    attribute(part.program, "in_uv", gather(uv, 2), 2);
    const weld = new Float32Array(full * 2).fill(-1);  // (row in the weld table, weight)
    if (p.weld) {
      const w = p.weld, rows = model.array(w.vertex), weight = model.array(w.weight);
      const index = model.array(w.index), basis = model.array(w.basis), k = rows.length;
      rows.forEach((row, r) => { weld[row * 2] = r; weld[row * 2 + 1] = weight[r]; });
      const table = new Float32Array(k * 16 * 4);  // per row 16 texels: (flat index, N, N_u, N_v)
      for (let r = 0; r < k; r++) for (let c = 0; c < 16; c++) {
        const t = (r * 16 + c) * 4;
        table[t] = index[r * 16 + c];
        for (let d = 0; d < 3; d++) table[t + 1 + d] = basis[(d * k + r) * 16 + c];
      }
      part.weld = {table: this.floatTexture(table, 16, k), other: w.other, sign: w.sign};
    }
    gl.bindVertexArray(part.tessellation);
    attribute(this.tessellate, "a_weld", gather(weld, 2), 2);
    gl.bindVertexArray(part.vao);
    this.occlusion(part, p, full, attribute, (values) => gather(values, 1));
    this.indices(part, indices);
    if (p.transform && p.transform.type === "lid") {
      const table = p.transform, lid = p.lid_table;
      part.lid = {first: lid.first, step: lid.step, nets: model.array(lid.nets), count: lid.nets.shape[0], slot: table.slot};
    }
    // a net that no frame changes (the eyes, turned only by the gaze; the classic head's lower
    // teeth, by the jaw) is tessellated once, at rest, and its turn is drawn with the head's
    part.fixedNet = p.skin_offset === undefined && !part.lid && !part.weld;
    this.parts.push(part);
  }

  occlusion(part, p, count, attribute, select = (values) => values) {  // the GL renderers' baked occlusion, 0..1 per vertex
    const values = new Float32Array(count);
    if (p.occlusion) this.model.array(p.occlusion).forEach((v, i) => { values[i] = v / 255; });
    attribute(part.program, "in_occlusion", select(values), 1);
  }

  usedVertices(indices, count) {  // the vertices the triangles use, ascending; renumbers `indices` in place
    const slot = new Int32Array(count).fill(-1), used = [];
    for (const v of indices) if (slot[v] < 0) slot[v] = 1;
    for (let v = 0; v < count; v++) if (slot[v] > 0) { slot[v] = used.length; used.push(v); }
    for (let k = 0; k < indices.length; k++) indices[k] = slot[indices[k]];
    return used;
  }

  // a part's triangles in the order it draws them: those off a cut first (`wholeCount`, the
  // plain program), then a trimmed part's near a cut (p.edge: a bit each; the discarding
  // program) or a strands part's short of full coverage (p.blended; blended, last). Without
  // the bits every triangle of a strands part is blended. `opaqueCount`: the indices drawn
  // opaque, whole or near a cut
  opaqueFirst(part, p, indices) {
    part.opaqueCount = part.wholeCount = part.strands ? 0 : indices.length;
    const flagged = part.strands ? p.blended : part.trimmed ? p.edge : null;
    if (!flagged) {  // a trimmed part without its bits: every triangle through the discarding shader
      if (part.trimmed) part.wholeCount = 0;
      return indices;
    }
    const bits = this.model.array(flagged), whole = [], rest = [];
    for (let t = 0; t < indices.length / 3; t++) {
      const into = bits[t >> 3] >> (t & 7) & 1 ? rest : whole;
      into.push(indices[3 * t], indices[3 * t + 1], indices[3 * t + 2]);
    }
    part.wholeCount = whole.length;
    part.opaqueCount = part.strands ? whole.length : indices.length;
    return new Uint32Array([...whole, ...rest]);
  }

  indices(part, indices) {
    const gl = this.gl;
    gl.bindVertexArray(part.vao);
    part.indexBuffer = this.own("Buffer", gl.createBuffer());
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, part.indexBuffer);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, indices, gl.STATIC_DRAW);
    part.indexCount = indices.length;
    gl.bindVertexArray(null);
  }

  // --- posing: the frame's numbers -> nets, meshes, turns (frames.py says what each is) ---
  pose(values) {
    const gl = this.gl, slot = (name) => values[this.slots.indexOf(name)];
    const threshold = this.model.threshold;
    const skin = this.skin;
    skin.set(this.skinBase);
    const nt = this.targets.length;
    for (let k = 0; k < nt; k++) {
      const w = values[k];
      if (!(Math.abs(w) > threshold) || (threshold > 0 && w <= threshold)) continue;
      const t = this.targets[k], index = t.index, delta = t.delta;
      for (let q = 0; q < index.length; q++) {
        const p = index[q] * 3, d = q * 3;
        skin[p] += w * delta[d]; skin[p + 1] += w * delta[d + 1]; skin[p + 2] += w * delta[d + 2];
      }
    }
    const jaw = slot("jaw");
    for (const part of this.parts) {
      const spec = part.spec;
      part.matrix = null;
      if (part.kind === "mesh") {
        part.positions.set(part.base);
        for (let k = 0; k < nt; k++) {
          const w = values[k], moved = this.targets[k].meshes[part.name];
          if (!moved || !(w > threshold)) continue;
          for (let q = 0; q < moved.index.length; q++) {
            const p = moved.index[q] * 3, d = q * 3;
            for (let c = 0; c < 3; c++) part.positions[p + c] += w * moved.delta[d + c];
          }
        }
        gl.bindBuffer(gl.ARRAY_BUFFER, part.positionBuffer);
        gl.bufferSubData(gl.ARRAY_BUFFER, 0, part.positions);
        continue;
      }
      if (spec.skin_offset !== undefined) {
        const [n, m] = part.netShape, off = spec.skin_offset * 3, data = part.netData, w = part.weights;
        for (let i = 0; i < n * m; i++) {
          data[i * 4] = skin[off + i * 3] * w[i];
          data[i * 4 + 1] = skin[off + i * 3 + 1] * w[i];
          data[i * 4 + 2] = skin[off + i * 3 + 2] * w[i];
        }
        this.upload(part);
      } else if (part.lid) {
        const lid = part.lid, angle = values[lid.slot];
        let x = (angle - lid.first) / lid.step;
        x = Math.min(Math.max(x, 0), lid.count - 1);
        const a = Math.min(Math.floor(x), lid.count - 2), f = x - a, size = part.netData.length;
        for (let i = 0; i < size; i++) part.netData[i] = lid.nets[a * size + i] * (1 - f) + lid.nets[(a + 1) * size + i] * f;
        this.upload(part);
      }
      const t = part.transform;
      const gx = t && t.type === "eye" ? values[t.slot] : 0, gy = t && t.type === "eye" ? values[t.slot + 1] : 0;
      if (t && t.type === "eye" && (gx !== 0 || gy !== 0)) {
        part.matrix = about(mul3(rotation([0, 1, 0], gx), rotation([1, 0, 0], -gy)), t.centre);
      } else if (t && t.type === "jaw" && jaw !== 0) {
        part.matrix = about(rotation([1, 0, 0], jaw * Math.PI / 180), t.hinge);
      }
    }
    const r = mul3(mul3(rotation([0, 1, 0], slot("head_yaw")), rotation([1, 0, 0], -slot("head_pitch"))),
      rotation([0, 0, 1], slot("head_roll")));
    this.headMatrix = about(r, this.model.pivot);
    this.tessellateAll();
  }

  tessellateAll() {  // every NURBS part's vertices for its posed net, on the GPU
    const gl = this.gl, program = this.tessellate, u = program.uniforms;
    const identity = new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);
    gl.useProgram(program);
    gl.enable(gl.RASTERIZER_DISCARD);
    for (const part of this.parts) {
      if (!part.net || ((part.kind === "static" || part.fixedNet) && part.tessellated)) continue;  // hair, bust, eyes: once
      part.tessellated = true;
      const units = [[part.net, "u_net", 1], [part.basisU, "u_basis_u", 2], [part.basisV, "u_basis_v", 3]];
      if (part.weld) {
        const other = this.parts.find((q) => q.spec === this.model.parts[part.weld.other]);
        units.push([part.weld.table, "u_weld", 4], [other.net, "u_weld_net", 5]);
        gl.uniform1i(u.u_weld_m, other.netShape[1]);
        gl.uniform1f(u.u_weld_sign, part.weld.sign);
      } else {  // no seam here (a_weld.x is -1): the samplers still name units of their type
        gl.uniform1i(u.u_weld, 1);
        gl.uniform1i(u.u_weld_net, 1);
      }
      for (const [texture, name, unit] of units) {
        gl.activeTexture(gl.TEXTURE0 + unit);
        gl.bindTexture(gl.TEXTURE_2D, texture);
        gl.uniform1i(u[name], unit);
      }
      gl.uniform1i(u.u_ku, part.ku);
      gl.uniform1i(u.u_kv, part.kv);
      gl.uniformMatrix4fv(u.u_part, false, (!part.fixedNet && part.matrix) || identity);
      gl.bindVertexArray(part.tessellation);
      gl.bindTransformFeedback(gl.TRANSFORM_FEEDBACK, part.feedback);
      gl.bindBufferBase(gl.TRANSFORM_FEEDBACK_BUFFER, 0, part.vertices);
      gl.beginTransformFeedback(gl.POINTS);
      gl.drawArrays(gl.POINTS, 0, part.count);
      gl.endTransformFeedback();
      gl.bindBufferBase(gl.TRANSFORM_FEEDBACK_BUFFER, 0, null);
      gl.bindTransformFeedback(gl.TRANSFORM_FEEDBACK, null);
    }
    gl.disable(gl.RASTERIZER_DISCARD);
    gl.bindVertexArray(null);
  }

  upload(part) {
    const gl = this.gl, [n, m] = part.netShape;
    gl.bindTexture(gl.TEXTURE_2D, part.net);
    gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, m, n, gl.RGBA, gl.FLOAT, part.netData);
  }

  setOrbit(orbit) { this.orbit = orbit; }  // {yaw, pitch (degrees, added), zoom (2: twice as close), lift (m)}

  orbited(camera) {
    const o = this.orbit;
    if (!o) return camera;
    const [x, y, z] = camera.target;
    return {...camera, yaw: camera.yaw + o.yaw, pitch: Math.max(-80, Math.min(80, camera.pitch + o.pitch)),
      distance: camera.distance / Math.max(0.2, Math.min(5, o.zoom)),
      target: [x, y + Math.max(-0.5, Math.min(0.5, o.lift || 0)), z]};
  }

  draw(width, height) {
    const gl = this.gl, view = this.view, lights = view.lights;
    gl.viewport(0, 0, width, height);
    const [r, g, b] = view.background;
    gl.clearColor(r, g, b, 1);
    gl.clearDepth(1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.frontFace(gl.CCW);
    if (view.cull_back_faces) gl.enable(gl.CULL_FACE); else gl.disable(gl.CULL_FACE);
    const camera = this.orbited(view.camera);
    const viewM = viewMatrix(camera), proj = projection(camera, width / height);
    const identity = new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);
    for (const program of this.programs) {
      gl.useProgram(program);
      const u = program.uniforms;
      gl.uniformMatrix4fv(u.u_view, false, viewM);
      gl.uniformMatrix4fv(u.u_proj, false, proj);
      gl.uniformMatrix4fv(u.u_model, false, this.headMatrix || identity);
      for (const [name, value] of Object.entries(lights)) {
        if (u[name] === undefined) continue;
        if (Array.isArray(value)) gl.uniform3fv(u[name], value); else gl.uniform1f(u[name], value);
      }
    }
    // every part's triangles off a cut first (the plain program, which neither reads the
    // trimming alpha nor discards: a software rasterizer shades its pixels for half the cost
    // of the discarding one's, after their depth test), then those near a cut, then the
    // insides of two-sided parts (back faces, lit from the inside), then the strands short of
    // full coverage blended over everything (an inside before its outside), as the GL scene
    // does; shells before what they cover, the rest in the model's order. A draw: [part,
    // first index, index count, program, blended, inside]
    const order = (a, b) => b.shell - a.shell || a.order - b.order;
    const solid = this.parts.filter((p) => p.opaqueCount).sort(order);
    const whole = (inside) => (p) => [p, 0, p.wholeCount, p.wholeProgram, false, inside];
    const edge = (inside) => (p) => [p, p.wholeCount, p.opaqueCount - p.wholeCount, p.program, false, inside];
    const thin = this.parts.filter((p) => p.indexCount > p.opaqueCount).sort(order);
    const blend = (inside) => (p) => [p, p.opaqueCount, p.indexCount - p.opaqueCount, p.program, true, inside];
    const insides = (parts) => (view.cull_back_faces ? parts.filter((p) => p.twoSided) : []);
    const draws = [
      ...solid.map(whole(false)),
      ...solid.map(edge(false)),
      ...insides(solid).flatMap((p) => [whole(true)(p), edge(true)(p)]),
      ...thin.flatMap((p) => [...insides([p]).map(blend(true)), blend(false)(p)]),
    ].filter(([, , count]) => count > 0);
    for (const [part, first, count, program, blended, inside] of draws) {
      if (blended) {
        gl.enable(gl.BLEND);
        gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
        gl.depthMask(false);
      }
      gl.cullFace(inside ? gl.FRONT : gl.BACK);
      const u = program.uniforms;
      gl.useProgram(program);
      gl.bindVertexArray(part.vao);
      gl.uniform1f(u.u_inside, inside ? 1 : 0);
      gl.uniform1f(u.u_cards, part.cards ? 1 : 0);
      gl.uniform1f(u.u_specular, part.spec.specular);
      gl.uniform1f(u.u_shininess, part.spec.shininess);
      gl.uniform3fv(u.u_color, part.spec.color);
      // the bust stays still while the head sways and turns on it
      const still = part.transform && part.transform.type === "body";
      const head = this.headMatrix || identity;
      const turned = part.fixedNet && part.matrix ? mul4(head, part.matrix) : head;
      gl.uniformMatrix4fv(u.u_model, false, still ? identity : turned);
      if (part.texture) {
        gl.activeTexture(gl.TEXTURE0);
        gl.bindTexture(gl.TEXTURE_2D, part.texture);
        gl.uniform1i(u.u_texture, 0);
        gl.uniform1i(u.u_textured, 1);
      } else {
        gl.uniform1i(u.u_textured, 0);
        gl.uniform1i(u.u_texture, 0);
      }
      gl.drawElements(gl.TRIANGLES, count, gl.UNSIGNED_INT, 4 * first);
    }
    gl.disable(gl.BLEND);
    gl.depthMask(true);
    gl.cullFace(gl.BACK);
    gl.bindVertexArray(null);
  }

  // uniforms the GL shaders declare that this page does not set (a change in plugins/gl)
  missingUniforms() {
    const known = new Set(["u_view", "u_proj", "u_model", "u_specular", "u_shininess", "u_color", "u_texture",
      "u_textured", "u_inside", "u_cards", "u_net", "u_basis_u", "u_basis_v", "u_ku", "u_kv", "u_part", "u_weld", "u_weld_net",
      "u_weld_m", "u_weld_sign", ...Object.keys(this.view.lights)]);
    const all = [...this.programs, this.tessellate].flatMap((p) => Object.keys(p.uniforms));
    return [...new Set(all)].filter((n) => !known.has(n));
  }
}
