//! The scene file schema: plain serde structs, one per RON block.
//!
//! Every physical field carries its unit in its name (`_m`, `_pa`, `_deg`, `_s`, `_rev_per_s`).
//! Degrees and rev/s are converted to radians and rad/s once, in [`crate::scene::load`].
//! Optional blocks have documented defaults; a missing required field is an error that names it.

use serde::{Deserialize, Serialize};

/// A whole scene: geometry, materials, particles, law, and the run protocol.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, rename = "Scene")]
pub struct SceneFile {
    /// Short identifier, used in reports and cache keys.
    pub name: String,
    /// Free text: where the numbers come from.
    #[serde(default)]
    pub description: String,
    /// Seed of the particle generator (ChaCha8). Same seed, same bed.
    pub seed: u64,
    /// Gravity vector. Default: (0, 0, -9.81).
    #[serde(default = "default_gravity")]
    pub gravity_m_s2: [f64; 3],
    /// Named materials, referenced by name from the drum, agitator and particles.
    pub materials: Vec<MaterialSpec>,
    /// The U-shaped trough with its cover and end walls.
    pub drum: DrumSpec,
    /// The shaft with its arms and blades. `None`: no agitator (e.g. a closed box test).
    #[serde(default)]
    pub agitator: Option<AgitatorSpec>,
    /// How many particles, what size, what material, how they are seeded.
    pub particles: ParticleSpec,
    /// Contact law chosen by name, with its own parameters.
    pub contact_law: ContactLawSpec,
    /// Time step policy.
    pub time_step: TimeStepSpec,
    /// Verlet skin and other neighbour-search settings. Default: skin = 0.5 · r_min (Yade's verletDist).
    #[serde(default)]
    pub neighbor: NeighborSpec,
    /// Gravity deposition.
    pub deposition: DepositionSpec,
    /// Cohesion activation after deposition.
    pub cohesion: CohesionSpec,
    /// Mixing at each speed.
    pub mixing: MixingSpec,
    /// Blow-up detection thresholds.
    #[serde(default)]
    pub safety: SafetySpec,
    /// Measurements to compare with (the paper's Table IV for the drum).
    #[serde(default)]
    pub experiment: Option<ExperimentSpec>,
    /// Optional physical effects switched on while mixing (`crate::effects`). Default: none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub effects: Vec<EffectSpec>,
}

/// One effect of the library at a parameter value inside its physical range.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EffectSpec {
    /// Effect name (`rolling_resistance`, `density_scale`, `restitution`, `capillary_cohesion`,
    /// `wall_friction`, `drive_losses`).
    pub name: String,
    /// Its parameter value, in the effect's unit.
    pub value: f64,
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

/// A CohFrictMat-like material (Yade names in brackets).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    pub name: String,
    /// [density]
    pub density_kg_m3: f64,
    /// [young]
    pub young_modulus_pa: f64,
    /// ks/kn [poisson]; not a true Poisson ratio.
    pub stiffness_ratio: f64,
    /// [frictionAngle], in degrees here.
    pub friction_angle_deg: f64,
    /// [isCohesive]. Default: false (walls must never glue particles, PHYSICS.md §4).
    #[serde(default)]
    pub cohesive: bool,
    /// [normalCohesion] C_n: adhesion = C_n · min(R1,R2)². Default 0.
    #[serde(default)]
    pub normal_cohesion_pa: f64,
    /// [shearCohesion] C_s. Default 0.
    #[serde(default)]
    pub shear_cohesion_pa: f64,
    /// [fragile]: a bond breaks when its shear limit is exceeded. Default: true (Yade's default).
    #[serde(default = "yes")]
    pub fragile: bool,
    /// [momentRotationLaw]: bending and twisting moments on bonds. Default: false (Yade's default).
    #[serde(default)]
    pub moment_law: bool,
    /// [alphaKr]: kr = R1 R2 ks αr. Default 2.
    #[serde(default = "two")]
    pub alpha_kr: f64,
    /// [alphaKtw]. Default 2.
    #[serde(default = "two")]
    pub alpha_ktw: f64,
    /// [etaRoll]: bending-moment cap = η R |Fn|; negative means no cap. Default -1.
    #[serde(default = "minus_one")]
    pub eta_roll: f64,
    /// [etaTwist]. Default -1.
    #[serde(default = "minus_one")]
    pub eta_twist: f64,
}

