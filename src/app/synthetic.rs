//! A synthetic value function `V(t, x; β) = l(x; β) − c·t` built on the exact target: not a
//! reachability result, only a stand-in with the right interface and shape (non-increasing
//! in t, `V(0) = l`) for tests and for trying the panels before learned weights exist.

use std::sync::Arc;

use super::plugins::{ValueModel, ValueSource};
use crate::gait::Library;
use crate::reach::{TargetFamily, ValueFunction, ValueQuery};

/// The app's synthetic model: horizon (s) and rate of `V = l(x; β) − rate · t`.
pub const APP_SYNTHETIC: (f64, f64) = (0.5, 0.4);

/// The app's synthetic model on `library` (the embedded one), named `name`, with its
/// recipe ([`ValueSource::Synthetic`]) so the web page's slice worker builds it too.
pub fn app_synthetic_model(library: Library, name: &str) -> ValueModel {
    let (horizon_s, rate) = APP_SYNTHETIC;
    ValueModel::new(
        name,
        Arc::new(SyntheticValue::new(library, horizon_s, rate)),
    )
    .with_source(ValueSource::Synthetic(horizon_s, rate))
}

/// `V(t, x; β) = l(x; β) − rate · t` over horizon `T`.
#[derive(Clone, Debug)]
pub struct SyntheticValue {
    family: TargetFamily,
    /// Horizon `T` (s).
    pub horizon_s: f64,
    /// `c` (weighted units per second).
    pub rate: f64,
}

impl SyntheticValue {
    /// The synthetic value over `library`'s targets, with horizon `horizon_s` (s) and decrease rate `rate` (weighted units per second).
    pub fn new(library: Library, horizon_s: f64, rate: f64) -> Self {
        Self {
            family: TargetFamily::new(library),
            horizon_s,
            rate,
        }
    }
}

impl ValueFunction for SyntheticValue {
    fn horizon(&self) -> f64 {
        self.horizon_s
    }

    fn beta_range(&self) -> (f64, f64) {
        self.family.library().range()
    }

    fn values(&self, queries: &[ValueQuery]) -> Vec<f64> {
        queries
            .iter()
            .map(|q| {
                let l = self.family.value(&q.x, q.beta).unwrap_or(f64::INFINITY);
                l - self.rate * q.t.clamp(0.0, self.horizon_s)
            })
            .collect()
    }
}
