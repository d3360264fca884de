//! `gaitreach coverage`: per gait, how much of the raw learned BRT (V(T) ≤ 0) the
//! calibrated set (V(T) ≤ δ(β)) keeps, counted on the evaluation's test-grid states.

use std::path::PathBuf;

use gaitreach::eval::{Grid, GridSpec};
use gaitreach::reach::ValueQuery;
use serde_json::json;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Value weights (value.json with value.bin beside it; default: the walker's).
    #[arg(long)]
    value: Option<PathBuf>,
    /// Calibration file (default: the walker's).
    #[arg(long)]
    calibration: Option<PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    walker: super::walker::WalkerArg,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let walker = a.walker.open()?;
    let (vf, value_id, sha) = walker.shared_value(a.value.as_ref())?;
    let horizon = vf.horizon();
    // The kept shares do not depend on the law the levels certify: no law to check.
    let calib = walker.calibration(a.calibration.as_ref(), Some(&sha), horizon, None)?;
    let lib = walker.library(None)?;
    let grid = Grid::new(GridSpec::over(&lib.test_domain()), &lib.params());
    let mut rows = Vec::new();
    for level in &calib.levels {
        let beta = level.beta;
        let q: Vec<ValueQuery> = grid
            .states
            .iter()
            .map(|x| ValueQuery {
                t: horizon,
                x: *x,
                beta,
            })
            .collect();
        let v = vf.values(&q);
        let raw = v.iter().filter(|v| **v <= 0.0).count();
        let kept = v.iter().filter(|v| **v <= level.delta.min(0.0)).count();
        rows.push(json!({
            "beta": beta,
            "delta": level.delta,
            "certified": level.certified,
            "raw_brt_states": raw,
            "calibrated_states": kept,
            "kept_share": if raw == 0 { 0.0 } else { kept as f64 / raw as f64 },
        }));
    }
    if a.json {
        println!(
            "{}",
            json!({"value": value_id, "test_grid_states": grid.states.len(), "gaits": rows})
        );
        return Ok(());
    }
    println!("{value_id}; {} test-grid states", grid.states.len());
    println!("| β | δ | certified | raw BRT (V ≤ 0) | calibrated (V ≤ δ) | kept |");
    println!("|---|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {:.5} | {:.4} | {} | {} | {} | {:.1} % |",
            r["beta"].as_f64().unwrap_or(f64::NAN),
            r["delta"].as_f64().unwrap_or(f64::NAN),
            if r["certified"] == true { "yes" } else { "no" },
            r["raw_brt_states"],
            r["calibrated_states"],
            100.0 * r["kept_share"].as_f64().unwrap_or(0.0)
        );
    }
    Ok(())
}
