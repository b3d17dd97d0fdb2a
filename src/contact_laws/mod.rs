//! Contact laws as plugins.
//!
//! A law implements [`ContactLaw`]: its parameters (read from the scene's `contact_law.params`), its
//! per-contact history type, and three functions — new-contact physics, bonding, and the force
//! computation. [`ContactLawPlugin<L>`] then registers, for that law only:
//! - `ContactHistory<L::History>` (a resource aligned slot for slot with the core's contact arrays),
//! - [`remap_history::<L>`] in `BroadPhase` (history follows pair entries across Verlet rebuilds),
//! - [`align_history::<L>`] in `NarrowPhase` (history for appended pair entries, and following the
//!   rebuilt wall-contact list),
//! - [`crate::bonds::lifecycle::init_contacts_and_bonds::<L>`] in `Bonds` (new contacts get physics; bonds form),
//! - [`apply_contact_law::<L>`] in `Forces`.
//!
//! A scene picks its law by name through a [`LawRegistry`]; adding a law means implementing the trait
//! and calling [`LawRegistry::register`] — no edit of grist's own code (see `tests/plugin_law.rs`).

pub mod coh_frict;
pub mod linear_dashpot;

use std::fmt::Debug;
use std::marker::PhantomData;

use bevy_ecs::prelude::*;
use glam::{DQuat, DVec3};
use rayon::prelude::*;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::collision::geom::{BodyKinematics, sphere_sphere, wall_sphere};
use crate::collision::{ContactGeom, ContactPoint, PairContacts, PairPoint, SlotForce, Touch, WallContacts, neighbor_list::NO_SLOT, pair_normal_overlap};
use crate::dynamics::StepControl;
use crate::geometry::Walls;
use crate::materials::{Material, Materials};
use crate::measurement::Health;
use crate::particles::ParticleCache;
use crate::particles::cache::grains_ahead;
use crate::schedule::StepSystems;
use crate::sim::{Sim, SimPlugin};

/// What a law knows about the two bodies of a contact besides its geometry.
#[derive(Clone, Copy, Debug)]
pub struct PairInfo<'a> {
    pub mat1: &'a Material,
    pub mat2: &'a Material,
    pub mat_ids: (u16, u16),
    /// \[kg\]; `f64::INFINITY` for a wall.
    pub mass1_kg: f64,
    pub mass2_kg: f64,
    pub ori1: DQuat,
    pub ori2: DQuat,
    /// \[rad/s\]
    pub ang_vel1: DVec3,
    pub ang_vel2: DVec3,
    /// Body 1 is a wall part.
    pub wall: bool,
    /// Contact friction coefficient tan φ of the two materials ([`Materials::tan_friction`]).
    pub tan_friction: f64,
}

impl PairInfo<'_> {
    /// Reduced mass m1 m2 / (m1 + m2) \[kg\] (= m2 against a wall).
    pub fn reduced_mass_kg(&self) -> f64 {
        if self.mass1_kg.is_infinite() { self.mass2_kg } else { self.mass1_kg * self.mass2_kg / (self.mass1_kg + self.mass2_kg) }
    }
}

/// Result of one law evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LawOutcome {
    /// The contact carries `force2` on body 2 (body 1 gets −force2 at the contact point) and the pure
    /// moment `moment2` on body 2 (body 1 gets −moment2).
    Keep { force2: DVec3, moment2: DVec3 },
    /// The contact ends this step and applies no force (Yade's `requestErase`).
    Erase,
}

