//! grist: a discrete-element (DEM) engine for granular mixers, built on bevy_ecs.
//!
//! Particles, drum walls and agitator parts are entities; one step is an ordered schedule of system sets
//! (see [`schedule`]); contact laws are plugins ([`contact_laws`]); scenes are RON files ([`scene`]);
//! optional physical effects the discrepancy workflow can add are plugins too ([`effects`]);
//! the run protocol of the founding paper (deposition, cohesion activation, mixing at each speed) is in
//! [`protocol`].

pub mod bonds;
pub mod cli;
pub mod collision;
pub mod contact_laws;
pub mod core;
pub mod discovery;
pub mod dynamics;
pub mod effects;
pub mod geometry;
pub mod materials;
pub mod measurement;
pub mod output;
pub mod particles;
pub mod plot;
pub mod protocol;
pub mod scene;
pub mod schedule;
pub mod sim;
pub mod sweep;

pub use sim::{Sim, SimPlugin};
