//! The dense per-step copy of particle state that the hot loops read.
//!
//! Components are the source of truth. [`gather_particles`] copies them into these arrays at the start
//! of every step (indexed by [`ParticleIndex`]); the integrator writes the new state here and
//! [`scatter_particles`] writes it back to the components at the end of the step, so no second copy
//! survives a step.
//!
//! A gather copies the state only when something other than the scatter wrote it since (a plugin, a
//! snapshot restore, new particles): [`ScatteredAt`] keeps the tick of the last scatter, and the change
//! ticks of the state components tell whether any was written after it. In a plain run the components
//! hold exactly what the cache holds after the scatter, so the copy would change nothing.
//!
//! The reduced contact force and torque of a step are not state (the next step recomputes them); they
//! live here only, not in components, and are what outputs and tests read (Yade's `O.forces`).

use bevy_ecs::change_detection::{ContiguousRef, Tick};
use bevy_ecs::prelude::*;
use bevy_ecs::system::{SystemChangeTick, SystemParam};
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

/// The tick at which [`scatter_particles`] last wrote the state components; None before the first.
#[derive(Resource, Default, Debug, Clone, Copy)]
pub struct ScatteredAt(pub Option<Tick>);

/// The per-step state [`gather_particles`] reads.
pub type GatherQuery<'a> = (&'a ParticleIndex, &'a Position, &'a Velocity, &'a AngularVelocity, &'a Orientation);

/// The constant properties, re-read only when one of them changed or particles were added.
pub type PropertyQuery<'a> = (&'a ParticleIndex, &'a Radius, &'a Mass, &'a Inertia, &'a MaterialId, Has<Kinematic>);

/// The change ticks of the properties: a particle whose properties changed since the last gather (or a new one).
pub type PropertyTicks<'a> = (Ref<'a, Radius>, Ref<'a, Mass>, Ref<'a, Inertia>, Ref<'a, MaterialId>, Ref<'a, ParticleIndex>);

/// The change ticks of the state, to tell whether anything but the scatter wrote it.
pub type StateTicks<'a> = (Ref<'a, Position>, Ref<'a, Velocity>, Ref<'a, AngularVelocity>, Ref<'a, Orientation>);

/// True when some component of the table slice changed after tick `since`: `Tick::is_newer_than` for the
/// youngest tick of the slice, as a branch-free minimum of ages that the compiler vectorises.
fn changed_after<T>(r: &ContiguousRef<T>, since: Tick) -> bool {
    let this = r.this_run_tick().get();
    let since_age = this.wrapping_sub(since.get()).min(Tick::MAX.get());
    let youngest = r.changed_ticks_slice().iter().map(|t| this.wrapping_sub(t.get())).min().unwrap_or(u32::MAX);
    youngest.min(Tick::MAX.get()) < since_age
}

/// True when some component of the table slice changed since the system last ran.
fn any_changed<T>(r: &ContiguousRef<T>) -> bool {
    changed_after(r, r.last_run_tick())
}

/// What a gather needs to tell whether the cache already holds the state: the last scatter's tick, the
/// state components' change ticks, this run's tick.
#[derive(SystemParam)]
pub struct ScatterCheck<'w, 's> {
    scattered: Res<'w, ScatteredAt>,
    state_ticks: Query<'w, 's, StateTicks<'static>, With<Particle>>,
    ticks: SystemChangeTick,
}

impl ScatterCheck<'_, '_> {
    /// True when nothing but the last scatter wrote the state components or the cache (last changed at
    /// `cache_changed`) since it ran, so the cache already holds the components' values. False when it
    /// cannot tell (no scatter yet, a table not readable as slices).
    fn cache_is_current(&self, cache_changed: Tick) -> bool {
        let Some(at) = self.scattered.0 else { return false };
        if cache_changed.is_newer_than(at, self.ticks.this_run()) {
            return false; // the cache was written after the scatter (outside the step's integrator)
        }
        self.state_ticks.contiguous_iter().is_ok_and(|mut tables| {
            !tables.any(|(x, v, w, o)| changed_after(&x, at) || changed_after(&v, at) || changed_after(&w, at) || changed_after(&o, at))
        })
    }
}

