//! Steps 4–5 of the workflow: effect signatures as interpolated response curves, bounded fits of every
//! single candidate and every pair, scores (χ², AICc, leave-one-speed-out), and the verdict.
//!
//! No simulation runs inside a fit: each engine effect's response ΔP_i(θ) at speed i is a monotone cubic
//! through the baseline (θ_off, 0) and three probe runs: θ_off + (θ_ref − θ_off)/3, θ_ref and θ_far, the end
//! of the physical range away from θ_off — so every value in the range is interpolated, never extrapolated.
//! Effects in a pair add (ΔP_a + ΔP_b). Observation effects are applied last, to the predicted shaft power.
//! After the verdict, [`select_refined`] checks the named models with a probe at their fitted values (a
//! bounded number of runs, through a closure): a refuted single effect gains a node, a refuted pair (its
//! effects interact) is never the answer.

use serde::{Deserialize, Serialize};

use super::measured::Condition;
use super::stats::{aicc, chi2_p_value, cosine, golden_min};
use crate::effects::{EffectKind, EffectParam};

/// A candidate effect with its measured signature.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Candidate {
    pub name: String,
    pub kind: EffectKindTag,
    pub param_name: String,
    pub unit: String,
    pub min: f64,
    pub max: f64,
    pub off: f64,
    pub reference: f64,
    /// Probe values and the power change they caused per speed \[W\] (engine effects; empty otherwise).
    pub probes: Vec<Probe>,
    pub separating_measurement: String,
    /// The effect multiplies the bed's mass by its value (`density_scale`), which a weighed charge tests.
    #[serde(default)]
    pub scales_bed_mass: bool,
    /// The effect is gone when the grains are dried (liquid bridges), which a dried-bed power tests.
    #[serde(default)]
    pub vanishes_when_dry: bool,
}

/// Serializable [`EffectKind`].
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum EffectKindTag {
    Engine,
    Observation,
}

impl From<EffectKind> for EffectKindTag {
    fn from(k: EffectKind) -> Self {
        match k {
            EffectKind::Engine => EffectKindTag::Engine,
            EffectKind::Observation => EffectKindTag::Observation,
        }
    }
}

/// Interpolation nodes of a signature at most: θ_off, the three probes of step 4 and the probes of refuted
/// checks (at most one per candidate and round, [`REFINE_ROUNDS`] rounds), with one to spare.
pub const MAX_NODES: usize = 8;

/// One probe run of an engine effect.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Probe {
    pub value: f64,
    /// P(θ) − P(θ_off) per speed \[W\].
    pub delta_w: Vec<f64>,
    /// Standard error of that difference (paired batch means) \[W\].
    pub delta_std_w: Vec<f64>,
    /// Standard error of the probe run's own mean power \[W\] (its noise enters the prediction).
    #[serde(default)]
    pub run_std_w: Vec<f64>,
}

impl Candidate {
    /// The library entry's parameter, with no signature yet.
    pub fn new(name: &str, kind: EffectKind, p: EffectParam, separating: &str) -> Self {
        Self {
            name: name.to_string(),
            kind: kind.into(),
            param_name: p.name.to_string(),
            unit: p.unit.to_string(),
            min: p.min,
            max: p.max,
            off: p.off,
            reference: p.reference,
            probes: Vec::new(),
            separating_measurement: separating.to_string(),
            scales_bed_mass: false,
            vanishes_when_dry: false,
        }
    }

    /// The far probe value: the end of the range away from θ_off.
    pub fn far(&self) -> f64 {
        if (self.max - self.off).abs() >= (self.off - self.min).abs() { self.max } else { self.min }
    }

    /// The values the workflow probes with DEM runs.
    pub fn probe_values(&self) -> Vec<f64> {
        match self.kind {
            EffectKindTag::Engine => vec![self.off + (self.reference - self.off) / 3.0, self.reference, self.far()],
            EffectKindTag::Observation => Vec::new(),
        }
    }

    /// The distance from θ to the nearest interpolation node (θ_off or a probe).
    pub fn distance_to_nearest_node(&self, theta: f64) -> f64 {
        self.probes.iter().map(|p| p.value).chain([self.off]).map(|x| (x - theta).abs()).fold(f64::INFINITY, f64::min)
    }

    /// ΔP at speed i for value θ ([`Signature::delta_w`]; builds the signature: a fit uses [`Prepared`]).
    pub fn delta_w(&self, i: usize, theta: f64) -> f64 {
        Signature::of(self).delta_w(i, theta)
    }

    /// Whether `theta` sits on a bound of the range (within 1 % of its width).
    pub fn at_bound(&self, theta: f64) -> bool {
        let w = self.max - self.min;
        theta <= self.min + 0.01 * w || theta >= self.max - 0.01 * w
    }

    /// Whether the effect acts on a measurement under `condition` (None: the moist bed's electrical power).
    fn acts_under(&self, condition: Option<Condition>) -> bool {
        condition.is_none_or(|c| c.keeps(self.kind == EffectKindTag::Engine, self.vanishes_when_dry))
    }
}

/// A candidate's signature ready to evaluate: its interpolation nodes sorted by θ and, per speed, the
/// power change, the Hermite slope and the probe noise at each node. Built once per fit ([`Prepared`])
/// instead of at each of the fit's ~10⁵ evaluations (which sorted the nodes and recomputed the slopes
/// every time: 80 % of the analytic tier's time); the arithmetic is the same, so are the bits.
#[derive(Clone, Debug)]
pub struct Signature {
    /// Nodes: θ_off and the probes, ascending (at most [`MAX_NODES`]).
    x: [f64; MAX_NODES],
    m: usize,
    /// Per speed: ΔP \[W\], the monotone cubic's slope \[W per unit θ\] and the probe runs' σ \[W\] at each node
    /// (0 and 0 σ at θ_off).
    y: Vec<[f64; MAX_NODES]>,
    slope: Vec<[f64; MAX_NODES]>,
    noise: Vec<[f64; MAX_NODES]>,
}

impl Signature {
    /// The signature of `cand` (no nodes but θ_off: zero everywhere).
    pub fn of(cand: &Candidate) -> Self {
        // nodes (θ, probe index or −1 for θ_off), by insertion sort
        let mut nodes = [(0.0, -1i8); MAX_NODES];
        nodes[0] = (cand.off, -1);
        let mut m = 1;
        for (k, p) in cand.probes.iter().take(MAX_NODES - 1).enumerate() {
            let mut j = m;
            while j > 0 && nodes[j - 1].0 > p.value {
                nodes[j] = nodes[j - 1];
                j -= 1;
            }
            nodes[j] = (p.value, k as i8);
            m += 1;
        }
        let mut x = [0.0; MAX_NODES];
        for k in 0..m {
            x[k] = nodes[k].0;
        }
        let speeds = cand.probes.iter().map(|p| p.delta_w.len()).max().unwrap_or(0);
        let (mut y, mut slope, mut noise) =
            (vec![[0.0; MAX_NODES]; speeds], vec![[0.0; MAX_NODES]; speeds], vec![[0.0; MAX_NODES]; speeds]);
        for i in 0..speeds {
            for k in 0..m {
                if nodes[k].1 >= 0 {
                    let p = &cand.probes[nodes[k].1 as usize];
                    y[i][k] = p.delta_w[i];
                    noise[i][k] = p.run_std_w.get(i).copied().unwrap_or(0.0);
                }
            }
            if m >= 2 {
                slope[i] = Self::slopes(&x, &y[i], m);
            }
        }
        Self { x, m, y, slope, noise }
    }

    /// Fritsch–Carlson slopes at the m ≥ 2 nodes: one-sided at the ends, zero at a local extremum, the
    /// weighted harmonic mean of the two secants elsewhere.
    fn slopes(x: &[f64; MAX_NODES], y: &[f64; MAX_NODES], m: usize) -> [f64; MAX_NODES] {
        let mut d = [0.0; MAX_NODES - 1];
        for k in 0..m - 1 {
            d[k] = (y[k + 1] - y[k]) / (x[k + 1] - x[k]);
        }
        let mut s = [0.0; MAX_NODES];
        for (k, sk) in s.iter_mut().enumerate().take(m) {
            *sk = if k == 0 {
                d[0]
            } else if k == m - 1 {
                d[m - 2]
            } else if d[k - 1] * d[k] <= 0.0 {
                0.0
            } else {
                let (h0, h1) = (x[k] - x[k - 1], x[k + 1] - x[k]);
                let (w1, w2) = (2.0 * h1 + h0, h1 + 2.0 * h0);
                (w1 + w2) / (w1 / d[k - 1] + w2 / d[k])
            };
        }
        s
    }

    /// The segment of the nodes holding θ (clamped to the ends) and θ's position in it, t ∈ [0, 1].
    fn segment(&self, theta: f64) -> (usize, f64) {
        let x = &self.x[..self.m];
        let last = x.len() - 2;
        let k = (0..=last).find(|&k| theta <= x[k + 1]).unwrap_or(last);
        let t = ((theta - x[k]) / (x[k + 1] - x[k])).clamp(0.0, 1.0);
        (k, t)
    }

    /// ΔP at speed i for value θ: monotone piecewise-cubic (Fritsch–Carlson) interpolation through
    /// (θ_off, 0) and the probes, so a response that saturates quickly (rolling resistance) is followed
    /// without the overshoot of a polynomial.
    pub fn delta_w(&self, i: usize, theta: f64) -> f64 {
        if self.m < 2 {
            return 0.0;
        }
        let (y, s) = (&self.y[i], &self.slope[i]);
        let (k, t) = self.segment(theta);
        let h = self.x[k + 1] - self.x[k];
        let (t2, t3) = (t * t, t * t * t);
        (2.0 * t3 - 3.0 * t2 + 1.0) * y[k] + (t3 - 2.0 * t2 + t) * h * s[k] + (-2.0 * t3 + 3.0 * t2) * y[k + 1] + (t3 - t2) * h * s[k + 1]
    }

