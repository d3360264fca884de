//! A dedicated f32 inference kernel over the same weights as the burn networks: no tensor
//! dispatch, no allocation per query beyond two scratch buffers, fast for the handful of
//! queries per control step the controllers make (and identical on wasm32).

use super::network::DenseF32;

/// One sine network in plain f32.
#[derive(Clone, Debug)]
pub struct NetF32 {
    layers: Vec<DenseF32>,
    out: DenseF32,
    w0: f32,
    /// The first layer's weights by column (`[n_in][n_out]`), when it has fewer than 8
    /// inputs: its dots are tails only, which [`tail_dots`] computes eight rows at a time.
    first_cols: Option<Vec<f32>>,
}

impl NetF32 {
    /// The network `out(sin(w0 (… sin(w0 (layers[0] z))…)))`.
    pub fn new(layers: Vec<DenseF32>, out: DenseF32, w0: f32) -> Self {
        let first_cols = layers.first().filter(|l| l.n_in < 8).map(|l| {
            let mut cols = vec![0f32; l.n_in * l.n_out];
            for (o, row) in l.w_t.chunks_exact(l.n_in).enumerate() {
                for (i, w) in row.iter().enumerate() {
                    cols[i * l.n_out + o] = *w;
                }
            }
            cols
        });
        Self {
            layers,
            out,
            w0,
            first_cols,
        }
    }

    /// The hidden layers, then the output layer.
    pub fn dense_layers(&self) -> impl Iterator<Item = &DenseF32> {
        self.layers.iter().chain([&self.out])
    }

    fn width(&self) -> usize {
        self.layers.iter().map(|l| l.n_out).max().unwrap_or(0)
    }

    /// `NN(z)`.
    pub fn forward(&self, z: &[f32; 6]) -> f32 {
        let w = self.width().max(6);
        // Scratch of the common width on the stack (zeroing 256 floats per pass cost 2 % of
        // an evaluation), wider networks on the heap.
        if w <= SMALL_WIDTH {
            let mut a = [0f32; SMALL_WIDTH];
            let mut b = [0f32; SMALL_WIDTH];
            self.forward_in(z, &mut a, &mut b)
        } else if w <= STACK_WIDTH {
            let mut a = [0f32; STACK_WIDTH];
            let mut b = [0f32; STACK_WIDTH];
            self.forward_in(z, &mut a, &mut b)
        } else {
            self.forward_in(z, &mut vec![0f32; w], &mut vec![0f32; w])
        }
    }

    /// `NN(z)` on the portable path only (no AVX), whatever the CPU: the reference the
    /// benches measure the dispatched [`forward`](Self::forward) against (same bits).
    pub fn forward_portable(&self, z: &[f32; 6]) -> f32 {
        let w = self.width().max(6);
        let (mut a, mut b) = (vec![0f32; w], vec![0f32; w]);
        self.forward_body(z, &mut a, &mut b, portable_dots, |p, b| self.activate(p, b))
    }

    /// The forward pass. On x86-64 with AVX the pre-activations use [`dots_avx`], on the
    /// web (SIMD128) `dots_simd128`, else [`dot`] row by row; a first layer of fewer than 8
    /// inputs goes by columns ([`tail_dots`]). All perform the same IEEE operations in the
    /// same order per row (no FMA: Rust never fuses `a * b + c`), so every target returns
    /// the same bits.
    fn forward_in(&self, z: &[f32; 6], a: &mut [f32], b: &mut [f32]) -> f32 {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU supports AVX (checked just above).
            return unsafe { self.forward_avx(z, a, b) };
        }
        #[cfg(all(target_arch = "wasm32", target_feature = "simd128"))]
        return self.forward_cols(z, a, b, dots_simd128, |p, b| self.activate(p, b));
        #[cfg(not(all(target_arch = "wasm32", target_feature = "simd128")))]
        self.forward_cols(z, a, b, portable_dots, |p, b| self.activate(p, b))
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn forward_avx(&self, z: &[f32; 6], a: &mut [f32], b: &mut [f32]) -> f32 {
        self.forward_cols(
            z,
            a,
            b,
            |w_t, h, out| dots_avx(w_t, h, out),
            |pre, bias| activate_avx(pre, bias, self.w0),
        )
    }

    /// [`forward_body`](Self::forward_body) with the first layer from its columns, eight
    /// rows at a time, where it has them.
    #[inline(always)]
    fn forward_cols(
        &self,
        z: &[f32; 6],
        a: &mut [f32],
        b: &mut [f32],
        dots: impl Fn(&[f32], &[f32], &mut [f32]),
        act: impl Fn(&mut [f32], &[f32]),
    ) -> f32 {
        let Some((first, cols)) = self.layers.first().zip(self.first_cols.as_deref()) else {
            return self.forward_body(z, a, b, dots, act);
        };
        let out = &mut a[..first.n_out];
        tail_dots(cols, &z[..first.n_in.min(6)], out);
        act(out, &first.b);
        self.forward_rest(1, first.n_out, a, b, dots, act)
    }

