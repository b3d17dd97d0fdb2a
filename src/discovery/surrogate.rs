//! The fast analytic tier: a cheap surrogate of power vs speed with the effects' signatures, used to
//! exercise steps 2–5 (residuals, signatures, fit, verdict, and step 5's checks at the fitted values with the
//! surrogate's exact response) over hundreds of noise draws in seconds and report the confusion matrix
//! truth × verdict.
//!
//! Surrogate shaft power (a Coulomb-friction torque plus a collisional term, the two mechanisms of a
//! paddle mixer):
//!
//!   P(ω) = T_f ω + C ω³ + T_cap ω,   reported P_rep = P + c_cu T²   (T = P/ω)
//!   T_f = a f (1 + 8 μ_r)(0.7 + 0.3 μ_w/μ_w0),   C = b f (1 + 2(1 − e)),   T_cap = 0.08 a Bo / (1 + ω/ω_c)
//!
//! with a = 2.436 N·m and b = 0.02566 W s³ (fitted to the drum's baseline, 8.3 W at 0.48 rev/s and
//! 48.7 W at 1.58 rev/s), ω_c = 4 rad/s, f the density factor. So: density scales everything (constant
//! ratio), rolling resistance and wall friction add a torque offset (power ∝ ω), restitution adds to the
//! collisional term (grows as ω³), liquid bridges a torque that fades with speed, drive losses a term in
//! T² (relative gap fading with speed). Rolling resistance and wall friction have the same shape here by
//! construction: the matrix must show them as ambiguous, never as a confident wrong name.
//!
//! With [`ExtraMeasurements::weigh_charge`], every draw also weighs the charge: the drum's simulated bed
//! ([`BED_MASS_KG`]) times the density factor, with σ 2 % and its own noise draw after the powers' (so the
//! power draws are the same); with [`ExtraMeasurements::dry_grains`] and [`ExtraMeasurements::shaft_torque`] it also measures the
//! power at every speed with the liquid bridges gone (T_cap = 0) and before the drive losses (c_cu = 0),
//! drawn after the charge's.

use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::fit::{Candidate, ConditionObservation, MassObservation, Probe, Problem, SignatureCheck, VerdictKind, select_refined};
use super::measured::{Condition, ExtraMeasurements, default_mass_std_kg};
use crate::effects::EffectRegistry;

const A_NM: f64 = 2.436;
const B_WS3: f64 = 0.02566;
const OMEGA_C: f64 = 4.0;

/// The simulated drum bed \[kg\] (3713 grains), the surrogate's baseline charge.
pub const BED_MASS_KG: f64 = 4.105;

/// The paper's five measured speeds \[rev/s\].
pub const SPEEDS: [f64; 5] = [0.48, 0.63, 0.95, 1.27, 1.58];

/// Surrogate reported power at ω with the given effect values (others off).
pub fn power_w(omega: f64, set: &[(&str, f64)]) -> f64 {
    let get = |n: &str, off: f64| set.iter().find(|(k, _)| *k == n).map(|(_, v)| *v).unwrap_or(off);
    let mu_w0 = 40.1f64.to_radians().tan();
    let (mu_r, f, e, bo, mu_w, c) = (
        get("rolling_resistance", 0.0),
        get("density_scale", 1.0),
        get("restitution", 1.0),
        get("capillary_cohesion", 0.0),
        get("wall_friction", mu_w0),
        get("drive_losses", 0.0),
    );
    let t_f = A_NM * f * (1.0 + 8.0 * mu_r) * (0.7 + 0.3 * mu_w / mu_w0);
    let cc = B_WS3 * f * (1.0 + 2.0 * (1.0 - e));
    let t_cap = 0.08 * A_NM * bo / (1.0 + omega / OMEGA_C);
    let p = t_f * omega + cc * omega.powi(3) + t_cap * omega;
    let t = p / omega;
    p + c * t * t
}

/// The surrogate's problem: the library's candidates with analytic "probe runs", the weighed charge and
/// the other conditions' powers if given.
pub fn problem(
    measured_w: Vec<f64>,
    sigma_w: Vec<f64>,
    library: &[&str],
    mass: Option<MassObservation>,
    conditions: Vec<ConditionObservation>,
) -> Problem {
    let reg = EffectRegistry::default();
    let omega: Vec<f64> = SPEEDS.iter().map(|f| 2.0 * std::f64::consts::PI * f).collect();
    let base: Vec<f64> = omega.iter().map(|&w| power_w(w, &[])).collect();
    let candidates = library
        .iter()
        .map(|name| {
            let e = reg.get(name).expect("library effect");
            let mut c = Candidate::new(e.name(), e.kind(), e.param(), e.separating_measurement());
            c.scales_bed_mass = e.scales_bed_mass();
            c.vanishes_when_dry = e.vanishes_when_dry();
            for v in c.probe_values() {
                c.probes.push(analytic_probe(&[(e.name(), v)]));
            }
            c
        })
        .collect();
    let n = SPEEDS.len();
    Problem {
        omega_rad_per_s: omega,
        measured_w,
        meas_std_w: sigma_w.clone(),
        base_std_w: vec![0.0; n],
        sigma_w,
        baseline_w: base,
        candidates,
        mass,
        conditions,
        non_additive: Vec::new(),
    }
}