/// A contact force law.
pub trait ContactLaw: Send + Sync + 'static {
    /// Name the scene uses in `contact_law.name`.
    const NAME: &'static str;
    /// Parameters, built once from the scene.
    type Params: Send + Sync + Clone + Debug + 'static;
    /// Per-contact state carried from step to step.
    type History: Copy + Default + Send + Sync + Debug + Serialize + DeserializeOwned + PartialEq + 'static;

    /// Parse `contact_law.params` (a RON value) with access to the scene's materials.
    fn params_from_scene(value: &ron::Value, materials: &Materials) -> Result<Self::Params, String>;

    /// Physics of a contact on the step it is created (Yade's Ip2 on a new interaction).
    fn init(params: &Self::Params, pair: &PairInfo, geom: &ContactGeom) -> Self::History;

    /// Turn the contact into a bond if the materials allow it (setCohesionNow / OnNewContacts).
    /// Default: the law has no bonds.
    fn bond(_params: &Self::Params, _pair: &PairInfo, _geom: &ContactGeom, _h: &mut Self::History) {}

    /// Whether the contact is currently bonded. Default: never.
    fn is_bonded(_h: &Self::History) -> bool {
        false
    }

    /// Whether `init`, `bond` or `compute` read `PairInfo::ori1`/`ori2`. A law that does not turns off the
    /// leapfrog's orientation update ([`crate::dynamics::integrator::OrientationUse`]): nothing else of the
    /// core reads orientations. Default true (Yade turns every body).
    const READS_ORIENTATION: bool = true;

    /// Force and moment of this step; may update the history or end the contact.
    fn compute(params: &Self::Params, pair: &PairInfo, geom: &ContactGeom, h: &mut Self::History, dt_s: f64) -> LawOutcome;
}

/// The law's parameters as a resource.
#[derive(Resource, Clone, Debug)]
pub struct LawParams<L: ContactLaw>(pub L::Params);

/// Per-contact history of law `L`, aligned entry for entry with [`PairContacts`] and [`WallContacts`].
#[derive(Resource, Debug, Clone)]
pub struct ContactHistory<L: ContactLaw> {
    pub pair: Vec<L::History>,
    pub wall: Vec<L::History>,
    _law: PhantomData<L>,
}

impl<L: ContactLaw> Default for ContactHistory<L> {
    fn default() -> Self {
        Self { pair: Vec::new(), wall: Vec::new(), _law: PhantomData }
    }
}

/// Restores a saved history into the world; the lengths are the (pair, wall) entries it must hold.
pub type LoadHistory = fn(&mut World, &[u8], (usize, usize)) -> Result<(), String>;

/// Which law is active, with type-erased access to its history for snapshots and reports.
#[derive(Resource, Clone, Copy)]
pub struct ActiveLaw {
    pub name: &'static str,
    /// Serialise the history (postcard bytes); `keep` restricts the pair history to those entries.
    pub save_history: fn(&World, Option<&[usize]>) -> Vec<u8>,
    /// Restore a history saved by `save_history` of the same law, which must hold (pair, wall) entries.
    pub load_history: LoadHistory,
    /// Number of bonded particle pairs.
    pub count_bonds: fn(&World) -> usize,
    /// Per pair entry ([`PairContacts`]): a real contact that is bonded.
    pub bonded_slots: fn(&World) -> Vec<bool>,
    /// Heap bytes the history holds (allocated capacity), for the memory census.
    pub history_bytes: fn(&World) -> usize,
}

/// Registers law `L` in a [`Sim`].
pub struct ContactLawPlugin<L: ContactLaw> {
    pub params: L::Params,
}

impl<L: ContactLaw> ContactLawPlugin<L> {
    /// A plugin for `L` with the given parameters.
    pub fn new(params: L::Params) -> Self {
        Self { params }
    }
}

impl<L: ContactLaw> SimPlugin for ContactLawPlugin<L> {
    fn build(&self, sim: &mut Sim) {
        sim.world.insert_resource(LawParams::<L>(self.params.clone()));
        sim.world.insert_resource(ContactHistory::<L>::default());
        if !L::READS_ORIENTATION {
            sim.world.get_resource_or_insert_with(crate::dynamics::integrator::OrientationUse::default).read_by_law = false;
        }
        sim.world.insert_resource(ActiveLaw {
            name: L::NAME,
            save_history: save_history::<L>,
            load_history: load_history::<L>,
            count_bonds: count_bonds::<L>,
            bonded_slots: bonded_slots::<L>,
            history_bytes: history_bytes::<L>,
        });
        sim.schedule.add_systems((
            remap_history::<L>.in_set(StepSystems::BroadPhase).after(crate::collision::narrow_phase::remap_pair_contacts),
            align_history::<L>
                .in_set(StepSystems::NarrowPhase)
                .after(crate::collision::narrow_phase::detect_contacts),
            crate::bonds::lifecycle::init_contacts_and_bonds::<L>.in_set(StepSystems::Bonds),
            apply_contact_law::<L>.in_set(StepSystems::Forces),
        ));
    }

