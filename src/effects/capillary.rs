//! `capillary_cohesion`: liquid bridges of the grains' moisture between particle pairs.
//!
//! Willett, Adams, Johnson & Seville (2000), Langmuir 16:9396, closed form for the bridge force at
//! separation S (gap between the surfaces) with contact angle θ = 0:
//!
//!   F(S) = F_max / (1 + 1.05 Ŝ + 2.5 Ŝ²),   Ŝ = S √(R*/V),   R* = 2 r1 r2/(r1 + r2)
//!
//! (their eq. with the half separation, rewritten for the full gap), and F = F_max while touching. The
//! bridge forms when two grains touch and ruptures at S_c = (1 + θ/2) V^(1/3) (Lian, Thornton & Adams
//! 1993) — so a bridge stretched and broken dissipates energy (hysteresis: approaching grains feel
//! nothing until they touch).
//!
//! Parameter: the granular Bond number Bo = F_max / (m̄ g), the bridge strength in units of the weight of
//! a grain of mean diameter. One water meniscus between 10 mm spheres is Bo ≈ 0.2; coarse graining by a
//! factor α scales cohesive forces by ~α², so the range \[0, 100\] covers beds upscaled up to α ≈ 20
//! (the paper's 10 mm spheres stand for ~2 mm grains, α ≈ 5, Bo ≈ 5 for water bridges). F_max scales
//! with R*/R̄ like 2π R* γ. The liquid volume is fixed by S_c = 0.05 R* (V = S_c³), inside the Verlet
//! skin, so every bridged pair stays in the neighbour list. Particle–wall bridges are not modelled.

use bevy_ecs::prelude::*;
use glam::DVec3;
use rayon::prelude::*;

use super::{Effect, EffectKind, EffectParam, add_contact_effect};
use crate::collision::{PairContacts, SlotForce};
use crate::particles::ParticleCache;
use crate::scene::Scene;
use crate::sim::{Sim, SimPlugin};

/// Rupture distance as a fraction of R*.
pub const RUPTURE_RATIO: f64 = 0.05;

/// Bridge strength. Which pairs hold a bridge is core contact state ([`PairContacts::held`]), so it
/// follows its pair through Verlet rebuilds and travels in snapshots and checkpoints.
#[derive(Resource, Clone, Debug, PartialEq)]
pub struct Capillary {
    /// Bond number Bo \[-\].
    pub bond_number: f64,
    /// F_max of a pair of mean-size grains \[N\] (Bo · m̄ g).
    pub force_mean_n: f64,
    /// Mean grain radius R̄ \[m\].
    pub mean_radius_m: f64,
}

impl Capillary {
    pub fn new(bond_number: f64, mean_radius_m: f64, mean_weight_n: f64) -> Self {
        Self { bond_number, force_mean_n: bond_number * mean_weight_n, mean_radius_m }
    }
}

/// Willett's bridge force \[N\] for F_max `f_max`, gap `s` \[m\] (≤ 0: touching), R* and volume V.
#[inline]
pub fn willett_force(f_max: f64, s: f64, r_eff: f64, volume_m3: f64) -> f64 {
    if s <= 0.0 {
        return f_max;
    }
    let sh = s * (r_eff / volume_m3).sqrt();
    f_max / (1.0 + 1.05 * sh + 2.5 * sh * sh)
}

