//! Broad phase: a Verlet list of candidate particle pairs, built on a uniform cell grid.
//!
//! A pair (i, j), i < j, is a candidate when |x_i − x_j| < r_i + r_j + skin at build time. The list is
//! rebuilt when the two largest displacements since the last build add up to the skin (or the largest
//! and the agitator's), so no pair that was left out can touch before the next rebuild
//! ([`NeighborList::needs_rebuild`]). Yade's collider plays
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
}

impl NeighborList {
    /// A list with the given skin; it builds on the first step.
    pub fn with_skin(skin_m: f64) -> Self {
        Self { skin_m, force_rebuild: true, ..Default::default() }
    }

    /// True when a pair left out of the list, or a wall part left out of a particle's, might touch before
    /// the next step: a pair (i, j) was left out when its gap exceeded the skin, so it can touch only once
    /// d_i + d_j ≥ skin, and the two largest displacements since the build bound that sum for every pair;
    /// a particle and an agitator part only once d_i + (the part's largest displacement, |Δθ| · its largest
    /// distance from the axis) ≥ skin; a static wall only once d_i ≥ skin, which the first bound implies.
    /// (The usual criterion, some d_i ≥ skin/2, is the same bound with both displacements taken as the
    /// largest: one grain flung by a blade then rebuilt the list for everyone.)
    pub fn needs_rebuild(&self, pos: &[DVec3], walls: &crate::geometry::Walls) -> bool {
        self.must_rebuild(pos.len()) || self.skin_closed(self.moved_sq(pos), walls)
    }

    /// A rebuild asked for, or particles added or removed since the last build.
    fn must_rebuild(&self, n: usize) -> bool {
        self.force_rebuild || self.pos_at_build.len() != n
    }

    /// The two largest squared displacements since the last build, by chunks of 2048 (two tasks on the
    /// drum; a serial scan was a stretch in which the other thread waited). `pos` has the build's length.
    pub fn moved_sq(&self, pos: &[DVec3]) -> TopTwo {
        const CHUNK: usize = 2048;
        (pos.par_chunks(CHUNK), self.pos_at_build.par_chunks(CHUNK))
            .into_par_iter()
            .map(|(a, b)| a.iter().zip(b).fold(TopTwo::default(), |t, (a, b)| t.with((*a - *b).length_squared())))
            .reduce(TopTwo::default, TopTwo::merge)
    }

    /// The rebuild criterion of [`Self::needs_rebuild`] from the two largest squared displacements.
    fn skin_closed(&self, moved: TopTwo, walls: &crate::geometry::Walls) -> bool {
        let agitator_m = (walls.agitator_angle_rad - self.angle_at_build_rad).abs() * walls.agitator_reach_m;
        let (d1, d2) = (moved.0.sqrt(), moved.1.sqrt());
        d1 + d2 >= self.skin_m || d1 + agitator_m >= self.skin_m
    }

