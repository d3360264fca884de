//! The app's headless harness: the push formula, the fixed-step accumulator, the presets,
//! the push preview against a synthetic value function, and a soak of random actions.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::Arc;

use gaitreach::app::{
    Action, ControllerKind, PushSpec, RunMode, SimHarness, SyntheticValue, ValueModel,
};
use gaitreach::gait::Library;
use gaitreach::walker::State;
use nalgebra::{Matrix2, Vector2};
use rand::{Rng, SeedableRng};

fn harness(beta: f64) -> SimHarness {
    let lib = Arc::new(Library::embedded().unwrap());
    SimHarness::new(lib, beta).unwrap()
}

fn synthetic(lib: &Library) -> ValueModel {
    ValueModel::new(
        "synthetic",
        Arc::new(SyntheticValue::new(lib.clone(), 0.5, 0.4)),
    )
}

/// World position of the grabbed point, written out independently of the library.
fn point(x: &State, on_stance: bool, along: f64, l: f64) -> Vector2<f64> {
    let hip = Vector2::new(-l * x[0].sin(), l * x[0].cos());
    let a = if on_stance { x[0] } else { x[0] + x[1] };
    hip + along * Vector2::new(a.sin(), -a.cos())
}

#[test]
fn push_jump_is_inverse_inertia_times_jacobian_transpose_impulse() {
    let mut h = harness(0.12);
    h.update(0.2);
    h.queue(Action::Pause);
    h.update(0.0);
    for (on_stance, along) in [(true, 0.0), (true, 0.7), (false, 0.4), (false, 1.0)] {
        let x = h.state();
        let spec = PushSpec {
            on_stance_leg: on_stance,
            along_m: along,
            impulse_ns: [1.3, -0.4],
        };
        h.queue(Action::Push(spec));
        h.update(0.0);
        let rec = h.last_push().unwrap();
        // J by central differences of the point's position.
        let l = h.params().leg_length_m;
        let eps = 1e-6;
        let mut jac = Matrix2::zeros();
        for k in 0..2 {
            let (mut xp, mut xm) = (x, x);
            xp[k] += eps;
            xm[k] -= eps;
            let d =
                (point(&xp, on_stance, along, l) - point(&xm, on_stance, along, l)) / (2.0 * eps);
            jac.set_column(k, &d);
        }
        let d = h.params().inertia(x[1]);
        let expected = d
            .lu()
            .solve(&(jac.transpose() * Vector2::new(1.3, -0.4)))
            .unwrap();
        assert!(
            (rec.ddq[0] - expected[0]).abs() < 1e-6,
            "{rec:?} vs {expected}"
        );
        assert!((rec.ddq[1] - expected[1]).abs() < 1e-6);
        let xa = h.state();
        assert!((xa[2] - x[2] - expected[0]).abs() < 1e-9);
        assert!((xa[3] - x[3] - expected[1]).abs() < 1e-9);
        assert_eq!(
            (xa[0], xa[1]),
            (x[0], x[1]),
            "a push changes velocities only"
        );
    }
}

#[test]
fn accumulator_runs_real_time_and_never_spirals() {
    let mut h = harness(0.13);
    let t0 = h.sim().t;
    for _ in 0..30 {
        h.update(1.0 / 60.0);
    }
    assert!(
        (h.sim().t - t0 - 0.5).abs() < 2e-3,
        "0.5 s at ×1: {}",
        h.sim().t - t0
    );
    // A 10 s frame is capped: at most MAX_FRAME_DT_S of simulated time.
    let t1 = h.sim().t;
    let n = h.update(10.0);
    assert!(n <= gaitreach::app::harness::MAX_HOLDS_PER_UPDATE);
    assert!(h.sim().t - t1 <= gaitreach::app::harness::MAX_FRAME_DT_S + 1e-9);
    h.queue(Action::SetSpeed(100.0));
    h.update(0.0);
    assert_eq!(h.speed(), 2.0);
    h.queue(Action::Pause);
    let t2 = h.sim().t;
    h.update(0.5);
    assert_eq!(h.sim().t, t2, "paused");
    h.queue(Action::Step);
    h.update(0.5);
    assert!((h.sim().t - t2 - 0.01).abs() < 1e-6, "one step of 10 ms");
    assert_eq!(h.mode(), RunMode::Paused);
}