    /// `dots(w_t, h, out)` sets `out[o]` to the dot of row `o` of `w_t` (rows of
    /// `h.len()`) with `h`; `act(pre, bias)` applies [`activate`](Self::activate)'s
    /// `sin(w0 (v + b))` (the same operations, so the same bits, on every path).
    #[inline(always)]
    fn forward_body(
        &self,
        z: &[f32; 6],
        a: &mut [f32],
        b: &mut [f32],
        dots: impl Fn(&[f32], &[f32], &mut [f32]),
        act: impl Fn(&mut [f32], &[f32]),
    ) -> f32 {
        a[..6].copy_from_slice(z);
        self.forward_rest(0, 6, a, b, dots, act)
    }

    /// `sin(w0 (v + b))` over a layer's pre-activations: one pass the compiler vectorises.
    #[inline(always)]
    fn activate(&self, pre: &mut [f32], bias: &[f32]) {
        for (v, b) in pre.iter_mut().zip(bias) {
            *v = sin_f32(self.w0 * (*v + b));
        }
    }

    /// Layers `from..` and the output, from the `n` activations in `a`.
    #[inline(always)]
    fn forward_rest(
        &self,
        from: usize,
        n: usize,
        a: &mut [f32],
        b: &mut [f32],
        dots: impl Fn(&[f32], &[f32], &mut [f32]),
        act: impl Fn(&mut [f32], &[f32]),
    ) -> f32 {
        let (mut a, mut b) = (a, b);
        let mut n = n;
        for l in self.layers.iter().skip(from) {
            // Pre-activations first, then one pass of sines the compiler can vectorise.
            let out = &mut b[..l.n_out];
            debug_assert_eq!(n, l.n_in);
            dots(&l.w_t, &a[..l.n_in], out);
            act(out, &l.b);
            n = l.n_out;
            std::mem::swap(&mut a, &mut b);
        }
        dot(&self.out.w_t[..n], &a[..n]) + self.out.b[0]
    }

    /// `NN(z)` and `∂NN/∂z` (reverse sweep).
    pub fn forward_grad(&self, z: &[f32; 6]) -> (f32, [f32; 6]) {
        let mut acts: Vec<Vec<f32>> = Vec::with_capacity(self.layers.len() + 1);
        let mut coss: Vec<Vec<f32>> = Vec::with_capacity(self.layers.len());
        acts.push(z.to_vec());
        for l in &self.layers {
            let h = acts.last().map(|v| v.as_slice()).unwrap_or(&[]);
            let mut next = vec![0f32; l.n_out];
            let mut c = vec![0f32; l.n_out];
            for o in 0..l.n_out {
                let row = &l.w_t[o * l.n_in..(o + 1) * l.n_in];
                let s = self.w0 * (dot(row, h) + l.b[o]);
                let (sn, cs) = s.sin_cos();
                next[o] = sn;
                c[o] = cs * self.w0;
            }
            acts.push(next);
            coss.push(c);
        }
        let h = acts.last().map(|v| v.as_slice()).unwrap_or(&[]);
        let y = dot(&self.out.w_t[..h.len()], h) + self.out.b[0];
        let mut g: Vec<f32> = self.out.w_t[..h.len()].to_vec();
        for (l, c) in self.layers.iter().zip(&coss).rev() {
            let gs: Vec<f32> = g.iter().zip(c).map(|(a, b)| a * b).collect();
            let mut gin = vec![0f32; l.n_in];
            for (o, gso) in gs.iter().enumerate() {
                let row = &l.w_t[o * l.n_in..(o + 1) * l.n_in];
                for (gi, w) in gin.iter_mut().zip(row) {
                    *gi += gso * w;
                }
            }
            g = gin;
        }
        let mut dz = [0f32; 6];
        for (d, v) in dz.iter_mut().zip(&g) {
            *d = *v;
        }
        (y, dz)
    }
}

/// Widths up to this use stack scratch buffers.
const STACK_WIDTH: usize = 256;

/// Widths up to this (the shipped networks' 64) use small stack scratch buffers.
const SMALL_WIDTH: usize = 64;

/// `sin(x)` in f32 without a libm call: Cody–Waite reduction by 2π to `[-π, π]`, folding
/// to `[-π/2, π/2]`, then the odd Taylor polynomial to `x¹¹` (truncation < 6e-8 there).
/// Absolute error ≤ 1e-6 for `|x| ≤ 1000` (tested against f64), where f32 `sin` itself is
/// only as good as the rounding of `x`.
#[inline(always)]
pub fn sin_f32(x: f32) -> f32 {
    const PI: f32 = std::f32::consts::PI;
    const HALF_PI: f32 = std::f32::consts::FRAC_PI_2;
    let k = (x * SIN_INV_TAU + SIN_MAGIC) - SIN_MAGIC;
    let r = (x - k * SIN_TAU_HI) - k * SIN_TAU_LO;
    // The fold as selects of values computed either way (the same results as branches),
    // so that a loop of sines vectorises.
    let (above, below) = (PI - r, -PI - r);
    let r = if r > HALF_PI {
        above
    } else if r < -HALF_PI {
        below
    } else {
        r
    };
    let r2 = r * r;
    // Horner in `r²` (adding a negative coefficient is subtracting its magnitude: the same
    // IEEE result).
    let p = SIN_POLY[1..].iter().fold(SIN_POLY[0], |p, &c| p * r2 + c);
    r + r * r2 * p
}

