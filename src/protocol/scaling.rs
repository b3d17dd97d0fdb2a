//! The scaling series (issue 3): cost per particle-step from ~4·10³ to ~2.5·10⁵ particles.
//!
//! Depositing 2.5·10⁵ spheres would take hours, so the series tiles a deposited bed instead: the bed of a
//! slice is copied k times along the drum axis into a drum k times as long with k times the stations.
//! Where the blade pattern of a copy differs from the slice's (the station angles keep advancing, and the
//! two blades of a station have opposite tilts), the grains a blade would cut through are left out, so no
//! copy starts with an overlap. Every copy is the same packed bed up to those few grains, so each size does
//! the same work per particle: the cost per particle-step should be flat.
//! The copies are bonded afresh (one setCohesionNow step), then mixed as in `grist bench`.

use crate::contact_laws::LawRegistry;
use crate::core::ParticleInit;
use crate::dynamics::Phase;
use crate::particles::ParticleCache;
use crate::protocol::RunError;
use crate::protocol::build::build_empty;
use crate::scene::Scene;
use crate::sim::Sim;

/// `base` made `copies` times longer, with `copies` times the stations.
pub fn tiled_scene(base: &Scene, copies: usize) -> Scene {
    let mut file = base.file.clone();
    file.drum.length_m *= copies as f64;
    if let Some(a) = file.agitator.as_mut() {
        a.stations *= copies as u32;
    }
    file.particles.count = (base.file.particles.count as usize * copies) as u32;
    Scene { file, path: base.path.clone() }
}

/// A simulation of `tiled_scene(base, copies)` holding `copies` copies of the bed in `bed` (positions,
/// velocities, spins and radii) less the grains that a wall or agitator part would cut by more than 5 % of their radius, bonded at
/// its contacts, at rest. Returns it with the number of grains left out.
pub fn tiled_sim(base: &Scene, bed: &ParticleCache, copies: usize, registry: &LawRegistry) -> Result<(Sim, usize), RunError> {
    let scene = tiled_scene(base, copies);
    let mut sim = build_empty(&scene, registry)?;
    let obstacles = crate::protocol::build::obstacle_shapes(&scene);
    let mat = scene.material_id(&scene.file.particles.material);
    let shift = base.file.drum.length_m;
    let mut left_out = 0;
    let mut particles = Vec::with_capacity(copies * bed.len());
    for k in 0..copies {
        let dx = glam::DVec3::X * (k as f64 * shift);
        for i in 0..bed.len() {
            let x = bed.pos[i] + dx;
            // A grain resting on a wall overlaps it by ~1 % of its radius; one a blade cuts through, by more.
            if obstacles.iter().any(|o| o.gap_m(x) < 0.95 * bed.radius[i]) {
                left_out += 1;
                continue;
            }
            let mut p = ParticleInit::at(x, bed.radius[i], mat);
            p.vel = bed.vel[i];
            p.ang_vel = bed.ang_vel[i];
            particles.push(p);
        }
    }
    sim.spawn_particles(&particles);
    drop(particles);
    sim.prepare().map_err(RunError::Other)?;
    sim.world.insert_resource(Phase::ActivateCohesion { bond_new_contacts: scene.file.cohesion.bond_new_contacts });
    sim.step()?;
    sim.world.insert_resource(Phase::Rest { damping: 0.0, bond_new_contacts: scene.file.cohesion.bond_new_contacts });
    Ok((sim, left_out))
}

/// `bed` tiled into about `target` grains (at least one copy) by [`tiled_sim`], set mixing at `omega_rad_per_s`
/// ([`bench_mixing`]): (simulation, grains, copies).
pub fn tiled_mixing_sim(
    base: &Scene,
    bed: &ParticleCache,
    target: usize,
    omega_rad_per_s: f64,
    registry: &LawRegistry,
) -> Result<(Sim, usize, usize), RunError> {
    let copies = ((target as f64 / bed.len() as f64).round() as usize).max(1);
    let (mut sim, left_out) = tiled_sim(base, bed, copies, registry)?;
    sim.world.insert_resource(bench_mixing(omega_rad_per_s));
    Ok((sim, copies * bed.len() - left_out, copies))
}

/// The mixing phase every benchmark times: the agitator at `omega_rad_per_s`, no damping, new contacts bonded.
pub fn bench_mixing(omega_rad_per_s: f64) -> Phase {
    Phase::Mix { omega_rad_per_s, damping: 0.0, bond_new_contacts: true }
}

/// Heap bytes of a vector's allocation.
fn bytes<T>(v: &Vec<T>) -> usize {
    v.capacity() * std::mem::size_of::<T>()
}

