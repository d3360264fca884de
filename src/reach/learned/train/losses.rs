//! One training batch (built on the CPU in f64: samples, `l`, `∇l`, anchors, `f0`, `g`,
//! `Δ(x)`) and the loss terms h1–h4 built from it with ordinary tensor ops.

use burn::prelude::*;
use rand::Rng;
use rand_pcg::Pcg64;
use rayon::prelude::*;

use crate::reach::learned::ValueArch;
use crate::reach::learned::arch::OutputForm;
use crate::reach::learned::network::SineNet;
use crate::reach::learned::target_batch::TargetCache;
use crate::walker::{IMPACT_Q1_THRESHOLD, Params, State};

/// The CPU side of a batch for sub-interval `k`.
#[derive(Clone, Debug, Default)]
pub struct Batch {
    /// Sub-interval index `k` the batch trains.
    pub k: usize,
    /// PDE rows.
    pub n_pde: usize,
    /// Reset rows (each pre-impact state is followed by its image in `post`).
    pub n_reset: usize,
    /// Normalised inputs, row-major `[rows, 6]`: PDE rows, then (DeepReach form) the same
    /// states at `t_k`, then reset pre rows, then reset post rows.
    pub z: Vec<f32>,
    /// Anchor `A_k(x)` per row, and `l(x; β)` per row.
    pub anchor: Vec<f32>,
    /// Target value `l(x; β)` per row.
    pub l: Vec<f32>,
    /// `c(t)` and `c'(t)` per row (`V = A + c NN`).
    pub c: Vec<f32>,
    /// `c'(t) = dc/dt` per row.
    pub dc: Vec<f32>,
    /// PDE rows: `∇A·f0`, `∇A·g`, `f0_j · 2/(hi_j - lo_j)`, `g_j · 2/(hi_j - lo_j)`.
    pub a_f0: Vec<f32>,
    /// PDE rows: `∇A·g`, the anchor's gradient along the input direction.
    pub a_g: Vec<f32>,
    /// PDE rows: the drift `f0` per state coordinate, scaled to normalised inputs (row-major `[n_pde, 4]`).
    pub f0s: Vec<f32>,
    /// PDE rows: the input direction `g` per state coordinate, scaled to normalised inputs (row-major `[n_pde, 4]`).
    pub gs: Vec<f32>,
    /// Supervised rows (after the reset rows): their targets, and each row's floor: a target
    /// at its floor (the grid's cap, or a sparse file's fill) is a hinge `V ≥ floor`.
    pub n_sup: usize,
    /// Supervised target value per supervised row.
    pub sup_target: Vec<f32>,
    /// Floor per supervised row: a target equal to it asks only `V ≥ floor` (a hinge).
    pub sup_floor: Vec<f32>,
    /// Witness rows (after the supervised rows): the bound `J ≥ V` of each.
    pub n_wit: usize,
    /// Upper bound `J` on `V` per witness row.
    pub wit_bound: Vec<f32>,
    /// Miss rows (after the witness rows): `V ≥ 0` asked as a hinge.
    pub n_miss: usize,
    /// The initial network's output on the PDE rows (the anchor term; empty without it).
    pub y_init: Vec<f32>,
}

impl Batch {
    /// Number of rows (6 inputs each).
    pub fn rows(&self) -> usize {
        self.z.len() / 6
    }
}

/// Raw samples before anchors: states, β, t of every row in [`Batch`] order.
pub struct Samples {
    /// State `(q1, q2, dq1, dq2)` per row (rad, rad/s).
    pub xs: Vec<[f64; 4]>,
    /// Gait β per row (rad).
    pub betas: Vec<f64>,
    /// Time `t` per row (s).
    pub ts: Vec<f64>,
    /// PDE rows (first).
    pub n_pde: usize,
    /// Reset rows: pre-impact states followed by their post-impact images.
    pub n_reset: usize,
    /// Supervised rows appended last (see [`Samples::push_supervised`]).
    pub n_sup: usize,
    /// Supervised target value per supervised row.
    pub sup_target: Vec<f64>,
    /// Floor per supervised row: a target equal to it asks only `V ≥ floor` (a hinge).
    pub sup_floor: Vec<f64>,
    /// Witness-hinge rows appended after the supervised rows.
    pub n_wit: usize,
    /// Upper bound `J` on `V` per witness row.
    pub wit_bound: Vec<f64>,
    /// Miss rows appended after the witness rows.
    pub n_miss: usize,
}

