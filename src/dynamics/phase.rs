//! Phase control: turns the protocol phase chosen by the driver into this step's settings.

use bevy_ecs::prelude::*;
use glam::DVec3;

use crate::geometry::Agitator;
use crate::measurement::Health;

/// What the run is doing; set by the driver (see [`crate::protocol`]) between steps.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    /// Gravity deposition: agitator at rest, Cundall damping λ, no bonds.
    Deposit { damping: f64 },
    /// One step that bonds every particle contact (setCohesionNow); becomes `Rest` afterwards.
    ActivateCohesion { bond_new_contacts: bool },
    /// Agitator at rest, no damping change: the bed as left by the previous phase.
    Rest { damping: f64, bond_new_contacts: bool },
    /// Mixing at a prescribed agitator speed.
    Mix { omega_rad_per_s: f64, damping: f64, bond_new_contacts: bool },
}

/// Settings of the current step, written by [`apply_phase`], read by every other system.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct StepControl {
    /// Time step \[s\].
    pub dt_s: f64,
    /// \[m/s²\]
    pub gravity_m_s2: DVec3,
    /// Cundall damping λ (Yade's NewtonIntegrator `damping`).
    pub damping: f64,
    /// Bond every real particle contact this step (Yade's setCohesionNow).
    pub bond_now: bool,
    /// Bond every new contact (setCohesionOnNewContacts).
    pub bond_new_contacts: bool,
    /// Steps completed so far.
    pub step: u64,
    /// Simulated time of the completed steps \[s\].
    pub time_s: f64,
}

impl StepControl {
    /// Settings for a given dt and gravity, no damping, no bonds, at step 0.
    pub fn new(dt_s: f64, gravity_m_s2: DVec3) -> Self {
        Self { dt_s, gravity_m_s2, damping: 0.0, bond_now: false, bond_new_contacts: false, step: 0, time_s: 0.0 }
    }
}

/// Phase-control system (set `Phase`).
pub fn apply_phase(
    mut phase: ResMut<Phase>,
    mut ctl: ResMut<StepControl>,
    mut agitators: Query<&mut Agitator>,
    mut health: ResMut<Health>,
) {
    health.step = ctl.step;
    health.time_s = ctl.time_s;
    let omega = match *phase {
        Phase::Deposit { damping } => {
            ctl.damping = damping;
            ctl.bond_now = false;
            ctl.bond_new_contacts = false;
            0.0
        }
        Phase::ActivateCohesion { bond_new_contacts } => {
            ctl.bond_now = true;
            ctl.bond_new_contacts = bond_new_contacts;
            // Yade resets setCohesionNow on the first Ip2 call of the next iteration.
            *phase = Phase::Rest { damping: ctl.damping, bond_new_contacts };
            0.0
        }
        Phase::Rest { damping, bond_new_contacts } => {
            ctl.damping = damping;
            ctl.bond_now = false;
            ctl.bond_new_contacts = bond_new_contacts;
            0.0
        }
        Phase::Mix { omega_rad_per_s, damping, bond_new_contacts } => {
            ctl.damping = damping;
            ctl.bond_now = false;
            ctl.bond_new_contacts = bond_new_contacts;
            omega_rad_per_s
        }
    };
    for mut a in &mut agitators {
        a.omega_rad_per_s = omega;
    }
}

/// Advance the step counter and the clock (set `Last`).
pub fn advance_clock(mut ctl: ResMut<StepControl>) {
    ctl.step += 1;
    ctl.time_s = ctl.step as f64 * ctl.dt_s;
}
