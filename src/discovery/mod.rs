//! The discrepancy workflow: find where simulation and measurement disagree, name the missing effect,
//! add it to the model and show the gap shrink (`grist discover`), and prove it on synthetic data with a
//! hidden effect (`grist twin`). The method is described step by step in `systems_docs/discovery.md`.
//!
//! 1. **Audit** ([`Audit`]): bed mass, fill, particle size vs blade height, run length, simulation noise.
//! 2. **Residuals** ([`Residuals`]): per-speed gap, z-scores, trend models, χ² test → `no_discrepancy`.
//! 3. **Candidates**: the effect library ([`crate::effects`]), restricted by `--effects`.
//! 4. **Signatures**: two probe runs per engine effect and speed from the same cached bed.
//! 5. **Fit and select** ([`fit`]): singles and pairs, AICc and leave-one-speed-out, verdict.
//! 6. **Correct**: `corrected.ron` = scene + fitted effects, run with a new seed, before/after table.

pub mod fit;
pub mod measured;
pub mod plot;
pub mod runs;
pub mod stats;
pub mod surrogate;

use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use self::fit::{
    Candidate, Collinearity, ConditionObservation, MassObservation, ModelScore, Probe, Problem, SignatureCheck, Verdict, VerdictKind,
    collinearity, select_refined,
};
use self::measured::{Condition, ConditionPoint, ExtraMeasurements, MeasuredMass, MeasuredPoint, Measurements};
use self::runs::{Job, JobOptions, SimPoint, ensure_bed, run_jobs, with_effects};
use self::stats::{chi2_p_value, mean_abs, round_sig, weighted_lsq};
use crate::effects::EffectRegistry;
use crate::protocol::RunError;
use crate::protocol::report::write_atomic;
use crate::scene::Scene;
use crate::scene::schema::EffectSpec;

/// Step 1: facts about the model to check before fitting anything.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Audit {
    pub particles: usize,
    pub bed_mass_kg: f64,
    pub fill_height_m: f64,
    pub fill_fraction: f64,
    pub packing_fraction: f64,
    pub drum_volume_m3: f64,
    /// The experiment's fill fraction, if the scene states it.
    pub experiment_fill_fraction: Option<f64>,
    /// Mass the experiment's fill would hold at the simulated bed's bulk density \[kg\].
    pub experiment_fill_mass_kg: Option<f64>,
    /// Mean particle diameter / blade height.
    pub particle_to_blade_height: Option<f64>,
    /// Blade tip gap / largest diameter.
    pub tip_gap_to_diameter: Option<f64>,
    pub spinup_revs: f64,
    pub measure_revs: f64,
    /// Relative simulation noise per speed from batch means (standard error / power).
    pub rel_sim_noise: Vec<f64>,
    /// Pooled relative difference of a replicate baseline (realization noise), the floor of every σ.
    #[serde(default)]
    pub replicate_rel_noise: f64,
    /// Simulation σ (floored by the realization noise) / measurement σ, per speed.
    #[serde(default)]
    pub sim_to_meas_noise: Vec<f64>,
    /// Set when the simulation's noise exceeds the measurement's at half the speeds or more: a wrong
    /// effect can then fit within the noise, so the verdict says so and how long to run instead.
    #[serde(default)]
    pub noise_caution: Option<String>,
    /// The weighed charge, when the measurements give it.
    #[serde(default)]
    pub weighed_charge: Option<MeasuredMass>,
    /// Human-readable findings.
    pub findings: Vec<String>,
}

/// Step 2: the gap per speed and its shape.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Residuals {
    pub rows: Vec<ResidualRow>,
    #[serde(with = "crate::discovery::stats::non_finite_as_null")]
    pub chi2: f64,
    #[serde(with = "crate::discovery::stats::non_finite_as_null")]
    pub p_value: f64,
    /// Trend models of the gap, best (lowest AICc) first.
    pub trends: Vec<TrendFit>,
    /// Slope of the relative gap per rev/s and its z-score: > 0 the gap grows with speed, < 0 it fades.
    #[serde(with = "crate::discovery::stats::non_finite_as_null")]
    pub rel_gap_slope_per_rev_s: f64,
    #[serde(with = "crate::discovery::stats::non_finite_as_null")]
    pub rel_gap_slope_z: f64,
    pub reading: String,
    /// The power under other conditions (dried grains, shaft torque) against the baseline.
    #[serde(default)]
    pub conditions: Vec<ConditionResidual>,
}

/// The baseline against a power measured under another condition.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ConditionResidual {
    pub condition: Condition,
    pub rev_per_s: f64,
    pub measured_w: f64,
    pub measured_std_w: f64,
    pub std_assumed: bool,
    /// The baseline run at that speed (the baseline has no effect a condition could switch off) \[W\].
    pub simulated_w: f64,
    /// (simulated − measured)/measured.
    pub rel_error: f64,
    /// (measured − simulated)/σ, σ = measurement ⊕ the baseline run's noise.
    pub z: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ResidualRow {
    pub rev_per_s: f64,
    pub measured_w: f64,
    pub measured_std_w: f64,
    pub std_assumed: bool,
    pub simulated_w: f64,
    pub sim_std_err_w: f64,
    /// measured − simulated \[W\].
    pub gap_w: f64,
    /// (simulated − measured)/measured.
    pub rel_error: f64,
    pub z: f64,
    /// Torque view: measured/ω − simulated/ω \[N·m\].
    pub torque_gap_nm: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TrendFit {
    /// `offset` (gap = a), `ratio` (measured = r·sim), `torque_offset` (gap = τ·ω), `linear` (gap = a + b·f).
    pub model: String,
    pub coefficients: Vec<f64>,
    #[serde(with = "crate::discovery::stats::non_finite_as_null")]
    pub chi2: f64,
    #[serde(with = "crate::discovery::stats::non_finite_as_null")]
    pub aicc: f64,
}

/// One row of the before/after table.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CorrectedRow {
    pub rev_per_s: f64,
    pub measured_w: f64,
    pub baseline_w: f64,
    pub corrected_w: f64,
    pub rel_error_baseline: f64,
    pub rel_error_corrected: f64,
    /// The baseline (no effect) on the corrected run's new bed \[W\]: with `baseline_w`, how much a new
    /// bed alone changes the power. None in results saved before it was run.
    #[serde(default)]
    pub baseline_new_bed_w: Option<f64>,
    /// The corrected run with the bed change removed, `baseline_w + (corrected_w − baseline_new_bed_w)`
    /// (the correction's change measured on the new bed, added to the baseline's bed), against the
    /// measurement.
    #[serde(default)]
    pub rel_error_corrected_same_bed: Option<f64>,
}

