//! The drum's static walls from the scene: the U-shaped trough, the cover plate and two end walls.

use glam::DVec3;

use super::shapes::Shape;
use crate::scene::schema::DrumSpec;

/// The drum parts, in the world frame: trough, cover (z = H), end walls x = 0 and x = L.
pub fn drum_shapes(d: &DrumSpec) -> Vec<Shape> {
    vec![
        Shape::Trough { radius_m: d.trough_radius_m },
        Shape::Plane { point: DVec3::new(0.0, 0.0, d.cover_height_m), normal: DVec3::NEG_Z },
        Shape::Plane { point: DVec3::ZERO, normal: DVec3::X },
        Shape::Plane { point: DVec3::new(d.length_m, 0.0, 0.0), normal: DVec3::NEG_X },
    ]
}

/// Volume enclosed by the drum \[m³\]: L·(πR²/2 + 2R·H).
pub fn drum_volume_m3(d: &DrumSpec) -> f64 {
    d.length_m * cross_section_below_m2(d, d.cover_height_m)
}

/// Area of the trough's cross-section below height z above the axis \[m²\] (z measured like the scene's z).
pub fn cross_section_below_m2(d: &DrumSpec, z: f64) -> f64 {
    let r = d.trough_radius_m;
    let z = z.min(d.cover_height_m);
    if z <= -r {
        return 0.0;
    }
    if z <= 0.0 {
        // circular segment of height h = r + z
        let h = r + z;
        r * r * ((r - h) / r).acos() - (r - h) * (2.0 * r * h - h * h).max(0.0).sqrt()
    } else {
        0.5 * std::f64::consts::PI * r * r + 2.0 * r * z
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_drum_volume_is_about_47_dm3() {
        let d = DrumSpec { length_m: 0.756, trough_radius_m: 0.125, cover_height_m: 0.150, material: "steel".into() };
        let v = drum_volume_m3(&d);
        // 0.756 · (π·0.125²/2 + 0.25·0.15) = 0.756 · 0.0620437 = 0.0469050 m³
        assert!((v - 0.046_905).abs() < 1e-6, "{v}");
        // half-full bottom: the half-disc
        let half = cross_section_below_m2(&d, 0.0);
        assert!((half - 0.5 * std::f64::consts::PI * 0.125f64.powi(2)).abs() < 1e-15);
        assert_eq!(cross_section_below_m2(&d, -0.125), 0.0);
    }
}
