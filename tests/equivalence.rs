//! Behaviour fixture for refactors: per-state outcomes of the paper's evaluation on a fixed
//! subsample of the test grid, compared with `tests/data/outcomes_200.json`.
//!
//! The states are every `n / 200`-th state of `Grid::new(GridSpec::paper(), ..).states`
//! (index `k * n / 200`, `k = 0..200`); the switching controllers run on every second
//! of those (see [`CONTROLLERS`]). Each controller is built exactly as
//! `gaitreach eval` builds it on the embedded assets (gait library, learned value,
//! calibration) and judged with [`evaluate_state`] under [`SuccessSpec::paper`]. Compared
//! per state: the success phase, the strike count, time and gait at entry, the fall reason.
//!
//! Regenerate the file after an intended behaviour change (a new value asset, a new
//! calibration, a changed success definition), and say why in the commit:
//!
//! ```text
//! GAITREACH_REGEN=1 cargo test --release --test equivalence
//! ```

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;
use std::sync::Arc;

use gaitreach::control::{Calibration, Controller, Observation, SharedValue};
use gaitreach::eval::{
    ControllerEntry, EntryPhase, Grid, GridSpec, Outcome, SuccessSpec, builtin_controller,
    evaluate_state, value_controller,
};
use gaitreach::gait::Library;
use gaitreach::reach::TargetFamily;
use gaitreach::reach::learned::LearnedValue;
use gaitreach::walker::State;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// States of the subsample.
const STATES: usize = 200;
/// Evaluated controllers (those of `gaitreach eval` on the embedded assets) and the stride
/// each runs with over the 200 states: the switching controllers (≈ 0.25 s a state in
/// release) run on every second state, the rescue variants (a plan search of up to 1,000
/// rollouts a step) on every fourth, to keep the whole test near 40 s on two cores.
const CONTROLLERS: [(&str, usize); 10] = [
    ("io", 1),
    ("nmpc", 1),
    ("osp-paper", 1),
    ("osp", 1),
    ("osp-switch-paper", 2),
    ("osp-switch", 2),
    ("osp-switch-nearest", 2),
    ("osp-switch-witness", 2),
    ("osp-rescue", 4),
    ("osp-switch-rescue", 4),
];

/// One state's outcome, as stored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Record {
    /// Index into the filtered paper grid.
    index: usize,
    phase: String,
    /// Strike count at entry (0: entered before the first strike).
    entry_strikes: Option<usize>,
    entry_t: Option<f64>,
    entry_beta: Option<f64>,
    fall: Option<String>,
}

#[derive(Debug, Serialize, Deserialize)]
struct Fixture {
    regenerate: String,
    states: usize,
    controllers: Vec<(String, Vec<Record>)>,
}

fn data_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/outcomes_200.json")
}

fn phase_name(p: EntryPhase) -> String {
    serde_json::to_value(p)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| format!("{p:?}"))
}

fn record(index: usize, o: &Outcome) -> Record {
    Record {
        index,
        phase: phase_name(o.phase),
        entry_strikes: o.entry.map(|e| e.1),
        entry_t: o.entry.map(|e| e.0),
        entry_beta: o.entry.map(|e| e.2),
        fall: o.fall.map(|f| f.name().to_string()),
    }
}

fn entry(name: &str, lib: &Library, vf: &SharedValue, calib: &Calibration) -> ControllerEntry {
    builtin_controller(name, lib)
        .or_else(|| value_controller(name, lib, vf.clone(), calib.clone()))
        .unwrap_or_else(|| panic!("unknown controller {name}"))
}

/// What every test here runs on: the embedded assets, as `gaitreach eval` loads them, and
/// the paper's grid and success definition.
struct Embedded {
    lib: Library,
    vf: SharedValue,
    calib: Calibration,
    fam: TargetFamily,
    spec: SuccessSpec,
    grid: Grid,
}

fn embedded() -> Embedded {
    let lib = Library::embedded().unwrap();
    Embedded {
        vf: Arc::new(LearnedValue::embedded().unwrap()),
        calib: Calibration::embedded().unwrap(),
        fam: TargetFamily::new(lib.clone()),
        spec: SuccessSpec::paper(),
        grid: Grid::new(GridSpec::paper(), &lib.params()),
        lib,
    }
}

impl Embedded {
    /// The registry controller `name` as `gaitreach eval` builds it.
    fn entry(&self, name: &str) -> ControllerEntry {
        entry(name, &self.lib, &self.vf, &self.calib)
    }

    /// The success test of `ctrl` from grid state `i`.
    fn outcome(&self, ctrl: &mut dyn Controller, i: usize) -> Outcome {
        let l = &self.lib;
        evaluate_state(
            l.params(),
            l.sim_config(),
            &self.fam,
            l.gains(),
            &self.spec,
            ctrl,
            &self.grid.states[i],
        )
    }

    /// Every `step`-th state of the fixture's subsample.
    fn states(&self, step: usize) -> Vec<usize> {
        let n = self.grid.states.len();
        (0..STATES).step_by(step).map(|k| k * n / STATES).collect()
    }
}

fn run_all() -> Fixture {
    let env = embedded();
    let controllers = CONTROLLERS
        .iter()
        .map(|&(name, stride)| {
            let e = env.entry(name);
            let t0 = std::time::Instant::now();
            let records = env
                .states(stride)
                .par_iter()
                .map(|&i| {
                    let mut ctrl = (e.make)(env.spec.beta).unwrap();
                    record(i, &env.outcome(ctrl.as_mut(), i))
                })
                .collect();
            eprintln!("{name}: {:.1} s", t0.elapsed().as_secs_f64());
            (name.to_string(), records)
        })
        .collect();
    Fixture {
        regenerate: "GAITREACH_REGEN=1 cargo test --release --test equivalence".into(),
        states: STATES,
        controllers,
    }
}

