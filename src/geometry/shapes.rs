//! Analytic wall shapes and the one query the narrow phase needs from them: the nearest surface point.
//!
//! Every shape answers [`Shape::nearest`]: the unit normal `n` pointing from the surface toward the
//! sphere centre and the gap (distance from the surface to the centre). A sphere of radius r touches
//! the shape when `gap < r`; the overlap is u_n = r − gap (PHYSICS.md §3, facet branch). [`Shape::gap_m`] is
//! that gap alone, for the tests that compare distances only.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// A wall or agitator surface. Agitator parts are stored in the agitator's body frame and placed in
/// the world by [`Shape::rotated_about_x`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Shape {
    /// An infinite plane through `point`; particles live on the side `normal` points to.
    Plane { point: DVec3, normal: DVec3 },
    /// The drum's U-profile about the x axis: the half-cylinder of `radius_m` for z ≤ 0 and the two
    /// vertical side walls y = ±radius_m for z > 0. Particles live inside. One shape, so a sphere sliding
    /// from the cylinder onto a side wall keeps its contact (the surface is tangent-continuous at z = 0).
    Trough { radius_m: f64 },
    /// A cylinder of `radius_m` about the x axis (the shaft); particles live outside.
    Shaft { radius_m: f64 },
    /// A zero-thickness rectangle, two-sided (Yade facets): centre, unit edge directions and half-widths.
    Plate { center: DVec3, e1: DVec3, half1_m: f64, e2: DVec3, half2_m: f64 },
}

/// Where a sphere centre sits relative to a surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nearest {
    /// Unit normal from the surface toward the sphere centre.
    pub normal: DVec3,
    /// Distance from the surface to the sphere centre \[m\] (≥ 0).
    pub gap_m: f64,
}

impl Shape {
    /// Nearest-surface query for a sphere centre at `x`.
    #[inline]
    pub fn nearest(&self, x: DVec3) -> Nearest {
        self.query::<true>(x)
    }

    /// The gap of [`Self::nearest`] alone, the same bits: for the tests that only compare distances (the
    /// Verlet build's reach lists, the detection's candidate parts, most of which do not touch), which then
    /// skip the normal's divisions.
    #[inline]
    pub fn gap_m(&self, x: DVec3) -> f64 {
        self.query::<false>(x).gap_m
    }

    /// [`Self::nearest`], its normal computed only when `NORMAL` (else zero): one body for both queries.
    #[inline(always)]
    fn query<const NORMAL: bool>(&self, x: DVec3) -> Nearest {
        match *self {
            Shape::Plane { point, normal } => Nearest { normal, gap_m: (x - point).dot(normal) },
            Shape::Trough { radius_m } => {
                if x.z <= 0.0 {
                    let rho = (x.y * x.y + x.z * x.z).sqrt();
                    if rho > 0.0 {
                        let normal = if NORMAL { DVec3::new(0.0, -x.y / rho, -x.z / rho) } else { DVec3::ZERO };
                        Nearest { normal, gap_m: radius_m - rho }
                    } else {
                        // On the axis itself: every direction is as near; pick straight down (the trough bottom).
                        Nearest { normal: DVec3::Z, gap_m: radius_m }
                    }
                } else if x.y >= 0.0 {
                    Nearest { normal: DVec3::NEG_Y, gap_m: radius_m - x.y }
                } else {
                    Nearest { normal: DVec3::Y, gap_m: radius_m + x.y }
                }
            }
            Shape::Shaft { radius_m } => {
                let rho = (x.y * x.y + x.z * x.z).sqrt();
                if rho > 0.0 {
                    let normal = if NORMAL { DVec3::new(0.0, x.y / rho, x.z / rho) } else { DVec3::ZERO };
                    Nearest { normal, gap_m: rho - radius_m }
                } else {
                    Nearest { normal: DVec3::Z, gap_m: -radius_m }
                }
            }
            Shape::Plate { center, e1, half1_m, e2, half2_m } => {
                let d = x - center;
                let s = d.dot(e1).clamp(-half1_m, half1_m);
                let t = d.dot(e2).clamp(-half2_m, half2_m);
                let q = center + e1 * s + e2 * t;
                let v = x - q;
                let gap = v.length();
                if gap > 0.0 {
                    Nearest { normal: if NORMAL { v / gap } else { DVec3::ZERO }, gap_m: gap }
                } else {
                    // Centre exactly on the plate: the face normal (either side is as good).
                    Nearest { normal: e1.cross(e2), gap_m: 0.0 }
                }
            }
        }
    }

