//! Gaits: the virtual constraint and its Lie derivatives, π0 (the IO-linearising law that
//! makes them periodic orbits), closed-loop periodic orbits, the library file with
//! interpolation in β, and (native) the optimiser that makes the library.

mod constraint;
mod library;
#[cfg(not(target_arch = "wasm32"))]
pub mod optimise;
pub mod orbit;
mod pi0;

pub use constraint::{OutputDerivatives, VirtualConstraint};
pub use library::{
    EMBEDDED_GAITS, GAITS_SCHEMA, Gait, GaitFile, GaitProvenance, GaitRecord, Library, LibraryError,
};
pub use pi0::{Clf, IoGains, IoLin, OuterLaw};
