//! The paper's experiments (Figs. 6–7) as named, replayable scenarios: a commanded gait
//! per step and pushes given by step and time into the step. [`presets`] is the one list:
//! the evaluation runs it and the app's preset buttons replay it. The controller comes from a
//! [`Factory`]: it is rebuilt with the commanded β whenever the command changes at a foot
//! strike (a gait-switching controller receives the *commanded* β and reports the gait it
//! actually tracks through `active_beta`).

use serde::Serialize;

use super::Factory;
use crate::control::Controller;
use crate::gait::Library;
use crate::walker::{Fall, Params, Sim, SimConfig, State};

/// A velocity jump during step `step` (0 = the first), `t_in_step` seconds after its
/// start (applied at the first hold instant at or after it).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PushAt {
    /// Step the push happens in (0 = the first).
    pub step: usize,
    /// Time into that step at which the push is due (s).
    pub t_in_step: f64,
    /// Velocity jump `(Δdq1, Δdq2)` (rad/s).
    pub ddq: [f64; 2],
}

impl PushAt {
    /// Whether it is due at `t_in_step` seconds into step `step` (0 = the first).
    pub fn is_due(&self, step: usize, t_in_step: f64) -> bool {
        self.step == step && t_in_step >= self.t_in_step - 1e-12
    }
}

/// A replayable experiment.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Scenario {
    /// Stable identifier of the scenario.
    pub name: String,
    /// A few words for a button (the app's presets); not part of the report's data.
    #[serde(skip)]
    pub label: String,
    /// What the scenario tests, in a sentence.
    pub description: String,
    /// Commanded β for step k (the last value holds afterwards).
    pub beta_cmd: Vec<f64>,
    /// Initial state (None: the post-impact fixed point of `beta_cmd[0]`).
    pub x0: Option<[f64; 4]>,
    /// Pushes applied during the run.
    pub pushes: Vec<PushAt>,
    /// Foot strikes to simulate.
    pub steps: usize,
}

impl Scenario {
    /// Commanded β during step `k`.
    pub fn beta_at(&self, k: usize) -> f64 {
        self.beta_cmd
            .get(k)
            .or(self.beta_cmd.last())
            .copied()
            .unwrap_or(crate::paper::BETA)
    }
}

/// The presets. β = 0.1485 of the paper lies outside our library's range
/// [0.072, 0.145]; its push scenarios use 0.145.
pub fn presets(lib: &Library) -> Vec<Scenario> {
    let (lo, hi) = lib.range();
    let n = 12;
    let ramp: Vec<f64> = (0..n)
        .map(|k| lo + (hi - lo) * k as f64 / (n - 1) as f64)
        .collect();
    let mut down = ramp.clone();
    down.reverse();
    let minmax: Vec<f64> = (0..n)
        .map(|k| if (k / 2) % 2 == 0 { hi } else { lo })
        .collect();
    let push =
        |beta: f64, after: Option<f64>, ddq: [f64; 2], name: &str, label: String, what: &str| {
            Scenario {
                name: name.into(),
                label,
                description: what.into(),
                beta_cmd: match after {
                    None => vec![beta],
                    Some(b) => vec![beta, beta, beta, beta, b],
                },
                x0: None,
                pushes: vec![PushAt {
                    step: 3,
                    t_in_step: 0.1,
                    ddq,
                }],
                steps: 10,
            }
        };
    let b2 = hi.min(0.1485);
    vec![
        Scenario {
            name: "seq_increasing".into(),
            label: "β increasing".into(),
            description: format!("β commanded from {lo:.3} up to {hi:.3} in {n} steps (Fig. 6a)"),
            beta_cmd: ramp,
            x0: None,
            pushes: vec![],
            steps: n + 2,
        },
        Scenario {
            name: "seq_decreasing".into(),
            label: "β decreasing".into(),
            description: format!("β commanded from {hi:.3} down to {lo:.3} in {n} steps (Fig. 6b)"),
            beta_cmd: down,
            x0: None,
            pushes: vec![],
            steps: n + 2,
        },
        Scenario {
            name: "seq_minmax".into(),
            label: "β min/max every 2 steps".into(),
            description: format!(
                "β commanded between {hi:.3} and {lo:.3}, switching every two steps (Fig. 6c)"
            ),
            beta_cmd: minmax,
            x0: None,
            pushes: vec![],
            steps: n + 2,
        },
        push(
            0.096,
            None,
            PUSH_0096,
            "push_0096",
            "push at β = 0.096".into(),
            "tracking β = 0.096, a push Δdq = (-0.5, -1.0) rad/s 0.1 s into step 3, no gait switch (Fig. 7)",
        ),
        push(
            0.096,
            Some(crate::paper::BETA),
            PUSH_0096,
            "push_0096_switch",
            "push at β = 0.096, then command 0.13".into(),
            "the same push; the command switches to β = 0.13 at the next strike (a scripted switch: π0 of 0.096 falls, π0 of any β >= 0.127 recovers)",
        ),
        push(
            b2,
            None,
            PUSH_0145,
            "push_0145",
            format!("push at β = {b2:.3} (paper: 0.1485)"),
            "tracking β = 0.145 (the paper's 0.1485 is outside our library), a push Δdq = (-0.5, 1.0) rad/s 0.1 s into step 3, no gait switch (Fig. 7)",
        ),
    ]
}