    /// The same shape turned by `angle_rad` about the x axis through the origin.
    pub fn rotated_about_x(&self, angle_rad: f64) -> Shape {
        let rot = glam::DQuat::from_rotation_x(angle_rad);
        match *self {
            Shape::Plane { point, normal } => Shape::Plane { point: rot * point, normal: rot * normal },
            Shape::Trough { .. } | Shape::Shaft { .. } => *self,
            Shape::Plate { center, e1, half1_m, e2, half2_m } => {
                Shape::Plate { center: rot * center, e1: rot * e1, half1_m, e2: rot * e2, half2_m }
            }
        }
    }

    /// Axial extent \[x_min, x_max\] and largest distance ρ_max from the x axis, both invariant under rotation
    /// about the axis. Used to skip agitator parts far from a particle. Unbounded shapes give infinities.
    pub fn axial_radial_bounds(&self) -> ([f64; 2], f64) {
        match *self {
            Shape::Plate { center, e1, half1_m, e2, half2_m } => {
                // Extremes of x and of ρ (convex in the plate's coordinates) are at corners.
                let corners =
                    [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)].map(|(a, b)| center + e1 * (a * half1_m) + e2 * (b * half2_m));
                let xmin = corners.iter().map(|c| c.x).fold(f64::INFINITY, f64::min);
                let xmax = corners.iter().map(|c| c.x).fold(f64::NEG_INFINITY, f64::max);
                let rmax = corners.iter().map(|c| (c.y * c.y + c.z * c.z).sqrt()).fold(0.0, f64::max);
                ([xmin, xmax], rmax)
            }
            Shape::Shaft { radius_m } => ([f64::NEG_INFINITY, f64::INFINITY], radius_m),
            _ => ([f64::NEG_INFINITY, f64::INFINITY], f64::INFINITY),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trough_is_continuous_where_cylinder_meets_side_wall() {
        let t = Shape::Trough { radius_m: 0.125 };
        let below = t.nearest(DVec3::new(0.1, 0.12, -1e-12));
        let above = t.nearest(DVec3::new(0.1, 0.12, 1e-12));
        assert!((below.gap_m - above.gap_m).abs() < 1e-12);
        assert!((below.normal - above.normal).length() < 1e-10);
        let bottom = t.nearest(DVec3::new(0.3, 0.0, -0.12));
        assert!((bottom.gap_m - 0.005).abs() < 1e-15);
        assert_eq!(bottom.normal, DVec3::new(0.0, 0.0, 1.0));
    }

    /// `gap_m` is `nearest`'s gap bit for bit, for every shape, on and off its degenerate points.
    #[test]
    fn gap_alone_is_the_nearest_querys_gap_bit_for_bit() {
        let shapes = [
            Shape::Plane { point: DVec3::new(0.0, 0.0, -0.1), normal: DVec3::new(0.0, 0.6, 0.8) },
            Shape::Trough { radius_m: 0.125 },
            Shape::Shaft { radius_m: 0.015 },
            Shape::Plate { center: DVec3::new(0.1, 0.05, 0.0), e1: DVec3::X, half1_m: 0.02, e2: DVec3::new(0.0, 0.6, 0.8), half2_m: 0.01 },
        ];
        let mut seed = 7u64;
        let mut coordinate = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.3
        };
        let mut points: Vec<DVec3> = (0..2000).map(|_| DVec3::new(coordinate(), coordinate(), coordinate())).collect();
        // on the axis, on the plate's centre, and a NaN
        points.extend([DVec3::new(0.2, 0.0, 0.0), DVec3::new(0.1, 0.05, 0.0), DVec3::new(f64::NAN, 0.0, 0.0)]);
        for shape in shapes {
            for &x in &points {
                assert_eq!(shape.gap_m(x).to_bits(), shape.nearest(x).gap_m.to_bits(), "{shape:?} at {x}");
            }
        }
    }

    #[test]
    fn plate_face_edge_and_corner_distances() {
        let p = Shape::Plate { center: DVec3::ZERO, e1: DVec3::X, half1_m: 0.02, e2: DVec3::Z, half2_m: 0.01 };
        // face: straight above the face along y
        let f = p.nearest(DVec3::new(0.01, -0.004, 0.005));
        assert!((f.gap_m - 0.004).abs() < 1e-15 && (f.normal - DVec3::NEG_Y).length() < 1e-15);
        // edge: beyond x = 0.02 in the plane
        let e = p.nearest(DVec3::new(0.023, 0.0, 0.0));
        assert!((e.gap_m - 0.003).abs() < 1e-15 && (e.normal - DVec3::X).length() < 1e-15);
        // corner
        let c = p.nearest(DVec3::new(0.023, 0.004, 0.01));
        assert!((c.gap_m - 0.005).abs() < 1e-15);
    }
}
