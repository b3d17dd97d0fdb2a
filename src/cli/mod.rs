//! The `grist` command line: the subcommands and their flags; `bench` and `sweep` live in their own files.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::{Parser, Subcommand};

use crate::contact_laws::LawRegistry;
use crate::particles::sphere_mass;
use crate::protocol::report::RunReport;
use crate::protocol::{RunError, RunOptions};
use crate::scene::{Scene, load_scene};

mod bench;
mod sweep;

/// grist: DEM simulation of granular mixers.
#[derive(Parser, Debug)]
#[command(name = "grist", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Deposit, bond and mix at each speed; print power per speed and write power.csv and report.json.
    Run(RunArgs),
    /// Whole-run benchmark: particle-steps per second of the mixing phase at each thread count.
    Bench(BenchArgs),
    /// Discrepancy workflow: audit, residuals, effect signatures, fits, verdict, checks at the fitted values, corrected run.
    Discover(DiscoverArgs),
    /// Synthetic measurements with hidden effects (a twin experiment for `discover`).
    Twin(TwinArgs),
    /// The fast analytic tier of the workflow: confusion matrix (truth × verdict) over noise draws.
    Surrogate(SurrogateArgs),
    /// Continue a run from its checkpoint, bitwise-identically to an uninterrupted run.
    Resume(ResumeArgs),
    /// Plot a run folder's report.json: power vs speed (with measurements) and torque vs time per speed.
    Plot {
        /// Output folder of `grist run` (holding report.json).
        dir: PathBuf,
    },
    /// Expand a grid of scene variants into cases (`grist run DIR --case K`) and emit job lists.
    Sweep(SweepArgs),
    /// Merge the reports of a sweep's finished cases into DIR/results.csv.
    Collect {
        /// Sweep folder written by `grist sweep`.
        dir: PathBuf,
    },
    /// Validate a scene and print derived quantities and warnings.
    Check {
        /// Scene file (RON).
        scene: PathBuf,
    },
}

/// Arguments of `grist run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Scene file (RON); with `--case`, the sweep folder.
    pub scene: PathBuf,
    /// Run case K of the sweep folder given as SCENE (its scene.ron; output into the case folder).
    #[arg(long)]
    pub case: Option<usize>,
    /// Speeds in rev/s, comma-separated (default: the scene's `mixing.speeds_rev_per_s`).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub speeds: Option<Vec<f64>>,
    /// Revolutions at speed before measuring (default: the scene's).
    #[arg(long, allow_negative_numbers = true)]
    pub spinup_revs: Option<f64>,
    /// Revolutions measured (default: the scene's).
    #[arg(long, allow_negative_numbers = true)]
    pub measure_revs: Option<f64>,
    /// The paper's protocol: all its speeds (`mixing.all_speeds_rev_per_s`), each measured for
    /// `mixing.paper_protocol_time_s` seconds.
    #[arg(long)]
    pub paper_protocol: bool,
    /// Worker threads (default: all cores). With two or more, up to that many speeds run at once, each
    /// on its share (same results)
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output folder for power.csv and report.json (default: `out`, or the case folder with `--case`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Folder of cached deposited beds.
    #[arg(long, default_value = ".grist_cache")]
    pub cache_dir: PathBuf,
    /// Do not read or write the bed cache.
    #[arg(long)]
    pub no_cache: bool,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
    /// Write VTK frames (particles .vtu, surfaces .vtp, one .pvd per speed) of the mixing runs here.
    #[arg(long)]
    pub vtk: Option<PathBuf>,
    /// Simulated time between VTK frames \[s\].
    #[arg(long, default_value_t = 0.05, allow_negative_numbers = true)]
    pub vtk_every: f64,
    /// Draw power.svg/png and torque.svg/png into the output folder after the run.
    #[arg(long)]
    pub plot: bool,
    /// Write OUT/checkpoint.bin every SECONDS of simulated mixing time and after every speed (it holds
    /// every speed running at the time)
    #[arg(long, allow_negative_numbers = true)]
    pub checkpoint_every: Option<f64>,
    /// Stop right after the first mid-speed checkpoint (for tests and for jobs that must end early).
    #[arg(long, hide = true)]
    pub stop_after_checkpoint: bool,
}