    /// Noise of the probe runs at θ, speed i: linear interpolation of their σ between the nodes around θ
    /// (0 at θ_off, where the prediction is the baseline itself).
    pub fn probe_noise(&self, i: usize, theta: f64) -> f64 {
        if self.m < 2 {
            return 0.0;
        }
        // a speed the probes hold no σ for has none (as a probe's missing `run_std_w` entry)
        let Some(n) = self.noise.get(i) else { return 0.0 };
        let (k, t) = self.segment(theta);
        (1.0 - t) * n[k] + t * n[k + 1]
    }
}

/// d²/var; for a noise-free difference (var = 0), infinite unless d is exactly 0.
fn z2_or_exact(d: f64, var: f64) -> f64 {
    if var > 0.0 {
        d * d / var
    } else if d != 0.0 {
        f64::INFINITY
    } else {
        0.0
    }
}

/// The weighed charge against the simulated bed: one more data point, which only effects that change the
/// bed's mass can move. A density deficit and rolling resistance change the power alike at every speed
/// (step 4 finds their signatures collinear); the charge's mass tells them apart.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct MassObservation {
    pub measured_kg: f64,
    pub std_kg: f64,
    /// The simulated (baseline) bed \[kg\].
    pub baseline_kg: f64,
}

/// Power measured under another condition at speed `speed` (an index of the measured speeds): one more data
/// point, predicted from the same baseline run and signatures with the effects the condition switches off
/// left out ([`Candidate::acts_under`]). Its residual shares the baseline run's noise with the speed's
/// power residual; the χ² treats the two as independent (an approximation: it counts that shared noise
/// twice when both residuals point the same way).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct ConditionObservation {
    pub condition: Condition,
    pub speed: usize,
    pub measured_w: f64,
    pub meas_std_w: f64,
}

/// The fitting problem: measured data, baseline prediction, candidates.
#[derive(Clone, Debug)]
pub struct Problem {
    pub omega_rad_per_s: Vec<f64>,
    pub measured_w: Vec<f64>,
    /// σ of the measurement per speed \[W\].
    pub meas_std_w: Vec<f64>,
    /// Standard error of the baseline run's mean power per speed \[W\].
    pub base_std_w: Vec<f64>,
    /// Baseline σ per speed: measurement and baseline simulation noise in quadrature \[W\] (z-scores,
    /// signature weights). A model's own σ adds its probe runs' noise ([`Problem::variance`]).
    pub sigma_w: Vec<f64>,
    /// Baseline simulated shaft power \[W\].
    pub baseline_w: Vec<f64>,
    pub candidates: Vec<Candidate>,
    /// The weighed charge, if measured.
    pub mass: Option<MassObservation>,
    /// Power measured under other conditions (dried grains, shaft torque).
    pub conditions: Vec<ConditionObservation>,
    /// Pairs (labels `a+b`) whose joint probe run refuted the sum of their signatures (step 5's checks):
    /// never the answer.
    pub non_additive: Vec<String>,
}

impl Problem {
    /// Number of speeds.
    pub fn n(&self) -> usize {
        self.measured_w.len()
    }

    /// Number of data points: the speeds, the weighed charge if measured, the other conditions' powers.
    pub fn data_points(&self) -> usize {
        self.n() + usize::from(self.mass.is_some()) + self.conditions.len()
    }

    /// The bed mass the set predicts \[kg\] (None without a weighed charge).
    pub fn predict_mass_kg(&self, set: &[(usize, f64)]) -> Option<f64> {
        let m = self.mass?;
        Some(set.iter().filter(|&&(c, _)| self.candidates[c].scales_bed_mass).fold(m.baseline_kg, |acc, &(_, v)| acc * v))
    }

    /// z-score of the weighed charge against the set's bed (None without one).
    pub fn mass_z(&self, set: &[(usize, f64)]) -> Option<f64> {
        let m = self.mass?;
        Some((m.measured_kg - self.predict_mass_kg(set)?) / m.std_kg)
    }

    /// A prediction's σ-weighted change of every data point from the baseline's: the speeds' powers, the
    /// bed mass when the charge was weighed, the other conditions' powers (a signature in step 4, a
    /// correction's shape in the verdict).
    fn weighted_change(&self, power_w: &[f64], mass_kg: Option<f64>, condition_w: &[f64]) -> Vec<f64> {
        let mut d: Vec<f64> = (0..self.n()).map(|i| (power_w[i] - self.baseline_w[i]) / self.sigma_w[i]).collect();
        if let (Some(m), Some(pred)) = (self.mass, mass_kg) {
            d.push((pred - m.baseline_kg) / m.std_kg);
        }
        for (o, pred) in self.conditions.iter().zip(condition_w) {
            d.push((pred - self.baseline_w[o.speed]) / self.condition_sigma_w(o));
        }
        d
    }

    /// Baseline σ of a condition's power: its measurement and the baseline run's noise in quadrature.
    fn condition_sigma_w(&self, o: &ConditionObservation) -> f64 {
        (o.meas_std_w.powi(2) + self.base_std_w[o.speed].powi(2)).sqrt()
    }

    /// This problem with its candidates' signatures built, for evaluating many models ([`Prepared`]).
    pub fn prepared(&self) -> Prepared<'_> {
        Prepared { pb: self, sig: self.candidates.iter().map(Signature::of).collect() }
    }

    /// Predicted (shaft, reported) power at speed i with the given (candidate index, value) set.
    pub fn predict_at(&self, set: &[(usize, f64)], i: usize) -> (f64, f64) {
        self.prepared().predict_at(set, i)
    }

    /// The set's predicted power under each of the other conditions, in [`Problem::conditions`] order.
    pub fn predict_conditions(&self, set: &[(usize, f64)]) -> Vec<f64> {
        self.prepared().predict_conditions(set)
    }

    /// Predicted reported power per speed with the given (candidate index, value) set.
    pub fn predict(&self, set: &[(usize, f64)]) -> Vec<f64> {
        self.prepared().predict(set)
    }

    /// χ² of the set's prediction over the speeds in `mask` ([`Prepared::chi2_of`]).
    pub fn chi2_of(&self, set: &[(usize, f64)], mask: &[bool]) -> f64 {
        self.prepared().chi2_of(set, mask)
    }

    /// Whether candidate c's signature at θ is resolved ([`Prepared::signature_resolved`]).
    pub fn signature_resolved(&self, c: usize, theta: f64) -> bool {
        self.prepared().signature_resolved(c, theta)
    }
}

/// A [`Problem`] with its candidates' [`Signature`]s built: what a fit evaluates, ~10⁵ times per model.
/// Built from the problem as it is, so a probe added since (step 5's checks) needs a new one.
pub struct Prepared<'a> {
    pb: &'a Problem,
    sig: Vec<Signature>,
}

impl std::ops::Deref for Prepared<'_> {
    type Target = Problem;
    fn deref(&self) -> &Problem {
        self.pb
    }
}

