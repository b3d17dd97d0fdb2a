//! The discrepancy workflow, proven on synthetic data with known hidden effects.
//!
//! 1. The fast analytic tier: hundreds of noise draws through steps 2–5, confusion matrix asserted (power
//!    only, with the charge weighed, and with every separating measurement).
//! 2. Twin experiments on the small test scene `scenes/drum_twin.ron` (DEM, in CI, 2 rev measured; the charge
//!    weighed and, at every speed, the power with the grains dried and at the shaft): every effect hidden
//!    alone must be named, alone; its value within 25 % of |θ − θ_off|, and the mean |relative error| at
//!    least halved by the corrected run (new seed); negative controls: nothing hidden, the hidden effect
//!    removed from the library, two effects hidden at once (both named, or the dominant one; the error
//!    halved). With less measured: density_scale on power alone (ambiguous with its look-alike, with the
//!    advice to weigh the bed), and capillary_cohesion and drive_losses on power and charge (named, or
//!    ambiguous with the advice of the measurement that names them above). All experiments share one cache
//!    of beds and runs, so the baseline and probe runs are simulated once.
//! 3. The DEM runs of 2 (220) come from their recordings (`tests/reference/discovery/runs.txt`) after a
//!    sample of 8 — the baseline at 0.48 rev/s, its replicate, a probe of every engine effect, the new bed's
//!    baseline — is simulated afresh and must equal its recordings bit for bit
//!    (`recorded_runs_are_what_the_engine_computes`); the beds are deposited afresh.
//!    `GRIST_DISCOVERY_RUNS=fresh` simulates all 220 (~20–25 min on two cores) and compares each with its
//!    recording, `=record` rewrites the recordings.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use grist::discovery::fit::VerdictKind;
use grist::discovery::measured::ExtraMeasurements;
use grist::discovery::measured::read_csv;
use grist::discovery::runs::{Job, JobOptions, SimPoint, ensure_bed, run_jobs};
use grist::discovery::surrogate::{Outcome, confusion, format_confusion};
use grist::discovery::{DiscoverOptions, Discovery, TwinOptions, discover, twin};
use grist::effects::{EffectKind, EffectRegistry};
use grist::scene::schema::EffectSpec;
use grist::scene::{Scene, load_scene};

/// Table IV's five speeds.
const SPEEDS: [f64; 5] = [0.48, 0.63, 0.95, 1.27, 1.58];

/// The DEM tests share one cache: run them one at a time so no run is simulated twice.
static DEM: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn library() -> Vec<String> {
    EffectRegistry::default().names().iter().map(|s| s.to_string()).collect()
}

