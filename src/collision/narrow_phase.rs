//! Narrow phase: exact contact detection and geometry for every candidate pair and wall part.
//!
//! Contact creation follows Yade: a particle pair becomes a contact at first touch, u_n ≥ 0
//! (`Ig2_Sphere_Sphere`), a wall contact when u_n > 0 (`Ig2_Facet_Sphere`). Once real, a contact keeps
//! its geometry updated every step whatever its overlap, and only the contact law ends it.

use bevy_ecs::prelude::*;
use glam::DVec3;
use rayon::prelude::*;

use super::contacts::{NO_WALL, PairContacts, Touch, WALL_SLOTS, WallContacts};
use super::geom::{BodyKinematics, sphere_sphere, wall_sphere};
use super::neighbor_list::{NO_SLOT, NeighborList};
use crate::dynamics::StepControl;
use crate::geometry::Walls;
use crate::measurement::Health;
use crate::particles::ParticleCache;

#[inline]
fn body(c: &ParticleCache, i: usize) -> BodyKinematics {
    BodyKinematics { pos: c.pos[i], vel: c.vel[i], ang_vel: c.ang_vel[i], radius: c.radius[i] }
}

/// After a Verlet rebuild, move contact state to the new slots (set `BroadPhase`, after the rebuild).
pub fn remap_pair_contacts(list: Res<NeighborList>, mut pc: ResMut<PairContacts>, cache: Res<ParticleCache>, mut wc: ResMut<WallContacts>) {
    if wc.wall.len() != cache.len() * WALL_SLOTS {
        wc.resize(cache.len());
    }
    let Some(remap) = &list.remap else { return };
    let old_real = pc.touch.iter().filter(|t| t.is_real()).count();
    let touch: Vec<Touch> = remap.iter().map(|&o| if o == NO_SLOT { Touch::None } else { pc.touch[o as usize] }).collect();
    let normal_prev: Vec<DVec3> = remap.iter().map(|&o| if o == NO_SLOT { DVec3::ZERO } else { pc.normal_prev[o as usize] }).collect();
    let new_real = touch.iter().filter(|t| t.is_real()).count();
    pc.lost += (old_real - new_real) as u64;
    pc.touch = touch;
    pc.normal_prev = normal_prev;
    let n = remap.len();
    pc.resize(n);
}

/// Particle–particle detection and geometry (set `NarrowPhase`).
pub fn detect_pair_contacts(list: Res<NeighborList>, cache: Res<ParticleCache>, ctl: Res<StepControl>, mut pc: ResMut<PairContacts>) {
    let dt = ctl.dt_s;
    let c = &*cache;
    let pc = &mut *pc;
    (&list.pairs, &mut pc.touch, &mut pc.normal_prev, &mut pc.geom).into_par_iter().with_min_len(512).for_each(
        |(pair, touch, n_prev, geom)| {
            let (i, j) = (pair[0] as usize, pair[1] as usize);
            let d = c.pos[j] - c.pos[i];
            let dist2 = d.length_squared();
            let prev = if touch.is_real() {
                Some(*n_prev)
            } else {
                let rsum = c.radius[i] + c.radius[j];
                if dist2 > rsum * rsum {
                    return;
                }
                None
            };
            let g = sphere_sphere(&body(c, i), &body(c, j), d, dist2.sqrt(), prev, dt);
            *touch = if prev.is_some() { Touch::Existing } else { Touch::New };
            *n_prev = g.normal;
            *geom = g;
        },
    );
}

/// Particle–wall detection and geometry (set `NarrowPhase`).
pub fn detect_wall_contacts(walls: Res<Walls>, cache: Res<ParticleCache>, ctl: Res<StepControl>, mut wc: ResMut<WallContacts>, mut health: ResMut<Health>) {
    let dt = ctl.dt_s;
    let c = &*cache;
    let wc = &mut *wc;
    let overflow = (
        wc.wall.par_chunks_mut(WALL_SLOTS),
        wc.touch.par_chunks_mut(WALL_SLOTS),
        wc.normal_prev.par_chunks_mut(WALL_SLOTS),
        wc.geom.par_chunks_mut(WALL_SLOTS),
    )
        .into_par_iter()
        .enumerate()
        .with_min_len(64)
        .filter_map(|(p, (ids, touch, n_prev, geom))| {
            let b = body(c, p);
            // 1. existing contacts: update geometry (the law decides whether they end)
            for k in 0..WALL_SLOTS {
                if ids[k] == NO_WALL {
                    continue;
                }
                let w = &walls.list[ids[k] as usize];
                let near = w.shape.nearest(b.pos);
                geom[k] = wall_sphere(&b, near.normal, near.gap_m, |x| w.velocity_at(x), w.angular_velocity(), Some(n_prev[k]), dt);
                n_prev[k] = geom[k].normal;
                touch[k] = Touch::Existing;
            }
            // 2. new contacts with parts not already in a slot
            let rho = (b.pos.y * b.pos.y + b.pos.z * b.pos.z).sqrt();
            let mut overflow = false;
            let candidates = walls.always.iter().chain(walls.parts_near_x(b.pos.x).iter());
            for &id in candidates {
                let w = &walls.list[id as usize];
                if rho - b.radius > w.rho_max_m
                    || b.pos.x + b.radius < w.x_range_m[0]
                    || b.pos.x - b.radius > w.x_range_m[1]
                    || w.gap_lower_bound(b.pos, rho) >= b.radius
                {
                    continue;
                }
                let near = w.shape.nearest(b.pos);
                if near.gap_m >= b.radius || ids.contains(&id) {
                    continue;
                }
                let Some(k) = ids.iter().position(|&x| x == NO_WALL) else {
                    overflow = true;
                    continue;
                };
                ids[k] = id;
                geom[k] = wall_sphere(&b, near.normal, near.gap_m, |x| w.velocity_at(x), w.angular_velocity(), None, dt);
                n_prev[k] = geom[k].normal;
                touch[k] = Touch::New;
            }
            if overflow { Some(p) } else { None }
        })
        .min();
    if let Some(p) = overflow {
        health.fail(format!("particle {p} touches more than {WALL_SLOTS} wall parts at once (wall-slot overflow)"));
    }
}
