//! Native training of the Seq2seq value chain: an explicit loop (sample → loss → one
//! backward → Adam step) per sub-interval, time curriculum, atomic resumable checkpoints
//! (weights, optimiser state, seeded RNG state, schedule position) and a JSONL loss log.
//! The same code runs on every burn backend ([`Backend`]); checkpoints are burnpack
//! records, so a run started on one backend resumes on another.

mod backend;
mod checkpoint;
mod config;
mod error;
mod export;
pub mod losses;
pub mod supervised;
pub mod witness;

pub use backend::{Backend, BackendError};
pub use checkpoint::{MissingOptimiser, checkpoint_dir, load_finished};
pub use config::{ConfigError, TrainConfig};
pub use error::TrainError;
pub use export::{Exported, export_run};
pub use losses::{Batch, LossTerms, LossWeights, Samples, build_batch, draw_samples, loss_terms};
pub use supervised::{GridSupervision, SupRows};
pub use witness::{BOUNDS_SCHEMA, BoundTrace, BoundsFile, Miss, WitRows, WitnessBounds};

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use rand::SeedableRng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

/// Results of this module.
pub type Result<T, E = TrainError> = std::result::Result<T, E>;

use super::asset::chain_from_record;
use super::network::{ChainModule, SineNet};
use super::{OutputForm, ValueArch};
use crate::gait::Library;
use crate::reach::learned::target_batch::TargetCache;
use crate::reach::{TARGET_RADIUS, TARGET_WEIGHTS};
use crate::walker::Params;
use checkpoint::atomic_write;

/// The plain device of this build's default backend ([`Backend::build_default`]: `flex`, or
/// burn's ndarray with the `ndarray` cargo feature); a CPU backend, so it always opens.
pub fn base_device() -> Device {
    Backend::build_default()
        .device()
        .unwrap_or_else(|_| Device::flex())
}

/// The name of [`Backend::build_default`].
pub fn backend_name() -> &'static str {
    Backend::build_default().name()
}

/// Where a run stands: saved in `checkpoint/state.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainState {
    /// The run's training configuration.
    pub config: TrainConfig,
    /// The network architecture being trained.
    pub arch: ValueArch,
    /// Current sub-interval (== intervals when finished).
    pub interval: usize,
    /// Iterations done in the current sub-interval.
    pub iteration: u64,
    /// Iterations done in all.
    pub total_iterations: u64,
    /// Wall time spent training in all (s).
    pub wall_s: f64,
    /// Wall time spent in the current sub-interval.
    #[serde(default)]
    pub interval_wall_s: f64,
    /// The sampler's random number generator, so a resumed run draws the same batches.
    pub rng: Pcg64,
    /// Last logged losses.
    pub last_losses: [f64; 4],
    /// Last supervised loss (0 without supervision).
    #[serde(default)]
    pub last_sup: f64,
    /// Last witness-hinge and anchor losses (0 without them).
    #[serde(default)]
    pub last_wit: f64,
    /// Last anchor loss (0 without it).
    #[serde(default)]
    pub last_anchor: f64,
    /// Last miss-hinge loss (0 without miss rows).
    #[serde(default)]
    pub last_miss: f64,
    /// The backends that trained this run, in order (one entry per change of backend);
    /// empty in checkpoints written before backends were recorded.
    #[serde(default)]
    pub backends: Vec<Backend>,
}

impl TrainState {
    /// Whether every sub-interval has been trained.
    pub fn finished(&self) -> bool {
        self.interval >= self.arch.intervals
    }
}

/// What the progress callback sees.
#[derive(Clone, Debug)]
pub struct Progress {
    /// Current sub-interval.
    pub interval: usize,
    /// Number of sub-intervals.
    pub intervals: usize,
    /// Iterations done in the current sub-interval.
    pub iteration: u64,
    /// Iterations planned per sub-interval.
    pub iterations: u64,
    /// Iterations done in all.
    pub total_iterations: u64,
    /// Iterations planned in all.
    pub total_planned: u64,
    /// Loss terms h1–h4 of the last step.
    pub losses: [f64; 4],
    /// Supervised loss (0 without supervision).
    pub sup: f64,
    /// Witness-hinge and anchor losses (0 without them).
    pub wit: f64,
    /// Anchor loss (0 without it).
    pub anchor: f64,
    /// Training throughput (sample rows per second).
    pub samples_per_s: f64,
    /// Wall time spent training in all (s).
    pub wall_s: f64,
}

