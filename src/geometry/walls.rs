//! Wall entities (drum parts and agitator parts) and the per-step dense list the narrow phase reads.

use bevy_ecs::prelude::*;
use glam::DVec3;

use super::shapes::Shape;

/// What a wall part is; agitator parts carry the torque that gives the mixing power.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum WallKind {
    /// Trough, cover plate or end wall (static).
    Drum,
    /// Shaft, arm or blade (rotates with the agitator).
    Shaft,
    Arm,
    Blade,
}

impl WallKind {
    /// True for parts of the agitator.
    pub fn is_agitator(self) -> bool {
        !matches!(self, WallKind::Drum)
    }
}

/// A wall part entity. Its [`BodyShape`] is in the world frame for drum parts and in the agitator's
/// body frame for agitator parts (which are children of the [`Agitator`] entity).
#[derive(Component, Clone, Copy, Debug)]
pub struct WallPart {
    /// Dense id, the index of this part in [`Walls::list`]; contact history is keyed by it.
    pub id: u16,
    pub kind: WallKind,
}

/// The shape of a wall part (see [`WallPart`] for the frame).
#[derive(Component, Clone, Copy, Debug)]
pub struct BodyShape(pub Shape);

/// The agitator: a kinematic rigid body turning about the x axis through the origin.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct Agitator {
    /// Current angle \[rad\] (0: blades at their scene angles φ).
    pub angle_rad: f64,
    /// Prescribed angular velocity about +x \[rad/s\].
    pub omega_rad_per_s: f64,
}

/// One wall part as the narrow phase sees it this step.
#[derive(Clone, Copy, Debug)]
pub struct WallEntry {
    pub shape: Shape,
    pub material: u16,
    pub kind: WallKind,
    /// Angular velocity of the part about the x axis through the origin \[rad/s\] (0 for drum parts):
    /// the surface velocity at a point c is ω x̂ × c.
    pub omega_rad_per_s: f64,
    /// Axial extent of the part \[m\] (rotation-invariant).
    pub x_range_m: [f64; 2],
    /// Largest distance of the part from the x axis \[m\] (rotation-invariant).
    pub rho_max_m: f64,
    /// Unit normal of a plate's plane at its current angle (zero for other shapes).
    pub face_normal: DVec3,
}

impl WallEntry {
    /// Cheap lower bound of the distance from `x` to the part (≤ the true gap), used to skip the exact
    /// query; `rho` is |(x_y, x_z)|, the caller's distance from the axis.
    #[inline]
    pub fn gap_lower_bound(&self, x: DVec3, rho: f64) -> f64 {
        match self.shape {
            super::Shape::Plate { center, .. } => (x - center).dot(self.face_normal).abs(),
            super::Shape::Plane { point, normal } => (x - point).dot(normal),
            // cylinder part: R − ρ; side walls: R − |y| ≥ R − ρ
            super::Shape::Trough { radius_m } => radius_m - rho,
            super::Shape::Shaft { radius_m } => rho - radius_m,
        }
    }
}

impl WallEntry {
    /// Velocity of the wall surface at world point `c` \[m/s\].
    #[inline]
    pub fn velocity_at(&self, c: DVec3) -> DVec3 {
        if self.omega_rad_per_s == 0.0 { DVec3::ZERO } else { DVec3::new(0.0, -self.omega_rad_per_s * c.z, self.omega_rad_per_s * c.y) }
    }

    /// Angular velocity vector of the part \[rad/s\].
    #[inline]
    pub fn angular_velocity(&self) -> DVec3 {
        DVec3::new(self.omega_rad_per_s, 0.0, 0.0)
    }
}

/// Dense list of wall parts, rebuilt each step by the kinematics system.
#[derive(Resource, Default, Debug, Clone)]
pub struct Walls {
    /// Indexed by [`WallPart::id`].
    pub list: Vec<WallEntry>,
    /// Ids of parts that do not move (drum parts and the shaft, which is symmetric about the axis): every
    /// particle is tested against those of them that were within its reach at the last Verlet build
    /// ([`crate::collision::NeighborList::static_near`]). At most 8.
    pub always: Vec<u16>,
    /// Agitator parts binned along x: `bins[k]` lists the parts whose x range meets bin k.
    pub bins: Vec<Vec<u16>>,
    pub bin_x0_m: f64,
    pub bin_width_m: f64,
    /// The agitator's angle this step \[rad\] (0 without one), set by the kinematics system.
    pub agitator_angle_rad: f64,
    /// Largest distance of an agitator part from the axis \[m\] (0 without one): a turn by Δθ moves no
    /// point of a part by more than this times Δθ.
    pub agitator_reach_m: f64,
}

impl Walls {
    /// Agitator parts whose axial range may meet a sphere centred at axial position `x`.
    #[inline]
    pub fn parts_near_x(&self, x: f64) -> &[u16] {
        if self.bins.is_empty() {
            return &[];
        }
        let k = ((x - self.bin_x0_m) / self.bin_width_m).floor();
        if k < 0.0 || k >= self.bins.len() as f64 {
            return &[];
        }
        &self.bins[k as usize]
    }

    /// Rebuild the axial bins for agitator parts; `reach_m` is the largest particle radius plus margin.
    pub fn rebuild_bins(&mut self, reach_m: f64) {
        self.always.clear();
        self.agitator_reach_m = self.list.iter().filter(|w| w.rho_max_m.is_finite()).map(|w| w.rho_max_m).fold(0.0, f64::max);
        let mut xmin = f64::INFINITY;
        let mut xmax = f64::NEG_INFINITY;
        for (k, w) in self.list.iter().enumerate() {
            if w.x_range_m[0].is_finite() && w.x_range_m[1].is_finite() {
                xmin = xmin.min(w.x_range_m[0] - reach_m);
                xmax = xmax.max(w.x_range_m[1] + reach_m);
            } else {
                self.always.push(k as u16);
            }
        }
        self.bins.clear();
        if !xmin.is_finite() {
            return;
        }
        let width = (2.0 * reach_m).max(1e-6);
        let nbins = (((xmax - xmin) / width).ceil() as usize).max(1);
        self.bin_x0_m = xmin;
        self.bin_width_m = width;
        self.bins = vec![Vec::new(); nbins];
        for (k, w) in self.list.iter().enumerate() {
            if !(w.x_range_m[0].is_finite() && w.x_range_m[1].is_finite()) {
                continue;
            }
            let lo = (((w.x_range_m[0] - reach_m - xmin) / width).floor().max(0.0)) as usize;
            let hi = ((((w.x_range_m[1] + reach_m - xmin) / width).floor()) as usize).min(nbins - 1);
            for b in &mut self.bins[lo..=hi] {
                b.push(k as u16);
            }
        }
    }
}
