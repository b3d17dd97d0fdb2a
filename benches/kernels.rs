//! Criterion benches of the hot kernels and of one full step, at several particle counts.
//! `cargo bench --bench kernels`. The bed is a box of spheres settled under gravity (no agitator), so
//! the numbers isolate the particle work; the whole drum is measured by `grist bench`. The `large_bed` group
//! times the law pass and the narrow phase on the drum slice's bed tiled to 2.5·10⁵ grains, from a cold cache,
//! with and without the partners' state prefetched (`cargo bench --bench kernels -- large_bed`).

use bevy_ecs::system::RunSystemOnce;
use criterion::{BatchSize, BenchmarkId, Criterion, criterion_group, criterion_main};
use glam::DVec3;
use grist::Sim;
use grist::collision::NeighborList;
use grist::contact_laws::coh_frict::{CohFrict, CohFrictNoMoments, CohFrictParams};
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

/// The law pass and the narrow phase's pair detection on a bed too large for the cache: the drum slice's bed
/// tiled to 2.5·10⁵ grains and mixed for 300 steps at 0.95 rev/s (as `grist bench --scaling`; ~0.1 GB of state),
/// with the contact partners' state prefetched and without (`ParticleCache::prefetch_from`), side by side in one
/// process: `cargo bench --bench kernels -- large_bed`. In a run the other passes of a step push a large bed's
/// state out of the cache before each pass comes back to it; timed back to back, one pass would keep most of it
/// in the L3 instead. So before each timed pass a 64 MiB buffer is written (not timed): the pass starts from a
/// cold cache, the worst case (a step's own passes leave part of the state cached). (The settled box of
/// `kernels` is no stand-in here: its lattice order makes every partner's index a fixed offset from body 1's,
/// a stream the hardware prefetches by itself.) The bed is built (a minute or two; the slice's deposited bed
/// comes from `.grist_cache` when there) only when one of these benches runs.
fn large_bed(c: &mut Criterion) {
    const N: usize = 250_000;
    let mut sim: Option<Sim> = None;
    let mut flush = vec![0u8; 64 << 20];
    let mut g = c.benchmark_group(format!("large_bed_n{N}_cold_cache"));
    g.sample_size(10);
    for (name, prefetch_from) in [("prefetched", 0), ("not_prefetched", usize::MAX)] {
        g.bench_function(BenchmarkId::new("contact_forces_coh_frict", name), |b| {
            let sim = sim.get_or_insert_with(|| tiled_slice(N));
            sim.world.resource_mut::<ParticleCache>().prefetch_from = prefetch_from;
            b.iter_batched(
                || evict(&mut flush),
                |_| sim.world.run_system_once(apply_contact_law::<CohFrictNoMoments>).unwrap(),
                BatchSize::PerIteration,
            )
        });
        g.bench_function(BenchmarkId::new("narrow_phase_pairs", name), |b| {
            let sim = sim.get_or_insert_with(|| tiled_slice(N));
            sim.world.resource_mut::<ParticleCache>().prefetch_from = prefetch_from;
            b.iter_batched(
                || evict(&mut flush),
                |_| sim.world.run_system_once(grist::collision::narrow_phase::detect_pair_contacts).unwrap(),
                BatchSize::PerIteration,
            )
        });
    }
    g.finish();
}

/// The drum slice's deposited bed tiled along the axis to about `n` grains, mixed 300 steps, on one thread.
fn tiled_slice(n: usize) -> Sim {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene = grist::scene::load_scene(&root.join("scenes/drum_slice.ron")).unwrap();
    let registry = grist::contact_laws::LawRegistry::default();
    let mut opts = grist::protocol::RunOptions::from_scene(&scene);
    opts.cache_dir = Some(root.join(".grist_cache"));
    let (bed_sim, _, _) = grist::protocol::deposit_and_bond(&scene, &registry, &opts).unwrap();
    let bed = bed_sim.world.resource::<ParticleCache>().clone();
    drop(bed_sim);
    let omega = 2.0 * std::f64::consts::PI * 0.95;
    let (mut sim, _, _) = grist::protocol::scaling::tiled_mixing_sim(&scene, &bed, n, omega, &registry).unwrap();
    sim.run_steps(300).unwrap();
    sim.set_threads(Some(1)).unwrap();
    sim
}

/// Write every cache line of `buffer` (larger than the L3), so what the cache held before is gone.
fn evict(buffer: &mut [u8]) {
    for (k, line) in buffer.chunks_mut(64).enumerate() {
        line[0] = k as u8;
    }
    std::hint::black_box(&buffer);
}

criterion_group!(benches, kernels, large_bed);
criterion_main!(benches);
