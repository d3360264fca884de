//! The evaluation: Wilson intervals, the 6,600-state grid, the exact target test, the
//! success definition on known cases, the NMPC baseline, the suite with a synthetic value
//! function, the scenarios, and the `eval` command end to end on a small subsample.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::Arc;

use gaitreach::control::{
    ConstantTorque, Controller, IoLin, Nmpc, NmpcConfig, Observation, RolloutOptions, rollout,
};
use gaitreach::eval::{
    ControllerEntry, EntryPhase, Grid, GridSpec, SuccessSpec, SuiteOptions, TargetProbe,
    builtin_controller, evaluate_state, in_target, presets, run_scenario, run_suite, wilson,
};
use gaitreach::gait::Library;
use gaitreach::reach::{TargetFamily, ValueFunction, ValueQuery};
use gaitreach::walker::{Sim, State};
use rand::{Rng, SeedableRng};

fn lib() -> Library {
    Library::embedded().unwrap()
}

#[test]
fn wilson_matches_known_values() {
    // Known: 5/10 -> [0.2366, 0.7634]; 0/10 -> [0, 0.2775]; 10/10 -> [0.7225, 1].
    let w = wilson(5, 10, 1.959964);
    assert!(
        (w[0] - 0.2366).abs() < 1e-4 && (w[1] - 0.7634).abs() < 1e-4,
        "{w:?}"
    );
    let w = wilson(0, 10, 1.959964);
    assert!(w[0] == 0.0 && (w[1] - 0.2775).abs() < 1e-4, "{w:?}");
    let w = wilson(10, 10, 1.959964);
    assert!(
        (w[0] - 0.7225).abs() < 1e-4 && (w[1] - 1.0).abs() < 1e-12,
        "{w:?}"
    );
}

#[test]
fn paper_grid_has_6600_states_and_drops_exactly_the_feet_below_ground() {
    let lib = lib();
    let p = lib.params();
    let spec = GridSpec::paper();
    assert_eq!(spec.total(), 6600);
    let g = Grid::new(spec, &p);
    assert_eq!(g.total, 6600);
    assert_eq!(g.states.len() + g.filtered_out, 6600);
    assert_eq!(g.states.len() % 25, 0);
    let mut valid_cells = 0;
    for i1 in 0..12 {
        for i2 in 0..22 {
            valid_cells += usize::from(g.cell_valid(&p, i1, i2));
        }
    }
    assert_eq!(valid_cells * 25, g.states.len());
    for (x, &(i1, i2)) in g.states.iter().zip(&g.cells) {
        assert!(p.swing_foot_height(x[0], x[1]) >= 0.0);
        let (q1, q2) = g.cell_q(i1, i2);
        assert_eq!((q1, q2), (x[0], x[1]));
        assert!((-0.3..=0.3).contains(&x[0]) && (-1.0..=1.0).contains(&x[1]));
        assert!((-1.0..=1.0).contains(&x[2]) && (-2.5..=2.5).contains(&x[3]));
    }
    // Corners of the grid are on it.
    assert!(g.states.iter().any(|x| x[2] == -1.0 && x[3] == 2.5));
}

#[test]
fn fast_target_test_equals_the_exact_target_function() {
    let fam = TargetFamily::new(lib());
    assert!(fam.is_sorted());
    probe_agrees(&fam, &[0.13, 0.1304, 0.072, 0.145, 0.1]);
}

/// The heavy-hip walker's orbits are not monotone in q1: the probe sorts its samples, and
/// still answers as the exact brute-force target does.
#[test]
fn fast_target_test_holds_for_orbits_not_monotone_in_q1() {
    let heavy = Library::from_json(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/walkers/heavy-hip/gaits.json"
        ))
        .unwrap(),
    )
    .unwrap();
    let fam = TargetFamily::new(heavy);
    assert!(!fam.is_sorted(), "the case this test is for");
    probe_agrees(&fam, &[0.13, 0.08, 0.16, 0.1225, 0.1]);
}