    fn name(&self) -> &str {
        L::NAME
    }
}

fn save_history<L: ContactLaw>(world: &World, keep: Option<&[usize]>) -> Vec<u8> {
    let h = world.resource::<ContactHistory<L>>();
    let pair: Vec<L::History> = match keep {
        Some(k) => k.iter().map(|&i| h.pair[i]).collect(),
        None => h.pair.clone(),
    };
    postcard::to_stdvec(&(&pair, &h.wall)).expect("history serialises: plain data")
}

fn load_history<L: ContactLaw>(world: &mut World, bytes: &[u8], lens: (usize, usize)) -> Result<(), String> {
    let (pair, wall): (Vec<L::History>, Vec<L::History>) =
        postcard::from_bytes(bytes).map_err(|e| format!("contact history of law {} does not decode: {e}", L::NAME))?;
    if (pair.len(), wall.len()) != lens {
        return Err(format!(
            "contact history holds {} pair and {} wall entries, the contacts {} and {}",
            pair.len(),
            wall.len(),
            lens.0,
            lens.1
        ));
    }
    let mut h = world.resource_mut::<ContactHistory<L>>();
    h.pair = pair;
    h.wall = wall;
    Ok(())
}

fn history_bytes<L: ContactLaw>(world: &World) -> usize {
    let h = world.resource::<ContactHistory<L>>();
    (h.pair.capacity() + h.wall.capacity()) * std::mem::size_of::<L::History>()
}

fn count_bonds<L: ContactLaw>(world: &World) -> usize {
    let h = world.resource::<ContactHistory<L>>();
    let pc = world.resource::<PairContacts>();
    h.pair.iter().zip(&pc.touch).filter(|(h, t)| t.is_real() && L::is_bonded(h)).count()
}

fn bonded_slots<L: ContactLaw>(world: &World) -> Vec<bool> {
    let h = world.resource::<ContactHistory<L>>();
    let pc = world.resource::<PairContacts>();
    h.pair.iter().zip(&pc.touch).map(|(h, t)| t.is_real() && L::is_bonded(h)).collect()
}

/// A scene-selectable law: builds its plugin from the scene's parameters.
pub type LawFactory = fn(&ron::Value, &Materials) -> Result<Box<dyn SimPlugin>, String>;

fn factory<L: ContactLaw>(value: &ron::Value, materials: &Materials) -> Result<Box<dyn SimPlugin>, String> {
    Ok(Box::new(ContactLawPlugin::<L>::new(L::params_from_scene(value, materials)?)))
}

/// Name → law table (LAMMPS-style run-time registration).
#[derive(Clone)]
pub struct LawRegistry {
    entries: Vec<(&'static str, LawFactory)>,
}

impl Default for LawRegistry {
    /// The laws shipped with grist: `coh_frict` and `linear_dashpot`.
    fn default() -> Self {
        let mut r = Self { entries: Vec::new() };
        // coh_frict picks its history layout from the scene's materials (see `coh_frict`)
        r.register_factory(coh_frict::CohFrict::NAME, coh_frict::plugin_from_scene);
        r.register::<linear_dashpot::LinearDashpot>();
        r
    }
}

impl LawRegistry {
    /// Add (or replace) law `L` under `L::NAME`.
    pub fn register<L: ContactLaw>(&mut self) -> &mut Self {
        self.register_factory(L::NAME, factory::<L>)
    }

    /// Add (or replace) a law under `name` with a factory of its own: for a law whose plugin depends on
    /// the scene beyond its parameters (`coh_frict`'s history layout).
    pub fn register_factory(&mut self, name: &'static str, factory: LawFactory) -> &mut Self {
        self.entries.retain(|(n, _)| *n != name);
        self.entries.push((name, factory));
        self
    }

    /// The factory for `name`.
    pub fn get(&self, name: &str) -> Option<LawFactory> {
        self.entries.iter().find(|(n, _)| *n == name).map(|(_, f)| *f)
    }

    /// All registered names.
    pub fn names(&self) -> Vec<&'static str> {
        self.entries.iter().map(|(n, _)| *n).collect()
    }
}

