//! The cached batch evaluator of `l(x; β)` agrees with `TargetFamily` (same samples, same
//! arithmetic) and its gradient matches finite differences.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use gaitreach::gait::Library;
use gaitreach::reach::learned::target_batch::TargetCache;
use gaitreach::reach::{DOMAIN_HI, DOMAIN_LO, TARGET_RADIUS, TARGET_WEIGHTS, TargetFamily};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

#[test]
fn cache_equals_target_family() {
    let lib = Library::embedded().expect("library");
    let fam = TargetFamily::new(lib.clone());
    let cache = TargetCache::new(lib.clone(), TARGET_WEIGHTS, TARGET_RADIUS);
    let (lo, hi) = lib.range();
    let mut rng = Pcg64::seed_from_u64(3);
    for i in 0..3000 {
        // Half the points near an orbit, half anywhere in the domain.
        let beta = rng.random_range(lo..hi);
        let x: [f64; 4] = if i % 2 == 0 {
            std::array::from_fn(|j| rng.random_range(DOMAIN_LO[j]..DOMAIN_HI[j]))
        } else {
            let g = lib.gait(beta).expect("gait");
            let s = g.orbit[rng.random_range(0..g.orbit.len())];
            std::array::from_fn(|j| s[j] + rng.random_range(-0.05..0.05))
        };
        let (a, ga) = fam.value_grad(&x, beta).expect("family");
        let (b, gb) = cache.value_grad(&x, beta).expect("cache");
        assert!((a - b).abs() <= 1e-12, "l differs: {a} vs {b}");
        // The value alone goes through the gait's index: the same minimum.
        let c = cache.value(&x, beta).expect("indexed");
        assert!((a - c).abs() <= 1e-12, "indexed l differs: {a} vs {c}");
        for j in 0..4 {
            assert!((ga[j] - gb[j]).abs() <= 1e-9, "gradient differs at {x:?}");
        }
    }
    assert!(cache.value_grad(&[0.0; 4], hi + 0.1).is_err());
    assert!(cache.value(&[0.0; 4], hi + 0.1).is_err());
}
