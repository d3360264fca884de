//! The learned value function `V(t, x; β)`: a Seq2seq chain of sine networks (one per
//! sub-interval of `[0, T]`, each anchored on the previous one's value at its start), its
//! asset format, and a dedicated f32 inference kernel. Training lives in `train`
//! (native only).

mod arch;
pub mod asset;
mod kernel;
pub mod network;
pub mod quality;
pub mod target_batch;
#[cfg(not(target_arch = "wasm32"))]
pub mod train;

pub use arch::{ArchError, OutputForm, ValueArch};
pub use asset::{AssetError, AssetMeta, Provenance, VALUE_SCHEMA};
pub use kernel::NetF32;

use crate::gait::Library;
use crate::reach::{TARGET_RADIUS, TARGET_WEIGHTS, ValueFunction, ValueQuery};
use target_batch::TargetCache;

/// A trained value function ready for queries (plain f32 kernel over the trained weights).
#[derive(Clone, Debug)]
pub struct LearnedValue {
    meta: AssetMeta,
    nets: Vec<NetF32>,
    target: TargetCache,
}

/// Value, time derivative and state gradient at one point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValueGrad {
    /// `V(t, x; β)`.
    pub value: f64,
    /// `∂V/∂t`.
    pub dv_dt: f64,
    /// `∇ₓV`.
    pub dv_dx: [f64; 4],
}

/// Why [`LearnedValue::checked_value`] gave no value.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum QueryError {
    /// The state is non-finite or outside the box the networks were trained on.
    #[error(
        "the state {x:?} is outside the value function's domain [{lo:?}, {hi:?}] (the box it was trained on); query a finite state inside it"
    )]
    OutsideDomain {
        /// The queried state `(q1, q2, dq1, dq2)` (rad, rad/s).
        x: [f64; 4],
        /// Lower corner of the training box (rad, rad/s).
        lo: [f64; 4],
        /// Upper corner of the training box (rad, rad/s).
        hi: [f64; 4],
    },
    /// β lies outside the gait range the networks were trained for.
    #[error("β = {beta} is outside the value function's gait range [{lo}, {hi}]")]
    BetaOutOfRange {
        /// The queried β (rad).
        beta: f64,
        /// Smallest trained β (rad).
        lo: f64,
        /// Largest trained β (rad).
        hi: f64,
    },
    /// `t` lies outside `[0, T]`.
    #[error("t = {t} is outside [0, {horizon}]")]
    TimeOutOfRange {
        /// The queried time (s).
        t: f64,
        /// The horizon `T` (s).
        horizon: f64,
    },
    /// The networks gave a NaN or infinite value.
    #[error("the network gave a non-finite value at this query")]
    NonFinite,
}

/// The shipped asset (see `assets/value.json` for how it was made).
pub const EMBEDDED_VALUE_JSON: &str = include_str!("../../../assets/value.json");
/// The shipped weights (`assets/value.bin`, burnpack bytes of the network chain).
pub const EMBEDDED_VALUE_BIN: &[u8] = include_bytes!("../../../assets/value.bin");

impl LearnedValue {
    /// The value function shipped in `assets/value.{json,bin}`.
    pub fn embedded() -> Result<Self, AssetError> {
        Self::from_bytes(EMBEDDED_VALUE_JSON, EMBEDDED_VALUE_BIN)
    }

    /// From an asset's metadata (`value.json` text) and weights (`value.bin`, burnpack
    /// bytes of the network chain), with the embedded gait library as target.
    pub fn from_bytes(meta_json: &str, weights: &[u8]) -> Result<Self, AssetError> {
        let lib = Library::embedded().map_err(AssetError::Library)?;
        Self::from_bytes_with_library(meta_json, weights, lib)
    }

