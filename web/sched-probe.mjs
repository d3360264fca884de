// Where the cores go while the page runs, from the kernel's side: serves DIST on 127.0.0.1,
// opens the default page at 1400x900 in headless Chromium (as web/e2e.mjs does), waits for
// the first frame and 3 s more, then reads /proc/PID/task/TID/schedstat (time on a core,
// time runnable but waiting for one) and the context-switch counts of every thread of
// Chromium's processes before and after SECONDS. It prints, as JSON:
// - `cores_by_process`: cores used by each process type (the GPU process holds the
//   software rasteriser, SwiftShader, whose workers are named `Thread<NN>`);
// - `page_main_thread`: the renderer's main thread (where eframe's frame runs), per frame
//   of the app's profile over the window: ms on a core, ms waiting for a core, and
//   voluntary (it slept) and involuntary (it was preempted) switches;
// - `threads`: every thread above 1 % of a core, busiest first.
// Linux only. It measures the machine as much as the page: run it beside web/e2e.mjs when
// eframe's wall-clock `cpu_ms` and the trace's thread CPU time disagree.
//
//   node web/sched-probe.mjs DIST [SECONDS]
import fs from 'node:fs';
import path from 'node:path';
import { onDefaultPage } from './page.mjs';

const dist = path.resolve(process.argv[2] ?? 'dist');
const seconds = +(process.argv[3] ?? 8);
if (!(seconds > 0)) {
  console.error(`SECONDS must be a positive number, not ${process.argv[3]}`);
  process.exit(2);
}

// One reading of every Chromium thread: key `type:pid:tid:name`.
function readThreads() {
  const out = {};
  for (const pid of fs.readdirSync('/proc').filter((d) => /^\d+$/.test(d))) {
    let cmd;
    try { cmd = fs.readFileSync(`/proc/${pid}/cmdline`, 'utf8'); } catch { continue; }
    if (!cmd.includes('chromium')) continue;
    const type = (cmd.match(/--type=([a-z-]+)/) ?? [null, 'browser'])[1];
    let tids;
    try { tids = fs.readdirSync(`/proc/${pid}/task`); } catch { continue; }
    for (const tid of tids) {
      try {
        const task = `/proc/${pid}/task/${tid}`;
        const [run, wait] = fs.readFileSync(`${task}/schedstat`, 'utf8').trim().split(' ').map(Number);
        const name = fs.readFileSync(`${task}/comm`, 'utf8').trim();
        const status = fs.readFileSync(`${task}/status`, 'utf8');
        const vol = +status.match(/^voluntary_ctxt_switches:\s+(\d+)/m)[1];
        const inv = +status.match(/^nonvoluntary_ctxt_switches:\s+(\d+)/m)[1];
        out[`${type}:${pid}:${tid}:${name}`] = { type, name, run, wait, vol, inv, main: pid === tid };
      } catch { /* the thread ended between the listing and the read */ }
    }
  }
  return out;
}

await onDefaultPage(dist, async (page) => {
  await page.evaluate(() => window.wasmBindings.reset_profile());
  const before = readThreads();
  const t0 = process.hrtime.bigint();
  await page.waitForTimeout(seconds * 1000);
  const after = readThreads();
  const dt = Number(process.hrtime.bigint() - t0) / 1e9;
  const profile = JSON.parse(await page.evaluate(() => window.wasmBindings.frame_profile()));

  const threads = [];
  const coresByProcess = {};
  let pageMain = null;
  for (const [key, b] of Object.entries(after)) {
    const a = before[key];
    if (!a) continue;
    const d = { run: (b.run - a.run) / 1e9, wait: (b.wait - a.wait) / 1e9, vol: b.vol - a.vol, inv: b.inv - a.inv };
    coresByProcess[b.type] = +((coresByProcess[b.type] ?? 0) + d.run / dt).toFixed(3);
    if (b.type === 'renderer' && b.main && (!pageMain || d.run > pageMain.run)) pageMain = d;
    if (d.run / dt > 0.01) {
      threads.push({ thread: key, cores: +(d.run / dt).toFixed(3), waiting: +(d.wait / dt).toFixed(3), voluntary: d.vol, involuntary: d.inv });
    }
  }
  threads.sort((x, y) => y.cores - x.cores);
  const frames = profile.frames;
  const perFrame = (x) => (frames > 0 ? +(x / frames).toFixed(3) : null);
  console.log(JSON.stringify({
    seconds: +dt.toFixed(2),
    frames,
    cores_by_process: coresByProcess,
    page_main_thread: pageMain && {
      run_ms_per_frame: perFrame(pageMain.run * 1e3),
      wait_ms_per_frame: perFrame(pageMain.wait * 1e3),
      voluntary_per_frame: perFrame(pageMain.vol),
      involuntary_per_frame: perFrame(pageMain.inv),
    },
    threads,
  }, null, 1));
});
