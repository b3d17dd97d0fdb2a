//! Bed snapshots: the complete dynamic state (particles, contacts, law history, agitator angle, clock),
//! so that every speed starts from the same deposited, bonded bed, and later runs skip deposition.
//!
//! Restoring is exact: the state a step reads is restored bit for bit. The Verlet list is rebuilt on the
//! next step; that changes which non-touching candidate pairs are listed but not the physics, because
//! forces are summed per particle in partner order and only over real contacts.

use bevy_ecs::prelude::*;
use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::collision::{NeighborList, PairContacts, Touch, WallContacts};
use crate::contact_laws::ActiveLaw;
use crate::dynamics::StepControl;
use crate::geometry::Agitator;
use crate::particles::{AngularVelocity, Orientation, ParticleIndex, Position, Velocity};
use crate::sim::Sim;

/// Version of the snapshot layout; bump it when the layout or the physics that produced it changes, the order
/// of its floating-point operations included: it keys the bed and run caches, which must not hand a newer
/// engine the results of another realization.
/// 5: `coh_frict` on a scene without the moment law saves its history without the reference orientation.
pub const SNAPSHOT_FORMAT: u32 = 5;

/// One particle's dynamic state.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct ParticleState {
    pub pos: DVec3,
    pub vel: DVec3,
    pub ang_vel: DVec3,
    pub ori: DQuat,
}

/// A saved bed.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Snapshot {
    pub format: u32,
    /// Hash of everything that determined this state (see [`crate::protocol::bed_key`]).
    pub key: u64,
    pub law: String,
    pub particles: Vec<ParticleState>,
    /// Particle contacts, real or held by an effect (a liquid bridge), in pair order: pair, touch state,
    /// held flag, last normal (the next step's previous normal).
    pub pairs: Vec<[u32; 2]>,
    pub pair_touch: Vec<u8>,
    pub pair_held: Vec<bool>,
    pub pair_normal: Vec<DVec3>,
    /// Wall contacts, in list order (sorted by particle): particle, wall part, touch state, last normal.
    pub wall_particle: Vec<u32>,
    pub wall_ids: Vec<u16>,
    pub wall_touch: Vec<u8>,
    pub wall_normal: Vec<DVec3>,
    /// The law's history for the slots above (postcard bytes of (pair, wall) vectors).
    pub history: Vec<u8>,
    pub agitator_angle_rad: f64,
    pub step: u64,
    pub time_s: f64,
}

fn touch_from(b: u8) -> Touch {
    match b {
        1 => Touch::New,
        2 => Touch::Existing,
        _ => Touch::None,
    }
}

impl Snapshot {
    /// Capture the state of `sim` after a completed step.
    pub fn capture(sim: &mut Sim, key: u64) -> Snapshot {
        let mut q = sim.world.query::<(&ParticleIndex, &Position, &Velocity, &AngularVelocity, &Orientation)>();
        let mut particles: Vec<(u32, ParticleState)> =
            q.iter(&sim.world).map(|(i, x, v, w, o)| (i.0, ParticleState { pos: x.0, vel: v.0, ang_vel: w.0, ori: o.0 })).collect();
        particles.sort_by_key(|p| p.0);
        let law = *sim.world.resource::<ActiveLaw>();
        let angle = sim.world.query::<&Agitator>().iter(&sim.world).next().map(|a| a.angle_rad).unwrap_or(0.0);
        // The live pair entries, sorted by pair (a restored list must be sorted for the rebuild's merge);
        // the history is saved for the same entries in the same order by the law.
        let pc = sim.world.resource::<PairContacts>();
        let mut keep: Vec<usize> = (0..pc.len()).filter(|&k| pc.touch[k].is_real() || pc.held[k]).collect();
        keep.sort_unstable_by_key(|&k| pc.pair[k]);
        let pairs = keep.iter().map(|&k| pc.pair[k]).collect();
        let pair_touch = keep.iter().map(|&k| pc.touch[k] as u8).collect();
        let pair_held = keep.iter().map(|&k| pc.held[k]).collect();
        let pair_normal = keep.iter().map(|&k| pc.contact[k].normal).collect();
        let wc = sim.world.resource::<WallContacts>();
        let ctl = sim.world.resource::<StepControl>();
        Snapshot {
            format: SNAPSHOT_FORMAT,
            key,
            law: law.name.to_string(),
            particles: particles.into_iter().map(|p| p.1).collect(),
            pairs,
            pair_touch,
            pair_held,
            pair_normal,
            wall_particle: wc.particle.clone(),
            wall_ids: wc.wall.clone(),
            wall_touch: wc.touch.iter().map(|t| *t as u8).collect(),
            wall_normal: wc.contact.iter().map(|c| c.normal).collect(),
            history: (law.save_history)(&sim.world, Some(&keep)),
            agitator_angle_rad: angle,
            step: ctl.step,
            time_s: ctl.time_s,
        }
    }

