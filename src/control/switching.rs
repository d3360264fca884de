//! Gait switching (the paper's Algorithm 1) on top of OSP, and the feasible gait set
//! `B_feas(x) = {β : V(T, x; β) ≤ δ(β)}`.
//!
//! When the check runs: at every foot strike (and at the first decision), and at any
//! control instant where the active gait's BRT has been left
//! (`V(T, x; β_active) > δ(β_active)`). The desired gait is taken whenever it is
//! feasible; otherwise the active gait is only left for a feasible one, and not while
//! OSP's shooting plan on it is a simulated path into its target. Between strikes, a gait is only abandoned for one
//! that is feasible and whose value is lower by `hysteresis`, and the desired gait is re-adopted only at
//! strikes: at most one switch back per step, so no chattering at a BRT boundary. Under
//! [`SwitchPolicy::Witnessed`] a switch also needs a simulated path: a plan into the new
//! gait's target from which π0 walks on.

use serde::Serialize;

use super::calibration::Calibration;
use super::osp::{Osp, OspDecision};
use super::{Controller, Observation};
use crate::reach::{ValueFunction, ValueQuery};
use crate::walker::State;

/// `V(T, x; β)` for each β, in one batch.
pub fn values_at_horizon(vf: &dyn ValueFunction, x: &[f64; 4], betas: &[f64]) -> Vec<f64> {
    let t = vf.horizon();
    let queries: Vec<ValueQuery> = betas
        .iter()
        .map(|&beta| ValueQuery { t, x: *x, beta })
        .collect();
    vf.values(&queries)
}

/// [`values_at_horizon`], where the values in `known` (`(β, V(T, x; β))` at this `x`) are
/// taken for the candidates of those β (bit-equal) and only the others are queried.
fn values_at_horizon_reusing(
    vf: &dyn ValueFunction,
    x: &[f64; 4],
    betas: &[f64],
    known: &[Option<(f64, f64)>],
) -> Vec<f64> {
    let lookup = |beta: f64| known_value(known, beta);
    let missing: Vec<f64> = betas
        .iter()
        .copied()
        .filter(|&b| lookup(b).is_none())
        .collect();
    let mut fresh = values_at_horizon(vf, x, &missing).into_iter();
    betas
        .iter()
        .map(|&b| lookup(b).or_else(|| fresh.next()).unwrap_or(f64::INFINITY))
        .collect()
}

/// The value `known` holds for `beta` (bit-equal β), if any.
fn known_value(known: &[Option<(f64, f64)>], beta: f64) -> Option<f64> {
    known
        .iter()
        .flatten()
        .find(|(b, _)| b.to_bits() == beta.to_bits())
        .map(|(_, v)| *v)
}

/// Result of Algorithm 1.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Selection {
    /// The selected gait β (rad).
    pub beta: f64,
    /// `V(T, x; β) - δ(β)` of the selected gait (≤ 0: feasible).
    pub margin: f64,
    /// Whether the selected gait is feasible; false means "no feasible gait".
    pub feasible: bool,
    /// Whether the desired gait was kept.
    pub kept_desired: bool,
}

/// Which gait Algorithm 1 takes when the desired one is infeasible.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
#[cfg_attr(not(target_arch = "wasm32"), derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum SwitchPolicy {
    /// The paper's rule: the candidate with the smallest margin `V(T, x; β) − δ(β)`.
    #[default]
    SmallestMargin,
    /// The feasible candidate closest to β* (ties: the smaller margin), so that a commanded
    /// gait far away is approached through the gaits in between; the smallest margin when
    /// none is feasible. Mid-step, the active gait counts as left only outside its raw BRT
    /// (`V(T, x; β) > 0`, not `> δ`): a gait is entered at δ and left at 0. With small
    /// calibrated sets the paper's rule keeps the current gait, whose set the state is
    /// deepest in, and leaves a new gait as soon as the state drifts out of its small set:
    /// a commanded sequence stalls.
    NearestFeasible,
    /// The paper's candidate (the smallest margin), taken only on a simulated path: OSP's
    /// plan search on it, run at once from the state, must find a plan that enters its
    /// target within `T` (a witness) and from whose entry π0 of that gait walks
    /// [`WITNESS_WALK_STRIKES`] steps, and the active gait's own plan must not do both.
    /// The value proposes, the simulator decides, so a switch never trades a path into the
    /// active gait's target for the value's claim about another gait. A candidate whose
    /// search failed is not searched again for [`WITNESS_RETRY_S`] within the same step.
    Witnessed,
}

