//! Criterion benches of the hot kernels and of one full step, at several particle counts.
//! `cargo bench --bench kernels`. The bed is a box of spheres settled under gravity (no agitator), so
//! the numbers isolate the particle work; the whole drum is measured by `grist bench`.

use bevy_ecs::system::RunSystemOnce;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use glam::DVec3;
use grist::Sim;
use grist::collision::NeighborList;
use grist::contact_laws::coh_frict::{CohFrict, CohFrictParams};
use grist::contact_laws::{ContactLawPlugin, apply_contact_law};
use grist::core::{CoreConfig, ParticleInit};
use grist::dynamics::Phase;
use grist::dynamics::integrator::OrientationUse;
use grist::geometry::{Shape, WallKind};
use grist::materials::Material;
use grist::particles::ParticleCache;

/// n spheres (r 4.5–5.5 mm) on a jittered lattice in a box 0.2 m wide, settled for 3000 steps.
fn settled_box(n: usize) -> Sim {
    let mut grain = Material::frictional("grain", 2092.0, 20e6, 0.3, 40.3);
    grain.cohesive = true;
    grain.normal_cohesion_pa = 61e3;
    grain.shear_cohesion_pa = 61e3;
    let mut sim = Sim::with_core(CoreConfig {
        dt_s: 3.58e-5,
        gravity_m_s2: DVec3::new(0.0, 0.0, -9.81),
        skin_factor: 0.5,
        max_overlap_ratio: 0.5,
        materials: vec![grain, Material::frictional("steel", 7750.0, 200e9, 0.3, 40.1)],
    });
    sim.add_plugin(&ContactLawPlugin::<CohFrict>::new(CohFrictParams::default()));
    let side = 0.2;
    let per_row = (side / 0.0115) as usize;
    let length = (n as f64 / (per_row * 6) as f64).ceil() * 0.0115 + 0.02;
    for (p, nrm) in [
        (DVec3::ZERO, DVec3::Z),
        (DVec3::ZERO, DVec3::X),
        (DVec3::ZERO, DVec3::Y),
        (DVec3::new(length, side, 0.0), DVec3::NEG_X),
        (DVec3::new(length, side, 0.0), DVec3::NEG_Y),
    ] {
        sim.spawn_wall(WallKind::Drum, Shape::Plane { point: p, normal: nrm }, 1);
    }
    let mut k = 0u64;
    'fill: for z in 0..1000 {
        for x in 0..((length - 0.01) / 0.0115) as usize {
            for y in 0..per_row {
                if k as usize == n {
                    break 'fill;
                }
                k += 1;
                let jitter = ((k.wrapping_mul(2654435761) % 1000) as f64 / 1000.0 - 0.5) * 0.001;
                let pos = DVec3::new(0.008 + 0.0115 * x as f64 + jitter, 0.008 + 0.0115 * y as f64, 0.008 + 0.0115 * z as f64);
                sim.spawn_particle(ParticleInit::at(pos, 0.0045 + 0.001 * ((k % 7) as f64 / 6.0), 0));
            }
        }
    }
    sim.prepare().unwrap();
    sim.world.insert_resource(Phase::Deposit { damping: 0.2 });
    sim.run_steps(3000).unwrap();
    sim.world.insert_resource(Phase::ActivateCohesion { bond_new_contacts: true });
    sim.step().unwrap();
    sim
}

fn kernels(c: &mut Criterion) {
    for n in [4_000usize, 16_000] {
        let mut sim = settled_box(n);
        sim.set_threads(Some(1)).unwrap();
        let mut g = c.benchmark_group(format!("n{n}"));
        g.sample_size(20);
        g.bench_function(BenchmarkId::new("broad_phase_rebuild", n), |b| {
            let (pos, radius) = {
                let cache = sim.world.resource::<ParticleCache>();
                (cache.pos.clone(), cache.radius.clone())
            };
            let mut list = NeighborList::with_skin(0.00225);
            b.iter(|| list.rebuild(&pos, &radius));
        });
        g.bench_function(BenchmarkId::new("narrow_phase_pairs", n), |b| {
            b.iter(|| sim.world.run_system_once(grist::collision::narrow_phase::detect_pair_contacts).unwrap())
        });
        g.bench_function(BenchmarkId::new("contact_forces_coh_frict", n), |b| {
            b.iter(|| sim.world.run_system_once(apply_contact_law::<CohFrict>).unwrap())
        });
        g.bench_function(BenchmarkId::new("integrator", n), |b| {
            // Integrating at rest (the bed is settled) keeps the state bounded over many iterations.
            b.iter(|| sim.world.run_system_once(grist::dynamics::integrator::integrate_leapfrog).unwrap())
        });
        // The same without turning orientations, as under a law that reads none (`OrientationUse`).
        sim.world.resource_mut::<OrientationUse>().read_by_law = false;
        g.bench_function(BenchmarkId::new("integrator_unturned", n), |b| {
            b.iter(|| sim.world.run_system_once(grist::dynamics::integrator::integrate_leapfrog).unwrap())
        });
        sim.world.resource_mut::<OrientationUse>().read_by_law = true;
        let mut sim = settled_box(n);
        sim.set_threads(Some(1)).unwrap();
        g.bench_function(BenchmarkId::new("full_step", n), |b| b.iter(|| sim.step().unwrap()));
        g.finish();
    }
}

criterion_group!(benches, kernels);
criterion_main!(benches);
