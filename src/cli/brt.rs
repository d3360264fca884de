//! `gaitreach brt`: query the learned value function at one state.

use std::path::PathBuf;

use gaitreach::reach::ValueFunction;
use serde_json::json;

use super::parse;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Gait β (rad).
    #[arg(long)]
    beta: f64,
    /// State q1,q2,dq1,dq2.
    #[arg(long, value_parser = parse::numbers::<4>, allow_hyphen_values = true)]
    x0: [f64; 4],
    /// Time horizon t ∈ [0, T] for V(t, x; β) (default T).
    #[arg(long)]
    t: Option<f64>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Value asset (value.json with value.bin beside it); default the walker's.
    #[arg(long)]
    value: Option<PathBuf>,
    #[command(flatten)]
    walker: super::walker::WalkerArg,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let walker = a.walker.open()?;
    let (value, _) = walker.value(a.value.as_ref())?;
    let horizon = value.horizon();
    let (lo, hi) = value.beta_range();
    if !(lo..=hi).contains(&a.beta) {
        return Err(super::usage(format!(
            "--beta {} is outside the range [{lo}, {hi}]",
            a.beta
        )));
    }
    let t = a.t.unwrap_or(horizon);
    if !(0.0..=horizon).contains(&t) {
        return Err(super::usage(format!("--t {t} is outside [0, {horizon}]")));
    }
    // A state outside the training box (or not finite) is refused, never answered.
    let query = |t: f64| {
        value
            .checked_value(t, &a.x0, a.beta)
            .map_err(|e| super::usage(format!("--x0: {e}")))
    };
    let v_t = query(t)?;
    let v_horizon = query(horizon)?;
    let l = query(0.0)?;
    let ttr = value.time_to_reach(&a.x0, a.beta, 1e-4);
    let inside = v_horizon <= 0.0;
    if a.json {
        println!(
            "{}",
            json!({
                "beta": a.beta, "x0": a.x0, "t": t, "horizon": horizon,
                "value_t": v_t, "value_horizon": v_horizon, "target": l,
                "time_to_reach": ttr, "in_brt": inside,
            })
        );
    } else {
        println!("V(t = {t:.4}, x; β = {}) = {v_t:.5}", a.beta);
        println!("V(T = {horizon:.4}, x; β) = {v_horizon:.5}   (l(x; β) = V(0) = {l:.5})");
        match ttr {
            Some(s) => println!("time to reach: {s:.4} s"),
            None => println!("time to reach: none within T"),
        }
        println!("in BRT: {}", if inside { "yes" } else { "no" });
    }
    Ok(())
}
