//! Measurement: agitator torque and power, unbalanced force, kinetic energy, and blow-up detection.

pub mod diagnostics;
pub mod health;
pub mod power;
pub mod profile;

pub use diagnostics::{BedDiagnostics, kinetic_energy_j, unbalanced_force};
pub use health::{Health, HealthFailure};
pub use power::{AgitatorTorque, PowerLog, measure_agitator_torque};
