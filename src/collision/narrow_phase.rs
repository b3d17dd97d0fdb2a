//! Narrow phase: exact contact detection and contact geometry (normal and overlap) for every candidate
//! pair and wall part.
//!
//! Contact creation follows Yade: a particle pair becomes a contact at first touch, u_n ≥ 0
//! (`Ig2_Sphere_Sphere`), a wall contact when u_n > 0 (`Ig2_Facet_Sphere`). Once real, a contact keeps
//! its geometry updated every step whatever its overlap, and only the contact law ends it.

use bevy_ecs::prelude::*;
use rayon::prelude::*;

use super::contacts::{ContactPoint, NO_WALL, PairContacts, SlotForce, Touch, WALL_SLOTS, WallContacts};
use super::neighbor_list::{NO_SLOT, NeighborList};
use crate::geometry::Walls;
use crate::measurement::Health;
use crate::particles::ParticleCache;

/// After a Verlet rebuild, move contact state to the new slots (set `BroadPhase`, after the rebuild).
pub fn remap_pair_contacts(
    list: Res<NeighborList>,
    mut pc: ResMut<PairContacts>,
    cache: Res<ParticleCache>,
    mut wc: ResMut<WallContacts>,
    mut health: ResMut<Health>,
) {
    if wc.wall.len() != cache.len() * WALL_SLOTS {
        wc.resize(cache.len());
    }
    let Some(remap) = &list.remap else { return };
    let old_real = pc.touch.iter().filter(|t| t.is_real()).count();
    let touch: Vec<Touch> = remap.iter().map(|&o| if o == NO_SLOT { Touch::None } else { pc.touch[o as usize] }).collect();
    let contact: Vec<ContactPoint> =
        remap.iter().map(|&o| if o == NO_SLOT { ContactPoint::default() } else { pc.contact[o as usize] }).collect();
    let new_real = touch.iter().filter(|t| t.is_real()).count();
    pc.lost += (old_real - new_real) as u64;
    if old_real != new_real {
        // Cannot happen while the skin exceeds every real contact's gap; if it does, the run is wrong.
        health.fail(format!(
            "{} real contacts fell out of the Verlet list (skin {} m too small for the bonds' stretch)",
            old_real - new_real,
            list.skin_m
        ));
    }
    pc.touch = touch;
    pc.contact = contact;
    let out = remap.iter().map(|&o| if o == NO_SLOT { SlotForce::default() } else { pc.out[o as usize] }).collect();
    pc.out = out;
    let n = remap.len();
    pc.resize(n);
}

/// Particle–particle detection and geometry (set `NarrowPhase`).
pub fn detect_pair_contacts(list: Res<NeighborList>, cache: Res<ParticleCache>, mut pc: ResMut<PairContacts>) {
    let c = &*cache;
    let pc = &mut *pc;
    (&list.pairs, &mut pc.touch, &mut pc.contact).into_par_iter().with_min_len(1024).for_each(|(pair, touch, contact)| {
        let (i, j) = (pair[0] as usize, pair[1] as usize);
        let d = c.pos[j] - c.pos[i];
        let dist2 = d.length_squared();
        let rsum = c.radius[i] + c.radius[j];
        let existing = touch.is_real();
        if existing {
            *touch = Touch::Existing;
        } else if dist2 <= rsum * rsum {
            *touch = Touch::New;
        } else {
            return;
        }
        let dist = dist2.sqrt();
        let normal = d / dist;
        let normal_prev = if existing { contact.normal } else { normal };
        *contact = ContactPoint { normal, normal_prev, overlap_m: rsum - dist };
    });
    // rayon's collect keeps the sequential order, so the list is ascending whatever the thread count
    pc.new_slots = pc.touch.par_iter().enumerate().with_min_len(4096).filter(|(_, t)| **t == Touch::New).map(|(k, _)| k as u32).collect();
}

/// Particle–wall detection and geometry (set `NarrowPhase`).
pub fn detect_wall_contacts(
    walls: Res<Walls>,
    list: Res<NeighborList>,
    cache: Res<ParticleCache>,
    mut wc: ResMut<WallContacts>,
    mut health: ResMut<Health>,
) {
    let c = &*cache;
    let wc = &mut *wc;
    let overflow = (wc.wall.par_chunks_mut(WALL_SLOTS), wc.touch.par_chunks_mut(WALL_SLOTS), wc.contact.par_chunks_mut(WALL_SLOTS))
        .into_par_iter()
        .enumerate()
        .with_min_len(128)
        .filter_map(|(p, (ids, touch, contact))| {
            let (x, r) = (c.pos[p], c.radius[p]);
            // 1. existing contacts: update geometry (the law decides whether they end)
            for k in 0..WALL_SLOTS {
                if ids[k] != NO_WALL {
                    let near = walls.list[ids[k] as usize].shape.nearest(x);
                    contact[k] = ContactPoint { normal: near.normal, normal_prev: contact[k].normal, overlap_m: r - near.gap_m };
                    touch[k] = Touch::Existing;
                }
            }
            // 2. new contacts with parts not already in a slot
            let rho = (x.y * x.y + x.z * x.z).sqrt();
            let mut overflow = false;
            let near_mask = list.static_near[p];
            let statics = walls.always.iter().enumerate().filter(|(k, _)| near_mask >> k & 1 == 1).map(|(_, id)| id);
            for &id in statics.chain(walls.parts_near_x(x.x).iter()) {
                let w = &walls.list[id as usize];
                if rho - r > w.rho_max_m || x.x + r < w.x_range_m[0] || x.x - r > w.x_range_m[1] || w.gap_lower_bound(x, rho) >= r {
                    continue;
                }
                if ids.contains(&id) {
                    continue;
                }
                let near = w.shape.nearest(x);
                if near.gap_m >= r {
                    continue;
                }
                let Some(k) = ids.iter().position(|&s| s == NO_WALL) else {
                    overflow = true;
                    continue;
                };
                ids[k] = id;
                contact[k] = ContactPoint { normal: near.normal, normal_prev: near.normal, overlap_m: r - near.gap_m };
                touch[k] = Touch::New;
            }
            if overflow { Some(p) } else { None }
        })
        .min();
    wc.new_slots = wc.touch.par_iter().enumerate().with_min_len(4096).filter(|(_, t)| **t == Touch::New).map(|(k, _)| k as u32).collect();
    if let Some(p) = overflow {
        health.fail(format!("particle {p} touches more than {WALL_SLOTS} wall parts at once (wall-slot overflow)"));
    }
}