/// Arguments of `grist sweep`.
#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// Base scene file (RON).
    pub scene: PathBuf,
    /// One axis of the grid, `PATH=V1,V2,…` (repeat for more axes; the last varies fastest).
    /// PATH is a scene field (`materials[0].friction_angle_deg`, `time_step.Fixed.dt_s`) or `effects.NAME`.
    #[arg(long = "set", required = true)]
    pub set: Vec<String>,
    /// Sweep folder to write (sweep.json, case_K/scene.ron, job lists).
    #[arg(long)]
    pub out: PathBuf,
    /// Job lists to write: `parallel` (jobs.txt + run_parallel.sh), `slurm` (slurm.sh); comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub emit: Vec<String>,
    /// Threads per case in the emitted jobs.
    #[arg(long, default_value_t = 1)]
    pub threads_per_case: usize,
    /// grist executable the emitted jobs call (default: this one).
    #[arg(long)]
    pub grist: Option<PathBuf>,
    /// Bed cache shared by the cases (default: OUT/cache).
    #[arg(long)]
    pub cache_dir: Option<PathBuf>,
    /// Slurm wall-time limit per case.
    #[arg(long, default_value = "12:00:00")]
    pub slurm_time: String,
    /// Slurm partition.
    #[arg(long)]
    pub slurm_partition: Option<String>,
    /// Extra `grist run` flags for every case, after `--` (e.g. `-- --measure-revs 2`).
    #[arg(last = true, allow_hyphen_values = true)]
    pub run_args: Vec<String>,
}

/// Arguments of `grist resume`.
#[derive(clap::Args, Debug)]
pub struct ResumeArgs {
    /// Checkpoint file written by `grist run --checkpoint-every`.
    pub checkpoint: PathBuf,
    /// The scene (default: the path recorded in the checkpoint); must be unchanged.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Output folder (default: the checkpoint's folder).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Keep writing checkpoints (to the same file) every SECONDS of mixing.
    #[arg(long, allow_negative_numbers = true)]
    pub checkpoint_every: Option<f64>,
    #[arg(long)]
    pub threads: Option<usize>,
    #[arg(long)]
    pub quiet: bool,
}

/// Run-length and cache flags shared by `discover` and `twin`.
#[derive(clap::Args, Debug, Clone)]
pub struct WorkflowRunArgs {
    /// Revolutions at speed before measuring (default: the scene's).
    #[arg(long, allow_negative_numbers = true)]
    pub spinup_revs: Option<f64>,
    /// Revolutions measured per speed (default: the scene's).
    #[arg(long, allow_negative_numbers = true)]
    pub measure_revs: Option<f64>,
    /// Independent simulations run at once, one thread each (default: all cores).
    #[arg(long)]
    pub parallel: Option<usize>,
    /// Threads of the one-off deposition runs (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Folder of cached beds and runs.
    #[arg(long, default_value = ".grist_cache")]
    pub cache_dir: PathBuf,
    /// Do not read or write the cache.
    #[arg(long)]
    pub no_cache: bool,
}

/// Arguments of `grist discover`.
#[derive(clap::Args, Debug)]
pub struct DiscoverArgs {
    /// Baseline scene file (RON), without effects.
    pub scene: PathBuf,
    /// Measurements: CSV `rev_per_s,power_w[,power_std_w]` (default: the scene's `experiment` block).
    #[arg(long)]
    pub measured: Option<PathBuf>,
    /// Candidate effects, comma-separated (default: the whole library).
    #[arg(long, value_delimiter = ',')]
    pub effects: Option<Vec<String>>,
    /// Output folder for discovery.json, corrected.ron, power.svg/png.
    #[arg(long, default_value = "out/discover")]
    pub out: PathBuf,
    /// Write corrected.ron but do not run it.
    #[arg(long)]
    pub no_corrected_run: bool,
    /// Seed of the corrected run's bed (default: scene seed + 1).
    #[arg(long)]
    pub corrected_seed: Option<u64>,
    #[command(flatten)]
    pub run: WorkflowRunArgs,
}