impl Samples {
    /// Appends supervised rows after the reset rows.
    pub fn push_supervised(&mut self, rows: super::supervised::SupRows) {
        self.n_sup += rows.xs.len();
        self.xs.extend(rows.xs);
        self.betas.extend(rows.betas);
        self.ts.extend(rows.ts);
        self.sup_target.extend(rows.targets);
        self.sup_floor.extend(rows.floors);
    }

    /// Appends miss rows (`V ≥ 0`); call after [`Samples::push_witness`].
    pub fn push_misses(&mut self, rows: super::witness::WitRows) {
        self.n_miss += rows.xs.len();
        self.push_inputs(rows);
    }

    /// Appends witness-hinge rows; call after [`Samples::push_supervised`].
    pub fn push_witness(&mut self, mut rows: super::witness::WitRows) {
        self.n_wit += rows.xs.len();
        self.wit_bound.append(&mut rows.bounds);
        self.push_inputs(rows);
    }

    /// The network inputs of appended rows (their bounds are the caller's).
    fn push_inputs(&mut self, rows: super::witness::WitRows) {
        self.xs.extend(rows.xs);
        self.betas.extend(rows.betas);
        self.ts.extend(rows.ts);
    }
}

/// Uniform PDE samples with `t ∈ [t_k, t_k + tau]`, and switching-surface samples whose
/// post-impact state stays inside the domain.
pub fn draw_samples(
    rng: &mut Pcg64,
    arch: &ValueArch,
    params: &Params,
    k: usize,
    tau: f64,
    n_pde: usize,
    n_reset: usize,
) -> Samples {
    let (lo, hi) = (arch.domain_lo, arch.domain_hi);
    let (blo, bhi) = arch.beta_range;
    let tk = arch.interval_start(k);
    let deep = arch.form == OutputForm::DeepReach;
    let rows = n_pde * if deep { 2 } else { 1 } + 2 * n_reset;
    let mut xs = Vec::with_capacity(rows);
    let mut betas = Vec::with_capacity(rows);
    let mut ts = Vec::with_capacity(rows);
    for _ in 0..n_pde {
        xs.push(std::array::from_fn(|j| rng.random_range(lo[j]..hi[j])));
        betas.push(rng.random_range(blo..bhi));
        ts.push(tk + tau * rng.random::<f64>());
    }
    if deep {
        for i in 0..n_pde {
            xs.push(xs[i]);
            betas.push(betas[i]);
            ts.push(tk);
        }
    }
    let mut pre = Vec::with_capacity(n_reset);
    let mut post = Vec::with_capacity(n_reset);
    let mut rb = Vec::with_capacity(n_reset);
    let mut rt = Vec::with_capacity(n_reset);
    let q1_lo = lo[0].max(lo[1] / -2.0).max(-hi[1] / 2.0);
    let mut tries = 0usize;
    while pre.len() < n_reset && tries < 100 * n_reset.max(1) {
        tries += 1;
        let q1 = rng.random_range(q1_lo.min(IMPACT_Q1_THRESHOLD - 1e-6)..IMPACT_Q1_THRESHOLD);
        let mut dq1 = rng.random_range(lo[2]..hi[2]);
        let mut dq2 = rng.random_range(lo[3]..hi[3]);
        if 2.0 * dq1 + dq2 >= 0.0 {
            // The velocity box is symmetric: reflect into the half where the foot descends.
            dq1 = -dq1;
            dq2 = -dq2;
        }
        let x = State::new(q1, -2.0 * q1, dq1, dq2);
        let xp = params.impact(&x).post;
        if !(0..4).all(|j| xp[j] >= lo[j] && xp[j] <= hi[j]) {
            continue;
        }
        pre.push([x[0], x[1], x[2], x[3]]);
        post.push([xp[0], xp[1], xp[2], xp[3]]);
        rb.push(rng.random_range(blo..bhi));
        rt.push(tk + tau * rng.random::<f64>());
    }
    let n_reset = pre.len();
    xs.extend(pre);
    xs.extend(post);
    betas.extend(rb.iter().chain(rb.iter()));
    ts.extend(rt.iter().chain(rt.iter()));
    Samples {
        xs,
        betas,
        ts,
        n_pde,
        n_reset,
        n_sup: 0,
        sup_target: Vec::new(),
        sup_floor: Vec::new(),
        n_wit: 0,
        wit_bound: Vec::new(),
        n_miss: 0,
    }
}

