//! Measured power per speed: from a scene's `experiment` block or a CSV `rev_per_s,power_w[,power_std_w]`;
//! optionally the weighed charge, as the experiment block's `bed_mass_kg` or a CSV row
//! `bed_mass_kg,MASS[,STD]` (the one measurement that tells a density deficit from effects of the same
//! power signature, see [`crate::discovery::fit::MassObservation`]); optionally the power under another
//! [`Condition`] at some of the measured speeds, as CSV rows `dry_power_w,REV,POWER[,STD]` (the same bed
//! with the grains dried) and `shaft_power_w,REV,POWER[,STD]` (the shaft torque times ω, from a torque
//! transducer): the measurements the workflow advises when two effects look alike in power alone.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::scene::Scene;

/// One measured speed with its one-sigma uncertainty.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MeasuredPoint {
    pub rev_per_s: f64,
    pub power_w: f64,
    pub std_w: f64,
    /// True when σ was not given and the default 3 % + 0.5 W was assumed.
    pub std_assumed: bool,
}

/// The weighed charge with its one-sigma uncertainty.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct MeasuredMass {
    pub mass_kg: f64,
    pub std_kg: f64,
    /// True when σ was not given and [`default_mass_std_kg`] was assumed.
    pub std_assumed: bool,
}

/// A measurement condition beside the moist bed's electrical power: what it switches off.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Condition {
    /// The same charge with the grains dried: liquid bridges vanish (effects whose library entry
    /// `vanishes_when_dry`), everything else stays — an idealisation: in the grist model drying leaves the
    /// calibrated CohFrictMat bond (the baseline) as it is.
    Dry,
    /// The shaft power itself (torque transducer × ω): no observation effect (drive losses) enters it.
    Shaft,
}

impl Condition {
    pub const ALL: [Condition; 2] = [Condition::Dry, Condition::Shaft];

    /// The first column of its CSV rows.
    pub fn row(self) -> &'static str {
        match self {
            Condition::Dry => "dry_power_w",
            Condition::Shaft => "shaft_power_w",
        }
    }

    /// Whether an effect acts on a power measured under this condition: an engine effect (`engine`) or an
    /// observation effect, that vanishes when the grains are dried or not. The one rule the fit, the twin
    /// and the surrogate share.
    pub fn keeps(self, engine: bool, vanishes_when_dry: bool) -> bool {
        match self {
            Condition::Dry => !vanishes_when_dry,
            Condition::Shaft => engine,
        }
    }

    /// What it measures, for reports.
    pub fn describe(self) -> &'static str {
        match self {
            Condition::Dry => "power with the grains dried",
            Condition::Shaft => "shaft power (torque transducer)",
        }
    }
}

/// What a synthetic measurement holds beside the power per speed (`grist twin`, the surrogate's draws): the
/// weighed charge, and at every speed the power with the grains dried and at the shaft.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ExtraMeasurements {
    pub weigh_charge: bool,
    pub dry_grains: bool,
    pub shaft_torque: bool,
}

/// Power measured under a [`Condition`] at one of the measured speeds.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ConditionPoint {
    pub condition: Condition,
    pub rev_per_s: f64,
    pub power_w: f64,
    pub std_w: f64,
    /// True when σ was not given and the default 3 % + 0.5 W was assumed.
    pub std_assumed: bool,
}

/// Everything a measurement file (or scene) gives: the power per speed, the weighed charge, and the power
/// under other conditions.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Measurements {
    pub points: Vec<MeasuredPoint>,
    pub mass: Option<MeasuredMass>,
    pub conditions: Vec<ConditionPoint>,
}

/// σ assumed for a weighed charge that gives none: 2 % (the charge as loaded; moisture lost while mixing
/// and grains left in the drum are not weighed).
pub fn default_mass_std_kg(mass_kg: f64) -> f64 {
    0.02 * mass_kg.abs()
}

/// The lightest charge accepted \[kg\]: 1 mg (below it the assumed σ could round to 0).
pub const MIN_MASS_KG: f64 = 1e-6;

/// The first column of the CSV row that carries the weighed charge.
pub const MASS_ROW: &str = "bed_mass_kg";

/// σ assumed when a measurement gives none: 3 % of the value plus 0.5 W.
pub fn default_std_w(power_w: f64) -> f64 {
    0.03 * power_w.abs() + 0.5
}