/// Arguments of `grist twin`.
#[derive(clap::Args, Debug)]
pub struct TwinArgs {
    /// Scene file (RON) of the model the effects are hidden in.
    pub scene: PathBuf,
    /// Hidden effects, `EFFECT=VALUE[,EFFECT=VALUE]`; empty (`--hide ''`) hides nothing.
    #[arg(long)]
    pub hide: String,
    /// Relative σ of the Gaussian measurement noise.
    #[arg(long, default_value_t = 0.03, allow_negative_numbers = true)]
    pub noise: f64,
    /// Seed of the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Speeds in rev/s (default: the scene's experiment speeds, else its mixing speeds).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub speeds: Option<Vec<f64>>,
    /// Output folder for measured.csv and truth.json.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub measure: ExtraMeasurementArgs,
    #[command(flatten)]
    pub run: WorkflowRunArgs,
}

/// What `grist twin` and `grist surrogate` measure beside the power per speed.
#[derive(clap::Args, Debug)]
pub struct ExtraMeasurementArgs {
    /// Also weigh the charge (the simulated bed times the hidden effects' mass factors, σ 2 %; `twin` writes a
    /// `bed_mass_kg` row), one more data point of every fit.
    #[arg(long)]
    pub weigh_charge: bool,
    /// Also measure the power with the grains dried at every speed (`twin`: `dry_power_w` rows): the hidden
    /// effects that vanish when dry (liquid bridges) left out.
    #[arg(long)]
    pub dry_grains: bool,
    /// Also measure the shaft power at every speed (`twin`: `shaft_power_w` rows; a torque transducer): the
    /// hidden observation effects (drive losses) left out.
    #[arg(long)]
    pub shaft_torque: bool,
}

impl ExtraMeasurementArgs {
    fn get(&self) -> crate::discovery::measured::ExtraMeasurements {
        crate::discovery::measured::ExtraMeasurements {
            weigh_charge: self.weigh_charge,
            dry_grains: self.dry_grains,
            shaft_torque: self.shaft_torque,
        }
    }
}

