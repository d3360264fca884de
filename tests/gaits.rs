//! The gait library: every gait a stable, torque-feasible periodic orbit of π0; the
//! published gait converges; interpolation between neighbours is a gait too; the loader
//! rejects damaged files.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use gaitreach::control::{IoLin, RolloutOptions, rollout};
use gaitreach::gait::orbit::{closed_loop_step, spectral_radius};
use gaitreach::gait::{Library, LibraryError, VirtualConstraint};
use gaitreach::walker::{Sim, State};

fn lib() -> Library {
    Library::embedded().expect("embedded library loads")
}

#[test]
fn library_spans_the_paper_range_with_at_least_21_gaits() {
    let lib = lib();
    let b = lib.betas();
    assert!(b.len() >= 21);
    assert!((b[0] - 0.072).abs() < 1e-12 && (b[b.len() - 1] - 0.145).abs() < 1e-12);
    let step = (0.145 - 0.072) / (b.len() - 1) as f64;
    for (k, beta) in b.iter().enumerate() {
        assert!(
            (beta - (0.072 + step * k as f64)).abs() < 1e-9,
            "not evenly spaced"
        );
    }
}

#[test]
fn every_gait_is_a_stable_feasible_periodic_orbit() {
    let lib = lib();
    let params = lib.params();
    let cfg = lib.sim_config();
    for g in lib.records() {
        let vc = VirtualConstraint {
            theta: g.theta,
            coeffs: g.coeffs,
        };
        let ctrl = IoLin::new(params, vc, lib.gains());
        let x = State::from(g.fixed_point);
        let step = closed_loop_step(&params, &cfg, &ctrl, &x, true).expect("a step");
        let residual = (step.post - x).norm();
        assert!(
            residual <= 1e-6,
            "β {}: fixed-point residual {residual:e}",
            g.beta
        );
        assert!(
            (step.post[0] - g.beta).abs() < 1e-6,
            "strike not at |q1| = β"
        );
        assert!(step.peak_torque <= params.torque_limit_nm + 1e-12);
        assert!(
            step.min_grf > 0.0,
            "β {}: stance foot would lift (GRF {})",
            g.beta,
            step.min_grf
        );
        assert!(
            step.min_clearance_late > 0.0,
            "β {}: swing foot under the ground",
            g.beta
        );
        let rho = spectral_radius(&params, &cfg, &ctrl, &x).expect("jacobian");
        assert!(rho < 1.0, "β {}: spectral radius {rho}", g.beta);
        assert!((rho - g.spectral_radius).abs() < 1e-3);
        assert!((step.period - g.period).abs() < 1e-9);
    }
}

#[test]
fn published_gait_converges_to_its_periodic_orbit() {
    let lib = lib();
    let params = lib.params();
    let mut sim = Sim::new(
        params,
        lib.sim_config(),
        State::new(0.129982, -0.259964, -0.668839, 0.285101),
    );
    let mut ctrl = IoLin::new(params, VirtualConstraint::published(), lib.gains());
    let run = rollout(
        &mut sim,
        &mut ctrl,
        &[],
        RolloutOptions {
            duration_s: 40.0,
            max_steps: Some(50),
            record: false,
        },
        |_, _| {},
    );
    assert!(run.fall.is_none());
    let posts: Vec<State> = run.impacts.iter().map(|e| State::from(e.post)).collect();
    let n = posts.len();
    assert!(n >= 50);
    let change = (posts[n - 1] - posts[n - 2]).norm();
    assert!(
        change < 1e-5,
        "step-to-step change {change:e} after {n} steps"
    );
    let period = run.impacts[n - 1].t - run.impacts[n - 2].t;
    assert!((0.69..0.72).contains(&period), "period {period}");
    // Within the hold-phase jitter of the 1 ms zero-order hold of the fixed point we found.
    let fp = State::new(0.130421, -0.260842, -0.679208, 0.300268);
    assert!((posts[n - 1] - fp).norm() < 2e-3, "{:?}", posts[n - 1]);
}

#[test]
fn midpoints_between_neighbours_are_gaits_too() {
    let lib = lib();
    let params = lib.params();
    let b = lib.betas();
    for w in b.windows(2) {
        let beta = 0.5 * (w[0] + w[1]);
        let g = lib.gait(beta).unwrap();
        let mut sim = Sim::new(params, lib.sim_config(), g.fixed_point);
        let mut ctrl = IoLin::new(params, g.vc, lib.gains());
        let run = rollout(
            &mut sim,
            &mut ctrl,
            &[],
            RolloutOptions {
                duration_s: 30.0,
                max_steps: Some(25),
                record: false,
            },
            |_, _| {},
        );
        assert!(run.fall.is_none(), "interpolated gait β {beta} fell");
        let last = run.impacts.last().unwrap();
        assert!(
            (last.post[0] - beta).abs() < 1e-3,
            "β {beta}: strikes at {}",
            last.post[0]
        );
    }
}

#[test]
fn loader_rejects_damaged_files_with_clear_errors() {
    let good: serde_json::Value = serde_json::from_str(gaitreach::gait::EMBEDDED_GAITS).unwrap();
    let damage = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v = good.clone();
        f(&mut v);
        Library::from_json(&v.to_string())
    };
    assert!(matches!(
        Library::from_json("{"),
        Err(LibraryError::Parse(_))
    ));
    assert!(matches!(
        Library::from_json(""),
        Err(LibraryError::Parse(_))
    ));
    assert!(matches!(
        damage(&|v| v["schema"] = 99.into()),
        Err(LibraryError::Schema { found: 99 })
    ));
    assert!(matches!(
        damage(&|v| v["gaits"] = serde_json::json!([])),
        Err(LibraryError::TooFew(0))
    ));
    assert!(matches!(
        damage(&|v| v["gaits"][3]["beta"] = 0.01.into()),
        Err(LibraryError::Invalid { index: 3, .. })
    ));
    assert!(matches!(
        damage(&|v| v["gaits"][2]["period"] = (-1.0).into()),
        Err(LibraryError::Invalid { index: 2, .. })
    ));
    assert!(matches!(
        damage(&|v| v["gaits"][1]["orbit"] = serde_json::json!([[0.0, 0.0, 0.0, 0.0]])),
        Err(LibraryError::Invalid { index: 1, .. })
    ));
    assert!(matches!(
        damage(&|v| v["gaits"][0]["coeffs"] = serde_json::json!([1.0])),
        Err(LibraryError::Parse(_))
    ));
    assert!(matches!(
        damage(&|v| {
            v["gaits"][0].as_object_mut().unwrap().remove("orbit");
        }),
        Err(LibraryError::Parse(_))
    ));
    assert!(matches!(
        damage(&|v| v["params"]["leg_mass_kg"] = (-1.0).into()),
        Err(LibraryError::Invalid { .. })
    ));
    let err = damage(&|v| v["schema"] = 2.into()).unwrap_err().to_string();
    assert!(
        err.contains("gaitreach gaits"),
        "error should say how to fix it: {err}"
    );
    assert!(lib().gait(0.2).is_err() && lib().gait(f64::NAN).is_err());
}
