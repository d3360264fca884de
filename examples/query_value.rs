//! Query the embedded value function: `V(T, x; β)`, membership of the backward reachable
//! tube (raw and calibrated), the time to reach, and the feasible gait set at a few states.
//!
//! `cargo run --release --example query_value`

use gaitreach::control::Calibration;
use gaitreach::control::switching::values_at_horizon;
use gaitreach::reach::ValueFunction;
use gaitreach::reach::learned::LearnedValue;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The shipped bundle: the network's weights, its gait library, and δ(β).
    let value = LearnedValue::embedded()?;
    let calibration = Calibration::embedded()?;
    let library = value.target().library();
    let horizon = value.horizon();
    let beta = 0.13;
    let fixed_point: [f64; 4] = library.gait(beta)?.fixed_point.into();
    println!("horizon T = {horizon} s, gaits β in {:?}", library.range());

    // The gait's fixed point, then pushes of growing size on the hip velocities.
    for kick in [0.0, 0.2, 0.4, 0.8] {
        let mut x = fixed_point;
        x[2] -= kick;
        x[3] -= kick;
        // V(T, x; β) and, inside the BRT, the least t with V(t, x; β) ≤ 0.
        let (v, ttr) = ValueFunction::value_and_time_to_reach(&value, &x, beta, 1e-4);
        let delta = calibration.delta(beta);
        println!(
            "x = [{:+.3}, {:+.3}, {:+.3}, {:+.3}]: V(T) = {v:+.3}; in the BRT: {}; certified \
             (V ≤ δ = {delta:+.3}): {}; time to reach {}",
            x[0],
            x[1],
            x[2],
            x[3],
            v <= 0.0,
            v <= delta,
            ttr.map_or("—".to_string(), |t| format!("{t:.3} s"))
        );
        // The feasible gait set B_feas(x): every library gait whose calibrated set holds x.
        let betas = library.betas();
        let feasible: Vec<String> = values_at_horizon(&value, &x, &betas)
            .iter()
            .zip(&betas)
            .filter(|(v, b)| **v <= calibration.delta(**b))
            .map(|(_, b)| format!("{b:.4}"))
            .collect();
        println!(
            "    B_feas(x): {} of {} gaits {feasible:?}",
            feasible.len(),
            betas.len()
        );
    }
    Ok(())
}
