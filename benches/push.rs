//! The live simulation's CPU cost through a push recovery (a bench binary, not a timed
//! test), native, one thread: the embedded default weights, the app's default controller
//! (OSP + gait switching, `OspConfig::interactive`), the app's harness without egui.
//!
//! It walks 4 s, then for each push (small, moderate, one that leaves no gait feasible, one
//! that fells the walker) resets, walks 2 s, pushes from the hip and runs the next 3 s of
//! 60 fps frames, twice: without a CPU budget (`SimHarness::update`, the batch law, every
//! search to its end) and with the page's (`update_within` with `SIM_FRAME_MS` on the real
//! clock: the search pauses when its share of the frame is spent). Per frame it records
//! the CPU time: the median, p95, max and the frames over `SIM_FRAME_MS`; and the
//! simulated time the 3 s of frames achieved (the page's rate, if drawing took no time).
//!
//! `cargo bench --bench push --features app`

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::time::Instant;

use gaitreach::app::harness::{Action, PushSpec, SIM_FRAME_MS, SimHarness};
use gaitreach::app::{default_config, p50_p95};

const DT: f64 = 1.0 / 60.0;

fn frames(h: &mut SimHarness, seconds: f64, budgeted: bool) -> Vec<f64> {
    let n = (seconds / DT).round() as usize;
    let epoch = Instant::now();
    let now = move || epoch.elapsed().as_secs_f64() * 1e3;
    (0..n)
        .map(|_| {
            let t0 = Instant::now();
            if budgeted {
                h.update_within(DT, Some((SIM_FRAME_MS, &now)));
            } else {
                h.update(DT);
            }
            t0.elapsed().as_secs_f64() * 1e3
        })
        .collect()
}

fn report(label: &str, ms: &[f64]) {
    let (p50, p95) = p50_p95(ms.iter().copied()).unwrap_or((f64::NAN, f64::NAN));
    let max = ms.iter().copied().fold(0.0, f64::max);
    let over = ms.iter().filter(|m| **m > SIM_FRAME_MS).count();
    let total: f64 = ms.iter().sum();
    println!(
        "  {label:<34} p50 {p50:6.3} ms  p95 {p95:6.3} ms  max {max:7.2} ms  \
         over {SIM_FRAME_MS} ms: {over:3} of {}  total {total:7.1} ms",
        ms.len()
    );
}

fn main() {
    let live = gaitreach::app::assets::load_live(&default_config()).expect("embedded assets");
    let mut h = live.harness;
    println!("controller: {}", h.controller_kind().label());
    report("steady walking (4 s)", &frames(&mut h, 4.0, false));
    for (budgeted, impulse_label, impulse) in [false, true].into_iter().flat_map(|b| {
        [
            ("small push", [0.25, 0.0]),
            ("moderate push", [0.6, 0.0]),
            ("B_feas-emptying push", [1.2, 0.0]),
            ("felling push", [3.0, 0.0]),
        ]
        .map(|(l, i)| (b, l, i))
    }) {
        let label = format!(
            "{impulse_label} ({})",
            if budgeted { "page budget" } else { "no budget" }
        );
        h.queue(Action::Reset);
        frames(&mut h, 2.0, false);
        let spec = PushSpec {
            on_stance_leg: true,
            along_m: 0.0,
            impulse_ns: impulse,
        };
        let preview = h.preview_push(&spec);
        let feasible = preview.feasible.iter().filter(|f| f.2).count();
        h.queue(Action::Push(spec));
        let t_push = h.sim().t;
        let ms = frames(&mut h, 3.0, budgeted);
        println!(
            "{label}: impulse {impulse:?} N s, Δdq = ({:.3}, {:.3}), feasible in preview {feasible}/{}, \
             then {} steps, fall {:?}; 3 s of frames simulated {:.2} s",
            preview.ddq[0],
            preview.ddq[1],
            preview.feasible.len(),
            h.sim().steps,
            h.fall(),
            h.sim().t - t_push,
        );
        report("  first 0.5 s after", &ms[..30]);
        report("  3 s after", &ms);
    }
}
