//! Contact storage owned by the core: which particle pairs and wall parts touch, their geometry, and
//! the forces the contact law wrote for them this step. Law-specific history lives beside it, in
//! [`crate::contact_laws::ContactHistory`], aligned entry for entry.
//!
//! Layout (STYLE.md "contacts live in a resource"): both kinds are compact lists of the contacts that
//! exist — [`PairContacts`], indexed from the Verlet slots, and [`WallContacts`], sorted by particle —
//! as flat arrays, so the hot loops stream dense memory, a grain's storage follows its real contacts
//! rather than its candidates, and the force reduction visits every contact of a particle in one fixed
//! order, whatever the thread count.

use bevy_ecs::prelude::*;
use glam::DVec3;

/// What the narrow phase stores for a real contact: the current normal (from body 1 to body 2) and
/// overlap. The rest of Yade's ScGeom (contact point, shear increment, rotation axes) follows from these,
/// the previous normal and the bodies' velocities, and is evaluated where the law needs it
/// ([`crate::collision::geom`]), so the hot loops stream 32 bytes per contact instead of 160.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactPoint {
    pub normal: DVec3,
    /// The normal of the previous step (equal to `normal` on a new contact), for Yade's `rotate`.
    pub normal_prev: DVec3,
    /// u_n \[m\], > 0 when overlapping.
    pub overlap_m: f64,
}

/// What a pair entry stores: a normal (from body 1 to body 2) and an overlap u_n \[m\] — this step's once the
/// law pass has run. The narrow phase writes those of a new contact; the law pass computes an existing
/// contact's from the positions ([`pair_normal_overlap`]) and reads the stored, last step's, normal first as
/// the previous one. One pass over the entries instead of two, and no previous normal to store (24 B per
/// contact). Wall contacts keep [`ContactPoint`]: their nearest-point query is the narrow phase's.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairPoint {
    pub normal: DVec3,
    /// u_n \[m\], > 0 when overlapping.
    pub overlap_m: f64,
}

/// Normal (from i to j) and overlap of spheres at `x_i`, `x_j` with radius sum `r_sum`; None when
/// `only_touching` and they are apart. The narrow phase and the law pass both call it, so a contact's
/// geometry has the same bits whichever of the two computes it.
#[inline(always)]
pub fn pair_normal_overlap(x_i: DVec3, x_j: DVec3, r_sum: f64, only_touching: bool) -> Option<(DVec3, f64)> {
    let d = x_j - x_i;
    let dist2 = d.length_squared();
    if only_touching && dist2 > r_sum * r_sum {
        return None;
    }
    let dist = dist2.sqrt();
    Some((d / dist, r_sum - dist))
}

/// Whether a slot holds a real contact (Yade's `isReal`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u8)]
pub enum Touch {
    /// No contact.
    #[default]
    None = 0,
    /// Created this step (Yade's `isFresh`): its law history must be initialised.
    New = 1,
    /// Existed on the previous step.
    Existing = 2,
}

impl Touch {
    /// True for a real contact.
    #[inline]
    pub fn is_real(self) -> bool {
        self != Touch::None
    }
}

/// Force and torque a particle-pair contact applies this step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SlotForce {
    /// Force on body 2 (the higher index) \[N\]; body 1 gets the opposite.
    pub force2: DVec3,
    /// Torque on body 1 \[N·m\], lever arm and law moment included. Body 2's follows without storage:
    /// t2 = (x1 − x2) × f2 − t1 (the two lever arms meet at the contact point).
    pub torque1: DVec3,
}

/// Marker of a Verlet slot without a contact entry ([`PairContacts::of_slot`]).
pub const NO_ENTRY: u32 = u32::MAX;

