//! Physical laws the walker model must obey: these catch sign errors in D, C, G, B and in
//! the impact map.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use gaitreach::walker::{Params, SimConfig, State, guard, rk4};
use nalgebra::Vector2;

fn params() -> Params {
    Params::default()
}

#[test]
fn inertia_is_symmetric_positive_definite_over_the_domain() {
    let p = params();
    for k in 0..=400 {
        let q2 = -std::f64::consts::PI + 2.0 * std::f64::consts::PI * k as f64 / 400.0;
        let d = p.inertia(q2);
        assert_eq!(d[(0, 1)], d[(1, 0)]);
        assert!(d[(0, 0)] > 0.0);
        assert!(
            d.determinant() > 1e-3,
            "det D = {} at q2 = {q2}",
            d.determinant()
        );
    }
}

#[test]
fn fused_acceleration_matches_the_composed_equation_of_motion() {
    let p = params();
    for (i, x) in sample_states(200).iter().enumerate() {
        let u = -4.0 + 8.0 * (i as f64 / 199.0);
        let a = p.accel_split(x);
        let ddq = a.drift + a.input * u;
        let lhs = p.inertia(x[1]) * ddq + p.coriolis(x) + p.gravity_terms(x[0], x[1]);
        let rhs = p.input_matrix() * u;
        assert!((lhs - rhs).norm() < 1e-10, "{lhs} vs {rhs}");
    }
}

#[test]
fn energy_is_conserved_without_torque() {
    let p = params();
    let mut x = State::new(0.1, -0.2, -0.5, 0.3);
    let e0 = p.energy(&x);
    let h = 1e-3;
    let mut worst: f64 = 0.0;
    for _ in 0..1000 {
        x = rk4(&p, &x, 0.0, h);
        worst = worst.max(((p.energy(&x) - e0) / e0).abs());
    }
    assert!(worst <= 1e-8, "relative energy drift {worst:e}");
}

#[test]
fn power_balance_matches_hip_torque_times_relative_rate() {
    let p = params();
    for (i, x) in sample_states(50).iter().enumerate() {
        let u = -3.0 + 6.0 * (i as f64 / 49.0);
        let h = 1e-5;
        // Central difference of E along the flow with torque u.
        let xp = rk4(&p, x, u, h);
        let xm = rk4(&p, x, u, -h);
        let de_dt = (p.energy(&xp) - p.energy(&xm)) / (2.0 * h);
        let expected = u * x[3];
        assert!(
            (de_dt - expected).abs() < 1e-6 * (1.0 + expected.abs()),
            "dE/dt {de_dt} vs u dq2 {expected}"
        );
    }
}

#[test]
fn impact_conserves_angular_momentum_about_the_striking_foot() {
    let p = params();
    for x in pre_impact_states() {
        let foot = p.swing_foot_position(x[0], x[1]);
        assert!(foot[1].abs() < 1e-12);
        let imp = p.impact(&x);
        let l_pre = p.angular_momentum_about(&x, foot[0]);
        // After relabelling the new stance foot is the origin of the new frame.
        let l_post = p.angular_momentum_about(&imp.post, 0.0);
        assert!((l_pre - l_post).abs() < 1e-10, "{l_pre} vs {l_post}");
        // The hip does not jump: same place seen from the new stance foot.
        let hip_pre = p.hip_position(x[0]) - foot;
        let hip_post = p.hip_position(imp.post[0]);
        assert!((hip_pre - hip_post).norm() < 1e-12);
    }
}

#[test]
fn impact_impulse_equals_momentum_change_and_pushes_up() {
    let p = params();
    for x in pre_impact_states() {
        let imp = p.impact(&x);
        // With the new stance foot pinned, all momentum change comes from the impulse.
        let dp = p.linear_momentum(&imp.post) - p.linear_momentum(&x);
        assert!(
            (dp - imp.impulse_ns).norm() < 1e-10,
            "{dp} vs {}",
            imp.impulse_ns
        );
        assert!(imp.impulse_ns[1] > 0.0, "vertical impulse must push up");
        assert!(p.kinetic_energy(&imp.post) <= p.kinetic_energy(&x) + 1e-12);
        // Walking-like strikes (the body moving forward faster than the swing leg slams
        // down) lift the trailing foot; a slow body with a slamming leg need not.
        if x[2] <= -0.7 {
            assert!(
                imp.trailing_foot_velocity[1] > 0.0,
                "trailing foot must lift off at {x:?}"
            );
        }
        // The swing foot of the post-impact state is the old stance foot: same velocity.
        let swing_v = swing_foot_velocity(&p, &imp.post);
        assert!((swing_v - imp.trailing_foot_velocity).norm() < 1e-10);
    }
}

