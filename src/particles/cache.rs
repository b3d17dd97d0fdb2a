//! The dense per-step copy of particle state that the hot loops read.
//!
//! Components are the source of truth. [`gather_particles`] copies them into these arrays at the start
//! of every step (indexed by [`ParticleIndex`]); the integrator writes the new state here and
//! [`scatter_particles`] writes it back to the components at the end of the step, so no second copy
//! survives a step.
//!
//! The reduced contact force and torque of a step are not state (the next step recomputes them); they
//! live here only, not in components, and are what outputs and tests read (Yade's `O.forces`).

use bevy_ecs::prelude::*;
use glam::{DQuat, DVec3};

use super::components::*;

/// Dense particle arrays, all of length `len()`, indexed by [`ParticleIndex`].
#[derive(Resource, Default, Debug, Clone)]
pub struct ParticleCache {
    /// \[m\]
    pub pos: Vec<DVec3>,
    /// \[m/s\], half-step.
    pub vel: Vec<DVec3>,
    /// \[rad/s\], half-step.
    pub ang_vel: Vec<DVec3>,
    pub ori: Vec<DQuat>,
    /// \[m\]
    pub radius: Vec<f64>,
    /// \[kg\]
    pub mass: Vec<f64>,
    /// \[kg·m²\]
    pub inertia: Vec<f64>,
    pub material: Vec<u16>,
    /// Prescribed-velocity particles (see [`Kinematic`]).
    pub kinematic: Vec<bool>,
    /// Reduced contact force of the last step \[N\] (gravity excluded, as in Yade's `O.forces`).
    pub force: Vec<DVec3>,
    /// Reduced contact torque of the last step \[N·m\].
    pub torque: Vec<DVec3>,
}

impl ParticleCache {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Resize every array to `n` particles.
    pub fn resize(&mut self, n: usize) {
        self.pos.resize(n, DVec3::ZERO);
        self.vel.resize(n, DVec3::ZERO);
        self.ang_vel.resize(n, DVec3::ZERO);
        self.ori.resize(n, DQuat::IDENTITY);
        self.radius.resize(n, 0.0);
        self.mass.resize(n, 0.0);
        self.inertia.resize(n, 0.0);
        self.material.resize(n, 0);
        self.kinematic.resize(n, false);
        self.force.resize(n, DVec3::ZERO);
        self.torque.resize(n, DVec3::ZERO);
    }
}

/// The per-step state [`gather_particles`] reads.
pub type GatherQuery<'a> = (&'a ParticleIndex, &'a Position, &'a Velocity, &'a AngularVelocity, &'a Orientation);

/// The constant properties, re-read only when one of them changed or particles were added.
pub type PropertyQuery<'a> = (&'a ParticleIndex, &'a Radius, &'a Mass, &'a Inertia, &'a MaterialId, Has<Kinematic>);

/// Filter: a particle whose properties changed since the last gather (true for new particles).
pub type PropertyChanged = Or<(Changed<Radius>, Changed<Mass>, Changed<Inertia>, Changed<MaterialId>, Changed<ParticleIndex>)>;

/// Copy particle components into [`ParticleCache`] (set `Gather`).
pub fn gather_particles(
    mut cache: ResMut<ParticleCache>,
    q: Query<GatherQuery, With<Particle>>,
    props: Query<PropertyQuery, (With<Particle>, PropertyChanged)>,
    all_props: Query<PropertyQuery, With<Particle>>,
    kinematic_changed: Query<(), (With<Particle>, Or<(Added<Kinematic>, Changed<Kinematic>)>)>,
    mut kinematic_removed: RemovedComponents<Kinematic>,
) {
    let n = q.iter().len();
    let kinematic_flip = !kinematic_changed.is_empty() || kinematic_removed.read().next().is_some();
    let resized = cache.len() != n || kinematic_flip;
    if resized {
        cache.resize(n);
    }
    let c = &mut *cache;
    let write = |c: &mut ParticleCache, (idx, r, m, i, mat, kin): (&ParticleIndex, &Radius, &Mass, &Inertia, &MaterialId, bool)| {
        let k = idx.0 as usize;
        c.radius[k] = r.0;
        c.mass[k] = m.0;
        c.inertia[k] = i.0;
        c.material[k] = mat.0;
        c.kinematic[k] = kin;
    };
    if resized {
        all_props.iter().for_each(|p| write(c, p));
    } else {
        props.iter().for_each(|p| write(c, p));
    }
    for (idx, x, v, w, o) in &q {
        let k = idx.0 as usize;
        debug_assert!(k < n, "ParticleIndex {k} out of range 0..{n}: indices must be dense");
        c.pos[k] = x.0;
        c.vel[k] = v.0;
        c.ang_vel[k] = w.0;
        c.ori[k] = o.0;
    }
}

/// The components [`scatter_particles`] writes.
pub type ScatterQuery<'a> = (&'a ParticleIndex, &'a mut Position, &'a mut Velocity, &'a mut AngularVelocity, &'a mut Orientation);

/// Write the integrated state back to the components (set `Scatter`).
pub fn scatter_particles(cache: Res<ParticleCache>, mut q: Query<ScatterQuery, With<Particle>>) {
    for (idx, mut x, mut v, mut w, mut o) in &mut q {
        let k = idx.0 as usize;
        x.0 = cache.pos[k];
        v.0 = cache.vel[k];
        w.0 = cache.ang_vel[k];
        o.0 = cache.ori[k];
    }
}