impl Prepared<'_> {
    /// Predicted (shaft, reported) power at speed i with the given (candidate index, value) set.
    #[inline]
    pub fn predict_at(&self, set: &[(usize, f64)], i: usize) -> (f64, f64) {
        self.predict_under(set, i, None)
    }

    /// Predicted (shaft, reported) power at speed i under `condition` (None: the moist bed's electrical
    /// power), with only the effects that act under it.
    #[inline]
    fn predict_under(&self, set: &[(usize, f64)], i: usize, condition: Option<Condition>) -> (f64, f64) {
        let mut p = self.baseline_w[i];
        for &(c, v) in set {
            let cand = &self.candidates[c];
            if cand.kind == EffectKindTag::Engine && cand.acts_under(condition) {
                p += self.sig[c].delta_w(i, v);
            }
        }
        let shaft = p;
        for &(c, v) in set {
            let cand = &self.candidates[c];
            if cand.kind == EffectKindTag::Observation && cand.acts_under(condition) {
                let torque = p / self.omega_rad_per_s[i];
                p = observe(&cand.name, v, p, torque.abs());
            }
        }
        (shaft, p)
    }

    /// The set's predicted power under each of the other conditions, in [`Problem::conditions`] order.
    pub fn predict_conditions(&self, set: &[(usize, f64)]) -> Vec<f64> {
        self.conditions.iter().map(|o| self.predict_under(set, o.speed, Some(o.condition)).1).collect()
    }

    /// Predicted reported power per speed with the given (candidate index, value) set.
    pub fn predict(&self, set: &[(usize, f64)]) -> Vec<f64> {
        (0..self.n()).map(|i| self.predict_at(set, i).1).collect()
    }

    /// Variance of (measured − predicted) at speed i for the set: the measurement, the baseline run's
    /// noise, and for each engine effect the noise of its probe runs interpolated linearly in θ (0 at θ_off).
    /// Linear in σ, not in σ², so the variance does not dip between probes (which would pull fits onto
    /// the probe values); observation effects scale the simulation part by dP_rep/dP.
    pub fn variance(&self, set: &[(usize, f64)], pred_shaft_w: f64, i: usize) -> f64 {
        let sb = self.base_std_w[i];
        let mut sim = sb * sb;
        for &(c, th) in set {
            if self.candidates[c].kind == EffectKindTag::Engine {
                let s = self.sig[c].probe_noise(i, th);
                sim += s * s;
            }
        }
        for &(c, th) in set {
            if self.candidates[c].kind == EffectKindTag::Observation {
                // P_rep = P + c (P/ω)²: dP_rep/dP = 1 + 2 c P/ω²
                let w = self.omega_rad_per_s[i];
                sim *= (1.0 + 2.0 * th * pred_shaft_w / (w * w)).powi(2);
            }
        }
        self.meas_std_w[i].powi(2) + sim
    }

    /// χ² of the set's prediction over the speeds in `mask`, plus the weighed charge's term when measured
    /// and every other-condition power (neither is left out with its speed: they are not the speed's power).
    pub fn chi2_of(&self, set: &[(usize, f64)], mask: &[bool]) -> f64 {
        let speeds: f64 = (0..self.n())
            .map(|i| {
                if self.conditions.iter().any(|o| o.speed == i) {
                    return self.block_chi2(set, i, mask[i]);
                }
                if !mask[i] {
                    return 0.0;
                }
                let (shaft, pred) = self.predict_at(set, i);
                (self.measured_w[i] - pred).powi(2) / self.variance(set, shaft, i)
            })
            .sum();
        speeds + self.mass_z(set).map_or(0.0, |z| z * z)
    }

    /// χ² of the data points at speed i — its power (when `with_power`) and its other-condition powers —
    /// with their covariance: each measurement's own σ², and the simulation noise they share (the baseline
    /// run's, and the probe runs' of every engine effect acting on both points, scaled by each point's
    /// observation factor) — for a lone power, the same as [`Prepared::variance`] (which that case uses, for the
    /// same bits as before the conditions). Counted as independent, one run's deviation would weigh once per point.
    fn block_chi2(&self, set: &[(usize, f64)], i: usize, with_power: bool) -> f64 {
        const MAX: usize = 1 + Condition::ALL.len();
        // per point: condition (None: the power), residual, measurement σ, observation factor
        let mut pts: [(Option<Condition>, f64, f64, f64); MAX] = [(None, 0.0, 0.0, 1.0); MAX];
        let mut m = 0;
        let mut push = |condition: Option<Condition>, measured_w: f64, std_w: f64| {
            let (shaft, pred) = self.predict_under(set, i, condition);
            let w = self.omega_rad_per_s[i];
            let g = set
                .iter()
                .filter(|&&(c, _)| self.candidates[c].kind == EffectKindTag::Observation && self.candidates[c].acts_under(condition))
                .fold(1.0, |g, &(_, th)| g * (1.0 + 2.0 * th * shaft / (w * w)));
            pts[m] = (condition, measured_w - pred, std_w, g);
            m += 1;
        };
        if with_power {
            push(None, self.measured_w[i], self.meas_std_w[i]);
        }
        for o in self.conditions.iter().filter(|o| o.speed == i) {
            push(Some(o.condition), o.measured_w, o.meas_std_w);
        }
        let mut cov = [[0.0; MAX]; MAX];
        for a in 0..m {
            for b in 0..=a {
                let (ca, cb) = (pts[a].0, pts[b].0);
                let mut shared = self.base_std_w[i].powi(2);
                for &(c, th) in set {
                    let cand = &self.candidates[c];
                    if cand.kind == EffectKindTag::Engine && cand.acts_under(ca) && cand.acts_under(cb) {
                        shared += self.sig[c].probe_noise(i, th).powi(2);
                    }
                }
                cov[a][b] = pts[a].3 * pts[b].3 * shared + if a == b { pts[a].2.powi(2) } else { 0.0 };
                cov[b][a] = cov[a][b];
            }
        }
        let mut r = [0.0; MAX];
        for (k, p) in pts[..m].iter().enumerate() {
            r[k] = p.1;
        }
        quadratic_form_inverse(&cov, &r, m)
    }

    /// Whether candidate c's signature at θ is resolved: its predicted change over the speeds is significant
    /// (p < 0.05, χ² with one degree of freedom per speed) against the noise of that change — its probe runs'
    /// and the baseline run's. An effect whose change is within that noise can lower χ² only through the σ
    /// its probe noise adds to the points it acts on, which says nothing about the effect; such a model is not
    /// a candidate answer as the second effect of a pair ([`decide`]). Observation effects (no runs) and
    /// noise-free signatures are resolved when they change anything.
    pub fn signature_resolved(&self, c: usize, theta: f64) -> bool {
        let cand = &self.candidates[c];
        if cand.kind != EffectKindTag::Engine {
            return true;
        }
        let sig = &self.sig[c];
        let z2: f64 =
            (0..self.n()).map(|i| z2_or_exact(sig.delta_w(i, theta), sig.probe_noise(i, theta).powi(2) + self.base_std_w[i].powi(2))).sum();
        z2.is_infinite() || chi2_p_value(z2, self.n()) < P_CONSISTENT
    }

    /// z-score of the set's prediction at speed i.
    pub fn z(&self, set: &[(usize, f64)], i: usize) -> f64 {
        let (shaft, pred) = self.predict_at(set, i);
        (self.measured_w[i] - pred) / self.variance(set, shaft, i).sqrt()
    }
}

/// rᵀ C⁻¹ r for the symmetric positive definite m × m block of C (m ≤ N) by Cholesky; +∞ when it is not
/// positive definite (a zero σ).
fn quadratic_form_inverse<const N: usize>(c: &[[f64; N]; N], r: &[f64; N], m: usize) -> f64 {
    let mut l = [[0.0; N]; N];
    for a in 0..m {
        for b in 0..=a {
            let s = c[a][b] - (0..b).map(|k| l[a][k] * l[b][k]).sum::<f64>();
            if a == b {
                if s <= 0.0 {
                    return f64::INFINITY;
                }
                l[a][a] = s.sqrt();
            } else {
                l[a][b] = s / l[b][b];
            }
        }
    }
    // forward substitution L y = r; rᵀ C⁻¹ r = |y|²
    let mut y = [0.0; N];
    for a in 0..m {
        y[a] = (r[a] - (0..a).map(|k| l[a][k] * y[k]).sum::<f64>()) / l[a][a];
    }
    y[..m].iter().map(|v| v * v).sum()
}

/// Observation effects by name (the library's formulas, so the fit needs no registry).
fn observe(name: &str, value: f64, power_w: f64, torque_nm: f64) -> f64 {
    static LIBRARY: std::sync::OnceLock<crate::effects::EffectRegistry> = std::sync::OnceLock::new();
    match LIBRARY.get_or_init(crate::effects::EffectRegistry::default).get(name) {
        Some(e) => e.observe(value, power_w, torque_nm),
        None => power_w,
    }
}

/// Best value of candidate `c` alone on the speeds in `mask` (grid, then golden section).
pub fn fit_single(pb: &Prepared, c: usize, mask: &[bool]) -> f64 {
    let cand = &pb.candidates[c];
    let (lo, hi) = (cand.min, cand.max);
    let f = |v: f64| pb.chi2_of(&[(c, v)], mask);
    let n = 200;
    let (mut best, mut best_f) = (lo, f64::INFINITY);
    for k in 0..=n {
        let v = lo + (hi - lo) * k as f64 / n as f64;
        let fv = f(v);
        if fv < best_f {
            best = v;
            best_f = fv;
        }
    }
    let h = (hi - lo) / n as f64;
    let v = golden_min(f, (best - h).max(lo), (best + h).min(hi), 40);
    if f(v) < best_f { v } else { best }
}

/// Best values of candidates a and b together (grid, then alternating golden sections).
pub fn fit_pair(pb: &Prepared, a: usize, b: usize, mask: &[bool]) -> (f64, f64) {
    let (ca, cb) = (&pb.candidates[a], &pb.candidates[b]);
    let f = |x: f64, y: f64| pb.chi2_of(&[(a, x), (b, y)], mask);
    let n = 24;
    let (mut bx, mut by, mut bf) = (ca.off, cb.off, f64::INFINITY);
    for i in 0..=n {
        let x = ca.min + (ca.max - ca.min) * i as f64 / n as f64;
        for j in 0..=n {
            let y = cb.min + (cb.max - cb.min) * j as f64 / n as f64;
            let v = f(x, y);
            if v < bf {
                (bx, by, bf) = (x, y, v);
            }
        }
    }
    let (hx, hy) = ((ca.max - ca.min) / n as f64, (cb.max - cb.min) / n as f64);
    for _ in 0..4 {
        let x = golden_min(|x| f(x, by), (bx - hx).max(ca.min), (bx + hx).min(ca.max), 30);
        if f(x, by) < bf {
            bx = x;
            bf = f(bx, by);
        }
        let y = golden_min(|y| f(bx, y), (by - hy).max(cb.min), (by + hy).min(cb.max), 30);
        if f(bx, y) < bf {
            by = y;
            bf = f(bx, by);
        }
    }
    (bx, by)
}

/// One fitted effect.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct FittedEffect {
    pub name: String,
    pub param_name: String,
    pub value: f64,
    /// One-sigma uncertainty from the curvature of χ² (Δχ² = 1), with the other effect held fixed.
    #[serde(with = "crate::discovery::stats::non_finite_as_null")]
    pub std: f64,
    pub at_bound: bool,
}

