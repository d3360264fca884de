// CPU profile of the page's main thread (the app's wasm and JS) while the robot walks:
// serves DIST on 127.0.0.1, opens the default page at 1400x900 in headless Chromium (as
// web/e2e.mjs does), waits for the first frame and 3 s more, records SECONDS of the V8
// sampling profiler and prints the top functions by self time, and self time grouped by
// the crate of each wasm function (the part of its name before `::`).
//
//   node web/profile.mjs DIST [SECONDS] [TOP]
import path from 'node:path';
import { onDefaultPage } from './page.mjs';

const dist = path.resolve(process.argv[2] ?? 'dist');
const seconds = +(process.argv[3] ?? 6);
const top = +(process.argv[4] ?? 40);
await onDefaultPage(dist, async (page) => {
  const cdp = await page.context().newCDPSession(page);
  await cdp.send('Profiler.enable');
  await cdp.send('Profiler.setSamplingInterval', { interval: 200 });
  await cdp.send('Profiler.start');
  await page.waitForTimeout(seconds * 1000);
  const { profile } = await cdp.send('Profiler.stop');
  const dt = new Map();
  for (let i = 0; i < profile.samples.length; i++) {
    dt.set(profile.samples[i], (dt.get(profile.samples[i]) ?? 0) + (profile.timeDeltas[i] ?? 0));
  }
  const self = new Map();
  const crate = new Map();
  let total = 0;
  for (const n of profile.nodes) {
    const us = dt.get(n.id) ?? 0;
    const name = n.callFrame.functionName || `(${n.callFrame.url.split('/').pop() || 'native'})`;
    if (name === '(idle)' || name === '(program)') continue;
    total += us;
    self.set(name, (self.get(name) ?? 0) + us);
    // A Rust symbol's crate, with or without its `[hash]` disambiguator (`core[c593…]::`).
    const m = name.match(/^<?([A-Za-z_][A-Za-z0-9_]*)(?:\[[0-9a-f]+\])?::/);
    const wasm = n.callFrame.url.startsWith('wasm://') || n.callFrame.url.endsWith('.wasm');
    const c = m ? m[1] : wasm || /^\$?func/.test(name) ? 'wasm (other)' : `js/${name.startsWith('(') ? name : 'other'}`;
    crate.set(c, (crate.get(c) ?? 0) + us);
  }
  const ms = (us) => (us / 1000).toFixed(1).padStart(8);
  console.log(`busy (non-idle) ${ms(total)} ms of ${seconds * 1000} ms recorded`);
  console.log('\nby crate:');
  for (const [c, us] of [...crate].sort((a, b) => b[1] - a[1]).slice(0, 20)) console.log(`${ms(us)} ms ${(100 * us / total).toFixed(1).padStart(5)} %  ${c}`);
  console.log(`\ntop ${top} by self time:`);
  for (const [f, us] of [...self].sort((a, b) => b[1] - a[1]).slice(0, top)) console.log(`${ms(us)} ms ${(100 * us / total).toFixed(1).padStart(5)} %  ${f.slice(0, 150)}`);
});
