//! The dense arrays of particle state that the hot loops read and the integrator advances.
//!
//! Particles are entities whose components hold their state and properties. [`gather_particles`] copies
//! components into these arrays (indexed by [`ParticleIndex`]) — all of them on the first step, and after
//! that only a component written since the last exchange ([`SyncedAt`]: a plugin, a snapshot restore, new
//! particles) — and the integrator advances the state here. [`scatter_particles`] writes it back to the
//! components: at the end of every [`crate::Sim::run_steps`] by default, or at the end of every step with
//! [`StateWriteBack::EveryStep`], for a plugin whose systems read the state components during a batch.
//! Within a batch of steps the arrays are ahead of the components; every grist system reads the arrays.
//!
//! The reduced contact force and torque of a step are not state (the next step recomputes them); they
//! live here only, not in components, and are what outputs and tests read (Yade's `O.forces`).

use bevy_ecs::change_detection::{ContiguousRef, Tick};
use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemChangeTick;
use glam::{DQuat, DVec3};

use super::components::*;

/// Dense particle arrays, all of length `len()`, indexed by [`ParticleIndex`].
#[derive(Resource, Debug, Clone)]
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
    /// From this many particles the hot loops prefetch partners' state ([`Self::prefetch_pays`]);
    /// [`PREFETCH_FROM_PARTICLES`] unless a test sets another (0: always, to run that path on a small bed).
    pub prefetch_from: usize,
}

impl Default for ParticleCache {
    fn default() -> Self {
        Self {
            pos: Vec::new(),
            vel: Vec::new(),
            ang_vel: Vec::new(),
            ori: Vec::new(),
            radius: Vec::new(),
            mass: Vec::new(),
            inertia: Vec::new(),
            material: Vec::new(),
            kinematic: Vec::new(),
            force: Vec::new(),
            torque: Vec::new(),
            prefetch_from: PREFETCH_FROM_PARTICLES,
        }
    }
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

    /// Whether the hot loops should prefetch contact partners' state ([`Self::prefetch_partner`]): only on a
    /// bed whose state does not stay in the cache from one pass to the next. On the drum (3713 grains) the
    /// hints cost ~3 % of a step and win nothing; on a tiled bed of 2.5·10⁵ grains the law pass is ~30 % and
    /// the narrow phase ~9 % shorter with them (BENCHMARKS.md, 2026-12-24, third session).
    #[inline]
    pub fn prefetch_pays(&self) -> bool {
        self.len() >= self.prefetch_from
    }

    /// Ask the CPU to start loading particle `p`'s position, velocities and radius (`pos`, `vel`, `ang_vel`,
    /// `radius`) into the cache: a hint that changes no result. The law pass gives it for each partner of the
    /// next block of contacts while it evaluates the current one, so that on a bed larger than the cache the
    /// partners' misses overlap its work instead of stalling the law's long dependent chain one after another
    /// — where [`Self::prefetch_window`]'s stream does not serve: the entries appended since the last rebuild
    /// (for their bodies 1 too: those are in no particle order there).
    #[inline(always)]
    pub fn prefetch_partner(&self, p: usize) {
        prefetch(&self.pos, p);
        prefetch(&self.vel, p);
        prefetch(&self.ang_vel, p);
        prefetch(&self.radius, p);
    }

    /// The prefetch window of the hot loops over pairs sorted by (i, j) whose j − i is at most `reach`: on a
    /// large bed ([`Self::prefetch_pays`]), while a loop is at particle i it asks for the lines of grain
    /// i + window, so every line a later pair reads — its body 1 or its partner, at most `reach` above — was
    /// asked for [`PREFETCH_LEAD_PARTICLES`] grains or more before. None on a small bed, or where the reach
    /// is so large that the window's lines would leave the cache before their use
    /// ([`PREFETCH_REACH_MAX_PARTICLES`]): the loops then prefetch each partner.
    ///
    /// One sequential stream instead of a hint per partner: on the tiled bed of 2.5·10⁵ grains (reach ~460)
    /// the law pass ~11 % and the narrow phase's pair detection ~20 % shorter than with the partners'
    /// hints (BENCHMARKS.md, 2026-12-24, seventh session).
    #[inline]
    pub fn prefetch_window(&self, reach: u32) -> Option<usize> {
        let reach = reach as usize;
        (self.prefetch_pays() && reach <= PREFETCH_REACH_MAX_PARTICLES).then_some(reach + PREFETCH_LEAD_PARTICLES)
    }

