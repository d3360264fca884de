//! The hand-built input derivatives of the sine network against central finite differences
//! and burn's own first-order autodiff, the f32 kernel against burn's forward, and the
//! parameter gradient of the full loss (PDE terms included) against finite differences.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use burn::module::{Module, Param};
use burn::prelude::*;
use gaitreach::gait::Library;
use gaitreach::reach::learned::network::{SineNet, dense_from_linear};
use gaitreach::reach::learned::target_batch::TargetCache;
use gaitreach::reach::learned::train::{LossWeights, build_batch, draw_samples, loss_terms};
use gaitreach::reach::learned::{NetF32, OutputForm, ValueArch};
use gaitreach::reach::{TARGET_RADIUS, TARGET_WEIGHTS};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

fn inputs(n: usize, seed: u64) -> Vec<[f32; 6]> {
    let mut rng = Pcg64::seed_from_u64(seed);
    (0..n)
        .map(|_| std::array::from_fn(|_| rng.random_range(-1.0f32..1.0)))
        .collect()
}

fn tensor(z: &[[f32; 6]], device: &Device) -> Tensor<2> {
    let flat: Vec<f32> = z.iter().flatten().copied().collect();
    Tensor::<2>::from_data(TensorData::new(flat, [z.len(), 6]), device)
}

fn vec_of(t: Tensor<2>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("f32 data")
}

fn kernel(net: &SineNet, w0: f64) -> NetF32 {
    NetF32::new(
        net.layers
            .iter()
            .map(|l| dense_from_linear(l).expect("layer"))
            .collect(),
        dense_from_linear(&net.out).expect("out"),
        w0 as f32,
    )
}

#[test]
fn input_gradient_matches_finite_differences_and_autodiff() {
    let device = Device::flex();
    let net = SineNet::init(48, 3, 30.0, 5, &device);
    let z = inputs(16, 1);
    let (y, dz) = net.forward_with_grad(tensor(&z, &device), 30.0, z.len());
    let dz = vec_of(dz);
    let y = vec_of(y);
    // Central differences in f32 on the f32 kernel (itself checked against burn below).
    let k = kernel(&net, 30.0);
    let h = 1e-3f32;
    for (i, zi) in z.iter().enumerate() {
        assert!(
            (k.forward(zi) - y[i]).abs() < 1e-5,
            "kernel forward differs from burn"
        );
        let mut num = 0.0f64;
        let mut den = 0.0f64;
        for j in 0..6 {
            let (mut zp, mut zm) = (*zi, *zi);
            zp[j] += h;
            zm[j] -= h;
            let fd = (k.forward(&zp) as f64 - k.forward(&zm) as f64) / (2.0 * h as f64);
            num += (fd - dz[i * 6 + j] as f64).powi(2);
            den += (dz[i * 6 + j] as f64).powi(2);
        }
        let rel = (num / den.max(1e-12)).sqrt();
        assert!(
            rel <= 1e-3,
            "sample {i}: relative error {rel:e} vs finite differences"
        );
    }
    // burn's first-order input gradient.
    let ad = device.clone().autodiff();
    let net_ad = net.clone().to_device(&ad);
    let zt = tensor(&z, &ad).require_grad();
    let out = net_ad.forward(zt.clone(), 30.0).sum();
    let grads = out.backward();
    let g_ad = vec_of(zt.grad(&grads).expect("input gradient"));
    for (a, b) in g_ad.iter().zip(&dz) {
        assert!(
            (a - b).abs() <= 1e-4 * (1.0 + b.abs()),
            "autodiff {a} vs sweep {b}"
        );
    }
}

