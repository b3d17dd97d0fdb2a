//! The core plugin (resources and systems every simulation has) and the helpers that spawn particles,
//! walls and the agitator.
//!
//! # Steps
//! The core adds one or more systems to each step set (see [`crate::schedule`]):
//! `Phase`: `apply_phase` · `Gather`: `gather_particles` · `Kinematics`: `place_walls` ·
//! `BroadPhase`: `update_neighbor_list` → `remap_pair_contacts` · `NarrowPhase`: `detect_contacts`
//! (`detect_pair_contacts` and `detect_wall_contacts` side by side) · `Integrate`: `integrate_leapfrog` → `rotate_agitator` · `Scatter`:
//! `scatter_particles` (with `StateWriteBack::EveryStep`) · `Measure`: `measure_agitator_torque` → `log_power`
//! → `measure_bed` · `Last`: `advance_clock`. The contact law plugin adds the `Bonds` and `Forces` systems.
//! `Sim::write_back` (after each `run_steps`): `gather_particles` → `scatter_particles` (by default).

use bevy_ecs::prelude::*;
use glam::{DQuat, DVec3};

use crate::collision::narrow_phase::{detect_contacts, remap_pair_contacts};
use crate::collision::neighbor_list::{MovedSinceBuild, update_neighbor_list};
use crate::collision::{NeighborList, PairContacts, WallContacts};
use crate::dynamics::agitator::{place_walls, rotate_agitator};
use crate::dynamics::integrator::integrate_leapfrog;
use crate::dynamics::phase::{advance_clock, apply_phase};
use crate::dynamics::{Phase, StepControl};
use crate::geometry::{Agitator, BodyShape, Shape, WallEntry, WallKind, WallPart, Walls};
use crate::materials::{Material, Materials};
use crate::measurement::diagnostics::measure_bed;
use crate::measurement::power::log_power;
use crate::measurement::{AgitatorTorque, BedDiagnostics, Health, PowerLog, measure_agitator_torque};
use crate::particles::cache::{StateWriteBack, gather_particles, scatter_particles};
use crate::particles::{
    AngularVelocity, Inertia, Kinematic, Mass, MaterialId, Particle, ParticleCache, ParticleIndex, Position, Radius, Velocity, sphere_mass,
};
use crate::schedule::StepSystems;
use crate::sim::{Sim, SimPlugin};

/// Settings of the core plugin.
#[derive(Clone, Debug)]
pub struct CoreConfig {
    /// Time step \[s\].
    pub dt_s: f64,
    /// \[m/s²\]
    pub gravity_m_s2: DVec3,
    /// Verlet skin as a fraction of the smallest particle radius (Yade: 0.5).
    pub skin_factor: f64,
    /// Blow-up limit on overlap / radius.
    pub max_overlap_ratio: f64,
    pub materials: Vec<Material>,
}

/// Resources and systems of every grist simulation.
pub struct CorePlugin(pub CoreConfig);

impl SimPlugin for CorePlugin {
    fn build(&self, sim: &mut Sim) {
        let c = &self.0;
        let w = &mut sim.world;
        w.insert_resource(Materials::new(c.materials.clone()));
        w.insert_resource(StepControl::new(c.dt_s, c.gravity_m_s2));
        w.insert_resource(Phase::Rest { damping: 0.0, bond_new_contacts: false });
        w.insert_resource(ParticleCache::default());
        w.insert_resource(crate::particles::cache::SyncedAt::default());
        w.insert_resource(crate::particles::cache::StateWriteBack::default());
        w.insert_resource(NeighborList::with_skin(0.0));
        w.insert_resource(MovedSinceBuild::default());
        w.insert_resource(SkinFactor(c.skin_factor));
        w.insert_resource(SpawnCounts::default());
        w.insert_resource(PairContacts::default());
        w.insert_resource(WallContacts::default());
        w.insert_resource(Walls::default());
        w.insert_resource(Health { max_overlap_ratio: c.max_overlap_ratio, ..Default::default() });
        w.insert_resource(AgitatorTorque::default());
        w.insert_resource(PowerLog::default());
        // Kept if a plugin added before the core already decided it (`OrientationUse`).
        w.init_resource::<crate::dynamics::integrator::OrientationUse>();
        w.insert_resource(BedDiagnostics::default());
        w.insert_resource(crate::measurement::profile::StepProfile::default());
        crate::measurement::profile::add_markers(&mut sim.schedule);
        // The state's write-back at the end of each batch of steps (`Sim::run_steps`): first what systems
        // wrote into the components during the batch's last step goes into the arrays (it would take effect
        // at the next step's gather), then the arrays go to the components.
        sim.write_back.add_systems((gather_particles, scatter_particles).chain().run_if(resource_equals(StateWriteBack::EndOfBatch)));
        sim.schedule.add_systems((
            apply_phase.in_set(StepSystems::Phase),
            gather_particles.in_set(StepSystems::Gather),
            place_walls.in_set(StepSystems::Kinematics),
            (update_neighbor_list, remap_pair_contacts).chain().in_set(StepSystems::BroadPhase),
            detect_contacts.in_set(StepSystems::NarrowPhase),
            (integrate_leapfrog, rotate_agitator).chain().in_set(StepSystems::Integrate),
            scatter_particles.in_set(StepSystems::Scatter).run_if(resource_equals(StateWriteBack::EveryStep)),
            (measure_agitator_torque, log_power, measure_bed).chain().in_set(StepSystems::Measure),
            advance_clock.in_set(StepSystems::Last),
        ));
    }