#[test]
fn analytic_tier_confusion_matrix() {
    let lib = library();
    let names: Vec<&str> = lib.iter().map(|s| s.as_str()).collect();
    let rows = confusion(100, 0.03, 7, &names, false, ExtraMeasurements::default());
    println!("{}", format_confusion(&rows));
    for r in &rows {
        let n = r.draws as f64;
        if r.truth == "none" {
            // p ≥ 0.05 by construction: ≈ 95 % of pure-noise draws are no_discrepancy
            assert!(r.count(Outcome::NoDiscrepancy) as f64 >= 0.85 * n, "{r:?}");
            assert!(r.count(Outcome::NamedWrong) as f64 <= 0.05 * n, "{r:?}");
            continue;
        }
        let right = r.count(Outcome::NamedRight) + r.count(Outcome::AmbiguousRight) + r.count(Outcome::PartialRight);
        assert!(right as f64 >= 0.85 * n, "{}: the truth is named, or among the ambiguous pair, in {right} of {n} draws", r.truth);
        assert!(r.count(Outcome::NamedWrong) as f64 <= 0.05 * n, "{}: {} confident wrong names", r.truth, r.count(Outcome::NamedWrong));
        assert!(r.count(Outcome::NamedRight) == 0 || r.value_within_25pct >= 0.9, "{}: values {:?}", r.truth, r.value_within_25pct);
    }
    // restitution, density and wall friction have distinct shapes in the surrogate: named, not ambiguous
    for t in ["density_scale", "restitution", "wall_friction"] {
        let r = rows.iter().find(|r| r.truth == t).unwrap();
        assert!(r.count(Outcome::NamedRight) as f64 >= 0.8 * r.draws as f64, "{r:?}");
    }
    // the same draws with the charge weighed (powers identical): density is named more often, never wrongly,
    // and with density out of the library nothing is confidently named in its place
    let charge = ExtraMeasurements { weigh_charge: true, ..ExtraMeasurements::default() };
    let weighed = confusion(100, 0.03, 7, &names, false, charge);
    println!("charge weighed:\n{}", format_confusion(&weighed));
    let density = |rows: &[grist::discovery::surrogate::ConfusionRow]| rows.iter().find(|r| r.truth == "density_scale").unwrap().clone();
    let (before, after) = (density(&rows), density(&weighed));
    assert!(after.count(Outcome::NamedRight) >= before.count(Outcome::NamedRight), "{before:?} -> {after:?}");
    assert!(after.count(Outcome::NamedRight) as f64 >= 0.9 * after.draws as f64, "{after:?}");
    for r in &weighed {
        assert!(r.count(Outcome::NamedWrong) as f64 <= 0.05 * r.draws as f64, "{r:?}");
    }
    let removed = confusion(100, 0.03, 7, &names, true, charge);
    println!("charge weighed, truth removed:\n{}", format_confusion(&removed));
    assert_eq!(density(&removed).count(Outcome::NamedWrong), 0, "{:?}", density(&removed));
    // every separating measurement the surrogate can make (the charge; dried grains and shaft power at every
    // speed): each effect named in most draws, never a wrong name, and none with its own effect removed
    let all = confusion(50, 0.03, 7, &names, false, EVERYTHING);
    println!("charge, dried grains and shaft power measured:\n{}", format_confusion(&all));
    for r in all.iter().filter(|r| r.truth != "none") {
        assert!(r.count(Outcome::NamedRight) as f64 >= 0.8 * r.draws as f64, "{r:?}");
        assert!(r.value_within_25pct >= 0.9, "{r:?}");
    }
    assert!(all.iter().all(|r| r.count(Outcome::NamedWrong) == 0), "{all:?}");
    let removed = confusion(50, 0.03, 7, &names, true, EVERYTHING);
    println!("all measured, truth removed:\n{}", format_confusion(&removed));
    assert!(removed.iter().all(|r| r.count(Outcome::NamedWrong) == 0), "{removed:?}");
}

fn cache_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("discovery-cache")
}

// ---- Where the DEM runs come from ----------------------------------------------------------------------
//
// The twin experiments need 220 mixing runs of the test slice (~20 min on two cores). Every run is
// deterministic, so they are recorded (`tests/reference/discovery/runs.txt`, one cached run per line) and by
// default the experiments read them, after a sample of them — the baseline at the slowest speed, its
// replicate, a probe of every engine effect, the baseline on the corrected runs' new bed — has been simulated
// afresh and found equal to its recording bit for bit. A change of the engine's results fails that check
// with the command that re-records; a run the workflow asks for that is not recorded fails the test after
// the experiments (so CI never quietly simulates for twenty minutes again).

/// `GRIST_DISCOVERY_RUNS`: `recorded` (the default), `fresh` (simulate every run, check the sample against
/// the recordings) or `record` (simulate every run and rewrite the recordings from them).
#[derive(Clone, Copy, Debug, PartialEq)]
enum RunSource {
    Recorded,
    Fresh,
    Record,
}

fn run_source() -> RunSource {
    match std::env::var("GRIST_DISCOVERY_RUNS").as_deref() {
        Err(_) | Ok("") | Ok("recorded") => RunSource::Recorded,
        Ok("fresh") => RunSource::Fresh,
        Ok("record") => RunSource::Record,
        Ok(other) => panic!("GRIST_DISCOVERY_RUNS={other:?}: expected recorded, fresh or record"),
    }
}

const RECORDINGS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/reference/discovery/runs.txt");
const RERECORD: &str = "re-record them: GRIST_DISCOVERY_RUNS=record cargo test --release --test discovery (~20 min)";

