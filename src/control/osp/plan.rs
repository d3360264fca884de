//! The shooting law's plan search inside [`Osp`], selected by a positive
//! [`super::OspConfig::shooting`]: a plan is a π0 residual (or open-loop torques) per
//! `shooting_segment_s`, run through the simulator for the horizon `T`. Every
//! `shooting_period_s` the law re-checks the plan it follows and, when it no longer
//! enters the target `L(β)`, searches (`replan`, `search_on`, `consider`): the current
//! plan, π0 and the constant torques, then Gaussian perturbations of the best so far and
//! fresh draws. Once a plan enters it is followed (the prediction is exact, the simulator
//! being the model). While none enters, the one-step (or lookahead) rule acts.
//!
//! This file owns the search's state (`ShotPlan`, the plan followed; `Search`, a search in
//! progress; `Candidate`, the best plan a search found; `PlanTrace`, the rollout of a plan
//! that enters) and the public entry points on it ([`Osp::plan_now`], [`Osp::plan_walks`],
//! [`Osp::pause_search`], [`Osp::plan_enters`]).

use std::sync::Arc;

use super::{Osp, OspDecision};
use crate::control::Observation;
use crate::control::shooting::{
    self, Parameterisation, PlanController, RunTrace, Start, gaussian, reach_run_traced, seed_plans,
};

/// A plan with its cost from the state it was evaluated at: the best a search has found
/// so far (what the search keeps, and what becomes the [`ShotPlan`] when it ends).
#[derive(Clone, Debug)]
struct Candidate {
    /// `-1 + t_entry / T` when the plan enters `L` within `T` (negative), else `min l`
    /// along it (positive); see `Osp::plan_cost`.
    cost: f64,
    par: Parameterisation,
    /// One value per segment of `shooting_segment_s`.
    seq: Vec<f64>,
    /// When the plan starts (absolute s).
    t0: f64,
    /// Its rollout, only for a plan that enters (see [`PlanTrace`]).
    trace: Option<Arc<PlanTrace>>,
}

impl Candidate {
    /// Whether the plan enters `L` within `T`.
    fn enters(&self) -> bool {
        self.cost < 0.0
    }
}

/// The best plan so far, if any.
type Best = Option<Candidate>;

/// The rollout of a plan that enters `L`: its hold instants, its entry time (absolute) and
/// the end of its horizon. A re-check of the plan from one of these hold instants would run
/// the same path to the same entry, so [`PlanTrace::recheck_cost`] answers it without the
/// simulation.
#[derive(Debug)]
pub(super) struct PlanTrace {
    trace: RunTrace,
    t_end: f64,
}

impl PlanTrace {
    /// The cost `plan_cost` would return for the same plan from `obs`: `Some` when `obs` is
    /// one of the rollout's hold instants (bit for bit) before its entry, and that entry
    /// lies a hold and more before the rollout's horizon (so the re-check, with its later
    /// horizon, would take the same full holds up to it).
    fn recheck_cost(&self, obs: &Observation, hold: f64, horizon: f64) -> Option<f64> {
        let entry = self.trace.entry_t?;
        if entry + 1.5 * hold > self.t_end || obs.t > entry {
            return None;
        }
        let holds = &self.trace.holds;
        let h = holds.get(holds.partition_point(|h| h.t < obs.t))?;
        h.is(obs.t, obs.t_in_step, &obs.x.into())
            .then(|| -1.0 + (entry - obs.t) / horizon.max(1e-9))
    }
}

/// A plan search in progress: the best plan so far and the tries left.
#[derive(Clone, Debug)]
pub(super) struct Search {
    best: Best,
    /// Next try (its index picks the kind of perturbation).
    next: usize,
    tries: usize,
    dims: usize,
}

/// The shooting law's current plan.
#[derive(Clone, Debug)]
pub(super) struct ShotPlan {
    par: Parameterisation,
    seq: Vec<f64>,
    /// When the plan starts (absolute s).
    t0: f64,
    /// Whether its rollout enters `L` within `T`.
    enters: bool,
    cost: f64,
    /// Its rollout, when it enters (see [`PlanTrace`]).
    trace: Option<Arc<PlanTrace>>,
}

