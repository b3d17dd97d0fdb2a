//! Narrow phase: exact contact detection and contact geometry (normal and overlap) for every candidate
//! pair and wall part.
//!
//! Contact creation follows Yade: a particle pair becomes a contact at first touch, u_n ≥ 0
//! (`Ig2_Sphere_Sphere`), a wall contact when u_n > 0 (`Ig2_Facet_Sphere`). Once real, a contact keeps
//! its geometry updated every step whatever its overlap, and only the contact law ends it.

use bevy_ecs::prelude::*;
use rayon::prelude::*;

use glam::DVec3;

use super::contacts::{ContactPoint, NO_ENTRY, PairContacts, PairPoint, Reorder, Touch, WallContacts, pair_normal_overlap};
use super::neighbor_list::{NO_SLOT, NeighborList};
use crate::geometry::Walls;
use crate::measurement::Health;
use crate::particles::ParticleCache;
use crate::particles::cache::grains_ahead;

/// After a Verlet rebuild, rebuild the pair entries in the new slot order (set `BroadPhase`, after the
/// rebuild): real and held entries follow their pair; ended ones are dropped.
pub fn remap_pair_contacts(list: Res<NeighborList>, cache: Res<ParticleCache>, mut pc: ResMut<PairContacts>, mut health: ResMut<Health>) {
    pc.remap = None;
    pc.reorder = None;
    let Some(remap) = &list.remap else { return };
    let pc = &mut *pc;
    // 1. where each surviving entry goes: new slot order, so the entries are sorted by pair again.
    //    Branch-free (whether a slot has a surviving entry is a coin toss): a slot without an old slot reads
    //    the sentinel NO_ENTRY past the old `of_slot`'s end, an index without an entry the sentinel `false`
    //    past `alive`'s; every slot writes its entry, the count advancing only for a survivor.
    let alive: Vec<bool> = pc.touch.iter().zip(&pc.held).map(|(t, &h)| t.is_real() | h).chain([false]).collect();
    let entries = pc.len() as u32;
    let old_slots = pc.of_slot.len() as u32;
    pc.of_slot.push(NO_ENTRY); // the sentinel (this `of_slot` is replaced below)
    let room = pc.len() + pc.len() / 16 + 64; // for the contacts that appear before the next rebuild
    let mut of_slot = vec![NO_ENTRY; remap.len()];
    // Every slot writes at `from[n]`, n the survivors so far: at most the old entries, below `room`.
    let mut from: Vec<u32> = vec![0; room];
    let mut n = 0;
    for (&o, new) in remap.iter().zip(&mut of_slot) {
        let e = pc.of_slot[o.min(old_slots) as usize];
        let keep = alive[e.min(entries) as usize];
        *new = if keep { n as u32 } else { NO_ENTRY };
        from[n] = e;
        n += keep as usize;
    }
    from.truncate(n);
    // the old slot index and the flags are done with: freed before the reorder's moves exist (a large run's
    // memory peak is a rebuild)
    drop(alive);
    pc.of_slot = of_slot;
    let old_real = pc.count_real();
    // 2. reorder the arrays in place (a copy would hold old and new at once: a large run's peak); the pairs
    //    first, then the force reduction's index of the reordered entries beside the other arrays' reorders
    //    (each is serial work of every rebuild: side by side, neither thread waits for the other's).
    let reorder = Reorder::new(&from, pc.len());
    let (pair, touch, held, contact, out, incidence) =
        (&mut pc.pair, &mut pc.touch, &mut pc.held, &mut pc.contact, &mut pc.out, &mut pc.incidence);
    reorder.apply(pair, room);
    let pair = &*pair;
    rayon::join(
        || incidence.build(pair, cache.len()),
        || {
            reorder.apply(touch, room);
            reorder.apply(held, room);
            reorder.apply(contact, room);
            reorder.apply(out, room);
        },
    );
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
    pc.reorder = Some(reorder);
    // the surviving entries are pairs of the list, in its order
    (pc.sorted_len, pc.sorted_reach) = (pc.len(), list.index_reach);
}

/// Particle–particle detection and geometry (set `NarrowPhase`): update every entry (an ended or held
/// one becomes a new contact when its pair touches again), then append the candidates that touch for
/// the first time since the last rebuild, in slot order.
pub fn detect_pair_contacts(list: Res<NeighborList>, cache: Res<ParticleCache>, mut pc: ResMut<PairContacts>) {
    pair_contacts(&list, &cache, &mut pc);
}

