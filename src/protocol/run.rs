//! The paper's run protocol: deposit under gravity with damping until the unbalanced force is small,
//! bond every contact (setCohesionNow) and keep bonding new ones (setCohesionOnNewContacts), then for
//! each speed start again from that same bed, spin up, and measure the shaft power.

use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::DVec3;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

use super::build::build_sim;
use super::snapshot::{SNAPSHOT_FORMAT, Snapshot};
use crate::contact_laws::{ActiveLaw, LawRegistry};
use crate::dynamics::{Phase, StepControl};
use crate::measurement::{BedDiagnostics, Health, HealthFailure, PowerLog};
use crate::particles::ParticleCache;
use crate::scene::{Scene, SceneError};
use crate::sim::Sim;

/// Why a run could not finish.
#[derive(Debug)]
pub enum RunError {
    Scene(SceneError),
    Blowup(HealthFailure),
    Other(String),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Scene(e) => write!(f, "{e}"),
            RunError::Blowup(e) => write!(f, "{e}"),
            RunError::Other(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for RunError {}

impl From<SceneError> for RunError {
    fn from(e: SceneError) -> Self {
        RunError::Scene(e)
    }
}

impl From<HealthFailure> for RunError {
    fn from(e: HealthFailure) -> Self {
        RunError::Blowup(e)
    }
}

/// How to run the protocol (CLI overrides of the scene's values).
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub speeds_rev_per_s: Vec<f64>,
    pub spinup_revs: f64,
    pub measure_revs: f64,
    /// Worker threads (None: all cores).
    pub threads: Option<usize>,
    /// Where deposited beds are cached (None: no cache).
    pub cache_dir: Option<PathBuf>,
    /// Show progress bars.
    pub progress: bool,
    /// Write VTK frames of every mixing run here (None: no VTK).
    pub vtk_dir: Option<PathBuf>,
    /// Simulated time between VTK frames \[s\].
    pub vtk_every_s: f64,
    /// Simulated mixing time between checkpoints \[s\] (0: none).
    pub checkpoint_every_s: f64,
    /// Stop with an error right after the first mid-speed checkpoint (tests, or a job that must end
    /// before its allocation does).
    pub stop_after_checkpoint: bool,
    /// Threads shared with other speeds running at once ([`super::speeds_at_once`]): the simulation
    /// takes more threads at its next chunk of steps when they free up. None: keep its own.
    pub thread_share: Option<std::sync::Arc<super::speeds_at_once::ThreadShare>>,
    /// Progress bars of speeds running at once are drawn together.
    pub progress_group: Option<indicatif::MultiProgress>,
}

impl RunOptions {
    /// The scene's own protocol.
    pub fn from_scene(scene: &Scene) -> Self {
        let m = &scene.file.mixing;
        Self {
            speeds_rev_per_s: m.speeds_rev_per_s.clone(),
            spinup_revs: m.spinup_revs,
            measure_revs: m.measure_revs,
            threads: None,
            cache_dir: None,
            progress: false,
            vtk_dir: None,
            vtk_every_s: 0.05,
            checkpoint_every_s: 0.0,
            stop_after_checkpoint: false,
            thread_share: None,
            progress_group: None,
        }
    }
}

/// How deposition ended.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct DepositionStats {
    pub steps: u64,
    pub time_s: f64,
    pub final_unbalanced_force: f64,
    /// False when the simulated-time cap stopped it first.
    pub reached_target: bool,
    pub bonds_at_activation: usize,
    /// Wall-clock time of the deposition run \[s\] (0 when the bed came from the cache).
    pub wall_time_s: f64,
    pub from_cache: bool,
}

/// FNV-1a, 64 bit: a stable hash (std's hasher may change between Rust releases).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// Key of the deposited bed: everything that determines it, with grist's snapshot format. The Verlet skin
/// is left out on purpose: it changes which non-touching pairs are listed, never the result
/// (`tests/determinism.rs::verlet_skin_does_not_change_results`).
pub fn bed_key(scene: &Scene) -> u64 {
    let f = &scene.file;
    let parts = (
        SNAPSHOT_FORMAT,
        env!("CARGO_PKG_VERSION"),
        f.seed,
        &f.gravity_m_s2,
        &f.materials,
        &f.drum,
        &f.agitator,
        &f.particles,
        &f.contact_law,
        scene.dt_s().to_bits(),
        &f.deposition,
        &f.cohesion,
        f.safety.max_overlap_ratio.to_bits(),
    );
    fnv1a(ron::to_string(&parts).expect("scene parts serialise").as_bytes())
}

