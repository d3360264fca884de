//! Queries outside the learned value function's domain are flagged, never answered with NaN.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use gaitreach::reach::learned::{LearnedValue, QueryError};

#[test]
fn out_of_domain_queries_are_errors_and_never_nan() {
    let lv = LearnedValue::embedded().unwrap();
    let horizon = lv.arch().horizon;
    let inside = [0.1, -0.2, 0.0, 0.0];
    assert!(
        lv.checked_value(horizon, &inside, 0.13)
            .unwrap()
            .is_finite()
    );
    for x in [
        [1e300, 0.0, 0.0, 0.0],
        [f64::NAN, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, f64::INFINITY],
        [0.0, 0.0, 0.0, 9.0],
    ] {
        assert!(
            matches!(
                lv.checked_value(horizon, &x, 0.13),
                Err(QueryError::OutsideDomain { .. })
            ),
            "{x:?}"
        );
        // The unchecked queries flag what they cannot answer: a finite value or None.
        for t in [0.0, horizon] {
            assert!(
                lv.try_value(t, &x, 0.13).is_none_or(f64::is_finite),
                "{x:?}"
            );
            assert!(lv.grad(t, &x, 0.13).is_none_or(|g| g.value.is_finite()));
        }
    }
    assert!(matches!(
        lv.checked_value(horizon, &inside, 0.5),
        Err(QueryError::BetaOutOfRange { .. })
    ));
    assert!(matches!(
        lv.checked_value(2.0 * horizon, &inside, 0.13),
        Err(QueryError::TimeOutOfRange { .. })
    ));
}
