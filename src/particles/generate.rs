//! The seeded initial cloud: a loose, non-overlapping, jittered lattice filling the drum from the bottom.
//!
//! Sites are spaced `lattice_spacing_factor · d_max` apart; a site is kept if a sphere of the largest
//! radius, displaced by the largest jitter, clears every wall and agitator part (at angle 0). The lowest
//! `count` sites are used, then ordered along the drum axis so that particles close in space are close
//! in memory. Radii are uniform in diameter; the ChaCha8 stream is consumed in a fixed order
//! (all radii, then all jitters), so the same seed gives the same cloud on every machine.

use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::geometry::Shape;

/// One generated sphere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Seeded {
    pub pos: DVec3,
    pub radius_m: f64,
}

/// Inputs of the generator.
#[derive(Clone, Debug)]
pub struct CloudSpec<'a> {
    pub count: usize,
    pub diameter_min_m: f64,
    pub diameter_max_m: f64,
    pub spacing_factor: f64,
    pub seed: u64,
    /// Axial extent of the drum \[m\] and its half-width and cover height.
    pub length_m: f64,
    pub half_width_m: f64,
    pub cover_height_m: f64,
    /// Every wall and agitator part, world frame.
    pub obstacles: &'a [Shape],
}

/// The most lattice sites the generator scans (a few seconds of work): 2·10⁸.
pub const MAX_LATTICE_SITES: f64 = 2e8;

/// The number of lattice sites of the drum's bounding box at the spacing of `spec`
/// (what [`generate_cloud`] may have to scan).
pub fn lattice_sites(length_m: f64, half_width_m: f64, cover_height_m: f64, diameter_max_m: f64, spacing_factor: f64) -> f64 {
    let s = spacing_factor * diameter_max_m;
    (length_m / s).max(0.0) * (2.0 * half_width_m / s).max(0.0) * ((cover_height_m + half_width_m) / s).max(0.0)
}

