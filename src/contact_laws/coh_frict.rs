//! `coh_frict`: Yade's CohFrictMat physics (`Ip2_CohFrictMat_CohFrictMat_CohFrictPhys`) with
//! `Law2_ScGeom6D_CohFrictPhys_CohesionMoment` (PHYSICS.md §1–2), step for step:
//!
//! - stiffness: kn = 2 E1R1 E2R2/(E1R1 + E2R2), ks = 2 E1R1ν1 E2R2ν2/(E1R1ν1 + E2R2ν2) (0 if a ν is 0),
//!   with R = reference radii (a wall's is 2r, PHYSICS.md §3); tanφ = tan(min(φ1, φ2));
//! - bond: adhesions a_n = C_n·min(R1,R2)², a_s = C_s·min(R1,R2)², C = min over the two materials;
//! - normal: Fn = kn(u_n − u_p); if −Fn > a_n: fragile → erase, else plastic (erase when −u_p > unp_max);
//! - shear: Fs ← rotate(Fs) − ks·Δus (zero before the first increment of a fresh contact);
//!   limit a_s + Fn·tanφ (cohesion_disables_friction: a_s alone), clamped ≥ 0; above it a fragile bond
//!   breaks (a_n = a_s = 0, limit max(0, Fn tanφ)) and Fs is scaled to the limit; Fn < 0 → Fn = 0 this step;
//! - moments (material `moment_law`, bonded contacts or `always_use_moment_law`): total form,
//!   M_tw = ktw·twist·n, M_b = kr·bending, kr = R1R2·ks·αr, capped by η·R·|Fn| when η ≥ 0.
//!
//! Walls are non-cohesive materials, so wall contacts never bond (PHYSICS.md §4): such a contact is the
//! same as Yade's `Law2_ScGeom_FrictPhys_CundallStrack` with correct (contact-point) torques.
//!
//! Two history layouts: [`CohFrict`] keeps each bond's reference orientation for the moment law;
//! [`CohFrictNoMoments`], which a scene gets when none of its materials has `moment_law`, does not (40 B per
//! contact instead of 72: the law history is the largest per-contact array of a large run). The moment
//! terms cannot act without `moment_law` on both materials, so the two give the same bits on such a scene.

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use super::{ContactLaw, ContactLawPlugin, LawOutcome, PairInfo};
use crate::collision::ContactGeom;
use crate::materials::Materials;
use crate::sim::SimPlugin;

/// Law-level options (Yade attributes of the Law2 and Ip2 functors). All default to Yade's defaults.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CohFrictParams {
    /// Bonded contacts have shear strength a_s only, no friction term. Default false.
    pub cohesion_disables_friction: bool,
    /// Largest plastic normal displacement of a non-fragile bond before it is erased \[m\]; negative:
    /// unlimited. Default 0 (so non-fragile bonds still break in tension, PHYSICS.md §8).
    pub unp_max_m: f64,
    /// Apply the moment law to unbonded contacts too (`always_use_moment_law`). Default false.
    pub always_use_moment_law: bool,
}

impl Default for CohFrictParams {
    fn default() -> Self {
        Self { cohesion_disables_friction: false, unp_max_m: 0.0, always_use_moment_law: false }
    }
}

/// Where a bond's reference orientation is kept: a [`DQuat`] when the moment law can act, nothing
/// ([`NoMoments`]) when no material has it.
pub trait BondOrientation: Copy + Default + Send + Sync + std::fmt::Debug + PartialEq + Serialize + serde::de::DeserializeOwned + 'static {
    /// Whether the moment terms are evaluated at all.
    const MOMENTS: bool;
    /// Keep `q` (or drop it).
    fn keep(q: DQuat) -> Self;
    /// The kept orientation (identity when none is kept; never read then).
    fn get(&self) -> DQuat;
}

impl BondOrientation for DQuat {
    const MOMENTS: bool = true;
    #[inline(always)]
    fn keep(q: DQuat) -> Self {
        q
    }
    #[inline(always)]
    fn get(&self) -> DQuat {
        *self
    }
}

/// No reference orientation: the history of a scene without the moment law.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NoMoments;

impl BondOrientation for NoMoments {
    const MOMENTS: bool = false;
    #[inline(always)]
    fn keep(_q: DQuat) -> Self {
        NoMoments
    }
    #[inline(always)]
    fn get(&self) -> DQuat {
        DQuat::IDENTITY
    }
}

