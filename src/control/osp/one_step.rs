//! The paper's one-step rule: the control set ([`control_set`]), the prediction of every
//! candidate torque held one control period with the simulator's flow, the choice of the
//! torque whose prediction has the smallest `V(t_i, x̂; β)` ([`osp_choose`], asked with a
//! [`OneStepQuery`], answered with a [`Choice`]), and [`Osp::decide`], the decision at one
//! instant: `V(T, x; β)`, the time to reach `t_i`, and the selected rule (this one, or the
//! lookahead variant of `lookahead.rs` when [`super::OspConfig::lookahead`] > 0).
//!
//! The prediction (`predict`) and the tie rule (`pick`) are shared with the lookahead
//! variant.

use super::lookahead::{Lookahead, lookahead_choose};
use super::{Osp, OspDecision};
use crate::control::Observation;
use crate::reach::{ValueFunction, ValueQuery};
use crate::walker::{Params, SimConfig, State, flow_from};

/// The evenly spaced control set.
pub fn control_set(u_max: f64, n: usize) -> Vec<f64> {
    let n = n.max(2);
    (0..n)
        .map(|k| -u_max + 2.0 * u_max * k as f64 / (n - 1) as f64)
        .collect()
}

/// What one OSP decision is asked: the walker, its state now, the gait, the time to reach
/// and the candidate torques. [`Osp::decide`] builds one per decision; a test or a probe
/// can build one directly.
#[derive(Clone, Copy, Debug)]
pub struct OneStepQuery<'a> {
    /// Physical parameters of the walker.
    pub params: &'a Params,
    /// Simulator settings of the prediction.
    pub sim: &'a SimConfig,
    /// The state now.
    pub x: State,
    /// Time since the last foot strike (s).
    pub t_in_step: f64,
    /// The gait β of the value queries.
    pub beta: f64,
    /// Time to reach `t_i` (s): the time argument of the predicted values.
    pub ttr: f64,
    /// How long each candidate is held (s): the control period.
    pub period_s: f64,
    /// The candidate torques (N m), e.g. [`control_set`].
    pub controls: &'a [f64],
    /// Ties (objectives within 1e-9) go to the candidate nearest this torque (π0's).
    pub u_tie: f64,
}

/// The torque a rule chose and its objective (the value it minimised).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Choice {
    /// The chosen torque (N m), one of the query's controls.
    pub torque: f64,
    /// Its objective: `V(t_i, x̂; β)` for the one-step rule, the best value over its
    /// sequences for the lookahead variant; `+∞` where not finite.
    pub objective: f64,
}

/// The OSP step proper: the torque of `q.controls` minimising `V(t_i, x̂; β)` over its
/// prediction one period ahead, ties to the one nearest `q.u_tie`; `None` if every
/// prediction falls.
pub fn osp_choose(vf: &dyn ValueFunction, q: &OneStepQuery) -> Option<Choice> {
    let predicted = predict(q.params, q.sim, &q.x, q.t_in_step, q.controls, q.period_s);
    if predicted.is_empty() {
        return None;
    }
    let queries: Vec<ValueQuery> = predicted
        .iter()
        .map(|p| ValueQuery {
            t: q.ttr,
            x: p.x.into(),
            beta: q.beta,
        })
        .collect();
    let values = vf.values(&queries);
    pick(
        predicted.iter().map(|p| q.controls[p.control]).zip(values),
        q.u_tie,
    )
}

/// Where one control held from a state leaves the walker (it did not fall).
#[derive(Clone, Copy, Debug)]
pub(super) struct Predicted {
    /// The state at the end of the hold.
    pub x: State,
    /// Time into the step at the end of the hold (s).
    pub t_in_step: f64,
    /// Index of the control held, in the list given to `predict` (the lookahead variant
    /// keeps the index of the first period's candidate through its sequences).
    pub control: usize,
}

