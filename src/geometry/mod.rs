//! Drum and agitator geometry: analytic shapes, wall entities, and the scene's drum and agitator.

pub mod agitator;
pub mod drum;
pub mod shapes;
pub mod walls;

pub use shapes::{Nearest, Shape};
pub use walls::{Agitator, BodyShape, WallEntry, WallKind, WallPart, Walls};
