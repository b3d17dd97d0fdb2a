//! Shared test helpers: Yade reference files and small hand-built simulations.
#![allow(dead_code)]

use std::collections::HashMap;

use glam::DVec3;
use grist::Sim;
use grist::contact_laws::coh_frict::{CohFrict, CohFrictParams};
use grist::contact_laws::{ContactLaw, ContactLawPlugin};
use grist::core::CoreConfig;
use grist::materials::Material;

/// A Yade reference output: `key=value` lines, `#` comments (tests/reference/yade/*.out).
pub struct Reference {
    name: String,
    values: HashMap<String, f64>,
}

impl Reference {
    pub fn load(name: &str) -> Self {
        let path = format!("{}/tests/reference/yade/{name}.out", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {path}: {e}"));
        let values = text
            .lines()
            .filter(|l| !l.starts_with('#'))
            .filter_map(|l| l.split_once('='))
            .map(|(k, v)| (k.trim().to_string(), v.trim().parse::<f64>().unwrap_or(f64::NAN)))
            .collect();
        Self { name: name.to_string(), values }
    }

    pub fn get(&self, key: &str) -> f64 {
        *self.values.get(key).unwrap_or_else(|| panic!("{}: no key {key}", self.name))
    }

    pub fn vec(&self, key: &str) -> DVec3 {
        DVec3::new(self.get(&format!("{key}.x")), self.get(&format!("{key}.y")), self.get(&format!("{key}.z")))
    }

    pub fn has(&self, key: &str) -> bool {
        self.values.contains_key(key)
    }
}

/// The paper's grain material (PHYSICS.md §8): r = 5 mm checks use it.
pub fn millet() -> Material {
    let mut m = Material::frictional("millet", 2092.0, 20e6, 0.3, 40.3);
    m.cohesive = true;
    m.normal_cohesion_pa = 61e3;
    m.shear_cohesion_pa = 61e3;
    m
}

/// Steel, non-cohesive (Table II).
pub fn steel() -> Material {
    Material::frictional("steel", 7750.0, 200e9, 0.3, 40.1)
}

/// A simulation with materials [millet, steel] and the given law.
pub fn sim_with_law<L: ContactLaw>(params: L::Params, dt_s: f64, gravity: DVec3) -> Sim {
    let mut sim = Sim::with_core(CoreConfig {
        dt_s,
        gravity_m_s2: gravity,
        skin_factor: 0.5,
        max_overlap_ratio: 0.5,
        materials: vec![millet(), steel()],
    });
    sim.add_plugin(&ContactLawPlugin::<L>::new(params));
    sim
}

/// [`sim_with_law`] with `coh_frict` at Yade's defaults.
pub fn coh_frict_sim(dt_s: f64, gravity: DVec3) -> Sim {
    sim_with_law::<CohFrict>(CohFrictParams::default(), dt_s, gravity)
}

/// Relative closeness with an absolute floor.
pub fn assert_close(what: &str, got: f64, want: f64, rel: f64, abs: f64) {
    let tol = abs + rel * want.abs();
    assert!((got - want).abs() <= tol, "{what}: got {got:.17e}, want {want:.17e} (tolerance {tol:.3e})");
}

pub fn assert_vec_close(what: &str, got: DVec3, want: DVec3, rel: f64, abs: f64) {
    let tol = abs + rel * want.length();
    assert!((got - want).length() <= tol, "{what}: got {got:?}, want {want:?} (tolerance {tol:.3e})");
}

/// State of the real contact between particles i < j, if any: (geometry, force on j, history).
pub fn pair_contact<L: ContactLaw>(sim: &Sim, i: u32, j: u32) -> Option<(grist::collision::PairPoint, DVec3, L::History)> {
    let pc = sim.world.resource::<grist::collision::PairContacts>();
    let hist = sim.world.resource::<grist::contact_laws::ContactHistory<L>>();
    let slot = pc.find(i, j)?;
    Some((pc.contact[slot], pc.out[slot].force2, hist.pair[slot]))
}

/// Real wall contacts of particle p: (wall id, geometry, force on the particle, history).
pub fn wall_contacts<L: ContactLaw>(sim: &Sim, p: usize) -> Vec<(u16, grist::collision::ContactPoint, DVec3, L::History)> {
    let wc = sim.world.resource::<grist::collision::WallContacts>();
    let hist = sim.world.resource::<grist::contact_laws::ContactHistory<L>>();
    wc.of(p).filter(|&k| wc.touch[k].is_real()).map(|k| (wc.wall[k], wc.contact[k], wc.force[k], hist.wall[k])).collect()
}

/// `scenes/drum_slice.ron` with its deposition capped at `max_time_s`, written to `dir/slice_short.ron`
/// (for CLI tests where the bed itself is not the point).
pub fn short_slice(dir: &std::path::Path, max_time_s: f64) -> std::path::PathBuf {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/drum_slice.ron")).unwrap();
    let capped = format!("max_time_s: {max_time_s:?},");
    let text = text.replace("max_time_s: 6.0,", &capped);
    assert!(text.contains(&capped));
    let path = dir.join("slice_short.ron");
    std::fs::write(&path, text).unwrap();
    path
}