/// The surrogate's "probe run" of the effects `set` (names and values): their exact change of the power,
/// noiseless. `value` is the first effect's (the node a single effect's probe becomes).
fn analytic_probe(set: &[(&str, f64)]) -> Probe {
    let omega = SPEEDS.map(|f| 2.0 * std::f64::consts::PI * f);
    let delta_w = omega.iter().map(|&w| power_w(w, set) - power_w(w, &[])).collect();
    Probe { value: set[0].1, delta_w, delta_std_w: vec![0.0; SPEEDS.len()], run_std_w: vec![0.0; SPEEDS.len()] }
}

/// The effects of `set` that act under `condition` (the surrogate's dried bed and shaft power).
fn acting_under<'a>(set: &[(&'a str, f64)], condition: Condition) -> Vec<(&'a str, f64)> {
    let reg = EffectRegistry::default();
    set.iter()
        .copied()
        .filter(|(name, _)| {
            let e = reg.get(name).expect("library effect");
            condition.keeps(e.kind() == crate::effects::EffectKind::Engine, e.vanishes_when_dry())
        })
        .collect()
}

/// How the verdict of one draw relates to the truth.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    NoDiscrepancy,
    /// Named, and the named model contains the hidden effect.
    NamedRight,
    NamedWrong,
    /// Ambiguous, one of the two contains the hidden effect.
    AmbiguousRight,
    AmbiguousWrong,
    PartialRight,
    PartialWrong,
    None,
}

/// One row of the confusion matrix.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ConfusionRow {
    /// Hidden effect (`none` for the null) and its value.
    pub truth: String,
    pub value: f64,
    pub draws: usize,
    /// Counts in [`Outcome`] order.
    pub counts: Vec<(Outcome, usize)>,
    /// Of the `NamedRight` draws, the fraction whose value is within 25 % of the truth (relative to
    /// |truth − off|).
    pub value_within_25pct: f64,
}

impl ConfusionRow {
    pub fn count(&self, o: Outcome) -> usize {
        self.counts.iter().find(|(k, _)| *k == o).map(|(_, n)| *n).unwrap_or(0)
    }
}

/// The hidden values of the analytic tier: each makes a clear gap (≥ ~25 % somewhere).
pub const TRUTHS: [(&str, f64); 7] = [
    ("none", 0.0),
    ("rolling_resistance", 0.06),
    ("density_scale", 1.6),
    ("restitution", 0.5),
    ("capillary_cohesion", 8.0),
    ("wall_friction", 0.3),
    ("drive_losses", 1.0),
];