/// Each control held `dt` from `(x, t_in_step)` with the simulator's flow: the survivors,
/// in control order.
pub(super) fn predict(
    params: &Params,
    sim: &SimConfig,
    x: &State,
    t_in_step: f64,
    controls: &[f64],
    dt: f64,
) -> Vec<Predicted> {
    // Every candidate starts from `x`: one evaluation of the dynamics there serves all
    // their first RK4 stages.
    let start = params.accel_at(x);
    controls
        .iter()
        .enumerate()
        .filter_map(|(k, &u)| {
            let (mut xp, mut tis) = (*x, t_in_step);
            flow_from(params, sim, &mut xp, &mut tis, u, dt, Some(&start))
                .fall
                .is_none()
                .then_some(Predicted {
                    x: xp,
                    t_in_step: tis,
                    control: k,
                })
        })
        .collect()
}

/// The `(torque, objective)` candidate of smallest objective (non-finite counts as `+∞`),
/// ties within 1e-9 to the torque nearest `u_tie`; `None` for no candidates.
pub(super) fn pick(candidates: impl IntoIterator<Item = (f64, f64)>, u_tie: f64) -> Option<Choice> {
    let mut best: Option<(f64, f64)> = None;
    for (u, v) in candidates {
        let v = if v.is_finite() { v } else { f64::INFINITY };
        best = match best {
            None => Some((u, v)),
            Some((bu, bv)) => {
                if v < bv - 1e-9
                    || ((v - bv).abs() <= 1e-9 && (u - u_tie).abs() < (bu - u_tie).abs())
                {
                    Some((u, v))
                } else {
                    Some((bu, bv))
                }
            }
        };
    }
    best.map(|(torque, objective)| Choice { torque, objective })
}

impl Osp {
    /// Makes a fresh decision at this instant (regardless of the period): `V(T, x; β)`,
    /// and outside the target the time to reach and the selected rule's torque (the
    /// one-step rule, or the lookahead variant when [`super::OspConfig::lookahead`] > 0);
    /// inside the target, or where every candidate falls, π0's torque.
    pub fn decide(&mut self, obs: &Observation) -> OspDecision {
        let x: [f64; 4] = obs.x.into();
        let l = self.index.value(&x);
        let u_pi0 = crate::control::pi0_torque(&self.pi0, obs);
        let vf = self.vf.as_ref();
        let horizon = vf.horizon();
        // Outside the target the time to reach is needed too: one chain for both, unless
        // a noted `V(T)` is already outside the BRT (then there is no time to reach, and
        // `value_and_time_to_reach` would return that value and `None`).
        let noted = self.noted_value(obs.t, &x, self.beta);
        let (value_at_horizon, ttr) = if l > 0.0 {
            match noted {
                Some(v) if !(v.is_finite() && v <= 0.0) => (v, None),
                _ => vf.value_and_time_to_reach(&x, self.beta, self.cfg.ttr_tol_s),
            }
        } else {
            let v = noted.unwrap_or_else(|| vf.value(horizon, &x, self.beta));
            (v, None)
        };
        let mut d = OspDecision {
            t: obs.t,
            beta: self.beta,
            value_at_horizon,
            ttr: 0.0,
            target_value: l,
            handed_to_pi0: true,
            torque: u_pi0,
            objective: f64::NAN,
        };
        if l > 0.0 {
            d.ttr = ttr.unwrap_or(horizon);
            let query = OneStepQuery {
                params: &self.params,
                sim: &self.sim,
                x: obs.x,
                t_in_step: obs.t_in_step,
                beta: self.beta,
                ttr: d.ttr,
                period_s: self.cfg.period_s,
                controls: &self.controls,
                u_tie: u_pi0,
            };
            let choice = if self.cfg.lookahead == 0 {
                osp_choose(vf, &query)
            } else {
                lookahead_choose(vf, &query, Lookahead::of(&self.cfg))
            };
            if let Some(c) = choice {
                d.torque = c.torque;
                d.objective = c.objective;
                d.handed_to_pi0 = false;
            }
        }
        self.last = d;
        d
    }
}
