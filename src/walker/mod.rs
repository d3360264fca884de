//! The robot: parameters, continuous dynamics, the switching surface and impact map, and
//! the event-located hybrid simulator. No UI, no learning: everything else builds on this.

mod impact;
mod model;
mod sim;
pub mod spec;
pub mod trig;

pub use impact::{IMPACT_Q1_THRESHOLD, Impact, guard, guard_rate, on_switching_surface};
pub use model::{AccelAt, AccelSplit, Params, State};
pub use sim::{
    Fall, FlowOutcome, ImpactEvent, Sim, SimConfig, check_fall, flow, flow_from, rk4, rk4_from,
    swing_foot_below_ground,
};
pub use spec::{StateBox, WalkerSpec, WalkerSpecError};
