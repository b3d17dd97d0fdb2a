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
        let (walls, wc, cache) =
            (sim.world.resource::<Walls>(), sim.world.resource::<WallContacts>(), sim.world.resource::<ParticleCache>());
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
    assert!(builds >= 10, "only {builds} Verlet builds in 600 steps");
    eprintln!("{checked} blade overlaps checked over 600 steps, {builds} Verlet builds");
}

/// A grain that does not move never triggers a rebuild by itself: the build after the agitator has turned
/// skin/2 at its largest radius is what lets the blade find it. Here a fixed grain sits in a blade's path,
/// a quarter turn ahead of it; the blade must touch it when it gets there (without the turn criterion it
/// passes through unseen).
#[test]
fn a_blade_finds_a_grain_that_never_moves() {
    use grist::core::ParticleInit;
    use grist::geometry::{Shape, WallKind};
    let scene = load_scene(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/drum_slice.ron"))).unwrap();
    let mut sim = grist::protocol::build::build_empty(&scene, &LawRegistry::default()).unwrap();
    sim.prepare().unwrap();
    sim.step().unwrap(); // places the parts at angle 0
    let turn = std::f64::consts::FRAC_PI_2;
    let (blade, target) = {
        let walls = sim.world.resource::<Walls>();
        let (id, w) = walls.list.iter().enumerate().find(|(_, w)| w.kind == WallKind::Blade).expect("the slice has blades");
        let Shape::Plate { center, .. } = w.shape else { panic!("a blade is a plate") };
        // the blade's centre, turned a quarter turn the way the agitator turns (ω > 0 about +x)
        (id, glam::DQuat::from_rotation_x(turn) * center)
    };
    let mat = scene.material_id(&scene.file.particles.material);
    let r = 0.25 * (scene.file.particles.diameter_min_m + scene.file.particles.diameter_max_m);
    let mut p = ParticleInit::at(target, r, mat);
    p.kinematic = true;
    // a fresh simulation with the grain in it (spawning after prepare is not supported)
    let mut sim = grist::protocol::build::build_empty(&scene, &LawRegistry::default()).unwrap();
    sim.spawn_particle(p);
    sim.prepare().unwrap();
    let omega = 2.0 * std::f64::consts::PI * 1.0;
    sim.world.insert_resource(Phase::Mix { omega_rad_per_s: omega, damping: 0.0, bond_new_contacts: false });
    let dt = scene.dt_s();
    let steps = ((turn + 0.3) / (omega * dt)) as usize;
    let mut touched_at = None;
    for k in 0..steps {
        sim.step().unwrap();
        let wc = sim.world.resource::<WallContacts>();
        if wc.of(0).any(|e| wc.wall[e] as usize == blade && wc.touch[e].is_real()) {
            touched_at = Some(k);
            break;
        }
    }
    let k = touched_at.expect("the blade passed through the grain without a contact");
    let angle = k as f64 * omega * dt;
    // it touches when the blade's face reaches the grain: a little before the quarter turn
    assert!((turn - 0.3..=turn + 0.01).contains(&angle), "first contact at {angle:.3} rad, expected just before {turn:.3}");
}