/// Geometry of a pair (i, j) that touches: normal from i to j, overlap; None when apart. (A function, always
/// inlined: as a closure it was called out of line from the pair loops, its 40-byte result through memory.)
#[inline(always)]
fn touching(c: &ParticleCache, pair: &[u32; 2]) -> Option<(DVec3, f64)> {
    let (i, j) = (pair[0] as usize, pair[1] as usize);
    pair_normal_overlap(c.pos[i], c.pos[j], c.radius[i] + c.radius[j], true)
}

/// Whether [`touching`] finds the pair touching, without its square root and divisions: the same comparison
/// (a NaN distance touches in both; hence the negated `>`).
#[inline(always)]
#[allow(clippy::neg_cmp_op_on_partial_ord)]
fn touches(c: &ParticleCache, pair: &[u32; 2]) -> bool {
    let (i, j) = (pair[0] as usize, pair[1] as usize);
    let r_sum = c.radius[i] + c.radius[j];
    !((c.pos[j] - c.pos[i]).length_squared() > r_sum * r_sum)
}

/// Both detections (set `NarrowPhase`), side by side: [`detect_pair_contacts`] and [`detect_wall_contacts`]
/// read the same state and write disjoint lists, and each has serial stretches (the pair appends, the wall
/// list's assembly) in which the other's tasks keep the second thread busy.
pub fn detect_contacts(
    walls: Res<Walls>,
    list: Res<NeighborList>,
    cache: Res<ParticleCache>,
    mut pc: ResMut<PairContacts>,
    mut wc: ResMut<WallContacts>,
    mut scratch: Local<WallScratch>,
) {
    let (list, cache) = (&*list, &*cache);
    rayon::join(|| pair_contacts(list, cache, &mut pc), || wall_contacts(&walls, list, cache, &mut wc, &mut scratch));
}