    /// Like [`from_bytes`](Self::from_bytes) with a given gait library (it must span the
    /// β range the networks were trained for).
    pub fn from_bytes_with_library(
        meta_json: &str,
        weights: &[u8],
        lib: Library,
    ) -> Result<Self, AssetError> {
        let meta = AssetMeta::parse(meta_json)?;
        let (lo, hi) = lib.range();
        let (alo, ahi) = meta.arch.beta_range;
        if (lo - alo).abs() > 1e-9 || (hi - ahi).abs() > 1e-9 {
            return Err(AssetError::Mismatch(format!(
                "networks were trained for beta in [{alo}, {ahi}], the gait library spans [{lo}, {hi}]"
            )));
        }
        meta.verify_weights(weights)?;
        let nets = asset::nets_from_record(&meta.arch, weights)?;
        Ok(Self {
            meta,
            nets,
            target: TargetCache::new(lib, TARGET_WEIGHTS, TARGET_RADIUS),
        })
    }

    /// From `value.json` and the `value.bin` beside it (same stem); `path` may name either.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn from_path(path: &std::path::Path) -> Result<Self, AssetError> {
        let lib = Library::embedded().map_err(AssetError::Library)?;
        Self::from_path_with_library(path, lib)
    }

    /// Like [`from_path`](Self::from_path) with a given gait library (another walker's).
    #[cfg(not(target_arch = "wasm32"))]
    pub fn from_path_with_library(
        path: &std::path::Path,
        lib: Library,
    ) -> Result<Self, AssetError> {
        let json = path.with_extension("json");
        let bin = path.with_extension("bin");
        let read_err = |p: &std::path::Path, e: std::io::Error| {
            AssetError::Io(format!("{}: {e}", p.display()))
        };
        let meta = std::fs::read_to_string(&json).map_err(|e| read_err(&json, e))?;
        let weights = std::fs::read(&bin).map_err(|e| read_err(&bin, e))?;
        Self::from_bytes_with_library(&meta, &weights, lib)
    }

    /// The asset's metadata (`value.json`).
    pub fn meta(&self) -> &AssetMeta {
        &self.meta
    }

    /// The network chain's architecture.
    pub fn arch(&self) -> &ValueArch {
        &self.meta.arch
    }

    /// The exact target `l(x; β)` the chain is anchored on.
    pub fn target(&self) -> &TargetCache {
        &self.target
    }

    /// `V(t, x; β)` for a query a user typed: an error, never a number, when the state is
    /// outside the training box, β outside the gait range or `t` outside `[0, T]`.
    pub fn checked_value(&self, t: f64, x: &[f64; 4], beta: f64) -> Result<f64, QueryError> {
        let arch = &self.meta.arch;
        if !arch.in_domain(x) {
            return Err(QueryError::OutsideDomain {
                x: *x,
                lo: arch.domain_lo,
                hi: arch.domain_hi,
            });
        }
        let (lo, hi) = arch.beta_range;
        if !(lo..=hi).contains(&beta) {
            return Err(QueryError::BetaOutOfRange { beta, lo, hi });
        }
        if !(0.0..=arch.horizon).contains(&t) {
            return Err(QueryError::TimeOutOfRange {
                t,
                horizon: arch.horizon,
            });
        }
        self.try_value(t, x, beta).ok_or(QueryError::NonFinite)
    }

    /// `V(t, x; β)`; `None` when β is outside the library range or the value is not
    /// finite (a non-finite state): never NaN.
    pub fn try_value(&self, t: f64, x: &[f64; 4], beta: f64) -> Option<f64> {
        let v = self.raw_value(t, x, beta)?;
        v.is_finite().then_some(v)
    }

    fn raw_value(&self, t: f64, x: &[f64; 4], beta: f64) -> Option<f64> {
        let k = self.meta.arch.interval_of(t);
        Some(self.chain(x, beta, k)?.value(t))
    }

    /// The chain at `(x, β)` with the anchors of sub-intervals `0..=k` computed: every
    /// later `V(t)` with `t` in those sub-intervals costs one network pass. `None` when β
    /// is outside the library range.
    fn chain(&self, x: &[f64; 4], beta: f64, k: usize) -> Option<Chain<'_>> {
        let arch = &self.meta.arch;
        let l = self.target.value(x, beta).ok()?;
        let k = k.min(self.nets.len().saturating_sub(1));
        // anchors[j] = V(t_j) = l + Σ_{i<j} c_i(t_{i+1}) NN_i(t_{i+1}), summed in order.
        let mut anchors = Vec::with_capacity(k + 1);
        anchors.push(l);
        let mut v = l;
        for j in 0..k {
            let tj = arch.interval_start(j + 1);
            let y = self.nets[j].forward(&arch.normalise(j, tj, x, beta));
            v += arch.coeff(j, tj).0 * y as f64;
            anchors.push(v);
        }
        Some(Chain {
            value: self,
            x: *x,
            beta,
            anchors,
        })
    }

    /// `V(t, x; β)` as it was computed before the query caches: `l` by the gradient's walk
    /// over the orbit samples, every anchor afresh, the portable kernel. Kept as the
    /// reference the benches measure [`try_value`](Self::try_value) against (equal to
    /// 1e-12, tested).
    pub fn value_reference(&self, t: f64, x: &[f64; 4], beta: f64) -> Option<f64> {
        let (l, _) = self.target.value_grad(x, beta).ok()?;
        let arch = &self.meta.arch;
        let k = arch.interval_of(t);
        let mut v = l;
        for j in 0..k {
            let tj = arch.interval_start(j + 1);
            let y = self.nets[j].forward_portable(&arch.normalise(j, tj, x, beta));
            v += arch.coeff(j, tj).0 * y as f64;
        }
        let t = t.clamp(0.0, arch.horizon);
        let y = self.nets[k].forward_portable(&arch.normalise(k, t, x, beta));
        Some(v + arch.coeff(k, t).0 * y as f64).filter(|v| v.is_finite())
    }

    /// `V`, `∂V/∂t` and `∇ₓV` at one point (exact derivatives of the chain, f32 inside);
    /// `None` when β is outside the library range or the value is not finite.
    pub fn grad(&self, t: f64, x: &[f64; 4], beta: f64) -> Option<ValueGrad> {
        let g = self.raw_grad(t, x, beta)?;
        g.value.is_finite().then_some(g)
    }

    fn raw_grad(&self, t: f64, x: &[f64; 4], beta: f64) -> Option<ValueGrad> {
        let (l, gl) = self.target.value_grad(x, beta).ok()?;
        let arch = &self.meta.arch;
        let (st, sx) = arch.input_scales();
        let k = arch.interval_of(t);
        let (mut v, mut g) = (l, gl);
        for j in 0..k {
            let tj = arch.interval_start(j + 1);
            let (y, dz) = self.nets[j].forward_grad(&arch.normalise(j, tj, x, beta));
            let c = arch.coeff(j, tj).0;
            v += c * y as f64;
            for i in 0..4 {
                g[i] += c * dz[1 + i] as f64 * sx[i];
            }
        }
        let t = t.clamp(0.0, arch.horizon);
        let (y, dz) = self.nets[k].forward_grad(&arch.normalise(k, t, x, beta));
        let (c, dc) = arch.coeff(k, t);
        for i in 0..4 {
            g[i] += c * dz[1 + i] as f64 * sx[i];
        }
        Some(ValueGrad {
            value: v + c * y as f64,
            dv_dt: dc * y as f64 + c * dz[0] as f64 * st,
            dv_dx: g,
        })
    }

    /// Smallest `t ∈ [0, T]` with `V(t, x; β) ≤ 0` (bisection on the non-increasing `V`,
    /// [`crate::reach::first_time_inside`]), `None` if `V(T) > 0` or β is out of range.
    /// `tol` is the time resolution (s).
    pub fn time_to_reach(&self, x: &[f64; 4], beta: f64, tol: f64) -> Option<f64> {
        ValueFunction::value_and_time_to_reach(self, x, beta, tol).1
    }
}