impl Osp {
    /// Pauses the shooting law's plan search (a live view whose frame budget is spent) or
    /// resumes it. While paused, a plan that enters is followed without re-checks and
    /// nothing is searched: the one-step rule acts where no plan enters. A search in
    /// progress waits, and a replanning that fell due runs at the first call after the
    /// pause. Batch runs never pause, so their outcomes do not depend on the machine.
    pub fn pause_search(&mut self, paused: bool) {
        self.search_paused = paused;
    }

    /// Whether the shooting law follows a plan whose simulated path enters the target of
    /// the current gait within `T` (a witness, not the value's claim).
    pub fn plan_enters(&self) -> bool {
        self.plan.as_ref().is_some_and(|p| p.enters)
    }

    /// Runs the shooting law's replanning at `obs`, to the end of its search (whatever
    /// `shooting_per_call` says), as its next control call would when due, unless it
    /// replanned within `shooting_period_s` (that answer stands); returns whether the plan
    /// then enters the target. The control call at the same instant follows that plan
    /// without searching again. False at once inside the target (π0 acts there), with
    /// the shooting law off, or where `V(T, x; β)` is above `shooting_below` (the law does
    /// not search there either).
    pub fn plan_now(&mut self, obs: &Observation) -> bool {
        let x: [f64; 4] = obs.x.into();
        if self.cfg.shooting == 0 || self.in_target(&x) {
            return false;
        }
        if obs.t < self.shot_checked + self.cfg.shooting_period_s - 1e-9 {
            // Looked within the replanning period: its answer stands (a search cut short
            // goes on here).
            if self.search.is_some() {
                self.search_uncapped(|osp| osp.search_on(obs));
            }
            return self.plan_enters();
        }
        self.shot_checked = obs.t;
        if !self.plan_enters() {
            let v = self.vf.value(self.vf.horizon(), &x, self.beta);
            if v > self.cfg.shooting_below {
                self.plan = None;
                self.search = None;
                return false;
            }
        }
        self.search_uncapped(|osp| osp.replan(obs));
        self.plan_enters()
    }

    /// Runs `f` with the search budget per call lifted (a search started or continued in
    /// it runs to its end).
    fn search_uncapped(&mut self, f: impl FnOnce(&mut Self)) {
        let per_call = std::mem::replace(&mut self.cfg.shooting_per_call, 0);
        f(self);
        self.cfg.shooting_per_call = per_call;
    }

    /// Whether the plan now followed, run from `obs`, enters the target and π0 then walks
    /// on from the entry: `strikes` foot strikes without a fall, each within 2 s (see
    /// [`shooting::plan_walks`]). False without a plan that enters.
    pub fn plan_walks(&self, obs: &Observation, strikes: usize) -> bool {
        let Some(p) = self.plan.as_ref().filter(|p| p.enters) else {
            return false;
        };
        let plan = self.plan_controller(p.par, &p.seq, p.t0);
        let horizon = self.vf.horizon();
        shooting::plan_walks(self.start_at(obs), &self.index, plan, horizon, strikes, 2.0)
    }

