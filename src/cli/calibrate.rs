//! `gaitreach calibrate`: scenario-based calibration of the learned BRT per gait.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use gaitreach::bundle::files;
use gaitreach::control::OspConfig;
use gaitreach::control::calibration::{
    CALIBRATION_SCHEMA, CalibrateConfig, Calibration, CalibrationProvenance, VerifyConfig,
    calibrate_gait, required_samples, verify_level,
};
use gaitreach::reach::TargetFamily;
use indicatif::{ProgressBar, ProgressStyle};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Calibrate one gait (updates its level in the output file).
    #[arg(long, conflicts_with = "all")]
    beta: Option<f64>,
    /// Calibrate every library gait.
    #[arg(long)]
    all: bool,
    /// Violation level ε.
    #[arg(long, default_value_t = 0.05)]
    eps: f64,
    /// Confidence parameter (the bound holds with probability 1 - conf).
    #[arg(long, default_value_t = 1e-6)]
    conf: f64,
    /// Violations allowed (the k-outlier variant).
    #[arg(long, default_value_t = 0)]
    outliers: usize,
    /// Rounds at most.
    #[arg(long, default_value_t = 5)]
    rounds: usize,
    /// Uniform draws of the test domain per round at most (the sublevel sets are thin:
    /// at δ < 0 a few per 100,000 draws fall inside); a round that finds fewer than N
    /// states is not certified.
    #[arg(long, default_value_t = 20_000_000)]
    max_draws: usize,
    /// The first round's level δ (≤ 0), fixed before any sample is drawn; 0 is the
    /// procedure as published, a lower start skips rounds whose δ would be lowered anyway.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    start_delta: f64,
    /// Fresh samples for the final empirical check (0: none).
    #[arg(long, default_value_t = 300)]
    verify: usize,
    /// Only check the certified levels already in `--out` again, on `--verify` fresh
    /// samples each (drawn with `--seed`; use another seed than the calibration's), and
    /// replace their checks; δ and the rounds are kept.
    #[arg(long)]
    verify_only: bool,
    /// Samples per round (default: the scenario bound for ε, conf, k).
    #[arg(long)]
    samples: Option<usize>,
    /// OSP control period (s).
    #[arg(long, default_value_t = OspConfig::default().period_s)]
    period: f64,
    /// OSP's shooting law: plans tried per replanning (0: the paper's one-step rule alone).
    #[arg(long, default_value_t = OspConfig::default().shooting)]
    shooting: usize,
    /// OSP's shooting law: plans tried without a plan to start from.
    #[arg(long, default_value_t = OspConfig::default().shooting_first)]
    shooting_first: usize,
    /// OSP's shooting law: plans tried after a search that found none entering.
    #[arg(long, default_value_t = OspConfig::default().shooting_retry)]
    shooting_retry: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Value weights (default: the walker's value.json).
    #[arg(long)]
    value: Option<PathBuf>,
    /// With --all: keep the gaits --out already holds (same settings and value) and
    /// calibrate only the rest, so a stopped run carries on.
    #[arg(long)]
    resume: bool,
    #[command(flatten)]
    walker: super::walker::WalkerArg,
    /// Output file (default: DIR/calibration.json with --walker DIR, else
    /// assets/calibration.json).
    #[arg(long = "out", value_name = "OUT")]
    out_arg: Option<PathBuf>,
    /// `--out` resolved against the walker.
    #[arg(skip)]
    out: PathBuf,
}

