//! Collision detection: Verlet list (broad phase), exact geometry (narrow phase), contact storage.

pub mod contacts;
pub mod geom;
pub mod narrow_phase;
pub mod neighbor_list;

pub use contacts::{BODY1, ContactPoint, NO_ENTRY, PairContacts, PairIncidence, PairPoint, SlotForce, Touch, WallContacts, pair_normal_overlap};
pub use geom::ContactGeom;
pub use neighbor_list::NeighborList;
