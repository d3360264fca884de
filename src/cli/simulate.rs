//! `gaitreach simulate`: a closed-loop run from a given state, as text or JSON.

use std::sync::Arc;

use gaitreach::control::registry::{self, Law, Setup};
use gaitreach::control::{
    Controller, ControllerSpec, Desired, Observation, OspDecision, Push, Rollout, RolloutOptions,
    SPECS, SwitchEvent, SwitchPolicy, rollout,
};
use gaitreach::gait::{Library, VirtualConstraint};
use gaitreach::walker::{Params, Sim, SimConfig, State};
use serde_json::json;

use super::parse;

/// The registry's controllers, with their labels as help.
fn controller_names() -> clap::builder::PossibleValuesParser {
    clap::builder::PossibleValuesParser::new(
        SPECS
            .iter()
            .map(|s| clap::builder::PossibleValue::new(s.name).help(s.label)),
    )
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A controller of the registry (`control::registry::SPECS`).
    #[arg(long, default_value = "io", value_parser = controller_names())]
    controller: String,
    /// Torque for `--controller constant` (N m).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    torque: f64,
    /// Gait β (rad); the library gait, or θ = β with `--coeffs`.
    #[arg(long, default_value_t = gaitreach::paper::BETA)]
    beta: f64,
    /// Virtual-constraint cubic b1,b2,b3,b4 given by hand.
    #[arg(long, value_parser = parse::numbers::<4>, allow_hyphen_values = true)]
    coeffs: Option<[f64; 4]>,
    /// Initial state q1,q2,dq1,dq2 (default: the gait's post-impact fixed point).
    #[arg(long, value_parser = parse::numbers::<4>, allow_hyphen_values = true)]
    x0: Option<[f64; 4]>,
    /// Simulated time (s).
    #[arg(long, default_value_t = 3.0)]
    duration: f64,
    /// Zero-order-hold period (s).
    #[arg(long, default_value_t = gaitreach::paper::HOLD_S)]
    hold: f64,
    /// Velocity jump t:dq1,dq2 (repeatable).
    #[arg(long, value_parser = parse::push, allow_hyphen_values = true)]
    push: Vec<Push>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Desired gait per walking step b1,b2,... (osp-switch; the last one repeats).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    beta_schedule: Option<Vec<f64>>,
    /// OSP control period (s; default: the controller's own, the paper's 0.01).
    #[arg(long)]
    period: Option<f64>,
    /// OSP's shooting law: plans tried per replanning (0: the paper's one-step rule alone;
    /// default: the controller's own, 4, or 0 for the `-paper` variants).
    #[arg(long)]
    shooting: Option<usize>,
    /// Gait switching: the gait taken when β* is infeasible (the paper's smallest margin, or
    /// the feasible gait nearest β*; default: the controller's own).
    #[arg(long, value_enum)]
    switch_policy: Option<SwitchPolicy>,
    #[command(flatten)]
    assets: super::value::AssetArgs,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    check_args(&a)?;
    let start = Start::load(&a)?;
    let spec = registry::require(&a.controller).map_err(|e| super::usage(e.to_string()))?;
    let setup = controller_setup(&a, spec, &start)?;
    let mut ctrl = spec
        .build(&setup)
        .map_err(|e| super::usage(e.to_string()))?;
    let mut decisions: Vec<OspDecision> = Vec::new();
    let run = simulate(&a, &start, ctrl.as_mut(), &mut decisions);
    if a.json {
        print_json(&run, &decisions, ctrl.as_ref());
    } else {
        print_text(&a, spec.name, &start.x0, &run, &decisions, ctrl.as_ref());
    }
    Ok(())
}

