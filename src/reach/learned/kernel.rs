//! A dedicated f32 inference kernel over the same weights as the burn networks: no tensor
//! dispatch, no allocation per query beyond two scratch buffers, fast for the handful of
//! queries per control step the controllers make (and identical on wasm32).

use super::network::DenseF32;

/// One sine network in plain f32.
#[derive(Clone, Debug)]
pub struct NetF32 {
    pub layers: Vec<DenseF32>,
    pub out: DenseF32,
    pub w0: f32,
}

impl NetF32 {
    fn width(&self) -> usize {
        self.layers.iter().map(|l| l.n_out).max().unwrap_or(0)
    }

    /// `NN(z)`.
    pub fn forward(&self, z: &[f32; 6]) -> f32 {
        let w = self.width().max(6);
        if w <= STACK_WIDTH {
            let mut a = [0f32; STACK_WIDTH];
            let mut b = [0f32; STACK_WIDTH];
            self.forward_in(z, &mut a, &mut b)
        } else {
            self.forward_in(z, &mut vec![0f32; w], &mut vec![0f32; w])
        }
    }

    fn forward_in(&self, z: &[f32; 6], a: &mut [f32], b: &mut [f32]) -> f32 {
        let (mut a, mut b) = (a, b);
        a[..6].copy_from_slice(z);
        let mut n = 6;
        for l in &self.layers {
            // Pre-activations first, then one pass of sines the compiler can vectorise.
            for (o, out) in b.iter_mut().enumerate().take(l.n_out) {
                let row = &l.w_t[o * l.n_in..(o + 1) * l.n_in];
                *out = self.w0 * (dot(row, &a[..n]) + l.b[o]);
            }
            for v in b[..l.n_out].iter_mut() {
                *v = sin_f32(*v);
            }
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

/// `sin(x)` in f32 without a libm call: Cody–Waite reduction by 2π to `[-π, π]`, folding
/// to `[-π/2, π/2]`, then the odd Taylor polynomial to `x¹¹` (truncation < 6e-8 there).
/// Absolute error ≤ 1e-6 for `|x| ≤ 1000` (tested against f64), where f32 `sin` itself is
/// only as good as the rounding of `x`.
#[inline]
pub fn sin_f32(x: f32) -> f32 {
    const INV_TAU: f32 = 0.159_154_94;
    // 2π split so that k·TAU_HI is exact for |k| < 2^11.
    const TAU_HI: f32 = 6.281_25;
    const TAU_LO: f32 = 1.935_307_2e-3;
    const PI: f32 = std::f32::consts::PI;
    const HALF_PI: f32 = std::f32::consts::FRAC_PI_2;
    // Round to nearest by the 1.5·2²³ trick (no libm call without SSE4.1); exact for the
    // |x / 2π| < 2²² that sine networks produce. Beyond that the reduction is meaningless
    // in f32 anyway.
    const MAGIC: f32 = 12_582_912.0;
    let k = (x * INV_TAU + MAGIC) - MAGIC;
    let mut r = (x - k * TAU_HI) - k * TAU_LO;
    if r > HALF_PI {
        r = PI - r;
    } else if r < -HALF_PI {
        r = -PI - r;
    }
    let r2 = r * r;
    let p = -2.505_210_8e-8f32;
    let p = p * r2 + 2.755_731_9e-6;
    let p = p * r2 - 1.984_127e-4;
    let p = p * r2 + 8.333_333e-3;
    let p = p * r2 - 0.166_666_67;
    r + r * r2 * p
}

#[inline]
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
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for i in 8 * chunks..a.len().min(b.len()) {
        s += a[i] * b[i];
    }
    s
}

#[cfg(test)]
mod tests {
    use super::sin_f32;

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
