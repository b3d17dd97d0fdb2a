//! Dynamics: protocol phase control, agitator kinematics, and Yade's leapfrog integrator.

pub mod agitator;
pub mod integrator;
pub mod phase;

pub use phase::{Phase, StepControl};