/// Per-contact state: Yade's CohFrictPhys fields that change during a contact's life; `R` keeps (or not)
/// the bond's reference orientation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(bound = "R: BondOrientation")]
pub struct CohFrictHistoryOf<R: BondOrientation> {
    /// Shear force on body 2 \[N\].
    pub shear_force: DVec3,
    /// Plastic normal displacement u_p \[m\] (non-fragile bonds only).
    pub unp_m: f64,
    /// Bonded and not yet broken (Yade: `!cohesionBroken`).
    pub bonded: bool,
    /// The bond is fragile (breaks in shear) — `fragile1 || fragile2` at bonding.
    pub fragile: bool,
    /// q1_0⁻¹·q2_0 at bonding, so the relative rotation is q1·q_ref·q2⁻¹ (ScGeom6D `initRotations`).
    pub ori_ref: R,
}

/// The history of [`CohFrict`].
pub type CohFrictHistory = CohFrictHistoryOf<DQuat>;

/// The `coh_frict` law; `R` is its history layout ([`BondOrientation`]).
pub struct CohFrictLaw<R>(std::marker::PhantomData<R>);

/// `coh_frict` with the moment law available.
pub type CohFrict = CohFrictLaw<DQuat>;

/// `coh_frict` for scenes without the moment law: the same physics, 32 B less per contact.
pub type CohFrictNoMoments = CohFrictLaw<NoMoments>;

/// The registry's `coh_frict` entry: [`CohFrictNoMoments`] when no material of the scene has `moment_law`
/// (the moment terms need it on both bodies), [`CohFrict`] otherwise.
pub fn plugin_from_scene(value: &ron::Value, materials: &Materials) -> Result<Box<dyn SimPlugin>, String> {
    let params = CohFrict::params_from_scene(value, materials)?;
    Ok(if materials.list.iter().any(|m| m.moment_law) {
        Box::new(ContactLawPlugin::<CohFrict>::new(params))
    } else {
        Box::new(ContactLawPlugin::<CohFrictNoMoments>::new(params))
    })
}

/// Stiffnesses of a contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stiffness {
    pub kn_n_per_m: f64,
    pub ks_n_per_m: f64,
}

/// kn and ks by Yade's harmonic rules from the reference radii.
#[inline(always)]
pub fn stiffness(pair: &PairInfo, g: &ContactGeom) -> Stiffness {
    let (e1, e2) = (pair.mat1.young_modulus_pa * g.ref_radius1_m, pair.mat2.young_modulus_pa * g.ref_radius2_m);
    let kn = 2.0 * e1 * e2 / (e1 + e2);
    let (v1, v2) = (e1 * pair.mat1.stiffness_ratio, e2 * pair.mat2.stiffness_ratio);
    let ks = if pair.mat1.stiffness_ratio == 0.0 || pair.mat2.stiffness_ratio == 0.0 { 0.0 } else { 2.0 * v1 * v2 / (v1 + v2) };
    Stiffness { kn_n_per_m: kn, ks_n_per_m: ks }
}

/// Adhesions (a_n, a_s) \[N\] a bond between these bodies gets.
#[inline]
pub fn adhesions(pair: &PairInfo, g: &ContactGeom) -> (f64, f64) {
    let r = g.ref_radius1_m.min(g.ref_radius2_m);
    (
        pair.mat1.normal_cohesion_pa.min(pair.mat2.normal_cohesion_pa) * r * r,
        pair.mat1.shear_cohesion_pa.min(pair.mat2.shear_cohesion_pa) * r * r,
    )
}

/// Harmonic mean rule of Yade's αr and αtw (0 if either is 0).
fn harmonic(a: f64, b: f64) -> f64 {
    if a == 0.0 || b == 0.0 { 0.0 } else { 2.0 * a * b / (a + b) }
}

/// Twist angle and bending vector of the relative rotation since bonding (ScGeom6D `precomputeRotations`).
fn twist_bending<R: BondOrientation>(pair: &PairInfo, g: &ContactGeom, h: &CohFrictHistoryOf<R>) -> (f64, DVec3) {
    let delta = (pair.ori1 * h.ori_ref.get() * pair.ori2.inverse()).normalize();
    let (axis, mut angle) = delta.to_axis_angle();
    if !angle.is_finite() {
        angle = 0.0;
    }
    // Yade takes the angle in [0, π]: a rotation by θ > π about a is one by 2π − θ about −a.
    let (axis, angle) = if angle > std::f64::consts::PI { (-axis, 2.0 * std::f64::consts::PI - angle) } else { (axis, angle) };
    let rot = axis * angle;
    let twist = rot.dot(g.normal);
    (twist, rot - g.normal * twist)
}

impl<R: BondOrientation> ContactLaw for CohFrictLaw<R> {
    const NAME: &'static str = "coh_frict";
    type Params = CohFrictParams;
    type History = CohFrictHistoryOf<R>;
    /// Only the moment law reads orientations, and only the layout that keeps them can run it.
    const READS_ORIENTATION: bool = R::MOMENTS;

