//! gaitreach: a hybrid compass-gait walker, its gait library, learned and grid-based
//! Hamilton–Jacobi reachability, and the controllers and app built on them.
//!
//! The layers, bottom up: [`walker`] (the hybrid dynamics and the event-located
//! simulator), [`gait`] (the gait library and π0, the input-output linearising baseline),
//! [`reach`] (the target sets, the value function `V(t, x; β)`, learned or on a grid),
//! [`control`] (OSP, gait switching, calibration, NMPC, the controller registry), [`eval`]
//! (the paper's success test, the evaluation, trajectory witnesses) and, with the `app`
//! feature, `app` (the eframe visualizer, desktop and web).
//!
//! The embedded bundle answers reachability queries directly: is a state inside the
//! backward reachable tube of gait β, and inside the calibrated (certified) set?
//!
//! ```
//! use gaitreach::control::Calibration;
//! use gaitreach::reach::ValueFunction;
//! use gaitreach::reach::learned::LearnedValue;
//!
//! let value = LearnedValue::embedded()?;
//! let delta = Calibration::embedded()?.delta(0.13);
//! let library = value.target().library();
//! let x: [f64; 4] = library.gait(0.13)?.fixed_point.into();
//! let v = value.value(value.horizon(), &x, 0.13);
//! // The gait's own fixed point lies deep inside its certified set.
//! assert!(v <= delta && delta <= 0.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! More in `examples/` (`cargo run --release --example query_value`) and the guide in
//! `docs/`.

#![warn(missing_docs)]

#[cfg(feature = "app")]
pub mod app;
pub mod bundle;
pub mod control;
pub mod eval;
pub mod gait;
pub mod paper;
pub mod reach;
pub mod walker;
