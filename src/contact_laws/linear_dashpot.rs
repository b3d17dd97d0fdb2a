//! `linear_dashpot`: linear spring–dashpot normal force with a restitution coefficient, and the same
//! incremental Coulomb shear spring as `coh_frict` (Cundall & Strack 1979; damping after Tsuji et al. 1992).
//!
//! - Fn = kn·u_n − c_n·v_n, with v_n = (v2 − v1)·n (negative while approaching), kn and ks from the
//!   materials by Yade's harmonic rule (so the two laws share stiffness), and
//!   c_n = 2γ√(m* kn), γ = −ln e / √(π² + ln² e), m* the reduced mass. For an isolated head-on impact
//!   this gives the restitution coefficient e exactly (textbook result for the linear oscillator).
//! - The contact ends when u_n < 0. Fn may turn slightly tensile just before, as in the textbook model.
//! - Fs ← rotate(Fs) − ks·Δus, capped at max(Fn, 0)·tanφ. No cohesion.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::coh_frict::stiffness;
use super::{ContactLaw, LawOutcome, PairInfo};
use crate::collision::ContactGeom;
use crate::materials::Materials;

/// Parameters of `linear_dashpot`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LinearDashpotParams {
    /// Normal coefficient of restitution e ∈ (0, 1].
    pub restitution: f64,
}

impl LinearDashpotParams {
    /// Damping ratio γ for the restitution coefficient.
    pub fn damping_ratio(&self) -> f64 {
        let l = self.restitution.ln();
        -l / (std::f64::consts::PI.powi(2) + l * l).sqrt()
    }
}

/// Shear spring state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LinearDashpotHistory {
    /// Shear force on body 2 \[N\].
    pub shear_force: DVec3,
}

/// The `linear_dashpot` law.
pub struct LinearDashpot;

impl ContactLaw for LinearDashpot {
    const NAME: &'static str = "linear_dashpot";
    type Params = LinearDashpotParams;
    type History = LinearDashpotHistory;
    const READS_ORIENTATION: bool = false;

    fn params_from_scene(value: &ron::Value, _materials: &Materials) -> Result<Self::Params, String> {
        let p: LinearDashpotParams = value.clone().into_rust().map_err(|e| format!("linear_dashpot parameters: {e}"))?;
        if !(p.restitution > 0.0 && p.restitution <= 1.0) {
            return Err(format!("restitution: must be in (0, 1], got {}", p.restitution));
        }
        Ok(p)
    }

    fn init(_: &Self::Params, _: &PairInfo, _: &ContactGeom) -> Self::History {
        LinearDashpotHistory::default()
    }

    #[inline]
    fn compute(params: &Self::Params, pair: &PairInfo, g: &ContactGeom, h: &mut Self::History, _dt_s: f64) -> LawOutcome {
        if g.overlap_m < 0.0 {
            return LawOutcome::Erase;
        }
        let k = stiffness(pair, g);
        let c_n = 2.0 * params.damping_ratio() * (pair.reduced_mass_kg() * k.kn_n_per_m).sqrt();
        let fn_n = k.kn_n_per_m * g.overlap_m - c_n * g.normal_velocity_m_s;
        let tan_phi = pair.tan_friction;
        let mut fs = g.rotate(h.shear_force) - g.shear_inc_m * k.ks_n_per_m;
        let max_fs = fn_n.max(0.0) * tan_phi;
        let l2 = fs.length_squared();
        if l2 > max_fs * max_fs {
            fs *= max_fs / l2.sqrt();
        }
        h.shear_force = fs;
        LawOutcome::Keep { force2: g.normal * fn_n + fs, moment2: DVec3::ZERO }
    }
}
