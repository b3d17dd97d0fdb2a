//! Several speeds of one run at once. Every speed is an independent simulation that starts from the same
//! bonded bed, so the speeds can run side by side, each on its own share of the threads.
//!
//! Why: one step of the 3713-grain drum has serial parts and fork-join waits, so two threads on one
//! simulation do ~1.4× the work of one thread, while two simulations on one thread each do ~2× (measured:
//! two 1-rev runs at 0.63 rev/s took 20.3–21.1 s side by side on one thread each, against 29.7–30.6 s one
//! after the other on two threads). Results do not change: a step gives the same bits on any number of
//! threads (`tests/determinism.rs`), and each speed restores the bed into its own simulation.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use super::build::build_sim;
use super::run::{RunError, RunOptions, SpeedResult, mix_at};
use super::snapshot::Snapshot;
use crate::contact_laws::LawRegistry;
use crate::scene::Scene;

/// The threads of a run, shared by the simulations running at once: each takes `total / running`.
/// When a worker runs out of speeds it leaves, and the simulations still running take over its cores at
/// their next chunk of steps (so an odd last speed does not run on one core while the other idles).
#[derive(Debug)]
pub struct ThreadShare {
    total: usize,
    running: AtomicUsize,
}

impl ThreadShare {
    pub fn new(total: usize, running: usize) -> Self {
        Self { total: total.max(1), running: AtomicUsize::new(running.max(1)) }
    }

    /// Threads one simulation may use now.
    pub fn per_sim(&self) -> usize {
        (self.total / self.running.load(Ordering::Relaxed).max(1)).max(1)
    }

    fn leave(&self) {
        self.running.fetch_sub(1, Ordering::Relaxed);
    }
}

/// One speed to mix: its rate and the revolutions to measure.
#[derive(Clone, Copy, Debug)]
pub struct SpeedJob {
    pub rev_per_s: f64,
    pub measure_revs: f64,
}

/// Mix every job from `bed`, `workers` at a time on `total_threads` threads; results in job order. The
/// longest jobs (most steps) start first, so the last to start are short. The first failure in job
/// order is returned; after a failure no new job starts.
pub fn mix_speeds(
    scene: &Scene,
    registry: &LawRegistry,
    bed: &Snapshot,
    jobs: &[SpeedJob],
    opts: &RunOptions,
    total_threads: usize,
) -> Result<Vec<SpeedResult>, RunError> {
    let workers = total_threads.min(jobs.len()).max(1);
    let share = Arc::new(ThreadShare::new(total_threads, workers));
    // steps ∝ (spin-up + measured revolutions) / speed
    let steps = |j: &SpeedJob| (opts.spinup_revs + j.measure_revs) / j.rev_per_s;
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by(|&a, &b| steps(&jobs[b]).total_cmp(&steps(&jobs[a])));
    let group = opts.progress.then(indicatif::MultiProgress::new);
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let results: Mutex<Vec<Option<Result<SpeedResult, RunError>>>> = Mutex::new((0..jobs.len()).map(|_| None).collect());
    let setup_error: Mutex<Option<RunError>> = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| {
                let outcome = (|| -> Result<(), RunError> {
                    let mut sim = build_sim(scene, registry)?;
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= order.len() || failed.load(Ordering::Relaxed) {
                            return Ok(());
                        }
                        let k = order[i];
                        sim.set_threads(Some(share.per_sim())).map_err(RunError::Other)?;
                        let mut o = opts.clone();
                        o.measure_revs = jobs[k].measure_revs;
                        o.thread_share = Some(share.clone());
                        o.progress_group = group.clone();
                        let r = mix_at(&mut sim, scene, bed, jobs[k].rev_per_s, &o);
                        match &r {
                            Ok(r) => tracing::info!(rev_per_s = r.rev_per_s, power_w = r.power_w, "speed done"),
                            Err(_) => failed.store(true, Ordering::Relaxed),
                        }
                        results.lock().expect("no worker panicked")[k] = Some(r);
                    }
                })();
                share.leave();
                if let Err(e) = outcome {
                    failed.store(true, Ordering::Relaxed);
                    setup_error.lock().expect("no worker panicked").get_or_insert(e);
                }
            });
        }
    });
    if let Some(e) = setup_error.into_inner().expect("no worker panicked") {
        return Err(e);
    }
    let results = results.into_inner().expect("no worker panicked");
    // a failure first (in job order), since after one some jobs never started
    if let Some(i) = results.iter().position(|r| matches!(r, Some(Err(_)))) {
        return Err(results.into_iter().nth(i).flatten().expect("found above").expect_err("found above"));
    }
    Ok(results.into_iter().map(|r| r.expect("with no failure every job ran").expect("no failure")).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn share_gives_the_cores_of_leaving_workers_to_those_still_running() {
        let s = ThreadShare::new(2, 2);
        assert_eq!(s.per_sim(), 1);
        s.leave();
        assert_eq!(s.per_sim(), 2);
        let s = ThreadShare::new(4, 3);
        assert_eq!(s.per_sim(), 1);
        s.leave();
        assert_eq!(s.per_sim(), 2);
        s.leave();
        s.leave();
        assert_eq!(s.per_sim(), 4, "never divides by zero");
    }
}
