//! The Verlet rebuild check takes the displacements since the last build (the two largest, and the fast
//! grains) from the integrator (`MovedSinceBuild`) instead of scanning the positions: they must be exactly
//! the scan's, and a position
//! written by anything else between steps — a component, or the particle arrays themselves — must make the
//! check scan again, so a particle moved by hand onto a grain it does not list still rebuilds the list.

use bevy_ecs::change_detection::DetectChanges;
use glam::DVec3;
use grist::collision::NeighborList;
use grist::collision::neighbor_list::MovedSinceBuild;
use grist::contact_laws::{
    ContactLawPlugin,
    coh_frict::{CohFrict, CohFrictParams},
};
use grist::core::{CoreConfig, ParticleInit};
use grist::materials::Material;
use grist::particles::{ParticleCache, Position};

const R: f64 = 0.005;

/// A loose cloud of 60 spheres flying with different velocities (up to `speed` m/s a component), in zero
/// gravity.
fn cloud(speed: f64) -> grist::Sim {
    let mut sim = grist::Sim::with_core(CoreConfig {
        dt_s: 1e-4,
        gravity_m_s2: DVec3::ZERO,
        skin_factor: 0.5,
        max_overlap_ratio: 0.1,
        materials: vec![Material::frictional("grain", 2092.0, 20e6, 0.3, 40.3)],
    });
    sim.add_plugin(&ContactLawPlugin::<CohFrict>::new(CohFrictParams::default()));
    for k in 0..60 {
        let (x, y, z) = ((k % 4) as f64, (k / 4 % 5) as f64, (k / 20) as f64);
        let mut p = ParticleInit::at(DVec3::new(x, y, z) * 4.0 * R, R, 0);
        p.vel = DVec3::new((k % 7) as f64 - 3.0, (k % 5) as f64 - 2.0, (k % 3) as f64 - 1.0) * (speed / 3.0);
        sim.spawn_particle(p);
    }
    sim.prepare().unwrap();
    sim
}

fn builds(sim: &grist::Sim) -> u64 {
    sim.world.resource::<NeighborList>().builds
}

#[test]
fn the_integrators_displacements_are_the_scans_bit_for_bit() {
    let mut sim = cloud(0.5);
    for _ in 0..600 {
        sim.step().unwrap();
        let (list, cache) = (sim.world.resource::<NeighborList>(), sim.world.resource_ref::<ParticleCache>());
        let moved = sim.world.resource::<MovedSinceBuild>();
        let mut scan = Vec::new();
        list.scan_moved(&cache.pos, &mut scan);
        // (PartialEq on f64 fields: equal values; the displacements are never NaN here)
        assert_eq!(moved.blocks, scan, "the integrator's block summaries are the scan's");
        assert_eq!(moved.valid_for, Some((cache.last_changed(), list.builds)), "valid for these arrays and this build");
    }
    assert!(builds(&sim) > 10, "the cloud must rebuild the list on the way: {} builds", builds(&sim));
}

#[test]
fn a_particle_moved_by_hand_rebuilds_the_list() {
    let mut sim = cloud(0.05);
    sim.world.resource_mut::<ParticleCache>(); // (no write: taking the arrays mutably alone must be harmless)
    sim.run_steps(3).unwrap();
    let before = builds(&sim);
    sim.run_steps(1).unwrap();
    assert_eq!(builds(&sim), before, "the cloud alone does not close the skin in one step");

    // Through its component, as a plugin or a restore would: grain 7 put 1.95 R from grain 3, its lattice
    // neighbour 4 R away, which it does not list (the check rebuilds only where a left-out pair may touch, so the
    // grain must land on one; it moves 2.05 R = 4.1 skin).
    let x3 = sim.world.resource::<ParticleCache>().pos[3];
    assert!(sim.world.resource::<NeighborList>().pairs.binary_search(&[3, 7]).is_err());
    let mut q = sim.world.query::<(&grist::particles::ParticleIndex, &mut Position)>();
    for (i, mut x) in q.iter_mut(&mut sim.world) {
        if i.0 == 7 {
            x.0 = x3 + DVec3::Y * 1.95 * R;
        }
    }
    let before = builds(&sim);
    sim.step().unwrap();
    assert_eq!(builds(&sim), before + 1, "a component moved onto a grain it does not list must rebuild the list");

    // in the particle arrays themselves, between steps
    sim.run_steps(2).unwrap();
    let before = builds(&sim);
    // grain 11 put 1.95 R from grain 10, its lattice neighbour, which it does not list
    let mut cache = sim.world.resource_mut::<ParticleCache>();
    assert!(cache.pos[11].distance(cache.pos[10]) > 3.5 * R);
    cache.pos[11] = cache.pos[10] + DVec3::X * 1.95 * R;
    sim.step().unwrap();
    assert_eq!(builds(&sim), before + 1, "a position written into the arrays onto a grain it does not list must rebuild the list");
}
