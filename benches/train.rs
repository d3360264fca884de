//! Training benchmark (a bench binary, not a timed test): the exact target `l(x; β)` with
//! gradient in batches on one core, the CPU side of one training batch, and samples per
//! second of one full training step (all losses, one backward, one Adam step) for widths
//! 64/128/256/512 on a burn backend (`flex` by default).
//!
//! `cargo bench --bench train` · `cargo bench --bench train --features ndarray`
//! `cargo bench --bench train --features wgpu -- 64,512 --backend wgpu --batch 32768 --only-step`
//! Optional arguments: a comma-separated list of widths; `--backend NAME` (flex, ndarray,
//! wgpu); `--batch N` PDE rows per step (default 2048, reset pairs a quarter of it);
//! `--only-step` skips the target, batch-build and inference figures.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::hint::black_box;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use gaitreach::gait::Library;
use gaitreach::reach::ValueFunction;
use gaitreach::reach::learned::target_batch::TargetCache;
use gaitreach::reach::learned::train::{
    Backend, TrainConfig, Trainer, base_device, build_batch, draw_samples,
};
use gaitreach::reach::learned::{LearnedValue, OutputForm};
use gaitreach::reach::{DOMAIN_HI, DOMAIN_LO, TARGET_RADIUS, TARGET_WEIGHTS, TargetFamily};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// `l(x; β)` and `∇l` of one query.
type TargetFn<'a> = dyn Fn(&[f64; 4], f64) -> (f64, [f64; 4]) + 'a;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn config(width: usize, form: OutputForm, batch: usize) -> TrainConfig {
    TrainConfig::from_toml(&format!(
        "name = \"bench\"\nseed = 3\nwidth = {width}\nlayers = 3\nform = \"{}\"\nscale = 10.0\n\
         batch = {batch}\nreset_batch = {}\niterations = 1000000\nlr = 1e-4\nlog_every = 1000000\n\
         checkpoint_every = 1000000\n",
        match form {
            OutputForm::DeepReach => "deep_reach",
            OutputForm::ExactBoundary => "exact_boundary",
        },
        batch / 4
    ))
    .expect("bench config")
}