/// Copy particle components into [`ParticleCache`] (set `Gather`).
pub fn gather_particles(
    mut cache: ResMut<ParticleCache>,
    q: Query<GatherQuery, With<Particle>>,
    props: Query<PropertyQuery, With<Particle>>,
    prop_ticks: Query<PropertyTicks, With<Particle>>,
    scatter: ScatterCheck,
    kinematic_changed: Query<(), (With<Particle>, Or<(Added<Kinematic>, Changed<Kinematic>)>)>,
    mut kinematic_removed: RemovedComponents<Kinematic>,
) {
    let n = q.iter().len();
    let kinematic_flip = !kinematic_changed.is_empty() || kinematic_removed.read().next().is_some();
    let resized = cache.len() != n || kinematic_flip;
    // Properties rarely change (an effect's mass scaling, new particles): scan the change ticks table by
    // table as slices, and re-read all of them when any changed.
    // (A query that cannot be read by table — a component moved to sparse-set storage — re-reads every step.)
    let props_changed = || {
        prop_ticks.contiguous_iter().map_or(true, |ticks| {
            ticks
                .into_iter()
                .any(|(r, m, i, mat, idx)| any_changed(&r) || any_changed(&m) || any_changed(&i) || any_changed(&mat) || any_changed(&idx))
        })
    };
    // The two scans of change ticks side by side: on a plain step they are all the gather does.
    let cache_changed = cache.last_changed();
    let (current, changed) = rayon::join(|| !resized && scatter.cache_is_current(cache_changed), props_changed);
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
    if resized || changed {
        props.iter().for_each(|p| write(c, p));
    }
    if current && !changed {
        return; // the state is what the last scatter wrote: nothing to copy
    }
    // Table by table: the components come as slices (bevy's contiguous access), and a table whose
    // particles have consecutive indices — the usual case, as particles are spawned in index order — is a
    // straight copy into one range of the arrays.
    let Ok(tables) = q.contiguous_iter() else {
        // not readable by table (sparse-set storage): entity by entity
        for (idx, x, v, w, o) in &q {
            let i = idx.0 as usize;
            (c.pos[i], c.vel[i], c.ang_vel[i], c.ori[i]) = (x.0, v.0, w.0, o.0);
        }
        return;
    };
    for (idx, x, v, w, o) in tables {
        match consecutive(idx) {
            Some(r) => {
                copy_in(&mut c.pos[r.clone()], x, |s| s.0);
                copy_in(&mut c.vel[r.clone()], v, |s| s.0);
                copy_in(&mut c.ang_vel[r.clone()], w, |s| s.0);
                copy_in(&mut c.ori[r], o, |s| s.0);
            }
            None => {
                for (k, i) in idx.iter().enumerate() {
                    let i = i.0 as usize;
                    debug_assert!(i < n, "ParticleIndex {i} out of range 0..{n}: indices must be dense");
                    c.pos[i] = x[k].0;
                    c.vel[i] = v[k].0;
                    c.ang_vel[i] = w[k].0;
                    c.ori[i] = o[k].0;
                }
            }
        }
    }
}

/// The index range of a table whose particles' indices are consecutive, ascending.
fn consecutive(idx: &[ParticleIndex]) -> Option<std::ops::Range<usize>> {
    let first = idx.first()?.0 as usize;
    idx.iter().enumerate().all(|(k, i)| i.0 as usize == first + k).then(|| first..first + idx.len())
}

/// `dst[k] = f(&src[k])`. (Serial: split over rayon tasks, the eight copies of a drum step were slower.)
#[inline]
fn copy_in<S, T>(dst: &mut [T], src: &[S], f: impl Fn(&S) -> T) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = f(s);
    }
}

/// The components [`scatter_particles`] writes.
pub type ScatterQuery<'a> = (&'a ParticleIndex, &'a mut Position, &'a mut Velocity, &'a mut AngularVelocity, &'a mut Orientation);

