// Browser end-to-end test of the gaitreach page: serves dist/ on 127.0.0.1, loads it in
// headless Chromium (Debian /usr/bin/chromium through playwright-core), asserts no console
// errors, a non-blank canvas, and that a drag on the robot changes what the page reports
// (the #status line: pushes and velocities); that a touch drag pushes too; that the
// layout fits 390x844, 1024x640 and 1920x1080 (no panel outside the viewport); that a far
// beta* is taken or refused with a reason; that the overlay's achieved rate matches the
// page's own clock; that the page's value kernel gives the native bits at the fixed probe
// queries (tests/data/value_probe.json); saves screenshots and prints the figures (wasm size, time to first
// frame, frame-time and app CPU-time median / p95, also with a current-velocities slice,
// and the main thread's CPU time per frame from Chromium's trace).
//
// Usage: node web/e2e.mjs [dist_dir=dist] [out_dir=web/e2e-out]

import { serve, launch, firstFrame, quantile, status, threadCpuPerFrame } from './page.mjs';
import { recovery } from './recovery.mjs';
import fs from 'node:fs';
import path from 'node:path';
import zlib from 'node:zlib';

const distDir = path.resolve(process.argv[2] ?? 'dist');
const outDir = path.resolve(process.argv[3] ?? 'web/e2e-out');
fs.mkdirSync(outDir, { recursive: true });

// Minimal PNG decoder (8-bit, non-interlaced RGB/RGBA, as Chromium writes them).
function decodePng(buf) {
  let pos = 8, width = 0, height = 0, channels = 4;
  const idat = [];
  while (pos < buf.length) {
    const len = buf.readUInt32BE(pos);
    const type = buf.toString('ascii', pos + 4, pos + 8);
    const data = buf.subarray(pos + 8, pos + 8 + len);
    if (type === 'IHDR') {
      width = data.readUInt32BE(0); height = data.readUInt32BE(4);
      channels = { 2: 3, 6: 4 }[data[9]];
      if (data[8] !== 8 || !channels || data[12] !== 0) throw new Error('unsupported PNG');
    } else if (type === 'IDAT') idat.push(data);
    pos += 12 + len;
  }
  const raw = zlib.inflateSync(Buffer.concat(idat));
  const stride = width * channels;
  const out = Buffer.alloc(height * stride);
  for (let y = 0; y < height; y++) {
    const f = raw[y * (stride + 1)];
    for (let x = 0; x < stride; x++) {
      const r = raw[y * (stride + 1) + 1 + x];
      const a = x >= channels ? out[y * stride + x - channels] : 0;
      const b = y > 0 ? out[(y - 1) * stride + x] : 0;
      const c = x >= channels && y > 0 ? out[(y - 1) * stride + x - channels] : 0;
      let v;
      if (f === 0) v = r; else if (f === 1) v = r + a; else if (f === 2) v = r + b;
      else if (f === 3) v = r + ((a + b) >> 1);
      else { const p = a + b - c, pa = Math.abs(p - a), pb = Math.abs(p - b), pc = Math.abs(p - c);
        v = r + (pa <= pb && pa <= pc ? a : pb <= pc ? b : c); }
      out[y * stride + x] = v & 255;
    }
  }
  return { width, height, channels, data: out };
}

function distinctColours(png) {
  const seen = new Set();
  const step = Math.max(1, Math.floor(png.width * png.height / 20000));
  for (let i = 0; i < png.width * png.height; i += step) {
    const o = i * png.channels;
    seen.add((png.data[o] << 16) | (png.data[o + 1] << 8) | png.data[o + 2]);
  }
  return seen.size;
}

async function frameIntervals(page, n) {
  const ts = await page.evaluate((n) => new Promise((resolve) => {
    const ts = [];
    const f = (t) => { ts.push(t); if (ts.length < n) requestAnimationFrame(f); else resolve(ts); };
    requestAnimationFrame(f);
  }), n);
  return ts.slice(1).map((t, i) => t - ts[i]);
}


