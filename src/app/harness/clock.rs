//! The harness's clock: the real-time factor, the accumulator that turns frame time into
//! holds within a CPU budget, single steps, and the simulation rate actually achieved.

use super::value::FEASIBILITY_EVERY_SAMPLES;
use super::{RunMode, SimHarness};

/// Longest real frame time the accumulator catches up on (s): a frame of up to 0.25 s
/// (software WebGL at 4 fps) still runs in real time; slower frames run in slow motion, and
/// the overlay says so ([`SimHarness::achieved_rate`]).
pub const MAX_FRAME_DT_S: f64 = 0.25;
/// Most holds simulated in one update (`MAX_FRAME_DT_S` at the top speed, 1 ms holds); the
/// rest of the accumulator is dropped.
pub const MAX_HOLDS_PER_UPDATE: usize = 500;
/// CPU time (ms) the app lets the simulation take per frame; the rest waits for the next
/// frames (see [`SimHarness::update_within`]).
pub const SIM_FRAME_MS: f64 = 2.5;
/// Share of a long frame's real time the controller's search may take (at least
/// [`SIM_FRAME_MS`]): a frame of 133 ms (software WebGL) lets a plan search after a push
/// run for 33 ms, a 60 fps frame for 4 ms. Once it is spent the search pauses for the rest
/// of the frame and the holds go on cheaply (see [`SimHarness::update_within`]).
pub const SEARCH_FRAME_SHARE: f64 = 0.25;
/// Share of a long frame's real time the simulation may take in all (at least
/// `4 × SIM_FRAME_MS`); past it the frame's remaining holds wait for the next frames.
pub const SIM_FRAME_SHARE: f64 = 0.5;
/// Real time over which the achieved simulation rate is measured (s).
pub const RATE_WINDOW_S: f64 = 1.0;
/// Simulated time of one single step (s).
pub const SINGLE_STEP_S: f64 = 0.01;
/// Speed range of the real-time factor.
pub const SPEED_RANGE: (f64, f64) = (0.1, 2.0);
/// The speeds `+` and `−` step through (within [`SPEED_RANGE`]).
pub const SPEED_STEPS: [f64; 9] = [0.1, 0.15, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0];

/// A requested speed made clean: finite, in [`SPEED_RANGE`], two significant digits (so
/// the slider's box and the overlay show the same number).
pub fn clean_speed(s: f64) -> Option<f64> {
    if !s.is_finite() {
        return None;
    }
    let s = s.clamp(SPEED_RANGE.0, SPEED_RANGE.1);
    let scale = 10f64.powi(1 - s.log10().floor() as i32);
    Some(((s * scale).round() / scale).clamp(SPEED_RANGE.0, SPEED_RANGE.1))
}

/// The next speed of [`SPEED_STEPS`] above (`up`) or below `s`, or `s` at the ends.
pub fn speed_step(s: f64, up: bool) -> f64 {
    let next = if up {
        SPEED_STEPS.iter().copied().find(|v| *v > s + 1e-9)
    } else {
        SPEED_STEPS.iter().rev().copied().find(|v| *v < s - 1e-9)
    };
    next.unwrap_or(s)
}

/// A speed factor as the UI shows it: up to two decimals, trailing zeros dropped
/// (`1`, `0.5`, `0.12`).
pub fn speed_text(s: f64) -> String {
    let t = format!("{s:.2}");
    let t = t.trim_end_matches('0').trim_end_matches('.');
    t.to_string()
}

impl SimHarness {
    /// The requested real-time factor.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Whether the simulation's clock stands still: paused, or fallen.
    pub fn clock_stands_still(&self) -> bool {
        self.mode != RunMode::Running || self.sim.fall.is_some()
    }

    /// Simulated seconds per real second over the last [`RATE_WINDOW_S`] of running
    /// updates; `None` while paused or before a quarter second has been measured. Below
    /// [`Self::speed`] when frames are slower than [`MAX_FRAME_DT_S`] or the simulation
    /// cannot keep up.
    pub fn achieved_rate(&self) -> Option<f64> {
        if self.clock_stands_still() {
            return None;
        }
        let (real, sim) = self
            .rate_window
            .iter()
            .fold((0.0, 0.0), |(r, s), (dr, ds)| (r + dr, s + ds));
        (real >= 0.25).then(|| sim / real)
    }

