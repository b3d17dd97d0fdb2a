//! The run protocol around the engine: building a simulation from a scene, deposition, cohesion
//! activation, mixing at each speed, bed snapshots, and the run report.

pub mod build;
pub mod checkpoint;
pub mod report;
pub mod run;
pub mod scaling;
pub mod snapshot;
pub mod speeds_at_once;

pub use build::build_sim;
pub use run::{DepositionStats, RunError, RunOptions, RunPlan, SpeedResult, bed_key, deposit_and_bond, mix_at, run_protocol};
pub use snapshot::Snapshot;