/// The scene's `experiment` points.
pub fn from_scene(scene: &Scene) -> Result<Vec<MeasuredPoint>, String> {
    let e = scene.file.experiment.as_ref().ok_or_else(|| {
        format!("{}: the scene has no `experiment` block; give the measurements with --measured FILE", scene.path.display())
    })?;
    Ok(e.points
        .iter()
        .map(|p| MeasuredPoint {
            rev_per_s: p.rev_per_s,
            power_w: p.measured_power_w,
            std_w: p.measured_power_std_w.unwrap_or_else(|| default_std_w(p.measured_power_w)),
            std_assumed: p.measured_power_std_w.is_none(),
        })
        .collect())
}

/// The scene's weighed charge (`experiment.bed_mass_kg`), if it states one.
pub fn mass_from_scene(scene: &Scene) -> Option<MeasuredMass> {
    let e = scene.file.experiment.as_ref()?;
    let m = e.bed_mass_kg?;
    Some(MeasuredMass {
        mass_kg: m,
        std_kg: e.bed_mass_std_kg.unwrap_or_else(|| default_mass_std_kg(m)),
        std_assumed: e.bed_mass_std_kg.is_none(),
    })
}

/// The scene's other-condition points (`experiment.dry_points`, `experiment.shaft_points`; validated with
/// the scene: at measured speeds, each once).
pub fn conditions_from_scene(scene: &Scene) -> Vec<ConditionPoint> {
    let Some(e) = scene.file.experiment.as_ref() else { return Vec::new() };
    [(&e.dry_points, Condition::Dry), (&e.shaft_points, Condition::Shaft)]
        .into_iter()
        .flat_map(|(list, condition)| {
            list.iter().map(move |p| ConditionPoint {
                condition,
                rev_per_s: p.rev_per_s,
                power_w: p.measured_power_w,
                std_w: p.measured_power_std_w.unwrap_or_else(|| default_std_w(p.measured_power_w)),
                std_assumed: p.measured_power_std_w.is_none(),
            })
        })
        .collect()
}

/// Parse a measurement CSV: the speeds, the weighed charge if a `bed_mass_kg,MASS[,STD]` row gives it, and
/// the power under other conditions (`dry_power_w,REV,POWER[,STD]`, `shaft_power_w,REV,POWER[,STD]`; REV
/// must be one of the measured speeds, each condition once per speed). A header line (`rev_per_s,...`) is
/// optional; `#` starts a comment. Errors name the file, the line and the column.
pub fn parse_csv(text: &str, path: &Path) -> Result<Measurements, String> {
    let at = |line: usize, msg: String| format!("{}:{line}: {msg}", path.display());
    let mut out: Vec<MeasuredPoint> = Vec::new();
    let mut mass: Option<MeasuredMass> = None;
    // with their line numbers: the speeds are checked once every power row is read
    let mut conditions: Vec<(usize, ConditionPoint)> = Vec::new();
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        let l = raw.split('#').next().unwrap_or("").trim();
        if l.is_empty() {
            continue;
        }
        let cols: Vec<&str> = l.split(',').map(str::trim).collect();
        if out.is_empty() && cols[0].eq_ignore_ascii_case("rev_per_s") {
            continue;
        }
        if cols[0].eq_ignore_ascii_case(MASS_ROW) {
            if mass.is_some() {
                return Err(at(line, format!("a second {MASS_ROW} row (the charge is weighed once)")));
            }
            if !(2..=3).contains(&cols.len()) {
                return Err(at(line, format!("expected {MASS_ROW},mass_kg[,std_kg], got {} columns", cols.len())));
            }
            let positive = |c: usize, name: &str| -> Result<f64, String> {
                let v: f64 =
                    cols[c].parse().map_err(|_| at(line, format!("{MASS_ROW} row, column {name}: {:?} is not a number", cols[c])))?;
                if v.is_finite() && v > 0.0 {
                    Ok(v)
                } else {
                    Err(at(line, format!("{MASS_ROW} row, column {name}: must be finite and > 0, got {v}")))
                }
            };
            let m = positive(1, "mass_kg")?;
            if m < MIN_MASS_KG {
                return Err(at(line, format!("{MASS_ROW} row, column mass_kg: must be at least {MIN_MASS_KG} kg, got {m}")));
            }
            mass = Some(if cols.len() == 3 && !cols[2].is_empty() {
                MeasuredMass { mass_kg: m, std_kg: positive(2, "std_kg")?, std_assumed: false }
            } else {
                MeasuredMass { mass_kg: m, std_kg: default_mass_std_kg(m), std_assumed: true }
            });
            continue;
        }
        if let Some(condition) = Condition::ALL.into_iter().find(|c| cols[0].eq_ignore_ascii_case(c.row())) {
            let row = condition.row();
            if !(3..=4).contains(&cols.len()) {
                return Err(at(line, format!("expected {row},rev_per_s,power_w[,power_std_w], got {} columns", cols.len())));
            }
            let field = |msg: String| at(line, format!("{row} row, {msg}"));
            let (rev_per_s, power_w) = (finite(&cols, 1, "rev_per_s", &field)?, finite(&cols, 2, "power_w", &field)?);
            let (std_w, std_assumed) = power_sigma(&cols, 3, power_w, &field)?;
            if conditions.iter().any(|(_, c)| c.condition == condition && c.rev_per_s == rev_per_s) {
                return Err(at(line, format!("a second {row} row at {rev_per_s} rev/s")));
            }
            conditions.push((line, ConditionPoint { condition, rev_per_s, power_w, std_w, std_assumed }));
            continue;
        }
        if !(2..=3).contains(&cols.len()) {
            return Err(at(line, format!("expected rev_per_s,power_w[,power_std_w], got {} columns", cols.len())));
        }
        let field = |msg: String| at(line, msg);
        let speed = finite(&cols, 0, "rev_per_s", &field)?;
        let power = finite(&cols, 1, "power_w", &field)?;
        if speed <= 0.0 {
            return Err(at(line, format!("column rev_per_s: speeds must be > 0, got {speed}")));
        }
        if let Some(prev) = out.last()
            && speed <= prev.rev_per_s
        {
            return Err(at(line, format!("column rev_per_s: speeds must increase strictly, got {speed} after {}", prev.rev_per_s)));
        }
        let (std_w, std_assumed) = power_sigma(&cols, 2, power, &field)?;
        out.push(MeasuredPoint { rev_per_s: speed, power_w: power, std_w, std_assumed });
    }
    if out.is_empty() {
        return Err(format!("{}: no measurements (expected lines rev_per_s,power_w[,power_std_w])", path.display()));
    }
    // a condition's power is compared with the simulation at that speed: it must be a measured one
    if let Some((line, c)) = conditions.iter().find(|(_, c)| !out.iter().any(|p| p.rev_per_s == c.rev_per_s)) {
        return Err(at(
            *line,
            format!(
                "{} row, column rev_per_s: {} rev/s is not one of the measured speeds ({})",
                c.condition.row(),
                c.rev_per_s,
                out.iter().map(|p| p.rev_per_s.to_string()).collect::<Vec<_>>().join(", ")
            ),
        ));
    }
    Ok(Measurements { points: out, mass, conditions: conditions.into_iter().map(|(_, c)| c).collect() })
}