pub fn run(mut a: Args) -> anyhow::Result<()> {
    check_args(&a)?;
    let loaded = Loaded::load(&a)?;
    a.out = a
        .out_arg
        .clone()
        .unwrap_or_else(|| loaded.walker.path(files::CALIBRATION));
    if a.verify_only {
        return verify_only(
            &a,
            &loaded.vf,
            &loaded.value_id,
            &loaded.targets,
            &loaded.betas,
        );
    }
    let cfg = calibrate_config(&a);
    let (mut calib, earlier) = open_calibration(&a, loaded.vf.horizon(), cfg.samples)?;
    let bar = rollout_bar(loaded.betas.len() * (cfg.samples + a.verify));
    let start = Instant::now();
    let stamp = Stamp {
        value_id: loaded.value_id.clone(),
        walker_sha256: loaded.walker.bundle.walker_sha256.clone(),
        value_sha256: loaded.value_sha256.clone(),
    };
    let earlier_wall_s = set_provenance(&a, &mut calib, stamp, &cfg.osp, earlier)?;
    for &beta in &loaded.betas {
        if a.resume && calib.levels.iter().any(|l| (l.beta - beta).abs() <= 1e-12) {
            bar.inc((cfg.samples + a.verify) as u64);
            continue;
        }
        bar.set_message(format!("β {beta:.4}"));
        let level = calibrate_gait(&loaded.vf, &loaded.targets, beta, &cfg, &|n| {
            bar.inc(n as u64)
        });
        calib.levels.retain(|l| (l.beta - beta).abs() > 1e-12);
        calib.levels.push(level);
        calib.levels.sort_by(|x, y| x.beta.total_cmp(&y.beta));
        calib.generator.wall_time_s = earlier_wall_s + start.elapsed().as_secs_f64();
        write(&calib, &a.out)?;
    }
    bar.finish();
    print_levels(&calib);
    println!(
        "wrote {} in {:.0} s",
        a.out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Refuses out-of-range ε, confidence, OSP settings, draw budget and start level.
fn check_args(a: &Args) -> anyhow::Result<()> {
    if !(a.eps > 0.0 && a.eps < 1.0 && a.conf > 0.0 && a.conf < 1.0) {
        return Err(super::usage("--eps and --conf must lie in (0, 1)"));
    }
    if !(a.period > 0.0 && a.period <= 0.05) {
        return Err(super::usage("--period must lie in (0, 0.05] s"));
    }
    osp_config(a)
        .validate()
        .map_err(|e| super::usage(e.to_string()))?;
    if a.max_draws == 0 {
        return Err(super::usage("--max-draws must be positive"));
    }
    if !(a.start_delta <= 0.0 && a.start_delta.is_finite()) {
        return Err(super::usage(format!(
            "--start-delta must be ≤ 0 (a level inside the raw BRT), got {}",
            a.start_delta
        )));
    }
    Ok(())
}

/// The value to calibrate, its id, the gaits to calibrate and their targets.
struct Loaded {
    walker: super::walker::Walker,
    vf: gaitreach::control::SharedValue,
    value_id: String,
    value_sha256: String,
    betas: Vec<f64>,
    targets: Arc<TargetFamily>,
}

impl Loaded {
    /// Loads the walker's value and library; `--beta` must lie in the library's range.
    fn load(a: &Args) -> anyhow::Result<Self> {
        let walker = a.walker.open()?;
        let (lv, value_id) = walker.value(a.value.as_ref())?;
        let value_sha256 = lv.meta().weights_sha256.clone().unwrap_or_default();
        let vf: gaitreach::control::SharedValue = lv;
        let lib = walker.library(None)?;
        let betas = match (a.beta, a.all) {
            (Some(b), _) => {
                lib.bracket(b).map_err(|e| super::usage(e.to_string()))?;
                vec![b]
            }
            (None, true) => lib.betas(),
            (None, false) => return Err(super::usage("give --beta B or --all")),
        };
        Ok(Self {
            walker,
            vf,
            value_id,
            value_sha256,
            betas,
            targets: Arc::new(TargetFamily::new(lib)),
        })
    }
}

/// The calibration procedure's settings from the command line.
fn calibrate_config(a: &Args) -> CalibrateConfig {
    let needed = required_samples(a.eps, a.conf, a.outliers);
    CalibrateConfig {
        samples: a.samples.unwrap_or(needed),
        outliers: a.outliers,
        max_rounds: a.rounds,
        verify_samples: a.verify,
        osp: osp_config(a),
        seed: a.seed,
        max_draws: a.max_draws,
        start_delta: a.start_delta,
    }
}

/// The calibration to write into: the existing `--out` when one gait is added (it must
/// share the guarantee), else a fresh one; with the earlier provenance when merging.
fn open_calibration(
    a: &Args,
    horizon: f64,
    samples: usize,
) -> anyhow::Result<(Calibration, Option<CalibrationProvenance>)> {
    let mut calib = match std::fs::read_to_string(&a.out) {
        Ok(text) if a.beta.is_some() || a.resume => {
            Calibration::from_json(&text).with_context(|| {
                format!("{} exists but is not a valid calibration", a.out.display())
            })?
        }
        _ => Calibration::uncalibrated(horizon),
    };
    // One gait into an existing calibration: its levels must share the guarantee, the
    // value and the controller; the provenance then lists both commands.
    let earlier = ((a.beta.is_some() || a.resume) && !calib.levels.is_empty())
        .then(|| calib.generator.clone());
    if earlier.is_some()
        && (calib.eps != a.eps
            || calib.conf != a.conf
            || calib.outliers != a.outliers
            || calib.samples_per_round != samples)
    {
        return Err(super::usage(format!(
            "{} was made with eps {}, conf {}, --outliers {} and {} samples per round; give the same (or a new --out)",
            a.out.display(),
            calib.eps,
            calib.conf,
            calib.outliers,
            calib.samples_per_round
        )));
    }
    calib.eps = a.eps;
    calib.conf = a.conf;
    calib.outliers = a.outliers;
    calib.samples_per_round = samples;
    // Merged into an earlier calibration, the file allows the most rounds any of its
    // levels had; a fresh one, this run's.
    calib.max_rounds = if earlier.is_some() {
        calib.max_rounds.max(a.rounds)
    } else {
        a.rounds
    };
    calib.horizon_s = horizon;
    calib.schema = CALIBRATION_SCHEMA;
    Ok((calib, earlier))
}

/// The progress bar over `total` rollouts.
fn rollout_bar(total: usize) -> ProgressBar {
    let bar = ProgressBar::new(total as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} rollouts ({msg}) eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Sets this run's provenance (merged after the earlier one's, which must name the same
/// value and controller); returns the earlier run's wall time.
/// What a calibration records of the value it calibrates.
struct Stamp {
    value_id: String,
    walker_sha256: String,
    value_sha256: String,
}

fn set_provenance(
    a: &Args,
    calib: &mut Calibration,
    stamp: Stamp,
    osp: &OspConfig,
    earlier: Option<CalibrationProvenance>,
) -> anyhow::Result<f64> {
    // Provenance is taken at the start and written with every gait: a run that is
    // stopped keeps a complete record of what it finished.
    calib.generator = CalibrationProvenance {
        command: super::command_line(),
        commit: super::git_commit(),
        value: stamp.value_id,
        controller: osp.label(),
        wall_time_s: 0.0,
        walker_sha256: stamp.walker_sha256,
        value_sha256: stamp.value_sha256,
    };
    let Some(e) = earlier else {
        return Ok(0.0);
    };
    let other_value = !e.value_sha256.is_empty() && e.value_sha256 != calib.generator.value_sha256;
    if other_value || e.value != calib.generator.value || e.controller != calib.generator.controller
    {
        return Err(super::usage(format!(
            "{} calibrates {} under {}; this run would use {} under {} (use a new --out)",
            a.out.display(),
            e.value,
            e.controller,
            calib.generator.value,
            calib.generator.controller
        )));
    }
    calib.generator.command = format!("{}; then {}", e.command, calib.generator.command);
    if e.commit != calib.generator.commit {
        calib.generator.commit = format!("{}; then {}", e.commit, calib.generator.commit);
    }
    Ok(e.wall_time_s)
}

/// The table of levels: δ, certification, the rounds and the fresh check.
fn print_levels(calib: &Calibration) {
    println!(
        "| β | δ | certified | rounds (violations/N; ≥: stopped at k+1) | fresh success | 95 % CI |"
    );
    println!("|---|---|---|---|---|---|");
    for l in &calib.levels {
        let rounds: Vec<String> = l
            .rounds
            .iter()
            .map(|r| match r.judged {
                // A round that stopped at its (k+1)-th violation: "≥ v/N".
                Some(j) if j < r.samples => format!("≥{}/{}", r.violations, r.samples),
                _ => format!("{}/{}", r.violations, r.samples),
            })
            .collect();
        let (rate, ci) = match &l.verification {
            Some(v) => (
                format!("{:.1} % ({}/{})", 100.0 * v.rate, v.successes, v.samples),
                format!("[{:.1}, {:.1}] %", 100.0 * v.ci95[0], 100.0 * v.ci95[1]),
            ),
            None => ("-".into(), "-".into()),
        };
        println!(
            "| {:.5} | {:.4} | {} | {} | {} | {} |",
            l.beta,
            l.delta,
            l.certified,
            rounds.join(", "),
            rate,
            ci
        );
    }
}

/// The OSP law the rollouts run: the defaults with the command's period and shooting law.
fn osp_config(a: &Args) -> OspConfig {
    OspConfig {
        period_s: a.period,
        shooting: a.shooting,
        shooting_first: a.shooting_first,
        shooting_retry: a.shooting_retry,
        ..Default::default()
    }
}

/// `--verify-only`: fresh checks of the certified levels in `--out`, written as each ends.
fn verify_only(
    a: &Args,
    vf: &gaitreach::control::SharedValue,
    value_id: &str,
    targets: &Arc<TargetFamily>,
    betas: &[f64],
) -> anyhow::Result<()> {
    if a.verify == 0 {
        return Err(super::usage("--verify-only needs --verify N with N > 0"));
    }
    let osp = osp_config(a);
    let mut calib = read_checked_calibration(a, value_id, &osp)?;
    let picked = certified_levels(&calib, betas);
    let bar = ProgressBar::new((picked.len() * a.verify) as u64);
    let command = super::command_line();
    let start = Instant::now();
    let verify = VerifyConfig {
        samples: a.verify,
        osp,
        seed: a.seed,
        max_draws: a.max_draws,
    };
    println!("| β | δ | fresh success | 95 % CI |");
    println!("|---|---|---|---|");
    for i in picked {
        let level = &calib.levels[i];
        let check = verify_level(vf, targets, level, &verify, &|n| bar.inc(n as u64));
        let Some(mut check) = check else {
            bar.suspend(|| {
                eprintln!(
                    "β {:.5}: fewer than {} states below δ = {:.4} in {} draws; its check is kept",
                    level.beta, a.verify, level.delta, a.max_draws
                )
            });
            continue;
        };
        check.command = Some(command.clone());
        // Printed whether or not a terminal shows the bar (its own println is dropped
        // when the bar is hidden).
        let row = format!(
            "| {:.5} | {:.4} | {:.1} % ({}/{}) | [{:.1}, {:.1}] % |",
            level.beta,
            level.delta,
            100.0 * check.rate,
            check.successes,
            check.samples,
            100.0 * check.ci95[0],
            100.0 * check.ci95[1]
        );
        bar.suspend(|| println!("{row}"));
        calib.levels[i].verification = Some(check);
        write(&calib, &a.out)?;
    }
    bar.finish_and_clear();
    println!(
        "checked {} in {:.0} s",
        a.out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The calibration in `--out`, refused unless it was made for this value and this law.
fn read_checked_calibration(
    a: &Args,
    value_id: &str,
    osp: &OspConfig,
) -> anyhow::Result<Calibration> {
    let text = std::fs::read_to_string(&a.out).with_context(|| {
        format!(
            "--verify-only reads the calibration to check: {} (run `gaitreach calibrate --all` first)",
            a.out.display()
        )
    })?;
    let calib = Calibration::from_json(&text)
        .with_context(|| format!("{} is not a valid calibration", a.out.display()))?;
    if calib.generator.value != value_id {
        return Err(super::usage(format!(
            "{} calibrates {}, not {value_id}: check a calibration with the value it was made for (--value)",
            a.out.display(),
            calib.generator.value
        )));
    }
    if calib.generator.controller != osp.label() {
        return Err(super::usage(format!(
            "{} certifies {}; this build's law with these flags is {} (give the calibration's --period, --shooting, --shooting-first and --shooting-retry)",
            a.out.display(),
            calib.generator.controller,
            osp.label()
        )));
    }
    Ok(calib)
}

/// Indices of the certified levels at the requested gaits.
fn certified_levels(calib: &Calibration, betas: &[f64]) -> Vec<usize> {
    calib
        .levels
        .iter()
        .enumerate()
        .filter(|(_, l)| l.certified && betas.iter().any(|b| (l.beta - b).abs() <= 1e-9))
        .map(|(i, _)| i)
        .collect()
}

fn write(c: &Calibration, path: &std::path::Path) -> anyhow::Result<()> {
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, serde_json::to_string_pretty(c)?)
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
