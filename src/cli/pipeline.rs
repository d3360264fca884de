//! `gaitreach pipeline --walker FILE --out DIR`: from a walker file to a certified,
//! evaluated walker bundle in one resumable command.
//!
//! Stages, each one or more runs of this binary's own subcommands (printed as they start,
//! so every step can be rerun by hand):
//! gaits → grid teachers → training → export → calibration of every gait → reach audit →
//! success audit (the limit row) → the paper suite's report. `DIR/pipeline.json` records
//! the steps finished; a rerun of the same command skips them and resumes the unfinished
//! one from its own checkpoint (`train --resume`, `audit --checkpoint`,
//! `calibrate --resume`). Stop it with Ctrl-C (the running step checkpoints where it can).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use gaitreach::bundle::files;
use gaitreach::walker::WalkerSpec;
use serde::{Deserialize, Serialize};

use super::usage;

/// How much work each stage does.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// The shipped recipe's scale on 2 cores (about an hour for a walker of the paper's
    /// size): 7 grid teachers, 4 × 4,000 training iterations, the paper's calibration,
    /// 300-state audits, the paper suite with io, osp and osp-switch.
    Standard,
    /// Finer grid teachers: 5 gaits at h, then h/2 on a narrow band around each BRT (the
    /// shipped value's teachers), with the standard training; about twice as long.
    Full,
    /// The standard profile with the refine stage: three rounds of witness/miss-hinge
    /// fine-tunes of the exported value on audits of its own (on the paper's walker: the
    /// raw BRT three times the standard profile's, OSP at 97 % of the shipped value's
    /// successes, 21 of 21 gaits certified; every tolerance of docs/walkers.md met).
    Refined,
    /// Minutes, for a test or a first look: tiny teachers and network, loose calibration.
    Quick,
}

/// The work of one profile.
struct Settings {
    teachers: usize,
    teacher_grid: &'static str,
    fine_grid: Option<&'static str>,
    train: &'static str,
    refine: Option<Refine>,
    calibrate: &'static [&'static str],
    reach_samples: usize,
    success_samples: usize,
    budgets: &'static str,
    controllers: &'static str,
    subsample: Option<usize>,
}

impl Profile {
    fn settings(self) -> Settings {
        match self {
            Profile::Standard | Profile::Full | Profile::Refined => Settings {
                teachers: if self == Profile::Full { 4 } else { 7 },
                teacher_grid: "25,81,27,28",
                fine_grid: (self == Profile::Full).then_some("49,161,53,55"),
                train: TRAIN_STANDARD,
                refine: (self == Profile::Refined).then_some(Refine {
                    rounds: 3,
                    samples: 150,
                    budget: 1000,
                    config: REFINE_STANDARD,
                }),
                calibrate: &["--outliers", "40", "--rounds", "8", "--start-delta", "0"],
                reach_samples: 300,
                success_samples: 300,
                budgets: "500,1000,2000",
                controllers: "io,osp,osp-switch",
                subsample: None,
            },
            Profile::Quick => Settings {
                teachers: 2,
                teacher_grid: "9,17,9,9",
                fine_grid: None,
                train: TRAIN_QUICK,
                refine: Some(Refine {
                    rounds: 2,
                    samples: 6,
                    budget: 100,
                    config: REFINE_QUICK,
                }),
                calibrate: &[
                    "--eps", "0.3", "--conf", "0.05", "--rounds", "2", "--verify", "0",
                ],
                reach_samples: 8,
                success_samples: 8,
                budgets: "100,200",
                controllers: "io,osp-switch",
                subsample: Some(40),
            },
        }
    }
}

/// The witness fine-tune of the `refine` stage (the shipped value's last two stages,
/// `configs/witness3.toml` and `configs/witness4.toml`, in one): audits of the exported
/// value at the teachers' gaits, `samples` uniform test-domain states and `samples` it
/// calls inside, each searched with `budget` rollouts, become witness hinges (`V ≤ J`
/// along each found plan) and miss hinges (`V ≥ 0` where no plan was found), and the last
/// sub-interval is trained again on them; each of the `rounds − 1` later rounds adds audits
/// of the previous round's insides (`configs/witness4.toml`'s second round).
struct Refine {
    rounds: usize,
    samples: usize,
    budget: usize,
    config: &'static str,
}

