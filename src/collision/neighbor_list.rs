//! Broad phase: a Verlet list of candidate particle pairs, built on a uniform cell grid.
//!
//! A pair (i, j), i < j, is a candidate when |x_i − x_j| < r_i + r_j + skin at build time. The list is
//! rebuilt when a pair or a wall part that was left out may touch: checked every step, grain by grain
//! for the few that moved far since the build ([`NeighborList::needs_rebuild`]). Yade's collider plays
//! the same role and, like it, does not change the physics (PHYSICS.md §6): contacts are decided by the
//! exact narrow phase on every candidate pair every step.
//!
//! Pairs are stored sorted by (i, j). A rebuild also records, for every new slot, the old slot of the
//! same pair (`remap`), so that contact state and law history can follow the pair by a merge-join.

use bevy_ecs::prelude::*;
use glam::DVec3;
use rayon::prelude::*;

use crate::particles::ParticleCache;

/// Marker for "no old slot" in [`NeighborList::remap`].
pub const NO_SLOT: u32 = u32::MAX;

/// Candidate pairs, with the agitator parts and static walls each particle may meet before the next build.
#[derive(Resource, Default, Debug, Clone)]
pub struct NeighborList {
    /// Candidate pairs, sorted lexicographically, i < j.
    pub pairs: Vec<[u32; 2]>,
    /// The largest j − i of `pairs` at the last build: a particle's candidates lie at most this many indices
    /// above it (the window the hot loops' prefetch covers, [`ParticleCache::prefetch_window`]).
    pub index_reach: u32,
    /// Verlet skin \[m\].
    pub skin_m: f64,
    /// Particle positions at the last build.
    pub pos_at_build: Vec<DVec3>,
    /// Set on the step of a rebuild: new slot → old slot of the same pair, or [`NO_SLOT`].
    pub remap: Option<Vec<u32>>,
    /// Number of builds so far.
    pub builds: u64,
    /// Request a rebuild on the next step (e.g. after particles were moved by hand).
    pub force_rebuild: bool,
    /// Per particle, bit k set when static wall part `Walls::always[k]` was within r + skin at the last
    /// build: the only static parts the particle can touch before the next build.
    pub static_near: Vec<u8>,
    /// Agitator parts within r + skin of particle p at the last build are
    /// `agitator_near[agitator_near_start[p]..agitator_near_start[p+1]]`: the only ones it can touch
    /// before the next build, which comes before a part point and the particle have moved the skin
    /// between them ([`Self::needs_rebuild`]).
    pub agitator_near_start: Vec<u32>,
    pub agitator_near: Vec<u16>,
    /// The agitator's angle at the last build \[rad\].
    pub angle_at_build_rad: f64,
    /// Per-task buffers of [`Self::find_agitator_parts`], kept from build to build while small.
    agitator_scratch: Vec<Vec<u16>>,
    /// The grid of the last build's positions (no copy of them), for the rebuild check.
    build_grid: CellGrid,
    /// The largest radius at the last build \[m\].
    r_max_at_build_m: f64,
}

impl NeighborList {
    /// A list with the given skin; it builds on the first step.
    pub fn with_skin(skin_m: f64) -> Self {
        Self { skin_m, force_rebuild: true, ..Default::default() }
    }

    /// True when a pair left out of the list, or a wall part left out of a particle's, might touch before
    /// the next step (`pos`, `radius`: the particles now). With d_i the displacement of particle i since the
    /// build and d_a the agitator's (|Δθ| · the parts' largest distance from the axis): a pair (i, j) was
    /// left out when its gap g_ij exceeded the skin s, so it can touch only once its distance has shrunk by
    /// g_ij, and that shrink is at most |Δx_i − Δx_j| ≤ d_i + d_j; a grain and a part it does not list
    /// only once d_i + d_a ≥ s; a static wall only once d_i ≥ s. No rebuild when
    /// - the two largest displacements: d₁ + d₂ < s and d₁ + d_a < s; or else
    /// - θ + d_a < s with θ = s/8 ([`FAST_FRACTION`]: a grain slower than θ can have met no part it does not
    ///   list), and, one by one for the grains that may have closed a gap — those with d_i ≥ s/2 ("far": every
    ///   pair with d_i + d_j ≥ s has one) and those with d_i + d_a ≥ s, at most 256 + n/128 of them —: a far grain
    ///   is in no left-out pair with d_i + d_j ≥ s and |Δx_i − Δx_j| ≥ g_ij (Δx: displacement vectors; g_ij from
    ///   the build's positions; its partners from the build's cell grid, kept for this), a grain with
    ///   d_i + d_a ≥ s is clear, now, of every agitator part it does not list, and one with d_i ≥ s of every
    ///   static wall it does not list (the exact queries, on the positions the narrow phase uses next).
    ///
    /// The grains a blade flings move far, but hardly towards each other: on the drum at 0.95 rev/s the two
    /// largest displacements at a rebuild were always two such grains, ~0.5 s each, and the first bound
    /// alone rebuilt the list every 18.3 steps; with fast pairs examined one by one, every 29.0; with the far
    /// grains' neighbours examined too (no cap at d₁ + θ < s), every ~50. (The usual criterion, some
    /// d_i ≥ s/2, is the first bound with both displacements taken as the largest: one grain flung by a
    /// blade then rebuilt the list for everyone.)
    pub fn needs_rebuild(&self, pos: &[DVec3], radius: &[f64], walls: &crate::geometry::Walls) -> bool {
        if self.must_rebuild(pos.len()) {
            return true;
        }
        let mut blocks = Vec::new();
        self.scan_moved(pos, &mut blocks);
        self.skin_closed(&blocks, pos, radius, walls)
    }

    /// A rebuild asked for, or particles added or removed since the last build.
    fn must_rebuild(&self, n: usize) -> bool {
        self.force_rebuild || self.pos_at_build.len() != n
    }

