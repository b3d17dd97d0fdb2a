//! The agitator's parts in its body frame (angle 0): shaft, and per blade an arm and a tilted blade.
//!
//! Geometry (issue 2): station i at x_i = (i + ½)·L/N; blade j of station i at
//! φ_ij = φ₀ + i·Δφ + j·360°/B. With e_r = (0, cos φ, sin φ), e_t = (0, −sin φ, cos φ):
//! the blade spans e_r over [r_in, r_out] and u = cos α e_x + s_ij sin α e_t over the blade width;
//! the arm spans e_r over [r_shaft, r_in] and e_x over the arm width. s_ij = +1 for even j and −1 for
//! odd j (`Opposed`), or +1 for all (`Same`).

use glam::DVec3;

use super::shapes::Shape;
use super::walls::WallKind;
use crate::scene::schema::{AgitatorSpec, BladeTilt};

/// Parts of the agitator in its body frame, with their kind.
pub fn agitator_shapes(a: &AgitatorSpec, drum_length_m: f64) -> Vec<(WallKind, Shape)> {
    let mut parts = vec![(WallKind::Shaft, Shape::Shaft { radius_m: a.shaft_radius_m })];
    let n = a.stations as usize;
    let b = a.blades_per_station as usize;
    let tilt = a.blade_tilt_deg.to_radians();
    for i in 0..n {
        let x_i = (i as f64 + 0.5) * drum_length_m / n as f64;
        for j in 0..b {
            let phi = (a.first_blade_angle_deg + i as f64 * a.station_angle_step_deg + j as f64 * 360.0 / b as f64).to_radians();
            let e_r = DVec3::new(0.0, phi.cos(), phi.sin());
            let e_t = DVec3::new(0.0, -phi.sin(), phi.cos());
            let s = match a.tilt {
                BladeTilt::Opposed if j % 2 == 1 => -1.0,
                _ => 1.0,
            };
            let u = DVec3::X * tilt.cos() + e_t * (s * tilt.sin());
            let arm_mid = 0.5 * (a.shaft_radius_m + a.blade_inner_radius_m);
            parts.push((
                WallKind::Arm,
                Shape::Plate {
                    center: DVec3::X * x_i + e_r * arm_mid,
                    e1: e_r,
                    half1_m: 0.5 * (a.blade_inner_radius_m - a.shaft_radius_m),
                    e2: DVec3::X,
                    half2_m: 0.5 * a.arm_width_m,
                },
            ));
            let blade_mid = 0.5 * (a.blade_inner_radius_m + a.blade_outer_radius_m);
            parts.push((
                WallKind::Blade,
                Shape::Plate {
                    center: DVec3::X * x_i + e_r * blade_mid,
                    e1: e_r,
                    half1_m: 0.5 * (a.blade_outer_radius_m - a.blade_inner_radius_m),
                    e2: u,
                    half2_m: 0.5 * a.blade_width_m,
                },
            ));
        }
    }
    parts
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::schema::AgitatorSpec;

    fn paper(tilt: BladeTilt) -> AgitatorSpec {
        AgitatorSpec {
            shaft_radius_m: 0.015,
            stations: 11,
            blades_per_station: 2,
            first_blade_angle_deg: 45.0,
            station_angle_step_deg: 90.0,
            blade_inner_radius_m: 0.098,
            blade_outer_radius_m: 0.118,
            blade_width_m: 0.05,
            blade_tilt_deg: 10.0,
            tilt,
            arm_width_m: 0.01,
            material: "steel".into(),
        }
    }

    /// Axial direction a blade pushes a particle it meets while turning at +ω: the face normal oriented
    /// along the blade's motion e_t, projected on x.
    fn axial_push(shape: &Shape) -> f64 {
        let Shape::Plate { center, e1, e2, .. } = *shape else { panic!("blade is a plate") };
        let e_t = DVec3::new(0.0, -center.z, center.y).normalize();
        let n = e1.cross(e2);
        let n = if n.dot(e_t) > 0.0 { n } else { -n };
        n.x
    }

    #[test]
    fn paper_agitator_has_22_blades_at_the_stated_angles_and_radii() {
        let parts = agitator_shapes(&paper(BladeTilt::Opposed), 0.756);
        let blades: Vec<_> = parts.iter().filter(|p| p.0 == WallKind::Blade).map(|p| p.1).collect();
        assert_eq!(blades.len(), 22);
        assert_eq!(parts.iter().filter(|p| p.0 == WallKind::Arm).count(), 22);
        // station 3, blade 0: φ = 45 + 270 = 315°; centre at radius 0.108 m, x = 3.5·0.756/11
        let Shape::Plate { center, half1_m, half2_m, .. } = blades[6] else { unreachable!() };
        let phi = center.z.atan2(center.y).to_degrees();
        assert!((phi - (-45.0)).abs() < 1e-9, "{phi}");
        assert!(((center.y.powi(2) + center.z.powi(2)).sqrt() - 0.108).abs() < 1e-12);
        assert!((center.x - 3.5 * 0.756 / 11.0).abs() < 1e-12);
        assert!((half1_m - 0.01).abs() < 1e-15 && (half2_m - 0.025).abs() < 1e-15);
    }

    #[test]
    fn opposed_tilt_conveys_both_ways_same_tilt_one_way() {
        for (tilt, opposite) in [(BladeTilt::Opposed, true), (BladeTilt::Same, false)] {
            let parts = agitator_shapes(&paper(tilt), 0.756);
            let blades: Vec<_> = parts.iter().filter(|p| p.0 == WallKind::Blade).map(|p| axial_push(&p.1)).collect();
            for station in blades.chunks(2) {
                // |n·x̂| = sin 10° for every blade
                assert!((station[0].abs() - 10f64.to_radians().sin()).abs() < 1e-12);
                assert_eq!(station[0].signum() != station[1].signum(), opposite, "{tilt:?}: {station:?}");
            }
            let net: f64 = blades.iter().sum();
            if opposite { assert!(net.abs() < 1e-12) } else { assert!(net.abs() > 1.0) }
        }
    }
}