#[test]
fn pi0_walks_and_takes_the_desired_gait_at_a_strike() {
    let mut h = harness(0.13);
    h.queue(Action::SetDesiredBeta(0.1));
    for _ in 0..200 {
        h.update(0.05);
    }
    assert!(h.fall().is_none(), "{:?}", h.fall());
    assert!(h.sim().steps >= 10);
    assert!((h.active_beta() - 0.1).abs() < 1e-12);
    assert_eq!(h.switches().front().map(|s| s.to), Some(0.1));
    assert!(h.world().stance_foot_x > 1.0, "it walks forward");
}

/// The app's preset buttons replay the evaluation's scenarios (the list the report was made
/// from): under π0 the live harness walks or falls exactly as `eval::run_scenario` does
/// with the report's `io` controller, at the same strike.
#[test]
fn the_app_presets_are_the_evaluations_scenarios_and_replay_as_it_does() {
    let lib = Library::embedded().unwrap();
    let presets = gaitreach::eval::presets(&lib);
    let h = harness(0.13);
    assert_eq!(h.scenarios(), presets.as_slice());
    let labels: Vec<&str> = presets.iter().map(|s| s.label.as_str()).collect();
    assert!(labels.iter().all(|l| !l.is_empty()), "{labels:?}");
    let io = gaitreach::eval::builtin_controller("io", &lib).unwrap();
    for (i, sc) in presets.iter().enumerate() {
        let want =
            gaitreach::eval::run_scenario(sc, &lib, lib.params(), lib.sim_config(), "io", &io.make)
                .unwrap();
        let mut h = harness(0.13);
        h.queue(Action::StartScenario(i));
        h.update(0.0);
        assert_eq!(h.desired_beta(), sc.beta_at(0), "{}", sc.name);
        let mut holds = 0;
        while h.scenario().is_some() && h.fall().is_none() && holds < 20_000 {
            holds += h.update(0.001);
        }
        assert!(
            h.scenario().is_none() || h.fall().is_some(),
            "{}: ran out",
            sc.name
        );
        assert_eq!(h.fall(), want.fall, "{}", sc.name);
        assert_eq!(h.sim().steps, want.steps, "{}", sc.name);
        if want.fall.is_some() {
            let t_end = *want.times.last().unwrap();
            assert!(
                (h.sim().t - t_end).abs() < 1e-9,
                "{}: fell at {} vs {t_end}",
                sc.name,
                h.sim().t
            );
        }
        let pushes: Vec<[f64; 2]> = sc.pushes.iter().map(|p| p.ddq).collect();
        if want.push_times.is_empty() {
            assert_eq!(h.pushes_applied(), 0, "{}", sc.name);
        } else {
            let rec = h.last_push().expect("the scenario pushed");
            assert_eq!(Some(&rec.ddq), pushes.last(), "{}", sc.name);
            assert!(rec.spec.is_none(), "a scripted jump, not a user's impulse");
            assert!((rec.t - want.push_times[0]).abs() < 1e-9, "{}", sc.name);
        }
    }
}

#[test]
fn an_unknown_scenario_is_refused_with_a_notice() {
    let mut h = harness(0.13);
    let n = h.scenarios().len();
    h.queue(Action::StartScenario(n));
    h.update(0.0);
    assert!(h.scenario().is_none());
    assert!(h.notice().is_some_and(|n| n.is_error), "{:?}", h.notice());
}

