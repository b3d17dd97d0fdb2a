//! Force reduction and Yade's leapfrog (NewtonIntegrator, PHYSICS.md §5).
//!
//! For each particle, in parallel, with a fixed summation order (its pair entries by partner, from
//! [`crate::collision::PairIncidence`], then its wall contacts in list order), so the result does not
//! depend on the thread count:
//! - F = Σ contact forces, T = Σ (c − x) × f + moments;
//! - dynamic particles: a = F/m + g, α = T/I; with Cundall damping λ each component is scaled by
//!   1 − λ·sign(a_i·(v_i + a_i·dt/2)); v += a·dt, ω += α·dt;
//! - all particles: x += v·dt; q ← Quat(|ω|dt, ω/|ω|)·q, normalised (exact spherical rotation), unless no
//!   system of the scene reads orientations ([`OrientationUse`]);
//! - and, while the new positions are at hand, each block's displacements since the last Verlet build (the
//!   two largest |x − x_build|² and the fast grains, [`MovedSinceBuild`]), for the next step's rebuild check.

use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemChangeTick;
use glam::{DQuat, DVec3};
use rayon::prelude::*;

use crate::collision::neighbor_list::{MOVED_BLOCK, MovedBlock, MovedSinceBuild};
use crate::collision::{BODY1, NeighborList, PairContacts, WallContacts};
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
    let h2 = 0.25 * w2 * dt * dt;
    let (sin_over_w, c) = if h2 < SERIES_LIMIT { rotation_series(h2, dt) } else { rotation_exact(w2, dt) };
    let a = w * sin_over_w;
    DQuat::from_xyzw(a.x, a.y, a.z, c)
}

/// Whether the leapfrog turns the particles' orientations q.
///
/// Yade turns every body every step. In grist only the moment law reads an orientation (`coh_frict` with
/// `moment_law` on a material), so a scene whose contact law declares it reads none
/// ([`crate::contact_laws::ContactLaw::READS_ORIENTATION`]) leaves every q at its spawned value: positions,
/// velocities and forces are the same bits, without the quaternion work (~60 µs of a ~720 µs drum step on
/// 1 thread, more in a slow stretch of the host: BENCHMARKS.md). A plugin that reads orientations calls
/// [`crate::Sim::require_orientation`], which no law undoes, whatever the order the plugins were added in.
#[derive(Resource, Clone, Copy, Debug, PartialEq, Eq)]
pub struct OrientationUse {
    /// The contact law reads orientations (its `READS_ORIENTATION`; cleared by its plugin).
    pub read_by_law: bool,
    /// A plugin reads orientations ([`crate::Sim::require_orientation`]).
    pub required: bool,
}

impl Default for OrientationUse {
    /// Yade's behaviour: every particle is turned.
    fn default() -> Self {
        Self { read_by_law: true, required: false }
    }
}

impl OrientationUse {
    /// Whether the leapfrog turns q: when the law or a plugin reads it.
    pub fn integrate(&self) -> bool {
        self.read_by_law || self.required
    }
}

/// Particles per parallel task of the leapfrog (each task also summarises its displacements for the
/// rebuild check, [`MovedBlock`]).
const BLOCK: usize = MOVED_BLOCK;
/// Particles advanced side by side in [`advance_lanes`].
const LANES: usize = 4;

/// Up to [`LANES`] particles' state, advanced in place.
struct State<'a> {
    x: &'a mut [DVec3],
    v: &'a mut [DVec3],
    w: &'a mut [DVec3],
    q: &'a mut [DQuat],
}

/// The same particles' reduced loads and constants.
struct Load<'a> {
    f: &'a [DVec3],
    t: &'a [DVec3],
    m: &'a [f64],
    inertia: &'a [f64],
    kinematic: &'a [bool],
}