    /// The displacements since the last build of `pos` (the build's length), as [`MovedBlock`]s of
    /// [`MOVED_BLOCK`] particles side by side — what the integrator leaves when it moves them.
    pub fn scan_moved(&self, pos: &[DVec3], blocks: &mut Vec<MovedBlock>) {
        blocks.resize(pos.len().div_ceil(MOVED_BLOCK), MovedBlock::default());
        let fast_sq = self.fast_sq();
        (blocks.par_iter_mut(), pos.par_chunks(MOVED_BLOCK), self.pos_at_build.par_chunks(MOVED_BLOCK))
            .into_par_iter()
            .enumerate()
            .for_each(|(b, (out, x, x0))| *out = MovedBlock::of(x, x0, b * MOVED_BLOCK, fast_sq));
    }

    /// θ² of [`Self::needs_rebuild`] \[m²\]: a squared displacement from which a grain is fast.
    pub fn fast_sq(&self) -> f64 {
        (FAST_FRACTION * self.skin_m).powi(2)
    }

    /// The rebuild criterion of [`Self::needs_rebuild`] from the blocks' displacements.
    fn skin_closed(&self, blocks: &[MovedBlock], pos: &[DVec3], radius: &[f64], walls: &crate::geometry::Walls) -> bool {
        let s = self.skin_m;
        let top = blocks.iter().fold(TopTwo::default(), |t, b| t.merge(b.top));
        let (d1, d2) = (top.0.sqrt(), top.1.sqrt());
        let agitator_m = (walls.agitator_angle_rad - self.angle_at_build_rad).abs() * walls.agitator_reach_m;
        if d1 + d2 < s && d1 + agitator_m < s {
            return false;
        }
        // The fast grains one by one. The margins (10⁻⁹ s) only make the tests stricter than the round-off of
        // these sums. A slow grain and the agitator can close the skin only once it has turned s − θ.
        let (theta, margin) = (FAST_FRACTION * s, 1e-9 * s);
        if theta + agitator_m + margin >= s {
            return true;
        }
        // The grains that may have closed a gap: those with d_i ≥ (s − margin)/2 ("far": every pair with
        // d_i + d_j ≥ s has one), and those with d_i + d_a ≥ s (with an agitator part). All are fast (θ < s/2 and
        // θ + d_a < s), so the blocks list them; a block with more fast grains than it lists is scanned again here
        // (128 grains), so that no block falls back on a rebuild.
        let far_m = 0.5 * (s - margin);
        let may_close = |di: f64| di >= far_m || di + agitator_m + margin >= s;
        let fast_sq = self.fast_sq();
        let mut moved: Vec<(u32, f64)> = Vec::new();
        for (b, block) in blocks.iter().enumerate() {
            if block.overflow {
                let (first, end) = (b * MOVED_BLOCK, ((b + 1) * MOVED_BLOCK).min(pos.len()));
                for (p, (x, x0)) in (first..).zip(pos[first..end].iter().zip(&self.pos_at_build[first..end])) {
                    // the operations of `MovedBlock::of`: the same grains, the same displacements
                    let d2 = (*x - *x0).length_squared();
                    if d2 >= fast_sq && may_close(d2.sqrt()) {
                        moved.push((p as u32, d2.sqrt()));
                    }
                }
            } else {
                for (&i, &di) in block.fast[..block.count as usize].iter().zip(&block.fast_m) {
                    if may_close(di) {
                        moved.push((i, di));
                    }
                }
            }
        }
        // Beyond 256 + n/128 such grains a rebuild costs less than the checks below (~0.3–1 µs a grain).
        if moved.len() > 256 + pos.len() / 128 {
            return true;
        }
        let static_near = |i: usize| self.static_near.get(i).copied().unwrap_or(0);
        let closes = |&(i, di): &(u32, f64)| {
            let (x, r) = (pos[i as usize], radius[i as usize]);
            // With the agitator's turn it may have closed the reach to a part it does not list: its gap to every
            // such part, now (the positions the narrow phase is about to use), must be open.
            if di + agitator_m + margin >= s {
                let listed = self.agitator_near(i as usize);
                let mut unlisted = walls.parts_near_x(x.x).iter().filter(|id| !listed.contains(id));
                if unlisted.any(|&id| walls.list[id as usize].shape.gap_m(x) - r <= margin) {
                    return true;
                }
            }
            // Having moved the skin, it may have reached a static wall it does not list.
            if di + margin >= s {
                let mut unlisted = walls.always.iter().enumerate().filter(|(k, _)| static_near(i as usize) & (1 << k) == 0);
                if unlisted.any(|(_, &id)| walls.list[id as usize].shape.gap_m(x) - r <= margin) {
                    return true;
                }
            }
            di >= far_m && self.closed_on_an_unlisted_grain(i as usize, di, d1, pos, radius, margin)
        };
        // In parallel where there are many (the answer does not depend on the order)
        if moved.len() >= 64 { moved.par_iter().with_min_len(32).any(closes) } else { moved.iter().any(closes) }
    }

    /// Whether far-moved grain `i` (displacement `d_i` since the build; `d_1` the largest) is in a pair the list
    /// left out whose gap may have closed: d_i + d_j ≥ s and |Δx_i − Δx_j| ≥ g_ij (Δx: displacements, g_ij the
    /// build's gap). Grain j's build position then lies within r_i + r_j + d_i + d_1 of i's, so the cells of
    /// the build's grid give every candidate. A pair of two far grains is examined from the lower index.
    fn closed_on_an_unlisted_grain(&self, i: usize, di: f64, d1: f64, pos: &[DVec3], radius: &[f64], margin: f64) -> bool {
        if self.build_grid.items.len() != pos.len() {
            return true; // no grid for these particles: rebuild
        }
        let s = self.skin_m;
        let far_m = 0.5 * (s - margin);
        let (xi0, ri) = (self.pos_at_build[i], radius[i]);
        let reach = ri + self.r_max_at_build_m + di + d1 + margin;
        self.build_grid.any_near(xi0, reach, |j| {
            let j = j as usize;
            let xj0 = self.pos_at_build[j];
            if j == i || (xj0 - xi0).length_squared() > reach * reach {
                return false;
            }
            // (x − x0).length(): the bits of the blocks' displacements, so "far" is decided alike on both sides
            let dj = (pos[j] - xj0).length();
            if di + dj + margin < s || (dj >= far_m && j < i) {
                return false;
            }
            // The distance has shrunk by at most |Δx_i − Δx_j| (≤ d_i + d_j): grains a blade flings together move
            // far but hardly closer. A pair in the list is the narrow phase's.
            let (a, b) = (i.min(j), i.max(j));
            let (xa0, xb0) = (self.pos_at_build[a], self.pos_at_build[b]);
            let gap = (xb0 - xa0).length() - (radius[a] + radius[b]);
            let closing = ((pos[a] - xa0) - (pos[b] - xb0)).length();
            closing + margin >= gap && self.pairs.binary_search(&[a as u32, b as u32]).is_err()
        })
    }