    /// Ask the CPU to load the lines of grains `grains` (clamped to the particles) of `pos`, `vel`, `ang_vel`
    /// and `radius`: [`Self::prefetch_partner`] for a range.
    #[inline(always)]
    pub fn prefetch_grains(&self, grains: std::ops::Range<usize>) {
        prefetch_lines(&self.pos, grains.clone());
        prefetch_lines(&self.vel, grains.clone());
        prefetch_lines(&self.ang_vel, grains.clone());
        prefetch_lines(&self.radius, grains);
    }

    /// [`Self::prefetch_grains`] for the position and radius only.
    #[inline(always)]
    pub fn prefetch_grain_positions(&self, grains: std::ops::Range<usize>) {
        prefetch_lines(&self.pos, grains.clone());
        prefetch_lines(&self.radius, grains);
    }

    /// [`Self::prefetch_partner`] for the position and radius only (the narrow phase's distance test).
    #[inline(always)]
    pub fn prefetch_position(&self, p: usize) {
        prefetch(&self.pos, p);
        prefetch(&self.radius, p);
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

/// From this many particles the hot loops prefetch partners' state ([`ParticleCache::prefetch_pays`]): the
/// positions, velocities and spins of 2¹⁵ grains (2.4 MB) already exceed a core's L2 cache on the project's
/// hosts (0.5–2 MiB), and the rest of a grain's per-step data (~0.4 kB) most of the L3 beside them.
pub const PREFETCH_FROM_PARTICLES: usize = 1 << 15;

/// The lead of [`ParticleCache::prefetch_window`] beyond the reach: grains a loop sweeps while a line comes
/// from memory (~40 ns a grain, ~100–200 ns a load). On the tiled bed windows of 512 and 1024 grains for a
/// reach of ~460 ran alike; 2048 was slower.
pub const PREFETCH_LEAD_PARTICLES: usize = 64;

/// The largest reach [`ParticleCache::prefetch_window`] covers: a window of 4096 grains holds ~330 kB of
/// the four arrays, within a core's L2 on the project's hosts.
pub const PREFETCH_REACH_MAX_PARTICLES: usize = 4096;

/// The grains whose lines a loop over pairs sorted by (i, j) asks for at a block of them ([`ParticleCache::prefetch_window`]
/// `window`): from the block's first body 1 + window to the next block's first body 1 + window (`next`, None where
/// no sorted block follows: then past the block's last body 1). Consecutive blocks' ranges abut, so the stream asks
/// for each grain once. `block` is not empty.
#[inline(always)]
pub fn grains_ahead(block: &[[u32; 2]], next: Option<&[u32; 2]>, window: usize) -> std::ops::Range<usize> {
    let end = next.map_or(block[block.len() - 1][0] as usize + 1, |p| p[0] as usize);
    block[0][0] as usize + window..end + window
}

/// A hint to load the cache lines of `v[range]`, clamped to `v` (as [`prefetch`]: no effect on results).
#[inline(always)]
fn prefetch_lines<T>(v: &[T], range: std::ops::Range<usize>) {
    lines_of(v, range).for_each(prefetch_address);
}

/// The addresses of the 64-byte cache lines `v[range]` (clamped to `v`) spans, first to last: element sizes
/// need not divide 64, so an element may straddle two lines.
#[inline(always)]
fn lines_of<T>(v: &[T], range: std::ops::Range<usize>) -> std::iter::StepBy<std::ops::Range<usize>> {
    let (a, b) = (range.start.min(v.len()), range.end.min(v.len()));
    if a >= b {
        return (0..0).step_by(64);
    }
    let (first, end) = (v[a..].as_ptr() as usize & !63, v[b - 1..].as_ptr() as usize + size_of::<T>());
    (first..end).step_by(64)
}

/// A hint to load `v[k]`'s cache line (no effect on results; nothing where the CPU has no such hint, or
/// `k` is out of range).
#[inline(always)]
fn prefetch<T>(v: &[T], k: usize) {
    if let Some(x) = v.get(k) {
        prefetch_address(x as *const T as usize);
    }
}

/// A hint to load the cache line of address `a` (nothing where the CPU has no such hint).
#[inline(always)]
fn prefetch_address(a: usize) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE, the intrinsic's target feature, is part of every x86-64 CPU; a prefetch of any address
    // never faults and makes no value visible to the program.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(a as *const i8)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = a;
}

/// When the integrated state goes back to the particle components.
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum StateWriteBack {
    /// At the end of every [`crate::Sim::run_steps`] (and of a run stopped by a blow-up): a step does not
    /// copy 104 bytes per particle that nothing reads until the batch ends.
    #[default]
    EndOfBatch,
    /// At the end of every step (set `Scatter`), for plugins whose systems read `Position`, `Velocity`,
    /// `AngularVelocity` or `Orientation` during a batch.
    EveryStep,
}

/// The tick of the last exchange between the components and the arrays (a gather or a scatter): a state
/// component not written after it holds the arrays' value or an older one of the same particle (during a
/// batch the arrays are ahead), so only components written after it need copying. None before the first.
#[derive(Resource, Default, Debug, Clone, Copy)]
pub struct SyncedAt(pub Option<Tick>);

/// The state [`gather_particles`] reads, with the change ticks that say what was written since [`SyncedAt`].
pub type GatherQuery<'a> = (&'a ParticleIndex, Ref<'a, Position>, Ref<'a, Velocity>, Ref<'a, AngularVelocity>, Ref<'a, Orientation>);