/// Arguments of `grist surrogate`.
#[derive(clap::Args, Debug)]
pub struct SurrogateArgs {
    /// Noise draws per hidden effect.
    #[arg(long, default_value_t = 200)]
    pub draws: usize,
    /// Relative measurement noise σ.
    #[arg(long, default_value_t = 0.03)]
    pub noise: f64,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Candidate effects, comma-separated (default: the whole library).
    #[arg(long, value_delimiter = ',')]
    pub effects: Option<Vec<String>>,
    /// Negative control: take each hidden effect out of the library before fitting.
    #[arg(long)]
    pub remove_truth: bool,
    /// What every draw measures beside the powers.
    #[command(flatten)]
    pub measure: ExtraMeasurementArgs,
    /// Write the matrix as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Arguments of `grist bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Scene file (RON).
    pub scene: PathBuf,
    /// Agitator speed during the timed steps \[rev/s\].
    #[arg(long, default_value_t = 0.95)]
    pub speed: f64,
    /// Timed mixing steps per measurement.
    #[arg(long, default_value_t = 3000)]
    pub steps: u64,
    /// Thread counts to measure, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    pub threads: Vec<usize>,
    /// Repetitions per thread count (alternating); the best is reported.
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Append results to this CSV file.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Folder of cached deposited beds.
    #[arg(long, default_value = ".grist_cache")]
    pub cache_dir: PathBuf,
    /// Scaling series: tile the scene's deposited bed along the axis to about these particle counts
    /// (comma-separated, e.g. 4000,16000,64000,250000); use a slice scene (drum_slice).
    #[arg(long, value_delimiter = ',')]
    pub scaling: Option<Vec<usize>>,
    /// Timed steps per measurement in the scaling series, the same at every size (so every size times the
    /// same stretch of mixing after bonding; more steps at 4k would time a looser, cheaper bed).
    #[arg(long, default_value_t = 500)]
    pub scaling_steps: u64,
    /// Mixing steps before the first measurement of each size (the bed loosens from its bonded rest state).
    #[arg(long, default_value_t = 1000)]
    pub scaling_warmup: u64,
    /// After the series, time the smallest and the largest size taking turns in this many rounds of
    /// `--scaling-steps / ROUNDS` steps each, at every thread count: their cost ratio measured under the same
    /// host conditions (0: off)
    #[arg(long, default_value_t = 0)]
    pub scaling_alternate: u64,
    /// Also print the time per step of every schedule set (each set's systems, timed by markers) and, with `--repeat` of 2 or more, the steps summed each at its shortest over the repetitions (the same steps bit for bit: the time without the host's stalls, a bound from below).
    #[arg(long)]
    pub profile: bool,
    /// Also time the largest thread count as that many simulations side by side, one thread each (how
    /// `grist run` mixes its speeds), and print their summed rate
    #[arg(long)]
    pub at_once: bool,
}

/// Run the CLI; the error is printed by `main`, which exits non-zero.
pub fn run_cli(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Run(args) => run(args).map_err(|e| e.to_string()),
        Command::Check { scene } => check(&scene),
        Command::Sweep(args) => sweep::sweep(args),
        Command::Collect { dir } => {
            let c = crate::sweep::collect(&dir)?;
            println!("wrote {} ({} rows from {} cases)", c.csv.display(), c.rows, c.done.len());
            if !c.missing.is_empty() {
                eprintln!(
                    "warning: {} case(s) have no report.json yet (not run, running or failed; see their log.txt): {}",
                    c.missing.len(),
                    c.missing.iter().map(|k| k.to_string()).collect::<Vec<_>>().join(", ")
                );
            }
            Ok(())
        }
        Command::Bench(args) => bench::bench(args).map_err(|e| e.to_string()),
        Command::Discover(args) => discover(args).map_err(|e| e.to_string()),
        Command::Twin(args) => twin(args).map_err(|e| e.to_string()),
        Command::Surrogate(args) => surrogate(args),
        Command::Resume(args) => resume(args).map_err(|e| e.to_string()),
        Command::Plot { dir } => {
            let files = crate::plot::plot_run(&dir)?;
            println!("wrote {}", files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", "));
            Ok(())
        }
    }
}

fn job_options(scene: &Scene, a: &WorkflowRunArgs) -> Result<crate::discovery::runs::JobOptions, RunError> {
    let m = &scene.file.mixing;
    let spinup = a.spinup_revs.unwrap_or(m.spinup_revs);
    let measure = a.measure_revs.unwrap_or(m.measure_revs);
    if !(spinup.is_finite() && spinup >= 0.0) {
        return Err(bad_flag("--spinup-revs", format!("must be >= 0, got {spinup}")));
    }
    if !(measure.is_finite() && measure > 0.0) {
        return Err(bad_flag("--measure-revs", format!("must be > 0, got {measure}")));
    }
    if a.parallel == Some(0) {
        return Err(bad_flag("--parallel", "must be at least 1".into()));
    }
    if a.threads == Some(0) {
        return Err(bad_flag("--threads", "must be at least 1".into()));
    }
    Ok(crate::discovery::runs::JobOptions {
        spinup_revs: spinup,
        measure_revs: measure,
        cache_dir: if a.no_cache { None } else { Some(a.cache_dir.clone()) },
        parallel: a.parallel.unwrap_or_else(rayon::current_num_threads),
    })
}

