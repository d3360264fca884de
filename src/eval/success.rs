//! The success definition, identical for every controller.
//!
//! From `x0` at `t = 0` (a fresh step, `t_in_step = 0`, no strikes yet) the controller
//! runs under the simulator's 1 ms zero-order hold. **Entry**: the state is in the target
//! set `L(β) = {l(x; β) <= 0}` (exact [`TargetFamily`], `β` = the controller's
//! `active_beta()`, else the evaluated gait) at a hold instant before the second foot
//! strike, or just after strike 1 or strike 2 (post-impact state), without a fall before.
//! **Confirmation**: from the entry instant π0 of that same gait takes over and the walker
//! must complete `confirm_strikes` (3) more foot strikes without a fall. Success = entry
//! and confirmation. A state that already lies in `L` at `t = 0` enters at once.

use serde::Serialize;

use crate::control::{Controller, IoGains, IoLin, advance, command, step_hold};
use crate::gait::Library;
use crate::reach::TargetFamily;
use crate::walker::{Fall, Params, Sim, SimConfig, State};

/// Parameters of the success test.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SuccessSpec {
    /// Gait evaluated (the controller's active gait overrides it when it reports one).
    pub beta: f64,
    /// Entry must happen by the post-impact state of this strike.
    pub entry_strikes: usize,
    /// Strikes under π0 after entry that must complete without a fall.
    pub confirm_strikes: usize,
}

impl SuccessSpec {
    /// The paper's criterion: its β, entry by strike 2, 3 confirmation strikes.
    pub fn paper() -> Self {
        Self {
            beta: crate::paper::BETA,
            entry_strikes: crate::paper::ENTRY_STRIKES,
            confirm_strikes: crate::paper::CONFIRM_STRIKES,
        }
    }
}

/// Where a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EntryPhase {
    /// Fell before entering `L`.
    FellBeforeEntry,
    /// Completed the entry window without entering `L`.
    NoEntry,
    /// Entered, then fell under π0.
    FellAfterEntry,
    /// Entered and confirmed.
    Success,
}

/// The result of one initial state.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Outcome {
    /// Where the run ended.
    pub phase: EntryPhase,
    /// Entry time (s), strike count at entry and the gait entered.
    pub entry: Option<(f64, usize, f64)>,
    /// The fall, if the run fell.
    pub fall: Option<Fall>,
    /// Simulated time (s).
    pub sim_time: f64,
    /// `l(x; β)` at the last strike of the confirmation (<= 0: still in the target).
    pub final_l: Option<f64>,
    /// Foot strikes completed under π0 after the entry (the confirmation's progress).
    pub confirmed: usize,
}

impl Outcome {
    /// Whether the run entered `L` and was confirmed.
    pub fn success(&self) -> bool {
        self.phase == EntryPhase::Success
    }
}

/// `l(x; β) <= 0`, exactly, without the full nearest-sample search: only samples with
/// `w1 |q1 - q1_i| <= r` can be within the radius (brute force when the orbits are not
/// sorted in q1).
pub fn in_target(fam: &TargetFamily, x: &State, beta: f64) -> bool {
    let xa = [x[0], x[1], x[2], x[3]];
    let Ok(t) = fam.at(beta) else {
        return false;
    };
    if !fam.is_sorted() {
        return t.value(&xa) <= 0.0;
    }
    sorted_contains(fam, t.len(), |k| t.sample(k), &xa)
}

/// [`in_target`] for one run: the orbit samples of the gait last asked about, computed
/// once per gait (by [`crate::reach::Target::sample`], so the same bits), instead of
/// blending two library orbits at every sample each hold's test touches (that was 11 % of
/// the NMPC baseline's evaluation profile). The same answers as [`in_target`] (tested).
pub struct TargetProbe<'a> {
    fam: &'a TargetFamily,
    /// The bits of the β whose samples are held (none for a β outside the library).
    beta: Option<u64>,
    samples: Vec<[f64; 4]>,
}

impl<'a> TargetProbe<'a> {
    /// A probe of `fam` holding no gait's samples yet.
    pub fn new(fam: &'a TargetFamily) -> Self {
        Self {
            fam,
            beta: None,
            samples: Vec::new(),
        }
    }

