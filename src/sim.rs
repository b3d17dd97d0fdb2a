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
        match &self.pool {
            Some(pool) => pool.install(|| self.schedule.run(&mut self.world)),
            None => self.schedule.run(&mut self.world),
        }
        match self.world.get_resource::<Health>() {
            Some(h) if h.failure.is_some() => Err(h.failure.clone().expect("checked is_some")),
            _ => Ok(()),
        }
    }

    /// Advance `n` steps, stopping at the first blow-up.
    pub fn run_steps(&mut self, n: u64) -> Result<(), HealthFailure> {
        for _ in 0..n {
            self.step()?;
        }
        Ok(())
    }
}