/// Particle–particle contacts: one entry per pair that touches (or that an effect holds, see `held`),
/// not one per Verlet candidate — about 1.2–1.8 entries per grain against 3.2 candidates in the drum.
///
/// Entries are sorted by pair after each Verlet rebuild; contacts created between rebuilds are
/// appended in the order the narrow phase found them, and a contact that ends keeps its entry (touch
/// `None`, force zero) until the next rebuild, so its pair gets the same entry back if it touches again.
/// Law history ([`crate::contact_laws::ContactHistory::pair`]) is aligned entry for entry.
#[derive(Resource, Default, Debug, Clone)]
pub struct PairContacts {
    /// The two particles, i < j.
    pub pair: Vec<[u32; 2]>,
    pub touch: Vec<Touch>,
    /// Kept by an effect after the contact ended (a liquid bridge of `capillary_cohesion`): the entry
    /// survives rebuilds and the effect writes its force into `out`.
    pub held: Vec<bool>,
    /// Normal and overlap ([`PairPoint`]: a new contact's from the narrow phase, an existing one's from
    /// the law pass).
    pub contact: Vec<PairPoint>,
    /// The law's output per entry; zero for entries without a contact (unless held), so the force
    /// reduction can add every entry of a particle without looking at `touch`.
    pub out: Vec<SlotForce>,
    /// Per Verlet slot, its entry or [`NO_ENTRY`].
    pub of_slot: Vec<u32>,
    /// Real contacts dropped by a Verlet rebuild because their pair left the list (must stay 0).
    pub lost: u64,
    /// Entries whose contact was created this step, ascending (the bond system visits only these).
    pub new_slots: Vec<u32>,
    /// Set on the step of a Verlet rebuild: new entry → its entry before the rebuild.
    pub remap: Option<Vec<u32>>,
    /// Set with `remap`: the moves that reordered the per-entry arrays, for the arrays beside them
    /// (law history) to follow.
    pub reorder: Option<Reorder>,
    /// Per particle, its entries in the force reduction's order ([`PairIncidence`]).
    pub incidence: PairIncidence,
    /// Entries `0..sorted_len` are in pair order, as the last Verlet rebuild left them (those after were
    /// appended since), and their j − i is at most `sorted_reach`: what the law pass's prefetch relies on
    /// (a hint only: wrong values cost time, never a result). Zero when unknown (a restored state).
    pub sorted_len: usize,
    pub sorted_reach: u32,
}

impl PairContacts {
    /// Number of entries.
    pub fn len(&self) -> usize {
        self.pair.len()
    }

    /// True without entries.
    pub fn is_empty(&self) -> bool {
        self.pair.is_empty()
    }

    /// Make room for `additional` more entries without a reallocation in between (plus a sixteenth of
    /// the entries, for the contacts that appear before the next rebuild).
    pub fn reserve(&mut self, additional: usize) {
        if self.pair.len() + additional > self.pair.capacity() {
            self.grow(additional + self.pair.len() / 16 + 64);
        }
    }

    /// Room for `more` entries in every per-entry array, exactly (no doubling: these arrays are most of a
    /// large run's memory).
    fn grow(&mut self, more: usize) {
        self.pair.reserve_exact(more);
        self.touch.reserve_exact(more);
        self.held.reserve_exact(more);
        self.contact.reserve_exact(more);
        self.out.reserve_exact(more);
    }

    /// Append an entry for `pair` (no force yet) and return its index.
    pub fn push(&mut self, pair: [u32; 2], touch: Touch, contact: PairPoint) -> u32 {
        if self.pair.len() == self.pair.capacity() {
            self.grow(self.pair.len() / 16 + 64); // by a sixteenth, not Vec's doubling
        }
        self.pair.push(pair);
        self.touch.push(touch);
        self.held.push(false);
        self.contact.push(contact);
        self.out.push(SlotForce::default());
        (self.pair.len() - 1) as u32
    }

    /// Number of real contacts.
    pub fn count_real(&self) -> usize {
        self.touch.iter().filter(|t| t.is_real()).count()
    }

    /// Bring [`Self::incidence`] up to date with the entries of `n` particles: index the entries appended
    /// since the last call (laying the index out again where a particle runs out of free places), or index
    /// all of them after a rebuild or a restore.
    pub fn update_incidence(&mut self, n: usize) {
        self.incidence.update(&self.pair, n);
    }

