// The viewer's page: decodes the server's frames (crates/radiosity-viewer/src/protocol.rs),
// draws the mesh with three.js (vertex colours = exposed radiance B/π), and sends commands.
// `window.viewer` is the hook the browser check (scripts/check-viewer.mjs) drives.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

// The filmic tone curve of the CLI (`filmic` in render/image.rs), applied per pixel: three.js's
// custom tone mapping runs in every fragment shader, after the interpolation of vertex colours.
const CUSTOM = 'vec3 CustomToneMapping( vec3 color ) { return color; }';
const FILMIC = 'vec3 CustomToneMapping( vec3 color ) { color = max( color, vec3( 0.0 ) ); '
  + 'return saturate( ( color * ( 2.51 * color + 0.03 ) ) / ( color * ( 2.43 * color + 0.59 ) + 0.14 ) ); }';
const filmicPerPixel = THREE.ShaderChunk.tonemapping_pars_fragment.includes(CUSTOM);
THREE.ShaderChunk.tonemapping_pars_fragment = THREE.ShaderChunk.tonemapping_pars_fragment.replace(CUSTOM, FILMIC);

const $ = (id) => document.getElementById(id);
const view = $('view');
const renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
renderer.setClearColor(0x000000, 1);
view.appendChild(renderer.domElement);
const scene3 = new THREE.Scene();
const camera = new THREE.PerspectiveCamera(45, 1, 0.01, 1000);
const controls = new OrbitControls(camera, renderer.domElement);
let fixedSize = null;

const state = {
  hello: null, mesh: null, live: null, groups: [], weights: [], updates: 0, iteration: 0,
  status: 'connecting', errors: [], recolourMs: 0, lastPick: null, history: [], rendered: null, lastElement: null,
};
let meshObject = null, wireObject = null, colours = null, bounds = null;
// Drawn only when something changed (a software GL draws a large mesh slowly).
let dirty = true, ackAfterDraw = false;
controls.addEventListener('change', () => { dirty = true; });

// ---- the connection ----
const token = new URLSearchParams(location.search).get('token');
const ws = new WebSocket(`${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/ws${token ? `?token=${token}` : ''}`);
ws.binaryType = 'arraybuffer';
const send = (cmd) => ws.readyState === 1 && ws.send(JSON.stringify(cmd));
let pendingElement = null;
ws.onmessage = (m) => {
  if (typeof m.data === 'string') onText(JSON.parse(m.data));
  else onBinary(m.data);
};
ws.onclose = () => setStatus('disconnected');

function onText(msg) {
  switch (msg.type) {
    case 'hello': onHello(msg); break;
    case 'progress':
      state.iteration = msg.iteration; state.status = msg.status;
      state.history.push([msg.seconds, msg.unshot]);
      if (state.history.length > 2000) state.history.splice(0, state.history.length - 2000);
      drawChart();
      setStatus(`${msg.status}: iteration ${msg.iteration}, unshot ${(100 * msg.unshot).toFixed(3)} %, ` +
        `${msg.seconds.toFixed(1)} s\nupdate ${(msg.update_bytes / 1024).toFixed(0)} KiB, built in ${msg.update_ms.toFixed(1)} ms, ` +
        `shown in ${state.recolourMs.toFixed(1)} ms, every ≥ ${msg.interval_ms.toFixed(0)} ms`);
      break;
    case 'status': setStatus(msg.text); break;
    case 'edited': onEdited(msg); break;
    case 'element': state.lastElement = msg; if (pendingElement) { pendingElement(msg); pendingElement = null; } break;
    case 'rendered': $('render-info').textContent = `${msg.mode}, ${msg.seconds.toFixed(2)} s`; break;
    case 'error':
      state.errors.push(msg.text);
      setStatus(msg.text, true);
      break;
  }
}

function setStatus(text, error = false) {
  const s = $('status');
  s.textContent = text;
  s.className = error ? 'error' : '';
}

