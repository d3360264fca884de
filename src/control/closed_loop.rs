//! The one closed-loop step every runner shares (rollout, calibration, success test,
//! scenarios, the app): observe, command a clamped torque, advance, number the strikes.

use super::{Controller, Observation};
use crate::walker::{ImpactEvent, Sim, State};

/// A foot strike during a closed-loop advance.
#[derive(Clone, Copy, Debug)]
pub struct Strike {
    /// The strike as the simulator reported it.
    pub event: ImpactEvent,
    /// Foot strikes so far, this one included.
    pub step: usize,
}

impl Strike {
    /// The post-impact state.
    pub fn post(&self) -> State {
        State::from(self.event.post)
    }

    /// Tells `ctrl` of the strike ([`Controller::on_impact`] with the post-impact state and
    /// this strike's count).
    pub fn notify<C: Controller + ?Sized>(&self, ctrl: &mut C) {
        ctrl.on_impact(&self.post(), self.step);
    }
}

/// The torque `ctrl` holds from now: its law at [`Observation::of`] `sim`, clamped to the
/// walker's torque limit; a non-finite torque holds zero.
#[inline(always)]
pub fn command<C: Controller + ?Sized>(sim: &Sim, ctrl: &mut C) -> f64 {
    let u = ctrl.control(&Observation::of(sim));
    let lim = sim.params.torque_limit_nm;
    if u.is_finite() {
        u.clamp(-lim, lim)
    } else {
        0.0
    }
}

/// Advances `sim` by `dt_s` under the held torque `u` and returns its strikes in order,
/// each with its own strike count. The caller tells the controller ([`Strike::notify`]).
#[inline(always)]
pub fn advance(sim: &mut Sim, u: f64, dt_s: f64) -> Vec<Strike> {
    let before = sim.steps;
    let events = sim.advance(u, dt_s);
    if events.is_empty() {
        return Vec::new();
    }
    events
        .into_iter()
        .enumerate()
        .map(|(i, event)| Strike {
            event,
            step: before + i + 1,
        })
        .collect()
}

/// One hold of the closed loop: [`command`], [`advance`] by the simulator's hold, and
/// [`Strike::notify`] for each strike. Returns the torque held and the strikes.
pub fn step_hold<C: Controller + ?Sized>(sim: &mut Sim, ctrl: &mut C) -> (f64, Vec<Strike>) {
    let u = command(sim, ctrl);
    let strikes = advance(sim, u, sim.cfg.hold_s);
    for s in &strikes {
        s.notify(ctrl);
    }
    (u, strikes)
}
