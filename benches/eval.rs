//! Evaluation benchmark (a bench binary, not a timed test): wall time per grid state for
//! each built-in controller on a fixed 400-state subsample, on all rayon threads, and the
//! NMPC solve-time quantiles. Extrapolates to the full grid.
//!
//! `cargo bench --bench eval`

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use gaitreach::eval::{SuiteOptions, builtin_controller, run_suite};
use gaitreach::gait::Library;

fn main() {
    let lib = Library::embedded().expect("embedded gait library");
    let entries: Vec<_> = ["io", "nmpc"]
        .iter()
        .filter_map(|n| builtin_controller(n, &lib))
        .collect();
    let opts = SuiteOptions {
        subsample: Some(400),
        seed: 11,
        ..SuiteOptions::default()
    };
    let res = run_suite(&lib, &entries, None, &opts).expect("suite");
    println!(
        "{} threads, {} of {} valid states",
        res.threads, res.evaluated, res.grid_valid
    );
    for c in &res.controllers {
        let per = c.wall_s / res.evaluated as f64;
        println!(
            "{:>6}: {:.3} ms wall per state, {:.1} s extrapolated to {} states; success {}",
            c.name,
            1e3 * per,
            per * res.grid_valid as f64,
            res.grid_valid,
            c.success.pretty()
        );
        if let Some(n) = &c.nmpc {
            println!(
                "        {} solves: median {:.3} ms, p95 {:.3} ms, max {:.3} ms, {:.1} iterations, converged {}, fallbacks {}",
                n.solves,
                n.solve_ms_median,
                n.solve_ms_p95,
                n.solve_ms_max,
                n.mean_iterations,
                n.converged.pretty(),
                n.fallbacks_to_pi0
            );
        }
    }
}