    /// Applies the queued actions, then advances the clock by `real_dt_s × speed` of
    /// simulated time (capped, see [`MAX_FRAME_DT_S`], [`MAX_HOLDS_PER_UPDATE`]).
    /// Returns the holds simulated.
    pub fn update(&mut self, real_dt_s: f64) -> usize {
        self.update_within(real_dt_s, None)
    }

    /// [`Self::update`] with a CPU budget: `Some((ms, now_ms))` lets the controller search
    /// (OSP's plan search) until `now_ms()` has advanced `max(ms, SEARCH_FRAME_SHARE ×
    /// frame)` since the start, then pauses the search for the frame's remaining holds
    /// (the one-step rule acts; see [`crate::control::Osp::pause_search`]), so that the
    /// expensive decisions after a push do not turn into slow motion. It stops simulating
    /// at `max(4 × ms, SIM_FRAME_SHARE × frame)` and keeps the holds not simulated in the
    /// accumulator for the next frames (up to [`MAX_FRAME_DT_S`] × speed of them; the rest
    /// is dropped). Slow machines then run in slow motion, and [`Self::achieved_rate`] says
    /// how slow, instead of stretching every frame.
    pub fn update_within(
        &mut self,
        real_dt_s: f64,
        budget: Option<(f64, &dyn Fn() -> f64)>,
    ) -> usize {
        let started = budget.map(|(_, now)| now());
        let mut step_holds = 0;
        for action in std::mem::take(&mut self.queue) {
            if let Some(n) = self.apply(action) {
                step_holds += n;
            }
        }
        let hold = self.sim.cfg.hold_s;
        let real_dt_s = if real_dt_s.is_finite() {
            real_dt_s.max(0.0)
        } else {
            0.0
        };
        let running = self.mode == RunMode::Running;
        let mut due = 0;
        if running {
            self.accumulator_s += real_dt_s.min(MAX_FRAME_DT_S) * self.speed;
            // Never more than one capped frame behind.
            self.accumulator_s = self.accumulator_s.min(MAX_FRAME_DT_S * self.speed + hold);
            due = (self.accumulator_s / hold).floor().max(0.0) as usize;
            due = due.min(MAX_HOLDS_PER_UPDATE);
            self.accumulator_s -= due as f64 * hold;
        }
        let t0 = self.sim.t;
        let frame_ms = 1e3 * real_dt_s.min(MAX_FRAME_DT_S);
        let mut done = 0;
        let mut paused = false;
        for k in 0..step_holds + due {
            if self.sim.fall.is_some() {
                break;
            }
            // Single steps always run; the clock's holds pause the search, then stop, when
            // the budget is spent.
            if k >= step_holds
                && let (Some((ms, now)), Some(t_start)) = (budget, started)
            {
                let spent = now() - t_start;
                if spent > (4.0 * ms).max(SIM_FRAME_SHARE * frame_ms) {
                    break;
                }
                if !paused && spent > ms.max(SEARCH_FRAME_SHARE * frame_ms) {
                    paused = true;
                    self.controller.pause_search(true);
                }
            }
            self.hold_step();
            done += 1;
        }
        if paused {
            self.controller.pause_search(false);
        }
        if self.samples_since_feasibility >= FEASIBILITY_EVERY_SAMPLES {
            self.refresh_feasibility();
        }
        if running {
            let skipped = (step_holds + due).saturating_sub(done.max(step_holds));
            self.accumulator_s = (self.accumulator_s + skipped as f64 * hold)
                .min(MAX_FRAME_DT_S * self.speed + hold);
            self.rate_window.push_back((real_dt_s, self.sim.t - t0));
            let mut real: f64 = self.rate_window.iter().map(|(r, _)| r).sum();
            while real > RATE_WINDOW_S
                && let Some((r, _)) = self.rate_window.front().copied()
                && real - r >= RATE_WINDOW_S
            {
                real -= r;
                self.rate_window.pop_front();
            }
        } else {
            self.rate_window.clear();
        }
        done
    }

    /// The holds of one single step ([`SINGLE_STEP_S`]).
    pub(super) fn single_step_holds(&self) -> usize {
        (SINGLE_STEP_S / self.sim.cfg.hold_s).round().max(1.0) as usize
    }
}