/// `in_target` and a run's probe, asked about a few gaits in turn (as under switching) and
/// out of range, against `l(x; β) <= 0`.
fn probe_agrees(fam: &TargetFamily, betas: &[f64]) {
    let (lo, hi) = fam.library().range();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    let (mut inside, mut outside) = (0, 0);
    let mut probe = TargetProbe::new(fam);
    for k in 0..4000 {
        let beta = if k % 2 == 0 {
            rng.random_range(lo..hi)
        } else {
            betas[(k / 2) % betas.len()]
        };
        let t = fam.at(beta).unwrap();
        let s = t.sample(rng.random_range(0..t.len()));
        let x: [f64; 4] =
            std::array::from_fn(|r| s[r] + rng.random_range(-0.06..0.06) * [0.5, 0.5, 2.0, 4.0][r]);
        let exact = fam.value(&x, beta).unwrap() <= 0.0;
        assert_eq!(
            in_target(fam, &State::from(x), beta),
            exact,
            "x {x:?} β {beta}"
        );
        assert_eq!(
            probe.contains(&State::from(x), beta),
            exact,
            "probe: x {x:?} β {beta}"
        );
        if k % 97 == 0 {
            assert!(
                !probe.contains(&State::from(x), hi + 0.05),
                "β out of the library's range"
            );
        }
        if exact { inside += 1 } else { outside += 1 }
    }
    assert!(inside > 200 && outside > 200, "{inside} {outside}");
}

#[test]
fn success_definition_on_known_cases() {
    let lib = lib();
    let fam = TargetFamily::new(lib.clone());
    let (p, cfg, gains) = (lib.params(), lib.sim_config(), lib.gains());
    let spec = SuccessSpec::paper();
    let g = lib.gait(0.13).unwrap();
    let fp: [f64; 4] = g.fixed_point.into();
    // On the orbit: enters at once and π0 keeps walking.
    let mut io = IoLin::new(p, g.vc, gains);
    let o = evaluate_state(p, cfg, &fam, gains, &spec, &mut io, &fp);
    assert_eq!(o.phase, EntryPhase::Success);
    assert_eq!(o.entry.unwrap().0, 0.0);
    assert!(o.final_l.unwrap() <= 0.0);
    // A mildly perturbed state: π0 brings it in, but not at t = 0.
    let x = [fp[0], fp[1], fp[2] - 0.1, fp[3] + 0.25];
    assert!(fam.value(&x, 0.13).unwrap() > 0.0);
    let o = evaluate_state(
        p,
        cfg,
        &fam,
        gains,
        &spec,
        &mut IoLin::new(p, g.vc, gains),
        &x,
    );
    assert_eq!(o.phase, EntryPhase::Success, "{o:?}");
    assert!(o.entry.unwrap().0 > 0.0 && o.entry.unwrap().1 <= 2);
    // No torque from a far state: never enters, falls.
    let x = [0.25, -0.2, 0.9, 2.0];
    let o = evaluate_state(p, cfg, &fam, gains, &spec, &mut ConstantTorque(0.0), &x);
    assert!(!o.success());
    assert!(matches!(
        o.phase,
        EntryPhase::FellBeforeEntry | EntryPhase::NoEntry
    ));
}

#[test]
fn nmpc_walks_the_gait_within_the_torque_bound_and_mostly_converges() {
    let lib = lib();
    let g = lib.gait(0.13).unwrap();
    let (p, cfg) = (lib.params(), lib.sim_config());
    let x0 = g.fixed_point + State::new(0.0, 0.0, -0.1, 0.3);
    let mut nmpc = Nmpc::new(p, cfg, g.vc, lib.gains(), NmpcConfig::default());
    let mut sim = Sim::new(p, cfg, x0);
    let mut peak: f64 = 0.0;
    let run = rollout(
        &mut sim,
        &mut nmpc,
        &[],
        RolloutOptions {
            duration_s: 3.0,
            max_steps: Some(5),
            record: true,
        },
        |_, u| peak = peak.max(u.abs()),
    );
    assert!(run.fall.is_none(), "{:?}", run.fall);
    assert_eq!(run.impacts.len(), 5);
    assert!(peak <= p.torque_limit_nm + 1e-12);
    let st = nmpc.stats();
    assert!(st.solves >= 40, "{}", st.solves);
    assert!(
        st.converged + st.not_converged_used >= st.solves * 8 / 10,
        "{st:?}"
    );
    // Output error at the last strike is small (it tracks the constraint).
    let last = State::from(run.impacts[4].pre);
    assert!(g.vc.y(last[0], last[1]).abs() < 0.05);
    // A fresh controller plans within the bound, and playing its plan open loop keeps the
    // output closer to zero over the horizon than holding π0's first torque would.
    let mut n2 = Nmpc::new(p, cfg, g.vc, lib.gains(), NmpcConfig::default());
    let obs = Observation::at(0.0, 0.0, 0, x0);
    n2.control(&obs);
    let plan = n2.plan().to_vec();
    assert!(plan.iter().all(|v| v.abs() <= 4.0));
    let err = |useg: &dyn Fn(usize) -> f64| {
        let mut s = Sim::new(p, cfg, x0);
        let mut e = 0.0;
        for k in 0..350 {
            s.advance(useg(k / 50), 0.001);
            e += g.vc.y(s.x[0], s.x[1]).powi(2) + 0.01 * g.vc.dy(&s.x).powi(2);
        }
        e
    };
    let u_pi0 = IoLin::new(p, g.vc, lib.gains()).torque(&x0);
    let (e_plan, e_hold) = (err(&|j| plan[j]), err(&|_| u_pi0));
    assert!(e_plan < e_hold, "{e_plan} vs {e_hold}");
}

