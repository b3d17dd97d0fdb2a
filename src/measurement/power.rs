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
    // The list is sorted by particle: walk its entries (the same order as particle by particle, so the
    // same sum), closing a particle's blade/trough flags when the next particle starts.
    let (mut blade, mut trough) = (false, false);
    for k in 0..wc.len() {
        let p = wc.particle[k] as usize;
        if k > 0 && wc.particle[k - 1] as usize != p {
            wedged += (blade && trough) as u32;
            (blade, trough) = (false, false);
        }
        if !wc.touch[k].is_real() {
            continue;
        }
        let squeeze = wc.contact[k].overlap_m > WEDGE_OVERLAP_RATIO * cache.radius[p];
        let w = &walls.list[wc.wall[k] as usize];
        if w.kind.is_agitator() {
            let f_on_agitator = -wc.force[k];
            torque += (wc.point[k].cross(f_on_agitator) - wc.moment[k]).dot(DVec3::X);
            contacts += 1;
            blade |= w.kind == WallKind::Blade && squeeze;
        } else if matches!(w.shape, crate::geometry::Shape::Trough { .. }) {
            trough |= squeeze;
        }
    }
    wedged += (blade && trough) as u32;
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

    /// Torque of known forces at known points, the contact count, and the wedge census: a grain squeezed
    /// between a blade and the trough counts, one touching only a blade (or squeezed too little) does not,
    /// and an ended contact counts for nothing.
    #[test]
    fn torque_contacts_and_wedged_grains_of_a_hand_made_contact_list() {
        use crate::collision::{ContactPoint, Touch};
        use crate::geometry::{Shape, WallEntry};
        use crate::particles::ParticleCache;
        let part = |shape, kind| WallEntry {
            shape,
            material: 0,
            kind,
            omega_rad_per_s: 0.0,
            x_range_m: [f64::NEG_INFINITY, f64::INFINITY],
            rho_max_m: f64::INFINITY,
            face_normal: DVec3::Z,
        };
        let walls = Walls {
            list: vec![
                part(Shape::Trough { radius_m: 0.125 }, WallKind::Drum),
                part(Shape::Plane { point: DVec3::ZERO, normal: DVec3::Z }, WallKind::Blade),
                part(Shape::Shaft { radius_m: 0.015 }, WallKind::Shaft),
            ],
            ..Default::default()
        };
        let r = 0.005;
        let deep = 0.02 * r; // above WEDGE_OVERLAP_RATIO
        let shallow = 0.005 * r;
        // (particle, wall, touch, overlap, force on the particle, point, moment)
        let rows = [
            (0, 0, Touch::Existing, deep, DVec3::Z, DVec3::new(0.0, 0.0, -0.12), DVec3::ZERO),
            (0, 1, Touch::Existing, deep, DVec3::new(0.0, 0.0, 2.0), DVec3::new(0.0, 0.1, 0.0), DVec3::new(0.5, 0.0, 0.0)),
            (1, 1, Touch::New, deep, DVec3::new(0.0, 1.0, 0.0), DVec3::new(0.0, 0.0, 0.1), DVec3::ZERO),
            (2, 0, Touch::Existing, deep, DVec3::Z, DVec3::ZERO, DVec3::ZERO),
            (2, 1, Touch::Existing, shallow, DVec3::new(0.0, 0.0, 1.0), DVec3::new(0.0, 0.05, 0.0), DVec3::ZERO),
            (3, 2, Touch::None, deep, DVec3::new(0.0, 0.0, 9.0), DVec3::new(0.0, 0.02, 0.0), DVec3::ZERO),
        ];
        let mut wc = WallContacts::default();
        for &(p, w, t, u, f, c, m) in &rows {
            wc.particle.push(p);
            wc.wall.push(w);
            wc.touch.push(t);
            wc.contact.push(ContactPoint { normal: DVec3::Z, normal_prev: DVec3::Z, overlap_m: u });
            wc.force.push(f);
            wc.point.push(c);
            wc.moment.push(m);
        }
        wc.index_by_particle(4);
        let mut cache = ParticleCache::default();
        cache.resize(4);
        cache.radius.fill(r);
        let mut world = World::new();
        world.insert_resource(wc);
        world.insert_resource(walls);
        world.insert_resource(cache);
        world.insert_resource(AgitatorTorque::default());
        world.spawn(Agitator { angle_rad: 0.0, omega_rad_per_s: 3.0 });
        let mut s = Schedule::default();
        s.add_systems(measure_agitator_torque);
        s.run(&mut world);
        let t = *world.resource::<AgitatorTorque>();
        // (c × −F − M)·x: grain 0 on the blade: (0.1 ŷ × −2 ẑ)·x̂ − 0.5 = −0.2 − 0.5; grain 1: (0.1 ẑ × −ŷ)·x̂ = 0.1;
        // grain 2: (0.05 ŷ × −ẑ)·x̂ = −0.05; grain 3's shaft contact has ended.
        assert!((t.torque_nm - (-0.7 + 0.1 - 0.05)).abs() < 1e-15, "{}", t.torque_nm);
        assert_eq!((t.contacts, t.wedged, t.omega_rad_per_s), (3, 1, 3.0));
    }
}