/// Anchors `A_k(x)` (all rows) and `∇A_k(x)` (first `n_grad` rows) from the frozen networks
/// of the earlier sub-intervals (plain device, no autodiff), starting from `l` and `∇l`.
pub fn anchors(
    frozen: &[SineNet],
    arch: &ValueArch,
    s: &Samples,
    l: &[f64],
    gl: &[[f64; 4]],
    n_grad: usize,
    device: &Device,
) -> (Vec<f64>, Vec<[f64; 4]>) {
    let mut a = l.to_vec();
    let mut ga: Vec<[f64; 4]> = gl[..n_grad].to_vec();
    let (_, sx) = arch.input_scales();
    let n = s.xs.len();
    for (j, net) in frozen.iter().enumerate() {
        let tj = arch.interval_start(j + 1);
        let mut z = Vec::with_capacity(n * 6);
        for i in 0..n {
            z.extend_from_slice(&arch.normalise(j, tj, &s.xs[i], s.betas[i]));
        }
        let zt = Tensor::<2>::from_data(TensorData::new(z, [n, 6]), device);
        let (y, dz) = net.forward_with_grad(zt, arch.w0, n_grad);
        let y: Vec<f32> = y
            .into_data()
            .convert::<f32>()
            .try_to_vec::<f32>()
            .unwrap_or_default();
        let dz: Vec<f32> = dz
            .into_data()
            .convert::<f32>()
            .try_to_vec::<f32>()
            .unwrap_or_default();
        let c = arch.coeff(j, tj).0;
        for (i, ai) in a.iter_mut().enumerate() {
            *ai += c * y.get(i).copied().unwrap_or(f32::NAN) as f64;
        }
        for (i, g) in ga.iter_mut().enumerate() {
            for r in 0..4 {
                g[r] += c * dz.get(i * 6 + 1 + r).copied().unwrap_or(f32::NAN) as f64 * sx[r];
            }
        }
    }
    (a, ga)
}

/// Builds the CPU batch: targets, anchors, dynamics.
pub fn build_batch(
    s: &Samples,
    k: usize,
    arch: &ValueArch,
    target: &TargetCache,
    params: &Params,
    frozen: &[SineNet],
    device: &Device,
) -> Batch {
    let n = s.xs.len();
    let lg: Vec<(f64, [f64; 4])> = (0..n)
        .into_par_iter()
        .map(|i| {
            target
                .value_grad(&s.xs[i], s.betas[i])
                .unwrap_or((f64::NAN, [f64::NAN; 4]))
        })
        .collect();
    let l: Vec<f64> = lg.iter().map(|p| p.0).collect();
    let gl: Vec<[f64; 4]> = lg[..s.n_pde].iter().map(|p| p.1).collect();
    let (a, ga) = anchors(
        &frozen[..k.min(frozen.len())],
        arch,
        s,
        &l,
        &gl,
        s.n_pde,
        device,
    );
    let (_, sx) = arch.input_scales();
    let mut b = Batch {
        k,
        n_pde: s.n_pde,
        n_reset: s.n_reset,
        n_sup: s.n_sup,
        sup_target: s.sup_target.iter().map(|&v| v as f32).collect(),
        sup_floor: s.sup_floor.iter().map(|&v| v as f32).collect(),
        n_wit: s.n_wit,
        n_miss: s.n_miss,
        wit_bound: s.wit_bound.iter().map(|&v| v as f32).collect(),
        ..Default::default()
    };
    for i in 0..n {
        b.z.extend_from_slice(&arch.normalise(k, s.ts[i], &s.xs[i], s.betas[i]));
        b.anchor.push(a[i] as f32);
        b.l.push(l[i] as f32);
        let (c, dc) = arch.coeff(k, s.ts[i]);
        b.c.push(c as f32);
        b.dc.push(dc as f32);
    }
    for (xi, gai) in s.xs.iter().zip(&ga).take(s.n_pde) {
        let x = State::from(*xi);
        let (f0, g) = params.control_affine(&x);
        let af0: f64 = (0..4).map(|r| gai[r] * f0[r]).sum();
        let ag: f64 = (0..4).map(|r| gai[r] * g[r]).sum();
        b.a_f0.push(af0 as f32);
        b.a_g.push(ag as f32);
        for r in 0..4 {
            b.f0s.push((f0[r] * sx[r]) as f32);
            b.gs.push((g[r] * sx[r]) as f32);
        }
    }
    b
}