fn yes() -> bool {
    true
}
fn two() -> f64 {
    2.0
}
fn minus_one() -> f64 {
    -1.0
}

/// The trough: half-cylinder below the axis (z ≤ 0), vertical side walls y = ±R up to the cover.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DrumSpec {
    /// Axial length; end walls at x = 0 and x = length.
    pub length_m: f64,
    /// Radius of the half-cylinder and half-width of the trough.
    pub trough_radius_m: f64,
    /// Height of the flat cover plate above the axis (z = cover_height_m).
    pub cover_height_m: f64,
    pub material: String,
}

/// Whether the two blades of a station tilt the same way or opposite ways.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum BladeTilt {
    /// s = +1 for blade 0, −1 for blade 1: the bed does not drift axially (the default).
    Opposed,
    /// s = +1 for every blade: the bed is conveyed toward one end wall.
    Same,
}

/// The agitator: shaft, arms and tilted blades, rotating at +ω about +x.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AgitatorSpec {
    pub shaft_radius_m: f64,
    /// Number of blade stations, at x_i = (i + 0.5)·length/stations.
    pub stations: u32,
    /// Blades per station, spaced 360°/blades_per_station apart.
    pub blades_per_station: u32,
    /// φ of blade 0 at station 0, measured about +x from +y toward +z.
    pub first_blade_angle_deg: f64,
    /// φ increment from one station to the next.
    pub station_angle_step_deg: f64,
    pub blade_inner_radius_m: f64,
    pub blade_outer_radius_m: f64,
    pub blade_width_m: f64,
    pub blade_tilt_deg: f64,
    #[serde(default = "opposed")]
    pub tilt: BladeTilt,
    pub arm_width_m: f64,
    pub material: String,
}

fn opposed() -> BladeTilt {
    BladeTilt::Opposed
}

/// Particle cloud.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ParticleSpec {
    pub count: u32,
    /// Diameters are uniform in [min, max].
    pub diameter_min_m: f64,
    pub diameter_max_m: f64,
    pub material: String,
    /// Lattice spacing of the initial cloud as a multiple of the largest diameter. Default 1.15.
    #[serde(default = "default_spacing")]
    pub lattice_spacing_factor: f64,
}

fn default_spacing() -> f64 {
    1.15
}

/// The contact law, picked by name from the law registry.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ContactLawSpec {
    pub name: String,
    /// Law-specific parameters, read by the law's plugin. Default: empty map.
    #[serde(default = "empty_map")]
    pub params: ron::Value,
}

fn empty_map() -> ron::Value {
    ron::Value::Map(ron::Map::new())
}

/// How dt is chosen.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub enum TimeStepSpec {
    /// dt = safety · Yade's PWaveTimeStep (min over spheres of r / √(E/ρ)).
    Critical { safety: f64 },
    /// A fixed dt. Above the critical step it is an error unless `force` is true.
    Fixed {
        dt_s: f64,
        #[serde(default)]
        force: bool,
    },
}

/// Neighbour search settings.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NeighborSpec {
    /// Verlet skin as a fraction of the smallest radius (Yade's verletDist = -0.5 → 0.5 r_min).
    #[serde(default = "half")]
    pub skin_factor: f64,
}

impl Default for NeighborSpec {
    fn default() -> Self {
        Self { skin_factor: 0.5 }
    }
}

fn half() -> f64 {
    0.5
}

/// Gravity deposition.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DepositionSpec {
    /// Cundall damping λ during deposition (Yade's NewtonIntegrator default 0.2).
    pub damping: f64,
    /// Stop when Yade's unbalancedForce() falls below this.
    pub unbalanced_force_target: f64,
    /// Simulated-time cap on deposition.
    pub max_time_s: f64,
    /// Steps between unbalanced-force evaluations. Default 200.
    #[serde(default = "default_check_every")]
    pub check_every_steps: u32,
}

fn default_check_every() -> u32 {
    200
}

