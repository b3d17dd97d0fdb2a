//! Contact laws against Yade numbers (PHYSICS.md §8, checks c1 and c5) and analytic results.

mod common;

use common::*;
use glam::DVec3;
use grist::contact_laws::coh_frict::CohFrict;
use grist::contact_laws::linear_dashpot::{LinearDashpot, LinearDashpotParams};
use grist::core::ParticleInit;
use grist::dynamics::Phase;

const R: f64 = 0.005;

fn bonded_pair(mut grain: grist::materials::Material) -> grist::Sim {
    grain.name = "grain".into();
    let mut sim = coh_frict_sim(1e-5, DVec3::ZERO);
    sim.world.resource_mut::<grist::materials::Materials>().set(0, grain);
    for x in [0.0, 2.0 * R - 1e-5] {
        let mut p = ParticleInit::at(DVec3::new(x, 0.0, 0.0), R, 0);
        p.kinematic = true;
        sim.spawn_particle(p);
    }
    sim.prepare().unwrap();
    sim.world.insert_resource(Phase::ActivateCohesion { bond_new_contacts: true });
    sim.step().unwrap();
    sim
}

fn torque_on(sim: &mut grist::Sim, index: u32) -> DVec3 {
    sim.world.resource::<grist::particles::ParticleCache>().torque[index as usize]
}

/// Yade c5 (PHYSICS.md §8): momentRotationLaw, αr = αtw = 2 → kr = ktw = 1.5 N·m/rad, η = 0.05 → cap
/// 2.5e-4 N·m at Fn = 1 N. Torque on body 2 printed by Yade at iterations 11, 51 and 201.
#[test]
#[allow(clippy::excessive_precision)] // Yade's printed values, every digit kept
fn moment_law_bending_and_twist_match_yade_c5() {
    let mut m = millet();
    m.moment_law = true;
    m.eta_roll = 0.05;
    m.eta_twist = 0.05;
    for (spin, want) in [
        // bending: spin about z, n = x; torque(b2) includes the shear-force lever arm
        (
            DVec3::new(0.0, 0.0, 0.2),
            [(11u64, -4.198500000000001222e-05), (51, -0.0002219250000000001224), (201, -0.0005496999999999910812)],
        ),
        // twist: spin about x = n; no shear, the twist moment alone
        (DVec3::new(0.2, 0.0, 0.0), [(11, -2.700000000000001593e-05), (51, -0.0001470000000000001308), (201, -0.0002499999999999898137)]),
    ] {
        let mut sim = bonded_pair(m.clone());
        sim.set_particle_velocity(1, DVec3::ZERO, spin);
        let axis = if spin.z != 0.0 { 2 } else { 0 };
        let mut step = 1;
        for (iter, t_yade) in want {
            sim.run_steps(iter - step).unwrap();
            step = iter;
            let t = torque_on(&mut sim, 1);
            // Yade prints 16 digits of the same operations: agree to 1e-9 relative.
            assert_close(&format!("torque axis {axis} at iter {iter}"), t[axis], t_yade, 1e-9, 1e-15);
        }
    }
}

/// c1 B non-fragile: under shear the bond yields at a_s + Fn tanφ = 2.37306 N and is kept (plasticity).
#[test]
#[allow(clippy::excessive_precision)] // Yade's printed value, every digit kept
fn non_fragile_bond_yields_at_the_yade_plateau_and_survives() {
    let mut m = millet();
    m.fragile = false;
    let mut sim = bonded_pair(m);
    sim.set_particle_velocity(1, DVec3::ZERO, DVec3::new(0.0, 0.0, 0.2));
    sim.run_steps(12_000).unwrap();
    let (_, _, h) = pair_contact::<CohFrict>(&sim, 0, 1).unwrap();
    assert!(h.bonded, "a non-fragile bond is kept");
    // Yade c1: "after 12000 steps Fs=2.37306 Fn=1 broken=False"
    assert_close("plateau", h.shear_force.length(), 1.525 + 0.99999999999995925 * 40.3f64.to_radians().tan(), 1e-9, 0.0);
}

/// linear_dashpot: a head-on collision of two equal free spheres rebounds with the restitution coefficient
/// e = exp(−γπ/√(1−γ²)) of the linear oscillator, γ = −ln e/√(π² + ln² e).
#[test]
fn linear_dashpot_head_on_collision_has_the_analytic_restitution() {
    for e in [0.3, 0.6, 0.9] {
        let mut sim = sim_with_law::<LinearDashpot>(LinearDashpotParams { restitution: e }, 1e-7, DVec3::ZERO);
        let mut a = ParticleInit::at(DVec3::ZERO, R, 0);
        a.vel = DVec3::new(0.05, 0.0, 0.0);
        let mut b = ParticleInit::at(DVec3::new(2.0 * R + 1e-6, 0.0, 0.0), R, 0);
        b.vel = DVec3::new(-0.05, 0.0, 0.0);
        sim.spawn_particle(a);
        sim.spawn_particle(b);
        sim.prepare().unwrap();
        sim.run_steps(40_000).unwrap();
        assert!(pair_contact::<LinearDashpot>(&sim, 0, 1).is_none(), "the spheres separated");
        let s = sim.particle_states();
        let e_measured = (s[1].1.x - s[0].1.x) / 0.1;
        // dt = 1e-7 s is 1/1000 of the contact time: the discrete impulse matches to ~1e-3.
        assert_close(&format!("restitution {e}"), e_measured, e, 2e-3, 0.0);
    }
}

