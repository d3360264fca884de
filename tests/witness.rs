//! Witnesses and the shooting law: the Lipschitz-skipping running minimum is exact, the
//! shooting law follows the plans it finds into the target, stays out of the way where the
//! value says "outside", gait switching under the `Witnessed` policy switches only on a
//! simulated path, and `gaitreach audit` reports counts that match its rows.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;
use std::sync::Arc;

use gaitreach::control::calibration::Level;
use gaitreach::control::{
    Calibration, Desired, GaitSwitching, IoLin, Osp, OspConfig, RolloutOptions, SwitchPolicy,
    rollout,
};
use gaitreach::eval::witness::{Goal, Problem, reach_run};
use gaitreach::gait::Library;
use gaitreach::reach::{TargetFamily, ValueFunction, ValueQuery};
use gaitreach::walker::{Sim, State};

/// `V ≡ c`: the value's claim is the same everywhere.
struct Constant(f64);

impl ValueFunction for Constant {
    fn horizon(&self) -> f64 {
        0.5
    }
    fn beta_range(&self) -> (f64, f64) {
        (0.072, 0.145)
    }
    fn values(&self, q: &[ValueQuery]) -> Vec<f64> {
        vec![self.0; q.len()]
    }
}

fn family() -> TargetFamily {
    TargetFamily::new(Library::embedded().unwrap())
}

/// A test-domain state with a witness (the audit found one in 57 rollouts) that π0 alone
/// does not bring into L within T.
fn witnessed_state(_fam: &TargetFamily) -> [f64; 4] {
    [
        0.07184136934873475,
        -0.7016494680164729,
        -0.6925691740813029,
        0.7737138490309614,
    ]
}

#[test]
fn running_minimum_of_l_is_exact() {
    let fam = family();
    let p = Problem::new(&fam, 0.13, Goal::Reach { horizon: 0.5 }).unwrap();
    let target = fam.at(0.13).unwrap();
    let g = fam.library().gait(0.13).unwrap();
    for dx in [
        [0.05, -0.1, 0.6, -1.5],
        [-0.02, 0.05, -0.4, 1.0],
        [0.0, 0.0, 0.9, 2.0],
    ] {
        let fp: [f64; 4] = g.fixed_point.into();
        let x0: [f64; 4] = std::array::from_fn(|r| fp[r] + dx[r]);
        let mut pi0 = IoLin::new(p.params, g.vc, p.gains);
        let (best, entered) = reach_run(&p, &mut pi0, &x0, 0.5);
        // Brute force: l at every hold instant and on both sides of every strike.
        let mut sim = Sim::new(p.params, p.cfg, State::from(x0));
        let mut pi0 = IoLin::new(p.params, g.vc, p.gains);
        let run = rollout(
            &mut sim,
            &mut pi0,
            &[],
            RolloutOptions {
                duration_s: 0.5,
                max_steps: None,
                record: true,
            },
            |_, _| {},
        );
        let mut exact = f64::INFINITY;
        let mut first_in = None;
        let mut points: Vec<(f64, [f64; 4])> = run
            .times
            .iter()
            .copied()
            .zip(run.states.iter().copied())
            .collect();
        if run.fall.is_none() {
            points.push((run.final_time, run.final_state));
        }
        for ev in &run.impacts {
            points.push((ev.t, ev.pre));
            points.push((ev.t, ev.post));
        }
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (t, x) in points {
            let l = target.value(&x);
            if first_in.is_none() {
                exact = exact.min(l);
                if l <= 0.0 {
                    first_in = Some(t);
                }
            }
        }
        assert_eq!(entered.is_some(), first_in.is_some(), "{dx:?}");
        if entered.is_none() {
            assert!((best - exact).abs() < 1e-9, "{dx:?}: {best} vs {exact}");
        }
    }
}

