//! Parameter sweeps: expand a grid of scene variants into independent, addressable cases that run
//! anywhere (`grist run DIR --case K`), emit job lists for GNU parallel or a Slurm job array, and
//! collect every case's report into one CSV.
//!
//! A sweep folder holds `sweep.json` (the manifest), one `case_K/` per case with its `scene.ron`, and,
//! after the runs, `case_K/report.json`. Cases are numbered in grid order: the last `--set` varies fastest.

pub mod collect;
pub mod emit;
pub mod set;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::contact_laws::LawRegistry;
use crate::protocol::report::write_atomic;
use crate::scene::{Scene, load_scene};

pub use collect::collect;
pub use set::{Axis, parse_axis};

/// File name of the manifest inside a sweep folder.
pub const MANIFEST: &str = "sweep.json";

/// The manifest of a sweep folder.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Manifest {
    pub grist_version: String,
    /// The scene the cases vary.
    pub base_scene: PathBuf,
    pub axes: Vec<Axis>,
    pub cases: Vec<Case>,
}

/// One case: a folder with its scene, and the value each axis takes in it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Case {
    pub index: usize,
    /// Folder name inside the sweep folder (`case_007`).
    pub dir: String,
    /// (path, value) per axis, in axis order.
    pub settings: Vec<(String, serde_json::Value)>,
}

impl Manifest {
    /// Read `DIR/sweep.json` (or the manifest file itself).
    pub fn load(dir_or_file: &Path) -> Result<(Self, PathBuf), String> {
        let (dir, file) = if dir_or_file.is_dir() {
            (dir_or_file.to_path_buf(), dir_or_file.join(MANIFEST))
        } else {
            (dir_or_file.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from(".")), dir_or_file.to_path_buf())
        };
        let text = std::fs::read_to_string(&file)
            .map_err(|e| format!("{}: cannot read the sweep manifest ({e}); is this a folder written by `grist sweep`?", file.display()))?;
        let m: Manifest = serde_json::from_str(&text).map_err(|e| format!("{}: not a valid sweep manifest: {e}", file.display()))?;
        Ok((m, dir))
    }

    /// The case with index `k`, or an error listing the valid range.
    pub fn case(&self, k: usize, dir: &Path) -> Result<&Case, String> {
        self.cases.get(k).ok_or_else(|| {
            format!("--case {k}: {} has {} cases, numbered 0 to {}", dir.display(), self.cases.len(), self.cases.len().saturating_sub(1))
        })
    }
}

/// Expand the grid of `axes` over `base`, validate every case, and write the sweep folder.
/// Nothing is written unless every case is a valid scene.
pub fn write_sweep(base: &Scene, axes: &[Axis], out: &Path) -> Result<Manifest, String> {
    if axes.is_empty() {
        return Err("--set: give at least one PATH=V1,V2,…".into());
    }
    for (k, a) in axes.iter().enumerate() {
        if axes[..k].iter().any(|b| b.path == a.path) {
            return Err(format!("--set {}: the same path is set twice", a.path));
        }
    }
    if out.join(MANIFEST).exists() {
        // Old case folders could hold reports of other settings, which `collect` would then merge.
        return Err(format!("{} already holds a sweep; choose another --out or remove it first", out.display()));
    }
    let n: usize = axes.iter().map(|a| a.values.len()).product();
    let width = (n.saturating_sub(1)).to_string().len().max(3);
    let registry = LawRegistry::default();
    let mut cases = Vec::with_capacity(n);
    let mut scenes = Vec::with_capacity(n);
    for index in 0..n {
        // Mixed-radix digits, last axis fastest.
        let mut rest = index;
        let mut picks = vec![0; axes.len()];
        for (a, pick) in axes.iter().zip(picks.iter_mut()).rev() {
            *pick = rest % a.values.len();
            rest /= a.values.len();
        }
        let settings: Vec<(String, serde_json::Value)> =
            axes.iter().zip(&picks).map(|(a, &p)| (a.path.clone(), a.values[p].clone())).collect();
        let file = set::apply(&base.file, &settings)?;
        let dir = format!("case_{index:0width$}");
        let scene = Scene { file, path: out.join(&dir).join("scene.ron") };
        if let Some(e) = scene.validate(&registry).into_iter().next() {
            return Err(format!("case {index} ({}): {}: {}", describe(&settings), e.field, e.message));
        }
        scenes.push(scene);
        cases.push(Case { index, dir, settings });
    }
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    for (case, scene) in cases.iter().zip(&scenes) {
        let dir = out.join(&case.dir);
        std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        let body = ron::ser::to_string_pretty(&scene.file, ron::ser::PrettyConfig::default().struct_names(true))
            .map_err(|e| format!("cannot write the scene of case {}: {e}", case.index))?;
        let text = format!("// Written by `grist sweep`: {} with {}.\n{body}\n", base.path.display(), describe(&case.settings));
        write_atomic(&scene.path, text.as_bytes())?;
        // The written text must load back to the same scene (catches a field the RON writer cannot express).
        let back = load_scene(&scene.path).map_err(|e| e.to_string())?;
        if back.file != scene.file {
            return Err(format!("{}: the written scene does not read back identically", scene.path.display()));
        }
    }
    let manifest = Manifest { grist_version: env!("CARGO_PKG_VERSION").into(), base_scene: base.path.clone(), axes: axes.to_vec(), cases };
    let json = serde_json::to_string_pretty(&manifest).map_err(|e| format!("cannot encode the manifest: {e}"))?;
    write_atomic(&out.join(MANIFEST), json.as_bytes())?;
    Ok(manifest)
}

/// `path = value, path = value`.
pub fn describe(settings: &[(String, serde_json::Value)]) -> String {
    settings.iter().map(|(p, v)| format!("{p} = {v}")).collect::<Vec<_>>().join(", ")
}
