//! The walker as a [`System`]: characteristics are the simulator's own RK4 flow under a
//! held torque, with foot strikes located and the impact map applied (remap on), or the
//! continuous flow alone (remap off, for comparison).

use super::solver::{Characteristic, System};
use crate::reach::TargetFamily;
use crate::reach::TargetIndex;
use crate::walker::{Params, SimConfig, State, flow, rk4};

/// How the switching surface is treated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Remap {
    /// Impacts applied along the characteristics: `V(x⁻) = V(Δ(x⁻))` exactly at the strike,
    /// the value read at the post-impact end point by multilinear interpolation.
    Characteristic,
    /// Continuous dynamics only: no impact, no fall checks (the plain HJ PDE).
    Off,
}

impl Remap {
    /// Stable name of the remap, as written into grid files.
    pub fn name(self) -> &'static str {
        match self {
            Remap::Characteristic => "characteristic-multilinear",
            Remap::Off => "off",
        }
    }
}

/// The compass-gait walker and the target of one gait.
#[derive(Clone, Debug)]
pub struct WalkerSystem {
    params: Params,
    cfg: SimConfig,
    target: TargetIndex,
    weights: [f64; 4],
    controls: Vec<f64>,
    hold_s: f64,
    remap: Remap,
    /// Control segments per DP step: the actions are every sequence of `segments`
    /// controls, each held for `Δ / segments` (1: one control held over the step).
    segments: usize,
}

impl WalkerSystem {
    /// `hold_s` is the RK4 step inside a DP step; `controls` the torques (N m).
    pub fn new(
        family: &TargetFamily,
        beta: f64,
        controls: Vec<f64>,
        hold_s: f64,
        remap: Remap,
    ) -> Result<Self, crate::gait::LibraryError> {
        let lib = family.library();
        let mut cfg = lib.sim_config();
        cfg.hold_s = hold_s;
        cfg.substeps = 1;
        // The time since the last strike is unknown on a grid: no step-duration fall.
        cfg.max_step_s = f64::INFINITY;
        Ok(Self {
            params: lib.params(),
            cfg,
            target: TargetIndex::new(&family.at(beta)?, family.weights, family.radius),
            weights: family.weights,
            controls,
            hold_s,
            remap,
            segments: 1,
        })
    }

    /// Lets the control switch `segments - 1` times inside each DP step: the actions become
    /// all `m^segments` control sequences (memory and setup grow by the same factor).
    pub fn with_segments(mut self, segments: usize) -> Result<Self, super::GridError> {
        let m = self.controls.len().max(1);
        let actions = (0..segments).try_fold(1usize, |a, _| a.checked_mul(m));
        match actions {
            Some(a) if segments >= 1 && a <= 729 => {
                self.segments = segments;
                Ok(self)
            }
            _ => Err(super::GridError::Invalid(format!(
                "{segments} control segments per step give {m}^{segments} actions; use 1 to {} segments",
                (729f64.ln() / (m as f64).ln()).floor()
            ))),
        }
    }

    /// Control segments per DP step (see [`WalkerSystem::with_segments`]).
    pub fn segments(&self) -> usize {
        self.segments
    }

    /// The controls `{-u_max, 0, u_max}` at the model's torque limit.
    pub fn bang_zero_bang(params: &Params) -> Vec<f64> {
        let u = params.torque_limit_nm;
        vec![-u, 0.0, u]
    }

    /// How impacts are treated along the characteristics.
    pub fn remap(&self) -> Remap {
        self.remap
    }

    #[inline]
    fn weighted_norm(&self, a: &State, b: &State) -> f64 {
        (0..4)
            .map(|r| (self.weights[r] * (a[r] - b[r])).powi(2))
            .sum::<f64>()
            .sqrt()
    }
}

impl System<4> for WalkerSystem {
    fn controls(&self) -> &[f64] {
        &self.controls
    }

    fn target(&self, x: &[f64; 4]) -> f64 {
        self.target.value(x)
    }

    fn target_capped(&self, x: &[f64; 4], cap: f64) -> f64 {
        self.target.value_capped(x, cap)
    }

    fn characteristic(
        &self,
        x0: &[f64; 4],
        l0: f64,
        u: f64,
        dt: f64,
        cap: f64,
    ) -> Characteristic<4> {
        self.sequence_characteristic(x0, l0, &[u], dt, cap)
    }

    fn actions(&self) -> usize {
        self.controls.len().pow(self.segments as u32)
    }

    fn action_characteristic(
        &self,
        x0: &[f64; 4],
        l0: f64,
        a: usize,
        dt: f64,
        cap: f64,
    ) -> Characteristic<4> {
        // Action `a` in base m: its first digit is the first segment's control.
        let m = self.controls.len().max(1);
        let mut seq = [0.0f64; 8];
        let mut code = a;
        let k = self.segments.min(seq.len());
        for s in seq[..k].iter_mut().rev() {
            *s = self.controls.get(code % m).copied().unwrap_or(0.0);
            code /= m;
        }
        self.sequence_characteristic(x0, l0, &seq[..k], dt, cap)
    }
}

impl WalkerSystem {
    /// The characteristic under the control sequence `us`, each held for `dt / us.len()`.
    fn sequence_characteristic(
        &self,
        x0: &[f64; 4],
        l0: f64,
        us: &[f64],
        dt: f64,
        cap: f64,
    ) -> Characteristic<4> {
        let seg = dt / us.len().max(1) as f64;
        let steps = ((seg / self.hold_s).round() as usize).max(1);
        let h = seg / steps as f64;
        let mut x = State::from(*x0);
        let mut last_l = l0;
        let mut l_min = last_l.min(cap);
        // `l` is 1-Lipschitz in the weighted norm, so while the path length since the last
        // exact evaluation is below `last_l - l_min`, `l` cannot go below `l_min`: skipping
        // those evaluations changes nothing.
        let mut path = 0.0;
        let mut t_in_step = 0.0;
        for &u in us {
            for _ in 0..steps {
                let prev = x;
                let jumped = match self.remap {
                    Remap::Characteristic => {
                        let out = flow(&self.params, &self.cfg, &mut x, &mut t_in_step, u, h);
                        // The pre-impact states are on the path too.
                        for (_, _, pre) in &out.impacts {
                            l_min = l_min.min(
                                self.target
                                    .value_capped(&[pre[0], pre[1], pre[2], pre[3]], cap),
                            );
                        }
                        if out.fall.is_some() {
                            return Characteristic { end: None, l_min };
                        }
                        !out.impacts.is_empty()
                    }
                    Remap::Off => {
                        x = rk4(&self.params, &x, u, h);
                        if !x.iter().all(|v| v.is_finite()) {
                            return Characteristic { end: None, l_min };
                        }
                        false
                    }
                };
                path = if jumped {
                    f64::INFINITY
                } else {
                    path + self.weighted_norm(&x, &prev)
                };
                if path >= last_l - l_min {
                    last_l = self.target.value_capped(&[x[0], x[1], x[2], x[3]], cap);
                    l_min = l_min.min(last_l);
                    path = 0.0;
                }
            }
        }
        Characteristic {
            end: Some([x[0], x[1], x[2], x[3]]),
            l_min,
        }
    }
}
