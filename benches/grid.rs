//! Grid-solver benchmark (a bench binary, not a timed test): the convergence tables of the
//! validation problems at finer grids than CI runs, and the cost of the walker's
//! characteristics and DP steps per node (single thread), from which the default grid's
//! time is projected. The default-grid run itself is `gaitreach grid` (see
//! reports/grid/README.md).
//!
//! `cargo bench --bench grid`

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::hint::black_box;
use std::time::Instant;

use gaitreach::gait::Library;
use gaitreach::reach::TargetFamily;
use gaitreach::reach::grid::{
    Axes, DoubleIntegrator, Remap, SolveOptions, Speed1d, System, WalkerSystem, solve,
};
use gaitreach::walker::{State, flow, rk4};

fn speed1d_table() {
    println!("speed1d: x' = u (1 + x²/2), |u| <= 1, target |x| <= 0.2, T = 1, box [-3, 3]");
    println!(
        "{:>6} {:>8} {:>10} {:>10} {:>12}",
        "n", "dt", "max err", "mean err", "boundary err"
    );
    let sys = Speed1d::new(0.2);
    for n in [21, 41, 81, 161, 321, 641] {
        let axes = Axes::new([-3.0], [3.0], [n]).expect("axes");
        let dt = 10.0 / (n - 1) as f64;
        let opts = SolveOptions {
            dt,
            horizon: 1.0,
            cap: 100.0,
            save_times: vec![],
            active: None,
        };
        let sol = solve(&sys, &axes, &opts, &|_| {}).expect("solve");
        let v = sol.final_values();
        let (mut max, mut sum, mut k) = (0.0f64, 0.0, 0);
        let mut crossing = f64::NAN;
        for i in 0..n {
            let x = axes.node(i)[0];
            if i + 1 < n && x >= 0.0 && v[i] <= 0.0 && v[i + 1] > 0.0 {
                let (a, b) = (f64::from(v[i]), f64::from(v[i + 1]));
                crossing = x + axes.spacing()[0] * a / (a - b);
            }
            if x.abs() <= 2.0 {
                let e = (f64::from(v[i]) - sys.exact(1.0, x)).abs();
                max = max.max(e);
                sum += e;
                k += 1;
            }
        }
        println!(
            "{n:>6} {dt:>8.4} {max:>10.3e} {:>10.3e} {:>12.3e}",
            sum / k as f64,
            (crossing - sys.boundary(1.0)).abs()
        );
    }
}

fn double_integrator_table() {
    println!(
        "double integrator: x'' = u, |u| <= 1, target T*(x) <= 0.5, T = 1, box [-3, 3]², scored on [-1.2, 1.2]²"
    );
    println!(
        "{:>6} {:>8} {:>10} {:>10} {:>14}",
        "n", "dt", "max err", "mean err", "misclassified"
    );
    let sys = DoubleIntegrator::new(0.5);
    for n in [21, 41, 81, 161, 321] {
        let axes = Axes::new([-3.0, -3.0], [3.0, 3.0], [n, n]).expect("axes");
        let dt = 10.0 / (n - 1) as f64;
        let opts = SolveOptions {
            dt,
            horizon: 1.0,
            cap: 100.0,
            save_times: vec![],
            active: None,
        };
        let sol = solve(&sys, &axes, &opts, &|_| {}).expect("solve");
        let v = sol.final_values();
        let (mut max, mut sum, mut k, mut inside, mut wrong) = (0.0f64, 0.0, 0, 0, 0);
        for (i, &vi) in v.iter().enumerate() {
            let x = axes.node(i);
            if x[0].abs() > 1.2 || x[1].abs() > 1.2 {
                continue;
            }
            let e = sys.exact(1.0, &x);
            max = max.max((f64::from(vi) - e).abs());
            sum += (f64::from(vi) - e).abs();
            k += 1;
            inside += usize::from(e <= 0.0);
            wrong += usize::from((vi <= 0.0) != (e <= 0.0));
        }
        println!(
            "{n:>6} {dt:>8.4} {max:>10.3e} {:>10.3e} {:>14.4}",
            sum / k as f64,
            wrong as f64 / inside as f64
        );
    }
}

fn per_op(label: &str, count: usize, f: impl FnOnce()) -> f64 {
    let t0 = Instant::now();
    f();
    let ns = t0.elapsed().as_secs_f64() * 1e9 / count as f64;
    println!("{label:>44}: {ns:>9.1} ns");
    ns
}

