//! The exact target function: equals brute force, its gradient equals finite differences.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use gaitreach::gait::Library;
use gaitreach::reach::{DOMAIN_HI, DOMAIN_LO, TargetFamily};
use rand::{Rng, SeedableRng};

fn family() -> TargetFamily {
    TargetFamily::new(Library::embedded().unwrap())
}

fn random_state(rng: &mut impl Rng, scale: f64) -> [f64; 4] {
    std::array::from_fn(|r| scale * rng.random_range(DOMAIN_LO[r]..DOMAIN_HI[r]))
}

#[test]
fn library_orbits_are_sorted_so_the_fast_search_is_used() {
    assert!(family().is_sorted());
}

#[test]
fn sorted_search_equals_brute_force() {
    let fam = family();
    let (lo, hi) = fam.library().range();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    for k in 0..5000 {
        let beta = rng.random_range(lo..hi);
        let t = fam.at(beta).unwrap();
        // Half the queries near the orbit, half anywhere in the domain.
        let x = if k % 2 == 0 {
            let s = t.sample(rng.random_range(0..t.len()));
            std::array::from_fn(|r| s[r] + 0.05 * rng.random_range(-1.0..1.0))
        } else {
            random_state(&mut rng, 1.0)
        };
        let fast = t.nearest(&x).1.sqrt();
        let slow = t.nearest_brute_force(&x).1.sqrt();
        assert!(
            (fast - slow).abs() <= 1e-12,
            "{fast} vs {slow} at {x:?}, β {beta}"
        );
    }
}

#[test]
fn gradient_matches_finite_differences() {
    let fam = family();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
    for _ in 0..200 {
        let beta = rng.random_range(0.072..0.145);
        let x = random_state(&mut rng, 0.5);
        let (_, g) = fam.value_grad(&x, beta).unwrap();
        for r in 0..4 {
            let h = 1e-7;
            let mut xp = x;
            let mut xm = x;
            xp[r] += h;
            xm[r] -= h;
            let fd = (fam.value(&xp, beta).unwrap() - fam.value(&xm, beta).unwrap()) / (2.0 * h);
            assert!(
                (fd - g[r]).abs() < 1e-5 * (1.0 + g[r].abs()),
                "d/dx{r}: {fd} vs {}",
                g[r]
            );
        }
    }
}

#[test]
fn orbit_samples_are_inside_and_far_states_outside() {
    let fam = family();
    for g in fam.library().records() {
        for s in &g.orbit {
            let v = fam.value(s, g.beta).unwrap();
            assert!(
                (v + 0.2).abs() < 1e-9,
                "orbit sample of β {} has l = {v}",
                g.beta
            );
        }
    }
    assert!(fam.value(&[0.5, 1.0, 3.0, 7.0], 0.13).unwrap() > 1.0);
    assert!(
        fam.value(&[0.0; 4], 0.2).is_err(),
        "β outside the library must be an error"
    );
}
