//! Contact geometry, following Yade's `ScGeom` (PHYSICS.md §3).
//!
//! Body 1 and body 2: for a particle pair, the lower and the higher particle index; for a wall contact,
//! body 1 is the wall and body 2 the particle (Yade's facet is always id1). `normal` points from 1 to 2.

use glam::DVec3;

/// Geometry of one contact at the current step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactGeom {
    /// Unit normal from body 1 to body 2.
    pub normal: DVec3,
    /// Overlap u_n \[m\], > 0 when the bodies interpenetrate (Yade's `penetrationDepth`).
    pub overlap_m: f64,
    /// Contact point \[m\]: x1 + (r1 − u_n/2)·n for spheres, x_s − (r − u_n/2)·n for walls.
    pub point: DVec3,
    /// Tangential relative displacement of 2 with respect to 1 over this step \[m\] (Yade's `shearInc`).
    pub shear_inc_m: DVec3,
    /// n_old × n: turns history vectors with the contact plane (zero on a new contact).
    pub orth_axis: DVec3,
    /// (dt/2)·(n_old·(ω1+ω2))·n_old: the twist part of that turn (zero on a new contact).
    pub twist_axis: DVec3,
    /// Normal relative velocity (v2 − v1)·n at the contact \[m/s\]; negative while approaching.
    pub normal_velocity_m_s: f64,
    /// Reference radii the laws use for stiffness and adhesion (Yade's refR1/refR2; a wall's is 2·r).
    pub ref_radius1_m: f64,
    pub ref_radius2_m: f64,
    /// True on the step the contact was created (Yade's `isFresh`).
    pub fresh: bool,
}

impl ContactGeom {
    /// Yade's `ScGeom::rotate`: F −= F × orth_axis; F −= F × twist_axis (first order, not re-projected).
    #[inline]
    pub fn rotate(&self, v: DVec3) -> DVec3 {
        let v = v - v.cross(self.orth_axis);
        v - v.cross(self.twist_axis)
    }
}

/// State of body 1 or 2 that the geometry needs.
#[derive(Clone, Copy, Debug)]
pub struct BodyKinematics {
    pub pos: DVec3,
    pub vel: DVec3,
    pub ang_vel: DVec3,
    pub radius: f64,
}

/// The two rotation axes of `precompute`, from the previous normal (None on a new contact).
#[inline(always)]
fn rotation_axes(n_prev: Option<DVec3>, n: DVec3, w_sum: DVec3, dt: f64) -> (DVec3, DVec3) {
    match n_prev {
        Some(n_old) => (n_old.cross(n), n_old * (0.5 * dt * n_old.dot(w_sum))),
        None => (DVec3::ZERO, DVec3::ZERO),
    }
}

/// Sphere–sphere geometry (`Ig2_Sphere_Sphere_ScGeom`, with `avoidGranularRatcheting=True`), from the
/// narrow phase's normal n = (x2 − x1)/|x2 − x1| and overlap u_n = r1 + r2 − |x2 − x1|.
#[inline(always)]
pub fn sphere_sphere(b1: &BodyKinematics, b2: &BodyKinematics, n: DVec3, overlap: f64, n_prev: Option<DVec3>, dt: f64) -> ContactGeom {
    let (r1, r2) = (b1.radius, b2.radius);
    let point = b1.pos + n * (r1 - 0.5 * overlap);
    let (orth_axis, twist_axis) = rotation_axes(n_prev, n, b1.ang_vel + b2.ang_vel, dt);
    // Ratchet-free relative velocity: α(v2 − v1) + ω2 × (−r2 n) − ω1 × (r1 n), α = (r1+r2)/(r1+r2−u_n).
    let alpha = (r1 + r2) / (r1 + r2 - overlap);
    let dv = b2.vel - b1.vel;
    let v12 = dv * alpha + b2.ang_vel.cross(n * -r2) - b1.ang_vel.cross(n * r1);
    let shear_inc_m = (v12 - n * n.dot(v12)) * dt;
    ContactGeom {
        normal: n,
        overlap_m: overlap,
        point,
        shear_inc_m,
        orth_axis,
        twist_axis,
        normal_velocity_m_s: dv.dot(n),
        ref_radius1_m: r1,
        ref_radius2_m: r2,
        fresh: n_prev.is_none(),
    }
}

/// Wall–sphere geometry (`Ig2_Facet_Sphere_ScGeom`): the wall is body 1 with reference radius 2·r.
/// `n` (wall → sphere) and `overlap` = r − gap come from the wall's nearest-point query;
/// `wall_vel_at` gives the wall's surface velocity at a point and `wall_ang_vel` its angular velocity.
#[inline(always)]
pub fn wall_sphere(
    s: &BodyKinematics,
    n: DVec3,
    overlap: f64,
    wall_vel_at: impl Fn(DVec3) -> DVec3,
    wall_ang_vel: DVec3,
    n_prev: Option<DVec3>,
    dt: f64,
) -> ContactGeom {
    let r = s.radius;
    let point = s.pos - n * (r - 0.5 * overlap);
    let (orth_axis, twist_axis) = rotation_axes(n_prev, n, wall_ang_vel + s.ang_vel, dt);
    // Real lever arms (no ratchet factor): (v_s + ω_s × (c − x_s)) − v_wall(c).
    let v_wall = wall_vel_at(point);
    let v12 = (s.vel + s.ang_vel.cross(point - s.pos)) - v_wall;
    let shear_inc_m = (v12 - n * n.dot(v12)) * dt;
    ContactGeom {
        normal: n,
        overlap_m: overlap,
        point,
        shear_inc_m,
        orth_axis,
        twist_axis,
        normal_velocity_m_s: (s.vel - v_wall).dot(n),
        ref_radius1_m: 2.0 * r,
        ref_radius2_m: r,
        fresh: n_prev.is_none(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body(pos: DVec3, vel: DVec3, w: DVec3) -> BodyKinematics {
        BodyKinematics { pos, vel, ang_vel: w, radius: 0.005 }
    }

    /// PHYSICS.md §8 (c4): v·dt = 1e-8 tangential, u_n = 1e-5 → shearInc = 1.001001e-8 (ratchet α).
    #[test]
    #[allow(clippy::excessive_precision)] // Yade's printed value, every digit kept
    fn sphere_sphere_ratchet_factor_matches_yade_c4() {
        let b1 = body(DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
        let b2 = body(DVec3::new(0.01 - 1e-5, 0.0, 0.0), DVec3::new(0.0, 1e-3, 0.0), DVec3::ZERO);
        let d = b2.pos - b1.pos;
        let g = sphere_sphere(&b1, &b2, d / d.length(), 0.01 - d.length(), None, 1e-5);
        assert!((g.overlap_m - 1e-5).abs() < 1e-18);
        // Yade printed shearInc = 1.001001001001001022e-08 (kept as printed, all 19 digits)
        assert!((g.shear_inc_m.y - 1.001001001001001022e-08).abs() < 1e-20, "{}", g.shear_inc_m.y);
        assert!(g.fresh && g.orth_axis == DVec3::ZERO);
        // contact point halfway into the overlap
        assert!((g.point.x - (0.005 - 0.5e-5)).abs() < 1e-18);
    }

    #[test]
    fn rotate_is_yades_first_order_update() {
        let g = ContactGeom { orth_axis: DVec3::new(0.0, 0.0, 1e-3), ..Default::default() };
        let v = g.rotate(DVec3::X);
        // F − F × a = (1,0,0) − (0,−1e-3,0)
        assert_eq!(v, DVec3::new(1.0, 1e-3, 0.0));
    }
}