    /// Rebuild from the current positions and radii.
    pub fn rebuild(&mut self, pos: &[DVec3], radius: &[f64]) {
        let new_pairs = build_pairs(pos, radius, self.skin_m);
        self.remap = Some(merge_remap(&self.pairs, &new_pairs));
        self.pairs = new_pairs;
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
                        || w.shape.nearest(x).gap_m >= reach;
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

/// The two largest squared displacements since the last Verlet build, as the integrator computed them
/// while moving the particles: the next step's rebuild check takes them instead of reading every
/// position and build position again (a pass of ~11 µs a drum step on 1 thread). They hold only for the
/// arrays they came from: [`update_neighbor_list`] uses them when the particle cache has not been written
/// since (its change tick is the integrator's) and the list has not been rebuilt, and scans otherwise.
#[derive(Resource, Default, Debug, Clone, Copy)]
pub struct MovedSinceBuild {
    pub moved_sq: TopTwo,
    /// The cache's change tick and the list's build count they belong to; None: scan.
    pub valid_for: Option<(bevy_ecs::change_detection::Tick, u64)>,
}

/// The uniform grid: particles sorted by cell.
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
    fn new(pos: &[DVec3], radius: &[f64], cell_m: f64) -> Self {
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for p in pos {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        // Keep the grid at most ~8 cells per particle: a far-flung particle must not blow up memory.
        let mut cell = cell_m;
        let dims = loop {
            let ext = (hi - lo) / cell;
            let d = [ext.x as usize + 1, ext.y as usize + 1, ext.z as usize + 1];
            if d[0].saturating_mul(d[1]).saturating_mul(d[2]) <= 8 * pos.len() + 64 {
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
        let sorted = items.iter().map(|&i| (pos[i as usize], radius[i as usize])).collect();
        Self { origin: lo, inv_cell, dims, cell_start, items, sorted }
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

/// All pairs closer than r_i + r_j + skin, sorted by (i, j).
fn build_pairs(pos: &[DVec3], radius: &[f64], skin: f64) -> Vec<[u32; 2]> {
    if pos.is_empty() {
        return Vec::new();
    }
    let r_max = radius.iter().cloned().fold(0.0, f64::max);
    let grid = CellGrid::new(pos, radius, 2.0 * r_max + skin);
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
    moved: Res<MovedSinceBuild>,
    walls: Res<crate::geometry::Walls>,
) {
    list.remap = None;
    let rebuild = list.must_rebuild(cache.len()) || {
        let moved_sq = match moved.valid_for {
            Some(v) if v == (cache.last_changed(), list.builds) => moved.moved_sq,
            _ => list.moved_sq(&cache.pos),
        };
        list.skin_closed(moved_sq, &walls)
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
                    if w.gap_lower_bound(x, rho) < reach && w.shape.nearest(x).gap_m < reach { mask | 1 << k } else { mask }
                })
            })
            .collect();
        list.find_agitator_parts(pos, radius, &walls);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The grid must find exactly the pairs a brute-force O(n²) search finds.
    #[test]
    fn cell_grid_matches_brute_force() {
        let mut pos = Vec::new();
        let mut radius = Vec::new();
        let mut s = 12345u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..600 {
            pos.push(DVec3::new(rnd() * 0.1, rnd() * 0.05, rnd() * 0.08));
            radius.push(0.0045 + 0.001 * rnd());
        }
        let skin = 0.00225;
        let fast = build_pairs(&pos, &radius, skin);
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

    #[test]
    fn remap_follows_pairs() {
        let old = [[0, 1], [0, 3], [2, 5]];
        let new = [[0, 1], [0, 2], [2, 5], [3, 4]];
        assert_eq!(merge_remap(&old, &new), vec![0, NO_SLOT, 2, NO_SLOT]);
    }

    /// Particles flying ballistically, the list rebuilt only when `needs_rebuild` says so: every touching
    /// pair of every step is in the list (brute force). A slow cloud, and eight head-on pairs, the fastest
    /// particles, starting just over the skin apart: a rule that waited longer (one displacement reaching
    /// 0.75 skin, or the skin) lets them touch unlisted. And one grain moving alone by 0.9 skin does not
    /// rebuild the list (the skin/2 rule would have).
    #[test]
    fn rebuild_rule_never_misses_a_touching_pair() {
        let mut s = 777u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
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
        let n = pos.len();
        let walls = crate::geometry::Walls::default();
        let mut list = NeighborList::with_skin(skin);
        let (mut builds, mut touching_seen) = (0, 0);
        for _ in 0..600 {
            if list.needs_rebuild(&pos, &walls) {
                list.rebuild(&pos, &radius);
                builds += 1;
            }
            for i in 0..n {
                for j in i + 1..n {
                    if (pos[i] - pos[j]).length() <= radius[i] + radius[j] {
                        touching_seen += 1;
                        assert!(list.pairs.binary_search(&[i as u32, j as u32]).is_ok(), "touching pair ({i}, {j}) not in the list");
                    }
                }
            }
            for (x, v) in pos.iter_mut().zip(&vel) {
                *x += *v * 5e-5;
            }
        }
        assert!(touching_seen > 50 && builds > 10, "the test must see contacts and rebuilds: {touching_seen}, {builds}");
        // one grain alone moves 0.9 skin: no pair can have closed the skin yet
        list.rebuild(&pos, &radius);
        pos[0].x += 0.9 * list.skin_m;
        assert!(!list.needs_rebuild(&pos, &walls));
        pos[1].x += 0.1 * list.skin_m;
        assert!(list.needs_rebuild(&pos, &walls), "0.9 + 0.1 skin: a left-out pair may touch");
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