#[test]
fn push_changes_angular_momentum_by_the_impulse_moment() {
    let p = params();
    let x = State::new(0.05, -0.1, -0.7, 0.4);
    for (stance, along) in [(true, 0.0), (true, 0.5), (false, 0.5), (false, 1.0)] {
        let impulse = Vector2::new(0.8, -0.3);
        let jump = p.push_velocity_jump(&x, stance, along, impulse);
        let mut xp = x;
        xp[2] += jump[0];
        xp[3] += jump[1];
        // Point of application.
        let hip = p.hip_position(x[0]);
        let dir = if stance {
            Vector2::new(x[0].sin(), -x[0].cos())
        } else {
            Vector2::new((x[0] + x[1]).sin(), -(x[0] + x[1]).cos())
        };
        let r = hip + along * dir;
        let moment = r[0] * impulse[1] - r[1] * impulse[0];
        let dl = p.angular_momentum_about(&xp, 0.0) - p.angular_momentum_about(&x, 0.0);
        assert!((dl - moment).abs() < 1e-10, "{dl} vs {moment}");
    }
}

#[test]
fn rk4_matches_a_fine_reference() {
    let p = params();
    let x0 = State::new(0.13, -0.26, -0.67, 0.29);
    let mut coarse = x0;
    let mut fine = x0;
    for _ in 0..400 {
        coarse = rk4(&p, &coarse, 1.0, 1e-3);
        for _ in 0..64 {
            fine = rk4(&p, &fine, 1.0, 1e-3 / 64.0);
        }
    }
    let err = (coarse - fine).norm();
    assert!(err < 1e-9, "global RK4 error over 0.4 s: {err:e}");
}

#[test]
fn default_config_is_the_documented_one() {
    let c = SimConfig::default();
    assert_eq!(c.hold_s, 1e-3);
    assert_eq!(c.max_step_s, 1.2);
    assert_eq!(c.state_bound, 50.0);
}

fn swing_foot_velocity(p: &Params, x: &State) -> Vector2<f64> {
    let l = p.leg_length_m;
    let (s1, c1) = x[0].sin_cos();
    let (s12, c12) = (x[0] + x[1]).sin_cos();
    let w = x[2] + x[3];
    Vector2::new(-l * c1 * x[2] + l * c12 * w, -l * s1 * x[2] + l * s12 * w)
}

fn sample_states(n: usize) -> Vec<State> {
    // A deterministic low-discrepancy spread over the reference domain.
    (0..n)
        .map(|k| {
            let f = |a: f64| ((k as f64 + 0.5) * a).fract() * 2.0 - 1.0;
            State::new(
                0.52 * f(0.618_034),
                1.04 * f(0.414_214),
                4.0 * f(0.732_051),
                8.0 * f(0.236_068),
            )
        })
        .collect()
}

fn pre_impact_states() -> Vec<State> {
    let mut v = Vec::new();
    for &q1 in &[-0.05, -0.1, -0.13, -0.2, -0.3] {
        for &(dq1, dq2) in &[(-0.7, -0.5), (-1.0, 0.4), (-0.3, -1.5), (-1.5, 1.0)] {
            let x = State::new(q1, -2.0 * q1, dq1, dq2);
            assert!(guard(&x).abs() < 1e-15);
            v.push(x);
        }
    }
    v
}