/// A synthetic value function: the target tube widened by 0.8 (weighted units).
struct Widened(TargetFamily);

impl ValueFunction for Widened {
    fn horizon(&self) -> f64 {
        0.5
    }
    fn beta_range(&self) -> (f64, f64) {
        self.0.library().range()
    }
    fn values(&self, q: &[ValueQuery]) -> Vec<f64> {
        q.iter()
            .map(|q| self.0.value(&q.x, q.beta).unwrap() - 0.8)
            .collect()
    }
}

#[test]
fn suite_counts_are_consistent_and_brt_split_uses_the_value_function() {
    let lib = lib();
    let fam = TargetFamily::new(lib.clone());
    let vf = Widened(fam.clone());
    let io = builtin_controller("io", &lib).unwrap();
    // A plug-in controller: zero torque, added in one line.
    let zero = ControllerEntry::new(
        "zero",
        Arc::new(|_b: f64| Ok(Box::new(ConstantTorque(0.0)) as Box<dyn Controller>)),
    );
    let opts = SuiteOptions {
        subsample: Some(300),
        seed: 5,
        ..SuiteOptions::default()
    };
    let res = run_suite(&lib, &[io, zero], Some(&vf), &opts).unwrap();
    assert_eq!(res.evaluated, 300);
    assert_eq!(res.indices.len(), 300);
    let brt = res.brt.as_ref().unwrap();
    let direct = res
        .indices
        .iter()
        .filter(|&&i| fam.value(&res.grid.states[i], 0.13).unwrap() <= 0.8)
        .count();
    assert_eq!(brt.inside.count, direct);
    assert!(brt.inside_delta.count >= brt.inside.count);
    for c in &res.controllers {
        assert_eq!(
            c.fell_before_entry + c.no_entry + c.fell_after_entry + c.success.count,
            300
        );
        let (i, o) = (
            c.success_inside_brt.unwrap(),
            c.success_outside_brt.unwrap(),
        );
        assert_eq!(i.n + o.n, 300);
        assert_eq!(i.count + o.count, c.success.count);
        assert_eq!(i.n, brt.inside.count);
    }
    // π0 does at least as well as no torque on this sample.
    assert!(res.controllers[0].success.count >= res.controllers[1].success.count);
    // Same seed, same subsample.
    let again = run_suite(
        &lib,
        &[builtin_controller("io", &lib).unwrap()],
        None,
        &opts,
    )
    .unwrap();
    assert_eq!(again.indices, res.indices);
    assert_eq!(again.controllers[0].success, res.controllers[0].success);
}

#[test]
fn push_presets_fall_without_a_switch_and_the_scripted_switch_recovers() {
    let lib = lib();
    let io = builtin_controller("io", &lib).unwrap();
    let sc = presets(&lib);
    assert!(sc.len() >= 6);
    let get = |n: &str| sc.iter().find(|s| s.name == n).unwrap();
    let run = |n: &str| {
        run_scenario(get(n), &lib, lib.params(), lib.sim_config(), "io", &io.make).unwrap()
    };
    let r = run("push_0096");
    assert!(r.fall.is_some());
    assert_eq!(r.push_times.len(), 1);
    let r = run("push_0096_switch");
    assert!(r.fall.is_none(), "{:?}", r.fall);
    assert_eq!(r.steps, 10);
    assert!(r.beta_cmd.contains(&0.13));
    let r = run("seq_increasing");
    assert!(r.fall.is_none());
    assert!(r.beta_cmd.windows(2).all(|w| w[1] >= w[0]));
}