fn progress_bar(opts: &RunOptions, len: u64, what: &str) -> ProgressBar {
    if !opts.progress {
        return ProgressBar::hidden();
    }
    let pb = match &opts.progress_group {
        Some(g) => g.add(ProgressBar::new(len)),
        None => ProgressBar::new(len),
    };
    pb.set_style(
        ProgressStyle::with_template("{msg:>24} [{bar:30}] {percent:>3}% {elapsed_precise} eta {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

/// Kinetic-energy runaway limit: factor · M · (g·H + v_tip²/2) \[J\].
fn energy_limit(scene: &Scene, sim: &mut Sim, omega_rad_per_s: f64) -> f64 {
    let f = &scene.file;
    // From the components: the dense cache is empty until the first step after a restore.
    let mass: f64 = sim.world.query::<&crate::particles::Mass>().iter(&sim.world).map(|m| m.0).sum();
    let g = DVec3::from_array(f.gravity_m_s2).length();
    let h = f.drum.trough_radius_m + f.drum.cover_height_m;
    let tip = f.agitator.as_ref().map(|a| a.blade_outer_radius_m).unwrap_or(f.drum.trough_radius_m) * omega_rad_per_s;
    f.safety.max_kinetic_energy_factor * mass * (g * h + 0.5 * tip * tip).max(1e-12)
}

/// Deposit and bond the bed (or load it from the cache). Returns the simulation holding the bonded bed,
/// its snapshot, and how deposition went.
pub fn deposit_and_bond(scene: &Scene, registry: &LawRegistry, opts: &RunOptions) -> Result<(Sim, Snapshot, DepositionStats), RunError> {
    let key = bed_key(scene);
    let mut sim = build_sim(scene, registry)?;
    sim.set_threads(opts.threads).map_err(RunError::Other)?;
    let cached = opts.cache_dir.as_ref().map(|d| (d.join(format!("bed-{key:016x}.bin")), d.join(format!("bed-{key:016x}.json"))));
    if let Some((bin, json)) = &cached
        && bin.exists()
        && json.exists()
    {
        match load_cached(bin, json, key) {
            Ok((snap, mut stats)) => {
                snap.restore(&mut sim).map_err(RunError::Other)?;
                // fill the dense arrays from the restored components, as a step would, so the bed can be
                // measured before any step runs
                use bevy_ecs::system::RunSystemOnce;
                sim.world
                    .run_system_once(crate::particles::cache::gather_particles)
                    .map_err(|e| RunError::Other(format!("cannot gather the restored bed: {e}")))?;
                stats.from_cache = true;
                stats.wall_time_s = 0.0;
                tracing::info!(file = %bin.display(), "deposited bed loaded from cache");
                return Ok((sim, snap, stats));
            }
            Err(e) => tracing::warn!("ignoring cached bed: {e}"),
        }
    }
    let started = Instant::now();
    let dep = &scene.file.deposition;
    let dt = scene.dt_s();
    let max_steps = (dep.max_time_s / dt).ceil() as u64;
    let every = dep.check_every_steps as u64;
    sim.world.insert_resource(Phase::Deposit { damping: dep.damping });
    sim.world.resource_mut::<BedDiagnostics>().every_steps = every;
    let limit = energy_limit(scene, &mut sim, 0.0);
    sim.world.resource_mut::<Health>().max_kinetic_energy_j = limit;
    let pb = progress_bar(opts, max_steps, "deposition");
    let mut steps = 0;
    let mut unb = f64::INFINITY;
    while steps < max_steps {
        let n = (every - steps % every).min(max_steps - steps).max(1);
        sim.run_steps(n)?;
        steps += n;
        pb.set_position(steps);
        let d = sim.world.resource::<BedDiagnostics>();
        if d.at_step == sim.world.resource::<StepControl>().step {
            unb = d.unbalanced_force;
            pb.set_message(format!("deposition unb={unb:.2e}"));
            tracing::debug!(step = steps, unbalanced_force = unb, "deposition");
            if unb < dep.unbalanced_force_target {
                break;
            }
        }
    }
    pb.finish_and_clear();
    let reached = unb < dep.unbalanced_force_target;
    if !reached {
        tracing::warn!("deposition stopped at the time cap {} s with unbalanced force {unb:.3e}", dep.max_time_s);
    }
    let coh = &scene.file.cohesion;
    if coh.activate_after_deposition {
        sim.world.insert_resource(Phase::ActivateCohesion { bond_new_contacts: coh.bond_new_contacts });
    } else {
        sim.world.insert_resource(Phase::Rest { damping: dep.damping, bond_new_contacts: coh.bond_new_contacts });
    }
    sim.step()?;
    steps += 1;
    let law = *sim.world.resource::<ActiveLaw>();
    let stats = DepositionStats {
        steps,
        time_s: sim.world.resource::<StepControl>().time_s,
        final_unbalanced_force: unb,
        reached_target: reached,
        bonds_at_activation: (law.count_bonds)(&sim.world),
        wall_time_s: started.elapsed().as_secs_f64(),
        from_cache: false,
    };
    let snap = Snapshot::capture(&mut sim, key);
    if let Some((bin, json)) = &cached
        && let Err(e) = snap.save(bin).and_then(|_| save_stats(json, &stats))
    {
        tracing::warn!("could not cache the deposited bed: {e}");
    }
    Ok((sim, snap, stats))
}

fn load_cached(bin: &Path, json: &Path, key: u64) -> Result<(Snapshot, DepositionStats), String> {
    let snap = Snapshot::load(bin, key)?;
    let text = std::fs::read_to_string(json).map_err(|e| format!("cannot read {}: {e}", json.display()))?;
    let stats: DepositionStats = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", json.display()))?;
    Ok((snap, stats))
}

fn save_stats(path: &Path, stats: &DepositionStats) -> Result<(), String> {
    super::report::write_atomic(path, serde_json::to_string_pretty(stats).expect("stats serialise").as_bytes())
}

/// Result of mixing at one speed.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SpeedResult {
    pub rev_per_s: f64,
    /// Exact shaft work / measuring time \[W\].
    pub power_w: f64,
    /// What the instrument reports: `power_w` plus the scene's observation effects (`drive_losses`);
    /// equal to `power_w` without them \[W\].
    #[serde(default)]
    pub observed_power_w: f64,
    /// Standard deviation of the window means \[W\] (`window_s` windows); None with fewer than two windows.
    pub power_std_w: Option<f64>,
    /// Mean torque of the particles on the agitator about +x \[N·m\] (negative: it resists).
    pub torque_nm: f64,
    pub window_s: f64,
    pub windows: usize,
    /// Paper-style estimate: mean of the once-per-window instantaneous samples that pass the filter.
    pub paper_style_power_w: Option<f64>,
    pub paper_samples: usize,
    pub paper_samples_dropped: usize,
    pub spinup_revs: f64,
    pub measure_revs: f64,
    pub measure_time_s: f64,
    pub steps: u64,
    /// Fraction of measured steps in which some particle touched a blade and the trough at once.
    pub wedged_step_fraction: f64,
    /// Mean number of such particles per step.
    pub wedged_particles_mean: f64,
    pub bonds_at_end: usize,
    pub wall_time_s: f64,
    pub particle_steps_per_s: f64,
    /// Torque trace (time since the start of measurement \[s\], torque \[N·m\]), decimated.
    pub torque_trace: Vec<(f64, f64)>,
}

/// Mix the bed of `snap` at `rev_per_s`: restore, spin up, measure.
pub fn mix_at(sim: &mut Sim, scene: &Scene, snap: &Snapshot, rev_per_s: f64, opts: &RunOptions) -> Result<SpeedResult, RunError> {
    mix_from(sim, scene, MixStart::Bed(snap), rev_per_s, opts, &mut |_, _| Ok(()))
}

/// Where a mixing run stands, for checkpoints: steps done at this speed and the power log so far.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MixProgress {
    pub rev_per_s: f64,
    pub done_steps: u64,
    pub power_log: PowerLog,
    /// Wall-clock time spent on this speed before the checkpoint \[s\].
    pub wall_time_s: f64,
}

/// How a mixing run starts: from the bonded bed, or from a checkpoint's state part-way through.
pub enum MixStart<'a> {
    Bed(&'a Snapshot),
    Resume { state: &'a Snapshot, progress: &'a MixProgress },
}

/// [`mix_at`] that can start part-way (a checkpoint) and calls `checkpoint(sim, progress)` every
/// `opts.checkpoint_every_s` of simulated mixing time.
pub fn mix_from(
    sim: &mut Sim,
    scene: &Scene,
    start: MixStart,
    rev_per_s: f64,
    opts: &RunOptions,
    checkpoint: &mut dyn FnMut(&mut Sim, &MixProgress) -> Result<(), RunError>,
) -> Result<SpeedResult, RunError> {
    let (state, resume) = match start {
        MixStart::Bed(s) => (s, None),
        MixStart::Resume { state, progress } => (state, Some(progress)),
    };
    state.restore(sim).map_err(RunError::Other)?;
    let mix = &scene.file.mixing;
    let dt = scene.dt_s();
    let omega = 2.0 * std::f64::consts::PI * rev_per_s;
    let spin_steps = (opts.spinup_revs / rev_per_s / dt).round() as u64;
    let measure_steps = ((opts.measure_revs / rev_per_s / dt).round() as u64).max(1);
    {
        let limit = energy_limit(scene, sim, omega);
        let mut h = sim.world.resource_mut::<Health>();
        h.max_kinetic_energy_j = limit;
        h.failure = None;
    }
    sim.world.resource_mut::<BedDiagnostics>().every_steps = 1000;
    sim.world.insert_resource(Phase::Mix {
        omega_rad_per_s: omega,
        damping: mix.damping,
        bond_new_contacts: scene.file.cohesion.bond_new_contacts,
    });
    let trace_every = (measure_steps / 2000).max(1);
    let (mut done, wall_before) = match resume {
        Some(p) => {
            *sim.world.resource_mut::<PowerLog>() = p.power_log.clone();
            (p.done_steps, p.wall_time_s)
        }
        None => {
            sim.world.resource_mut::<PowerLog>().recording = false;
            (0, 0.0)
        }
    };
    let started = Instant::now();
    let pb = progress_bar(opts, spin_steps + measure_steps, &format!("{rev_per_s} rev/s"));
    let chunk = 500;
    // VTK frames every `vtk_every_s` of simulated mixing time, numbered by step (so a resumed run
    // continues the series)
    let frame_every = ((opts.vtk_every_s / dt).round() as u64).max(1);
    let mut vtk = opts.vtk_dir.as_ref().map(|d| {
        let mut v = crate::output::vtk::VtkSeries::new(d, &format!("mix_{rev_per_s}"));
        v.assume_frames(done / frame_every, frame_every as f64 * dt);
        v
    });
    let drum = crate::output::vtk::DrumBox {
        length_m: scene.file.drum.length_m,
        half_width_m: scene.file.drum.trough_radius_m,
        cover_height_m: scene.file.drum.cover_height_m,
    };
    let ckpt_every = if opts.checkpoint_every_s > 0.0 { ((opts.checkpoint_every_s / dt).round() as u64).max(1) } else { u64::MAX };
    let next = |done: u64, end: u64| -> u64 {
        let to_frame = if opts.vtk_dir.is_some() { frame_every - done % frame_every } else { u64::MAX };
        let to_ckpt = if ckpt_every < u64::MAX { ckpt_every - done % ckpt_every } else { u64::MAX };
        chunk.min(end - done).min(to_frame).min(to_ckpt)
    };
    let total = spin_steps + measure_steps;
    while done < total {
        if done == spin_steps {
            sim.world.resource_mut::<PowerLog>().start(mix.window_s, trace_every);
        }
        let end = if done < spin_steps { spin_steps } else { total };
        let n = next(done, end);
        if let Some(share) = &opts.thread_share {
            if share.stopped() {
                return Err(RunError::Other(format!("{rev_per_s} rev/s stopped at step {done}: another speed failed")));
            }
            if share.per_sim() > sim.threads() {
                sim.set_threads(Some(share.per_sim())).map_err(RunError::Other)?;
                if done > 0 {
                    share.note_taken_over();
                }
            }
        }
        sim.run_steps(n)?;
        done += n;
        // frames every `frame_every` steps, and the final state
        if let Some(v) = vtk.as_mut()
            && (done.is_multiple_of(frame_every) || done == total)
        {
            v.write_frame(&sim.world, done as f64 * dt, &drum).map_err(RunError::Other)?;
        }
        if done.is_multiple_of(ckpt_every) && done < total {
            let progress = MixProgress {
                rev_per_s,
                done_steps: done,
                power_log: sim.world.resource::<PowerLog>().clone(),
                wall_time_s: wall_before + started.elapsed().as_secs_f64(),
            };
            checkpoint(sim, &progress)?;
        }
        pb.set_position(done);
    }
    pb.finish_and_clear();
    let wall = wall_before + started.elapsed().as_secs_f64();
    let n_particles = sim.world.resource::<ParticleCache>().len();
    let law = *sim.world.resource::<ActiveLaw>();
    let bonds_at_end = (law.count_bonds)(&sim.world);
    let log = sim.world.resource::<PowerLog>().clone();
    let kept: Vec<f64> = log.samples_w.iter().cloned().filter(|p| *p > mix.paper_filter_min_w && *p <= mix.paper_filter_max_w).collect();
    let power_w = log.mean_power_w();
    Ok(SpeedResult {
        rev_per_s,
        power_w,
        observed_power_w: crate::effects::observed_power_w(
            scene,
            &crate::effects::EffectRegistry::default(),
            power_w,
            log.mean_torque_nm(),
        ),
        power_std_w: (log.window_means_w.len() >= 2).then(|| log.window_std_w()),
        torque_nm: log.mean_torque_nm(),
        window_s: mix.window_s,
        windows: log.window_means_w.len(),
        paper_style_power_w: if kept.is_empty() { None } else { Some(kept.iter().sum::<f64>() / kept.len() as f64) },
        paper_samples: log.samples_w.len(),
        paper_samples_dropped: log.samples_w.len() - kept.len(),
        spinup_revs: opts.spinup_revs,
        measure_revs: opts.measure_revs,
        measure_time_s: log.time_s,
        steps: spin_steps + measure_steps,
        wedged_step_fraction: log.steps_with_wedge as f64 / log.steps.max(1) as f64,
        wedged_particles_mean: log.wedged_particle_steps as f64 / log.steps.max(1) as f64,
        bonds_at_end,
        wall_time_s: wall,
        particle_steps_per_s: (n_particles as f64 * (spin_steps + measure_steps) as f64) / wall.max(1e-9),
        torque_trace: log.trace.clone(),
    })
}

/// The speeds of a run and the revolutions measured at each.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RunPlan {
    pub speeds_rev_per_s: Vec<f64>,
    pub spinup_revs: f64,
    /// Per speed (the paper's protocol measures a fixed time, so revolutions differ by speed).
    pub measure_revs: Vec<f64>,
}