/// The recorded runs: cache file name → its JSON text, from lines `NAME JSON`.
fn recordings() -> BTreeMap<String, String> {
    let text = std::fs::read_to_string(RECORDINGS).unwrap_or_else(|e| panic!("cannot read {RECORDINGS}: {e}"));
    text.lines()
        .filter(|l| !l.is_empty())
        .map(|l| {
            let (name, json) = l.split_once(' ').unwrap_or_else(|| panic!("{RECORDINGS}: a line without `NAME JSON`: {l}"));
            (name.to_string(), json.to_string())
        })
        .collect()
}

/// The cached runs in `dir/runs`: file name → JSON text.
fn cached_runs(dir: &Path) -> BTreeMap<String, String> {
    let Ok(entries) = std::fs::read_dir(dir.join("runs")) else { return BTreeMap::new() };
    entries
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read_to_string(&p).unwrap()))
        .collect()
}

/// A run's numbers as one comparable string (its wall time and cache flag left out; the floats print in
/// shortest round-trip form, so equal strings are equal bits).
fn numbers_of(json: &str) -> String {
    let mut p: SimPoint = serde_json::from_str(json).unwrap_or_else(|e| panic!("a run that does not parse ({e}): {json}"));
    p.wall_time_s = 0.0;
    p.from_cache = false;
    serde_json::to_string(&p).unwrap()
}

fn remove_dir(dir: &Path) {
    match std::fs::remove_dir_all(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => panic!("cannot empty {}: {e}", dir.display()),
    }
}

/// The sample re-simulated against the recordings, in `spot` (the beds copied there from the shared cache).
fn spot_check(scene: &Scene, new_bed: &Scene, spot: &Path, recorded: &BTreeMap<String, String>) -> Result<String, String> {
    remove_dir(spot);
    std::fs::create_dir_all(spot).unwrap();
    for e in std::fs::read_dir(cache_dir()).unwrap() {
        let p = e.unwrap().path();
        if p.is_file() {
            std::fs::copy(&p, spot.join(p.file_name().unwrap())).unwrap();
        }
    }
    let o = JobOptions { cache_dir: Some(spot.to_path_buf()), ..jobs() };
    let registry = EffectRegistry::default();
    let mut sample = vec![Job::new(vec![], SPEEDS[0]), Job { replicate: 1, ..Job::new(vec![], SPEEDS[4]) }];
    for name in registry.names() {
        let e = registry.get(name).unwrap();
        if e.kind() == EffectKind::Engine {
            sample.push(Job::new(vec![EffectSpec { name: name.to_string(), value: e.param().reference }], SPEEDS[4]));
        }
    }
    run_jobs(scene, &sample, &o).map_err(|e| format!("a sample run failed: {e}"))?;
    run_jobs(new_bed, &[Job::new(vec![], SPEEDS[4])], &o).map_err(|e| format!("a sample run failed: {e}"))?;
    let fresh = cached_runs(spot);
    let mut report = Vec::new();
    for (name, json) in &fresh {
        match recorded.get(name) {
            None => return Err(format!("run {name} of the sample is not in {RECORDINGS}; {RERECORD}")),
            Some(r) if numbers_of(r) != numbers_of(json) => {
                return Err(format!(
                    "run {name} differs from its recording — the engine's results changed:\n  recorded {}\n  now      {}\n{RERECORD}",
                    numbers_of(r),
                    numbers_of(json)
                ));
            }
            Some(_) => report.push(name.clone()),
        }
    }
    if fresh.len() != sample.len() + 1 {
        return Err(format!("the sample wrote {} runs, expected {}", fresh.len(), sample.len() + 1));
    }
    Ok(format!("{} sample runs equal to their recordings bit for bit: {}", report.len(), report.join(", ")))
}

static PREPARED: OnceLock<Result<String, String>> = OnceLock::new();

/// Once per test process, with the DEM lock held: the shared cache emptied, both beds deposited afresh,
/// the sample checked (not when re-recording), and in the default mode the recordings written into the cache.
fn prepare_cache() -> &'static Result<String, String> {
    PREPARED.get_or_init(|| {
        let source = run_source();
        remove_dir(&cache_dir());
        let scene = load_scene(&scene_path()).unwrap();
        // the corrected runs' bed: `discover` runs them with the scene's seed + 1
        let mut new_bed = scene.clone();
        new_bed.file.seed += 1;
        for s in [&scene, &new_bed] {
            ensure_bed(s, &jobs(), Some(2)).map_err(|e| format!("deposition failed: {e}"))?;
        }
        if source == RunSource::Record {
            return Ok("re-recording: every run simulated".to_string());
        }
        let recorded = recordings();
        let spot = spot_check(&scene, &new_bed, &PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("discovery-spot"), &recorded)?;
        if source == RunSource::Recorded {
            let runs = cache_dir().join("runs");
            std::fs::create_dir_all(&runs).unwrap();
            for (name, json) in recorded {
                std::fs::write(runs.join(name), json).unwrap();
            }
        }
        Ok(spot)
    })
}

