// The page's frame cost by the trace alone, for comparing two builds with one instrument
// (an older build's page may lack the hooks web/e2e.mjs reads): serves DIST, opens the
// default page at 1400x900, waits for the first frame and 3 s more, traces SECONDS of
// walking and prints, as one JSON line, the number of animation frames and, over them, the
// main thread's CPU time per frame (median, p95; trace `tdur`) and the frame's wall time
// (median, p95; trace `dur`), in ms. The same figures as e2e.mjs's `thread_cpu_ms_*` and
// `frame_task_wall_ms_p95`. Alternate the builds' runs: the box's load moves them.
//
//   node web/frame-cpu.mjs DIST [SECONDS]
import path from 'node:path';
import { onDefaultPage, quantile, threadCpuPerFrame } from './page.mjs';

const dist = path.resolve(process.argv[2] ?? 'dist');
const seconds = +(process.argv[3] ?? 12);
if (!(seconds > 0)) {
  console.error('usage: node web/frame-cpu.mjs DIST [SECONDS > 0]');
  process.exit(2);
}

await onDefaultPage(dist, async (page, browser) => {
  const { cpu, wall } = await threadCpuPerFrame(browser, page, seconds * 1000);
  if (cpu.length === 0) {
    console.error('the trace holds no animation frame of the page: is it drawing?');
    process.exit(1);
  }
  const ms = (xs, q) => +quantile(xs, q).toFixed(2);
  console.log(JSON.stringify({
    dist, frames: cpu.length,
    thread_cpu_ms_median: ms(cpu, 0.5), thread_cpu_ms_p95: ms(cpu, 0.95),
    wall_ms_median: ms(wall, 0.5), wall_ms_p95: ms(wall, 0.95),
  }));
});
