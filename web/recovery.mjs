// Real time through a push recovery: the simulated time per wall second in the 3 s after a
// push (up to a fall) against steady walking in the same page, for a moderate push, one
// that leaves no gait feasible and one that fells the walker. Each push is dragged from the
// hip at the gait's fixed point (paused, reset) and the walk resumed, so every run pushes
// the same state; the preview's claim while dragging (`#status` `preview`) must equal the
// panel's snapshot at x+ (`at_push`). The B_feas-emptying drag grows until the preview
// shows no feasible gait.
//
// Used by web/e2e.mjs; standalone it compares pages (before / after a change) in one run:
//   node web/recovery.mjs DIST [DIST ...] [--ppm PX_PER_M]
// (--ppm for a page whose status line has no px_per_m; the checks of fields a page lacks
// are skipped there.)
import { serve, launch, firstFrame, status } from './page.mjs';
import path from 'node:path';
import url from 'node:url';

// [wall ms, simulated s, fall, pushes] at every animation frame for `ms`.
const series = (page, ms) => page.evaluate((ms) => new Promise((resolve) => {
  const out = []; const w0 = performance.now();
  const f = () => {
    const s = JSON.parse(document.getElementById('status').textContent);
    out.push([performance.now(), s.t, s.fall, s.pushes]);
    window.wasmBindings.request_status();
    if (performance.now() - w0 < ms) requestAnimationFrame(f); else resolve(out);
  };
  window.wasmBindings.request_status();
  requestAnimationFrame(() => requestAnimationFrame(f));
}), ms);

// The rate up to the first sample that shows a fall (the clock stops there).
const rateOf = (ser) => {
  let end = ser.findIndex((r) => r[2] != null);
  if (end < 0) end = ser.length - 1;
  const [a, b] = [ser[0], ser[end]];
  return { rate: (b[1] - a[1]) / ((b[0] - a[0]) / 1000), sim_s: b[1] - a[1], fell: ser[end][2] };
};

// `chosen`: impulses by push name for a page whose status line has no preview (the
// B_feas-emptying drag then takes the impulse another page's preview chose).
export async function recovery(browser, base, { check, figures, ppm = null, tag = '', chosen = {} }) {
  const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
  const errors = [];
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  await page.goto(base);
  await firstFrame(page);
  await page.waitForTimeout(2000);
  const steady = rateOf(await series(page, 3000)).rate;
  figures[`recovery_steady_rate${tag}`] = +steady.toFixed(3);
  const pushes = [
    ['moderate', [0.35], () => true],
    ['bfeas_empty', [0.6, 0.8, 1.0, 1.3, 1.6, 2.0, 2.5], (s) => s.preview?.feasible?.length === 0],
    ['fall', [-0.6], () => true],
  ];
  for (const [name, impulses, enough] of pushes) {
    // The same state every run: paused, reset to the gait's fixed point, the push dragged
    // and applied there, then resumed (a push dragged on a walking robot pauses it too:
    // tests/app_ui.rs).
    await page.focus('#gaitreach_canvas');
    for (let k = 0; k < 3 && !(await status(page)).speed_line.includes('PAUSED'); k++) {
      await page.keyboard.press('Space');
    }
    await page.keyboard.press('r');
    await page.waitForTimeout(300);
    const s0 = await status(page);
    const [hx, hy] = s0.hip_px;
    const pxPerM = s0.px_per_m ?? ppm;
    figures[`recovery_px_per_m${tag}`] = pxPerM;
    await page.mouse.move(hx, hy);
    await page.mouse.down();
    let held = s0; let impulse = 0; let x = hx;
    const tries = !('preview' in s0) && chosen[name] != null ? [chosen[name]] : impulses;
    for (const p of tries) {
      const to = hx + (p / 4.0) * pxPerM;
      for (let k = 1; k <= 6; k++) { await page.mouse.move(x + ((to - x) * k) / 6, hy); await page.waitForTimeout(25); }
      x = to; impulse = p;
      held = await status(page);
      if (enough(held)) break;
    }
    await page.mouse.up();
    await page.waitForFunction((n) => (window.wasmBindings.request_status(), JSON.parse(document.getElementById('status').textContent)).pushes > n,
      held.pushes, { timeout: 10000, polling: 'raf' }).catch(() => {});
    const pushed = await status(page);
    await page.keyboard.press('Space');
    const ser = await series(page, 3500);
    // From the first frame that simulated after the resume.
    const from = ser.findIndex((r) => r[1] > pushed.t);
    const start = from > 0 ? from - 1 : from;
    const after = start >= 0 ? ser.slice(start).filter((r) => r[0] - ser[start][0] <= 3000) : [];
    const r = after.length > 1 ? rateOf(after) : { rate: 0, sim_s: 0, fell: null };
    const s1 = await status(page);
    figures[`recovery_impulse_${name}${tag}`] = impulse;
    chosen[name] = chosen[name] ?? impulse;
    figures[`recovery_rate_${name}${tag}`] = +r.rate.toFixed(3);
    figures[`recovery_sim_s_${name}${tag}`] = +r.sim_s.toFixed(2);
    check(pushed.pushes > held.pushes && from >= 0 && r.rate >= 0.8 * steady,
      `${name} push (${impulse} N s): ×${r.rate.toFixed(2)} in the 3 s after it (steady ×${steady.toFixed(2)}; ${r.sim_s.toFixed(2)} s simulated${r.fell ? ', then ' + r.fell : ''})`);
    if ('at_push' in s1) {
      const same = JSON.stringify(held.preview) === JSON.stringify(s1.at_push);
      check(same, `${name}: the preview (${held.preview?.feasible?.length} gaits feasible, β* certified ${held.preview?.certified}) equals the panel at x+ (${s1.at_push?.feasible?.length}, ${s1.at_push?.certified})`);
      if (name === 'bfeas_empty') check(s1.at_push?.feasible?.length === 0, `${name}: no gait feasible after it`);
    }
    if (name === 'fall') check(r.fell != null, `${name}: the walker fell (${r.fell})`);
  }
  check(errors.length === 0, `recovery page: no console errors${errors.length ? ': ' + errors.join(' | ') : ''}`);
  await page.close();
}

if (import.meta.url === url.pathToFileURL(process.argv[1]).href) {
  const args = process.argv.slice(2);
  const k = args.indexOf('--ppm');
  // A page without px_per_m takes the one given, else the previous page's (same layout).
  let ppm = k >= 0 ? +args.splice(k, 2)[1] : null;
  const browser = await launch();
  const figures = {};
  const chosen = {};
  const check = (ok, what) => console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}`);
  try {
    for (const dist of args) {
      const server = await serve(path.resolve(dist));
      console.log(`== ${dist}`);
      const tag = `_${path.basename(path.resolve(dist, '..'))}`;
      await recovery(browser, `http://127.0.0.1:${server.address().port}/`, { check, figures, ppm, tag, chosen });
      ppm = ppm ?? figures[`recovery_px_per_m${tag}`];
      server.close();
    }
  } finally {
    await browser.close();
  }
  console.log('figures ' + JSON.stringify(figures));
}
