//! OSP, time to reach, Algorithm 1, feasible sets and calibration statistics, on
//! synthetic value functions with known answers.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::Arc;

use gaitreach::control::calibration::{
    ScenarioOutcome, ScenarioSettings, Z_95, required_samples, scenario_levels, wilson,
};
use gaitreach::control::osp::{OneStepQuery, control_set, osp_choose};
use gaitreach::control::{
    Calibration, Controller, Desired, GaitSwitching, Observation, Osp, OspConfig, Selection,
    feasible_gaits, select_gait,
};
use gaitreach::gait::Library;
use gaitreach::reach::{TargetFamily, ValueFunction, ValueQuery};
use gaitreach::walker::{State, flow};
use rand::{Rng, SeedableRng};

/// `V(t, x; β) = f(x, β) - rate · t`.
struct Synthetic<F: Fn(&[f64; 4], f64) -> f64> {
    f: F,
    rate: f64,
}

impl<F: Fn(&[f64; 4], f64) -> f64> ValueFunction for Synthetic<F> {
    fn horizon(&self) -> f64 {
        0.5
    }
    fn beta_range(&self) -> (f64, f64) {
        (0.072, 0.145)
    }
    fn values(&self, q: &[ValueQuery]) -> Vec<f64> {
        q.iter()
            .map(|q| (self.f)(&q.x, q.beta) - self.rate * q.t)
            .collect()
    }
}

fn lib() -> Library {
    Library::embedded().unwrap()
}

#[test]
fn bisection_finds_the_time_to_reach() {
    let vf = Synthetic {
        f: |x: &[f64; 4], _| x[0],
        rate: 2.0,
    };
    for &a in &[0.0, 0.05, 0.3, 0.9999, 1.2, -0.1] {
        let x = [a, 0.0, 0.0, 0.0];
        let t = vf.time_to_reach(&x, 0.1, 1e-4);
        let expected = (a / 2.0).clamp(0.0, 0.5);
        assert!(
            (t - expected).abs() <= 1e-4 + 1e-12,
            "a {a}: {t} vs {expected}"
        );
        assert!(vf.value(t, &x, 0.1) <= 0.0 || t == 0.5);
    }
}

#[test]
fn osp_picks_the_minimiser_of_the_predicted_value() {
    let lib = lib();
    let (params, sim) = (lib.params(), lib.sim_config());
    let x = State::new(0.1, -0.2, -0.7, 0.3);
    let controls = control_set(4.0, 17);
    // Gait 0.13, t_i = 0, a 5 ms period; ties to `u_tie`.
    let query = |u_tie: f64| OneStepQuery {
        params: &params,
        sim: &sim,
        x,
        t_in_step: 0.0,
        beta: 0.13,
        ttr: 0.0,
        period_s: 0.005,
        controls: &controls,
        u_tie,
    };
    assert_eq!(controls.len(), 17);
    assert_eq!((controls[0], controls[16], controls[8]), (-4.0, 4.0, 0.0));
    // V = dq2: the hip torque drives dq2 directly, so the most negative torque wins.
    let down = Synthetic {
        f: |x: &[f64; 4], _| x[3],
        rate: 0.0,
    };
    let u = osp_choose(&down, &query(0.0)).unwrap().torque;
    assert_eq!(u, -4.0);
    let up = Synthetic {
        f: |x: &[f64; 4], _| -x[3],
        rate: 0.0,
    };
    let u = osp_choose(&up, &query(0.0)).unwrap().torque;
    assert_eq!(u, 4.0);
    // An interior optimum: the predicted dq2 of u = 1.5 is the value's minimum.
    let mut xp = x;
    let mut tis = 0.0;
    flow(&params, &sim, &mut xp, &mut tis, 1.5, 0.005);
    let aim = xp[3];
    let bowl = Synthetic {
        f: move |x: &[f64; 4], _| (x[3] - aim).powi(2),
        rate: 0.0,
    };
    let c = osp_choose(&bowl, &query(0.0)).unwrap();
    let (u, v) = (c.torque, c.objective);
    assert_eq!(u, 1.5);
    assert!(v < 1e-20);
    // Ties go to the torque nearest the tie-breaker (π0's).
    let flat = Synthetic {
        f: |_: &[f64; 4], _| 1.0,
        rate: 0.0,
    };
    let u = osp_choose(&flat, &query(2.2)).unwrap().torque;
    assert_eq!(u, 2.0);
}

