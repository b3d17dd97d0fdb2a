//! Force reduction and Yade's leapfrog (NewtonIntegrator, PHYSICS.md §5).
//!
//! For each particle, in parallel, with a fixed summation order (its pair slots ascending, then its
//! wall contacts in list order), so the result does not depend on the thread count:
//! - F = Σ contact forces, T = Σ (c − x) × f + moments;
//! - dynamic particles: a = F/m + g, α = T/I; with Cundall damping λ each component is scaled by
//!   1 − λ·sign(a_i·(v_i + a_i·dt/2)); v += a·dt, ω += α·dt;
//! - all particles: x += v·dt; q ← Quat(|ω|dt, ω/|ω|)·q, normalised (exact spherical rotation).

use bevy_ecs::prelude::*;
use glam::{DQuat, DVec3};
use rayon::prelude::*;

use crate::collision::{NO_ENTRY, NeighborList, PairContacts, WallContacts};
use crate::dynamics::StepControl;
use crate::measurement::Health;
use crate::particles::ParticleCache;

/// Yade's `Mathr::Sign`: −1, 0 or +1.
#[inline]
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Cundall's non-viscous damping of an acceleration (Yade's `cundallDamp2nd`).
#[inline]
pub fn cundall_damp(acc: DVec3, vel: DVec3, dt: f64, lambda: f64) -> DVec3 {
    if lambda == 0.0 {
        return acc;
    }
    DVec3::new(
        acc.x * (1.0 - lambda * sign(acc.x * (vel.x + 0.5 * dt * acc.x))),
        acc.y * (1.0 - lambda * sign(acc.y * (vel.y + 0.5 * dt * acc.y))),
        acc.z * (1.0 - lambda * sign(acc.z * (vel.z + 0.5 * dt * acc.z))),
    )
}

/// The rotation by angle |ω|·dt about ω/|ω| as a unit quaternion (Yade: `Quaternion(AngleAxis(...))`),
/// from ω and w2 = |ω|² > 0. With h = |ω|dt/2 the quaternion is (ω · sin(h)/|ω|, cos h); for the tiny angles
/// of a DEM step (h < 1e-2) sin(h)/|ω| = (dt/2)(1 − h²/6 + …) and cos h come from their Taylor series in
/// h² = w2·dt²/4, exact to round-off (the first omitted terms are < 1e-18 relative), so the hot loop needs
/// neither the square root of w2 nor a division. Larger angles use `sin_cos`.
#[inline]
pub fn step_rotation(w: DVec3, w2: f64, dt: f64) -> DQuat {
    // Multiplications by rounded reciprocals (no divisions in the hot loop): still exact to round-off.
    const S3: f64 = 1.0 / 6.0;
    const S5: f64 = 1.0 / 20.0;
    const S7: f64 = 1.0 / 42.0;
    const C2: f64 = 0.5;
    const C4: f64 = 1.0 / 12.0;
    const C6: f64 = 1.0 / 30.0;
    const C8: f64 = 1.0 / 56.0;
    let h2 = 0.25 * w2 * dt * dt;
    let (sin_over_w, c) = if h2 < 1e-4 {
        (
            0.5 * dt * (1.0 - h2 * S3 * (1.0 - h2 * S5 * (1.0 - h2 * S7))),
            1.0 - h2 * C2 * (1.0 - h2 * C4 * (1.0 - h2 * C6 * (1.0 - h2 * C8))),
        )
    } else {
        let wn = w2.sqrt();
        let (s, c) = (0.5 * wn * dt).sin_cos();
        (s / wn, c)
    };
    let a = w * sin_over_w;
    DQuat::from_xyzw(a.x, a.y, a.z, c)
}

/// Sum the contact forces onto particles and advance them one step (set `Integrate`).
pub fn integrate_leapfrog(
    mut cache: ResMut<ParticleCache>,
    ctl: Res<StepControl>,
    list: Res<NeighborList>,
    pc: Res<PairContacts>,
    wc: Res<WallContacts>,
    mut health: ResMut<Health>,
) {
    let (dt, g, lambda) = (ctl.dt_s, ctl.gravity_m_s2, ctl.damping);
    let c = &mut *cache;
    let (list, pc, wc) = (&*list, &*pc, &*wc);
    // 1. Reduction: positions are read for lever arms, so every particle is summed before any moves.
    let pos = &c.pos;
    (&mut c.force, &mut c.torque).into_par_iter().enumerate().with_min_len(256).for_each(|(p, (f_out, t_out))| {
        let mut f = DVec3::ZERO;
        let mut t = DVec3::ZERO;
        let xp = pos[p];
        // Entries without a contact hold zeros (see `PairContacts::out`), so only slots without an
        // entry are skipped. Partners in ascending order: those below p (p is body 2), then above.
        for &slot in list.as_second(p) {
            let entry = pc.of_slot[slot as usize];
            if entry != NO_ENTRY {
                let o = &pc.out[entry as usize];
                let other = list.pairs[slot as usize][0] as usize;
                // t2 = (x1 − x2) × f2 − t1
                f += o.force2;
                t += (pos[other] - xp).cross(o.force2) - o.torque1;
            }
        }
        for slot in list.as_first(p) {
            let entry = pc.of_slot[slot];
            if entry != NO_ENTRY {
                let o = &pc.out[entry as usize];
                f -= o.force2;
                t += o.torque1;
            }
        }
        for k in wc.of(p) {
            if wc.touch[k].is_real() {
                let fk = wc.force[k];
                f += fk;
                t += (wc.point[k] - xp).cross(fk) + wc.moment[k];
            }
        }
        *f_out = f;
        *t_out = t;
    });
    // 2. Leapfrog, in place.
    let bad = (&mut c.pos, &mut c.vel, &mut c.ang_vel, &mut c.ori, &c.force, &c.torque, &c.mass, &c.inertia, &c.kinematic)
        .into_par_iter()
        .enumerate()
        .with_min_len(256)
        .filter_map(|(p, (x, v, w, q, &f, &t, &m, &inertia, &kinematic))| {
            if !kinematic {
                let a = cundall_damp(f / m + g, *v, dt, lambda);
                *v += a * dt;
                let alpha = cundall_damp(t / inertia, *w, dt, lambda);
                *w += alpha * dt;
            }
            *x += *v * dt;
            let w2 = w.length_squared();
            if w2 > 0.0 {
                *q = (step_rotation(*w, w2, dt) * *q).normalize();
            }
            if x.is_finite() && v.is_finite() && w.is_finite() { None } else { Some(p) }
        })
        .min();
    if let Some(p) = bad {
        health.fail(format!(
            "particle {p} has a non-finite state after integration (x = {}, v = {}, F = {})",
            c.pos[p], c.vel[p], c.force[p]
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_rotation_equals_axis_angle_to_round_off() {
        for &(w, dt) in &[
            (DVec3::new(0.3, -2.0, 5.0), 3.58e-5),
            (DVec3::new(0.0, 0.0, 1e-6), 1e-5),
            (DVec3::new(40.0, 1.0, 0.0), 1e-3),
            (DVec3::new(0.0, 900.0, 0.0), 1e-3),
        ] {
            let wn = w.length();
            let a = step_rotation(w, w.length_squared(), dt);
            let b = DQuat::from_axis_angle(w / wn, wn * dt);
            for (x, y) in a.to_array().iter().zip(b.to_array()) {
                assert!((x - y).abs() <= 4.0 * f64::EPSILON, "{a:?} vs {b:?}");
            }
        }
    }
}
