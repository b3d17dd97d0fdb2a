//! Simulation jobs of the workflow: one (effects, speed) mixing run from the shared cached bed, run in
//! parallel (one thread per job, independent simulations) and cached by a key of everything that
//! determines the result.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::stats::{batch_means, standard_error};
use crate::contact_laws::LawRegistry;
use crate::effects::{EffectRegistry, observed_power_w};
use crate::protocol::run::fnv1a;
use crate::protocol::{RunError, RunOptions, SpeedResult, bed_key, deposit_and_bond, mix_at};
use crate::scene::Scene;
use crate::scene::schema::EffectSpec;

/// Batches of the measuring interval used for the standard error of the mean power.
pub const BATCHES: usize = 5;

/// What one mixing run gives the workflow.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SimPoint {
    pub rev_per_s: f64,
    /// Simulated shaft power \[W\].
    pub power_w: f64,
    /// Reported power (observation effects of the run's scene applied) \[W\].
    pub observed_power_w: f64,
    /// Mean torque of the particles on the agitator \[N·m\] (negative: resisting).
    pub torque_nm: f64,
    /// Power means of [`BATCHES`] consecutive batches of the measuring interval \[W\].
    pub batch_means_w: Vec<f64>,
    /// Standard error of the mean from the batch means \[W\].
    pub std_err_w: f64,
    pub wall_time_s: f64,
    pub from_cache: bool,
}

impl SimPoint {
    pub fn from_result(r: &SpeedResult) -> Self {
        let omega = 2.0 * std::f64::consts::PI * r.rev_per_s;
        let samples: Vec<f64> = r.torque_trace.iter().map(|(_, t)| -omega * t).collect();
        let b = batch_means(&samples, BATCHES);
        Self {
            rev_per_s: r.rev_per_s,
            power_w: r.power_w,
            observed_power_w: r.observed_power_w,
            torque_nm: r.torque_nm,
            std_err_w: standard_error(&b),
            batch_means_w: b,
            wall_time_s: r.wall_time_s,
            from_cache: false,
        }
    }
}

/// One job: the scene with these effects, at one speed.
#[derive(Clone, Debug, PartialEq)]
pub struct Job {
    pub effects: Vec<EffectSpec>,
    pub rev_per_s: f64,
    /// 0: the bed as deposited. k > 0: a replicate — particle k−1 (mod N) moved by 1 nm along x before
    /// mixing, which changes nothing physically but decorrelates the chaotic flow within a fraction of a
    /// revolution, so baseline and replicate differ by the simulation's realization noise.
    pub replicate: u32,
}

impl Job {
    pub fn new(effects: Vec<EffectSpec>, rev_per_s: f64) -> Self {
        Self { effects, rev_per_s, replicate: 0 }
    }
}

/// How jobs run.
#[derive(Clone, Debug)]
pub struct JobOptions {
    pub spinup_revs: f64,
    pub measure_revs: f64,
    /// Beds and run results are cached here (None: nothing cached).
    pub cache_dir: Option<PathBuf>,
    /// Independent simulations at once (each on one thread).
    pub parallel: usize,
}

/// The scene with its effects replaced by `effects`.
pub fn with_effects(scene: &Scene, effects: &[EffectSpec]) -> Scene {
    let mut s = scene.clone();
    s.file.effects = effects.to_vec();
    s
}

fn job_key(scene: &Scene, job: &Job, o: &JobOptions) -> u64 {
    let parts = (
        bed_key(scene),
        &job.effects,
        job.rev_per_s.to_bits(),
        o.spinup_revs.to_bits(),
        o.measure_revs.to_bits(),
        &scene.file.mixing,
        job.replicate,
    );
    fnv1a(ron::to_string(&parts).expect("job parts serialise").as_bytes())
}

fn cached_path(dir: &Path, key: u64) -> PathBuf {
    dir.join("runs").join(format!("run-{key:016x}.json"))
}

/// Deposit (or load) the scene's bed once, so parallel jobs all find it in the cache; returns the
/// deposition and the measured bed.
pub fn ensure_bed(
    scene: &Scene,
    o: &JobOptions,
    threads: Option<usize>,
) -> Result<(crate::protocol::DepositionStats, crate::protocol::report::BedFacts), RunError> {
    let mut ro = RunOptions::from_scene(scene);
    ro.cache_dir = o.cache_dir.clone();
    ro.threads = threads;
    let (sim, _, stats) = deposit_and_bond(&with_effects(scene, &[]), &LawRegistry::default(), &ro)?;
    let bed = crate::protocol::report::BedFacts::measure(scene, sim.world.resource::<crate::particles::ParticleCache>());
    Ok((stats, bed))
}

fn run_job(scene: &Scene, job: &Job, o: &JobOptions) -> Result<SimPoint, RunError> {
    let key = job_key(scene, job, o);
    if let Some(dir) = &o.cache_dir {
        let path = cached_path(dir, key);
        if let Ok(text) = std::fs::read_to_string(&path)
            && let Ok(mut p) = serde_json::from_str::<SimPoint>(&text)
        {
            p.from_cache = true;
            return Ok(p);
        }
    }
    let variant = with_effects(scene, &job.effects);
    let mut ro = RunOptions::from_scene(&variant);
    ro.cache_dir = o.cache_dir.clone();
    ro.threads = Some(1);
    ro.spinup_revs = o.spinup_revs;
    ro.measure_revs = o.measure_revs;
    let (mut sim, mut snap, _) = deposit_and_bond(&variant, &LawRegistry::default(), &ro)?;
    if job.replicate > 0 && !snap.particles.is_empty() {
        let k = (job.replicate as usize - 1) % snap.particles.len();
        snap.particles[k].pos.x += 1e-9;
    }
    let r = mix_at(&mut sim, &variant, &snap, job.rev_per_s, &ro)?;
    let p = SimPoint::from_result(&r);
    if let Some(dir) = &o.cache_dir {
        let path = cached_path(dir, key);
        let _ = std::fs::create_dir_all(path.parent().expect("runs dir"));
        let json = serde_json::to_string(&p).expect("sim point serialises");
        if let Err(e) = crate::protocol::report::write_atomic(&path, json.as_bytes()) {
            tracing::warn!("could not cache run: {e}");
        }
    }
    Ok(p)
}

