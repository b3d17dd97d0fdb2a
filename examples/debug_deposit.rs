use grist::collision::{PairContacts, WallContacts, WALL_SLOTS, NeighborList};
use grist::contact_laws::LawRegistry;
use grist::dynamics::Phase;
use grist::particles::ParticleCache;
fn main() {
    let scene = grist::scene::load_scene(std::path::Path::new(&std::env::args().nth(1).unwrap())).unwrap();
    let steps: u64 = std::env::args().nth(2).unwrap().parse().unwrap();
    let mut sim = grist::protocol::build_sim(&scene, &LawRegistry::default()).unwrap();
    sim.world.insert_resource(Phase::Deposit { damping: 0.2 });
    for k in 0..steps/1000 { sim.run_steps(1000).unwrap();
        let c = sim.world.resource::<ParticleCache>();
        let pc = sim.world.resource::<PairContacts>(); let wc = sim.world.resource::<WallContacts>();
        let u = grist::measurement::unbalanced_force(c, pc, wc, glam::DVec3::new(0.,0.,-9.81));
        let ke = grist::measurement::kinetic_energy_j(c);
        println!("step {} unb {u:.4} ke {ke:.3e} pairs {} walls {}", (k+1)*1000, pc.count_real(), wc.count_real());
    }
    let c = sim.world.resource::<ParticleCache>();
    let wc = sim.world.resource::<WallContacts>();
    let walls = sim.world.resource::<grist::geometry::Walls>();
    let mut v: Vec<(f64, usize)> = (0..c.len()).map(|p| ((c.force[p] + glam::DVec3::new(0.,0.,-9.81)*c.mass[p]).length()/(c.mass[p]*9.81), p)).collect();
    v.sort_by(|a,b| b.0.partial_cmp(&a.0).unwrap());
    for (r, p) in v.iter().take(12) {
        let ws: Vec<String> = (p*WALL_SLOTS..(p+1)*WALL_SLOTS).filter(|&k| wc.touch[k].is_real()).map(|k| format!("{:?}#{} un={:.2e} f={:.3}", walls.list[wc.wall[k] as usize].kind, wc.wall[k], wc.geom[k].overlap_m, wc.force[k].length())).collect();
        println!("p{p} resid/weight {r:.3} x {:.4?} v {:.2e} w {:.2e} walls {:?}", c.pos[*p], c.vel[*p].length(), c.ang_vel[*p].length(), ws);
    }
    let _ = sim.world.resource::<NeighborList>();
}
