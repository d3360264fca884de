// What the browser scripts share: a static server for a trunk build on 127.0.0.1 and the
// headless Chromium they drive (Debian /usr/bin/chromium, or $CHROMIUM, through
// playwright-core).
import { chromium } from 'playwright-core';
import http from 'node:http';
import fs from 'node:fs';
import path from 'node:path';

const MIME = { '.html': 'text/html', '.js': 'text/javascript', '.wasm': 'application/wasm',
  '.css': 'text/css', '.png': 'image/png', '.json': 'application/json' };

// Serves `dir` on 127.0.0.1 at a free port; resolves to the listening server.
export function serve(dir) {
  const server = http.createServer((req, res) => {
    const url = new URL(req.url, 'http://127.0.0.1');
    let p = path.join(dir, decodeURIComponent(url.pathname));
    if (!p.startsWith(dir)) { res.writeHead(403); res.end(); return; }
    if (fs.existsSync(p) && fs.statSync(p).isDirectory()) p = path.join(p, 'index.html');
    fs.readFile(p, (err, data) => {
      if (err) { res.writeHead(404); res.end('not found'); return; }
      res.writeHead(200, { 'content-type': MIME[path.extname(p)] ?? 'application/octet-stream' });
      res.end(data);
    });
  });
  return new Promise((resolve) => server.listen(0, '127.0.0.1', () => resolve(server)));
}

// Headless Chromium with software WebGL, as the tests run it.
export function launch() {
  return chromium.launch({
    executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium',
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
}

// Resolves once the page has drawn its first frame (the app writes its `#status` line then).
export function firstFrame(page) {
  return page.waitForFunction(() => document.getElementById('status')?.textContent.length > 0,
    null, { timeout: 60000, polling: 'raf' });
}

// The page writes #status when asked (`request_status()`), at its next frame: ask, let two
// frames pass, read. Polling predicates ask on every poll and read the last one written.
export const status = async (page) => {
  await page.evaluate(() => new Promise((resolve) => {
    window.wasmBindings.request_status();
    requestAnimationFrame(() => requestAnimationFrame(resolve));
  }));
  const s = await page.textContent('#status');
  return s ? JSON.parse(s) : null;
};

// Serves the trunk build `dist`, opens its default page at 1400x900 (as web/e2e.mjs's
// default run does), waits for the first frame and 3 s more (the walk settles), runs
// `body(page, browser)` and closes browser and server. Exits with 2 and a hint if `dist`
// holds no build.
export async function onDefaultPage(dist, body) {
  if (!fs.existsSync(path.join(dist, 'index.html'))) {
    console.error(`${dist}/index.html not found: build the page first (trunk build --release)`);
    process.exit(2);
  }
  const server = await serve(dist);
  const browser = await launch();
  try {
    const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
    await page.goto(`http://127.0.0.1:${server.address().port}/`);
    await firstFrame(page);
    await page.waitForTimeout(3000);
    return await body(page, browser);
  } finally {
    await browser.close();
    server.close();
  }
}

// The trace events Chromium records for `page` over `ms` in `categories`.
export async function traceEvents(browser, page, ms, categories) {
  await browser.startTracing(page, { categories });
  await page.waitForTimeout(ms);
  return JSON.parse((await browser.stopTracing()).toString()).traceEvents ?? [];
}

// The `q` quantile of `xs` (nearest rank).
export const quantile = (xs, q) => { const s = [...xs].sort((a, b) => a - b); return s[Math.round((s.length - 1) * q)]; };

// The page's main-thread CPU time per animation frame over `ms` of walking, from Chromium's
// trace: each `FireAnimationFrame` event is one of eframe's frames (its logic, tessellation
// and WebGL calls), `tdur` the thread's CPU time in it and `dur` its wall time. The app's
// own `cpu_ms` is wall time (eframe reads the clock), so it also counts the time the
// thread waited for a core: on a two-core box the GPU process's software rasteriser takes
// more than one of them, and the slowest frames are the preempted ones.
export async function threadCpuPerFrame(browser, page, ms) {
  const frames = (await traceEvents(browser, page, ms, ['devtools.timeline'])).filter((e) =>
    e.name === 'FireAnimationFrame' && e.ph === 'X' && e.dur != null && e.tdur != null);
  return { cpu: frames.map((e) => e.tdur / 1000), wall: frames.map((e) => e.dur / 1000) };
}