/// Write the integrated state back to the components (set `Scatter`).
pub fn scatter_particles(
    cache: Res<ParticleCache>,
    mut q: Query<ScatterQuery, With<Particle>>,
    mut scattered: ResMut<ScatteredAt>,
    ticks: SystemChangeTick,
) {
    scattered.0 = Some(ticks.this_run());
    let c = &*cache;
    let Ok(tables) = q.contiguous_iter_mut() else {
        // not readable by table (sparse-set storage): entity by entity
        for (idx, mut x, mut v, mut w, mut o) in &mut q {
            let i = idx.0 as usize;
            (x.0, v.0, w.0, o.0) = (c.pos[i], c.vel[i], c.ang_vel[i], c.ori[i]);
        }
        return;
    };
    for (idx, mut x, mut v, mut w, mut o) in tables {
        // (`as_mut` marks the components changed, as per-entity writes would)
        let (x, v, w, o) = (x.as_mut(), v.as_mut(), w.as_mut(), o.as_mut());
        match consecutive(idx) {
            Some(r) => {
                copy_in(x, &c.pos[r.clone()], |&s| Position(s));
                copy_in(v, &c.vel[r.clone()], |&s| Velocity(s));
                copy_in(w, &c.ang_vel[r.clone()], |&s| AngularVelocity(s));
                copy_in(o, &c.ori[r], |&s| Orientation(s));
            }
            None => {
                for (k, i) in idx.iter().enumerate() {
                    let i = i.0 as usize;
                    x[k].0 = c.pos[i];
                    v[k].0 = c.vel[i];
                    w[k].0 = c.ang_vel[i];
                    o[k].0 = c.ori[i];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spawn(world: &mut World, k: u32, kinematic: bool) -> Entity {
        let x = DVec3::new(k as f64, 0.0, 0.0);
        let mut e = world.spawn((
            Particle,
            ParticleIndex(k),
            Position(x),
            Velocity(DVec3::Y * k as f64),
            AngularVelocity(DVec3::Z),
            Orientation(DQuat::IDENTITY),
            Radius(0.001 * (k + 1) as f64),
            Mass(1.0 + k as f64),
            Inertia(0.1),
            MaterialId(0),
        ));
        if kinematic {
            e.insert(Kinematic);
        }
        e.id()
    }

    /// Gather copies every particle to its index — whether a table's indices run consecutively (one range)
    /// or not (one by one), across the two tables a `Kinematic` marker makes — and picks up a property that
    /// changed between steps, and only then re-reads properties; scatter writes the state back.
    #[test]
    fn gather_follows_indices_and_changed_properties_and_scatter_writes_back() {
        let mut world = World::new();
        world.insert_resource(ParticleCache::default());
        world.insert_resource(ScatteredAt::default());
        // indices out of spawn order in the dynamic table, one kinematic particle in a table of its own
        let ids: Vec<Entity> = [(3, false), (0, false), (2, true), (1, false)].iter().map(|&(k, kin)| spawn(&mut world, k, kin)).collect();
        let mut gather = bevy_ecs::schedule::Schedule::default();
        gather.add_systems(gather_particles);
        gather.run(&mut world);
        let c = world.resource::<ParticleCache>();
        for k in 0..4 {
            assert_eq!(c.pos[k], DVec3::new(k as f64, 0.0, 0.0));
            assert_eq!(c.vel[k], DVec3::Y * k as f64);
            assert_eq!(c.mass[k], 1.0 + k as f64);
            assert_eq!(c.kinematic[k], k == 2);
        }
        // a property changed by a system between steps (as `density_scale` does) is re-read
        world.get_mut::<Mass>(ids[0]).unwrap().0 = 40.0;
        gather.run(&mut world);
        assert_eq!(world.resource::<ParticleCache>().mass[3], 40.0);
        // unchanged properties are not re-read: a value planted in the cache survives
        world.resource_mut::<ParticleCache>().mass[1] = -1.0;
        gather.run(&mut world);
        assert_eq!(world.resource::<ParticleCache>().mass[1], -1.0);
        // scatter: cache → components
        world.resource_mut::<ParticleCache>().pos[2] = DVec3::splat(7.0);
        world.resource_mut::<ParticleCache>().ori[1] = DQuat::from_rotation_z(0.5);
        let mut scatter = bevy_ecs::schedule::Schedule::default();
        scatter.add_systems(scatter_particles);
        scatter.run(&mut world);
        assert_eq!(world.get::<Position>(ids[2]).unwrap().0, DVec3::splat(7.0));
        assert_eq!(world.get::<Orientation>(ids[3]).unwrap().0, DQuat::from_rotation_z(0.5));
        assert_eq!(world.get::<Position>(ids[0]).unwrap().0, DVec3::new(3.0, 0.0, 0.0));
        // after a scatter, with nothing else written, a gather copies nothing: a value planted in the
        // cache without change detection survives it
        world.resource_mut::<ParticleCache>().bypass_change_detection().vel[0] = DVec3::splat(-5.0);
        gather.run(&mut world);
        assert_eq!(world.resource::<ParticleCache>().vel[0], DVec3::splat(-5.0));
        // a component written after the scatter is picked up (with every other particle's state)
        world.get_mut::<Velocity>(ids[3]).unwrap().0 = DVec3::X;
        gather.run(&mut world);
        assert_eq!(world.resource::<ParticleCache>().vel[1], DVec3::X);
        assert_eq!(world.resource::<ParticleCache>().vel[0], DVec3::ZERO);
        // so is a cache written (with change detection) after the scatter: the components win
        scatter.run(&mut world);
        world.resource_mut::<ParticleCache>().pos[0] = DVec3::splat(9.0);
        gather.run(&mut world);
        assert_eq!(world.resource::<ParticleCache>().pos[0], DVec3::ZERO);
    }
}
