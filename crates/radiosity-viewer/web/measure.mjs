// Per-update cost of a running viewer, as the page sees it (headless Chromium):
// node measure.mjs URL [SECONDS]  → the update frames' size, the server's time to build one,
// the page's time to recolour the mesh, and the interval between updates.
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { chromium } from 'playwright-core';

const [url, seconds = '60'] = process.argv.slice(2);
const userDataDir = fs.mkdtempSync(path.join(os.tmpdir(), 'viewer-measure-'));
const context = await chromium.launchPersistentContext(userDataDir, {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
         '--disable-background-networking', '--disable-component-update', '--disable-sync',
         '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
});
try {
  const page = await context.newPage();
  await page.goto(url);
  await page.waitForFunction(() => window.viewer && viewer.state.live, null, { timeout: 600000 });
  const t0 = Date.now();
  await page.evaluate(() => {
    const s = viewer.state;
    s.samples = [];
    setInterval(() => s.samples.push([s.updates, s.recolourMs, performance.now()]), 50);
  });
  await page.waitForFunction(() => viewer.state.status === 'finished', null, { timeout: Number(seconds) * 1000 }).catch(() => {});
  const r = await page.evaluate(() => ({
    updates: viewer.state.updates, recolourMs: viewer.state.recolourMs, status: document.getElementById('status').textContent,
    elements: viewer.state.hello.elements, vertices: viewer.state.hello.vertices, triangles: viewer.state.mesh.nt,
  }));
  console.log(JSON.stringify({ ...r, watched_s: (Date.now() - t0) / 1000 }, null, 1));
} finally {
  await context.close();
  fs.rmSync(userDataDir, { recursive: true, force: true });
}