fn library_subset(effects: &Option<Vec<String>>) -> Result<Vec<String>, RunError> {
    let lib = crate::effects::EffectRegistry::default();
    match effects {
        None => Ok(lib.names().iter().map(|s| s.to_string()).collect()),
        Some(v) => {
            let v: Vec<String> = v.iter().map(|s| s.trim().to_string()).filter(|s| !s.is_empty()).collect();
            if v.is_empty() {
                return Err(bad_flag("--effects", "no effects given".into()));
            }
            for n in &v {
                if lib.get(n).is_none() {
                    return Err(bad_flag("--effects", format!("unknown effect {n:?}; known: {}", lib.names().join(", "))));
                }
            }
            Ok(v)
        }
    }
}

fn discover(args: DiscoverArgs) -> Result<(), RunError> {
    let scene = load_scene(&args.scene)?;
    let jobs = job_options(&scene, &args.run)?;
    let effects = library_subset(&args.effects)?;
    let (measured, source) = match &args.measured {
        Some(p) => (crate::discovery::measured::read_csv(p).map_err(RunError::Other)?, p.display().to_string()),
        None => (
            crate::discovery::measured::Measurements {
                points: crate::discovery::measured::from_scene(&scene).map_err(RunError::Other)?,
                mass: crate::discovery::measured::mass_from_scene(&scene),
                conditions: crate::discovery::measured::conditions_from_scene(&scene),
            },
            format!("{} experiment block", args.scene.display()),
        ),
    };
    let opts = crate::discovery::DiscoverOptions {
        measured,
        measured_source: source,
        effects,
        jobs,
        threads: args.run.threads,
        out_dir: args.out.clone(),
        run_corrected: !args.no_corrected_run,
        corrected_seed: args.corrected_seed,
        print: true,
    };
    crate::discovery::discover(&scene, &opts)?;
    Ok(())
}

/// Parse `EFFECT=VALUE[,EFFECT=VALUE]`.
pub fn parse_hide(s: &str) -> Result<Vec<crate::scene::schema::EffectSpec>, String> {
    let mut out = Vec::new();
    for item in s.split(',').map(str::trim).filter(|x| !x.is_empty()) {
        let (name, value) = item.split_once('=').ok_or_else(|| format!("--hide: expected EFFECT=VALUE, got {item:?}"))?;
        let value: f64 = value.trim().parse().map_err(|_| format!("--hide: {name}: {value:?} is not a number"))?;
        out.push(crate::scene::schema::EffectSpec { name: name.trim().to_string(), value });
    }
    Ok(out)
}

fn twin(args: TwinArgs) -> Result<(), RunError> {
    let scene = load_scene(&args.scene)?;
    let jobs = job_options(&scene, &args.run)?;
    let hide = parse_hide(&args.hide).map_err(RunError::Other)?;
    let speeds = match args.speeds {
        Some(s) => s,
        None => match &scene.file.experiment {
            Some(e) => e.points.iter().map(|p| p.rev_per_s).collect(),
            None => scene.file.mixing.speeds_rev_per_s.clone(),
        },
    };
    for s in &speeds {
        if !(s.is_finite() && *s > 0.0) {
            return Err(bad_flag("--speeds", format!("speeds must be finite and > 0 rev/s, got {s}")));
        }
    }
    let opts = crate::discovery::TwinOptions {
        hide,
        noise_rel: args.noise,
        seed: args.seed,
        speeds,
        jobs,
        threads: args.run.threads,
        out_dir: args.out.clone(),
        measure: args.measure.get(),
    };
    let m = crate::discovery::twin(&scene, &opts)?;
    println!("rev/s | synthetic power W | σ W");
    for p in &m.points {
        println!("{:5.2} | {:8.3} | {:.3}", p.rev_per_s, p.power_w, p.std_w);
    }
    if let Some(m) = m.mass {
        println!("weighed charge: {:.4} ± {:.4} kg", m.mass_kg, m.std_kg);
    }
    for c in &m.conditions {
        println!("{} at {:.2} rev/s: {:8.3} ± {:.3} W", c.condition.describe(), c.rev_per_s, c.power_w, c.std_w);
    }
    println!("wrote {}/measured.csv and {}/truth.json", args.out.display(), args.out.display());
    Ok(())
}

