//! π0: the IO-linearising law produces ddy = μ, and the CLF decreases as required.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use gaitreach::control::{Clf, IoGains, IoLin, OuterLaw};
use gaitreach::gait::VirtualConstraint;
use gaitreach::walker::{Params, State};

fn ddy_by_finite_differences(ctrl: &IoLin, x: &State, u: f64) -> f64 {
    // y(t) along the flow with held u; second central difference.
    let p = &ctrl.params;
    let h = 1e-4;
    let y_at = |dt: f64| {
        let xs = gaitreach::walker::rk4(p, x, u, dt);
        ctrl.vc.y(xs[0], xs[1])
    };
    (y_at(h) - 2.0 * y_at(0.0) + y_at(-h)) / (h * h)
}

#[test]
fn unsaturated_law_linearises_the_output() {
    let p = Params::default();
    for law in [OuterLaw::Clf, OuterLaw::Pd] {
        let lib = gaitreach::gait::Library::embedded().unwrap();
        let vc = lib.gait(0.13).unwrap().vc;
        let ctrl = IoLin::new(
            p,
            vc,
            IoGains {
                law,
                ..Default::default()
            },
        );
        let mut checked = 0;
        let lib = gaitreach::gait::Library::embedded().unwrap();
        let gait = lib.gait(0.13).unwrap();
        for (k, s) in gait.orbit.iter().enumerate().step_by(10) {
            // Near the orbit, off the constraint surface so that μ is not zero.
            let x = State::new(s[0], s[1] + 0.002 * (k % 3) as f64, s[2], s[3] - 0.01);
            let u = ctrl.torque_unsaturated(&x);
            if u.abs() > 4.0 {
                continue;
            }
            let d = ctrl.vc.derivatives(&p, &x);
            let mu = ctrl.mu(d.y, d.dy);
            let ddy = ddy_by_finite_differences(&ctrl, &x, u);
            assert!(
                (ddy - mu).abs() < 1e-3 * (1.0 + mu.abs()),
                "ddy {ddy} vs μ {mu}"
            );
            checked += 1;
        }
        assert!(checked > 10);
    }
}

#[test]
fn clf_gains_match_the_reference_and_decrease_holds() {
    let g = IoGains::default();
    let clf = Clf::new(&g);
    assert!((clf.gamma - 7.8).abs() < 0.1, "γ = {}", clf.gamma);
    // Lyapunov equation residual.
    let a = nalgebra::Matrix2::new(0.0, 1.0, -g.kp, -g.kd);
    let r = a.transpose() * clf.p + clf.p * a + nalgebra::Matrix2::identity();
    assert!(r.norm() < 1e-12);
    let ctrl = IoLin::new(Params::default(), VirtualConstraint::published(), g);
    for k in 0..100 {
        let y = -0.2 + 0.004 * k as f64;
        let dy = 1.5 - 0.03 * k as f64;
        let eta = nalgebra::Vector2::new(y / g.eps, dy);
        let v = eta.dot(&(clf.p * eta));
        let lfv = eta.dot(&(clf.fp * eta));
        let lgv = 2.0 * (clf.p.row(1) * eta)[0];
        let vdot = lfv + lgv * ctrl.mu(y, dy);
        assert!(
            vdot <= -clf.gamma * v + 1e-9,
            "CLF condition fails at y {y}, dy {dy}"
        );
    }
}

#[test]
fn torque_is_saturated() {
    let ctrl = IoLin::new(
        Params::default(),
        VirtualConstraint::published(),
        IoGains::default(),
    );
    let x = State::new(0.1, 0.5, -2.0, 6.0);
    assert!(ctrl.torque_unsaturated(&x).abs() > 4.0);
    assert!(ctrl.torque(&x).abs() <= 4.0);
}

/// π0 and RK4's first stage share one evaluation of the dynamics (the observation carries
/// it, the simulator reuses it): every torque and state of a closed loop is the same bits
/// as with the terms recomputed at each use, through strikes and a push.
#[test]
fn shared_dynamics_terms_change_no_bit() {
    use gaitreach::control::{Controller, Observation, Push, RolloutOptions, rollout};
    use gaitreach::walker::{Sim, flow, flow_from, rk4, rk4_from};

    /// π0 fed observations without the dynamics terms, so it computes its own.
    struct Recompute(IoLin);
    impl Controller for Recompute {
        fn control(&mut self, obs: &Observation) -> f64 {
            self.0.control(&Observation {
                accel: None,
                ..*obs
            })
        }
        fn name(&self) -> &'static str {
            "io-recompute"
        }
    }

    let lib = gaitreach::gait::Library::embedded().unwrap();
    let p = lib.params();
    let g = lib.gait(0.13).unwrap();
    let x0 = g.fixed_point + State::new(0.0, 0.0, 0.02, -0.05);
    let push = [Push {
        t: 0.7,
        ddq: [0.05, -0.1],
    }];
    let opts = RolloutOptions {
        duration_s: 4.0,
        max_steps: None,
        record: true,
    };
    let run = |ctrl: &mut dyn Controller| {
        let mut sim = Sim::new(p, lib.sim_config(), x0);
        let r = rollout(&mut sim, ctrl, &push, opts, |_, _| {});
        (r, sim.x)
    };
    let (shared, x_shared) = run(&mut IoLin::new(p, g.vc, lib.gains()));
    let (fresh, x_fresh) = run(&mut Recompute(IoLin::new(p, g.vc, lib.gains())));
    assert!(
        shared.impacts.len() >= 4 && shared.fall.is_none(),
        "{} strikes, fall {:?}",
        shared.impacts.len(),
        shared.fall
    );
    assert_eq!(shared.torques, fresh.torques);
    assert_eq!(shared.states, fresh.states);
    assert_eq!(x_shared, x_fresh);

    // The pieces: RK4 from given terms, and a flow handed the terms of another state,
    // which it must ignore.
    let x = State::new(0.1, -0.2, -0.6, 0.3);
    let y = State::new(0.1, -0.2, -0.6, 0.30001);
    assert_eq!(
        rk4_from(&p, &x, &p.accel_split(&x), 1.5, 1e-3),
        rk4(&p, &x, 1.5, 1e-3)
    );
    let (mut xa, mut ta) = (x, 0.1);
    let (mut xb, mut tb) = (x, 0.1);
    flow(&p, &lib.sim_config(), &mut xa, &mut ta, 1.5, 0.005);
    flow_from(
        &p,
        &lib.sim_config(),
        &mut xb,
        &mut tb,
        1.5,
        0.005,
        Some(&p.accel_at(&y)),
    );
    assert_eq!((xa, ta), (xb, tb));
}
