//! Walker benchmark (a bench binary, not a timed test): dynamics evaluations per second
//! (with the ratio of the two-lane `sin_cos` pair over the scalar reference, measured
//! alternately in the same run) and simulated seconds per wall second under π0, single
//! thread. Median of 9 runs. Then where a closed-loop hold's time goes: one dynamics
//! evaluation and one RK4 step each fed its own output (latency, as in the loop, where
//! RK4's stages run in sequence, unlike the throughput figure above), and π0's torque.
//!
//! `cargo bench --bench walker`

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::hint::black_box;
use std::time::Instant;

use gaitreach::control::{IoLin, RolloutOptions, rollout};
use gaitreach::gait::Library;
use gaitreach::walker::{Sim, State, rk4};

fn median(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[0], v[v.len() - 1])
}

fn main() {
    let lib = Library::embedded().expect("embedded gait library");
    let params = lib.params();
    let gait = lib.gait(0.13).expect("gait 0.13");

    // Dynamics evaluations: the two-lane sin_cos pair against the scalar reference
    // (the same bits), alternating, so both see the same machine.
    let n = 2_000_000;
    let eval = |reference: bool| {
        let mut x = State::new(0.1, -0.2, -0.6, 0.3);
        let t0 = Instant::now();
        for i in 0..n {
            let xs = black_box(&x);
            let a = if reference {
                params.accel_split_reference(xs)
            } else {
                params.accel_split(xs)
            };
            let d = a.derivative(xs, (i % 7) as f64 * 0.1);
            x[2] += d[2] * 1e-12;
        }
        black_box(x);
        n as f64 / t0.elapsed().as_secs_f64()
    };
    let (mut fast, mut slow) = (Vec::new(), Vec::new());
    for _ in 0..9 {
        fast.push(eval(false));
        slow.push(eval(true));
    }
    let ratios: Vec<f64> = fast.iter().zip(&slow).map(|(f, s)| f / s).collect();
    let (m, lo, hi) = median(fast);
    println!("dynamics evaluations: {m:.3e}/s (min {lo:.3e}, max {hi:.3e})");
    let (m, lo, hi) = median(slow);
    println!("  scalar sin_cos reference: {m:.3e}/s (min {lo:.3e}, max {hi:.3e})");
    let (m, lo, hi) = median(ratios);
    println!("  two-lane over scalar: {m:.2}x (min {lo:.2}x, max {hi:.2}x)");

    // Closed loop under π0.
    let sim_s = 20.0;
    let runs: Vec<f64> = (0..9)
        .map(|_| {
            let mut sim = Sim::new(params, lib.sim_config(), gait.fixed_point);
            let mut ctrl = IoLin::new(params, gait.vc, lib.gains());
            let t0 = Instant::now();
            let r = rollout(
                &mut sim,
                &mut ctrl,
                &[],
                RolloutOptions {
                    duration_s: sim_s,
                    max_steps: None,
                    record: false,
                },
                |_, _| {},
            );
            assert!(r.fall.is_none(), "the gait fell in the benchmark");
            sim_s / t0.elapsed().as_secs_f64()
        })
        .collect();
    let (m, lo, hi) = median(runs);
    println!("closed loop under π0 (1 ms hold): {m:.0}x real time (min {lo:.0}x, max {hi:.0}x)");

    // Latency: each call fed the last one's output, so nothing overlaps. A tiny step keeps
    // the state near the fixed point for all calls.
    let n = 1_000_000;
    let per_call_ns = |f: &dyn Fn(State) -> State| {
        let mut x = gait.fixed_point;
        let t0 = Instant::now();
        for _ in 0..n {
            x = f(black_box(x));
        }
        black_box(x);
        t0.elapsed().as_secs_f64() * 1e9 / n as f64
    };
    let pi0 = IoLin::new(params, gait.vc, lib.gains());
    let a0 = params.accel_split(&gait.fixed_point);
    let (mut eval_ns, mut rk4_ns, mut pi0_ns) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..9 {
        eval_ns.push(per_call_ns(&|x| {
            let d = params.accel_split(&x).derivative(&x, 0.1);
            State::new(x[0], x[1] + d[2] * 1e-15, x[2], x[3])
        }));
        rk4_ns.push(per_call_ns(&|x| rk4(&params, &x, 0.1, 1e-9)));
        pi0_ns.push(per_call_ns(&|x| {
            let u = pi0.torque_from(&x, &a0);
            State::new(x[0], x[1], x[2] + u * 1e-15, x[3])
        }));
    }
    let hold_ns = 1e6 / m;
    let (e, _, _) = median(eval_ns);
    let (r, _, _) = median(rk4_ns);
    let (p, _, _) = median(pi0_ns);
    println!(
        "one closed-loop hold {hold_ns:.0} ns: a dynamics evaluation {e:.1} ns in sequence, \
         an RK4 step {r:.1} ns, π0's torque {p:.1} ns; the rest {:.0} ns",
        hold_ns - r - p
    );
}
