//! Narrow phase: exact contact detection and contact geometry (normal and overlap) for every candidate
//! pair and wall part.
//!
//! Contact creation follows Yade: a particle pair becomes a contact at first touch, u_n ≥ 0
//! (`Ig2_Sphere_Sphere`), a wall contact when u_n > 0 (`Ig2_Facet_Sphere`). Once real, a contact keeps
//! its geometry updated every step whatever its overlap, and only the contact law ends it.

use bevy_ecs::prelude::*;
use rayon::prelude::*;

use glam::DVec3;

use super::contacts::{ContactPoint, NO_ENTRY, PairContacts, Touch, WallContacts, gather_in_place};
use super::neighbor_list::{NO_SLOT, NeighborList};
use crate::geometry::Walls;
use crate::measurement::Health;
use crate::particles::ParticleCache;

/// After a Verlet rebuild, rebuild the pair entries in the new slot order (set `BroadPhase`, after the
/// rebuild): real and held entries follow their pair; ended ones are dropped.
pub fn remap_pair_contacts(list: Res<NeighborList>, mut pc: ResMut<PairContacts>, mut health: ResMut<Health>) {
    pc.remap = None;
    let Some(remap) = &list.remap else { return };
    let pc = &mut *pc;
    // 1. where each surviving entry goes: new slot order, so the entries are sorted by pair again
    let mut of_slot = vec![NO_ENTRY; remap.len()];
    let room = pc.len() + pc.len() / 16 + 64; // for the contacts that appear before the next rebuild
    let mut from: Vec<u32> = Vec::with_capacity(room);
    for (slot, &o) in remap.iter().enumerate() {
        let Some(&e) = (o != NO_SLOT).then(|| pc.of_slot.get(o as usize)).flatten() else { continue };
        if e != NO_ENTRY && (pc.touch[e as usize].is_real() || pc.held[e as usize]) {
            of_slot[slot] = from.len() as u32;
            from.push(e);
        }
    }
    let old_real = pc.count_real();
    // 2. reorder the arrays in place (a copy would hold old and new at once: a large run's peak)
    // (two halves side by side: this is serial work of every rebuild)
    let (pair, touch, held, contact, out) = (&mut pc.pair, &mut pc.touch, &mut pc.held, &mut pc.contact, &mut pc.out);
    rayon::join(
        || {
            gather_in_place(pair, &from, room);
            gather_in_place(touch, &from, room);
            gather_in_place(held, &from, room);
        },
        || {
            gather_in_place(contact, &from, room);
            gather_in_place(out, &from, room);
        },
    );
    pc.of_slot = of_slot;
    pc.incidence.invalidate();
    let new_real = pc.count_real();
    pc.lost += (old_real - new_real) as u64;
    if old_real != new_real {
        // Cannot happen while the skin exceeds every real contact's gap; if it does, the run is wrong.
        health.fail(format!(
            "{} real contacts fell out of the Verlet list (skin {} m too small for the bonds' stretch)",
            old_real - new_real,
            list.skin_m
        ));
    }
    pc.remap = Some(from);
}

/// Particle–particle detection and geometry (set `NarrowPhase`): update every entry (an ended or held
/// one becomes a new contact when its pair touches again), then append the candidates that touch for
/// the first time since the last rebuild, in slot order.
pub fn detect_pair_contacts(list: Res<NeighborList>, cache: Res<ParticleCache>, mut pc: ResMut<PairContacts>) {
    let c = &*cache;
    let pc = &mut *pc;
    // Geometry of a touching pair (i, j): normal from i to j, overlap; None when apart.
    let touching = |pair: &[u32; 2], existing: bool| {
        let (i, j) = (pair[0] as usize, pair[1] as usize);
        let d = c.pos[j] - c.pos[i];
        let dist2 = d.length_squared();
        let rsum = c.radius[i] + c.radius[j];
        if !existing && dist2 > rsum * rsum {
            return None;
        }
        let dist = dist2.sqrt();
        Some((d / dist, rsum - dist))
    };
    // Tasks of 256 entries (~14 on the drum, not 2 of 1024): a worker that wakes late still finds work
    // to take, instead of the caller running both halves (measured with the same change in the law pass:
    // 2-thread drum bench 6.41–7.05 M particle-steps/s against 5.45–6.56 M).
    (&pc.pair, &mut pc.touch, &mut pc.contact).into_par_iter().with_min_len(256).for_each(|(pair, touch, contact)| {
        let existing = touch.is_real();
        let Some((normal, overlap_m)) = touching(pair, existing) else { return };
        let normal_prev = if existing { contact.normal } else { normal };
        *touch = if existing { Touch::Existing } else { Touch::New };
        *contact = ContactPoint { normal, normal_prev, overlap_m };
    });
    // Invariant: every change of the list comes with its remap (`remap_pair_contacts`), and a restored
    // state sets `of_slot` with the list; a mismatch would make the zip below skip slots silently.
    assert_eq!(pc.of_slot.len(), list.pairs.len(), "PairContacts::of_slot is not aligned with the Verlet list");
    // Chunks of slots, each a (mostly empty) vector, concatenated in chunk order: entries are appended in
    // slot order whatever the thread count. (A filtered rayon collect over the slots cost more.)
    const FRESH_CHUNK: usize = 1024;
    let fresh: Vec<Vec<(u32, ContactPoint)>> = (list.pairs.par_chunks(FRESH_CHUNK), pc.of_slot.par_chunks(FRESH_CHUNK))
        .into_par_iter()
        .enumerate()
        .map(|(chunk, (pairs, of_slot))| {
            let mut out = Vec::new();
            for (k, (pair, &e)) in pairs.iter().zip(of_slot).enumerate() {
                if e != NO_ENTRY {
                    continue;
                }
                if let Some((normal, overlap_m)) = touching(pair, false) {
                    out.push(((chunk * FRESH_CHUNK + k) as u32, ContactPoint { normal, normal_prev: normal, overlap_m }));
                }
            }
            out
        })
        .collect();
    for (slot, cp) in fresh.into_iter().flatten() {
        let e = pc.push(list.pairs[slot as usize], Touch::New, cp);
        pc.of_slot[slot as usize] = e;
    }
    // A plain loop: rayon's collect of a filtered iterator took ~28 µs a drum step for ~3600 one-byte flags.
    pc.new_slots = pc.touch.iter().enumerate().filter(|(_, t)| **t == Touch::New).map(|(k, _)| k as u32).collect();
}

