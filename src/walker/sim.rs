//! Event-located simulation of the hybrid walker: zero-order-hold torque, RK4 flow, the
//! foot strike located on the RK4 arc and applied inside the hold, pushes, named falls.
//!
//! Integrator: classical RK4 with `substeps` steps per hold (default one step of 1 ms). Its
//! global error over a 0.4 s stance is below 1e-9 rad against a 64-substep reference
//! (test `rk4_matches_a_fine_reference`). The impact instant is found by Illinois false
//! position on `τ ↦ 2 q1 + q2` of the RK4 step of length `τ` from the last accepted state,
//! to `|2 q1 + q2| <= 1e-10`; the rest of the hold continues from the post-impact state
//! under the same held torque.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::impact::{IMPACT_Q1_THRESHOLD, guard, guard_rate};
use super::model::{AccelAt, AccelSplit, Params, State};
use super::trig::F2;

/// Settings of the simulator (SI units).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Zero-order-hold period of the torque (s).
    pub hold_s: f64,
    /// RK4 steps per hold.
    pub substeps: usize,
    /// A hip lower than this is a fall (m).
    pub hip_min_height_m: f64,
    /// A step lasting longer than this is a fall (s).
    pub max_step_s: f64,
    /// A state whose Euclidean norm exceeds this is a fall.
    pub state_bound: f64,
    /// Event location tolerance on `|2 q1 + q2|`.
    pub event_tol: f64,
}

impl SimConfig {
    /// The length of one RK4 step (s): the hold over its substeps (at least one). The fast
    /// path of [`flow_from`] and its general loop both step by this, which is what makes
    /// them the same bits.
    #[inline(always)]
    pub fn step_s(&self) -> f64 {
        self.hold_s / self.substeps.max(1) as f64
    }
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            hold_s: crate::paper::HOLD_S,
            substeps: 1,
            hip_min_height_m: 0.5,
            max_step_s: 1.2,
            state_bound: 50.0,
            event_tol: 1e-10,
        }
    }
}

/// Why the walker is considered fallen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fall {
    /// A state component became NaN or infinite.
    NonFinite,
    /// The hip fell below [`SimConfig::hip_min_height_m`].
    HipTooLow,
    /// `q1` passed the impact threshold with the swing foot already under the ground, so
    /// no foot strike can happen any more.
    SwingFootBelowGround,
    /// The current step lasted longer than [`SimConfig::max_step_s`].
    StepTooLong,
    /// The state's Euclidean norm exceeded [`SimConfig::state_bound`].
    StateOutOfBounds,
}

impl Fall {
    /// Stable snake_case key of the fall (as serialised).
    pub fn name(self) -> &'static str {
        match self {
            Fall::NonFinite => "non_finite",
            Fall::HipTooLow => "hip_too_low",
            Fall::SwingFootBelowGround => "swing_foot_below_ground",
            Fall::StepTooLong => "step_too_long",
            Fall::StateOutOfBounds => "state_out_of_bounds",
        }
    }
}

impl Fall {
    /// What happened, for people (the app's overlay); [`Fall::name`] is the stable key.
    pub fn describe(self) -> &'static str {
        match self {
            Fall::NonFinite => "the simulation diverged",
            Fall::HipTooLow => "the hip dropped too low",
            Fall::SwingFootBelowGround => "the swing foot went into the ground",
            Fall::StepTooLong => "a step took too long (the walker stalled)",
            Fall::StateOutOfBounds => "the state left the simulated range",
        }
    }
}

