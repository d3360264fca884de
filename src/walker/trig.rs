//! `sin` and `cos` of one angle together, inlined for the dynamics' hot path.
//!
//! The walker's angles stay within a few radians, where the platform's `sin_cos` spends
//! most of its time on generality (it was 62 % of the closed loop's profile). This is the
//! classic fdlibm/musl scheme restricted to `|x| < 2^19 π/2`: Cody–Waite reduction by π/2
//! (a second step where the first cancels), then the fdlibm minimax kernels on
//! [−π/4, π/4], whose error is below one ulp. Larger or non-finite arguments take
//! `f64::sin_cos`. Tested against it over the walker's range and near every multiple of
//! π/2 there.

// fdlibm's constants, written as published.
#![allow(clippy::excessive_precision, clippy::unreadable_literal)]

/// First 33 bits of π/2, and π/2 − PIO2_1.
const PIO2_1: f64 = 1.57079632673412561417e+00;
const PIO2_1T: f64 = 6.07710050650619224932e-11;
/// Second 33 bits, and π/2 − (PIO2_1 + PIO2_2).
const PIO2_2: f64 = 6.07710050630396597660e-11;
const PIO2_2T: f64 = 2.02226624879595063154e-21;

const S1: f64 = -1.66666666666666324348e-01;
const S2: f64 = 8.33333333332248946124e-03;
const S3: f64 = -1.98412698298579493134e-04;
const S4: f64 = 2.75573137070700676789e-06;
const S5: f64 = -2.50507602534068634195e-08;
const S6: f64 = 1.58969099521155010221e-10;

const C1: f64 = 4.16666666666666019037e-02;
const C2: f64 = -1.38888888888741095749e-03;
const C3: f64 = 2.48015872894767294178e-05;
const C4: f64 = -2.75573143513906633035e-07;
const C5: f64 = 2.08757232129817482790e-09;
const C6: f64 = -1.13596475577881948265e-11;

/// Beyond this the two-step reduction loses bits: the platform's routine takes over.
const REDUCE_MAX: f64 = 823_549.6; // 2^19 · π/2

/// `sin(x + y)` for `|x + y| ≤ π/4`, `y` the tail of a reduced argument.
#[inline(always)]
fn kernel_sin(x: f64, y: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    let v = z * x;
    x - ((z * (0.5 * y - v * r) - y) - v * S1)
}

/// `cos(x + y)` for `|x + y| ≤ π/4`.
#[inline(always)]
fn kernel_cos(x: f64, y: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

/// `(sin x, cos x)`, within one ulp of the exact values for `|x| < 2^19 π/2`.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    let ax = x.abs();
    if ax <= std::f64::consts::FRAC_PI_4 {
        return (kernel_sin(x, 0.0), kernel_cos(x, 0.0));
    }
    if ax.is_nan() || ax >= REDUCE_MAX {
        return x.sin_cos();
    }
    // x = n π/2 + (y0 + y1), |y0 + y1| ≲ π/4.
    let n = (x * std::f64::consts::FRAC_2_PI).round();
    let mut r = x - n * PIO2_1; // exact: PIO2_1 has 33 bits, |n| < 2^19
    let mut w = n * PIO2_1T;
    let mut y0 = r - w;
    // Heavy cancellation (x near a multiple of π/2): one more step, as fdlibm does.
    let ex = (x.to_bits() >> 52) & 0x7ff;
    let ey = (y0.to_bits() >> 52) & 0x7ff;
    if ex.saturating_sub(ey) > 16 {
        let t = r;
        w = n * PIO2_2;
        r = t - w;
        w = n * PIO2_2T - ((t - r) - w);
        y0 = r - w;
    }
    let y1 = (r - y0) - w;
    let (s, c) = (kernel_sin(y0, y1), kernel_cos(y0, y1));
    match (n as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}
