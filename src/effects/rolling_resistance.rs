//! `rolling_resistance`: particle shape and interlocking as a rolling-resistance torque.
//!
//! Model A of Ai, Chen, Rotter & Ooi (2011), "Assessment of rolling resistance models in discrete element
//! simulations", Powder Technol. 206:269–282 — the constant directional torque (CDT):
//!
//!   M_r,1 = −μ_r · R* · F_n · ω̂_roll,   ω_roll = (ω1 − ω2) − ((ω1 − ω2)·n) n,   R* = r1 r2/(r1 + r2)
//!
//! on body 1 of a particle pair (body 2 gets −M_r,1); against a wall ω_rel = ω_p − ω_wall and R* = r_p.
//! F_n ≥ 0 is the law's compressive normal force. grist's one addition: CDT reverses sign every step for
//! a contact at rest (Ai et al. §2.1), so the torque is capped at ½ I_red |ω_roll| / dt, the torque that
//! would stop the relative rolling in two steps (I_red = I1 I2/(I1 + I2), or I_p on a wall). For a rolling
//! contact the cap is far above μ_r R* F_n and the torque is exactly CDT's.

use bevy_ecs::prelude::*;
use glam::DVec3;
use rayon::prelude::*;

use super::{Effect, EffectKind, EffectParam, add_contact_effect};
use crate::collision::{PairContacts, WallContacts};
use crate::dynamics::StepControl;
use crate::geometry::Walls;
use crate::particles::ParticleCache;
use crate::scene::Scene;
use crate::sim::{Sim, SimPlugin};

/// The rolling-resistance coefficient μ_r \[-\] (dimensionless: a lever arm in units of R*).
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct RollingResistance {
    pub mu_r: f64,
}

/// CDT torque on body 1 for relative angular velocity `w_rel` = ω1 − ω2 \[rad/s\], normal `n`,
/// compressive normal force `fn_n` \[N\], effective radius `r_eff` \[m\], reduced inertia `i_red` \[kg·m²\].
#[inline]
pub fn cdt_torque(mu_r: f64, w_rel: DVec3, n: DVec3, fn_n: f64, r_eff: f64, i_red: f64, dt_s: f64) -> DVec3 {
    if fn_n <= 0.0 {
        return DVec3::ZERO;
    }
    let w_roll = w_rel - n * w_rel.dot(n);
    let w = w_roll.length();
    if w == 0.0 {
        return DVec3::ZERO;
    }
    let m = (mu_r * r_eff * fn_n).min(0.5 * i_red * w / dt_s);
    -w_roll * (m / w)
}

/// Add the rolling-resistance torque to every real contact (set `Effects`, mixing only).
pub fn apply_rolling_resistance(
    rr: Res<RollingResistance>,
    cache: Res<ParticleCache>,
    walls: Res<Walls>,
    ctl: Res<StepControl>,
    mut pc: ResMut<PairContacts>,
    mut wc: ResMut<WallContacts>,
) {
    let (c, dt, mu) = (&*cache, ctl.dt_s, rr.mu_r);
    let pc = &mut *pc;
    (&pc.pair, &pc.touch, &pc.contact, &mut pc.out).into_par_iter().with_min_len(1024).for_each(|(pair, touch, cp, out)| {
        if !touch.is_real() {
            return;
        }
        let (i, j) = (pair[0] as usize, pair[1] as usize);
        let r_eff = c.radius[i] * c.radius[j] / (c.radius[i] + c.radius[j]);
        let i_red = c.inertia[i] * c.inertia[j] / (c.inertia[i] + c.inertia[j]);
        let m1 = cdt_torque(mu, c.ang_vel[i] - c.ang_vel[j], cp.normal, out.force2.dot(cp.normal), r_eff, i_red, dt);
        out.torque1 += m1;
    });
    let wc = &mut *wc;
    (&wc.particle, &wc.wall, &wc.touch, &wc.contact, &wc.force, &mut wc.moment).into_par_iter().with_min_len(256).for_each(
        |(&p, w, touch, cp, f, mom)| {
            if !touch.is_real() {
                return;
            }
            let p = p as usize;
            let w_rel = c.ang_vel[p] - walls.list[*w as usize].angular_velocity();
            *mom += cdt_torque(mu, w_rel, cp.normal, f.dot(cp.normal), c.radius[p], c.inertia[p], dt);
        },
    );
}

/// Plugin: the [`RollingResistance`] resource and its system.
pub struct RollingResistancePlugin(pub RollingResistance);

impl SimPlugin for RollingResistancePlugin {
    fn build(&self, sim: &mut Sim) {
        sim.world.insert_resource(self.0);
        add_contact_effect(sim, "rolling_resistance", apply_rolling_resistance);
    }
    fn name(&self) -> &str {
        "rolling_resistance"
    }
}

/// The library entry.
pub struct RollingResistanceEffect;

impl Effect for RollingResistanceEffect {
    fn name(&self) -> &'static str {
        "rolling_resistance"
    }
    fn summary(&self) -> &'static str {
        "particle shape / interlocking as a constant directional rolling-resistance torque (Ai et al. 2011, model A)"
    }
    fn param(&self) -> EffectParam {
        EffectParam { name: "mu_r", unit: "-", min: 0.0, max: 0.3, off: 0.0, reference: 0.1 }
    }
    fn kind(&self) -> EffectKind {
        EffectKind::Engine
    }
    fn plugin(&self, value: f64, _scene: &Scene) -> Result<Option<Box<dyn SimPlugin>>, String> {
        Ok(Some(Box::new(RollingResistancePlugin(RollingResistance { mu_r: value }))))
    }
    fn separating_measurement(&self) -> &'static str {
        "the static angle of repose of the grains (rolling resistance raises it; mass and drive effects do not)"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdt_torque_opposes_rolling_with_magnitude_mu_r_r_fn() {
        let n = DVec3::X;
        // rolling about z plus a twist about n, which CDT ignores
        let m = cdt_torque(0.1, DVec3::new(3.0, 0.0, 2.0), n, 5.0, 0.0025, 1.0, 1e-5);
        assert!((m - DVec3::new(0.0, 0.0, -0.1 * 0.0025 * 5.0)).length() < 1e-15, "{m}");
        // tension or no rolling: no torque
        assert_eq!(cdt_torque(0.1, DVec3::Z, n, -1.0, 0.0025, 1.0, 1e-5), DVec3::ZERO);
        assert_eq!(cdt_torque(0.1, DVec3::X, n, 1.0, 0.0025, 1.0, 1e-5), DVec3::ZERO);
        // near rest the cap ½ I |ω| / dt applies
        let m = cdt_torque(0.1, DVec3::new(0.0, 1e-6, 0.0), n, 5.0, 0.0025, 1e-8, 1e-5);
        assert!((m.y + 0.5 * 1e-8 * 1e-6 / 1e-5).abs() < 1e-20, "{m}");
    }
}
