//! grist against numbers recorded from Yade 2023.02a (tests/reference/yade/*.out, scripts beside them).
//! Tolerances: where grist follows Yade operation for operation, values agree to round-off
//! (relative 1e-9 or a few ulps of the largest term); looser bounds are explained where used.

mod common;

use common::*;
use glam::DVec3;
use grist::contact_laws::coh_frict::CohFrict;
use grist::core::ParticleInit;
use grist::dynamics::Phase;
use grist::geometry::{Shape, WallKind};

const R: f64 = 0.005;

/// Two kinematic spheres, A at the origin and B at (bx, 0, 0), dt = 1e-5, no gravity.
fn two_spheres(bx: f64, bond: bool) -> grist::Sim {
    let mut sim = coh_frict_sim(1e-5, DVec3::ZERO);
    for x in [0.0, bx] {
        let mut p = ParticleInit::at(DVec3::new(x, 0.0, 0.0), R, 0);
        p.kinematic = true;
        sim.spawn_particle(p);
    }
    sim.prepare().unwrap();
    if bond {
        sim.world.insert_resource(Phase::ActivateCohesion { bond_new_contacts: true });
    }
    sim
}

#[test]
fn r1_normal_load_matches_yade() {
    let y = Reference::load("r1_normal_load");
    let mut sim = two_spheres(0.01, false);
    sim.set_particle_velocity(1, DVec3::new(-1e-3, 0.0, 0.0), DVec3::ZERO);
    for step in 1..=100u32 {
        sim.step().unwrap();
        if step == 1 || step % 10 == 0 {
            let (g, f, _) = pair_contact::<CohFrict>(&sim, 0, 1).expect("contact exists from exact touch on");
            assert_close(&format!("step {step} un"), g.overlap_m, y.get(&format!("r1.step{step}.un")), 1e-9, 1e-20);
            assert_close(&format!("step {step} fn"), f.x, y.get(&format!("r1.step{step}.fn")), 1e-9, 1e-15);
        }
    }
}

#[test]
fn r2_pull_off_at_normal_adhesion_matches_yade() {
    let y = Reference::load("r2_pull_off");
    let mut sim = two_spheres(0.01 - 1e-6, true);
    sim.step().unwrap();
    let (g, f, h) = pair_contact::<CohFrict>(&sim, 0, 1).unwrap();
    assert!(h.bonded);
    assert_close("un", g.overlap_m, y.get("r2.step1.un"), 1e-9, 0.0);
    assert_close("fn", f.x, y.get("r2.step1.fn"), 1e-9, 0.0);
    sim.set_particle_velocity(1, DVec3::new(1e-4, 0.0, 0.0), DVec3::ZERO);
    let mut min_fn = f64::INFINITY;
    let mut last = None;
    let vanished = loop {
        sim.step().unwrap();
        let step = sim.world.resource::<grist::dynamics::StepControl>().step;
        match pair_contact::<CohFrict>(&sim, 0, 1) {
            Some((g, f, _)) => {
                min_fn = min_fn.min(f.x);
                last = Some((g.overlap_m, f.x));
            }
            None => break step,
        }
        assert!(step < 20000, "bond never broke");
    };
    assert_eq!(vanished as f64, y.get("r2.vanished_iter"));
    let (un, fnl) = last.unwrap();
    // The last real state sits 1e-9 m (one step of motion) inside the limit: agree to 1e-12 m / 1e-7 N.
    assert_close("last un", un, y.get("r2.last_real.un"), 0.0, 1e-12);
    assert_close("min fn = -normalAdhesion", min_fn, y.get("r2.min_fn"), 0.0, 1e-7);
    assert_close("last fn", fnl, y.get("r2.last_real.fn"), 0.0, 1e-7);
}

/// Shear by spinning B (distance constant, Fn = 1 N): break at a_s + Fn tanφ = 2.37306 N.
fn shear_to_break(sim: &mut grist::Sim) -> u64 {
    sim.step().unwrap();
    sim.set_particle_velocity(1, DVec3::ZERO, DVec3::new(0.0, 0.0, 0.2));
    loop {
        sim.step().unwrap();
        let step = sim.world.resource::<grist::dynamics::StepControl>().step;
        let (_, _, h) = pair_contact::<CohFrict>(sim, 0, 1).unwrap();
        if !h.bonded {
            return step;
        }
        assert!(step < 20000, "no shear break");
    }
}