/// A scored model: the baseline, one candidate, or a pair.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ModelScore {
    /// `baseline`, `a`, or `a+b`.
    pub label: String,
    pub effects: Vec<FittedEffect>,
    #[serde(with = "crate::discovery::stats::non_finite_as_null")]
    pub chi2: f64,
    pub dof: usize,
    /// P(χ² ≥ observed) for `dof` = speeds − parameters: ≥ 0.05 means consistent with the noise.
    #[serde(with = "crate::discovery::stats::non_finite_as_null")]
    pub p_value: f64,
    #[serde(with = "crate::discovery::stats::non_finite_as_null")]
    pub aicc: f64,
    /// Leave-one-speed-out: RMS of (measured − predicted)/σ at the left-out speed, refitting without it.
    #[serde(with = "crate::discovery::stats::non_finite_as_null")]
    pub loso_rms_z: f64,
    /// Leave-one-speed-out mean |relative error|.
    #[serde(with = "crate::discovery::stats::non_finite_as_null")]
    pub loso_mean_abs_rel_error: f64,
    /// 1 − χ²/χ²_baseline.
    #[serde(with = "crate::discovery::stats::non_finite_as_null")]
    pub explained_fraction: f64,
    pub predicted_w: Vec<f64>,
    /// The bed mass the model predicts, when the charge was weighed \[kg\].
    #[serde(default)]
    pub predicted_bed_mass_kg: Option<f64>,
    /// The power it predicts under each other measured condition, in the problem's order \[W\].
    #[serde(default)]
    pub predicted_condition_w: Vec<f64>,
    /// Every effect's signature at its fitted value is resolved from its runs' noise
    /// ([`Problem::signature_resolved`]); a pair that is not is never the answer ([`decide`]).
    #[serde(default = "true_by_default")]
    pub resolved: bool,
    /// False for a pair whose joint probe run refuted the sum of its signatures ([`select_refined`]); a
    /// pair that is not additive is never the answer ([`decide`]).
    #[serde(default = "true_by_default")]
    pub additive: bool,
}

fn true_by_default() -> bool {
    true
}

fn curvature_std(f: impl Fn(f64) -> f64, v: f64, lo: f64, hi: f64) -> f64 {
    let h = 1e-3 * (hi - lo);
    let (a, b) = ((v - h).max(lo), (v + h).min(hi));
    let m = 0.5 * (a + b);
    let d2 = (f(b) - 2.0 * f(m) + f(a)) / (0.5 * (b - a)).powi(2);
    if d2 > 0.0 { (2.0 / d2).sqrt() } else { f64::INFINITY }
}

fn fit_set(pb: &Prepared, idx: &[usize], mask: &[bool]) -> Vec<(usize, f64)> {
    match idx {
        [] => Vec::new(),
        [a] => vec![(*a, fit_single(pb, *a, mask))],
        [a, b] => {
            let (x, y) = fit_pair(pb, *a, *b, mask);
            vec![(*a, x), (*b, y)]
        }
        _ => unreachable!("singles and pairs only"),
    }
}

/// Fit and score the model made of candidates `idx` (empty: the baseline).
pub fn score(pb: &Problem, idx: &[usize], chi2_baseline: f64) -> ModelScore {
    let pb = &pb.prepared();
    let n = pb.n();
    // the weighed charge is one more data point (never left out: it is not a speed)
    let n_data = pb.data_points();
    let all = vec![true; n];
    let set = fit_set(pb, idx, &all);
    let pred = pb.predict(&set);
    let chi2 = pb.chi2_of(&set, &all);
    let k = idx.len();
    let effects = set
        .iter()
        .enumerate()
        .map(|(pos, &(c, v))| {
            let cand = &pb.candidates[c];
            let f = |x: f64| {
                let mut s = set.clone();
                s[pos].1 = x;
                pb.chi2_of(&s, &all)
            };
            FittedEffect {
                name: cand.name.clone(),
                param_name: cand.param_name.clone(),
                value: v,
                std: curvature_std(f, v, cand.min, cand.max),
                at_bound: cand.at_bound(v),
            }
        })
        .collect();
    // leave one speed out
    let (mut z2, mut rel) = (0.0, 0.0);
    for i in 0..n {
        let mut mask = all.clone();
        mask[i] = false;
        let s = fit_set(pb, idx, &mask);
        let p = pb.predict(&s)[i];
        z2 += pb.z(&s, i).powi(2);
        rel += ((p - pb.measured_w[i]) / pb.measured_w[i]).abs();
    }
    let label = if idx.is_empty() {
        "baseline".to_string()
    } else {
        idx.iter().map(|&c| pb.candidates[c].name.clone()).collect::<Vec<_>>().join("+")
    };
    let additive = !pb.non_additive.contains(&label);
    ModelScore {
        label,
        effects,
        chi2,
        dof: n_data.saturating_sub(k),
        p_value: chi2_p_value(chi2, n_data.saturating_sub(k)),
        aicc: aicc(chi2, k, n_data),
        loso_rms_z: (z2 / n as f64).sqrt(),
        loso_mean_abs_rel_error: rel / n as f64,
        explained_fraction: if chi2_baseline > 0.0 { 1.0 - chi2 / chi2_baseline } else { 0.0 },
        predicted_bed_mass_kg: pb.predict_mass_kg(&set),
        predicted_condition_w: pb.predict_conditions(&set),
        resolved: set.iter().all(|&(c, v)| pb.signature_resolved(c, v)),
        additive,
        predicted_w: pred,
    }
}

/// A pair of candidates whose signatures point the same way.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Collinearity {
    pub a: String,
    pub b: String,
    /// cos of the σ-weighted signature vectors at the reference values (signed: effects that push the
    /// power in opposite directions are told apart by the sign of the gap).
    #[serde(with = "crate::discovery::stats::non_finite_as_null")]
    pub cosine: f64,
    pub separable: bool,
    /// The measurements that would separate them.
    pub advice: String,
}

/// Signatures with |cos| above this cannot be told apart with power-vs-speed data.
pub const COLLINEAR_COSINE: f64 = 0.98;

/// Pairwise collinearity of the candidates' signatures (reference value, σ-weighted).
pub fn collinearity(pb: &Problem) -> Vec<Collinearity> {
    let pb = &pb.prepared();
    let sig: Vec<Vec<f64>> = pb
        .candidates
        .iter()
        .enumerate()
        .map(|(c, cand)| {
            let set = [(c, cand.reference)];
            pb.weighted_change(&pb.predict(&set), pb.predict_mass_kg(&set), &pb.predict_conditions(&set))
        })
        .collect();
    let mut out = Vec::new();
    for a in 0..sig.len() {
        for b in a + 1..sig.len() {
            let c = cosine(&sig[a], &sig[b]);
            let (ca, cb) = (&pb.candidates[a], &pb.candidates[b]);
            out.push(Collinearity {
                a: ca.name.clone(),
                b: cb.name.clone(),
                cosine: c,
                separable: c < COLLINEAR_COSINE,
                advice: format!("{}: {}; {}: {}", ca.name, ca.separating_measurement, cb.name, cb.separating_measurement),
            });
        }
    }
    out
}

/// The workflow's answer.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case")]
pub enum VerdictKind {
    /// The baseline agrees with the measurements within their noise.
    NoDiscrepancy,
    /// One effect (or one pair) clearly best, inside its range, residual consistent with noise.
    Named,
    /// Two explanations within the AICc margin.
    Ambiguous,
    /// The best model improves the fit but does not explain the gap.
    Partial,
    /// Nothing in the library explains the gap.
    None,
}

/// Verdict with the model(s) it names and why.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Verdict {
    pub kind: VerdictKind,
    /// Model labels named (one for `named`/`partial`, two for `ambiguous`).
    pub models: Vec<String>,
    pub reason: String,
    /// For `ambiguous`: the measurements that would separate the two.
    pub advice: Option<String>,
}

/// Thresholds of the verdict (documented in `systems_docs/discovery.md`).
pub const P_CONSISTENT: f64 = 0.05;
/// AICc difference below which two models are equally supported (Burnham & Anderson).
pub const AICC_MARGIN: f64 = 2.0;
/// χ² quantiles of one degree of freedom: a model with one more parameter must lower χ² by this much.
pub const LRT_5PCT: f64 = 3.841;
pub const LRT_1PCT: f64 = 6.635;
/// A `named` model must also predict left-out speeds: RMS z at most this.
pub const LOSO_MAX_RMS_Z: f64 = 2.0;

/// Fitted corrections whose σ-weighted shapes over the speeds agree to this cosine are the same
/// explanation seen through these data.
pub const LOOK_ALIKE_COSINE: f64 = 0.97;

/// Whether two fitted models change the prediction in nearly the same way (both consistent with the
/// data, so the data cannot prefer one even if their AICc differ by more than the margin).
fn look_alike(pb: &Problem, a: &ModelScore, b: &ModelScore) -> bool {
    let d = |m: &ModelScore| pb.weighted_change(&m.predicted_w, m.predicted_bed_mass_kg, &m.predicted_condition_w);
    cosine(&d(a), &d(b)) > LOOK_ALIKE_COSINE
}

/// The member of a two-effect model whose correction is larger (Σ |ΔP_i|/σ_i over the speeds).
fn dominant_member(pb: &Problem, m: &ModelScore) -> String {
    let size = |e: &FittedEffect| -> f64 {
        let c = pb.candidates.iter().position(|c| c.name == e.name).expect("fitted effects are candidates");
        let p = pb.predict(&[(c, e.value)]);
        (0..pb.n()).map(|i| ((p[i] - pb.baseline_w[i]) / pb.sigma_w[i]).abs()).sum()
    };
    m.effects.iter().max_by(|a, b| size(a).total_cmp(&size(b))).map(|e| e.name.clone()).unwrap_or_default()
}

/// The separating measurements of the candidates among `effects`, in library order.
fn separating_advice<'a>(pb: &Problem, effects: impl Iterator<Item = &'a FittedEffect> + Clone) -> String {
    pb.candidates
        .iter()
        .filter(|c| effects.clone().any(|e| e.name == c.name))
        .map(|c| format!("{}: {}", c.name, c.separating_measurement))
        .collect::<Vec<_>>()
        .join("; ")
}

