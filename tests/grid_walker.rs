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
            let capped = index.value_capped(&x, 1.0);
            if exact <= 1.0 {
                assert!((capped - exact).abs() < 1e-12);
            } else {
                assert!(capped > 1.0 && capped <= exact + 1e-12);
            }
        }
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