/// OSP on gait 0.13 over `V(t, x; β) = dq2` (no decay in `t`).
fn osp_on_dq2(lib: &Library) -> Osp {
    let targets = Arc::new(TargetFamily::new(lib.clone()));
    let vf: gaitreach::control::SharedValue = Arc::new(Synthetic {
        f: |x: &[f64; 4], _| x[3],
        rate: 0.0,
    });
    Osp::new(vf, targets, 0.13, OspConfig::default()).unwrap()
}

#[test]
fn osp_hands_over_to_pi0_inside_the_target() {
    let lib = lib();
    let mut osp = osp_on_dq2(&lib);
    let g = lib.gait(0.13).unwrap();
    let obs = Observation::at(0.0, 0.0, 0, g.fixed_point);
    let d = osp.decide(&obs);
    assert!(d.target_value <= 0.0 && d.handed_to_pi0);
    let pi0 = gaitreach::control::IoLin::new(lib.params(), g.vc, lib.gains());
    assert_eq!(d.torque, pi0.torque(&g.fixed_point));
    // Outside the target it optimises and holds its torque for one period.
    let far = Observation::at(0.0, 0.0, 0, State::new(0.1, -0.1, -0.2, 1.0));
    let u0 = osp.control(&far);
    assert_eq!(u0, -4.0);
    assert!(!osp.last.handed_to_pi0);
    let later = Observation { t: 0.003, ..far };
    assert_eq!(osp.control(&later), u0);
}

/// A value noted by the caller (the switching check's `V(T, x; β)`) stands in for the
/// query only when it is that query bit for bit: the same instant, state and gait.
#[test]
fn a_noted_value_answers_only_its_own_query() {
    let lib = lib();
    let mut osp = osp_on_dq2(&lib);
    let x: [f64; 4] = lib.gait(0.13).unwrap().fixed_point.into();
    let fresh = osp.value_at_horizon(0.01, &x, 0.13);
    assert_eq!(fresh, x[3]);
    osp.note_value(0.01, x, 0.13, -7.0);
    assert_eq!(osp.value_at_horizon(0.01, &x, 0.13), -7.0);
    // Another instant, gait or state (one ulp away) is queried afresh.
    assert_eq!(osp.value_at_horizon(0.011, &x, 0.13), fresh);
    assert_eq!(osp.value_at_horizon(0.01, &x, 0.12), fresh);
    let mut y = x;
    y[0] = f64::from_bits(y[0].to_bits() + 1);
    assert_eq!(osp.value_at_horizon(0.01, &y, 0.13), fresh);
    // Inside the target, the decision at the noted instant records the noted value.
    let obs = Observation::at(0.01, 0.0, 0, State::from(x));
    assert_eq!(osp.decide(&obs).value_at_horizon, -7.0);
    // Outside the target, a noted value outside the BRT answers the decision (no time to
    // reach: T); one inside it does not spare the chain, which the time to reach needs.
    let far = [0.1, -0.1, -0.2, 1.0];
    let obs = Observation::at(0.02, 0.0, 0, State::from(far));
    osp.note_value(0.02, far, 0.13, 3.0);
    let d = osp.decide(&obs);
    assert!(d.target_value > 0.0);
    assert_eq!((d.value_at_horizon, d.ttr), (3.0, osp.vf.horizon()));
    osp.note_value(0.02, far, 0.13, -2.0);
    assert_eq!(osp.decide(&obs).value_at_horizon, far[3]);
}

/// `V(T, x; β) = |β - q1| - 0.01`: feasible only for gaits near the current stance angle.
fn step_length_value() -> impl ValueFunction + Send + Sync {
    Synthetic {
        f: |x: &[f64; 4], beta| (beta - x[0]).abs() - 0.01,
        rate: 0.0,
    }
}

