//! `power.svg` / `power.png` of a discovery: measured (with 1σ error bars), baseline and corrected power.

use std::path::{Path, PathBuf};

use plotters::style::RGBColor;

use super::Discovery;
use crate::plot::{Series, save};

/// Write `power.svg` (and `power.png` when a font is available); returns the files written.
pub fn power_plot(d: &Discovery, dir: &Path) -> Result<Vec<PathBuf>, String> {
    let measured: Vec<(f64, f64)> = d.residuals.rows.iter().map(|r| (r.rev_per_s, r.measured_w)).collect();
    let err: Vec<f64> = d.residuals.rows.iter().map(|r| r.measured_std_w).collect();
    let baseline: Vec<(f64, f64)> = d.residuals.rows.iter().map(|r| (r.rev_per_s, r.simulated_w)).collect();
    let corrected: Vec<(f64, f64)> = d.table.iter().map(|r| (r.rev_per_s, r.corrected_w)).collect();
    let corrected_label =
        format!("corrected ({})", d.corrected_effects.iter().map(|e| format!("{} = {}", e.name, e.value)).collect::<Vec<_>>().join(", "));
    let mut series = vec![
        Series { label: "measured", color: RGBColor(20, 20, 20), points: measured, err, dashed: false },
        Series { label: "baseline model", color: RGBColor(200, 60, 40), points: baseline, err: vec![], dashed: true },
    ];
    if !corrected.is_empty() {
        series.push(Series { label: &corrected_label, color: RGBColor(30, 100, 200), points: corrected, err: vec![], dashed: false });
    }
    let title = format!("{}: mixing power, verdict {:?}", d.scene, d.verdict.kind);
    save(dir, "power", &title, "agitator speed [rev/s]", "power [W]", &series)
}