    /// The entry of the real contact between particles i < j, if any.
    pub fn find(&self, i: u32, j: u32) -> Option<usize> {
        (0..self.len()).find(|&k| self.pair[k] == [i, j] && self.touch[k].is_real())
    }
}

/// Particle–wall contacts: a compact list of the contacts that exist, sorted by particle, so that a
/// grain away from the walls (most of them) costs one index and nothing else.
///
/// Particle p's entries are `start[p]..start[p+1]`: the contacts it kept from the last step, in their old
/// order, then those created this step, in the order the detection found them. The list is rebuilt by
/// every detection; `remap` says where each entry was before, so law history can follow it.
#[derive(Resource, Default, Debug, Clone)]
pub struct WallContacts {
    /// Length particles + 1.
    pub start: Vec<u32>,
    /// The particle of each entry.
    pub particle: Vec<u32>,
    /// The wall part of each entry.
    pub wall: Vec<u16>,
    /// `New` or `Existing` after detection; the law sets `None` on a contact it ends (dropped at the
    /// next detection).
    pub touch: Vec<Touch>,
    /// This step's normal (from the wall to the particle) and overlap.
    pub contact: Vec<ContactPoint>,
    /// Force on the particle \[N\] (the wall gets the opposite).
    pub force: Vec<DVec3>,
    /// Law moment on the particle \[N·m\], lever arm excluded (the wall gets the opposite).
    pub moment: Vec<DVec3>,
    /// Contact point of this step's law evaluation \[m\] (for lever arms after the particle moved).
    pub point: Vec<DVec3>,
    /// Entries created this step, ascending.
    pub new_slots: Vec<u32>,
    /// Per entry, its index before this step's detection, or [`crate::collision::neighbor_list::NO_SLOT`] for a new contact.
    pub remap: Vec<u32>,
}

impl WallContacts {
    /// Number of entries.
    pub fn len(&self) -> usize {
        self.particle.len()
    }

    /// True when no particle touches a wall.
    pub fn is_empty(&self) -> bool {
        self.particle.is_empty()
    }

    /// The entries of particle `p` (empty before the first detection).
    #[inline]
    pub fn of(&self, p: usize) -> std::ops::Range<usize> {
        match (self.start.get(p), self.start.get(p + 1)) {
            (Some(&a), Some(&b)) => a as usize..b as usize,
            _ => 0..0,
        }
    }

    /// Number of real wall contacts.
    pub fn count_real(&self) -> usize {
        self.touch.iter().filter(|t| t.is_real()).count()
    }

    /// `start` for `n` particles from `particle`, which must be sorted: start[p] = the entries of particles
    /// below p, written range by range (a count and a prefix sum over all n particles cost more, most
    /// particles having no wall contact).
    pub fn index_by_particle(&mut self, n: usize) {
        debug_assert!(self.particle.windows(2).all(|w| w[0] <= w[1]) && self.particle.last().is_none_or(|&p| (p as usize) < n));
        let start = &mut self.start;
        start.clear();
        start.reserve_exact(n + 1);
        for (k, &p) in self.particle.iter().enumerate() {
            // particles start.len()..=p have exactly k entries before them
            let upto = p as usize + 1;
            if upto > start.len() {
                start.resize(upto, k as u32);
            }
        }
        start.resize(n + 1, self.particle.len() as u32);
    }
}

/// Flags an incidence whose particle is body 1 of its entry (bit 31; entry indices stay below 2³¹).
pub const BODY1: u32 = 1 << 31;

/// Free places per particle when the incidence index is built, for the contacts created before the next
/// Verlet rebuild (about 20 a step in the drum, spread over the bed).
const INCIDENCE_SLACK: u32 = 4;