/// Run `draws` noise draws per truth (relative measurement noise `noise_rel`, seeded) against `library`;
/// with `remove_truth`, each truth's own effect is taken out of the library (the negative control: any
/// `named` verdict is then a confident wrong name); `extra`: what each draw measures beside the powers.
pub fn confusion(draws: usize, noise_rel: f64, seed: u64, library: &[&str], remove_truth: bool, extra: ExtraMeasurements) -> Vec<ConfusionRow> {
    let reg = EffectRegistry::default();
    TRUTHS
        .iter()
        .enumerate()
        .map(|(t, &(truth, value))| {
            let omega: Vec<f64> = SPEEDS.iter().map(|f| 2.0 * std::f64::consts::PI * f).collect();
            let set: Vec<(&str, f64)> = if truth == "none" { vec![] } else { vec![(truth, value)] };
            let clean: Vec<f64> = omega.iter().map(|&w| power_w(w, &set)).collect();
            let results: Vec<(Outcome, Option<f64>)> = (0..draws)
                .into_par_iter()
                .map(|d| {
                    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ ((t as u64) << 32) ^ d as u64);
                    let n01 = Normal::new(0.0, 1.0).expect("unit normal");
                    let sigma: Vec<f64> = clean.iter().map(|p| noise_rel * p + 0.05).collect();
                    let meas: Vec<f64> = clean.iter().zip(&sigma).map(|(p, s)| p + s * n01.sample(&mut rng)).collect();
                    let lib: Vec<&str> = library.iter().copied().filter(|n| !(remove_truth && *n == truth)).collect();
                    let mass = extra.weigh_charge.then(|| {
                        let scales = reg.get(truth).is_some_and(|e| e.scales_bed_mass());
                        let true_kg = BED_MASS_KG * if scales { value } else { 1.0 };
                        let sd = default_mass_std_kg(true_kg);
                        MassObservation { measured_kg: true_kg + sd * n01.sample(&mut rng), std_kg: sd, baseline_kg: BED_MASS_KG }
                    });
                    let mut conditions = Vec::new();
                    for (on, condition) in [(extra.dry_grains, Condition::Dry), (extra.shaft_torque, Condition::Shaft)] {
                        if !on {
                            continue;
                        }
                        let acting = acting_under(&set, condition);
                        for (speed, &w) in omega.iter().enumerate() {
                            let clean = power_w(w, &acting);
                            let sd = noise_rel * clean + 0.05;
                            conditions.push(ConditionObservation {
                                condition,
                                speed,
                                measured_w: clean + sd * n01.sample(&mut rng),
                                meas_std_w: sd,
                            });
                        }
                    }
                    let mut pb = problem(meas, sigma, &lib, mass, conditions);
                    let probe_at = |pb: &Problem, checks: &[SignatureCheck]| {
                        let probes = checks.iter().map(|ch| {
                            let set: Vec<(&str, f64)> = ch.set.iter().map(|&(c, v)| (pb.candidates[c].name.as_str(), v)).collect();
                            analytic_probe(&set)
                        });
                        Ok::<_, std::convert::Infallible>(probes.collect())
                    };
                    let Ok((models, v, _)) = select_refined(&mut pb, probe_at);
                    let has = |label: &str| truth != "none" && label.split('+').any(|x| x == truth);
                    let first = v.models.first().map(|s| s.as_str()).unwrap_or("");
                    let outcome = match v.kind {
                        VerdictKind::NoDiscrepancy => Outcome::NoDiscrepancy,
                        VerdictKind::Named if has(first) => Outcome::NamedRight,
                        VerdictKind::Named => {
                            tracing::debug!(truth, named = first, "surrogate draw named the wrong effect");
                            Outcome::NamedWrong
                        }
                        VerdictKind::Ambiguous if v.models.iter().any(|m| has(m)) => Outcome::AmbiguousRight,
                        VerdictKind::Ambiguous => Outcome::AmbiguousWrong,
                        VerdictKind::Partial if has(first) => Outcome::PartialRight,
                        VerdictKind::Partial => Outcome::PartialWrong,
                        VerdictKind::None => Outcome::None,
                    };
                    let fitted = (outcome == Outcome::NamedRight)
                        .then(|| {
                            models
                                .iter()
                                .find(|m| m.label == first)
                                .and_then(|m| m.effects.iter().find(|e| e.name == truth))
                                .map(|e| e.value)
                        })
                        .flatten();
                    (outcome, fitted)
                })
                .collect();
            let all = [
                Outcome::NoDiscrepancy,
                Outcome::NamedRight,
                Outcome::NamedWrong,
                Outcome::AmbiguousRight,
                Outcome::AmbiguousWrong,
                Outcome::PartialRight,
                Outcome::PartialWrong,
                Outcome::None,
            ];
            let counts = all.iter().map(|&o| (o, results.iter().filter(|r| r.0 == o).count())).collect();
            let off = reg.get(truth).map(|e| e.param().off).unwrap_or(0.0);
            let named: Vec<f64> = results.iter().filter_map(|r| r.1).collect();
            let within = named.iter().filter(|v| (*v - value).abs() <= 0.25 * (value - off).abs()).count();
            ConfusionRow {
                truth: truth.to_string(),
                value,
                draws,
                counts,
                value_within_25pct: if named.is_empty() { 0.0 } else { within as f64 / named.len() as f64 },
            }
        })
        .collect()
}

/// The matrix as a printable table.
pub fn format_confusion(rows: &[ConfusionRow]) -> String {
    let mut s = String::from(
        "truth (value)              | no_disc | named ok | named WRONG | ambig ok | ambig wrong | partial ok | partial wrong | none | value ±25 %\n",
    );
    for r in rows {
        s += &format!(
            "{:<26} | {:7} | {:8} | {:11} | {:8} | {:11} | {:10} | {:13} | {:4} | {:5.0} %\n",
            format!("{} ({})", r.truth, r.value),
            r.count(Outcome::NoDiscrepancy),
            r.count(Outcome::NamedRight),
            r.count(Outcome::NamedWrong),
            r.count(Outcome::AmbiguousRight),
            r.count(Outcome::AmbiguousWrong),
            r.count(Outcome::PartialRight),
            r.count(Outcome::PartialWrong),
            r.count(Outcome::None),
            100.0 * r.value_within_25pct
        );
    }
    s
}