/// A two-effect model as the answer: `partial`, with the pair and its dominant member named. The dominant
/// member's look-alikes (signatures step 4 flagged as not separable from it) are named too, with the
/// measurements that would tell them apart: with these data the correction could be theirs.
fn pair_partial(pb: &Problem, pair: &ModelScore, why: String) -> Verdict {
    let dominant = dominant_member(pb, pair);
    let look_alikes: Vec<String> = collinearity(pb)
        .into_iter()
        .filter(|c| !c.separable && (c.a == dominant || c.b == dominant))
        .map(|c| if c.a == dominant { c.b } else { c.a })
        .filter(|other| !pair.effects.iter().any(|e| &e.name == other))
        .collect();
    let mut reason = format!(
        "{why}; {dominant} carries most of the correction; a pair is not a confident name (one effect outside the library can look like two)"
    );
    let mut advice = separating_advice(pb, pair.effects.iter());
    if !look_alikes.is_empty() {
        reason += &format!("; {dominant} cannot be told from {} with these data (nearly collinear signatures)", look_alikes.join(", "));
        for c in pb.candidates.iter().filter(|c| look_alikes.contains(&c.name)) {
            advice += &format!("; {}: {}", c.name, c.separating_measurement);
        }
    }
    Verdict { kind: VerdictKind::Partial, models: vec![pair.label.clone(), dominant.clone()], reason, advice: Some(advice) }
}

/// Decide from the scored models (`scores[0]` is the baseline).
pub fn decide(pb: &Problem, scores: &[ModelScore]) -> Verdict {
    let base = &scores[0];
    if base.p_value >= P_CONSISTENT {
        return Verdict {
            kind: VerdictKind::NoDiscrepancy,
            models: vec![],
            reason: format!(
                "baseline χ² = {:.2} for {} speeds{}{}, p = {:.3} ≥ {P_CONSISTENT}: the gap is consistent with the noise",
                base.chi2,
                pb.n(),
                if pb.mass.is_some() { " and the weighed charge" } else { "" },
                if pb.conditions.is_empty() {
                    String::new()
                } else {
                    format!(" and {} powers under other conditions", pb.conditions.len())
                },
                base.p_value
            ),
            advice: None,
        };
    }
    let consistent = |m: &ModelScore| m.p_value >= P_CONSISTENT;
    let interior = |m: &ModelScore| m.effects.iter().all(|e| !e.at_bound);
    // A pair one of whose effects changes the power by less than that effect's run noise is the other effect
    // plus noise (its probe noise, added to the σ of the points it acts on, lowers χ² without changing a
    // prediction): not a candidate answer. Single effects stay, resolved or not, so that the best account of
    // the data is never replaced by a worse one.
    let mut ranked: Vec<&ModelScore> =
        scores[1..].iter().filter(|m| m.aicc.is_finite() && (m.effects.len() < 2 || (m.resolved && m.additive))).collect();
    ranked.sort_by(|a, b| a.aicc.total_cmp(&b.aicc));
    let Some(best) = ranked.first().copied() else {
        return Verdict { kind: VerdictKind::None, models: vec![], reason: "no candidate could be fitted".into(), advice: None };
    };
    let improves = best.aicc < base.aicc - AICC_MARGIN;
    if !improves {
        return Verdict {
            kind: VerdictKind::None,
            models: vec![],
            reason: format!("no candidate improves AICc by more than {AICC_MARGIN} over the baseline ({:.1})", base.aicc),
            advice: None,
        };
    }
    let good = |m: &ModelScore| consistent(m) && interior(m) && m.loso_rms_z <= LOSO_MAX_RMS_Z;
    // Parsimony: a pair ahead of a good single effect by less than the margin is not better supported
    // than it (Burnham & Anderson); the single is the answer, and the likelihood-ratio test below still
    // asks whether the pair beats it clearly.
    let best = if best.effects.len() == 2 {
        ranked
            .iter()
            .copied()
            .find(|m| m.effects.len() == 1 && good(m) && m.aicc - best.aicc < AICC_MARGIN && m.aicc < base.aicc - AICC_MARGIN)
            .unwrap_or(best)
    } else {
        best
    };
    if !good(best) {
        let why = if !consistent(best) {
            format!("residual χ² = {:.2} (p = {:.3}) is not consistent with the noise", best.chi2, best.p_value)
        } else if !interior(best) {
            "its fitted value sits on the bound of the physical range".to_string()
        } else {
            format!("it does not predict left-out speeds (LOSO RMS z = {:.2})", best.loso_rms_z)
        };
        return Verdict {
            kind: VerdictKind::Partial,
            models: vec![best.label.clone()],
            reason: format!(
                "{} is the best model (AICc {:.1} vs baseline {:.1}, {:.0} % of χ² explained) but {why}",
                best.label,
                best.aicc,
                base.aicc,
                100.0 * best.explained_fraction
            ),
            advice: None,
        };
    }
    // "Named" is for one effect. A pair that explains the data is reported as partial with its dominant
    // member: an effect outside the library can imitate a pair of library effects, and the power curve
    // alone cannot tell the difference.
    if best.effects.len() == 2 {
        return pair_partial(
            pb,
            best,
            format!(
                "the pair {} explains the data (χ² = {:.2}, p = {:.3}, AICc {:.1}, ≥ {AICC_MARGIN} better than any single effect)",
                best.label, best.chi2, best.p_value, best.aicc
            ),
        );
    }
    // A pair that fits significantly better than the best single (likelihood-ratio threshold for one
    // more parameter: χ²₁ at 5 %, or at 1 % when the pair only adds a second effect to the same one,
    // since five such pairs are tried) means one effect is not the whole story.
    let better_pair = scores[1..]
        .iter()
        .filter(|m| m.effects.len() == 2 && consistent(m) && interior(m) && m.resolved && m.additive)
        .filter(|m| {
            let superset = m.effects.iter().any(|e| e.name == best.effects[0].name);
            m.chi2 < best.chi2 - if superset { LRT_1PCT } else { LRT_5PCT }
        })
        .min_by(|a, b| a.aicc.total_cmp(&b.aicc));
    if let Some(pair) = better_pair {
        return pair_partial(
            pb,
            pair,
            format!(
                "the best single effect {} (χ² = {:.2}) is beaten by the pair {} (χ² = {:.2}) by more than the likelihood-ratio threshold",
                best.label, best.chi2, pair.label, pair.chi2
            ),
        );
    }
    // A rival: another good model, within the margin, that is not a superset of the best.
    let rival = ranked[1..]
        .iter()
        .copied()
        .filter(|m| {
            consistent(m) && (m.aicc - best.aicc < AICC_MARGIN || (m.effects.len() <= best.effects.len() && look_alike(pb, best, m)))
        })
        .find(|m| {
            !m.effects.iter().all(|e| best.effects.iter().any(|b| b.name == e.name))
                && !best.effects.iter().all(|b| m.effects.iter().any(|e| e.name == b.name))
        });
    if let Some(r) = rival {
        let advice = separating_advice(pb, best.effects.iter().chain(&r.effects));
        return Verdict {
            kind: VerdictKind::Ambiguous,
            models: vec![best.label.clone(), r.label.clone()],
            reason: format!(
                "{} (AICc {:.1}) and {} (AICc {:.1}) both fit the data (ΔAICc < {AICC_MARGIN}, or corrections of the same shape)",
                best.label, best.aicc, r.label, r.aicc
            ),
            advice: Some(advice),
        };
    }
    Verdict {
        kind: VerdictKind::Named,
        models: vec![best.label.clone()],
        reason: format!(
            "{} fits with χ² = {:.2} (p = {:.3}), inside its range, LOSO RMS z = {:.2}; the next model is ≥ {AICC_MARGIN} AICc behind",
            best.label, best.chi2, best.p_value, best.loso_rms_z
        ),
        advice: None,
    }
}

/// Score the baseline, every candidate alone and every pair, and decide.
pub fn select(pb: &Problem) -> (Vec<ModelScore>, Verdict) {
    let base = score(pb, &[], 0.0);
    let chi0 = base.chi2;
    let mut scores = vec![ModelScore { explained_fraction: 0.0, ..base }];
    let m = pb.candidates.len();
    for a in 0..m {
        scores.push(score(pb, &[a], chi0));
    }
    for a in 0..m {
        for b in a + 1..m {
            scores.push(score(pb, &[a, b], chi0));
        }
    }
    let v = decide(pb, &scores);
    (scores, v)
}

/// A check's interpolation error moves the fit's χ² by at most this much and is immaterial (Δχ² = 1: one σ
/// of a fitted value).
pub const MATERIAL_FIT_CHI2: f64 = 1.0;

/// Rounds of signature checks at most (step 5): each round probes the models the verdict names at their
/// fitted values and refits where a probe refutes the interpolation.
pub const REFINE_ROUNDS: usize = 3;

/// A check of a named model at its fitted values: one probe run per speed with the model's engine effects
/// at those values (common random numbers, as every probe).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SignatureCheck {
    /// 1 for the first round.
    pub round: usize,
    /// The model checked (`a` or `a+b`).
    pub model: String,
    /// (candidate index, probed value): the fitted values to 4 significant digits, the values
    /// `corrected.ron` would get; engine effects only (observation effects need no run).
    pub set: Vec<(usize, f64)>,
    /// The probed effects' names, in `set` order.
    pub effects: Vec<String>,
    /// The probe's change of the power per speed \[W\], and the signatures' (interpolated, summed) \[W\].
    pub measured_delta_w: Vec<f64>,
    pub interpolated_delta_w: Vec<f64>,
    /// Σ (measured − interpolated)²/σ² over the speeds (σ: the probe run's noise and the interpolated
    /// probes' noise in quadrature), and its p-value for one degree of freedom per speed (infinite χ²,
    /// saved as null: a noise-free probe that misses the interpolation, as in the analytic tier).
    #[serde(with = "crate::discovery::stats::non_finite_as_null")]
    pub chi2: f64,
    #[serde(with = "crate::discovery::stats::non_finite_as_null")]
    pub p_value: f64,
    /// Σ (measured − interpolated)²/σ_i² with the fit's σ (measurement ⊕ baseline run): how much the
    /// interpolation's error would move the fit's χ².
    #[serde(default)]
    pub fit_chi2: f64,
    /// The interpolation holds at the fitted values — p ≥ 0.05, or its error is immaterial to the fit
    /// (`fit_chi2` ≤ 1: less than the Δχ² of one σ of a fitted value) — and nothing changes. Otherwise a
    /// single effect's probe becomes a node of its signature; a pair is marked not additive.
    pub confirmed: bool,
}