/// The full result, saved as `discovery.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Discovery {
    pub scene: String,
    pub measured_source: String,
    pub audit: Audit,
    pub residuals: Residuals,
    pub candidates: Vec<Candidate>,
    pub collinearity: Vec<Collinearity>,
    pub models: Vec<ModelScore>,
    pub verdict: Verdict,
    /// Step 5's checks of the named models at their fitted values, in order (a refuted single's probe is
    /// also in its candidate's probes). Empty in results saved before the checks existed.
    #[serde(default)]
    pub checks: Vec<SignatureCheck>,
    /// The effects written into `corrected.ron` (empty when nothing was named).
    pub corrected_effects: Vec<EffectSpec>,
    pub corrected_seed: Option<u64>,
    pub table: Vec<CorrectedRow>,
    pub mean_abs_rel_error_baseline: f64,
    pub mean_abs_rel_error_corrected: Option<f64>,
    /// Mean |rel. error| of the corrected run with the bed change removed ([`CorrectedRow`]).
    #[serde(default)]
    pub mean_abs_rel_error_corrected_same_bed: Option<f64>,
    /// Mean |baseline on the new bed / baseline − 1|: the bed-to-bed variation of the simulated power.
    #[serde(default)]
    pub mean_abs_bed_change: Option<f64>,
    pub simulations_run: usize,
    pub simulations_cached: usize,
    pub wall_time_s: f64,
}

/// Options of `grist discover`.
#[derive(Clone, Debug)]
pub struct DiscoverOptions {
    /// The power per speed, the weighed charge if measured (one more data point; see [`MassObservation`]),
    /// the power under other conditions (see [`ConditionObservation`]).
    pub measured: Measurements,
    pub measured_source: String,
    /// Candidate effect names (the library by default).
    pub effects: Vec<String>,
    pub jobs: JobOptions,
    /// Threads of the one-off deposition runs.
    pub threads: Option<usize>,
    pub out_dir: PathBuf,
    /// Run the corrected scene (step 6).
    pub run_corrected: bool,
    /// Seed of the corrected run's bed (default: scene seed + 1).
    pub corrected_seed: Option<u64>,
    pub print: bool,
}

fn say(print: bool, s: &str) {
    if print {
        println!("{s}");
    }
}

fn audit(scene: &Scene, o: &DiscoverOptions, bed: &crate::protocol::report::BedFacts, base: &[SimPoint]) -> Audit {
    let f = &scene.file;
    let mut findings = Vec::new();
    let exp_fill = f.experiment.as_ref().and_then(|e| e.fill_fraction);
    let bulk_density = bed.bed_mass_kg / (bed.fill_fraction * bed.drum_volume_m3).max(1e-300);
    let exp_mass = exp_fill.map(|fr| fr * bed.drum_volume_m3 * bulk_density);
    findings.push(format!(
        "bed: {} particles, {:.3} kg, fill height {:.1} mm, fill {:.1} % of {:.1} dm³, packing {:.2}",
        bed.particle_count,
        bed.bed_mass_kg,
        bed.fill_height_m * 1e3,
        bed.fill_fraction * 100.0,
        bed.drum_volume_m3 * 1e3,
        bed.packing_fraction
    ));
    if let (Some(fr), Some(m)) = (exp_fill, exp_mass) {
        let ratio = m / bed.bed_mass_kg;
        findings.push(format!(
            "the experiment fills {:.1} % of the drum: at the simulated bulk density {:.0} kg/m³ that is {:.2} kg, {:.2} × the simulated bed{}",
            fr * 100.0,
            bulk_density,
            m,
            ratio,
            if (ratio - 1.0).abs() > 0.15 { " — the simulated charge does not match the experiment's" } else { "" }
        ));
    }
    let d_mean = 0.5 * (f.particles.diameter_min_m + f.particles.diameter_max_m);
    let (mut blade_ratio, mut gap_ratio) = (None, None);
    if let Some(a) = &f.agitator {
        let h = a.blade_outer_radius_m - a.blade_inner_radius_m;
        let gap = f.drum.trough_radius_m - a.blade_outer_radius_m;
        blade_ratio = Some(d_mean / h);
        gap_ratio = Some(gap / f.particles.diameter_max_m);
        findings.push(format!(
            "particles: mean diameter {:.1} mm = {:.2} × the blade height {:.1} mm; tip gap {:.1} mm = {:.2} × d_max{}",
            d_mean * 1e3,
            d_mean / h,
            h * 1e3,
            gap * 1e3,
            gap / f.particles.diameter_max_m,
            if gap < f.particles.diameter_max_m { " (grains can wedge between blade tips and the trough)" } else { "" }
        ));
    }
    let rel: Vec<f64> = base.iter().map(|p| p.std_err_w / p.power_w.abs().max(1e-12)).collect();
    findings.push(format!(
        "run length: {} rev spin-up + {} rev measured per speed; simulation noise (batch means) {}",
        o.jobs.spinup_revs,
        o.jobs.measure_revs,
        base.iter().zip(&rel).map(|(p, r)| format!("{:.2} rev/s ±{:.1} %", p.rev_per_s, r * 100.0)).collect::<Vec<_>>().join(", ")
    ));
    if o.measured.points.iter().any(|m| m.std_assumed) {
        findings.push("measurement σ not given: assumed 3 % + 0.5 W".to_string());
    }
    if let Some(m) = &o.measured.mass {
        let z = (m.mass_kg - bed.bed_mass_kg) / m.std_kg;
        findings.push(format!(
            "the charge was weighed: {:.3} ± {:.3} kg{}, {:.2} × the simulated bed ({z:.1} σ off){}",
            m.mass_kg,
            m.std_kg,
            if m.std_assumed { " (σ not given: assumed 2 %)" } else { "" },
            m.mass_kg / bed.bed_mass_kg,
            if z.abs() > 2.0 { " — the simulated charge does not match the weighed one" } else { "" }
        ));
    }
    for c in Condition::ALL {
        let at: Vec<String> = o.measured.conditions.iter().filter(|p| p.condition == c).map(|p| format!("{}", p.rev_per_s)).collect();
        if !at.is_empty() {
            findings.push(format!("also measured: {} at {} rev/s", c.describe(), at.join(", ")));
        }
    }
    Audit {
        particles: bed.particle_count,
        bed_mass_kg: bed.bed_mass_kg,
        fill_height_m: bed.fill_height_m,
        fill_fraction: bed.fill_fraction,
        packing_fraction: bed.packing_fraction,
        drum_volume_m3: bed.drum_volume_m3,
        experiment_fill_fraction: exp_fill,
        experiment_fill_mass_kg: exp_mass,
        particle_to_blade_height: blade_ratio,
        tip_gap_to_diameter: gap_ratio,
        spinup_revs: o.jobs.spinup_revs,
        measure_revs: o.jobs.measure_revs,
        rel_sim_noise: rel,
        replicate_rel_noise: 0.0,
        sim_to_meas_noise: Vec::new(),
        noise_caution: None,
        weighed_charge: o.measured.mass,
        findings,
    }
}