#[test]
fn algorithm_1_keeps_switches_or_reports_infeasible() {
    let lib = lib();
    let betas = lib.betas();
    let vf = step_length_value();
    let calib = Calibration::uncalibrated(0.5);
    // Desired gait feasible: kept.
    let x = [0.1, -0.2, -0.7, 0.3];
    let s = select_gait(&vf, &calib, &x, 0.105, &betas);
    assert!(s.kept_desired && s.feasible && s.beta == 0.105);
    // Desired gait infeasible: the library gait nearest q1 = 0.1.
    let s = select_gait(&vf, &calib, &x, 0.145, &betas);
    assert!(!s.kept_desired && s.feasible);
    let nearest = betas
        .iter()
        .copied()
        .min_by(|a, b| (a - 0.1).abs().total_cmp(&(b - 0.1).abs()))
        .unwrap();
    assert_eq!(s.beta, nearest);
    // No gait feasible: reported, the least infeasible returned.
    let far = [0.3, -0.6, -0.7, 0.3];
    let s = select_gait(&vf, &calib, &far, 0.072, &betas);
    assert!(!s.feasible);
    assert_eq!(s.beta, 0.145);
    // A calibrated level shrinks the feasible set.
    let mut strict = Calibration::uncalibrated(0.5);
    strict.levels = vec![gaitreach::control::calibration::Level {
        beta: 0.1,
        delta: -0.009,
        certified: true,
        rounds: vec![],
        verification: None,
        wall_time_s: 0.0,
        proposal: None,
    }];
    assert_eq!(strict.delta(0.13), -0.009);
    let s = select_gait(&vf, &strict, &x, 0.105, &betas);
    assert!(
        !s.kept_desired,
        "0.105 is 0.005 from q1: inside V ≤ 0 but not V ≤ δ"
    );
    let feas = feasible_gaits(&vf, &calib, &x, 101);
    assert_eq!(feas.len(), 101);
    for (b, m) in &feas {
        assert_eq!(*m <= 0.0, (b - 0.1).abs() <= 0.01);
    }
}

#[test]
fn gait_switching_follows_a_per_step_schedule_and_logs_switches() {
    let lib = lib();
    let targets = Arc::new(TargetFamily::new(lib.clone()));
    // Everything feasible: the switcher must follow the commanded sequence at strikes.
    let vf: gaitreach::control::SharedValue = Arc::new(Synthetic {
        f: |_: &[f64; 4], _| -1.0,
        rate: 0.0,
    });
    let osp = Osp::new(vf, targets, 0.1, OspConfig::default()).unwrap();
    let mut sw = GaitSwitching::new(
        osp,
        Desired::PerStep(vec![0.1, 0.12, 0.14]),
        Calibration::uncalibrated(0.5),
    );
    let x = State::new(0.1, -0.2, -0.7, 0.3);
    let mut obs = Observation::at(0.0, 0.0, 0, x);
    sw.control(&obs);
    assert_eq!(sw.active_beta(), Some(0.1));
    for (step, expected) in [(1usize, 0.12), (2, 0.14), (3, 0.14)] {
        sw.on_impact(&x, step);
        obs.t += 0.6;
        obs.step = step;
        sw.control(&obs);
        assert_eq!(sw.active_beta(), Some(expected));
    }
    assert_eq!(sw.events.len(), 2);
    assert!(sw.events.iter().all(|e| e.feasible));
}

