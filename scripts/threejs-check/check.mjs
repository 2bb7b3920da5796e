// Loads a lightmapped .glb with three.js's GLTFLoader in headless Chromium, shows it unlit with
// its lightmap (MeshBasicMaterial, lightMap = the embedded texture on uv1, lightMapIntensity = pi,
// which makes three.js output the texel itself), through the project's camera, and compares the
// picture with the project's own image of that view (an sRGB PNG, same exposure).
//
// Usage: node check.mjs MODEL.glb REFERENCE.png CAMERA.json OUT.png
//   CAMERA.json: {"position": [x,y,z], "look_at": [x,y,z], "up": [x,y,z], "fov_deg": f}
// Prints the mean absolute difference and the 95th/99th percentiles (8-bit steps, over all
// channels of all pixels) and exits 1 when they exceed the bounds below (or the page fails).
// Environment: CHROMIUM (default /usr/bin/chromium).
import http from 'node:http';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const here = path.dirname(fileURLToPath(import.meta.url));
const [glb, reference, cameraFile, out] = process.argv.slice(2);
if (!out) {
  console.error('usage: node check.mjs MODEL.glb REFERENCE.png CAMERA.json OUT.png');
  process.exit(2);
}
const camera = JSON.parse(fs.readFileSync(cameraFile, 'utf8'));

// Bounds, in 8-bit sRGB steps. The two pictures differ where the project supersamples 2×2 and
// three.js does not (silhouettes and the light's edge: a few per cent of the pixels), by the
// lightmap's resolution (bilinear texels of a Gouraud field) and by 8-bit rounding of the
// texture (≤ 1 step). Away from edges they should agree to a few steps.
const MEAN_BOUND = 3.0;
const P95_BOUND = 8.0;

const page = `<!doctype html><html><head><meta charset="utf-8">
<script type="importmap">{"imports": {"three": "/three/build/three.module.js", "three/addons/": "/three/examples/jsm/"}}</script>
</head><body style="margin:0;background:#000">
<script type="module">
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
const cam = ${JSON.stringify(camera)};
const [W, H] = [${camera.width}, ${camera.height}];
try {
  const renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.setSize(W, H);
  renderer.setClearColor(0x000000, 1);
  document.body.appendChild(renderer.domElement);
  const gltf = await new GLTFLoader().loadAsync('/model.glb');
  // The lightmap: texture 0, an sRGB PNG, read through the second UV set (TEXCOORD_1 = uv1).
  const lightMap = await gltf.parser.getDependency('texture', 0);
  lightMap.colorSpace = THREE.SRGBColorSpace;
  lightMap.channel = 1;
  gltf.scene.traverse((o) => {
    if (o.isMesh) {
      o.material = new THREE.MeshBasicMaterial({ color: 0xffffff, lightMap, lightMapIntensity: Math.PI });
    }
  });
  const scene = new THREE.Scene();
  scene.add(gltf.scene);
  const camera = new THREE.PerspectiveCamera(cam.fov_deg, W / H, 0.01, 100);
  camera.position.set(...cam.position);
  camera.up.set(...cam.up);
  camera.lookAt(...cam.look_at);
  renderer.render(scene, camera);
  const gl = renderer.getContext();
  const pixels = new Uint8Array(W * H * 4);
  gl.readPixels(0, 0, W, H, gl.RGBA, gl.UNSIGNED_BYTE, pixels);
  // The reference, decoded by the browser.
  const img = new Image();
  img.src = '/reference.png';
  await img.decode();
  const c2 = document.createElement('canvas');
  [c2.width, c2.height] = [W, H];
  const ctx = c2.getContext('2d');
  ctx.drawImage(img, 0, 0);
  const ref = ctx.getImageData(0, 0, W, H).data;
  const diffs = [];
  for (let y = 0; y < H; y++) {
    for (let x = 0; x < W; x++) {
      const a = ((H - 1 - y) * W + x) * 4; // readPixels rows run bottom-up
      const b = (y * W + x) * 4;
      for (let k = 0; k < 3; k++) diffs.push(Math.abs(pixels[a + k] - ref[b + k]));
    }
  }
  diffs.sort((p, q) => p - q);
  const at = (q) => diffs[Math.min(diffs.length - 1, Math.floor(q * diffs.length))];
  const mean = diffs.reduce((s, d) => s + d, 0) / diffs.length;
  window.result = { mean, p50: at(0.5), p95: at(0.95), p99: at(0.99), max: diffs[diffs.length - 1],
                    png: renderer.domElement.toDataURL('image/png') };
} catch (e) {
  window.result = { error: String(e && e.stack || e) };
}
</script></body></html>`;

const files = {
  '/index.html': ['text/html', () => page],
  '/model.glb': ['model/gltf-binary', () => fs.readFileSync(glb)],
  '/reference.png': ['image/png', () => fs.readFileSync(reference)],
};
const server = http.createServer((req, res) => {
  const url = decodeURIComponent(req.url.split('?')[0]);
  let body, type;
  if (files[url]) {
    [type, body] = [files[url][0], files[url][1]()];
  } else if (url.startsWith('/three/') && !url.includes('..')) {
    const file = path.join(here, 'node_modules', url.slice(1));
    if (fs.existsSync(file)) [type, body] = ['text/javascript', fs.readFileSync(file)];
  }
  if (body === undefined) {
    res.writeHead(404).end();
    return;
  }
  res.writeHead(200, { 'content-type': type }).end(body);
});
await new Promise((ok) => server.listen(0, '127.0.0.1', ok));
const url = `http://127.0.0.1:${server.address().port}/index.html`;

const userDataDir = fs.mkdtempSync(path.join(os.tmpdir(), 'threejs-check-'));
let status = 0;
const context = await chromium.launchPersistentContext(userDataDir, {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
         '--disable-background-networking', '--disable-component-update', '--disable-sync',
         '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
  timeout: 60000,
});
try {
  const tab = await context.newPage();
  tab.on('pageerror', (e) => console.error('page error:', e.message));
  await tab.goto(url);
  await tab.waitForFunction(() => window.result !== undefined, null, { timeout: 60000 });
  const r = await tab.evaluate(() => window.result);
  if (r.error) {
    console.error('threejs-check: the page failed:', r.error);
    status = 1;
  } else {
    fs.writeFileSync(out, Buffer.from(r.png.split(',')[1], 'base64'));
    console.log(`threejs-check: ${path.basename(glb)} in three.js vs the project's image: mean |diff| ${r.mean.toFixed(2)}, ` +
      `median ${r.p50}, 95th percentile ${r.p95}, 99th ${r.p99}, max ${r.max} (8-bit steps; bounds: mean ${MEAN_BOUND}, ` +
      `95th ${P95_BOUND})`);
    if (!(r.mean <= MEAN_BOUND && r.p95 <= P95_BOUND)) {
      console.error('threejs-check: FAILED: the three.js picture differs from the project\'s beyond the bounds');
      status = 1;
    }
  }
} finally {
  await context.close();
  server.close();
  fs.rmSync(userDataDir, { recursive: true, force: true });
}
process.exit(status);
