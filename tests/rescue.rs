//! OSP's rescue: its plan cost ranks a rollout exactly as the evaluation's success test
//! classifies it, and a rescue plan the controller finds is a success when followed (the
//! simulator being the model).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::Arc;

use gaitreach::control::shooting::{
    Parameterisation, PlanController, Start, WalkGoal, gaussian, walk_cost,
};
use gaitreach::control::{IoLin, registry};
use gaitreach::eval::{EntryPhase, SuccessSpec, evaluate_state};
use gaitreach::gait::Library;
use gaitreach::reach::learned::LearnedValue;
use gaitreach::reach::{TargetFamily, TargetIndex};
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;

/// States of the limit audit's sample with a success witness (`reports/audit/limit_success_600_b8000.json`).
fn witnessed_states() -> Vec<[f64; 4]> {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/reports/audit/limit_success_600_b8000.json"
    ))
    .unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["states"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["witness"].as_bool() == Some(true))
        .map(|r| {
            let x: Vec<f64> = serde_json::from_value(r["x"].clone()).unwrap();
            [x[0], x[1], x[2], x[3]]
        })
        .collect()
}

/// The class of a cost: 0 success, 1 entered then fell, 2 never entered.
fn class_of_cost(c: f64) -> u8 {
    if c == -1.0 {
        0
    } else if c > 0.0 && c <= 1e-3 {
        1
    } else {
        assert!(c >= 2e-3, "cost {c} is in no class");
        2
    }
}

fn class_of_phase(p: EntryPhase) -> u8 {
    match p {
        EntryPhase::Success => 0,
        EntryPhase::FellAfterEntry => 1,
        EntryPhase::NoEntry | EntryPhase::FellBeforeEntry => 2,
    }
}

#[test]
fn walk_cost_classifies_every_rollout_as_the_success_test_does() {
    let lib = Library::embedded().unwrap();
    let fam = TargetFamily::new(lib.clone());
    let spec = SuccessSpec::paper();
    let beta = spec.beta;
    let index = TargetIndex::new(&fam.at(beta).unwrap(), fam.weights, fam.radius);
    let pi0 = IoLin::new(lib.params(), lib.gait(beta).unwrap().vc, lib.gains());
    let (params, cfg) = (lib.params(), lib.sim_config());
    let u_max = params.torque_limit_nm;
    // The evaluation has no time limit: a span beyond any walk of two strikes.
    let goal = WalkGoal {
        span_s: 10.0,
        entry_strikes: spec.entry_strikes,
        confirm_strikes: spec.confirm_strikes,
    };
    let mut rng = Pcg64Mcg::seed_from_u64(7);
    let mut seen = [0usize; 3];
    let states = witnessed_states();
    assert!(states.len() >= 100, "{} witnessed states", states.len());
    for x0 in states.iter().take(40) {
        for k in 0..6 {
            let (par, sd) = if k % 2 == 0 {
                (
                    Parameterisation::Pi0Residual,
                    if k == 0 { 0.0 } else { 2.0 },
                )
            } else {
                (Parameterisation::OpenLoop, u_max)
            };
            let seq: Vec<f64> = (0..48).map(|_| sd * gaussian(&mut rng)).collect();
            let plan = PlanController {
                par,
                seq: &seq,
                segment_s: 0.025,
                t0: 0.0,
                u_max,
                pi0: &pi0,
            };
            let start = Start {
                params: &params,
                cfg: &cfg,
                x: *x0,
                t: 0.0,
                t_in_step: 0.0,
            };
            let c = walk_cost(start, &index, fam.weights, plan, &goal, None);
            let mut replay = plan;
            let out = evaluate_state(params, cfg, &fam, lib.gains(), &spec, &mut replay, x0);
            let class = class_of_cost(c);
            assert_eq!(
                class,
                class_of_phase(out.phase),
                "x0 = {x0:?}, plan {k}: cost {c}, outcome {:?}",
                out.phase
            );
            seen[class as usize] += 1;
        }
    }
    // The draws reach every class, so each branch of the cost was compared.
    assert!(seen.iter().all(|&n| n > 0), "classes seen {seen:?}");
}

#[test]
fn a_rescue_plan_found_is_a_success_and_rescues_states_osp_loses() {
    let lib = Arc::new(Library::embedded().unwrap());
    let spec = SuccessSpec::paper();
    let fam = TargetFamily::new((*lib).clone());
    let mut setup = registry::Setup::new(lib.clone(), spec.beta);
    setup.value = Some(Arc::new(LearnedValue::embedded().unwrap()));
    let rescue = registry::spec("osp-rescue").unwrap();
    let plain = registry::spec("osp").unwrap();
    let (params, cfg, gains) = (lib.params(), lib.sim_config(), lib.gains());
    let mut rescued_lost = 0;
    let mut found = 0;
    for x0 in witnessed_states().iter().take(24) {
        let mut osp = rescue.osp(&setup).unwrap();
        let out = evaluate_state(params, cfg, &fam, gains, &spec, &mut osp, x0);
        let (tried, hits) = osp.rescues();
        if osp.in_target(x0) {
            // π0 acts inside the target: nothing to rescue.
            assert_eq!(tried, 0);
            continue;
        }
        assert!(
            tried >= 1,
            "the rescue searched at the first call from {x0:?}"
        );
        // Its first search is from x0 at t = 0: a plan found there is the success test's
        // own rollout, followed hold by hold.
        if hits >= 1 && tried == 1 {
            found += 1;
            assert_eq!(out.phase, EntryPhase::Success, "x0 = {x0:?}");
        }
        let mut base = plain.osp(&setup).unwrap();
        let lost = evaluate_state(params, cfg, &fam, gains, &spec, &mut base, x0);
        if out.phase == EntryPhase::Success && lost.phase != EntryPhase::Success {
            rescued_lost += 1;
        }
    }
    assert!(
        found >= 12,
        "the rescue found plans from {found} of 24 witnessed states"
    );
    assert!(rescued_lost >= 1, "no state that OSP loses was rescued");
}
