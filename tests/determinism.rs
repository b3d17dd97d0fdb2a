//! Determinism: the same scene gives bitwise-identical results with 1 and 2 threads.

mod common;

use grist::contact_laws::LawRegistry;
use grist::protocol::{RunOptions, deposit_and_bond, mix_at};
use grist::scene::load_scene;

fn run(threads: usize) -> (Vec<u64>, Vec<u64>) {
    run_with(threads, 0.5)
}

fn run_with(threads: usize, skin_factor: f64) -> (Vec<u64>, Vec<u64>) {
    run_scene(threads, skin_factor, &[])
}

fn run_scene(threads: usize, skin_factor: f64, effects: &[(&str, f64)]) -> (Vec<u64>, Vec<u64>) {
    run_scene_writing_back(threads, skin_factor, effects, grist::particles::cache::StateWriteBack::EndOfBatch)
}

fn run_scene_writing_back(
    threads: usize,
    skin_factor: f64,
    effects: &[(&str, f64)],
    write_back: grist::particles::cache::StateWriteBack,
) -> (Vec<u64>, Vec<u64>) {
    run_scene_prefetching(threads, skin_factor, effects, write_back, grist::particles::cache::PREFETCH_FROM_PARTICLES)
}

fn run_scene_prefetching(
    threads: usize,
    skin_factor: f64,
    effects: &[(&str, f64)],
    write_back: grist::particles::cache::StateWriteBack,
    prefetch_from: usize,
) -> (Vec<u64>, Vec<u64>) {
    let mut scene = load_scene(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/drum_slice.ron"))).unwrap();
    scene.file.effects = effects.iter().map(|(n, v)| grist::scene::schema::EffectSpec { name: n.to_string(), value: *v }).collect();
    scene.file.deposition.max_time_s = 0.15;
    scene.file.neighbor.skin_factor = skin_factor;
    let mut opts = RunOptions::from_scene(&scene);
    opts.threads = Some(threads);
    opts.spinup_revs = 0.0;
    opts.measure_revs = 0.05;
    let (mut sim, snap, _) = deposit_and_bond(&scene, &LawRegistry::default(), &opts).unwrap();
    sim.world.insert_resource(write_back);
    sim.world.resource_mut::<grist::particles::ParticleCache>().prefetch_from = prefetch_from;
    let r = mix_at(&mut sim, &scene, &snap, 1.27, &opts).unwrap();
    assert_eq!(sim.world.resource::<grist::particles::ParticleCache>().prefetch_from, prefetch_from, "the run kept the setting");
    let state: Vec<u64> = sim
        .particle_states()
        .iter()
        .flat_map(|(x, v, w, q)| [x.x, x.y, x.z, v.x, v.y, v.z, w.x, w.y, w.z, q.x, q.y, q.z, q.w])
        .map(f64::to_bits)
        .collect();
    let trace: Vec<u64> = r.torque_trace.iter().map(|(_, t)| t.to_bits()).chain([r.power_w.to_bits()]).collect();
    (state, trace)
}

#[test]
fn one_and_two_threads_give_bitwise_identical_runs() {
    let (s1, t1) = run(1);
    let (s2, t2) = run(2);
    assert_eq!(s1.len(), s2.len());
    let first = s1.iter().zip(&s2).position(|(a, b)| a != b);
    assert!(first.is_none(), "state differs first at component {first:?}");
    assert_eq!(t1, t2, "torque traces differ");
}

/// The hot loops' prefetch hints (on beds of 2¹⁵ grains and more, `ParticleCache::prefetch_pays`) change no
/// bit: the small slice mixed with them on (from 0 grains) and off gives the same state and torque trace, and
/// with them on 1 and 2 threads the same bits.
#[test]
fn prefetching_changes_no_bit() {
    use grist::particles::cache::StateWriteBack::EndOfBatch;
    let off = run_scene_prefetching(1, 0.5, &[], EndOfBatch, usize::MAX);
    let on = run_scene_prefetching(1, 0.5, &[], EndOfBatch, 0);
    assert!(off.0 == on.0 && off.1 == on.1, "prefetching changed the results");
    assert!(on == run_scene_prefetching(2, 0.5, &[], EndOfBatch, 0), "with prefetching, 2 threads differ from 1");
}

/// The Verlet skin only decides which non-touching pairs are listed; forces are summed per particle in
/// partner order over real contacts, so a different skin (and rebuild schedule) gives the same bits.
/// The state written back to the components at every step, instead of at the end of each batch of steps
/// (the default), changes no bit of the mixing run.
#[test]
fn state_write_back_every_step_changes_no_bit() {
    use grist::particles::cache::StateWriteBack;
    let (s_batch, t_batch) = run_scene_writing_back(2, 0.5, &[], StateWriteBack::EndOfBatch);
    let (s_step, t_step) = run_scene_writing_back(2, 0.5, &[], StateWriteBack::EveryStep);
    assert!(s_batch == s_step, "final states differ");
    assert!(t_batch == t_step, "torque traces differ");
}

#[test]
fn verlet_skin_does_not_change_results() {
    let (s1, t1) = run_with(2, 0.5);
    let (s2, t2) = run_with(2, 1.2);
    assert!(s1 == s2, "state depends on the Verlet skin");
    assert_eq!(t1, t2);
}

/// Every contact-force effect on at once (they chain in scene order in the `Effects` set): still
/// thread-count independent, and different from the baseline.
#[test]
fn effects_keep_one_and_two_threads_bitwise_identical() {
    let all =
        [("rolling_resistance", 0.1), ("restitution", 0.5), ("capillary_cohesion", 20.0), ("density_scale", 1.5), ("wall_friction", 0.5)];
    let (s1, t1) = run_scene(1, 0.5, &all);
    let (s2, t2) = run_scene(2, 0.5, &all);
    assert!(s1 == s2, "state with effects depends on the thread count");
    assert_eq!(t1, t2);
    let (s0, _) = run_scene(2, 0.5, &[]);
    assert!(s0 != s1, "the effects changed nothing");
}

/// Speeds run at once give the same bits as one speed after another on one thread, in the plan's order.
/// Two threads, three speeds: the longest (0.95 rev/s, ~2900 steps) runs beside the two short ones in
/// turn, then takes both threads for its last ~2000 steps once the other worker has run out of speeds.
#[test]
fn speeds_at_once_give_the_same_results_as_one_after_another() {
    use grist::protocol::{RunPlan, run_protocol};
    let mut scene = load_scene(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/drum_slice.ron"))).unwrap();
    scene.file.deposition.max_time_s = 0.15;
    let plan = RunPlan { speeds_rev_per_s: vec![1.58, 0.95, 1.27], spinup_revs: 0.0, measure_revs: vec![0.02, 0.10, 0.02] };
    let run = |threads: usize| {
        let mut opts = RunOptions::from_scene(&scene);
        opts.threads = Some(threads);
        run_protocol(&scene, &LawRegistry::default(), &plan, &opts, None, None).unwrap()
    };
    let (one, two) = (run(1), run(2));
    assert_eq!((one.speeds_at_once, two.speeds_at_once), (1, 2));
    assert_eq!((one.threads_taken_over, two.threads_taken_over), (0, 1), "the long speed took over the second thread");
    let key = |r: &grist::protocol::SpeedResult| {
        let trace: Vec<(u64, u64)> = r.torque_trace.iter().map(|(t, m)| (t.to_bits(), m.to_bits())).collect();
        (r.rev_per_s.to_bits(), r.power_w.to_bits(), r.steps, r.bonds_at_end, trace)
    };
    let a: Vec<_> = one.results.iter().map(key).collect();
    let b: Vec<_> = two.results.iter().map(key).collect();
    assert_eq!(a.len(), 3);
    assert_eq!(one.results[1].rev_per_s, 0.95, "results in the plan's order");
    assert!(a == b, "speeds at once differ from one after another");
}