/// The caution of [`Audit::noise_caution`]: with σ_sim/σ_meas per speed, `None` while the simulation's noise
/// exceeds the measurement's at fewer than half the speeds; otherwise the message, with the revolutions that
/// would bring every speed's simulation σ down to its measurement σ (σ falls as 1/√revolutions).
pub fn noise_caution(ratio: &[f64], measure_revs: f64) -> Option<String> {
    let over = ratio.iter().filter(|r| **r > 1.0).count();
    if ratio.is_empty() || 2 * over < ratio.len() {
        return None;
    }
    let worst = ratio.iter().cloned().fold(0.0, f64::max);
    Some(format!(
        "the simulation's noise exceeds the measurement's at {over} of {} speeds (up to {worst:.1} ×): a wrong effect can fit within it; \
         measure about {:.0} rev per speed (--measure-revs) to bring every speed down to the measurement's σ",
        ratio.len(),
        (measure_revs * worst * worst).ceil()
    ))
}

fn residuals(measured: &[MeasuredPoint], base: &[SimPoint], sigma: &[f64]) -> Residuals {
    let n = measured.len();
    let rows: Vec<ResidualRow> = measured
        .iter()
        .zip(base)
        .zip(sigma)
        .map(|((m, b), s)| {
            let omega = 2.0 * std::f64::consts::PI * m.rev_per_s;
            ResidualRow {
                rev_per_s: m.rev_per_s,
                measured_w: m.power_w,
                measured_std_w: m.std_w,
                std_assumed: m.std_assumed,
                simulated_w: b.observed_power_w,
                sim_std_err_w: b.std_err_w,
                gap_w: m.power_w - b.observed_power_w,
                rel_error: (b.observed_power_w - m.power_w) / m.power_w,
                z: (m.power_w - b.observed_power_w) / s,
                torque_gap_nm: (m.power_w - b.observed_power_w) / omega,
            }
        })
        .collect();
    let chi2: f64 = rows.iter().map(|r| r.z * r.z).sum();
    let gap: Vec<f64> = rows.iter().map(|r| r.gap_w).collect();
    let f: Vec<f64> = rows.iter().map(|r| r.rev_per_s).collect();
    let sim: Vec<f64> = rows.iter().map(|r| r.simulated_w).collect();
    let omega: Vec<f64> = f.iter().map(|x| 2.0 * std::f64::consts::PI * x).collect();
    let mut trends = Vec::new();
    let mut push = |model: &str, cols: Vec<Vec<f64>>| {
        let k = cols.len();
        let (c, x2) = weighted_lsq(&cols, &gap, sigma);
        let mut coef = c;
        if model == "ratio" {
            coef[0] += 1.0; // measured = (1 + c)·sim
        }
        trends.push(TrendFit { model: model.into(), coefficients: coef, chi2: x2, aicc: stats::aicc(x2, k, n) });
    };
    push("offset", vec![vec![1.0; n]]);
    push("ratio", vec![sim.clone()]);
    push("torque_offset", vec![omega.clone()]);
    push("linear", vec![vec![1.0; n], f.clone()]);
    trends.sort_by(|a, b| a.aicc.total_cmp(&b.aicc));
    // trend of the relative gap with speed
    let rel: Vec<f64> = rows.iter().map(|r| r.gap_w / r.measured_w).collect();
    let rel_sigma: Vec<f64> = rows.iter().zip(sigma).map(|(r, s)| s / r.measured_w.abs().max(1e-12)).collect();
    let (c, _) = weighted_lsq(&[vec![1.0; n], f.clone()], &rel, &rel_sigma);
    let (slope, slope_z) = if n >= 3 {
        // σ of the slope from the normal equations
        let w: Vec<f64> = rel_sigma.iter().map(|s| 1.0 / (s * s)).collect();
        let sw: f64 = w.iter().sum();
        let swx: f64 = w.iter().zip(&f).map(|(w, x)| w * x).sum();
        let swxx: f64 = w.iter().zip(&f).map(|(w, x)| w * x * x).sum();
        let var = sw / (sw * swxx - swx * swx);
        (c[1], c[1] / var.sqrt())
    } else {
        (0.0, 0.0)
    };
    let p = chi2_p_value(chi2, n);
    let sign = if rel.iter().sum::<f64>() > 0.0 { "under" } else { "over" };
    let trend = if slope_z.abs() < 2.0 {
        "roughly constant in relative terms".to_string()
    } else if (slope < 0.0) == (sign == "under") {
        "fading with speed".to_string()
    } else {
        "growing with speed".to_string()
    };
    let reading = format!(
        "the simulation {sign}estimates the measurement by {:.1} % on average; the relative gap is {trend} (slope {:+.3} per rev/s, z = {:+.1}); best trend model: {}",
        100.0 * mean_abs(&rel),
        slope,
        slope_z,
        trends[0].model
    );
    Residuals { rows, chi2, p_value: p, trends, rel_gap_slope_per_rev_s: slope, rel_gap_slope_z: slope_z, reading, conditions: Vec::new() }
}