#[test]
fn while_paused_every_push_and_single_step_records_its_own_value() {
    let mut h = harness(0.13);
    let lib = (**h.library()).clone();
    h.set_value_model(Some(synthetic(&lib)));
    h.update(0.1);
    h.queue(Action::Pause);
    h.update(0.0);
    let fam = gaitreach::reach::TargetFamily::new(lib);
    let spec = PushSpec {
        on_stance_leg: true,
        along_m: 0.0,
        impulse_ns: [0.2, 0.0],
    };
    for k in 0..6 {
        // Pushes and single steps (one sample's worth of holds) alternate.
        let t0 = h.sim().t;
        h.queue(if k % 2 == 0 {
            Action::Push(spec)
        } else {
            Action::Step
        });
        h.update(0.0);
        let s = if k % 2 == 0 {
            // The push's sample is of the state after it, and carries its value.
            let s = h.history().back().unwrap();
            assert_eq!(s.x, <[f64; 4]>::from(h.state()), "push {k}");
            assert!(s.value.is_some(), "push {k}: its sample has no value");
            s
        } else {
            // The step's own sample (it advances the clock) carries its value.
            let s = h.history().iter().rev().find(|s| s.value.is_some());
            let s = s.unwrap();
            assert!(
                s.t > t0,
                "step {k}: the newest value is from t = {} ≤ {t0}",
                s.t
            );
            s
        };
        // Its V(T) is the synthetic l(x) − 0.2 of its own state.
        let l = fam.value(&s.x, s.beta_active).unwrap();
        let v = s.value.unwrap();
        assert!(
            (v - (l - 0.2)).abs() < 1e-12,
            "action {k}: {v} vs {}",
            l - 0.2
        );
    }
    // Running, one sample in VALUE_EVERY_SAMPLES carries it.
    h.queue(Action::Play);
    h.update(0.2);
    let recent: Vec<_> = h.history().iter().rev().take(8).collect();
    let valued = recent.iter().filter(|s| s.value.is_some()).count();
    let least = 8 / gaitreach::app::VALUE_EVERY_SAMPLES - 1;
    assert!((least..8).contains(&valued), "{valued}");
}

#[test]
fn push_preview_reports_value_and_feasible_set_without_changing_the_state() {
    let mut h = harness(0.13);
    let lib = (**h.library()).clone();
    let spec = PushSpec {
        on_stance_leg: true,
        along_m: 0.0,
        impulse_ns: [0.2, 0.0],
    };
    assert!(
        h.preview_push(&spec).value_at_desired.is_none(),
        "no value model, no preview"
    );
    h.set_value_model(Some(synthetic(&lib)));
    let x = h.state();
    let small = h.preview_push(&spec);
    assert_eq!(h.state(), x, "the preview changes nothing");
    let (v, delta) = small.value_at_desired.unwrap();
    // Synthetic V(T) = l(x⁺) − 0.4·0.5, checked against the target directly.
    let fam = gaitreach::reach::TargetFamily::new(lib);
    let l = fam.value(&small.x_plus, h.desired_beta()).unwrap();
    assert!((v - (l - 0.2)).abs() < 1e-12);
    assert_eq!(delta, 0.0);
    // Over the library's gaits, the set the feasibility panel shows after the push.
    assert_eq!(
        small.feasible.iter().map(|f| f.0).collect::<Vec<_>>(),
        h.library().betas()
    );
    for (b, vb, ok) in &small.feasible {
        assert_eq!(*ok, *vb <= 0.0, "β = {b}");
    }
    let huge = h.preview_push(&PushSpec {
        impulse_ns: [12.0, 0.0],
        ..spec
    });
    assert!(
        huge.feasible.iter().all(|(_, _, ok)| !ok),
        "a 12 N s push leaves every tube"
    );
}

#[test]
fn unavailable_controllers_are_refused_and_pi0_keeps_running() {
    let mut h = harness(0.13);
    assert!(!h.is_available(ControllerKind::OspSwitching));
    assert_eq!(h.default_kind(), ControllerKind::Pi0);
    h.queue(Action::SelectController(ControllerKind::OspSwitching));
    h.update(0.05);
    assert_eq!(h.controller_kind(), ControllerKind::Pi0);
    assert!(h.notice().is_some_and(|n| n.is_error));
}

