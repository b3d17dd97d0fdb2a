//! Scenes: the RON schema, loading with precise errors, validation, and derived quantities.

pub mod error;
pub mod load;
pub mod schema;

pub use error::SceneError;
pub use load::{Scene, load_scene, parse_scene};
pub use schema::SceneFile;