/// Per particle, the pair entries it belongs to, ordered by partner: those where it is body 2 (partner
/// below it) then those where it is body 1 (partner above) — the order of its Verlet slots — so the force
/// reduction reads only real entries, in an order independent of the thread count and of where in the
/// entry list a contact was appended.
///
/// Built from the entries after each Verlet rebuild with [`INCIDENCE_SLACK`] free places per particle;
/// entries appended between rebuilds are inserted at their place, and a particle whose places run out
/// has the index laid out again around the runs as they are ([`Self::regrow`]).
#[derive(Default, Debug, Clone)]
pub struct PairIncidence {
    /// Particle p's places are `start[p]..start[p+1]`; the first `len[p]` are used.
    pub start: Vec<u32>,
    pub len: Vec<u16>,
    /// An entry index, `| BODY1` where the particle is body 1.
    pub items: Vec<u32>,
    /// Entries `0..covered` are indexed; `None`: the index must be built.
    covered: Option<usize>,
    /// Number of builds and of regrowths (for tests).
    pub builds: u64,
    pub regrowths: u64,
}

impl PairIncidence {
    /// Particle p's incidences, in reduction order.
    #[inline]
    pub fn of(&self, p: usize) -> &[u32] {
        let a = self.start[p] as usize;
        &self.items[a..a + self.len[p] as usize]
    }

    /// Index the entries of `pairs` for `n` particles (see [`PairContacts::update_incidence`]).
    pub fn update(&mut self, pairs: &[[u32; 2]], n: usize) {
        match self.covered {
            Some(k) if k <= pairs.len() && self.start.len() == n + 1 => {
                for e in k..pairs.len() {
                    let [i, j] = pairs[e];
                    if !(self.has_room(i as usize) && self.has_room(j as usize)) {
                        self.regrow(&pairs[e..]);
                    }
                    self.insert(pairs, j as usize, e as u32);
                    self.insert(pairs, i as usize, e as u32 | BODY1);
                }
                self.covered = Some(pairs.len());
            }
            _ => self.build(pairs, n),
        }
    }

    /// The partner of particle p in incidence `item`.
    #[inline]
    fn partner(pairs: &[[u32; 2]], item: u32) -> u32 {
        let e = (item & !BODY1) as usize;
        if item & BODY1 != 0 { pairs[e][1] } else { pairs[e][0] }
    }

    /// Whether particle p has a free place.
    #[inline]
    fn has_room(&self, p: usize) -> bool {
        self.start[p] as usize + (self.len[p] as usize) < self.start[p + 1] as usize
    }

    /// Insert `item` into p's places at its partner's rank (p has a free place: [`Self::has_room`]).
    fn insert(&mut self, pairs: &[[u32; 2]], p: usize, item: u32) {
        assert!(self.has_room(p), "PairIncidence::insert: particle {p} has no free place");
        let (a, used) = (self.start[p] as usize, self.len[p] as usize);
        let key = Self::partner(pairs, item);
        let mut k = a + used;
        while k > a && Self::partner(pairs, self.items[k - 1]) > key {
            self.items[k] = self.items[k - 1];
            k -= 1;
        }
        self.items[k] = item;
        self.len[p] += 1;
    }

    /// Lay the index out again, in place: each particle's run of incidences moved as it is (in partner
    /// order already) to a place with room after it for its incidences in `pending` (the entries still to
    /// be inserted) and [`INCIDENCE_SLACK`] free places more. Where a particle has run out of places
    /// between rebuilds this replaces a [`Self::build`], which passes over every entry and, the entries
    /// being no longer in pair order then, checks and sorts every run again (8–24 ms on the 2.5·10⁵-grain
    /// bed, about three times a hundred steps; the copy into a fresh array that came first still cost ~7).
    fn regrow(&mut self, pending: &[[u32; 2]]) {
        let n = self.len.len();
        let mut ends: Vec<u32> = pending.iter().flatten().copied().collect();
        ends.sort_unstable();
        let mut ends = ends.into_iter().peekable();
        // A particle never gets fewer places than it had, so every run moves up (or stays): moved from the
        // last down, none overwrites a run not yet moved.
        let mut start = Vec::with_capacity(n + 1);
        start.push(0u32);
        for p in 0..n {
            let mut places = self.len[p] as u32 + INCIDENCE_SLACK;
            while ends.next_if_eq(&(p as u32)).is_some() {
                places += 1;
            }
            let places = places.max(self.start[p + 1] - self.start[p]);
            start.push(start[p] + places);
        }
        let grown = start[n] as usize - self.items.len();
        self.items.reserve_exact(grown);
        self.items.resize(start[n] as usize, 0);
        for p in (0..n).rev() {
            let (from, to) = (self.start[p] as usize, start[p] as usize);
            if to != from {
                // element by element, from the top (the run's old and new places may overlap): runs are a
                // few items, for which a call of `copy_within` cost more than the move
                for k in (0..self.len[p] as usize).rev() {
                    self.items[to + k] = self.items[from + k];
                }
            }
        }
        self.start = start;
        self.regrowths += 1;
    }