    /// Heap bytes of the grid kept for the rebuild check.
    pub fn build_grid_bytes(&self) -> usize {
        self.build_grid.bytes()
    }

    /// Rebuild from the current positions and radii.
    pub fn rebuild(&mut self, pos: &[DVec3], radius: &[f64]) {
        self.r_max_at_build_m = radius.iter().cloned().fold(0.0, f64::max);
        let new_pairs = build_pairs(pos, radius, self.r_max_at_build_m, self.skin_m);
        self.remap = Some(merge_remap(&self.pairs, &new_pairs));
        self.pairs = new_pairs;
        self.index_reach = self.pairs.par_iter().with_min_len(1 << 14).map(|&[i, j]| j - i).max().unwrap_or(0);
        // The build's grid once more, without the positions' copy: kept for the rebuild check. (Built again here,
        // after the old list went, rather than kept from the pair search: a large run's memory peak is a rebuild.)
        self.build_grid = CellGrid::default();
        // (At most a cell a particle: 4 B a particle for the cells, where the search's grid may have 8.)
        self.build_grid = CellGrid::new(pos, radius, 2.0 * self.r_max_at_build_m + self.skin_m, 1, false);
        self.pos_at_build.clear();
        self.pos_at_build.extend_from_slice(pos);
        self.builds += 1;
        self.force_rebuild = false;
    }

    /// Agitator parts particle `p` may touch before the next build.
    #[inline]
    pub fn agitator_near(&self, p: usize) -> &[u16] {
        match (self.agitator_near_start.get(p), self.agitator_near_start.get(p + 1)) {
            (Some(&a), Some(&b)) => &self.agitator_near[a as usize..b as usize],
            _ => &[],
        }
    }

    /// List, per particle, the agitator parts within r + skin (most particles have none), in the axial
    /// bins' order, and remember the agitator angle of this build.
    fn find_agitator_parts(&mut self, pos: &[DVec3], radius: &[f64], walls: &crate::geometry::Walls) {
        const CHUNK: usize = 512;
        let skin = self.skin_m;
        // per chunk: for each particle, its count and then its parts
        // per-task buffers kept from build to build (`keep_small_buffers`): vectors allocated in the tasks
        // made this slower on 2 threads than on 1 (132 → 177 µs per build; kept: 72–96 µs, probes)
        let mut near = std::mem::take(&mut self.agitator_scratch);
        near.resize_with(pos.len().div_ceil(CHUNK), Vec::new);
        near.par_iter_mut().enumerate().for_each(|(chunk, out)| {
            out.clear();
            for p in chunk * CHUNK..((chunk + 1) * CHUNK).min(pos.len()) {
                let (x, reach) = (pos[p], radius[p] + skin);
                let rho = (x.y * x.y + x.z * x.z).sqrt();
                let head = out.len();
                out.push(0);
                for &id in walls.parts_near_x(x.x) {
                    let w = &walls.list[id as usize];
                    let far = rho - reach > w.rho_max_m
                        || x.x + reach < w.x_range_m[0]
                        || x.x - reach > w.x_range_m[1]
                        || w.gap_lower_bound(x, rho) >= reach
                        || w.shape.gap_m(x) >= reach;
                    if !far {
                        out.push(id);
                    }
                }
                out[head] = (out.len() - head - 1) as u16;
            }
        });
        self.agitator_near.clear();
        self.agitator_near_start.clear();
        self.agitator_near_start.push(0);
        for chunk in &near {
            let mut k = 0;
            while k < chunk.len() {
                let count = chunk[k] as usize;
                self.agitator_near.extend_from_slice(&chunk[k + 1..k + 1 + count]);
                self.agitator_near_start.push(self.agitator_near.len() as u32);
                k += 1 + count;
            }
        }
        self.angle_at_build_rad = walls.agitator_angle_rad;
        super::keep_small_buffers(&mut near);
        self.agitator_scratch = near;
    }
}

/// The largest and the second largest of some squared displacements \[m²\] (0 when there are fewer).
/// Maxima are exact, so the pair does not depend on the order the values come in, nor on how they are
/// split into chunks: the same bits on any number of threads.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TopTwo(pub f64, pub f64);

impl TopTwo {
    /// With one more value; `>` skips a NaN, as the rebuild criterion's comparison does.
    #[inline(always)]
    pub fn with(self, d: f64) -> Self {
        if d > self.0 {
            TopTwo(d, self.0)
        } else if d > self.1 {
            TopTwo(self.0, d)
        } else {
            self
        }
    }

    /// The two largest of both.
    pub fn merge(self, other: Self) -> Self {
        self.with(other.0).with(other.1)
    }
}

/// A grain is fast, for the rebuild check, from this fraction of the skin on ([`NeighborList::needs_rebuild`]).
pub const FAST_FRACTION: f64 = 0.125;
/// Particles per [`MovedBlock`]: the integrator's blocks.
pub const MOVED_BLOCK: usize = 128;
/// Fast grains a block lists; with more, the check scans the block's grains again. (16 overflowed in most drum
/// steps: the grains a blade flings are neighbours, and often neighbours in index too.)
const FAST_PER_BLOCK: usize = 64;