#[test]
fn strikes_are_located_on_the_surface_and_applied_inside_the_hold() {
    use gaitreach::control::{IoLin, RolloutOptions, rollout};
    let lib = gaitreach::gait::Library::embedded().unwrap();
    let g = lib.gait(0.1).unwrap();
    let mut sim = gaitreach::walker::Sim::new(lib.params(), lib.sim_config(), g.fixed_point);
    let mut ctrl = IoLin::new(lib.params(), g.vc, lib.gains());
    let opts = RolloutOptions {
        duration_s: 5.0,
        max_steps: None,
        record: false,
    };
    let run = rollout(&mut sim, &mut ctrl, &[], opts, |_, _| {});
    assert!(run.impacts.len() >= 8);
    for ev in &run.impacts {
        let pre = State::from(ev.pre);
        assert!(
            guard(&pre).abs() <= 1e-10,
            "guard at strike {:e}",
            guard(&pre)
        );
        assert!(gaitreach::walker::on_switching_surface(&pre, 1e-10));
        // Strikes fall anywhere inside a hold, not only on the 1 ms grid.
        assert!(((ev.t * 1e3).fract() - 0.5).abs() < 0.4999999);
    }
}

#[test]
fn swing_foot_already_under_the_ground_past_the_threshold_is_a_fall() {
    use gaitreach::walker::{Fall, Sim};
    let p = params();
    // Mid-stance scuff: swing foot under the ground (2 q1 + q2 < 0, q2 > 0) while q1 is
    // still above the threshold; when q1 passes -0.03 no strike can happen any more.
    let x = State::new(-0.02, 0.025, -1.0, 0.0);
    assert!(p.swing_foot_height(x[0], x[1]) < 0.0);
    let mut sim = Sim::new(p, SimConfig::default(), x);
    assert!(
        sim.fall.is_none(),
        "before the threshold a scuff is allowed"
    );
    let mut fell = None;
    for _ in 0..100 {
        sim.advance(0.0, 1e-3);
        if sim.fall.is_some() {
            fell = sim.fall;
            break;
        }
    }
    assert_eq!(fell, Some(Fall::SwingFootBelowGround));
    assert!(sim.x[0] < -0.03 && sim.x[0] > -0.04);
}

/// The sign rule behind the fall test agrees with the computed height wherever the guard
/// is negative: random states over and beyond the domain, states within 1e-4 of the
/// surface or of `q2 = 0` (where the height is computed), and other leg lengths.
#[test]
fn the_swing_foot_sign_rule_is_the_computed_heights_sign() {
    use gaitreach::walker::swing_foot_below_ground;
    use rand::{Rng, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
    let mut decided = [0usize; 2];
    for l in [1.0, 0.8, 1.7, 1e-3] {
        let p = Params {
            leg_length_m: l,
            ..params()
        };
        for k in 0..300_000 {
            let span = [0.6, 3.5, 40.0][k % 3];
            let q1 = rng.random_range(-span..span);
            let q2 = match k % 4 {
                0 => -2.0 * q1 - rng.random_range(0.0..3e-4), // near the surface
                1 => rng.random_range(-3e-4..3e-4),           // near the legs' alignment
                _ => rng.random_range(-span..span),
            };
            let x = State::new(q1, q2, 0.0, 0.0);
            if guard(&x) >= 0.0 {
                continue;
            }
            let below = p.swing_foot_height(q1, q2) < 0.0;
            assert_eq!(
                swing_foot_below_ground(&p, &x),
                below,
                "q1 = {q1:e}, q2 = {q2:e}, l = {l}"
            );
            decided[usize::from(below)] += 1;
        }
    }
    assert!(decided[0] > 1000 && decided[1] > 1000, "{decided:?}");
}

#[test]
fn falls_are_named() {
    use gaitreach::walker::{Fall, SimConfig, check_fall};
    let p = params();
    let c = SimConfig::default();
    assert_eq!(
        check_fall(&p, &c, &State::new(f64::NAN, 0.0, 0.0, 0.0), 0.0),
        Some(Fall::NonFinite)
    );
    assert_eq!(
        check_fall(&p, &c, &State::new(1.2, -0.5, 0.0, 0.0), 0.0),
        Some(Fall::HipTooLow)
    );
    assert_eq!(
        check_fall(&p, &c, &State::new(0.1, -0.2, 30.0, 45.0), 0.0),
        Some(Fall::StateOutOfBounds)
    );
    assert_eq!(
        check_fall(&p, &c, &State::new(0.1, -0.2, -0.5, 0.0), 1.3),
        Some(Fall::StepTooLong)
    );
    assert_eq!(
        check_fall(&p, &c, &State::new(0.1, -0.2, -0.5, 0.0), 0.3),
        None
    );
}