    /// Index every entry: count, leave free places, fill in entry order, then order each particle's
    /// incidences by partner (already so when the entries are sorted by pair, as after a rebuild). Called by
    /// `remap_pair_contacts` for the entries a Verlet rebuild reordered, and by [`Self::update`] when the index
    /// does not cover the entries (a restored state, another particle count).
    pub fn build(&mut self, pairs: &[[u32; 2]], n: usize) {
        assert!(pairs.len() < BODY1 as usize, "more than 2^31 pair entries");
        let mut start = vec![0u32; n + 1];
        for &[i, j] in pairs {
            start[i as usize + 1] += 1;
            start[j as usize + 1] += 1;
        }
        for p in 0..n {
            start[p + 1] += start[p] + INCIDENCE_SLACK;
        }
        // fresh, exact allocations (a cleared vector keeps the capacity of the largest list it ever held)
        self.items = vec![0; start[n] as usize];
        self.len = vec![0; n];
        for (e, &[i, j]) in pairs.iter().enumerate() {
            for (p, item) in [(j as usize, e as u32), (i as usize, e as u32 | BODY1)] {
                self.items[start[p] as usize + self.len[p] as usize] = item;
                self.len[p] += 1;
            }
        }
        self.start = start;
        // Entries sorted by pair (after every rebuild) list each particle's partners in order already: its
        // entries as body 2, (i, p) with i < p, come first, by i, then those as body 1, (p, j), by j. Only
        // other entry orders need the particles' runs checked (a linear test instead of a lookup of every
        // item's partner: the check was about half of a build, ~85 → ~44 µs a drum rebuild).
        if !pairs.is_sorted() {
            for p in 0..n {
                let a = self.start[p] as usize;
                let run = &mut self.items[a..a + self.len[p] as usize];
                if run.windows(2).any(|w| Self::partner(pairs, w[0]) > Self::partner(pairs, w[1])) {
                    run.sort_unstable_by_key(|&x| Self::partner(pairs, x));
                }
            }
        }
        self.covered = Some(pairs.len());
        self.builds += 1;
    }

    /// Heap bytes held (allocated capacity).
    pub fn bytes(&self) -> usize {
        self.start.capacity() * 4 + self.len.capacity() * 2 + self.items.capacity() * 4
    }
}

/// `v[k] ← v[from[k]]` for every k, then `v` cut to `from.len()` and its capacity set to `room`: a Verlet
/// rebuild's reordering of a per-contact array, done in place. `from` holds distinct indices of `v`.
/// (One array; a rebuild reorders several by the same `from` with one [`Reorder`].)
pub fn gather_in_place<T: Copy>(v: &mut Vec<T>, from: &[u32], room: usize) {
    Reorder::new(from, v.len()).apply(v, room);
}

/// The in-place moves that do `v[k] ← v[from[k]]` for every k and cut `v` to `from.len()`, for arrays of
/// `len` elements: found once and applied to each per-contact array a Verlet rebuild reorders.
///
/// A copy into a new array would hold the old and the new array at once, and a large run's peak memory is
/// that moment (the law history, ~86 B per contact, is the largest). In place, each chain is followed
/// from an element to the slot it fills, carrying the element it displaces, until the displaced one is not
/// wanted (dropped, or the stale copy a chain's start left behind). Finding the chains (where each element
/// goes, then the walk) was most of an array's reorder — 11 µs for a one-byte array of the drum's ~4900
/// entries, as much as for a 48-byte one (probes) — and it is the same for every array: here it is done
/// once, and an array's reorder is the recorded moves only.
#[derive(Debug, Clone)]
pub struct Reorder {
    /// Elements of the arrays it applies to.
    len: usize,
    /// Elements kept (`from.len()`).
    kept: usize,
    /// The chains one after another: a chain's first place `| CHAIN_START`, then each place it fills.
    moves: Vec<u32>,
}

