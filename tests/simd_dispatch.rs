//! The AVX2 copies of the hot kernels (`grist::simd`, `wide!`) give the same bits as the baseline copies.
//!
//! Its own test binary: `force_baseline` switches the whole process.

use grist::contact_laws::LawRegistry;
use grist::protocol::{RunOptions, deposit_and_bond, mix_at};
use grist::scene::load_scene;
use grist::simd::{Kernels, force_baseline, kernels};

/// Deposition, bonding and a short mix of the slice with every effect on (2 threads), as bits.
fn run() -> Vec<u64> {
    let mut scene = load_scene(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/drum_slice.ron"))).unwrap();
    scene.file.effects = [("rolling_resistance", 0.1), ("restitution", 0.5), ("capillary_cohesion", 20.0), ("wall_friction", 0.5)]
        .iter()
        .map(|(n, v)| grist::scene::schema::EffectSpec { name: n.to_string(), value: *v })
        .collect();
    scene.file.deposition.max_time_s = 0.15;
    let mut opts = RunOptions::from_scene(&scene);
    opts.threads = Some(2);
    opts.spinup_revs = 0.0;
    opts.measure_revs = 0.05;
    let (mut sim, snap, _) = deposit_and_bond(&scene, &LawRegistry::default(), &opts).unwrap();
    let r = mix_at(&mut sim, &scene, &snap, 1.27, &opts).unwrap();
    sim.particle_states()
        .iter()
        .flat_map(|(x, v, w, q)| [x.x, x.y, x.z, v.x, v.y, v.z, w.x, w.y, w.z, q.x, q.y, q.z, q.w])
        .chain(r.torque_trace.iter().map(|(_, t)| *t))
        .chain([r.power_w])
        .map(f64::to_bits)
        .collect()
}

#[test]
fn avx2_and_baseline_kernels_give_the_same_bits() {
    force_baseline(false);
    let detected = kernels();
    let wide = run();
    force_baseline(true);
    assert_eq!(kernels(), Kernels::Baseline);
    let baseline = run();
    if detected == Kernels::Baseline {
        eprintln!("this CPU has no AVX2: both runs used the baseline kernels, so only repeatability was checked");
    }
    assert_eq!(wide.len(), baseline.len());
    let first = wide.iter().zip(&baseline).position(|(a, b)| a != b);
    assert!(first.is_none(), "{} kernels and baseline kernels differ first at value {first:?}", detected.name());
}
