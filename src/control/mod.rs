//! Controllers and the closed loop: one [`Controller`] trait that the simulator, the app
//! and the evaluation all drive, the one closed-loop step ([`step_hold`]) and [`rollout`],
//! the closed-loop run with pushes.

pub mod calibration;
mod closed_loop;
#[cfg(not(target_arch = "wasm32"))]
mod nmpc;
pub mod osp;
pub mod plan_search;
pub mod registry;
pub mod shooting;
pub mod switching;

/// π0 is defined with the gaits (`gait::IoLin`); re-exported here beside the controllers.
pub use crate::gait::{Clf, IoGains, IoLin, OuterLaw};
pub use calibration::Calibration;
pub use closed_loop::{Strike, advance, command, step_hold};
#[cfg(not(target_arch = "wasm32"))]
pub use nmpc::{Nmpc, NmpcConfig, NmpcLog, NmpcStats};
pub use osp::{Osp, OspConfig, OspConfigError, OspDecision, SharedValue};
pub use registry::{BuildError, ControllerSpec, SPECS};
pub use switching::{
    Desired, GaitSwitching, Selection, SwitchEvent, SwitchPolicy, feasible_gaits, select_gait,
    select_gait_known, select_gait_with,
};

use nalgebra::Vector2;
use serde::Serialize;

use crate::walker::{AccelSplit, Fall, ImpactEvent, Sim, State};

/// What a controller sees at a control instant.
#[derive(Clone, Copy, Debug)]
pub struct Observation {
    /// Absolute time (s).
    pub t: f64,
    /// Time since the last foot strike (s).
    pub t_in_step: f64,
    /// Foot strikes so far.
    pub step: usize,
    /// State `(q1, q2, dq1, dq2)` (rad, rad/s).
    pub x: State,
    /// The dynamics terms at `x`, where the observer has them ([`Observation::of`] does):
    /// π0 takes its Lie derivatives from them, and the simulator's next step reuses them
    /// for RK4's first stage. `None` (a hand-made observation) means "compute them".
    pub accel: Option<AccelSplit>,
}

impl Observation {
    /// What the controller sees of a simulation now.
    #[inline]
    pub fn of(sim: &Sim) -> Self {
        Self {
            t: sim.t,
            t_in_step: sim.t_in_step,
            step: sim.steps,
            x: sim.x,
            accel: Some(sim.accel()),
        }
    }

    /// An observation of state `x` alone (no simulation behind it): time, time into the
    /// step and step count as given, the dynamics terms left to the controller.
    pub fn at(t: f64, t_in_step: f64, step: usize, x: State) -> Self {
        Self {
            t,
            t_in_step,
            step,
            x,
            accel: None,
        }
    }
}

/// A feedback law evaluated at every hold instant of the simulator.
pub trait Controller {
    /// Torque (N m) to hold until the next instant.
    fn control(&mut self, obs: &Observation) -> f64;
    /// Called after each foot strike with the post-impact state and the new step count.
    fn on_impact(&mut self, _post: &State, _step: usize) {}
    /// Gait the controller currently stabilises, if it has one.
    fn active_beta(&self) -> Option<f64> {
        None
    }
    /// The value-function controllers' last decision (V, time to reach, ...).
    fn decision(&self) -> Option<OspDecision> {
        None
    }
    /// Gait changes so far (gait switching only).
    fn switches(&self) -> &[SwitchEvent] {
        &[]
    }
    /// Whether the controller's last check found no feasible gait.
    fn no_feasible_gait(&self) -> bool {
        false
    }
    /// Whether every call so far reached the controller's base (its registry spec's
    /// [`ControllerSpec::base`]) as that base alone would have received it, so that the
    /// closed loop so far is the base's, bit for bit. Only a wrapper can say `true`: gait
    /// switching that has not left its gait and never searched a witness path.
    fn ran_as_base(&self) -> bool {
        false
    }
    /// Takes a commanded gait β* as its desired gait (gait switching: Algorithm 1 decides
    /// at the next check whether to adopt it); `false` for controllers that track one fixed
    /// gait, which the caller then rebuilds for the new gait.
    fn set_desired(&mut self, _beta: f64) -> bool {
        false
    }
    /// Short stable name of the controller (reports, logs).
    fn name(&self) -> &'static str;
}

