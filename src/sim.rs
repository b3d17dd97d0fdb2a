//! `Sim`: a bevy_ecs `World` plus the one step schedule, and the `SimPlugin` trait that fills them.

use bevy_ecs::prelude::*;

use crate::measurement::{Health, HealthFailure};
use crate::schedule::new_step_schedule;

/// A simulation: the ECS world (entities, components, resources) and the step schedule.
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
            Some(n) => Some(
                rayon::ThreadPoolBuilder::new().num_threads(n.max(1)).build().map_err(|e| format!("cannot start {n} threads: {e}"))?,
            ),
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
                if let Some(h) = world.get_resource::<Health>() {
                    if let Some(f) = &h.failure {
                        return Err(f.clone());
                    }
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
