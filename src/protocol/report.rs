//! The run report: bed facts, deposition, power per speed next to the measurements; as a printed table,
//! `power.csv` and `report.json` (schema in the README).

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::run::{DepositionStats, SpeedResult};
use crate::geometry::drum::{cross_section_below_m2, drum_volume_m3};
use crate::particles::ParticleCache;
use crate::scene::Scene;

/// Facts about the deposited bed.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct BedFacts {
    pub particle_count: usize,
    pub bed_mass_kg: f64,
    /// Σ particle volumes \[m³\].
    pub solid_volume_m3: f64,
    /// Height of the bed surface above the trough bottom \[m\]: the median, over d_max × d_max columns
    /// (x, y) that hold particles, of the highest particle top in the column (robust to the few grains
    /// that rest on blades above the bed).
    pub fill_height_m: f64,
    /// Drum volume below the bed surface / drum volume.
    pub fill_fraction: f64,
    /// Solid volume / bulk volume below the surface.
    pub packing_fraction: f64,
    pub drum_volume_m3: f64,
}

impl BedFacts {
    /// Measure the bed in `cache`.
    pub fn measure(scene: &Scene, cache: &ParticleCache) -> Self {
        let d = &scene.file.drum;
        let mass: f64 = cache.mass.iter().sum();
        let solid: f64 = cache.radius.iter().map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3)).sum();
        let col = scene.file.particles.diameter_max_m;
        let mut columns: std::collections::BTreeMap<(i64, i64), f64> = std::collections::BTreeMap::new();
        for (p, r) in cache.pos.iter().zip(&cache.radius) {
            let key = ((p.x / col).floor() as i64, (p.y / col).floor() as i64);
            let top = columns.entry(key).or_insert(f64::NEG_INFINITY);
            *top = top.max(p.z + r);
        }
        let mut tops: Vec<f64> = columns.into_values().collect();
        tops.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
        let top = if tops.is_empty() { -d.trough_radius_m } else { tops[tops.len() / 2] };
        let bulk = d.length_m * cross_section_below_m2(d, top);
        let vol = drum_volume_m3(d);
        BedFacts {
            particle_count: cache.len(),
            bed_mass_kg: mass,
            solid_volume_m3: solid,
            fill_height_m: top + d.trough_radius_m,
            fill_fraction: bulk / vol,
            packing_fraction: if bulk > 0.0 { solid / bulk } else { 0.0 },
            drum_volume_m3: vol,
        }
    }
}

/// One row of the comparison.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SpeedRow {
    #[serde(flatten)]
    pub sim: SpeedResult,
    pub measured_power_w: Option<f64>,
    pub paper_simulated_power_w: Option<f64>,
    /// (simulated − measured) / measured.
    pub rel_error_vs_measured: Option<f64>,
}

/// Everything `grist run` reports (`report.json`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RunReport {
    pub grist_version: String,
    pub scene: String,
    pub scene_file: String,
    pub contact_law: String,
    pub threads: usize,
    pub dt_s: f64,
    pub critical_dt_s: f64,
    pub bed: BedFacts,
    pub deposition: DepositionStats,
    pub speeds: Vec<SpeedRow>,
    /// Wall-clock time of the mixing runs together \[s\] (speeds run at once overlap, so this is less
    /// than the sum of the speeds' `wall_time_s`; after `grist resume`, the time since resuming). Each
    /// speed's own `particle_steps_per_s` was measured while it shared the machine with the others.
    #[serde(default)]
    pub mixing_wall_time_s: f64,
    /// How many speeds ran at once (1: one after another).
    #[serde(default = "one")]
    pub speeds_at_once: usize,
}

impl RunReport {
    /// Assemble the report, pairing each speed with the scene's measurements at the same speed.
    pub fn new(scene: &Scene, law: &str, threads: usize, bed: BedFacts, deposition: DepositionStats, results: Vec<SpeedResult>) -> Self {
        let exp = scene.file.experiment.as_ref();
        let speeds = results
            .into_iter()
            .map(|r| {
                let point = exp.and_then(|e| e.points.iter().find(|p| (p.rev_per_s - r.rev_per_s).abs() < 1e-9));
                let measured = point.map(|p| p.measured_power_w);
                SpeedRow {
                    rel_error_vs_measured: measured.map(|m| (r.observed_power_w - m) / m),
                    measured_power_w: measured,
                    paper_simulated_power_w: point.and_then(|p| p.paper_simulated_power_w),
                    sim: r,
                }
            })
            .collect();
        RunReport {
            grist_version: env!("CARGO_PKG_VERSION").to_string(),
            scene: scene.file.name.clone(),
            scene_file: scene.path.display().to_string(),
            contact_law: law.to_string(),
            threads,
            dt_s: scene.dt_s(),
            critical_dt_s: scene.critical_dt_s(),
            bed,
            deposition,
            speeds,
            mixing_wall_time_s: 0.0,
            speeds_at_once: 1,
        }
    }

