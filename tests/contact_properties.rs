//! Property tests (proptest) of contact geometry and force reduction on random clusters of touching spheres
//! under `coh_frict`, with and without cohesive bonds, over several steps (so shear history is carried):
//! - equal and opposite: the forces of internal contacts sum to zero, and so do their moments about the
//!   origin (Σ x × F + T = 0) — linear and angular momentum are conserved;
//! - frame invariance: rotating and translating the whole initial state (positions, velocities, spins) gives
//!   the rotated and translated trajectory, forces and torques (the shear-history update is objective).
//!
//! Gravity and damping are off (Cundall damping acts per axis and is not frame invariant; Yade's neither).

mod common;

use common::*;
use glam::{DQuat, DVec3};
use grist::Sim;
use grist::core::ParticleInit;
use grist::dynamics::Phase;
use grist::particles::ParticleCache;
use proptest::prelude::*;

const DT: f64 = 1e-6;

/// Spheres of 4.8–5.4 mm radius on a jittered cubic lattice (9.3 mm ± 0.1 mm) so that every lattice
/// neighbour overlaps by 0.1–1.7 mm, with random velocities (≤ 0.2 m/s) and spins (≤ 20 rad/s).
fn cluster(seed: u64, n_side: usize) -> Vec<ParticleInit> {
    let mut s = seed | 1;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut out = Vec::new();
    for i in 0..n_side {
        for j in 0..n_side {
            for k in 0..2 {
                let r = 0.0048 + 0.0006 * rnd();
                let jitter = DVec3::new(rnd(), rnd(), rnd()) - 0.5;
                let pos = DVec3::new(i as f64, j as f64, k as f64) * 0.0093 + jitter * 0.0002;
                let mut p = ParticleInit::at(pos, r, 0);
                p.vel = (DVec3::new(rnd(), rnd(), rnd()) - 0.5) * 0.4;
                p.ang_vel = (DVec3::new(rnd(), rnd(), rnd()) - 0.5) * 40.0;
                out.push(p);
            }
        }
    }
    out
}

/// Run `steps` steps (the first one bonding every contact when `bonded`); return the state after each step
/// together with the positions the step's forces were computed at.
fn run(parts: &[ParticleInit], steps: usize, bonded: bool) -> Vec<(Vec<DVec3>, ParticleCache)> {
    let mut sim: Sim = coh_frict_sim(DT, DVec3::ZERO);
    for p in parts {
        sim.spawn_particle(*p);
    }
    sim.prepare().unwrap();
    let mut out = Vec::new();
    for k in 0..steps {
        let phase = if bonded && k == 0 {
            Phase::ActivateCohesion { bond_new_contacts: false }
        } else {
            Phase::Rest { damping: 0.0, bond_new_contacts: false }
        };
        sim.world.insert_resource(phase);
        let before = sim.world.resource::<ParticleCache>().pos.clone();
        sim.step().unwrap();
        out.push((before, sim.world.resource::<ParticleCache>().clone()));
    }
    out
}

fn norm_sum(v: impl Iterator<Item = f64>) -> f64 {
    v.sum::<f64>().max(1e-300)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, .. ProptestConfig::default() })]

    #[test]
    fn internal_contacts_conserve_momentum(seed in any::<u64>(), n_side in 1usize..4, bonded in any::<bool>()) {
        let parts = cluster(seed, n_side.max(1));
        let states = run(&parts, 6, bonded);
        let mut loaded = 0;
        for (pos, c) in &states {
            let f: DVec3 = c.force.iter().copied().sum();
            let scale_f = norm_sum(c.force.iter().map(|f| f.length()));
            prop_assert!(f.length() <= 1e-12 * scale_f, "Σ F = {f} (scale {scale_f})");
            let m: DVec3 = pos.iter().zip(&c.force).zip(&c.torque).map(|((x, f), t)| x.cross(*f) + *t).sum();
            let scale_m = norm_sum(pos.iter().zip(&c.force).zip(&c.torque).map(|((x, f), t)| x.length() * f.length() + t.length()));
            prop_assert!(m.length() <= 1e-12 * scale_m, "Σ x × F + T = {m} (scale {scale_m})");
            if scale_f > 1e-6 { loaded += 1; }
        }
        prop_assert!(loaded > 0, "the cluster must have loaded contacts");
    }

    #[test]
    fn contact_response_is_frame_invariant(
        seed in any::<u64>(),
        axis in (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0),
        angle in 0.0f64..std::f64::consts::TAU,
        shift in (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0),
        bonded in any::<bool>(),
    ) {
        let axis = DVec3::new(axis.0, axis.1, axis.2);
        prop_assume!(axis.length() > 0.1);
        let rot = DQuat::from_axis_angle(axis.normalize(), angle);
        let t = DVec3::new(shift.0, shift.1, shift.2);
        let parts = cluster(seed, 2);
        let moved: Vec<ParticleInit> = parts
            .iter()
            .map(|p| ParticleInit { pos: rot * p.pos + t, vel: rot * p.vel, ang_vel: rot * p.ang_vel, ..*p })
            .collect();
        let a = run(&parts, 8, bonded);
        let b = run(&moved, 8, bonded);
        for ((_, ca), (_, cb)) in a.iter().zip(&b) {
            let fmax = ca.force.iter().map(|f| f.length()).fold(0.0, f64::max).max(1e-12);
            let tmax = ca.torque.iter().map(|f| f.length()).fold(0.0, f64::max).max(1e-15);
            for i in 0..ca.len() {
                prop_assert!((rot * ca.pos[i] + t - cb.pos[i]).length() < 1e-12, "position {i}");
                prop_assert!((rot * ca.vel[i] - cb.vel[i]).length() < 1e-10, "velocity {i}");
                prop_assert!((rot * ca.ang_vel[i] - cb.ang_vel[i]).length() < 1e-7, "spin {i}");
                prop_assert!((rot * ca.force[i] - cb.force[i]).length() <= 1e-7 * fmax, "force {i}: {} vs {}", rot * ca.force[i], cb.force[i]);
                prop_assert!((rot * ca.torque[i] - cb.torque[i]).length() <= 1e-7 * tmax, "torque {i}");
            }
        }
        prop_assert!(a.last().unwrap().1.force.iter().any(|f| f.length() > 1e-6), "the cluster must be loaded");
    }
}