/// Call at the start of a DEM test, with the DEM lock held.
fn use_prepared_cache() {
    if let Err(e) = prepare_cache() {
        panic!("{e}");
    }
}

/// Call at the end of a DEM test: in the default mode no run beyond the recordings was simulated; when
/// simulating afresh, every run equals its recording; when re-recording, the recordings rewritten from the
/// cache (every run of the tests so far).
fn finish_with_cache() {
    match run_source() {
        // every run in the cache equals its recording: in the default mode, nothing was simulated beyond the
        // recordings copied in; when simulating afresh, the full check of the recordings
        RunSource::Recorded | RunSource::Fresh => {
            let recorded = recordings();
            let unmatched: Vec<String> = cached_runs(&cache_dir())
                .into_iter()
                .filter(|(n, j)| recorded.get(n).is_none_or(|r| numbers_of(r) != numbers_of(j)))
                .map(|(n, _)| n)
                .collect();
            assert!(
                unmatched.is_empty(),
                "{} runs not recorded or differing from their recordings ({unmatched:?}): the workflow asks for runs it did not, or the engine's results changed; {RERECORD}",
                unmatched.len()
            );
        }
        RunSource::Record => {
            // (without wall times, so a re-recording of unchanged results changes no line)
            let text: String = cached_runs(&cache_dir()).into_iter().map(|(n, j)| format!("{n} {}\n", numbers_of(&j))).collect();
            std::fs::create_dir_all(Path::new(RECORDINGS).parent().unwrap()).unwrap();
            std::fs::write(RECORDINGS, text).unwrap();
        }
    }
}

#[test]
fn recorded_runs_are_what_the_engine_computes() {
    let _one_at_a_time = DEM.lock().unwrap_or_else(|e| e.into_inner());
    match prepare_cache() {
        Ok(s) => println!("{s}"),
        Err(e) => panic!("{e}"),
    }
}

fn jobs() -> JobOptions {
    // 2 revolutions measured: with 1 the noise left restitution and capillary_cohesion ambiguous with each
    // other (and drive_losses with capillary_cohesion); see the README's twin section
    JobOptions { spinup_revs: 0.25, measure_revs: 2.0, cache_dir: Some(cache_dir()), parallel: 2 }
}

fn scene_path() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/drum_twin.ron"))
}

fn out_dir(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("discovery").join(name)
}

const POWER_ONLY: ExtraMeasurements = ExtraMeasurements { weigh_charge: false, dry_grains: false, shaft_torque: false };
const WITH_CHARGE: ExtraMeasurements = ExtraMeasurements { weigh_charge: true, dry_grains: false, shaft_torque: false };
/// The charge, and at every speed the power with the grains dried and at the shaft: each separating
/// measurement the library's entries advise that a twin can make.
const EVERYTHING: ExtraMeasurements = ExtraMeasurements { weigh_charge: true, dry_grains: true, shaft_torque: true };

