//! The dynamics' inlined `sin_cos` against the platform's: within one ulp (relative to the
//! larger of the value and 2^-53) over the walker's range, near every multiple of π/2
//! there, and beyond (where it falls back).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use gaitreach::walker::trig::sin_cos;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

fn ulps(a: f64, b: f64) -> f64 {
    let scale = b.abs().max(f64::EPSILON / 2.0);
    (a - b).abs() / (scale * f64::EPSILON)
}

fn check(x: f64) {
    let (s, c) = sin_cos(x);
    let (s0, c0) = x.sin_cos();
    assert!(ulps(s, s0) <= 1.0, "sin({x:e}) = {s:e}, platform {s0:e}");
    assert!(ulps(c, c0) <= 1.0, "cos({x:e}) = {c:e}, platform {c0:e}");
}

#[test]
fn sin_cos_matches_the_platform_to_one_ulp() {
    let mut rng = Pcg64::seed_from_u64(1);
    for _ in 0..200_000 {
        check(rng.random_range(-7.0..7.0));
    }
    for _ in 0..20_000 {
        check(rng.random_range(-1e5..1e5));
        check(rng.random_range(-1e-3..1e-3));
    }
    // Near the multiples of π/2, where the reduction cancels.
    for k in -8i32..=8 {
        let m = f64::from(k) * std::f64::consts::FRAC_PI_2;
        let mut x = m;
        for _ in 0..64 {
            check(x);
            check(-x);
            x = f64::from_bits(x.to_bits() + 1);
        }
        for d in [1e-3, 1e-6, 1e-9, 1e-12] {
            check(m + d);
            check(m - d);
        }
    }
    for x in [
        0.0,
        -0.0,
        f64::MIN_POSITIVE,
        std::f64::consts::FRAC_PI_4,
        1e6,
        -3e9,
    ] {
        check(x);
    }
    let (s, c) = sin_cos(f64::NAN);
    assert!(s.is_nan() && c.is_nan());
    let (s, c) = sin_cos(f64::INFINITY);
    assert!(s.is_nan() && c.is_nan());
}