/// Keep law history aligned with the pair slots after a Verlet rebuild (set `BroadPhase`).
pub fn remap_history<L: ContactLaw>(mut pc: ResMut<PairContacts>, mut hist: ResMut<ContactHistory<L>>) {
    // the moves are done with once the history has followed them (they are a large run's rebuild-time memory)
    // (taken only when set: a mutable access marks the resource changed)
    let reorder = if pc.reorder.is_some() { pc.reorder.take() } else { None };
    let Some(remap) = &pc.remap else { return };
    // entries the history does not cover yet get the default, as on `align_history`
    let covered = remap.iter().map(|&o| o as usize + 1).max().unwrap_or(0);
    if hist.pair.len() < covered {
        hist.pair.resize(covered, L::History::default());
    }
    // the moves that reordered the entries, when the history is as long as the entries were (it is, but
    // for a state restored or resized in between)
    match &reorder {
        Some(reorder) if reorder.len() == hist.pair.len() => reorder.apply(&mut hist.pair, remap.capacity()),
        _ => crate::collision::contacts::gather_in_place(&mut hist.pair, remap, remap.capacity()),
    }
}

/// Keep law history aligned with the contact lists the detection changed (set `NarrowPhase`): appended
/// pair entries and new wall contacts get the default history, which the bond system initialises.
pub fn align_history<L: ContactLaw>(pc: Res<PairContacts>, wc: Res<WallContacts>, mut hist: ResMut<ContactHistory<L>>) {
    if pc.len() > hist.pair.capacity() {
        let more = pc.pair.capacity() - hist.pair.len();
        hist.pair.reserve_exact(more);
    }
    hist.pair.resize(pc.len(), L::History::default());
    let old = std::mem::take(&mut hist.wall);
    hist.wall = wc.remap.iter().map(|&o| if o == NO_SLOT { L::History::default() } else { old[o as usize] }).collect();
}

/// What a law knows about particles i and j (materials, masses, orientations).
#[inline(always)]
pub(crate) fn pair_info<'a>(m: &'a Materials, c: &ParticleCache, i: usize, j: usize) -> PairInfo<'a> {
    let (a, b) = (c.material[i], c.material[j]);
    PairInfo {
        mat1: &m.list[a as usize],
        mat2: &m.list[b as usize],
        mat_ids: (a, b),
        mass1_kg: c.mass[i],
        mass2_kg: c.mass[j],
        ori1: c.ori[i],
        ori2: c.ori[j],
        ang_vel1: c.ang_vel[i],
        ang_vel2: c.ang_vel[j],
        wall: false,
        tan_friction: m.tan_friction(a, b),
    }
}

/// What a law knows about wall part `wall` and particle p.
#[inline(always)]
pub(crate) fn wall_info<'a>(m: &'a Materials, walls: &Walls, c: &ParticleCache, wall: u16, p: usize) -> PairInfo<'a> {
    let w = &walls.list[wall as usize];
    PairInfo {
        mat1: &m.list[w.material as usize],
        mat2: &m.list[c.material[p] as usize],
        mat_ids: (w.material, c.material[p]),
        mass1_kg: f64::INFINITY,
        mass2_kg: c.mass[p],
        ori1: DQuat::IDENTITY,
        ori2: c.ori[p],
        ang_vel1: w.angular_velocity(),
        ang_vel2: c.ang_vel[p],
        wall: true,
        tan_friction: m.tan_friction(w.material, c.material[p]),
    }
}

#[inline(always)]
fn body(c: &ParticleCache, i: usize) -> BodyKinematics {
    BodyKinematics { pos: c.pos[i], vel: c.vel[i], ang_vel: c.ang_vel[i], radius: c.radius[i] }
}

/// This step's normal and overlap of pair entry (i, j) and its previous normal (None on a new contact).
/// A new contact's geometry is the narrow phase's, in `cp`; an existing contact's is computed from the
/// positions, and `cp` (last step's) gives the previous normal ([`PairPoint`]).
#[inline(always)]
pub fn pair_point(c: &ParticleCache, i: usize, j: usize, cp: &PairPoint, touch: Touch) -> (PairPoint, Option<DVec3>) {
    if touch == Touch::New {
        return (*cp, None);
    }
    let (normal, overlap_m) = pair_normal_overlap(c.pos[i], c.pos[j], c.radius[i] + c.radius[j], false)
        .expect("pair_normal_overlap returns the geometry of every pair unless asked to test the distance");
    (PairPoint { normal, overlap_m }, Some(cp.normal))
}

