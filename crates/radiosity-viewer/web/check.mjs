// The viewer in a real browser (headless Debian Chromium through playwright-core):
//   1. the page loads without console errors and shows the scene;
//   2. its pixels change while the solve runs and stop changing once paused;
//   3. after a restart on a coarser mesh, once converged, the named camera's picture matches
//      the CLI's `radiosity render --render radiosity --vertex-radiosity average` image of that
//      camera (the page averages element values to its vertices; same size, same
//      exposure), and "render this view" returns the server's image of the page's camera;
//   4. halving the light's slider halves the linear radiance of the pixels it lights, with no
//      new solve (no update frame, same iteration);
//   5. a click reports the same B as the server's solution for that element.
// Usage: node check.mjs RADIOSITY_BINARY OUT_DIR     Environment: CHROMIUM (default /usr/bin/chromium).
import { spawn, execFileSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { chromium } from 'playwright-core';

const [binary, outDir] = process.argv.slice(2);
if (!outDir) {
  console.error('usage: node check.mjs RADIOSITY_BINARY OUT_DIR');
  process.exit(2);
}
fs.mkdirSync(outDir, { recursive: true });
const W = 256, H = 256;
// The converged comparison's mesh: coarse, so the solve converges in seconds.
const COARSE = 0.1;
// Bounds on |viewer − CLI| in 8-bit sRGB steps over all channels of all pixels. The two differ
// where the CLI supersamples 2×2 and the rasteriser does not (silhouettes, the light's edge:
// a few per cent of the pixels), inside quads (the CLI interpolates bilinearly, three.js over
// two triangles) and by 8-bit rounding; away from edges they agree to a few steps.
const MEAN_BOUND = 3.0, P95_BOUND = 10.0;
// Slider: the median ratio of linear radiance after/before halving, over pixels between 2 %
// and 90 % of white (8-bit rounding is < 1 % there), within ±0.02 of 0.5.
const RATIO_TOLERANCE = 0.02;

let failures = 0;
const check = (ok, what) => {
  console.log(`check-viewer: ${ok ? 'ok' : 'FAILED'}: ${what}`);
  if (!ok) failures++;
};

// The viewer, on a free port, its URL read from its output.
const server = spawn(binary, ['view', 'cornell-box', '--no-open', '--quiet'], { stdio: ['ignore', 'pipe', 'inherit'] });
const url = await new Promise((ok, fail) => {
  let out = '';
  server.stdout.on('data', (d) => {
    out += d;
    const m = out.match(/view:\s+(http:\S+)/);
    if (m) ok(m[1]);
  });
  server.on('exit', (code) => fail(new Error(`the viewer exited (${code}) before printing its URL:\n${out}`)));
  setTimeout(() => fail(new Error('no URL within 120 s')), 120000);
});

const userDataDir = fs.mkdtempSync(path.join(os.tmpdir(), 'check-viewer-'));
const context = await chromium.launchPersistentContext(userDataDir, {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
         '--disable-background-networking', '--disable-component-update', '--disable-sync',
         '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
  viewport: { width: 900, height: 700 },
  timeout: 60000,
});
const consoleErrors = [];
try {
  const page = await context.newPage();
  page.on('console', (m) => { if (m.type() === 'error') consoleErrors.push(m.text()); });
  page.on('pageerror', (e) => consoleErrors.push(e.message));
  await page.goto(url);
  const wait = (fn, arg, timeout = 120000) => page.waitForFunction(fn, arg, { timeout, polling: 100 });
  await wait(() => window.viewer && window.viewer.state.mesh && window.viewer.state.live);
  await page.evaluate(([w, h]) => { viewer.setSize(w, h); viewer.setCamera(viewer.state.hello.cameras[0].name); }, [W, H]);
  const pixels = () => page.evaluate(() => viewer.pixels().data);
  const differ = (a, b) => a.reduce((n, x, i) => n + (x !== b[i] ? 1 : 0), 0);
  const lit = (p) => p.filter((x, i) => i % 4 !== 3 && x > 0).length;

  // 2. Live: the default mesh (about 4k elements) converges in a tenth of a second flat out, so
  // solve it again at 10 shots a second (the page's pace control) to watch it.
  const meshes = await page.evaluate(() => viewer.state.meshFrames || 0);
  await page.evaluate(() => { viewer.send({ cmd: 'pace', shots_per_second: 10 }); viewer.send({ cmd: 'restart' }); });
  // The restart's new mesh arrives black (no radiosity yet) and is recoloured by the updates
  // that follow: wait for it, then for the first shots to light the canvas.
  await wait((m) => (viewer.state.meshFrames || 0) > m && viewer.state.status === 'running', meshes);
  const threshold = 0.3 * W * H * 3;
  const shows = await wait((t) => {
    const d = viewer.pixels().data;
    let n = 0;
    for (let i = 0; i < d.length; i++) if (i % 4 !== 3 && d[i] > 0) n++;
    return n > t;
  }, threshold, 30000).then(() => true, () => false);
  const before = await pixels();
  check(shows && lit(before) > threshold, 'the canvas shows the scene');
  await wait((n) => viewer.state.updates > n + 2, await page.evaluate(() => viewer.state.updates));
  const during = await pixels();
  check(differ(before, during) > 100, `pixels change while the solve runs (${differ(before, during)} values changed)`);
  await page.evaluate(() => viewer.send({ cmd: 'pause' }));
  await page.waitForTimeout(1500); // the shot in progress lands
  const paused = await pixels();
  const iteration = await page.evaluate(() => viewer.state.iteration);
  await page.waitForTimeout(2000);
  const later = await pixels();
  check(differ(paused, later) === 0 && iteration === await page.evaluate(() => viewer.state.iteration),
    `pixels stop changing after pause (${differ(paused, later)} values changed in 2 s)`);

  // 3. Restart on a coarser mesh, then compare the converged picture with the CLI's.
  await page.evaluate((size) => {
    viewer.send({ cmd: 'pace', shots_per_second: null });
    viewer.send({ cmd: 'restart', element_size: size });
  }, COARSE);
  await wait(() => viewer.state.status === 'finished' && viewer.state.groups.length === viewer.state.hello.groups.length
    && viewer.state.hello.elements < 3000, null, 300000);
  const camera = await page.evaluate(() => viewer.state.hello.cameras[0].name);
  // One exposure for both: the page's auto exposure (97th percentile), rounded to 0.1 EV.
  await page.evaluate(() => viewer.set('auto-exposure', true));
  const ev = await page.evaluate(() => Number(document.getElementById('exposure').value));
  await page.evaluate((e) => viewer.setExposure(e), ev);
  const cliPng = path.join(outDir, 'cli.png');
  execFileSync(binary, ['render', 'cornell-box', '--element-size', String(COARSE), '--camera', camera, '--render', 'radiosity',
    '--vertex-radiosity', 'average',
    '--width', String(W), '--height', String(H), '--exposure', String(ev), '-o', cliPng, '--quiet'], { stdio: 'inherit' });
  const viewerPixels = await pixels();
  const reference = await decodePng(page, cliPng);
  const d = diffStats(viewerPixels, reference);
  fs.writeFileSync(path.join(outDir, 'viewer.png'), Buffer.from((await page.evaluate(() => document.querySelector('#view canvas').toDataURL('image/png'))).split(',')[1], 'base64'));
  check(d.mean <= MEAN_BOUND && d.p95 <= P95_BOUND,
    `camera '${camera}' matches the CLI's radiosity image at ${ev} EV: mean |diff| ${d.mean.toFixed(2)}, median ${d.p50}, ` +
    `95th percentile ${d.p95}, 99th ${d.p99} (8-bit steps; bounds mean ${MEAN_BOUND}, 95th ${P95_BOUND})`);

  // The filmic tone curve, per pixel as the CLI applies it: the same comparison and bounds.
  await page.evaluate(() => viewer.set('tonemap', 'filmic'));
  await page.waitForTimeout(300);
  const filmicPng = path.join(outDir, 'cli-filmic.png');
  execFileSync(binary, ['render', 'cornell-box', '--element-size', String(COARSE), '--camera', camera, '--render', 'radiosity',
    '--vertex-radiosity', 'average',
    '--width', String(W), '--height', String(H), '--exposure', String(ev), '--tonemap', 'filmic', '-o', filmicPng, '--quiet'],
  { stdio: 'inherit' });
  const f = diffStats(await pixels(), await decodePng(page, filmicPng));
  const mapping = await page.evaluate(() => viewer.state.toneMapping);
  check(mapping === 'filmic per pixel' && f.mean <= MEAN_BOUND && f.p95 <= P95_BOUND,
    `the filmic curve (${mapping}) matches the CLI's --tonemap filmic: mean |diff| ${f.mean.toFixed(2)}, median ${f.p50}, ` +
    `95th percentile ${f.p95}, 99th ${f.p99}`);
  await page.evaluate(() => viewer.set('tonemap', 'clamp'));
  await page.waitForTimeout(300);

  // "Render this view": the server renders the page's camera (the same camera as the CLI's).
  await page.evaluate(() => { viewer.state.rendered = null; });
  await page.evaluate(() => viewer.renderView('radiosity'));
  await wait(() => viewer.state.rendered, null, 120000);
  const rendered = await page.evaluate(async () => {
    const img = document.querySelector('#rendered img');
    const c = document.createElement('canvas');
    [c.width, c.height] = [img.naturalWidth, img.naturalHeight];
    const ctx = c.getContext('2d');
    ctx.drawImage(img, 0, 0);
    return Array.from(ctx.getImageData(0, 0, c.width, c.height).data);
  });
  // The server renders with the scene's display settings: the CLI's defaults.
  const viewPng = path.join(outDir, 'cli-view.png');
  execFileSync(binary, ['render', 'cornell-box', '--element-size', String(COARSE), '--camera', camera, '--render', 'radiosity',
    '--width', String(W), '--height', String(H), '--exposure', String(ev), '-o', viewPng, '--quiet'], { stdio: 'inherit' });
  const r = diffStats(rendered, await decodePng(page, viewPng));
  // Same renderer, solution and settings: only the camera's round trip through the page (f32
  // → JSON → f32) can differ, so within one 8-bit step on average.
  check(rendered.length === reference.length && r.mean <= 1.0,
    `"render this view" of the page's camera equals the CLI's image: mean |diff| ${r.mean.toFixed(3)}, max ${r.max}`);

  // 4. Relighting: halve the first light's slider.
  const updates = await page.evaluate(() => viewer.state.updates);
  const full = await pixels();
  await page.evaluate(() => viewer.setWeight(0, 0.5));
  await page.waitForTimeout(300);
  const half = await pixels();
  await page.evaluate(() => viewer.setWeight(0, 1));
  const lin = (v) => { v /= 255; return v <= 0.04045 ? v / 12.92 : ((v + 0.055) / 1.055) ** 2.4; };
  const ratios = [];
  for (let i = 0; i < full.length; i++) {
    if (i % 4 === 3) continue;
    const a = lin(full[i]);
    if (a > 0.02 && a < 0.9) ratios.push(lin(half[i]) / a);
  }
  ratios.sort((p, q) => p - q);
  const median = ratios[Math.floor(ratios.length / 2)] ?? NaN;
  const p05 = ratios[Math.floor(ratios.length * 0.05)] ?? NaN, p95 = ratios[Math.floor(ratios.length * 0.95)] ?? NaN;
  const noSolve = updates === await page.evaluate(() => viewer.state.updates);
  check(Math.abs(median - 0.5) <= RATIO_TOLERANCE && noSolve,
    `halving the slider of '${await page.evaluate(() => viewer.state.hello.groups[0].name)}' scales linear radiance by ` +
    `${median.toFixed(4)} (5th–95th percentile ${p05.toFixed(4)}–${p95.toFixed(4)}, ${ratios.length} values), ` +
    `no update from the server: ${noSolve}`);

  // 5. A click on the back wall reports the server's B for that element.
  const box = await page.locator('#view canvas').boundingBox();
  await page.mouse.click(box.x + W * 0.5, box.y + H * 0.4);
  const pick = await page.evaluate(() => viewer.state.lastPick);
  const served = pick && await page.evaluate((id) => viewer.queryElement(id), pick.element);
  const same = pick && served && pick.b.every((x, c) => Math.abs(x - served.b[c]) <= 1e-6 * Math.max(1, Math.abs(served.b[c])))
    && Math.abs(pick.area - served.area) <= 1e-6 && Math.abs(pick.h - served.h) <= 1e-5 * Math.max(1, served.h);
  check(Boolean(same), `a click on element ${pick?.element} shows B = [${pick?.b.map((x) => x.toFixed(4))}] W/m², ` +
    `the server's solution has [${served?.b.map((x) => x.toFixed(4))}]`);

  // 6. A reflectance change goes on from the current solution: no new mesh, the iteration count
  // goes on, and the red wall darkens (its ρ falls to a fifth) while the rest changes less.
  const red = await page.evaluate(() => viewer.state.hello.materials.find((m) => /red/.test(m.name) && !m.emitting));
  const beforeEdit = await page.evaluate(() => ({ iteration: viewer.state.iteration, meshes: viewer.state.meshFrames, edits: viewer.state.edits || 0 }));
  const shown = await pixels();
  await page.evaluate(([name, rho]) => viewer.setReflectance(name, rho), [red.name, red.reflectance.map((x) => x / 5)]);
  await wait(() => (viewer.state.edits || 0) > 0, null, 30000);
  await page.waitForFunction((it) => viewer.state.status === 'finished' && viewer.state.iteration > it, beforeEdit.iteration, { timeout: 120000 });
  await page.waitForTimeout(500);
  const afterEdit = await page.evaluate(() => ({ iteration: viewer.state.iteration, meshes: viewer.state.meshFrames }));
  const darker = await pixels();
  let redFell = 0, redPixels = 0;
  for (let i = 0; i < shown.length; i += 4) {
    if (shown[i] > 40 && shown[i] > 2 * shown[i + 1] && shown[i] > 2 * shown[i + 2]) { // a red-wall pixel
      redPixels++;
      if (darker[i] < shown[i]) redFell++;
    }
  }
  check(afterEdit.meshes === beforeEdit.meshes && afterEdit.iteration > beforeEdit.iteration && redPixels > 100 && redFell >= 0.95 * redPixels,
    `a reflectance change (${red.name}: ρ/5) goes on from iteration ${beforeEdit.iteration} to ${afterEdit.iteration} with no new mesh ` +
    `(${afterEdit.meshes === beforeEdit.meshes}); ${redFell} of ${redPixels} red-wall pixels darkened`);
} finally {
  await context.close();
  server.kill('SIGINT');
  fs.rmSync(userDataDir, { recursive: true, force: true });
}
const ignorable = (t) => /WebGL|GPU stall|swiftshader/i.test(t); // SwiftShader's performance notices
const errors = consoleErrors.filter((t) => !ignorable(t));
check(errors.length === 0, `no console errors${errors.length ? `: ${errors.join(' | ')}` : ''}`);
const code = await new Promise((ok) => { if (server.exitCode !== null) ok(server.exitCode); else server.on('exit', (c) => ok(c)); });
check(code === 0, `Ctrl-C (SIGINT) stops the viewer cleanly (exit status ${code})`);
process.exit(failures ? 1 : 0);

// A PNG decoded by the browser, as RGBA.
async function decodePng(page, file) {
  const data = fs.readFileSync(file).toString('base64');
  return page.evaluate(async (b64) => {
    const img = new Image();
    img.src = `data:image/png;base64,${b64}`;
    await img.decode();
    const c = document.createElement('canvas');
    [c.width, c.height] = [img.naturalWidth, img.naturalHeight];
    const ctx = c.getContext('2d');
    ctx.drawImage(img, 0, 0);
    return Array.from(ctx.getImageData(0, 0, c.width, c.height).data);
  }, data);
}

// |a − b| over the RGB channels of two RGBA arrays of one size.
function diffStats(a, b) {
  if (a.length !== b.length) return { mean: Infinity, p50: Infinity, p95: Infinity, p99: Infinity, max: Infinity };
  const d = [];
  for (let i = 0; i < a.length; i++) if (i % 4 !== 3) d.push(Math.abs(a[i] - b[i]));
  d.sort((p, q) => p - q);
  const at = (q) => d[Math.min(d.length - 1, Math.floor(q * d.length))];
  return { mean: d.reduce((s, x) => s + x, 0) / d.length, p50: at(0.5), p95: at(0.95), p99: at(0.99), max: d[d.length - 1] };
}