/// Marks the first place of a chain in [`Reorder::moves`].
const CHAIN_START: u32 = 1 << 31;

impl Reorder {
    /// The moves for `from` (distinct indices below `len`).
    pub fn new(from: &[u32], len: usize) -> Self {
        const NONE: u32 = u32::MAX;
        assert!(len < CHAIN_START as usize, "Reorder: more than 2^31 elements");
        // dest[e]: where element e goes (one u32 per old element, freed before any array moves)
        let mut dest = vec![NONE; len];
        for (k, &e) in from.iter().enumerate() {
            debug_assert_eq!(dest[e as usize], NONE, "Reorder: index {e} listed twice");
            dest[e as usize] = k as u32;
        }
        // At most two moves per kept element (a chain's start and its places), reserved at once: growing by
        // doubling would hold the old and the new buffer at once, at a large run's rebuild (its memory peak);
        // reserved pages beyond those written are not resident.
        let mut moves = Vec::with_capacity(2 * from.len() + 1);
        for start in 0..len {
            let mut to = std::mem::replace(&mut dest[start], NONE);
            if to == NONE || to as usize == start {
                continue; // dropped, already moved, or in place
            }
            moves.push(start as u32 | CHAIN_START);
            loop {
                moves.push(to);
                let next = std::mem::replace(&mut dest[to as usize], NONE);
                if next == NONE {
                    break;
                }
                to = next;
            }
        }
        Self { len, kept: from.len(), moves }
    }

    /// Reorder `v` (of the length the moves were found for), then set its capacity to `room` (at least
    /// `from.len()`).
    pub fn apply<T: Copy>(&self, v: &mut Vec<T>, room: usize) {
        assert_eq!(v.len(), self.len, "Reorder: an array of {} elements, the moves are for {}", v.len(), self.len);
        // The chain's start is read from where it sits; each later place gets the carried element and
        // gives up the one it held (which the next place gets, or which is dropped at the chain's end).
        if let Some((&first, rest)) = self.moves.split_first() {
            let mut carried = v[(first & !CHAIN_START) as usize];
            for &m in rest {
                if m & CHAIN_START != 0 {
                    carried = v[(m & !CHAIN_START) as usize];
                } else {
                    carried = std::mem::replace(&mut v[m as usize], carried);
                }
            }
        }
        v.truncate(self.kept);
        if v.capacity() > room {
            v.shrink_to(room);
        } else {
            v.reserve_exact(room - v.len());
        }
    }

    /// Elements of the arrays it applies to.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True for arrays without elements.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Heap bytes held.
    pub fn bytes(&self) -> usize {
        self.moves.capacity() * 4
    }
}

#[cfg(test)]
mod tests {
    /// `start` is the count of entries below each particle (a count and a prefix sum), for lists with
    /// empty particles at the ends and between, several entries per particle, and no entries at all.
    #[test]
    fn wall_index_counts_the_entries_below_each_particle() {
        for particle in [vec![], vec![0], vec![6], vec![0, 0, 2, 2, 2, 3, 6], vec![1, 4, 4, 5]] {
            let n = 7;
            let mut wc = super::WallContacts { particle: particle.clone(), ..Default::default() };
            wc.index_by_particle(n);
            let expect: Vec<u32> = (0..=n).map(|q| particle.iter().filter(|&&p| (p as usize) < q).count() as u32).collect();
            assert_eq!(wc.start, expect, "particles {particle:?}");
        }
    }