/// Full ScGeom of a particle pair from its normal and overlap and its previous normal (see
/// [`pair_point`] and [`crate::collision::geom`]).
#[inline(always)]
pub fn pair_geom(c: &ParticleCache, i: usize, j: usize, now: &PairPoint, prev: Option<DVec3>, dt: f64) -> ContactGeom {
    sphere_sphere(&body(c, i), &body(c, j), now.normal, now.overlap_m, prev, dt)
}

/// Full ScGeom of a wall contact of particle `p`.
#[inline(always)]
pub fn wall_geom(c: &ParticleCache, walls: &Walls, wall: u16, p: usize, cp: &ContactPoint, touch: Touch, dt: f64) -> ContactGeom {
    let w = &walls.list[wall as usize];
    let prev = if touch == Touch::New { None } else { Some(cp.normal_prev) };
    wall_sphere(&body(c, p), cp.normal, cp.overlap_m, |x| w.velocity_at(x), w.angular_velocity(), prev, dt)
}

/// Largest overlap ratio of a step and where it was: (u_n / min radius, pair slot or wall slot, is_wall).
type Worst = (f64, usize, bool);

fn worse(a: Worst, b: Worst) -> Worst {
    // A total order (ratio, then lower slot) keeps the answer independent of the thread count.
    if a.0 > b.0 || (a.0 == b.0 && (a.2, a.1) < (b.2, b.1)) { a } else { b }
}

