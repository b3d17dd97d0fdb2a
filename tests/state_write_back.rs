//! The particle state lives in the dense arrays during a batch of steps and goes back to the components at
//! its end (`StateWriteBack::EndOfBatch`) or after every step (`EveryStep`). Either way a component that a
//! plugin's system writes during the batch takes effect, and the components hold the last step's state
//! when `run_steps` returns.

use bevy_ecs::prelude::*;
use glam::DVec3;
use grist::contact_laws::{ContactLawPlugin, coh_frict::{CohFrict, CohFrictParams}};
use grist::core::{CoreConfig, ParticleInit};
use grist::dynamics::StepControl;
use grist::materials::Material;
use grist::particles::Velocity;
use grist::particles::cache::StateWriteBack;
use grist::schedule::StepSystems;

const G: f64 = 9.81;
const DT: f64 = 1e-3;

/// A plugin's system: stops every particle (writes `Velocity`) at the end of step 5 (after the clock counted it).
fn stop_after_five_steps(ctl: Res<StepControl>, mut q: Query<&mut Velocity>) {
    if ctl.step == 5 {
        q.iter_mut().for_each(|mut v| v.0 = DVec3::ZERO);
    }
}

/// One sphere falling freely for `steps` steps, in batches of `batch`, stopped once after step 5.
fn fall(write_back: StateWriteBack, steps: u64, batch: u64) -> (f64, f64) {
    let mut sim = grist::Sim::with_core(CoreConfig {
        dt_s: DT,
        gravity_m_s2: DVec3::new(0.0, 0.0, -G),
        skin_factor: 0.5,
        max_overlap_ratio: 0.1,
        materials: vec![Material::frictional("grain", 2092.0, 20e6, 0.3, 40.3)],
    });
    sim.add_plugin(&ContactLawPlugin::<CohFrict>::new(CohFrictParams::default()));
    sim.schedule.add_systems(stop_after_five_steps.in_set(StepSystems::Last).after(grist::dynamics::phase::advance_clock));
    sim.world.insert_resource(write_back);
    sim.spawn_particle(ParticleInit::at(DVec3::ZERO, 0.005, 0));
    sim.prepare().unwrap();
    let mut done = 0;
    while done < steps {
        let k = batch.min(steps - done);
        sim.run_steps(k).unwrap();
        done += k;
        // the components hold the state of the last step, whatever the batch (except right after the
        // plugin's write at the end of step 5: the components are then ahead, and the next step reads them)
        let (x, v, _, _) = sim.particle_states()[0];
        let cache = sim.world.resource::<grist::particles::ParticleCache>();
        if done != 5 {
            assert_eq!((x, v), (cache.pos[0], cache.vel[0]), "components behind the arrays after run_steps({k})");
        }
    }
    let (x, v, _, _) = sim.particle_states()[0];
    (x.z, v.z)
}

/// Yade's leapfrog from rest: after n steps v = −g·dt·n, z = −g·dt²·n(n+1)/2. Stopped after step 5 and
/// falling 5 more from rest at z₅: z₁₀ = z₅ − g·dt²·15 = −30·g·dt², v₁₀ = −5·g·dt.
#[test]
fn a_velocity_written_during_a_batch_takes_effect_in_both_modes() {
    let expect = (-30.0 * G * DT * DT, -5.0 * G * DT);
    let which_step = fall(StateWriteBack::EveryStep, 10, 1);
    assert!((which_step.0 - expect.0).abs() < 1e-15 && (which_step.1 - expect.1).abs() < 1e-15, "{which_step:?} against {expect:?}");
    for write_back in [StateWriteBack::EndOfBatch, StateWriteBack::EveryStep] {
        for batch in [1, 3, 10] {
            let got = fall(write_back, 10, batch);
            assert_eq!(got, which_step, "{write_back:?}, batches of {batch}");
        }
    }
}
