//! `wall_friction`: the particle–steel friction coefficient.
//!
//! The paper's walls and blades use Table II's steel friction angle 40.1° (tan = 0.84) with Yade's
//! min-angle rule. This effect sets μ_w = tan φ of every (wall material, particle material) pair while
//! mixing, through [`Materials::set_pair_friction`] (the law reads the pair value on every evaluation, so
//! contacts that already exist follow at once). Leaving the mixing phase restores the scene's values.

use bevy_ecs::prelude::*;

use super::{Effect, EffectKind, EffectParam, add_state_effect, in_mixing};
use crate::geometry::WallPart;
use crate::materials::Materials;
use crate::particles::{MaterialId, Particle};
use crate::scene::Scene;
use crate::sim::{Sim, SimPlugin};

/// The particle–wall friction coefficient and the values it replaced.
#[derive(Resource, Clone, Debug, PartialEq)]
pub struct WallFriction {
    pub mu_w: f64,
    /// (wall material, particle material, scene value) while applied.
    saved: Vec<(u16, u16, f64)>,
    applied: bool,
}

/// Set / restore the pair friction on entering / leaving the mixing phase (set `Phase`).
pub fn apply_wall_friction(
    mixing: In<bool>,
    mut wf: ResMut<WallFriction>,
    mut materials: ResMut<Materials>,
    walls: Query<&MaterialId, With<WallPart>>,
    particles: Query<&MaterialId, With<Particle>>,
) {
    if *mixing == wf.applied {
        return;
    }
    if *mixing {
        let mut wall_mats: Vec<u16> = walls.iter().map(|m| m.0).collect();
        let mut part_mats: Vec<u16> = particles.iter().map(|m| m.0).collect();
        for v in [&mut wall_mats, &mut part_mats] {
            v.sort_unstable();
            v.dedup();
        }
        let mut saved = Vec::new();
        for &w in &wall_mats {
            for &p in &part_mats {
                saved.push((w, p, materials.tan_friction(w, p)));
                materials.set_pair_friction(w, p, wf.mu_w);
            }
        }
        wf.saved = saved;
    } else {
        for &(w, p, t) in &wf.saved {
            materials.set_pair_friction(w, p, t);
        }
        wf.saved.clear();
    }
    wf.applied = *mixing;
}

/// Plugin: the [`WallFriction`] resource and its system.
pub struct WallFrictionPlugin(pub f64);

impl SimPlugin for WallFrictionPlugin {
    fn build(&self, sim: &mut Sim) {
        sim.world.insert_resource(WallFriction { mu_w: self.0, saved: Vec::new(), applied: false });
        add_state_effect(sim, "wall_friction", in_mixing.pipe(apply_wall_friction));
    }
    fn name(&self) -> &str {
        "wall_friction"
    }
}

/// The library entry.
pub struct WallFrictionEffect;

impl Effect for WallFrictionEffect {
    fn name(&self) -> &'static str {
        "wall_friction"
    }
    fn summary(&self) -> &'static str {
        "particle–steel friction coefficient μ_w of the trough, end walls, shaft, arms and blades"
    }
    fn param(&self) -> EffectParam {
        // off: Table II's steel angle 40.1° under Yade's min rule (the grains' 40.3° is larger)
        EffectParam { name: "mu_w", unit: "-", min: 0.1, max: 0.9, off: 40.1f64.to_radians().tan(), reference: 0.4 }
    }
    fn kind(&self) -> EffectKind {
        EffectKind::Engine
    }
    fn plugin(&self, value: f64, _scene: &Scene) -> Result<Option<Box<dyn SimPlugin>>, String> {
        Ok(Some(Box::new(WallFrictionPlugin(value))))
    }
    fn separating_measurement(&self) -> &'static str {
        "a tilting-plate test of the moist grains on the dryer's steel (wall friction angle)"
    }
}