/// The checks a verdict asks for in round `round`: each model it names, at its fitted values, unless
/// already measured there. A single engine effect is checked when its value lies farther than its own σ
/// (and than 1 % of its range) from every node — between nodes the signature is an interpolation, and where
/// the response bends sharply (wall friction near its lower bound) it can be far off while the fit looks
/// good; a value whose σ is not finite (χ² flat: the data do not fix it) is not checked. A pair of engine
/// effects is checked once: it adds the two signatures, and the effects may interact. Observation effects
/// need no run. Each candidate is checked once a round, at the first named model's value.
pub fn checks_wanted(pb: &Problem, models: &[ModelScore], verdict: &Verdict, round: usize) -> Vec<SignatureCheck> {
    if !matches!(verdict.kind, VerdictKind::Named | VerdictKind::Ambiguous | VerdictKind::Partial) {
        return Vec::new();
    }
    let mut wanted: Vec<SignatureCheck> = Vec::new();
    for label in &verdict.models {
        let Some(m) = models.iter().find(|m| &m.label == label) else { continue };
        let mut set = Vec::new();
        let mut far = false;
        for e in &m.effects {
            let Some(c) = pb.candidates.iter().position(|c| c.name == e.name) else { continue };
            let cand = &pb.candidates[c];
            if cand.kind != EffectKindTag::Engine {
                continue;
            }
            let value = super::stats::round_sig(e.value, 4);
            far |= e.std.is_finite() && cand.distance_to_nearest_node(value) > e.std.max(0.01 * (cand.max - cand.min));
            set.push((c, value));
        }
        let check = match set.len() {
            1 => far && pb.candidates[set[0].0].probes.len() + 1 < MAX_NODES,
            2 => !pb.non_additive.contains(label),
            _ => false,
        };
        if !check || wanted.iter().any(|w| w.set.iter().any(|(c, _)| set.iter().any(|(d, _)| c == d))) {
            continue;
        }
        wanted.push(SignatureCheck {
            round,
            model: m.label.clone(),
            effects: set.iter().map(|&(c, _)| pb.candidates[c].name.clone()).collect(),
            set,
            measured_delta_w: Vec::new(),
            interpolated_delta_w: Vec::new(),
            chi2: f64::NAN,
            p_value: f64::NAN,
            fit_chi2: f64::NAN,
            confirmed: false,
        });
    }
    wanted
}

impl Problem {
    /// Compare a probe run of `check.set` with the interpolated signatures there (fills in the check's
    /// measured and interpolated changes, χ², p and verdict).
    pub fn judge_check(&self, check: &mut SignatureCheck, probe: &Probe) {
        let n = self.n();
        let sig = &self.prepared().sig;
        check.measured_delta_w = probe.delta_w.clone();
        check.interpolated_delta_w = (0..n).map(|i| check.set.iter().map(|&(c, v)| sig[c].delta_w(i, v)).sum()).collect();
        let miss: Vec<f64> = (0..n).map(|i| check.measured_delta_w[i] - check.interpolated_delta_w[i]).collect();
        check.chi2 = (0..n)
            .map(|i| {
                let var = probe.run_std_w.get(i).copied().unwrap_or(0.0).powi(2)
                    + check.set.iter().map(|&(c, v)| sig[c].probe_noise(i, v).powi(2)).sum::<f64>();
                z2_or_exact(miss[i], var)
            })
            .sum();
        check.p_value = chi2_p_value(check.chi2, n);
        check.fit_chi2 = (0..n).map(|i| (miss[i] / self.sigma_w[i]).powi(2)).sum();
        // A refutation must be significant against the probes' noise and material to the fit: with exact
        // probes (the analytic tier) every interpolation error is significant, most are far below the data's σ.
        check.confirmed = check.p_value >= P_CONSISTENT || check.fit_chi2 <= MATERIAL_FIT_CHI2;
    }
}