/// What the rebuild check needs of a block of [`MOVED_BLOCK`] particles: its two largest squared
/// displacements since the build, and its fast grains, ascending, with their displacements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MovedBlock {
    pub top: TopTwo,
    pub fast: [u32; FAST_PER_BLOCK],
    /// `fast[k]`'s displacement |x − x_build| \[m\] (computed here, in the integrator's parallel blocks,
    /// not in the serial check, which then lists and sorts the fast grains without reading a position).
    pub fast_m: [f64; FAST_PER_BLOCK],
    pub count: u8,
    /// More than [`FAST_PER_BLOCK`] fast grains.
    pub overflow: bool,
}

impl Default for MovedBlock {
    fn default() -> Self {
        Self { top: TopTwo::default(), fast: [0; FAST_PER_BLOCK], fast_m: [0.0; FAST_PER_BLOCK], count: 0, overflow: false }
    }
}

impl MovedBlock {
    /// The block of particles `first..first + x.len()` at `x`, built at `x0` (empty: the build does not have
    /// them; nothing moved then, and the caller must not rely on it), fast from `fast_sq` \[m²\] on.
    #[inline(always)]
    pub fn of(x: &[DVec3], x0: &[DVec3], first: usize, fast_sq: f64) -> Self {
        let mut b = MovedBlock::default();
        for (k, (x, x0)) in x.iter().zip(x0).enumerate() {
            let d2 = (*x - *x0).length_squared();
            b.top = b.top.with(d2);
            if d2 >= fast_sq {
                if (b.count as usize) < FAST_PER_BLOCK {
                    b.fast[b.count as usize] = (first + k) as u32;
                    // glam's `length()` is the square root of `length_squared()`: the bits of (x − x0).length()
                    b.fast_m[b.count as usize] = d2.sqrt();
                    b.count += 1;
                } else {
                    b.overflow = true;
                }
            }
        }
        b
    }
}

/// The displacements since the last Verlet build, block by block, as the integrator computed them while
/// moving the particles: the next step's rebuild check takes them instead of reading every position and
/// build position again (a pass of ~11 µs a drum step on 1 thread). They hold only for the arrays they came
/// from: [`update_neighbor_list`] uses them when the particle cache has not been written since (its change
/// tick is the integrator's) and the list has not been rebuilt, and scans otherwise.
#[derive(Resource, Default, Debug, Clone)]
pub struct MovedSinceBuild {
    /// Blocks of [`MOVED_BLOCK`] particles, in order.
    pub blocks: Vec<MovedBlock>,
    /// The cache's change tick and the list's build count they belong to; None: scan.
    pub valid_for: Option<(bevy_ecs::change_detection::Tick, u64)>,
}

/// The uniform grid: particles sorted by cell. The Verlet list keeps one of its build, without the copy of
/// positions, for the rebuild check ([`NeighborList::needs_rebuild`]): 4 bytes a particle and 4 a cell, at most a
/// cell a particle.
#[derive(Default, Debug, Clone)]
struct CellGrid {
    origin: DVec3,
    inv_cell: f64,
    dims: [usize; 3],
    /// `cell_start[c]..cell_start[c+1]` indexes `items` for cell c.
    cell_start: Vec<u32>,
    items: Vec<u32>,
    /// Position and radius of `items[k]`, in the same order: a cell's particles are read from consecutive
    /// memory instead of scattered over the particle arrays.
    sorted: Vec<(DVec3, f64)>,
}