/// Bridge forces (set `Effects`, mixing only): touching pairs get F_max on top of the law's force and
/// hold a bridge; bridged pairs apart by less than S_c get Willett's force in their (otherwise empty)
/// entry; a bridge apart by S_c or more ruptures and its entry is released.
pub fn apply_capillary(cache: Res<ParticleCache>, cap: Res<Capillary>, mut pc: ResMut<PairContacts>) {
    let (c, f_mean, r_mean) = (&*cache, cap.force_mean_n, cap.mean_radius_m);
    let pc = &mut *pc;
    (&pc.pair, &pc.touch, &pc.contact, &mut pc.out, &mut pc.held).into_par_iter().with_min_len(1024).for_each(
        |(pair, touch, cp, out, held)| {
            let (i, j) = (pair[0] as usize, pair[1] as usize);
            let r_eff = 2.0 * c.radius[i] * c.radius[j] / (c.radius[i] + c.radius[j]);
            let f_max = f_mean * r_eff / r_mean;
            if touch.is_real() {
                *held = true;
                out.force2 -= cp.normal * f_max;
                return;
            }
            if !*held {
                return;
            }
            let d = c.pos[j] - c.pos[i];
            let dist = d.length();
            let s = dist - c.radius[i] - c.radius[j];
            let s_c = RUPTURE_RATIO * r_eff;
            if s >= s_c {
                *held = false;
                *out = SlotForce::default();
                return;
            }
            let f = willett_force(f_max, s, r_eff, s_c * s_c * s_c);
            // central force: no torque about either centre
            *out = SlotForce { force2: -(d / dist) * f, torque1: DVec3::ZERO };
        },
    );
}

/// Plugin: the [`Capillary`] resource, its remap and its force system.
pub struct CapillaryPlugin(pub Capillary);

impl SimPlugin for CapillaryPlugin {
    fn build(&self, sim: &mut Sim) {
        sim.world.insert_resource(self.0.clone());
        add_contact_effect(sim, "capillary_cohesion", apply_capillary);
    }
    fn name(&self) -> &str {
        "capillary_cohesion"
    }
}

/// The library entry.
pub struct CapillaryEffect;

impl Effect for CapillaryEffect {
    fn name(&self) -> &'static str {
        "capillary_cohesion"
    }
    fn summary(&self) -> &'static str {
        "moisture liquid bridges between grains (Willett 2000 force, rupture at S_c, hysteretic), strength as Bond number"
    }
    fn param(&self) -> EffectParam {
        EffectParam { name: "bond_number", unit: "-", min: 0.0, max: 100.0, off: 0.0, reference: 20.0 }
    }
    fn kind(&self) -> EffectKind {
        EffectKind::Engine
    }
    fn plugin(&self, value: f64, scene: &Scene) -> Result<Option<Box<dyn SimPlugin>>, String> {
        let f = &scene.file;
        let r_mean = 0.25 * (f.particles.diameter_min_m + f.particles.diameter_max_m);
        let rho = scene.materials().list[scene.material_id(&f.particles.material) as usize].density_kg_m3;
        let g = DVec3::from_array(f.gravity_m_s2).length();
        let weight = crate::particles::sphere_mass(r_mean, rho) * g;
        let skin = f.neighbor.skin_factor * 0.5 * f.particles.diameter_min_m;
        let s_c_max = RUPTURE_RATIO * 0.5 * f.particles.diameter_max_m;
        if s_c_max > skin {
            return Err(format!(
                "capillary_cohesion: the rupture distance {s_c_max:.3e} m exceeds the Verlet skin {skin:.3e} m (raise neighbor.skin_factor)"
            ));
        }
        if weight == 0.0 && value > 0.0 {
            return Err("capillary_cohesion: the Bond number needs gravity (the grain weight is 0)".into());
        }
        Ok(Some(Box::new(CapillaryPlugin(Capillary::new(value, r_mean, weight)))))
    }
    fn vanishes_when_dry(&self) -> bool {
        true
    }
    fn separating_measurement(&self) -> &'static str {
        "power with the same grains dried (liquid bridges vanish; mass, shape and drive effects stay)"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn willett_force_is_f_max_in_contact_and_decays_with_the_gap() {
        let (r, v) = (0.005, (0.05f64 * 0.005).powi(3));
        assert_eq!(willett_force(2.0, 0.0, r, v), 2.0);
        assert_eq!(willett_force(2.0, -1e-4, r, v), 2.0);
        // at Ŝ = 1: F = F_max / 4.55
        let s = (v / r).sqrt();
        assert!((willett_force(2.0, s, r, v) - 2.0 / 4.55).abs() < 1e-12);
        assert!(willett_force(2.0, 2.0 * s, r, v) < willett_force(2.0, s, r, v));
    }
}
