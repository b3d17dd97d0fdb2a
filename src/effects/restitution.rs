//! `restitution`: viscous normal damping, parametrised by the coefficient of restitution e.
//!
//! The paper's CohFrictMat law has no viscous damping (e = 1 for an unbonded elastic impact; it
//! dissipates only by friction and bond breakage). This effect adds a linear normal dashpot to every real
//! contact, as Yade's ViscElPhys / LIGGGHTS' `hooke` do:
//!
//!   F_d,2 = −c_n · v_n · n,   v_n = (v2 − v1)·n,   c_n = 2 ξ √(m* k_n),   ξ = −ln e / √(π² + ln² e)
//!
//! with m* the reduced mass (m_p against a wall) and k_n CohFrictMat's harmonic stiffness
//! 2 E1R1 E2R2/(E1R1 + E2R2) (a wall's reference radius is 2 r_p, PHYSICS.md §3). For a linear spring
//! this gives exactly restitution e in a head-on impact. The dashpot acts along the normal, through the
//! contact point, so it adds no torque on a particle (its torque on the agitator is counted through
//! the wall force).

use bevy_ecs::prelude::*;
use rayon::prelude::*;

use super::{Effect, EffectKind, EffectParam, add_contact_effect};
use crate::collision::{PairContacts, WallContacts};
use crate::geometry::Walls;
use crate::materials::Materials;
use crate::particles::ParticleCache;
use crate::scene::Scene;
use crate::sim::{Sim, SimPlugin};

/// Damping ratio ξ of a linear spring-dashpot with restitution `e` ∈ (0, 1].
pub fn damping_ratio(e: f64) -> f64 {
    let l = e.ln();
    -l / (std::f64::consts::PI * std::f64::consts::PI + l * l).sqrt()
}

/// The target restitution and its damping ratio.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct Restitution {
    pub e: f64,
    pub xi: f64,
}

impl Restitution {
    pub fn new(e: f64) -> Self {
        Self { e, xi: damping_ratio(e) }
    }
}

#[inline]
fn harmonic_kn(e1r1: f64, e2r2: f64) -> f64 {
    2.0 * e1r1 * e2r2 / (e1r1 + e2r2)
}

/// Add the normal dashpot force to every real contact (set `Effects`, mixing only).
pub fn apply_restitution(
    r: Res<Restitution>,
    materials: Res<Materials>,
    cache: Res<ParticleCache>,
    walls: Res<Walls>,
    mut pc: ResMut<PairContacts>,
    mut wc: ResMut<WallContacts>,
) {
    if r.xi == 0.0 {
        return;
    }
    let (c, m, xi) = (&*cache, &*materials, r.xi);
    let young = |k: u16| m.list[k as usize].young_modulus_pa;
    let pc = &mut *pc;
    (&pc.pair, &pc.touch, &pc.contact, &mut pc.out).into_par_iter().with_min_len(1024).for_each(|(pair, touch, cp, out)| {
        if !touch.is_real() {
            return;
        }
        let (i, j) = (pair[0] as usize, pair[1] as usize);
        let kn = harmonic_kn(young(c.material[i]) * c.radius[i], young(c.material[j]) * c.radius[j]);
        let m_red = c.mass[i] * c.mass[j] / (c.mass[i] + c.mass[j]);
        let vn = (c.vel[j] - c.vel[i]).dot(cp.normal);
        out.force2 -= cp.normal * (2.0 * xi * (m_red * kn).sqrt() * vn);
    });
    let wc = &mut *wc;
    (&wc.particle, &wc.wall, &wc.touch, &wc.contact, &wc.point, &mut wc.force).into_par_iter().with_min_len(256).for_each(
        |(&p, w, touch, cp, point, f)| {
            if !touch.is_real() {
                return;
            }
            let p = p as usize;
            let wall = &walls.list[*w as usize];
            let kn = harmonic_kn(young(wall.material) * 2.0 * c.radius[p], young(c.material[p]) * c.radius[p]);
            let vn = (c.vel[p] - wall.velocity_at(*point)).dot(cp.normal);
            *f -= cp.normal * (2.0 * xi * (c.mass[p] * kn).sqrt() * vn);
        },
    );
}

/// Plugin: the [`Restitution`] resource and its system.
pub struct RestitutionPlugin(pub Restitution);

impl SimPlugin for RestitutionPlugin {
    fn build(&self, sim: &mut Sim) {
        sim.world.insert_resource(self.0);
        add_contact_effect(sim, "restitution", apply_restitution);
    }
    fn name(&self) -> &str {
        "restitution"
    }
}

/// The library entry.
pub struct RestitutionEffect;

impl Effect for RestitutionEffect {
    fn name(&self) -> &'static str {
        "restitution"
    }
    fn summary(&self) -> &'static str {
        "viscous normal damping of every contact, set by the coefficient of restitution e (e = 1: none)"
    }
    fn param(&self) -> EffectParam {
        EffectParam { name: "e", unit: "-", min: 0.2, max: 1.0, off: 1.0, reference: 0.5 }
    }
    fn kind(&self) -> EffectKind {
        EffectKind::Engine
    }
    fn plugin(&self, value: f64, _scene: &Scene) -> Result<Option<Box<dyn SimPlugin>>, String> {
        Ok(Some(Box::new(RestitutionPlugin(Restitution::new(value)))))
    }
    fn separating_measurement(&self) -> &'static str {
        "drop tests of single grains on steel (restitution), or power at speeds above 1.6 rev/s where collisional dissipation dominates"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn damping_ratio_inverts_the_restitution_formula() {
        for e in [0.2, 0.5, 0.9, 1.0] {
            let xi = damping_ratio(e);
            let back = (-xi * std::f64::consts::PI / (1.0 - xi * xi).sqrt()).exp();
            assert!((back - e).abs() < 1e-12, "e {e}: xi {xi} gives {back}");
        }
    }
}