const SIN_INV_TAU: f32 = 0.159_154_94;
/// 2π split so that k·TAU_HI is exact for |k| < 2^11.
const SIN_TAU_HI: f32 = 6.281_25;
const SIN_TAU_LO: f32 = 1.935_307_2e-3;
/// Round to nearest by the 1.5·2²³ trick (no libm call without SSE4.1); exact for the
/// |x / 2π| < 2²² that sine networks produce. Beyond that the reduction is meaningless in
/// f32 anyway.
const SIN_MAGIC: f32 = 12_582_912.0;
/// The odd Taylor polynomial's coefficients in `r²`, highest first (`x¹¹` to `x³`).
const SIN_POLY: [f32; 5] = [
    -2.505_210_8e-8,
    2.755_731_9e-6,
    -1.984_127e-4,
    8.333_333e-3,
    -0.166_666_67,
];

/// [`NetF32::activate`] with AVX: `sin(w0 (v + b))` as [`sin_f32`] computes it, lane by
/// lane the same operations (no FMA), so the same bits; four vectors of eight side by side,
/// so that four of the polynomial's dependency chains overlap (one vector at a time, as the
/// compiler vectorised the scalar loop, left the core waiting on each chain's latency).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
fn activate_avx(pre: &mut [f32], bias: &[f32], w0: f32) {
    use std::arch::x86_64::{
        _mm256_add_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_set1_ps, _mm256_storeu_ps,
    };
    let n = pre.len().min(bias.len());
    let w = _mm256_set1_ps(w0);
    let mut i = 0;
    while i + 32 <= n {
        // SAFETY: i + 32 <= n: every load and store stays within `pre` and `bias`.
        unsafe {
            let (p, b) = (pre.as_mut_ptr().add(i), bias.as_ptr().add(i));
            let x: [_; 4] = std::array::from_fn(|j| {
                _mm256_mul_ps(
                    w,
                    _mm256_add_ps(_mm256_loadu_ps(p.add(8 * j)), _mm256_loadu_ps(b.add(8 * j))),
                )
            });
            let y = x.map(|x| sin8_avx(x));
            for (j, y) in y.into_iter().enumerate() {
                _mm256_storeu_ps(p.add(8 * j), y);
            }
        }
        i += 32;
    }
    while i + 8 <= n {
        // SAFETY: i + 8 <= n, as above.
        unsafe {
            let (p, b) = (pre.as_mut_ptr().add(i), bias.as_ptr().add(i));
            let x = _mm256_mul_ps(w, _mm256_add_ps(_mm256_loadu_ps(p), _mm256_loadu_ps(b)));
            _mm256_storeu_ps(p, sin8_avx(x));
        }
        i += 8;
    }
    for (v, b) in pre[i..n].iter_mut().zip(&bias[i..n]) {
        *v = sin_f32(w0 * (*v + b));
    }
}

/// [`sin_f32`] on eight lanes: its constants and its operations in its order (the fold's
/// branches as the same selects), so each lane's bits are `sin_f32`'s.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
fn sin8_avx(x: std::arch::x86_64::__m256) -> std::arch::x86_64::__m256 {
    use std::arch::x86_64::{
        _CMP_GT_OQ, _CMP_LT_OQ, _mm256_add_ps, _mm256_blendv_ps, _mm256_cmp_ps, _mm256_mul_ps,
        _mm256_set1_ps, _mm256_sub_ps,
    };
    let c = _mm256_set1_ps;
    let k = _mm256_sub_ps(
        _mm256_add_ps(_mm256_mul_ps(x, c(SIN_INV_TAU)), c(SIN_MAGIC)),
        c(SIN_MAGIC),
    );
    let r = _mm256_sub_ps(
        _mm256_sub_ps(x, _mm256_mul_ps(k, c(SIN_TAU_HI))),
        _mm256_mul_ps(k, c(SIN_TAU_LO)),
    );
    let pi = std::f32::consts::PI;
    let half_pi = std::f32::consts::FRAC_PI_2;
    let above = _mm256_sub_ps(c(pi), r);
    let below = _mm256_sub_ps(c(-pi), r);
    let inner = _mm256_blendv_ps(r, below, _mm256_cmp_ps::<_CMP_LT_OQ>(r, c(-half_pi)));
    let r = _mm256_blendv_ps(inner, above, _mm256_cmp_ps::<_CMP_GT_OQ>(r, c(half_pi)));
    let r2 = _mm256_mul_ps(r, r);
    let p = SIN_POLY[1..].iter().fold(c(SIN_POLY[0]), |p, &ck| {
        _mm256_add_ps(_mm256_mul_ps(p, r2), c(ck))
    });
    _mm256_add_ps(r, _mm256_mul_ps(_mm256_mul_ps(r, r2), p))
}

