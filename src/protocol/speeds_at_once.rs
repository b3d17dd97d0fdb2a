//! Several speeds of one run at once. Every speed is an independent simulation that starts from the same
//! bonded bed, so the speeds can run side by side, each on its own share of the threads.
//!
//! Why: one step of the 3713-grain drum has serial parts and fork-join waits, so two threads on one
//! simulation do 1.45–1.6× the work of one thread (`grist bench`), while two simulations on one thread
//! each come closer to 2× (two 1-rev runs at 0.63 rev/s took 20.3–21.1 s side by side on one thread each,
//! against 29.7–30.6 s one after the other on two threads). Results do not change: a step gives the same
//! bits on any number of threads (`tests/determinism.rs`), and each speed restores the bed into its own
//! simulation.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use super::build::build_sim;
use super::run::{MixProgress, MixStart, RunError, RunOptions, SpeedResult, mix_from};
use super::snapshot::Snapshot;
use crate::contact_laws::LawRegistry;
use crate::scene::Scene;
use crate::sim::Sim;

/// The threads of a run, shared by the simulations running at once: each takes `total / running`
/// whole threads (4 threads over 3 runs leave one idle). When a worker runs out of speeds it leaves, and
/// the simulations still running take over its threads at their next chunk of steps (so an odd last
/// speed does not run on one core while the other idles). It also carries the run's stop flag: after a
/// failure the other speeds stop at their next chunk instead of running to their end.
#[derive(Debug)]
pub struct ThreadShare {
    total: usize,
    running: AtomicUsize,
    stop: AtomicBool,
    taken_over: AtomicUsize,
}

impl ThreadShare {
    pub fn new(total: usize, running: usize) -> Self {
        Self { total: total.max(1), running: AtomicUsize::new(running.max(1)), stop: AtomicBool::new(false), taken_over: AtomicUsize::new(0) }
    }

    /// Threads one simulation may use now.
    pub fn per_sim(&self) -> usize {
        (self.total / self.running.load(Ordering::Relaxed).max(1)).max(1)
    }

    /// Whether another speed has failed, so this one should stop.
    pub fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// Count a simulation that took over threads part-way through a speed (not at its start).
    pub fn note_taken_over(&self) {
        self.taken_over.fetch_add(1, Ordering::Relaxed);
    }

    fn leave(&self) {
        self.running.fetch_sub(1, Ordering::Relaxed);
    }

    /// Raise the stop flag; true for the caller that raised it first.
    fn raise_stop(&self) -> bool {
        !self.stop.swap(true, Ordering::Relaxed)
    }
}

/// Raises the stop flag when a worker unwinds from a panic, so the others stop too.
struct StopOnPanic<'a>(&'a ThreadShare);

impl Drop for StopOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.raise_stop();
        }
    }
}

/// One speed to mix: its index in the run's plan, its rate, the revolutions to measure, and where it
/// starts (a checkpoint's state part-way through, or the bed).
pub struct SpeedJob {
    pub index: usize,
    pub rev_per_s: f64,
    pub measure_revs: f64,
    pub resume: Option<(Snapshot, MixProgress)>,
}

impl SpeedJob {
    /// Steps still to run.
    fn steps_left(&self, scene: &Scene, spinup_revs: f64) -> u64 {
        let dt = scene.dt_s();
        let spin = (spinup_revs / self.rev_per_s / dt).round() as u64;
        let measure = ((self.measure_revs / self.rev_per_s / dt).round() as u64).max(1);
        (spin + measure).saturating_sub(self.resume.as_ref().map_or(0, |(_, p)| p.done_steps))
    }
}

/// Called by the workers, from any thread: a checkpoint part-way through the speed of plan index `k`
/// (every `opts.checkpoint_every_s` of its mixing), and its result when it is done.
pub struct Hooks<'a> {
    pub checkpoint: &'a (dyn Fn(usize, &mut Sim, &MixProgress) -> Result<(), RunError> + Sync),
    pub done: &'a (dyn Fn(usize, &SpeedResult) -> Result<(), RunError> + Sync),
}

/// What [`mix_speeds`] gives back: the results in job order, how many speeds ran at once, and how many
/// took over the threads of a worker that had run out of speeds part-way through.
pub struct MixedSpeeds {
    pub results: Vec<SpeedResult>,
    pub at_once: usize,
    pub taken_over: usize,
}

/// Mix every job, up to `total_threads` at a time (one worker with all the threads when there is one
/// thread or one job), each in a simulation of its own; results in job order. The longest jobs (most
/// steps left) start first, so the last to start are short. The first failure stops the other speeds at
/// their next chunk of steps and is returned.
pub fn mix_speeds(
    scene: &Scene,
    registry: &LawRegistry,
    bed: &Snapshot,
    jobs: &[SpeedJob],
    opts: &RunOptions,
    total_threads: usize,
    hooks: &Hooks,
) -> Result<MixedSpeeds, RunError> {
    let workers = total_threads.min(jobs.len()).max(1);
    let share = Arc::new(ThreadShare::new(total_threads, workers));
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by_key(|&k| std::cmp::Reverse(jobs[k].steps_left(scene, opts.spinup_revs)));
    let group = (opts.progress && workers > 1).then(indicatif::MultiProgress::new);
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<SpeedResult>>> = Mutex::new((0..jobs.len()).map(|_| None).collect());
    // the failure that stopped the run (the others then fail with "stopped")
    let first_failure: Mutex<Option<RunError>> = Mutex::new(None);
    let fail = |e: RunError| {
        if share.raise_stop() {
            *first_failure.lock().expect("no worker panicked holding it") = Some(e);
        }
    };
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| {
                let _guard = StopOnPanic(&share);
                let outcome = (|| -> Result<(), RunError> {
                    let mut sim = build_sim(scene, registry)?;
                    // once: the share only grows, and `mix_from` takes up any growth at its next chunk
                    sim.set_threads(Some(share.per_sim())).map_err(RunError::Other)?;
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= order.len() || share.stopped() {
                            return Ok(());
                        }
                        let job = &jobs[order[i]];
                        let mut o = opts.clone();
                        o.measure_revs = job.measure_revs;
                        o.thread_share = Some(share.clone());
                        o.progress_group = group.clone();
                        let mut hook = |sim: &mut Sim, p: &MixProgress| (hooks.checkpoint)(job.index, sim, p);
                        let start = match &job.resume {
                            Some((state, progress)) => MixStart::Resume { state, progress },
                            None => MixStart::Bed(bed),
                        };
                        let r = mix_from(&mut sim, scene, start, job.rev_per_s, &o, &mut hook)?;
                        tracing::info!(rev_per_s = r.rev_per_s, power_w = r.power_w, "speed done");
                        (hooks.done)(job.index, &r)?;
                        results.lock().expect("no worker panicked holding it")[order[i]] = Some(r);
                    }
                })();
                share.leave();
                if let Err(e) = outcome {
                    fail(e);
                }
            });
        }
    });
    if let Some(e) = first_failure.into_inner().expect("no worker panicked holding it") {
        return Err(e);
    }
    let results = results.into_inner().expect("no worker panicked holding it");
    Ok(MixedSpeeds {
        results: results.into_iter().map(|r| r.expect("with no failure every job ran")).collect(),
        at_once: workers,
        taken_over: share.taken_over.load(Ordering::Relaxed),
    })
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
