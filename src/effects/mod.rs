//! Physical effects: optional terms the paper's model lacks, each a plugin with one named parameter.
//!
//! An effect is what the discrepancy workflow ([`crate::discovery`]) can add to the model to explain a
//! gap between simulation and measurement. Each one declares its parameter with a physical range, the
//! value at which it is "off" (the baseline model), a reference value used to probe its signature, and
//! the measurement that would tell it apart from the others. A scene switches effects on by name:
//!
//! ```ron
//! effects: [(name: "rolling_resistance", value: 0.1)],
//! ```
//!
//! Engine effects act on the simulation, **only while mixing** ([`Phase::Mix`]): deposition and
//! cohesion activation are those of the baseline model, so every candidate starts from the same cached
//! bed (common random numbers) and the bed cache key does not depend on the effects. Observation effects
//! (`drive_losses`) change what the instrument reports, not the simulation.
//!
//! Effects that modify contact forces run in [`StepSystems::Effects`], after the contact law and before
//! the force reduction, each in its own set chained after the previous effect's (scene order), so the
//! sums are done in one fixed order. Effects that change state (masses, friction table) run in
//! [`StepSystems::Phase`] right after the phase system.

pub mod capillary;
pub mod density_scale;
pub mod drive_losses;
pub mod restitution;
pub mod rolling_resistance;
pub mod wall_friction;

use bevy_ecs::prelude::*;
use bevy_ecs::schedule::ScheduleConfigs;
use bevy_ecs::system::ScheduleSystem;

use crate::dynamics::Phase;
use crate::scene::Scene;
use crate::schedule::StepSystems;
use crate::sim::{Sim, SimPlugin};

/// An effect's parameter: name, unit, physical range, and the values that switch it off and probe it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EffectParam {
    /// Parameter name (e.g. `mu_r`).
    pub name: &'static str,
    /// Unit, `-` for dimensionless.
    pub unit: &'static str,
    /// Physical range \[min, max\]; fits are bounded to it and scene values must lie in it.
    pub min: f64,
    pub max: f64,
    /// Value of the baseline model (effect off).
    pub off: f64,
    /// Value at which the workflow probes the effect's signature.
    pub reference: f64,
}

impl EffectParam {
    /// True when `v` lies in the physical range.
    pub fn contains(&self, v: f64) -> bool {
        v.is_finite() && v >= self.min && v <= self.max
    }
}

/// Where an effect acts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EffectKind {
    /// Changes the simulated physics (needs a DEM run to measure its signature).
    Engine,
    /// Changes what the instrument reports from the simulated shaft power and torque.
    Observation,
}

/// A candidate physical effect.
pub trait Effect: Send + Sync {
    /// Name used in scene files and on the command line.
    fn name(&self) -> &'static str;
    /// One line: what physics it adds.
    fn summary(&self) -> &'static str;
    fn param(&self) -> EffectParam;
    fn kind(&self) -> EffectKind;
    /// Engine effects: the plugin that switches the effect on at `value` (validated in range).
    fn plugin(&self, _value: f64, _scene: &Scene) -> Result<Option<Box<dyn SimPlugin>>, String> {
        Ok(None)
    }
    /// Observation effects: the reported power \[W\] given the simulated shaft power \[W\] and mean
    /// shaft torque magnitude \[N·m\]. Default: the shaft power.
    fn observe(&self, _value: f64, shaft_power_w: f64, _torque_nm: f64) -> f64 {
        shaft_power_w
    }
    /// A measurement that would tell this effect apart from the others.
    fn separating_measurement(&self) -> &'static str;
    /// Whether the effect multiplies the bed's mass by its value (what a weighed charge tests).
    fn scales_bed_mass(&self) -> bool {
        false
    }
    /// Whether the effect is gone when the same grains are dried (liquid bridges), which a power
    /// measurement of the dried bed tests ([`crate::discovery::measured::Condition::Dry`]).
    fn vanishes_when_dry(&self) -> bool {
        false
    }
}

/// The effects a scene and the workflow can use, by name.
pub struct EffectRegistry {
    list: Vec<Box<dyn Effect>>,
}

