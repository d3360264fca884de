//! The grid solver on problems with known answers: the error shrinks under refinement.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use gaitreach::reach::grid::{Axes, DoubleIntegrator, SolveOptions, Speed1d, solve};

const T: f64 = 1.0;

/// Max and mean |V - V_exact| over the nodes in `|x|_∞ <= inner`, and the share of those
/// nodes whose BRT membership is wrong.
struct Errors {
    max: f64,
    mean: f64,
    misclassified: f64,
}

fn speed1d(n: usize) -> (Errors, f64) {
    let sys = Speed1d::new(0.2);
    let axes = Axes::new([-3.0], [3.0], [n]).unwrap();
    let steps = (n - 1) / 10;
    let opts = SolveOptions {
        dt: T / steps as f64,
        horizon: T,
        cap: 100.0,
        save_times: vec![],
        active: None,
    };
    let sol = solve(&sys, &axes, &opts, &|_| {}).unwrap();
    let v = sol.final_values();
    let (mut max, mut sum, mut k, mut wrong) = (0.0f64, 0.0, 0, 0);
    for (i, &vi) in v.iter().enumerate() {
        let x = axes.node(i)[0];
        if x.abs() > 2.0 {
            continue;
        }
        let e = sys.exact(T, x);
        max = max.max((f64::from(vi) - e).abs());
        sum += (f64::from(vi) - e).abs();
        k += 1;
        if (vi <= 0.0) != (e <= 0.0) {
            wrong += 1;
        }
    }
    // Boundary of the BRT on the positive side: the zero crossing of the interpolant.
    let h = axes.spacing()[0];
    let mut crossing = f64::NAN;
    for i in 0..n - 1 {
        let (a, b) = (f64::from(v[i]), f64::from(v[i + 1]));
        let xa = axes.node(i)[0];
        if xa >= 0.0 && a <= 0.0 && b > 0.0 {
            crossing = xa + h * a / (a - b);
        }
    }
    let boundary_error = (crossing - sys.boundary(T)).abs();
    (
        Errors {
            max,
            mean: sum / k as f64,
            misclassified: wrong as f64 / k as f64,
        },
        boundary_error,
    )
}

fn double_integrator(n: usize) -> Errors {
    let sys = DoubleIntegrator::new(0.5);
    let axes = Axes::new([-3.0, -3.0], [3.0, 3.0], [n, n]).unwrap();
    let steps = (n - 1) / 10;
    let opts = SolveOptions {
        dt: T / steps as f64,
        horizon: T,
        cap: 100.0,
        save_times: vec![],
        active: None,
    };
    let sol = solve(&sys, &axes, &opts, &|_| {}).unwrap();
    let v = sol.final_values();
    let (mut max, mut sum, mut k, mut inside, mut wrong) = (0.0f64, 0.0, 0, 0, 0);
    for (i, &vi) in v.iter().enumerate() {
        let x = axes.node(i);
        if x[0].abs() > 1.2 || x[1].abs() > 1.2 {
            continue;
        }
        let e = sys.exact(T, &x);
        max = max.max((f64::from(vi) - e).abs());
        sum += (f64::from(vi) - e).abs();
        k += 1;
        if e <= 0.0 {
            inside += 1;
        }
        if (vi <= 0.0) != (e <= 0.0) {
            wrong += 1;
        }
    }
    Errors {
        max,
        mean: sum / k as f64,
        misclassified: wrong as f64 / inside.max(1) as f64,
    }
}

#[test]
fn speed1d_converges_under_refinement() {
    let runs: Vec<(Errors, f64)> = [21, 41, 81, 161].iter().map(|&n| speed1d(n)).collect();
    for (n, (e, b)) in [21, 41, 81, 161].iter().zip(&runs) {
        eprintln!(
            "speed1d n={n}: max {:.2e} mean {:.2e} boundary {:.2e} miscl {:.3}",
            e.max, e.mean, b, e.misclassified
        );
    }
    for w in runs.windows(2) {
        assert!(w[1].0.mean < w[0].0.mean, "mean error must shrink");
        assert!(w[1].1 < w[0].1 * 0.8, "boundary error must shrink");
    }
    let last = &runs[runs.len() - 1];
    assert!(last.0.max < 0.02, "max error {}", last.0.max);
    assert!(last.1 < 0.01, "boundary error {}", last.1);
}