impl std::fmt::Display for Fall {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A foot strike during a simulation.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct ImpactEvent {
    /// Absolute time of the strike (s).
    pub t: f64,
    /// State just before the strike `(q1, q2, dq1, dq2)` (rad, rad/s).
    pub pre: [f64; 4],
    /// State just after the strike and leg swap `(q1, q2, dq1, dq2)` (rad, rad/s).
    pub post: [f64; 4],
    /// Ground impulse on the striking foot (N s).
    pub impulse: [f64; 2],
}

/// What happened during one call to [`flow`].
#[derive(Clone, Debug, Default)]
pub struct FlowOutcome {
    /// Offsets into the interval and the impacts there.
    pub impacts: Vec<(f64, super::impact::Impact, State)>,
    /// The fall that stopped the flow, if any.
    pub fall: Option<Fall>,
    /// Time actually flowed (less than asked when a fall stopped it).
    pub flowed_s: f64,
}

/// One classical RK4 step of the continuous dynamics under the held torque `u`.
#[inline]
pub fn rk4(params: &Params, x: &State, u: f64, h: f64) -> State {
    rk4_from(params, x, &params.accel_split(x), u, h)
}

/// [`rk4`] with its first stage from `a`, the dynamics terms at `x` that a caller (π0, a
/// batch of predictions from one state) already has: the same bits as `rk4`, one dynamics
/// evaluation fewer. `a` must be `params.accel_split(x)`; [`flow_from`] takes an
/// [`AccelAt`], which checks that. Always inlined, like [`flow_from`] and [`check_fall`]:
/// with a plain `#[inline]`, the walker bench's binary kept this function and
/// [`check_fall`] out of line, each call passing its state through memory; inlined, its
/// closed loop under π0 ran 1.16× faster (the same bits; see `reports/bench_history.md`).
#[inline(always)]
pub fn rk4_from(params: &Params, x: &State, a: &AccelSplit, u: f64, h: f64) -> State {
    // In lanes: each stage's angles `(q1, q2)` and rates `(dq1, dq2)` are one register
    // each, from the state through the stage's `sin_cos` and dynamics terms to the next
    // stage, with each component's operations those of the 4-vector form
    // `k2 = f(x + k1 h/2, u)`, ..., `x + (k1 + 2 k2 + 2 k3 + k4) h/6` in the same order (the
    // same bits; test `rk4_in_lanes_is_the_vector_form_bit_for_bit`). The position part of
    // each `k` is the stage's rates.
    let (pos, vel) = (F2::new(x[0], x[1]), F2::new(x[2], x[3]));
    let u2 = F2::splat(u);
    let (half, full) = (F2::splat(0.5 * h), F2::splat(h));
    let (drift, input) = a.lanes();
    let k1 = drift + input * u2;
    let v2 = vel + k1 * half;
    let k2 = stage_rates(params, pos + vel * half, v2, u2);
    let v3 = vel + k2 * half;
    let k3 = stage_rates(params, pos + v2 * half, v3, u2);
    let v4 = vel + k3 * full;
    let k4 = stage_rates(params, pos + v3 * full, v4, u2);
    let (two, sixth) = (F2::splat(2.0), F2::splat(h / 6.0));
    let q = pos + (vel + v2 * two + v3 * two + v4) * sixth;
    let dq = vel + (k1 + k2 * two + k3 * two + k4) * sixth;
    State::new(q.lo(), q.hi(), dq.lo(), dq.hi())
}

/// The rates' derivative `ddq = drift + input u` of an RK4 stage at angles `q`, rates `dq`.
/// A function, not a closure in [`rk4_from`]: the closure (capturing `params` and `u`) made
/// the bare closed loop under π0 10 % slower in a scratch bench, the same bits.
#[inline(always)]
fn stage_rates(params: &Params, q: F2, dq: F2, u: F2) -> F2 {
    let (drift, input) = params.accel_lanes(q, dq);
    drift + input * u
}

/// Checks the fall conditions at `x` after `t_in_step` seconds of the current step.
#[inline(always)]
pub fn check_fall(params: &Params, cfg: &SimConfig, x: &State, t_in_step: f64) -> Option<Fall> {
    if !x.iter().all(|v| v.is_finite()) {
        return Some(Fall::NonFinite);
    }
    if x.norm_squared() > cfg.state_bound * cfg.state_bound {
        return Some(Fall::StateOutOfBounds);
    }
    // cos q1 >= 1 - q1²/2: the cosine is only needed when that bound is not enough (and
    // sits in a function of its own, which the optimiser cannot hoist above the bound:
    // inline, `llvm.cos` is speculatable and was called at every hold).
    let hip_ratio = cfg.hip_min_height_m / params.leg_length_m;
    if 1.0 - 0.5 * x[0] * x[0] < hip_ratio && cos_below(x[0], hip_ratio) {
        return Some(Fall::HipTooLow);
    }
    if x[0] < IMPACT_Q1_THRESHOLD && guard(x) < 0.0 && swing_foot_below_ground(params, x) {
        return Some(Fall::SwingFootBelowGround);
    }
    if t_in_step > cfg.max_step_s {
        return Some(Fall::StepTooLong);
    }
    None
}

/// `params.swing_foot_height(q1, q2) < 0` where the guard `g = 2 q1 + q2` is negative,
/// mostly without its two libm cosines (7 % of the NMPC baseline's profile). The height is
/// `l (cos q1 - cos(q1 + q2)) = 2 l sin(g / 2) sin(q2 / 2)`; with `-6 < g < -1e-4` the
/// first sine is negative, and with `1e-4 < |q2| < 6` the second has the sign of `q2`,
/// both at least `sin(5e-5)` in size. The height is then at least `5e-9 l` in size, far
/// beyond the rounding of the cosines' difference (below `2e-14` with `|q1| < 100`), so
/// its computed sign is the one decided here: below ground exactly when `q2 > 0`.
/// Elsewhere (near the surface, near a leg's alignment, a leg length that is not a
/// normal positive number) the height is computed. Tested against the computed height.
#[inline]
pub fn swing_foot_below_ground(params: &Params, x: &State) -> bool {
    let (g, q2) = (guard(x), x[1]);
    let decided = params.leg_length_m >= f64::MIN_POSITIVE
        && x[0].abs() < 100.0
        && g < -1e-4
        && g > -6.0
        && q2.abs() > 1e-4
        && q2.abs() < 6.0;
    if decided {
        return q2 > 0.0;
    }
    height_below(params, x[0], x[1])
}

/// `cos q < ratio`, out of line (see [`check_fall`]).
#[cold]
#[inline(never)]
fn cos_below(q: f64, ratio: f64) -> bool {
    q.cos() < ratio
}

/// `params.swing_foot_height(q1, q2) < 0`, out of line so that its cosines are not hoisted
/// above the cases [`swing_foot_below_ground`] decides without them.
#[cold]
#[inline(never)]
fn height_below(params: &Params, q1: f64, q2: f64) -> bool {
    params.swing_foot_height(q1, q2) < 0.0
}

/// Locates the foot strike on the RK4 arc from `x0` (guard > 0) over `(0, h]`, where the
/// full step ends with guard <= 0. Returns the offset and the state there.
fn locate_impact(
    params: &Params,
    x0: &State,
    a0: &AccelSplit,
    u: f64,
    h: f64,
    tol: f64,
) -> (f64, State) {
    let (mut a, mut fa) = (0.0, guard(x0));
    let x_end = rk4_from(params, x0, a0, u, h);
    let (mut b, mut fb) = (h, guard(&x_end));
    let mut best = (h, x_end);
    if fb.abs() <= tol {
        return best;
    }
    let mut side = 0i8;
    for _ in 0..100 {
        let c = (a * fb - b * fa) / (fb - fa);
        let xc = rk4_from(params, x0, a0, u, c);
        let fc = guard(&xc);
        best = (c, xc);
        if fc.abs() <= tol || (b - a) < 1e-15 {
            break;
        }
        if fc * fb > 0.0 {
            b = c;
            fb = fc;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            a = c;
            fa = fc;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
    }
    best
}

/// Flows the hybrid system from `x` for `duration` seconds under the held torque `u`,
/// applying foot strikes where they occur. `t_in_step` is the time since the last strike
/// and is advanced in place; `x` is updated in place.
pub fn flow(
    params: &Params,
    cfg: &SimConfig,
    x: &mut State,
    t_in_step: &mut f64,
    u: f64,
    duration: f64,
) -> FlowOutcome {
    flow_from(params, cfg, x, t_in_step, u, duration, None)
}

/// [`flow`], with the dynamics terms at the start state when the caller has them (π0
/// computed them for its torque; predictions of several torques from one state share
/// them). `start` is used only if it belongs to `*x` ([`AccelAt::at`]); the result is the
/// same bits as [`flow`]'s either way.
///
/// Always inlined, as a fast path for the closed loop's usual hold: one whole RK4 step
/// (`duration` equal to the step, one substep a hold) without a foot strike in it is taken
/// here, with the same operations as the general loop's first and only iteration. Any
/// other interval, and a step that crosses the guard, goes to `flow_general`, out of
/// line, which recomputes that step (the same bits) and locates the strike. Keeping the
/// loop, the event location and the impact map out of the caller's body took the closed
/// loop under π0 from 114 to 100 ns a hold in a scratch bench (`reports/bench_history.md`).
#[inline(always)]
pub fn flow_from(
    params: &Params,
    cfg: &SimConfig,
    x: &mut State,
    t_in_step: &mut f64,
    u: f64,
    duration: f64,
    start: Option<&AccelAt>,
) -> FlowOutcome {
    let h = cfg.step_s();
    // `h.min(duration) == h` and the loop's `remaining > 1e-15` test, as in the general
    // loop's first iteration; `remaining` is then `duration - h == 0`, which ends it.
    if duration == h && duration > 1e-15 {
        let a = start
            .and_then(|s| s.at(x))
            .copied()
            .unwrap_or_else(|| params.accel_split(x));
        // `duration` is `h` (equal and nonzero, so the same bits), and the caller's
        // constant where it has one, which lets RK4's `h / 6` be hoisted out of its loop.
        let next = rk4_from(params, x, &a, u, duration);
        if !(guard(x) > 0.0 && guard(&next) <= 0.0) {
            *x = next;
            *t_in_step += duration;
            return FlowOutcome {
                impacts: Vec::new(),
                fall: check_fall(params, cfg, x, *t_in_step),
                flowed_s: duration,
            };
        }
    }
    flow_general(params, cfg, x, t_in_step, u, duration, start)
}

/// [`flow_from`]'s general case: any interval, in steps of the hold's substep (the last
/// one shortened to fit), strikes located and applied where the guard is crossed.
#[inline(never)]
fn flow_general(
    params: &Params,
    cfg: &SimConfig,
    x: &mut State,
    t_in_step: &mut f64,
    u: f64,
    duration: f64,
    start: Option<&AccelAt>,
) -> FlowOutcome {
    let mut first = start.and_then(|s| s.at(x)).copied();
    let mut out = FlowOutcome::default();
    let h_nominal = cfg.step_s();
    let mut remaining = duration;
    let mut elapsed = 0.0;
    while remaining > 1e-15 {
        let h = h_nominal.min(remaining);
        let a = first.take().unwrap_or_else(|| params.accel_split(x));
        let next = rk4_from(params, x, &a, u, h);
        let g0 = guard(x);
        let g1 = guard(&next);
        let mut advanced = h;
        if g0 > 0.0 && g1 <= 0.0 {
            let (tau, x_hit) = locate_impact(params, x, &a, u, h, cfg.event_tol);
            if x_hit[0] < IMPACT_Q1_THRESHOLD && guard_rate(&x_hit) < 0.0 {
                let imp = params.impact(&x_hit);
                out.impacts.push((elapsed + tau, imp, x_hit));
                *x = imp.post;
                *t_in_step = 0.0;
                advanced = tau;
            } else {
                *x = next;
                *t_in_step += h;
            }
        } else {
            *x = next;
            *t_in_step += h;
        }
        elapsed += advanced;
        remaining -= advanced;
        if let Some(f) = check_fall(params, cfg, x, *t_in_step) {
            out.fall = Some(f);
            break;
        }
    }
    out.flowed_s = elapsed;
    out
}

/// A simulation in progress: the state, the clock, the step count and whether it fell.
#[derive(Clone, Debug)]
pub struct Sim {
    /// Physical parameters of the walker.
    pub params: Params,
    /// Simulator settings.
    pub cfg: SimConfig,
    /// Current state `(q1, q2, dq1, dq2)` (rad, rad/s).
    pub x: State,
    /// Absolute time (s).
    pub t: f64,
    /// Time since the last foot strike (s).
    pub t_in_step: f64,
    /// Foot strikes so far.
    pub steps: usize,
    /// The fall that ended the run, if any; once set, the simulation no longer advances.
    pub fall: Option<Fall>,
    /// The dynamics terms at the state the last [`Sim::new`], [`Sim::advance`] or push
    /// left, computed there at once: the controller's next observation reads them
    /// ([`Sim::accel`]) and the next [`Sim::advance`] starts RK4 from them, so they are
    /// never wasted but at the very end of a run. Both use them only while `x` is still
    /// that state ([`AccelAt::at`]), so writing `x` directly is safe. (A lazily filled
    /// `Cell` did the same work with more bookkeeping a hold.)
    accel: AccelAt,
}

impl Sim {
    /// Starts at `x0` at time 0 with no steps taken; `fall` is set at once if `x0` is already a fall.
    pub fn new(params: Params, cfg: SimConfig, x0: State) -> Self {
        let fall = check_fall(&params, &cfg, &x0, 0.0);
        Self {
            params,
            cfg,
            x: x0,
            t: 0.0,
            t_in_step: 0.0,
            steps: 0,
            fall,
            accel: params.accel_at(&x0),
        }
    }

    /// The dynamics terms `ddq = drift + input u` at the current state: π0 reads them
    /// through [`crate::control::Observation`], and the next [`Sim::advance`] starts RK4
    /// from them. Computed once per state by the simulator; computed here only where `x`
    /// was written directly since.
    #[inline(always)]
    pub fn accel(&self) -> AccelSplit {
        match self.accel.at(&self.x) {
            Some(a) => *a,
            None => self.params.accel_split(&self.x),
        }
    }

    /// Advances by `duration` under the held torque `u`. Returns the strikes on the way.
    #[inline(always)]
    pub fn advance(&mut self, u: f64, duration: f64) -> Vec<ImpactEvent> {
        if self.fall.is_some() {
            return Vec::new();
        }
        let out = flow_from(
            &self.params,
            &self.cfg,
            &mut self.x,
            &mut self.t_in_step,
            u,
            duration,
            Some(&self.accel),
        );
        self.accel = self.params.accel_at(&self.x);
        let events = if out.impacts.is_empty() {
            Vec::new()
        } else {
            out.impacts
                .iter()
                .map(|(dt, imp, pre)| ImpactEvent {
                    t: self.t + dt,
                    pre: (*pre).into(),
                    post: imp.post.into(),
                    impulse: imp.impulse_ns.into(),
                })
                .collect::<Vec<_>>()
        };
        self.steps += events.len();
        self.t += out.flowed_s;
        self.fall = out.fall;
        events
    }

    /// Applies an instantaneous velocity jump `(Δdq1, Δdq2)` (a push).
    pub fn apply_velocity_jump(&mut self, ddq: Vector2<f64>) {
        if self.fall.is_some() {
            return;
        }
        self.x[2] += ddq[0];
        self.x[3] += ddq[1];
        self.accel = self.params.accel_at(&self.x);
        self.fall = check_fall(&self.params, &self.cfg, &self.x, self.t_in_step);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A number's bits, every NaN as one value (its sign and payload are not defined across
    /// instruction orders).
    fn bit(c: &f64) -> u64 {
        if c.is_nan() { u64::MAX } else { c.to_bits() }
    }

    /// Uniform numbers in [-1, 1) from an xorshift generator seeded with `seed`.
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    /// What a flow did, as bits: the state, the time into the step, the strikes (offset,
    /// post-impact state, pre-impact state), the fall and the time flowed. A NaN counts as
    /// one value: its sign and payload are not defined across instruction orders.
    fn bits(x: &State, t: f64, out: &FlowOutcome) -> Vec<u64> {
        let mut v: Vec<u64> = x.iter().map(bit).collect();
        v.push(bit(&t));
        for (dt, imp, pre) in &out.impacts {
            v.push(bit(dt));
            v.extend(imp.post.iter().chain(pre.iter()).map(bit));
        }
        v.push(out.fall.map_or(99, |f| f as u64));
        v.push(bit(&out.flowed_s));
        v
    }

    /// The dynamics terms and RK4 step as they were written before the lanes (4-vectors,
    /// scalar arithmetic, the two-lane `sin_cos` pair): the oracle that the lane-wise forms
    /// must equal bit for bit.
    fn accel_vector_form(p: &Params, x: &State) -> AccelSplit {
        let ((s2, c2), (s1, c1)) = super::super::trig::sin_cos_pair(x[1], x[0]);
        let (l, ml, mh, g) = (p.leg_length_m, p.leg_mass_kg, p.hip_mass_kg, p.gravity);
        let s12 = s1 * c2 + c1 * s2;
        let (dq1, dq2) = (x[2], x[3]);
        let l2 = l * l;
        let d11 = l2 * (mh + 1.5 * ml - ml * c2);
        let d12 = ml * l2 * (0.25 - 0.5 * c2);
        let d22 = ml * l2 * 0.25;
        let det = d11 * d22 - d12 * d12;
        let rhs1 = -(ml * l2 * s2 * (dq1 * dq2 + 0.5 * dq2 * dq2))
            + g * l * ((mh + 1.5 * ml) * s1 - 0.5 * ml * s12);
        let rhs2 = 0.5 * ml * l2 * s2 * dq1 * dq1 - 0.5 * ml * g * l * s12;
        let inv = 1.0 / det;
        AccelSplit {
            drift: Vector2::new(
                (d22 * rhs1 - d12 * rhs2) * inv,
                (-d12 * rhs1 + d11 * rhs2) * inv,
            ),
            input: Vector2::new(-d12 * inv, d11 * inv),
        }
    }

    fn rk4_vector_form(p: &Params, x: &State, u: f64, h: f64) -> State {
        let f = |x: &State| accel_vector_form(p, x).derivative(x, u);
        let k1 = f(x);
        let k2 = f(&(x + k1 * (0.5 * h)));
        let k3 = f(&(x + k2 * (0.5 * h)));
        let k4 = f(&(x + k3 * h));
        x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
    }

    /// The lane-wise dynamics terms and RK4 step against their 4-vector form, over the
    /// walker's range, angles past π/4 (the scalar `sin_cos` fallback in one lane or both),
    /// large, zero, subnormal and non-finite components, other parameters, and step
    /// lengths from a hold down to an event location's sliver: the same bits (a NaN counts
    /// as one value).
    #[test]
    fn rk4_in_lanes_is_the_vector_form_bit_for_bit() {
        let b = |v: &[f64]| -> Vec<u64> { v.iter().map(bit).collect() };
        let split = |a: &AccelSplit| b(&[a.drift[0], a.drift[1], a.input[0], a.input[1]]);
        let mut unit = uniform(0x2545_f491_4f6c_dd1d);
        let special = [
            0.0,
            -0.0,
            1e-310,
            -1e-310,
            1e300,
            f64::NAN,
            f64::INFINITY,
            0.785,
            0.786,
        ];
        let mut cases = 0;
        for i in 0..20_000 {
            let scale = [0.3, 1.0, 3.0, 40.0][i % 4];
            let mut x = State::new(
                scale * unit(),
                2.0 * scale * unit(),
                10.0 * unit(),
                20.0 * unit(),
            );
            if i % 50 == 7 {
                x[i % 4] = special[(i / 50) % special.len()];
            }
            let p = if i % 5 == 4 {
                Params {
                    leg_length_m: 0.8,
                    leg_mass_kg: 2.5,
                    hip_mass_kg: 10.0,
                    ..Params::default()
                }
            } else {
                Params::default()
            };
            let u = 4.0 * unit();
            let h = [1e-3, 5e-4, 1e-3 * unit().abs(), 3.7e-9][i % 4];
            assert_eq!(
                split(&p.accel_split(&x)),
                split(&accel_vector_form(&p, &x)),
                "{x:?}"
            );
            assert_eq!(
                split(&p.accel_split_reference(&x)),
                split(&accel_vector_form(&p, &x)),
                "{x:?}"
            );
            let lanes = rk4(&p, &x, u, h);
            assert_eq!(
                b(lanes.as_slice()),
                b(rk4_vector_form(&p, &x, u, h).as_slice()),
                "{x:?} u {u} h {h}"
            );
            cases += usize::from(lanes.iter().all(|v| v.is_finite()));
        }
        assert!(cases > 15_000, "{cases} finite steps");
    }

    /// The inlined fast path of `flow_from` (one whole step without a strike) against the
    /// general loop, over states that walk, strike inside the hold, fall, or are not
    /// finite, with and without the caller's dynamics terms: the same bits everywhere.
    #[test]
    fn fast_path_is_the_general_loop_bit_for_bit() {
        let p = Params::default();
        let cfg = SimConfig::default();
        let h = cfg.hold_s;
        let mut unit = uniform(0x9e37_79b9_7f4a_7c15);
        let mut states: Vec<State> = (0..4000)
            .map(|_| State::new(0.3 * unit(), 0.6 * unit(), 2.0 * unit(), 4.0 * unit()))
            .collect();
        // Just before a strike: the guard 2 q1 + q2 a little above zero, falling fast.
        for k in 0..200 {
            let q1 = -0.13 + 0.001 * (k % 20) as f64;
            let g = 1e-4 * (k / 20) as f64;
            states.push(State::new(q1, -2.0 * q1 + g, -0.9, 1.2));
        }
        states.push(State::new(f64::NAN, 0.0, 0.0, 0.0));
        states.push(State::new(0.0, 0.0, f64::INFINITY, 0.0));
        states.push(State::new(0.0, 0.0, 60.0, 0.0));
        // Two substeps a hold as well, the fast path's step then half the hold.
        let halves = SimConfig { substeps: 2, ..cfg };
        let other = p.accel_at(&State::new(0.01, 0.02, 0.03, 0.04));
        let (mut strikes, mut falls) = (0, 0);
        for (i, x0) in states.iter().enumerate() {
            let u = 4.0 * unit();
            let t0 = 0.3 * (unit() + 1.0);
            let at = p.accel_at(x0);
            // The caller's terms: none, the state's own, or another state's (ignored).
            let start = [None, Some(&at), Some(&other)][i % 3];
            let (cfg, h) = if i % 4 == 3 {
                (halves, 0.5 * h)
            } else {
                (cfg, h)
            };
            let (mut xa, mut ta) = (*x0, t0);
            let fast = flow_from(&p, &cfg, &mut xa, &mut ta, u, h, start);
            let (mut xb, mut tb) = (*x0, t0);
            let general = flow_general(&p, &cfg, &mut xb, &mut tb, u, h, start);
            assert_eq!(
                bits(&xa, ta, &fast),
                bits(&xb, tb, &general),
                "state {x0:?}"
            );
            strikes += usize::from(!fast.impacts.is_empty());
            falls += usize::from(fast.fall.is_some());
        }
        // Both branches of the fast path were taken.
        assert!(
            strikes >= 50 && falls >= 3,
            "{strikes} strikes, {falls} falls"
        );
    }

    /// The simulator's dynamics terms follow its state: after `new`, a hold and a push its
    /// stored terms belong to the state now (so the next observation and step reuse them),
    /// and equal a fresh evaluation bit for bit; after `x` is written directly they no
    /// longer match, `accel` computes fresh ones, and the next hold is the same bits as a
    /// flow from scratch.
    #[test]
    fn sim_terms_follow_the_state() {
        let p = Params::default();
        let cfg = SimConfig::default();
        let x0 = State::new(0.12, -0.25, -0.8, 0.4);
        let mut sim = Sim::new(p, cfg, x0);
        let split =
            |a: AccelSplit| [a.drift[0], a.drift[1], a.input[0], a.input[1]].map(f64::to_bits);
        let fresh = |x: &State| split(p.accel_split(x));
        let stored = |sim: &Sim| sim.accel.at(&sim.x).map(|a| split(*a));
        assert_eq!(stored(&sim), Some(fresh(&sim.x)));
        sim.advance(1.0, cfg.hold_s);
        assert_eq!(stored(&sim), Some(fresh(&sim.x)));
        sim.apply_velocity_jump(Vector2::new(0.1, -0.2));
        assert_eq!(stored(&sim), Some(fresh(&sim.x)));
        sim.x = State::new(0.05, -0.1, -0.7, 0.2);
        assert_eq!(stored(&sim), None);
        assert_eq!(split(sim.accel()), fresh(&sim.x));
        let (mut x, mut t) = (sim.x, sim.t_in_step);
        flow(&p, &cfg, &mut x, &mut t, -0.5, cfg.hold_s);
        sim.advance(-0.5, cfg.hold_s);
        assert_eq!((sim.x, sim.t_in_step), (x, t));
        assert_eq!(stored(&sim), Some(fresh(&sim.x)));
    }
}