/// The body of [`detect_pair_contacts`].
fn pair_contacts(list: &NeighborList, c: &ParticleCache, pc: &mut PairContacts) {
    // A real contact stays real until the law ends it, and its geometry is the law pass's (it needs last
    // step's normal, which the entry holds until then): here it only stops being new. An entry without a
    // contact (ended, or held by an effect) becomes a new contact when its pair touches again.
    // In chunks side by side (serial, this was a stretch in which the other thread waited), each listing
    // the entries it made new, in order.
    const ENTRY_CHUNK: usize = 1024;
    const _: () = assert!(ENTRY_CHUNK <= 1 << 16, "a chunk's entries are listed as u16");
    let prefetch = c.prefetch_pays();
    let renew = |pair: &[[u32; 2]], touch: &mut [Touch], contact: &mut [PairPoint]| -> Vec<Vec<u32>> {
        (pair.par_chunks(ENTRY_CHUNK), touch.par_chunks_mut(ENTRY_CHUNK), contact.par_chunks_mut(ENTRY_CHUNK))
            .into_par_iter()
            .enumerate()
            .map(|(chunk, (pairs, touch, contact))| {
                // The entries without a contact (a few per cent) are listed first and tested after: on a large bed
                // their bodies' state comes from memory, and in one pass over the entries each test waited for its
                // miss. Listed, their positions are asked for 24 tests ahead (in-process A/B, 2.5·10⁵ grains, 1
                // thread: 7.2–11.4 → 3.4–5.9 ns a grain; 24 ahead ~5 % faster than 8, as fast as 64).
                let mut idle = [0u16; ENTRY_CHUNK];
                let mut idle_len = 0;
                for (k, touch) in touch.iter_mut().enumerate() {
                    let real = touch.is_real();
                    *touch = if real { Touch::Existing } else { Touch::None };
                    idle[idle_len] = k as u16;
                    idle_len += usize::from(!real);
                }
                let idle = &idle[..idle_len];
                const AHEAD: usize = 24;
                let ask = |k: u16| {
                    let [i, j] = pairs[k as usize];
                    c.prefetch_position(i as usize);
                    c.prefetch_position(j as usize);
                };
                if prefetch {
                    idle.iter().take(AHEAD).for_each(|&k| ask(k));
                }
                let mut out = Vec::new();
                for (n, &k) in idle.iter().enumerate() {
                    if let (true, Some(&ahead)) = (prefetch, idle.get(n + AHEAD)) {
                        ask(ahead);
                    }
                    let k = k as usize;
                    if let Some((normal, overlap_m)) = touching(c, &pairs[k]) {
                        touch[k] = Touch::New;
                        contact[k] = PairPoint { normal, overlap_m };
                        out.push((chunk * ENTRY_CHUNK + k) as u32);
                    }
                }
                out
            })
            .collect()
    };
    let entries_before = pc.len();
    // Invariant: every change of the list comes with its remap (`remap_pair_contacts`), and a restored
    // state sets `of_slot` with the list; a mismatch would make the zip below skip slots silently.
    assert_eq!(pc.of_slot.len(), list.pairs.len(), "PairContacts::of_slot is not aligned with the Verlet list");
    // Chunks of slots, each a (mostly empty) vector, concatenated in chunk order: entries are appended in
    // slot order whatever the thread count. (A filtered rayon collect over the slots cost more.) The chunks
    // keep only the slot: on the first step every contact of the bed is fresh, and holding its geometry
    // too (64 B each) beside the growing entries set a large run's peak memory. The append loop computes
    // the geometry again: the same operations on the same inputs, so the same bits.
    const FRESH_CHUNK: usize = 1024;
    let first_slot = |chunk: usize, word: usize| chunk * FRESH_CHUNK + word * 64;
    let window = c.prefetch_window(list.index_reach);
    let scan_fresh = |of_slot: &[u32]| -> Vec<Vec<u32>> {
        (list.pairs.par_chunks(FRESH_CHUNK), of_slot.par_chunks(FRESH_CHUNK))
            .into_par_iter()
            .enumerate()
            .map(|(chunk, (pairs, of_slot))| {
                // Branch-free over the slots: every slot's distance is tested and its hit set as a bit of a
                // word of 64 slots, whose few set bits are then listed. Whether a slot has an entry is a coin
                // toss (~35 % have one): a branch on it was mispredicted on most slots (Intel Xeon host:
                // NarrowPhase 96 → 72 µs a drum step with the earlier branch-free form). That form wrote every
                // slot's index at the running count of hits, a store whose address waits for the previous slot's
                // test; on the AMD EPYC host the scan then ran at ~26 cycles a slot, 130–138 µs a drum step on
                // one thread, against 38 µs for the mask (the forms side by side in one process). The mask is
                // carried in a register: no store and no branch but the rare one on a word with a hit.
                let mut hits = Vec::new();
                for (word, (pairs, of_slot)) in pairs.chunks(64).zip(of_slot.chunks(64)).enumerate() {
                    // On a large bed (`ParticleCache::prefetch_pays`): the grains a window above this word's, whose
                    // lines later words' partners read — or, without a window, the next word's partners.
                    if let Some(w) = window {
                        c.prefetch_grain_positions(grains_ahead(pairs, list.pairs.get(first_slot(chunk, word + 1)), w));
                    } else if prefetch {
                        for pair in list.pairs.get(first_slot(chunk, word + 1)..first_slot(chunk, word + 2)).unwrap_or(&[]) {
                            c.prefetch_position(pair[1] as usize);
                        }
                    }
                    let mut mask = 0u64;
                    for (k, (pair, &e)) in pairs.iter().zip(of_slot).enumerate() {
                        mask |= (((e == NO_ENTRY) & touches(c, pair)) as u64) << k;
                    }
                    let first = (chunk * FRESH_CHUNK + word * 64) as u32;
                    while mask != 0 {
                        hits.push(first + mask.trailing_zeros());
                        mask &= mask - 1;
                    }
                }
                hits
            })
            .collect()
    };
    // The two scans read and write disjoint arrays (the fresh scan reads only the slots without an entry):
    // side by side, a thread done with its share of one takes tasks of the other instead of waiting.
    let (renewed, fresh) = {
        let (pair, touch, contact, of_slot) = (&pc.pair, &mut pc.touch, &mut pc.contact, &pc.of_slot);
        rayon::join(|| renew(pair, touch, contact), || scan_fresh(of_slot))
    };
    pc.reserve(fresh.iter().map(Vec::len).sum());
    for slot in fresh.into_iter().flatten() {
        let pair = list.pairs[slot as usize];
        let (normal, overlap_m) = touching(c, &pair).expect("the scan found this pair touching: same inputs, same result");
        let e = pc.push(pair, Touch::New, PairPoint { normal, overlap_m });
        pc.of_slot[slot as usize] = e;
    }
    // The entries that are new this step, ascending: those made new above, then every appended one.
    let mut new_slots = Vec::with_capacity(renewed.iter().map(Vec::len).sum::<usize>() + pc.len() - entries_before);
    new_slots.extend(renewed.into_iter().flatten());
    new_slots.extend(entries_before as u32..pc.len() as u32);
    debug_assert!(new_slots.iter().all(|&e| pc.touch[e as usize] == Touch::New));
    debug_assert_eq!(new_slots.len(), pc.touch.iter().filter(|t| **t == Touch::New).count());
    pc.new_slots = new_slots;
}