/// Run the workflow on `scene` (the baseline model) against `o.measured`.
pub fn discover(scene: &Scene, o: &DiscoverOptions) -> Result<Discovery, RunError> {
    let started = Instant::now();
    let library = EffectRegistry::default();
    for name in &o.effects {
        if library.get(name).is_none() {
            return Err(RunError::Other(format!("--effects: unknown effect {name:?}; known: {}", library.names().join(", "))));
        }
    }
    if !scene.file.effects.is_empty() {
        return Err(RunError::Other(format!(
            "{}: the baseline scene already switches effects on ({}); discover starts from the model without them",
            scene.path.display(),
            scene.file.effects.iter().map(|e| e.name.clone()).collect::<Vec<_>>().join(", ")
        )));
    }
    let p = o.print;
    let speeds: Vec<f64> = o.measured.points.iter().map(|m| m.rev_per_s).collect();
    if let Some(c) = o.measured.conditions.iter().find(|c| !speeds.contains(&c.rev_per_s)) {
        return Err(RunError::Other(format!(
            "{}: the {} at {} rev/s is not at a measured speed",
            o.measured_source,
            c.condition.describe(),
            c.rev_per_s
        )));
    }
    let n = speeds.len();
    say(p, &format!("grist discover: scene {} against {} ({} speeds)", scene.file.name, o.measured_source, n));

    // the shared bed, then baseline and probe runs (common random numbers)
    let (_, bed) = ensure_bed(scene, &o.jobs, o.threads)?;
    let mut candidates: Vec<Candidate> = o
        .effects
        .iter()
        .map(|name| {
            let e = library.get(name).expect("checked above");
            Candidate {
                scales_bed_mass: e.scales_bed_mass(),
                vanishes_when_dry: e.vanishes_when_dry(),
                ..Candidate::new(e.name(), e.kind(), e.param(), e.separating_measurement())
            }
        })
        .collect();
    // baseline, its replicate (realization noise), then the probes
    let mut jobs: Vec<Job> = speeds.iter().map(|&s| Job::new(vec![], s)).collect();
    jobs.extend(speeds.iter().map(|&s| Job { replicate: 1, ..Job::new(vec![], s) }));
    for c in &candidates {
        for v in c.probe_values() {
            for &s in &speeds {
                jobs.push(Job::new(vec![EffectSpec { name: c.name.clone(), value: v }], s));
            }
        }
    }
    let cache = o.jobs.cache_dir.as_ref().map_or_else(|| "not cached".to_string(), |d| format!("cached in {}", d.display()));
    say(p, &format!("running {} mixing simulations ({} in parallel, {cache})", jobs.len(), o.jobs.parallel));
    let points = run_jobs(scene, &jobs, &o.jobs)?;
    let cached = points.iter().filter(|x| x.from_cache).count();
    // Realization noise: batch means see only the noise within one run; the replicate shows how much a
    // run's mean moves when the chaotic trajectory is different. Pooled over speeds in relative terms
    // (n degrees of freedom), it floors every run's standard error.
    let replicate = &points[n..2 * n];
    let rel_rep = (points[..n]
        .iter()
        .zip(replicate)
        .map(|(a, b)| ((a.power_w - b.power_w) / (0.5 * (a.power_w + b.power_w)).abs().max(1e-12)).powi(2) / 2.0)
        .sum::<f64>()
        / n as f64)
        .sqrt();
    let floored = |p: &SimPoint| SimPoint { std_err_w: p.std_err_w.max(rel_rep * p.power_w.abs()), ..p.clone() };
    let base_points: Vec<SimPoint> = points[..n].iter().map(floored).collect();
    let base = &base_points[..];
    // a probe's signature: its change of the power from the baseline's, per speed
    let probe = |value: f64, pr: &[SimPoint]| {
        let delta: Vec<f64> = pr.iter().zip(base).map(|(a, b)| a.power_w - b.power_w).collect();
        let dstd: Vec<f64> = pr
            .iter()
            .zip(base)
            .map(|(a, b)| {
                let d: Vec<f64> = a.batch_means_w.iter().zip(&b.batch_means_w).map(|(x, y)| x - y).collect();
                stats::standard_error(&d)
            })
            .collect();
        let run_std = pr.iter().map(|x| floored(x).std_err_w).collect();
        Probe { value, delta_w: delta, delta_std_w: dstd, run_std_w: run_std }
    };
    let mut k = 2 * n;
    for c in candidates.iter_mut() {
        for v in c.probe_values() {
            c.probes.push(probe(v, &points[k..k + n]));
            k += n;
        }
    }

    // step 1: audit
    let mut audit = audit(scene, o, &bed, base);
    audit.replicate_rel_noise = rel_rep;
    audit.findings.push(format!(
        "realization noise: a replicate run (one grain moved by 1 nm) differs from the baseline by {}; pooled ±{:.1} % — the floor of every run's σ",
        points[..n].iter().zip(replicate).map(|(a, b)| format!("{:+.1} %", 100.0 * (b.power_w - a.power_w) / a.power_w)).collect::<Vec<_>>().join(", "),
        100.0 * rel_rep
    ));

    audit.sim_to_meas_noise = o.measured.points.iter().zip(base).map(|(m, b)| b.std_err_w / m.std_w.max(1e-12)).collect();
    audit.noise_caution = noise_caution(&audit.sim_to_meas_noise, o.jobs.measure_revs);
    if let Some(c) = &audit.noise_caution {
        audit.findings.push(c.clone());
    }
    say(p, "\n1. audit");
    for f in &audit.findings {
        say(p, &format!("   - {f}"));
    }

    // step 2: residuals
    let sigma: Vec<f64> = o.measured.points.iter().zip(base).map(|(m, b)| (m.std_w * m.std_w + b.std_err_w * b.std_err_w).sqrt()).collect();
    let mut res = residuals(&o.measured.points, base, &sigma);
    // a condition's point is at one of the measured speeds (checked when the file was read)
    let speed_of = |c: &ConditionPoint| speeds.iter().position(|&s| s == c.rev_per_s).expect("a condition's speed is a measured one");
    res.conditions = o
        .measured
        .conditions
        .iter()
        .map(|c| {
            let b = &base[speed_of(c)];
            ConditionResidual {
                condition: c.condition,
                rev_per_s: c.rev_per_s,
                measured_w: c.power_w,
                measured_std_w: c.std_w,
                std_assumed: c.std_assumed,
                simulated_w: b.power_w,
                rel_error: (b.power_w - c.power_w) / c.power_w,
                z: (c.power_w - b.power_w) / (c.std_w.powi(2) + b.std_err_w.powi(2)).sqrt(),
            }
        })
        .collect();
    say(p, "\n2. residuals (σ = measurement ⊕ simulation noise)");
    say(p, "   rev/s | measured W | simulated W | gap W | rel. error | z | torque gap N·m");
    for r in &res.rows {
        say(
            p,
            &format!(
                "   {:5.2} | {:8.2} ± {:5.2}{} | {:8.2} ± {:5.2} | {:+7.2} | {:+6.1} % | {:+5.1} | {:+.3}",
                r.rev_per_s,
                r.measured_w,
                r.measured_std_w,
                if r.std_assumed { "*" } else { " " },
                r.simulated_w,
                r.sim_std_err_w,
                r.gap_w,
                r.rel_error * 100.0,
                r.z,
                r.torque_gap_nm
            ),
        );
    }
    say(p, &format!("   χ² = {:.2} for {n} speeds, p = {:.3e}", res.chi2, res.p_value));
    say(
        p,
        &format!(
            "   trends (best first): {}",
            res.trends.iter().map(|t| format!("{} AICc {:.1}", t.model, t.aicc)).collect::<Vec<_>>().join(", ")
        ),
    );
    say(p, &format!("   {}", res.reading));
    for r in &res.conditions {
        say(
            p,
            &format!(
                "   {} at {:.2} rev/s: measured {:.2} ± {:.2}{} W, baseline {:.2} W, rel. error {:+.1} %, z = {:+.1}",
                r.condition.describe(),
                r.rev_per_s,
                r.measured_w,
                r.measured_std_w,
                if r.std_assumed { "*" } else { "" },
                r.simulated_w,
                r.rel_error * 100.0,
                r.z
            ),
        );
    }

    // steps 3-5
    let mut pb = Problem {
        omega_rad_per_s: speeds.iter().map(|s| 2.0 * std::f64::consts::PI * s).collect(),
        measured_w: o.measured.points.iter().map(|m| m.power_w).collect(),
        meas_std_w: o.measured.points.iter().map(|m| m.std_w).collect(),
        base_std_w: base.iter().map(|b| b.std_err_w).collect(),
        sigma_w: sigma.clone(),
        baseline_w: base.iter().map(|b| b.power_w).collect(),
        candidates,
        mass: o.measured.mass.map(|m| MassObservation { measured_kg: m.mass_kg, std_kg: m.std_kg, baseline_kg: bed.bed_mass_kg }),
        conditions: o
            .measured
            .conditions
            .iter()
            .map(|c| ConditionObservation { condition: c.condition, speed: speed_of(c), measured_w: c.power_w, meas_std_w: c.std_w })
            .collect(),
        non_additive: Vec::new(),
    };
    if let (Some(m), Some(z)) = (pb.mass, pb.mass_z(&[])) {
        say(
            p,
            &format!(
                "   weighed charge: {:.3} kg against the simulated {:.3} kg, z = {z:+.1} (a data point of every fit below)",
                m.measured_kg, m.baseline_kg
            ),
        );
    }
    say(p, "\n3-4. candidates and signatures (ΔP at the reference value, W; z = ΔP/σ)");
    for (ci, c) in pb.candidates.iter().enumerate() {
        let pred = pb.predict(&[(ci, c.reference)]);
        let sig: Vec<String> =
            (0..n).map(|i| format!("{:+.2} ({:+.1})", pred[i] - pb.baseline_w[i], (pred[i] - pb.baseline_w[i]) / sigma[i])).collect();
        say(p, &format!("   {:<19} {} = {} {}: {}", c.name, c.param_name, c.reference, c.unit, sig.join(" ")));
    }
    let col = collinearity(&pb);
    for c in col.iter().filter(|c| !c.separable) {
        say(
            p,
            &format!(
                "   not separable with these data: {} ~ {} (|cos| = {:.3}); to separate them measure — {}",
                c.a, c.b, c.cosine, c.advice
            ),
        );
    }
    let (mut sims_run, mut sims_cached) = (points.len() - cached, cached);
    // step 5, checked: what the verdict names is probed at its fitted values, refitted where that refutes it
    let (models, verdict, checks) = select_refined(&mut pb, |_, checks| {
        let rjobs: Vec<Job> = checks
            .iter()
            .flat_map(|ch| {
                let effects: Vec<EffectSpec> =
                    ch.effects.iter().zip(&ch.set).map(|(name, &(_, value))| EffectSpec { name: name.clone(), value }).collect();
                speeds.iter().map(move |&s| Job::new(effects.clone(), s))
            })
            .collect();
        let rp = run_jobs(scene, &rjobs, &o.jobs)?;
        sims_cached += rp.iter().filter(|x| x.from_cache).count();
        sims_run += rp.iter().filter(|x| !x.from_cache).count();
        // (a probe's `value` is set by select_refined when it becomes a node)
        Ok::<_, RunError>(rp.chunks(n).map(|pr| probe(f64::NAN, pr)).collect())
    })?;
    if !checks.is_empty() {
        say(p, "\n5. signatures checked at the fitted values (a probe run of each named model; ΔP in W)");
    }
    for ch in &checks {
        let show = |v: &[f64]| v.iter().map(|d| format!("{d:+.2}")).collect::<Vec<_>>().join(" ");
        let values = ch.effects.iter().zip(&ch.set).map(|(e, (_, v))| format!("{e} = {v}")).collect::<Vec<_>>().join(", ");
        let outcome = match (ch.confirmed, ch.set.len()) {
            (true, _) => "confirmed: the interpolation holds",
            (false, 1) => "refuted: the probe becomes a node of the signature, refit",
            (false, _) => "refuted: the effects do not add at these values, the pair is not an answer, refit",
        };
        say(
            p,
            &format!(
                "   round {}: {values}: measured {} against interpolated {}, χ² = {:.1} (p = {:.3}; {:.1} in the fit's σ) — {outcome}",
                ch.round,
                show(&ch.measured_delta_w),
                show(&ch.interpolated_delta_w),
                ch.chi2,
                ch.p_value,
                ch.fit_chi2
            ),
        );
    }
    say(p, "\n5. fits (best AICc first)");
    let mut order: Vec<&ModelScore> = models.iter().collect();
    order.sort_by(|a, b| a.aicc.total_cmp(&b.aicc));
    say(p, "   model | values | χ² | p | AICc | LOSO RMS z | LOSO mean |rel err|");
    for m in order.iter().take(12) {
        let vals = m
            .effects
            .iter()
            .map(|e| format!("{}={:.3}±{:.3}{}", e.param_name, e.value, e.std, if e.at_bound { "(bound)" } else { "" }))
            .collect::<Vec<_>>()
            .join(" ");
        say(
            p,
            &format!(
                "   {:<40} | {} | {:.2} | {:.3} | {:.1} | {:.2} | {:.1} %",
                format!("{}{}{}", m.label, if m.resolved { "" } else { "*" }, if m.additive { "" } else { "†" }),
                vals,
                m.chi2,
                m.p_value,
                m.aicc,
                m.loso_rms_z,
                m.loso_mean_abs_rel_error * 100.0
            ),
        );
    }
    if models.iter().any(|m| !m.resolved) {
        say(p, "   (*: an effect's fitted change is within the noise of its runs — not a candidate answer)");
    }
    if models.iter().any(|m| !m.additive) {
        say(p, "   (†: its joint probe run refuted the sum of its signatures — not a candidate answer)");
    }
    say(p, &format!("\nverdict: {:?} {}", verdict.kind, verdict.models.join(" | ")));
    say(p, &format!("   {}", verdict.reason));
    if let Some(a) = &verdict.advice {
        say(p, &format!("   to separate them: {a}"));
    }
    if let (Some(c), VerdictKind::Named | VerdictKind::Ambiguous | VerdictKind::Partial) = (&audit.noise_caution, &verdict.kind) {
        say(p, &format!("   caution (audit): {c}"));
    }

    // step 6: add the named (or dominant partial) effect and run it with a new seed
    let chosen: Option<&ModelScore> = match verdict.kind {
        VerdictKind::Named | VerdictKind::Partial | VerdictKind::Ambiguous => {
            models.iter().find(|m| Some(&m.label) == verdict.models.first())
        }
        _ => None,
    };
    let corrected_effects: Vec<EffectSpec> = chosen
        .map(|m| m.effects.iter().map(|e| EffectSpec { name: e.name.clone(), value: round_sig(e.value, 4) }).collect())
        .unwrap_or_default();
    std::fs::create_dir_all(&o.out_dir).map_err(|e| RunError::Other(format!("cannot create {}: {e}", o.out_dir.display())))?;
    let mut table = Vec::new();
    let rel_base: Vec<f64> = o.measured.points.iter().zip(base).map(|(m, b)| (b.observed_power_w - m.power_w) / m.power_w).collect();
    let mean_base = mean_abs(&rel_base);
    let mut mean_corr = None;
    let (mut mean_same_bed, mut bed_change) = (None, None);
    let mut corrected_seed = None;
    if !corrected_effects.is_empty() {
        let seed = o.corrected_seed.unwrap_or(scene.file.seed + 1);
        corrected_seed = Some(seed);
        let mut corrected = with_effects(scene, &corrected_effects);
        corrected.file.seed = seed;
        let path = o.out_dir.join("corrected.ron");
        write_scene(&corrected, &path, scene, &verdict)?;
        say(p, &format!("\n6. wrote {} (effects {}; seed {seed})", path.display(), describe_effects(&corrected_effects)));
        if o.run_corrected {
            ensure_bed(&corrected, &o.jobs, o.threads)?;
            // The corrected model at every speed, then the baseline on the same new bed: a new bed alone
            // changes the power (its packing, and a different chaotic trajectory), and the corrected run's
            // error holds that change too.
            let mut cjobs: Vec<Job> = speeds.iter().map(|&s| Job::new(corrected_effects.clone(), s)).collect();
            cjobs.extend(speeds.iter().map(|&s| Job::new(vec![], s)));
            let cp = run_jobs(&with_effects(&corrected, &[]), &cjobs, &o.jobs)?;
            sims_cached += cp.iter().filter(|x| x.from_cache).count();
            sims_run += cp.iter().filter(|x| !x.from_cache).count();
            let (cp, new_bed) = cp.split_at(n);
            // per speed: the new bed's baseline, its change of the baseline, the bed-removed error
            let (mut new_bed_w, mut rel_bed, mut rel_same_bed) = (Vec::new(), Vec::new(), Vec::new());
            // observation effects of the corrected scene apply to its shaft power
            for (((m, b), c), nb) in o.measured.points.iter().zip(base).zip(cp).zip(new_bed) {
                let corr = crate::effects::observed_power_w(&corrected, &library, c.power_w, c.torque_nm);
                let same_bed = b.observed_power_w + (corr - nb.observed_power_w);
                let rel_same = (same_bed - m.power_w) / m.power_w;
                new_bed_w.push(nb.observed_power_w);
                rel_bed.push(nb.observed_power_w / b.observed_power_w - 1.0);
                rel_same_bed.push(rel_same);
                table.push(CorrectedRow {
                    rev_per_s: m.rev_per_s,
                    measured_w: m.power_w,
                    baseline_w: b.observed_power_w,
                    corrected_w: corr,
                    rel_error_baseline: (b.observed_power_w - m.power_w) / m.power_w,
                    rel_error_corrected: (corr - m.power_w) / m.power_w,
                    baseline_new_bed_w: Some(nb.observed_power_w),
                    rel_error_corrected_same_bed: Some(rel_same),
                });
            }
            mean_corr = Some(mean_abs(&table.iter().map(|r| r.rel_error_corrected).collect::<Vec<_>>()));
            mean_same_bed = Some(mean_abs(&rel_same_bed));
            bed_change = Some(mean_abs(&rel_bed));
            say(
                p,
                "   speed | measured | baseline | corrected | rel. error baseline | rel. error corrected | baseline, new bed | corrected, bed change removed",
            );
            for ((r, nb), same_bed) in table.iter().zip(&new_bed_w).zip(&rel_same_bed) {
                say(
                    p,
                    &format!(
                        "   {:5.2} | {:8.2} | {:8.2} | {:9.2} | {:+18.1} % | {:+19.1} % | {:17.2} | {:+27.1} %",
                        r.rev_per_s,
                        r.measured_w,
                        r.baseline_w,
                        r.corrected_w,
                        r.rel_error_baseline * 100.0,
                        r.rel_error_corrected * 100.0,
                        nb,
                        same_bed * 100.0
                    ),
                );
            }
            say(p, &format!("   mean |rel. error|: baseline {:.1} % → corrected {:.1} %", mean_base * 100.0, mean_corr.unwrap() * 100.0));
            say(
                p,
                &format!(
                    "   the new bed alone changes the baseline by {:.1} % (mean |Δ|); with that change removed (baseline + the \
                     correction's change on the new bed) the corrected error is {:.1} %",
                    bed_change.unwrap() * 100.0,
                    mean_same_bed.unwrap() * 100.0
                ),
            );
        }
    } else {
        say(p, &format!("\n6. nothing to add (verdict {:?}); mean |rel. error| of the baseline {:.1} %", verdict.kind, mean_base * 100.0));
    }
    let d = Discovery {
        scene: scene.file.name.clone(),
        measured_source: o.measured_source.clone(),
        audit,
        residuals: res,
        // with the probes of refuted checks among their nodes
        candidates: pb.candidates,
        collinearity: col,
        models,
        verdict,
        checks,
        corrected_effects,
        corrected_seed,
        table,
        mean_abs_rel_error_baseline: mean_base,
        mean_abs_rel_error_corrected: mean_corr,
        mean_abs_rel_error_corrected_same_bed: mean_same_bed,
        mean_abs_bed_change: bed_change,
        simulations_run: sims_run,
        simulations_cached: sims_cached,
        wall_time_s: started.elapsed().as_secs_f64(),
    };
    let json = serde_json::to_string_pretty(&d).map_err(|e| RunError::Other(format!("cannot encode discovery: {e}")))?;
    write_atomic(&o.out_dir.join("discovery.json"), json.as_bytes()).map_err(RunError::Other)?;
    match plot::power_plot(&d, &o.out_dir) {
        Ok(files) => say(p, &format!("wrote {}", files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", "))),
        Err(e) => tracing::warn!("plot not written: {e}"),
    }
    say(
        p,
        &format!(
            "wrote {}/discovery.json ({} simulations run, {} from cache, {:.0} s)",
            o.out_dir.display(),
            d.simulations_run,
            d.simulations_cached,
            d.wall_time_s
        ),
    );
    Ok(d)
}

