//! Collision detection: Verlet list (broad phase), exact geometry (narrow phase), contact storage.

pub mod contacts;
pub mod geom;
pub mod narrow_phase;
pub mod neighbor_list;

pub use contacts::{BODY1, ContactPoint, NO_ENTRY, PairContacts, PairIncidence, SlotForce, Touch, WallContacts};
pub use geom::ContactGeom;
pub use neighbor_list::NeighborList;
