//! Walk under OSP + gait switching, push the walker, and print what happens: the foot
//! strikes, the gait switches and the fall or recovery.
//!
//! `cargo run --release --example push_recovery [Δdq1 Δdq2]` (the push's velocity jump,
//! rad/s; default -0.45 -0.40)

use std::sync::Arc;

use gaitreach::control::registry::{Setup, require};
use gaitreach::control::{Calibration, advance, command};
use gaitreach::gait::Library;
use gaitreach::reach::learned::LearnedValue;
use gaitreach::walker::Sim;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let library = Arc::new(Library::embedded()?);
    let value = Arc::new(LearnedValue::embedded()?);
    let beta = 0.13;
    // The registry builds every named controller; `osp-switch` is OSP with gait switching.
    let mut setup = Setup::new(library.clone(), beta);
    setup.value = Some(value);
    setup.calibration = Some(Calibration::embedded()?);
    let mut controller = require("osp-switch")?.build(&setup)?;

    let gait = library.gait(beta)?;
    let mut sim = Sim::new(library.params(), library.sim_config(), gait.fixed_point);
    let hold = sim.cfg.hold_s;
    let arg = |k: usize, default: f64| -> Result<f64, String> {
        std::env::args().nth(k).map_or(Ok(default), |a| {
            a.parse().map_err(|e| format!("argument {k} ({a}): {e}"))
        })
    };
    let (push_at, kick) = (1.0, [arg(1, -0.45)?, arg(2, -0.40)?]);
    let mut pushed = false;
    let mut switches = 0;
    while sim.t < 8.0 && sim.fall.is_none() {
        if !pushed && sim.t >= push_at {
            sim.apply_velocity_jump(nalgebra::Vector2::new(kick[0], kick[1]));
            pushed = true;
            println!("t = {:.3} s: push, Δdq = {kick:?}", sim.t);
        }
        let u = command(&sim, controller.as_mut());
        for strike in advance(&mut sim, u, hold) {
            strike.notify(controller.as_mut());
            println!(
                "t = {:.3} s: foot strike {}, active β = {:.4}",
                strike.event.t,
                strike.step,
                controller.active_beta().unwrap_or(beta)
            );
        }
        for ev in &controller.switches()[switches..] {
            println!(
                "t = {:.3} s: gait switch β {:.4} -> {:.4}",
                ev.t, ev.from, ev.to
            );
        }
        switches = controller.switches().len();
    }
    match sim.fall {
        Some(f) => println!("fell at t = {:.3} s: {}", sim.t, f.describe()),
        None => println!("recovered: {} steps in {:.1} s", sim.steps, sim.t),
    }
    Ok(())
}