    /// Put this state into `sim` (built from the same scene).
    pub fn restore(&self, sim: &mut Sim) -> Result<(), String> {
        let law = *sim.world.resource::<ActiveLaw>();
        if law.name != self.law {
            return Err(format!("snapshot was made with contact law {:?}, the scene uses {:?}", self.law, law.name));
        }
        let mut q = sim.world.query::<(&ParticleIndex, &mut Position, &mut Velocity, &mut AngularVelocity, &mut Orientation)>();
        let n = q.iter(&sim.world).count();
        if n != self.particles.len() {
            return Err(format!("snapshot holds {} particles, the scene has {n}", self.particles.len()));
        }
        let m = self.wall_particle.len();
        if self.wall_ids.len() != m || self.wall_touch.len() != m || self.wall_normal.len() != m {
            return Err("snapshot's wall-contact arrays differ in length".to_string());
        }
        if self.wall_particle.windows(2).any(|w| w[0] > w[1]) || self.wall_particle.last().is_some_and(|&p| p as usize >= n) {
            return Err(format!("snapshot's wall contacts are not sorted by particle 0..{n}"));
        }
        let parts = sim.world.resource::<crate::geometry::Walls>().list.len();
        if let Some(id) = self.wall_ids.iter().find(|&&id| id as usize >= parts) {
            return Err(format!("snapshot names wall part {id}, the scene has {parts}"));
        }
        let k = self.pairs.len();
        if self.pair_touch.len() != k || self.pair_held.len() != k || self.pair_normal.len() != k {
            return Err("snapshot's pair-contact arrays differ in length".to_string());
        }
        if self.pairs.windows(2).any(|w| w[0] >= w[1]) || self.pairs.iter().any(|p| p[0] >= p[1] || p[1] as usize >= n) {
            return Err(format!("snapshot's pair contacts are not sorted distinct pairs i < j < {n}"));
        }
        for (i, mut x, mut v, mut w, mut o) in q.iter_mut(&mut sim.world) {
            let s = &self.particles[i.0 as usize];
            x.0 = s.pos;
            v.0 = s.vel;
            w.0 = s.ang_vel;
            o.0 = s.ori;
        }
        {
            let mut list = sim.world.resource_mut::<NeighborList>();
            list.pairs = self.pairs.clone();
            list.force_rebuild = true;
            list.remap = None;
        }
        *sim.world.resource_mut::<PairContacts>() = PairContacts {
            pair: self.pairs.clone(),
            touch: self.pair_touch.iter().map(|&b| touch_from(b)).collect(),
            held: self.pair_held.clone(),
            contact: self
                .pair_normal
                .iter()
                .map(|&n| crate::collision::PairPoint { normal: n, overlap_m: 0.0 })
                .collect(),
            // No stale forces: the step recomputes every one.
            out: vec![crate::collision::SlotForce::default(); k],
            of_slot: (0..k as u32).collect(),
            ..Default::default()
        };
        {
            let mut wc = WallContacts {
                start: Vec::new(),
                particle: self.wall_particle.clone(),
                wall: self.wall_ids.clone(),
                touch: self.wall_touch.iter().map(|&b| touch_from(b)).collect(),
                contact: self
                    .wall_normal
                    .iter()
                    .map(|&n| crate::collision::ContactPoint { normal: n, normal_prev: n, overlap_m: 0.0 })
                    .collect(),
                force: vec![DVec3::ZERO; m],
                moment: vec![DVec3::ZERO; m],
                point: vec![DVec3::ZERO; m],
                new_slots: Vec::new(),
                remap: (0..m as u32).collect(),
            };
            wc.index_by_particle(n);
            *sim.world.resource_mut::<WallContacts>() = wc;
        }
        (law.load_history)(&mut sim.world, &self.history, (self.pairs.len(), m))?;
        for mut a in sim.world.query::<&mut Agitator>().iter_mut(&mut sim.world) {
            a.angle_rad = self.agitator_angle_rad;
        }
        let mut ctl = sim.world.resource_mut::<StepControl>();
        ctl.step = self.step;
        ctl.time_s = self.time_s;
        Ok(())
    }

    /// Write atomically (temporary file, then rename).
    pub fn save(&self, path: &std::path::Path) -> Result<(), String> {
        let bytes = postcard::to_stdvec(self).map_err(|e| format!("cannot encode snapshot: {e}"))?;
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        }
        crate::protocol::report::write_atomic(path, &bytes)
    }

    /// Read a snapshot and check its format and key.
    pub fn load(path: &std::path::Path, expected_key: u64) -> Result<Snapshot, String> {
        let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let s: Snapshot =
            postcard::from_bytes(&bytes).map_err(|e| format!("{} is not a grist snapshot or is corrupt: {e}", path.display()))?;
        if s.format != SNAPSHOT_FORMAT {
            return Err(format!("{}: snapshot format {} but this grist writes format {SNAPSHOT_FORMAT}", path.display(), s.format));
        }
        if s.key != expected_key {
            return Err(format!("{}: snapshot key {:016x} does not match the scene ({expected_key:016x}): stale", path.display(), s.key));
        }
        Ok(s)
    }
}