#[test]
fn double_integrator_converges_under_refinement() {
    let ns = [21, 41, 81];
    let runs: Vec<Errors> = ns.iter().map(|&n| double_integrator(n)).collect();
    for (n, e) in ns.iter().zip(&runs) {
        eprintln!(
            "double integrator n={n}: max {:.3e} mean {:.3e} misclassified {:.4}",
            e.max, e.mean, e.misclassified
        );
    }
    for w in runs.windows(2) {
        assert!(w[1].mean < 0.75 * w[0].mean, "mean error must shrink");
        assert!(
            w[1].misclassified < w[0].misclassified,
            "BRT error must shrink"
        );
    }
    // T* ~ 2 sqrt(|p|) near the origin is not Lipschitz, so the value converges slowly
    // (order ~0.6); the BRT boundary converges at first order.
    assert!(runs[2].mean < 0.08, "mean error {}", runs[2].mean);
    assert!(
        runs[2].misclassified < 0.2,
        "misclassified {}",
        runs[2].misclassified
    );
}

#[test]
fn value_is_non_increasing_in_time_and_starts_at_the_target() {
    let sys = DoubleIntegrator::new(0.5);
    let axes = Axes::new([-3.0, -3.0], [3.0, 3.0], [31, 31]).unwrap();
    let opts = SolveOptions {
        dt: 0.1,
        horizon: 1.0,
        cap: 100.0,
        save_times: vec![0.0, 0.5],
        active: None,
    };
    let sol = solve(&sys, &axes, &opts, &|_| {}).unwrap();
    assert_eq!(sol.times.len(), 3);
    for (i, v0) in sol.values[0].iter().enumerate() {
        let l = DoubleIntegrator::min_time(&axes.node(i)) - 0.5;
        assert!((f64::from(*v0) - l).abs() < 1e-5);
        assert!(sol.values[1][i] <= *v0 && sol.values[2][i] <= sol.values[1][i]);
    }
}

/// The narrow band: a band holding every node whose value drops below the cap gives the
/// full solve's values exactly; a narrower band can only raise values (an inner estimate of
/// the BRT, never an outer one); and a band that is not a sorted node list is refused.
#[test]
fn a_narrow_band_is_exact_where_it_holds_the_sub_cap_nodes_and_inner_elsewhere() {
    let sys = DoubleIntegrator::new(0.5);
    let axes = Axes::new([-3.0, -3.0], [3.0, 3.0], [81, 81]).unwrap();
    let cap = 0.4;
    let opts = |active| SolveOptions {
        dt: 0.125,
        horizon: T,
        cap,
        save_times: vec![0.5],
        active,
    };
    let full = solve(&sys, &axes, &opts(None), &|_| {}).unwrap();
    let v = full.final_values();
    // V is non-increasing in t, so the nodes below the cap at T are those below it ever.
    let below: Vec<u32> = (0..v.len() as u32)
        .filter(|&i| v[i as usize] < cap as f32)
        .collect();
    assert!(
        below.len() > 100 && below.len() < v.len() / 2,
        "{}",
        below.len()
    );
    let banded = solve(&sys, &axes, &opts(Some(below.clone())), &|_| {}).unwrap();
    assert_eq!(banded.stats.active_nodes, below.len());
    assert_eq!(
        banded.values, full.values,
        "a band of the sub-cap nodes is exact"
    );

    // Half of that band: values only go up, and the BRT shrinks.
    let half: Vec<u32> = below.iter().copied().filter(|i| i % 2 == 0).collect();
    let cut = solve(&sys, &axes, &opts(Some(half)), &|_| {}).unwrap();
    let (a, b) = (cut.final_values(), full.final_values());
    assert!(a.iter().zip(b).all(|(x, y)| x >= y));
    assert!(cut.nodes_inside() < full.nodes_inside());

    for bad in [vec![3, 2], vec![1, 1], vec![v.len() as u32]] {
        assert!(solve(&sys, &axes, &opts(Some(bad)), &|_| {}).is_err());
    }
}