/// Generate the cloud, or say how many sites were available.
pub fn generate_cloud(spec: &CloudSpec) -> Result<Vec<Seeded>, String> {
    let r_max = 0.5 * spec.diameter_max_m;
    let s = spec.spacing_factor * spec.diameter_max_m;
    let jitter = 0.5 * (s - spec.diameter_max_m) * 0.999;
    let clearance = r_max + jitter * 3f64.sqrt();
    // Sites are generated bottom-up and the lowest `count` are kept, so the scan stops as soon as it has
    // them: its cost follows the particle count, not the drum volume over d³ (a tiny diameter in a large
    // drum would otherwise enumerate ~10¹⁵ sites).
    let mut sites = Vec::with_capacity(spec.count);
    let nx = ((spec.length_m - 2.0 * clearance) / s).floor() as i64 + 1;
    let ny = ((2.0 * (spec.half_width_m - clearance)) / s).floor() as i64 + 1;
    let nz = ((spec.cover_height_m + spec.half_width_m - 2.0 * clearance) / s).floor() as i64 + 1;
    // the same bound scene validation applies, so a validated scene never fails here
    let total = lattice_sites(spec.length_m, spec.half_width_m, spec.cover_height_m, spec.diameter_max_m, spec.spacing_factor);
    if total.is_nan() || total > MAX_LATTICE_SITES {
        return Err(format!(
            "the generation lattice would have {total:.3e} sites (drum box / (lattice_spacing_factor · d_max)³), more than \
             {MAX_LATTICE_SITES:.0e}: the particles are too small for this drum"
        ));
    }
    'scan: for k in 0..nz.max(0) {
        let z = -spec.half_width_m + clearance + k as f64 * s;
        for j in 0..ny.max(0) {
            let y = -spec.half_width_m + clearance + j as f64 * s;
            for i in 0..nx.max(0) {
                let x = clearance + i as f64 * s;
                let c = DVec3::new(x, y, z);
                if spec.obstacles.iter().all(|o| o.gap_m(c) > clearance) {
                    sites.push(c);
                    if sites.len() == spec.count {
                        break 'scan;
                    }
                }
            }
        }
    }
    if sites.len() < spec.count {
        return Err(format!(
            "only {} lattice sites fit in the drum at spacing {s:.4} m (lattice_spacing_factor · d_max); {} particles requested",
            sites.len(),
            spec.count
        ));
    }
    // Order along the axis, then by height and width, for memory locality in the long drum.
    let cell = s;
    sites.sort_by(|a, b| {
        let ka = ((a.x / (4.0 * cell)).floor(), (a.z / cell).round(), (a.y / cell).round(), a.x);
        let kb = ((b.x / (4.0 * cell)).floor(), (b.z / cell).round(), (b.y / cell).round(), b.x);
        ka.partial_cmp(&kb).expect("finite lattice coordinates")
    });
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let radii: Vec<f64> = (0..spec.count).map(|_| 0.5 * rng.random_range(spec.diameter_min_m..=spec.diameter_max_m)).collect();
    let cloud = sites
        .iter()
        .zip(radii)
        .map(|(c, r)| {
            let d = DVec3::new(rng.random_range(-jitter..=jitter), rng.random_range(-jitter..=jitter), rng.random_range(-jitter..=jitter));
            Seeded { pos: *c + d, radius_m: r }
        })
        .collect();
    Ok(cloud)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Found by fuzzing the scene loader: tiny spheres in a large drum made the generator scan every lattice
    /// site of the drum (here ~10¹⁵). Now the scan stops at `count` sites, and a lattice above
    /// `MAX_LATTICE_SITES` is refused at once with the reason.
    #[test]
    fn tiny_spheres_in_a_large_drum_are_refused_at_once() {
        let walls = [Shape::Trough { radius_m: 0.125 }];
        let spec = CloudSpec {
            count: 50,
            diameter_min_m: 1e-5,
            diameter_max_m: 1e-5,
            spacing_factor: 1.1,
            seed: 1,
            length_m: 1.0,
            half_width_m: 0.125,
            cover_height_m: 0.15,
            obstacles: &walls,
        };
        let t0 = std::time::Instant::now();
        let e = generate_cloud(&spec).unwrap_err();
        assert!(e.contains("too small for this drum"), "{e}");
        assert!(t0.elapsed().as_secs_f64() < 1.0, "refused in {:?}", t0.elapsed());
        // 1 mm spheres in the same drum (~2.7e7 sites): generated, only the lowest layers scanned
        let spec = CloudSpec { diameter_min_m: 1e-3, diameter_max_m: 1e-3, ..spec };
        let a = generate_cloud(&spec).unwrap();
        assert_eq!(a.len(), 50);
        assert!(a.iter().all(|p| p.pos.z < -0.1), "the lowest sites: {:?}", a[0]);
    }

    #[test]
    fn cloud_is_seeded_and_non_overlapping() {
        let walls = [Shape::Trough { radius_m: 0.125 }, Shape::Plane { point: DVec3::new(0.0, 0.0, 0.15), normal: DVec3::NEG_Z }];
        let spec = CloudSpec {
            count: 300,
            diameter_min_m: 0.009,
            diameter_max_m: 0.011,
            spacing_factor: 1.15,
            seed: 7,
            length_m: 0.1,
            half_width_m: 0.125,
            cover_height_m: 0.15,
            obstacles: &walls,
        };
        let a = generate_cloud(&spec).unwrap();
        let b = generate_cloud(&spec).unwrap();
        assert_eq!(a, b);
        for i in 0..a.len() {
            assert!(a[i].radius_m >= 0.0045 && a[i].radius_m <= 0.0055);
            for j in i + 1..a.len() {
                assert!((a[i].pos - a[j].pos).length() > a[i].radius_m + a[j].radius_m);
            }
            for w in &walls {
                assert!(w.gap_m(a[i].pos) > a[i].radius_m);
            }
        }
        let too_many = CloudSpec { count: 100_000, ..spec };
        assert!(generate_cloud(&too_many).unwrap_err().contains("lattice sites"));
    }
}