fn surrogate(args: SurrogateArgs) -> Result<(), String> {
    let lib = library_subset(&args.effects).map_err(|e| e.to_string())?;
    if !(args.noise.is_finite() && args.noise > 0.0) {
        return Err(format!("--noise: must be > 0, got {}", args.noise));
    }
    let names: Vec<&str> = lib.iter().map(|s| s.as_str()).collect();
    let t0 = std::time::Instant::now();
    let rows = crate::discovery::surrogate::confusion(args.draws, args.noise, args.seed, &names, args.remove_truth, args.measure.get());
    print!("{}", crate::discovery::surrogate::format_confusion(&rows));
    println!(
        "{} draws per truth, noise {} %, library {}{}: {:.1} s",
        args.draws,
        args.noise * 100.0,
        names.join(","),
        if args.remove_truth { " minus each truth" } else { "" },
        t0.elapsed().as_secs_f64()
    );
    if let Some(p) = &args.json {
        crate::protocol::report::write_atomic(p, serde_json::to_string_pretty(&rows).expect("json").as_bytes())?;
    }
    Ok(())
}

pub(crate) fn bad_flag(flag: &str, msg: String) -> RunError {
    RunError::Other(format!("{flag}: {msg}"))
}

fn run(args: RunArgs) -> Result<(), RunError> {
    let (scene, out) = sweep::run_target(&args)?;
    let registry = LawRegistry::default();
    let mut opts = RunOptions::from_scene(&scene);
    let mix = &scene.file.mixing;
    if args.paper_protocol {
        opts.speeds_rev_per_s =
            if mix.all_speeds_rev_per_s.is_empty() { mix.speeds_rev_per_s.clone() } else { mix.all_speeds_rev_per_s.clone() };
    }
    if let Some(s) = args.speeds {
        opts.speeds_rev_per_s = s;
    }
    if let Some(s) = args.spinup_revs {
        opts.spinup_revs = s;
    }
    if let Some(m) = args.measure_revs {
        opts.measure_revs = m;
    }
    if opts.speeds_rev_per_s.is_empty() {
        return Err(bad_flag("--speeds", "no speeds given".into()));
    }
    for s in &opts.speeds_rev_per_s {
        if !(s.is_finite() && *s > 0.0) {
            return Err(bad_flag("--speeds", format!("speeds must be finite and > 0 rev/s, got {s}")));
        }
    }
    if !(opts.spinup_revs.is_finite() && opts.spinup_revs >= 0.0) {
        return Err(bad_flag("--spinup-revs", format!("must be >= 0, got {}", opts.spinup_revs)));
    }
    if !(opts.measure_revs.is_finite() && opts.measure_revs > 0.0) {
        return Err(bad_flag("--measure-revs", format!("must be > 0, got {}", opts.measure_revs)));
    }
    if let Some(0) = args.threads {
        return Err(bad_flag("--threads", "must be at least 1".into()));
    }
    if !(args.vtk_every.is_finite() && args.vtk_every > 0.0) {
        return Err(bad_flag("--vtk-every", format!("must be > 0 s, got {}", args.vtk_every)));
    }
    opts.vtk_dir = args.vtk.clone();
    opts.vtk_every_s = args.vtk_every;
    opts.threads = args.threads;
    opts.cache_dir = if args.no_cache { None } else { Some(args.cache_dir.clone()) };
    opts.progress = !args.quiet && std::io::stderr().is_terminal();
    let threads = args.threads.unwrap_or_else(rayon::current_num_threads);
    let measure: Vec<f64> = opts
        .speeds_rev_per_s
        .iter()
        .map(
            |&speed| if args.paper_protocol && args.measure_revs.is_none() { mix.paper_protocol_time_s * speed } else { opts.measure_revs },
        )
        .collect();
    let plan =
        crate::protocol::RunPlan { speeds_rev_per_s: opts.speeds_rev_per_s.clone(), spinup_revs: opts.spinup_revs, measure_revs: measure };
    let checkpoint = match args.checkpoint_every {
        None => None,
        Some(s) if !(s.is_finite() && s > 0.0) => return Err(bad_flag("--checkpoint-every", format!("must be > 0 s, got {s}"))),
        Some(s) => {
            opts.checkpoint_every_s = s;
            Some(out.join("checkpoint.bin"))
        }
    };
    opts.stop_after_checkpoint = args.stop_after_checkpoint;
    let outcome = crate::protocol::run_protocol(&scene, &registry, &plan, &opts, checkpoint.as_deref(), None)?;
    finish_run(&scene, outcome, threads, &out, args.vtk.as_deref(), args.plot)
}