impl RunPlan {
    /// The same revolutions at every speed.
    pub fn uniform(speeds: &[f64], spinup_revs: f64, measure_revs: f64) -> Self {
        Self { speeds_rev_per_s: speeds.to_vec(), spinup_revs, measure_revs: vec![measure_revs; speeds.len()] }
    }
}

/// What a whole run produced.
pub struct RunOutcome {
    pub bed: crate::protocol::report::BedFacts,
    pub deposition: DepositionStats,
    pub law: &'static str,
    pub results: Vec<SpeedResult>,
    /// Wall-clock time of the mixing runs of this call together (speeds at once overlap; after a resume,
    /// the time since resuming) \[s\].
    pub mixing_wall_time_s: f64,
    /// How many speeds ran at once (1: one after another).
    pub speeds_at_once: usize,
    /// Speeds that took over the threads of a worker that had run out of speeds, part-way through.
    pub threads_taken_over: usize,
}

/// What a checkpoint holds while speeds run: the results so far (by speed) and each running speed's last saved
/// state with its progress (by speed index).
type CheckpointState = (Vec<Option<SpeedResult>>, std::collections::BTreeMap<usize, (Snapshot, MixProgress)>);

/// The whole protocol: deposit and bond (or load the bed), then every speed of `plan` from that bed;
/// with `checkpoint`, state is saved every `opts.checkpoint_every_s` of mixing and after every speed.
/// `resume` continues from a checkpoint of the same scene and plan.
///
/// Each speed is a simulation of its own. With two or more threads and two or more speeds left, the
/// speeds run at once, each on its share of the threads ([`super::speeds_at_once`]); the results are
/// the same bits. A checkpoint then holds every running speed's state part-way.
pub fn run_protocol(
    scene: &Scene,
    registry: &LawRegistry,
    plan: &RunPlan,
    opts: &RunOptions,
    checkpoint: Option<&Path>,
    resume: Option<super::checkpoint::Checkpoint>,
) -> Result<RunOutcome, RunError> {
    use super::checkpoint::Checkpoint;
    use super::speeds_at_once::{Hooks, SpeedJob, mix_speeds};
    let n = plan.speeds_rev_per_s.len();
    let (law, snap, dep, bed, completed, mut running) = match resume {
        Some(c) => {
            // the law plugin alone names it: no walls or particles needed
            let law = super::build::build_empty(scene, registry)?.world.resource::<ActiveLaw>().name;
            (law, c.bed_snapshot, c.deposition, c.bed, c.completed, c.current)
        }
        None => {
            let (sim, snap, dep) = deposit_and_bond(scene, registry, opts)?;
            let bed = crate::protocol::report::BedFacts::measure(scene, sim.world.resource::<ParticleCache>());
            (sim.world.resource::<ActiveLaw>().name, snap, dep, bed, vec![None; n], Vec::new())
        }
    };
    let jobs: Vec<SpeedJob> = (0..n)
        .filter(|&k| completed[k].is_none())
        .map(|k| SpeedJob {
            index: k,
            rev_per_s: plan.speeds_rev_per_s[k],
            measure_revs: plan.measure_revs[k],
            resume: running.iter().position(|(i, _, _)| *i == k).map(|j| {
                let (_, state, progress) = running.swap_remove(j);
                (state, progress)
            }),
        })
        .collect();
    // what a checkpoint holds: the results so far and each running speed's last saved state
    let state: std::sync::Mutex<CheckpointState> = std::sync::Mutex::new((completed, std::collections::BTreeMap::new()));
    for job in &jobs {
        if let Some((s, p)) = &job.resume {
            state.lock().expect("not poisoned").1.insert(job.index, (s.clone(), p.clone()));
        }
    }
    let save = |st: &CheckpointState| -> Result<(), RunError> {
        let Some(path) = checkpoint else { return Ok(()) };
        let current = st.1.iter().map(|(k, (s, p))| (*k, s.clone(), p.clone())).collect();
        Checkpoint::new(scene, plan, &dep, &bed, &snap, &st.0, current).save(path).map_err(RunError::Other)?;
        tracing::info!(file = %path.display(), speeds_done = st.0.iter().flatten().count(), "checkpoint written");
        Ok(())
    };
    fn poisoned<E>(_: E) -> RunError {
        RunError::Other("a speed failed while saving a checkpoint".into())
    }
    let on_checkpoint = |k: usize, sim: &mut Sim, p: &MixProgress| -> Result<(), RunError> {
        let captured = Snapshot::capture(sim, snap.key);
        {
            let mut st = state.lock().map_err(poisoned)?;
            st.1.insert(k, (captured, p.clone()));
            save(&st)?;
        }
        if opts.stop_after_checkpoint {
            return Err(RunError::Other(format!(
                "stopped after a checkpoint at {} rev/s, step {} (as asked)",
                plan.speeds_rev_per_s[k], p.done_steps
            )));
        }
        Ok(())
    };
    let on_done = |k: usize, r: &SpeedResult| -> Result<(), RunError> {
        let mut st = state.lock().map_err(poisoned)?;
        st.0[k] = Some(r.clone());
        st.1.remove(&k);
        save(&st)
    };
    let total_threads = opts.threads.unwrap_or_else(rayon::current_num_threads).max(1);
    let mut o = opts.clone();
    o.spinup_revs = plan.spinup_revs;
    let started = Instant::now();
    let hooks = Hooks { checkpoint: &on_checkpoint, done: &on_done };
    let mixed = mix_speeds(scene, registry, &snap, &jobs, &o, total_threads, &hooks)?;
    let mixing_wall_time_s = started.elapsed().as_secs_f64();
    let (mut completed, _) = state.into_inner().map_err(poisoned)?;
    for (job, r) in jobs.iter().zip(mixed.results) {
        completed[job.index] = Some(r);
    }
    Ok(RunOutcome {
        bed,
        deposition: dep,
        law,
        results: completed.into_iter().map(|r| r.expect("every speed done")).collect(),
        mixing_wall_time_s,
        speeds_at_once: mixed.at_once,
        threads_taken_over: mixed.taken_over,
    })
}