#[test]
fn scenario_bound_and_wilson_interval() {
    // The exact binomial tail: the smallest N whose tail is below conf, and never more
    // than the explicit bound (2/ε)(ln(1/conf) + 1 + k).
    use gaitreach::control::calibration::binomial_tail;
    for k in [0, 3, 20, 40] {
        let n = required_samples(0.05, 1e-6, k);
        assert!(binomial_tail(n, k, 0.05) <= 1e-6, "k {k}: N {n}");
        assert!(
            binomial_tail(n - 1, k, 0.05) > 1e-6,
            "k {k}: N {n} is not the smallest"
        );
        let explicit = ((2.0 / 0.05) * ((1e6f64).ln() + 1.0 + k as f64)).ceil() as usize;
        assert!(n <= explicit, "k {k}: {n} > {explicit}");
    }
    // k = 0: (1 - ε)^N ≤ conf, N = ⌈ln conf / ln(1 - ε)⌉ = 270.
    assert_eq!(required_samples(0.05, 1e-6, 0), 270);
    assert!(required_samples(0.05, 1e-6, 3) > 270);
    // The tail against a direct sum for a small case: P(Bin(10, 0.5) ≤ 2) = 56/1024.
    assert!((binomial_tail(10, 2, 0.5) - 56.0 / 1024.0).abs() < 1e-12);
    let [lo, hi] = wilson(95, 100, Z_95);
    assert!(
        (lo - 0.888).abs() < 0.002 && (hi - 0.978).abs() < 0.002,
        "{lo} {hi}"
    );
    assert_eq!(wilson(0, 0, Z_95), [0.0, 1.0]);
}

/// A sampler of values `v ~ U(-1, δ]`, each sample being its own value.
fn uniform_values(seed: u64) -> impl FnMut(f64, usize) -> (Vec<(f64, f64)>, usize) {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    move |delta, n| {
        let v = (0..n)
            .map(|_| {
                let v = rng.random_range(-1.0..=delta);
                (v, v)
            })
            .collect();
        (v, n)
    }
}

#[test]
fn calibration_recovers_a_known_safe_level() {
    // Samples are values v ~ U(-1, δ]; a rollout succeeds iff v < -0.3. The procedure must
    // lower δ to just below the smallest violating value seen (≈ -0.3) and then certify.
    let settings = |samples, outliers, max_rounds, verify_samples| ScenarioSettings {
        samples,
        outliers,
        max_rounds,
        verify_samples,
    };
    let ScenarioOutcome {
        delta,
        certified,
        rounds,
        verification,
    } = scenario_levels(
        uniform_values(3),
        |v: &f64| *v < -0.3,
        settings(593, 0, 5, 1000),
    );
    assert!(certified);
    // Just below the smallest violator sampled, which lies barely above -0.3.
    assert!(delta < -0.299 && delta > -0.31, "δ = {delta}");
    assert!(rounds[0].violations > 0 && rounds.last().unwrap().violations == 0);
    let v = verification.unwrap();
    // The guarantee is statistical: violating fraction ≤ ε = 0.05 (here ≈ 0.03 %).
    assert_eq!(v.samples, 1000);
    assert!(v.rate >= 0.95 && v.ci95[0] <= v.rate && v.rate <= v.ci95[1]);
    // With k outliers allowed the level may stay higher.
    // Success probability 0.999 everywhere: k = 5 usually certifies at δ = 0.
    let flaky = |v: &f64| ((v * 1e6).round() as i64) % 1000 != 0;
    let ScenarioOutcome {
        delta, certified, ..
    } = scenario_levels(uniform_values(4), flaky, settings(700, 5, 3, 0));
    assert!(certified && delta == 0.0, "δ {delta}");
}

#[test]
fn early_stopping_rounds_find_the_same_lowest_violations_as_judging_all() {
    use gaitreach::control::calibration::lowest_violations;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(17);
    // Values in [-1, 0]; violations dense near 0 (as near a BRT's boundary), a few deep.
    let batch: Vec<(u64, f64)> = (0..1559u64)
        .map(|i| (i, -rng.random::<f64>().powi(2)))
        .collect();
    let bad = |s: &u64| {
        let v = batch[*s as usize].1;
        v > -0.05 || s.is_multiple_of(97)
    };
    let mut all: Vec<f64> = batch.iter().filter(|(s, _)| bad(s)).map(|p| p.1).collect();
    all.sort_by(f64::total_cmp);
    assert!(
        all.len() > 41,
        "the fixture needs more than k + 1 violations"
    );
    for stop in [1, 8, 41] {
        let calls = AtomicUsize::new(0);
        let judge = |s: &u64| {
            calls.fetch_add(1, Ordering::Relaxed);
            !bad(s)
        };
        let (low, judged) = lowest_violations(&batch, &judge, stop);
        assert_eq!(low[..stop], all[..stop], "stop {stop}");
        assert_eq!(calls.load(Ordering::Relaxed), judged);
        assert!(judged < batch.len(), "stop {stop}: judged all {judged}");
    }
    // Fewer violations than the stopping count: every sample is judged.
    let (low, judged) = lowest_violations(&batch, &|s: &u64| !bad(s), all.len() + 1);
    assert_eq!((low, judged), (all, batch.len()));
}