    fn params_from_scene(value: &ron::Value, _materials: &Materials) -> Result<Self::Params, String> {
        value.clone().into_rust::<CohFrictParams>().map_err(|e| format!("coh_frict parameters: {e}"))
    }

    fn init(_params: &Self::Params, pair: &PairInfo, _geom: &ContactGeom) -> Self::History {
        // CohFrictPhys defaults: cohesionBroken = true, adhesions 0, fragile = true; ScGeom6D of a new
        // contact starts its rotations from the current orientations (initRotations).
        CohFrictHistoryOf { shear_force: DVec3::ZERO, unp_m: 0.0, bonded: false, fragile: true, ori_ref: R::keep(pair.ori1.inverse() * pair.ori2) }
    }

    fn bond(_params: &Self::Params, pair: &PairInfo, _geom: &ContactGeom, h: &mut Self::History) {
        if pair.mat1.cohesive && pair.mat2.cohesive {
            h.bonded = true;
            h.fragile = pair.mat1.fragile || pair.mat2.fragile;
            h.ori_ref = R::keep(pair.ori1.inverse() * pair.ori2);
        }
    }

    fn is_bonded(h: &Self::History) -> bool {
        h.bonded
    }

    #[inline(always)]
    fn compute(params: &Self::Params, pair: &PairInfo, g: &ContactGeom, h: &mut Self::History, _dt_s: f64) -> LawOutcome {
        let k = stiffness(pair, g);
        let (adh_n, adh_s) = if h.bonded { adhesions(pair, g) } else { (0.0, 0.0) };
        if g.fresh {
            h.shear_force = DVec3::ZERO;
        }
        // Normal force, signed: compression > 0, tension down to −a_n.
        let mut fn_n = k.kn_n_per_m * (g.overlap_m - h.unp_m);
        if -fn_n > adh_n {
            if h.fragile {
                return LawOutcome::Erase;
            }
            fn_n = -adh_n;
            h.unp_m = g.overlap_m + adh_n / k.kn_n_per_m;
            if params.unp_max_m >= 0.0 && -h.unp_m > params.unp_max_m {
                return LawOutcome::Erase;
            }
        }
        let tan_phi = pair.tan_friction;
        // Shear force, incremental.
        let mut fs = g.rotate(h.shear_force) - g.shear_inc_m * k.ks_n_per_m;
        let mut max_fs = adh_s;
        if !params.cohesion_disables_friction || max_fs == 0.0 {
            max_fs += fn_n * tan_phi;
        }
        max_fs = max_fs.max(0.0);
        let mut normal_applied = fn_n;
        let fs2 = fs.length_squared();
        if fs2 > max_fs * max_fs {
            if h.fragile && h.bonded {
                // The bond breaks (SetBreakingState): adhesions drop to 0 from now on.
                h.bonded = false;
                max_fs = (fn_n * tan_phi).max(0.0);
            }
            fs *= max_fs / fs2.sqrt();
            if fn_n < 0.0 {
                normal_applied = 0.0;
            }
        }
        h.shear_force = fs;
        let force2 = g.normal * normal_applied + fs;
        // Moments (off unless both materials ask for them).
        let mut moment2 = DVec3::ZERO;
        if R::MOMENTS && pair.mat1.moment_law && pair.mat2.moment_law && (h.bonded || params.always_use_moment_law) {
            let (twist, bending) = twist_bending(pair, g, h);
            let kr_base = g.ref_radius1_m * g.ref_radius2_m * k.ks_n_per_m;
            let kr = kr_base * harmonic(pair.mat1.alpha_kr, pair.mat2.alpha_kr);
            let ktw = kr_base * harmonic(pair.mat1.alpha_ktw, pair.mat2.alpha_ktw);
            let mut m_tw = g.normal * (ktw * twist);
            let mut m_b = bending * kr;
            let roll_cap = (pair.mat1.eta_roll * g.ref_radius1_m).min(pair.mat2.eta_roll * g.ref_radius2_m);
            let twist_cap = (pair.mat1.eta_twist * g.ref_radius1_m).min(pair.mat2.eta_twist * g.ref_radius2_m);
            let fn_abs = normal_applied.abs();
            if roll_cap >= 0.0 && m_b.length() > roll_cap * fn_abs {
                m_b *= roll_cap * fn_abs / m_b.length();
            }
            if twist_cap >= 0.0 && m_tw.length() > twist_cap * fn_abs {
                m_tw *= twist_cap * fn_abs / m_tw.length();
            }
            moment2 = m_tw + m_b;
        }
        LawOutcome::Keep { force2, moment2 }
    }
}