/// Cohesion activation (Yade's setCohesionNow / setCohesionOnNewContacts).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CohesionSpec {
    /// Bond every particle–particle contact once, right after deposition (setCohesionNow).
    pub activate_after_deposition: bool,
    /// From then on, bond every new particle–particle contact (setCohesionOnNewContacts).
    pub bond_new_contacts: bool,
}

/// Mixing at each speed, each from the same deposited, bonded bed.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MixingSpec {
    /// Speeds run by default.
    pub speeds_rev_per_s: Vec<f64>,
    /// All the paper's speeds (for `--paper-protocol`). Default: the same as `speeds_rev_per_s`.
    #[serde(default)]
    pub all_speeds_rev_per_s: Vec<f64>,
    /// Cundall damping while mixing (the paper: 0).
    pub damping: f64,
    /// Revolutions at speed before measuring (discarded transient).
    pub spinup_revs: f64,
    /// Revolutions measured.
    pub measure_revs: f64,
    /// Length of the windows whose means give the power's standard deviation, and the paper-style sample period.
    #[serde(default = "one")]
    pub window_s: f64,
    /// Paper-style filter: samples at or below this are dropped. Default 0 W.
    #[serde(default)]
    pub paper_filter_min_w: f64,
    /// Paper-style filter: samples above this are dropped. Default 100 W.
    #[serde(default = "hundred")]
    pub paper_filter_max_w: f64,
    /// Mixing time of the paper's protocol (`--paper-protocol`). Default 30 s.
    #[serde(default = "thirty")]
    pub paper_protocol_time_s: f64,
}

fn one() -> f64 {
    1.0
}
fn hundred() -> f64 {
    100.0
}
fn thirty() -> f64 {
    30.0
}

/// Blow-up thresholds: a run that crosses one stops with a diagnostic.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SafetySpec {
    /// Largest allowed overlap as a fraction of the smaller radius. Default 0.1.
    #[serde(default = "tenth")]
    pub max_overlap_ratio: f64,
    /// Kinetic energy cap as a multiple of the bed's energy scale M·(g·H + v_tip²/2). Default 50.
    #[serde(default = "fifty")]
    pub max_kinetic_energy_factor: f64,
}

impl Default for SafetySpec {
    fn default() -> Self {
        Self { max_overlap_ratio: 0.1, max_kinetic_energy_factor: 50.0 }
    }
}

fn tenth() -> f64 {
    0.1
}
fn fifty() -> f64 {
    50.0
}

/// Measured values (and, optionally, the paper's own simulated values) per speed.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ExperimentSpec {
    /// Where the numbers come from.
    pub source: String,
    /// The experiment's fill fraction of the drum volume, if stated (the audit compares the bed with it).
    #[serde(default)]
    pub fill_fraction: Option<f64>,
    /// The weighed charge \[kg\], if stated (discover then fits the bed mass too).
    #[serde(default)]
    pub bed_mass_kg: Option<f64>,
    /// Its one-sigma uncertainty \[kg\] (default 2 %).
    #[serde(default)]
    pub bed_mass_std_kg: Option<f64>,
    pub points: Vec<ExperimentPoint>,
    /// The power of the same charge with the grains dried, at some of the `points`' speeds, if measured.
    #[serde(default)]
    pub dry_points: Vec<ConditionPointSpec>,
    /// The shaft power (torque transducer × ω), at some of the `points`' speeds, if measured.
    #[serde(default)]
    pub shaft_points: Vec<ConditionPointSpec>,
}

/// A power measured under another condition (`dry_points`, `shaft_points`) at one of the measured speeds.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ConditionPointSpec {
    pub rev_per_s: f64,
    pub measured_power_w: f64,
    /// One-sigma uncertainty, if known (default 3 % + 0.5 W).
    #[serde(default)]
    pub measured_power_std_w: Option<f64>,
}

/// One measured speed.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ExperimentPoint {
    pub rev_per_s: f64,
    pub measured_power_w: f64,
    /// One-sigma uncertainty of the measurement, if known.
    #[serde(default)]
    pub measured_power_std_w: Option<f64>,
    /// The paper's simulated value at this speed, if it gives one.
    #[serde(default)]
    pub paper_simulated_power_w: Option<f64>,
}