/// The simulations behind `jobs`: each job without its observation effects (they act only on the reported
/// power, computed afterwards from the run's shaft power and torque, so they change nothing a run computes),
/// each distinct one once in order of first appearance; and for every job the index of its simulation.
/// Effects the registry does not know are kept (the run then reports them as a scene error).
pub fn share_simulations(jobs: &[Job], registry: &EffectRegistry) -> (Vec<Job>, Vec<usize>) {
    let (mut unique, mut index): (Vec<Job>, Vec<usize>) = (Vec::new(), Vec::with_capacity(jobs.len()));
    for job in jobs {
        let effects = job.effects.iter().filter(|e| !registry.is_observation(&e.name)).cloned().collect();
        let engine = Job { effects, ..job.clone() };
        match unique.iter().position(|u| *u == engine) {
            Some(k) => index.push(k),
            None => {
                index.push(unique.len());
                unique.push(engine);
            }
        }
    }
    (unique, index)
}

/// Run all jobs, `o.parallel` at a time on plain OS threads (each simulation has its own one-thread
/// pool; a rayon pool around them would busy-wait on the inner pools), results in job order. Jobs that
/// differ only in observation effects share one simulation ([`share_simulations`]; a job after the first
/// of its simulation counts as cached), and each gets the power its own observation effects report.
pub fn run_jobs(scene: &Scene, jobs: &[Job], o: &JobOptions) -> Result<Vec<SimPoint>, RunError> {
    let registry = EffectRegistry::default();
    let (sims, index) = share_simulations(jobs, &registry);
    let points = run_simulations(scene, &sims, o)?;
    let mut seen = vec![false; sims.len()];
    Ok(jobs
        .iter()
        .zip(index)
        .map(|(job, k)| {
            let mut p = points[k].clone();
            p.from_cache |= std::mem::replace(&mut seen[k], true);
            p.observed_power_w = observed_power_w(&with_effects(scene, &job.effects), &registry, p.power_w, p.torque_nm);
            p
        })
        .collect())
}

fn run_simulations(scene: &Scene, jobs: &[Job], o: &JobOptions) -> Result<Vec<SimPoint>, RunError> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: std::sync::Mutex<Vec<Option<Result<SimPoint, RunError>>>> = std::sync::Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..o.parallel.max(1).min(jobs.len().max(1)) {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if k >= jobs.len() {
                        break;
                    }
                    let r = run_job(scene, &jobs[k], o);
                    results.lock().expect("no job panicked")[k] = Some(r);
                }
            });
        }
    });
    results.into_inner().expect("no job panicked").into_iter().map(|r| r.expect("every job ran")).collect()
}

#[cfg(test)]
mod tests {
    use super::{Job, SimPoint, share_simulations};
    use crate::effects::EffectRegistry;
    use crate::scene::schema::EffectSpec;

    #[test]
    fn jobs_that_differ_only_in_observation_effects_share_a_simulation() {
        let e = |name: &str, value: f64| EffectSpec { name: name.into(), value };
        let jobs = [
            Job::new(vec![], 0.48),
            Job::new(vec![e("drive_losses", 8.0)], 0.48),
            Job::new(vec![], 1.58),
            Job::new(vec![e("density_scale", 2.0)], 0.48),
            Job::new(vec![e("density_scale", 2.0), e("drive_losses", 15.0)], 0.48),
            Job { replicate: 1, ..Job::new(vec![e("drive_losses", 8.0)], 0.48) },
            Job::new(vec![e("no_such_effect", 1.0)], 0.48),
        ];
        let (sims, index) = share_simulations(&jobs, &EffectRegistry::default());
        assert_eq!(index, vec![0, 0, 1, 2, 2, 3, 4]);
        assert_eq!(
            sims,
            vec![
                Job::new(vec![], 0.48),
                Job::new(vec![], 1.58),
                Job::new(vec![e("density_scale", 2.0)], 0.48),
                Job { replicate: 1, ..Job::new(vec![], 0.48) },
                Job::new(vec![e("no_such_effect", 1.0)], 0.48),
            ]
        );
    }

    /// A cached run must read back bit for bit, so a workflow from the cache gives the numbers of a fresh
    /// one (serde_json's default float parser can miss by one ulp; grist enables `float_roundtrip`). The
    /// values are ones the default parser reads one ulp off (found by a search over random powers).
    #[test]
    fn cached_runs_read_back_bit_for_bit() {
        let p = SimPoint {
            rev_per_s: 0.48,
            power_w: 55.393536131272924,
            observed_power_w: 19.844004278856286,
            torque_nm: -31.704939908360842,
            batch_means_w: vec![97.96215956506859, 28.321547795941914, 1.7406566388286637, 0.1 + 0.2, f64::MIN_POSITIVE],
            std_err_w: 1.7406566388286637,
            wall_time_s: 1.0,
            from_cache: false,
        };
        let back: SimPoint = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(back, p);
        for (a, b) in back.batch_means_w.iter().zip(&p.batch_means_w) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
    }
}