/// Print the table and write the report (and plots) of a finished run.
fn finish_run(
    scene: &Scene,
    outcome: crate::protocol::run::RunOutcome,
    threads: usize,
    out: &std::path::Path,
    vtk: Option<&std::path::Path>,
    plot: bool,
) -> Result<(), RunError> {
    let mut report = RunReport::new(scene, outcome.law, threads, outcome.bed, outcome.deposition, outcome.results);
    report.mixing_wall_time_s = outcome.mixing_wall_time_s;
    report.speeds_at_once = outcome.speeds_at_once;
    print!("{}", report.table());
    report.write(out).map_err(RunError::Other)?;
    println!("wrote {}/power.csv and {}/report.json", out.display(), out.display());
    if let Some(v) = vtk {
        println!("wrote VTK frames to {} (open the .pvd files in ParaView)", v.display());
    }
    if plot {
        let files = crate::plot::plot_run(out).map_err(RunError::Other)?;
        println!("wrote {}", files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", "));
    }
    Ok(())
}

fn resume(args: ResumeArgs) -> Result<(), RunError> {
    let c = crate::protocol::checkpoint::Checkpoint::load(&args.checkpoint).map_err(RunError::Other)?;
    let scene_path = args.scene.clone().unwrap_or_else(|| c.scene_path.clone());
    let scene = load_scene(&scene_path)?;
    c.check_scene(&scene, &args.checkpoint).map_err(RunError::Other)?;
    if let Some(0) = args.threads {
        return Err(bad_flag("--threads", "must be at least 1".into()));
    }
    let registry = LawRegistry::default();
    let mut opts = RunOptions::from_scene(&scene);
    opts.threads = args.threads;
    opts.cache_dir = None;
    opts.progress = !args.quiet && std::io::stderr().is_terminal();
    let out = args.out.clone().unwrap_or_else(|| args.checkpoint.parent().map(|p| p.to_path_buf()).unwrap_or_else(|| PathBuf::from(".")));
    let checkpoint = match args.checkpoint_every {
        Some(s) if !(s.is_finite() && s > 0.0) => return Err(bad_flag("--checkpoint-every", format!("must be > 0 s, got {s}"))),
        Some(s) => {
            opts.checkpoint_every_s = s;
            Some(args.checkpoint.clone())
        }
        None => None,
    };
    println!(
        "resuming {} from {}: {} of {} speeds done{}",
        scene.file.name,
        args.checkpoint.display(),
        c.completed.iter().flatten().count(),
        c.plan.speeds_rev_per_s.len(),
        c.current.iter().map(|(_, _, p)| format!(", {} rev/s at step {}", p.rev_per_s, p.done_steps)).collect::<String>()
    );
    let threads = args.threads.unwrap_or_else(rayon::current_num_threads);
    let plan = c.plan.clone();
    let outcome = crate::protocol::run_protocol(&scene, &registry, &plan, &opts, checkpoint.as_deref(), Some(c))?;
    finish_run(&scene, outcome, threads, &out, None, false)
}

