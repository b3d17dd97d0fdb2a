//! `drive_losses`: what the electrical measurement adds beyond the shaft power.
//!
//! The paper measures the motor's electrical power and subtracts the idle (empty-drum) power. That
//! removes the no-load losses but not the load-dependent ones: the motor current grows with the torque,
//! so the winding (copper) losses grow as I² ∝ T². The instrument then reports
//!
//!   P_reported = P_shaft + c_cu · T²
//!
//! with T the mean shaft torque magnitude \[N·m\] and c_cu \[W/(N·m)²\] the copper-loss coefficient
//! referred to the shaft (R / (k_t G)² for winding resistance R, torque constant k_t and gear ratio G).
//! Range \[0, 3\]: at the drum's 2–5 N·m that is up to ~75 W of losses for a small geared motor. A loss
//! proportional to the transmitted power (gear efficiency) would change power by a constant ratio and
//! could not be told apart from `density_scale` with power data alone; it is not a separate candidate.
//! No simulation is needed: the effect is applied to the simulated shaft power and torque.

use super::{Effect, EffectKind, EffectParam};

/// The library entry.
pub struct DriveLossesEffect;

impl Effect for DriveLossesEffect {
    fn name(&self) -> &'static str {
        "drive_losses"
    }
    fn summary(&self) -> &'static str {
        "load-dependent motor losses left after idle subtraction: P_reported = P_shaft + c_cu·T² (copper losses)"
    }
    fn param(&self) -> EffectParam {
        EffectParam { name: "c_cu", unit: "W/(N·m)²", min: 0.0, max: 20.0, off: 0.0, reference: 4.0 }
    }
    fn kind(&self) -> EffectKind {
        EffectKind::Observation
    }
    fn observe(&self, value: f64, shaft_power_w: f64, torque_nm: f64) -> f64 {
        shaft_power_w + value * torque_nm * torque_nm
    }
    fn separating_measurement(&self) -> &'static str {
        "the shaft torque itself (a torque transducer or the motor current), instead of electrical power minus idle"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copper_losses_add_c_times_torque_squared() {
        assert_eq!(DriveLossesEffect.observe(2.0, 10.0, 3.0), 28.0);
        assert_eq!(DriveLossesEffect.observe(0.0, 10.0, 3.0), 10.0);
    }
}
