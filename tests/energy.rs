//! Energy: frictionless, cohesionless, undamped spheres in a closed box conserve energy.
//!
//! With φ = 0 and no cohesion the contacts are linear normal springs only, and Yade's leapfrog is
//! symplectic: total energy (kinetic + ½ kn u_n²) has no drift, only an O((ω_c dt)²) wobble during
//! contacts. We check kinetic energy whenever no contact is active (pure free flight) against the
//! initial value, over hundreds of collisions.

mod common;

use common::*;
use glam::DVec3;
use grist::collision::{PairContacts, WallContacts};
use grist::core::ParticleInit;
use grist::geometry::{Shape, WallKind};
use grist::materials::Material;
use grist::particles::ParticleCache;

#[test]
fn frictionless_gas_in_a_closed_box_conserves_energy() {
    let mut sim = coh_frict_sim(2e-6, DVec3::ZERO);
    {
        // frictionless, non-cohesive grains and walls
        let mut m = sim.world.resource_mut::<grist::materials::Materials>();
        m.set(0, Material::frictional("grain", 2092.0, 20e6, 0.3, 0.0));
        m.set(1, Material::frictional("wall", 7750.0, 200e9, 0.3, 0.0));
    }
    let l = 0.05;
    for (p, n) in [
        (DVec3::ZERO, DVec3::X),
        (DVec3::ZERO, DVec3::Y),
        (DVec3::ZERO, DVec3::Z),
        (DVec3::splat(l), DVec3::NEG_X),
        (DVec3::splat(l), DVec3::NEG_Y),
        (DVec3::splat(l), DVec3::NEG_Z),
    ] {
        sim.spawn_wall(WallKind::Drum, Shape::Plane { point: p, normal: n }, 1);
    }
    let mut seed = 99u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut k = 0;
    for i in 0..3 {
        for j in 0..3 {
            for m in 0..3 {
                let mut p = ParticleInit::at(
                    DVec3::new(0.01 + 0.015 * i as f64, 0.01 + 0.015 * j as f64, 0.01 + 0.015 * m as f64),
                    0.004 + 0.001 * (k % 3) as f64 * 0.5,
                    0,
                );
                p.vel = DVec3::new(rnd(), rnd(), rnd()) * 0.5;
                sim.spawn_particle(p);
                k += 1;
            }
        }
    }
    sim.prepare().unwrap();
    sim.step().unwrap();
    let ke = |s: &grist::Sim| grist::measurement::kinetic_energy_j(s.world.resource::<ParticleCache>());
    let free =
        |s: &grist::Sim| s.world.resource::<PairContacts>().count_real() == 0 && s.world.resource::<WallContacts>().count_real() == 0;
    assert!(free(&sim), "the gas starts without contacts");
    let e0 = ke(&sim);
    let mut checked = 0;
    let mut contact_steps = 0;
    for _ in 0..200_000 {
        sim.step().unwrap();
        if free(&sim) {
            checked += 1;
            // Leapfrog with linear springs: the energy error after a collision is O((ω dt)²) ≈ 1e-4 here.
            let e = ke(&sim);
            assert!((e - e0).abs() <= 1e-3 * e0, "kinetic energy in free flight drifted: {e} vs {e0}");
        } else {
            contact_steps += 1;
        }
    }
    assert!(checked > 1000 && contact_steps > 1000, "the test must see both free flight and collisions ({checked}, {contact_steps})");
}