#[test]
fn proposal_box_covers_its_points_with_a_margin_inside_the_domain() {
    use gaitreach::control::calibration::{Proposal, TEST_DOMAIN_HI, TEST_DOMAIN_LO};
    let xs = [
        [0.0, 0.1, -0.5, 0.2],
        [0.1, -0.1, -0.3, 1.0],
        [0.05, 0.0, -0.4, 0.4],
    ];
    let p = Proposal::around(&xs, 0.5, &gaitreach::walker::StateBox::PAPER_TEST).unwrap();
    for r in 0..4 {
        let (lo, hi) = xs
            .iter()
            .fold((f64::MAX, f64::MIN), |a, x| (a.0.min(x[r]), a.1.max(x[r])));
        let w = hi - lo;
        assert!((p.lo[r] - (lo - 0.5 * w).max(TEST_DOMAIN_LO[r])).abs() < 1e-12);
        assert!((p.hi[r] - (hi + 0.5 * w).min(TEST_DOMAIN_HI[r])).abs() < 1e-12);
    }
    let vol: f64 = (0..4)
        .map(|r| (p.hi[r] - p.lo[r]) / (TEST_DOMAIN_HI[r] - TEST_DOMAIN_LO[r]))
        .product();
    assert!((p.volume_fraction - vol).abs() < 1e-12 && vol > 0.0 && vol < 1.0);
    assert!(Proposal::around(&[], 0.5, &gaitreach::walker::StateBox::PAPER_TEST).is_none());
}

#[test]
fn nearest_feasible_policy_approaches_the_desired_gait() {
    use gaitreach::control::{SwitchPolicy, select_gait_with};
    let lib = lib();
    let betas = lib.betas();
    let vf = step_length_value();
    let calib = Calibration::uncalibrated(0.5);
    // V(T, x; β) = |β − q1| − 0.01: gaits within 0.01 of q1 = 0.1 are feasible.
    let x = [0.1, -0.2, -0.7, 0.3];
    let paper = select_gait_with(&vf, &calib, &x, 0.145, &betas, SwitchPolicy::SmallestMargin);
    let near = select_gait_with(
        &vf,
        &calib,
        &x,
        0.145,
        &betas,
        SwitchPolicy::NearestFeasible,
    );
    assert!(paper.feasible && near.feasible && !near.kept_desired);
    // The paper's rule takes the deepest gait (nearest q1); the variant the feasible gait
    // nearest β* = 0.145, which lies above the paper's choice and within 0.01 of q1.
    let feasible: Vec<f64> = betas
        .iter()
        .copied()
        .filter(|b| (b - 0.1).abs() - 0.01 <= 0.0)
        .collect();
    let highest = feasible.iter().copied().fold(f64::MIN, f64::max);
    assert_eq!(near.beta, highest);
    assert!(near.beta > paper.beta, "{} vs {}", near.beta, paper.beta);
    // Desired gait feasible: both keep it; nothing feasible: both report the least infeasible.
    for p in [SwitchPolicy::SmallestMargin, SwitchPolicy::NearestFeasible] {
        let s = select_gait_with(&vf, &calib, &x, 0.105, &betas, p);
        assert!(s.kept_desired && s.beta == 0.105);
        let far = [0.3, -0.6, -0.7, 0.3];
        let s = select_gait_with(&vf, &calib, &far, 0.072, &betas, p);
        assert!(!s.feasible && s.beta == 0.145);
    }
}

/// A value function that counts the queries it answers.
struct Counting<V> {
    inner: V,
    queries: std::sync::atomic::AtomicUsize,
}

impl<V: ValueFunction> ValueFunction for Counting<V> {
    fn horizon(&self) -> f64 {
        self.inner.horizon()
    }
    fn beta_range(&self) -> (f64, f64) {
        self.inner.beta_range()
    }
    fn values(&self, q: &[ValueQuery]) -> Vec<f64> {
        self.queries
            .fetch_add(q.len(), std::sync::atomic::Ordering::Relaxed);
        self.inner.values(q)
    }
}

