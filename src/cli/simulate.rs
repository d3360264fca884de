//! `gaitreach simulate`: a closed-loop run from a given state, as text or JSON.

use std::path::PathBuf;

use gaitreach::control::{ConstantTorque, Controller, IoLin, Push, RolloutOptions, rollout};
use gaitreach::gait::{Library, VirtualConstraint};
use gaitreach::walker::{Sim, State};
use serde_json::json;

use super::parse;

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControllerKind {
    /// No torque.
    None,
    /// A constant torque (`--torque`).
    Constant,
    /// π0: IO linearisation with the CLF min-norm law.
    Io,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    #[arg(long, value_enum, default_value = "io")]
    controller: ControllerKind,
    /// Torque for `--controller constant` (N m).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    torque: f64,
    /// Gait β (rad); the library gait, or θ = β with `--coeffs`.
    #[arg(long, default_value_t = 0.13)]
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
    #[arg(long, default_value_t = 0.001)]
    hold: f64,
    /// Velocity jump t:dq1,dq2 (repeatable).
    #[arg(long, value_parser = parse::push, allow_hyphen_values = true)]
    push: Vec<Push>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Gait library file (default: the embedded one).
    #[arg(long)]
    gaits: Option<PathBuf>,
}

pub fn load_library(path: Option<&PathBuf>) -> anyhow::Result<Library> {
    match path {
        None => Ok(Library::embedded()?),
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| super::usage(format!("cannot read {}: {e}", p.display())))?;
            Library::from_json(&text).map_err(|e| super::usage(format!("{}: {e}", p.display())))
        }
    }
}

pub fn run(a: Args) -> anyhow::Result<()> {
    if !(a.duration.is_finite() && a.duration > 0.0 && a.duration <= 600.0) {
        return Err(super::usage("--duration must be in (0, 600] s"));
    }
    if !(a.hold.is_finite() && a.hold >= 1e-5 && a.hold <= 0.05) {
        return Err(super::usage("--hold must be in [1e-5, 0.05] s"));
    }
    if !a.torque.is_finite() {
        return Err(super::usage("--torque must be finite"));
    }
    let lib = load_library(a.gaits.as_ref())?;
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
    let mut ctrl: Box<dyn Controller> = match a.controller {
        ControllerKind::None => Box::new(ConstantTorque(0.0)),
        ControllerKind::Constant => Box::new(ConstantTorque(
            a.torque
                .clamp(-params.torque_limit_nm, params.torque_limit_nm),
        )),
        ControllerKind::Io => Box::new(IoLin::new(params, vc, lib.gains())),
    };
    let mut sim = Sim::new(params, cfg, x0);
    let run = rollout(
        &mut sim,
        ctrl.as_mut(),
        &a.push,
        RolloutOptions {
            duration_s: a.duration,
            max_steps: None,
            record: a.json,
        },
        |_, _| {},
    );
    if a.json {
        let obj = json!({
            "final": run.final_state,
            "time": run.final_time,
            "impacts": run.impacts,
            "fell": run.fall.is_some(),
            "fall_reason": run.fall.map(|f| f.name()),
            "trajectory": run.states,
            "times": run.times,
            "torques": run.torques,
        });
        println!("{obj}");
    } else {
        println!(
            "controller {}, β {:.4}, x0 [{:.4}, {:.4}, {:.4}, {:.4}]",
            ctrl.name(),
            a.beta,
            x0[0],
            x0[1],
            x0[2],
            x0[3]
        );
        for ev in &run.impacts {
            println!(
                "  strike at t = {:.4} s: post [{:.5}, {:.5}, {:.5}, {:.5}]",
                ev.t, ev.post[0], ev.post[1], ev.post[2], ev.post[3]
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
    Ok(())
}