/// Hide `hide` in the test scene, then run `discover` on the baseline scene with `effects`; `measure`: what
/// the synthetic measurements include.
fn experiment(name: &str, hide: &[(&str, f64)], effects: Option<&[&str]>, run_corrected: bool, measure: ExtraMeasurements) -> Discovery {
    let scene = load_scene(&scene_path()).unwrap();
    let dir = out_dir(name);
    let hide: Vec<EffectSpec> = hide.iter().map(|(n, v)| EffectSpec { name: n.to_string(), value: *v }).collect();
    let measured = twin(
        &scene,
        &TwinOptions {
            hide,
            noise_rel: 0.03,
            seed: 11,
            speeds: SPEEDS.to_vec(),
            jobs: jobs(),
            threads: Some(2),
            out_dir: dir.clone(),
            measure,
        },
    )
    .unwrap();
    assert_eq!(read_csv(&dir.join("measured.csv")).unwrap(), measured, "measured.csv round-trips");
    assert_eq!(measured.mass.is_some(), measure.weigh_charge);
    let conditions = usize::from(measure.dry_grains) + usize::from(measure.shaft_torque);
    assert_eq!(measured.conditions.len(), conditions * SPEEDS.len());
    let effects = effects.map(|e| e.iter().map(|s| s.to_string()).collect()).unwrap_or_else(library);
    discover(
        &scene,
        &DiscoverOptions {
            measured,
            measured_source: format!("twin {name}"),
            effects,
            jobs: jobs(),
            threads: Some(2),
            out_dir: dir,
            run_corrected,
            corrected_seed: None,
            print: true,
        },
    )
    .unwrap()
}

fn fitted(d: &Discovery, effect: &str) -> f64 {
    let m = d.models.iter().find(|m| m.label == effect).unwrap();
    m.effects[0].value
}

