//! `gaitreach bounds`: replays the witnesses of reach audits (`gaitreach audit --out`)
//! into a bounds file for the trainer's witness hinge (`witness_bounds` in a config).

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::time::Instant;

use gaitreach::eval::witness::{Goal, Problem, trace};
use gaitreach::reach::TargetFamily;
use gaitreach::reach::learned::train::{BOUNDS_SCHEMA, BoundTrace, BoundsFile, Miss};
use rayon::prelude::*;

use super::audit::AuditFile;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Audit files (reach goal) whose witnesses are replayed.
    #[arg(required = true)]
    audits: Vec<PathBuf>,
    /// The bounds file to write (JSON).
    #[arg(long)]
    out: PathBuf,
    /// Replay each plan for this long (s); default: twice the audit's horizon, so every
    /// state up to the entry has a full horizon of path after it.
    #[arg(long)]
    duration: Option<f64>,
    /// Keep the state at every k-th hold (`l` is kept at every hold).
    #[arg(long, default_value_t = 5)]
    stride: usize,
    /// Gait library file (default: the walker's).
    #[arg(long)]
    gaits: Option<PathBuf>,
    #[command(flatten)]
    walker: super::walker::WalkerArg,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let started = Instant::now();
    check_args(&a)?;
    let walker = a.walker.open()?;
    let lib = walker.library(a.gaits.as_ref())?;
    let family = TargetFamily::new(lib.clone());
    let mut traces = Vec::new();
    let mut misses = Vec::new();
    let mut sources = Vec::new();
    let mut witnessed = HashSet::new();
    for path in &a.audits {
        let r = replay_audit(&a, &family, path)?;
        traces.extend(r.traces);
        misses.extend(r.misses);
        witnessed.extend(r.witnessed);
        sources.push(r.source);
    }
    let dropped = drop_witnessed_misses(&mut misses, &witnessed);
    if dropped > 0 {
        println!(
            "{dropped} misses dropped: another of these audits has a witness for the same state, or the same miss"
        );
    }
    if traces.is_empty() {
        return Err(super::usage(
            "no witnesses in these audits: nothing to write (run `gaitreach audit` with more --samples or --budget)",
        ));
    }
    let file = BoundsFile {
        schema: BOUNDS_SCHEMA,
        command: std::env::args().collect::<Vec<_>>().join(" "),
        commit: super::git_commit(),
        sources,
        traces,
        misses,
    };
    let text = serde_json::to_string(&file)?;
    std::fs::write(&a.out, text)
        .map_err(|e| super::usage(format!("cannot write {}: {e}", a.out.display())))?;
    println!(
        "wrote {} traces and {} misses to {} in {:.1} s",
        file.traces.len(),
        file.misses.len(),
        a.out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Refuses a zero stride and a non-positive duration.
fn check_args(a: &Args) -> anyhow::Result<()> {
    if a.stride == 0 {
        return Err(super::usage("--stride must be at least 1"));
    }
    if let Some(d) = a.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(super::usage(format!(
            "--duration must be positive, got {d}"
        )));
    }
    Ok(())
}

/// A state of one gait, by the bits of `(β, x)`: audits of the same seed draw the very same
/// floats, so equal bits are the same state.
type StateKey = (u64, [u64; 4]);

fn state_key(beta: f64, x: &[f64; 4]) -> StateKey {
    (beta.to_bits(), x.map(f64::to_bits))
}

/// Removes the misses that some audit witnessed (the union of the searches: a state is a
/// miss only if no audit found a plan from it), and keeps one miss per state (the first).
/// Returns how many it removed.
fn drop_witnessed_misses(misses: &mut Vec<Miss>, witnessed: &HashSet<StateKey>) -> usize {
    let before = misses.len();
    let mut seen = HashSet::new();
    misses.retain(|m| {
        let key = state_key(m.beta, &m.x);
        !witnessed.contains(&key) && seen.insert(key)
    });
    before - misses.len()
}

/// What one audit file adds to the bounds file.
struct Replayed {
    /// Its witnesses, replayed (those that still enter L within the horizon).
    traces: Vec<BoundTrace>,
    /// The states it found no witness for.
    misses: Vec<Miss>,
    /// The states it found a witness for.
    witnessed: Vec<StateKey>,
    /// The file and the command that made it.
    source: String,
}