/// How a call to `train` ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TrainOutcome {
    /// Every sub-interval is trained.
    Finished,
    /// Stopped by the stop flag or the wall-time limit; resumable.
    Stopped,
}

/// A training run: the frozen and current networks, the optimiser, the sampler and checkpointing.
pub struct Trainer {
    /// Where the run stands (saved with every checkpoint).
    pub state: TrainState,
    /// The resumed run's Adam started afresh (its checkpoint had no optimiser state).
    pub fresh_optimiser: bool,
    frozen: Vec<SineNet>,
    current: SineNet,
    optim: ModuleOptimizer,
    target: TargetCache,
    sup: Option<GridSupervision>,
    wit: Option<WitnessBounds>,
    /// The `init` value's networks (plain device), one per sub-interval; empty without it.
    init_nets: Vec<SineNet>,
    params: Params,
    backend: Backend,
    /// The backend's plain device (frozen networks, anchors) and its autodiff device.
    plain: Device,
    device: Device,
    out: PathBuf,
}

fn load_supervision(cfg: &TrainConfig, arch: &ValueArch) -> Result<Option<GridSupervision>> {
    if cfg.supervised.is_empty() {
        return Ok(None);
    }
    let s = GridSupervision::load(
        &cfg.supervised,
        arch,
        cfg.sup_near_below,
        cfg.sup_near_fraction,
    )?
    .with_weights(&cfg.sup_weights)?;
    Ok(Some(s))
}

fn load_witness(cfg: &TrainConfig, arch: &ValueArch) -> Result<Option<WitnessBounds>> {
    if cfg.witness_bounds.is_empty() {
        return Ok(None);
    }
    let w = WitnessBounds::load(&cfg.witness_bounds, arch)?;
    log::info!(
        "witness hinge: {} traces, {} start states, {} misses",
        w.traces(),
        w.starts(),
        w.misses()
    );
    Ok(Some(w))
}

/// The networks of the `init` value (`value.json` with `value.bin` beside it), checked
/// against the run's architecture, on `device`.
fn load_init(cfg: &TrainConfig, arch: &ValueArch, device: &Device) -> Result<Vec<SineNet>> {
    let Some(meta_path) = &cfg.init else {
        return Ok(Vec::new());
    };
    let meta_path = Path::new(meta_path);
    let text = std::fs::read_to_string(meta_path).map_err(TrainError::io("reading", meta_path))?;
    let meta = super::asset::AssetMeta::parse(&text)?;
    if &meta.arch != arch {
        return Err(TrainError::InitMismatch {
            path: meta_path.to_path_buf(),
            init: Box::new(meta.arch),
            run: Box::new(arch.clone()),
        });
    }
    let bin = meta_path.with_extension("bin");
    let weights = std::fs::read(&bin).map_err(TrainError::io("reading", &bin))?;
    // The same integrity check as every other asset load: the bin value.json hashes.
    meta.verify_weights(&weights)?;
    let nets = chain_from_record(arch, &weights)?.nets;
    Ok(nets.into_iter().map(|n| n.to_device(device)).collect())
}

/// Sub-interval `k`'s starting network on the autodiff `device`: the `init` value's (held on
/// that device's plain side), or a fresh one.
fn start_net(cfg: &TrainConfig, init: &[SineNet], k: usize, device: &Device) -> SineNet {
    match init.get(k) {
        // `train` enables autodiff with gradient tracking (a plain `to_device` would not).
        Some(n) => n.clone().set_require_grad(true).train(),
        None => new_net(cfg, k, device),
    }
}

fn new_net(cfg: &TrainConfig, k: usize, device: &Device) -> SineNet {
    SineNet::init(
        cfg.width,
        cfg.layers,
        cfg.w0,
        cfg.seed.wrapping_add(k as u64 * 7919),
        device,
    )
}

impl Trainer {
    /// A fresh run writing into `out`, on this build's default backend.
    pub fn new(cfg: TrainConfig, config_text: &str, out: &Path, lib: Library) -> Result<Self> {
        Self::new_on(cfg, config_text, out, lib, Backend::build_default())
    }