#[test]
fn shooting_law_follows_its_plan_into_the_target() {
    let fam = Arc::new(family());
    let p = Problem::new(&fam, 0.13, Goal::Reach { horizon: 0.5 }).unwrap();
    let x0 = witnessed_state(&fam);
    let g = fam.library().gait(0.13).unwrap();
    let mut pi0 = IoLin::new(p.params, g.vc, p.gains);
    assert!(
        reach_run(&p, &mut pi0, &x0, 0.5).1.is_none(),
        "π0 alone must miss"
    );
    // The value claims the state is inside, so the shooting law searches.
    let vf = Arc::new(Constant(-1.0));
    // Once a plan enters, the closed loop must follow it into L (the prediction is the
    // simulator itself).
    let mut osp = Osp::new(vf, fam.clone(), 0.13, OspConfig::default()).unwrap();
    let (_, t) = reach_run(&p, &mut osp, &x0, 0.5);
    assert!(t.is_some_and(|t| t <= 0.5), "shooting OSP missed L");
}

#[test]
fn shooting_law_stays_out_where_the_value_says_outside() {
    // V > 0 everywhere: the default OSP must act exactly as the paper's one-step rule.
    let fam = Arc::new(family());
    let x0 = witnessed_state(&fam);
    let lib = fam.library();
    let torques = |cfg: OspConfig| {
        let mut osp = Osp::new(Arc::new(Constant(1.0)), fam.clone(), 0.13, cfg).unwrap();
        let mut sim = Sim::new(lib.params(), lib.sim_config(), State::from(x0));
        rollout(
            &mut sim,
            &mut osp,
            &[],
            RolloutOptions {
                duration_s: 0.4,
                max_steps: None,
                record: true,
            },
            |_, _| {},
        )
        .torques
    };
    assert_eq!(torques(OspConfig::default()), torques(OspConfig::paper()));
    assert!(OspConfig::default().shooting > 0 && OspConfig::paper().shooting == 0);
}

fn gaitreach(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_gaitreach"))
        .args(args)
        .output()
        .expect("run gaitreach")
}

