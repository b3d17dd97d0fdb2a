//! Scene errors: every one names the file, and where it can, the line, column and field path.

use std::fmt;
use std::path::PathBuf;

/// A scene that cannot be run, with enough context to fix it.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    /// The scene file (or `<memory>` for scenes built in code).
    pub file: PathBuf,
    /// 1-based line and column, when the error has a place in the text.
    pub position: Option<(usize, usize)>,
    /// Dotted field path such as `particles.diameter_min_m`; empty for whole-file errors.
    pub field: String,
    /// What is wrong and what is expected.
    pub message: String,
}

impl SceneError {
    /// An error about a field's value (found after parsing).
    pub fn field(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self { file: PathBuf::from("<memory>"), position: None, field: field.into(), message: message.into() }
    }

    /// Attach the file name (errors are created before the caller knows it).
    pub fn in_file(mut self, file: impl Into<PathBuf>) -> Self {
        self.file = file.into();
        self
    }
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some((line, col)) = self.position {
            write!(f, ":{line}:{col}")?;
        }
        if self.field.is_empty() { write!(f, ": {}", self.message) } else { write!(f, ": {}: {}", self.field, self.message) }
    }
}

impl std::error::Error for SceneError {}

/// Collects value errors so that `grist check` can report all of them at once.
#[derive(Default, Debug)]
pub struct Problems {
    pub errors: Vec<SceneError>,
}

impl Problems {
    /// Record an error at `field` unless `ok`.
    pub fn require(&mut self, ok: bool, field: &str, message: impl FnOnce() -> String) {
        if !ok {
            self.errors.push(SceneError::field(field, message()));
        }
    }

    /// `value` must be finite and > 0.
    pub fn positive(&mut self, field: &str, value: f64) {
        self.require(value.is_finite() && value > 0.0, field, || format!("must be a finite number > 0, got {value}"));
    }

    /// `value` must be finite and ≥ 0.
    pub fn non_negative(&mut self, field: &str, value: f64) {
        self.require(value.is_finite() && value >= 0.0, field, || format!("must be a finite number >= 0, got {value}"));
    }

    /// `value` must be finite and within [lo, hi].
    pub fn within(&mut self, field: &str, value: f64, lo: f64, hi: f64) {
        self.require(value.is_finite() && value >= lo && value <= hi, field, || format!("must be within [{lo}, {hi}], got {value}"));
    }
}