/// Foot strikes π0 of a gait must complete from the entry into its target, after a plan
/// found by the `Witnessed` policy, for that plan to count (the evaluation's confirmation).
pub const WITNESS_WALK_STRIKES: usize = 3;

/// How long a candidate gait whose plan search found no path waits before the next
/// search, within one step (s); a foot strike clears the wait.
pub const WITNESS_RETRY_S: f64 = 0.05;

/// Algorithm 1: keep `beta_star` if `V(T, x; β*) ≤ δ(β*)`; otherwise the candidate with
/// the smallest `V(T, x; β) - δ(β)` (the calibrated margin; with δ = 0 this is the paper's
/// smallest value), flagged infeasible when even that is positive.
pub fn select_gait(
    vf: &dyn ValueFunction,
    calib: &Calibration,
    x: &[f64; 4],
    beta_star: f64,
    candidates: &[f64],
) -> Selection {
    select_gait_with(
        vf,
        calib,
        x,
        beta_star,
        candidates,
        SwitchPolicy::SmallestMargin,
    )
}

/// [`select_gait`] under a [`SwitchPolicy`].
pub fn select_gait_with(
    vf: &dyn ValueFunction,
    calib: &Calibration,
    x: &[f64; 4],
    beta_star: f64,
    candidates: &[f64],
    policy: SwitchPolicy,
) -> Selection {
    select_gait_known(vf, calib, x, beta_star, candidates, policy, None)
}

/// [`select_gait_with`], given `known = (β, V(T, x; β))` that the caller already computed
/// at this `x`: that value, and `V(T, x; β*)`, are not queried again (the same query gives
/// the same bits, so the selection is the same).
pub fn select_gait_known(
    vf: &dyn ValueFunction,
    calib: &Calibration,
    x: &[f64; 4],
    beta_star: f64,
    candidates: &[f64],
    policy: SwitchPolicy,
    known: Option<(f64, f64)>,
) -> Selection {
    let v_star =
        known_value(&[known], beta_star).unwrap_or_else(|| vf.value(vf.horizon(), x, beta_star));
    let margin_star = v_star - calib.delta(beta_star);
    if margin_star <= 0.0 {
        return Selection {
            beta: beta_star,
            margin: margin_star,
            feasible: true,
            kept_desired: true,
        };
    }
    let known = [Some((beta_star, v_star)), known];
    let margins: Vec<f64> = values_at_horizon_reusing(vf, x, candidates, &known)
        .iter()
        .zip(candidates)
        .map(|(v, &beta)| v - calib.delta(beta))
        .collect();
    let mut best = Selection {
        beta: beta_star,
        margin: margin_star,
        feasible: false,
        kept_desired: true,
    };
    for (&beta, &m) in candidates.iter().zip(&margins) {
        if m < best.margin {
            best = Selection {
                beta,
                margin: m,
                feasible: m <= 0.0,
                kept_desired: false,
            };
        }
    }
    if policy == SwitchPolicy::NearestFeasible && best.feasible {
        let key = |beta: f64, m: f64| ((beta - beta_star).abs(), m);
        for (&beta, &m) in candidates.iter().zip(&margins) {
            if m <= 0.0 && key(beta, m) < key(best.beta, best.margin) {
                best = Selection {
                    beta,
                    margin: m,
                    feasible: true,
                    kept_desired: false,
                };
            }
        }
    }
    best
}

/// The feasible gait set on an even grid of `n` values over the value function's β range:
/// `(β, V(T, x; β) - δ(β))` for each, feasible where the margin is ≤ 0. One batch.
pub fn feasible_gaits(
    vf: &dyn ValueFunction,
    calib: &Calibration,
    x: &[f64; 4],
    n: usize,
) -> Vec<(f64, f64)> {
    let (lo, hi) = vf.beta_range();
    let n = n.max(2);
    let betas: Vec<f64> = (0..n)
        .map(|k| lo + (hi - lo) * k as f64 / (n - 1) as f64)
        .collect();
    let values = values_at_horizon(vf, x, &betas);
    betas
        .iter()
        .zip(values)
        .map(|(&b, v)| (b, v - calib.delta(b)))
        .collect()
}

/// The commanded gait: one value, or one per walking step (the last one repeats).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum Desired {
    /// One gait for every step (rad).
    Fixed(f64),
    /// Gait per walking step (rad); the last one holds afterwards.
    PerStep(Vec<f64>),
}

