//! The agitator parts a Verlet build lists per particle are the only ones it is tested against until the
//! next build. This checks that no contact is missed: at every step of fast mixing, every (particle,
//! agitator part) pair that overlaps — found by brute force over all parts — is a contact.

use grist::collision::{NeighborList, WallContacts};
use grist::contact_laws::LawRegistry;
use grist::dynamics::Phase;
use grist::geometry::Walls;
use grist::particles::ParticleCache;
use grist::protocol::{RunOptions, deposit_and_bond};
use grist::scene::load_scene;

#[test]
fn verlet_agitator_lists_miss_no_blade_contact() {
    let mut scene = load_scene(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/drum_slice.ron"))).unwrap();
    scene.file.deposition.max_time_s = 0.15;
    let mut opts = RunOptions::from_scene(&scene);
    opts.threads = Some(2);
    let (mut sim, snap, _) = deposit_and_bond(&scene, &LawRegistry::default(), &opts).unwrap();
    snap.restore(&mut sim).unwrap();
    // The fastest speed of the paper: the agitator-turn criterion, not particle motion, sets the rebuilds.
    let omega = 2.0 * std::f64::consts::PI * 1.58;
    sim.world.insert_resource(Phase::Mix { omega_rad_per_s: omega, damping: 0.0, bond_new_contacts: true });
    let (mut checked, mut blade_contacts) = (0usize, 0usize);
    let builds0 = sim.world.resource::<NeighborList>().builds;
    for _ in 0..600 {
        let before: Vec<glam::DVec3> = sim.world.resource::<ParticleCache>().pos.clone();
        sim.step().unwrap();
        let (walls, wc, cache) = (sim.world.resource::<Walls>(), sim.world.resource::<WallContacts>(), sim.world.resource::<ParticleCache>());
        for (p, x) in before.iter().enumerate() {
            for (id, w) in walls.list.iter().enumerate() {
                if !w.kind.is_agitator() || w.shape.nearest(*x).gap_m >= cache.radius[p] {
                    continue;
                }
                checked += 1;
                let found = wc.of(p).any(|k| wc.wall[k] as usize == id);
                assert!(found, "particle {p} overlaps agitator part {id} but is not in contact with it");
                blade_contacts += 1;
            }
        }
    }
    let builds = sim.world.resource::<NeighborList>().builds - builds0;
    // The check must have seen blade contacts and several rebuilds, or it proves nothing.
    assert!(blade_contacts > 100, "only {blade_contacts} blade overlaps in 600 steps");
    assert!(builds >= 600 / 40, "only {builds} Verlet builds in 600 steps");
    eprintln!("{checked} blade overlaps checked over 600 steps, {builds} Verlet builds");
}