/// Every row's [`dot`] (rows of `h.len()` in `w_t`).
fn portable_dots(w_t: &[f32], h: &[f32], out: &mut [f32]) {
    for (o, y) in out.iter_mut().enumerate() {
        *y = dot(&w_t[o * h.len()..(o + 1) * h.len()], h);
    }
}

/// [`dots_avx`] in SIMD128 (the web): four rows at a time, each row's eight accumulators
/// in two registers (lanes 0–3 and 4–7), so each chunk of `h` is loaded once for four
/// rows; the pairs `acc_j + acc_{j+4}` are one vector add, then `(p0 + p1) + (p2 + p3)`
/// and the tail: per row [`dot`]'s operations in its order, so the same bits.
#[cfg(all(target_arch = "wasm32", target_feature = "simd128"))]
fn dots_simd128(w_t: &[f32], h: &[f32], out: &mut [f32]) {
    use std::arch::wasm32::{f32x4_add, f32x4_extract_lane, f32x4_splat};
    match h.len() {
        64 => return dots_fixed_simd128::<64>(w_t, h, out),
        128 => return dots_fixed_simd128::<128>(w_t, h, out),
        256 => return dots_fixed_simd128::<256>(w_t, h, out),
        _ => {}
    }
    let n = h.len();
    let chunks = n / 8;
    let rows = out.len().min(w_t.len() / n.max(1));
    let mut o = 0;
    while o + 4 <= rows {
        let (mut lo, mut hi) = ([f32x4_splat(0.0); 4], [f32x4_splat(0.0); 4]);
        for c in 0..chunks {
            // SAFETY: 8 * c + 8 <= n: the loads stay within `h` and within each of the
            // four rows of `w_t` (rows o..o + 4 <= rows <= w_t.len() / n).
            unsafe { accumulate4_simd128(&mut lo, &mut hi, w_t, h, o * n, n, 8 * c) };
        }
        for r in 0..4 {
            let p = f32x4_add(lo[r], hi[r]);
            let s = (f32x4_extract_lane::<0>(p) + f32x4_extract_lane::<1>(p))
                + (f32x4_extract_lane::<2>(p) + f32x4_extract_lane::<3>(p));
            out[o + r] = tail(s, &w_t[(o + r) * n..(o + r + 1) * n], h, 8 * chunks);
        }
        o += 4;
    }
    for (k, y) in out.iter_mut().enumerate().take(rows).skip(o) {
        *y = dot(&w_t[k * n..(k + 1) * n], h);
    }
}

/// One chunk of eight columns (`c..c + 8`) of four rows (`row0`, `row0 + n`, `row0 + 2n`,
/// `row0 + 3n` in `w_t`) against `h`, into each row's accumulators (lanes 0–3 in `lo`, 4–7
/// in `hi`): the step of [`dots_simd128`] and [`dots_fixed_simd128`], so one place for it.
///
/// # Safety
/// `c + 8 <= h.len()` and `row0 + 3 * n + c + 8 <= w_t.len()` (v128_load has no alignment
/// requirement).
#[cfg(all(target_arch = "wasm32", target_feature = "simd128"))]
#[inline(always)]
unsafe fn accumulate4_simd128(
    lo: &mut [std::arch::wasm32::v128; 4],
    hi: &mut [std::arch::wasm32::v128; 4],
    w_t: &[f32],
    h: &[f32],
    row0: usize,
    n: usize,
    c: usize,
) {
    use std::arch::wasm32::{f32x4_add, f32x4_mul, v128, v128_load};
    // SAFETY: the caller's bounds keep every load inside `h` and `w_t`.
    unsafe {
        let hp = h.as_ptr().add(c);
        let (h_lo, h_hi) = (
            v128_load(hp as *const v128),
            v128_load(hp.add(4) as *const v128),
        );
        for r in 0..4 {
            let wp = w_t.as_ptr().add(row0 + r * n + c);
            lo[r] = f32x4_add(lo[r], f32x4_mul(v128_load(wp as *const v128), h_lo));
            hi[r] = f32x4_add(hi[r], f32x4_mul(v128_load(wp.add(4) as *const v128), h_hi));
        }
    }
}