#[test]
fn twin_experiments_on_the_test_scene() {
    let _one_at_a_time = DEM.lock().unwrap_or_else(|e| e.into_inner());
    use_prepared_cache();
    let mut summary = Vec::new();
    // each effect hidden alone, at a value that makes a clear gap
    for (effect, value) in [
        ("density_scale", 2.0),
        ("rolling_resistance", 0.2),
        ("restitution", 0.7),
        ("capillary_cohesion", 60.0),
        ("wall_friction", 0.15),
        ("drive_losses", 8.0),
    ] {
        let d = experiment(effect, &[(effect, value)], None, true, EVERYTHING);
        let got = fitted(&d, effect);
        let after = d.mean_abs_rel_error_corrected.unwrap_or(f64::NAN);
        let same_bed = d.mean_abs_rel_error_corrected_same_bed.unwrap_or(f64::NAN);
        summary.push(format!(
            "{effect}={value}: {:?} {:?}, fitted {got:.4}, mean |rel err| {:.1} % -> {:.1} % (bed change removed {:.1} %; new bed {:.1} %)",
            d.verdict.kind,
            d.verdict.models,
            100.0 * d.mean_abs_rel_error_baseline,
            100.0 * after,
            100.0 * same_bed,
            100.0 * d.mean_abs_bed_change.unwrap_or(f64::NAN)
        ));
        println!("{}", summary.last().unwrap());
        // with every separating measurement, named: the hidden effect alone
        assert_eq!((&d.verdict.kind, &d.verdict.models), (&VerdictKind::Named, &vec![effect.to_string()]), "{effect}: {:?}", d.verdict);
        // within 25 % of the effect's size |θ − θ_off| (the same as 25 % of θ for effects that are off at 0)
        let off = EffectRegistry::default().get(effect).unwrap().param().off;
        assert!((got - value).abs() <= 0.25 * (value - off).abs(), "{effect}: fitted {got}, hidden {value}");
        // every effect must halve the error. (Wall friction did not, 18.6 % → 10.6 %, before step 5 checked
        // the named model at its fitted value: its response bends sharply between the probes at μ_w = 0.4 and
        // 0.1, the interpolation put 0.262 where the runs say 0.15, and the check's probe refutes it.)
        assert!(after <= 0.5 * d.mean_abs_rel_error_baseline, "{effect}: mean |rel err| {} -> {after}", d.mean_abs_rel_error_baseline);
        if effect == "wall_friction" {
            // the mechanism: the first check refutes the interpolation, the last confirms the refitted value
            assert!(d.checks.first().is_some_and(|c| !c.confirmed) && d.checks.last().is_some_and(|c| c.confirmed), "{:?}", d.checks);
        }
        // the baseline ran on the corrected run's bed too, and the row's bed-removed error is its definition
        for r in &d.table {
            let nb = r.baseline_new_bed_w.expect("baseline on the new bed");
            let same_bed = (r.baseline_w + (r.corrected_w - nb) - r.measured_w) / r.measured_w;
            assert!((r.rel_error_corrected_same_bed.unwrap() - same_bed).abs() < 1e-12, "{effect}: {r:?}");
        }
        // a new bed of the slice changes the baseline by a few per cent (4.0 % measured), not by the effects' gaps
        assert!(d.mean_abs_bed_change.is_some_and(|b| b < 0.1), "{effect}: bed change {:?}", d.mean_abs_bed_change);
        assert!(out_dir(effect).join("corrected.ron").exists() && out_dir(effect).join("power.svg").exists());
        // the corrected scene is a valid scene with the chosen (first-named) effect at its fitted value
        let corrected = load_scene(&out_dir(effect).join("corrected.ron")).unwrap();
        assert_eq!(corrected.file.effects.len(), 1);
        assert_eq!(corrected.file.effects[0].name, d.verdict.models[0]);
    }
    // negative control 1: nothing hidden
    let d = experiment("nothing", &[], None, false, EVERYTHING);
    summary.push(format!(
        "nothing hidden: {:?} {:?} (baseline χ² {:.2}, p {:.3})",
        d.verdict.kind, d.verdict.models, d.residuals.chi2, d.residuals.p_value
    ));
    println!("{}", summary.last().unwrap());
    assert!(matches!(d.verdict.kind, VerdictKind::NoDiscrepancy | VerdictKind::None), "{:?}", d.verdict);
    // negative control 2: the hidden effect is not in the library
    let without: Vec<String> = library().into_iter().filter(|n| n != "density_scale").collect();
    let without: Vec<&str> = without.iter().map(|s| s.as_str()).collect();
    let d = experiment("density_scale_removed", &[("density_scale", 2.0)], Some(&without), true, EVERYTHING);
    summary.push(format!("density_scale hidden, not in the library: {:?} {:?}", d.verdict.kind, d.verdict.models));
    println!("{}", summary.last().unwrap());
    assert_ne!(d.verdict.kind, VerdictKind::Named, "a confident wrong name: {:?}", d.verdict);
    // negative control 3: two effects at once
    let d = experiment("two", &[("density_scale", 2.2), ("drive_losses", 15.0)], None, true, EVERYTHING);
    summary.push(format!("density_scale=2.2 + drive_losses=15: {:?} {:?}", d.verdict.kind, d.verdict.models));
    println!("{}", summary.last().unwrap());
    let names_both = d.verdict.models.first().is_some_and(|m| m.contains("density_scale") && m.contains("drive_losses"));
    let dominant = d.verdict.kind == VerdictKind::Partial && d.verdict.models.iter().any(|m| m == "density_scale");
    // (With power data alone the pair was once named through density's look-alike rolling_resistance;
    // the weighed charge tells them apart.)
    assert!(names_both || dominant, "{:?}", d.verdict);
    // and the corrected run (the first-named model, both effects when the pair is named) halves the error too
    let after = d.mean_abs_rel_error_corrected.unwrap_or(f64::NAN);
    assert!(after <= 0.5 * d.mean_abs_rel_error_baseline, "two effects: mean |rel err| {} -> {after}", d.mean_abs_rel_error_baseline);
    // power only (the charge not weighed): the density deficit and rolling resistance have collinear
    // signatures, so the verdict may name both; it must say so and say how to separate them
    let d = experiment("density_scale_power_only", &[("density_scale", 2.0)], None, true, POWER_ONLY);
    summary.push(format!("density_scale=2.0, power only: {:?} {:?}", d.verdict.kind, d.verdict.models));
    println!("{}", summary.last().unwrap());
    assert!(d.verdict.models.iter().any(|m| m == "density_scale"), "{:?}", d.verdict);
    match d.verdict.kind {
        VerdictKind::Named => {}
        VerdictKind::Ambiguous => {
            assert!(d.verdict.advice.as_deref().is_some_and(|a| a.contains("weigh the bed")), "{:?}", d.verdict);
        }
        _ => panic!("density_scale, power only: {:?}", d.verdict),
    }
    // power and the charge only (the same twin runs, no corrected run): liquid bridges and drive losses may
    // be ambiguous with a look-alike; then the advice must name the measurement that separates them, the one
    // that made them `named` above
    for (effect, value) in [("capillary_cohesion", 60.0), ("drive_losses", 8.0)] {
        let d = experiment(&format!("{effect}_power_and_charge"), &[(effect, value)], None, false, WITH_CHARGE);
        summary.push(format!("{effect}={value}, power and charge only: {:?} {:?}", d.verdict.kind, d.verdict.models));
        println!("{}", summary.last().unwrap());
        assert!(d.verdict.models.iter().any(|m| m == effect), "{:?}", d.verdict);
        let separating = EffectRegistry::default().get(effect).unwrap().separating_measurement();
        match d.verdict.kind {
            VerdictKind::Named => {}
            VerdictKind::Ambiguous => assert!(d.verdict.advice.as_deref().is_some_and(|a| a.contains(separating)), "{:?}", d.verdict),
            _ => panic!("{effect}, power and charge: {:?}", d.verdict),
        }
    }
    println!("\nsummary:\n{}", summary.join("\n"));
    finish_with_cache();
}

