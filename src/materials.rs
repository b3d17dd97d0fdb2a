//! Materials shared by particles and walls, in SI units (angles in radians).

use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

use crate::scene::schema::MaterialSpec;

/// A CohFrictMat-like material (PHYSICS.md §1). Laws use the fields they need and ignore the rest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Material {
    pub name: String,
    pub density_kg_m3: f64,
    pub young_modulus_pa: f64,
    /// ks/kn (Yade's `poisson`).
    pub stiffness_ratio: f64,
    pub friction_angle_rad: f64,
    /// tan(friction angle), kept beside the angle so hot loops do not call `tan`.
    pub tan_friction: f64,
    pub cohesive: bool,
    pub normal_cohesion_pa: f64,
    pub shear_cohesion_pa: f64,
    pub fragile: bool,
    pub moment_law: bool,
    pub alpha_kr: f64,
    pub alpha_ktw: f64,
    pub eta_roll: f64,
    pub eta_twist: f64,
}

impl Material {
    /// Convert a validated scene entry.
    pub fn from_spec(s: &MaterialSpec) -> Self {
        Self {
            name: s.name.clone(),
            density_kg_m3: s.density_kg_m3,
            young_modulus_pa: s.young_modulus_pa,
            stiffness_ratio: s.stiffness_ratio,
            friction_angle_rad: s.friction_angle_deg.to_radians(),
            tan_friction: s.friction_angle_deg.to_radians().tan(),
            cohesive: s.cohesive,
            normal_cohesion_pa: s.normal_cohesion_pa,
            shear_cohesion_pa: s.shear_cohesion_pa,
            fragile: s.fragile,
            moment_law: s.moment_law,
            alpha_kr: s.alpha_kr,
            alpha_ktw: s.alpha_ktw,
            eta_roll: s.eta_roll,
            eta_twist: s.eta_twist,
        }
    }

    /// A plain frictional, non-cohesive material (handy in tests).
    pub fn frictional(name: &str, density_kg_m3: f64, young_modulus_pa: f64, stiffness_ratio: f64, friction_angle_deg: f64) -> Self {
        Self {
            name: name.to_string(),
            density_kg_m3,
            young_modulus_pa,
            stiffness_ratio,
            friction_angle_rad: friction_angle_deg.to_radians(),
            tan_friction: friction_angle_deg.to_radians().tan(),
            cohesive: false,
            normal_cohesion_pa: 0.0,
            shear_cohesion_pa: 0.0,
            fragile: true,
            moment_law: false,
            alpha_kr: 2.0,
            alpha_ktw: 2.0,
            eta_roll: -1.0,
            eta_twist: -1.0,
        }
    }
}

/// All materials of a scene; `MaterialId(k)` indexes `list[k]`.
///
/// Besides the list it holds the contact friction of every material pair, tan φ_ab, by Yade's rule
/// tan(min(φ_a, φ_b)) unless overridden (like Yade's `MatchMaker`). Laws read the pair value through
/// [`crate::contact_laws::PairInfo::tan_friction`], so an effect such as `wall_friction` can set the
/// particle–steel friction without knowing the law.
#[derive(Resource, Clone, Debug, Default)]
pub struct Materials {
    /// The materials; change one with [`Materials::set`] so the pair table follows.
    pub list: Vec<Material>,
    /// tan φ of pair (a, b) at `a * list.len() + b`; symmetric.
    pair_tan_friction: Vec<f64>,
}

impl Materials {
    /// A material table with the default pair friction rule.
    pub fn new(list: Vec<Material>) -> Self {
        let n = list.len();
        let mut pair_tan_friction = vec![0.0; n * n];
        for a in 0..n {
            for b in 0..n {
                pair_tan_friction[a * n + b] = list[a].tan_friction.min(list[b].tan_friction);
            }
        }
        Self { list, pair_tan_friction }
    }

    /// Contact friction coefficient tan φ of materials `a` and `b`.
    #[inline]
    pub fn tan_friction(&self, a: u16, b: u16) -> f64 {
        self.pair_tan_friction[a as usize * self.list.len() + b as usize]
    }

    /// Replace material `k`; its pair friction goes back to the default rule.
    pub fn set(&mut self, k: u16, material: Material) {
        self.list[k as usize] = material;
        *self = Self::new(std::mem::take(&mut self.list));
    }

    /// Override the friction coefficient of pair (a, b) (both orders).
    pub fn set_pair_friction(&mut self, a: u16, b: u16, tan_phi: f64) {
        let n = self.list.len();
        self.pair_tan_friction[a as usize * n + b as usize] = tan_phi;
        self.pair_tan_friction[b as usize * n + a as usize] = tan_phi;
    }

    /// Index of the material called `name`.
    pub fn id(&self, name: &str) -> Option<u16> {
        self.list.iter().position(|m| m.name == name).map(|k| k as u16)
    }
}