/// [`dots_simd128`] for rows of a width `N` known when compiling (a multiple of 8): every
/// offset a constant, and each four rows' sums by a 4×4 transpose of their pairs
/// ([`finish4_t_avx`]'s shuffles) instead of lane extracts, stored as one vector. Per row
/// [`dot`]'s operations in its order, so the same bits.
#[cfg(all(target_arch = "wasm32", target_feature = "simd128"))]
fn dots_fixed_simd128<const N: usize>(w_t: &[f32], h: &[f32], out: &mut [f32]) {
    use std::arch::wasm32::{f32x4_add, f32x4_splat, i32x4_shuffle, v128, v128_store};
    let Some(h) = h.get(..N) else { return };
    let rows = out.len().min(w_t.len() / N);
    let mut o = 0;
    while o + 4 <= rows {
        let (mut lo, mut hi) = ([f32x4_splat(0.0); 4], [f32x4_splat(0.0); 4]);
        for c in 0..N / 8 {
            // SAFETY: 8 * c + 8 <= N = h.len(), and (o + r) * N + 8 * c + 8 <= rows * N <=
            // w_t.len() for r < 4, since o + 4 <= rows.
            unsafe { accumulate4_simd128(&mut lo, &mut hi, w_t, h, o * N, N, 8 * c) };
        }
        let p: [v128; 4] = std::array::from_fn(|r| f32x4_add(lo[r], hi[r]));
        let (t0, t1) = (
            i32x4_shuffle::<0, 4, 1, 5>(p[0], p[1]),
            i32x4_shuffle::<0, 4, 1, 5>(p[2], p[3]),
        );
        let (t2, t3) = (
            i32x4_shuffle::<2, 6, 3, 7>(p[0], p[1]),
            i32x4_shuffle::<2, 6, 3, 7>(p[2], p[3]),
        );
        let (c0, c1) = (
            i32x4_shuffle::<0, 1, 4, 5>(t0, t1),
            i32x4_shuffle::<2, 3, 6, 7>(t0, t1),
        );
        let (c2, c3) = (
            i32x4_shuffle::<0, 1, 4, 5>(t2, t3),
            i32x4_shuffle::<2, 3, 6, 7>(t2, t3),
        );
        let sums = f32x4_add(f32x4_add(c0, c1), f32x4_add(c2, c3));
        // SAFETY: o + 4 <= rows <= out.len(); v128_store has no alignment requirement.
        unsafe { v128_store(out.as_mut_ptr().add(o) as *mut v128, sums) };
        o += 4;
    }
    for (k, y) in out.iter_mut().enumerate().take(rows).skip(o) {
        *y = dot(&w_t[k * N..(k + 1) * N], h);
    }
}

/// [`dot`] with the eight accumulators in one AVX register: the same products, sums and
/// final combination, so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
fn dot_avx(a: &[f32], b: &[f32]) -> f32 {
    use std::arch::x86_64::{_mm256_add_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_setzero_ps};
    let n = a.len().min(b.len());
    let chunks = n / 8;
    let mut acc = _mm256_setzero_ps();
    for c in 0..chunks {
        // SAFETY: 8 * c + 8 <= n, within both slices.
        let (va, vb) = unsafe {
            (
                _mm256_loadu_ps(a.as_ptr().add(8 * c)),
                _mm256_loadu_ps(b.as_ptr().add(8 * c)),
            )
        };
        acc = _mm256_add_ps(acc, _mm256_mul_ps(va, vb));
    }
    finish_avx(acc, a, b, 8 * chunks)
}

/// Every row's [`dot_avx`] (rows of `h.len()` in `w_t`). Rows of 64, 128 or 256 (the
/// trained widths) go to [`dots_fixed_avx`]; others four rows at a time: four independent
/// accumulator chains share each load of `h`. Per row the operations are [`dot`]'s, in its
/// order.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
fn dots_avx(w_t: &[f32], h: &[f32], out: &mut [f32]) {
    use std::arch::x86_64::{
        __m256, _mm256_add_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_setzero_ps,
    };
    match h.len() {
        64 => return dots_fixed_avx::<64>(w_t, h, out),
        128 => return dots_fixed_avx::<128>(w_t, h, out),
        256 => return dots_fixed_avx::<256>(w_t, h, out),
        _ => {}
    }
    let n = h.len();
    let chunks = n / 8;
    let rows = out.len().min(w_t.len() / n.max(1));
    let mut o = 0;
    while o + 4 <= rows {
        let mut acc: [__m256; 4] = [_mm256_setzero_ps(); 4];
        for c in 0..chunks {
            // SAFETY: 8 * c + 8 <= n, within `h` and within each of the four rows.
            unsafe {
                let vh = _mm256_loadu_ps(h.as_ptr().add(8 * c));
                for (r, acc) in acc.iter_mut().enumerate() {
                    let vw = _mm256_loadu_ps(w_t.as_ptr().add((o + r) * n + 8 * c));
                    *acc = _mm256_add_ps(*acc, _mm256_mul_ps(vw, vh));
                }
            }
        }
        let sums = finish4_avx(&acc);
        for (r, s) in sums.into_iter().enumerate() {
            let row = &w_t[(o + r) * n..(o + r + 1) * n];
            out[o + r] = tail(s, row, h, 8 * chunks);
        }
        o += 4;
    }
    for (k, y) in out.iter_mut().enumerate().take(rows).skip(o) {
        *y = dot_avx(&w_t[k * n..(k + 1) * n], h);
    }
}