    /// A run from `obs` on this walker.
    pub(super) fn start_at(&self, obs: &Observation) -> Start<'_> {
        Start {
            params: &self.params,
            cfg: &self.sim,
            x: obs.x.into(),
            t: obs.t,
            t_in_step: obs.t_in_step,
        }
    }

    /// The plan `seq` (of `par`, from `t0`) as a controller of this gait.
    pub(super) fn plan_controller<'a>(
        &'a self,
        par: Parameterisation,
        seq: &'a [f64],
        t0: f64,
    ) -> PlanController<'a> {
        PlanController {
            par,
            seq,
            segment_s: self.cfg.shooting_segment_s,
            t0,
            u_max: self.params.torque_limit_nm,
            pi0: &self.pi0,
        }
    }

    /// The cost of a plan from `obs`: `-1 + t_entry / T` when it enters `L` within `T`
    /// (earlier is better), else `min l` along it (positive). Its rollout is left in
    /// `self.scratch`.
    fn plan_cost(&mut self, obs: &Observation, par: Parameterisation, seq: &[f64], t0: f64) -> f64 {
        let mut scratch = std::mem::take(&mut self.scratch);
        let mut ctrl = self.plan_controller(par, seq, t0);
        let horizon = self.vf.horizon();
        let run = reach_run_traced(
            self.start_at(obs),
            &self.index,
            self.targets.weights,
            &mut ctrl,
            horizon,
            Some(&mut scratch),
        );
        self.scratch = scratch;
        match run {
            (_, Some(t)) => -1.0 + t / horizon.max(1e-9),
            (l, None) => l,
        }
    }

    /// Re-checks the current plan from `obs` and, when it no longer enters, searches.
    fn replan(&mut self, obs: &Observation) {
        let seg = self.cfg.shooting_segment_s;
        let dims = ((self.vf.horizon() / seg).ceil() as usize).max(1);
        let mut best: Best = None;
        let had_plan = self.plan.as_ref().is_some_and(|p| p.enters);
        // The current plan as it is (its own start time), then π0.
        if let Some(p) = &self.plan {
            // Long enough to cover the horizon from now.
            let mut seq = p.seq.clone();
            let need = (((obs.t - p.t0) + self.vf.horizon()) / seg).ceil() as usize;
            let fill = match p.par {
                Parameterisation::OpenLoop => seq.last().copied().unwrap_or(0.0),
                Parameterisation::Pi0Residual => 0.0,
            };
            if seq.len() < need {
                seq.resize(need, fill);
            }
            let (par, t0) = (p.par, p.t0);
            // Followed since its own rollout passed this very instant: the re-check's
            // answer is known (the same path, the same entry).
            let known = p.trace.as_ref().and_then(|tr| {
                let c = tr.recheck_cost(obs, self.sim.hold_s, self.vf.horizon())?;
                Some((c, tr.clone()))
            });
            match known {
                Some((cost, tr)) => {
                    best = Some(Candidate {
                        cost,
                        par,
                        seq,
                        t0,
                        trace: Some(tr),
                    })
                }
                None => self.consider(obs, &mut best, par, seq, t0),
            }
        }
        // Then π0, and without a plan to start from the constant torques too (the seeds of
        // the witness search).
        let u_max = self.params.torque_limit_nm;
        let seeds = if had_plan { 1 } else { 4 };
        for (par, seq) in seed_plans(dims, u_max).into_iter().take(seeds) {
            if best.as_ref().is_some_and(Candidate::enters) {
                break;
            }
            self.consider(obs, &mut best, par, seq, obs.t);
        }
        let tries = match &self.plan {
            Some(p) if p.enters => self.cfg.shooting,
            Some(_) => self.cfg.shooting_retry.max(self.cfg.shooting),
            None => self.cfg.shooting_first.max(self.cfg.shooting),
        };
        self.search = Some(Search {
            best,
            next: 0,
            tries,
            dims,
        });
        self.search_on(obs);
    }

    /// Evaluates one plan from `obs` and keeps it if it beats `best`.
    fn consider(
        &mut self,
        obs: &Observation,
        best: &mut Best,
        par: Parameterisation,
        seq: Vec<f64>,
        t0: f64,
    ) {
        let c = self.plan_cost(obs, par, &seq, t0);
        if best.as_ref().is_none_or(|b| c < b.cost) {
            let trace = (c < 0.0).then(|| {
                Arc::new(PlanTrace {
                    trace: std::mem::take(&mut self.scratch),
                    t_end: obs.t + self.vf.horizon(),
                })
            });
            *best = Some(Candidate {
                cost: c,
                par,
                seq,
                t0,
                trace,
            });
        }
    }

    /// Goes on with the search in progress from `obs`, for `shooting_per_call` tries at
    /// most (all that are left when 0); sets the plan when the search ends.
    fn search_on(&mut self, obs: &Observation) {
        let Some(mut search) = self.search.take() else {
            return;
        };
        let u_max = self.params.torque_limit_nm;
        let budget = match self.cfg.shooting_per_call {
            0 => usize::MAX,
            n => n,
        };
        let mut spent = 0;
        while search.next < search.tries && spent < budget {
            if search.best.as_ref().is_some_and(Candidate::enters) {
                break;
            }
            let i = search.next;
            let (par, seq, t0) = match (&search.best, i % 3) {
                // Around the best so far (same parameterisation and start).
                (
                    Some(Candidate {
                        par, seq: base, t0, ..
                    }),
                    0 | 1,
                ) => {
                    let sd = if i % 3 == 0 {
                        0.25 * u_max
                    } else {
                        0.5 * u_max
                    };
                    let seq = base
                        .iter()
                        .map(|v| v + sd * gaussian(&mut self.rng))
                        .collect();
                    (*par, seq, *t0)
                }
                // Fresh: a residual on π0 or open-loop torques.
                _ => {
                    if (i / 3) % 2 == 0 {
                        let seq = (0..search.dims)
                            .map(|_| 0.5 * u_max * gaussian(&mut self.rng))
                            .collect();
                        (Parameterisation::Pi0Residual, seq, obs.t)
                    } else {
                        let seq = (0..search.dims)
                            .map(|_| u_max * gaussian(&mut self.rng))
                            .collect();
                        (Parameterisation::OpenLoop, seq, obs.t)
                    }
                }
            };
            self.consider(obs, &mut search.best, par, seq, t0);
            search.next += 1;
            spent += 1;
        }
        let done =
            search.next >= search.tries || search.best.as_ref().is_some_and(Candidate::enters);
        // The best so far is the plan (followed only if it enters); an unfinished search
        // goes on at the next call.
        self.plan = search.best.clone().map(|c| ShotPlan {
            enters: c.enters(),
            par: c.par,
            seq: c.seq,
            t0: c.t0,
            cost: c.cost,
            trace: c.trace,
        });
        if !done {
            self.search = Some(search);
        }
    }

    /// The shooting law's torque, or `None` where the one-step rule (or π0) acts.
    pub(super) fn shoot(&mut self, obs: &Observation) -> Option<f64> {
        let x: [f64; 4] = obs.x.into();
        if self.in_target(&x) {
            return None; // inside the target: π0
        }
        let due =
            !self.search_paused && obs.t >= self.shot_checked + self.cfg.shooting_period_s - 1e-9;
        if due {
            self.shot_checked = obs.t;
        }
        let following = self.plan.as_ref().is_some_and(|p| p.enters);
        let horizon = self.vf.horizon();
        // V(T, x) once per replanning: the gate, then the decision record.
        let mut value_at_horizon = None;
        if due && !following {
            let v = self.value_at_horizon(obs.t, &x, self.beta);
            // The one-step rule's decision at this instant needs it too.
            self.note_value(obs.t, x, self.beta, v);
            if v > self.cfg.shooting_below {
                // Outside the value's claim: the one-step rule; try again next period.
                self.plan = None;
                self.search = None;
                return None;
            }
            value_at_horizon = Some(v);
        }
        if due {
            self.replan(obs);
            if !self.plan.as_ref().is_some_and(|p| p.enters) {
                return None;
            }
        } else if self.search.is_some() && !self.search_paused {
            self.search_on(obs);
            if !self.plan.as_ref().is_some_and(|p| p.enters) {
                return None;
            }
        }
        let p = self.plan.as_ref().filter(|p| p.enters)?;
        let u = self.plan_controller(p.par, &p.seq, p.t0).torque(obs);
        let cost = p.cost;
        // `shot_checked == obs.t`: replanned at this instant, here or by `plan_now`.
        if self.shot_checked == obs.t || obs.t >= self.last.t + self.cfg.period_s - 1e-9 {
            self.last = OspDecision {
                t: obs.t,
                beta: self.beta,
                value_at_horizon: value_at_horizon
                    .unwrap_or_else(|| self.value_at_horizon(obs.t, &x, self.beta)),
                ttr: (1.0 + cost) * horizon,
                target_value: self.index.value(&x),
                handed_to_pi0: false,
                torque: u,
                objective: cost,
            };
        }
        self.held = None;
        Some(u)
    }
}