#[test]
fn cli_discover_on_scene_measurements_writes_its_outputs() {
    // `grist discover` with the scene's own experiment block (a copy of the test scene with Table-IV-like
    // points), no corrected run: checks the CLI wiring and the files, on the shared cache.
    let _one_at_a_time = DEM.lock().unwrap_or_else(|e| e.into_inner());
    use_prepared_cache();
    let dir = out_dir("cli");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(scene_path()).unwrap().replace(
        "experiment: None,",
        "experiment: (source: \"test\", fill_fraction: 0.15, bed_mass_kg: 0.8, points: [(rev_per_s: 0.48, measured_power_w: 2.0), (rev_per_s: 0.63, measured_power_w: 2.6), (rev_per_s: 0.95, measured_power_w: 4.2), (rev_per_s: 1.27, measured_power_w: 6.4), (rev_per_s: 1.58, measured_power_w: 9.0)], dry_points: [(rev_per_s: 0.63, measured_power_w: 2.4)], shaft_points: [(rev_per_s: 1.58, measured_power_w: 8.5, measured_power_std_w: 0.3)]),",
    );
    let scene = dir.join("scene.ron");
    std::fs::write(&scene, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_grist"))
        .args([
            "discover",
            scene.to_str().unwrap(),
            "--spinup-revs",
            "0.25",
            "--measure-revs",
            "2",
            "--no-corrected-run",
            "--parallel",
            "2",
        ])
        .arg("--cache-dir")
        .arg(cache_dir())
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    for step in ["1. audit", "2. residuals", "3-4. candidates", "5. fits", "verdict:"] {
        assert!(stdout.contains(step), "missing {step}: {stdout}");
    }
    assert!(stdout.contains("measurement σ not given: assumed 3 % + 0.5 W"), "{stdout}");
    assert!(stdout.contains("the experiment fills 15.0 %"), "{stdout}");
    assert!(stdout.contains("the charge was weighed: 0.800 ± 0.016 kg (σ not given: assumed 2 %)"), "{stdout}");
    assert!(stdout.contains("weighed charge: 0.800 kg against the simulated"), "{stdout}");
    let d: Discovery = serde_json::from_str(&std::fs::read_to_string(dir.join("discovery.json")).unwrap()).unwrap();
    assert_eq!(d.residuals.rows.len(), 5);
    assert!(d.residuals.rows.iter().all(|r| r.std_assumed && (r.measured_std_w - (0.03 * r.measured_w + 0.5)).abs() < 1e-12));
    assert!(d.audit.bed_mass_kg > 0.5 && d.audit.fill_fraction > 0.0);
    assert_eq!(d.models.len(), 1 + 6 + 15, "baseline, six singles, fifteen pairs");
    assert!(
        d.models.iter().all(|m| m.predicted_bed_mass_kg.is_some() && m.predicted_condition_w.len() == 2 && m.dof + m.effects.len() == 8),
        "five speeds, the charge, a dried-bed and a shaft power"
    );
    assert!(stdout.contains("power with the grains dried at 0.63 rev/s: measured 2.40 ± 0.57* W"), "{stdout}");
    assert!(stdout.contains("shaft power (torque transducer) at 1.58 rev/s: measured 8.50 ± 0.30 W"), "{stdout}");
    assert_eq!(d.residuals.conditions.len(), 2);
    assert_eq!(d.audit.weighed_charge.map(|m| m.mass_kg), Some(0.8));
    finish_with_cache();
}