/// The four loss terms (scalars, shape `[1]`) and their weighted sum.
pub struct LossTerms {
    /// h1: HJ residual `|min(-D_t V + H, l - V)|` on the PDE rows.
    pub h1: Tensor<1>,
    /// h2: boundary term `|V(t_k) - A|` (DeepReach form only).
    pub h2: Tensor<1>,
    /// h3: reset term `|V(t, x) - V(t, Δx)|` on the switching surface.
    pub h3: Tensor<1>,
    /// h4: `max(V - l, 0) + max(V(t) - V(t_k), 0)`.
    pub h4: Tensor<1>,
    /// Supervised term (zero without supervised rows).
    pub sup: Tensor<1>,
    /// Witness hinge `max(V - J, 0)` (zero without witness rows).
    pub wit: Tensor<1>,
    /// Anchor `|c (NN - NN_init)|` on the PDE rows (zero without it).
    pub anchor: Tensor<1>,
    /// Miss hinge `max(-V, 0)` (zero without miss rows).
    pub miss: Tensor<1>,
    /// Weighted sum of the terms (what is minimised).
    pub total: Tensor<1>,
}

/// Weights and constants of the loss.
#[derive(Clone, Copy, Debug)]
pub struct LossWeights {
    /// Weight of h1.
    pub h1: f64,
    /// Weight of h2.
    pub h2: f64,
    /// Weight of h3.
    pub h3: f64,
    /// Weight of h4.
    pub h4: f64,
    /// Torque bound `u_max` in the Hamiltonian (N m).
    pub torque_max: f64,
    /// Weight of the optional lower-bound term and the bound (`-r`).
    pub lower: f64,
    /// Lower bound asked of `V` by the lower-bound term.
    pub lower_bound: f64,
    /// Weight of the supervised term.
    pub sup: f64,
    /// Weight of the witness hinge.
    pub wit: f64,
    /// Weight of the anchor to the initial network.
    pub anchor: f64,
    /// Weight of the miss hinge.
    pub miss: f64,
    /// Boundary loss alone (DeepReach pretraining).
    pub boundary_only: bool,
}

fn col(v: &[f32], device: &Device) -> Tensor<2> {
    Tensor::<2>::from_data(TensorData::new(v.to_vec(), [v.len(), 1]), device)
}

fn slice_col(v: &[f32], start: usize, len: usize, device: &Device) -> Tensor<2> {
    col(&v[start..start + len], device)
}

