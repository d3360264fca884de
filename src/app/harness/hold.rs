//! One hold of the live closed loop through `control::command` and `control::advance`
//! (the stepper every runner shares), with what the app keeps of it: foot strikes, gait
//! changes, scenario commands and pushes, history samples and feasibility snapshots.

use super::SimHarness;
use super::history::SAMPLE_EVERY_HOLDS;
use crate::control;

impl SimHarness {
    /// One hold of closed-loop simulation.
    pub(super) fn hold_step(&mut self) {
        let before = self.active_beta();
        let u = control::command(&self.sim, self.controller.as_mut());
        self.last_u = u;
        let hold = self.sim.cfg.hold_s;
        let x_prev = self.sim.x;
        let strikes = control::advance(&mut self.sim, u, hold);
        let struck = !strikes.is_empty();
        if !self.sim.x.iter().all(|v| v.is_finite()) {
            // Keep the last finite state on show; the fall (non_finite) says what happened.
            self.sim.x = x_prev;
        }
        for strike in strikes {
            // A scenario's command for the new step reaches the controller before the
            // strike does, as in `eval::run_scenario`.
            self.scenario_strike(strike.step);
            strike.notify(self.controller.as_mut());
            let ev = strike.event;
            self.record_footprint(&ev.pre);
            // Close the segment at the pre-impact state and open the next at the post-impact
            // one, so the plots end and start their lines at the jump itself.
            self.push_plain_sample(ev.t, ev.pre);
            self.segment += 1;
            self.push_plain_sample(ev.t, ev.post);
        }
        let after = self.active_beta();
        if after != before {
            self.record_gait_change(before, after);
        }
        let pushes = self.pushes_applied;
        self.scenario_pushes();
        self.holds_since_sample += 1;
        if self.holds_since_sample >= SAMPLE_EVERY_HOLDS {
            self.holds_since_sample = 0;
            self.record_sample();
            self.samples_since_feasibility += 1;
        }
        // Events refresh the snapshot at once (it then shows what switching saw); the
        // periodic refresh waits for the end of the frame's holds (`update_within`), so a
        // slow frame that simulates many holds computes one snapshot, not one per period
        // (`FEASIBILITY_EVERY_SAMPLES`).
        if struck || after != before || pushes != self.pushes_applied {
            self.refresh_feasibility();
        }
    }
}
