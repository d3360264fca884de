//! Quality figures of any value function: (a) orbit samples of every library gait inside
//! the BRT, (b) the fraction of the paper's 6,600-state test grid inside the BRT of a gait.

use serde::{Deserialize, Serialize};

use crate::gait::Library;
use crate::reach::{ValueFunction, ValueQuery};
use crate::walker::Params;

/// The paper's test grid (6,600 states): `(q1, q2)` on a 13 × 24 grid over
/// `[-0.3, 0.3] × [-1, 1]` (the paper gives only the box and the count; this grid is the one
/// whose swing-foot filter leaves exactly 264 configurations, whether the filter is strict
/// or not), times the 5 × 5 grid of `(dq1, dq2)` over `[-1, 1] × [-2.5, 2.5]`, keeping
/// states whose swing foot is not below the ground.
pub fn paper_test_grid(params: &Params) -> Vec<[f64; 4]> {
    let lin = |a: f64, b: f64, n: usize, i: usize| a + (b - a) * i as f64 / (n - 1) as f64;
    let mut out = Vec::with_capacity(6600);
    for i in 0..13 {
        let q1 = lin(-0.3, 0.3, 13, i);
        for j in 0..24 {
            let q2 = lin(-1.0, 1.0, 24, j);
            if params.swing_foot_height(q1, q2) < 0.0 {
                continue;
            }
            for a in 0..5 {
                for b in 0..5 {
                    out.push([q1, q2, lin(-1.0, 1.0, 5, a), lin(-2.5, 2.5, 5, b)]);
                }
            }
        }
    }
    out
}

/// Figures (a) and (b).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Quality {
    /// Orbit samples of all library gaits, and how many have `V(T, x; β) ≤ 0`.
    pub orbit_samples: usize,
    /// Orbit samples with `V(T, x_i; β) ≤ 0`.
    pub orbit_inside: usize,
    /// Largest `V(T, x_i; β)` over those samples.
    pub orbit_max_value: f64,
    /// Test-grid states and the fraction inside the BRT of `test_beta`.
    pub grid_states: usize,
    /// Gait β of the test-grid figure (rad).
    pub test_beta: f64,
    /// Fraction of the test-grid states with `V(T, x; test_beta) ≤ 0`.
    pub grid_fraction_inside: f64,
    /// The same fraction for the target set alone (`l ≤ 0`), for scale.
    pub grid_fraction_in_target: f64,
}

/// Computes figures (a) and (b) of `vf` at its horizon, (b) for gait `test_beta`.
pub fn quality(vf: &dyn ValueFunction, lib: &Library, test_beta: f64) -> Quality {
    let horizon = vf.horizon();
    let mut queries = Vec::new();
    for g in lib.records() {
        for x in &g.orbit {
            queries.push(ValueQuery {
                t: horizon,
                x: [x[0], x[1], x[2], x[3]],
                beta: g.beta,
            });
        }
    }
    let v = vf.values(&queries);
    let orbit_inside = v.iter().filter(|&&v| v <= 0.0).count();
    let orbit_max_value = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let grid = paper_test_grid(&lib.params());
    let gq: Vec<ValueQuery> = grid
        .iter()
        .map(|x| ValueQuery {
            t: horizon,
            x: *x,
            beta: test_beta,
        })
        .collect();
    let gv = vf.values(&gq);
    let inside = gv.iter().filter(|&&v| v <= 0.0).count();
    let t0: Vec<ValueQuery> = gq.iter().map(|q| ValueQuery { t: 0.0, ..*q }).collect();
    let in_target = vf.values(&t0).iter().filter(|&&v| v <= 0.0).count();
    let n = grid.len().max(1) as f64;
    Quality {
        orbit_samples: queries.len(),
        orbit_inside,
        orbit_max_value,
        grid_states: grid.len(),
        test_beta,
        grid_fraction_inside: inside as f64 / n,
        grid_fraction_in_target: in_target as f64 / n,
    }
}