impl Desired {
    /// The commanded gait at walking step `step` (NaN for an empty per-step list).
    pub fn at_step(&self, step: usize) -> f64 {
        match self {
            Desired::Fixed(b) => *b,
            Desired::PerStep(v) => v.get(step).or(v.last()).copied().unwrap_or(f64::NAN),
        }
    }
}

/// A gait change.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SwitchEvent {
    /// Absolute time of the change (s).
    pub t: f64,
    /// Foot strikes before the change.
    pub step: usize,
    /// Gait β active before the change (rad).
    pub from: f64,
    /// Gait β active after the change (rad).
    pub to: f64,
    /// The desired gait β* at the change (rad).
    pub desired: f64,
    /// False when no gait was feasible (the least infeasible was taken).
    pub feasible: bool,
}

/// OSP with gait switching.
#[derive(Clone)]
pub struct GaitSwitching {
    /// The OSP controller of the active gait.
    pub osp: Osp,
    /// The commanded gait β*.
    pub desired: Desired,
    /// Calibrated BRT levels δ(β) of the feasibility test.
    pub calib: Calibration,
    /// Candidate gaits of Algorithm 1 (the library's by default).
    pub candidates: Vec<f64>,
    /// Value margin a mid-step alternative must beat the active gait by.
    pub hysteresis: f64,
    /// The choice when β* is infeasible.
    pub policy: SwitchPolicy,
    /// Gait changes so far, in order.
    pub events: Vec<SwitchEvent>,
    /// Whether the last check found no feasible gait.
    pub infeasible: bool,
    check_pending: bool,
    step: usize,
    /// The last candidate whose witness search failed, and when (`Witnessed` only).
    witness_failed: Option<(f64, f64)>,
    /// Whether a witness search has planned on the active gait's OSP (`Witnessed` only).
    searched: bool,
}

impl GaitSwitching {
    /// Switching around `osp`, with the library's gaits as candidates, hysteresis 0.01 and the default policy.
    pub fn new(osp: Osp, desired: Desired, calib: Calibration) -> Self {
        let candidates = osp.targets.library().betas();
        Self {
            osp,
            desired,
            calib,
            candidates,
            hysteresis: 0.01,
            policy: SwitchPolicy::default(),
            events: Vec::new(),
            infeasible: false,
            check_pending: true,
            step: 0,
            witness_failed: None,
            searched: false,
        }
    }

    /// The desired gait now.
    pub fn beta_star(&self) -> f64 {
        self.desired.at_step(self.step)
    }

    /// The OSP decision at the last control instant.
    pub fn last_decision(&self) -> OspDecision {
        self.osp.last
    }

    /// Algorithm 1 at this instant; `v_active` is `V(T, x; β_active)` where the caller
    /// computed it at this state (always mid-step).
    fn check(&mut self, obs: &Observation, at_strike: bool, v_active: Option<f64>) {
        let x: [f64; 4] = obs.x.into();
        let beta_star = self.beta_star();
        let vf = self.osp.vf.clone();
        let sel = select_gait_known(
            vf.as_ref(),
            &self.calib,
            &x,
            beta_star,
            &self.candidates,
            self.policy,
            v_active.map(|v| (self.osp.beta(), v)),
        );
        self.infeasible = !sel.feasible;
        let active = self.osp.beta();
        if self.policy == SwitchPolicy::Witnessed {
            self.check_witnessed(obs, sel, beta_star);
            return;
        }
        let mut to = sel.beta;
        // With β* infeasible, a switch is only worth it onto a feasible gait, and never
        // away from a plan whose simulated path enters the active gait's target (that is
        // a witness; the new gait's search would start over, later in the window).
        if to != active && !sel.kept_desired && (!sel.feasible || self.osp.plan_enters()) {
            to = active;
        }
        if !at_strike && to != active {
            // Mid-step: only leave the active gait for a clearly better one.
            let v_active = v_active.unwrap_or_else(|| self.osp.value_at_horizon(obs.t, &x, active));
            let active_margin = v_active - self.calib.delta(active);
            // ... and never for an infeasible one (that only chatters).
            if !sel.feasible || sel.margin > active_margin - self.hysteresis {
                to = active;
            }
        }
        if to != active && self.osp.set_beta(to).is_ok() {
            self.events.push(SwitchEvent {
                t: obs.t,
                step: obs.step,
                from: active,
                to,
                desired: beta_star,
                feasible: sel.feasible,
            });
        }
    }
}