/// Where the memory of a simulation sits: heap bytes (allocated capacity) of the dense arrays, by
/// structure. The ECS tables, the allocator's slack and the binary are not in it.
pub fn memory_census(world: &bevy_ecs::world::World) -> Vec<(&'static str, usize)> {
    use crate::collision::{NeighborList, PairContacts, WallContacts};
    let c = world.resource::<ParticleCache>();
    let l = world.resource::<NeighborList>();
    let pc = world.resource::<PairContacts>();
    let wc = world.resource::<WallContacts>();
    let law = world.resource::<crate::contact_laws::ActiveLaw>();
    vec![
        (
            "particle arrays",
            bytes(&c.pos)
                + bytes(&c.vel)
                + bytes(&c.ang_vel)
                + bytes(&c.ori)
                + bytes(&c.radius)
                + bytes(&c.mass)
                + bytes(&c.inertia)
                + bytes(&c.material)
                + bytes(&c.kinematic)
                + bytes(&c.force)
                + bytes(&c.torque),
        ),
        (
            "Verlet list",
            bytes(&l.pairs)
                + bytes(&l.pos_at_build)
                + l.remap.as_ref().map_or(0, bytes)
                + bytes(&l.static_near)
                + bytes(&l.agitator_near_start)
                + bytes(&l.agitator_near)
                + l.build_grid_bytes(),
        ),
        (
            "pair contacts",
            bytes(&pc.pair)
                + bytes(&pc.touch)
                + bytes(&pc.held)
                + bytes(&pc.contact)
                + bytes(&pc.out)
                + bytes(&pc.of_slot)
                + bytes(&pc.new_slots)
                + pc.remap.as_ref().map_or(0, bytes)
                + pc.reorder.as_ref().map_or(0, |r| r.bytes()),
        ),
        ("pair incidence (reduction index)", pc.incidence.bytes()),
        (
            "wall contacts",
            bytes(&wc.start)
                + bytes(&wc.particle)
                + bytes(&wc.wall)
                + bytes(&wc.touch)
                + bytes(&wc.contact)
                + bytes(&wc.force)
                + bytes(&wc.moment)
                + bytes(&wc.point)
                + bytes(&wc.new_slots)
                + bytes(&wc.remap),
        ),
        ("law history", (law.history_bytes)(world)),
    ]
}

/// Resident memory of this process now (Linux `VmRSS`) \[bytes\]; None where unavailable.
pub fn rss_bytes() -> Option<u64> {
    status_kib("VmRSS:").map(|k| k * 1024)
}

fn status_kib(key: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(key))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Peak resident memory of this process so far (Linux `VmHWM`) \[bytes\]; None where unavailable. Since the last
/// [`restart_peak_rss`], where that succeeded.
pub fn peak_rss_bytes() -> Option<u64> {
    status_kib("VmHWM:").map(|k| k * 1024)
}

/// Start a new peak for [`peak_rss_bytes`], for a measurement of what comes next only: hand the heap's free
/// memory back to the system (glibc keeps freed blocks below its mmap threshold, in every thread's arena, for
/// reuse: they stay resident) and reset the kernel's high-water mark to the resident memory now (Linux
/// `/proc/self/clear_refs`, value 5). The scaling series calls it before each size, so that a size's peak is its
/// own and not that of the earlier sizes' freed but retained memory. Returns false where the mark could not be
/// reset (then the peak is the process's).
pub fn restart_peak_rss() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only returns free heap memory to the system; no allocation is live in what it frees.
    unsafe {
        libc::malloc_trim(0);
    }
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::load_scene;

    /// A peak restarted after 128 MiB were touched and freed is the resident memory of now, not the 128 MiB's.
    #[test]
    fn a_restarted_peak_forgets_freed_memory() {
        let big: Vec<u8> = vec![1; 128 << 20];
        assert_eq!(big.iter().step_by(4096).map(|&b| b as usize).sum::<usize>(), (128 << 20) / 4096);
        drop(big);
        let (Some(before), true) = (peak_rss_bytes(), restart_peak_rss()) else {
            return; // no /proc here, or the mark cannot be reset: nothing to check
        };
        let after = peak_rss_bytes().unwrap();
        assert!(after + (64 << 20) < before, "peak {before} B before the restart, {after} B after");
    }

    #[test]
    fn a_tiled_scene_is_longer_with_more_stations() {
        let slice = load_scene(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/drum_slice.ron"))).unwrap();
        let t = tiled_scene(&slice, 3);
        assert_eq!(t.file.agitator.as_ref().unwrap().stations, 6);
        assert_eq!(t.file.particles.count, 3 * slice.file.particles.count);
        assert!((t.file.drum.length_m - 3.0 * slice.file.drum.length_m).abs() < 1e-15);
    }
}