    fn name(&self) -> &str {
        "grist_core"
    }
}

/// How many particles and wall parts were spawned: the next dense index of each.
#[derive(Resource, Clone, Copy, Debug, Default)]
pub struct SpawnCounts {
    pub particles: u32,
    pub walls: u16,
}

/// Verlet skin factor (skin = factor · smallest radius), applied when the simulation is initialised.
#[derive(Resource, Clone, Copy, Debug)]
pub struct SkinFactor(pub f64);

/// A particle to spawn.
#[derive(Clone, Copy, Debug)]
pub struct ParticleInit {
    pub pos: DVec3,
    pub radius_m: f64,
    pub material: u16,
    pub vel: DVec3,
    pub ang_vel: DVec3,
    /// Prescribed velocity (Yade's `fixed=True`).
    pub kinematic: bool,
}

impl ParticleInit {
    /// A particle at rest.
    pub fn at(pos: DVec3, radius_m: f64, material: u16) -> Self {
        Self { pos, radius_m, material, vel: DVec3::ZERO, ang_vel: DVec3::ZERO, kinematic: false }
    }
}

impl Sim {
    /// A simulation with the core plugin and no bodies yet.
    pub fn with_core(config: CoreConfig) -> Self {
        let mut sim = Sim::new();
        sim.add_plugin(&CorePlugin(config));
        sim
    }

    /// Spawn a sphere; mass 4/3 π r³ ρ and inertia 2/5 m r² from its material. Returns its entity.
    pub fn spawn_particle(&mut self, p: ParticleInit) -> Entity {
        self.spawn_particles(std::slice::from_ref(&p))[0]
    }

    /// Spawn spheres in order, as [`Sim::spawn_particle`] does one by one, with the ECS storage reserved
    /// for all of them at once (`spawn_batch`) instead of grown spawn by spawn: the scene builder and the
    /// scaling bench's tiled beds spawn their grains this way.
    pub fn spawn_particles(&mut self, ps: &[ParticleInit]) -> Vec<Entity> {
        let first = {
            let mut n = self.world.resource_mut::<SpawnCounts>();
            n.particles += ps.len() as u32;
            n.particles - ps.len() as u32
        };
        let materials = self.world.resource::<Materials>().list.clone();
        let bundles = ps.iter().zip(first..).map(|(p, index)| {
            let m = sphere_mass(p.radius_m, materials[p.material as usize].density_kg_m3);
            (
                Particle,
                ParticleIndex(index),
                Position(p.pos),
                Velocity(p.vel),
                AngularVelocity(p.ang_vel),
                Radius(p.radius_m),
                Mass(m),
                Inertia(0.4 * m * p.radius_m * p.radius_m),
                MaterialId(p.material),
            )
        });
        let ids: Vec<Entity> = self.world.spawn_batch(bundles).collect();
        for (&id, p) in ids.iter().zip(ps) {
            if p.kinematic {
                self.world.entity_mut(id).insert(Kinematic);
            }
        }
        ids
    }

