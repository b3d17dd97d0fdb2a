//! Torque on the agitator about its axis and the mixing power.
//!
//! T_axis = Σ over particle–agitator contacts of ((c − a) × F_on_agitator − M)·x̂, with a on the axis
//! (the origin), F_on_agitator = −F_on_particle and M the law's moment on the particle (PHYSICS.md §7,
//! the "robust form": true contact points, whatever the law). The power the motor delivers is
//! P = −ω·T_axis. [`PowerLog`] averages it over every step of the measuring window (exact shaft work),
//! keeps 1-s window means for the standard deviation, and takes one instantaneous sample per window
//! like the paper's PyRunner.

use bevy_ecs::prelude::*;
use glam::DVec3;

use crate::collision::WallContacts;
use crate::dynamics::StepControl;
use crate::geometry::{Agitator, WallKind, Walls};

/// This step's agitator torque and contact census.
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq)]
pub struct AgitatorTorque {
    /// Torque of the particles on the agitator about +x \[N·m\].
    pub torque_nm: f64,
    /// Prescribed speed this step \[rad/s\].
    pub omega_rad_per_s: f64,
    /// Particle–agitator contacts this step.
    pub contacts: u32,
    /// Particles squeezed between a blade and the trough this step ("hitched" particles): touching both
    /// with overlaps above [`WEDGE_OVERLAP_RATIO`] of their radius.
    pub wedged: u32,
}

/// A particle counts as wedged when its blade and trough overlaps both exceed this fraction of its
/// radius (1 %: a normal force of ~10 N at E = 20 MPa, r = 5 mm, i.e. ~1000 times its weight).
pub const WEDGE_OVERLAP_RATIO: f64 = 0.01;

/// Torque about the axis and wedge census (set `Measure`). Serial, in list order: deterministic.
pub fn measure_agitator_torque(
    wc: Res<WallContacts>,
    walls: Res<Walls>,
    cache: Res<crate::particles::ParticleCache>,
    agitators: Query<&Agitator>,
    mut out: ResMut<AgitatorTorque>,
) {
    let mut torque = 0.0;
    let mut contacts = 0;
    let mut wedged = 0;
    for p in 0..wc.start.len().saturating_sub(1) {
        let mut blade = false;
        let mut trough = false;
        let squeeze = |slot: usize| wc.contact[slot].overlap_m > WEDGE_OVERLAP_RATIO * cache.radius[p];
        for slot in wc.of(p) {
            if !wc.touch[slot].is_real() {
                continue;
            }
            let w = &walls.list[wc.wall[slot] as usize];
            if w.kind.is_agitator() {
                let point = wc.point[slot];
                let f_on_agitator = -wc.force[slot];
                torque += (point.cross(f_on_agitator) - wc.moment[slot]).dot(DVec3::X);
                contacts += 1;
                blade |= w.kind == WallKind::Blade && squeeze(slot);
            } else if matches!(w.shape, crate::geometry::Shape::Trough { .. }) {
                trough |= squeeze(slot);
            }
        }
        if blade && trough {
            wedged += 1;
        }
    }
    let omega = agitators.iter().map(|a| a.omega_rad_per_s).next().unwrap_or(0.0);
    *out = AgitatorTorque { torque_nm: torque, omega_rad_per_s: omega, contacts, wedged };
}

/// Power statistics of one measuring window.
#[derive(Resource, Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PowerLog {
    /// Accumulate only while true (the driver switches it on after spin-up).
    pub recording: bool,
    /// Window length for the means and the paper-style samples \[s\].
    pub window_s: f64,
    /// Σ P·dt \[J\] and Σ dt \[s\] since recording started.
    pub work_j: f64,
    pub time_s: f64,
    /// Σ T·dt \[N·m·s\].
    pub torque_time_nms: f64,
    /// Means of complete windows \[W\].
    pub window_means_w: Vec<f64>,
    window_work_j: f64,
    window_time_s: f64,
    /// Instantaneous power at the end of each window \[W\] (the paper's once-per-second samples).
    pub samples_w: Vec<f64>,
    /// Torque trace (time since recording start \[s\], torque \[N·m\]), every `trace_every` steps.
    pub trace: Vec<(f64, f64)>,
    pub trace_every: u64,
    /// Steps recorded and particle-steps with a wedged particle.
    pub steps: u64,
    pub wedged_particle_steps: u64,
    /// Steps in which at least one particle was wedged.
    pub steps_with_wedge: u64,
}

impl PowerLog {
    /// Start a new measuring window.
    pub fn start(&mut self, window_s: f64, trace_every: u64) {
        *self = PowerLog { recording: true, window_s, trace_every: trace_every.max(1), ..Default::default() };
    }

    /// Time-averaged power over all recorded steps \[W\].
    pub fn mean_power_w(&self) -> f64 {
        if self.time_s > 0.0 { self.work_j / self.time_s } else { 0.0 }
    }

    /// Time-averaged torque \[N·m\].
    pub fn mean_torque_nm(&self) -> f64 {
        if self.time_s > 0.0 { self.torque_time_nms / self.time_s } else { 0.0 }
    }

    /// Sample standard deviation of the window means \[W\] (0 with fewer than two windows).
    pub fn window_std_w(&self) -> f64 {
        let n = self.window_means_w.len();
        if n < 2 {
            return 0.0;
        }
        let mean = self.window_means_w.iter().sum::<f64>() / n as f64;
        (self.window_means_w.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    }

    fn record(&mut self, power_w: f64, torque_nm: f64, dt: f64, wedged: u32) {
        self.work_j += power_w * dt;
        self.torque_time_nms += torque_nm * dt;
        self.time_s += dt;
        self.window_work_j += power_w * dt;
        self.window_time_s += dt;
        if self.steps.is_multiple_of(self.trace_every) {
            self.trace.push((self.time_s, torque_nm));
        }
        self.steps += 1;
        self.wedged_particle_steps += wedged as u64;
        self.steps_with_wedge += (wedged > 0) as u64;
        // Close the window once its time is reached (to within a small fraction of a step).
        if self.window_time_s >= self.window_s - 1e-9 * dt {
            self.window_means_w.push(self.window_work_j / self.window_time_s);
            self.samples_w.push(power_w);
            self.window_work_j = 0.0;
            self.window_time_s = 0.0;
        }
    }
}

/// Accumulate P = −ω·T (set `Measure`, after [`measure_agitator_torque`]).
pub fn log_power(t: Res<AgitatorTorque>, ctl: Res<StepControl>, mut log: ResMut<PowerLog>) {
    if log.recording {
        log.record(-t.omega_rad_per_s * t.torque_nm, t.torque_nm, ctl.dt_s, t.wedged);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_and_samples_of_a_known_signal() {
        let mut log = PowerLog::default();
        log.start(1.0, 10);
        let dt = 0.01;
        // P(t) = 10 W for the first second, 20 W for the second
        for k in 0..200 {
            let p = if k < 100 { 10.0 } else { 20.0 };
            log.record(p, 1.0, dt, 0);
        }
        assert_eq!(log.window_means_w.len(), 2);
        assert!((log.window_means_w[0] - 10.0).abs() < 1e-12 && (log.window_means_w[1] - 20.0).abs() < 1e-12);
        assert!((log.mean_power_w() - 15.0).abs() < 1e-12);
        // sample std of {10, 20} = 7.0710678
        assert!((log.window_std_w() - 50f64.sqrt()).abs() < 1e-12);
        assert_eq!(log.samples_w, vec![10.0, 20.0]);
    }
}