#[test]
fn soak_of_random_actions_keeps_the_shown_state_finite() {
    let mut h = harness(0.13);
    let lib = (**h.library()).clone();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    let mut falls = 0;
    let mut resets = 0;
    for i in 0..10_000 {
        let action = match rng.random_range(0..12) {
            0 => Action::TogglePlay,
            1 => Action::Step,
            2 => {
                resets += 1;
                Action::Reset
            }
            3 => Action::ResetAt(rng.random_range(-1.0..1.0)),
            4 => Action::SetSpeed(rng.random_range(-5.0..5.0)),
            5 => Action::SetDesiredBeta(rng.random_range(0.0..0.3)),
            6 | 7 => {
                let mag = 10f64.powf(rng.random_range(-3.0..6.0));
                let ang: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                Action::Push(PushSpec {
                    on_stance_leg: rng.random_bool(0.5),
                    along_m: rng.random_range(-0.5..1.5),
                    impulse_ns: [mag * ang.cos(), mag * ang.sin()],
                })
            }
            8 => Action::SelectController(match rng.random_range(0..3) {
                0 => ControllerKind::Pi0,
                1 => ControllerKind::OspFixed,
                _ => ControllerKind::OspSwitching,
            }),
            // One past the end now and then: refused with a notice.
            9 => Action::StartScenario(rng.random_range(0..=h.scenarios().len())),
            10 => Action::SetDesiredBeta(f64::NAN),
            _ => Action::Play,
        };
        h.queue(action);
        if i % 1000 == 500 {
            let vm = if h.value_model().is_some() {
                None
            } else {
                Some(synthetic(&lib))
            };
            h.set_value_model(vm);
        }
        h.update(rng.random_range(0.0..0.03));
        if h.fall().is_some() {
            falls += 1;
            if rng.random_bool(0.3) {
                h.queue(Action::Reset);
            }
        }
        let x = h.state();
        assert!(
            x.iter().all(|v| v.is_finite()),
            "action {i}: {action:?} gave {x:?}"
        );
        assert!(h.hip_in_world().iter().all(|v| v.is_finite()));
        let (lo, hi) = h.library().range();
        assert!((lo..=hi).contains(&h.desired_beta()));
        assert!((lo..=hi).contains(&h.active_beta()));
        if let Some(s) = h.history().back() {
            assert!(s.x.iter().all(|v| v.is_finite()) && s.u.is_finite());
            assert!(s.value.is_none_or(f64::is_finite));
        }
    }
    assert!(
        falls > 0 && resets > 0,
        "the soak exercised falls ({falls}) and resets ({resets})"
    );
}

#[test]
fn a_bad_weights_file_is_named_once_and_fall_reasons_read_as_words() {
    let lib = Library::embedded().unwrap();
    let loader = gaitreach::app::wiring::weight_loader();
    let err =
        match gaitreach::app::assets::load_weights(Some(&loader), "random.bin", &[7u8; 4096], &lib)
        {
            Ok(_) => panic!("random bytes loaded as weights"),
            Err(e) => e.to_string(),
        };
    assert_eq!(err.matches("random.bin").count(), 1, "{err}");
    for f in [
        gaitreach::walker::Fall::NonFinite,
        gaitreach::walker::Fall::HipTooLow,
        gaitreach::walker::Fall::SwingFootBelowGround,
        gaitreach::walker::Fall::StepTooLong,
        gaitreach::walker::Fall::StateOutOfBounds,
    ] {
        assert!(
            !f.describe().contains('_') && f.describe().contains(' '),
            "{}",
            f.describe()
        );
    }
}

