//! The paper's settings in one place: the evaluated gait, the value function's horizon,
//! the OSP control period, the simulator's hold and the test domain box. Defaults of the
//! library's config structs and of the CLI are taken from here (or from those structs).

/// The gait of the paper's evaluation (Section V) and the CLI's default β (rad).
pub const BETA: f64 = 0.13;
/// The gait a walker is evaluated at, from its gaits' β values (sorted): the paper's
/// [`BETA`] where their range holds it, else the middle gait (`None` without gaits).
pub fn evaluated_beta(betas: &[f64]) -> Option<f64> {
    let (lo, hi) = (*betas.first()?, *betas.last()?);
    Some(if (lo..=hi).contains(&BETA) {
        BETA
    } else {
        betas[betas.len() / 2]
    })
}

/// The success definition: the target must be entered by the post-impact state of this
/// foot strike (Section V).
pub const ENTRY_STRIKES: usize = 2;
/// The success definition: strikes π0 must then complete without a fall.
pub const CONFIRM_STRIKES: usize = 3;
/// Horizon `T` of the value function and of the grid solver (s).
pub const HORIZON_S: f64 = 0.5;
/// OSP control period: the torque is chosen every period and held in between (s).
pub const OSP_PERIOD_S: f64 = 0.005;
/// The simulator's zero-order hold of the torque (s).
pub const HOLD_S: f64 = 1e-3;
/// Lower corner of the test domain `(q1, q2, dq1, dq2)`: the extent of the evaluation's
/// test grid and the box calibration samples are drawn from.
pub const TEST_DOMAIN_LO: [f64; 4] = [-0.3, -1.0, -1.0, -2.5];
/// Upper corner of the test domain.
pub const TEST_DOMAIN_HI: [f64; 4] = [0.3, 1.0, 1.0, 2.5];