/// One wall contact as the detection builds it: (particle, wall part, touch, geometry, index before).
type WallEntry = (u32, u16, Touch, ContactPoint, u32);

/// Particles per task of the wall detection (the output of one task is one small vector).
const WALL_CHUNK: usize = 128;

/// The wall detection's per-task output buffers, kept from step to step ([`detect_wall_contacts`]'s
/// `Local`, bounded by [`super::keep_small_buffers`]): once they have grown, a step allocates nothing.
/// With vectors allocated in the tasks the detection was slower on 2 threads than on 1.
#[derive(Default)]
pub struct WallScratch {
    chunks: Vec<Vec<WallEntry>>,
}

/// Particle–wall detection and geometry (set `NarrowPhase`): rebuild the compact wall-contact list.
/// Each particle keeps its real contacts of the last step (geometry updated, whatever the overlap: the
/// law decides when they end), then gains the parts it newly touches.
pub fn detect_wall_contacts(
    walls: Res<Walls>,
    list: Res<NeighborList>,
    cache: Res<ParticleCache>,
    mut wc: ResMut<WallContacts>,
    mut scratch: Local<WallScratch>,
) {
    wall_contacts(&walls, &list, &cache, &mut wc, &mut scratch);
}

/// The body of [`detect_wall_contacts`].
fn wall_contacts(walls: &Walls, list: &NeighborList, c: &ParticleCache, wc: &mut WallContacts, scratch: &mut WallScratch) {
    let n = c.len();
    let chunks = &mut scratch.chunks;
    chunks.resize_with(n.div_ceil(WALL_CHUNK), Vec::new);
    let old = &*wc;
    // tasks of at most 2 chunks (`sim::with_helpers_awake`)
    chunks.par_iter_mut().enumerate().with_max_len(2).for_each(|(chunk, out)| {
        out.clear();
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
                // the gap alone first: most candidates do not touch, and need no normal
                if w.shape.gap_m(x) >= r {
                    continue;
                }
                let near = w.shape.nearest(x);
                let cp = ContactPoint { normal: near.normal, normal_prev: near.normal, overlap_m: r - near.gap_m };
                out.push((p as u32, id, Touch::New, cp, NO_SLOT));
            }
        }
    });
    // Exact allocations every step: refilling last step's arrays would keep the capacity of the largest list
    // ever held (the settled bed's, several times the mixing bed's) for the whole run.
    let total: usize = chunks.iter().map(Vec::len).sum();
    // Last step's list is read only by the scan above: free it before the new one is allocated, so a bed
    // with many wall contacts does not hold the two lists and the scan's output at once.
    *wc = WallContacts::default();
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
    for &(p, w, touch, cp, before) in chunks.iter().flatten() {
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
    super::keep_small_buffers(chunks);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three unit spheres: pair [0, 1] overlaps (by 0.5, normal +x), pair [0, 2] is apart.
    fn three_grains() -> ParticleCache {
        let mut c = ParticleCache::default();
        c.resize(3);
        c.radius = vec![1.0; 3];
        c.pos = vec![DVec3::ZERO, DVec3::X * 1.5, DVec3::X * 5.0];
        c
    }

    /// The pass over the entries: real ones become `Existing`, those without a contact `New` exactly where
    /// their pair touches, listed ascending in `new_slots` — across its 1024-entry chunks, with more entries
    /// without a contact in a chunk than its prefetch runs ahead, and the prefetch on and off.
    #[test]
    fn entries_without_a_contact_become_new_exactly_where_their_pair_touches() {
        let c = three_grains();
        let entries = 2500;
        let idle = |e: usize| !e.is_multiple_of(4); // three quarters without a contact: hundreds a chunk
        let touching = |e: usize| e.is_multiple_of(5) || e % 1024 == 1023;
        let mut list = NeighborList::with_skin(0.1);
        let mut pc = PairContacts::default();
        for e in 0..entries {
            let (pair, touch) = (if touching(e) { [0, 1] } else { [0, 2] }, if idle(e) { Touch::None } else { Touch::New });
            list.pairs.push(pair);
            let e = pc.push(pair, touch, PairPoint { normal: DVec3::X, overlap_m: 0.5 });
            pc.of_slot.push(e);
        }
        let want: Vec<u32> = (0..entries).filter(|&e| idle(e) && touching(e)).map(|e| e as u32).collect();
        assert!(want.contains(&1023) && want.contains(&2047), "hits at the chunks' last entries");
        for (threads, prefetch_from) in [(1, 0), (2, 0), (1, usize::MAX)] {
            let (mut pc, mut c) = (pc.clone(), c.clone());
            c.prefetch_from = prefetch_from;
            rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| pair_contacts(&list, &c, &mut pc));
            assert_eq!(pc.new_slots, want, "{threads} thread(s), prefetch from {prefetch_from}");
            for e in 0..entries {
                let expect = match (idle(e), touching(e)) {
                    (false, _) => Touch::Existing,
                    (true, true) => Touch::New,
                    (true, false) => Touch::None,
                };
                assert_eq!(pc.touch[e], expect, "entry {e}");
                if expect == Touch::New {
                    assert_eq!(pc.contact[e], PairPoint { normal: DVec3::X, overlap_m: 0.5 }, "entry {e}: its geometry");
                }
            }
            assert_eq!(pc.len(), entries, "every slot has its entry: nothing appended");
        }
    }

    /// The fresh-pair scan appends exactly the touching slots without an entry, in slot order, across its
    /// 64-slot words and its 1024-slot tasks (hits on the first and last slot of a word and of a task).
    #[test]
    fn fresh_scan_appends_exactly_the_touching_slots_in_slot_order() {
        let c = three_grains();
        let slots = 2600;
        let touching = |s: usize| s.is_multiple_of(7) || s % 64 == 63 || s.is_multiple_of(64) || s % 1024 == 1023 || s == slots - 1;
        let has_entry = |s: usize| s.is_multiple_of(3);
        let mut list = NeighborList::with_skin(0.1);
        list.pairs = (0..slots).map(|s| if touching(s) { [0, 1] } else { [0, 2] }).collect();
        let mut pc = PairContacts { of_slot: vec![NO_ENTRY; slots], ..Default::default() };
        for s in (0..slots).filter(|&s| has_entry(s)) {
            pc.of_slot[s] = pc.push(list.pairs[s], Touch::Existing, PairPoint { normal: DVec3::X, overlap_m: 0.5 });
        }
        let before = pc.len();
        let want: Vec<usize> = (0..slots).filter(|&s| touching(s) && !has_entry(s)).collect();
        assert!((0..slots.div_ceil(64)).all(|w| want.iter().any(|&s| s / 64 == w)), "the pattern has hits in every word");
        // first and last slot of a word (64, 127) and of a task (1024, 2047), and the list's last slot
        assert!([64, 127, 1024, 2047, slots - 1].iter().all(|s| want.contains(s)), "the pattern hits the boundaries");
        for threads in [1, 2] {
            let mut pc = pc.clone();
            rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| pair_contacts(&list, &c, &mut pc));
            let mut got: Vec<(u32, usize)> =
                (0..slots).filter(|&s| pc.of_slot[s] != NO_ENTRY && pc.of_slot[s] as usize >= before).map(|s| (pc.of_slot[s], s)).collect();
            got.sort();
            assert_eq!(got.iter().map(|&(_, s)| s).collect::<Vec<_>>(), want, "{threads} thread(s)");
            assert_eq!(pc.len(), before + want.len());
            assert!((before..pc.len()).all(|e| pc.touch[e] == Touch::New && pc.pair[e] == [0, 1]));
            assert!((0..before).all(|e| pc.touch[e] == Touch::Existing));
        }
    }
}