/// Component-wise Cundall damping of a lane (`cundall_damp` on one coordinate, same operations).
#[inline(always)]
fn damp(acc: f64, vel: f64, dt: f64, lambda: f64) -> f64 {
    acc * (1.0 - lambda * sign(acc * (vel + 0.5 * dt * acc)))
}

/// The leapfrog step of up to [`LANES`] particles, written lane by lane in structure-of-arrays form so the
/// independent particles' long dependency chains (division, rotation series, quaternion product, square root
/// of the norm) interleave and vectorise instead of running one after another. Every lane performs exactly
/// the operations of the one-particle formulas (`cundall_damp`, `step_rotation`, glam's quaternion product
/// and `normalize`), so the results are bit for bit those of a particle-by-particle loop. With `TURN` false
/// the orientations are left as they are ([`OrientationUse`]); x, v and ω are the same bits either way.
/// Returns the first lane whose new state is not finite.
#[inline(always)]
fn advance_lanes<const TURN: bool>(s: State, ld: Load, dt: f64, g: DVec3, lambda: f64) -> Option<usize> {
    const L: usize = LANES;
    let n = s.x.len();
    // Load, padding unused lanes with a benign resting particle (never written back).
    let mut v = [[0.0; L]; 3];
    let mut w = [[0.0; L]; 3];
    let mut q = [[0.0; L]; 4];
    q[3] = [1.0; L];
    let mut f = [[0.0; L]; 3];
    let mut t = [[0.0; L]; 3];
    let (mut m, mut inertia) = ([1.0; L], [1.0; L]);
    let mut dynamic = [false; L];
    for l in 0..n {
        let (vl, wl, ql) = (s.v[l].to_array(), s.w[l].to_array(), s.q[l].to_array());
        let (fl, tl) = (ld.f[l].to_array(), ld.t[l].to_array());
        for d in 0..3 {
            v[d][l] = vl[d];
            w[d][l] = wl[d];
            f[d][l] = fl[d];
            t[d][l] = tl[d];
        }
        for d in 0..4 {
            q[d][l] = ql[d];
        }
        (m[l], inertia[l]) = (ld.m[l], ld.inertia[l]);
        dynamic[l] = !ld.kinematic[l];
    }
    // a = F/m + g, α = T/I in lane loops of their own: the six divisions of a particle go four particles to an
    // instruction (done in the load loop above, particle by particle, they went one at a time: Integrate ~20 µs
    // a drum step slower on 1 thread). Each lane does glam's `f / m + g` and `t / I`: the same bits.
    let g = g.to_array();
    let mut acc = [[0.0; L]; 3];
    let mut alpha = [[0.0; L]; 3];
    for d in 0..3 {
        for l in 0..L {
            acc[d][l] = f[d][l] / m[l] + g[d];
            alpha[d][l] = t[d][l] / inertia[l];
        }
    }
    // Velocities: a and α damped, v += a·dt, ω += α·dt.
    if lambda != 0.0 {
        for d in 0..3 {
            for l in 0..L {
                acc[d][l] = damp(acc[d][l], v[d][l], dt, lambda);
                alpha[d][l] = damp(alpha[d][l], w[d][l], dt, lambda);
            }
        }
    }
    for d in 0..3 {
        for l in 0..L {
            if dynamic[l] {
                v[d][l] += acc[d][l] * dt;
                w[d][l] += alpha[d][l] * dt;
            }
        }
    }
    // Orientation: q ← normalize(step_rotation(ω) · q) where |ω| > 0.
    let mut w2 = [0.0; L];
    let mut qn = [[0.0; L]; 4];
    if TURN {
        turn_lanes(&w, &q, dt, n, &mut w2, &mut qn);
    }
    // Store; positions x += v·dt. The finiteness test reads the new position from its register: read back
    // from memory, the 16-byte load straddled the two stores that wrote it (8 and 16 bytes), which the CPU
    // cannot forward, and the leapfrog stalled on it once a particle (Integrate −5 µs a drum step on 1 thread
    // on the AMD EPYC host without the stall: BENCHMARKS.md, 2026-12-24).
    let mut bad = None;
    for l in 0..n {
        let vl = DVec3::new(v[0][l], v[1][l], v[2][l]);
        let wl = DVec3::new(w[0][l], w[1][l], w[2][l]);
        let xl = s.x[l] + vl * dt;
        s.x[l] = xl;
        s.v[l] = vl;
        s.w[l] = wl;
        if TURN && w2[l] > 0.0 {
            s.q[l] = DQuat::from_xyzw(qn[0][l], qn[1][l], qn[2][l], qn[3][l]);
        }
        if bad.is_none() && !(xl.is_finite() && vl.is_finite() && wl.is_finite()) {
            bad = Some(l);
        }
    }
    bad
}

