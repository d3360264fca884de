//! What the value model says about the live state: the feasible gait set snapshot (the
//! margins gait switching decides on) and `V(T)` with the controller's time to reach.

use super::SimHarness;
use crate::control::OspConfig;
use crate::control::switching::values_at_horizon;

/// History samples between two feasibility snapshots while walking (200 ms: the strip and
/// its reason line refresh at 5 Hz between strikes, like the other readouts
/// (`app::readout`), and a slow frame computes one snapshot at most). A snapshot is 23
/// value queries, a third of the live loop's network passes at 10 Hz.
pub const FEASIBILITY_EVERY_SAMPLES: usize = 20;

/// The feasible gait set at one state: every library gait's calibrated margin
/// `V(T, x; β) − δ(β)` (feasible where ≤ 0), refreshed at every foot strike (where gait
/// switching decides), after a push or reset, and at the end of a frame's holds once
/// [`FEASIBILITY_EVERY_SAMPLES`] history samples have passed since the last one (so about
/// every 200 ms of simulation, and at most once a frame when frames are longer).
#[derive(Clone, Debug, PartialEq)]
pub struct Feasibility {
    /// Simulated time when it was taken (s).
    pub t: f64,
    /// Foot strikes so far when it was taken.
    pub steps: usize,
    /// `(β, V(T, x; β) − δ(β))` over the library gaits, in β order.
    pub margins: Vec<(f64, f64)>,
    /// β* and its margin.
    pub desired: (f64, f64),
    /// The active β and its margin.
    pub active: (f64, f64),
}

impl Feasibility {
    /// The feasible gaits.
    pub fn feasible(&self) -> impl Iterator<Item = f64> + '_ {
        self.margins
            .iter()
            .filter(|(_, m)| *m <= 0.0)
            .map(|(b, _)| *b)
    }

    /// The feasible gait nearest β*, if any.
    pub fn nearest_feasible(&self) -> Option<f64> {
        let b = self.desired.0;
        self.feasible()
            .min_by(|x, y| (x - b).abs().total_cmp(&(y - b).abs()))
    }
}

impl SimHarness {
    /// The last feasible-set snapshot (`None` without a value model).
    pub fn feasibility(&self) -> Option<&Feasibility> {
        self.feasibility.as_ref()
    }

    /// Computes the feasible set at the current state now: the margins of the library gaits
    /// (the candidates of gait switching), β* and the active gait, in one batch.
    pub fn refresh_feasibility(&mut self) {
        self.samples_since_feasibility = 0;
        let Some(vm) = &self.value else {
            self.feasibility = None;
            return;
        };
        let x: [f64; 4] = self.sim.x.into();
        let (desired, active) = (self.beta_star, self.active_beta());
        let mut betas = self.betas.clone();
        betas.extend([desired, active]);
        let v = values_at_horizon(vm.function.as_ref(), &x, &betas);
        if v.len() != betas.len() {
            self.feasibility = None;
            return;
        }
        let margin = |k: usize| {
            let m = v[k] - vm.delta(betas[k]);
            if m.is_finite() { m } else { f64::INFINITY }
        };
        let n = self.betas.len();
        self.feasibility = Some(Feasibility {
            t: self.sim.t,
            steps: self.sim.steps,
            margins: (0..n).map(|k| (betas[k], margin(k))).collect(),
            desired: (desired, margin(n)),
            active: (active, margin(n + 1)),
        });
    }

    /// `V(T, x; β)` and the time to reach at `β` as OSP computes it (the least
    /// `t ∈ [0, T]` with `V(t, x; β) ≤ 0`, to OSP's tolerance; `None` when `V(T) > 0`).
    /// The level is 0, the controller's, not the calibrated δ.
    pub fn value_and_ttr(&self, x: &[f64; 4], beta: f64) -> Option<(f64, Option<f64>)> {
        let vm = self.value.as_ref()?;
        let (v_horizon, ttr) =
            vm.function
                .value_and_time_to_reach(x, beta, OspConfig::default().ttr_tol_s);
        v_horizon.is_finite().then_some((v_horizon, ttr))
    }
}