    /// A fresh run writing into `out`, trained on `backend`.
    pub fn new_on(
        cfg: TrainConfig,
        config_text: &str,
        out: &Path,
        lib: Library,
        backend: Backend,
    ) -> Result<Self> {
        cfg.validate()?;
        // Before anything is written: an unusable backend leaves no half-made run behind.
        let plain = backend.device()?;
        std::fs::create_dir_all(out).map_err(TrainError::io("creating", out))?;
        atomic_write(&out.join("config.toml"), config_text.as_bytes())?;
        let device = plain.clone().autodiff();
        let arch = cfg.arch(lib.range());
        let init_nets = load_init(&cfg, &arch, &plain)?;
        // Fine-tuning the later sub-intervals only: the first `keep_intervals` networks are
        // the init's, frozen as they are.
        let keep = cfg.keep_intervals.min(init_nets.len());
        let frozen: Vec<SineNet> = init_nets[..keep].to_vec();
        let current = start_net(&cfg, &init_nets, keep, &device);
        let state = TrainState {
            rng: Pcg64::seed_from_u64(cfg.seed ^ 0x005e_ed0f_7a11),
            config: cfg,
            arch,
            interval: keep,
            iteration: 0,
            total_iterations: 0,
            wall_s: 0.0,
            interval_wall_s: 0.0,
            last_losses: [0.0; 4],
            last_sup: 0.0,
            last_wit: 0.0,
            last_anchor: 0.0,
            last_miss: 0.0,
            backends: vec![backend],
        };
        let sup = load_supervision(&state.config, &state.arch)?;
        let wit = load_witness(&state.config, &state.arch)?;
        let _ = std::fs::remove_file(out.join("losses.jsonl"));
        Ok(Self {
            state,
            fresh_optimiser: false,
            frozen,
            current,
            optim: AdamConfig::new().init(),
            params: lib.params(),
            target: TargetCache::new(lib, TARGET_WEIGHTS, TARGET_RADIUS),
            sup,
            wit,
            init_nets,
            backend,
            plain,
            device,
            out: out.to_path_buf(),
        })
    }

    /// The backend this trainer runs on.
    pub fn backend(&self) -> Backend {
        self.backend
    }

    /// The backend and, for a GPU, the adapter it opened (for logs and reports).
    pub fn backend_description(&self) -> String {
        self.backend.describe(&self.plain)
    }

    /// The chain so far (frozen networks and the current one) on the plain device.
    pub fn chain(&self) -> ChainModule {
        let mut nets: Vec<SineNet> = self.frozen.clone();
        if !self.state.finished() {
            nets.push(self.current.valid());
        }
        ChainModule { nets }
    }

    fn weights(&self, boundary_only: bool) -> LossWeights {
        let c = &self.state.config;
        LossWeights {
            h1: c.lambda_h1,
            h2: c.lambda_h2,
            h3: c.lambda_h3,
            h4: c.lambda_h4,
            torque_max: c.torque_max,
            lower: c.lambda_lower,
            lower_bound: -TARGET_RADIUS,
            sup: c.lambda_sup,
            wit: c.lambda_wit,
            anchor: c.lambda_anchor,
            miss: c.lambda_miss,
            boundary_only,
        }
    }

    /// Progress through the current sub-interval in [0, 1] (iterations, or wall time).
    fn fraction(&self) -> f64 {
        let c = &self.state.config;
        let f = if c.interval_wall_s > 0.0 {
            self.state.interval_wall_s / c.interval_wall_s
        } else {
            self.state.iteration as f64 / c.iterations as f64
        };
        f.clamp(0.0, 1.0)
    }

    fn pretrain(&self) -> f64 {
        if self.state.arch.form == OutputForm::DeepReach {
            self.state.config.pretrain
        } else {
            0.0
        }
    }

    /// Sampled time span on the current sub-interval at its current progress.
    fn tau(&self) -> f64 {
        let c = &self.state.config;
        let dt = self.state.arch.interval_len();
        let start = self.pretrain();
        let p = (self.fraction() - start).max(0.0) / (1.0 - start);
        if c.curriculum <= 0.0 {
            dt
        } else {
            dt * (p / c.curriculum).clamp(0.05, 1.0)
        }
    }

    fn interval_done(&self) -> bool {
        let c = &self.state.config;
        if c.interval_wall_s > 0.0 {
            self.state.interval_wall_s >= c.interval_wall_s
        } else {
            self.state.iteration >= c.iterations
        }
    }

    fn lr(&self) -> f64 {
        let c = &self.state.config;
        let p = self.fraction();
        let f = c.lr_final + (1.0 - c.lr_final) * 0.5 * (1.0 + (std::f64::consts::PI * p).cos());
        c.lr * f
    }

