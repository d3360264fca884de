//! OSP's lookahead variant (`OspConfig::lookahead`, `gaitreach audit --osp-lookahead N`)
//! on the embedded learned value: with no lookahead the decisions are the one-step rule's
//! bit for bit; with one or two segments the chosen torque is the minimiser of its best
//! sequence, checked against a brute force over `{-u_max, 0, u_max}` sequences; and the
//! settings' validation refuses what the law cannot run.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::Arc;

use gaitreach::control::osp::{Lookahead, OneStepQuery, control_set, lookahead_choose, osp_choose};
use gaitreach::control::{IoLin, Observation, Osp, OspConfig, OspConfigError, SharedValue};
use gaitreach::gait::Library;
use gaitreach::reach::TargetFamily;
use gaitreach::reach::learned::LearnedValue;
use gaitreach::walker::{Params, SimConfig, State, flow};

const BETA: f64 = 0.13;

/// The embedded gait library and learned value, as `gaitreach eval` loads them.
struct Embedded {
    lib: Library,
    vf: SharedValue,
    targets: Arc<TargetFamily>,
}

fn embedded() -> Embedded {
    let lib = Library::embedded().unwrap();
    Embedded {
        vf: Arc::new(LearnedValue::embedded().unwrap()),
        targets: Arc::new(TargetFamily::new(lib.clone())),
        lib,
    }
}

impl Embedded {
    /// OSP on gait 0.13 with the paper's settings (no shooting law) and `lookahead`
    /// segments of 20 ms.
    fn osp(&self, lookahead: usize) -> Osp {
        let cfg = OspConfig {
            lookahead,
            ..OspConfig::paper()
        };
        cfg.validate().unwrap();
        Osp::new(self.vf.clone(), self.targets.clone(), BETA, cfg).unwrap()
    }

    /// States off the gait's orbit (as the latency probe draws them), so that OSP
    /// optimises rather than hands over to π0: every fifth orbit state, pushed.
    fn states(&self) -> Vec<State> {
        let orbit = &self.lib.gait(BETA).unwrap().orbit;
        orbit
            .iter()
            .step_by(orbit.len().div_ceil(12).max(1))
            .enumerate()
            .map(|(k, s)| {
                State::new(
                    s[0],
                    s[1] + 0.08,
                    s[2] - 0.3,
                    s[3] + 0.4 * ((k % 5) as f64 - 2.0),
                )
            })
            .collect()
    }

    /// π0's torque at `x` (the tie-breaker of every OSP decision).
    fn pi0_torque(&self, x: &State) -> f64 {
        let g = self.lib.gait(BETA).unwrap();
        IoLin::new(self.lib.params(), g.vc, self.lib.gains()).torque(x)
    }
}

/// The observation a decision at state `x` sees (0.1 s into the step).
fn observe(k: usize, x: State) -> Observation {
    Observation::at(k as f64, 0.1, 0, x)
}

/// Each end state of every sequence of `segments` segments of `segment_s`, each holding a
/// torque of `branch`, from `(x, t_in_step)` (sequences that fall are dropped): the plain
/// recursion over the tree, written independently of the controller's breadth-first one.
fn leaves(
    params: &Params,
    sim: &SimConfig,
    (x, t_in_step): (State, f64),
    branch: &[f64; 3],
    segments: usize,
    segment_s: f64,
) -> Vec<State> {
    if segments == 0 {
        return vec![x];
    }
    let mut out = Vec::new();
    for &u in branch {
        let (mut xs, mut tis) = (x, t_in_step);
        if flow(params, sim, &mut xs, &mut tis, u, segment_s)
            .fall
            .is_none()
        {
            out.extend(leaves(
                params,
                sim,
                (xs, tis),
                branch,
                segments - 1,
                segment_s,
            ));
        }
    }
    out
}

/// With `lookahead = 0` every decision is the one-step rule's: the torque and objective of
/// `osp_choose` on the same state, time to reach, control set and tie-breaker, bit for bit.
#[test]
fn no_lookahead_decides_as_the_one_step_rule() {
    let env = embedded();
    let mut osp = env.osp(0);
    let (params, sim) = (env.lib.params(), env.lib.sim_config());
    let cfg = osp.cfg;
    let controls = control_set(params.torque_limit_nm, cfg.n_controls);
    let mut optimised = 0;
    for (k, x) in env.states().into_iter().enumerate() {
        let d = osp.decide(&observe(k, x));
        if d.handed_to_pi0 {
            continue;
        }
        optimised += 1;
        let query = OneStepQuery {
            params: &params,
            sim: &sim,
            x,
            t_in_step: 0.1,
            beta: BETA,
            ttr: d.ttr,
            period_s: cfg.period_s,
            controls: &controls,
            u_tie: env.pi0_torque(&x),
        };
        let c = osp_choose(env.vf.as_ref(), &query).unwrap();
        assert_eq!(d.torque.to_bits(), c.torque.to_bits(), "state {k}");
        assert_eq!(d.objective.to_bits(), c.objective.to_bits(), "state {k}");
        // The one-step objective is the value one period ahead at the time to reach.
        let mut xp = x;
        let mut tis = 0.1;
        assert!(
            flow(&params, &sim, &mut xp, &mut tis, c.torque, cfg.period_s)
                .fall
                .is_none()
        );
        let v = env.vf.value(d.ttr, &xp.into(), BETA);
        assert!((v - c.objective).abs() <= 1e-9, "state {k}: {v} vs {c:?}");
    }
    assert!(optimised >= 8, "only {optimised} decisions optimised");
}