/// [`advance_lanes`], turning the orientations or not as `turn` says (each form compiled on its own).
#[inline(always)]
fn advance_lanes_turning(turn: bool, s: State, ld: Load, dt: f64, g: DVec3, lambda: f64) -> Option<usize> {
    if turn { advance_lanes::<true>(s, ld, dt, g, lambda) } else { advance_lanes::<false>(s, ld, dt, g, lambda) }
}

/// The orientation part of [`advance_lanes`] for its first `n` lanes: w2 = |ω|² and the turned, normalised
/// quaternions qn.
#[inline(always)]
fn turn_lanes(w: &[[f64; LANES]; 3], q: &[[f64; LANES]; 4], dt: f64, n: usize, w2: &mut [f64; LANES], qn: &mut [[f64; LANES]; 4]) {
    const L: usize = LANES;
    let mut h2 = [0.0; L];
    let mut sin_over_w = [0.0; L];
    let mut cos_h = [0.0; L];
    for l in 0..L {
        w2[l] = w[0][l] * w[0][l] + w[1][l] * w[1][l] + w[2][l] * w[2][l];
        h2[l] = 0.25 * w2[l] * dt * dt;
        let (so, c) = rotation_series(h2[l], dt);
        sin_over_w[l] = so;
        cos_h[l] = c;
    }
    for l in 0..n {
        if h2[l] >= SERIES_LIMIT {
            (sin_over_w[l], cos_h[l]) = rotation_exact(w2[l], dt);
        }
    }
    for l in 0..L {
        let (x0, y0, z0, w0) = (w[0][l] * sin_over_w[l], w[1][l] * sin_over_w[l], w[2][l] * sin_over_w[l], cos_h[l]);
        let (x1, y1, z1, w1) = (q[0][l], q[1][l], q[2][l], q[3][l]);
        let p = [
            w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1,
            w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1,
            w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1,
            w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1,
        ];
        let recip = 1.0 / (p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3]).sqrt();
        for d in 0..4 {
            qn[d][l] = p[d] * recip;
        }
    }
}

/// Below this h² = (|ω|dt/2)² the rotation's half-angle sine and cosine come from their series.
const SERIES_LIMIT: f64 = 1e-4;

/// sin(h)/|ω| and cos h from `sin_cos`, for angles beyond the series (see [`step_rotation`]).
#[inline]
fn rotation_exact(w2: f64, dt: f64) -> (f64, f64) {
    let wn = w2.sqrt();
    let (s, c) = (0.5 * wn * dt).sin_cos();
    (s / wn, c)
}

/// sin(h)/|ω| and cos h from their Taylor series in h² (see [`step_rotation`]).
#[inline(always)]
fn rotation_series(h2: f64, dt: f64) -> (f64, f64) {
    // Multiplications by rounded reciprocals (no divisions in the hot loop): still exact to round-off.
    const S3: f64 = 1.0 / 6.0;
    const S5: f64 = 1.0 / 20.0;
    const S7: f64 = 1.0 / 42.0;
    const C2: f64 = 0.5;
    const C4: f64 = 1.0 / 12.0;
    const C6: f64 = 1.0 / 30.0;
    const C8: f64 = 1.0 / 56.0;
    (0.5 * dt * (1.0 - h2 * S3 * (1.0 - h2 * S5 * (1.0 - h2 * S7))), 1.0 - h2 * C2 * (1.0 - h2 * C4 * (1.0 - h2 * C6 * (1.0 - h2 * C8))))
}

