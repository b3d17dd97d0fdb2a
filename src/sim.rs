//! `Sim`: a bevy_ecs `World` plus the one step schedule, and the `SimPlugin` trait that fills them.

use bevy_ecs::prelude::*;

use crate::measurement::{Health, HealthFailure};
use crate::schedule::new_step_schedule;

/// A simulation: the ECS world (entities, components, resources) and the step schedule.
///
/// ```
/// use glam::DVec3;
/// use grist::contact_laws::{ContactLawPlugin, coh_frict::{CohFrict, CohFrictParams}};
/// use grist::core::{CoreConfig, ParticleInit};
/// use grist::materials::Material;
///
/// // One sphere falling freely for 10 steps of 1 ms: Yade's leapfrog gives z = −g·dt²·n(n+1)/2.
/// let mut sim = grist::Sim::with_core(CoreConfig {
///     dt_s: 1e-3,
///     gravity_m_s2: DVec3::new(0.0, 0.0, -9.81),
///     skin_factor: 0.5,
///     max_overlap_ratio: 0.1,
///     materials: vec![Material::frictional("grain", 2092.0, 20e6, 0.3, 40.3)],
/// });
/// sim.add_plugin(&ContactLawPlugin::<CohFrict>::new(CohFrictParams::default()));
/// sim.spawn_particle(ParticleInit::at(DVec3::ZERO, 0.005, 0));
/// sim.prepare().unwrap();
/// sim.run_steps(10).unwrap();
/// let z = sim.particle_states()[0].0.z;
/// assert!((z - (-9.81 * 1e-6 * 55.0)).abs() < 1e-15);
/// ```
pub struct Sim {
    pub world: World,
    pub schedule: Schedule,
    /// Runs once at the end of every [`Sim::run_steps`]: the core plugin writes the particle state back to
    /// the components here (see [`crate::particles::cache::StateWriteBack`]).
    pub write_back: Schedule,
    pool: Option<rayon::ThreadPool>,
}

/// Something that adds resources and systems to a [`Sim`]: the core, a contact law, an effect.
pub trait SimPlugin: Send + Sync {
    /// Insert resources and add systems to their sets.
    fn build(&self, sim: &mut Sim);
    /// Name for logs.
    fn name(&self) -> &str;
}

impl Default for Sim {
    fn default() -> Self {
        Self::new()
    }
}

impl Sim {
    /// An empty simulation with grist's step schedule and no systems.
    pub fn new() -> Self {
        Self { world: World::new(), schedule: new_step_schedule(), write_back: Schedule::default(), pool: None }
    }

    /// Declare that a system reads particle orientations (`Orientation`, `ParticleCache::ori`): the leapfrog
    /// then turns them every step even under a contact law that reads none
    /// ([`crate::dynamics::integrator::OrientationUse`]). For plugins; any order with the law's plugin.
    pub fn require_orientation(&mut self) -> &mut Self {
        self.world.get_resource_or_insert_with(crate::dynamics::integrator::OrientationUse::default).required = true;
        self
    }

    /// Add a plugin.
    pub fn add_plugin(&mut self, plugin: &dyn SimPlugin) -> &mut Self {
        tracing::debug!(plugin = plugin.name(), "adding plugin");
        plugin.build(self);
        self
    }

    /// Run the hot loops on a dedicated pool of `threads` threads (None: as many as rayon's global pool has,
    /// i.e. the cores, or `RAYON_NUM_THREADS`). With more than one, the steps run with the other workers kept
    /// awake ([`with_helpers_awake`]). A simulation that never calls this steps on the caller's thread and
    /// the global pool.
    pub fn set_threads(&mut self, threads: Option<usize>) -> Result<(), String> {
        let n = threads.unwrap_or_else(rayon::current_num_threads).max(1);
        self.pool = Some(rayon::ThreadPoolBuilder::new().num_threads(n).build().map_err(|e| format!("cannot start {n} threads: {e}"))?);
        Ok(())
    }

    /// Threads the steps run on: those of the simulation's own pool, or of the caller's rayon pool while
    /// it has none.
    pub fn threads(&self) -> usize {
        self.pool.as_ref().map_or_else(rayon::current_num_threads, |p| p.current_num_threads())
    }