/// With one and two lookahead segments, a decision's torque scores the best value over
/// its sequences, `min V(max(t_i - τ, 0), x̂(τ); β)`, and no other torque of the control
/// set scores lower (beyond the 1e-9 tie tolerance): a brute force over every sequence of
/// `{-u_max, 0, u_max}`, with the simulator's flow and one value query per leaf. Where the
/// brute force's best torque is clear of the runner-up, it is the torque chosen.
#[test]
fn lookahead_picks_the_torque_whose_best_sequence_is_lowest() {
    let env = embedded();
    let (params, sim) = (env.lib.params(), env.lib.sim_config());
    let u_max = params.torque_limit_nm;
    let branch = [-u_max, 0.0, u_max];
    let mut clear = 0;
    for segments in [1, 2] {
        let mut osp = env.osp(segments);
        let cfg = osp.cfg;
        let controls = control_set(u_max, cfg.n_controls);
        let mut optimised = 0;
        for (k, x) in env.states().into_iter().enumerate() {
            let d = osp.decide(&observe(k, x));
            if d.handed_to_pi0 {
                continue;
            }
            optimised += 1;
            // The controller's own tree, asked directly: the same bits as the decision.
            let query = OneStepQuery {
                params: &params,
                sim: &sim,
                x,
                t_in_step: 0.1,
                beta: BETA,
                ttr: d.ttr,
                period_s: cfg.period_s,
                controls: &controls,
                u_tie: env.pi0_torque(&x),
            };
            let c = lookahead_choose(env.vf.as_ref(), &query, Lookahead::of(&cfg)).unwrap();
            assert_eq!(
                (d.torque.to_bits(), d.objective.to_bits()),
                (c.torque.to_bits(), c.objective.to_bits())
            );
            // The brute force: each torque's best leaf (None: it falls in its period).
            let tau = cfg.period_s + segments as f64 * cfg.lookahead_segment_s;
            let t_leaf = (d.ttr - tau).max(0.0);
            let scores: Vec<(f64, Option<f64>)> = controls
                .iter()
                .map(|&u| {
                    let (mut x1, mut tis) = (x, 0.1);
                    if flow(&params, &sim, &mut x1, &mut tis, u, cfg.period_s)
                        .fall
                        .is_some()
                    {
                        return (u, None);
                    }
                    let best = leaves(
                        &params,
                        &sim,
                        (x1, tis),
                        &branch,
                        segments,
                        cfg.lookahead_segment_s,
                    )
                    .iter()
                    .map(|leaf| env.vf.value(t_leaf, &(*leaf).into(), BETA))
                    .filter(|v| v.is_finite())
                    .fold(f64::INFINITY, f64::min);
                    (u, Some(best))
                })
                .collect();
            let chosen = scores
                .iter()
                .find(|(u, _)| *u == d.torque)
                .and_then(|(_, s)| *s)
                .expect("the chosen torque survives its first period");
            assert!(
                (chosen - d.objective).abs() <= 1e-9 || chosen == d.objective,
                "{segments} segments, state {k}: brute force {chosen}, decision {}",
                d.objective
            );
            let mut alive: Vec<f64> = scores.iter().filter_map(|(_, s)| *s).collect();
            alive.sort_by(f64::total_cmp);
            assert!(
                alive[0] >= d.objective - 2e-9,
                "{segments} segments, state {k}: a torque scores {} < {}",
                alive[0],
                d.objective
            );
            if alive.len() > 1 && alive[1] - alive[0] > 1e-6 {
                let best = scores.iter().find(|(_, s)| *s == Some(alive[0])).unwrap().0;
                assert_eq!(best, d.torque, "{segments} segments, state {k}");
                clear += 1;
            }
        }
        assert!(
            optimised >= 8,
            "{segments} segments: only {optimised} decisions optimised"
        );
    }
    assert!(clear >= 8, "only {clear} decisions had a clear best torque");
}

/// `OspConfig::validate` allows 0 to 4 lookahead segments (3^4 sequences per torque) of
/// (0, 0.2] s each; the segment length is not checked without a lookahead.
#[test]
fn validation_refuses_a_long_lookahead_and_a_bad_segment() {
    let with = |lookahead: usize, lookahead_segment_s: f64| OspConfig {
        lookahead,
        lookahead_segment_s,
        ..OspConfig::default()
    };
    for n in 0..=4 {
        assert_eq!(with(n, 0.02).validate(), Ok(()), "{n} segments");
    }
    for n in [5, 6, 100] {
        assert_eq!(
            with(n, 0.02).validate(),
            Err(OspConfigError::Lookahead(n)),
            "{n} segments"
        );
    }
    assert_eq!(with(1, 0.2).validate(), Ok(()));
    for bad in [0.0, -0.01, 0.2 + 1e-9, 1.0, f64::INFINITY, f64::NAN] {
        let r = with(1, bad).validate();
        assert!(
            matches!(r, Err(OspConfigError::LookaheadSegment(s)) if s.to_bits() == bad.to_bits()),
            "segment {bad}: {r:?}"
        );
        // Without a lookahead the segment is unused and not checked.
        assert_eq!(with(0, bad).validate(), Ok(()), "segment {bad} unused");
    }
    // A config file written before the lookahead existed reads as the one-step rule.
    let mut json = serde_json::to_value(OspConfig::default()).unwrap();
    let fields = json.as_object_mut().unwrap();
    fields.remove("lookahead");
    fields.remove("lookahead_segment_s");
    let read: OspConfig = serde_json::from_value(json).unwrap();
    assert_eq!(read, OspConfig::default());
    assert_eq!(Lookahead::of(&read).segments, 0);
}