    /// The table printed by `grist run`.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let b = &self.bed;
        s += &format!(
            "scene {} ({}), law {}, {} particles, bed {:.3} kg, fill height {:.1} mm, fill {:.1}% of {:.1} dm³ (packing {:.2})\n",
            self.scene,
            self.scene_file,
            self.contact_law,
            b.particle_count,
            b.bed_mass_kg,
            b.fill_height_m * 1e3,
            b.fill_fraction * 100.0,
            b.drum_volume_m3 * 1e3,
            b.packing_fraction
        );
        let d = &self.deposition;
        s += &format!(
            "dt {:.4e} s ({:.2} of critical {:.4e} s); deposition {:.3} s simulated, unbalanced force {:.2e}{}{}, {} bonds\n",
            self.dt_s,
            self.dt_s / self.critical_dt_s,
            self.critical_dt_s,
            d.time_s,
            d.final_unbalanced_force,
            if d.reached_target { "" } else { " (time cap reached first)" },
            if d.from_cache { ", from cache" } else { "" },
            d.bonds_at_activation
        );
        s += "rev/s | power W (± std of window means) | torque N·m | paper-style W (dropped/samples) | measured W | paper sim. W | rel. error | wedged grains\n";
        for r in &self.speeds {
            let x = &r.sim;
            let opt = |v: Option<f64>| v.map(|v| format!("{v:.2}")).unwrap_or_else(|| "-".into());
            if x.observed_power_w != x.power_w {
                s += &format!("{:5.2} | reported by the instrument (observation effects): {:.2} W\n", x.rev_per_s, x.observed_power_w);
            }
            s += &format!(
                "{:5.2} | {:8.2} ± {:>6} ({} × {:.1} s) | {:8.4} | {:>7} ({}/{}) | {:>7} | {:>7} | {:>7} | {:6.1}\n",
                x.rev_per_s,
                x.power_w,
                x.power_std_w.map(|v| format!("{v:.2}")).unwrap_or_else(|| "n/a".into()),
                x.windows,
                x.window_s,
                x.torque_nm,
                opt(x.paper_style_power_w),
                x.paper_samples_dropped,
                x.paper_samples,
                opt(r.measured_power_w),
                opt(r.paper_simulated_power_w),
                r.rel_error_vs_measured.map(|e| format!("{:+.1}%", e * 100.0)).unwrap_or_else(|| "-".into()),
                x.wedged_particles_mean
            );
        }
        if self.mixing_wall_time_s > 0.0 {
            let sim_s: f64 = self.speeds.iter().map(|r| r.sim.wall_time_s).sum();
            s += &format!(
                "mixing: {} speeds in {:.1} s wall on {} threads, {} at a time (the speeds' own times add up to {:.1} s)\n",
                self.speeds.len(),
                self.mixing_wall_time_s,
                self.threads,
                self.speeds_at_once,
                sim_s
            );
        }
        s
    }

    /// Write `power.csv` and `report.json` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<(), String> {
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        let mut csv = String::from(
            "rev_per_s,power_w,power_std_w,torque_nm,paper_style_power_w,measured_power_w,paper_simulated_power_w,rel_error_vs_measured,observed_power_w\n",
        );
        for r in &self.speeds {
            let o = |v: Option<f64>| v.map(|v| format!("{v}")).unwrap_or_default();
            csv += &format!(
                "{},{},{},{},{},{},{},{},{}\n",
                r.sim.rev_per_s,
                r.sim.power_w,
                o(r.sim.power_std_w),
                r.sim.torque_nm,
                o(r.sim.paper_style_power_w),
                o(r.measured_power_w),
                o(r.paper_simulated_power_w),
                o(r.rel_error_vs_measured),
                r.sim.observed_power_w
            );
        }
        write_atomic(&dir.join("power.csv"), csv.as_bytes())?;
        let json = serde_json::to_string_pretty(self).map_err(|e| format!("cannot encode report: {e}"))?;
        write_atomic(&dir.join("report.json"), json.as_bytes())
    }
}

fn one() -> usize {
    1
}

/// Write a file through a temporary name and a rename, so readers never see half a file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let tmp = path.with_extension("tmp");
    let mut f = std::fs::File::create(&tmp).map_err(|e| format!("cannot create {}: {e}", tmp.display()))?;
    f.write_all(bytes).map_err(|e| format!("cannot write {}: {e}", tmp.display()))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(|e| format!("cannot move {} into place: {e}", tmp.display()))
}