    /// Whether `x` lies in `L(β)`.
    ///
    /// The window search needs the samples in decreasing `q1` only, not in orbit order: for
    /// a library whose orbits are not monotone in `q1` (the heavy-hip walker's) the probe
    /// holds them sorted so, instead of scanning every blended sample at every hold (which
    /// made that walker's evaluation and success search about 50 times slower).
    pub fn contains(&mut self, x: &State, beta: f64) -> bool {
        if self.beta != Some(beta.to_bits()) {
            self.beta = Some(beta.to_bits());
            self.samples.clear();
            if let Ok(t) = self.fam.at(beta) {
                self.samples.extend((0..t.len()).map(|k| t.sample(k)));
            }
            if !self.fam.is_sorted() {
                self.samples.sort_by(|a, b| b[0].total_cmp(&a[0]));
            }
        }
        let samples = &self.samples;
        sorted_contains(
            self.fam,
            samples.len(),
            |k| samples[k],
            &[x[0], x[1], x[2], x[3]],
        )
    }
}

/// The window search of [`in_target`] over `n` samples sorted by decreasing `q1`.
#[inline]
fn sorted_contains(
    fam: &TargetFamily,
    n: usize,
    sample: impl Fn(usize) -> [f64; 4],
    xa: &[f64; 4],
) -> bool {
    let (w, r) = (fam.weights, fam.radius);
    let r2 = r * r;
    // First sample with q1_k <= x[0] + r / w1 (q1 decreases with k).
    let q_hi = xa[0] + r / w[0];
    let (mut lo, mut hi) = (0usize, n);
    while lo < hi {
        let mid = (lo + hi) / 2;
        if sample(mid)[0] > q_hi {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    let q_lo = xa[0] - r / w[0];
    for k in lo..n {
        let s = sample(k);
        if s[0] < q_lo {
            break;
        }
        let d2: f64 = (0..4).map(|i| (w[i] * (xa[i] - s[i])).powi(2)).sum();
        if d2 <= r2 {
            return true;
        }
    }
    false
}

/// Runs the success test of `ctrl` from `x0`.
pub fn evaluate_state(
    params: Params,
    cfg: SimConfig,
    fam: &TargetFamily,
    gains: IoGains,
    spec: &SuccessSpec,
    ctrl: &mut dyn Controller,
    x0: &[f64; 4],
) -> Outcome {
    let mut sim = Sim::new(params, cfg, State::from(*x0));
    let hold = cfg.hold_s;
    let mut entry: Option<(f64, usize, f64)> = None;
    let mut target = TargetProbe::new(fam);
    while sim.fall.is_none() && entry.is_none() {
        let beta = ctrl.active_beta().unwrap_or(spec.beta);
        if sim.steps < spec.entry_strikes && target.contains(&sim.x, beta) {
            entry = Some((sim.t, sim.steps, beta));
            break;
        }
        if sim.steps >= spec.entry_strikes {
            break;
        }
        let u = command(&sim, ctrl);
        for strike in advance(&mut sim, u, hold) {
            strike.notify(ctrl);
            let beta = ctrl.active_beta().unwrap_or(spec.beta);
            if entry.is_none()
                && strike.step <= spec.entry_strikes
                && target.contains(&strike.post(), beta)
            {
                entry = Some((strike.event.t, strike.step, beta));
            }
        }
    }
    let Some((_, k_e, beta_e)) = entry else {
        let phase = if sim.fall.is_some() {
            EntryPhase::FellBeforeEntry
        } else {
            EntryPhase::NoEntry
        };
        return Outcome {
            phase,
            entry: None,
            fall: sim.fall,
            sim_time: sim.t,
            final_l: None,
            confirmed: 0,
        };
    };
    // A fall in the same hold after the entry instant still counts against the run.
    if sim.fall.is_some() {
        return Outcome {
            phase: EntryPhase::FellAfterEntry,
            entry,
            fall: sim.fall,
            sim_time: sim.t,
            final_l: None,
            confirmed: 0,
        };
    }
    let lib: &Library = fam.library();
    let vc = match lib.gait(beta_e) {
        Ok(g) => g.vc,
        Err(_) => {
            return Outcome {
                phase: EntryPhase::NoEntry,
                entry: None,
                fall: None,
                sim_time: sim.t,
                final_l: None,
                confirmed: 0,
            };
        }
    };
    let mut pi0 = IoLin::new(params, vc, gains);
    let from = sim.steps.max(k_e);
    let goal = from + spec.confirm_strikes;
    let mut last_post = None;
    while sim.fall.is_none() && sim.steps < goal {
        let (_, strikes) = step_hold(&mut sim, &mut pi0);
        if let Some(s) = strikes.last() {
            last_post = Some(s.event.post);
        }
    }
    Outcome {
        phase: if sim.fall.is_some() {
            EntryPhase::FellAfterEntry
        } else {
            EntryPhase::Success
        },
        entry,
        fall: sim.fall,
        sim_time: sim.t,
        final_l: last_post.and_then(|p| fam.value(&p, beta_e).ok()),
        confirmed: sim.steps.saturating_sub(from),
    }
}