/// Refuses a bad duration, hold or torque.
fn check_args(a: &Args) -> anyhow::Result<()> {
    if !(a.duration.is_finite() && a.duration > 0.0 && a.duration <= 600.0) {
        return Err(super::usage("--duration must be in (0, 600] s"));
    }
    if !(a.hold.is_finite() && a.hold >= 1e-5 && a.hold <= 0.05) {
        return Err(super::usage("--hold must be in [1e-5, 0.05] s"));
    }
    if !a.torque.is_finite() {
        return Err(super::usage("--torque must be finite"));
    }
    Ok(())
}

/// What the run starts from: the library, the simulator's settings, the constraint and x0.
struct Start {
    lib: Library,
    params: Params,
    cfg: SimConfig,
    vc: VirtualConstraint,
    x0: State,
}

impl Start {
    /// The library gait at `--beta` (or the `--coeffs` constraint) and the initial state.
    fn load(a: &Args) -> anyhow::Result<Self> {
        let walker = a.assets.walker.open()?;
        let lib = walker.library(a.assets.gaits.as_ref())?;
        let params = lib.params();
        let mut cfg = lib.sim_config();
        cfg.hold_s = a.hold;
        let (vc, x_default) = match a.coeffs {
            Some(coeffs) => {
                if !(a.beta > 0.0 && a.beta < 0.5) {
                    return Err(super::usage("--beta must be in (0, 0.5) rad"));
                }
                (
                    VirtualConstraint {
                        theta: a.beta,
                        coeffs,
                    },
                    None,
                )
            }
            None => {
                let g = lib.gait(a.beta).map_err(|e| super::usage(e.to_string()))?;
                (g.vc, Some(g.fixed_point))
            }
        };
        let x0 = match (a.x0, x_default) {
            (Some(x), _) => State::from(x),
            (None, Some(x)) => x,
            (None, None) => return Err(super::usage("--coeffs needs --x0")),
        };
        Ok(Self {
            lib,
            params,
            cfg,
            vc,
            x0,
        })
    }
}

/// The registry setup of the controller: torque, hand-given constraint, and for the
/// value-based laws the value function and its settings.
fn controller_setup(a: &Args, spec: &ControllerSpec, start: &Start) -> anyhow::Result<Setup> {
    let mut setup = Setup::new(Arc::new(start.lib.clone()), a.beta);
    // `rollout` clamps every torque to the limit (control::command).
    setup.torque = a.torque;
    if a.coeffs.is_some() {
        setup.constraint = Some(start.vc);
    }
    if spec.needs_value() {
        add_value_law(a, spec, &start.lib, &mut setup)?;
    }
    Ok(setup)
}

/// The value function, OSP settings and (for gait switching) the schedule, calibration
/// and policy of a value-based controller.
fn add_value_law(
    a: &Args,
    spec: &ControllerSpec,
    lib: &Library,
    setup: &mut Setup,
) -> anyhow::Result<()> {
    if a.coeffs.is_some() {
        return Err(super::usage(
            "--coeffs works with none, constant and io only",
        ));
    }
    if let Some(p) = a.period
        && !(p > 0.0 && p <= 0.05)
    {
        return Err(super::usage("--period must lie in (0, 0.05] s"));
    }
    let walker = a.assets.walker.open()?;
    let (vf, _, sha) = walker.shared_value(a.assets.value.as_ref())?;
    let mut osp_cfg = spec.osp_config().unwrap_or_default();
    if let Some(p) = a.period {
        osp_cfg.period_s = p;
    }
    if let Some(n) = a.shooting {
        osp_cfg.shooting = n;
    }
    osp_cfg
        .validate()
        .map_err(|e| super::usage(e.to_string()))?;
    setup.osp = Some(osp_cfg);
    if matches!(spec.law, Law::Switch { .. }) {
        if let Some(v) = &a.beta_schedule {
            for &b in v {
                lib.bracket(b).map_err(|e| super::usage(e.to_string()))?;
            }
            setup.desired = Some(Desired::PerStep(v.clone()));
        }
        setup.calibration = Some(walker.calibration(
            a.assets.calibration.as_ref(),
            Some(&sha),
            vf.horizon(),
            Some(&osp_cfg),
        )?);
        setup.policy = a.switch_policy;
    }
    setup.value = Some(vf);
    Ok(())
}