/// [`dots_avx`] for rows of a width `N` known when compiling (a multiple of 8, so no
/// tails): eight rows at a time, eight accumulator chains sharing each load of `h`, every
/// offset a constant, and each four rows' sums from [`finish4_t_avx`]'s transpose. Per row
/// the operations are [`dot`]'s, in its order, so the same bits. 1.2× the four-row loop
/// on a 64-wide pass (eight rows with the width known only at run time read 0.83×: the
/// constant offsets are what count).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
fn dots_fixed_avx<const N: usize>(w_t: &[f32], h: &[f32], out: &mut [f32]) {
    use std::arch::x86_64::{
        __m256, _mm_storeu_ps, _mm256_add_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_setzero_ps,
    };
    const R: usize = 8;
    debug_assert_eq!(N % 8, 0);
    let Some(h) = h.get(..N) else { return };
    let rows = out.len().min(w_t.len() / N);
    let mut o = 0;
    while o + R <= rows {
        let mut acc: [__m256; R] = [_mm256_setzero_ps(); R];
        for c in 0..N / 8 {
            // SAFETY: 8 * c + 8 <= N = h.len(), and (o + r) * N + 8 * c + 8 <= rows * N <=
            // w_t.len() for r < R, since o + R <= rows.
            unsafe {
                let vh = _mm256_loadu_ps(h.as_ptr().add(8 * c));
                for (r, acc) in acc.iter_mut().enumerate() {
                    let vw = _mm256_loadu_ps(w_t.as_ptr().add((o + r) * N + 8 * c));
                    *acc = _mm256_add_ps(*acc, _mm256_mul_ps(vw, vh));
                }
            }
        }
        let (lo, hi) = acc.split_at(4);
        for (g, four) in [lo, hi].into_iter().enumerate() {
            let sums = finish4_t_avx([four[0], four[1], four[2], four[3]]);
            // SAFETY: o + 4 * g + 4 <= o + R <= rows <= out.len().
            unsafe { _mm_storeu_ps(out.as_mut_ptr().add(o + 4 * g), sums) };
        }
        o += R;
    }
    for (k, y) in out.iter_mut().enumerate().take(rows).skip(o) {
        *y = dot_avx(&w_t[k * N..(k + 1) * N], h);
    }
}

/// [`finish4_avx`]'s sums by a 4×4 transpose instead of horizontal adds: with the pairs
/// `P_r = [p0, p1, p2, p3]` of row `r` and `T_j = [P0_j, P1_j, P2_j, P3_j]`,
/// `(T0 + T1) + (T2 + T3)` is each row's `(p0 + p1) + (p2 + p3)`, the same additions.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
fn finish4_t_avx(acc: [std::arch::x86_64::__m256; 4]) -> std::arch::x86_64::__m128 {
    use std::arch::x86_64::{
        _mm_add_ps, _mm_movehl_ps, _mm_movelh_ps, _mm_unpackhi_ps, _mm_unpacklo_ps,
        _mm256_castps256_ps128, _mm256_extractf128_ps,
    };
    let p = acc.map(|a| _mm_add_ps(_mm256_castps256_ps128(a), _mm256_extractf128_ps(a, 1)));
    let (t0, t1) = (_mm_unpacklo_ps(p[0], p[1]), _mm_unpacklo_ps(p[2], p[3]));
    let (t2, t3) = (_mm_unpackhi_ps(p[0], p[1]), _mm_unpackhi_ps(p[2], p[3]));
    let (c0, c1) = (_mm_movelh_ps(t0, t1), _mm_movehl_ps(t1, t0));
    let (c2, c3) = (_mm_movelh_ps(t2, t3), _mm_movehl_ps(t3, t2));
    _mm_add_ps(_mm_add_ps(c0, c1), _mm_add_ps(c2, c3))
}

/// [`finish_avx`]'s pairwise combination for four rows at once, by horizontal adds:
/// `hadd(a, b) = [a0 + a1, a2 + a3, b0 + b1, b2 + b3]`, so two rounds give each row
/// `(p0 + p1) + (p2 + p3)` of its pairs `p_j = acc_j + acc_{j+4}`, the same additions.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
fn finish4_avx(acc: &[std::arch::x86_64::__m256; 4]) -> [f32; 4] {
    use std::arch::x86_64::{
        _mm_add_ps, _mm_hadd_ps, _mm_storeu_ps, _mm256_castps256_ps128, _mm256_extractf128_ps,
    };
    let pairs = acc.map(|a| _mm_add_ps(_mm256_castps256_ps128(a), _mm256_extractf128_ps(a, 1)));
    let sums = _mm_hadd_ps(
        _mm_hadd_ps(pairs[0], pairs[1]),
        _mm_hadd_ps(pairs[2], pairs[3]),
    );
    let mut s = [0f32; 4];
    // SAFETY: `s` holds four f32.
    unsafe { _mm_storeu_ps(s.as_mut_ptr(), sums) };
    s
}

/// `s` plus the products of `a` and `b` from element `from` on, in order ([`dot`]'s tail).
#[inline(always)]
fn tail(mut s: f32, a: &[f32], b: &[f32], from: usize) -> f32 {
    for i in from..a.len().min(b.len()) {
        s += a[i] * b[i];
    }
    s
}

