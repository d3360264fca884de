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

/// `y.round()` (half away from zero) for `|y| < 2^51`, inline: on x86-64 without SSE4.1
/// `f64::round` is a libm call, 2 % of the NMPC baseline's profile. Adding and removing
/// 1.5·2^52 rounds to nearest with ties to even; a tie that went to the even neighbour
/// toward zero is moved one away, and the sign is `y`'s (so `-0.3` gives `-0.0`), which
/// makes every result `y.round()`'s bits (tested, ties and zeros included).
#[inline(always)]
pub fn round_half_away(y: f64) -> f64 {
    const SHIFT: f64 = 6_755_399_441_055_744.0; // 1.5 · 2^52
    let r = (y + SHIFT) - SHIFT;
    let d = y - r; // exact: r is within 1/2 of y
    let r = if d == 0.5 && y > 0.0 {
        r + 1.0
    } else if d == -0.5 && y < 0.0 {
        r - 1.0
    } else {
        r
    };
    r.copysign(y)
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
    let n = round_half_away(x * std::f64::consts::FRAC_2_PI);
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

/// `(sin_cos(a), sin_cos(b))`, the same bits as two calls of [`sin_cos`]: where both
/// angles are within π/4 (the walker's usual `q1` and `q2`) the two kernels run side by
/// side in two f64 lanes (SSE2 on x86-64, SIMD128 on the web, plain arrays elsewhere), the
/// very operations of the scalar kernels in the same order, lane by lane.
#[inline(always)]
pub fn sin_cos_pair(a: f64, b: f64) -> ((f64, f64), (f64, f64)) {
    let (s, c) = sin_cos_lanes(F2::new(a, b));
    ((s.lo(), c.lo()), (s.hi(), c.hi()))
}

/// [`sin_cos_pair`] on two lanes, left in lanes: `(sin, cos)` of each lane of `q`, the bits
/// of [`sin_cos`] lane by lane. The dynamics' hot path ([`super::Params`]' lane-wise
/// arithmetic, RK4's stages) keeps `(q1, q2)` in one register from the state to here.
#[inline(always)]
pub(crate) fn sin_cos_lanes(q: F2) -> (F2, F2) {
    let (a, b) = (q.lo(), q.hi());
    let lim = std::f64::consts::FRAC_PI_4;
    if a.abs() <= lim && b.abs() <= lim {
        return (kernel_sin2(q), kernel_cos2(q));
    }
    let ((sa, ca), (sb, cb)) = (sin_cos(a), sin_cos(b));
    (F2::new(sa, sb), F2::new(ca, cb))
}

/// [`kernel_sin`] with `y = 0`, in two lanes (the same operations, `0.5 · 0` included).
#[inline(always)]
fn kernel_sin2(x: F2) -> F2 {
    let y = F2::splat(0.0);
    let z = x * x;
    let w = z * z;
    let r = F2::splat(S2)
        + z * (F2::splat(S3) + z * F2::splat(S4))
        + z * w * (F2::splat(S5) + z * F2::splat(S6));
    let v = z * x;
    x - ((z * (F2::splat(0.5) * y - v * r) - y) - v * F2::splat(S1))
}

/// [`kernel_cos`] with `y = 0`, in two lanes.
#[inline(always)]
fn kernel_cos2(x: F2) -> F2 {
    let y = F2::splat(0.0);
    let z = x * x;
    let w = z * z;
    let r = z * (F2::splat(C1) + z * (F2::splat(C2) + z * F2::splat(C3)))
        + w * w * (F2::splat(C4) + z * (F2::splat(C5) + z * F2::splat(C6)));
    let hz = F2::splat(0.5) * z;
    let w = F2::splat(1.0) - hz;
    w + (((F2::splat(1.0) - w) - hz) + (z * r - x * y))
}

/// Two f64 lanes with IEEE lane-wise `+ - *` (no fused operations: each lane is the bits
/// of the scalar operation).
#[derive(Clone, Copy)]
pub(crate) struct F2(lanes::V);

impl F2 {
    #[inline(always)]
    pub(crate) fn new(a: f64, b: f64) -> Self {
        Self(lanes::new(a, b))
    }
    #[inline(always)]
    pub(crate) fn splat(v: f64) -> Self {
        Self(lanes::new(v, v))
    }
    /// The first lane.
    #[inline(always)]
    pub(crate) fn lo(self) -> f64 {
        lanes::lo(self.0)
    }
    /// The second lane.
    #[inline(always)]
    pub(crate) fn hi(self) -> f64 {
        lanes::hi(self.0)
    }
}

impl std::ops::Add for F2 {
    type Output = F2;
    #[inline(always)]
    fn add(self, o: F2) -> F2 {
        F2(lanes::add(self.0, o.0))
    }
}

impl std::ops::Sub for F2 {
    type Output = F2;
    #[inline(always)]
    fn sub(self, o: F2) -> F2 {
        F2(lanes::sub(self.0, o.0))
    }
}

impl std::ops::Mul for F2 {
    type Output = F2;
    #[inline(always)]
    fn mul(self, o: F2) -> F2 {
        F2(lanes::mul(self.0, o.0))
    }
}

/// SSE2, part of every x86-64 CPU (no run-time detection needed).
#[cfg(target_arch = "x86_64")]
mod lanes {
    use std::arch::x86_64::{
        __m128d, _mm_add_pd, _mm_cvtsd_f64, _mm_mul_pd, _mm_set_pd, _mm_sub_pd, _mm_unpackhi_pd,
    };
    pub type V = __m128d;
    #[inline(always)]
    pub fn new(a: f64, b: f64) -> V {
        // SAFETY: SSE2 is in the x86-64 baseline.
        unsafe { _mm_set_pd(b, a) }
    }
    #[inline(always)]
    pub fn lo(v: V) -> f64 {
        // SAFETY: SSE2 is in the x86-64 baseline.
        unsafe { _mm_cvtsd_f64(v) }
    }
    #[inline(always)]
    pub fn hi(v: V) -> f64 {
        // SAFETY: as above.
        unsafe { _mm_cvtsd_f64(_mm_unpackhi_pd(v, v)) }
    }
    #[inline(always)]
    pub fn add(a: V, b: V) -> V {
        // SAFETY: SSE2 is in the x86-64 baseline.
        unsafe { _mm_add_pd(a, b) }
    }
    #[inline(always)]
    pub fn sub(a: V, b: V) -> V {
        // SAFETY: as above.
        unsafe { _mm_sub_pd(a, b) }
    }
    #[inline(always)]
    pub fn mul(a: V, b: V) -> V {
        // SAFETY: as above.
        unsafe { _mm_mul_pd(a, b) }
    }
}

/// SIMD128 (enabled for the web build in `.cargo/config.toml`).
#[cfg(all(target_arch = "wasm32", target_feature = "simd128"))]
mod lanes {
    use std::arch::wasm32::{f64x2, f64x2_add, f64x2_extract_lane, f64x2_mul, f64x2_sub, v128};
    pub type V = v128;
    #[inline(always)]
    pub fn new(a: f64, b: f64) -> V {
        f64x2(a, b)
    }
    #[inline(always)]
    pub fn lo(v: V) -> f64 {
        f64x2_extract_lane::<0>(v)
    }
    #[inline(always)]
    pub fn hi(v: V) -> f64 {
        f64x2_extract_lane::<1>(v)
    }
    #[inline(always)]
    pub fn add(a: V, b: V) -> V {
        f64x2_add(a, b)
    }
    #[inline(always)]
    pub fn sub(a: V, b: V) -> V {
        f64x2_sub(a, b)
    }
    #[inline(always)]
    pub fn mul(a: V, b: V) -> V {
        f64x2_mul(a, b)
    }
}

/// Plain arrays elsewhere.
#[cfg(not(any(
    target_arch = "x86_64",
    all(target_arch = "wasm32", target_feature = "simd128")
)))]
mod lanes {
    pub type V = [f64; 2];
    #[inline(always)]
    pub fn new(a: f64, b: f64) -> V {
        [a, b]
    }
    #[inline(always)]
    pub fn lo(v: V) -> f64 {
        v[0]
    }
    #[inline(always)]
    pub fn hi(v: V) -> f64 {
        v[1]
    }
    #[inline(always)]
    pub fn add(a: V, b: V) -> V {
        [a[0] + b[0], a[1] + b[1]]
    }
    #[inline(always)]
    pub fn sub(a: V, b: V) -> V {
        [a[0] - b[0], a[1] - b[1]]
    }
    #[inline(always)]
    pub fn mul(a: V, b: V) -> V {
        [a[0] * b[0], a[1] * b[1]]
    }
}