#[test]
fn audit_counts_match_its_rows_and_reuse_reproduces_them() {
    let dir = std::env::temp_dir().join(format!("gaitreach-audit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("audit.json");
    let out = gaitreach(&[
        "audit",
        "--samples",
        "6",
        "--seed",
        "3",
        "--budget",
        "60",
        "--json",
        "--out",
        file.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = j["states"].as_array().unwrap();
    assert_eq!(rows.len(), 6);
    let count =
        |f: &dyn Fn(&serde_json::Value) -> bool| rows.iter().filter(|r| f(r)).count() as u64;
    let s = &j["summary"];
    assert_eq!(s["n"], 6);
    assert_eq!(
        s["witnessed"].as_u64().unwrap(),
        count(&|r| r["witness"] == true)
    );
    assert_eq!(
        s["under_estimates"].as_u64().unwrap(),
        count(&|r| r["witness"] == true && r["value_inside"] == false)
    );
    assert_eq!(
        s["unconfirmed_inside"].as_u64().unwrap(),
        count(&|r| r["witness"] == false && r["value_inside"] == true)
    );
    for r in rows {
        assert!(r["rollouts"].as_u64().unwrap() <= 60);
        // A witness carries its plan, one value per 25 ms segment over T = 0.5 s.
        if r["witness"] == true && r["witness_time"].as_f64().unwrap() > 0.0 {
            assert_eq!(r["plan"].as_array().unwrap().len(), 20);
        }
        // A witness found at t = 0 means the state starts in L.
        assert_eq!(r["value_inside"], r["value_t"].as_f64().unwrap() <= 0.0);
    }
    let again = gaitreach(&["audit", "--reuse", file.to_str().unwrap(), "--json"]);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    let k: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!(k["summary"], j["summary"]);
    // Bad input: a clear message and exit status 2.
    let bad = gaitreach(&["audit", "--beta", "0.5", "--samples", "2"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("beta"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A witness replayed by `trace` reproduces the search's trajectory (it enters L at the
/// witness time), and the bound it gives a later state holds for that state on its own:
/// the rest of the plan, run from there, traces the same `l` (the walker is autonomous).
#[test]
fn replayed_witness_bounds_hold_from_every_later_state() {
    use gaitreach::eval::witness::{SearchConfig, search, trace};
    let fam = family();
    let p = Problem::new(&fam, 0.13, Goal::Reach { horizon: 0.5 }).unwrap();
    let cfg = SearchConfig::default();
    let x0 = witnessed_state(&fam);
    let w = search(&p, &cfg, &x0, 1);
    assert!(w.found, "the test state has a witness");
    let tr = trace(&p, w.parameterisation, &w.sequence, w.segment_s, &x0, 1.0);
    let entry =
        tr.l.iter()
            .position(|&v| v <= 0.0)
            .expect("the replay enters L");
    let t_entry = entry as f64 * tr.hold_s;
    let wt = w.time.unwrap();
    assert!(
        (t_entry - wt).abs() <= tr.hold_s + 1e-9,
        "replay enters at {t_entry}, the search at {wt}"
    );
    // Restart from a later segment boundary with the rest of the plan (open loop only: a π0
    // residual's base is state feedback, so it shifts the same way).
    let seg = (w.segment_s / tr.hold_s).round() as usize;
    let k = (entry / seg).clamp(1, 2);
    let j = k * seg;
    let rest: Vec<f64> = w.sequence.iter().skip(k).copied().collect();
    let tail = trace(&p, w.parameterisation, &rest, w.segment_s, &tr.xs[j], 0.3);
    for (i, (a, b)) in tail.l.iter().zip(&tr.l[j..]).enumerate().skip(1) {
        assert!((a - b).abs() < 1e-6, "sample {i}: {a} vs {b}");
    }
}

/// `V(T, x; β) = v` for the listed gaits, `+1` (outside) for every other.
struct PerGait(Vec<(f64, f64)>);

impl ValueFunction for PerGait {
    fn horizon(&self) -> f64 {
        0.5
    }
    fn beta_range(&self) -> (f64, f64) {
        (0.072, 0.145)
    }
    fn values(&self, q: &[ValueQuery]) -> Vec<f64> {
        q.iter()
            .map(|q| {
                self.0
                    .iter()
                    .find(|(b, _)| (b - q.beta).abs() < 1e-12)
                    .map_or(1.0, |&(_, v)| v)
            })
            .collect()
    }
}

fn level(beta: f64, delta: f64) -> Level {
    Level {
        beta,
        delta,
        certified: true,
        rounds: vec![],
        verification: None,
        wall_time_s: 0.0,
        proposal: None,
    }
}

/// The switcher of `policy` on `vf`, β* = `desired`, over the library's gaits.
fn switcher(
    fam: &Arc<TargetFamily>,
    vf: PerGait,
    desired: f64,
    calib: Calibration,
    policy: SwitchPolicy,
) -> GaitSwitching {
    let osp = Osp::new(Arc::new(vf), fam.clone(), desired, OspConfig::default()).unwrap();
    let mut sw = GaitSwitching::new(osp, Desired::Fixed(desired), calib);
    sw.policy = policy;
    sw
}

#[test]
fn witnessed_switching_takes_a_gait_only_on_a_simulated_path() {
    let fam = Arc::new(family());
    let betas = fam.library().betas();
    let (near, low) = (betas[16], betas[5]); // 0.1304 and 0.09025
    let x0 = witnessed_state(&fam);
    let reach = |sw: &mut GaitSwitching, beta: f64, x: &[f64; 4]| {
        let p = Problem::new(&fam, beta, Goal::Reach { horizon: 0.5 }).unwrap();
        reach_run(&p, sw, x, 0.5).1
    };
    // β* outside, `near` claimed inside: the value's claim holds (a path exists), so the
    // switch is taken, and the walker follows its plan into L(near).
    let claim = || PerGait(vec![(near, -1.0)]);
    let calib = Calibration::uncalibrated(0.5);
    let mut sw = switcher(&fam, claim(), low, calib.clone(), SwitchPolicy::Witnessed);
    let t = reach(&mut sw, near, &x0);
    assert_eq!(sw.events.len(), 1, "{:?}", sw.events);
    assert_eq!((sw.events[0].from, sw.events[0].to), (low, near));
    assert!(t.is_some_and(|t| t <= 0.5), "the witnessed switch missed L");

    // The same claim from a state with no path (swing foot about to strike far out, moving
    // the wrong way): the paper's rule switches on the claim, the witnessed one does not.
    let doomed = [0.3, -0.6, 2.0, -4.0];
    let mut paper = switcher(
        &fam,
        claim(),
        low,
        calib.clone(),
        SwitchPolicy::SmallestMargin,
    );
    reach(&mut paper, near, &doomed);
    assert!(!paper.events.is_empty(), "the paper's rule takes the claim");
    let mut sw = switcher(&fam, claim(), low, calib, SwitchPolicy::Witnessed);
    assert_eq!(reach(&mut sw, near, &doomed), None);
    assert!(sw.events.is_empty(), "{:?}", sw.events);

    // β* = `near` is infeasible at its calibrated level (V = -0.2 > δ = -0.5) but the
    // shooting law still searches it (V ≤ 0) and finds the path; `low` is claimed feasible
    // by far. The paper's rule leaves for `low` before any plan exists; the witnessed rule
    // keeps β*, whose plan enters.
    let calib = Calibration {
        levels: vec![level(low, 0.0), level(near, -0.5)],
        ..Calibration::uncalibrated(0.5)
    };
    let claims = || PerGait(vec![(near, -0.2), (low, -1.0)]);
    let mut paper = switcher(
        &fam,
        claims(),
        near,
        calib.clone(),
        SwitchPolicy::SmallestMargin,
    );
    reach(&mut paper, near, &x0);
    assert_eq!(paper.events.first().map(|e| e.to), Some(low));
    let mut sw = switcher(&fam, claims(), near, calib, SwitchPolicy::Witnessed);
    let t = reach(&mut sw, near, &x0);
    assert!(sw.events.is_empty(), "{:?}", sw.events);
    assert!(t.is_some_and(|t| t <= 0.5), "β*'s own plan missed L");
}

/// `audit --checkpoint` resumes: a run cut off mid-line (a torn last row) and rerun gives
/// the rows of an uninterrupted run, the convergence table reads off the same search, and
/// another audit's checkpoint is refused with a message that names it.
#[test]
fn an_audit_resumed_from_a_torn_checkpoint_equals_an_uninterrupted_one() {
    let dir = std::env::temp_dir().join(format!("gaitreach-ckpt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ckpt = dir.join("audit.jsonl");
    let ckpt_s = ckpt.to_str().unwrap();
    let args = [
        "audit",
        "--samples",
        "5",
        "--seed",
        "4",
        "--budgets",
        "20,40",
        "--json",
    ];
    let run = |extra: &[&str]| {
        let mut a: Vec<&str> = args.to_vec();
        a.extend_from_slice(extra);
        let out = gaitreach(&a);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let whole = run(&[]);
    let first = run(&["--checkpoint", ckpt_s]);
    assert_eq!(first["states"], whole["states"]);
    let text = std::fs::read_to_string(&ckpt).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1 + 5, "a header and one row per state");
    // Keep the header, two rows and half of the third: a kill mid-write.
    let torn = format!(
        "{}\n{}\n{}\n{}",
        lines[0],
        lines[1],
        lines[2],
        &lines[3][..lines[3].len() / 2]
    );
    std::fs::write(&ckpt, torn).unwrap();
    let resumed = run(&["--checkpoint", ckpt_s]);
    assert_eq!(resumed["states"], whole["states"]);
    let counts = |j: &serde_json::Value| -> Vec<(u64, u64)> {
        let rows = j["convergence"].as_array().unwrap();
        rows.iter()
            .map(|r| {
                (
                    r["budget"].as_u64().unwrap(),
                    r["witnessed"].as_u64().unwrap(),
                )
            })
            .collect()
    };
    assert_eq!(counts(&resumed), counts(&whole));
    let rows = resumed["convergence"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert!(rows[0]["witnessed"].as_u64() <= rows[1]["witnessed"].as_u64());
    // Another audit (another seed) must not reuse this file.
    let other = gaitreach(&[
        "audit",
        "--samples",
        "5",
        "--seed",
        "5",
        "--budget",
        "20",
        "--checkpoint",
        ckpt_s,
    ]);
    assert_eq!(other.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&other.stderr).contains("audit.jsonl"));
    let _ = std::fs::remove_dir_all(&dir);
}