/// Every row's [`dot`] for rows shorter than 8 (tails only: `+0` plus each product in
/// order), from the weights by column (`cols[i * rows + o]`), eight rows side by side (one
/// AVX register, or two 128-bit lanes on the web).
#[inline(always)]
fn tail_dots(cols: &[f32], h: &[f32], out: &mut [f32]) {
    let rows = out.len();
    // The first layer of the trained chains: six inputs into 64, 128 or 256.
    if h.len() == 6 {
        let fixed = match rows {
            64 => tail_dots_fixed::<6, 64>(cols, h, out),
            128 => tail_dots_fixed::<6, 128>(cols, h, out),
            256 => tail_dots_fixed::<6, 256>(cols, h, out),
            _ => false,
        };
        if fixed {
            return;
        }
    }
    debug_assert!(cols.len() >= h.len() * rows);
    let mut groups = out.chunks_exact_mut(8);
    for (g, y) in (&mut groups).enumerate() {
        let mut s = [0f32; 8];
        for (i, x) in h.iter().enumerate() {
            let Some(w) = cols.get(i * rows + 8 * g..i * rows + 8 * g + 8) else {
                continue;
            };
            for (s, w) in s.iter_mut().zip(w) {
                *s += w * x;
            }
        }
        y.copy_from_slice(&s);
    }
    let done = rows - groups.into_remainder().len();
    for (o, y) in out.iter_mut().enumerate().skip(done) {
        *y = h.iter().enumerate().fold(0.0, |s, (i, x)| {
            s + cols.get(i * rows + o).copied().unwrap_or(0.0) * x
        });
    }
}

/// [`tail_dots`] for `I` inputs into `O` rows known when compiling (`O` a multiple of 8):
/// the same sums in the same order, without the bounds checks of a run-time shape. `false`
/// (nothing written) when the slices are shorter than that shape.
#[inline(always)]
fn tail_dots_fixed<const I: usize, const O: usize>(
    cols: &[f32],
    h: &[f32],
    out: &mut [f32],
) -> bool {
    let (Some(cols), Some(h), Some(out)) = (cols.get(..I * O), h.get(..I), out.get_mut(..O)) else {
        return false;
    };
    for g in 0..O / 8 {
        let mut s = [0f32; 8];
        for (i, x) in h.iter().enumerate() {
            let w = &cols[i * O + 8 * g..i * O + 8 * g + 8];
            for (s, w) in s.iter_mut().zip(w) {
                *s += w * x;
            }
        }
        out[8 * g..8 * g + 8].copy_from_slice(&s);
    }
    true
}

/// The end of [`dot`] from its eight accumulators in one register: the pairwise
/// combination, then the tail from element `from` on.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
fn finish_avx(acc: std::arch::x86_64::__m256, a: &[f32], b: &[f32], from: usize) -> f32 {
    use std::arch::x86_64::{
        _mm_add_ps, _mm_storeu_ps, _mm256_castps256_ps128, _mm256_extractf128_ps,
    };
    // [acc0 + acc4, acc1 + acc5, acc2 + acc6, acc3 + acc7], as in `dot`.
    let pairs = _mm_add_ps(_mm256_castps256_ps128(acc), _mm256_extractf128_ps(acc, 1));
    let mut p = [0f32; 4];
    // SAFETY: `p` holds four f32.
    unsafe { _mm_storeu_ps(p.as_mut_ptr(), pairs) };
    tail((p[0] + p[1]) + (p[2] + p[3]), a, b, from)
}

#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    // Eight accumulators let the compiler vectorise (two 4-lane chains); the order is
    // fixed, so results are deterministic on every target.
    let mut acc = [0f32; 8];
    let chunks = a.len().min(b.len()) / 8;
    for (ca, cb) in a.chunks_exact(8).zip(b.chunks_exact(8)).take(chunks) {
        for r in 0..8 {
            acc[r] += ca[r] * cb[r];
        }
    }
    let s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    tail(s, a, b, 8 * chunks)
}

#[cfg(test)]
mod tests {
    use super::sin_f32;

