//! gaitreach: a hybrid compass-gait walker, its gait library, learned and grid-based
//! Hamilton–Jacobi reachability, and the controllers and app built on them.

#[cfg(feature = "app")]
pub mod app;
pub mod control;
pub mod eval;
pub mod gait;
pub mod paper;
pub mod reach;
pub mod walker;
