//! Contact storage owned by the core: which particle pairs and wall parts touch, their geometry, and
//! the forces the contact law wrote for them this step. Law-specific history lives beside it, in
//! [`crate::contact_laws::ContactHistory`], aligned entry for entry.
//!
//! Layout (STYLE.md "contacts live in a resource"): both kinds are compact lists of the contacts that
//! exist — [`PairContacts`], indexed from the Verlet slots, and [`WallContacts`], sorted by particle —
//! as flat arrays, so the hot loops stream dense memory, a grain's storage follows its real contacts
//! rather than its candidates, and the force reduction visits every contact of a particle in one fixed
//! order, whatever the thread count.

use bevy_ecs::prelude::*;
use glam::DVec3;

/// What the narrow phase stores for a real contact: the current normal (from body 1 to body 2) and
/// overlap. The rest of Yade's ScGeom (contact point, shear increment, rotation axes) follows from these,
/// the previous normal and the bodies' velocities, and is evaluated where the law needs it
/// ([`crate::collision::geom`]), so the hot loops stream 32 bytes per contact instead of 160.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactPoint {
    pub normal: DVec3,
    /// The normal of the previous step (equal to `normal` on a new contact), for Yade's `rotate`.
    pub normal_prev: DVec3,
    /// u_n \[m\], > 0 when overlapping.
    pub overlap_m: f64,
}

/// Whether a slot holds a real contact (Yade's `isReal`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u8)]
pub enum Touch {
    /// No contact.
    #[default]
    None = 0,
    /// Created this step (Yade's `isFresh`): its law history must be initialised.
    New = 1,
    /// Existed on the previous step.
    Existing = 2,
}

impl Touch {
    /// True for a real contact.
    #[inline]
    pub fn is_real(self) -> bool {
        self != Touch::None
    }
}

/// Force and torque a particle-pair contact applies this step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SlotForce {
    /// Force on body 2 (the higher index) \[N\]; body 1 gets the opposite.
    pub force2: DVec3,
    /// Torque on body 1 \[N·m\], lever arm and law moment included. Body 2's follows without storage:
    /// t2 = (x1 − x2) × f2 − t1 (the two lever arms meet at the contact point).
    pub torque1: DVec3,
}

/// Marker of a Verlet slot without a contact entry ([`PairContacts::of_slot`]).
pub const NO_ENTRY: u32 = u32::MAX;

/// Particle–particle contacts: one entry per pair that touches (or that an effect holds, see `held`),
/// not one per Verlet candidate — about 1.2–1.8 entries per grain against 3.2 candidates in the drum.
///
/// Entries are sorted by pair after each Verlet rebuild; contacts created between rebuilds are
/// appended in the order the narrow phase found them, and a contact that ends keeps its entry (touch
/// `None`, force zero) until the next rebuild, so its pair gets the same entry back if it touches again.
/// Law history ([`crate::contact_laws::ContactHistory::pair`]) is aligned entry for entry.
#[derive(Resource, Default, Debug, Clone)]
pub struct PairContacts {
    /// The two particles, i < j.
    pub pair: Vec<[u32; 2]>,
    pub touch: Vec<Touch>,
    /// Kept by an effect after the contact ended (a liquid bridge of `capillary_cohesion`): the entry
    /// survives rebuilds and the effect writes its force into `out`.
    pub held: Vec<bool>,
    /// This step's normal and overlap, and last step's normal (narrow phase).
    pub contact: Vec<ContactPoint>,
    /// The law's output per entry; zero for entries without a contact (unless held), so the force
    /// reduction can add every entry of a particle without looking at `touch`.
    pub out: Vec<SlotForce>,
    /// Per Verlet slot, its entry or [`NO_ENTRY`].
    pub of_slot: Vec<u32>,
    /// Real contacts dropped by a Verlet rebuild because their pair left the list (must stay 0).
    pub lost: u64,
    /// Entries whose contact was created this step, ascending (the bond system visits only these).
    pub new_slots: Vec<u32>,
    /// Set on the step of a Verlet rebuild: new entry → its entry before the rebuild.
    pub remap: Option<Vec<u32>>,
}

