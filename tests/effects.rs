//! The effect library against analytic results: each effect switched on in the mixing phase of a
//! one- or two-sphere simulation, with the coh_frict law of the paper.

mod common;

use common::*;
use glam::DVec3;
use grist::core::ParticleInit;
use grist::dynamics::Phase;
use grist::effects::capillary::{Capillary, CapillaryPlugin, RUPTURE_RATIO, willett_force};
use grist::effects::density_scale::DensityScalePlugin;
use grist::effects::restitution::{Restitution, RestitutionPlugin};
use grist::effects::rolling_resistance::{RollingResistance, RollingResistancePlugin};
use grist::effects::wall_friction::WallFrictionPlugin;
use grist::geometry::{Shape, WallKind};
use grist::materials::Material;
use grist::particles::{Mass, ParticleCache};

const R: f64 = 0.005;
const G: f64 = 9.81;

fn mix() -> Phase {
    Phase::Mix { omega_rad_per_s: 0.0, damping: 0.0, bond_new_contacts: false }
}

/// A millet sphere resting on a steel floor (z = 0) at the static overlap, non-cohesive.
fn sphere_on_floor(dt: f64) -> grist::Sim {
    let mut sim = coh_frict_sim(dt, DVec3::new(0.0, 0.0, -G));
    let mut grain = millet();
    grain.cohesive = false;
    sim.world.resource_mut::<grist::materials::Materials>().set(0, grain.clone());
    sim.spawn_wall(WallKind::Drum, Shape::Plane { point: DVec3::ZERO, normal: DVec3::Z }, 1);
    // static overlap m g / kn with the facet convention (wall reference radius 2r)
    let m = grist::particles::sphere_mass(R, grain.density_kg_m3);
    let (e1, e2) = (steel().young_modulus_pa * 2.0 * R, grain.young_modulus_pa * R);
    let kn = 2.0 * e1 * e2 / (e1 + e2);
    sim.spawn_particle(ParticleInit::at(DVec3::new(0.0, 0.0, R - m * G / kn), R, 0));
    sim
}

fn state(sim: &mut grist::Sim) -> (DVec3, DVec3, DVec3) {
    let s = sim.particle_states()[0];
    (s.0, s.1, s.2)
}

#[test]
fn rolling_resistance_decelerates_a_rolling_sphere_at_five_sevenths_mu_r_g() {
    // CDT torque μ_r r m g on a sphere rolling without slip: d/dt(½·(7/5) m v²) = −μ_r r m g · v/r,
    // so a = −(5/7) μ_r g.
    let dt = 1e-5;
    let mu_r = 0.1;
    let mut sim = sphere_on_floor(dt);
    sim.add_plugin(&RollingResistancePlugin(RollingResistance { mu_r }));
    sim.prepare().unwrap();
    let v0 = 0.5;
    sim.set_particle_velocity(0, DVec3::new(v0, 0.0, 0.0), DVec3::new(0.0, v0 / R, 0.0));
    sim.world.insert_resource(mix());
    let steps = 20_000; // 0.2 s
    sim.run_steps(steps).unwrap();
    let (x, v, w) = state(&mut sim);
    let t = steps as f64 * dt;
    assert_close("rolling velocity", v.x, v0 - 5.0 / 7.0 * mu_r * G * t, 0.0, 2e-3 * 5.0 / 7.0 * mu_r * G * t + 1e-4);
    assert_close("still rolling without slip", w.y * R, v.x, 1e-3, 1e-5);
    assert!(x.x > 0.0);
    // without the effect the sphere keeps rolling
    let mut free = sphere_on_floor(dt);
    free.prepare().unwrap();
    free.set_particle_velocity(0, DVec3::new(v0, 0.0, 0.0), DVec3::new(0.0, v0 / R, 0.0));
    free.world.insert_resource(mix());
    free.run_steps(steps).unwrap();
    assert_close("free rolling", state(&mut free).1.x, v0, 1e-4, 0.0);
}