/// A fixed set of queries over the whole gait range, near the orbits and away from them,
/// at times in every sub-interval and at its ends: the probe whose values native builds
/// and the web page must give bit for bit (`tests/data/value_probe.json`, checked by
/// `cargo test` and by the browser end-to-end test).
pub fn probe_queries(lib: &Library) -> Vec<ValueQuery> {
    let (lo, hi) = lib.range();
    let mut queries = Vec::new();
    for g in 0..12 {
        let beta = lo + (hi - lo) * g as f64 / 11.0;
        let Ok(gait) = lib.gait(beta) else { continue };
        let n = gait.orbit.len();
        for k in 0..4 {
            let s = gait.orbit[(k * n / 4 + g) % n.max(1)];
            let spread = [0.0, 0.03, 0.2, 0.6][k];
            let sign = if (g + k) % 2 == 0 { 1.0 } else { -1.0 };
            let x = [
                s[0] + sign * 0.5 * spread,
                s[1] - 0.7 * spread,
                s[2] + sign * spread,
                s[3] - 2.0 * spread,
            ];
            for t in [0.0, 0.07, 0.125, 0.2, 0.33, 0.5] {
                queries.push(ValueQuery { t, x, beta });
            }
        }
    }
    queries
}

/// [`probe_queries`]' values as the bits of each f64 in hex (JSON numbers would round).
pub fn probe_bits(value: &dyn ValueFunction, lib: &Library) -> Vec<String> {
    probe_queries(lib)
        .iter()
        .map(|q| format!("{:016x}", value.value(q.t, &q.x, q.beta).to_bits()))
        .collect()
}