impl Default for EffectRegistry {
    /// grist's library: rolling_resistance, density_scale, restitution, capillary_cohesion,
    /// wall_friction, drive_losses.
    fn default() -> Self {
        Self {
            list: vec![
                Box::new(rolling_resistance::RollingResistanceEffect),
                Box::new(density_scale::DensityScaleEffect),
                Box::new(restitution::RestitutionEffect),
                Box::new(capillary::CapillaryEffect),
                Box::new(wall_friction::WallFrictionEffect),
                Box::new(drive_losses::DriveLossesEffect),
            ],
        }
    }
}

impl EffectRegistry {
    /// Add (or replace) an effect.
    pub fn register(&mut self, effect: Box<dyn Effect>) -> &mut Self {
        self.list.retain(|e| e.name() != effect.name());
        self.list.push(effect);
        self
    }

    pub fn get(&self, name: &str) -> Option<&dyn Effect> {
        self.list.iter().find(|e| e.name() == name).map(|e| e.as_ref())
    }

    /// A known effect that acts only on the instrument's reading ([`EffectKind::Observation`]): it changes
    /// nothing a simulation computes.
    pub fn is_observation(&self, name: &str) -> bool {
        self.get(name).is_some_and(|e| e.kind() == EffectKind::Observation)
    }

    pub fn names(&self) -> Vec<&'static str> {
        self.list.iter().map(|e| e.name()).collect()
    }

    pub fn iter(&self) -> impl Iterator<Item = &dyn Effect> {
        self.list.iter().map(|e| e.as_ref())
    }
}

/// Run condition: the protocol is mixing.
pub fn in_mixing(phase: Res<Phase>) -> bool {
    matches!(*phase, Phase::Mix { .. })
}

/// The set of one effect's contact-force systems.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct EffectSet(pub &'static str);

/// Which effect set was added last, so the next one chains after it.
#[derive(Resource, Default)]
struct LastEffectSet(Option<&'static str>);

/// Add an effect's contact-force systems to [`StepSystems::Effects`], after every effect added before
/// it, running only while mixing.
pub fn add_contact_effect<M>(sim: &mut Sim, name: &'static str, systems: impl IntoScheduleConfigs<ScheduleSystem, M>) {
    let prev = sim.world.get_resource_or_insert_with(LastEffectSet::default).0;
    let set = EffectSet(name);
    match prev {
        Some(p) => sim.schedule.configure_sets(set.in_set(StepSystems::Effects).after(EffectSet(p))),
        None => sim.schedule.configure_sets(set.in_set(StepSystems::Effects)),
    };
    let systems: ScheduleConfigs<ScheduleSystem> = systems.into_configs();
    sim.schedule.add_systems(systems.in_set(set).run_if(in_mixing));
    sim.world.resource_mut::<LastEffectSet>().0 = Some(name);
}

/// The set of one effect's state-changing systems (set `Phase`).
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct StateEffectSet(pub &'static str);

#[derive(Resource, Default)]
struct LastStateEffectSet(Option<&'static str>);

/// Add an effect's state-changing systems to [`StepSystems::Phase`], after the phase system and after
/// every state effect added before it (they may touch the same resources, e.g. `Materials`).
pub fn add_state_effect<M>(sim: &mut Sim, name: &'static str, systems: impl IntoScheduleConfigs<ScheduleSystem, M>) {
    let prev = sim.world.get_resource_or_insert_with(LastStateEffectSet::default).0;
    let set = StateEffectSet(name);
    let base = set.in_set(StepSystems::Phase).after(crate::dynamics::phase::apply_phase);
    match prev {
        Some(p) => sim.schedule.configure_sets(base.after(StateEffectSet(p))),
        None => sim.schedule.configure_sets(base),
    };
    let systems: ScheduleConfigs<ScheduleSystem> = systems.into_configs();
    sim.schedule.add_systems(systems.in_set(set));
    sim.world.resource_mut::<LastStateEffectSet>().0 = Some(name);
}

/// The scene's effects that act on the instrument, applied to a simulated shaft power \[W\] and mean
/// torque \[N·m\] (signed; its magnitude is used).
pub fn observed_power_w(scene: &Scene, registry: &EffectRegistry, shaft_power_w: f64, torque_nm: f64) -> f64 {
    scene.file.effects.iter().fold(shaft_power_w, |p, spec| match registry.get(&spec.name) {
        Some(e) if e.kind() == EffectKind::Observation => e.observe(spec.value, p, torque_nm.abs()),
        _ => p,
    })
}