#[test]
fn r3_shear_break_at_fn_1n_matches_yade() {
    let y = Reference::load("r3_shear_break");
    let mut sim = two_spheres(0.01 - 1e-5, true);
    sim.step().unwrap();
    sim.set_particle_velocity(1, DVec3::ZERO, DVec3::new(0.0, 0.0, 0.2));
    let mut before = DVec3::ZERO;
    loop {
        sim.step().unwrap();
        let step = sim.world.resource::<grist::dynamics::StepControl>().step;
        let (_, f, h) = pair_contact::<CohFrict>(&sim, 0, 1).unwrap();
        for k in [2u64, 100, 1000, 5000] {
            if step == k {
                assert_close(&format!("|Fs| at {k}"), h.shear_force.length(), y.get(&format!("r3.iter{k}.fs.norm")), 1e-9, 1e-15);
            }
        }
        if !h.bonded {
            assert_eq!(step as f64, y.get("r3.break_iter"));
            assert_close("Fs before", before.length(), y.get("r3.before_break.fs.norm"), 1e-9, 0.0);
            assert_close("Fs after = Fn tanφ", h.shear_force.length(), y.get("r3.break.fs.norm"), 1e-9, 0.0);
            assert_close("Fn", f.x, y.get("r3.break.fn"), 1e-9, 0.0);
            break;
        }
        before = h.shear_force;
        assert!(step < 20000);
    }
}

#[test]
fn r4_rebond_on_new_contact_matches_yade() {
    let y = Reference::load("r4_rebond");
    let mut sim = two_spheres(0.01 - 1e-5, true);
    let broke = shear_to_break(&mut sim);
    assert_eq!(broke as f64, y.get("r4.break_iter"));
    sim.step().unwrap(); // "up to and including the step after the break"
    let step_now = |s: &grist::Sim| s.world.resource::<grist::dynamics::StepControl>().step;
    sim.set_particle_velocity(1, DVec3::new(1e-3, 0.0, 0.0), DVec3::ZERO);
    while pair_contact::<CohFrict>(&sim, 0, 1).is_some() {
        sim.step().unwrap();
        assert!(step_now(&sim) < 12000);
    }
    // The separation and re-contact happen at u_n ~ 1e-17 m, i.e. at round-off: allow ±1 step.
    let sep = step_now(&sim) as f64;
    assert!((sep - y.get("r4.separate.vanished_iter")).abs() <= 1.0, "separated at {sep}");
    sim.set_particle_velocity(1, DVec3::new(-1e-3, 0.0, 0.0), DVec3::ZERO);
    while pair_contact::<CohFrict>(&sim, 0, 1).is_none() {
        sim.step().unwrap();
        assert!(step_now(&sim) < 12000);
    }
    let back = step_now(&sim) as f64;
    assert!((back - y.get("r4.rebond.new_real_iter")).abs() <= 1.0, "re-contact at {back}");
    let (_, _, h) = pair_contact::<CohFrict>(&sim, 0, 1).unwrap();
    assert!(h.bonded, "a new contact is bonded again (setCohesionOnNewContacts)");
    sim.set_particle_velocity(1, DVec3::ZERO, DVec3::ZERO);
    sim.step().unwrap();
    sim.set_particle_velocity(1, DVec3::new(1e-4, 0.0, 0.0), DVec3::ZERO);
    let mut min_fn = f64::INFINITY;
    while let Some((_, f, _)) = pair_contact::<CohFrict>(&sim, 0, 1) {
        min_fn = min_fn.min(f.x);
        sim.step().unwrap();
        assert!(step_now(&sim) < 40000);
    }
    assert_close("re-bonded pull-off force", min_fn, y.get("r4.pull.min_fn"), 0.0, 1e-7);
    let pulled = step_now(&sim) as f64;
    assert!((pulled - y.get("r4.pull.vanished_iter")).abs() <= 1.0, "pull-off at {pulled}");
}

#[test]
fn r5_sphere_bouncing_on_a_steel_wall_matches_yade() {
    let y = Reference::load("r5_sphere_on_wall");
    let mut sim = coh_frict_sim(1e-5, DVec3::new(0.0, 0.0, -9.81));
    sim.spawn_wall(WallKind::Drum, Shape::Plane { point: DVec3::ZERO, normal: DVec3::Z }, 1);
    sim.spawn_particle(ParticleInit::at(DVec3::new(0.0, 0.0, 0.005), R, 0));
    sim.prepare().unwrap();
    for step in 1..=3000u32 {
        sim.step().unwrap();
        if step % 100 == 0 {
            let s = sim.particle_states()[0];
            // Undamped bouncing on a 2e5 N/m spring for 3000 steps: positions agree to 1e-12 m.
            assert_close(&format!("z at {step}"), s.0.z, y.get(&format!("r5.step{step}.z")), 0.0, 1e-12);
            assert_close(&format!("vz at {step}"), s.1.z, y.get(&format!("r5.step{step}.vz")), 0.0, 1e-8);
            let c = wall_contacts::<CohFrict>(&sim, 0);
            let fn_y = y.get(&format!("r5.step{step}.fn"));
            let fn_g = c.first().map(|c| c.2.z).unwrap_or(0.0);
            assert_close(&format!("fn at {step}"), fn_g, fn_y, 0.0, 1e-6);
        }
    }
    let c = wall_contacts::<CohFrict>(&sim, 0);
    if !c.is_empty() {
        let g = grist::collision::ContactGeom { ref_radius1_m: 2.0 * R, ref_radius2_m: R, ..Default::default() };
        let k = grist::contact_laws::coh_frict::stiffness(
            &grist::contact_laws::PairInfo {
                mat1: &steel(),
                mat2: &millet(),
                mat_ids: (1, 0),
                mass1_kg: f64::INFINITY,
                mass2_kg: 1.0,
                ori1: glam::DQuat::IDENTITY,
                ori2: glam::DQuat::IDENTITY,
                ang_vel1: DVec3::ZERO,
                ang_vel2: DVec3::ZERO,
                wall: true,
                tan_friction: steel().tan_friction.min(millet().tan_friction),
            },
            &g,
        );
        assert_close("facet kn (wall radius 2r)", k.kn_n_per_m, y.get("r5.step100.kn"), 1e-12, 0.0);
        assert_close("facet ks", k.ks_n_per_m, y.get("r5.step100.ks"), 1e-12, 0.0);
    }
}