fn close(a: Option<f64>, b: Option<f64>) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => (a - b).abs() <= 1e-9 * (1.0 + a.abs()),
        (None, None) => true,
        _ => false,
    }
}

#[test]
fn evaluation_outcomes_match_the_stored_fixture() {
    let now = run_all();
    let path = data_path();
    if std::env::var_os("GAITREACH_REGEN").is_some_and(|v| v == "1") {
        let text = serde_json::to_string_pretty(&now).unwrap();
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, text + "\n").unwrap();
        eprintln!("wrote {}", path.display());
        return;
    }
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; create it with GAITREACH_REGEN=1 cargo test --release --test equivalence",
            path.display()
        )
    });
    let stored: Fixture = serde_json::from_str(&text).unwrap();
    let names = |f: &Fixture| {
        f.controllers
            .iter()
            .map(|c| c.0.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(names(&now), names(&stored), "controller list changed");
    let mut diffs = Vec::new();
    for ((name, got), (_, want)) in now.controllers.iter().zip(&stored.controllers) {
        assert_eq!(got.len(), want.len(), "{name}: state count changed");
        for (g, w) in got.iter().zip(want) {
            let same = g.index == w.index
                && g.phase == w.phase
                && g.entry_strikes == w.entry_strikes
                && g.fall == w.fall
                && close(g.entry_t, w.entry_t)
                && close(g.entry_beta, w.entry_beta);
            if !same {
                diffs.push(format!("{name}: stored {w:?}, now {g:?}"));
            }
        }
    }
    assert!(
        diffs.is_empty(),
        "{} outcomes differ from {} (regenerate only for an intended change):\n{}",
        diffs.len(),
        path.display(),
        diffs.join("\n")
    );
}

/// A controller that logs every torque it returns and passes everything else through.
struct Logged {
    inner: Box<dyn Controller>,
    torques: Vec<u64>,
}

impl Controller for Logged {
    fn control(&mut self, obs: &Observation) -> f64 {
        let u = self.inner.control(obs);
        self.torques.push(u.to_bits());
        u
    }
    fn on_impact(&mut self, post: &State, step: usize) {
        self.inner.on_impact(post, step);
    }
    fn active_beta(&self) -> Option<f64> {
        self.inner.active_beta()
    }
    fn ran_as_base(&self) -> bool {
        self.inner.ran_as_base()
    }
    fn name(&self) -> &'static str {
        self.inner.name()
    }
}

/// What lets the suite take a base controller's outcome from its wrapper
/// (`SuiteOptions::share_base`): a switching run that says it ran as its base returned the
/// base's torques, bit for bit, at every hold, with the same outcome.
#[test]
fn a_switching_run_that_ran_as_its_base_is_the_base_bit_for_bit() {
    let env = embedded();
    // 25 states spread over the grid (every 8th of the fixture's 200; ≈ 3 s in release).
    let indices = env.states(8);
    for wrapper in ["osp-switch-paper", "osp-switch", "osp-switch-witness"] {
        let w = env.entry(wrapper);
        let base = w.base_name().unwrap();
        let b = env.entry(base);
        let runs: Vec<(bool, bool)> = indices
            .par_iter()
            .map(|&i| {
                let run = |e: &ControllerEntry| {
                    let mut c = Logged {
                        inner: (e.make)(env.spec.beta).unwrap(),
                        torques: Vec::new(),
                    };
                    let o = env.outcome(&mut c, i);
                    let as_base = c.ran_as_base();
                    (record(i, &o), c.torques, as_base)
                };
                let (rw, tw, as_base) = run(&w);
                let (rb, tb, _) = run(&b);
                if as_base {
                    assert_eq!(
                        tw, tb,
                        "{wrapper} at state {i}: torques differ from {base}'s"
                    );
                    assert_eq!(rw, rb, "{wrapper} at state {i}");
                }
                (as_base, rw == rb)
            })
            .collect();
        let as_base = runs.iter().filter(|r| r.0).count();
        eprintln!(
            "{wrapper}: ran as {base} on {as_base} of {} states",
            runs.len()
        );
        // Both kinds occur, so the claim is exercised and can be wrong.
        assert!(as_base > 0, "{wrapper} never ran as {base}");
        assert!(as_base < runs.len(), "{wrapper} never switched");
    }
}

/// The shipped calibration certifies the law the switching controllers and the app run:
/// a change of `OspConfig::default()`'s law (period, torques, shooting budgets) needs
/// `assets/calibration.json` made again under it, and `tests/data/outcomes_200.json`
/// re-recorded. The app's `interactive()` law is named as the default (its label leaves
/// out how a live view spreads the searches over control calls).
#[test]
fn the_shipped_calibration_certifies_the_default_law() {
    use gaitreach::control::OspConfig;
    let calib = Calibration::embedded().unwrap();
    assert_eq!(calib.generator.controller, OspConfig::default().label());
    assert_eq!(
        OspConfig::interactive().label(),
        OspConfig::default().label()
    );
    let stronger = OspConfig {
        shooting_first: 2048,
        ..OspConfig::default()
    };
    assert_ne!(stronger.label(), OspConfig::default().label());
}