/// The constant properties, re-read only when one of them changed or particles were added.
pub type PropertyQuery<'a> = (&'a ParticleIndex, &'a Radius, &'a Mass, &'a Inertia, &'a MaterialId, Has<Kinematic>);

/// The change ticks of the properties: a particle whose properties changed since the last gather (or a new one).
pub type PropertyTicks<'a> = (Ref<'a, Radius>, Ref<'a, Mass>, Ref<'a, Inertia>, Ref<'a, MaterialId>, Ref<'a, ParticleIndex>);

/// Particles whose `Kinematic` marker was added or changed since the last gather.
pub type KinematicFlipped = (With<Particle>, Or<(Added<Kinematic>, Changed<Kinematic>)>);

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

/// `dst[idx[k]] = f(src[k])` for the elements of a table slice written after `since` (all with None).
fn copy_written<T, D>(dst: &mut [D], idx: &[ParticleIndex], src: &ContiguousRef<T>, since: Option<Tick>, f: impl Fn(&T) -> D) {
    let this = src.this_run_tick();
    match since {
        None => match consecutive(idx) {
            Some(r) => copy_in(&mut dst[r], src, f),
            None => idx.iter().zip(src.iter()).for_each(|(i, s)| dst[i.0 as usize] = f(s)),
        },
        Some(at) if changed_after(src, at) => {
            for ((i, s), t) in idx.iter().zip(src.iter()).zip(src.changed_ticks_slice()) {
                if t.is_newer_than(at, this) {
                    dst[i.0 as usize] = f(s);
                }
            }
        }
        Some(_) => {}
    }
}

