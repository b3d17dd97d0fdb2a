//! Checkpoints of a whole run: the bonded bed, the speeds already done, and the state part-way through
//! each speed that was running (several run at once), so `grist resume` continues bitwise-identically to
//! an uninterrupted run.
//!
//! The file (postcard) carries a format version, grist's version and a hash of the whole scene file; it
//! is written atomically (temporary file, then rename). A checkpoint of another format, of a changed
//! scene, or a damaged file is refused with a message saying which — never resumed silently.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::report::BedFacts;
use super::run::{DepositionStats, MixProgress, RunPlan, SpeedResult, fnv1a};
use super::snapshot::Snapshot;
use crate::scene::Scene;

/// Version of the checkpoint layout; bump it when the layout or the meaning of a field changes.
pub const CHECKPOINT_FORMAT: u32 = 4;

/// First bytes of every checkpoint file.
const MAGIC: &[u8; 8] = b"GRISTCKP";

/// A resumable run.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Checkpoint {
    pub format: u32,
    pub grist_version: String,
    /// The scene file it was made from, and the hash of its contents (RON-serialised).
    pub scene_path: PathBuf,
    pub scene_hash: u64,
    pub plan: RunPlan,
    pub deposition: DepositionStats,
    pub bed: BedFacts,
    pub bed_snapshot: Snapshot,
    /// The result of each of the plan's speeds, in the plan's order (None: not finished).
    pub completed: Vec<Option<SpeedResult>>,
    /// The states part-way through speeds, with the speed's index in the plan.
    pub current: Vec<(usize, Snapshot, MixProgress)>,
}

/// Hash of everything in a scene (any change makes a checkpoint stale).
pub fn scene_hash(scene: &Scene) -> u64 {
    fnv1a(ron::to_string(&scene.file).expect("scene serialises").as_bytes())
}

impl Checkpoint {
    pub fn new(
        scene: &Scene,
        plan: &RunPlan,
        deposition: &DepositionStats,
        bed: &BedFacts,
        bed_snapshot: &Snapshot,
        completed: &[Option<SpeedResult>],
        current: Vec<(usize, Snapshot, MixProgress)>,
    ) -> Self {
        Self {
            format: CHECKPOINT_FORMAT,
            grist_version: env!("CARGO_PKG_VERSION").to_string(),
            scene_path: scene.path.clone(),
            scene_hash: scene_hash(scene),
            plan: plan.clone(),
            deposition: deposition.clone(),
            bed: bed.clone(),
            bed_snapshot: bed_snapshot.clone(),
            completed: completed.to_vec(),
            current,
        }
    }

    /// Write atomically.
    pub fn save(&self, path: &Path) -> Result<(), String> {
        let mut bytes = MAGIC.to_vec();
        bytes.extend(self.format.to_le_bytes());
        bytes.extend(postcard::to_stdvec(self).map_err(|e| format!("cannot encode checkpoint: {e}"))?);
        if let Some(dir) = path.parent()
            && !dir.as_os_str().is_empty()
        {
            std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        }
        super::report::write_atomic(path, &bytes)
    }

    /// Read a checkpoint; the format is checked before anything else is decoded.
    pub fn load(path: &Path) -> Result<Self, String> {
        let bytes = std::fs::read(path).map_err(|e| format!("cannot read checkpoint {}: {e}", path.display()))?;
        if bytes.len() < 12 || &bytes[..8] != MAGIC {
            return Err(format!("{} is not a grist checkpoint (no GRISTCKP header)", path.display()));
        }
        let format = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if format != CHECKPOINT_FORMAT {
            return Err(format!("{}: checkpoint format {format}, this grist reads format {CHECKPOINT_FORMAT}", path.display()));
        }
        let c: Checkpoint =
            postcard::from_bytes(&bytes[12..]).map_err(|e| format!("{}: the checkpoint is corrupt or truncated ({e})", path.display()))?;
        let n = c.plan.speeds_rev_per_s.len();
        let consistent = c.completed.len() == n
            && c.plan.measure_revs.len() == n
            && c.current.iter().all(|(k, s, p)| {
                *k < n && c.completed[*k].is_none() && s.key == c.bed_snapshot.key && p.rev_per_s == c.plan.speeds_rev_per_s[*k]
            });
        if !consistent {
            return Err(format!(
                "{}: the checkpoint is inconsistent (its speeds do not match its plan, or its states come from different beds)",
                path.display()
            ));
        }
        Ok(c)
    }

    /// Refuse to resume with a scene that differs from the one the checkpoint was made from.
    pub fn check_scene(&self, scene: &Scene, path: &Path) -> Result<(), String> {
        let h = scene_hash(scene);
        if h != self.scene_hash {
            return Err(format!(
                "{}: stale checkpoint — the scene {} changed since it was written (hash {h:016x}, checkpoint {:016x})",
                path.display(),
                scene.path.display(),
                self.scene_hash
            ));
        }
        Ok(())
    }
}
