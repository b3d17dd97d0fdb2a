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
