//! Checkpoints of a training run: the atomic `checkpoint/` directory (chain, Adam state,
//! run state), resuming from it, and reading a finished run for export.

use std::io::Write;
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::optim::AdamConfig;

use super::{
    Backend, Result, TrainError, TrainState, Trainer, load_init, load_supervision, load_witness,
};
use crate::gait::Library;
use crate::reach::learned::asset::{chain_from_record, chain_to_bytes};
use crate::reach::learned::network::ChainModule;
use crate::reach::learned::network::SineNet;
use crate::reach::learned::target_batch::TargetCache;
use crate::reach::{TARGET_RADIUS, TARGET_WEIGHTS};

/// What [`Trainer::resume_with`] does with a checkpoint that has no optimiser state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MissingOptimiser {
    /// An error ([`TrainError::MissingOptimiser`]): resuming would change the run.
    #[default]
    Refuse,
    /// Go on with a fresh Adam (zero moments); logged, and [`Trainer::fresh_optimiser`] set.
    Restart,
}

pub(super) fn atomic_write(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    let mut f = std::fs::File::create(&tmp).map_err(TrainError::io("creating", &tmp))?;
    f.write_all(bytes)
        .and_then(|()| f.sync_all())
        .map_err(TrainError::io("writing", &tmp))?;
    std::fs::rename(&tmp, path).map_err(TrainError::io("renaming to", path))?;
    Ok(())
}

impl Trainer {
    /// Continues the run whose checkpoint is in `dir` (same schedule, same RNG stream);
    /// refuses a checkpoint without optimiser state (see [`Trainer::resume_with`]).
    pub fn resume(dir: &Path, lib: Library) -> Result<Self> {
        Self::resume_with(dir, lib, MissingOptimiser::Refuse)
    }

    /// [`Trainer::resume`], with what to do when the checkpoint has no `optim.bin`.
    pub fn resume_with(dir: &Path, lib: Library, missing: MissingOptimiser) -> Result<Self> {
        Self::resume_on(dir, lib, missing, Backend::build_default())
    }