/// Column `c` of a CSV row as a finite number; `field` turns "column NAME: problem" into the error (file,
/// line, row kind).
fn finite(cols: &[&str], c: usize, name: &str, field: &dyn Fn(String) -> String) -> Result<f64, String> {
    let v: f64 = cols[c].parse().map_err(|_| field(format!("column {name}: {:?} is not a number", cols[c])))?;
    if v.is_finite() { Ok(v) } else { Err(field(format!("column {name}: must be finite, got {v}"))) }
}

/// The optional σ in column `c` (> 0) of a power row, or the assumed 3 % + 0.5 W of `power_w`; (σ, assumed).
fn power_sigma(cols: &[&str], c: usize, power_w: f64, field: &dyn Fn(String) -> String) -> Result<(f64, bool), String> {
    if cols.len() <= c || cols[c].is_empty() {
        return Ok((default_std_w(power_w), true));
    }
    let s = finite(cols, c, "power_std_w", field)?;
    if s <= 0.0 {
        return Err(field(format!("column power_std_w: must be > 0, got {s}")));
    }
    Ok((s, false))
}

/// Read a measurement CSV file (see [`parse_csv`]).
pub fn read_csv(path: &Path) -> Result<Measurements, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read measurements {}: {e}", path.display()))?;
    parse_csv(&text, path)
}

