//! The one step schedule: chained system sets, single-threaded executor, ambiguities are errors.
//!
//! Parallelism lives *inside* systems (rayon over dense arrays, fixed-order reductions); the executor
//! itself runs one system at a time, which costs ~0.3 µs per step (STYLE.md §3) instead of ~10 µs.
//!
//! # Steps (in order; each set is documented in `systems_docs/`)
//! 1. [`StepSystems::Phase`]: apply the protocol phase (gravity, damping, cohesion flags, agitator ω).
//! 2. [`StepSystems::Gather`]: copy particle components into the dense [`crate::particles::ParticleCache`].
//! 3. [`StepSystems::Kinematics`]: place the agitator parts at the current angle.
//! 4. [`StepSystems::BroadPhase`]: Verlet list on a cell grid, rebuilt when two particles may have closed the skin.
//! 5. [`StepSystems::NarrowPhase`]: exact sphere–sphere and sphere–wall geometry (Yade's ScGeom).
//! 6. [`StepSystems::Bonds`]: cohesive bond creation (activation, new contacts).
//! 7. [`StepSystems::Forces`]: the contact law: forces, moments, bond breakage, contact loss.
//! 8. [`StepSystems::Effects`]: optional physical effects that add to the per-contact forces
//!    (`crate::effects`: rolling resistance, viscous damping, liquid bridges), chained in scene order.
//! 9. [`StepSystems::Integrate`]: fixed-order force reduction, Yade's leapfrog, agitator rotation.
//! 10. [`StepSystems::Scatter`]: write the new state back to the particle components (with
//!     `StateWriteBack::EveryStep`; by default that happens once at the end of `Sim::run_steps`).
//! 11. [`StepSystems::Measure`]: agitator torque, power, unbalanced force, kinetic energy, health.
//!
//! `First` and `Last` are empty hooks for plugins.

use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{LogLevel, ScheduleBuildSettings, ScheduleLabel, SingleThreadedExecutor};

/// Label of the schedule that advances the simulation by one time step.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct DemStep;

/// The chained sets of one step. Every system of grist and of its plugins lives in one of them.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StepSystems {
    /// Empty hook, runs first.
    First,
    /// Protocol phase control.
    Phase,
    /// Components → dense arrays.
    Gather,
    /// Agitator placement.
    Kinematics,
    /// Candidate pairs (Verlet list) and the remapping of contact history after a rebuild.
    BroadPhase,
    /// Contact geometry.
    NarrowPhase,
    /// Cohesive bond creation.
    Bonds,
    /// Contact laws.
    Forces,
    /// Effects that modify the contact forces of this step (after the law, before the reduction).
    Effects,
    /// Force reduction and time integration.
    Integrate,
    /// Dense arrays → components, with `StateWriteBack::EveryStep` (else at the end of each batch).
    Scatter,
    /// Torque, power, diagnostics.
    Measure,
    /// Empty hook, runs last.
    Last,
}

/// A new step schedule with grist's settings and its sets chained in order.
pub fn new_step_schedule() -> Schedule {
    let mut schedule = Schedule::new(DemStep);
    schedule
        .set_executor(SingleThreadedExecutor::new())
        .set_build_settings(ScheduleBuildSettings { ambiguity_detection: LogLevel::Error, ..Default::default() })
        .configure_sets(
            (
                StepSystems::First,
                StepSystems::Phase,
                StepSystems::Gather,
                StepSystems::Kinematics,
                StepSystems::BroadPhase,
                StepSystems::NarrowPhase,
                StepSystems::Bonds,
                StepSystems::Forces,
                StepSystems::Effects,
                StepSystems::Integrate,
                StepSystems::Scatter,
                StepSystems::Measure,
                StepSystems::Last,
            )
                .chain(),
        );
    schedule
}
