//! The walker on a small grid: the exact-l index agrees with `reach::Target`, and the hybrid
//! remap (impacts applied along the characteristics) enlarges the BRT near the switching
//! surface compared with the continuous dynamics alone.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use gaitreach::gait::Library;
use gaitreach::reach::TargetFamily;
use gaitreach::reach::grid::{Axes, Remap, SolveOptions, System, TargetIndex, WalkerSystem, solve};
use gaitreach::walker::{IMPACT_Q1_THRESHOLD, State, guard};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

#[test]
fn target_index_is_exact() {
    let fam = TargetFamily::new(Library::embedded().unwrap());
    let mut rng = Pcg64::seed_from_u64(7);
    for beta in [0.096, 0.13, 0.145] {
        let target = fam.at(beta).unwrap();
        let index = TargetIndex::new(&target, fam.weights, fam.radius);
        let gait = fam.library().gait(beta).unwrap();
        for k in 0..3000 {
            // Half near the orbit, half anywhere in the reference domain.
            let x: [f64; 4] = if k % 2 == 0 {
                let s = gait.orbit[rng.random_range(0..gait.orbit.len())];
                std::array::from_fn(|r| {
                    s[r] + rng.random_range(-0.1..0.1) * [0.3, 0.3, 1.0, 2.0][r]
                })
            } else {
                std::array::from_fn(|r| {
                    rng.random_range(gaitreach::reach::DOMAIN_LO[r]..gaitreach::reach::DOMAIN_HI[r])
                })
            };
            let exact = target.value(&x);
            assert!((index.value(&x) - exact).abs() < 1e-12, "{x:?}");
            // The lane scans return the scalar scan's bits, at every cap.
            for cap in [f64::INFINITY, 1.0, 0.05, 0.0, -0.01] {
                let (fast, slow) = (
                    index.value_capped(&x, cap),
                    index.value_capped_reference(&x, cap),
                );
                assert_eq!(
                    fast.to_bits(),
                    slow.to_bits(),
                    "{x:?} cap {cap}: {fast} vs {slow}"
                );
            }
            let capped = index.value_capped(&x, 1.0);
            if exact <= 1.0 {
                assert!((capped - exact).abs() < 1e-12);
            } else {
                assert!(capped > 1.0 && capped <= exact + 1e-12);
            }
        }
    }
}

#[test]
fn target_index_takes_non_finite_states_like_the_scalar_scan() {
    let fam = TargetFamily::new(Library::embedded().unwrap());
    let index = TargetIndex::new(&fam.at(0.13).unwrap(), fam.weights, fam.radius);
    for x in [
        [f64::NAN, 0.1, -0.5, 0.2],
        [0.1, f64::INFINITY, -0.5, 0.2],
        [0.1, 0.1, f64::NEG_INFINITY, 0.2],
    ] {
        let (fast, slow) = (
            index.value_capped(&x, 0.0),
            index.value_capped_reference(&x, 0.0),
        );
        assert_eq!(fast.to_bits(), slow.to_bits(), "{x:?}");
    }
}

/// A box around the gait's pre-impact states, coarse enough for CI.
fn solve_local(remap: Remap) -> (Axes<4>, Vec<f32>) {
    let fam = TargetFamily::new(Library::embedded().unwrap());
    let params = fam.library().params();
    let sys = WalkerSystem::new(
        &fam,
        0.13,
        WalkerSystem::bang_zero_bang(&params),
        1e-3,
        remap,
    )
    .unwrap();
    let axes = Axes::new(
        [-0.25, -0.5, -1.6, -2.0],
        [0.25, 0.5, 0.4, 3.0],
        [15, 15, 15, 15],
    )
    .unwrap();
    let opts = SolveOptions {
        dt: 0.05,
        horizon: 0.3,
        cap: 1.0,
        save_times: vec![],
        active: None,
    };
    let sol = solve(&sys, &axes, &opts, &|_| {}).unwrap();
    assert_eq!(sys.controls().len(), 3);
    (axes, sol.final_values().to_vec())
}

#[test]
fn remap_enlarges_the_brt_near_the_switching_surface() {
    let (axes, on) = solve_local(Remap::Characteristic);
    let (_, off) = solve_local(Remap::Off);
    let (mut on_near, mut off_near, mut gained) = (0, 0, 0);
    for i in 0..axes.len() {
        let x = State::from(axes.node(i));
        // Pre-impact side of the surface, within two q-cells of it, swinging towards it.
        let near = x[0] < IMPACT_Q1_THRESHOLD
            && guard(&x) > 0.0
            && guard(&x) < 0.15
            && 2.0 * x[2] + x[3] < 0.0;
        if !near {
            continue;
        }
        on_near += usize::from(on[i] <= 0.0);
        off_near += usize::from(off[i] <= 0.0);
        gained += usize::from(on[i] <= 0.0 && off[i] > 0.0);
    }
    eprintln!("near the surface: inside with remap {on_near}, without {off_near}, gained {gained}");
    assert!(gained > 0);
    assert!(on_near > off_near);
}

/// Letting the torque switch inside a DP step only adds actions, so the value can only go
/// down and the BRT only grow: every node inside with one segment is inside with two.
#[test]
fn control_switching_inside_a_step_only_grows_the_brt() {
    let fam = TargetFamily::new(Library::embedded().unwrap());
    let params = fam.library().params();
    let sys = |segments| {
        WalkerSystem::new(
            &fam,
            0.13,
            WalkerSystem::bang_zero_bang(&params),
            // 2.5 ms divides both 50 ms and 25 ms: the held sequences integrate exactly
            // as the one-segment controls do.
            2.5e-3,
            Remap::Characteristic,
        )
        .unwrap()
        .with_segments(segments)
        .unwrap()
    };
    let axes = Axes::new(
        [-0.25, -0.5, -1.6, -2.0],
        [0.25, 0.5, 0.4, 3.0],
        [11, 11, 11, 11],
    )
    .unwrap();
    let opts = SolveOptions {
        dt: 0.05,
        horizon: 0.2,
        cap: 1.0,
        save_times: vec![],
        active: None,
    };
    let one = solve(&sys(1), &axes, &opts, &|_| {}).unwrap();
    let two = solve(&sys(2), &axes, &opts, &|_| {}).unwrap();
    assert_eq!(sys(2).actions(), 9);
    let (mut inside_one, mut inside_two) = (0, 0);
    for (a, b) in one.final_values().iter().zip(two.final_values()) {
        assert!(*b <= *a + 1e-6, "two segments raised a value: {a} -> {b}");
        inside_one += usize::from(*a <= 0.0);
        inside_two += usize::from(*b <= 0.0);
    }
    assert!(inside_one > 0, "the test box must hold part of the BRT");
    assert!(inside_two >= inside_one);
    // Too many segments is a clear error, not an allocation failure.
    assert!(sys(1).with_segments(9).is_err());
}
