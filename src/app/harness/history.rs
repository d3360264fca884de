//! What the plots and the walker view read: the sampled history (broken into segments at
//! every jump of the state), the robot's place in the world, and the gait changes.

use std::collections::VecDeque;

use super::SimHarness;

/// History kept for plots (s of simulated time).
pub const HISTORY_S: f64 = 6.0;
/// A history sample every this many holds.
pub const SAMPLE_EVERY_HOLDS: usize = 10;
/// While running, every this many samples one carries `V(T)` and the time to reach (50 Hz;
/// paused, every sample does: a push or a single step is one sample): the time to
/// reach is a bisection of a dozen network passes, and at every sample it was half of the
/// live loop's value queries; the plot of a 6 s window keeps 300 points of each.
pub const VALUE_EVERY_SAMPLES: usize = 2;
/// Footprints kept for drawing.
const FOOTPRINTS: usize = 40;
/// Hip trail samples kept for drawing.
const HIP_TRAIL: usize = 300;
/// Gait changes kept.
const GAIT_CHANGES: usize = 32;

/// One history sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Simulated time (s).
    pub t: f64,
    /// State `(q1, q2, dq1, dq2)` (rad, rad/s).
    pub x: [f64; 4],
    /// Torque held from this sample (N m).
    pub u: f64,
    /// Gait the controller tracks (rad).
    pub beta_active: f64,
    /// Desired gait β* (rad).
    pub beta_star: f64,
    /// `V(T, x; β_active)`, on every [`VALUE_EVERY_SAMPLES`]-th sample (none on the others
    /// and on the plain samples at strikes).
    pub value: Option<f64>,
    /// Time to reach at `β_active`, as OSP computes it: the least `t ∈ [0, T]` with
    /// `V(t, x; β) ≤ 0` (see [`SimHarness::value_and_ttr`]).
    pub ttr: Option<f64>,
    /// Changes at every jump of the state (foot strike, push): plots break their lines
    /// between samples of different segments.
    pub segment: u64,
}

/// A change of the active gait, as the app saw it between two holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaitChange {
    /// Simulated time of the change (s).
    pub t: f64,
    /// Gait β before (rad).
    pub from: f64,
    /// Gait β after (rad).
    pub to: f64,
}

/// Where the robot is in the world (for drawing): stance foot, footprints, hip trail.
#[derive(Clone, Debug, Default)]
pub struct World {
    /// World x of the stance foot (m).
    pub stance_foot_x: f64,
    /// World x of past foot strikes, newest last.
    pub footprints: VecDeque<f64>,
    /// World hip positions `(x, y)` over the last seconds, newest last.
    pub hip_trail: VecDeque<[f64; 2]>,
}

impl SimHarness {
    /// The recent history samples, oldest first.
    pub fn history(&self) -> &VecDeque<Sample> {
        &self.history
    }

    /// Where the robot is in the world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The recent changes of the active gait, oldest first.
    pub fn switches(&self) -> &VecDeque<GaitChange> {
        &self.switches
    }

    /// World position of the hip (m), stance foot at `world().stance_foot_x`.
    pub fn hip_in_world(&self) -> [f64; 2] {
        let h = self.sim.params.hip_position(self.sim.x[0]);
        [self.world.stance_foot_x + h[0], h[1]]
    }

    /// A foot strike whose pre-impact state is `pre`: the swing foot becomes the stance foot.
    pub(super) fn record_footprint(&mut self, pre: &[f64; 4]) {
        let swing = self.sim.params.swing_foot_position(pre[0], pre[1]);
        self.world.stance_foot_x += swing[0];
        self.world.footprints.push_back(self.world.stance_foot_x);
        while self.world.footprints.len() > FOOTPRINTS {
            self.world.footprints.pop_front();
        }
    }

    pub(super) fn record_gait_change(&mut self, from: f64, to: f64) {
        self.switches.push_back(GaitChange {
            t: self.sim.t,
            from,
            to,
        });
        while self.switches.len() > GAIT_CHANGES {
            self.switches.pop_front();
        }
    }

    /// A history sample of a state at a time, without value queries.
    pub(super) fn push_plain_sample(&mut self, t: f64, x: [f64; 4]) {
        if !x.iter().all(|v| v.is_finite()) {
            return;
        }
        self.history.push_back(Sample {
            t,
            x,
            u: self.last_u,
            beta_active: self.active_beta(),
            beta_star: self.beta_star,
            value: None,
            ttr: None,
            segment: self.segment,
        });
    }

    /// A history sample of the current state, with its value and time to reach on every
    /// [`VALUE_EVERY_SAMPLES`]-th while running (the first after a reset included) and on
    /// every one while paused (a push or a single step shows its own `V` at once); drops
    /// what is older than [`HISTORY_S`] and extends the hip trail.
    pub(super) fn record_sample(&mut self) {
        let x: [f64; 4] = self.sim.x.into();
        let beta = self.active_beta();
        let valued = self.samples_since_value == 0 || self.mode != super::RunMode::Running;
        self.samples_since_value = (self.samples_since_value + 1) % VALUE_EVERY_SAMPLES;
        let (value, ttr) = match valued.then(|| self.value_and_ttr(&x, beta)).flatten() {
            Some((v, t)) => (Some(v), t),
            None => (None, None),
        };
        self.history.push_back(Sample {
            t: self.sim.t,
            x,
            u: self.last_u,
            beta_active: beta,
            beta_star: self.beta_star,
            value,
            ttr,
            segment: self.segment,
        });
        while self
            .history
            .front()
            .is_some_and(|s| s.t < self.sim.t - HISTORY_S)
        {
            self.history.pop_front();
        }
        let hip = self.hip_in_world();
        if hip.iter().all(|v| v.is_finite()) {
            self.world.hip_trail.push_back(hip);
            while self.world.hip_trail.len() > HIP_TRAIL {
                self.world.hip_trail.pop_front();
            }
        }
    }
}