/// Contact forces (set `Forces`): evaluate `L` on every real contact, store forces and torques, end
/// the contacts the law erases, and record the worst overlap for the blow-up check.
#[allow(clippy::too_many_arguments)]
pub fn apply_contact_law<L: ContactLaw>(
    params: Res<LawParams<L>>,
    materials: Res<Materials>,
    walls: Res<Walls>,
    cache: Res<ParticleCache>,
    ctl: Res<StepControl>,
    mut pc: ResMut<PairContacts>,
    mut wc: ResMut<WallContacts>,
    mut hist: ResMut<ContactHistory<L>>,
    mut health: ResMut<Health>,
) {
    let p = &params.0;
    let (m, c, dt) = (&*materials, &*cache, ctl.dt_s);
    let hist = &mut *hist;
    let pc = &mut *pc;
    // Blocks of GEOM_BLOCK entries: first the geometry of every existing contact of the block (a short,
    // independent loop whose square roots and divisions overlap), then the law on each. Computing the
    // geometry inside the law's long dependent chain cost ~25 µs a drum step more.
    const GEOM_BLOCK: usize = 16;
    let (hist_pair, hist_wall) = (&mut hist.pair, &mut hist.wall);
    let wc = &mut *wc;
    // The pair pass, then the wall pass, each parallel. (Side by side under `rayon::join`, the other thread
    // stole the wall pass first and the pair pass's tasks only after it: 2-thread Forces 7.7 µs a drum step
    // slower on average, in 12 of 14 runs of an in-process A/B.)
    let (all_pairs, prefetch, window) = (&pc.pair[..], c.prefetch_pays(), c.prefetch_window(pc.sorted_reach));
    let sorted_len = pc.sorted_len.min(pc.len());
    let worst_pair = {
        (
            pc.pair.par_chunks(GEOM_BLOCK),
            pc.touch.par_chunks_mut(GEOM_BLOCK),
            pc.contact.par_chunks_mut(GEOM_BLOCK),
            hist_pair.par_chunks_mut(GEOM_BLOCK),
            pc.out.par_chunks_mut(GEOM_BLOCK),
        )
            .into_par_iter()
            .enumerate()
            // Tasks of 256 entries (~20 on the drum): a worker that wakes late still finds work to take, instead
            // of the caller running both halves (2-thread drum bench 6.41–7.05 M particle-steps/s against
            // 5.45–6.56 M with tasks of 1024). The upper bound too: rayon splits a task only log₂(threads) times
            // unless it is stolen, so without it the caller's last task was a quarter of the pass (~40 µs of a
            // drum step) that the other thread could not share (`sim::with_helpers_awake`).
            .with_min_len(256 / GEOM_BLOCK)
            .with_max_len(256 / GEOM_BLOCK)
            // One running maximum per task, not per block: a new maximum, a branch the predictor misses, is then
            // rare (the answer is the same: `worse` is a total order).
            .fold(|| (f64::NEG_INFINITY, usize::MAX, false), |mut worst, (block, (pairs, touch, cps, hs, outs))| {
                let mut prev = [None; GEOM_BLOCK];
                // On a bed larger than the cache the particles' state comes from memory: ask for it ahead of its
                // use, so that the loads overlap this block's work instead of stalling it. In the sorted entries
                // the grains a window above this block's, the lines later blocks' bodies read (one sequential
                // stream: `ParticleCache::prefetch_window`); elsewhere the next block's partners, and in the
                // entries appended since the rebuild (in no particle order) its bodies 1 as well.
                let end = block * GEOM_BLOCK + pairs.len();
                if let (Some(w), true) = (window, end <= sorted_len) {
                    c.prefetch_grains(grains_ahead(pairs, all_pairs[..sorted_len].get(end), w));
                } else if prefetch {
                    let appended = end >= sorted_len;
                    for pair in all_pairs.get(end..end + GEOM_BLOCK).unwrap_or(&[]) {
                        c.prefetch_partner(pair[1] as usize);
                        if appended {
                            c.prefetch_partner(pair[0] as usize);
                        }
                    }
                }
                for (k, (pair, cp)) in pairs.iter().zip(cps.iter_mut()).enumerate() {
                    if touch[k] != Touch::None {
                        let now;
                        (now, prev[k]) = pair_point(c, pair[0] as usize, pair[1] as usize, cp, touch[k]);
                        *cp = now;
                    }
                }
                for (k, (((pair, touch), cp), (h, out))) in
                    pairs.iter().zip(touch.iter_mut()).zip(cps.iter()).zip(hs.iter_mut().zip(outs.iter_mut())).enumerate()
                {
                    if *touch == Touch::None {
                        continue;
                    }
                    let (i, j) = (pair[0] as usize, pair[1] as usize);
                    let g = pair_geom(c, i, j, cp, prev[k], dt);
                    match L::compute(p, &pair_info(m, c, i, j), &g, h, dt) {
                        LawOutcome::Keep { force2, moment2 } => {
                            *out = SlotForce { force2, torque1: (g.point - c.pos[i]).cross(-force2) - moment2 };
                            worst = worse(worst, (cp.overlap_m / c.radius[i].min(c.radius[j]), block * GEOM_BLOCK + k, false));
                        }
                        LawOutcome::Erase => {
                            *touch = Touch::None;
                            *h = L::History::default();
                            *out = SlotForce::default();
                        }
                    }
                }
                worst
            })
            .reduce(|| (f64::NEG_INFINITY, usize::MAX, false), worse)
    };
    let worst_wall = {
        (&wc.particle, &wc.wall, &mut wc.touch, &wc.contact, hist_wall, &mut wc.force, &mut wc.moment, &mut wc.point)
            .into_par_iter()
            .enumerate()
            // tasks of 32 contacts: the drum has ~180 wall contacts a step, which 256 had left to one thread
            .with_min_len(32)
            .filter_map(|(k, (&part, w, touch, cp, h, f, mom, point))| {
                if *touch == Touch::None {
                    return None;
                }
                let part = part as usize;
                let g = wall_geom(c, &walls, *w, part, cp, *touch, dt);
                match L::compute(p, &wall_info(m, &walls, c, *w, part), &g, h, dt) {
                    LawOutcome::Keep { force2, moment2 } => {
                        *f = force2;
                        *mom = moment2;
                        *point = g.point;
                        Some((cp.overlap_m / c.radius[part], k, true))
                    }
                    LawOutcome::Erase => {
                        *touch = Touch::None;
                        *f = DVec3::ZERO;
                        *mom = DVec3::ZERO;
                        *h = L::History::default();
                        None
                    }
                }
            })
            .reduce(|| (f64::NEG_INFINITY, usize::MAX, true), worse)
    };
    let worst = worse(worst_pair, worst_wall);
    health.note_overlap(worst, &pc.pair, &wc.particle, &wc.wall, c);
    if !worst.0.is_finite() && worst.0 != f64::NEG_INFINITY {
        health.fail("non-finite contact overlap (NaN)".to_string());
    }
}