    /// The AVX dot is the portable one, bit for bit, for every length (the tails too) and
    /// for values of mixed sign and magnitude, where the summation order shows.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx_dot_is_bit_identical_to_the_portable_dot() {
        if !std::arch::is_x86_feature_detected!("avx") {
            return; // nothing to compare on this CPU: only the portable path runs
        }
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let m = (state >> 40) as f32 / (1u64 << 24) as f32 - 0.5;
            m * 10f32.powi((state % 7) as i32 - 3)
        };
        for n in 0..=131 {
            let a: Vec<f32> = (0..n).map(|_| next()).collect();
            let b: Vec<f32> = (0..n).map(|_| next()).collect();
            // SAFETY: AVX is available (checked above).
            let fast = unsafe { super::dot_avx(&a, &b) };
            assert_eq!(fast.to_bits(), super::dot(&a, &b).to_bits(), "length {n}");
        }
        // Whole layers: four rows at a time, or eight at the fixed widths, plus the
        // remainder rows.
        for rows in 0..=19 {
            for n in [1, 6, 8, 13, 64, 67, 128, 256] {
                let w: Vec<f32> = (0..rows * n).map(|_| next()).collect();
                let h: Vec<f32> = (0..n).map(|_| next()).collect();
                let mut out = vec![f32::NAN; rows];
                // SAFETY: AVX is available (checked above).
                unsafe { super::dots_avx(&w, &h, &mut out) };
                for (o, y) in out.iter().enumerate() {
                    let want = super::dot(&w[o * n..(o + 1) * n], &h);
                    assert_eq!(y.to_bits(), want.to_bits(), "{rows} rows of {n}, row {o}");
                }
            }
        }
    }

    /// The dispatched pass (on x86-64 with AVX: the first layer by columns, the others
    /// with the four-row horizontal finish) and the web's (the first layer by columns,
    /// then row by row) give the portable pass's bits, for networks
    /// whose widths are and are not multiples of 4 and 8.
    #[test]
    fn dispatched_forward_is_bit_identical_to_the_portable_pass() {
        use super::{DenseF32, NetF32};
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
        };
        for (n_first, widths) in [
            (6, vec![64, 64, 64]),
            (6, vec![13, 27]),
            (6, vec![8]),
            (6, vec![3]),
        ] {
            let mut layers = Vec::new();
            let mut n_in = n_first;
            for &n_out in &widths {
                layers.push(DenseF32 {
                    n_in,
                    n_out,
                    w_t: (0..n_in * n_out).map(|_| next()).collect(),
                    b: (0..n_out).map(|_| next()).collect(),
                });
                n_in = n_out;
            }
            let out = DenseF32 {
                n_in,
                n_out: 1,
                w_t: (0..n_in).map(|_| next()).collect(),
                b: vec![next()],
            };
            let net = NetF32::new(layers, out, 30.0);
            for _ in 0..200 {
                let z: [f32; 6] = std::array::from_fn(|_| next());
                let (fast, portable) = (net.forward(&z), net.forward_portable(&z));
                assert_eq!(
                    fast.to_bits(),
                    portable.to_bits(),
                    "{n_first} -> {widths:?}"
                );
                // The web's path (the first layer by columns, then row by row), here too.
                let (mut a, mut b) = (vec![0f32; 64], vec![0f32; 64]);
                let web = net.forward_cols(&z, &mut a, &mut b, super::portable_dots, |p, b| {
                    net.activate(p, b)
                });
                assert_eq!(web.to_bits(), portable.to_bits(), "web: {widths:?}");
            }
        }
    }

    /// The AVX activation is `sin_f32(w0 (v + b))` bit for bit: every length (the vector
    /// groups of 32 and 8 and the scalar tail), values over and beyond the sine networks'
    /// range, the fold's edges at ±π/2, zeros, infinities and NaN.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx_activation_is_bit_identical_to_the_scalar_sine() {
        if !std::arch::is_x86_feature_detected!("avx") {
            return; // nothing to compare on this CPU: only the portable path runs
        }
        let half_pi = std::f32::consts::FRAC_PI_2;
        let mut special = vec![
            0.0,
            -0.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            f32::MAX,
            f32::MIN_POSITIVE,
            1e30,
            -1e7,
        ];
        for c in [
            half_pi,
            -half_pi,
            std::f32::consts::PI,
            -std::f32::consts::PI,
        ] {
            let mut v = c;
            for _ in 0..4 {
                special.push(v);
                v = f32::from_bits(v.to_bits() + 1);
            }
            let mut v = c;
            for _ in 0..4 {
                v = f32::from_bits(v.to_bits() - 1);
                special.push(v);
            }
        }
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32 - 0.5
        };
        let mut values: Vec<f32> = special.clone();
        values.extend((0..200_000).map(|k| next() * [2.0, 20.0, 200.0, 2000.0][k % 4]));
        for w0 in [1.0f32, 30.0] {
            for n in (0..=80).chain([values.len()]) {
                let pre: Vec<f32> = values.iter().cycle().skip(3 * n).take(n).copied().collect();
                let bias: Vec<f32> = (0..n).map(|_| next() * 0.1).collect();
                let mut fast = pre.clone();
                // SAFETY: the CPU supports AVX (checked above).
                unsafe { super::activate_avx(&mut fast, &bias, w0) };
                for ((f, p), b) in fast.iter().zip(&pre).zip(&bias) {
                    let want = sin_f32(w0 * (p + b));
                    assert!(
                        f.to_bits() == want.to_bits() || (f.is_nan() && want.is_nan()),
                        "sin({w0} ({p} + {b})): {f} against {want} (n = {n})"
                    );
                }
            }
        }
    }

    #[test]
    fn fast_sine_matches_f64_sine() {
        let mut worst = 0f64;
        let n = 2_000_000;
        for i in 0..=n {
            let x = -1000.0 + 2000.0 * i as f64 / n as f64;
            let xf = x as f32;
            let e = (sin_f32(xf) as f64 - (xf as f64).sin()).abs();
            worst = worst.max(e);
        }
        assert!(worst < 1e-6, "max error {worst:e}");
        assert_eq!(sin_f32(0.0), 0.0);
        assert!((sin_f32(std::f32::consts::FRAC_PI_2) - 1.0).abs() < 1e-6);
    }
}
