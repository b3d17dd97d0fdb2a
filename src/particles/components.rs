//! Particle components. SI units throughout; vectors are world-frame `glam::DVec3`.

use bevy_ecs::prelude::*;
use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

/// Marks a spherical particle. Requires the whole state, so a bare `Particle` spawn is complete.
#[derive(Component, Clone, Copy, Debug, Default)]
#[require(ParticleIndex, Position, Velocity, AngularVelocity, Orientation, MaterialId)]
pub struct Particle;

/// Dense index of the particle in [`crate::particles::ParticleCache`] (0..n, assigned at spawn).
#[derive(Component, Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ParticleIndex(pub u32);

/// Centre position \[m\].
#[derive(Component, Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Position(pub DVec3);

/// Linear velocity \[m/s\]; a half-step value v^{k-1/2} between steps (Yade's leapfrog).
#[derive(Component, Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Velocity(pub DVec3);

/// Angular velocity \[rad/s\]; a half-step value like [`Velocity`].
#[derive(Component, Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AngularVelocity(pub DVec3);

/// Orientation (unit quaternion, body → world).
#[derive(Component, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Orientation(pub DQuat);

impl Default for Orientation {
    fn default() -> Self {
        Self(DQuat::IDENTITY)
    }
}

/// Sphere radius \[m\].
#[derive(Component, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Radius(pub f64);

/// Mass \[kg\] = 4/3 π r³ ρ.
#[derive(Component, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mass(pub f64);

/// Scalar moment of inertia \[kg·m²\] = 2/5 m r² (a sphere).
#[derive(Component, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Inertia(pub f64);

/// Index into [`crate::materials::Materials`].
#[derive(Component, Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MaterialId(pub u16);

/// A particle whose velocity is prescribed (Yade's `fixed=True`): forces are recorded but do not
/// change its velocity; it still moves by x += v·dt and turns by ω·dt.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct Kinematic;

/// Mass of a sphere of radius `r` \[m\] and density `rho` \[kg/m³\].
pub fn sphere_mass(radius_m: f64, density_kg_m3: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * radius_m.powi(3) * density_kg_m3
}
