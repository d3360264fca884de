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

#[test]
fn the_two_lane_pair_gives_the_bits_of_two_scalar_calls() {
    let same = |a: f64, b: f64| {
        let (pa, pb) = gaitreach::walker::trig::sin_cos_pair(a, b);
        let (sa, sb) = (sin_cos(a), sin_cos(b));
        let bits = |p: (f64, f64)| (p.0.to_bits(), p.1.to_bits());
        assert_eq!(bits(pa), bits(sa), "lane 0 at ({a:e}, {b:e})");
        assert_eq!(bits(pb), bits(sb), "lane 1 at ({a:e}, {b:e})");
    };
    let mut rng = Pcg64::seed_from_u64(2);
    for _ in 0..200_000 {
        // Mostly both within π/4 (the two-lane path), some not (the scalar fall-back).
        same(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        same(rng.random_range(-1e-6..1e-6), rng.random_range(-0.8..0.8));
    }
    let q = std::f64::consts::FRAC_PI_4;
    let specials = [
        0.0,
        -0.0,
        f64::MIN_POSITIVE,
        -f64::MIN_POSITIVE,
        1e-300,
        q,
        -q,
        f64::from_bits(q.to_bits() + 1),
        f64::from_bits(q.to_bits() - 1),
        2.0,
        f64::NAN,
        f64::INFINITY,
    ];
    for &a in &specials {
        for &b in &specials {
            if a.is_nan() || b.is_nan() || a.is_infinite() || b.is_infinite() {
                let ((s0, c0), (s1, c1)) = gaitreach::walker::trig::sin_cos_pair(a, b);
                assert_eq!(s0.is_nan(), sin_cos(a).0.is_nan());
                assert_eq!(c1.is_nan() && s1.is_nan(), sin_cos(b).1.is_nan());
                assert_eq!(c0.is_nan(), sin_cos(a).1.is_nan());
            } else {
                same(a, b);
            }
        }
    }
}

#[test]
fn the_inline_round_is_the_platform_round_bit_for_bit() {
    use gaitreach::walker::trig::round_half_away;
    let same = |y: f64| {
        assert_eq!(
            round_half_away(y).to_bits(),
            y.round().to_bits(),
            "round({y:e}): {} against {}",
            round_half_away(y),
            y.round()
        );
    };
    let mut rng = Pcg64::seed_from_u64(3);
    for _ in 0..200_000 {
        same(rng.random_range(-6e5..6e5));
        same(rng.random_range(-3.0..3.0));
    }
    // Ties (both parities, both signs), their neighbours, zeros and the ends of the range.
    for k in -2000i32..=2000 {
        let tie = f64::from(k) + 0.5;
        for y in [
            tie,
            f64::from_bits(tie.to_bits() + 1),
            f64::from_bits(tie.to_bits() - 1),
        ] {
            same(y);
            same(-y);
        }
        same(f64::from(k));
    }
    for y in [
        0.0,
        -0.0,
        0.3,
        -0.3,
        0.5,
        -0.5,
        0.49999999999999994,
        -0.49999999999999994,
    ] {
        same(y);
    }
    for y in [
        2f64.powi(19),
        2f64.powi(50) + 0.5,
        2f64.powi(51) - 0.5,
        -(2f64.powi(51) - 0.5),
    ] {
        same(y);
    }
}