#[test]
fn eval_command_writes_the_report_on_a_small_subsample() {
    let dir = std::env::temp_dir().join(format!("gaitreach-eval-{}", std::process::id()));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_gaitreach"))
        .args([
            "eval",
            "--suite",
            "paper",
            "--subsample",
            "40",
            "--seed",
            "2",
            "--controllers",
            "io,nmpc",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap();
    assert_eq!(json["grid"]["total"], 6600);
    assert_eq!(json["grid"]["evaluated"], 40);
    let ctrls = json["suite"]["controllers"].as_array().unwrap();
    assert_eq!(ctrls.len(), 2);
    assert!(ctrls[1]["nmpc"]["solves"].as_u64().unwrap() > 0);
    // π0's later entry windows (the default `--sensitivity 3,4`) ran, and their time is
    // reported beside the suite's, which does not count it.
    assert_eq!(
        json["sensitivity_entry_window"].as_array().unwrap().len(),
        2
    );
    assert!(json["sensitivity_wall_s"].as_f64().unwrap() > 0.0);
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(
        report.contains("not counted in the suite's wall time"),
        "{report}"
    );
    for f in [
        "report.md",
        "hitmap_io.svg",
        "hitmap_nmpc.svg",
        "exp_seq_minmax.svg",
        "exp_push_0096.svg",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_gaitreach"))
        .args(["eval", "--controllers", "nope", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn nmpc_forward_difference_gradient_matches_central_differences() {
    let lib = lib();
    let g = lib.gait(0.13).unwrap();
    let nmpc = Nmpc::new(
        lib.params(),
        lib.sim_config(),
        g.vc,
        lib.gains(),
        NmpcConfig::default(),
    );
    // A perturbed state whose 0.35 s prediction crosses a foot strike.
    let k = g.orbit.len() * 3 / 4;
    let x = g.orbit[k] + State::new(0.0, 0.0, -0.05, 0.2);
    let t_in_step = 0.75 * g.period;
    let u = [1.0, 0.5, -0.5, 0.8, 1.5, 0.0, -1.0];
    let grad = nmpc.predicted_gradient(&x, t_in_step, &u);
    let h = 1e-4;
    for s in 0..u.len() {
        let (mut up, mut dn) = (u, u);
        up[s] += h;
        dn[s] -= h;
        let c = (nmpc.predicted_cost(&x, t_in_step, &up) - nmpc.predicted_cost(&x, t_in_step, &dn))
            / (2.0 * h);
        assert!(
            (grad[s] - c).abs() <= 1e-3 * (1.0 + c.abs()),
            "segment {s}: fd {} vs central {c}",
            grad[s]
        );
    }
    // The prediction does cross a strike (checked with the same flow at 10 ms steps).
    let mut cfg = lib.sim_config();
    cfg.hold_s = 0.01;
    let (mut xs, mut tis, mut strikes) = (x, t_in_step, 0);
    for &us in &u {
        let out = gaitreach::walker::flow(&lib.params(), &cfg, &mut xs, &mut tis, us, 0.05);
        strikes += out.impacts.len();
        assert!(out.fall.is_none());
    }
    assert!(strikes >= 1);
    assert!(grad.iter().any(|v| v.abs() > 1e-6));
}

#[test]
fn osp_plugs_in_through_a_value_function() {
    let lib = lib();
    let vf: gaitreach::control::SharedValue = Arc::new(Widened(TargetFamily::new(lib.clone())));
    assert!(
        gaitreach::eval::value_controller(
            "nope",
            &lib,
            vf.clone(),
            gaitreach::control::Calibration::uncalibrated(0.5)
        )
        .is_none()
    );
    let entries: Vec<ControllerEntry> = ["osp", "osp-switch"]
        .iter()
        .map(|n| {
            gaitreach::eval::value_controller(
                n,
                &lib,
                vf.clone(),
                gaitreach::control::Calibration::uncalibrated(0.5),
            )
            .unwrap()
        })
        .collect();
    let opts = SuiteOptions {
        subsample: Some(30),
        seed: 9,
        ..SuiteOptions::default()
    };
    let res = run_suite(&lib, &entries, Some(vf.as_ref()), &opts).unwrap();
    assert_eq!(res.controllers.len(), 2);
    for c in &res.controllers {
        assert_eq!(
            c.fell_before_entry + c.no_entry + c.fell_after_entry + c.success.count,
            30
        );
    }
}

/// π0 that accepts commanded gaits as its desired gait (as gait switching does), counting
/// them; the scenario runner must hand it the command instead of rebuilding it.
struct Commandable {
    pi0: IoLin,
    commands: Arc<std::sync::Mutex<Vec<f64>>>,
}

impl Controller for Commandable {
    fn control(&mut self, obs: &Observation) -> f64 {
        self.pi0.control(obs)
    }
    fn set_desired(&mut self, beta: f64) -> bool {
        self.commands.lock().unwrap().push(beta);
        true
    }
    fn name(&self) -> &'static str {
        "commandable"
    }
}

#[test]
fn scenarios_hand_commands_to_switching_controllers_and_rebuild_fixed_ones() {
    let lib = lib();
    let sc = presets(&lib);
    let seq = sc.iter().find(|s| s.name == "seq_increasing").unwrap();
    let builds = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let commands = Arc::new(std::sync::Mutex::new(Vec::new()));
    let (b, c, l) = (builds.clone(), commands.clone(), lib.clone());
    let make: gaitreach::eval::Factory = Arc::new(move |beta: f64| {
        b.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        Ok(Box::new(Commandable {
            pi0: IoLin::new(l.params(), l.gait(beta)?.vc, l.gains()),
            commands: c.clone(),
        }) as Box<dyn Controller>)
    });
    let r = run_scenario(seq, &lib, lib.params(), lib.sim_config(), "c", &make).unwrap();
    let changes = r.beta_cmd.windows(2).filter(|w| w[1] != w[0]).count();
    assert!(changes >= 5, "{changes} command changes");
    assert_eq!(
        builds.load(std::sync::atomic::Ordering::SeqCst),
        1,
        "built once"
    );
    assert_eq!(commands.lock().unwrap().len(), changes);
    // A fixed-gait controller is rebuilt at every change.
    let io = builtin_controller("io", &lib).unwrap();
    let n = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let (n2, f) = (n.clone(), io.make.clone());
    let counting: gaitreach::eval::Factory = Arc::new(move |beta: f64| {
        n2.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        f(beta)
    });
    let r = run_scenario(seq, &lib, lib.params(), lib.sim_config(), "io", &counting).unwrap();
    let changes = r.beta_cmd.windows(2).filter(|w| w[1] != w[0]).count();
    assert_eq!(n.load(std::sync::atomic::Ordering::SeqCst), changes + 1);
}

/// The suite takes `osp-paper`'s outcome from `osp-switch-paper` wherever that ran as it;
/// the results are those of simulating every state again.
#[test]
fn shared_base_outcomes_equal_simulating_them_again() {
    let lib = lib();
    let vf: gaitreach::control::SharedValue =
        Arc::new(gaitreach::reach::learned::LearnedValue::embedded().unwrap());
    let calib = gaitreach::control::Calibration::embedded().unwrap();
    // The base first in the list: the suite still runs the wrapper before it.
    let entries: Vec<ControllerEntry> = ["osp-paper", "osp-switch-paper"]
        .iter()
        .map(|n| gaitreach::eval::value_controller(n, &lib, vf.clone(), calib.clone()).unwrap())
        .collect();
    let opts = SuiteOptions {
        subsample: Some(24),
        seed: 4,
        ..SuiteOptions::default()
    };
    let shared = run_suite(&lib, &entries, Some(vf.as_ref()), &opts).unwrap();
    let alone = SuiteOptions {
        share_base: false,
        ..opts.clone()
    };
    let again = run_suite(&lib, &entries, Some(vf.as_ref()), &alone).unwrap();
    let names = |r: &gaitreach::eval::SuiteResult| {
        r.controllers
            .iter()
            .map(|c| c.name.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(names(&shared), ["osp-paper", "osp-switch-paper"]);
    assert_eq!(names(&again), names(&shared));
    let s = shared.controllers[0].shared.as_ref().unwrap();
    assert_eq!(s.from, ["osp-switch-paper"]);
    assert!(s.states > 0 && s.states < 24, "{} of 24 shared", s.states);
    assert!(again.controllers.iter().all(|c| c.shared.is_none()));
    assert!(shared.controllers[1].shared.is_none());
    for (a, b) in shared.controllers.iter().zip(&again.controllers) {
        assert_eq!(a.outcomes.len(), b.outcomes.len());
        for (x, y) in a.outcomes.iter().zip(&b.outcomes) {
            assert_eq!(x.phase, y.phase, "{}", a.name);
            assert_eq!(x.entry, y.entry, "{}", a.name);
            assert_eq!(x.fall, y.fall, "{}", a.name);
            assert_eq!(x.sim_time.to_bits(), y.sim_time.to_bits(), "{}", a.name);
            assert_eq!(x.final_l.map(f64::to_bits), y.final_l.map(f64::to_bits));
        }
        assert_eq!(a.success, b.success);
    }
    // A wrapper built on another value function is another closed loop: nothing shared.
    let other: gaitreach::control::SharedValue =
        Arc::new(gaitreach::reach::learned::LearnedValue::embedded().unwrap());
    let mixed = [
        entries[0].clone(),
        gaitreach::eval::value_controller("osp-switch-paper", &lib, other, calib).unwrap(),
    ];
    let few = SuiteOptions {
        subsample: Some(4),
        ..opts
    };
    let res = run_suite(&lib, &mixed, Some(vf.as_ref()), &few).unwrap();
    assert!(res.controllers.iter().all(|c| c.shared.is_none()));
}