#[test]
fn effects_act_only_while_mixing() {
    let dt = 1e-5;
    let mut sim = sphere_on_floor(dt);
    sim.add_plugin(&RollingResistancePlugin(RollingResistance { mu_r: 0.2 }));
    sim.prepare().unwrap();
    sim.set_particle_velocity(0, DVec3::new(0.5, 0.0, 0.0), DVec3::new(0.0, 0.5 / R, 0.0));
    sim.world.insert_resource(Phase::Rest { damping: 0.0, bond_new_contacts: false });
    sim.run_steps(5000).unwrap();
    assert_close("no rolling resistance outside mixing", state(&mut sim).1.x, 0.5, 1e-4, 0.0);
}

#[test]
fn wall_friction_sets_the_sliding_deceleration_mu_w_g() {
    // A sphere sliding without spin: a = −μ_w g while it slides (it rolls from v = 5/7 v0 on).
    let dt = 1e-5;
    let mu_w = 0.3;
    let mut sim = sphere_on_floor(dt);
    sim.add_plugin(&WallFrictionPlugin(mu_w));
    sim.prepare().unwrap();
    let v0 = 1.0;
    sim.set_particle_velocity(0, DVec3::new(v0, 0.0, 0.0), DVec3::ZERO);
    sim.world.insert_resource(mix());
    let steps = 5_000; // 0.05 s; sliding ends at t = (2/7) v0/(μ g) = 0.097 s
    sim.run_steps(steps).unwrap();
    let t = steps as f64 * dt;
    assert_close("sliding velocity", state(&mut sim).1.x, v0 - mu_w * G * t, 0.0, 5e-3 * mu_w * G * t);
    assert_close("spin-up α = 5/2 μ g / r", state(&mut sim).2.y, 2.5 * mu_w * G / R * t, 5e-3, 0.0);
    // leaving mixing restores the scene's steel friction (tan 40.1°, min rule with the grain's 40.3°)
    sim.world.insert_resource(Phase::Rest { damping: 0.0, bond_new_contacts: false });
    sim.step().unwrap();
    let m = sim.world.resource::<grist::materials::Materials>();
    assert_eq!(m.tan_friction(1, 0), steel().tan_friction.min(millet().tan_friction));
}

fn head_on(e: f64) -> f64 {
    // two equal frictionless grains, no gravity, approaching at 0.2 m/s each
    let mut sim = coh_frict_sim(1e-6, DVec3::ZERO);
    sim.world.resource_mut::<grist::materials::Materials>().set(0, Material::frictional("grain", 2092.0, 20e6, 0.3, 0.0));
    sim.add_plugin(&RestitutionPlugin(Restitution::new(e)));
    let mut a = ParticleInit::at(DVec3::new(-R - 1e-4, 0.0, 0.0), R, 0);
    a.vel = DVec3::new(0.2, 0.0, 0.0);
    let mut b = ParticleInit::at(DVec3::new(R + 1e-4, 0.0, 0.0), R, 0);
    b.vel = DVec3::new(-0.2, 0.0, 0.0);
    sim.spawn_particle(a);
    sim.spawn_particle(b);
    sim.prepare().unwrap();
    sim.world.insert_resource(mix());
    sim.run_steps(20_000).unwrap();
    let s = sim.particle_states();
    (s[1].1.x - s[0].1.x) / 0.4
}

#[test]
fn restitution_effect_gives_the_requested_coefficient_in_a_head_on_impact() {
    for e in [0.3, 0.5, 0.8] {
        assert_close(&format!("restitution {e}"), head_on(e), e, 1e-2, 0.0);
    }
    // e = 1: the elastic law alone
    assert_close("restitution 1", head_on(1.0), 1.0, 1e-3, 0.0);
}

#[test]
fn restitution_effect_on_a_wall_bounce() {
    let e = 0.6;
    let mut sim = coh_frict_sim(1e-6, DVec3::ZERO);
    sim.world.resource_mut::<grist::materials::Materials>().set(0, Material::frictional("grain", 2092.0, 20e6, 0.3, 0.0));
    sim.add_plugin(&RestitutionPlugin(Restitution::new(e)));
    sim.spawn_wall(WallKind::Drum, Shape::Plane { point: DVec3::ZERO, normal: DVec3::Z }, 1);
    let mut p = ParticleInit::at(DVec3::new(0.0, 0.0, R + 1e-4), R, 0);
    p.vel = DVec3::new(0.0, 0.0, -0.3);
    sim.spawn_particle(p);
    sim.prepare().unwrap();
    sim.world.insert_resource(mix());
    sim.run_steps(20_000).unwrap();
    assert_close("wall restitution", state(&mut sim).1.z / 0.3, e, 1e-2, 0.0);
}