    /// The in-place gather gives what a copy gives, for permutations with dropped elements, cycles,
    /// fixed points and chains, and sets the capacity.
    #[test]
    fn gather_in_place_matches_a_copy() {
        let mut seed = 12345u64;
        let mut rand = |n: usize| {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 33) as usize) % n.max(1)
        };
        for case in 0..200 {
            let n = case % 37;
            let v: Vec<u64> = (0..n as u64).map(|x| 1000 + x).collect();
            // a random subset of the indices in a random order
            let mut idx: Vec<u32> = (0..n as u32).collect();
            for k in (1..n).rev() {
                idx.swap(k, rand(k + 1));
            }
            idx.truncate(rand(n + 1));
            if case % 5 == 0 {
                idx.sort_unstable(); // the monotone case
            }
            let copy: Vec<u64> = idx.iter().map(|&e| v[e as usize]).collect();
            let mut w = v.clone();
            let room = idx.len() + 3;
            super::gather_in_place(&mut w, &idx, room);
            assert_eq!(w, copy, "case {case}: from = {idx:?}");
            assert!(w.capacity() >= room, "case {case}: capacity {} < room {room}", w.capacity());
        }
    }

    /// One `Reorder` moves arrays of any element type as a copy by `from` would, and refuses an array of
    /// another length than the one it was found for.
    #[test]
    fn one_reorder_moves_every_array_alike() {
        let from: Vec<u32> = vec![7, 0, 3, 9, 4, 1, 8]; // 2, 5 and 6 dropped; chains and a fixed point (4)
        let reorder = super::Reorder::new(&from, 10);
        let bytes: Vec<u8> = (0..10).map(|x| 100 + x).collect();
        let wide: Vec<[f64; 6]> = (0..10).map(|x| [x as f64; 6]).collect();
        let flags: Vec<bool> = (0..10).map(|x| x % 3 == 0).collect();
        fn moved<T: Copy + PartialEq + std::fmt::Debug>(reorder: &super::Reorder, v: &[T], from: &[u32]) {
            let mut w = v.to_vec();
            reorder.apply(&mut w, from.len() + 2);
            let copy: Vec<T> = from.iter().map(|&e| v[e as usize]).collect();
            assert_eq!(w, copy);
            assert!(w.capacity() >= from.len() + 2);
        }
        moved(&reorder, &bytes, &from);
        moved(&reorder, &wide, &from);
        moved(&reorder, &flags, &from);
        let wrong = std::panic::catch_unwind(|| super::Reorder::new(&from, 10).apply(&mut vec![0u8; 9], 9));
        assert!(wrong.is_err(), "an array of 9 elements must be refused by moves for 10");
    }

    /// Entries sorted by pair give every particle its partners in order without the runs' sort (the build
    /// skips it for them); the same entries in another order are sorted into the same partner order.
    #[test]
    fn index_of_sorted_entries_needs_no_run_sort() {
        let n = 40u32;
        let mut rand = lcg(99);
        let mut pairs: Vec<[u32; 2]> =
            (0..150).map(|_| (rand(n), rand(n))).filter(|(a, b)| a != b).map(|(a, b)| [a.min(b), a.max(b)]).collect();
        pairs.sort_unstable();
        pairs.dedup();
        let mut inc = PairIncidence::default();
        inc.build(&pairs, n as usize);
        for p in 0..n {
            assert_eq!(inc.of(p as usize), &by_partner(&pairs, p)[..], "sorted entries, particle {p}");
        }
        let mut shuffled = pairs.clone();
        for k in (1..shuffled.len()).rev() {
            shuffled.swap(k, rand(k as u32 + 1) as usize);
        }
        assert!(!shuffled.is_sorted());
        inc.build(&shuffled, n as usize);
        for p in 0..n {
            assert_eq!(inc.of(p as usize), &by_partner(&shuffled, p)[..], "shuffled entries, particle {p}");
        }
    }

    /// Random contacts appended over many steps, several per particle beyond its free places: after every
    /// update each particle's incidences are its entries by partner, as a fresh build would list them, and
    /// the overflows were met by regrowths, not builds.
    #[test]
    fn regrown_index_lists_what_a_build_lists() {
        let n = 30u32;
        let mut rand = lcg(7);
        let mut random_pairs = |count: usize, pairs: &[[u32; 2]]| -> Vec<[u32; 2]> {
            let mut out: Vec<[u32; 2]> = Vec::new();
            while out.len() < count {
                let (a, b) = (rand(n), rand(n));
                let pair = [a.min(b), a.max(b)];
                if a != b && !pairs.contains(&pair) && !out.contains(&pair) {
                    out.push(pair);
                }
            }
            out
        };
        let mut pairs = random_pairs(40, &[]);
        pairs.sort_unstable();
        let mut inc = PairIncidence::default();
        inc.update(&pairs, n as usize);
        for step in 0..30 {
            let more = random_pairs(1 + step % 7, &pairs);
            pairs.extend(more);
            inc.update(&pairs, n as usize);
            for p in 0..n {
                assert_eq!(inc.of(p as usize), &by_partner(&pairs, p)[..], "step {step}, particle {p}");
            }
        }
        assert_eq!(inc.builds, 1);
        assert!(inc.regrowths >= 2, "the appends overflowed particles' places more than once");
    }

    use super::*;

    /// A seeded generator of integers below its argument (a linear congruential one: the tests need
    /// repeatable variety, not quality).
    fn lcg(mut seed: u64) -> impl FnMut(u32) -> u32 {
        move |m| {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 33) as u32) % m
        }
    }

    /// Particle p's entries ordered by partner, from scratch (what the reduction must visit).
    fn by_partner(pairs: &[[u32; 2]], p: u32) -> Vec<u32> {
        let mut v: Vec<(u32, u32)> = pairs
            .iter()
            .enumerate()
            .filter_map(|(e, &[i, j])| match p {
                _ if p == j => Some((i, e as u32)),
                _ if p == i => Some((j, e as u32 | BODY1)),
                _ => None,
            })
            .collect();
        v.sort();
        v.into_iter().map(|(_, x)| x).collect()
    }

    #[test]
    fn incidence_follows_appended_entries_and_overflows_into_a_regrowth() {
        let n = 6;
        // sorted, as after a Verlet rebuild
        let mut pairs = vec![[0, 2], [0, 5], [1, 2], [2, 3], [3, 5]];
        let mut inc = PairIncidence::default();
        inc.update(&pairs, n);
        assert_eq!(inc.builds, 1);
        for p in 0..n {
            assert_eq!(inc.of(p), &by_partner(&pairs, p as u32)[..], "particle {p}");
        }
        // appended between rebuilds, out of pair order: inserted at their partner's rank
        pairs.extend([[1, 3], [0, 1], [2, 5]]);
        inc.update(&pairs, n);
        assert_eq!(inc.builds, 1, "room enough: no rebuild");
        for p in 0..n {
            assert_eq!(inc.of(p), &by_partner(&pairs, p as u32)[..], "particle {p}");
        }
        // more new contacts of particle 4 than it has free places: the index laid out again, same order
        pairs.extend([[0, 4], [1, 4], [2, 4], [3, 4], [4, 5]]);
        inc.update(&pairs, n);
        assert_eq!((inc.builds, inc.regrowths), (1, 1));
        for p in 0..n {
            assert_eq!(inc.of(p), &by_partner(&pairs, p as u32)[..], "particle {p}");
        }
        // and every particle has free places again
        pairs.extend([[0, 3], [1, 5]]);
        inc.update(&pairs, n);
        assert_eq!((inc.builds, inc.regrowths), (1, 1), "room enough after the regrowth");
        for p in 0..n {
            assert_eq!(inc.of(p), &by_partner(&pairs, p as u32)[..], "particle {p}");
        }
        // a re-sorted list is indexed afresh by a build (as `remap_pair_contacts` does after a Verlet rebuild),
        // another particle count by `update` itself
        pairs.sort_unstable();
        inc.build(&pairs, n);
        assert_eq!(inc.builds, 2);
        for p in 0..n {
            assert_eq!(inc.of(p), &by_partner(&pairs, p as u32)[..], "particle {p}");
        }
        inc.update(&pairs, n + 1);
        assert_eq!((inc.builds, inc.of(n)), (3, &[][..]));
    }
}