/// The network of the standard profile's value: its training and its fine-tune must agree
/// (a fine-tune refuses an `init` of another shape).
macro_rules! net_standard {
    () => {
        "width = 64\nlayers = 3\nform = \"exact_boundary\"\nscale = 10.0\n"
    };
}

/// The network of the quick profile's value (see [`net_standard`]).
macro_rules! net_quick {
    () => {
        "width = 16\nlayers = 2\nform = \"exact_boundary\"\nscale = 10.0\n"
    };
}

/// The refine stage's fine-tune (`configs/witness4.toml`'s weights); `init` and the
/// bounds file are added per bundle.
const REFINE_STANDARD: &str = concat!(
    "name = \"pipeline-refine\"\nseed = 2034\n",
    net_standard!(),
    r#"batch = 1024
reset_batch = 256
iterations = 4000
keep_intervals = 3
curriculum = 0.0
lr = 1e-4
lr_final = 0.05
lambda_lower = 1.0
checkpoint_every = 250
log_every = 50
eval_samples = 8192
lambda_wit = 200.0
wit_batch = 2048
lambda_miss = 200.0
miss_batch = 1024
lambda_anchor = 50.0
"#
);

const REFINE_QUICK: &str = concat!(
    "name = \"pipeline-refine-quick\"\nseed = 2\n",
    net_quick!(),
    r#"batch = 256
reset_batch = 64
iterations = 10
keep_intervals = 3
lr = 1e-4
checkpoint_every = 4
log_every = 5
eval_samples = 512
lambda_wit = 50.0
wit_batch = 128
lambda_miss = 50.0
miss_batch = 64
lambda_anchor = 10.0
"#
);

/// The training recipe of `configs/supervised.toml` (the shipped value's first stage),
/// shortened; the grid teachers and the domain are added per walker.
const TRAIN_STANDARD: &str = concat!(
    "name = \"pipeline\"\nseed = 2027\n",
    net_standard!(),
    r#"batch = 1024
reset_batch = 256
iterations = 4000
curriculum = 0.3
lr = 5e-4
lr_final = 0.1
lambda_lower = 1.0
checkpoint_every = 250
log_every = 50
eval_samples = 8192
lambda_sup = 200.0
sup_batch = 3072
sup_near_below = 0.3
sup_near_fraction = 0.5
"#
);

const TRAIN_QUICK: &str = concat!(
    "name = \"pipeline-quick\"\nseed = 1\n",
    net_quick!(),
    r#"batch = 256
reset_batch = 64
iterations = 10
lr = 1e-4
checkpoint_every = 4
log_every = 5
eval_samples = 512
lambda_sup = 50.0
sup_batch = 256
"#
);

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The walker file (see configs/walkers/paper.toml).
    #[arg(long, value_name = "FILE")]
    walker: PathBuf,
    /// The bundle folder to write (walker.toml, gaits.json, value.*, calibration.json,
    /// report/, work/); rerun the same command to resume.
    #[arg(long)]
    out: PathBuf,
    /// How much work each stage does.
    #[arg(long, value_enum, default_value = "standard")]
    profile: Profile,
    /// Stop after this stage (gaits, teachers, train, export, refine, calibrate,
    /// audit-reach, audit-success, report).
    #[arg(long)]
    until: Option<String>,
}