/// π0's torque at `obs`: from the dynamics terms the observation carries where it has
/// them (the simulator's, which its next RK4 step reuses), else computed; the same bits
/// either way. Every controller that falls back on π0 asks through this.
#[inline]
pub fn pi0_torque(pi0: &IoLin, obs: &Observation) -> f64 {
    match &obs.accel {
        Some(a) => pi0.torque_from(&obs.x, a),
        None => pi0.torque(&obs.x),
    }
}

impl Controller for IoLin {
    #[inline]
    fn control(&mut self, obs: &Observation) -> f64 {
        pi0_torque(self, obs)
    }

    fn name(&self) -> &'static str {
        "io"
    }
}

/// A constant torque (or none).
#[derive(Clone, Copy, Debug)]
pub struct ConstantTorque(pub f64);

impl Controller for ConstantTorque {
    fn control(&mut self, _obs: &Observation) -> f64 {
        self.0
    }
    fn name(&self) -> &'static str {
        "constant"
    }
}

/// An instantaneous velocity jump at a given time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Push {
    /// Absolute time of the push (s).
    pub t: f64,
    /// Velocity jump `(Δdq1, Δdq2)` (rad/s).
    pub ddq: [f64; 2],
}

/// A recorded closed-loop run.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Rollout {
    /// Times of the recorded samples (s): every hold instant.
    pub times: Vec<f64>,
    /// State `(q1, q2, dq1, dq2)` at each recorded sample (rad, rad/s).
    pub states: Vec<[f64; 4]>,
    /// Torque commanded at each recorded sample (N m).
    pub torques: Vec<f64>,
    /// Foot strikes during the run, in order.
    pub impacts: Vec<ImpactEvent>,
    /// The fall that ended the run, if any.
    pub fall: Option<Fall>,
    /// State at the end of the run (rad, rad/s).
    pub final_state: [f64; 4],
    /// Absolute time at the end of the run (s).
    pub final_time: f64,
}

/// Options of [`rollout`].
#[derive(Clone, Copy, Debug)]
pub struct RolloutOptions {
    /// How long to run (s).
    pub duration_s: f64,
    /// Stop after this many foot strikes.
    pub max_steps: Option<usize>,
    /// Record the trajectory (states and torques at every hold).
    pub record: bool,
}

/// Runs `ctrl` in closed loop on `sim`; pushes are applied at their times (a hold is split
/// at a push). Stops at the duration, at `max_steps` strikes, or at a fall.
pub fn rollout<C: Controller + ?Sized>(
    sim: &mut Sim,
    ctrl: &mut C,
    pushes: &[Push],
    opts: RolloutOptions,
    mut on_sample: impl FnMut(&Sim, f64),
) -> Rollout {
    let mut out = Rollout::default();
    let mut pushes: Vec<Push> = pushes.to_vec();
    pushes.sort_by(|a, b| a.t.total_cmp(&b.t));
    let mut next_push = 0;
    let hold = sim.cfg.hold_s;
    let t_end = sim.t + opts.duration_s;
    while sim.fall.is_none() && sim.t < t_end - 1e-12 {
        let u = command(sim, ctrl);
        if opts.record {
            out.times.push(sim.t);
            out.states.push(sim.x.into());
            out.torques.push(u);
        }
        on_sample(sim, u);
        let mut remaining = hold.min(t_end - sim.t);
        // The usual hold, a whole one with no push due in it: the loop's first pass below,
        // with the hold itself (a constant of the run) as the interval, which lets the
        // integrator's step constants be computed once outside the loop.
        let push_due = pushes
            .get(next_push)
            .is_some_and(|p| p.t - sim.t <= hold + 1e-15);
        if remaining == hold && !push_due {
            let flowed = advance_noting(sim, ctrl, u, hold, &mut out.impacts);
            remaining -= flowed;
            if flowed < hold - 1e-15 {
                remaining = 0.0; // fell: the loop's `break`
            }
        }
        while remaining > 1e-15 && sim.fall.is_none() {
            let until_push = pushes
                .get(next_push)
                .map(|p| p.t - sim.t)
                .unwrap_or(f64::INFINITY);
            let dt = if until_push <= remaining {
                until_push.max(0.0)
            } else {
                remaining
            };
            let flowed = advance_noting(sim, ctrl, u, dt, &mut out.impacts);
            remaining -= flowed;
            if flowed < dt - 1e-15 {
                break; // fell
            }
            if until_push <= dt + 1e-15 {
                if let Some(p) = pushes.get(next_push) {
                    sim.apply_velocity_jump(Vector2::new(p.ddq[0], p.ddq[1]));
                }
                next_push += 1;
            }
        }
        if opts.max_steps.is_some_and(|m| sim.steps >= m) {
            break;
        }
    }
    out.fall = sim.fall;
    out.final_state = sim.x.into();
    out.final_time = sim.t;
    out
}

