//! `grist collect DIR`: merge every finished case's `report.json` into `DIR/results.csv`, one row per case
//! and speed, with the case's axis values as leading columns.

use std::path::{Path, PathBuf};

use super::Manifest;
use crate::protocol::report::{RunReport, write_atomic};

/// What `collect` found.
#[derive(Debug, Clone, PartialEq)]
pub struct Collected {
    pub csv: PathBuf,
    pub rows: usize,
    pub done: Vec<usize>,
    /// Cases without a report (not run yet, still running, or failed: see their `log.txt`).
    pub missing: Vec<usize>,
}

/// Merge the reports of the sweep in `dir`. A report that exists but does not parse is an error
/// naming it (a half-written report cannot occur: reports are written atomically).
pub fn collect(dir: &Path) -> Result<Collected, String> {
    let (m, dir) = Manifest::load(dir)?;
    let mut header: Vec<String> = vec!["case".into()];
    header.extend(m.axes.iter().map(|a| a.path.clone()));
    header.extend(
        [
            "rev_per_s",
            "power_w",
            "observed_power_w",
            "power_std_w",
            "torque_nm",
            "measured_power_w",
            "rel_error_vs_measured",
            "bed_mass_kg",
            "bonds_at_end",
            "measure_revs",
            "steps",
            "wall_time_s",
        ]
        .map(String::from),
    );
    let mut csv = header.iter().map(|h| csv_field(h)).collect::<Vec<_>>().join(",") + "\n";
    let (mut rows, mut done, mut missing) = (0, Vec::new(), Vec::new());
    for c in &m.cases {
        let path = dir.join(&c.dir).join("report.json");
        if !path.exists() {
            missing.push(c.index);
            continue;
        }
        let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let report: RunReport = serde_json::from_str(&text).map_err(|e| format!("{}: not a grist run report: {e}", path.display()))?;
        for s in &report.speeds {
            let mut f: Vec<String> = vec![c.index.to_string()];
            f.extend(c.settings.iter().map(|(_, v)| csv_field(&value_text(v))));
            let r = &s.sim;
            f.extend([
                num(r.rev_per_s),
                num(r.power_w),
                num(r.observed_power_w),
                opt(r.power_std_w),
                num(r.torque_nm),
                opt(s.measured_power_w),
                opt(s.rel_error_vs_measured),
                num(report.bed.bed_mass_kg),
                r.bonds_at_end.to_string(),
                num(r.measure_revs),
                r.steps.to_string(),
                num(r.wall_time_s),
            ]);
            csv += &(f.join(",") + "\n");
            rows += 1;
        }
        done.push(c.index);
    }
    if done.is_empty() {
        return Err(format!("{}: none of the {} cases has a report.json yet; run them first", dir.display(), m.cases.len()));
    }
    let out = dir.join("results.csv");
    write_atomic(&out, csv.as_bytes())?;
    Ok(Collected { csv: out, rows, done, missing })
}

fn value_text(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn num(x: f64) -> String {
    format!("{x}")
}

fn opt(x: Option<f64>) -> String {
    x.map(num).unwrap_or_default()
}

/// RFC 4180: quote a field holding a comma, quote or newline.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}