/// `DIR/pipeline.json`: the steps finished, with their commands and wall times.
#[derive(Debug, Default, Serialize, Deserialize)]
struct State {
    walker_sha256: String,
    profile: Option<Profile>,
    commit: String,
    steps: Vec<StepRecord>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct StepRecord {
    stage: String,
    id: String,
    command: String,
    wall_s: f64,
}

/// One run of a subcommand.
struct Step {
    id: String,
    args: Vec<String>,
}

/// A stage: its name and its steps (made when the stage starts, from what the earlier
/// stages wrote).
const STAGES: [&str; 9] = [
    "gaits",
    "teachers",
    "train",
    "export",
    "refine",
    "calibrate",
    "audit-reach",
    "audit-success",
    "report",
];

pub fn run(a: Args) -> anyhow::Result<()> {
    if let Some(u) = &a.until
        && !STAGES.contains(&u.as_str())
    {
        return Err(usage(format!(
            "--until {u}: not a stage (one of {})",
            STAGES.join(", ")
        )));
    }
    let text = std::fs::read_to_string(&a.walker)
        .map_err(|e| usage(format!("cannot read {}: {e}", a.walker.display())))?;
    let spec =
        WalkerSpec::from_toml(&text).map_err(|e| usage(format!("{}: {e}", a.walker.display())))?;
    let sha = WalkerSpec::sha256(&text);
    place_walker(&a.out, &text)?;
    let mut state = open_state(&a, &sha)?;
    let settings = a.profile.settings();
    let plan = Plan {
        dir: &a.out,
        work: a.out.join("work"),
        report: a.out.join("report"),
        spec: &spec,
        st: &settings,
        profile: a.profile,
    };
    let exe = std::env::current_exe()
        .map_err(|e| anyhow::anyhow!("cannot find this binary to run its stages: {e}"))?;
    let started = Instant::now();
    println!(
        "pipeline: walker {:?} ({}) into {} (profile {:?})",
        spec.name,
        a.walker.display(),
        a.out.display(),
        a.profile
    );
    for (k, stage) in STAGES.iter().enumerate() {
        let steps = plan.steps(stage)?;
        let todo: Vec<&Step> = steps
            .iter()
            .filter(|st| !state.steps.iter().any(|r| r.id == st.id))
            .collect();
        if steps.is_empty() {
            println!("[{}/{}] {stage}: not in this profile", k + 1, STAGES.len());
        } else if todo.is_empty() {
            println!("[{}/{}] {stage}: done", k + 1, STAGES.len());
        } else {
            refuse_stale(&a.out, &state, k, &todo[0].id)?;
        }
        for (j, st) in todo.iter().enumerate() {
            println!(
                "[{}/{}] {stage} ({}/{}): gaitreach {}",
                k + 1,
                STAGES.len(),
                j + 1,
                todo.len(),
                st.args.join(" ")
            );
            state.steps.push(run_step(&exe, stage, st)?);
            save_state(&a.out, &state)?;
        }
        if a.until.as_deref() == Some(stage) {
            println!("stopped after {stage} (--until)");
            break;
        }
    }
    print_times(&state, started.elapsed().as_secs_f64());
    Ok(())
}

/// Runs one step of `stage` as a child process of this binary; its record.
fn run_step(exe: &Path, stage: &str, st: &Step) -> anyhow::Result<StepRecord> {
    let t0 = Instant::now();
    let status = Command::new(exe)
        .args(&st.args)
        .status()
        .map_err(|e| anyhow::anyhow!("cannot start {}: {e}", exe.display()))?;
    if !status.success() {
        return Err(usage(format!(
            "stage {stage} failed ({status}) at `gaitreach {}`; fix the cause and rerun the same pipeline command to resume",
            st.args.join(" ")
        )));
    }
    Ok(StepRecord {
        stage: stage.to_string(),
        id: st.id.clone(),
        command: format!("gaitreach {}", st.args.join(" ")),
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// Refuses to run a step of stage `k` (`first`: its first step to do) when later stages
/// are recorded as done: they were made from what this stage made before, which the step
/// will change (a profile that gained steps since the run, e.g. a third refine round).
/// Nothing is run or deleted; the message says how to redo them.
fn refuse_stale(out: &Path, state: &State, k: usize, first: &str) -> anyhow::Result<()> {
    let later: Vec<&str> = STAGES[k + 1..]
        .iter()
        .copied()
        .filter(|s| state.steps.iter().any(|r| r.stage == *s))
        .collect();
    if later.is_empty() {
        return Ok(());
    }
    Err(usage(format!(
        "{} records the stages {} as done, but stage {} has a step to do ({first}): this profile has changed since that run, and those stages would keep what they made from the old {}. Give a new --out, or drop their records from pipeline.json (and their outputs: calibration.json, work/*.jsonl, report/) to redo them",
        out.join("pipeline.json").display(),
        later.join(", "),
        STAGES[k],
        STAGES[k]
    )))
}

/// Copies the walker file into the bundle; a bundle of another walker is refused.
fn place_walker(out: &Path, text: &str) -> anyhow::Result<()> {
    let dest = out.join(files::WALKER);
    match std::fs::read_to_string(&dest) {
        Ok(existing) if existing == text => Ok(()),
        Ok(_) => Err(usage(format!(
            "{} holds another walker file; give a new --out (or delete that folder to start over)",
            dest.display()
        ))),
        Err(_) => super::write_file(&dest, text),
    }
}

fn open_state(a: &Args, sha: &str) -> anyhow::Result<State> {
    let path = a.out.join("pipeline.json");
    let state = match std::fs::read_to_string(&path) {
        Ok(t) => serde_json::from_str::<State>(&t).map_err(|e| {
            usage(format!(
                "{} is damaged ({e}); delete it to redo every stage",
                path.display()
            ))
        })?,
        Err(_) => State {
            walker_sha256: sha.to_string(),
            profile: Some(a.profile),
            commit: super::git_commit(),
            steps: Vec::new(),
        },
    };
    if state.walker_sha256 != sha {
        return Err(usage(format!(
            "{} was made for another walker file; give a new --out",
            path.display()
        )));
    }
    if state.profile.is_some_and(|p| p != a.profile) {
        return Err(usage(format!(
            "{} was started with --profile {:?}; resume with the same profile or give a new --out",
            path.display(),
            state.profile.unwrap_or(a.profile)
        )));
    }
    Ok(state)
}

fn save_state(out: &Path, state: &State) -> anyhow::Result<()> {
    let path = out.join("pipeline.json");
    let tmp = out.join("pipeline.json.tmp");
    super::write_file(&tmp, &serde_json::to_string_pretty(state)?)?;
    std::fs::rename(&tmp, &path).map_err(|e| usage(format!("cannot write {}: {e}", path.display())))
}

/// A β for a command line: at most 10 decimals, without float noise (0.0939, not
/// 0.09389999999999998).
fn num(x: f64) -> String {
    let t = format!("{x:.10}");
    t.trim_end_matches('0').trim_end_matches('.').to_string()
}

fn s(v: &str) -> String {
    v.to_string()
}

fn p(path: &Path) -> String {
    path.display().to_string()
}

/// The gaits the grid teachers are solved at: `n` spread over the family, endpoints
/// included, and the evaluated gait.
fn teacher_betas(spec: &WalkerSpec, n: usize) -> Vec<f64> {
    let betas = spec.gaits.betas();
    let m = betas.len();
    let mut out: Vec<f64> = (0..n.max(1))
        .map(|k| betas[if n <= 1 { m / 2 } else { k * (m - 1) / (n - 1) }])
        .collect();
    let eval = eval_beta(spec);
    if !out.iter().any(|b| (b - eval).abs() < 1e-12) {
        out.push(eval);
    }
    out.sort_by(f64::total_cmp);
    out.dedup();
    out
}

/// The evaluated gait: the paper's 0.13 when the family holds it, else its middle gait
/// (the rule `eval` and `export` default to).
fn eval_beta(spec: &WalkerSpec) -> f64 {
    gaitreach::paper::evaluated_beta(&spec.gaits.betas()).unwrap_or(gaitreach::paper::BETA)
}

fn teacher_path(work: &Path, beta: f64, fine: bool) -> PathBuf {
    work.join("teachers")
        .join(format!("b{beta:.5}_{}.grid", if fine { "h2" } else { "h" }))
}

/// What a stage's steps need: the bundle folder, the walker, the profile's settings.
struct Plan<'a> {
    dir: &'a Path,
    work: PathBuf,
    report: PathBuf,
    spec: &'a WalkerSpec,
    st: &'a Settings,
    profile: Profile,
}

impl Plan<'_> {
    /// A step of `args` with `--walker DIR` appended.
    fn step(&self, id: &str, mut args: Vec<String>) -> Step {
        args.extend([s("--walker"), p(self.dir)]);
        Step {
            id: id.to_string(),
            args,
        }
    }

    fn teachers(&self) -> Vec<Step> {
        let spec = self.spec;
        let bx = spec.test_domain.grown(0.15, &spec.training_domain);
        let corner = |v: [f64; 4]| v.map(num).join(",");
        let mut out = Vec::new();
        for b in teacher_betas(spec, self.st.teachers) {
            let mut common: Vec<String> = ["grid", "--beta"].map(s).to_vec();
            common.push(num(b));
            common.extend(["--horizon", "0.5", "--dt", "0.05", "--hold", "0.002"].map(s));
            common.extend(["--segments", "2", "--slice", "gait"].map(s));
            common.extend(["--save-times", "0.1,0.2,0.3,0.4"].map(s));
            common.push(format!("--lo={}", corner(bx.lo)));
            common.push(format!("--hi={}", corner(bx.hi)));
            let coarse = teacher_path(&self.work, b, false);
            let mut c = common.clone();
            c.extend([s("--grid"), s(self.st.teacher_grid), s("--out"), p(&coarse)]);
            out.push(self.step(&format!("teacher-{b:.5}-h"), c));
            if let Some(fine) = self.st.fine_grid {
                let mut f = common;
                f.extend([s("--grid"), s(fine), s("--band"), p(&coarse)]);
                f.extend([s("--band-below"), s("0.9")]);
                f.extend([s("--out"), p(&teacher_path(&self.work, b, true))]);
                out.push(self.step(&format!("teacher-{b:.5}-h2"), f));
            }
        }
        out
    }

    /// Training: a run with a checkpoint resumes; otherwise it starts from the config
    /// written here (the profile's recipe on this walker's teachers).
    fn train(&self) -> anyhow::Result<Vec<Step>> {
        let run = self.work.join("train");
        if let Some(step) = self.resume_training("train", &run) {
            return Ok(vec![step]);
        }
        let cfg = self.work.join("train.toml");
        let fine = self.st.fine_grid.is_some();
        let grids: Vec<String> = teacher_betas(self.spec, self.st.teachers)
            .iter()
            .map(|b| format!("  {:?},", p(&teacher_path(&self.work, *b, fine))))
            .collect();
        let text = format!(
            "# Written by `gaitreach pipeline` for walker {:?}: the supervised recipe on its grid teachers.\n{}supervised = [\n{}\n]\n",
            self.spec.name,
            self.st.train,
            grids.join("\n")
        );
        super::write_file(&cfg, &text)?;
        let args = ["train", "--quiet", "--config"].map(s).to_vec();
        let args = [args, vec![p(&cfg), s("--out"), p(&run)]].concat();
        Ok(vec![self.step("train", args)])
    }

    /// `gaitreach train --resume RUN` as step `id` when the run has a checkpoint.
    fn resume_training(&self, id: &str, run: &Path) -> Option<Step> {
        (run.join("checkpoint").exists() || run.join("checkpoint.old").exists())
            .then(|| self.step(id, vec![s("train"), s("--quiet"), s("--resume"), p(run)]))
    }

    /// The refine stage ([`Refine`]), `rounds` fine-tunes in a row; no steps in a profile
    /// without it. Round 1 audits the exported value (uniform states and its insides) and
    /// fine-tunes a copy of it; each later round audits the previous round's insides, adds
    /// them to every earlier audit (its unconfirmed insides become misses) and fine-tunes
    /// the previous round's value. The last round's value is exported over the bundle's.
    fn refine(&self) -> anyhow::Result<Vec<Step>> {
        let Some(r) = &self.st.refine else {
            return Ok(Vec::new());
        };
        let mut out = Vec::new();
        let mut audits = Vec::new();
        let mut prev: Option<PathBuf> = None;
        for round in 1..=r.rounds {
            let tag = if round == 1 {
                s("refine")
            } else {
                format!("refine{round}")
            };
            let dir = self.work.join(&tag);
            for (step, file) in self.refine_audits(r, round, &tag, &dir, prev.as_deref()) {
                out.push(step);
                audits.push(file);
            }
            let bounds = dir.join("bounds.json");
            let v = [
                vec![s("bounds")],
                audits.clone(),
                vec![s("--out"), p(&bounds)],
            ]
            .concat();
            out.push(self.step(&format!("{tag}-bounds"), v));
            let init = match &prev {
                Some(value) => value.clone(),
                None => {
                    // Round 1 starts from the trained value, exported aside so that the
                    // export over the bundle's at the end cannot change what a restarted
                    // run starts from.
                    let init = dir.join("init");
                    let from = p(&self.work.join("train"));
                    let v = vec![s("export"), s("--from"), from, s("--to"), p(&init)];
                    out.push(self.step(&format!("{tag}-init"), v));
                    init
                }
            };
            let run = dir.join("train");
            out.push(self.refine_train(r, &tag, &dir, &run, &init, &bounds)?);
            let last = round == r.rounds;
            let mut v = vec![s("export"), s("--from"), p(&run)];
            if !last {
                v.extend([s("--to"), p(&dir.join("value"))]);
            }
            let note = format!(
                "gaitreach pipeline, profile {:?}, refine round {round} of {}",
                self.profile, r.rounds
            );
            v.extend([s("--note"), note]);
            out.push(self.step(
                &format!("{tag}-{}", if last { "export" } else { "keep" }),
                v,
            ));
            prev = Some(dir.join("value"));
        }
        Ok(out)
    }

    /// A refine round's audits at the teachers' gaits, each with its output file: round 1
    /// of the bundle's value (uniform states and its insides), a later round of the previous
    /// round's insides (`prev`, a value folder).
    fn refine_audits(
        &self,
        r: &Refine,
        round: usize,
        tag: &str,
        dir: &Path,
        prev: Option<&Path>,
    ) -> Vec<(Step, String)> {
        let kinds: &[(&str, usize)] = if round == 1 {
            &[("uniform", 7100), ("inside", 7200)]
        } else {
            &[("inside", 7100 + 100 * round)]
        };
        let mut out = Vec::new();
        for (i, b) in teacher_betas(self.spec, self.st.teachers)
            .iter()
            .enumerate()
        {
            for (kind, seed) in kinds {
                let file = dir.join(format!("{kind}_b{b:.5}.json"));
                let mut v = vec![s("audit"), s("--beta"), num(*b), s("--calibration")];
                v.extend([s("none"), s("--uniform")]);
                if *kind == "inside" {
                    v.push(s("--inside-only"));
                }
                v.extend([s("--samples"), r.samples.to_string(), s("--seed")]);
                v.extend([(seed + i).to_string(), s("--budget"), r.budget.to_string()]);
                if let Some(value) = prev {
                    v.extend([s("--value"), p(&value.join(files::VALUE_JSON))]);
                }
                v.extend([s("--out"), p(&file)]);
                out.push((
                    self.step(&format!("{tag}-audit-{kind}-{b:.5}"), v),
                    p(&file),
                ));
            }
        }
        out
    }

    /// A refine round's fine-tune: the run `run` from `init`'s value on `bounds`, its
    /// config written into `dir`; resumed when it has a checkpoint.
    fn refine_train(
        &self,
        r: &Refine,
        tag: &str,
        dir: &Path,
        run: &Path,
        init: &Path,
        bounds: &Path,
    ) -> anyhow::Result<Step> {
        let id = format!("{tag}-train");
        if let Some(step) = self.resume_training(&id, run) {
            return Ok(step);
        }
        let cfg = dir.join("refine.toml");
        let text = format!(
            "# Written by `gaitreach pipeline` for walker {:?}: a witness fine-tune ({tag}).\n{}init = {:?}\nwitness_bounds = [{:?}]\n",
            self.spec.name,
            r.config,
            p(&init.join(files::VALUE_JSON)),
            p(bounds)
        );
        super::write_file(&cfg, &text)?;
        let args = ["train", "--quiet", "--config"].map(s).to_vec();
        Ok(self.step(&id, [args, vec![p(&cfg), s("--out"), p(run)]].concat()))
    }

    /// An audit of the evaluated gait: the reach goal, or `--success` (the limit row).
    fn audit(&self, success: bool) -> Vec<Step> {
        let st = self.st;
        let (id, samples, name) = if success {
            ("audit-success", st.success_samples, "limit_success")
        } else {
            ("audit-reach", st.reach_samples, "audit_reach")
        };
        let mut v = vec![s("audit"), s("--beta"), num(eval_beta(self.spec))];
        if success {
            v.push(s("--success"));
        }
        v.extend([s("--samples"), samples.to_string(), s("--seed"), s("11")]);
        let last = st.budgets.rsplit(',').next().unwrap_or(st.budgets);
        v.extend([s("--budgets"), s(st.budgets), s("--budget"), s(last)]);
        v.extend([
            s("--checkpoint"),
            p(&self.work.join(format!("{name}.jsonl"))),
        ]);
        v.extend([s("--out"), p(&self.report.join(format!("{name}.json")))]);
        if success {
            let plot = self.report.join(format!("{name}_convergence.svg"));
            v.extend([s("--plot"), p(&plot)]);
        }
        vec![self.step(id, v)]
    }

    fn report(&self) -> Vec<Step> {
        let mut v = ["eval", "--suite", "paper", "--beta"].map(s).to_vec();
        v.push(num(eval_beta(self.spec)));
        v.extend([s("--limit"), p(&self.report.join("limit_success.json"))]);
        v.extend([s("--controllers"), s(self.st.controllers)]);
        v.extend([s("--out"), p(&self.report)]);
        if let Some(n) = self.st.subsample {
            v.extend([s("--subsample"), n.to_string()]);
        }
        vec![self.step("report", v)]
    }

    /// The steps of `stage`, made when it starts (from what the earlier stages wrote).
    fn steps(&self, stage: &str) -> anyhow::Result<Vec<Step>> {
        Ok(match stage {
            "gaits" => vec![self.step("gaits", vec![s("gaits")])],
            "teachers" => self.teachers(),
            "train" => self.train()?,
            "export" => {
                let note = format!("gaitreach pipeline, profile {:?}", self.profile);
                let v = vec![s("export"), s("--from"), p(&self.work.join("train"))];
                vec![self.step("export", [v, vec![s("--note"), note]].concat())]
            }
            "refine" => self.refine()?,
            "calibrate" => {
                let mut v = vec![s("calibrate"), s("--all"), s("--resume")];
                v.extend(self.st.calibrate.iter().map(|x| s(x)));
                vec![self.step("calibrate", v)]
            }
            "audit-reach" => self.audit(false),
            "audit-success" => self.audit(true),
            "report" => self.report(),
            other => return Err(anyhow::anyhow!("unknown stage {other}")),
        })
    }
}

/// The per-stage wall times of every step run so far (this run and earlier ones).
fn print_times(state: &State, this_run_s: f64) {
    println!("| stage | steps | wall |");
    println!("|---|---|---|");
    let mut total = 0.0;
    for stage in STAGES {
        let rows: Vec<&StepRecord> = state.steps.iter().filter(|r| r.stage == stage).collect();
        if rows.is_empty() {
            continue;
        }
        let w: f64 = rows.iter().map(|r| r.wall_s).sum();
        total += w;
        println!("| {stage} | {} | {:.0} s |", rows.len(), w);
    }
    println!(
        "| all | {} | {:.0} s ({:.1} min; this run {:.0} s) |",
        state.steps.len(),
        total,
        total / 60.0,
        this_run_s
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(stage: &str, id: &str) -> StepRecord {
        StepRecord {
            stage: stage.into(),
            id: id.into(),
            command: String::new(),
            wall_s: 0.0,
        }
    }

    /// A stage that gained a step (a third refine round) after later stages were done is
    /// refused, naming them; a stage with nothing done after it (a resumed kill) is not.
    #[test]
    fn a_new_step_before_finished_stages_is_refused() {
        let at = |s: &str| STAGES.iter().position(|x| *x == s).unwrap();
        let mut state = State {
            walker_sha256: String::new(),
            profile: Some(Profile::Refined),
            commit: String::new(),
            steps: vec![record("refine", "refine2-export")],
        };
        let out = Path::new("runs/x");
        assert!(refuse_stale(out, &state, at("refine"), "refine3-train").is_ok());
        state.steps.push(record("calibrate", "calibrate"));
        state.steps.push(record("report", "report"));
        let e = refuse_stale(out, &state, at("refine"), "refine3-train")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("calibrate, report") && e.contains("refine3-train"),
            "{e}"
        );
        assert!(refuse_stale(out, &state, at("report"), "report").is_ok());
    }
}