fn walker_costs() {
    let lib = Library::embedded().expect("embedded gait library");
    let params = lib.params();
    let cfg = {
        let mut c = lib.sim_config();
        c.max_step_s = f64::INFINITY;
        c
    };
    let fam = TargetFamily::new(lib);
    let target = fam.at(0.13).expect("gait 0.13");
    let axes = Axes::new(
        gaitreach::reach::DOMAIN_LO,
        gaitreach::reach::DOMAIN_HI,
        [41, 81, 81, 81],
    )
    .expect("axes");
    // A deterministic spread of default-grid nodes.
    let picks: Vec<[f64; 4]> = (0..4000usize)
        .map(|k| axes.node((k * 5_452_391) % axes.len()))
        .collect();
    println!("walker, single thread, per call (4000 default-grid nodes):");
    let n = picks.len();
    per_op("rk4 step (1 ms)", n, || {
        for x in &picks {
            black_box(rk4(&params, &State::from(*x), 4.0, 1e-3));
        }
    });
    per_op("walker::flow over 1 ms", n, || {
        for x in &picks {
            let mut s = State::from(*x);
            let mut t = 0.0;
            black_box(flow(&params, &cfg, &mut s, &mut t, 4.0, 1e-3));
        }
    });
    per_op("exact l(x; 0.13), reach::Target", n, || {
        for x in &picks {
            black_box(target.value(x));
        }
    });
    let index = gaitreach::reach::grid::TargetIndex::new(&target, fam.weights, fam.radius);
    per_op("exact l, grid::TargetIndex", n, || {
        for x in &picks {
            black_box(index.value(x));
        }
    });
    per_op("min(l, 1), grid::TargetIndex", n, || {
        for x in &picks {
            black_box(index.value_capped(x, 1.0));
        }
    });
    per_op("min(l, 1), the scalar scan (reference)", n, || {
        for x in &picks {
            black_box(index.value_capped_reference(x, 1.0));
        }
    });
    // Near the orbit, where the shooting rollouts spend their queries.
    let gait = fam.library().gait(0.13).expect("gait");
    let near: Vec<[f64; 4]> = (0..4000usize)
        .map(|k| {
            let s = gait.orbit[(k * 7919) % gait.orbit.len()];
            std::array::from_fn(|r| s[r] + 0.02 * (((k * (r + 3)) % 17) as f64 / 8.0 - 1.0))
        })
        .collect();
    per_op("l near the orbit, grid::TargetIndex", n, || {
        for x in &near {
            black_box(index.value_capped(x, 0.0));
        }
    });
    per_op("l near the orbit, the scalar scan (reference)", n, || {
        for x in &near {
            black_box(index.value_capped_reference(x, 0.0));
        }
    });
    for (hold, remap) in [
        (1e-3, Remap::Characteristic),
        (2e-3, Remap::Characteristic),
        (1e-3, Remap::Off),
    ] {
        let sys = WalkerSystem::new(
            &fam,
            0.13,
            WalkerSystem::bang_zero_bang(&params),
            hold,
            remap,
        )
        .expect("system");
        let ns = per_op(
            &format!(
                "node: 3 characteristics, RK4 {} ms, remap {}",
                hold * 1e3,
                remap.name()
            ),
            n,
            || {
                for x in &picks {
                    for &u in sys.controls() {
                        black_box(sys.characteristic(x, sys.target_capped(x, 1.0), u, 0.05, 1.0));
                    }
                }
            },
        );
        println!(
            "{:>44}  projected default grid setup: {:.0} core-s",
            "",
            ns * 1e-9 * axes.len() as f64
        );
    }
    // DP step cost on a small grid (setup excluded).
    let sys = WalkerSystem::new(
        &fam,
        0.13,
        WalkerSystem::bang_zero_bang(&params),
        1e-3,
        Remap::Characteristic,
    )
    .expect("system");
    let small = Axes::new(
        gaitreach::reach::DOMAIN_LO,
        gaitreach::reach::DOMAIN_HI,
        [11, 21, 21, 21],
    )
    .expect("axes");
    let opts = SolveOptions {
        dt: 0.05,
        horizon: 0.5,
        cap: 1.0,
        save_times: vec![],
        active: None,
    };
    let sol = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool")
        .install(|| solve(&sys, &small, &opts, &|_| {}).expect("solve"));
    let ns_step = sol.stats.dp_s * 1e9 / (sol.stats.steps * small.len()) as f64;
    println!(
        "{:>44}: {ns_step:>9.1} ns/node/step; projected default grid: {:.1} core-s per DP step",
        "DP step (11x21x21x21, 1 thread)",
        ns_step * 1e-9 * axes.len() as f64
    );
}

fn main() {
    speed1d_table();
    println!();
    double_integrator_table();
    println!();
    walker_costs();
}