fn describe_effects(e: &[EffectSpec]) -> String {
    e.iter().map(|x| format!("{} = {}", x.name, x.value)).collect::<Vec<_>>().join(", ")
}

fn write_scene(scene: &Scene, path: &Path, from: &Scene, verdict: &Verdict) -> Result<(), RunError> {
    let body = ron::ser::to_string_pretty(&scene.file, ron::ser::PrettyConfig::default().struct_names(true))
        .map_err(|e| RunError::Other(format!("cannot write scene: {e}")))?;
    let text = format!(
        "// Written by `grist discover`: {} plus the effect(s) the workflow chose ({:?}: {}), with a new seed.\n{body}\n",
        from.path.display(),
        verdict.kind,
        verdict.models.join(" | ")
    );
    write_atomic(path, text.as_bytes()).map_err(RunError::Other)
}

/// Options of `grist twin`.
#[derive(Clone, Debug)]
pub struct TwinOptions {
    pub hide: Vec<EffectSpec>,
    /// Relative σ of the Gaussian measurement noise.
    pub noise_rel: f64,
    pub seed: u64,
    pub speeds: Vec<f64>,
    pub jobs: JobOptions,
    pub threads: Option<usize>,
    pub out_dir: PathBuf,
    /// What else to measure: the charge (the simulated bed's mass times the hidden effects' mass factors,
    /// σ 2 %); the power with the grains dried at every speed (the hidden engine effects that vanish when dry
    /// left out — a run of its own only when that changes the hidden set — observation effects kept); the
    /// shaft power at every speed (the hidden run's power before any observation effect). Their noise is drawn
    /// after the speeds', in that order, so the earlier numbers do not depend on them.
    pub measure: ExtraMeasurements,
}

