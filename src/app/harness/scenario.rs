//! The evaluation's scenarios ([`crate::eval::presets`], the list the report was made
//! from) replayed live: the commanded gait of each step becomes β* at the strike that
//! starts it, before the controller hears of the strike (as `eval::run_scenario` hands it
//! over), and each push is applied at its step and time into the step.

use super::{RunMode, SimHarness};
use crate::eval::Scenario;

/// The scenario running now.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioProgress {
    /// Index into [`SimHarness::scenarios`].
    pub index: usize,
    /// Foot strikes when it started: its step 0.
    pub start_steps: usize,
    /// For each of its pushes, whether it has been applied.
    pub pushed: Vec<bool>,
}

impl SimHarness {
    /// The presets the app offers: the evaluation's scenarios for this library.
    pub fn scenarios(&self) -> &[Scenario] {
        &self.scenarios
    }

    /// The scenario running now, if any.
    pub fn scenario(&self) -> Option<&ScenarioProgress> {
        self.scenario.as_ref()
    }

    /// Resets to the scenario's first commanded gait (and initial state, if it has one) and
    /// runs it.
    pub(super) fn start_scenario(&mut self, index: usize) {
        let Some(sc) = self.scenarios.get(index) else {
            self.note(format!("there is no scenario {index}"), true);
            return;
        };
        let (beta, x0, pushes) = (sc.beta_at(0), sc.x0, sc.pushes.len());
        self.reset_to(beta, x0);
        self.scenario = Some(ScenarioProgress {
            index,
            start_steps: self.sim.steps,
            pushed: vec![false; pushes],
        });
        self.mode = RunMode::Running;
        self.scenario_pushes();
    }

    /// At the foot strike that makes `steps` strikes: β* becomes the scenario's command for
    /// the step it starts; the scenario ends at its last strike.
    pub(super) fn scenario_strike(&mut self, steps: usize) {
        let Some(run) = &self.scenario else {
            return;
        };
        let k = steps.saturating_sub(run.start_steps);
        match self.scenarios.get(run.index) {
            Some(sc) if k < sc.steps => {
                let beta = sc.beta_at(k);
                self.set_desired(beta);
            }
            _ => self.scenario = None,
        }
    }

    /// Applies the scenario's pushes that are due at this instant.
    pub(super) fn scenario_pushes(&mut self) {
        if self.sim.fall.is_some() {
            return;
        }
        let Some(run) = &self.scenario else {
            return;
        };
        let Some(sc) = self.scenarios.get(run.index) else {
            return;
        };
        let k = self.sim.steps.saturating_sub(run.start_steps);
        let due: Vec<(usize, [f64; 2])> = sc
            .pushes
            .iter()
            .enumerate()
            .filter(|(i, p)| {
                !run.pushed.get(*i).copied().unwrap_or(true) && p.is_due(k, self.sim.t_in_step)
            })
            .map(|(i, p)| (i, p.ddq))
            .collect();
        for (i, ddq) in due {
            self.apply_jump(None, ddq);
            if let Some(done) = self.scenario.as_mut().and_then(|r| r.pushed.get_mut(i)) {
                *done = true;
            }
        }
    }
}
