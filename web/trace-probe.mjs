// Where the browser's own threads spend each frame, from Chromium's trace: serves DIST on
// 127.0.0.1, opens the default page at 1400x900 (as web/e2e.mjs does), waits for the first
// frame and 3 s more, records SECONDS of a trace in CATEGORIES (comma-separated) and prints,
// for the page's main thread (CrRendererMain), the GPU process's main thread (CrGpuMain),
// the display compositor (VizCompositorThread) and the software rasteriser's workers
// (`Thread<NN>`), the trace events' self time per frame of the app's profile, largest
// first. A complete event's self time is its duration less that of the events nested in it
// on the same thread.
//
//   node web/trace-probe.mjs DIST [SECONDS] [CATEGORIES] [TOP]
//
// The default categories show the page's frame loop (its waits on the GPU process);
// `gpu,gpu.service,disabled-by-default-gpu.service,gpu.angle,toplevel` shows what the GPU
// process does with each frame (ANGLE on SwiftShader's Vulkan).
import path from 'node:path';
import { onDefaultPage, traceEvents } from './page.mjs';

const dist = path.resolve(process.argv[2] ?? 'dist');
const seconds = +(process.argv[3] ?? 5);
const categories = (process.argv[4] ?? 'toplevel,blink,cc,gpu,viz,v8,devtools.timeline').split(',').filter(Boolean);
const top = +(process.argv[5] ?? 15);
if (!(seconds > 0) || !(top > 0) || categories.length === 0) {
  console.error('usage: node web/trace-probe.mjs DIST [SECONDS > 0] [CATEGORIES] [TOP > 0]');
  process.exit(2);
}
const THREADS = /^(CrRendererMain|CrGpuMain|VizCompositorThread|Thread<\d+>)$/;

// Self time (µs) by event name of one thread's complete events.
function selfTimes(events) {
  events.sort((a, b) => a.ts - b.ts || b.dur - a.dur);
  const self = new Map();
  const open = [];
  for (const e of events) {
    while (open.length && open[open.length - 1].ts + open[open.length - 1].dur <= e.ts) open.pop();
    const parent = open[open.length - 1];
    if (parent) {
      const nested = Math.min(e.dur, parent.ts + parent.dur - e.ts);
      self.set(parent.name, (self.get(parent.name) ?? 0) - nested);
    }
    self.set(e.name, (self.get(e.name) ?? 0) + e.dur);
    open.push(e);
  }
  return self;
}

await onDefaultPage(dist, async (page, browser) => {
  await page.evaluate(() => window.wasmBindings.reset_profile());
  const trace = await traceEvents(browser, page, seconds * 1000, categories);
  const frames = JSON.parse(await page.evaluate(() => window.wasmBindings.frame_profile())).frames;
  if (!(frames > 0)) throw new Error('the page drew no frame while tracing');

  const names = new Map();
  for (const e of trace) {
    if (e.ph === 'M' && e.name === 'thread_name') names.set(`${e.pid}:${e.tid}`, e.args.name);
  }
  const byThread = new Map();
  for (const e of trace) {
    if (e.ph !== 'X' || e.dur == null) continue;
    const key = `${e.pid}:${e.tid}`;
    if (!THREADS.test(names.get(key) ?? '')) continue;
    if (!byThread.has(key)) byThread.set(key, []);
    byThread.get(key).push(e);
  }
  console.log(`${frames} frames in ${seconds} s; categories ${categories.join(',')}`);
  for (const [key, events] of byThread) {
    const self = selfTimes(events);
    const total = [...self.values()].reduce((a, b) => a + b, 0);
    console.log(`\n${names.get(key)} (${key}): ${(total / 1e3 / frames).toFixed(2)} ms a frame in events`);
    for (const [name, us] of [...self].sort((a, b) => b[1] - a[1]).slice(0, top)) {
      console.log(`  ${(us / 1e3 / frames).toFixed(3).padStart(8)} ms  ${name}`);
    }
  }
});