    /// One training step on the current sub-interval; returns the loss terms.
    pub fn step(&mut self) -> [f64; 4] {
        let cfg = self.state.config.clone();
        let k = self.state.interval;
        let tau = self.tau();
        let boundary_only = self.fraction() < self.pretrain();
        let mut s = draw_samples(
            &mut self.state.rng,
            &self.state.arch,
            &self.params,
            k,
            tau,
            cfg.batch,
            cfg.reset_batch,
        );
        if let Some(sup) = &self.sup
            && !boundary_only
        {
            let t0 = self.state.arch.interval_start(k);
            let rows = sup.draw(
                &mut self.state.rng,
                &self.state.arch,
                &self.target,
                t0,
                tau,
                cfg.sup_batch,
            );
            s.push_supervised(rows);
        }
        if let Some(wit) = &self.wit
            && !boundary_only
        {
            let t0 = self.state.arch.interval_start(k);
            s.push_witness(wit.draw(&mut self.state.rng, t0, tau, cfg.wit_batch));
            if cfg.lambda_miss > 0.0 {
                s.push_misses(wit.draw_misses(&mut self.state.rng, t0, tau, cfg.miss_batch));
            }
        }
        let mut b = build_batch(
            &s,
            k,
            &self.state.arch,
            &self.target,
            &self.params,
            &self.frozen,
            &self.plain,
        );
        if cfg.lambda_anchor > 0.0
            && let Some(init) = self.init_nets.get(k)
        {
            let p = b.n_pde;
            let z =
                Tensor::<2>::from_data(TensorData::new(b.z[..p * 6].to_vec(), [p, 6]), &self.plain);
            b.y_init = init
                .forward(z, self.state.arch.w0)
                .into_data()
                .convert::<f32>()
                .try_to_vec::<f32>()
                .unwrap_or_default();
        }
        let w = self.weights(boundary_only);
        let terms = loss_terms(&self.current, &b, &self.state.arch, &w, &self.device);
        let vals = [&terms.h1, &terms.h2, &terms.h3, &terms.h4].map(|t| scalar(t.clone()));
        self.state.last_sup = scalar(terms.sup.clone());
        self.state.last_wit = scalar(terms.wit.clone());
        self.state.last_anchor = scalar(terms.anchor.clone());
        self.state.last_miss = scalar(terms.miss.clone());
        let grads = terms.total.backward();
        let grads = GradientsParams::from_grads(grads, &self.current);
        let lr = self.lr();
        self.current = self.optim.step(lr, self.current.clone(), grads);
        self.state.iteration += 1;
        self.state.total_iterations += 1;
        vals
    }

    /// Closes the current sub-interval: freeze its network, start the next.
    fn advance_interval(&mut self) {
        self.frozen.push(self.current.valid());
        self.state.interval += 1;
        self.state.iteration = 0;
        self.state.interval_wall_s = 0.0;
        if !self.state.finished() {
            self.current = start_net(
                &self.state.config,
                &self.init_nets,
                self.state.interval,
                &self.device,
            );
            self.optim = AdamConfig::new().init();
        }
    }

    fn log(&self, losses: [f64; 4], samples_per_s: f64) -> Result<()> {
        let line = serde_json::json!({
            "total_iter": self.state.total_iterations,
            "interval": self.state.interval,
            "iter": self.state.iteration,
            "h1": losses[0], "h2": losses[1], "h3": losses[2], "h4": losses[3],
            "sup": self.state.last_sup,
            "wit": self.state.last_wit,
            "anchor": self.state.last_anchor,
            "miss": self.state.last_miss,
            "lr": self.lr(),
            "tau": self.tau(),
            "samples_per_s": samples_per_s,
            "wall_s": self.state.wall_s,
            "backend": self.backend.name(),
        });
        let path = self.out.join("losses.jsonl");
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .and_then(|mut f| writeln!(f, "{line}"))
            .map_err(TrainError::io("appending to", &path))
    }

