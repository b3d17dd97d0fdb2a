//! Bed diagnostics: Yade's unbalanced force and the kinetic energy.

use bevy_ecs::prelude::*;
use rayon::prelude::*;

use crate::collision::{NO_ENTRY, PairContacts, WallContacts};
use crate::dynamics::StepControl;
use crate::measurement::Health;
use crate::particles::ParticleCache;

/// Latest diagnostics, refreshed every `every_steps` steps.
#[derive(Resource, Clone, Debug)]
pub struct BedDiagnostics {
    /// Evaluate every this many steps (0: never).
    pub every_steps: u64,
    /// Yade's `unbalancedForce()`.
    pub unbalanced_force: f64,
    /// \[J\]
    pub kinetic_energy_j: f64,
    /// Number of completed steps at the last evaluation (it ran at the end of that step).
    pub at_step: u64,
}

impl Default for BedDiagnostics {
    fn default() -> Self {
        Self { every_steps: 0, unbalanced_force: f64::INFINITY, kinetic_energy_j: 0.0, at_step: 0 }
    }
}

/// Yade's `unbalancedForce(useMaxForce=False)` (PHYSICS.md §6): mean over dynamic particles of
/// |F + m g| divided by the mean over real contacts of |F_contact|. Chunked sums in a fixed order; pair
/// contacts are summed in pair order (in Verlet slot order, through `of_slot`: the slots are sorted by
/// pair), so a restored state, whose entries are in another order, gives the same bits.
pub fn unbalanced_force(cache: &ParticleCache, pc: &PairContacts, wc: &WallContacts, gravity: glam::DVec3) -> f64 {
    const CHUNK: usize = 4096;
    let (num, ndyn) = (0..cache.len().div_ceil(CHUNK))
        .into_par_iter()
        .map(|k| {
            let mut s = 0.0;
            let mut n = 0usize;
            for p in k * CHUNK..((k + 1) * CHUNK).min(cache.len()) {
                if !cache.kinematic[p] {
                    s += (cache.force[p] + gravity * cache.mass[p]).length();
                    n += 1;
                }
            }
            (s, n)
        })
        .collect::<Vec<_>>()
        .into_iter()
        .fold((0.0, 0usize), |a, b| (a.0 + b.0, a.1 + b.1));
    let mut den = 0.0;
    let mut ncont = 0usize;
    for &e in pc.of_slot.iter().filter(|&&e| e != NO_ENTRY) {
        if pc.touch[e as usize].is_real() {
            den += pc.out[e as usize].force2.length();
            ncont += 1;
        }
    }
    for (f, t) in wc.force.iter().zip(&wc.touch) {
        if t.is_real() {
            den += f.length();
            ncont += 1;
        }
    }
    if ndyn == 0 || ncont == 0 || den == 0.0 {
        return f64::INFINITY;
    }
    (num / ndyn as f64) / (den / ncont as f64)
}

/// Σ ½ m v² + ½ I ω² over particles \[J\] (half-step velocities).
pub fn kinetic_energy_j(cache: &ParticleCache) -> f64 {
    let mut e = 0.0;
    for p in 0..cache.len() {
        e += 0.5 * cache.mass[p] * cache.vel[p].length_squared() + 0.5 * cache.inertia[p] * cache.ang_vel[p].length_squared();
    }
    e
}

/// Refresh [`BedDiagnostics`] and check the kinetic-energy cap (set `Measure`).
pub fn measure_bed(
    mut diag: ResMut<BedDiagnostics>,
    ctl: Res<StepControl>,
    cache: Res<ParticleCache>,
    pc: Res<PairContacts>,
    wc: Res<WallContacts>,
    mut health: ResMut<Health>,
) {
    if diag.every_steps == 0 || !(ctl.step + 1).is_multiple_of(diag.every_steps) {
        return;
    }
    diag.unbalanced_force = unbalanced_force(&cache, &pc, &wc, ctl.gravity_m_s2);
    diag.kinetic_energy_j = kinetic_energy_j(&cache);
    diag.at_step = ctl.step + 1;
    if diag.kinetic_energy_j > health.max_kinetic_energy_j || !diag.kinetic_energy_j.is_finite() {
        let e = diag.kinetic_energy_j;
        let limit = health.max_kinetic_energy_j;
        // Name the most energetic particle: where a runaway usually starts.
        let (p, ep) = (0..cache.len())
            .map(|p| (p, 0.5 * cache.mass[p] * cache.vel[p].length_squared()))
            .fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
        health.fail(format!(
            "kinetic energy {e:.4e} J exceeds the runaway limit {limit:.4e} J; fastest particle {p} at {:?} with {ep:.3e} J (v = {:?} m/s)",
            cache.pos.get(p),
            cache.vel.get(p)
        ));
    }
}
