//! Particles: components, the dense per-step cache, and the seeded initial cloud.

pub mod cache;
pub mod components;
pub mod generate;

pub use cache::ParticleCache;
pub use components::*;
