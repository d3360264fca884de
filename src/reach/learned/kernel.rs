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
        let w = self.width();
        let mut a = vec![0f32; w.max(6)];
        let mut b = vec![0f32; w.max(6)];
        a[..6].copy_from_slice(z);
        let mut n = 6;
        for l in &self.layers {
            for (o, out) in b.iter_mut().enumerate().take(l.n_out) {
                let row = &l.w_t[o * l.n_in..(o + 1) * l.n_in];
                let s = dot(row, &a[..n]) + l.b[o];
                *out = (self.w0 * s).sin();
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

#[inline]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    // Four accumulators let the compiler vectorise; the order is fixed, so results are
    // deterministic on every target.
    let mut acc = [0f32; 4];
    let chunks = a.len() / 4;
    for c in 0..chunks {
        for r in 0..4 {
            acc[r] += a[4 * c + r] * b[4 * c + r];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for i in 4 * chunks..a.len().min(b.len()) {
        s += a[i] * b[i];
    }
    s
}
