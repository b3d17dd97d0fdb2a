//! The host's memory floor for a large bed: what it costs to touch the engine's per-grain state once a
//! step when the state no longer fits in the cache, with no DEM in it. `cargo bench --bench memory_floor`.
//!
//! Two synthetic passes, each at 4·10³ grains (the state in the cache) and 2.5·10⁵ (in memory):
//! - `stream_state`: read 496 B and write 280 B a grain in two plain streams — every byte of the state the
//!   engine holds at 2.5·10⁵ grains read once (`grist bench --scaling 250000`: particle arrays 179, Verlet
//!   list 61, pair contacts 149, reduction index 33, wall contacts 8, law history 62: 492 B a grain, rounded
//!   up to whole words), and the step's outputs written once (x, v, ω, F, T: 120 B; a contact's point, law
//!   output and history, 120 B, times 1.31 contacts a grain): the least any step over this state moves.
//! - `law_like`: the law pass's layout (an entry's pair, touch, point 32 B, history 40 B, output 48 B; both
//!   bodies' x, v, ω, r, m gathered, the partner up to 120 grains above) with a dependent chain of square
//!   roots and divisions standing in for the law, without and with software prefetch of the entries and
//!   partners 32 entries ahead: whether prefetching hides the memory. `records_*` is the same pass with each
//!   entry's pair, touch, point and history in one record and each grain's x, v, ω, r, m in another (three
//!   streams instead of ten), without and with a prefetch of the partner's record: whether the engine's
//!   one-array-per-quantity layout is what a large bed pays for.
//!
//! BENCHMARKS.md quotes its figures per grain (criterion's time ÷ grains) beside the engine's.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;

/// Grain counts: the scaling series' ends.
const SIZES: [usize; 2] = [4_000, 250_000];
/// Pair contacts a grain: the census of `grist bench scenes/drum_slice.ron --scaling 250000` (the densest seen;
/// 0.86–0.88 at the end of a full scaling series), the same census as the state's bytes above.
const CONTACTS_PER_GRAIN: f64 = 1.31;

fn stream_state(c: &mut Criterion) {
    const READ_WORDS: usize = 496 / 8;
    const WRITE_WORDS: usize = 280 / 8;
    let mut group = c.benchmark_group("memory_floor/stream_state");
    for n in SIZES {
        let state = vec![1u64; n * READ_WORDS];
        let mut outputs = vec![0u64; n * WRITE_WORDS];
        group.throughput(Throughput::Elements(n as u64));
        group.bench_function(BenchmarkId::from_parameter(n), |b| {
            b.iter(|| {
                let sum = state.iter().fold(0u64, |s, &x| s.wrapping_add(x));
                for (k, y) in outputs.iter_mut().enumerate() {
                    *y = y.wrapping_add(k as u64 ^ sum);
                }
                black_box(&outputs);
            })
        });
    }
    group.finish();
}

/// ~ the law's dependent chain: six rounds of a square root and a division.
#[inline(always)]
fn law_chain(load: f64) -> f64 {
    let mut z = load;
    for _ in 0..6 {
        z = (z * z + 1.0).sqrt() / (z + 2.0) + z * 0.5;
    }
    z
}

/// A hint to load the cache line of `p`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn line(p: *const u8) {
    // SAFETY: a prefetch is a hint; it reads nothing and cannot fault.
    unsafe { std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p.cast()) }
}

/// One contact's stored geometry (normal, overlap), history and output, sized as the engine's.
#[derive(Clone, Copy, Default)]
struct Point([f64; 4]);
#[derive(Clone, Copy, Default)]
struct History([f64; 5]);
#[derive(Clone, Copy, Default)]
struct Output([f64; 6]);

/// The law pass's arrays for `n` grains.
struct Bed {
    pair: Vec<[u32; 2]>,
    touch: Vec<u8>,
    point: Vec<Point>,
    history: Vec<History>,
    output: Vec<Output>,
    pos: Vec<[f64; 3]>,
    vel: Vec<[f64; 3]>,
    ang_vel: Vec<[f64; 3]>,
    radius: Vec<f64>,
    mass: Vec<f64>,
}