/// Algorithm 1 given the active gait's value (which the switching check computes at every
/// control instant) selects what it selects without it, and queries neither that gait nor
/// β* again; a known value is taken at its word.
#[test]
fn algorithm_1_reuses_the_known_values() {
    use gaitreach::control::{SwitchPolicy, select_gait_known, select_gait_with};
    use std::sync::atomic::Ordering::Relaxed;
    let lib = lib();
    let betas = lib.betas();
    let n = betas.len();
    let vf = Counting {
        inner: step_length_value(),
        queries: Default::default(),
    };
    let calib = Calibration::uncalibrated(0.5);
    let count = |f: &dyn Fn() -> Selection| {
        vf.queries.store(0, Relaxed);
        let s = f();
        (s, vf.queries.load(Relaxed))
    };
    let t = vf.horizon();
    let mut switched = 0;
    for x in [
        [0.1, -0.2, -0.7, 0.3],
        [0.3, -0.6, -0.7, 0.3],
        [0.08, -0.1, 0.2, 1.0],
    ] {
        // β* = the active gait (the usual case), then another library gait.
        for (star, active) in [
            (betas[16], betas[16]),
            (betas[20], betas[2]),
            (0.105, betas[9]),
        ] {
            for policy in [SwitchPolicy::SmallestMargin, SwitchPolicy::NearestFeasible] {
                let (fresh, q_fresh) =
                    count(&|| select_gait_with(&vf, &calib, &x, star, &betas, policy));
                let v = vf.inner.value(t, &x, active);
                let (reused, q_reused) = count(&|| {
                    select_gait_known(&vf, &calib, &x, star, &betas, policy, Some((active, v)))
                });
                assert_eq!(fresh, reused, "x {x:?}, β* {star}, active {active}");
                if fresh.kept_desired && fresh.feasible {
                    assert_eq!(q_fresh, 1);
                    assert_eq!(q_reused, usize::from(star != active));
                } else {
                    switched += 1;
                    // β* is asked once (not again as a candidate); with the known value,
                    // only where it is not the active gait, and neither again among the
                    // candidates.
                    let in_lib = usize::from(betas.contains(&star));
                    let known = betas
                        .iter()
                        .filter(|b| **b == star || **b == active)
                        .count();
                    assert_eq!(q_fresh, 1 + n - in_lib, "β* {star}");
                    assert_eq!(
                        q_reused,
                        usize::from(star != active) + n - known,
                        "β* {star}"
                    );
                }
            }
        }
    }
    assert!(switched > 0, "no case left β*");
    // Taken at its word: a (false) deep value for 0.145 at a state far from it selects it.
    let far = [0.3, -0.6, -0.7, 0.3];
    let s = select_gait_known(
        &vf,
        &calib,
        &far,
        0.072,
        &betas,
        SwitchPolicy::SmallestMargin,
        Some((betas[n - 1], -1.0)),
    );
    assert!(s.feasible && s.beta == betas[n - 1], "{s:?}");
}