/// The learned chain at one `(x, β)` with its anchors cached ([`LearnedValue::chain`]).
struct Chain<'a> {
    value: &'a LearnedValue,
    x: [f64; 4],
    beta: f64,
    /// `V(t_j)` for the computed sub-intervals `j`.
    anchors: Vec<f64>,
}

impl Chain<'_> {
    /// `V(t)`: the anchor of `t`'s sub-interval plus that network's term (the same sums in
    /// the same order as a fresh evaluation, so the same bits). `t` must lie in a computed
    /// sub-interval; later ones read the last computed anchor's network (never happens
    /// for chains built to `interval_of(t)` or to the end).
    fn value(&self, t: f64) -> f64 {
        let arch = &self.value.meta.arch;
        let k = arch.interval_of(t).min(self.anchors.len() - 1);
        // At the end of its sub-interval (bit for bit) `V(t)` is the next anchor: the same
        // network, input and coefficient the chain summed there (a bisection's midpoints
        // often land on `t_k`).
        if let Some(&next) = self.anchors.get(k + 1)
            && t.to_bits() == arch.interval_start(k + 1).to_bits()
        {
            return next;
        }
        let t = t.clamp(0.0, arch.horizon);
        let y = self.value.nets[k].forward(&arch.normalise(k, t, &self.x, self.beta));
        self.anchors[k] + arch.coeff(k, t).0 * y as f64
    }
}

impl ValueFunction for LearnedValue {
    fn horizon(&self) -> f64 {
        self.meta.arch.horizon
    }

    fn beta_range(&self) -> (f64, f64) {
        self.meta.arch.beta_range
    }

    /// Out-of-range β gives `+∞` (never inside a BRT).
    fn values(&self, queries: &[ValueQuery]) -> Vec<f64> {
        queries
            .iter()
            .map(|q| self.value(q.t, &q.x, q.beta))
            .collect()
    }

    fn value(&self, t: f64, x: &[f64; 4], beta: f64) -> f64 {
        self.try_value(t, x, beta).unwrap_or(f64::INFINITY)
    }

    /// One chain per call: `l` and the anchors once, then one network pass per bisection
    /// step (the same values as fresh evaluations); `T` where `V(T)` is not inside.
    fn time_to_reach(&self, x: &[f64; 4], beta: f64, tol_s: f64) -> f64 {
        self.value_and_time_to_reach(x, beta, tol_s)
            .1
            .unwrap_or(self.meta.arch.horizon)
    }

    /// One chain for both: `V(T)` from its last network, then the bisection on it.
    fn value_and_time_to_reach(&self, x: &[f64; 4], beta: f64, tol_s: f64) -> (f64, Option<f64>) {
        let horizon = self.meta.arch.horizon;
        let Some(chain) = self.chain(x, beta, usize::MAX) else {
            return (f64::INFINITY, None);
        };
        let v = chain.value(horizon);
        if !v.is_finite() {
            return (f64::INFINITY, None);
        }
        // The bisection asks for `V(T)` first: that is `v`.
        let at = |t: f64| {
            if t.to_bits() == horizon.to_bits() {
                v
            } else {
                chain.value(t)
            }
        };
        let ttr = (v <= 0.0).then(|| crate::reach::first_time_inside(at, horizon, tol_s));
        (v, ttr)
    }
}