const failures = [];
const check = (ok, what) => { console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}`); if (!ok) failures.push(what); };

const wasm = fs.readdirSync(distDir).find((f) => f.endsWith('.wasm'));
const figures = { wasm_bytes: wasm ? fs.statSync(path.join(distDir, wasm)).size : null };
const server = await serve(distDir);
const base = `http://127.0.0.1:${server.address().port}/`;
const browser = await launch();
try {
  for (const variant of ['', '?synthetic', '?current']) {
    const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
    const errors = [];
    page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
    page.on('pageerror', (e) => errors.push(String(e)));
    await page.goto(base + variant);
    await firstFrame(page);
    const firstFrameMs = await page.evaluate(() => performance.now());
    const tag = variant ? variant.slice(1) : 'default';
    figures[`first_frame_ms_${tag}`] = Math.round(firstFrameMs);
    if (variant === '?current') {
      // How long the current-velocities slice takes to reach 96x96 while the robot walks,
      // from the first frame (polled every 100 ms, before anything else is measured).
      await page.waitForFunction(() => (window.wasmBindings.request_status(), JSON.parse(document.getElementById('status').textContent)).slice?.n === 96,
        null, { timeout: 60000, polling: 100 }).catch(() => {});
      figures.slice_96_by_s_current = +(((await page.evaluate(() => performance.now())) - firstFrameMs) / 1000).toFixed(2);
      // The slice's work off the frames until then: the page's slice worker (a second
      // thread), or the between-frames refiner where there is no worker.
      const sb = (await status(page)).slice;
      figures.slice_background_ms_current = sb?.background_ms != null ? +sb.background_ms.toFixed(1) : null;
      figures.slice_background_queries_current = sb?.background_queries ?? null;
      figures.slice_worker_cells_current = sb?.worker?.cells_kept ?? null;
      figures.slice_worker_startup_ms_current = sb?.worker?.startup_ms != null ? Math.round(sb.worker.startup_ms) : null;
      figures.slice_worker_compute_ms_current = sb?.worker?.compute_ms ?? null;
      // The worker did the work, and the slice got to 96x96 within 20 s, not the minute the
      // frames alone take under software WebGL (the 2 s goal is reported, not gated: the
      // box is shared and noisy).
      check(sb?.worker?.cells_kept > 0 && figures.slice_96_by_s_current < 20,
        `the slice worker computed ${sb?.worker?.cells_kept} cells; 96x96 after ${figures.slice_96_by_s_current} s`);
    }
    await page.waitForTimeout(1500);
    // The CPU profile covers the same frames as the frame intervals: the window starts
    // here (the startup frames, while the wasm is still tiering up, are not in it).
    await page.evaluate(() => window.wasmBindings.reset_profile());
    const intervals = await frameIntervals(page, 301);
    figures[`frame_ms_median_${tag}`] = +quantile(intervals, 0.5).toFixed(2);
    figures[`frame_ms_p95_${tag}`] = +quantile(intervals, 0.95).toFixed(2);
    const prof = JSON.parse(await page.evaluate(() => window.wasmBindings.frame_profile()));
    // Every frame of the window, for looking at the outliers (not a figure).
    fs.writeFileSync(path.join(outDir, `profile-${tag}.json`),
      await page.evaluate(() => window.wasmBindings.frame_series()));
    const s0 = await status(page);
    figures[`profile_frames_${tag}`] = prof?.frames ?? null;
    figures[`cpu_ms_median_${tag}`] = prof?.cpu_ms ? +prof.cpu_ms[0].toFixed(2) : null;
    figures[`cpu_ms_p95_${tag}`] = prof?.cpu_ms ? +prof.cpu_ms[1].toFixed(2) : null;
    // Where the app's time goes (ms, median / p95 over the window's frames): the
    // simulation, the BRT slice, the plots' and the walker view's layout, the whole egui
    // frame (layout included), the app's `ui` (that and the status line), and the rest of
    // cpu_ms (eframe's end of the pass, tessellation and painting).
    for (const part of ['sim_ms', 'slice_ms', 'plots_ms', 'view_ms', 'show_ms', 'ui_ms', 'egui_ms']) {
      const v = prof?.[part];
      figures[`${part}_p50_${tag}`] = v ? +v[0].toFixed(2) : null;
      figures[`${part}_p95_${tag}`] = v ? +v[1].toFixed(2) : null;
    }
    check(s0 && s0.t > 0.5 && s0.steps > 0, `${tag}: the robot walks (t = ${s0?.t?.toFixed(2)}, steps = ${s0?.steps})`);
    if (!variant) {
      // A second window, traced (tracing's own cost stays out of the figures above).
      const tr = await threadCpuPerFrame(browser, page, 12000);
      figures.trace_frames_default = tr.cpu.length;
      figures.thread_cpu_ms_median_default = tr.cpu.length ? +quantile(tr.cpu, 0.5).toFixed(2) : null;
      figures.thread_cpu_ms_p95_default = tr.cpu.length ? +quantile(tr.cpu, 0.95).toFixed(2) : null;
      figures.frame_task_wall_ms_p95_default = tr.wall.length ? +quantile(tr.wall, 0.95).toFixed(2) : null;
      check(tr.cpu.length >= 30, `the trace timed ${tr.cpu.length} animation frames on the main thread`);
    }

    if (variant) await page.screenshot({ path: path.join(outDir, `screenshot-${tag}.png`) });
    if (variant === '?current') {
      // The current-velocities slice reaches 96x96 and keeps refreshing instead of restarting.
      await page.waitForFunction(() => (window.wasmBindings.request_status(), JSON.parse(document.getElementById('status').textContent)).slice?.n === 96,
        null, { timeout: 60000, polling: 500 }).catch(() => {});
      const sl = (await status(page)).slice;
      check(sl?.n === 96 && sl.current_velocities && sl.abandoned === 0,
        `current-velocities slice at 96x96, ${sl?.abandoned} restarts (${JSON.stringify(sl)})`);
      // Its caption is live: it shows the refresh's progress, or says done, or counts down
      // to the next refresh (one a few seconds), and it changes; never a frozen "0 %".
      const captions = [];
      for (let k = 0; k < 14; k++) {
        captions.push((await status(page)).slice?.caption ?? '');
        await page.waitForTimeout(400);
      }
      const percents = captions.map((c) => +(c.match(/(\d+) %/)?.[1] ?? (c.includes('done') ? 100 : -1)));
      const waits = captions.map((c) => +(c.match(/in (\d+\.\d) s/)?.[1] ?? -1));
      check(new Set(captions).size >= 2 && percents.some((p) => p > 0 || waits.some((w) => w >= 0))
          && captions.every((c, k) => percents[k] >= 0 || (waits[k] >= 0 && waits[k] <= 4.0)),
        `the current-velocities caption shows live progress (${[...new Set(captions)].slice(0, 4).join(' | ')})`);
      // A bundle fetched from dist/ runs in the slice worker too: the worker builds its value
      // from the bundle's files.
      await page.evaluate(() => window.wasmBindings.select_walker('heavy-hip'));
      await page.waitForFunction(() => {
        window.wasmBindings.request_status();
        const t = document.getElementById('status')?.textContent;
        return t && JSON.parse(t).walker === 'heavy-hip';
      }, null, { timeout: 30000, polling: 500 });
      let hw = null;
      for (let k = 0; k < 40 && !(hw?.slice?.worker?.cells_kept > 0); k++) {
        await page.waitForTimeout(500);
        hw = await status(page);
      }
      check(hw?.slice?.worker?.cells_kept > 0,
        `the slice worker computes the fetched heavy-hip bundle's current-velocities slice from its files (${hw?.slice?.worker?.cells_kept} cells)`);
    }
    if (!variant) {
      // Honest time: the achieved rate on the overlay against the page's clock.
      const a0 = await status(page); const w0 = Date.now();
      await page.waitForTimeout(3000);
      const a1 = await status(page); const w1 = Date.now();
      const measured = (a1.t - a0.t) / ((w1 - w0) / 1000);
      figures.sim_rate_measured = +measured.toFixed(3);
      figures.sim_rate_reported = a1.achieved_rate != null ? +a1.achieved_rate.toFixed(3) : null;
      check(a1.achieved_rate != null && Math.abs(a1.achieved_rate - measured) < 0.2 && a1.speed_line.includes('achieved'),
        `the overlay shows the achieved rate (${a1.speed_line}; measured ×${measured.toFixed(2)})`);
      // A far beta*: ArrowLeft steps (range / 20) from 0.13 down to about 0.09.
      await page.focus('#gaitreach_canvas');
      for (let k = 0; k < 11; k++) { await page.keyboard.press('ArrowLeft'); await page.waitForTimeout(50); }
      const g0 = await status(page);
      await page.waitForFunction((n) => (window.wasmBindings.request_status(), JSON.parse(document.getElementById('status').textContent)).steps >= n + 3,
        g0.steps, { timeout: 30000, polling: 200 }).catch(() => {});
      const g1 = await status(page);
      figures.beta_star_asked = +g1.beta_star.toFixed(4);
      figures.beta_active_after_3_steps = +g1.beta_active.toFixed(4);
      const moved = Math.abs(g1.beta_active - g0.beta_active) > 1e-6 || Math.abs(g1.beta_active - g1.beta_star) < 1e-6;
      const explained = /refused|B_feas empty/.test(g1.reason) && /Feasible now|no gait/.test(g1.reason);
      check(Math.abs(g1.beta_star - 0.09) < 0.003 && (moved || explained),
        `beta* ${g1.beta_star.toFixed(4)}: active ${g0.beta_active.toFixed(4)} -> ${g1.beta_active.toFixed(4)} in 3 steps; ${g1.reason}`);
      await page.screenshot({ path: path.join(outDir, 'screenshot-far-beta.png') });
    }
    if (!variant) {
      const png = decodePng(await page.screenshot({ path: path.join(outDir, 'screenshot.png') }));
      const colours = distinctColours(png);
      check(colours > 30, `canvas not blank (${colours} distinct colours)`);
      // The context the page made before eframe asked (app::web): no multisampling, depth or
      // stencil (with the default 4x MSAA, software WebGL's frames took twice as long).
      // getContext with the context's own type returns that context.
      const attrs = await page.evaluate(() => {
        const c = document.getElementById('gaitreach_canvas');
        const gl = c.getContext('webgl2') ?? c.getContext('webgl');
        return gl ? gl.getContextAttributes() : null;
      });
      check(attrs && attrs.antialias === false && attrs.depth === false && attrs.stencil === false,
        `WebGL context without MSAA, depth or stencil (${JSON.stringify(attrs)})`);

      // Pause (Space on the focused canvas), then drag from the hip forward.
      await page.focus('#gaitreach_canvas');
      await page.keyboard.press('Space');
      await page.waitForTimeout(1000);
      const before = await status(page);
      await page.waitForTimeout(1000);
      const still = await status(page);
      check(still.t === before.t, 'Space pauses the simulation');
      const [hx, hy] = still.hip_px;
      await page.mouse.move(hx, hy);
      await page.mouse.down();
      for (let k = 1; k <= 10; k++) { await page.mouse.move(hx + 9 * k, hy - 2 * k); await page.waitForTimeout(30); }
      await page.screenshot({ path: path.join(outDir, 'drag.png') });
      await page.mouse.up();
      await page.waitForFunction((n) => (window.wasmBindings.request_status(), JSON.parse(document.getElementById('status').textContent)).pushes > n,
        still.pushes, { timeout: 10000, polling: 'raf' }).catch(() => {});
      const after = await status(page);
      check(after.pushes === still.pushes + 1, `the drag applied one push (${still.pushes} → ${after.pushes})`);
      const ddq = after.last_ddq ?? [0, 0];
      check(Math.abs(after.x[2] - still.x[2] - ddq[0]) < 1e-9 && Math.abs(after.x[3] - still.x[3] - ddq[1]) < 1e-9
        && Math.hypot(ddq[0], ddq[1]) > 0.05,
        `the page reports the velocity jump Δdq = (${ddq.map((v) => v.toFixed(3)).join(', ')})`);
      // OSP control-step latency in this browser (the native bench's probe, paused page).
      const lat = await page.evaluate(() => JSON.parse(window.wasmBindings.osp_latency(1000)));
      check(!lat.error && lat.decisions === 1000 && lat.optimised > 0 && lat.mean_ms > 0,
        `OSP latency probe ran in wasm (${lat.error ?? `mean ${lat.mean_ms?.toFixed(3)} ms`})`);
      figures.osp_step_ms_mean_wasm = lat.mean_ms != null ? +lat.mean_ms.toFixed(4) : null;
      figures.osp_step_ms_median_wasm = lat.median_ms ?? null;
      figures.osp_step_ms_p95_wasm = lat.p95_ms ?? null;
      // The page's value kernel (SIMD128) gives the native bits at the fixed probe queries.
      const probe = await page.evaluate(() => JSON.parse(window.wasmBindings.value_probe()));
      const stored = JSON.parse(fs.readFileSync(path.join(path.dirname(new URL(import.meta.url).pathname),
        '..', 'tests', 'data', 'value_probe.json'), 'utf8'));
      const differ = Array.isArray(probe) ? probe.filter((b, i) => b !== stored[i]).length : -1;
      check(Array.isArray(probe) && probe.length === stored.length && differ === 0,
        `the page's values equal the native bits at ${stored.length} probe queries (${probe.error ?? `${differ} differ`})`);
      const shot = await page.evaluate(() => JSON.parse(window.wasmBindings.shooting_latency(40)));
      check(!shot.error && shot.states === 40 && shot.calls > 0 && shot.mean_ms >= 0,
        `shooting law closed loop ran in wasm (${shot.error ?? `mean ${shot.mean_ms?.toFixed(4)} ms per hold, max ${shot.max_ms?.toFixed(1)} ms`})`);
      figures.shooting_ms_per_hold_mean_wasm = shot.mean_ms != null ? +shot.mean_ms.toFixed(4) : null;
      figures.shooting_ms_p99_wasm = shot.p99_ms ?? null;
      figures.shooting_ms_max_wasm = shot.max_ms ?? null;
      await page.keyboard.press('Space');
      await page.waitForTimeout(500);
      const resumed = await status(page);
      check(resumed.t > after.t, 'Space resumes');

      // The walker picker: the shipped bundles in turn, then back to the paper's.
      const paper = await status(page);
      const switchTo = async (name) => {
        await page.evaluate((n) => window.wasmBindings.select_walker(n), name);
        await page.waitForFunction((n) => {
          window.wasmBindings.request_status();
          const t = document.getElementById('status')?.textContent;
          return t && JSON.parse(t).walker === n;
        }, name, { timeout: 30000, polling: 500 });
        await page.waitForTimeout(1500);
        return status(page);
      };
      // The picker lists what dist/ ships: walkers/index.json, fetched by the page.
      const shipped = JSON.parse(fs.readFileSync(path.join(distDir, 'walkers', 'index.json'), 'utf8')).walkers;
      check(JSON.stringify(paper.walker_choices) === JSON.stringify(['paper', ...shipped]),
        `the walker picker lists the embedded walker and dist/walkers/index.json's bundles (${JSON.stringify(paper.walker_choices)})`);
      const sl = await switchTo('short-legs');
      check(sl.walker === 'short-legs' && sl.leg_length_m === 0.8 && sl.t > 0.5 && !sl.fall,
        `the picker switched to the short-legs bundle and it walks (walker ${sl.walker}, l = ${sl.leg_length_m} m, t = ${sl.t?.toFixed(2)} s, fall ${sl.fall})`);
      const hh = await switchTo('heavy-hip');
      check(hh.walker === 'heavy-hip' && hh.t > 0.5 && !hh.fall
        && JSON.stringify(hh.beta_range) === '[0.08,0.16]' && Array.isArray(hh.feasible)
        && hh.beta_star >= 0.08 && hh.beta_star <= 0.16,
        `the heavy-hip bundle (fetched from dist/walkers/heavy-hip/) brings its own gait range ${JSON.stringify(hh.beta_range)} (paper ${JSON.stringify(paper.beta_range)}), β* ${hh.beta_star?.toFixed(4)} in it, B_feas over ${hh.feasible?.length ?? 'none'} feasible gaits, and walks (t = ${hh.t?.toFixed(2)} s)`);
      // The fetched bundle's value answers: its gait slice is computed.
      let hs = await status(page);
      for (let k = 0; k < 20 && !hs.slice?.finished; k++) { await page.waitForTimeout(500); hs = await status(page); }
      check(hs.slice?.finished === true && hs.slice?.n > 0,
        `the heavy-hip bundle's BRT slice is computed from its fetched value (${hs.slice?.n}x${hs.slice?.n}, finished ${hs.slice?.finished})`);
      const back = await switchTo('paper');
      check(back.leg_length_m === 1.0 && JSON.stringify(back.beta_range) === JSON.stringify(paper.beta_range),
        `and back to the paper walker (l = ${back.leg_length_m} m, β range ${JSON.stringify(back.beta_range)})`);
    }
    check(errors.length === 0, `${tag}: no console errors${errors.length ? ': ' + errors.join(' | ') : ''}`);
    await page.close();
  }

  // The layout at a phone, a small laptop and a large screen: every panel inside the
  // viewport, the walker at least 60 % of the width below 1200 px.
  for (const [w, hgt] of [[390, 844], [1024, 640], [1920, 1080]]) {
    const page = await browser.newPage({ viewport: { width: w, height: hgt } });
    await page.goto(base);
    await firstFrame(page);
    const first = await status(page);
    await page.waitForTimeout(6000);
    const s = await status(page);
    // The final layout from the first frame: no panel moves while the walk and the plots
    // fill in (the plots panel used to shrink to its content for the first 5–8 s).
    const moved = Object.keys(s.panels ?? {}).filter((k) => JSON.stringify(s.panels[k]) !== JSON.stringify(first?.panels?.[k]));
    check(first?.panels && moved.length === 0,
      `${w}x${hgt}: no layout change from the first frame to 6 s later${moved.length ? ' (moved: ' + moved.map((k) => `${k} ${JSON.stringify(first.panels[k])} → ${JSON.stringify(s.panels[k])}`).join('; ') + ')' : ''}`);
    await page.screenshot({ path: path.join(outDir, `screenshot-${w}x${hgt}.png`) });
    const outside = Object.entries(s.panels ?? {}).filter(([, r]) => r[0] < -0.5 || r[1] < -0.5 || r[2] > w + 0.5 || r[3] > hgt + 0.5);
    const walker = s.panels?.walker;
    const wide = walker ? (walker[2] - walker[0]) / w : 0;
    check(s.panels && outside.length === 0 && (w >= 1200 || wide >= 0.6),
      `${w}x${hgt}: ${s.layout} layout, walker ${(100 * wide).toFixed(0)} % wide${outside.length ? ', outside: ' + JSON.stringify(outside) : ''}`);
    await page.close();
  }

  // Real time through a recovery, and the preview against the panel (web/recovery.mjs).
  await recovery(browser, base, { check, figures });

  // Touch: a finger dragged from the hip pushes the robot (paused first), also in the
  // phone's scrolling column.
  for (const [w, hgt] of [[1024, 640], [390, 844]]) {
    const context = await browser.newContext({ viewport: { width: w, height: hgt }, hasTouch: true });
    const page = await context.newPage();
    const touchErrors = [];
    page.on('console', (m) => { if (m.type() === 'error') touchErrors.push(m.text()); });
    await page.goto(base);
    await firstFrame(page);
    await page.waitForTimeout(1000);
    await page.focus('#gaitreach_canvas');
    await page.keyboard.press('Space');
    await page.waitForTimeout(500);
    const s0 = await status(page);
    const [hx, hy] = s0.hip_px;
    const cdp = await context.newCDPSession(page);
    const touch = (type, pts) => cdp.send('Input.dispatchTouchEvent', { type, touchPoints: pts });
    await touch('touchStart', [{ x: hx, y: hy }]);
    for (let k = 1; k <= 10; k++) { await touch('touchMove', [{ x: hx + 8 * k, y: hy - 2 * k }]); await page.waitForTimeout(30); }
    await touch('touchEnd', []);
    await page.waitForFunction((n) => (window.wasmBindings.request_status(), JSON.parse(document.getElementById('status').textContent)).pushes > n,
      s0.pushes, { timeout: 10000, polling: 'raf' }).catch(() => {});
    const s1 = await status(page);
    check(s1.pushes === s0.pushes + 1, `${w}x${hgt}: a touch drag applied one push (${s0.pushes} → ${s1.pushes})`);
    // A tap on the hip pushes nothing.
    const [tx, ty] = s1.hip_px;
    await touch('touchStart', [{ x: tx, y: ty }]);
    await touch('touchMove', [{ x: tx + 2, y: ty }]);
    await touch('touchEnd', []);
    await page.waitForTimeout(500);
    const s2 = await status(page);
    check(s2.pushes === s1.pushes, `${w}x${hgt}: a tap pushed nothing (${s1.pushes} → ${s2.pushes})`);
    // A vertical swipe from the robot scrolls (on the phone, whose column scrolls) and
    // pushes nothing.
    const [vx, vy] = s2.hip_px;
    const panels0 = JSON.stringify(s2.panels);
    await touch('touchStart', [{ x: vx, y: vy }]);
    for (let k = 1; k <= 10; k++) { await touch('touchMove', [{ x: vx + 1, y: vy - 20 * k }]); await page.waitForTimeout(30); }
    await touch('touchEnd', []);
    await page.waitForTimeout(500);
    const s3 = await status(page);
    check(s3.pushes === s2.pushes && (w >= 1000 || JSON.stringify(s3.panels) !== panels0),
      `${w}x${hgt}: a vertical swipe ${JSON.stringify(s3.panels) !== panels0 ? 'scrolled' : 'did not scroll'} and pushed nothing (${s2.pushes} → ${s3.pushes})`);
    check(touchErrors.length === 0, `${w}x${hgt}: no console errors under touch${touchErrors.length ? ': ' + touchErrors.slice(0, 3).join(' | ') : ''}`);
    await context.close();
  }
} finally {
  await browser.close();
  server.close();
}
console.log('figures ' + JSON.stringify(figures));
fs.writeFileSync(path.join(outDir, 'figures.json'), JSON.stringify(figures, null, 2));
if (failures.length) { console.error(`${failures.length} check(s) failed`); process.exit(1); }