/// Step 5 with its checks: [`select`], then up to [`REFINE_ROUNDS`] rounds in which `probe_at` runs the
/// checks [`checks_wanted`] asks for (one [`Probe`] per check, in order: DEM runs in the workflow, the
/// analytic response in the surrogate tier). A confirmed check changes nothing; a refuted single effect's
/// probe becomes a node of its signature, a refuted pair is marked not additive (never the answer:
/// [`decide`]), and the models are refitted. Stops when a round refutes nothing. Returns the final scores
/// and verdict, and every check in order.
pub fn select_refined<E>(
    pb: &mut Problem,
    mut probe_at: impl FnMut(&Problem, &[SignatureCheck]) -> Result<Vec<Probe>, E>,
) -> Result<(Vec<ModelScore>, Verdict, Vec<SignatureCheck>), E> {
    let (mut models, mut verdict) = select(pb);
    let mut done = Vec::new();
    for round in 1..=REFINE_ROUNDS {
        let mut checks = checks_wanted(pb, &models, &verdict, round);
        if checks.is_empty() {
            break;
        }
        let probes = probe_at(pb, &checks)?;
        assert_eq!(probes.len(), checks.len(), "one probe per check");
        let mut refuted = false;
        for (check, probe) in checks.iter_mut().zip(probes) {
            pb.judge_check(check, &probe);
            if !check.confirmed {
                refuted = true;
                match check.set[..] {
                    [(c, _)] => pb.candidates[c].probes.push(Probe { value: check.set[0].1, ..probe }),
                    _ => pb.non_additive.push(check.model.clone()),
                }
            }
        }
        done.extend(checks);
        if !refuted {
            break;
        }
        (models, verdict) = select(pb);
    }
    Ok((models, verdict, done))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two engine effects with the same power signature (+30 % at every speed at θ = 1, linear in θ), the
    /// second scaling the bed's mass like `density_scale` (θ_off = 1 there).
    fn look_alikes(measured_w: Vec<f64>, mass: Option<MassObservation>) -> Problem {
        let base = vec![10.0, 14.0, 22.0, 31.0, 38.0];
        let probe = |values: [f64; 3], step: f64, off: f64| -> Vec<Probe> {
            values
                .iter()
                .map(|&v| Probe {
                    value: v,
                    delta_w: base.iter().map(|b| 0.3 * b * (v - off) / step).collect(),
                    delta_std_w: vec![0.0; 5],
                    run_std_w: vec![0.0; 5],
                })
                .collect()
        };
        let shape = EffectParam { name: "mu", unit: "-", min: 0.0, max: 3.0, off: 0.0, reference: 1.0 };
        let density = EffectParam { name: "factor", unit: "-", min: 1.0, max: 2.5, off: 1.0, reference: 1.75 };
        let mut a = Candidate::new("shape", EffectKind::Engine, shape, "angle of repose");
        a.probes = probe([1.0 / 3.0, 1.0, 3.0], 1.0, 0.0);
        let mut b = Candidate::new("density", EffectKind::Engine, density, "weigh the charge");
        b.scales_bed_mass = true;
        b.probes = probe([1.25, 1.75, 2.5], 1.0, 1.0);
        let sigma: Vec<f64> = measured_w.iter().map(|m| 0.03 * m + 0.05).collect();
        five_speeds(measured_w, sigma, base, vec![a, b], mass)
    }

    /// A problem at five speeds (3–10 rad/s) with noise-free baseline runs and σ = the measurement's.
    fn five_speeds(
        measured_w: Vec<f64>,
        sigma: Vec<f64>,
        baseline_w: Vec<f64>,
        candidates: Vec<Candidate>,
        mass: Option<MassObservation>,
    ) -> Problem {
        Problem {
            omega_rad_per_s: vec![3.0, 4.0, 6.0, 8.0, 10.0],
            measured_w,
            meas_std_w: sigma.clone(),
            base_std_w: vec![0.0; 5],
            sigma_w: sigma,
            baseline_w,
            candidates,
            mass,
            conditions: Vec::new(),
            non_additive: Vec::new(),
        }
    }

    /// Speeds' baseline power of the check tests \[W\].
    const BASE_W: [f64; 5] = [1.0, 1.3, 2.3, 3.1, 4.3];

    /// A wall-friction-like response: nearly flat from θ_off = 0.84 down to 0.2, then a sharp knee to the
    /// range's end at 0.1 (ΔP as a fraction of −0.2·baseline).
    fn knee(theta: f64) -> f64 {
        0.1 * (0.84 - theta) / 0.74 + 0.9 * ((0.2 - theta) / 0.1).max(0.0)
    }

    fn knee_probe(theta: f64) -> Probe {
        Probe {
            value: theta,
            delta_w: BASE_W.iter().map(|b| -0.2 * b * knee(theta)).collect(),
            delta_std_w: vec![0.0; 5],
            run_std_w: BASE_W.iter().map(|b| 0.005 * b).collect(),
        }
    }

    /// One knee-shaped engine effect probed at step 4's three values, and data with it at `truth`.
    fn knee_problem(truth: f64) -> Problem {
        let param = EffectParam { name: "mu_w", unit: "-", min: 0.1, max: 0.9, off: 0.84, reference: 0.4 };
        let mut c = Candidate::new("knee", EffectKind::Engine, param, "a tilting plate");
        c.probes = c.probe_values().into_iter().map(knee_probe).collect();
        let measured_w: Vec<f64> = BASE_W.iter().zip(&knee_probe(truth).delta_w).map(|(b, d)| b + d).collect();
        let sigma: Vec<f64> = measured_w.iter().map(|m| 0.01 * m).collect();
        five_speeds(measured_w, sigma, BASE_W.to_vec(), vec![c], None)
    }

    #[test]
    fn a_signature_passes_through_its_nodes_monotonically_whatever_the_probe_order() {
        // the knee's probes listed out of θ order, with a refuted check's node appended last
        let mut c = knee_problem(0.15).candidates.remove(0);
        c.probes.reverse();
        c.probes.push(knee_probe(0.2621));
        let sig = Signature::of(&c);
        for i in 0..5 {
            // exactly the probe's ΔP at each node, and 0 at θ_off (t = 0 or 1 leaves one Hermite term)
            for p in &c.probes {
                assert_eq!(sig.delta_w(i, p.value), p.delta_w[i], "speed {i}, node {}", p.value);
                assert_eq!(sig.probe_noise(i, p.value), p.run_std_w[i]);
            }
            assert_eq!(sig.delta_w(i, c.off), 0.0);
            // ΔP falls monotonically from θ_off to the range's lower end (every node's ΔP is below the
            // next higher θ's): no overshoot between nodes, and clamped beyond the ends
            let samples: Vec<f64> = (0..=800).map(|k| sig.delta_w(i, 0.1 + 0.001 * k as f64)).collect();
            assert!(samples.windows(2).all(|w| w[0] <= w[1]), "speed {i}: not monotone");
            assert_eq!(sig.delta_w(i, 0.0), sig.delta_w(i, 0.1));
            assert_eq!(sig.delta_w(i, 1.0), 0.0);
            // the probe noise: linear between the nodes 0.2621 and 0.4 (σ ∝ ΔP's fraction of the baseline)
            let (a, b) = (knee_probe(0.2621).run_std_w[i], knee_probe(0.4).run_std_w[i]);
            let mid = sig.probe_noise(i, 0.5 * (0.2621 + 0.4));
            assert!((mid - 0.5 * (a + b)).abs() <= 1e-15, "speed {i}: {mid} against {}", 0.5 * (a + b));
        }
        // the candidate's and the prepared problem's evaluations are the signature's
        let mut pb = knee_problem(0.15);
        pb.candidates[0] = c.clone();
        let set = [(0, 0.3)];
        let direct: Vec<f64> = (0..5).map(|i| BASE_W[i] + c.delta_w(i, 0.3)).collect();
        assert_eq!(pb.prepared().predict(&set), direct);
        assert_eq!(pb.predict(&set), direct);
    }

    #[test]
    fn a_check_refutes_a_bent_interpolation_and_the_refit_finds_the_value() {
        let truth = 0.15;
        let mut pb = knee_problem(truth);
        let (models, _) = select(&pb);
        let before = models.iter().find(|m| m.label == "knee").unwrap().effects[0].value;
        // the interpolation between the probes at 0.4 and 0.1 is nearly straight: it puts the value far off
        assert!((before - truth).abs() > 0.05, "before the checks: {before}");
        let (models, verdict, checks) =
            select_refined(&mut pb, |_, checks| Ok::<_, ()>(checks.iter().map(|ch| knee_probe(ch.set[0].1)).collect())).unwrap();
        let after = models.iter().find(|m| m.label == "knee").unwrap().effects[0].value;
        assert!(!checks[0].confirmed && checks[0].round == 1 && checks[0].chi2 > 100.0, "{:?}", checks[0]);
        assert_eq!(pb.candidates[0].probes.len(), 3 + checks.iter().filter(|c| !c.confirmed).count(), "a refuted probe is a node");
        assert!((after - truth).abs() <= 0.1 * truth, "after {} checks: {after} for {truth}", checks.len());
        assert!(checks.len() <= REFINE_ROUNDS);
        assert_eq!((verdict.kind, verdict.models), (VerdictKind::Named, vec!["knee".to_string()]));
    }

    /// `select_refined` with every check's probe the interpolation plus `offset(pb, speed)` \[W\], with run
    /// noise `run_std_w`.
    fn checked_near_the_interpolation(
        pb: &mut Problem,
        offset: impl Fn(&Problem, usize) -> f64,
        run_std_w: &[f64],
    ) -> (Vec<ModelScore>, Verdict, Vec<SignatureCheck>) {
        select_refined(pb, |pb, checks| {
            let probe = |ch: &SignatureCheck| {
                let (c, v) = ch.set[0];
                let delta_w = (0..5).map(|i| pb.candidates[c].delta_w(i, v) + offset(pb, i)).collect();
                Probe { value: v, delta_w, delta_std_w: vec![0.0; 5], run_std_w: run_std_w.to_vec() }
            };
            Ok::<_, ()>(checks.iter().map(probe).collect())
        })
        .unwrap()
    }

    #[test]
    fn a_confirmed_check_changes_nothing() {
        // the probe returns the interpolation itself (within its noise): the fit and verdict stay as they are
        let mut pb = knee_problem(0.15);
        let (models0, verdict0) = select(&pb);
        let run_std: Vec<f64> = BASE_W.iter().map(|b| 0.005 * b).collect();
        let (models, verdict, checks) = checked_near_the_interpolation(&mut pb, |_, i| 0.5 * run_std[i], &run_std);
        assert_eq!(checks.len(), 1);
        // half the probe run's σ off at each speed, against σ_run ⊕ σ_interp = √2 σ_run: χ² = 5 · 0.25/2
        assert!(checks[0].confirmed && (checks[0].chi2 - 0.625).abs() < 1e-9, "{:?}", checks[0]);
        assert_eq!((models, verdict), (models0, verdict0));
        assert_eq!(pb.candidates[0].probes.len(), 3);
    }

    #[test]
    fn an_exact_probe_off_by_far_less_than_the_data_sigma_confirms() {
        // noise-free probes (χ² infinite for any error), 1 % of the measurement's σ off: immaterial to the fit
        let mut pb = knee_problem(0.15);
        for p in &mut pb.candidates[0].probes {
            p.run_std_w = vec![0.0; 5];
        }
        let (models0, verdict0) = select(&pb);
        let (models, verdict, checks) = checked_near_the_interpolation(&mut pb, |pb, i| 0.01 * pb.sigma_w[i], &[0.0; 5]);
        assert!(checks[0].chi2.is_infinite() && (checks[0].fit_chi2 - 5e-4).abs() < 1e-9 && checks[0].confirmed, "{:?}", checks[0]);
        assert_eq!((models, verdict), (models0, verdict0));
    }

    #[test]
    fn a_pair_whose_effects_do_not_add_is_not_the_answer() {
        // the data hold both look-alike effects' shapes at once plus a mass that only one of them explains,
        // so the pair fits best; its joint probe shows the two cancel (ΔP = 0): not additive
        let base = [10.0, 14.0, 22.0, 31.0, 38.0];
        let measured: Vec<f64> = base.iter().enumerate().map(|(i, b)| b * (1.3 + 0.02 * i as f64)).collect();
        let heavy = Some(MassObservation { measured_kg: 4.8, std_kg: 0.08, baseline_kg: 4.0 });
        let mut pb = look_alikes(measured, heavy);
        for c in &mut pb.candidates {
            for p in &mut c.probes {
                p.run_std_w = vec![0.05; 5];
            }
        }
        let (_, v0) = select(&pb);
        let pair = "shape+density".to_string();
        assert!(v0.models.contains(&pair), "the pair is the answer without the check: {v0:?}");
        let (models, verdict, checks) = select_refined(&mut pb, |_, checks| {
            Ok::<_, ()>(
                checks
                    .iter()
                    .map(|ch| Probe { value: ch.set[0].1, delta_w: vec![0.0; 5], delta_std_w: vec![0.0; 5], run_std_w: vec![0.05; 5] })
                    .collect(),
            )
        })
        .unwrap();
        let check = checks.iter().find(|c| c.model == pair).expect("the pair was checked");
        assert!(!check.confirmed && check.set.len() == 2, "{check:?}");
        assert_eq!(pb.non_additive, vec![pair.clone()]);
        assert!(!models.iter().find(|m| m.label == pair).unwrap().additive);
        assert!(!verdict.models.contains(&pair), "{verdict:?}");
    }

    #[test]
    fn a_weighed_charge_separates_a_density_deficit_from_a_look_alike() {
        // +30 % everywhere: shape at 1, or density at 2.0
        let measured: Vec<f64> = [10.0, 14.0, 22.0, 31.0, 38.0].iter().map(|b| 1.3 * b).collect();
        // power only: both fit, collinear → ambiguous
        let pb = look_alikes(measured.clone(), None);
        assert!(!collinearity(&pb)[0].separable);
        let (_, v) = select(&pb);
        assert_eq!(v.kind, VerdictKind::Ambiguous, "{v:?}");
        // the charge weighs 2 × the simulated bed: density, at 2.0
        let heavy = Some(MassObservation { measured_kg: 8.0, std_kg: 0.16, baseline_kg: 4.0 });
        let pb = look_alikes(measured.clone(), heavy);
        assert_eq!(pb.data_points(), 6);
        assert!(collinearity(&pb)[0].separable, "the mass component separates them");
        let (scores, v) = select(&pb);
        assert_eq!((v.kind.clone(), v.models.clone()), (VerdictKind::Named, vec!["density".to_string()]), "{v:?}");
        let d = scores.iter().find(|m| m.label == "density").unwrap();
        assert!((d.effects[0].value - 2.0).abs() < 0.01 && d.predicted_bed_mass_kg.is_some_and(|m| (m - 8.0).abs() < 0.05), "{d:?}");
        assert_eq!(d.dof, 5, "six data points, one parameter");
        // the charge weighs what the simulated bed does: shape
        let same = Some(MassObservation { measured_kg: 4.0, std_kg: 0.08, baseline_kg: 4.0 });
        let (_, v) = select(&look_alikes(measured, same));
        assert_eq!((v.kind.clone(), v.models.clone()), (VerdictKind::Named, vec!["shape".to_string()]), "{v:?}");
    }

    #[test]
    fn a_pair_ahead_of_a_good_single_by_less_than_the_margin_is_not_the_answer() {
        let measured: Vec<f64> = [10.0, 14.0, 22.0, 31.0, 38.0].iter().map(|b| 1.3 * b).collect();
        let pb = look_alikes(measured, Some(MassObservation { measured_kg: 8.0, std_kg: 0.16, baseline_kg: 4.0 }));
        let fitted = |name: &str, value: f64| FittedEffect { name: name.into(), param_name: "p".into(), value, std: 0.1, at_bound: false };
        let model = |label: &str, effects: Vec<FittedEffect>, chi2: f64, aicc: f64| ModelScore {
            label: label.into(),
            dof: 6 - effects.len(),
            p_value: chi2_p_value(chi2, 6 - effects.len()),
            effects,
            chi2,
            aicc,
            loso_rms_z: 1.0,
            loso_mean_abs_rel_error: 0.05,
            explained_fraction: 0.99,
            predicted_w: pb.predict(&[(1, 2.0)]),
            predicted_bed_mass_kg: Some(8.0),
            predicted_condition_w: Vec::new(),
            resolved: true,
            additive: true,
        };
        // the 3-rev twin of density_scale = 2.0 with the charge weighed: the single fits (p = 0.27), the pair
        // with a small second effect is 0.5 AICc ahead and lowers χ² by 5.5, less than the 1 % likelihood-ratio step
        let scores = vec![
            model("baseline", vec![], 671.2, 680.0),
            model("density", vec![fitted("density", 2.02)], 6.42, 9.4),
            model("density+shape", vec![fitted("density", 2.07), fitted("shape", 0.4)], 0.91, 8.9),
            model("shape", vec![fitted("shape", 1.0)], 724.5, 727.5),
        ];
        let v = decide(&pb, &scores);
        assert_eq!((v.kind.clone(), v.models.clone()), (VerdictKind::Named, vec!["density".to_string()]), "{v:?}");
        // ahead by the margin or more, the pair is the answer (partial, a pair is never a confident name)
        let mut scores = scores;
        scores[2].aicc = 7.0;
        scores[2].chi2 = 0.0;
        let v = decide(&pb, &scores);
        assert_eq!(v.kind, VerdictKind::Partial, "{v:?}");
    }

    /// Two effects with the same power signature, one of them liquid bridges (gone when the grains are
    /// dried), and an observation effect: the dried-bed power and the shaft power tell each from the others.
    #[test]
    fn dried_grains_and_shaft_power_separate_look_alikes() {
        let measured: Vec<f64> = [10.0, 14.0, 22.0, 31.0, 38.0].iter().map(|b| 1.3 * b).collect();
        let mut pb = look_alikes(measured, None);
        pb.candidates[1].vanishes_when_dry = true;
        pb.candidates[1].scales_bed_mass = false;
        let dry = |measured_w: f64| ConditionObservation {
            condition: Condition::Dry,
            speed: 1,
            measured_w,
            meas_std_w: 0.03 * measured_w + 0.05,
        };
        // dried, the bed draws the wet bed's power: not the liquid bridges (candidate 1)
        pb.conditions = vec![dry(1.3 * 14.0)];
        assert_eq!(pb.data_points(), 6);
        assert!(collinearity(&pb)[0].separable, "the dried-bed component separates them");
        let (_, v) = select(&pb);
        assert_eq!((v.kind.clone(), v.models.clone()), (VerdictKind::Named, vec!["shape".to_string()]), "{v:?}");
        // dried, the bed draws the baseline's power: the liquid bridges
        pb.conditions = vec![dry(14.0)];
        let (scores, v) = select(&pb);
        assert_eq!((v.kind.clone(), v.models.clone()), (VerdictKind::Named, vec!["density".to_string()]), "{v:?}");
        let m = scores.iter().find(|m| m.label == "density").unwrap();
        assert!((m.predicted_condition_w[0] - 14.0).abs() < 1e-9, "dried, the bridges add nothing: {m:?}");
        // the shaft power leaves observation effects out and keeps engine effects
        let mut obs = Candidate::new(
            "losses",
            EffectKind::Observation,
            EffectParam { name: "c", unit: "-", min: 0.0, max: 20.0, off: 0.0, reference: 4.0 },
            "torque",
        );
        obs.name = "drive_losses".into(); // the library's formula (P + c T²)
        pb.candidates.push(obs);
        pb.conditions = vec![ConditionObservation { condition: Condition::Shaft, speed: 2, measured_w: 22.0, meas_std_w: 0.7 }];
        let set = [(0, 1.0), (2, 5.0)];
        let (shaft, reported) = pb.predict_at(&set, 2);
        assert!(reported > shaft, "the losses add to the electrical power");
        assert_eq!(pb.predict_conditions(&set), vec![shaft], "the shaft power has the engine effect, not the losses");
        assert_eq!(pb.predict_conditions(&[(2, 5.0)]), vec![22.0]);
    }

    /// The block χ² solves with the covariance: [[2, 1], [1, 2]] and r = (1, 1) give 2/3; a point alone, r²/C.
    #[test]
    fn quadratic_form_inverse_solves_small_blocks() {
        let c = [[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 0.0]];
        assert!((quadratic_form_inverse(&c, &[1.0, 1.0, 0.0], 2) - 2.0 / 3.0).abs() < 1e-15);
        assert!((quadratic_form_inverse(&c, &[3.0, 0.0, 0.0], 1) - 4.5).abs() < 1e-14);
        assert_eq!(quadratic_form_inverse(&c, &[1.0, 1.0, 1.0], 3), f64::INFINITY, "a zero σ is not positive definite");
    }

    /// A power and a dried-bed power that deviate alike because the baseline run deviated (its noise shared
    /// by both predictions) weigh about once, not twice.
    #[test]
    fn shared_simulation_noise_is_counted_once() {
        let measured: Vec<f64> = vec![10.0, 14.0, 22.0, 31.0, 38.0];
        let mut pb = look_alikes(measured.clone(), None);
        pb.meas_std_w = vec![0.01; 5];
        pb.base_std_w = vec![1.0; 5];
        pb.measured_w[1] += 1.0; // 1 σ of the baseline run at speed 1
        let alone = pb.chi2_of(&[], &[true; 5]);
        pb.conditions = vec![ConditionObservation { condition: Condition::Dry, speed: 1, measured_w: 15.0, meas_std_w: 0.01 }];
        let both = pb.chi2_of(&[], &[true; 5]);
        assert!((alone - 1.0).abs() < 1e-3 && (both - 1.0).abs() < 1e-3, "alone {alone}, with the dried bed {both}");
        // independent deviations (the dried bed off the other way) do add up
        pb.conditions[0].measured_w = 13.0;
        assert!(pb.chi2_of(&[], &[true; 5]) > 1e3, "opposite deviations cannot both be the run's");
    }

    /// A second effect whose runs change nothing beyond their noise must not join a pair, even though its
    /// probe noise, added to the σ of every point, lowers χ² past the likelihood-ratio threshold.
    #[test]
    fn a_noise_only_second_effect_does_not_make_a_pair() {
        // +30 % everywhere: the first candidate (shape) at 1.0, with noise; the second changes the power by
        // a tenth of its runs' noise
        let base = [10.0, 14.0, 22.0, 31.0, 38.0];
        let measured: Vec<f64> = base.iter().enumerate().map(|(i, b)| 1.3 * b + if i % 2 == 0 { 1.0 } else { -1.0 } * (0.03 * 1.3 * b + 0.05) * 1.3).collect();
        let mut pb = look_alikes(measured, None);
        pb.candidates[1].scales_bed_mass = false;
        let sigma = pb.meas_std_w.clone();
        // the noisiest probe in the middle of the range, so the pair's fit sits inside it
        for (k, p) in pb.candidates[1].probes.iter_mut().enumerate() {
            p.delta_w = sigma.iter().map(|s| 0.3 * s).collect();
            p.run_std_w = sigma.iter().map(|s| if k == 1 { 3.0 } else { 0.5 } * s).collect();
        }
        let all = [true; 5];
        let single = pb.chi2_of(&[(0, 1.0)], &all);
        let pair = pb.chi2_of(&[(0, 1.0), (1, 1.75)], &all);
        assert!(pair < single - LRT_1PCT, "the noise alone beats the likelihood-ratio step: {single} -> {pair}");
        assert!(pb.signature_resolved(0, 1.0) && !pb.signature_resolved(1, 1.75));
        let (scores, v) = select(&pb);
        let noisy_pair = scores.iter().find(|m| m.label == "shape+density").unwrap();
        assert!(noisy_pair.p_value >= P_CONSISTENT && noisy_pair.effects.iter().all(|e| !e.at_bound) && !noisy_pair.resolved, "{noisy_pair:?}");
        assert!(noisy_pair.chi2 < scores.iter().find(|m| m.label == "shape").unwrap().chi2 - LRT_1PCT, "{scores:?}");
        assert_eq!((v.kind.clone(), v.models.clone()), (VerdictKind::Named, vec!["shape".to_string()]), "{v:?}");
    }
}
