//! Contact storage owned by the core: which candidate pairs and wall slots touch, their geometry, and
//! the forces the contact law wrote for them this step. Law-specific history lives beside it, in
//! [`crate::contact_laws::ContactHistory`], aligned slot for slot.
//!
//! Layout (STYLE.md "contacts live in a resource"): particle pairs are the slots of the Verlet list
//! ([`crate::collision::NeighborList::pairs`]); wall contacts are [`WALL_SLOTS`] fixed slots per particle.
//! Both are flat arrays, so the hot loops run over dense memory and the force reduction visits every
//! contact of a particle in one fixed order, whatever the thread count.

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

/// Wall-contact slots per particle. A sphere touching more wall parts at once than this is reported as
/// a blow-up. Four is the most the drum allows: trough, end wall, blade and arm near an end.
pub const WALL_SLOTS: usize = 4;

/// Marker of a free wall slot.
pub const NO_WALL: u16 = u16::MAX;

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

/// Particle–particle contact state, one entry per Verlet-list slot.
#[derive(Resource, Default, Debug, Clone)]
pub struct PairContacts {
    pub touch: Vec<Touch>,
    /// This step's normal and overlap, and last step's normal (narrow phase).
    pub contact: Vec<ContactPoint>,
    /// The law's output per slot; zero for slots without a contact, so the force reduction can add
    /// every incident slot without looking at `touch`.
    pub out: Vec<SlotForce>,
    /// Real contacts dropped by a Verlet rebuild because their pair left the list (must stay 0).
    pub lost: u64,
    /// Slots whose contact was created this step, ascending (the bond system visits only these).
    pub new_slots: Vec<u32>,
}

impl PairContacts {
    /// Resize every per-slot array to `n` slots (new slots: no contact).
    pub fn resize(&mut self, n: usize) {
        self.touch.resize(n, Touch::None);
        self.contact.resize(n, ContactPoint::default());
        self.out.resize(n, SlotForce::default());
    }

    /// Number of real contacts.
    pub fn count_real(&self) -> usize {
        self.touch.iter().filter(|t| t.is_real()).count()
    }
}

/// Particle–wall contact state: slots `p*WALL_SLOTS .. (p+1)*WALL_SLOTS` belong to particle p.
#[derive(Resource, Default, Debug, Clone)]
pub struct WallContacts {
    /// Wall id of the slot, or [`NO_WALL`].
    pub wall: Vec<u16>,
    pub touch: Vec<Touch>,
    /// This step's normal (from the wall to the particle) and overlap.
    pub contact: Vec<ContactPoint>,
    /// Force on the particle \[N\] (the wall gets the opposite).
    pub force: Vec<DVec3>,
    /// Law moment on the particle \[N·m\], lever arm excluded (the wall gets the opposite).
    pub moment: Vec<DVec3>,
    /// Contact point of this step's law evaluation \[m\] (for lever arms after the particle moved).
    pub point: Vec<DVec3>,
    /// Wall slots whose contact was created this step, ascending.
    pub new_slots: Vec<u32>,
}

impl WallContacts {
    /// Resize to `n` particles (new slots are free).
    pub fn resize(&mut self, n: usize) {
        let m = n * WALL_SLOTS;
        self.wall.resize(m, NO_WALL);
        self.touch.resize(m, Touch::None);
        self.contact.resize(m, ContactPoint::default());
        self.force.resize(m, DVec3::ZERO);
        self.moment.resize(m, DVec3::ZERO);
        self.point.resize(m, DVec3::ZERO);
    }

    /// Number of real wall contacts.
    pub fn count_real(&self) -> usize {
        self.touch.iter().filter(|t| t.is_real()).count()
    }
}