#[test]
fn r6b_sphere_dragged_by_rotating_plate_torque_matches_yade() {
    let y = Reference::load("r6b_plate_drag_engine_first");
    let mut sim = coh_frict_sim(1e-5, DVec3::ZERO);
    let ag = sim.spawn_agitator();
    let plate = Shape::Plate { center: DVec3::new(0.0, 0.0, 0.075), e1: DVec3::X, half1_m: 0.025, e2: DVec3::Z, half2_m: 0.025 };
    sim.spawn_agitator_part(ag, WallKind::Blade, plate, 1);
    sim.spawn_particle(ParticleInit::at(DVec3::new(0.012, -0.004999, 0.062), R, 0));
    sim.prepare().unwrap();
    sim.world.insert_resource(Phase::Mix { omega_rad_per_s: 3.0, damping: 0.0, bond_new_contacts: false });
    for step in 1..=60u32 {
        sim.step().unwrap();
        let s = sim.particle_states()[0];
        let t = sim.world.resource::<grist::measurement::AgitatorTorque>().torque_nm;
        // grist uses the exact surface velocity ω×c where Yade uses the chord velocity of the facet centre
        // x_f plus ω×(c − x_f): they differ by the centripetal term ω²·dt/2·|x_f| ≈ 3e-5 m/s here. That slip
        // difference is all the tangential motion there is at the start, so tangential quantities agree to
        // that scale (bounds below), while the normal push (torque, |v|) agrees to 1e-4 relative.
        let want_t = y.get(&format!("r6b.step{step}.torque_x"));
        assert_close(&format!("torque at {step}"), t, want_t, 1e-4, 1e-9);
        assert_vec_close(&format!("pos at {step}"), s.0, y.vec(&format!("r6b.step{step}.pos")), 0.0, 1e-9);
        assert_vec_close(&format!("vel at {step}"), s.1, y.vec(&format!("r6b.step{step}.vel")), 1e-4, 3e-5);
        assert_vec_close(&format!("angVel at {step}"), s.2, y.vec(&format!("r6b.step{step}.angVel")), 1e-4, 3e-5 / R);
    }
}

#[test]
fn r7_free_fall_and_damping_match_yade_leapfrog() {
    let y = Reference::load("r7_free_fall");
    let mut sim = coh_frict_sim(1e-3, DVec3::new(0.0, 0.0, -9.81));
    sim.spawn_particle(ParticleInit::at(DVec3::ZERO, R, 0));
    sim.prepare().unwrap();
    for n in 1..=10u32 {
        sim.step().unwrap();
        let s = sim.particle_states()[0];
        assert_close(&format!("z{n}"), s.0.z, y.get(&format!("r7.a.step{n}.z")), 1e-14, 0.0);
        assert_close(&format!("vz{n}"), s.1.z, y.get(&format!("r7.a.step{n}.vz")), 1e-14, 0.0);
    }
    let mut sim = coh_frict_sim(1e-3, DVec3::new(0.0, 0.0, -10.0));
    sim.spawn_particle(ParticleInit::at(DVec3::ZERO, R, 0));
    sim.prepare().unwrap();
    sim.world.insert_resource(Phase::Rest { damping: 0.2, bond_new_contacts: false });
    for n in 1..=5u32 {
        sim.step().unwrap();
        let s = sim.particle_states()[0];
        assert_close(&format!("damped vz{n}"), s.1.z, y.get(&format!("r7.b.step{n}.vz")), 1e-14, 0.0);
    }
}