fn check(path: &std::path::Path) -> Result<(), String> {
    let scene = load_scene(path).map_err(|e| e.to_string())?;
    print!("{}", describe_scene(&scene));
    Ok(())
}

/// Derived quantities and warnings of a valid scene (the output of `grist check`).
pub fn describe_scene(scene: &Scene) -> String {
    let f = &scene.file;
    let mats = scene.materials();
    let pm = &mats.list[scene.material_id(&f.particles.material) as usize];
    let mut s = format!("scene {} ({}) is valid\n", f.name, scene.path.display());
    let dt_c = scene.critical_dt_s();
    s += &format!("critical time step (PWaveTimeStep at r_min = {:.4} m): {dt_c:.4e} s\n", 0.5 * f.particles.diameter_min_m);
    s += &format!("time step: {:.4e} s = {:.3} × critical\n", scene.dt_s(), scene.dt_s() / dt_c);
    let (d0, d1) = (f.particles.diameter_min_m, f.particles.diameter_max_m);
    // E[d³] for d uniform in [d0, d1]
    let mean_d3 = if d1 > d0 { (d1.powi(4) - d0.powi(4)) / (4.0 * (d1 - d0)) } else { d0.powi(3) };
    let solid = f.particles.count as f64 * std::f64::consts::PI / 6.0 * mean_d3;
    let mass = solid * pm.density_kg_m3;
    let vol = crate::geometry::drum::drum_volume_m3(&f.drum);
    s += &format!(
        "particles: {} of {:.1}–{:.1} mm, expected bed mass {mass:.3} kg, solid volume {:.3} dm³\n",
        f.particles.count,
        d0 * 1e3,
        d1 * 1e3,
        solid * 1e3
    );
    s += &format!(
        "drum volume {:.2} dm³; expected fill at packing 0.6: {:.1}% (bulk {:.2} dm³)\n",
        vol * 1e3,
        solid / 0.6 / vol * 100.0,
        solid / 0.6 * 1e3
    );
    let r = 0.25 * (d0 + d1);
    let adhesion = pm.normal_cohesion_pa * r * r;
    let weight = sphere_mass(r, pm.density_kg_m3) * glam::DVec3::from_array(f.gravity_m_s2).length();
    if adhesion > 0.0 {
        s += &format!(
            "bond strength C·r² at r = {:.2} mm: {adhesion:.4} N = {:.0} × particle weight\n",
            r * 1e3,
            adhesion / weight.max(1e-300)
        );
    }
    if let Some(a) = &f.agitator {
        let gap = f.drum.trough_radius_m - a.blade_outer_radius_m;
        s += &format!("blade tip gap to the trough: {:.1} mm ({:.2} × d_max)\n", gap * 1e3, gap / d1);
        if gap < d1 {
            s += "warning: the tip gap is smaller than the particles: spheres can wedge between blade tips and the trough\n";
        }
    }
    if let crate::scene::schema::TimeStepSpec::Fixed { dt_s, .. } = f.time_step {
        // The paper's consistency check: which E makes this dt 0.7 · PWaveTimeStep at the mean radius?
        let e_implied = pm.density_kg_m3 * (0.7 * r / dt_s).powi(2);
        s += &format!(
            "dt = {dt_s:.3e} s is 0.7·PWaveTimeStep at the mean radius {:.2} mm for E = {:.3e} Pa (scene E = {:.3e} Pa){}\n",
            r * 1e3,
            e_implied,
            pm.young_modulus_pa,
            if (e_implied / pm.young_modulus_pa - 1.0).abs() > 0.05 { ": warning, inconsistent" } else { "" }
        );
    }
    s
}