/// The closed-loop run, keeping every fresh OSP decision in `decisions`.
fn simulate(
    a: &Args,
    start: &Start,
    ctrl: &mut dyn Controller,
    decisions: &mut Vec<OspDecision>,
) -> Rollout {
    let mut sim = Sim::new(start.params, start.cfg, start.x0);
    let mut rec = Recorder {
        inner: ctrl,
        decisions,
    };
    rollout(
        &mut sim,
        &mut rec,
        &a.push,
        RolloutOptions {
            duration_s: a.duration,
            max_steps: None,
            record: a.json,
        },
        |_, _| {},
    )
}

/// The run as one JSON object.
fn print_json(run: &Rollout, decisions: &[OspDecision], ctrl: &dyn Controller) {
    let obj = json!({
        "final": run.final_state,
        "time": run.final_time,
        "impacts": run.impacts,
        "fell": run.fall.is_some(),
        "fall_reason": run.fall.map(|f| f.name()),
        "trajectory": run.states,
        "times": run.times,
        "torques": run.torques,
        "control": decisions,
        "switches": ctrl.switches(),
        "no_feasible_gait": ctrl.no_feasible_gait(),
    });
    println!("{obj}");
}

/// The run as text: the strikes, the gait switches, the last decision and the outcome.
fn print_text(
    a: &Args,
    name: &str,
    x0: &State,
    run: &Rollout,
    decisions: &[OspDecision],
    ctrl: &dyn Controller,
) {
    println!(
        "controller {}, β {:.4}, x0 [{:.4}, {:.4}, {:.4}, {:.4}]",
        name, a.beta, x0[0], x0[1], x0[2], x0[3]
    );
    for ev in &run.impacts {
        println!(
            "  strike at t = {:.4} s: post [{:.5}, {:.5}, {:.5}, {:.5}]",
            ev.t, ev.post[0], ev.post[1], ev.post[2], ev.post[3]
        );
    }
    for ev in ctrl.switches() {
        println!(
            "  gait switch at t = {:.4} s (step {}): {:.4} -> {:.4} (desired {:.4}{})",
            ev.t,
            ev.step,
            ev.from,
            ev.to,
            ev.desired,
            if ev.feasible {
                ""
            } else {
                ", no feasible gait"
            }
        );
    }
    if let Some(d) = decisions.last() {
        println!(
            "  last OSP decision: β {:.4}, V(T) {:.4}, time to reach {:.4} s",
            d.beta, d.value_at_horizon, d.ttr
        );
    }
    match run.fall {
        Some(f) => println!("fell at t = {:.4} s: {}", run.final_time, f.name()),
        None => println!(
            "walked {} steps in {:.3} s without falling",
            run.impacts.len(),
            run.final_time
        ),
    }
}

/// Passes control through and keeps every fresh value-function decision.
struct Recorder<'a> {
    inner: &'a mut dyn Controller,
    decisions: &'a mut Vec<OspDecision>,
}

impl Controller for Recorder<'_> {
    fn control(&mut self, obs: &Observation) -> f64 {
        let u = self.inner.control(obs);
        if let Some(d) = self.inner.decision()
            && d.t == obs.t
            && self.decisions.last().is_none_or(|last| last.t != d.t)
        {
            self.decisions.push(d);
        }
        u
    }
    fn on_impact(&mut self, post: &State, step: usize) {
        self.inner.on_impact(post, step);
    }
    fn active_beta(&self) -> Option<f64> {
        self.inner.active_beta()
    }
    fn switches(&self) -> &[SwitchEvent] {
        self.inner.switches()
    }
    fn name(&self) -> &'static str {
        self.inner.name()
    }
}