/// Sum the contact forces onto particles and advance them one step (set `Integrate`).
#[allow(clippy::too_many_arguments)]
pub fn integrate_leapfrog(
    mut cache: ResMut<ParticleCache>,
    ctl: Res<StepControl>,
    mut pc: ResMut<PairContacts>,
    wc: Res<WallContacts>,
    list: Res<NeighborList>,
    mut moved: ResMut<MovedSinceBuild>,
    ticks: SystemChangeTick,
    mut health: ResMut<Health>,
    orientation: Res<OrientationUse>,
) {
    let (dt, g, lambda) = (ctl.dt_s, ctl.gravity_m_s2, ctl.damping);
    let turn = orientation.integrate();
    let c = &mut *cache;
    let wc = &*wc;
    // 1. Reduction: positions are read for lever arms, so every particle is summed before any moves.
    pc.update_incidence(c.len());
    let pos = &c.pos;
    let pc = &*pc;
    (&mut c.force, &mut c.torque).into_par_iter().enumerate().with_min_len(256).for_each(|(p, (f_out, t_out))| {
        let mut f = DVec3::ZERO;
        let mut t = DVec3::ZERO;
        let xp = pos[p];
        // Entries without a contact hold zeros (see `PairContacts::out`) and are added as such. Partners
        // in ascending order: those below p (p is body 2), then above. Without a branch on the side (it was
        // mispredicted at every particle's change from body 2 to body 1): s = +1 where p is body 2, −1 where
        // it is body 1, and the lever arm (x1 − x2) × f2 of t2 = (x1 − x2) × f2 − t1 computed for both, with
        // x1 = x_p where p is body 1, so zero. The same bits as the two branches for finite forces: f + s·f2
        // and t − s·t1 are f ∓ f2 and t ± t1 exactly, and adding a zero lever arm changes nothing (a sum that
        // starts at +0 is never −0). (An infinite force gives NaN instead of ±inf here; the state is reported
        // non-finite either way.) In-process A/B on the drum: Integrate −6 to −9 µs a step on 1 thread.
        for &item in pc.incidence.of(p) {
            let e = (item & !BODY1) as usize;
            let o = &pc.out[e];
            let s = 1.0 - 2.0 * (item >> BODY1.trailing_zeros()) as f64; // +1 body 2, −1 body 1: arithmetic, not a branch
            let x1 = pos[pc.pair[e][0] as usize];
            f += o.force2 * s;
            t += (x1 - xp).cross(o.force2) - o.torque1 * s;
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
    // 2. Leapfrog, in place, in blocks of particles (see `advance_lanes`), each block then summarising its
    //    particles' displacements since the Verlet build (when the build has these particles).
    let at_build: &[DVec3] = if list.pos_at_build.len() == c.len() { &list.pos_at_build } else { &[] };
    let fast_sq = list.fast_sq();
    let moved = &mut *moved;
    moved.blocks.resize(c.len().div_ceil(BLOCK), MovedBlock::default());
    let bad = (
        c.pos.par_chunks_mut(BLOCK),
        c.vel.par_chunks_mut(BLOCK),
        c.ang_vel.par_chunks_mut(BLOCK),
        c.ori.par_chunks_mut(BLOCK),
        c.force.par_chunks(BLOCK),
        c.torque.par_chunks(BLOCK),
        c.mass.par_chunks(BLOCK),
        c.inertia.par_chunks(BLOCK),
        c.kinematic.par_chunks(BLOCK),
        moved.blocks.par_iter_mut(),
    )
        .into_par_iter()
        .enumerate()
        .filter_map(|(b, (x, v, w, q, f, t, m, i, k, summary))| {
            let mut bad = None;
            for l in (0..x.len()).step_by(LANES) {
                let e = (l + LANES).min(x.len());
                let state = State { x: &mut x[l..e], v: &mut v[l..e], w: &mut w[l..e], q: &mut q[l..e] };
                let load = Load { f: &f[l..e], t: &t[l..e], m: &m[l..e], inertia: &i[l..e], kinematic: &k[l..e] };
                if let (None, Some(p)) = (bad, advance_lanes_turning(turn, state, load, dt, g, lambda)) {
                    bad = Some(b * BLOCK + l + p);
                }
            }
            let built = at_build.get(b * BLOCK..b * BLOCK + x.len()).unwrap_or(&[]);
            *summary = MovedBlock::of(x, built, b * BLOCK, fast_sq);
            bad
        })
        .min();
    moved.valid_for = (!at_build.is_empty()).then(|| (ticks.this_run(), list.builds));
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

    /// The one-particle leapfrog the lanes must reproduce bit for bit.
    #[allow(clippy::too_many_arguments)] // the state and the step's constants, spelled out as the formulas use them
    fn advance_one(
        x: &mut DVec3,
        v: &mut DVec3,
        w: &mut DVec3,
        q: &mut DQuat,
        (f, t, m, i, kin): (DVec3, DVec3, f64, f64, bool),
        dt: f64,
        g: DVec3,
        lambda: f64,
    ) {
        if !kin {
            let a = cundall_damp(f / m + g, *v, dt, lambda);
            *v += a * dt;
            let alpha = cundall_damp(t / i, *w, dt, lambda);
            *w += alpha * dt;
        }
        *x += *v * dt;
        let w2 = w.length_squared();
        if w2 > 0.0 {
            *q = (step_rotation(*w, w2, dt) * *q).normalize();
        }
    }

    #[test]
    fn lanes_reproduce_the_one_particle_leapfrog_bit_for_bit() {
        let mut s = 99u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let n = 11; // two full blocks of lanes and a partial one
        let v3 = |r: &mut dyn FnMut() -> f64, k: f64| DVec3::new(r() * k, r() * k, r() * k);
        let mut x: Vec<DVec3> = (0..n).map(|_| v3(&mut rnd, 1.0)).collect();
        let mut v: Vec<DVec3> = (0..n).map(|_| v3(&mut rnd, 2.0)).collect();
        let mut w: Vec<DVec3> = (0..n).map(|_| v3(&mut rnd, 300.0)).collect();
        w[2] = DVec3::ZERO; // kinematic without spin: q must stay as it is
        w[5] = DVec3::new(0.0, 3.0e3, 0.0); // beyond the series: sin_cos
        let mut q: Vec<DQuat> = (0..n).map(|_| DQuat::from_xyzw(rnd(), rnd(), rnd(), rnd()).normalize()).collect();
        let f: Vec<DVec3> = (0..n).map(|_| v3(&mut rnd, 1e-2)).collect();
        let t: Vec<DVec3> = (0..n).map(|_| v3(&mut rnd, 1e-6)).collect();
        let m: Vec<f64> = (0..n).map(|_| 1e-4 * (1.5 + rnd())).collect();
        let inertia: Vec<f64> = m.iter().map(|m| 0.4 * m * 1e-6).collect();
        let kin: Vec<bool> = (0..n).map(|k| k % 4 == 2).collect();
        let (dt, g) = (3.58e-5, DVec3::new(0.0, 0.0, -9.81));
        for lambda in [0.0, 0.2] {
            let (mut x1, mut v1, mut w1, mut q1) = (x.clone(), v.clone(), w.clone(), q.clone());
            for k in 0..n {
                advance_one(&mut x1[k], &mut v1[k], &mut w1[k], &mut q1[k], (f[k], t[k], m[k], inertia[k], kin[k]), dt, g, lambda);
            }
            // The lanes over every particle, turning the orientations or not (`OrientationUse`).
            let run_lanes = |turn: bool| {
                let (mut x2, mut v2, mut w2, mut q2) = (x.clone(), v.clone(), w.clone(), q.clone());
                for l in (0..n).step_by(LANES) {
                    let e = (l + LANES).min(n);
                    let state = State { x: &mut x2[l..e], v: &mut v2[l..e], w: &mut w2[l..e], q: &mut q2[l..e] };
                    let load = Load { f: &f[l..e], t: &t[l..e], m: &m[l..e], inertia: &inertia[l..e], kinematic: &kin[l..e] };
                    assert_eq!(advance_lanes_turning(turn, state, load, dt, g, lambda), None);
                }
                (x2, v2, w2, q2)
            };
            assert_eq!((x1.clone(), v1.clone(), w1.clone(), q1.clone()), run_lanes(true), "lambda {lambda}");
            assert_eq!(q1[2], q[2], "a particle without spin keeps its orientation");
            // Without turning: the same x, v, ω bits, every q as it was.
            assert_eq!((x1, v1, w1, q.clone()), run_lanes(false), "lambda {lambda}, orientations not turned");
        }
        // A non-finite state is reported with its lane.
        x[6].x = f64::NAN;
        let state = State { x: &mut x[4..8], v: &mut v[4..8], w: &mut w[4..8], q: &mut q[4..8] };
        let load = Load { f: &f[4..8], t: &t[4..8], m: &m[4..8], inertia: &inertia[4..8], kinematic: &kin[4..8] };
        assert_eq!(advance_lanes::<true>(state, load, dt, g, 0.0), Some(2));
        let state = State { x: &mut x[4..8], v: &mut v[4..8], w: &mut w[4..8], q: &mut q[4..8] };
        let load = Load { f: &f[4..8], t: &t[4..8], m: &m[4..8], inertia: &inertia[4..8], kinematic: &kin[4..8] };
        assert_eq!(advance_lanes::<false>(state, load, dt, g, 0.0), Some(2));
    }

    /// The law can stop the orientation update only while no plugin requires it, whatever the order in which
    /// the two were added; the core keeps what was decided before it.
    #[test]
    fn orientation_use_follows_the_law_unless_a_plugin_requires_it() {
        use crate::contact_laws::ContactLawPlugin;
        use crate::contact_laws::coh_frict::{CohFrict, CohFrictNoMoments, CohFrictParams};
        let integrates = |sim: &crate::Sim| sim.world.resource::<OrientationUse>().integrate();
        let lean = ContactLawPlugin::<CohFrictNoMoments>::new(CohFrictParams::default());
        let full = ContactLawPlugin::<CohFrict>::new(CohFrictParams::default());
        let mut sim = crate::Sim::new();
        sim.add_plugin(&lean);
        assert!(!integrates(&sim), "a law that reads no orientation stops the update");
        let config = crate::core::CoreConfig {
            dt_s: 1e-5,
            gravity_m_s2: DVec3::ZERO,
            skin_factor: 0.5,
            max_overlap_ratio: 0.1,
            materials: vec![crate::materials::Material::frictional("grain", 2092.0, 20e6, 0.3, 40.3)],
        };
        sim.add_plugin(&crate::core::CorePlugin(config.clone()));
        assert!(!integrates(&sim), "the core, added after the law, keeps the law's choice");
        sim.require_orientation();
        assert!(integrates(&sim), "a plugin that reads orientations turns it back on");
        let mut sim = crate::Sim::new();
        sim.require_orientation();
        sim.add_plugin(&lean);
        assert!(integrates(&sim), "and a law added after it cannot turn it off");
        let mut sim = crate::Sim::with_core(config);
        assert!(integrates(&sim), "Yade's default: every particle turned");
        sim.add_plugin(&full);
        assert!(integrates(&sim), "the moment law's layout reads orientations");
    }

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