/// One wall contact as the detection builds it: (particle, wall part, touch, geometry, index before).
type WallEntry = (u32, u16, Touch, ContactPoint, u32);

/// Particles per task of the wall detection (the output of one task is one small vector).
const WALL_CHUNK: usize = 512;

/// Particle–wall detection and geometry (set `NarrowPhase`): rebuild the compact wall-contact list.
/// Each particle keeps its real contacts of the last step (geometry updated, whatever the overlap: the
/// law decides when they end), then gains the parts it newly touches.
pub fn detect_wall_contacts(walls: Res<Walls>, list: Res<NeighborList>, cache: Res<ParticleCache>, mut wc: ResMut<WallContacts>) {
    let c = &*cache;
    let n = c.len();
    let old = &*wc;
    let chunks: Vec<Vec<WallEntry>> = (0..n.div_ceil(WALL_CHUNK))
        .into_par_iter()
        .map(|chunk| {
            let mut out: Vec<WallEntry> = Vec::new();
            for p in chunk * WALL_CHUNK..((chunk + 1) * WALL_CHUNK).min(n) {
                let near_mask = list.static_near.get(p).copied().unwrap_or(u8::MAX);
                let agitator_parts = list.agitator_near(p);
                if near_mask == 0 && agitator_parts.is_empty() && old.of(p).is_empty() {
                    continue; // most grains: nothing in reach, nothing kept
                }
                let (x, r) = (c.pos[p], c.radius[p]);
                let first = out.len();
                // 1. contacts kept from the last step
                for k in old.of(p) {
                    if old.touch[k].is_real() {
                        let near = walls.list[old.wall[k] as usize].shape.nearest(x);
                        let cp = ContactPoint { normal: near.normal, normal_prev: old.contact[k].normal, overlap_m: r - near.gap_m };
                        out.push((p as u32, old.wall[k], Touch::Existing, cp, k as u32));
                    }
                }
                // 2. new contacts with parts not already touched
                let rho = (x.y * x.y + x.z * x.z).sqrt();
                let statics = walls.always.iter().enumerate().filter(|(k, _)| near_mask >> k & 1 == 1).map(|(_, id)| id);
                for &id in statics.chain(agitator_parts.iter()) {
                    let w = &walls.list[id as usize];
                    if rho - r > w.rho_max_m || x.x + r < w.x_range_m[0] || x.x - r > w.x_range_m[1] || w.gap_lower_bound(x, rho) >= r {
                        continue;
                    }
                    if out[first..].iter().any(|e| e.1 == id) {
                        continue;
                    }
                    let near = w.shape.nearest(x);
                    if near.gap_m >= r {
                        continue;
                    }
                    let cp = ContactPoint { normal: near.normal, normal_prev: near.normal, overlap_m: r - near.gap_m };
                    out.push((p as u32, id, Touch::New, cp, NO_SLOT));
                }
            }
            out
        })
        .collect();
    // Exact allocations every step: refilling last step's arrays would keep the capacity of the largest list
    // ever held (the settled bed's, several times the mixing bed's) for the whole run.
    let total: usize = chunks.iter().map(Vec::len).sum();
    let mut next = WallContacts {
        start: Vec::new(),
        particle: Vec::with_capacity(total),
        wall: Vec::with_capacity(total),
        touch: Vec::with_capacity(total),
        contact: Vec::with_capacity(total),
        force: vec![DVec3::ZERO; total],
        moment: vec![DVec3::ZERO; total],
        point: vec![DVec3::ZERO; total],
        new_slots: Vec::new(),
        remap: Vec::with_capacity(total),
    };
    for (p, w, touch, cp, before) in chunks.into_iter().flatten() {
        if touch == Touch::New {
            next.new_slots.push(next.particle.len() as u32);
        }
        next.particle.push(p);
        next.wall.push(w);
        next.touch.push(touch);
        next.contact.push(cp);
        next.remap.push(before);
    }
    next.index_by_particle(n);
    *wc = next;
}