/// Loss terms of `net` on a batch: h1 `|min(-D_t V + H, l - V)|` with
/// `H = ∇V·f0 - u_max |∇V·g|`, h2 `|V(t_k) - A|` (DeepReach form), h3 `|V(t, x) -
/// V(t, Δx)|` on the switching surface, h4 `max(V - l, 0) + max(V(t) - V(t_k), 0)`.
pub fn loss_terms(
    net: &SineNet,
    b: &Batch,
    arch: &ValueArch,
    w: &LossWeights,
    device: &Device,
) -> LossTerms {
    let rows = b.rows();
    let p = b.n_pde;
    let deep = arch.form == OutputForm::DeepReach;
    let (st, _) = arch.input_scales();
    let z = Tensor::<2>::from_data(TensorData::new(b.z.clone(), [rows, 6]), device);
    let (y, dz) = net.forward_with_grad(z, arch.w0, p);
    let a = col(&b.anchor, device);
    let c = col(&b.c, device);
    let v_all = a + c * y.clone();
    let v_all_for_bound = v_all.clone();
    let zero = || Tensor::<1>::zeros([1], device);

    let y_p = y.clone().narrow(0, 0, p);
    let v_p = v_all.clone().narrow(0, 0, p);
    let l_p = slice_col(&b.l, 0, p, device);
    let c_p = slice_col(&b.c, 0, p, device);
    let dc_p = slice_col(&b.dc, 0, p, device);
    let dt_v = dc_p * y_p + c_p.clone() * dz.clone().narrow(1, 0, 1).mul_scalar(st);
    let dzx = dz.narrow(1, 1, 4);
    let f0s = Tensor::<2>::from_data(TensorData::new(b.f0s.clone(), [p, 4]), device);
    let gs = Tensor::<2>::from_data(TensorData::new(b.gs.clone(), [p, 4]), device);
    let nn_f0 = (dzx.clone() * f0s).sum_dim(1);
    let nn_g = (dzx * gs).sum_dim(1);
    let v_f0 = slice_col(&b.a_f0, 0, p, device) + c_p.clone() * nn_f0;
    let v_g = slice_col(&b.a_g, 0, p, device) + c_p * nn_g;
    let ham = v_f0 - v_g.abs().mul_scalar(w.torque_max);
    let h1 = (ham - dt_v)
        .min_pair(l_p.clone() - v_p.clone())
        .abs()
        .mean();

    let (h2, v_start) = if deep {
        let y0 = y.clone().narrow(0, p, p);
        (
            y0.clone().abs().mean().mul_scalar(arch.scale),
            Some(v_all.clone().narrow(0, p, p)),
        )
    } else {
        (zero(), None)
    };
    // V(t) - V(t_k): exact form V(t_k) = A, so it is c·NN.
    let rise = match v_start {
        Some(v0) => v_p.clone() - v0,
        None => v_p.clone() - slice_col(&b.anchor, 0, p, device),
    };
    let h4 = (v_p - l_p).clamp_min(0.0).mean() + rise.clamp_min(0.0).mean();

    let r0 = if deep { 2 * p } else { p };
    let h3 = if b.n_reset > 0 {
        let pre = v_all.clone().narrow(0, r0, b.n_reset);
        let post = v_all.narrow(0, r0 + b.n_reset, b.n_reset);
        (pre - post).abs().mean()
    } else {
        zero()
    };
    let total = if w.boundary_only {
        h2.clone().mul_scalar(w.h2)
    } else {
        h1.clone().mul_scalar(w.h1)
            + h2.clone().mul_scalar(w.h2)
            + h3.clone().mul_scalar(w.h3)
            + h4.clone().mul_scalar(w.h4)
    };
    let sup = if b.n_sup > 0 {
        // |V - V_grid| where the grid value is below its floor, max(floor - V, 0) at it.
        let v = v_all_for_bound
            .clone()
            .narrow(0, r0 + 2 * b.n_reset, b.n_sup);
        let target = col(&b.sup_target, device);
        let floor = col(&b.sup_floor, device);
        let below_floor: Vec<f32> = b
            .sup_target
            .iter()
            .zip(&b.sup_floor)
            .map(|(&y, &f)| f32::from(y < f))
            .collect();
        let m = col(&below_floor, device);
        let fit = (v.clone() - target).abs() * m.clone();
        let hinge = (floor - v).clamp_min(0.0) * m.neg().add_scalar(1.0);
        (fit + hinge).mean()
    } else {
        zero()
    };
    let total = if w.lower > 0.0 && !w.boundary_only {
        let below = (v_all_for_bound.clone().neg().add_scalar(w.lower_bound))
            .clamp_min(0.0)
            .mean();
        total + below.mul_scalar(w.lower)
    } else {
        total
    };
    let total = if w.sup > 0.0 && b.n_sup > 0 {
        total + sup.clone().mul_scalar(w.sup)
    } else {
        total
    };
    let wit = if b.n_wit > 0 {
        let v = v_all_for_bound
            .clone()
            .narrow(0, r0 + 2 * b.n_reset + b.n_sup, b.n_wit);
        (v - col(&b.wit_bound, device)).clamp_min(0.0).mean()
    } else {
        zero()
    };
    let total = if w.wit > 0.0 && b.n_wit > 0 && !w.boundary_only {
        total + wit.clone().mul_scalar(w.wit)
    } else {
        total
    };
    let miss = if b.n_miss > 0 {
        v_all_for_bound
            .clone()
            .narrow(0, r0 + 2 * b.n_reset + b.n_sup + b.n_wit, b.n_miss)
            .neg()
            .clamp_min(0.0)
            .mean()
    } else {
        zero()
    };
    let total = if w.miss > 0.0 && b.n_miss > 0 && !w.boundary_only {
        total + miss.clone().mul_scalar(w.miss)
    } else {
        total
    };
    let anchor = if b.y_init.len() == p && p > 0 {
        let d = y.narrow(0, 0, p) - col(&b.y_init, device);
        (d * slice_col(&b.c, 0, p, device)).abs().mean()
    } else {
        zero()
    };
    let total = if w.anchor > 0.0 && b.y_init.len() == p && p > 0 {
        total + anchor.clone().mul_scalar(w.anchor)
    } else {
        total
    };
    LossTerms {
        h1,
        h2,
        h3,
        h4,
        sup,
        wit,
        anchor,
        miss,
        total,
    }
}