impl PairContacts {
    /// Number of entries.
    pub fn len(&self) -> usize {
        self.pair.len()
    }

    /// True without entries.
    pub fn is_empty(&self) -> bool {
        self.pair.is_empty()
    }

    /// Append an entry for `pair` (no force yet) and return its index.
    pub fn push(&mut self, pair: [u32; 2], touch: Touch, contact: ContactPoint) -> u32 {
        if self.pair.len() == self.pair.capacity() {
            // grow by a sixteenth, not Vec's doubling: these arrays are most of a large run's memory
            let more = self.pair.len() / 16 + 64;
            self.pair.reserve_exact(more);
            self.touch.reserve_exact(more);
            self.held.reserve_exact(more);
            self.contact.reserve_exact(more);
            self.out.reserve_exact(more);
        }
        self.pair.push(pair);
        self.touch.push(touch);
        self.held.push(false);
        self.contact.push(contact);
        self.out.push(SlotForce::default());
        (self.pair.len() - 1) as u32
    }

    /// Number of real contacts.
    pub fn count_real(&self) -> usize {
        self.touch.iter().filter(|t| t.is_real()).count()
    }

    /// The entry of the real contact between particles i < j, if any.
    pub fn find(&self, i: u32, j: u32) -> Option<usize> {
        (0..self.len()).find(|&k| self.pair[k] == [i, j] && self.touch[k].is_real())
    }
}

/// Particle–wall contacts: a compact list of the contacts that exist, sorted by particle, so that a
/// grain away from the walls (most of them) costs one index and nothing else.
///
/// Particle p's entries are `start[p]..start[p+1]`: the contacts it kept from the last step, in their old
/// order, then those created this step, in the order the detection found them. The list is rebuilt by
/// every detection; `remap` says where each entry was before, so law history can follow it.
#[derive(Resource, Default, Debug, Clone)]
pub struct WallContacts {
    /// Length particles + 1.
    pub start: Vec<u32>,
    /// The particle of each entry.
    pub particle: Vec<u32>,
    /// The wall part of each entry.
    pub wall: Vec<u16>,
    /// `New` or `Existing` after detection; the law sets `None` on a contact it ends (dropped at the
    /// next detection).
    pub touch: Vec<Touch>,
    /// This step's normal (from the wall to the particle) and overlap.
    pub contact: Vec<ContactPoint>,
    /// Force on the particle \[N\] (the wall gets the opposite).
    pub force: Vec<DVec3>,
    /// Law moment on the particle \[N·m\], lever arm excluded (the wall gets the opposite).
    pub moment: Vec<DVec3>,
    /// Contact point of this step's law evaluation \[m\] (for lever arms after the particle moved).
    pub point: Vec<DVec3>,
    /// Entries created this step, ascending.
    pub new_slots: Vec<u32>,
    /// Per entry, its index before this step's detection, or [`crate::collision::neighbor_list::NO_SLOT`] for a new contact.
    pub remap: Vec<u32>,
}

impl WallContacts {
    /// Number of entries.
    pub fn len(&self) -> usize {
        self.particle.len()
    }

    /// True when no particle touches a wall.
    pub fn is_empty(&self) -> bool {
        self.particle.is_empty()
    }

    /// The entries of particle `p` (empty before the first detection).
    #[inline]
    pub fn of(&self, p: usize) -> std::ops::Range<usize> {
        match (self.start.get(p), self.start.get(p + 1)) {
            (Some(&a), Some(&b)) => a as usize..b as usize,
            _ => 0..0,
        }
    }

    /// Number of real wall contacts.
    pub fn count_real(&self) -> usize {
        self.touch.iter().filter(|t| t.is_real()).count()
    }

    /// `start` for `n` particles from `particle`, which must be sorted.
    pub fn index_by_particle(&mut self, n: usize) {
        let mut start = vec![0u32; n + 1];
        for &p in &self.particle {
            start[p as usize + 1] += 1;
        }
        for p in 0..n {
            start[p + 1] += start[p];
        }
        self.start = start;
    }
}