function onHello(h) {
  state.hello = h;
  state.groups = [];
  $('scene-name').textContent = `${h.scene}: ${h.elements} elements`;
  document.querySelectorAll('.unit-what').forEach((e) => { e.textContent = h.photometric ? 'illuminance (lx)' : 'irradiance (W/m²)'; });
  fill($('solver'), h.solvers, h.settings.solver);
  fill($('meshing'), h.meshings, h.settings.meshing);
  fill($('render-mode'), h.render_modes.filter((m) => m !== 'whitted'), 'radiosity');
  $('element-size').value = h.settings.element_size;
  $('shading').value = h.settings.shading === 'flat' ? 'flat' : 'gouraud';
  const cams = $('cameras');
  cams.replaceChildren();
  h.cameras.forEach((c) => {
    const b = document.createElement('button');
    b.textContent = c.name;
    b.onclick = () => setCamera(c.name);
    cams.appendChild(b);
  });
  const lights = $('lights');
  if (!h.groups) lights.textContent = h.relight_unavailable || 'no light groups';
  else {
    lights.replaceChildren();
    state.weights = h.groups.map(() => 1);
    h.groups.forEach((g, k) => {
      const l = document.createElement('label');
      l.innerHTML = `<input type="range" min="0" max="2" step="0.01" value="1" data-k="${k}"> <span>1.00</span> ${g.kind} ${escapeHtml(g.name)}`;
      const input = l.querySelector('input');
      input.disabled = true;
      input.oninput = () => setWeight(k, Number(input.value));
      lights.appendChild(l);
    });
  }
  state.history = [];
  fill($('material'), h.materials.map((m) => m.name), h.materials[0] && h.materials[0].name);
  showMaterial();
}

// ---- materials: a change of ρ is solved on from the current solution by the server ----
function showMaterial() {
  const m = state.hello.materials.find((x) => x.name === $('material').value);
  document.querySelectorAll('input.rho').forEach((i) => {
    i.disabled = !m;
    if (m) { i.value = m.reflectance[i.dataset.c]; i.nextElementSibling.textContent = Number(i.value).toFixed(2); }
  });
}
$('material').onchange = showMaterial;
document.querySelectorAll('input.rho').forEach((i) => {
  i.oninput = () => { i.nextElementSibling.textContent = Number(i.value).toFixed(2); };
  i.onchange = () => setReflectance($('material').value, [...document.querySelectorAll('input.rho')].map((x) => Number(x.value)));
});
function setReflectance(material, reflectance) {
  send({ cmd: 'reflectance', material, reflectance });
}
function onEdited(msg) {
  const m = state.hello.materials.find((x) => x.name === msg.material);
  if (m) m.reflectance = msg.reflectance;
  state.edits = (state.edits || 0) + 1;
  // The light groups were solved with the old ρ: new ones come once the solve converges.
  state.groups = [];
  document.querySelectorAll('#lights input').forEach((i) => { i.disabled = true; });
  $('material-info').textContent = `${msg.material}: ρ ${msg.reflectance.map((x) => x.toFixed(2)).join(', ')} on ${msg.elements} elements; solving on from iteration ${state.iteration}`;
  if (m && $('material').value === m.name) showMaterial();
}

function fill(select, names, current) {
  select.replaceChildren(...names.map((n) => new Option(n, n, false, n === current)));
}