    /// Runs until the schedule is done, `stop` is set, or the wall limit is hit;
    /// checkpoints every `checkpoint_every` iterations and on exit.
    pub fn run(
        &mut self,
        stop: &AtomicBool,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<TrainOutcome> {
        let cfg = self.state.config.clone();
        let total_planned = cfg.planned_iterations();
        let mut last = Instant::now();
        let mut window = (Instant::now(), 0u64);
        let mut sps = 0.0;
        let sup_rows = if self.sup.is_some() { cfg.sup_batch } else { 0 };
        let wit_rows = if self.wit.is_some() { cfg.wit_batch } else { 0 };
        let wit_rows = wit_rows
            + if cfg.lambda_miss > 0.0 {
                cfg.miss_batch
            } else {
                0
            };
        let rows_per_iter = (cfg.batch + 2 * cfg.reset_batch + sup_rows + wit_rows) as f64;
        while !self.state.finished() {
            if self.interval_done() {
                // A checkpoint taken exactly at the end of a sub-interval.
                self.advance_interval();
                self.checkpoint()?;
                continue;
            }
            if stop.load(Ordering::SeqCst)
                || (cfg.max_wall_s > 0.0 && self.state.wall_s >= cfg.max_wall_s)
            {
                self.checkpoint()?;
                return Ok(TrainOutcome::Stopped);
            }
            let losses = self.step();
            let now = Instant::now();
            let dt = now.duration_since(last).as_secs_f64();
            self.state.wall_s += dt;
            self.state.interval_wall_s += dt;
            last = now;
            window.1 += 1;
            let el = now.duration_since(window.0).as_secs_f64();
            if el > 2.0 {
                sps = window.1 as f64 * rows_per_iter / el;
                window = (now, 0);
            }
            if losses.iter().any(|v| !v.is_finite()) {
                return Err(TrainError::NonFiniteLoss {
                    iteration: self.state.iteration,
                    interval: self.state.interval,
                    losses,
                });
            }
            self.state.last_losses = losses;
            let done = self.interval_done();
            if self.state.iteration.is_multiple_of(cfg.log_every) || done {
                self.log(losses, sps)?;
            }
            progress(&Progress {
                interval: self.state.interval,
                intervals: cfg.intervals,
                iteration: self.state.iteration,
                iterations: cfg.iterations,
                total_iterations: self.state.total_iterations,
                total_planned,
                losses,
                sup: self.state.last_sup,
                wit: self.state.last_wit,
                anchor: self.state.last_anchor,
                samples_per_s: sps,
                wall_s: self.state.wall_s,
            });
            if done {
                self.advance_interval();
                self.checkpoint()?;
            } else if self.state.iteration.is_multiple_of(cfg.checkpoint_every) {
                self.checkpoint()?;
            }
        }
        self.checkpoint()?;
        Ok(TrainOutcome::Finished)
    }

    /// Loss residuals of the finished chain on fresh samples (seeded apart from training),
    /// per sub-interval over its full time span: `h1_k0`, ..., and their means `h1`, ...
    pub fn residuals(&self, seed: u64) -> BTreeMap<String, f64> {
        evaluate_residuals(
            &self.frozen,
            &self.state.arch,
            &self.state.config,
            &self.target,
            &self.params,
            seed,
            &self.plain,
        )
    }
}

fn scalar(t: Tensor<1>) -> f64 {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .ok()
        .and_then(|v| v.first().copied())
        .map(f64::from)
        .unwrap_or(f64::NAN)
}

/// Loss residuals of a chain on fresh samples, on the plain `device` the nets are on.
pub fn evaluate_residuals(
    nets: &[SineNet],
    arch: &ValueArch,
    cfg: &TrainConfig,
    target: &TargetCache,
    params: &Params,
    seed: u64,
    device: &Device,
) -> BTreeMap<String, f64> {
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut out = BTreeMap::new();
    let names = ["h1", "h2", "h3", "h4"];
    let mut sums = [0.0; 4];
    let w = LossWeights {
        h1: 1.0,
        h2: 1.0,
        h3: 1.0,
        h4: 1.0,
        torque_max: cfg.torque_max,
        lower: 0.0,
        lower_bound: -TARGET_RADIUS,
        sup: 0.0,
        wit: 0.0,
        anchor: 0.0,
        miss: 0.0,
        boundary_only: false,
    };
    let n = nets.len().min(arch.intervals);
    for k in 0..n {
        let s = draw_samples(
            &mut rng,
            arch,
            params,
            k,
            arch.interval_len(),
            cfg.eval_samples,
            cfg.eval_samples / 4,
        );
        let b = build_batch(&s, k, arch, target, params, &nets[..k], device);
        let t = loss_terms(&nets[k], &b, arch, &w, device);
        let v = [t.h1, t.h2, t.h3, t.h4].map(scalar);
        for (i, name) in names.iter().enumerate() {
            out.insert(format!("{name}_k{k}"), v[i]);
            sums[i] += v[i] / n as f64;
        }
    }
    for (i, name) in names.iter().enumerate() {
        out.insert(name.to_string(), sums[i]);
    }
    out
}
