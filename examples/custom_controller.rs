//! Implement your own controller and score it with the paper's success test on a
//! subsample of the test grid, beside the baseline π0 (input-output linearisation).
//!
//! `cargo run --release --example custom_controller`

use gaitreach::control::{Controller, IoLin, Observation};
use gaitreach::eval::{Grid, GridSpec, SuccessSpec, evaluate_state, wilson};
use gaitreach::gait::Library;
use gaitreach::reach::TargetFamily;

/// π0 with a damping term on the swing leg's velocity error, saturated at the torque bound.
struct DampedPi0 {
    pi0: IoLin,
    gain: f64,
    u_max: f64,
    dq2_ref: f64,
}

impl Controller for DampedPi0 {
    fn control(&mut self, obs: &Observation) -> f64 {
        let u = self.pi0.control(obs) - self.gain * (obs.x[3] - self.dq2_ref);
        u.clamp(-self.u_max, self.u_max)
    }
    fn name(&self) -> &'static str {
        "damped-pi0"
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let library = Library::embedded()?;
    let family = TargetFamily::new(library.clone());
    let (params, cfg, gains) = (library.params(), library.sim_config(), library.gains());
    let spec = SuccessSpec::paper();
    let gait = library.gait(spec.beta)?;
    // Every 25th state of the paper's 12 × 22 × 5 × 5 test grid.
    let grid = Grid::new(GridSpec::paper(), &params);
    let states: Vec<[f64; 4]> = grid.states.iter().step_by(25).copied().collect();
    let score = |name: &str, make: &dyn Fn() -> Box<dyn Controller>| {
        let wins = states
            .iter()
            .filter(|x| {
                let mut c = make();
                evaluate_state(params, cfg, &family, gains, &spec, c.as_mut(), x).success()
            })
            .count();
        let [lo, hi] = wilson(wins, states.len(), 1.959964);
        println!(
            "{name:<12} {wins:4} / {} successes ({:.1} %, Wilson 95 % [{:.1}, {:.1}] %)",
            states.len(),
            100.0 * wins as f64 / states.len() as f64,
            100.0 * lo,
            100.0 * hi
        );
    };
    score("π0", &|| Box::new(IoLin::new(params, gait.vc, gains)));
    score("damped π0", &|| {
        Box::new(DampedPi0 {
            pi0: IoLin::new(params, gait.vc, gains),
            gain: 0.5,
            u_max: params.torque_limit_nm,
            dq2_ref: gait.fixed_point[3],
        })
    });
    Ok(())
}