/// The push of the β = 0.096 scenarios (rad/s): π0 of 0.096 falls after it, π0 of any
/// library gait with β >= 0.127 taken over at the next strike walks on.
pub const PUSH_0096: [f64; 2] = [-0.5, -1.0];
/// The push of the β = 0.145 scenario (rad/s): π0 of 0.145 falls two steps later; in our
/// scan no π0 gait taken over at the next strike recovers from it.
pub const PUSH_0145: [f64; 2] = [-0.5, 1.0];

/// A recorded scenario run.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ScenarioRun {
    /// Name of the scenario.
    pub name: String,
    /// Name of the controller.
    pub controller: String,
    /// Time of each sample (s): every hold instant and the final state.
    pub times: Vec<f64>,
    /// State `(q1, q2, dq1, dq2)` at each sample (rad, rad/s).
    pub states: Vec<[f64; 4]>,
    /// Torque held from each sample (N m; 0 at the final sample).
    pub torques: Vec<f64>,
    /// Commanded β at each sample (rad).
    pub beta_cmd: Vec<f64>,
    /// Gait the controller tracks (its `active_beta`, else the command).
    pub beta_active: Vec<f64>,
    /// Time of each foot strike (s).
    pub strike_times: Vec<f64>,
    /// Strikes before each sample (plots break their lines at a strike).
    pub step_of: Vec<usize>,
    /// Time of each push (s).
    pub push_times: Vec<f64>,
    /// The fall that ended the run, if any.
    pub fall: Option<Fall>,
    /// Foot strikes completed.
    pub steps: usize,
}

/// Runs a scenario with controllers from `factory`.
pub fn run_scenario(
    sc: &Scenario,
    lib: &Library,
    params: Params,
    cfg: SimConfig,
    name: &str,
    factory: &Factory,
) -> Result<ScenarioRun, crate::control::BuildError> {
    let x0 = match sc.x0 {
        Some(x) => State::from(x),
        None => lib.gait(sc.beta_at(0))?.fixed_point,
    };
    let mut sim = Sim::new(params, cfg, x0);
    let mut cmd = sc.beta_at(0);
    let mut ctrl: Box<dyn Controller> = factory(cmd)?;
    let mut out = ScenarioRun {
        name: sc.name.clone(),
        controller: name.into(),
        ..Default::default()
    };
    let mut pushed = vec![false; sc.pushes.len()];
    let t_max = sc.steps as f64 * cfg.max_step_s + 1.0;
    while sim.fall.is_none() && sim.steps < sc.steps && sim.t < t_max {
        for (p, done) in sc.pushes.iter().zip(pushed.iter_mut()) {
            if !*done && p.is_due(sim.steps, sim.t_in_step) {
                sim.apply_velocity_jump(nalgebra::Vector2::new(p.ddq[0], p.ddq[1]));
                out.push_times.push(sim.t);
                *done = true;
            }
        }
        if sim.fall.is_some() {
            break;
        }
        let u = crate::control::command(&sim, ctrl.as_mut());
        out.times.push(sim.t);
        out.states.push(sim.x.into());
        out.torques.push(u);
        out.beta_cmd.push(cmd);
        out.beta_active.push(ctrl.active_beta().unwrap_or(cmd));
        out.step_of.push(sim.steps);
        for strike in crate::control::advance(&mut sim, u, cfg.hold_s) {
            out.strike_times.push(strike.event.t);
            let next = sc.beta_at(strike.step);
            if next != cmd {
                cmd = next;
                // Gait switching takes the command as β* and keeps its state; fixed-gait
                // controllers are rebuilt for the commanded gait.
                if ctrl.set_desired(cmd) {
                    strike.notify(ctrl.as_mut());
                } else {
                    ctrl = factory(cmd)?;
                }
            } else {
                strike.notify(ctrl.as_mut());
            }
        }
    }
    out.times.push(sim.t);
    out.states.push(sim.x.into());
    out.torques.push(0.0);
    out.beta_cmd.push(cmd);
    out.beta_active.push(ctrl.active_beta().unwrap_or(cmd));
    out.step_of.push(sim.steps);
    out.fall = sim.fall;
    out.steps = sim.steps;
    Ok(out)
}
