//! Gaits: the virtual constraint and its Lie derivatives, closed-loop periodic orbits, the
//! library file with interpolation in β, and (native) the optimiser that makes the library.

mod constraint;
mod library;
#[cfg(not(target_arch = "wasm32"))]
pub mod optimise;
pub mod orbit;

pub use constraint::{OutputDerivatives, VirtualConstraint};
pub use library::{
    EMBEDDED_GAITS, GAITS_SCHEMA, Gait, GaitFile, GaitRecord, Library, LibraryError, Provenance,
};
