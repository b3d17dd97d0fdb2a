//! `density_scale`: the mass deficit of upscaled spheres.
//!
//! The paper replaces ~2 mm millet grains by 9–11 mm spheres and keeps the grain density, so its bed of
//! 3713 spheres weighs ~4 kg where the measured charge (15 % of the drum) weighs much more. Bulk-mass
//! matching multiplies the particle density by a factor f: every particle's mass and moment of inertia
//! become f · m, f · I while mixing (radii, stiffness and strength unchanged). The bed is the baseline
//! bed, deposited at the nominal density: the effect switches on when mixing starts, and the heavier bed
//! settles during spin-up. Leaving the mixing phase restores the nominal masses, so the same bed can be
//! mixed again.

use bevy_ecs::prelude::*;

use super::{Effect, EffectKind, EffectParam, add_state_effect, in_mixing};
use crate::materials::Materials;
use crate::particles::{Inertia, Kinematic, Mass, MaterialId, Particle, Radius, sphere_mass};
use crate::scene::Scene;
use crate::sim::{Sim, SimPlugin};

/// The density factor and whether the particles currently carry it.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct DensityScale {
    pub factor: f64,
    pub applied: bool,
}

/// The particles whose mass and inertia the scale sets (kinematic ones keep theirs).
type ScaledParticles<'a> = (&'a Radius, &'a MaterialId, &'a mut Mass, &'a mut Inertia);

/// Set masses and inertias to f·m / m on entering / leaving the mixing phase (set `Phase`).
pub fn apply_density_scale(
    mixing: In<bool>,
    mut ds: ResMut<DensityScale>,
    materials: Res<Materials>,
    mut q: Query<ScaledParticles, (With<Particle>, Without<Kinematic>)>,
) {
    if *mixing == ds.applied {
        return;
    }
    let f = if *mixing { ds.factor } else { 1.0 };
    for (r, mat, mut m, mut i) in &mut q {
        // from the radius and material: idempotent, and bit-identical to the spawn values at f = 1
        let mass = sphere_mass(r.0, materials.list[mat.0 as usize].density_kg_m3) * f;
        m.0 = mass;
        i.0 = 0.4 * mass * r.0 * r.0;
    }
    ds.applied = *mixing;
}

/// Plugin: the [`DensityScale`] resource and its system.
pub struct DensityScalePlugin(pub f64);

impl SimPlugin for DensityScalePlugin {
    fn build(&self, sim: &mut Sim) {
        sim.world.insert_resource(DensityScale { factor: self.0, applied: false });
        add_state_effect(sim, "density_scale", in_mixing.pipe(apply_density_scale));
    }
    fn name(&self) -> &str {
        "density_scale"
    }
}

/// The library entry.
pub struct DensityScaleEffect;

impl Effect for DensityScaleEffect {
    fn name(&self) -> &'static str {
        "density_scale"
    }
    fn summary(&self) -> &'static str {
        "bulk-mass matching of the upscaled spheres: particle density (mass and inertia) times f while mixing"
    }
    fn param(&self) -> EffectParam {
        EffectParam { name: "factor", unit: "-", min: 1.0, max: 2.5, off: 1.0, reference: 1.75 }
    }
    fn kind(&self) -> EffectKind {
        EffectKind::Engine
    }
    fn plugin(&self, value: f64, _scene: &Scene) -> Result<Option<Box<dyn SimPlugin>>, String> {
        Ok(Some(Box::new(DensityScalePlugin(value))))
    }
    fn separating_measurement(&self) -> &'static str {
        "the mass of the charge and its bulk density (weigh the bed; a density deficit shows directly)"
    }
    fn scales_bed_mass(&self) -> bool {
        true
    }
}