#[test]
fn r8_oblique_collision_matches_yade() {
    let y = Reference::load("r8_oblique_collision");
    let mut sim = coh_frict_sim(1e-6, DVec3::ZERO);
    let mut a = ParticleInit::at(DVec3::ZERO, R, 0);
    a.vel = DVec3::new(0.1, 0.0, 0.0);
    sim.spawn_particle(a);
    sim.spawn_particle(ParticleInit::at(DVec3::new(0.0105, 0.004, 0.0), R, 0));
    sim.prepare().unwrap();
    let end = y.get("r8.end.iter") as u64;
    sim.run_steps(end).unwrap();
    let s = sim.particle_states();
    // ~230 contact steps of incremental shear with rotation: agree to 1e-9 relative.
    for (k, name) in [(0usize, "A"), (1, "B")] {
        assert_vec_close(&format!("{name} vel"), s[k].1, y.vec(&format!("r8.end.{name}.vel")), 1e-9, 1e-13);
        assert_vec_close(&format!("{name} angVel"), s[k].2, y.vec(&format!("r8.end.{name}.angVel")), 1e-9, 1e-10);
        assert_vec_close(&format!("{name} pos"), s[k].0, y.vec(&format!("r8.end.{name}.pos")), 1e-9, 1e-13);
    }
}

#[test]
fn r10_critical_time_step_mass_and_inertia_match_yade() {
    let y = Reference::load("r10_pwave");
    let scene = grist::scene::load_scene(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/drum_15pct.ron"))).unwrap();
    // The scene's bound uses r_min = 4.5 mm, the smallest radius Yade saw in r10.
    assert_close("PWaveTimeStep", scene.critical_dt_s(), y.get("r10.all3.PWaveTimeStep"), 1e-12, 0.0);
    let m = grist::particles::sphere_mass(R, 2092.0);
    assert_close("mass", m, y.get("r10.r0.005.mass"), 1e-14, 0.0);
    assert_close("inertia", 0.4 * m * R * R, y.get("r10.r0.005.inertia"), 1e-14, 0.0);
}

/// The Yade number of a slice case in `tests/reference/yade/slice/slice_power.out` (`power_w` of its `slice-yade`
/// line at `speed`).
fn yade_slice_power(case: &str, speed: f64) -> f64 {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/reference/yade/slice/slice_power.out");
    let text = std::fs::read_to_string(path).unwrap();
    let line = text
        .lines()
        .find(|l| l.starts_with(&format!("case={case} slice-yade speed={speed} ")))
        .unwrap_or_else(|| panic!("{path}: no slice-yade line for case {case} at {speed} rev/s"));
    let field = line.split_whitespace().find_map(|w| w.strip_prefix("power_w=")).expect("power_w field");
    field.parse().unwrap()
}

/// grist's mixing power on a slice variant: deposition, bonding, 0.5 rev spin-up, 3 revs measured (as slice_power.py).
fn grist_slice_power(file: &str, speed: f64) -> f64 {
    let path = std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/reference/yade/slice")).join(file);
    let scene = grist::scene::load_scene(&path).unwrap();
    let mut opts = grist::protocol::RunOptions::from_scene(&scene);
    opts.threads = Some(2);
    opts.spinup_revs = 0.5;
    opts.measure_revs = 3.0;
    let (mut sim, snap, _) = grist::protocol::deposit_and_bond(&scene, &grist::contact_laws::LawRegistry::default(), &opts).unwrap();
    grist::protocol::mix_at(&mut sim, &scene, &snap, speed, &opts).unwrap().power_w
}

/// The whole protocol (deposition, bonds, agitated mixing) against Yade on the two-station slice, in the two
/// cases where no grain wedges between the blade tips and the trough (tests/reference/yade/slice/README.md):
/// a 15 mm tip gap, and the paper's 7 mm gap with a 20° trough. Yade builds the trough from facets and its own
/// bed, so the runs are different realizations of the same model; the tolerances are about 3 × the combined
/// standard error of the two 3-rev means (Yade's per-rev spread: 2.01/1.98/2.31 W and 3.08/3.09/3.03 W;
/// grist's 1-s windows ±2 % and ±1 %). With the paper's 20 mm blades, 7 mm gap and 40° steel the engines
/// part (grist 4.4 W, Yade 31.5 W at 0.95 rev/s): that wedge regime depends on Yade's facet trough and is
/// documented there, not asserted.
#[test]
fn slice_power_without_wedging_matches_yade() {
    for (file, case, tol) in [("grist_slice_gap15.ron", "gap15", 0.15), ("grist_slice_trough20.ron", "trough20", 0.06)] {
        assert_close(&format!("{case}: slice power at 0.95 rev/s [W], grist vs Yade"), grist_slice_power(file, 0.95), yade_slice_power(case, 0.95), tol, 0.0);
    }
}