/// The twin's seeded measurement noise: one stream, drawn in the order the measurements are made.
struct TwinNoise {
    rng: rand_chacha::ChaCha8Rng,
    unit: Normal<f64>,
    rel: f64,
}

impl TwinNoise {
    fn new(seed: u64, rel: f64) -> Self {
        Self { rng: rand_chacha::ChaCha8Rng::seed_from_u64(seed), unit: Normal::new(0.0, 1.0).expect("unit normal"), rel }
    }

    /// `truth` plus a Gaussian draw of σ `sd` (nothing, and no draw, when the noise is off).
    fn add(&mut self, truth: f64, sd: f64) -> f64 {
        truth + if self.rel > 0.0 { sd * self.unit.sample(&mut self.rng) } else { 0.0 }
    }

    /// A power measurement of `truth` \[W\]: (value, σ = rel · |truth|, floored at 0.05 W).
    fn power(&mut self, truth: f64) -> (f64, f64) {
        let sd = (self.rel * truth.abs()).max(0.05);
        (self.add(truth, sd), sd)
    }
}

/// Synthetic measurements: the scene with hidden effects, plus seeded Gaussian noise. Returns what it wrote
/// to `out_dir/measured.csv`: the power per speed (σ = noise_rel · P, floored at 0.05 W), and when asked
/// for the weighed charge (the `bed_mass_kg` row) and the power with dried grains and at the shaft (their
/// rows). The noise is drawn in that order, so each addition leaves the earlier numbers as they were.
pub fn twin(scene: &Scene, o: &TwinOptions) -> Result<Measurements, RunError> {
    let library = EffectRegistry::default();
    let mut probe = with_effects(scene, &o.hide);
    probe.path = scene.path.clone();
    if let Some(e) = probe.validate(&crate::contact_laws::LawRegistry::default()).into_iter().next() {
        return Err(RunError::Other(format!("--hide: {e}")));
    }
    if !(o.noise_rel.is_finite() && o.noise_rel >= 0.0) {
        return Err(RunError::Other(format!("--noise: must be >= 0, got {}", o.noise_rel)));
    }
    let (_, bed) = ensure_bed(scene, &o.jobs, o.threads)?;
    // (every name is known: `probe.validate` above)
    let engine: Vec<EffectSpec> = o.hide.iter().filter(|e| !library.is_observation(&e.name)).cloned().collect();
    let jobs: Vec<Job> = o.speeds.iter().map(|&s| Job::new(engine.clone(), s)).collect();
    // the dried bed: the hidden engine effects without those that vanish when dry
    let dry_engine: Vec<EffectSpec> =
        engine.iter().filter(|e| Condition::Dry.keeps(true, library.get(&e.name).is_some_and(|x| x.vanishes_when_dry()))).cloned().collect();
    // (the same runs when no hidden effect vanishes: `dry_engine` is `engine` filtered)
    let dry_runs_needed = o.measure.dry_grains && dry_engine.len() < engine.len();
    let dry_jobs: Vec<Job> = if dry_runs_needed { o.speeds.iter().map(|&s| Job::new(dry_engine.clone(), s)).collect() } else { Vec::new() };
    let all = run_jobs(scene, &[jobs.clone(), dry_jobs].concat(), &o.jobs)?;
    let (pts, dry_pts) = all.split_at(jobs.len());
    let dry_pts = if !o.measure.dry_grains {
        &[][..]
    } else if dry_runs_needed {
        dry_pts
    } else {
        pts
    };
    let mut noise = TwinNoise::new(o.seed, o.noise_rel);
    let out: Vec<MeasuredPoint> = pts
        .iter()
        .map(|x| {
            let (power_w, std_w) = noise.power(crate::effects::observed_power_w(&probe, &library, x.power_w, x.torque_nm));
            MeasuredPoint { rev_per_s: x.rev_per_s, power_w, std_w, std_assumed: false }
        })
        .collect();
    // the real charge: the simulated bed times what the hidden effects do to its mass
    let true_mass_kg =
        o.hide.iter().filter(|e| library.get(&e.name).is_some_and(|x| x.scales_bed_mass())).fold(bed.bed_mass_kg, |m, e| m * e.value);
    let mass = o.measure.weigh_charge.then(|| {
        let sd = measured::default_mass_std_kg(true_mass_kg);
        MeasuredMass { mass_kg: noise.add(true_mass_kg, sd), std_kg: sd, std_assumed: false }
    });
    let mut conditions = Vec::new();
    for x in dry_pts {
        let (power_w, std_w) = noise.power(crate::effects::observed_power_w(&probe, &library, x.power_w, x.torque_nm));
        conditions.push(ConditionPoint { condition: Condition::Dry, rev_per_s: x.rev_per_s, power_w, std_w, std_assumed: false });
    }
    if o.measure.shaft_torque {
        for x in pts {
            let (power_w, std_w) = noise.power(x.power_w);
            conditions.push(ConditionPoint { condition: Condition::Shaft, rev_per_s: x.rev_per_s, power_w, std_w, std_assumed: false });
        }
    }
    let measured = Measurements { points: out, mass, conditions };
    std::fs::create_dir_all(&o.out_dir).map_err(|e| RunError::Other(format!("cannot create {}: {e}", o.out_dir.display())))?;
    write_atomic(&o.out_dir.join("measured.csv"), measured::to_csv(&measured).as_bytes()).map_err(RunError::Other)?;
    let truth = serde_json::json!({
        "scene": scene.file.name,
        "hidden": o.hide,
        "noise_rel": o.noise_rel,
        "noise_seed": o.seed,
        "spinup_revs": o.jobs.spinup_revs,
        "measure_revs": o.jobs.measure_revs,
        "noise_free_power_w": pts.iter().map(|x| crate::effects::observed_power_w(&probe, &library, x.power_w, x.torque_nm)).collect::<Vec<_>>(),
        "bed_mass_kg": true_mass_kg,
        "charge_weighed": o.measure.weigh_charge,
        "dry_grains_measured": o.measure.dry_grains,
        "shaft_torque_measured": o.measure.shaft_torque,
    });
    write_atomic(&o.out_dir.join("truth.json"), serde_json::to_string_pretty(&truth).expect("json").as_bytes()).map_err(RunError::Other)?;
    Ok(measured)
}

#[cfg(test)]
mod tests {
    use super::noise_caution;

    /// The paper data's σ_sim/σ_meas: 1-rev runs (2.2–4.0 ×) warrant the caution and 16 rev (1 · 4.0²);
    /// 3-rev runs (above 1 at two of five speeds) do not.
    #[test]
    fn noise_caution_when_the_simulation_is_noisier_than_the_measurement_at_half_the_speeds() {
        let one_rev = [2.23, 3.95, 1.77, 1.97, 2.47];
        let c = noise_caution(&one_rev, 1.0).expect("caution");
        assert!(c.contains("5 of 5 speeds") && c.contains("about 16 rev"), "{c}");
        assert_eq!(noise_caution(&[0.80, 0.83, 0.66, 1.07, 1.46], 3.0), None);
        assert!(noise_caution(&[1.5, 1.2, 0.5, 0.4], 2.0).is_some(), "two of four is half");
        assert_eq!(noise_caution(&[], 1.0), None);
    }
}
