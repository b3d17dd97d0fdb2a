//! Blow-up detection. Systems record problems here; [`crate::sim::Sim::step`] turns them into an error
//! that names the step and the particle or contact, and the run stops.

use bevy_ecs::prelude::*;

use crate::particles::ParticleCache;

/// Why a run stopped.
#[derive(Clone, Debug, PartialEq)]
pub struct HealthFailure {
    /// Step in which the problem was detected (0-based).
    pub step: u64,
    /// Simulated time at the start of that step \[s\].
    pub time_s: f64,
    pub message: String,
}

impl std::fmt::Display for HealthFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "simulation blew up at step {} (t = {:.6} s): {}", self.step, self.time_s, self.message)
    }
}

impl std::error::Error for HealthFailure {}

/// Blow-up thresholds and the first failure of the run.
#[derive(Resource, Clone, Debug)]
pub struct Health {
    /// Largest allowed overlap / smaller radius (scene `safety.max_overlap_ratio`).
    pub max_overlap_ratio: f64,
    /// Largest allowed kinetic energy \[J\]; infinite disables the check.
    pub max_kinetic_energy_j: f64,
    /// Largest overlap ratio seen so far and the step it was seen.
    pub worst_overlap_ratio: f64,
    pub failure: Option<HealthFailure>,
    /// Current step and time, kept up to date by phase control.
    pub step: u64,
    pub time_s: f64,
}

impl Default for Health {
    fn default() -> Self {
        Self { max_overlap_ratio: 0.1, max_kinetic_energy_j: f64::INFINITY, worst_overlap_ratio: 0.0, failure: None, step: 0, time_s: 0.0 }
    }
}

impl Health {
    /// Record a failure (the first one wins).
    pub fn fail(&mut self, message: String) {
        if self.failure.is_none() {
            self.failure = Some(HealthFailure { step: self.step, time_s: self.time_s, message });
        }
    }

    /// Check the step's worst overlap (ratio, slot, is_wall) against the limit.
    pub fn note_overlap(
        &mut self,
        worst: (f64, usize, bool),
        pairs: &[[u32; 2]],
        wall_particle: &[u32],
        wall_ids: &[u16],
        cache: &ParticleCache,
    ) {
        let (ratio, slot, is_wall) = worst;
        if !ratio.is_finite() && ratio != f64::NEG_INFINITY {
            self.fail(format!("non-finite overlap in {}", describe(slot, is_wall, pairs, wall_particle, wall_ids)));
            return;
        }
        self.worst_overlap_ratio = self.worst_overlap_ratio.max(ratio);
        if ratio > self.max_overlap_ratio {
            let what = describe(slot, is_wall, pairs, wall_particle, wall_ids);
            let p = if is_wall { wall_particle[slot] as usize } else { pairs[slot][0] as usize };
            self.fail(format!(
                "overlap {:.3} of the radius exceeds the limit {} in {what} (particle {p} at {:?}, v = {:?} m/s)",
                ratio, self.max_overlap_ratio, cache.pos[p], cache.vel[p]
            ));
        }
    }
}

fn describe(slot: usize, is_wall: bool, pairs: &[[u32; 2]], wall_particle: &[u32], wall_ids: &[u16]) -> String {
    if is_wall {
        format!("the contact of particle {} with wall part {}", wall_particle[slot], wall_ids[slot])
    } else {
        format!("the contact of particles {} and {}", pairs[slot][0], pairs[slot][1])
    }
}