impl Bed {
    fn new(n: usize) -> Self {
        let contacts = (n as f64 * CONTACTS_PER_GRAIN) as usize;
        let mut seed = 1u64;
        let mut gap = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            1 + (seed >> 33) as usize % 120
        };
        let pair = (0..contacts)
            .map(|e| {
                let i = e * n / contacts;
                [i as u32, (i + gap()).min(n - 1) as u32]
            })
            .collect();
        Bed {
            pair,
            touch: vec![2; contacts],
            point: vec![Point([0.0, 0.0, 1.0, 1e-5]); contacts],
            history: vec![History::default(); contacts],
            output: vec![Output::default(); contacts],
            pos: vec![[0.1; 3]; n],
            vel: vec![[0.01; 3]; n],
            ang_vel: vec![[1.0; 3]; n],
            radius: vec![1.0e-3; n],
            mass: vec![1.0e-5; n],
        }
    }

    /// One pass over the entries (returns the last output); with `AHEAD` > 0 the entry and its bodies `AHEAD` entries on are prefetched.
    fn law_pass<const AHEAD: usize>(&mut self) -> Output {
        for e in 0..self.pair.len() {
            if AHEAD > 0 && e + AHEAD < self.pair.len() {
                self.prefetch(e + AHEAD);
            }
            if self.touch[e] == 0 {
                continue;
            }
            let [i, j] = self.pair[e].map(|p| p as usize);
            let load = self.pos[i][0] + self.pos[j][1] + self.vel[i][0] + self.vel[j][2] + self.ang_vel[i][1] + self.ang_vel[j][0];
            let load = load + self.radius[i] + self.radius[j] + self.mass[i] + self.mass[j] + self.point[e].0[3];
            let z = law_chain(load);
            self.point[e].0[0] = z;
            let h = &mut self.history[e];
            h.0[0] += z;
            h.0[3] += load;
            self.output[e] = Output([z, h.0[3], load, z, load, z]);
        }
        self.output.last().copied().unwrap_or_default()
    }

    #[cfg(target_arch = "x86_64")]
    fn prefetch(&self, e: usize) {
        line((&self.point[e] as *const Point).cast());
        line((&self.history[e] as *const History).cast());
        line((&self.output[e] as *const Output).cast());
        let [i, j] = self.pair[e].map(|p| p as usize);
        for p in [i, j] {
            line((&self.pos[p] as *const [f64; 3]).cast());
            line((&self.vel[p] as *const [f64; 3]).cast());
            line((&self.ang_vel[p] as *const [f64; 3]).cast());
        }
    }

    #[cfg(not(target_arch = "x86_64"))]
    fn prefetch(&self, _e: usize) {}
}

/// A grain's state as the law pass reads it, in one record (the engine keeps one array per quantity).
#[derive(Clone, Copy, Default)]
struct BodyRecord {
    pos: [f64; 3],
    vel: [f64; 3],
    ang_vel: [f64; 3],
    radius: f64,
    mass: f64,
}

/// An entry's pair, touch, point and history in one record.
#[derive(Clone, Copy, Default)]
struct EntryRecord {
    pair: [u32; 2],
    touch: u8,
    point: Point,
    history: History,
}

/// [`Bed`] with records instead of arrays: three streams (entries, outputs, bodies) instead of ten.
struct RecordBed {
    entries: Vec<EntryRecord>,
    output: Vec<Output>,
    bodies: Vec<BodyRecord>,
}

impl RecordBed {
    fn new(n: usize) -> Self {
        let b = Bed::new(n);
        RecordBed {
            entries: (0..b.pair.len())
                .map(|e| EntryRecord { pair: b.pair[e], touch: b.touch[e], point: b.point[e], history: b.history[e] })
                .collect(),
            output: b.output.clone(),
            bodies: (0..n)
                .map(|p| BodyRecord { pos: b.pos[p], vel: b.vel[p], ang_vel: b.ang_vel[p], radius: b.radius[p], mass: b.mass[p] })
                .collect(),
        }
    }

    /// [`Bed::law_pass`] on the records: the same loads, chain and stores.
    fn law_pass<const AHEAD: usize>(&mut self) -> Output {
        for e in 0..self.entries.len() {
            if AHEAD > 0 && e + AHEAD < self.entries.len() {
                self.prefetch(e + AHEAD);
            }
            let en = self.entries[e];
            if en.touch == 0 {
                continue;
            }
            let [i, j] = en.pair.map(|p| p as usize);
            let (bi, bj) = (&self.bodies[i], &self.bodies[j]);
            let load = bi.pos[0] + bj.pos[1] + bi.vel[0] + bj.vel[2] + bi.ang_vel[1] + bj.ang_vel[0];
            let load = load + bi.radius + bj.radius + bi.mass + bj.mass + en.point.0[3];
            let z = law_chain(load);
            let rec = &mut self.entries[e];
            rec.point.0[0] = z;
            rec.history.0[0] += z;
            rec.history.0[3] += load;
            self.output[e] = Output([z, rec.history.0[3], load, z, load, z]);
        }
        self.output.last().copied().unwrap_or_default()
    }

    #[cfg(target_arch = "x86_64")]
    fn prefetch(&self, e: usize) {
        // the partner's record only (88 B: two lines): what the engine prefetches of the partners
        let j = self.entries[e].pair[1] as usize;
        let bj = (&self.bodies[j] as *const BodyRecord).cast::<u8>();
        line(bj);
        line(bj.wrapping_add(64));
    }

    #[cfg(not(target_arch = "x86_64"))]
    fn prefetch(&self, _e: usize) {}
}

fn law_like(c: &mut Criterion) {
    let mut group = c.benchmark_group("memory_floor/law_like");
    for n in SIZES {
        let mut bed = Bed::new(n);
        group.throughput(Throughput::Elements(n as u64));
        // the last output read back, so that the stores are observable
        group.bench_function(BenchmarkId::new("no_prefetch", n), |b| b.iter(|| black_box(bed.law_pass::<0>().0[0])));
        group.bench_function(BenchmarkId::new("prefetch_32_ahead", n), |b| b.iter(|| black_box(bed.law_pass::<32>().0[0])));
        let mut records = RecordBed::new(n);
        group.bench_function(BenchmarkId::new("records_no_prefetch", n), |b| b.iter(|| black_box(records.law_pass::<0>().0[0])));
        group.bench_function(BenchmarkId::new("records_partner_prefetch_32_ahead", n), |b| {
            b.iter(|| black_box(records.law_pass::<32>().0[0]))
        });
    }
    group.finish();
}

criterion_group!(benches, stream_state, law_like);
criterion_main!(benches);
