use glam::DVec3;
use grist::contact_laws::coh_frict::{CohFrict, CohFrictParams};
use grist::contact_laws::ContactLawPlugin;
use grist::core::{CoreConfig, ParticleInit};
use grist::dynamics::Phase;
use grist::geometry::{Shape, WallKind};
use grist::materials::Material;
use grist::particles::ParticleCache;
use grist::collision::{PairContacts, WallContacts};
fn main() {
    let n: usize = std::env::args().nth(1).unwrap().parse().unwrap();
    let mut m = Material::frictional("millet", 2092.0, 20e6, 0.3, 40.3);
    m.cohesive = true;
    let mut sim = grist::Sim::with_core(CoreConfig { dt_s: 0.7 * 0.005 / (20e6f64 / 2092.0).sqrt(), gravity_m_s2: DVec3::new(0., 0., -9.81), skin_factor: 0.5, max_overlap_ratio: 0.5, materials: vec![m, Material::frictional("steel", 7750.0, 200e9, 0.3, 40.1)] });
    sim.add_plugin(&ContactLawPlugin::<CohFrict>::new(CohFrictParams::default()));
    for (p, nrm) in [(DVec3::ZERO, DVec3::Z), (DVec3::ZERO, DVec3::X), (DVec3::ZERO, DVec3::Y), (DVec3::new(0.06, 0.06, 0.), DVec3::NEG_X), (DVec3::new(0.06, 0.06, 0.), DVec3::NEG_Y)] {
        sim.spawn_wall(WallKind::Drum, Shape::Plane { point: p, normal: nrm }, 1);
    }
    let mut s = 1u64; let mut rnd = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 11) as f64 / (1u64 << 53) as f64 };
    let mut pts: Vec<DVec3> = vec![];
    while pts.len() < n { let c = DVec3::new(0.006 + 0.048 * rnd(), 0.006 + 0.048 * rnd(), 0.006 + 0.108 * rnd()); if pts.iter().all(|q| (*q - c).length() > 0.0101) { pts.push(c); } }
    for c in pts { sim.spawn_particle(ParticleInit::at(c, 0.005, 0)); }
    sim.prepare().unwrap();
    sim.world.insert_resource(Phase::Deposit { damping: 0.2 });
    for k in 0..60 { sim.run_steps(1000).unwrap();
        let c = sim.world.resource::<ParticleCache>(); let pc = sim.world.resource::<PairContacts>(); let wc = sim.world.resource::<WallContacts>();
        let u = grist::measurement::unbalanced_force(c, pc, wc, DVec3::new(0., 0., -9.81));
        if k % 5 == 4 { println!("step {} unb {u:.4e} ke {:.3e} pairs {} walls {}", (k + 1) * 1000, grist::measurement::kinetic_energy_j(c), pc.count_real(), wc.count_real()); }
    }
}
