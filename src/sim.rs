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
        Self { world: World::new(), schedule: new_step_schedule(), pool: None }
    }

    /// Add a plugin.
    pub fn add_plugin(&mut self, plugin: &dyn SimPlugin) -> &mut Self {
        tracing::debug!(plugin = plugin.name(), "adding plugin");
        plugin.build(self);
        self
    }

    /// Run the hot loops on a dedicated pool of `threads` threads (None: rayon's global pool).
    pub fn set_threads(&mut self, threads: Option<usize>) -> Result<(), String> {
        self.pool = match threads {
            None => None,
            Some(n) => {
                Some(rayon::ThreadPoolBuilder::new().num_threads(n.max(1)).build().map_err(|e| format!("cannot start {n} threads: {e}"))?)
            }
        };
        Ok(())
    }

    /// Build the schedule once, turning ambiguity or ordering errors into a message.
    pub fn initialize(&mut self) -> Result<(), String> {
        self.schedule.initialize(&mut self.world).map(|_| ()).map_err(|e| format!("step schedule does not build: {e}"))
    }

    /// Advance one time step. A blow-up detected during the step is returned as an error.
    pub fn step(&mut self) -> Result<(), HealthFailure> {
        self.run_steps(1)
    }

    /// Advance `n` steps, stopping at the first blow-up. The whole loop runs inside the thread pool,
    /// so the caller's thread hands over to the pool once, not once per step.
    pub fn run_steps(&mut self, n: u64) -> Result<(), HealthFailure> {
        let (world, schedule) = (&mut self.world, &mut self.schedule);
        let mut run = move || {
            for _ in 0..n {
                schedule.run(world);
                if let Some(h) = world.get_resource::<Health>()
                    && let Some(f) = &h.failure
                {
                    return Err(f.clone());
                }
            }
            Ok(())
        };
        match &self.pool {
            Some(pool) => pool.install(run),
            None => run(),
        }
    }
}