function escapeHtml(s) {
  return s.replace(/[&<>"']/g, (c) => `&#${c.charCodeAt(0)};`);
}

function onBinary(buf) {
  const tag = String.fromCharCode(...new Uint8Array(buf, 0, 4));
  const u = (i) => new DataView(buf).getUint32(4 + 4 * i, true);
  if (tag === 'MESH') {
    const [nv, nt, ne, nedges] = [u(0), u(1), u(2), u(3)];
    let o = 20;
    const take = (T, n) => { const a = new T(buf, o, n); o += 4 * n; return a; };
    state.mesh = {
      nv, nt, ne, pos: take(Float32Array, nv * 3), tris: take(Uint32Array, nt * 3), triEl: take(Uint32Array, nt),
      rhoV: take(Float32Array, nv * 3), area: take(Float32Array, ne), rhoE: take(Float32Array, ne * 3),
      edges: take(Uint32Array, nedges * 2),
    };
    state.live = null;
    state.meshFrames = (state.meshFrames || 0) + 1;
    buildMesh();
  } else if (tag === 'RAD0' || tag === 'GRP0') {
    const values = decodeValues(buf);
    if (!state.mesh || values.nv !== state.mesh.nv || values.ne !== state.mesh.ne) return;
    if (tag === 'RAD0') { state.live = values; state.updates++; ackAfterDraw = true; } else {
      state.groups[values.index] = values;
      const loaded = state.hello.groups && state.groups.filter(Boolean).length === state.hello.groups.length;
      document.querySelectorAll('#lights input').forEach((i) => { i.disabled = !loaded; });
    }
    scheduleRecolour();
  } else if (tag === 'RHO0') {
    const [nv, ne] = [u(0), u(1)];
    if (!state.mesh || nv !== state.mesh.nv || ne !== state.mesh.ne) return;
    state.mesh.rhoV = new Float32Array(buf, 12, nv * 3);
    state.mesh.rhoE = new Float32Array(buf, 12 + 12 * nv, ne * 3);
    scheduleRecolour();
  } else if (tag === 'IMG0') {
    const url = URL.createObjectURL(new Blob([new Uint8Array(buf, 8)], { type: 'image/png' }));
    const img = $('rendered').querySelector('img');
    img.style.width = `${renderer.getSize(new THREE.Vector2()).x}px`; // a preview shows enlarged
    img.onload = () => { state.rendered = { id: u(0), width: img.naturalWidth, height: img.naturalHeight }; };
    img.src = url;
    $('rendered').style.display = 'block';
  }
}

function decodeValues(buf) {
  const dv = new DataView(buf);
  const [index, nv, ne] = [dv.getUint32(4, true), dv.getUint32(8, true), dv.getUint32(12, true)];
  const ambient = [dv.getFloat32(16, true), dv.getFloat32(20, true), dv.getFloat32(24, true)];
  let o = 28;
  const take = (n) => { const a = new Float32Array(buf, o, n); o += 4 * n; return a; };
  return { index, nv, ne, ambient, vb: take(nv * 3), eb: take(ne * 3), h: take(ne) };
}

// ---- the scene ----
function buildMesh() {
  const m = state.mesh;
  if (meshObject) { scene3.remove(meshObject, wireObject); meshObject.geometry.dispose(); wireObject.geometry.dispose(); }
  const positions = new Float32Array(m.nt * 9);
  for (let t = 0; t < m.nt; t++) {
    for (let k = 0; k < 3; k++) {
      const v = m.tris[3 * t + k];
      positions.set(m.pos.subarray(3 * v, 3 * v + 3), 9 * t + 3 * k);
    }
  }
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(positions, 3));
  colours = new THREE.BufferAttribute(new Float32Array(m.nt * 9), 3);
  colours.setUsage(THREE.DynamicDrawUsage);
  g.setAttribute('color', colours);
  g.computeBoundingSphere();
  meshObject = new THREE.Mesh(g, new THREE.MeshBasicMaterial({
    vertexColors: true, side: THREE.FrontSide, polygonOffset: true, polygonOffsetFactor: 1, polygonOffsetUnits: 1,
  }));
  const wg = new THREE.BufferGeometry();
  wg.setAttribute('position', new THREE.BufferAttribute(m.pos, 3));
  wg.setIndex(new THREE.BufferAttribute(m.edges, 1));
  wireObject = new THREE.LineSegments(wg, new THREE.LineBasicMaterial({ color: 0x202020 }));
  wireObject.visible = $('wireframe').checked;
  scene3.add(meshObject, wireObject);
  dirty = true;
  g.computeBoundingBox();
  bounds = g.boundingBox;
  const size = bounds.getSize(new THREE.Vector3()).length();
  camera.near = size * 1e-3;
  camera.far = size * 20;
  if (!state.cameraSet) {
    if (state.hello.cameras.length) setCamera(state.hello.cameras[0].name);
    state.cameraSet = true;
  }
}

function setCamera(name) {
  const c = state.hello.cameras.find((x) => x.name === name);
  if (!c) return false;
  camera.position.set(...c.position);
  camera.up.set(...c.up);
  camera.fov = c.fov_deg;
  camera.lookAt(...c.look_at);
  controls.target.set(...c.look_at);
  controls.update();
  camera.lookAt(...c.look_at);
  camera.updateProjectionMatrix();
  dirty = true;
  return true;
}

// The values shown: the live solution, or the light groups mixed when a slider is off 1.
function shownValues() {
  const w = state.weights;
  const mixed = state.groups.length && w.some((x) => x !== 1) && state.groups.filter(Boolean).length === w.length;
  if (!mixed) return state.live;
  const g0 = state.groups[0];
  const out = { ambient: [0, 0, 0], vb: new Float32Array(g0.vb.length), eb: new Float32Array(g0.eb.length), h: new Float32Array(g0.h.length) };
  state.groups.forEach((g, k) => {
    const s = w[k];
    for (let i = 0; i < 3; i++) out.ambient[i] += s * g.ambient[i];
    for (let i = 0; i < g.vb.length; i++) out.vb[i] += s * g.vb[i];
    for (let i = 0; i < g.eb.length; i++) out.eb[i] += s * g.eb[i];
    for (let i = 0; i < g.h.length; i++) out.h[i] += s * g.h[i];
  });
  return out;
}

const filmic = (x) => { x = Math.max(0, x); return Math.min(1, Math.max(0, (x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14))); };
const lum = (r, g, b) => 0.2126 * r + 0.7152 * g + 0.0722 * b;

// Updates that arrive faster than the page can recolour are coalesced: only the latest is shown,
// at most every max(100 ms, 2 × the last recolour's time), so a large mesh never freezes the tab.
let recolourPending = false, lastRecolour = 0;
function scheduleRecolour() {
  if (recolourPending) return;
  recolourPending = true;
  const wait = Math.max(0, lastRecolour + Math.max(100, 2 * state.recolourMs) - performance.now());
  setTimeout(() => { recolourPending = false; lastRecolour = performance.now(); recolour(); }, wait);
}

// Radiance per drawn vertex (linear, before exposure), then exposure; the tone curve is the
// renderer's, per pixel (where this three.js has no custom tone mapping: per vertex).
function recolour() {
  const t0 = performance.now();
  const m = state.mesh, vals = shownValues();
  if (!m || !vals || !colours) return;
  const flat = $('shading').value === 'flat', amb = $('ambient').checked ? vals.ambient : [0, 0, 0];
  const out = colours.array;
  if ($('falsecolour').checked) {
    let max = 0;
    const h = vals.h;
    const sorted = Float32Array.from(h).sort();
    max = sorted[Math.floor(0.99 * (sorted.length - 1))] || 1;
    for (let t = 0; t < m.nt; t++) {
      const [r, g, b] = falseColour(h[m.triEl[t]] / max);
      for (let k = 0; k < 3; k++) out.set([r, g, b], 9 * t + 3 * k);
    }
    drawLegend(max);
  } else {
    for (let t = 0; t < m.nt; t++) {
      const e = m.triEl[t];
      for (let k = 0; k < 3; k++) {
        const v = m.tris[3 * t + k], o = 9 * t + 3 * k;
        for (let c = 0; c < 3; c++) {
          out[o + c] = flat ? vals.eb[3 * e + c] + m.rhoE[3 * e + c] * amb[c] : vals.vb[3 * v + c] + m.rhoV[3 * v + c] * amb[c];
          out[o + c] /= Math.PI;
        }
      }
    }
    let scale;
    if ($('auto-exposure').checked) {
      // As the CLI's auto exposure: the 97th percentile of luminance maps to 0.9.
      const l = [];
      const stride = 3 * Math.max(1, Math.floor(out.length / 3 / 50000));
      for (let i = 0; i < out.length; i += stride) { const y = lum(out[i], out[i + 1], out[i + 2]); if (y > 0) l.push(y); }
      l.sort((a, b) => a - b);
      scale = l.length ? 0.9 / Math.max(1e-12, l[Math.floor((l.length - 1) * 0.97)]) : 1;
      $('exposure').value = Math.log2(scale).toFixed(1);
    } else scale = 2 ** Number($('exposure').value);
    $('ev').textContent = `${Math.log2(scale).toFixed(1)} EV`;
    const curve = $('tonemap').value === 'filmic' && !filmicPerPixel ? filmic : (x) => x;
    for (let i = 0; i < out.length; i++) out[i] = curve(out[i] * scale);
    $('legend').style.display = 'none';
  }
  const mapping = $('tonemap').value === 'filmic' && filmicPerPixel && !$('falsecolour').checked
    ? THREE.CustomToneMapping : THREE.NoToneMapping;
  if (renderer.toneMapping !== mapping) {
    renderer.toneMapping = mapping;
    meshObject.material.needsUpdate = true;
    wireObject.material.needsUpdate = true;
  }
  state.toneMapping = mapping === THREE.CustomToneMapping ? 'filmic per pixel' : 'none';
  colours.needsUpdate = true;
  dirty = true;
  state.recolourMs = performance.now() - t0;
  state.recolours = (state.recolours || 0) + 1;
}

// Blue → cyan → green → yellow → red, in linear display values.
function falseColour(x) {
  x = Math.min(1, Math.max(0, x));
  const c = new THREE.Color().setHSL((1 - x) * 0.66, 1, 0.5);
  return [c.r, c.g, c.b];
}

function drawLegend(max) {
  const cv = $('legend'), ctx = cv.getContext('2d');
  cv.style.display = 'block';
  ctx.clearRect(0, 0, cv.width, cv.height);
  for (let x = 0; x < cv.width; x++) {
    const c = new THREE.Color(...falseColour(x / (cv.width - 1)));
    ctx.fillStyle = `#${c.getHexString()}`;
    ctx.fillRect(x, 0, 1, 20);
  }
  ctx.fillStyle = '#ddd';
  ctx.fillText('0', 2, 34);
  const label = `${max.toPrecision(3)} ${state.hello.unit}`;
  ctx.fillText(label, cv.width - ctx.measureText(label).width - 2, 34);
}

function drawChart() {
  const cv = $('chart'), ctx = cv.getContext('2d'), hst = state.history;
  ctx.fillStyle = '#111';
  ctx.fillRect(0, 0, cv.width, cv.height);
  if (!hst.length) return;
  const tmax = Math.max(1e-3, hst[hst.length - 1][0]);
  const y = (u) => (Math.min(0, Math.log10(Math.max(u, 1e-5))) / -5) * (cv.height - 12) + 2;
  ctx.strokeStyle = '#6cf';
  ctx.beginPath();
  hst.forEach(([t, u], i) => { const x = (t / tmax) * (cv.width - 4) + 2; i ? ctx.lineTo(x, y(u)) : ctx.moveTo(x, y(u)); });
  ctx.stroke();
  ctx.fillStyle = '#aaa';
  ctx.fillText('unshot 1 … 1e-5 (log) vs time', 4, cv.height - 2);
}

// ---- interaction ----
$('pause').onclick = () => send({ cmd: 'pause' });
$('resume').onclick = () => send({ cmd: 'resume' });
$('step').onclick = () => send({ cmd: 'step' });
$('pace').onchange = () => send({ cmd: 'pace', shots_per_second: $('pace').value ? Number($('pace').value) : null });
$('restart').onclick = () => {
  const size = Number($('element-size').value);
  send({ cmd: 'restart', solver: $('solver').value, meshing: $('meshing').value, ...(size > 0 ? { element_size: size } : {}) });
};
for (const id of ['shading', 'ambient', 'tonemap', 'falsecolour', 'auto-exposure']) $(id).onchange = recolour;
$('exposure').oninput = () => { $('auto-exposure').checked = false; recolour(); };
$('wireframe').onchange = () => { if (wireObject) wireObject.visible = $('wireframe').checked; dirty = true; };
$('close-render').onclick = () => { $('rendered').style.display = 'none'; };
let renderId = 0;
function renderView(mode) {
  const size = renderer.getSize(new THREE.Vector2());
  const ev = $('auto-exposure').checked ? null : Number($('exposure').value);
  send({
    cmd: 'render', id: ++renderId, mode: mode || $('render-mode').value,
    camera: { name: 'view', position: camera.position.toArray(), look_at: controls.target.toArray(), up: camera.up.toArray(), fov_deg: camera.fov },
    width: Math.max(16, Math.min(2048, size.x)), height: Math.max(16, Math.min(2048, size.y)), exposure: ev, tonemap: $('tonemap').value,
  });
  return renderId;
}
$('render').onclick = () => renderView();

function setWeight(k, w) {
  state.weights[k] = w;
  const input = document.querySelector(`#lights input[data-k="${k}"]`);
  if (input) { input.value = w; input.nextElementSibling.textContent = w.toFixed(2); }
  recolour();
}

// A click (not a drag) picks the element under the pointer.
const raycaster = new THREE.Raycaster();
function pickAt(x, y) {
  if (!meshObject) return null;
  const r = renderer.domElement.getBoundingClientRect();
  const ndc = new THREE.Vector2(((x - r.left) / r.width) * 2 - 1, -((y - r.top) / r.height) * 2 + 1);
  raycaster.setFromCamera(ndc, camera);
  const hit = raycaster.intersectObject(meshObject)[0];
  if (!hit) return null;
  const m = state.mesh, vals = shownValues(), e = m.triEl[hit.faceIndex];
  const v3 = (a, i) => [a[3 * i], a[3 * i + 1], a[3 * i + 2]];
  const b = v3(vals.eb, e), rho = v3(m.rhoE, e);
  const pick = { element: e, b, b_ambient: b.map((x, c) => x + rho[c] * vals.ambient[c]), h: vals.h[e], area: m.area[e], reflectance: rho, point: hit.point.toArray() };
  state.lastPick = pick;
  const f = (a) => a.map((x) => x.toPrecision(4)).join(', ');
  $('pick').textContent = `element ${e}\nB  ${f(pick.b)} W/m²\nB+ambient ${f(pick.b_ambient)}\n` +
    `H  ${pick.h.toPrecision(4)} ${state.hello.unit}\narea ${pick.area.toPrecision(4)} m²\nρ  ${f(rho)}`;
  return pick;
}
let down = null;
renderer.domElement.addEventListener('pointerdown', (e) => { down = [e.clientX, e.clientY]; });
renderer.domElement.addEventListener('pointerup', (e) => {
  if (down && Math.hypot(e.clientX - down[0], e.clientY - down[1]) < 4) pickAt(e.clientX, e.clientY);
  down = null;
});

// Fly navigation: WASD/QE move, drag turns the view; orbit: OrbitControls.
const keys = new Set();
addEventListener('keydown', (e) => { if (e.target.tagName !== 'INPUT') keys.add(e.key.toLowerCase()); });
addEventListener('keyup', (e) => keys.delete(e.key.toLowerCase()));
let fly = false;
document.querySelectorAll('input[name=nav]').forEach((r) => { r.onchange = () => { fly = r.value === 'fly' && r.checked; controls.enabled = !fly; }; });
let drag = null;
renderer.domElement.addEventListener('pointermove', (e) => {
  if (!fly || !(e.buttons & 1)) { drag = null; return; }
  if (drag) {
    const dir = controls.target.clone().sub(camera.position);
    const dist = dir.length();
    dir.applyAxisAngle(camera.up, -(e.clientX - drag[0]) * 0.005);
    const right = dir.clone().cross(camera.up).normalize();
    const pitched = dir.clone().applyAxisAngle(right, -(e.clientY - drag[1]) * 0.005);
    if (Math.abs(pitched.clone().normalize().dot(camera.up)) < 0.98) dir.copy(pitched);
    controls.target.copy(camera.position).addScaledVector(dir.normalize(), dist);
    camera.lookAt(controls.target);
    dirty = true;
  }
  drag = [e.clientX, e.clientY];
});
let last = performance.now();
function frame(now) {
  const dt = Math.min(0.1, (now - last) / 1000);
  last = now;
  if (fly && keys.size && bounds) {
    const speed = bounds.getSize(new THREE.Vector3()).length() * 0.25 * dt;
    const fwd = controls.target.clone().sub(camera.position).normalize();
    const right = fwd.clone().cross(camera.up).normalize();
    const move = new THREE.Vector3();
    if (keys.has('w')) move.add(fwd);
    if (keys.has('s')) move.sub(fwd);
    if (keys.has('d')) move.add(right);
    if (keys.has('a')) move.sub(right);
    if (keys.has('e')) move.add(camera.up);
    if (keys.has('q')) move.sub(camera.up);
    move.multiplyScalar(speed);
    camera.position.add(move);
    controls.target.add(move);
    camera.lookAt(controls.target);
    dirty = true;
  }
  resize();
  if (dirty) {
    dirty = false;
    renderer.render(scene3, camera);
  }
  // Flow control: the next update comes once this one is drawn.
  if (ackAfterDraw && !recolourPending) {
    ackAfterDraw = false;
    send({ cmd: 'ack' });
  }
  requestAnimationFrame(frame);
}
function resize() {
  const [w, h] = fixedSize || [view.clientWidth, view.clientHeight];
  const size = renderer.getSize(new THREE.Vector2());
  if (size.x !== w || size.y !== h) {
    renderer.setSize(w, h);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
    dirty = true;
  }
}
requestAnimationFrame(frame);

// The hook for tests and scripting.
window.viewer = {
  state,
  send,
  setCamera,
  setWeight,
  setReflectance,
  pickAt,
  renderView,
  setSize: (w, h) => { fixedSize = [w, h]; resize(); },
  setExposure: (ev) => { $('auto-exposure').checked = false; $('exposure').value = ev; recolour(); },
  set: (id, value) => { const e = $(id); if (e.type === 'checkbox') e.checked = value; else e.value = value; recolour(); },
  queryElement: (id) => new Promise((ok) => { pendingElement = ok; send({ cmd: 'element', id }); }),
  // Renders now and returns the canvas's RGBA pixels (top row first).
  pixels: () => {
    renderer.render(scene3, camera);
    const gl = renderer.getContext(), { x: w, y: h } = renderer.getSize(new THREE.Vector2());
    const p = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, p);
    const flipped = new Uint8Array(w * h * 4);
    for (let y = 0; y < h; y++) flipped.set(p.subarray((h - 1 - y) * w * 4, (h - y) * w * 4), y * w * 4);
    return { width: w, height: h, data: Array.from(flipped) };
  },
};