/// The value after `--name` (`--name V` or `--name=V`).
fn flag(args: &[String], name: &str) -> Option<String> {
    let eq = format!("{name}=");
    args.iter().enumerate().find_map(|(i, a)| {
        a.strip_prefix(&eq)
            .map(str::to_string)
            .or_else(|| (a == name).then(|| args.get(i + 1).cloned()).flatten())
    })
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let widths: Vec<usize> = args
        .first()
        .filter(|a| !a.starts_with('-'))
        .map(|a| a.split(',').filter_map(|w| w.parse().ok()).collect())
        .unwrap_or_else(|| vec![64, 128, 256, 512]);
    let backend: Backend = flag(&args, "--backend")
        .map(|b| b.parse().expect("--backend"))
        .unwrap_or_else(Backend::build_default);
    let batch: usize = flag(&args, "--batch")
        .map(|b| b.parse().expect("--batch N"))
        .unwrap_or(2048);
    let only_step = args.iter().any(|a| a == "--only-step");
    let lib = Library::embedded().expect("embedded gait library");
    if only_step {
        steps(&lib, &widths, backend, batch);
        return;
    }
    let lib = Library::embedded().expect("embedded gait library");
    let fam = TargetFamily::new(lib.clone());
    let (blo, bhi) = lib.range();

    // 1. l(x; β) and ∇l, a random β per query, one thread.
    let mut rng = Pcg64::seed_from_u64(7);
    let n = 200_000;
    let qs: Vec<([f64; 4], f64)> = (0..n)
        .map(|_| {
            (
                std::array::from_fn(|j| rng.random_range(DOMAIN_LO[j]..DOMAIN_HI[j])),
                rng.random_range(blo..bhi),
            )
        })
        .collect();
    let cache = TargetCache::new(lib.clone(), TARGET_WEIGHTS, TARGET_RADIUS);
    let rate = |f: &TargetFn| {
        let runs: Vec<f64> = (0..5)
            .map(|_| {
                let t0 = Instant::now();
                let mut acc = 0.0;
                for (x, b) in &qs {
                    let (v, g) = f(black_box(x), *b);
                    acc += v + g[0];
                }
                black_box(acc);
                n as f64 / t0.elapsed().as_secs_f64()
            })
            .collect();
        median(runs)
    };
    let r_fam = rate(&|x, b| fam.value_grad(x, b).unwrap_or((0.0, [0.0; 4])));
    let r_cache = rate(&|x, b| cache.value_grad(x, b).unwrap_or((0.0, [0.0; 4])));
    println!(
        "target l(x;β)+∇l, uniform domain states, random β per query, one thread (median of 5):"
    );
    println!("  TargetFamily (lazy blend):        {r_fam:.0} evaluations/s");
    println!("  TargetCache (cached blend, SoA):  {r_cache:.0} evaluations/s");

    // 2. The CPU side of one batch (sampling, l, impacts, f0/g; sub-interval 0).
    let params = lib.params();
    let cfg = config(64, OutputForm::ExactBoundary, 2048);
    let arch = cfg.arch(lib.range());
    let dev = base_device();
    let runs: Vec<f64> = (0..5)
        .map(|_| {
            let t0 = Instant::now();
            let s = draw_samples(
                &mut rng,
                &arch,
                &params,
                0,
                arch.interval_len(),
                cfg.batch,
                cfg.reset_batch,
            );
            let b = build_batch(&s, 0, &arch, &cache, &params, &[], &dev);
            black_box(b.rows());
            t0.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    println!(
        "CPU batch build (2048 PDE + 512 reset pairs): {:.1} ms (median of 5)",
        median(runs)
    );

    // 3. Inference of the shipped asset (f32 kernel): what a controller pays per query.
    if let Ok(v) = LearnedValue::embedded() {
        let xs: Vec<[f64; 4]> = qs.iter().take(20_000).map(|q| q.0).collect();
        let t0 = Instant::now();
        let mut acc = 0.0;
        for x in &xs {
            acc += v.value(black_box(0.5), x, 0.13);
        }
        let r_v = xs.len() as f64 / t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        for x in &xs {
            acc += v
                .grad(black_box(0.5), x, 0.13)
                .map(|g| g.dv_dt)
                .unwrap_or(0.0);
        }
        let r_g = xs.len() as f64 / t0.elapsed().as_secs_f64();
        black_box(acc);
        println!(
            "LearnedValue (width {}, {} nets) at t = T: value {r_v:.0}/s, value+grad {r_g:.0}/s (one thread)",
            v.arch().width,
            v.arch().intervals
        );
    }

    steps(&lib, &widths, backend, batch);
}

/// 4. One full training step per width and form, on `backend`.
fn steps(lib: &Library, widths: &[usize], backend: Backend, batch: usize) {
    println!();
    println!("| backend | form | width | batch rows | step (ms) | samples/s |");
    println!("|---|---|---|---|---|---|");
    let stop = AtomicBool::new(false);
    for form in [OutputForm::ExactBoundary, OutputForm::DeepReach] {
        for &w in widths {
            let dir =
                std::env::temp_dir().join(format!("gaitreach-bench-{w}-{}", std::process::id()));
            let cfg = config(w, form, batch);
            let mut tr =
                Trainer::new_on(cfg.clone(), "", &dir, lib.clone(), backend).expect("trainer");
            let _ = &stop;
            // Warm-up: wgpu compiles (and autotunes) its kernels on the first steps.
            for _ in 0..3 {
                tr.step();
            }
            let reps = if w >= 256 { 4 } else { 8 };
            let times: Vec<f64> = (0..reps)
                .map(|_| {
                    let t0 = Instant::now();
                    black_box(tr.step());
                    t0.elapsed().as_secs_f64()
                })
                .collect();
            let t = median(times);
            let rows = (cfg.batch + 2 * cfg.reset_batch) as f64;
            println!(
                "| {} | {:?} | {w} | {rows} | {:.1} | {:.0} |",
                tr.backend_description(),
                form,
                t * 1e3,
                rows / t
            );
            let _ = std::fs::remove_dir_all(&dir);
        }
    }
}
