//! A contact law defined only here, in `tests/`, added as a plugin through the law registry and chosen
//! by name from a scene: adding a law needs no edit of grist's `src/`.

mod common;

use glam::DVec3;
use grist::collision::ContactGeom;
use grist::contact_laws::{ContactLaw, LawOutcome, LawRegistry, PairInfo};
use grist::dynamics::Phase;
use grist::materials::Materials;
use grist::particles::ParticleCache;
use serde::{Deserialize, Serialize};

/// A frictionless Hooke spring with a fixed stiffness and a viscous dashpot, and a contact counter as
/// its history (to prove the history type is the law's own).
struct TestHooke;

#[derive(Clone, Debug, Serialize, Deserialize)]
struct TestHookeParams {
    stiffness_n_per_m: f64,
    damping_n_s_per_m: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
struct StepsInContact(u64);

impl ContactLaw for TestHooke {
    const NAME: &'static str = "test_hooke";
    type Params = TestHookeParams;
    type History = StepsInContact;

    fn params_from_scene(value: &ron::Value, _: &Materials) -> Result<Self::Params, String> {
        value.clone().into_rust().map_err(|e| e.to_string())
    }

    fn init(_: &Self::Params, _: &PairInfo, _: &ContactGeom) -> Self::History {
        StepsInContact(0)
    }

    fn compute(p: &Self::Params, _: &PairInfo, g: &ContactGeom, h: &mut Self::History, _: f64) -> LawOutcome {
        if g.overlap_m < 0.0 {
            return LawOutcome::Erase;
        }
        h.0 += 1;
        let f = p.stiffness_n_per_m * g.overlap_m - p.damping_n_s_per_m * g.normal_velocity_m_s;
        LawOutcome::Keep { force2: g.normal * f, moment2: DVec3::ZERO }
    }
}

fn registry() -> LawRegistry {
    let mut r = LawRegistry::default();
    r.register::<TestHooke>();
    r
}

fn scene_with_test_law() -> std::path::PathBuf {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/drum_slice.ron")).unwrap();
    let text = text.replace(
        r#"contact_law: (name: "coh_frict", params: {}),"#,
        r#"contact_law: (name: "test_hooke", params: {"stiffness_n_per_m": 1.0e4, "damping_n_s_per_m": 0.05}),"#,
    );
    assert!(text.contains("test_hooke"), "the slice scene changed its contact_law line");
    let path = std::env::temp_dir().join(format!("grist_plugin_{}.ron", std::process::id()));
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn unknown_without_registration_known_with_it() {
    let path = scene_with_test_law();
    let err = grist::scene::load_scene(&path).unwrap_err();
    assert_eq!(err.field, "contact_law.name");
    assert!(err.message.contains("test_hooke") && err.message.contains("coh_frict"), "{err}");
    grist::scene::load::load_scene_with(&path, &registry()).expect("registered law is accepted");
}

#[test]
fn a_law_defined_in_tests_runs_the_slice_scene_and_settles_at_mg_over_k() {
    let path = scene_with_test_law();
    let scene = grist::scene::load::load_scene_with(&path, &registry()).unwrap();
    let mut sim = grist::protocol::build_sim(&scene, &registry()).unwrap();
    sim.world.insert_resource(Phase::Deposit { damping: 0.2 });
    sim.run_steps(20_000).unwrap();
    let hist = sim.world.resource::<grist::contact_laws::ContactHistory<TestHooke>>();
    let oldest = hist.pair.iter().chain(&hist.wall).map(|h| h.0).max().unwrap();
    assert!(oldest > 1000, "contacts persist and carry the law's own history ({oldest} steps)");
    // Bed in static balance with a 1e4 N/m spring: the mean wall overlap of particles resting on the
    // trough is O(m g / k) = 1e-6 m, far above round-off and far below a radius.
    let wc = sim.world.resource::<grist::collision::WallContacts>();
    let c = sim.world.resource::<ParticleCache>();
    let n = wc.touch.iter().filter(|t| t.is_real()).count();
    assert!(n > 20, "particles rest on the trough ({n})");
    let m_g_over_k = c.mass.iter().sum::<f64>() / c.len() as f64 * 9.81 / 1.0e4;
    let mean_overlap: f64 = wc.contact.iter().zip(&wc.touch).filter(|(_, t)| t.is_real()).map(|(g, _)| g.overlap_m).sum::<f64>() / n as f64;
    assert!(mean_overlap > 0.3 * m_g_over_k && mean_overlap < 30.0 * m_g_over_k, "mean overlap {mean_overlap:e} vs mg/k {m_g_over_k:e}");
}

#[test]
fn single_sphere_on_a_plane_rests_at_exactly_mg_over_k() {
    let mut sim = common::sim_with_law::<TestHooke>(
        TestHookeParams { stiffness_n_per_m: 1.0e4, damping_n_s_per_m: 2.0 },
        1e-5,
        DVec3::new(0.0, 0.0, -9.81),
    );
    sim.spawn_wall(grist::geometry::WallKind::Drum, grist::geometry::Shape::Plane { point: DVec3::ZERO, normal: DVec3::Z }, 1);
    sim.spawn_particle(grist::core::ParticleInit::at(DVec3::new(0.0, 0.0, 0.005 - 1e-6), 0.005, 0));
    sim.prepare().unwrap();
    sim.world.insert_resource(Phase::Deposit { damping: 0.2 });
    sim.run_steps(50_000).unwrap();
    let z = sim.particle_states()[0].0.z;
    let m = grist::particles::sphere_mass(0.005, 2092.0);
    let want = 0.005 - m * 9.81 / 1.0e4;
    // dashpot at ζ ≈ 0.3 plus Cundall damping: at rest after 0.5 s, static balance k·u = m g to 1e-12 m
    common::assert_close("rest height", z, want, 0.0, 1e-12);
}
