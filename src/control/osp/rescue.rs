//! OSP's rescue, selected by a positive [`super::OspConfig::rescue`]: at the first control
//! call of each walking step (unless the state is in the target or a rescue plan is being
//! followed), the multi-resolution plan search of [`crate::control::plan_search`] looks for
//! a torque plan that enters `L(β)` before the second foot strike from now and after which
//! π0 walks three more strikes ([`shooting::walk_cost`]; from a fresh step this is the
//! evaluation's success definition). A plan found is followed hold by hold while the
//! state is the one its rollout passed at that instant, bit for bit (the simulator being
//! the model, that is the rollout itself); any other state (a push) drops it. Without one,
//! the shooting law and the one-step rule act as they would.
//!
//! It is the success limit's own search (`gaitreach audit --success`), run by the
//! controller from the state it is in, so it costs up to `rescue` rollouts of the plan span
//! plus three strikes once per step: a batch-evaluation variant, not the page's law.

use super::Osp;
use crate::control::Observation;
use crate::control::plan_search::{PlanSearchConfig, search_plans, upsample};
use crate::control::shooting::{HoldInstant, Parameterisation, WalkGoal, walk_cost};

/// A rescue plan being followed: its finest-segment values from `t0` and the hold
/// instants its rollout passed before the entry.
#[derive(Clone, Debug)]
pub(super) struct RescuePlan {
    par: Parameterisation,
    seq: Vec<f64>,
    t0: f64,
    holds: Vec<HoldInstant>,
}

impl RescuePlan {
    /// Whether `obs` is the hold instant of the rollout at that time, bit for bit.
    fn on_path(&self, obs: &Observation) -> bool {
        let i = self.holds.partition_point(|h| h.t < obs.t);
        self.holds
            .get(i)
            .is_some_and(|h| h.is(obs.t, obs.t_in_step, &obs.x.into()))
    }
}

/// A deterministic seed from a state's bits (the same state, the same search).
fn seed_of(x: &[f64; 4]) -> u64 {
    x.iter().fold(0x9e37_79b9_7f4a_7c15_u64, |h, v| {
        let z = (h ^ v.to_bits()).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z ^ (z >> 31)
    })
}

impl Osp {
    /// Rescue searches run so far, and how many found a plan.
    pub fn rescues(&self) -> (usize, usize) {
        self.rescue_counts
    }

    /// Whether the rescue follows a plan at `obs`: the plan it follows is still on its
    /// path, or, where this step has not been searched yet, the search from `obs` finds
    /// one. False with the rescue off and inside the target (π0 acts there). The control
    /// call at the same instant follows that plan; gait switching asks first, and does not
    /// leave a gait whose rescue plan is followed.
    pub fn rescue_now(&mut self, obs: &Observation) -> bool {
        if self.cfg.rescue == 0 {
            return false;
        }
        let x: [f64; 4] = obs.x.into();
        if self.in_target(&x) {
            self.rescue_plan = None;
            return false;
        }
        if let Some(p) = &self.rescue_plan {
            if p.on_path(obs) {
                return true;
            }
            self.rescue_plan = None;
        }
        if self.rescue_tried == Some(obs.step) {
            return false;
        }
        self.rescue_tried = Some(obs.step);
        self.rescue_counts.0 += 1;
        self.rescue_plan = self.rescue_search(obs);
        if self.rescue_plan.is_some() {
            self.rescue_counts.1 += 1;
        }
        self.rescue_plan.is_some()
    }

    /// The rescue's torque at `obs`, or `None` where the other laws act (see the module
    /// doc).
    pub(super) fn rescue(&mut self, obs: &Observation) -> Option<f64> {
        if !self.rescue_now(obs) {
            return None;
        }
        let p = self.rescue_plan.as_ref()?;
        Some(self.plan_controller(p.par, &p.seq, p.t0).torque(obs))
    }

    /// The search from `obs`: a plan meeting the rescue's goal, with its rollout's holds.
    fn rescue_search(&self, obs: &Observation) -> Option<RescuePlan> {
        let fine = self.cfg.shooting_segment_s;
        let search = PlanSearchConfig {
            segment_s: fine,
            span_s: self.cfg.rescue_span_s,
            budget: self.cfg.rescue,
            ..PlanSearchConfig::default()
        };
        let goal = WalkGoal {
            span_s: self.cfg.rescue_span_s,
            entry_strikes: crate::paper::ENTRY_STRIKES,
            confirm_strikes: crate::paper::CONFIRM_STRIKES,
        };
        let dims = search.dims(fine);
        let start = self.start_at(obs);
        let cost = |par: Parameterisation, _seg: f64, seq: &[f64]| {
            // Scored as it would be followed: held at the finest segments (every level's
            // segment is a whole number of them; the identity at the finest level).
            let fine_seq = upsample(seq, dims);
            let plan = self.plan_controller(par, &fine_seq, obs.t);
            walk_cost(start, &self.index, self.targets.weights, plan, &goal, None)
        };
        let u_max = self.params.torque_limit_nm;
        let r = search_plans(&search, u_max, seed_of(&obs.x.into()), |c| c < 0.0, cost);
        if !r.found {
            return None;
        }
        let seq = upsample(&r.sequence, dims);
        let mut holds = Vec::new();
        let plan = self.plan_controller(r.parameterisation, &seq, obs.t);
        let c = walk_cost(
            start,
            &self.index,
            self.targets.weights,
            plan,
            &goal,
            Some(&mut holds),
        );
        (c < 0.0).then_some(RescuePlan {
            par: r.parameterisation,
            seq,
            t0: obs.t,
            holds,
        })
    }
}