impl GaitSwitching {
    /// `V(T, x; β_active)` at time `t`, noted in OSP: its decision at this instant needs
    /// the same value, and the check too.
    fn active_value(&mut self, t: f64, x: [f64; 4]) -> f64 {
        let (vf, beta) = (self.osp.vf.as_ref(), self.osp.beta());
        let v = vf.value(vf.horizon(), &x, beta);
        self.osp.note_value(t, x, beta, v);
        v
    }

    /// The `Witnessed` policy's switch: onto `sel.beta` only when its plan search enters
    /// its target and π0 walks on from the entry, and the active gait's plan does not do
    /// both (see [`SwitchPolicy::Witnessed`]).
    fn check_witnessed(&mut self, obs: &Observation, sel: Selection, beta_star: f64) {
        let active = self.osp.beta();
        let x: [f64; 4] = obs.x.into();
        // Only a feasible candidate is searched; inside the active gait's target (π0
        // holds it) only the commanded gait is worth leaving it for.
        if sel.beta == active || !sel.feasible || (!sel.kept_desired && self.osp.in_target(&x)) {
            return;
        }
        if self
            .witness_failed
            .is_some_and(|(b, t)| b == sel.beta && obs.t - t < WITNESS_RETRY_S)
        {
            return;
        }
        let walks = |osp: &mut Osp| osp.plan_now(obs) && osp.plan_walks(obs, WITNESS_WALK_STRIKES);
        self.searched = true;
        if walks(&mut self.osp) {
            return; // the active gait's own path into its target, and on
        }
        let mut candidate = self.osp.clone();
        if candidate.set_beta(sel.beta).is_err() {
            return;
        }
        if !walks(&mut candidate) {
            self.witness_failed = Some((sel.beta, obs.t));
            return;
        }
        self.osp = candidate;
        self.witness_failed = None;
        self.events.push(SwitchEvent {
            t: obs.t,
            step: obs.step,
            from: active,
            to: sel.beta,
            desired: beta_star,
            feasible: true,
        });
    }
}

impl Controller for GaitSwitching {
    fn set_desired(&mut self, beta: f64) -> bool {
        self.desired = Desired::Fixed(beta);
        true
    }
    fn control(&mut self, obs: &Observation) -> f64 {
        self.step = obs.step;
        // A rescue plan of the active gait (OSP's rescue, when on) is a simulated path to
        // success: its gait is kept while it is followed.
        if self.osp.rescue_now(obs) {
            self.check_pending = false;
            return self.osp.control(obs);
        }
        let decision_due =
            self.osp.last.t.le(&(obs.t - self.osp.cfg.period_s + 1e-9)) || self.check_pending;
        if decision_due {
            let x: [f64; 4] = obs.x.into();
            let active = self.osp.beta();
            if self.check_pending {
                // At a strike the check asks β* first: the active gait's value is worth
                // computing here only when it is that one (otherwise the check asks it
                // among the candidates if β* is infeasible, and not at all if not).
                let v = (active == self.beta_star()).then(|| self.active_value(obs.t, x));
                self.check(obs, true, v);
                self.check_pending = false;
            } else if !(self.policy == SwitchPolicy::Witnessed && self.osp.plan_enters()) {
                // (A followed plan into the active target is never left mid-step under
                // `Witnessed`.)
                let v = self.active_value(obs.t, x);
                let exit = match self.policy {
                    SwitchPolicy::SmallestMargin | SwitchPolicy::Witnessed => {
                        self.calib.delta(active)
                    }
                    SwitchPolicy::NearestFeasible => 0.0,
                };
                if v > exit {
                    self.check(obs, false, Some(v));
                }
            }
        }
        self.osp.control(obs)
    }

    fn on_impact(&mut self, post: &State, step: usize) {
        self.step = step;
        self.check_pending = true;
        self.witness_failed = None;
        self.osp.on_impact(post, step);
    }

    fn active_beta(&self) -> Option<f64> {
        Some(self.osp.beta())
    }

    fn decision(&self) -> Option<OspDecision> {
        Some(self.osp.last)
    }

    fn switches(&self) -> &[SwitchEvent] {
        &self.events
    }

    fn no_feasible_gait(&self) -> bool {
        self.infeasible
    }

    /// Without a switch the inner OSP received exactly the standalone OSP's calls:
    /// `control` and `on_impact` unchanged, and noted values, which are the bits OSP would
    /// compute itself. A witness search plans on the inner OSP (`Witnessed`), so a run
    /// with one does not claim it either.
    fn ran_as_base(&self) -> bool {
        self.events.is_empty() && !self.searched
    }

    fn name(&self) -> &'static str {
        "osp-switch"
    }
}