/// Copy particle components into [`ParticleCache`] (set `Gather`): every property when one changed, and
/// the state components written since the last exchange with the components ([`SyncedAt`]).
#[allow(clippy::too_many_arguments)]
pub fn gather_particles(
    mut cache: ResMut<ParticleCache>,
    q: Query<GatherQuery, With<Particle>>,
    props: Query<PropertyQuery, With<Particle>>,
    prop_ticks: Query<PropertyTicks, With<Particle>>,
    mut synced: ResMut<SyncedAt>,
    ticks: SystemChangeTick,
    kinematic_changed: Query<(), KinematicFlipped>,
    mut kinematic_removed: RemovedComponents<Kinematic>,
) {
    let n = q.iter().len();
    let kinematic_flip = !kinematic_changed.is_empty() || kinematic_removed.read().next().is_some();
    // Particles added: the arrays grow, the new ones' components are newer than the last exchange (spawned
    // after it) and are copied below. Fewer particles (indices no longer dense): copy everything.
    let shrunk = cache.len() > n;
    let resized = cache.len() != n || kinematic_flip;
    let since = if shrunk { None } else { synced.0 };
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
    // Was any state component written after the last exchange? (On a plain step: no, and the two scans of
    // change ticks, side by side, are all the gather does.)
    let state_written = || {
        since.is_none_or(|at| {
            q.contiguous_iter().map_or(true, |mut tables| {
                tables.any(|(_, x, v, w, o)| changed_after(&x, at) || changed_after(&v, at) || changed_after(&w, at) || changed_after(&o, at))
            })
        })
    };
    let (changed, state_written) = rayon::join(props_changed, state_written);
    if resized {
        cache.resize(n);
    }
    // `bypass_change_detection`: most steps write nothing here. When the state is copied, the arrays are
    // marked changed: their change tick tells the rebuild check that the integrator's displacements
    // (`collision::neighbor_list::MovedSinceBuild`) no longer describe these positions.
    if state_written {
        cache.set_changed();
    }
    let c = cache.bypass_change_detection();
    if resized || changed {
        for (idx, r, m, i, mat, kin) in &props {
            let k = idx.0 as usize;
            (c.radius[k], c.mass[k], c.inertia[k], c.material[k], c.kinematic[k]) = (r.0, m.0, i.0, mat.0, kin);
        }
    }
    // State: table by table (bevy's contiguous access), each component slice skipped at once unless some
    // element of it was written after the last exchange. A table whose particles have consecutive indices
    // — the usual case, as particles are spawned in index order — is copied in one range on the first step.
    match q.contiguous_iter() {
        _ if !state_written => {}
        Ok(tables) => {
            for (idx, x, v, w, o) in tables {
                debug_assert!(idx.iter().all(|i| (i.0 as usize) < n), "ParticleIndex out of range 0..{n}: indices must be dense");
                copy_written(&mut c.pos, idx, &x, since, |s| s.0);
                copy_written(&mut c.vel, idx, &v, since, |s| s.0);
                copy_written(&mut c.ang_vel, idx, &w, since, |s| s.0);
                copy_written(&mut c.ori, idx, &o, since, |s| s.0);
            }
        }
        // not readable by table (sparse-set storage): entity by entity, the same rule
        Err(_) => {
            let written = |t: Tick| since.is_none_or(|at| t.is_newer_than(at, ticks.this_run()));
            for (idx, x, v, w, o) in &q {
                let i = idx.0 as usize;
                if written(x.last_changed()) {
                    c.pos[i] = x.0;
                }
                if written(v.last_changed()) {
                    c.vel[i] = v.0;
                }
                if written(w.last_changed()) {
                    c.ang_vel[i] = w.0;
                }
                if written(o.last_changed()) {
                    c.ori[i] = o.0;
                }
            }
        }
    }
    synced.0 = Some(ticks.this_run());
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

/// Write the integrated state back to the components: at the end of a batch of steps
/// ([`crate::Sim::run_steps`]), or in set `Scatter` with [`StateWriteBack::EveryStep`].
pub fn scatter_particles(cache: Res<ParticleCache>, mut q: Query<ScatterQuery, With<Particle>>, mut synced: ResMut<SyncedAt>, ticks: SystemChangeTick) {
    synced.0 = Some(ticks.this_run());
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

    /// The window covers a reach plus the lead, on a large bed only and only up to the largest reach.
    #[test]
    fn prefetch_window_needs_a_large_bed_and_a_bounded_reach() {
        let mut c = ParticleCache { pos: vec![DVec3::ZERO; 10], ..Default::default() };
        c.prefetch_from = 11;
        assert_eq!(c.prefetch_window(100), None, "10 grains, prefetching from 11");
        c.prefetch_from = 10;
        assert_eq!(c.prefetch_window(100), Some(100 + PREFETCH_LEAD_PARTICLES));
        assert_eq!(c.prefetch_window(PREFETCH_REACH_MAX_PARTICLES as u32), Some(PREFETCH_REACH_MAX_PARTICLES + PREFETCH_LEAD_PARTICLES));
        assert_eq!(c.prefetch_window(PREFETCH_REACH_MAX_PARTICLES as u32 + 1), None);
    }

    /// A block's range starts a window above its first body 1 and ends where the next block's starts (or past
    /// its own last body 1): the ranges of consecutive blocks abut and cover every grain from the first.
    #[test]
    fn grains_ahead_of_consecutive_blocks_abut() {
        let pairs: Vec<[u32; 2]> = vec![[0, 3], [0, 9], [2, 4], [2, 5], [2, 6], [5, 7], [8, 9], [8, 10]];
        let w = 100;
        let ranges: Vec<_> = pairs.chunks(3).enumerate().map(|(b, block)| grains_ahead(block, pairs.get(3 * (b + 1)), w)).collect();
        assert_eq!(ranges, vec![100..102, 102..108, 108..109]);
        assert_eq!(grains_ahead(&pairs[..2], None, 0), 0..1, "no next block: past the last body 1");
    }

    /// The lines a range spans: every byte of its elements lies in one of them, each line once, in order; a
    /// range past the end is clamped, an empty one spans none.
    #[test]
    fn lines_of_a_range_cover_its_bytes_and_no_more() {
        let v = vec![DVec3::ZERO; 100]; // 24-byte elements: some straddle two lines
        for (a, b) in [(0, 1), (0, 100), (2, 3), (5, 37), (99, 100), (90, 150)] {
            let lines: Vec<usize> = lines_of(&v, a..b).collect();
            let (lo, hi) = (v[a..].as_ptr() as usize, v[..b.min(100)].as_ptr_range().end as usize);
            assert_eq!(lines[0], lo & !63, "{a}..{b}: the first element's line");
            assert!(lines.windows(2).all(|w| w[1] == w[0] + 64), "{a}..{b}: consecutive lines");
            assert!(*lines.last().unwrap() < hi && lines.last().unwrap() + 64 >= hi, "{a}..{b}: up to the last byte's line");
        }
        assert_eq!(lines_of(&v, 7..7).count(), 0);
        assert_eq!(lines_of(&v, 120..130).count(), 0);
        #[allow(clippy::reversed_empty_ranges)] // a reversed range on purpose: it must span nothing
        let reversed = 50..40;
        assert_eq!(lines_of(&v, reversed).count(), 0);
    }

    /// Gather copies every particle to its index on the first run, across the two tables a `Kinematic`
    /// marker makes (indices out of order in one); re-reads properties only when one changed; later copies
    /// only the state components written since the last gather or scatter, element by element, so arrays
    /// that are ahead of the components (as during a batch of steps) keep their values; scatter writes the
    /// state back.
    #[test]
    fn gather_copies_what_was_written_since_the_last_exchange_and_scatter_writes_back() {
        let mut world = World::new();
        world.insert_resource(ParticleCache::default());
        world.insert_resource(SyncedAt::default());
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
        // after a scatter, with nothing else written, a gather copies nothing: the arrays may be ahead of
        // the components (within a batch of steps they are), and a value planted there survives
        world.resource_mut::<ParticleCache>().vel[0] = DVec3::splat(-5.0);
        world.resource_mut::<ParticleCache>().pos[3] = DVec3::splat(-6.0);
        gather.run(&mut world);
        assert_eq!(world.resource::<ParticleCache>().vel[0], DVec3::splat(-5.0));
        // a component written after the last exchange is copied, and only that one: the same particle's
        // other components and the other particles keep the arrays' (newer) values
        world.get_mut::<Velocity>(ids[3]).unwrap().0 = DVec3::X;
        gather.run(&mut world);
        let c = world.resource::<ParticleCache>();
        assert_eq!(c.vel[1], DVec3::X);
        assert_eq!(c.vel[0], DVec3::splat(-5.0));
        assert_eq!(c.pos[3], DVec3::splat(-6.0));
        assert_eq!(c.pos[1], DVec3::new(1.0, 0.0, 0.0));
        // a particle spawned later: the arrays grow, its state is copied, the others keep theirs
        spawn(&mut world, 4, false);
        gather.run(&mut world);
        let c = world.resource::<ParticleCache>();
        assert_eq!((c.len(), c.pos[4], c.mass[4]), (5, DVec3::new(4.0, 0.0, 0.0), 5.0));
        assert_eq!(c.vel[0], DVec3::splat(-5.0));
        // a particle made kinematic moves to another table with its change ticks: its flag is re-read, its
        // state (the arrays' newer values) is not overwritten
        world.entity_mut(ids[1]).insert(Kinematic);
        gather.run(&mut world);
        let c = world.resource::<ParticleCache>();
        assert!(c.kinematic[0]);
        assert_eq!(c.vel[0], DVec3::splat(-5.0));
        // the same in the kinematic particle's table
        world.get_mut::<Position>(ids[2]).unwrap().0 = DVec3::splat(8.0);
        gather.run(&mut world);
        assert_eq!(world.resource::<ParticleCache>().pos[2], DVec3::splat(8.0));
    }
}