    /// [`Trainer::resume_with`] on `backend`, whichever backend wrote the checkpoint: the
    /// chain and Adam's state are burnpack records (plain f32 data, no device), loaded on the
    /// CPU and moved to the backend's device (Adam's moments follow their parameters at the
    /// next step).
    pub fn resume_on(
        dir: &Path,
        lib: Library,
        missing: MissingOptimiser,
        backend: Backend,
    ) -> Result<Self> {
        let plain = backend.device()?;
        let ck = checkpoint_dir(dir)?;
        let state_path = ck.join("state.json");
        let text =
            std::fs::read_to_string(&state_path).map_err(TrainError::io("reading", &state_path))?;
        let mut state: TrainState =
            serde_json::from_str(&text).map_err(TrainError::json("checkpoint state.json"))?;
        if state.backends.last() != Some(&backend) {
            state.backends.push(backend);
        }
        let (lo, hi) = lib.range();
        if (state.arch.beta_range.0 - lo).abs() > 1e-9
            || (state.arch.beta_range.1 - hi).abs() > 1e-9
        {
            return Err(TrainError::LibraryMismatch);
        }
        let chain_path = ck.join("chain.bin");
        let weights = std::fs::read(&chain_path).map_err(TrainError::io("reading", &chain_path))?;
        let n_nets = (state.interval + 1).min(state.arch.intervals);
        let mut arch_n = state.arch.clone();
        arch_n.intervals = n_nets;
        let chain = chain_from_record(&arch_n, &weights)?;
        let device = plain.clone().autodiff();
        let mut nets: Vec<SineNet> = chain
            .nets
            .into_iter()
            .map(|n| n.to_device(&plain))
            .collect();
        let (frozen, current) = if state.finished() {
            let cur = nets.pop().ok_or(TrainError::EmptyChain)?;
            nets.push(cur.clone());
            (nets, cur)
        } else {
            let cur = nets.pop().ok_or(TrainError::EmptyChain)?;
            (nets, cur)
        };
        // `train` enables autodiff with gradient tracking (a plain `to_device` would not).
        let current = current.set_require_grad(true).train();
        let mut optim = AdamConfig::new().init();
        let optim_path = ck.join("optim.bin");
        let mut fresh_optimiser = false;
        match std::fs::read(&optim_path) {
            Ok(bytes) => {
                optim = optim
                    .from_bytes(burn::tensor::Bytes::from_bytes_vec(bytes))
                    .map_err(|e| TrainError::Optimiser(format!("checkpoint optim.bin: {e:?}")))?;
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => match missing {
                MissingOptimiser::Refuse => {
                    return Err(TrainError::MissingOptimiser { checkpoint: ck });
                }
                MissingOptimiser::Restart => {
                    log::warn!(
                        "{} is missing: Adam restarts with zero moments (asked for)",
                        optim_path.display()
                    );
                    fresh_optimiser = true;
                }
            },
            Err(e) => return Err(TrainError::io("reading", &optim_path)(e)),
        }
        // Drop log lines written after the checkpoint.
        let log = dir.join("losses.jsonl");
        if let Ok(text) = std::fs::read_to_string(&log) {
            let keep: Vec<&str> = text
                .lines()
                .filter(|l| {
                    serde_json::from_str::<serde_json::Value>(l)
                        .ok()
                        .and_then(|v| v.get("total_iter").and_then(|i| i.as_u64()))
                        .is_some_and(|i| i <= state.total_iterations)
                })
                .collect();
            atomic_write(
                &log,
                (keep.join("\n") + if keep.is_empty() { "" } else { "\n" }).as_bytes(),
            )?;
        }
        let sup = load_supervision(&state.config, &state.arch)?;
        let wit = load_witness(&state.config, &state.arch)?;
        let init_nets = load_init(&state.config, &state.arch, &plain)?;
        Ok(Self {
            state,
            fresh_optimiser,
            frozen,
            current,
            optim,
            params: lib.params(),
            target: TargetCache::new(lib, TARGET_WEIGHTS, TARGET_RADIUS),
            sup,
            wit,
            init_nets,
            backend,
            plain,
            device,
            out: dir.to_path_buf(),
        })
    }

    /// Writes `checkpoint/` atomically (a complete temp directory, then renames).
    pub fn checkpoint(&self) -> Result<()> {
        let tmp = self.out.join("checkpoint.tmp");
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir_all(&tmp).map_err(TrainError::io("creating", &tmp))?;
        let write = |name: &str, bytes: &[u8]| {
            let path = tmp.join(name);
            std::fs::write(&path, bytes).map_err(TrainError::io("writing", &path))
        };
        write("chain.bin", &chain_to_bytes(self.chain())?)?;
        let ob = self
            .optim
            .into_bytes()
            .map_err(|e| TrainError::Optimiser(format!("{e:?}")))?;
        write("optim.bin", &ob)?;
        let state = serde_json::to_string_pretty(&self.state)
            .map_err(TrainError::json("checkpoint state.json"))?;
        write("state.json", state.as_bytes())?;
        let dst = self.out.join("checkpoint");
        let old = self.out.join("checkpoint.old");
        let _ = std::fs::remove_dir_all(&old);
        if dst.exists() {
            std::fs::rename(&dst, &old).map_err(TrainError::io("renaming", &dst))?;
        }
        std::fs::rename(&tmp, &dst).map_err(TrainError::io("renaming", &tmp))?;
        let _ = std::fs::remove_dir_all(&old);
        Ok(())
    }
}

/// The checkpoint directory of a run (falls back to the previous one if a rename was cut).
pub fn checkpoint_dir(run: &Path) -> Result<PathBuf> {
    for name in ["checkpoint", "checkpoint.old"] {
        let p = run.join(name);
        if p.join("state.json").exists() && p.join("chain.bin").exists() {
            return Ok(p);
        }
    }
    Err(TrainError::NoCheckpoint {
        run: run.to_path_buf(),
    })
}

/// State and chain of a finished run, for export.
pub fn load_finished(run: &Path) -> Result<(TrainState, ChainModule)> {
    let ck = checkpoint_dir(run)?;
    let state_path = ck.join("state.json");
    let text =
        std::fs::read_to_string(&state_path).map_err(TrainError::io("reading", &state_path))?;
    let state: TrainState =
        serde_json::from_str(&text).map_err(TrainError::json("checkpoint state.json"))?;
    if !state.finished() {
        return Err(TrainError::NotFinished {
            run: run.to_path_buf(),
            interval: state.interval + 1,
            intervals: state.arch.intervals,
            iteration: state.iteration,
        });
    }
    let chain_path = ck.join("chain.bin");
    let weights = std::fs::read(&chain_path).map_err(TrainError::io("reading", &chain_path))?;
    let chain = chain_from_record(&state.arch, &weights)?;
    Ok((state, chain))
}