#[test]
fn the_achieved_rate_is_measured_against_the_wall_clock() {
    use gaitreach::app::harness::{MAX_FRAME_DT_S, speed_text};
    let mut h = harness(0.13);
    // Frames of 100 ms are caught up on: real time.
    for _ in 0..20 {
        h.update(0.1);
    }
    let r = h.achieved_rate().unwrap();
    assert!((r - 1.0).abs() < 0.01, "×{r}");
    // A slow frame clock: 400 ms frames, of which MAX_FRAME_DT_S are simulated.
    for _ in 0..10 {
        h.update(0.4);
    }
    let r = h.achieved_rate().unwrap();
    let expected = MAX_FRAME_DT_S / 0.4;
    assert!((r - expected).abs() < 0.01, "×{r}, expected ×{expected}");
    let mut view = gaitreach::app::walker_view::speed_line(&h);
    assert!(view.starts_with("×1 asked"), "{view}");
    // The overlay shows the achieved rate, to the digits it prints.
    let shown: f64 = view
        .split('×')
        .nth(2)
        .and_then(|s| s.split(' ').next())
        .unwrap()
        .parse()
        .unwrap();
    assert!((shown - r).abs() <= 0.006, "{view} vs ×{r}");
    assert_eq!(speed_text(0.5), "0.5");
    // At half speed with fast frames: ×0.5 asked, ×0.5 achieved.
    h.queue(Action::SetSpeed(0.5));
    for _ in 0..120 {
        h.update(1.0 / 60.0);
    }
    view = gaitreach::app::walker_view::speed_line(&h);
    assert_eq!(view, "×0.5 asked · ×0.5 achieved");
    h.queue(Action::Pause);
    h.update(0.1);
    assert_eq!(h.achieved_rate(), None);
}

#[test]
fn speeds_are_clean_numbers() {
    use gaitreach::app::harness::{clean_speed, speed_step};
    let mut h = harness(0.13);
    h.queue(Action::SetSpeed(0.11706));
    h.update(0.0);
    assert_eq!(h.speed(), 0.12);
    assert_eq!(clean_speed(1.234), Some(1.2));
    assert_eq!(clean_speed(f64::NAN), None);
    let mut s = 1.0;
    for _ in 0..7 {
        s = speed_step(s, false);
    }
    assert_eq!(s, 0.1);
    assert_eq!(speed_step(2.0, true), 2.0);
}

#[test]
fn plot_segments_break_at_every_strike_and_push() {
    let mut h = harness(0.13);
    for _ in 0..180 {
        h.update(1.0 / 60.0);
    }
    h.queue(Action::Push(PushSpec {
        on_stance_leg: true,
        along_m: 0.0,
        impulse_ns: [3.0, 0.0],
    }));
    for _ in 0..60 {
        h.update(1.0 / 60.0);
    }
    let hist: Vec<_> = h.history().iter().collect();
    let segments = hist
        .windows(2)
        .filter(|w| w[0].segment != w[1].segment)
        .count();
    assert!(
        segments >= h.sim().steps.min(4),
        "{segments} breaks for {} steps",
        h.sim().steps
    );
    let mut biggest_inside = 0.0f64;
    let mut biggest_across = 0.0f64;
    for w in hist.windows(2) {
        let d = (w[1].x[2] - w[0].x[2])
            .abs()
            .max((w[1].x[3] - w[0].x[3]).abs());
        if w[0].segment == w[1].segment {
            biggest_inside = biggest_inside.max(d);
        } else {
            biggest_across = biggest_across.max(d);
        }
    }
    // The jumps are between segments, never inside one.
    assert!(
        biggest_across > 3.0 * biggest_inside,
        "across {biggest_across}, inside {biggest_inside}"
    );
    let runs =
        gaitreach::app::phase::split_at_jumps(hist.iter().map(|s| (s.segment, [s.t, s.x[2]])));
    assert_eq!(runs.len(), segments + 1);
}

