//! Where the time of a step goes, by schedule set: a marker system between every two chained sets
//! records the clock, and [`StepProfile`] sums the intervals. Off by default (a marker then returns at
//! once); `grist bench --profile` switches it on and prints the shares.

use std::time::{Duration, Instant};

use bevy_ecs::prelude::*;

use crate::schedule::StepSystems;

/// The step's sets in schedule order (the order of [`crate::schedule::new_step_schedule`]).
pub const SETS: [(StepSystems, &str); 13] = [
    (StepSystems::First, "First"),
    (StepSystems::Phase, "Phase"),
    (StepSystems::Gather, "Gather"),
    (StepSystems::Kinematics, "Kinematics"),
    (StepSystems::BroadPhase, "BroadPhase"),
    (StepSystems::NarrowPhase, "NarrowPhase"),
    (StepSystems::Bonds, "Bonds"),
    (StepSystems::Forces, "Forces"),
    (StepSystems::Effects, "Effects"),
    (StepSystems::Integrate, "Integrate"),
    (StepSystems::Scatter, "Scatter"),
    (StepSystems::Measure, "Measure"),
    (StepSystems::Last, "Last"),
];

/// Steps whose times [`StepProfile::step_ns`] keeps (8 MiB); later steps are summed by set only.
pub const MAX_RECORDED_STEPS: usize = 1 << 20;

/// Accumulated wall time per set.
#[derive(Resource, Default, Debug, Clone)]
pub struct StepProfile {
    /// Record (default false).
    pub enabled: bool,
    /// Time spent in each set of [`SETS`], summed over the recorded steps.
    pub per_set: [Duration; 13],
    /// Steps recorded.
    pub steps: u64,
    /// Each recorded step's time, first marker to last \[ns\], in step order.
    pub step_ns: Vec<u64>,
    last: Option<Instant>,
    step_start: Option<Instant>,
}

impl StepProfile {
    /// Start recording from zero.
    pub fn start(&mut self) {
        *self = StepProfile { enabled: true, ..Default::default() };
    }

    /// Total recorded time.
    pub fn total(&self) -> Duration {
        self.per_set.iter().sum()
    }
}

/// Marker before set `K` (K = 13: after the last set). Records the time since the previous marker as
/// set K − 1's.
fn mark<const K: usize>(mut p: ResMut<StepProfile>) {
    trace_peak_memory(K);
    if !p.enabled {
        return;
    }
    let now = Instant::now();
    if K > 0
        && let Some(t) = p.last
    {
        p.per_set[K - 1] += now - t;
    }
    p.last = if K == SETS.len() { None } else { Some(now) };
    if K == 0 {
        p.step_start = Some(now);
    }
    if K == SETS.len() {
        p.steps += 1;
        if let Some(t) = p.step_start.take()
            && p.step_ns.len() < MAX_RECORDED_STEPS
        {
            p.step_ns.push((now - t).as_nanos() as u64);
        }
    }
}

/// With `GRIST_PEAK_TRACE` set in the environment, print (stderr) every rise of the process's peak resident
/// memory (`VmHWM`) with the set it happened in and the step: where a large run's peak comes from (BENCHMARKS.md,
/// "Scaling series and memory per particle"). Off: one relaxed load per marker.
fn trace_peak_memory(k: usize) {
    use std::sync::OnceLock;
    use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
    static ON: OnceLock<bool> = OnceLock::new();
    static LAST_KIB: AtomicU64 = AtomicU64::new(0);
    static STEP: AtomicU64 = AtomicU64::new(0);
    if !*ON.get_or_init(|| std::env::var_os("GRIST_PEAK_TRACE").is_some()) {
        return;
    }
    if k == 0 {
        STEP.fetch_add(1, Relaxed);
    }
    let kib = crate::protocol::scaling::peak_rss_bytes().unwrap_or(0) / 1024;
    let last = LAST_KIB.swap(kib, Relaxed);
    if k > 0 && kib > last {
        eprintln!("peak RSS {kib} KiB (+{} KiB) in {} of step {}", kib - last, SETS[k - 1].1, STEP.load(Relaxed));
    }
}

/// Add the markers to the step schedule.
pub fn add_markers(schedule: &mut Schedule) {
    schedule.add_systems((
        mark::<0>.before(SETS[0].0),
        mark::<1>.after(SETS[0].0).before(SETS[1].0),
        mark::<2>.after(SETS[1].0).before(SETS[2].0),
        mark::<3>.after(SETS[2].0).before(SETS[3].0),
        mark::<4>.after(SETS[3].0).before(SETS[4].0),
        mark::<5>.after(SETS[4].0).before(SETS[5].0),
        mark::<6>.after(SETS[5].0).before(SETS[6].0),
        mark::<7>.after(SETS[6].0).before(SETS[7].0),
        mark::<8>.after(SETS[7].0).before(SETS[8].0),
        mark::<9>.after(SETS[8].0).before(SETS[9].0),
        mark::<10>.after(SETS[9].0).before(SETS[10].0),
        mark::<11>.after(SETS[10].0).before(SETS[11].0),
        mark::<12>.after(SETS[11].0).before(SETS[12].0),
        mark::<13>.after(SETS[12].0),
    ));
}
