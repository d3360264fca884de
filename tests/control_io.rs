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