/// Replays the witnesses of the reach audit at `path`; says how many it kept.
fn replay_audit(a: &Args, family: &TargetFamily, path: &Path) -> anyhow::Result<Replayed> {
    let f = super::audit::read_audit(path)?;
    if f.goal != "reach" {
        return Err(super::usage(format!(
            "{}: a {} audit; bounds come from reach audits (without --success)",
            path.display(),
            f.goal
        )));
    }
    let problem = Problem::new(family, f.beta, Goal::Reach { horizon: f.horizon })
        .map_err(|e| super::usage(format!("{}: β = {}: {e}", path.display(), f.beta)))?;
    let duration = a.duration.unwrap_or(2.0 * f.horizon);
    let mut replayed = replay_witnesses(a, &f, &problem, duration);
    // A replay must reproduce its witness: enter L within the horizon.
    let horizon_samples = |t: &BoundTrace| (f.horizon / t.hold_s).round() as usize;
    let before = replayed.len();
    replayed.retain(|t| t.l.iter().take(horizon_samples(t) + 1).any(|&v| v <= 1e-9));
    if replayed.len() < before {
        eprintln!(
            "{}: {} of {before} witnesses did not enter L when replayed (dropped; was the audit made with another gait library?)",
            path.display(),
            before - replayed.len()
        );
    }
    println!(
        "{}: β {}, {} witnesses of {} states replayed ({} s each)",
        path.display(),
        f.beta,
        replayed.len(),
        f.states.len(),
        duration
    );
    let misses = (0..f.states.len())
        .filter(|&i| !f.witnesses[i].found)
        .map(|i| Miss {
            beta: f.beta,
            x: f.states[i],
            horizon: f.horizon,
            rollouts: f.witnesses[i].rollouts,
        })
        .collect();
    let witnessed = (0..f.states.len())
        .filter(|&i| f.witnesses[i].found)
        .map(|i| state_key(f.beta, &f.states[i]))
        .collect();
    Ok(Replayed {
        traces: replayed,
        misses,
        witnessed,
        source: format!("{} ({})", path.display(), f.command),
    })
}

/// Each found witness's plan replayed for `duration` from its state, every `--stride`-th
/// state kept.
fn replay_witnesses(
    a: &Args,
    f: &AuditFile,
    problem: &Problem<'_>,
    duration: f64,
) -> Vec<BoundTrace> {
    let found: Vec<usize> = (0..f.states.len())
        .filter(|&i| f.witnesses[i].found && !f.witnesses[i].sequence.is_empty())
        .collect();
    found
        .par_iter()
        .map(|&i| {
            let w = &f.witnesses[i];
            let tr = trace(
                problem,
                w.parameterisation,
                &w.sequence,
                w.segment_s,
                &f.states[i],
                duration,
            );
            BoundTrace {
                beta: f.beta,
                hold_s: tr.hold_s,
                stride: a.stride,
                xs: tr.xs.iter().step_by(a.stride).copied().collect(),
                l: tr.l,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn miss(beta: f64, q1: f64) -> Miss {
        Miss {
            beta,
            x: [q1, 0.2, -1.0, 0.5],
            horizon: 0.5,
            rollouts: 1000,
        }
    }

    #[test]
    fn a_miss_witnessed_by_another_audit_or_repeated_is_dropped() {
        let mut misses = vec![
            miss(0.13, 0.1),
            miss(0.13, 0.2),
            miss(0.12, 0.1),
            miss(0.13, 0.2),
        ];
        let witnessed: HashSet<StateKey> = [state_key(0.13, &[0.1, 0.2, -1.0, 0.5])].into();
        // The witnessed one, and the second copy of a miss.
        assert_eq!(drop_witnessed_misses(&mut misses, &witnessed), 2);
        // The same x at another gait is another state.
        assert_eq!(misses.len(), 2);
        assert_eq!(misses[0].x[0], 0.2);
        assert_eq!(misses[1].beta, 0.12);
    }
}