#[test]
fn kernel_matches_burn_forward_and_gradient() {
    let device = Device::flex();
    let net = SineNet::init(64, 3, 30.0, 9, &device);
    let z = inputs(64, 2);
    let (y, dz) = net.forward_with_grad(tensor(&z, &device), 30.0, z.len());
    let (y, dz) = (vec_of(y), vec_of(dz));
    let k = kernel(&net, 30.0);
    for (i, zi) in z.iter().enumerate() {
        let (ky, kg) = k.forward_grad(zi);
        assert!((ky - y[i]).abs() <= 1e-5, "value {ky} vs burn {}", y[i]);
        assert!((k.forward(zi) - ky).abs() <= 1e-6);
        for j in 0..6 {
            let b = dz[i * 6 + j];
            assert!(
                (kg[j] - b).abs() <= 1e-5 * (1.0 + b.abs()),
                "grad {} vs burn {b}",
                kg[j]
            );
        }
    }
}

fn set_weight(net: &SineNet, layer: usize, idx: usize, delta: f32, device: &Device) -> SineNet {
    let mut n = net.clone();
    let lin = if layer < n.layers.len() {
        &mut n.layers[layer]
    } else {
        &mut n.out
    };
    let w = lin.weight.val();
    let dims = w.dims();
    let mut v = w
        .into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("f32");
    v[idx] += delta;
    lin.weight = Param::from_tensor(Tensor::<2>::from_data(TensorData::new(v, dims), device));
    n
}

/// The PDE loss contains ∂V/∂t and ∇ₓV; its parameter gradient (one backward through the
/// hand-built sweep) must match finite differences of the loss itself.
#[test]
fn parameter_gradient_of_pde_loss_matches_finite_differences() {
    let lib = Library::embedded().expect("library");
    let params = lib.params();
    let target = TargetCache::new(lib.clone(), TARGET_WEIGHTS, TARGET_RADIUS);
    for form in [OutputForm::ExactBoundary, OutputForm::DeepReach] {
        let mut arch = ValueArch::new(6, 2, form, 2.0, lib.range());
        // A low frequency keeps f32 finite differences well conditioned.
        arch.w0 = 3.0;
        let plain = Device::flex();
        let mut rng = Pcg64::seed_from_u64(4);
        let s = draw_samples(&mut rng, &arch, &params, 0, arch.interval_len(), 24, 8);
        let b = build_batch(&s, 0, &arch, &target, &params, &[], &plain);
        let w = LossWeights {
            h1: 1.0,
            h2: 1.0,
            h3: 1.0,
            h4: 1.0,
            torque_max: 4.0,
            lower: 0.0,
            sup: 0.0,
            wit: 0.0,
            anchor: 0.0,
            miss: 0.0,
            lower_bound: -0.2,
            boundary_only: false,
        };
        let ad = plain.clone().autodiff();
        let net_ad = SineNet::init(6, 2, arch.w0, 21, &ad);
        let net = net_ad.valid();
        let total = loss_terms(&net_ad, &b, &arch, &w, &ad).total;
        let grads = total.backward();
        let loss_of = |n: &SineNet| -> f64 {
            let t = loss_terms(n, &b, &arch, &w, &plain).total;
            t.into_data()
                .convert::<f64>()
                .try_to_vec::<f64>()
                .expect("f64")[0]
        };
        let h = 2e-3f32;
        let mut checked = 0;
        for (layer, idx) in [(0usize, 3usize), (0, 17), (1, 5), (1, 20), (2, 2), (2, 4)] {
            let p = if layer < 2 {
                &net_ad.layers[layer]
            } else {
                &net_ad.out
            };
            let g = p.weight.val().grad(&grads).expect("parameter gradient");
            let g = g
                .into_data()
                .convert::<f32>()
                .try_to_vec::<f32>()
                .expect("f32")[idx] as f64;
            let fd = (loss_of(&set_weight(&net, layer, idx, h, &plain))
                - loss_of(&set_weight(&net, layer, idx, -h, &plain)))
                / (2.0 * h as f64);
            assert!(
                (fd - g).abs() <= 2e-2 * (1.0 + g.abs()),
                "{form:?} layer {layer} weight {idx}: backward {g} vs finite differences {fd}"
            );
            checked += 1;
        }
        assert_eq!(checked, 6);
    }
}