/// `coh_frict`'s history layout without the reference orientation (`CohFrictNoMoments`) gives the same
/// positions, velocities and spins, bit for bit, as the full layout on materials without `moment_law` (and
/// leaves orientations unturned, as it reads none): a bonded 3×3×2 block, thrown apart hard enough to
/// break bonds, make and end contacts, 3000 steps. The registry gives that layout exactly when no material
/// has `moment_law`.
#[test]
fn coh_frict_without_moments_keeps_the_bits_and_the_registry_picks_it_only_without_moment_law() {
    use grist::contact_laws::coh_frict::{CohFrictNoMoments, CohFrictParams};
    use grist::contact_laws::{ContactHistory, ContactLaw, LawRegistry};

    fn run<L: ContactLaw<Params = CohFrictParams>>() -> Vec<[f64; 13]> {
        let mut sim = sim_with_law::<L>(CohFrictParams::default(), 1e-5, DVec3::new(0.0, 0.0, -9.81));
        for k in 0..18 {
            let (x, y, z) = ((k % 3) as f64, (k / 3 % 3) as f64, (k / 9) as f64);
            // touching neighbours: spacing a little under 2R
            sim.spawn_particle(ParticleInit::at(DVec3::new(x, y, z) * (2.0 * R - 2e-6), R, 0));
        }
        sim.prepare().unwrap();
        sim.world.insert_resource(Phase::ActivateCohesion { bond_new_contacts: false });
        sim.step().unwrap();
        sim.world.insert_resource(Phase::Rest { damping: 0.0, bond_new_contacts: false });
        for k in 0..18u32 {
            let s = k as f64;
            let v = DVec3::new((s * 1.7).sin(), (s * 2.3).cos(), (s * 0.9).sin()) * 0.8;
            let w = DVec3::new((s * 0.4).cos(), (s * 1.1).sin(), (s * 3.1).cos()) * 200.0;
            sim.set_particle_velocity(k, v, w);
        }
        sim.run_steps(3000).unwrap();
        let c = sim.world.resource::<grist::particles::ParticleCache>();
        (0..c.len())
            .map(|p| {
                let (x, v, w, q) = (c.pos[p], c.vel[p], c.ang_vel[p], c.ori[p]);
                [x.x, x.y, x.z, v.x, v.y, v.z, w.x, w.y, w.z, q.x, q.y, q.z, q.w]
            })
            .collect()
    }
    let (full, lean) = (run::<CohFrict>(), run::<CohFrictNoMoments>());
    let moved = full.iter().map(|s| (s[3] * s[3] + s[4] * s[4] + s[5] * s[5]).sqrt()).fold(0.0, f64::max);
    assert!(moved > 0.1, "the block must still be moving (max speed {moved} m/s)");
    // Positions, velocities and spins: the same bits. The lean layout reads no orientation, so the leapfrog
    // leaves its particles' at the spawned identity (`OrientationUse`); the full layout's have turned.
    let bits = |v: &Vec<[f64; 13]>| v.iter().flat_map(|s| &s[..9]).map(|x| x.to_bits()).collect::<Vec<u64>>();
    assert_eq!(bits(&full), bits(&lean), "the two layouts must give the same state, bit for bit");
    assert!(lean.iter().all(|s| s[9..] == [0.0, 0.0, 0.0, 1.0]), "the lean layout's orientations stay as spawned");
    assert!(full.iter().any(|s| s[12] < 0.999), "the full layout's particles have turned");

    let factory = LawRegistry::default().get("coh_frict").expect("coh_frict is registered");
    let no_params = ron::Value::Map(ron::Map::new());
    for moment_law in [false, true] {
        let mut grain = millet();
        grain.moment_law = moment_law;
        let materials = grist::materials::Materials::new(vec![grain, steel()]);
        let plugin = factory(&no_params, &materials).unwrap();
        let mut sim = grist::Sim::new();
        sim.add_plugin(plugin.as_ref());
        assert_eq!(sim.world.contains_resource::<ContactHistory<CohFrictNoMoments>>(), !moment_law, "moment_law {moment_law}");
        assert_eq!(sim.world.contains_resource::<ContactHistory<CohFrict>>(), moment_law, "moment_law {moment_law}");
    }
}