/// Write measurements as CSV (what `grist twin` produces): the speeds, the weighed charge if given, then
/// the other conditions' rows.
pub fn to_csv(m: &Measurements) -> String {
    let mut s = String::from("rev_per_s,power_w,power_std_w\n");
    for p in &m.points {
        s += &format!("{},{},{}\n", p.rev_per_s, p.power_w, p.std_w);
    }
    if let Some(m) = &m.mass {
        s += &format!("{MASS_ROW},{},{}\n", m.mass_kg, m.std_kg);
    }
    for c in &m.conditions {
        s += &format!("{},{},{},{}\n", c.condition.row(), c.rev_per_s, c.power_w, c.std_w);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_with_and_without_sigma() {
        let p = parse_csv("rev_per_s,power_w,power_std_w\n0.5, 10, 1\n1.0,20\n", Path::new("m.csv")).unwrap().points;
        assert_eq!(p.len(), 2);
        assert!(!p[0].std_assumed && p[0].std_w == 1.0);
        assert!(p[1].std_assumed && (p[1].std_w - 1.1).abs() < 1e-12);
        let e = parse_csv("1.0,5\n0.5,3\n", Path::new("m.csv")).unwrap_err();
        assert!(e.contains("m.csv:2") && e.contains("increase"), "{e}");
        assert!(parse_csv("", Path::new("m.csv")).unwrap_err().contains("no measurements"));
        assert!(parse_csv("0.5,NaN\n", Path::new("m.csv")).unwrap_err().contains("finite"));
    }

    #[test]
    fn csv_with_the_weighed_charge() {
        let Measurements { points: p, mass: m, .. } =
            parse_csv("rev_per_s,power_w\n0.5,10\nbed_mass_kg, 4.2, 0.05\n1.0,20\n", Path::new("m.csv")).unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!(m, Some(MeasuredMass { mass_kg: 4.2, std_kg: 0.05, std_assumed: false }));
        let m = parse_csv("0.5,10\nbed_mass_kg,4\n", Path::new("m.csv")).unwrap().mass;
        assert!(m.is_some_and(|m| m.std_assumed && (m.std_kg - 0.08).abs() < 1e-12));
        assert_eq!(parse_csv("0.5,10\n", Path::new("m.csv")).unwrap().mass, None);
        let e = parse_csv("0.5,10\nbed_mass_kg,-1\n", Path::new("m.csv")).unwrap_err();
        assert!(e.contains("m.csv:2") && e.contains("mass_kg") && e.contains("> 0"), "{e}");
        let e = parse_csv("0.5,10\nbed_mass_kg,5e-324\n", Path::new("m.csv")).unwrap_err();
        assert!(e.contains("at least"), "{e}");
        let e = parse_csv("0.5,10\nbed_mass_kg,4\nbed_mass_kg,4\n", Path::new("m.csv")).unwrap_err();
        assert!(e.contains("m.csv:3") && e.contains("second"), "{e}");
        // round trip (σ written out, so given on reading)
        let p: Vec<MeasuredPoint> = p.into_iter().map(|x| MeasuredPoint { std_assumed: false, ..x }).collect();
        let mass = MeasuredMass { mass_kg: 4.25, std_kg: 0.085, std_assumed: false };
        let all = Measurements { points: p, mass: Some(mass), conditions: vec![] };
        assert_eq!(parse_csv(&to_csv(&all), Path::new("m.csv")).unwrap(), all);
    }

    #[test]
    fn csv_with_dried_grains_and_shaft_power() {
        let text = "0.5,10\n1.0,20,0.4\ndry_power_w,1.0,15,0.3\nshaft_power_w,0.5,9\n";
        let m = parse_csv(text, Path::new("m.csv")).unwrap();
        assert_eq!(m.points.len(), 2);
        assert_eq!(
            m.conditions[0],
            ConditionPoint { condition: Condition::Dry, rev_per_s: 1.0, power_w: 15.0, std_w: 0.3, std_assumed: false }
        );
        assert!(
            m.conditions[1].condition == Condition::Shaft && m.conditions[1].std_assumed && (m.conditions[1].std_w - 0.77).abs() < 1e-12
        );
        // a condition at a speed the power was not measured at, named with its line
        let e = parse_csv("0.5,10\ndry_power_w,0.7,5\n1.0,20\n", Path::new("m.csv")).unwrap_err();
        assert!(e.contains("m.csv:2") && e.contains("dry_power_w") && e.contains("0.7 rev/s is not one of the measured speeds"), "{e}");
        let e = parse_csv("0.5,10\nshaft_power_w,0.5,5\nshaft_power_w,0.5,6\n", Path::new("m.csv")).unwrap_err();
        assert!(e.contains("m.csv:3") && e.contains("second shaft_power_w"), "{e}");
        let e = parse_csv("0.5,10\ndry_power_w,0.5\n", Path::new("m.csv")).unwrap_err();
        assert!(e.contains("m.csv:2") && e.contains("columns"), "{e}");
        let e = parse_csv("0.5,10\ndry_power_w,0.5,4,-1\n", Path::new("m.csv")).unwrap_err();
        assert!(e.contains("power_std_w") && e.contains("> 0"), "{e}");
        // round trip (σ written out, so given on reading)
        let mut m = m;
        m.conditions[1].std_assumed = false;
        m.points.iter_mut().for_each(|p| p.std_assumed = false);
        assert_eq!(parse_csv(&to_csv(&m), Path::new("m.csv")).unwrap(), m);
    }
}
