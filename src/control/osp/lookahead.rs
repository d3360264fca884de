//! The lookahead variant of the one-step rule, a selectable law (a positive
//! [`OspConfig::lookahead`]; `gaitreach audit --osp-lookahead N`): each candidate torque,
//! held one control period as in the one-step rule, is followed by every sequence of
//! `segments` lookahead segments, each holding one of `{-u_max, 0, u_max}` for
//! `segment_s`; a candidate scores the smallest `V(max(t_i - τ, 0), x̂(τ); β)` over the
//! ends of its sequences, `τ` being the period plus the segments. This is the
//! dynamic-programming principle: a state in the tube of `t_i` has a control whose state
//! at `τ` lies in the tube of `t_i - τ`.
//!
//! The candidates, the prediction and the tie rule are the one-step rule's
//! (`one_step.rs`); `segments = 0` is not the one-step rule (its leaves are queried at
//! `t_i - period`), which is why [`super::Osp::decide`] asks [`super::osp_choose`] when
//! the setting is 0. `tests/osp_lookahead.rs` checks the choice against a brute force.

use super::OspConfig;
use super::one_step::{Choice, OneStepQuery, Predicted, pick, predict};
use crate::reach::{ValueFunction, ValueQuery};

/// The lookahead tree after the first period: `segments` segments of `segment_s` each
/// (`3^segments` sequences per candidate).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lookahead {
    /// Segments after the first period ([`OspConfig::validate`] allows 0 to 4).
    pub segments: usize,
    /// Length of one segment (s).
    pub segment_s: f64,
}

impl Lookahead {
    /// The lookahead of `cfg` ([`OspConfig::lookahead`] segments of
    /// [`OspConfig::lookahead_segment_s`]).
    pub fn of(cfg: &OspConfig) -> Self {
        Self {
            segments: cfg.lookahead,
            segment_s: cfg.lookahead_segment_s,
        }
    }
}

/// The lookahead step: like [`super::osp_choose`], but each candidate's prediction is
/// followed by every sequence of `la.segments` segments (torques `{-u_max, 0, u_max}`,
/// each held `la.segment_s`); a candidate scores the smallest `V(max(t_i - τ, 0), x̂(τ); β)`
/// over the ends of its sequences (`+∞` if every sequence falls). `None` if every
/// candidate falls within its first period.
pub fn lookahead_choose(vf: &dyn ValueFunction, q: &OneStepQuery, la: Lookahead) -> Option<Choice> {
    let (params, sim) = (q.params, q.sim);
    let u_max = params.torque_limit_nm;
    let branch = [-u_max, 0.0, u_max];
    let tau = q.period_s + la.segments as f64 * la.segment_s;
    let t_leaf = (q.ttr - tau).max(0.0);
    // Breadth-first over the tree; a node's `control` is the candidate it descends from.
    let mut level = predict(params, sim, &q.x, q.t_in_step, q.controls, q.period_s);
    if level.is_empty() {
        return None;
    }
    let mut alive = vec![false; q.controls.len()];
    for p in &level {
        alive[p.control] = true;
    }
    for _ in 0..la.segments {
        level = level
            .iter()
            .flat_map(|node| {
                predict(params, sim, &node.x, node.t_in_step, &branch, la.segment_s)
                    .into_iter()
                    .map(move |child| Predicted {
                        control: node.control,
                        ..child
                    })
            })
            .collect();
    }
    let queries: Vec<ValueQuery> = level
        .iter()
        .map(|p| ValueQuery {
            t: t_leaf,
            x: p.x.into(),
            beta: q.beta,
        })
        .collect();
    let values = vf.values(&queries);
    let mut score = vec![f64::INFINITY; q.controls.len()];
    for (p, v) in level.iter().zip(&values) {
        if v.is_finite() && *v < score[p.control] {
            score[p.control] = *v;
        }
    }
    let candidates = q
        .controls
        .iter()
        .zip(&score)
        .zip(&alive)
        .filter(|(_, alive)| **alive)
        .map(|((&u, &v), _)| (u, v));
    pick(candidates, q.u_tie)
}