impl CellGrid {
    /// The grid of `pos` with cells of at least `cell_m`, at most `cells_per_particle` cells a particle (+ 64); with
    /// `copy`, the positions and radii in cell order (`sorted`) too.
    fn new(pos: &[DVec3], radius: &[f64], cell_m: f64, cells_per_particle: usize, copy: bool) -> Self {
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for p in pos {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        // A bounded number of cells per particle: a far-flung particle must not blow up memory.
        let mut cell = cell_m;
        let dims = loop {
            let ext = (hi - lo) / cell;
            let d = [ext.x as usize + 1, ext.y as usize + 1, ext.z as usize + 1];
            if d[0].saturating_mul(d[1]).saturating_mul(d[2]) <= cells_per_particle * pos.len() + 64 {
                break d;
            }
            cell *= 1.5;
        };
        let inv_cell = 1.0 / cell;
        let ncell = dims[0] * dims[1] * dims[2];
        let cell_of: Vec<u32> = pos
            .iter()
            .map(|&p| {
                let [x, y, z] = cell_coords(p, lo, inv_cell, dims);
                ((z * dims[1] + y) * dims[0] + x) as u32
            })
            .collect();
        let mut cell_start = vec![0u32; ncell + 1];
        for &c in &cell_of {
            cell_start[c as usize + 1] += 1;
        }
        for k in 1..=ncell {
            cell_start[k] += cell_start[k - 1];
        }
        // Fill with cell_start[c] as the cursor of cell c (no second array of the grid's size), which
        // leaves cell_start[c] at the old cell_start[c + 1]: shift it back by one cell.
        let mut items = vec![0u32; pos.len()];
        for (i, &c) in cell_of.iter().enumerate() {
            items[cell_start[c as usize] as usize] = i as u32;
            cell_start[c as usize] += 1;
        }
        cell_start.copy_within(0..ncell, 1);
        cell_start[0] = 0;
        drop(cell_of);
        let sorted = if copy { items.iter().map(|&i| (pos[i as usize], radius[i as usize])).collect() } else { Vec::new() };
        Self { origin: lo, inv_cell, dims, cell_start, items, sorted }
    }

    /// Whether `f` answers true for some particle in the cells that meet the cube of half-side `reach` about `p`
    /// (every particle within `reach` of `p`, and others).
    fn any_near(&self, p: DVec3, reach: f64, mut f: impl FnMut(u32) -> bool) -> bool {
        if self.cell_start.len() < 2 {
            return false;
        }
        let ([x0, y0, z0], [x1, y1, z1]) = (self.coords(p - DVec3::splat(reach)), self.coords(p + DVec3::splat(reach)));
        for z in z0..=z1 {
            for y in y0..=y1 {
                let row = (z * self.dims[1] + y) * self.dims[0];
                let (a, b) = (self.cell_start[row + x0] as usize, self.cell_start[row + x1 + 1] as usize);
                if self.items[a..b].iter().any(|&j| f(j)) {
                    return true;
                }
            }
        }
        false
    }

    /// Heap bytes.
    fn bytes(&self) -> usize {
        (self.cell_start.capacity() + self.items.capacity()) * std::mem::size_of::<u32>()
            + self.sorted.capacity() * std::mem::size_of::<(DVec3, f64)>()
    }

    /// The cell of a position, as the grid sorted the particles (the pair search relies on a particle's
    /// own cell range containing it).
    fn coords(&self, p: DVec3) -> [usize; 3] {
        cell_coords(p, self.origin, self.inv_cell, self.dims)
    }
}

/// Cell (x, y, z) of position `p` on a grid from `origin` with 1/cell size `inv_cell`, clamped to `dims`.
#[inline]
fn cell_coords(p: DVec3, origin: DVec3, inv_cell: f64, dims: [usize; 3]) -> [usize; 3] {
    let c = ((p - origin) * inv_cell).as_uvec3();
    [(c.x as usize).min(dims[0] - 1), (c.y as usize).min(dims[1] - 1), (c.z as usize).min(dims[2] - 1)]
}

/// All pairs closer than r_i + r_j + skin, sorted by (i, j); `r_max` is the largest radius.
fn build_pairs(pos: &[DVec3], radius: &[f64], r_max: f64, skin: f64) -> Vec<[u32; 2]> {
    if pos.is_empty() {
        return Vec::new();
    }
    let grid = CellGrid::new(pos, radius, 2.0 * r_max + skin, 8, true);
    // Particles are visited in cell order over the grid's sorted copy (consecutive particles share their
    // neighbour cells), each against its own cell's later particles and the 13 "forward" neighbour cells
    // only, so every pair is tested once — half the candidates of a full 27-cell stencil with a `j > i`
    // filter. The pairs then go into index order: a counting sort by the lower index, each run sorted.
    const CHUNK: usize = 256;
    let n = pos.len();
    let chunks: Vec<Vec<[u32; 2]>> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|chunk| search_chunk(&grid, skin, chunk * CHUNK..((chunk + 1) * CHUNK).min(n)))
        .collect();
    // the grid (~40 B per particle) is done with: free it before the sort's arrays are allocated
    drop(grid);
    let mut start = vec![0u32; n + 1];
    for p in chunks.iter().flatten() {
        start[p[0] as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    // `start[i]` serves as index i's fill cursor (the run bounds are not needed again: the runs are found
    // by their lower index below)
    let mut pairs = vec![[0u32; 2]; start[n] as usize];
    for p in chunks.into_iter().flatten() {
        let k = &mut start[p[0] as usize];
        pairs[*k as usize] = p;
        *k += 1;
    }
    // each lower index's run (a few pairs) in order; runs are independent, so they sort side by side
    pairs.par_chunk_by_mut(|a, b| a[0] == b[0]).for_each(|run| run.sort_unstable());
    pairs
}

/// The pairs, as (lower, higher) index, that the particles at cell-order positions `ks` form with the later
/// particles of their cell and with the particles of their 13 forward neighbour cells (see [`build_pairs`]).
fn search_chunk(grid: &CellGrid, skin: f64, ks: std::ops::Range<usize>) -> Vec<[u32; 2]> {
    let [d0, d1, d2] = grid.dims;
    let row = |z: usize, y: usize| (z * d1 + y) * d0;
    let mut out = Vec::with_capacity(ks.len() * 4);
    for k in ks {
        let i = grid.items[k];
        let (xi, r_i) = grid.sorted[k];
        let reach_i = r_i + skin;
        let [cx, cy, cz] = grid.coords(xi);
        let (x0, x1) = (cx.saturating_sub(1), (cx + 1).min(d0 - 1));
        let mut scan = |a: usize, b: usize| {
            for (&j, &(xj, r_j)) in grid.items[a..b].iter().zip(&grid.sorted[a..b]) {
                // the threshold as the lower index computes it, (r_lo + skin) + r_hi: the same bits from
                // either side, so the list is the one an index-order search finds
                let reach = if j > i { reach_i + r_j } else { (r_j + skin) + r_i };
                if (xj - xi).length_squared() < reach * reach {
                    out.push(if j > i { [i, j] } else { [j, i] });
                }
            }
        };
        // the rest of its own cell and the next cell of the row, which follows it in memory
        let own = row(cz, cy);
        scan(k + 1, grid.cell_start[own + x1 + 1] as usize);
        if cy + 1 < d1 {
            let r = row(cz, cy + 1);
            scan(grid.cell_start[r + x0] as usize, grid.cell_start[r + x1 + 1] as usize);
        }
        if cz + 1 < d2 {
            for y in cy.saturating_sub(1)..=(cy + 1).min(d1 - 1) {
                let r = row(cz + 1, y);
                scan(grid.cell_start[r + x0] as usize, grid.cell_start[r + x1 + 1] as usize);
            }
        }
    }
    out
}

/// For each new pair, the slot of the same pair in the old list, or [`NO_SLOT`] (both lists sorted).
/// In chunks of the new list side by side, each starting its merge where its first pair would be in the
/// old list (a serial merge was a stretch of every rebuild in which the other thread waited).
fn merge_remap(old: &[[u32; 2]], new: &[[u32; 2]]) -> Vec<u32> {
    // Chunks of 1024 (the drum's ~11 000 pairs were 3 chunks of 4096: two for one thread, one for the
    // other), each writing every one of its slots, so the array needs no serial fill first (merge 103–112
    // → 40 µs per build on 2 threads, probes).
    const CHUNK: usize = 1024;
    let mut remap = vec![0; new.len()];
    remap.par_chunks_mut(CHUNK).zip(new.par_chunks(CHUNK)).for_each(|(remap, new)| {
        let Some(first) = new.first() else { return };
        let mut k = old.partition_point(|o| o < first);
        for (slot, p) in remap.iter_mut().zip(new) {
            while k < old.len() && old[k] < *p {
                k += 1;
            }
            *slot = if k < old.len() && old[k] == *p { k as u32 } else { NO_SLOT };
        }
    });
    remap
}

/// Broad-phase system (set `BroadPhase`): rebuild the list when needed, with each particle's nearby
/// static walls; clear last step's remap.
pub fn update_neighbor_list(
    mut list: ResMut<NeighborList>,
    cache: Res<ParticleCache>,
    mut moved: ResMut<MovedSinceBuild>,
    walls: Res<crate::geometry::Walls>,
) {
    list.remap = None;
    let rebuild = list.must_rebuild(cache.len()) || {
        if moved.valid_for != Some((cache.last_changed(), list.builds)) {
            list.scan_moved(&cache.pos, &mut moved.blocks);
        }
        list.skin_closed(&moved.blocks, &cache.pos, &cache.radius, &walls)
    };
    if rebuild {
        list.rebuild(&cache.pos, &cache.radius);
        let skin = list.skin_m;
        let (pos, radius) = (&cache.pos, &cache.radius);
        list.static_near = (0..pos.len())
            .into_par_iter()
            .with_min_len(512)
            .map(|p| {
                let (x, reach) = (pos[p], radius[p] + skin);
                let rho = (x.y * x.y + x.z * x.z).sqrt();
                walls.always.iter().enumerate().fold(0u8, |mask, (k, &id)| {
                    let w = &walls.list[id as usize];
                    // the cheap lower bound settles most particles (those deep in the bed) without `nearest`
                    if w.gap_lower_bound(x, rho) < reach && w.shape.gap_m(x) < reach { mask | 1 << k } else { mask }
                })
            })
            .collect();
        list.find_agitator_parts(pos, radius, &walls);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A seeded stream of uniform numbers in [0, 1) (a 64-bit LCG's top 53 bits): the tests' random clouds.
    fn uniform(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// The grid must find exactly the pairs a brute-force O(n²) search finds.
    #[test]
    fn cell_grid_matches_brute_force() {
        let mut pos = Vec::new();
        let mut radius = Vec::new();
        let mut rnd = uniform(12345);
        for _ in 0..600 {
            pos.push(DVec3::new(rnd() * 0.1, rnd() * 0.05, rnd() * 0.08));
            radius.push(0.0045 + 0.001 * rnd());
        }
        let skin = 0.00225;
        let fast = build_pairs(&pos, &radius, radius.iter().cloned().fold(0.0, f64::max), skin);
        let mut slow = Vec::new();
        for i in 0..pos.len() {
            for j in i + 1..pos.len() {
                let reach = radius[i] + radius[j] + skin;
                if (pos[i] - pos[j]).length_squared() < reach * reach {
                    slow.push([i as u32, j as u32]);
                }
            }
        }
        assert_eq!(fast, slow);
    }

    /// After a rebuild `index_reach` is the largest j − i of the listed pairs (brute force).
    #[test]
    fn index_reach_is_the_largest_index_gap_of_the_pairs() {
        let mut rnd = uniform(4242);
        let pos: Vec<DVec3> = (0..500).map(|_| DVec3::new(rnd(), rnd(), rnd()) * 0.06).collect();
        let radius = vec![0.005; pos.len()];
        let mut list = NeighborList::with_skin(0.002);
        list.rebuild(&pos, &radius);
        let brute = list.pairs.iter().map(|&[i, j]| j - i).max().unwrap();
        assert!(list.pairs.len() > 100 && brute > 100, "a cloud with far-apart indices: {} pairs", list.pairs.len());
        assert_eq!(list.index_reach, brute);
        list.rebuild(&pos[..1], &radius[..1]);
        assert_eq!(list.index_reach, 0, "no pairs");
    }

    #[test]
    fn remap_follows_pairs() {
        let old = [[0, 1], [0, 3], [2, 5]];
        let new = [[0, 1], [0, 2], [2, 5], [3, 4]];
        assert_eq!(merge_remap(&old, &new), vec![0, NO_SLOT, 2, NO_SLOT]);
    }

    /// Brute force: every touching pair is in the list (panics naming the first that is not); the number of
    /// touching pairs.
    fn every_touching_pair_listed(list: &NeighborList, pos: &[DVec3], radius: &[f64]) -> usize {
        let mut touching = 0;
        for i in 0..pos.len() {
            for j in i + 1..pos.len() {
                if (pos[i] - pos[j]).length() <= radius[i] + radius[j] {
                    touching += 1;
                    assert!(list.pairs.binary_search(&[i as u32, j as u32]).is_ok(), "touching pair ({i}, {j}) not in the list");
                }
            }
        }
        touching
    }

    /// Particles flying ballistically, the list rebuilt only when `needs_rebuild` says so: every touching
    /// pair of every step is in the list (brute force). A slow cloud, and eight head-on pairs, the fastest
    /// particles, starting just over the skin apart: a rule that waited longer (one displacement reaching
    /// 0.75 skin, or the skin) lets them touch unlisted. And one grain moving alone by 0.9 skin does not
    /// rebuild the list (the skin/2 rule would have).
    #[test]
    fn rebuild_rule_never_misses_a_touching_pair() {
        let mut rnd = uniform(777);
        let skin = 0.00225;
        let cloud = 400;
        let mut radius: Vec<f64> = (0..cloud).map(|_| 0.0045 + 0.001 * rnd()).collect();
        let mut pos: Vec<DVec3> = (0..cloud).map(|_| DVec3::new(rnd(), rnd(), rnd()) * 0.08).collect();
        let mut vel: Vec<DVec3> = (0..cloud).map(|_| DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize_or_zero() * 0.5 * rnd()).collect();
        for k in 0..8 {
            let (r, dir) = (0.005, DVec3::new(1.0, 0.1 * k as f64, 0.0).normalize());
            let centre = DVec3::new(0.3, 0.05 * k as f64, 0.0);
            let half = 0.5 * (2.0 * r + 1.01 * skin);
            radius.extend([r, r]);
            pos.extend([centre - dir * half, centre + dir * half]);
            vel.extend([dir * 2.0, -dir * 2.0]);
        }
        let walls = crate::geometry::Walls::default();
        let mut list = NeighborList::with_skin(skin);
        let (mut builds, mut touching_seen) = (0, 0);
        for _ in 0..600 {
            if list.needs_rebuild(&pos, &radius, &walls) {
                list.rebuild(&pos, &radius);
                builds += 1;
            }
            touching_seen += every_touching_pair_listed(&list, &pos, &radius);
            for (x, v) in pos.iter_mut().zip(&vel) {
                *x += *v * 5e-5;
            }
        }
        assert!(touching_seen > 50 && builds > 10, "the test must see contacts and rebuilds: {touching_seen}, {builds}");
        // one grain alone moves 0.9 skin: no pair can have closed the skin yet
        list.rebuild(&pos, &radius);
        pos[0].x += 0.9 * list.skin_m;
        assert!(!list.needs_rebuild(&pos, &radius, &walls));
        // Two grains left out of the list, 1.01 skin apart, closing on each other by 0.9 and 0.1 skin: their gap is
        // still open, which the check sees (the sum of the two largest displacements alone would rebuild); by 0.12
        // skin more, the gap may have closed. A third grain far away moving a whole skin changes nothing.
        let r = 0.005;
        let (mut pos, radius) = (vec![DVec3::ZERO, DVec3::X * (2.0 * r + 1.01 * skin), DVec3::Y * 0.1], vec![r; 3]);
        let mut list = NeighborList::with_skin(skin);
        list.rebuild(&pos, &radius);
        assert!(list.pairs.is_empty());
        pos[0].x += 0.9 * skin;
        pos[1].x -= 0.1 * skin;
        pos[2].y += skin;
        assert!(!list.needs_rebuild(&pos, &radius, &walls), "0.9 + 0.1 skin towards each other, gap 1.01 skin: still apart");
        pos[1].x -= 0.012 * skin;
        assert!(list.needs_rebuild(&pos, &radius, &walls), "closed by 1.012 skin of a 1.01 skin gap: may touch");
    }

    /// A slow bed (2 mm/s) with fast grains in it: a co-moving cluster of 30 (1 m/s, one direction), eight
    /// pairs flying at each other from just over the skin apart, and ten loners crossing the bed at 1.5 m/s
    /// — the case the fast-grain bound is for, which the cloud above (every grain fast, blocks overflowing)
    /// hardly reaches. Every touching pair of every step is in the list (brute force), the bound spares
    /// rebuilds the two-largest rule would have made, and the cluster alone, moving 0.8 skin, does not
    /// rebuild the list.
    #[test]
    fn fast_grains_in_a_slow_bed_are_never_missed() {
        let mut rnd = uniform(4242);
        let (skin, r, dt) = (0.00225, 0.0045, 2e-5);
        let (mut pos, mut vel, mut radius) = (Vec::new(), Vec::new(), Vec::new());
        // the bed: a loose lattice, spacing 2r + 1.5 skin, jiggling slowly
        for k in 0..500 {
            let g = DVec3::new((k % 10) as f64, (k / 10 % 10) as f64, (k / 100) as f64);
            pos.push(g * (2.0 * r + 1.5 * skin));
            vel.push(DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 0.004);
            radius.push(r);
        }
        // the cluster: above the bed, grains 2r + 0.5 skin apart, all at the same velocity
        let cluster = pos.len();
        for k in 0..30 {
            let g = DVec3::new((k % 5) as f64, (k / 5 % 3) as f64, (k / 15) as f64);
            pos.push(DVec3::new(0.0, 0.0, 0.2) + g * (2.0 * r + 0.5 * skin));
            vel.push(DVec3::new(1.0, 0.3, 0.0));
            radius.push(r);
        }
        // head-on pairs beside the bed, and loners through it
        for k in 0..8 {
            let centre = DVec3::new(-0.1, 0.03 * k as f64, 0.0);
            let half = 0.5 * (2.0 * r + 1.01 * skin);
            pos.extend([centre - DVec3::X * half, centre + DVec3::X * half]);
            vel.extend([DVec3::X, -DVec3::X]);
            radius.extend([r, r]);
        }
        for k in 0..10 {
            pos.push(DVec3::new(-0.02, 0.003 + 0.0137 * k as f64, 0.004 + 0.0131 * (k % 4) as f64));
            vel.push(DVec3::new(1.5, 0.02 * k as f64, 0.0));
            radius.push(r);
        }
        let walls = crate::geometry::Walls::default();
        let mut list = NeighborList::with_skin(skin);
        let (mut builds, mut two_largest_would, mut touching_seen) = (0, 0, 0);
        for _ in 0..400 {
            if list.needs_rebuild(&pos, &radius, &walls) {
                list.rebuild(&pos, &radius);
                builds += 1;
            } else {
                let mut blocks = Vec::new();
                list.scan_moved(&pos, &mut blocks);
                let top = blocks.iter().fold(TopTwo::default(), |t, b| t.merge(b.top));
                two_largest_would += usize::from(top.0.sqrt() + top.1.sqrt() >= skin);
            }
            touching_seen += every_touching_pair_listed(&list, &pos, &radius);
            for (x, v) in pos.iter_mut().zip(&vel) {
                *x += *v * dt;
            }
        }
        assert!(touching_seen > 100 && builds >= 2, "the test must see contacts and rebuilds: {touching_seen}, {builds}");
        assert!(two_largest_would > 50, "the fast-grain bound must spare rebuilds: {two_largest_would} steps");
        // the cluster alone moves 0.8 skin: fast, but its grains keep their distances
        let (mut pos, vel) = (pos, vel);
        list.rebuild(&pos, &radius);
        for (k, x) in pos.iter_mut().enumerate() {
            *x += if (cluster..cluster + 30).contains(&k) { vel[k].normalize() * 0.8 * skin } else { DVec3::ZERO };
        }
        assert!(!list.needs_rebuild(&pos, &radius, &walls), "a cluster moving together needs no rebuild");
        // one of them 0.9 skin, with no grain near it that it does not list: still none (the check looks at the
        // grains near it, not only at its displacement)
        pos[cluster].x += 0.1 * skin;
        assert!(!list.needs_rebuild(&pos, &radius, &walls), "0.9 skin with no unlisted grain near: no left-out pair can touch");
    }

    /// A fast grain and an agitator part closing on each other, the part left out of the grain's list: the
    /// grain moves 0.5 skin and the part 0.55 skin before they touch, so neither bound alone (d₁ + θ,
    /// θ + d_a) asks for a rebuild, and only the exact query of the grain's unlisted parts sees the part
    /// arrive. At every step where they overlap, the part must be in the grain's list.
    #[test]
    fn a_fast_grain_meets_an_unlisted_part_closing_on_it() {
        use crate::geometry::{Shape, WallEntry, WallKind, Walls};
        let (skin, r) = (0.002, 0.004);
        let plate_at = |x: f64| WallEntry {
            shape: Shape::Plate { center: DVec3::new(x, 0.0, 0.05), e1: DVec3::Y, half1_m: 0.05, e2: DVec3::Z, half2_m: 0.05 },
            material: 0,
            kind: WallKind::Blade,
            omega_rad_per_s: 0.0,
            x_range_m: [-0.01, 0.01],
            rho_max_m: 0.12,
            face_normal: DVec3::X,
        };
        let mut walls = Walls { list: vec![plate_at(0.0)], ..Default::default() };
        walls.rebuild_bins(r + skin);
        // the part's motion bound d_a = |Δθ|·reach: the angle stands for the distance the plate has moved
        let reach = walls.agitator_reach_m;
        let mut pos = vec![DVec3::new(-(r + 1.05 * skin), 0.0, 0.05)];
        let radius = vec![r];
        let mut list = NeighborList::with_skin(skin);
        let (mut plate_x, mut overlaps, mut builds) = (0.0, 0, 0);
        for step in 0..40 {
            if list.needs_rebuild(&pos, &radius, &walls) {
                list.rebuild(&pos, &radius);
                list.find_agitator_parts(&pos, &radius, &walls);
                builds += 1;
            }
            if walls.list[0].shape.gap_m(pos[0]) < r {
                overlaps += 1;
                assert_eq!(list.agitator_near(0), &[0], "step {step}: the grain overlaps the part, which it does not list");
            }
            pos[0].x += 0.02 * skin;
            plate_x -= 0.022 * skin;
            walls.list[0] = plate_at(plate_x);
            walls.agitator_angle_rad = -plate_x / reach;
        }
        assert!(overlaps > 5 && builds == 2, "the grain must reach the part after one build: {overlaps} overlaps, {builds} builds");
    }

    /// A grain running at a static wall it does not list (it was more than r + skin from it at the build), alone,
    /// so no pair bound asks for a rebuild: once it has moved the skin, only the exact query of its unlisted
    /// static walls sees it arrive. At every step where it overlaps the wall, the wall must be in its mask (set at
    /// each build as the broad-phase system sets it).
    #[test]
    fn a_fast_grain_meets_an_unlisted_static_wall() {
        use crate::geometry::{Shape, WallEntry, WallKind, Walls};
        let (skin, r) = (0.002, 0.004);
        let floor = WallEntry {
            shape: Shape::Plane { point: DVec3::ZERO, normal: DVec3::Z },
            material: 0,
            kind: WallKind::Drum,
            omega_rad_per_s: 0.0,
            x_range_m: [f64::NEG_INFINITY, f64::INFINITY],
            rho_max_m: f64::INFINITY,
            face_normal: DVec3::Z,
        };
        let mut walls = Walls { list: vec![floor], ..Default::default() };
        walls.rebuild_bins(r + skin);
        assert_eq!(walls.always, [0]);
        let mut pos = vec![DVec3::new(0.0, 0.0, r + 2.5 * skin)];
        let radius = vec![r];
        let mut list = NeighborList::with_skin(skin);
        let (mut overlaps, mut builds) = (0, 0);
        for step in 0..80 {
            if list.needs_rebuild(&pos, &radius, &walls) {
                list.rebuild(&pos, &radius);
                list.static_near = vec![u8::from(walls.list[0].shape.gap_m(pos[0]) < r + skin)];
                builds += 1;
            }
            if walls.list[0].shape.gap_m(pos[0]) < r {
                overlaps += 1;
                assert_eq!(list.static_near[0], 1, "step {step}: the grain overlaps the wall, which it does not list");
            }
            pos[0].z -= 0.07 * skin;
        }
        assert!(overlaps > 5 && builds == 2, "the grain must reach the wall after one build: {overlaps} overlaps, {builds} builds");
    }

    /// Across the merge's chunks (lists of ~10⁴ pairs), every slot is the old list's index of its pair.
    #[test]
    fn remap_of_long_lists_matches_a_search() {
        // pseudo-random sorted lists: every pair (i, i + 1 + d) for d < 3, kept or not by a hash
        let list = |salt: u64| -> Vec<[u32; 2]> {
            (0..5000u32)
                .flat_map(|i| (1..4).map(move |d| [i, i + d]))
                .filter(|p| (p[0] as u64 * 2654435761 + p[1] as u64 * 40503 + salt) % 7 < 4)
                .collect()
        };
        let (old, new) = (list(1), list(2));
        assert!(new.len() > 8192, "the test must span several merge chunks");
        let remap = merge_remap(&old, &new);
        for (slot, p) in new.iter().enumerate() {
            let expect = old.binary_search(p).map_or(NO_SLOT, |k| k as u32);
            assert_eq!(remap[slot], expect, "pair {p:?}");
        }
    }
}
