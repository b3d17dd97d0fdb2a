//! The force reduction's index of pair entries by particle (`PairIncidence`) is built where a Verlet rebuild
//! reorders the entries (`remap_pair_contacts`) and then follows the entries appended until the next one: at
//! every step it must list, for every particle, exactly what a fresh build from the entries lists, in the
//! same order (the order fixes the summation, so the bits of every force).

mod common;

use glam::DVec3;
use grist::collision::{NeighborList, PairContacts, PairIncidence};
use grist::core::ParticleInit;

const R: f64 = 0.005;

#[test]
fn the_index_kept_across_rebuilds_is_a_fresh_builds() {
    let mut sim = common::coh_frict_sim(1e-4, DVec3::ZERO);
    // 125 spheres on a lattice just wider than their diameter, each flying its own way: they collide,
    // rebound and meet new neighbours, so contacts appear between rebuilds and the list rebuilds often.
    let n = 125;
    for k in 0..n {
        let (x, y, z) = ((k % 5) as f64, (k / 5 % 5) as f64, (k / 25) as f64);
        let mut p = ParticleInit::at(DVec3::new(x, y, z) * 2.2 * R, R, 0);
        p.vel = DVec3::new((k % 7) as f64 - 3.0, (k % 5) as f64 - 2.0, (k % 3) as f64 - 1.0) * 0.1;
        sim.spawn_particle(p);
    }
    sim.prepare().unwrap();
    let (mut compared, mut appended) = (0, 0);
    for _ in 0..800 {
        sim.step().unwrap();
        let pc = sim.world.resource::<PairContacts>();
        let mut fresh = PairIncidence::default();
        fresh.build(&pc.pair, n);
        for p in 0..n {
            assert_eq!(pc.incidence.of(p), fresh.of(p), "particle {p}: the kept index differs from a fresh build");
        }
        compared += pc.len();
        appended += pc.new_slots.len();
    }
    let builds = sim.world.resource::<NeighborList>().builds;
    assert!(
        builds >= 5 && appended >= 50 && compared > 2_000,
        "too quiet a test: {builds} builds, {appended} new contacts, {compared} entries compared"
    );
}