/// Under switching, a decision asks `V(T)` of each gait once: the active gait's value
/// serves the exit check, Algorithm 1 (β* = the active gait) and OSP's own decision (outside
/// every BRT, so no time to reach), at a strike and mid-step alike; the rest is Algorithm 1's
/// candidates (the library's gaits; the paper's β* = 0.13 is not one of them, 0.1304 is)
/// and the one-step rule's 17 predictions.
#[test]
fn a_switching_decision_asks_each_gait_once() {
    use std::sync::atomic::Ordering::Relaxed;
    let lib = lib();
    let betas = lib.betas();
    let n = betas.len();
    for star in [0.13, betas[16]] {
        let counting = Arc::new(Counting {
            inner: step_length_value(),
            queries: Default::default(),
        });
        let vf: gaitreach::control::SharedValue = counting.clone();
        let targets = Arc::new(TargetFamily::new(lib.clone()));
        let osp = Osp::new(vf, targets, star, OspConfig::default()).unwrap();
        let mut sw = GaitSwitching::new(osp, Desired::Fixed(star), Calibration::uncalibrated(0.5));
        // q1 = 0.25: 0.1 or more from every gait, infeasible for all (|β − q1| − 0.01 > 0).
        let x = State::new(0.25, -0.3, -0.5, 0.3);
        let candidates = n - usize::from(betas.contains(&star));
        for (t, what) in [
            (0.0, "the first decision (a strike check)"),
            (0.005, "mid-step"),
        ] {
            counting.queries.store(0, Relaxed);
            sw.control(&Observation::at(t, t, 0, x));
            assert_eq!(
                counting.queries.load(Relaxed),
                1 + candidates + 17,
                "β* {star}, {what}"
            );
            assert!(sw.no_feasible_gait() && sw.events.is_empty(), "{what}");
            assert!(!sw.last_decision().handed_to_pi0, "{what}");
        }
    }
}

/// The plan search spread over control calls (the app's law) still finds the plans: from
/// test-grid states the shipped value calls inside BRT(0.13), it reaches the target within
/// T about as often as the search that runs to its end in one call.
#[test]
fn a_search_spread_over_calls_still_reaches_the_target() {
    use gaitreach::control::calibration::reaches_target;
    use gaitreach::control::{OspConfig, SharedValue};
    use gaitreach::eval::{Grid, GridSpec};
    use gaitreach::reach::learned::LearnedValue;
    let lib = lib();
    let vf: SharedValue = Arc::new(LearnedValue::embedded().unwrap());
    let targets = Arc::new(TargetFamily::new(lib.clone()));
    let inside = Grid::new(GridSpec::paper(), &lib.params()).inside(vf.as_ref(), 0.13, 24);
    assert_eq!(inside.len(), 24);
    let reached = |cfg: OspConfig| {
        inside
            .iter()
            .filter(|x| reaches_target(&vf, &targets, 0.13, cfg, State::from(**x), 0.5))
            .count()
    };
    let whole = reached(OspConfig::default());
    let spread = reached(OspConfig::interactive());
    assert!(whole >= 12, "the whole search reached only {whole} of 24");
    assert!(
        spread + 3 >= whole,
        "spread search {spread} of 24 against {whole} for the whole one"
    );
}

/// `calibrate --verify-only`'s check: fresh states of a level, rolled out as in the
/// calibration; deterministic for a seed, `None` where the set is (nearly) empty.
#[test]
fn a_fresh_check_of_a_level_is_deterministic_and_refuses_an_empty_set() {
    use gaitreach::control::calibration::{Level, VerifyConfig, verify_level};
    use gaitreach::control::{OspConfig, SharedValue};
    use gaitreach::reach::learned::LearnedValue;
    let vf: SharedValue = Arc::new(LearnedValue::embedded().unwrap());
    let targets = Arc::new(TargetFamily::new(lib()));
    let level = |delta: f64| Level {
        beta: 0.13,
        delta,
        certified: true,
        rounds: Vec::new(),
        verification: None,
        wall_time_s: 0.0,
        proposal: None,
    };
    let check = |samples, max_draws| VerifyConfig {
        samples,
        osp: OspConfig::default(),
        seed: 7,
        max_draws,
    };
    let deep = level(-0.3);
    let a = verify_level(&vf, &targets, &deep, &check(16, 2_000_000), &|_| {}).unwrap();
    let b = verify_level(&vf, &targets, &deep, &check(16, 2_000_000), &|_| {}).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.samples, 16);
    assert!((a.rate - a.successes as f64 / 16.0).abs() < 1e-15);
    assert!(a.ci95[0] <= a.rate && a.rate <= a.ci95[1]);
    // Deep inside the calibrated sets OSP reaches the target from nearly every state.
    assert!(
        a.successes >= 13,
        "{} of 16 reached from V(T) <= -0.3",
        a.successes
    );
    // No state has V(T) <= -50: the check gives up after its draws instead of looping.
    assert!(verify_level(&vf, &targets, &level(-50.0), &check(4, 50_000), &|_| {}).is_none());
}