    /// Spawn a static wall part (world-frame shape).
    pub fn spawn_wall(&mut self, kind: WallKind, shape: Shape, material: u16) -> Entity {
        let id = self.next_wall_id();
        self.world.spawn((WallPart { id, kind }, BodyShape(shape), MaterialId(material))).id()
    }

    /// Spawn the agitator body (at angle 0, at rest); add its parts with [`Sim::spawn_agitator_part`].
    pub fn spawn_agitator(&mut self) -> Entity {
        self.world.spawn(Agitator::default()).id()
    }

    /// Spawn an agitator part (body-frame shape) as a child of `agitator`.
    pub fn spawn_agitator_part(&mut self, agitator: Entity, kind: WallKind, shape: Shape, material: u16) -> Entity {
        let id = self.next_wall_id();
        self.world.spawn((WallPart { id, kind }, BodyShape(shape), MaterialId(material), ChildOf(agitator))).id()
    }

    fn next_wall_id(&mut self) -> u16 {
        let mut n = self.world.resource_mut::<SpawnCounts>();
        n.walls += 1;
        n.walls - 1
    }

    /// Finish setup: dense wall list and its axial bins, Verlet skin, contact arrays; build the schedule.
    pub fn prepare(&mut self) -> Result<(), String> {
        let radii: Vec<f64> = self.world.query::<&Radius>().iter(&self.world).map(|r| r.0).collect();
        let r_min = radii.iter().cloned().fold(f64::INFINITY, f64::min);
        let r_max = radii.iter().cloned().fold(0.0, f64::max);
        let factor = self.world.resource::<SkinFactor>().0;
        let skin = if r_min.is_finite() { factor * r_min } else { 0.0 };
        self.world.insert_resource(NeighborList::with_skin(skin));

        let mut parts: Vec<(WallPart, Shape, u16)> =
            self.world.query::<(&WallPart, &BodyShape, &MaterialId)>().iter(&self.world).map(|(p, s, m)| (*p, s.0, m.0)).collect();
        parts.sort_by_key(|p| p.0.id);
        let mut walls = Walls::default();
        for (k, (part, shape, mat)) in parts.iter().enumerate() {
            if part.id as usize != k {
                return Err(format!("wall ids are not dense: part {} at position {k}", part.id));
            }
            let (x_range, rho_max) =
                if part.kind.is_agitator() { shape.axial_radial_bounds() } else { ([f64::NEG_INFINITY, f64::INFINITY], f64::INFINITY) };
            walls.list.push(WallEntry {
                shape: *shape,
                material: *mat,
                kind: part.kind,
                omega_rad_per_s: 0.0,
                x_range_m: x_range,
                rho_max_m: rho_max,
                face_normal: DVec3::ZERO,
            });
        }
        // Verlet builds look for the agitator parts within r + skin of each particle.
        walls.rebuild_bins((r_max + skin).max(1e-6) * 1.01);
        if walls.always.len() > 8 {
            return Err(format!("{} static wall parts; at most 8 are supported", walls.always.len()));
        }
        self.world.insert_resource(walls);
        self.initialize()
    }

    /// Set the velocity and angular velocity of particle `index` (tests and protocols).
    pub fn set_particle_velocity(&mut self, index: u32, vel: DVec3, ang_vel: DVec3) {
        let mut q = self.world.query::<(&ParticleIndex, &mut Velocity, &mut AngularVelocity)>();
        for (i, mut v, mut w) in q.iter_mut(&mut self.world) {
            if i.0 == index {
                v.0 = vel;
                w.0 = ang_vel;
            }
        }
    }

    /// Current particle states (position, velocity, angular velocity, orientation) by index.
    pub fn particle_states(&mut self) -> Vec<(DVec3, DVec3, DVec3, DQuat)> {
        let mut q = self.world.query::<(&ParticleIndex, &Position, &Velocity, &AngularVelocity, &crate::particles::Orientation)>();
        let mut v: Vec<_> = q.iter(&self.world).map(|(i, x, v, w, o)| (i.0, (x.0, v.0, w.0, o.0))).collect();
        v.sort_by_key(|e| e.0);
        v.into_iter().map(|e| e.1).collect()
    }
}
