//! The Seq2seq chain's bookkeeping: sub-interval lookup, input normalisation, continuity of
//! V across sub-interval boundaries (each network is anchored on the previous one), and the
//! test grid of the paper.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use gaitreach::gait::Library;
use gaitreach::reach::learned::quality::paper_test_grid;
use gaitreach::reach::learned::{LearnedValue, OutputForm, ValueArch};
use gaitreach::reach::{DOMAIN_HI, DOMAIN_LO, ValueFunction};

#[test]
fn intervals_and_normalisation() {
    let a = ValueArch::new(8, 2, OutputForm::ExactBoundary, 1.0, (0.072, 0.145));
    assert_eq!(a.interval_of(0.0), 0);
    assert_eq!(
        a.interval_of(0.125),
        0,
        "t_k belongs to the network that ends there"
    );
    assert_eq!(a.interval_of(0.1251), 1);
    assert_eq!(a.interval_of(0.5), 3);
    assert_eq!(a.interval_of(9.0), 3);
    let lo = a.normalise(2, 0.25, &DOMAIN_LO, 0.072);
    let hi = a.normalise(2, 0.375, &DOMAIN_HI, 0.145);
    for j in 0..6 {
        assert!((lo[j] + 1.0).abs() < 1e-6 && (hi[j] - 1.0).abs() < 1e-6);
    }
    assert_eq!(a.coeff(1, 0.125), (0.0, 1.0), "exact form: c(t_k) = 0");
}

#[test]
fn chain_is_continuous_across_sub_intervals() {
    let v = LearnedValue::embedded().expect("embedded asset");
    let a = v.arch().clone();
    let x = [0.05, -0.1, -0.8, 0.6];
    for k in 1..a.intervals {
        let tk = a.interval_start(k);
        let (l, r) = (v.value(tk - 1e-7, &x, 0.1), v.value(tk + 1e-7, &x, 0.1));
        let tol = match a.form {
            OutputForm::ExactBoundary => 1e-4,
            // The DeepReach form is continuous only as far as h2 was learned.
            OutputForm::DeepReach => 1.0,
        };
        assert!((l - r).abs() < tol, "jump {} at t_{k}", l - r);
    }
}

#[test]
fn paper_test_grid_has_6600_states_above_ground() {
    let lib = Library::embedded().expect("library");
    let p = lib.params();
    let g = paper_test_grid(&p);
    assert_eq!(g.len(), 6600);
    assert!(g.iter().all(|x| p.swing_foot_height(x[0], x[1]) >= 0.0));
    assert!(g.iter().all(|x| x[0].abs() <= 0.3 + 1e-12
        && x[2].abs() <= 1.0 + 1e-12
        && x[3].abs() <= 2.5 + 1e-12));
}