/// [`advance`] by `dt_s` for [`rollout`]: each strike noted in `impacts` and told to
/// `ctrl`. Returns the time flowed on the clock (less than `dt_s` where the walker fell).
#[inline(always)]
fn advance_noting<C: Controller + ?Sized>(
    sim: &mut Sim,
    ctrl: &mut C,
    u: f64,
    dt_s: f64,
    impacts: &mut Vec<ImpactEvent>,
) -> f64 {
    let t0 = sim.t;
    for s in advance(sim, u, dt_s) {
        impacts.push(s.event);
        s.notify(ctrl);
    }
    sim.t - t0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::Library;

    /// [`rollout`]'s loop as it was before its usual hold got a branch of its own: every
    /// hold through the general inner loop, with the interval as computed.
    fn rollout_reference<C: Controller + ?Sized>(
        sim: &mut Sim,
        ctrl: &mut C,
        pushes: &[Push],
        opts: RolloutOptions,
    ) -> Rollout {
        let mut out = Rollout::default();
        let mut pushes: Vec<Push> = pushes.to_vec();
        pushes.sort_by(|a, b| a.t.total_cmp(&b.t));
        let mut next_push = 0;
        let hold = sim.cfg.hold_s;
        let t_end = sim.t + opts.duration_s;
        while sim.fall.is_none() && sim.t < t_end - 1e-12 {
            let u = command(sim, ctrl);
            if opts.record {
                out.times.push(sim.t);
                out.states.push(sim.x.into());
                out.torques.push(u);
            }
            let mut remaining = hold.min(t_end - sim.t);
            while remaining > 1e-15 && sim.fall.is_none() {
                let until_push = pushes
                    .get(next_push)
                    .map(|p| p.t - sim.t)
                    .unwrap_or(f64::INFINITY);
                let dt = if until_push <= remaining {
                    until_push.max(0.0)
                } else {
                    remaining
                };
                let t0 = sim.t;
                for s in advance(sim, u, dt) {
                    out.impacts.push(s.event);
                    s.notify(ctrl);
                }
                remaining -= sim.t - t0;
                if sim.t - t0 < dt - 1e-15 {
                    break;
                }
                if until_push <= dt + 1e-15 {
                    if let Some(p) = pushes.get(next_push) {
                        sim.apply_velocity_jump(Vector2::new(p.ddq[0], p.ddq[1]));
                    }
                    next_push += 1;
                }
            }
            if opts.max_steps.is_some_and(|m| sim.steps >= m) {
                break;
            }
        }
        out.fall = sim.fall;
        out.final_state = sim.x.into();
        out.final_time = sim.t;
        out
    }

    /// A run as bits: samples, strikes, fall, end, and the simulator left behind.
    fn bits(r: &Rollout, sim: &Sim) -> Vec<u64> {
        let mut v: Vec<u64> = r
            .times
            .iter()
            .chain(&r.torques)
            .map(|t| t.to_bits())
            .collect();
        v.extend(r.states.iter().flatten().map(|c| c.to_bits()));
        for e in &r.impacts {
            v.push(e.t.to_bits());
            v.extend(
                e.pre
                    .iter()
                    .chain(&e.post)
                    .chain(&e.impulse)
                    .map(|c| c.to_bits()),
            );
        }
        v.push(r.fall.map_or(99, |f| f as u64));
        v.extend(r.final_state.iter().map(|c| c.to_bits()));
        v.extend([r.final_time, sim.t, sim.t_in_step].map(f64::to_bits));
        v.extend(sim.x.iter().map(|c| c.to_bits()));
        v.push(sim.steps as u64);
        v
    }

    /// The usual hold's branch changes nothing: π0 from the gait's fixed point and from
    /// pushed-off states, with pushes on hold boundaries, within 1e-15 s of them (the inner
    /// loop's tolerances), twice at one instant, past the end, walking, falling, for runs
    /// whose end is off the hold grid and long enough (past 32 s, where a hold on the clock
    /// can fall short of the hold by more than 1e-15 s, which the inner loop takes for a
    /// fall and leaves): the same bits as the loop before it, records included.
    #[test]
    fn usual_hold_branch_is_the_general_loop_bit_for_bit() {
        let lib = Library::embedded().expect("embedded gait library");
        let gait = lib.gait(0.13).expect("gait 0.13");
        let h = lib.sim_config().hold_s;
        let push = |t: f64, a: f64, b: f64| Push { t, ddq: [a, b] };
        let cases: Vec<(f64, Vec<Push>, Option<usize>)> = vec![
            (33.3456, vec![push(32.5 + 1e-15, 0.02, -0.02)], None),
            (1.0, vec![push(0.25, 0.1, -0.1)], None),
            (
                2.0,
                vec![
                    push(0.3 + 1e-16, -0.05, 0.1),
                    push(0.4 - 1e-15, 0.02, 0.0),
                    push(0.5 + 1e-15, 0.0, 0.03),
                    push(0.6 + 2e-15, 0.01, 0.01),
                    push(0.6 + 2e-15, -0.01, 0.02),
                    push(0.7 + 0.5 * h, 0.03, -0.02),
                    push(5.0, 1.0, 1.0),
                ],
                None,
            ),
            (3.0, vec![push(0.2, 0.9, -1.4)], None),
            (9.5, vec![push(8.3, 0.05, -0.05)], Some(7)),
            (0.0105, vec![push(0.0, 0.1, 0.0)], None),
        ];
        let mut falls = 0;
        let mut strikes = 0;
        for (duration_s, pushes, max_steps) in &cases {
            for record in [false, true] {
                let opts = RolloutOptions {
                    duration_s: *duration_s,
                    max_steps: *max_steps,
                    record,
                };
                let make = || Sim::new(lib.params(), lib.sim_config(), gait.fixed_point);
                let new_pi0 = || IoLin::new(lib.params(), gait.vc, lib.gains());
                let (mut sa, mut ca) = (make(), new_pi0());
                let a = rollout(&mut sa, &mut ca, pushes, opts, |_, _| {});
                let (mut sb, mut cb) = (make(), new_pi0());
                let b = rollout_reference(&mut sb, &mut cb, pushes, opts);
                assert_eq!(bits(&a, &sa), bits(&b, &sb), "{duration_s} s, {pushes:?}");
                falls += usize::from(a.fall.is_some());
                strikes += a.impacts.len();
            }
        }
        // The cases walked through strikes and fell at least once.
        assert!(
            falls >= 2 && strikes >= 20,
            "{falls} falls, {strikes} strikes"
        );
    }
}
