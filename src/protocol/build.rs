//! Scene → simulation: materials, the core, the contact law chosen by name, drum walls, the agitator
//! and its parts, and the seeded particle cloud.

use glam::DVec3;

use crate::contact_laws::LawRegistry;
use crate::core::{CoreConfig, ParticleInit};
use crate::effects::EffectRegistry;
use crate::geometry::agitator::agitator_shapes;
use crate::geometry::drum::drum_shapes;
use crate::geometry::{Shape, WallKind};
use crate::particles::generate::{CloudSpec, generate_cloud};
use crate::scene::{Scene, SceneError};
use crate::sim::Sim;

/// Everything a scene adds to a simulation except the particles.
pub fn build_empty(scene: &Scene, registry: &LawRegistry) -> Result<Sim, SceneError> {
    let f = &scene.file;
    let materials = scene.materials();
    let mut sim = Sim::with_core(CoreConfig {
        dt_s: scene.dt_s(),
        gravity_m_s2: DVec3::from_array(f.gravity_m_s2),
        skin_factor: f.neighbor.skin_factor,
        max_overlap_ratio: f.safety.max_overlap_ratio,
        materials: materials.list.clone(),
    });
    let make = registry.get(&f.contact_law.name).ok_or_else(|| {
        SceneError::field(
            "contact_law.name",
            format!("unknown contact law {:?}; known: {}", f.contact_law.name, registry.names().join(", ")),
        )
        .in_file(&scene.path)
    })?;
    let law = make(&f.contact_law.params, &materials).map_err(|e| SceneError::field("contact_law.params", e).in_file(&scene.path))?;
    sim.add_plugin(law.as_ref());
    let effects = EffectRegistry::default();
    for (k, spec) in f.effects.iter().enumerate() {
        let field = format!("effects[{k}]");
        let effect = effects
            .get(&spec.name)
            .ok_or_else(|| SceneError::field(&field, format!("unknown effect {:?}", spec.name)).in_file(&scene.path))?;
        if let Some(plugin) = effect.plugin(spec.value, scene).map_err(|e| SceneError::field(&field, e).in_file(&scene.path))? {
            sim.add_plugin(plugin.as_ref());
        }
    }

    let drum_mat = scene.material_id(&f.drum.material);
    for shape in drum_shapes(&f.drum) {
        sim.spawn_wall(WallKind::Drum, shape, drum_mat);
    }
    if let Some(a) = &f.agitator {
        let mat = scene.material_id(&a.material);
        let agitator = sim.spawn_agitator();
        for (kind, shape) in agitator_shapes(a, f.drum.length_m) {
            sim.spawn_agitator_part(agitator, kind, shape, mat);
        }
    }
    Ok(sim)
}

/// Every wall and agitator part of the scene at agitator angle 0, world frame.
pub fn obstacle_shapes(scene: &Scene) -> Vec<Shape> {
    let f = &scene.file;
    let mut v = drum_shapes(&f.drum);
    if let Some(a) = &f.agitator {
        v.extend(agitator_shapes(a, f.drum.length_m).into_iter().map(|(_, s)| s));
    }
    v
}

/// The full simulation of a scene with its seeded particle cloud, ready to step.
pub fn build_sim(scene: &Scene, registry: &LawRegistry) -> Result<Sim, SceneError> {
    let f = &scene.file;
    let mut sim = build_empty(scene, registry)?;
    let obstacles = obstacle_shapes(scene);
    let cloud = generate_cloud(&CloudSpec {
        count: f.particles.count as usize,
        diameter_min_m: f.particles.diameter_min_m,
        diameter_max_m: f.particles.diameter_max_m,
        spacing_factor: f.particles.lattice_spacing_factor,
        seed: f.seed,
        length_m: f.drum.length_m,
        half_width_m: f.drum.trough_radius_m,
        cover_height_m: f.drum.cover_height_m,
        obstacles: &obstacles,
    })
    .map_err(|e| SceneError::field("particles.count", e).in_file(&scene.path))?;
    let mat = scene.material_id(&f.particles.material);
    let particles: Vec<ParticleInit> = cloud.iter().map(|s| ParticleInit::at(s.pos, s.radius_m, mat)).collect();
    sim.spawn_particles(&particles);
    sim.prepare().map_err(|e| SceneError::field("", e).in_file(&scene.path))?;
    Ok(sim)
}