#[test]
fn a_corrupted_weights_file_is_refused_and_the_model_kept() {
    use gaitreach::app::assets::WeightsUi;
    use gaitreach::reach::learned::EMBEDDED_VALUE_BIN;
    let mut h = harness(0.13);
    h.set_value_model(Some(
        gaitreach::app::wiring::embedded_value_model().unwrap(),
    ));
    let mut ui = WeightsUi::new(Some(gaitreach::app::wiring::weight_loader()));
    let mut bin = EMBEDDED_VALUE_BIN.to_vec();
    let mid = bin.len() / 2;
    bin[mid - 2048..mid + 2048].fill(0x41);
    ui.load_bytes(&mut h, "value.bin", &bin);
    let (ok, msg) = ui.message.clone().unwrap();
    assert!(!ok);
    assert!(
        msg.contains("corrupted") && msg.contains("kept the running model"),
        "{msg}"
    );
    assert_eq!(msg.matches("value.bin:").count(), 1, "named once: {msg}");
    assert_eq!(h.value_model().unwrap().name, "embedded");
    // The committed file itself loads.
    ui.load_bytes(&mut h, "value.bin", EMBEDDED_VALUE_BIN);
    assert!(ui.message.clone().unwrap().0, "{:?}", ui.message);
}

#[test]
fn the_feasible_set_is_refreshed_at_strikes_and_follows_beta_star() {
    let lib = Library::embedded().unwrap();
    let mut h = harness(0.13);
    h.set_value_model(Some(synthetic(&lib)));
    let f0 = h.feasibility().unwrap().clone();
    assert_eq!(f0.margins.len(), lib.betas().len());
    h.queue(Action::SetDesiredBeta(0.09));
    h.update(0.0);
    let f = h.feasibility().unwrap();
    assert_eq!(f.desired.0, 0.09);
    let steps = h.sim().steps;
    while h.sim().steps == steps {
        h.update(0.05);
    }
    let f = h.feasibility().unwrap();
    assert_eq!(f.steps, h.sim().steps, "taken at the strike");
    let vm = h.value_model().unwrap();
    let x: [f64; 4] = h.state().into();
    // Between strikes it is at most one period old (FEASIBILITY_EVERY_SAMPLES samples of
    // 10 ms); its margins are V(T, x; β) − δ(β).
    let (b, m) = f.margins[3];
    let v = gaitreach::reach::ValueFunction::value(vm.function.as_ref(), vm.horizon(), &x, b);
    let period = gaitreach::app::harness::FEASIBILITY_EVERY_SAMPLES as f64 * 0.01;
    assert!((h.sim().t - f.t) <= period + 1e-3, "{} {}", h.sim().t, f.t);
    if h.sim().t == f.t {
        assert!((m - (v - vm.delta(b))).abs() < 1e-12);
    }
    // A long frame without a strike takes its periodic snapshot once, at the frame's end.
    let mut quiet = 0;
    for _ in 0..20 {
        let steps = h.sim().steps;
        h.update(0.2);
        if h.sim().steps == steps {
            quiet += 1;
            assert_eq!(
                h.feasibility().unwrap().t,
                h.sim().t,
                "taken at the frame's end"
            );
        }
    }
    assert!(quiet > 0, "some 0.2 s frames have no strike");
}

#[test]
fn a_cpu_budget_slows_the_simulation_down_and_says_so() {
    use std::cell::Cell;
    let mut h = harness(0.13);
    // A fake clock that advances 1 ms per reading (one reading per hold). The search's
    // budget is 2.5 ms; the simulation stops at max(4 × 2.5 ms, half the 50 ms frame).
    let clock = Cell::new(0.0);
    let now = || {
        clock.set(clock.get() + 1.0);
        clock.get()
    };
    let mut holds = Vec::new();
    for _ in 0..40 {
        holds.push(h.update_within(0.05, Some((2.5, &now))));
    }
    // 50 holds are due per frame; the simulation's share lets about 25 run.
    assert!(holds.iter().all(|n| (20..=30).contains(n)), "{holds:?}");
    let r = h.achieved_rate().unwrap();
    assert!(r < 0.7 && r > 0.3, "×{r}");
    let line = gaitreach::app::walker_view::speed_line(&h);
    assert!(
        line.contains("×1 asked") && !line.contains("×1 achieved"),
        "{line}"
    );
    // Without a budget it catches up to real time again.
    for _ in 0..40 {
        h.update(0.05);
    }
    assert!((h.achieved_rate().unwrap() - 1.0).abs() < 0.01);
}
