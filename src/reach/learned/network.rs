//! The sine network `sin(w0 (W z + b))` in burn, its DeepReach initialisation, and the
//! hand-built reverse sweep that gives `∂NN/∂z` from ordinary tensor ops (burn's autodiff is
//! first order: a loss containing `∂NN/∂z` built this way still backpropagates once).

use burn::nn::Linear;
use burn::prelude::*;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// Number of network inputs: `(t, q1, q2, dq1, dq2, β)`, each normalised to `[-1, 1]`.
pub const N_INPUTS: usize = 6;

/// One sine MLP: `layers.len()` sine layers of equal width, then a linear output.
#[derive(Module, Debug)]
pub struct SineNet {
    /// The sine layers, first to last.
    pub layers: Vec<Linear>,
    /// The linear output layer (one output).
    pub out: Linear,
}

/// The K networks of the Seq2seq chain (one record holds them all).
#[derive(Module, Debug)]
pub struct ChainModule {
    /// One network per sub-interval, in time order.
    pub nets: Vec<SineNet>,
}

fn linear_from(w: Vec<f32>, b: Vec<f32>, n_in: usize, n_out: usize, device: &Device) -> Linear {
    Linear {
        weight: burn::module::Param::from_tensor(Tensor::<2>::from_data(
            TensorData::new(w, [n_in, n_out]),
            device,
        )),
        bias: Some(burn::module::Param::from_tensor(Tensor::<1>::from_data(
            TensorData::new(b, [n_out]),
            device,
        ))),
    }
}

impl SineNet {
    /// DeepReach/SIREN initialisation, seeded: first layer `U(-1/n_in, 1/n_in)`, later layers
    /// (and the output) `U(-sqrt(6/n_in)/w0, +)`, biases `U(-1/sqrt(n_in), +)`.
    pub fn init(width: usize, n_layers: usize, w0: f64, seed: u64, device: &Device) -> Self {
        let mut rng = Pcg64::seed_from_u64(seed);
        let mut make = |n_in: usize, n_out: usize, first: bool| {
            let a = if first {
                1.0 / n_in as f64
            } else {
                (6.0 / n_in as f64).sqrt() / w0
            };
            let kb = 1.0 / (n_in as f64).sqrt();
            let w: Vec<f32> = (0..n_in * n_out)
                .map(|_| rng.random_range(-a..a) as f32)
                .collect();
            let b: Vec<f32> = (0..n_out)
                .map(|_| rng.random_range(-kb..kb) as f32)
                .collect();
            linear_from(w, b, n_in, n_out, device)
        };
        let layers = (0..n_layers.max(1))
            .map(|i| {
                let n_in = if i == 0 { N_INPUTS } else { width };
                make(n_in, width, i == 0)
            })
            .collect();
        let out = make(width, 1, false);
        Self { layers, out }
    }

    /// Plain forward: `z` `[B, 6]` → `[B, 1]`.
    pub fn forward(&self, z: Tensor<2>, w0: f64) -> Tensor<2> {
        let mut h = z;
        for layer in &self.layers {
            h = layer.forward(h).mul_scalar(w0).sin();
        }
        self.out.forward(h)
    }

    /// Forward and the input gradient of the first `n_grad` rows: returns `(y [B, 1],
    /// dy/dz [n_grad, 6])`. The sweep runs backwards through the layers,
    /// `g ← (g ⊙ w0 cos(w0 s)) Wᵀ`, all ordinary ops, so it stays differentiable once.
    pub fn forward_with_grad(
        &self,
        z: Tensor<2>,
        w0: f64,
        n_grad: usize,
    ) -> (Tensor<2>, Tensor<2>) {
        let mut h = z;
        let mut pre = Vec::with_capacity(self.layers.len());
        for layer in &self.layers {
            let s = layer.forward(h).mul_scalar(w0);
            pre.push(s.clone().narrow(0, 0, n_grad));
            h = s.sin();
        }
        let y = self.out.forward(h);
        // dy/dh_L = W_outᵀ broadcast over rows.
        let w_out = self.out.weight.val(); // [W, 1]
        let mut g = w_out.transpose().repeat_dim(0, n_grad); // [n, W]
        for (layer, s) in self.layers.iter().zip(pre).rev() {
            g = g * s.cos().mul_scalar(w0);
            g = g.matmul(layer.weight.val().transpose());
        }
        (y, g)
    }
}

impl ChainModule {
    /// `k` freshly initialised networks of `n_layers` sine layers of `width`; network `i` is seeded from `seed` and `i`.
    pub fn init(
        k: usize,
        width: usize,
        n_layers: usize,
        w0: f64,
        seed: u64,
        device: &Device,
    ) -> Self {
        let nets = (0..k)
            .map(|i| {
                SineNet::init(
                    width,
                    n_layers,
                    w0,
                    seed.wrapping_add(i as u64 * 7919),
                    device,
                )
            })
            .collect();
        Self { nets }
    }
}

/// Plain f32 weights of one dense layer, row-major `[n_in][n_out]` as burn stores them.
#[derive(Clone, Debug)]
pub struct DenseF32 {
    /// Number of inputs.
    pub n_in: usize,
    /// Number of outputs.
    pub n_out: usize,
    /// Transposed to `[n_out][n_in]` for a cache-friendly dot per output.
    pub w_t: Vec<f32>,
    /// Bias per output.
    pub b: Vec<f32>,
}

/// Reads a burn `Linear` into plain f32 weights (None if a tensor has an unexpected shape).
pub fn dense_from_linear(lin: &Linear) -> Option<DenseF32> {
    let w = lin.weight.val();
    let [n_in, n_out] = w.dims();
    let wv: Vec<f32> = w.into_data().convert::<f32>().try_to_vec::<f32>().ok()?;
    let b: Vec<f32> = match &lin.bias {
        Some(b) => b
            .val()
            .into_data()
            .convert::<f32>()
            .try_to_vec::<f32>()
            .ok()?,
        None => vec![0.0; n_out],
    };
    if wv.len() != n_in * n_out || b.len() != n_out {
        return None;
    }
    let mut w_t = vec![0.0f32; n_in * n_out];
    for i in 0..n_in {
        for o in 0..n_out {
            w_t[o * n_in + i] = wv[i * n_out + o];
        }
    }
    Some(DenseF32 {
        n_in,
        n_out,
        w_t,
        b,
    })
}