#[test]
fn capillary_bridge_follows_willett_while_stretched_and_ruptures_at_s_c() {
    // Two kinematic grains touching, then pulled apart at 0.1 m/s: the bridge force on each is
    // Willett's F(s) until s = S_c, then zero; pushed back to a gap below S_c it stays zero (hysteresis).
    let dt = 1e-5;
    let mut sim = coh_frict_sim(dt, DVec3::ZERO);
    let mut grain = millet();
    grain.cohesive = false;
    sim.world.resource_mut::<grist::materials::Materials>().set(0, grain);
    let f_mean = 0.02;
    sim.add_plugin(&CapillaryPlugin(Capillary::new(2.0, R, f_mean / 2.0)));
    let v = 0.05;
    for (x, vx) in [(-R + 1e-7, -v), (R - 1e-7, v)] {
        let mut p = ParticleInit::at(DVec3::new(x, 0.0, 0.0), R, 0);
        p.kinematic = true;
        p.vel = DVec3::new(vx, 0.0, 0.0);
        sim.spawn_particle(p);
    }
    sim.prepare().unwrap();
    sim.world.insert_resource(mix());
    let s_c = RUPTURE_RATIO * R;
    let volume = s_c.powi(3);
    let mut checked = 0;
    let mut ruptured = false;
    for _ in 0..300 {
        sim.step().unwrap();
        let c = sim.world.resource::<ParticleCache>();
        // force of the step, on the positions it was computed at (before the integrator moved them)
        let f = c.force[1].x;
        let gap = (c.pos[1].x - c.pos[0].x) - 2.0 * v * dt - 2.0 * R;
        if gap > 1e-9 && gap < s_c - 1e-7 {
            // the contact's elastic force is gone once the grains separate: only the bridge pulls
            assert_close(&format!("bridge force at gap {gap:.3e}"), f, -willett_force(f_mean, gap, R, volume), 1e-6, 1e-12);
            checked += 1;
        }
        if gap > s_c + 1e-7 {
            assert_eq!(f, 0.0, "the bridge ruptured at S_c");
            ruptured = true;
        }
    }
    assert!(checked > 200 && ruptured, "checked {checked} gaps, ruptured {ruptured}");
    // bring them back to half S_c without touching: no bridge
    sim.set_particle_velocity(0, DVec3::new(v, 0.0, 0.0), DVec3::ZERO);
    sim.set_particle_velocity(1, DVec3::new(-v, 0.0, 0.0), DVec3::ZERO);
    for _ in 0..150 {
        sim.step().unwrap();
    }
    let c = sim.world.resource::<ParticleCache>();
    let gap = c.pos[1].x - c.pos[0].x - 2.0 * R;
    assert!(gap > 0.0 && gap < s_c, "gap {gap}");
    assert_eq!(c.force[1].x, 0.0, "approaching grains feel no bridge before they touch");
}

#[test]
fn density_scale_multiplies_masses_while_mixing_and_restores_them() {
    let mut sim = sphere_on_floor(1e-5);
    sim.add_plugin(&DensityScalePlugin(1.8));
    sim.prepare().unwrap();
    let mass = |s: &mut grist::Sim| s.world.query::<&Mass>().iter(&s.world).next().unwrap().0;
    let m0 = mass(&mut sim);
    sim.world.insert_resource(mix());
    sim.step().unwrap();
    assert_close("mixing mass", mass(&mut sim), 1.8 * m0, 1e-15, 0.0);
    assert_close("cache mass", sim.world.resource::<ParticleCache>().mass[0], 1.8 * m0, 1e-15, 0.0);
    sim.world.insert_resource(Phase::Rest { damping: 0.0, bond_new_contacts: false });
    sim.step().unwrap();
    assert_eq!(mass(&mut sim), m0, "nominal mass restored bit for bit");
}
