//! `--set PATH=V1,V2,…`: one sweep axis, and how a value is put into a scene at a dotted path.
//!
//! Paths follow the scene file: `materials[0].friction_angle_deg`, `particles.count`,
//! `time_step.Fixed.dt_s` (an enum variant is one path step), `agitator.blade_outer_radius_m`.
//! `effects.NAME` switches the library effect NAME on at the value (or replaces its value).
//! Values are numbers, booleans or words (strings); a list value is written in brackets, `[0.5,1.0]`.

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::scene::schema::{EffectSpec, SceneFile};

/// One axis of the grid.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Axis {
    pub path: String,
    pub values: Vec<Value>,
}

/// Parse `PATH=V1,V2,…`. Commas inside brackets belong to a list value.
pub fn parse_axis(s: &str) -> Result<Axis, String> {
    let (path, values) = s.split_once('=').ok_or_else(|| format!("--set {s:?}: expected PATH=V1,V2,…"))?;
    let path = path.trim();
    if path.is_empty() {
        return Err(format!("--set {s:?}: the path is empty"));
    }
    let mut items = Vec::new();
    let (mut depth, mut start) = (0i32, 0usize);
    for (i, c) in values.char_indices() {
        match c {
            '[' => depth += 1,
            ']' => depth -= 1,
            ',' if depth == 0 => {
                items.push(&values[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    items.push(&values[start..]);
    let values: Vec<Value> = items.into_iter().map(str::trim).filter(|v| !v.is_empty()).map(parse_value).collect();
    if values.is_empty() {
        return Err(format!("--set {path}: no values given"));
    }
    Ok(Axis { path: path.to_string(), values })
}

/// A number, boolean or JSON list if it reads as one, otherwise a word.
fn parse_value(v: &str) -> Value {
    serde_json::from_str(v).unwrap_or_else(|_| Value::String(v.to_string()))
}

/// `base` with every (path, value) of `settings` applied, checked against the schema.
pub fn apply(base: &SceneFile, settings: &[(String, Value)]) -> Result<SceneFile, String> {
    let mut doc = serde_json::to_value(base).map_err(|e| format!("cannot represent the scene: {e}"))?;
    for (path, value) in settings {
        if let Some(name) = path.strip_prefix("effects.") {
            let v = value.as_f64().ok_or_else(|| format!("--set {path}: an effect value must be a number, got {value}"))?;
            set_effect(&mut doc, name, v);
        } else {
            *slot(&mut doc, path)? = value.clone();
        }
    }
    let mut file: SceneFile = serde_path_to_error::deserialize(doc).map_err(|e| {
        let at = e.path().to_string();
        format!("--set: {at}: {}", e.into_inner())
    })?;
    // The law's free-form parameters survive JSON only approximately; keep the original unless swept.
    if !settings.iter().any(|(p, _)| p.starts_with("contact_law.params")) {
        file.contact_law.params = base.contact_law.params.clone();
    }
    Ok(file)
}

/// Switch effect `name` on at `value` in the scene document (or change its value).
fn set_effect(doc: &mut Value, name: &str, value: f64) {
    let Value::Object(scene) = doc else { return };
    // an empty list is not serialised, so the field may be missing
    let list = scene.entry("effects").or_insert_with(|| Value::Array(Vec::new()));
    let Value::Array(list) = list else { return };
    match list.iter_mut().find(|e| e.get("name").and_then(Value::as_str) == Some(name)) {
        Some(e) => e["value"] = serde_json::json!(value),
        None => list.push(serde_json::to_value(EffectSpec { name: name.to_string(), value }).expect("effect serialises")),
    }
}

/// The JSON value at `path`, which must already exist (a sweep varies fields, it does not invent them).
fn slot<'a>(doc: &'a mut Value, path: &str) -> Result<&'a mut Value, String> {
    let mut here = doc;
    let mut walked = String::new();
    for step in steps(path)? {
        let next_walked = match &step {
            Step::Field(f) if walked.is_empty() => f.clone(),
            Step::Field(f) => format!("{walked}.{f}"),
            Step::Index(i) => format!("{walked}[{i}]"),
        };
        here = match step {
            Step::Field(f) => match here {
                Value::Object(map) => {
                    let known: Vec<String> = map.keys().cloned().collect();
                    map.get_mut(&f).ok_or_else(|| {
                        format!(
                            "--set {path}: {} has no field {f:?}; it has: {}",
                            if walked.is_empty() { "the scene" } else { &walked },
                            known.join(", ")
                        )
                    })?
                }
                Value::Null => return Err(format!("--set {path}: {walked} is not set in the base scene (None)")),
                _ => return Err(format!("--set {path}: {walked} is a value, not a block with fields")),
            },
            Step::Index(i) => match here {
                Value::Array(list) => {
                    let n = list.len();
                    list.get_mut(i).ok_or_else(|| format!("--set {path}: {walked} has {n} entries, index {i} is out of range"))?
                }
                _ => return Err(format!("--set {path}: {walked} is not a list")),
            },
        };
        walked = next_walked;
    }
    Ok(here)
}

enum Step {
    Field(String),
    Index(usize),
}

fn steps(path: &str) -> Result<Vec<Step>, String> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (name, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if name.is_empty() && out.is_empty() {
            return Err(format!("--set {path}: empty path step"));
        }
        if !name.is_empty() {
            out.push(Step::Field(name.to_string()));
        }
        while let Some(r) = rest.strip_prefix('[') {
            let close = r.find(']').ok_or_else(|| format!("--set {path}: unclosed '['"))?;
            let i: usize = r[..close].trim().parse().map_err(|_| format!("--set {path}: {:?} is not a list index", &r[..close]))?;
            out.push(Step::Index(i));
            rest = &r[close + 1..];
        }
        if !rest.is_empty() {
            return Err(format!("--set {path}: unexpected {rest:?} after an index"));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_parses_numbers_words_and_lists() {
        let a = parse_axis("mixing.speeds_rev_per_s=[0.5,1.0],[1.5]").unwrap();
        assert_eq!(a.values.len(), 2);
        assert_eq!(a.values[0], serde_json::json!([0.5, 1.0]));
        let b = parse_axis("particles.material = grain, steel").unwrap();
        assert_eq!(b.path, "particles.material");
        assert_eq!(b.values, vec![Value::String("grain".into()), Value::String("steel".into())]);
        assert!(parse_axis("nopath").is_err());
        assert!(parse_axis("a=").is_err());
    }

    #[test]
    fn effects_can_be_set_by_name_or_by_path_and_other_fields_survive() {
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/drum_slice.ron")).unwrap();
        let base = crate::scene::parse_scene(&text, std::path::Path::new("drum_slice.ron")).unwrap();
        let one = apply(&base, &[("effects.rolling_resistance".into(), serde_json::json!(0.1))]).unwrap();
        assert_eq!(one.effects, vec![EffectSpec { name: "rolling_resistance".into(), value: 0.1 }]);
        // by path on the list the first setting made, then by name again: both edits are kept
        let two = apply(
            &base,
            &[
                ("effects.rolling_resistance".into(), serde_json::json!(0.1)),
                ("effects[0].value".into(), serde_json::json!(0.2)),
                ("effects.density_scale".into(), serde_json::json!(1.5)),
                ("mixing.damping".into(), serde_json::json!(0.05)),
            ],
        )
        .unwrap();
        assert_eq!(two.effects[0].value, 0.2);
        assert_eq!(two.effects[1], EffectSpec { name: "density_scale".into(), value: 1.5 });
        assert_eq!(two.mixing.damping, 0.05);
        let mut expect = base.clone();
        expect.effects = two.effects.clone();
        expect.mixing.damping = 0.05;
        assert_eq!(two, expect, "nothing else changes");
    }
}