    /// Build the schedule once, turning ambiguity or ordering errors into a message.
    pub fn initialize(&mut self) -> Result<(), String> {
        self.schedule.initialize(&mut self.world).map(|_| ()).map_err(|e| format!("step schedule does not build: {e}"))
    }

    /// Advance one time step. A blow-up detected during the step is returned as an error.
    pub fn step(&mut self) -> Result<(), HealthFailure> {
        self.run_steps(1)
    }

    /// Advance `n` steps, stopping at the first blow-up, then write the state back to the components
    /// (`write_back`), also after a blow-up, so the components always hold the last step's state when this
    /// returns. The whole loop runs inside the thread pool, so the caller's thread hands over to the pool
    /// once, not once per step.
    pub fn run_steps(&mut self, n: u64) -> Result<(), HealthFailure> {
        let (world, schedule, write_back) = (&mut self.world, &mut self.schedule, &mut self.write_back);
        let mut run = move || {
            let mut result = Ok(());
            for _ in 0..n {
                schedule.run(world);
                if let Some(h) = world.get_resource::<Health>()
                    && let Some(f) = &h.failure
                {
                    result = Err(f.clone());
                    break;
                }
            }
            if n > 0 {
                write_back.run(world);
            }
            result
        };
        match &self.pool {
            Some(pool) if pool.current_num_threads() > 1 => pool.install(|| with_helpers_awake(run)),
            Some(pool) => pool.install(run),
            None => run(),
        }
    }
}

/// Run `work` on a pool worker while every other worker of the pool waits for work awake, not asleep.
///
/// A step has ~10 parallel loops with short serial stretches between them. An idle rayon worker goes to
/// sleep within microseconds, and waking it again took tens of microseconds on the 2-core VM, so each loop
/// started on the calling thread alone (a 4000-slot scan ran no faster on 2 threads than on 1). Here the
/// other workers run a helper that takes pending work (`rayon::yield_now`) until `work` is done, and yields
/// the processor to the OS between tries, so a machine with more runnable threads than cores loses little.
/// The results do not depend on it: every reduction has a fixed order.
///
/// Task sizes: rayon splits a parallel loop's range log₂(threads) times unless a piece is stolen (then again),
/// whatever its `with_min_len`, so on 2 threads the caller's own pieces were a quarter of a loop each, and at
/// a loop's end the other thread waited through the caller's last one. The law pass and the wall detection
/// therefore also cap their tasks (`with_max_len`): `--profile` at 2 threads, four batches of 5–6 rounds against
/// the code before, Forces lower in all four by 0.6–6.4 µs a drum step, NarrowPhase in two of three by ~1.7 µs
/// (small; the same caps on the reduction and the leapfrog made Integrate 1–3 µs slower, not kept).
///
/// `work` starts only once every helper has started. Otherwise a worker could steal a piece of `work` first
/// and pick up its helper while waiting inside that piece: the helper would spin until `work` ends, and
/// `work` would wait for the piece — a deadlock that hung a CI run once (2026-12-14, `tests/cli_run.rs`).
fn with_helpers_awake<R>(work: impl FnOnce() -> R) -> R {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    /// Ends the helpers however `work` ends (a panic included: a helper left running would spin forever).
    struct Stop(Arc<AtomicBool>);
    impl Drop for Stop {
        fn drop(&mut self) {
            self.0.store(false, Ordering::Release);
        }
    }
    let running = Arc::new(AtomicBool::new(true));
    let started = Arc::new(AtomicUsize::new(0));
    let caller = rayon::current_thread_index();
    let helpers = rayon::current_num_threads() - usize::from(caller.is_some());
    let (flag, count) = (running.clone(), started.clone());
    rayon::spawn_broadcast(move |ctx| {
        if Some(ctx.index()) == caller {
            return; // the caller's own copy: it is busy with `work`
        }
        count.fetch_add(1, Ordering::AcqRel);
        while flag.load(Ordering::Acquire) {
            if rayon::yield_now() != Some(rayon::Yield::Executed) {
                std::thread::yield_now();
            }
        }
    });
    let _stop = Stop(running);
    // Before `work` exists no job of it can be stolen, so every helper starts at the top of its worker.
    while started.load(Ordering::Acquire) < helpers {
        std::thread::yield_now();
    }
    work()
}
