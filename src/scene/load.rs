//! Loading a scene: RON text → [`SceneFile`] (errors with line, column and field path) → validated [`Scene`].

use std::path::{Path, PathBuf};

use super::error::{Problems, SceneError};
use super::schema::{SceneFile, TimeStepSpec};
use crate::contact_laws::LawRegistry;
use crate::effects::EffectRegistry;
use crate::geometry::drum::drum_volume_m3;
use crate::materials::{Material, Materials};

/// The largest particle count a scene may ask for (about 20 GiB at ~1 KiB per particle).
pub const MAX_PARTICLES: u32 = 20_000_000;

/// A validated scene.
#[derive(Clone, Debug)]
pub struct Scene {
    pub file: SceneFile,
    /// Where it was read from (`<memory>` for scenes built in code).
    pub path: PathBuf,
}

/// Parse RON text. Syntax errors carry line and column; missing fields and wrong types also carry the
/// field path (`particles.diameter_min_m`).
pub fn parse_scene(text: &str, path: &Path) -> Result<SceneFile, SceneError> {
    let options = ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
    let mut de = ron::Deserializer::from_str_with_options(text, &options).map_err(|e| spanned(path, "", e))?;
    let file: SceneFile = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let field = e.path().to_string();
        let field = if field == "." || field == "?" { String::new() } else { field };
        let inner = e.into_inner();
        spanned(path, &field, de.span_error(inner))
    })?;
    de.end().map_err(|e| spanned(path, "", de.span_error(e)))?;
    Ok(file)
}

fn spanned(path: &Path, field: &str, e: ron::error::SpannedError) -> SceneError {
    SceneError {
        file: path.to_path_buf(),
        position: Some((e.position.line, e.position.col)),
        field: field.to_string(),
        message: e.code.to_string(),
    }
}

/// Read, parse and validate a scene file with grist's own laws.
pub fn load_scene(path: &Path) -> Result<Scene, SceneError> {
    load_scene_with(path, &LawRegistry::default())
}

/// Read, parse and validate a scene file, resolving the contact law in `registry`.
/// Returns the first problem; [`validate`] lists them all.
pub fn load_scene_with(path: &Path, registry: &LawRegistry) -> Result<Scene, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|e| SceneError {
        file: path.to_path_buf(),
        position: None,
        field: String::new(),
        message: format!("cannot read the scene file: {e}"),
    })?;
    let file = parse_scene(&text, path)?;
    let scene = Scene { file, path: path.to_path_buf() };
    match scene.validate(registry).into_iter().next() {
        Some(e) => Err(e.in_file(path)),
        None => Ok(scene),
    }
}

impl Scene {
    /// A scene built in code.
    pub fn from_file(file: SceneFile) -> Self {
        Self { file, path: PathBuf::from("<memory>") }
    }

    /// Materials in scene order (`MaterialId(k)` = k-th).
    pub fn materials(&self) -> Materials {
        Materials::new(self.file.materials.iter().map(Material::from_spec).collect())
    }

    /// Id of a material by name (validated scenes always resolve).
    pub fn material_id(&self, name: &str) -> u16 {
        self.materials().id(name).unwrap_or(0)
    }

    /// Yade's PWaveTimeStep for the scene's particles: r_min / √(E/ρ), r_min = diameter_min/2
    /// (a lower bound of the radii actually drawn, so the bound is conservative) \[s\].
    pub fn critical_dt_s(&self) -> f64 {
        let m = &self.materials().list[self.material_id(&self.file.particles.material) as usize];
        0.5 * self.file.particles.diameter_min_m / (m.young_modulus_pa / m.density_kg_m3).sqrt()
    }

    /// The time step this scene runs with \[s\].
    pub fn dt_s(&self) -> f64 {
        match self.file.time_step {
            TimeStepSpec::Critical { safety } => safety * self.critical_dt_s(),
            TimeStepSpec::Fixed { dt_s, .. } => dt_s,
        }
    }

    /// Every problem with the scene's values, each naming its field.
    pub fn validate(&self, registry: &LawRegistry) -> Vec<SceneError> {
        let f = &self.file;
        let mut p = Problems::default();
        p.require(!f.name.trim().is_empty(), "name", || "must not be empty".into());
        p.require(!f.materials.is_empty(), "materials", || "must list at least one material".into());
        for (k, m) in f.materials.iter().enumerate() {
            let at = |field: &str| format!("materials[{k}].{field}");
            p.require(!m.name.is_empty(), &at("name"), || "must not be empty".into());
            p.require(f.materials.iter().filter(|o| o.name == m.name).count() == 1, &at("name"), || {
                format!("duplicate material name {:?}", m.name)
            });
            p.positive(&at("density_kg_m3"), m.density_kg_m3);
            p.positive(&at("young_modulus_pa"), m.young_modulus_pa);
            p.within(&at("stiffness_ratio"), m.stiffness_ratio, 0.0, 10.0);
            p.require(m.friction_angle_deg.is_finite() && (0.0..90.0).contains(&m.friction_angle_deg), &at("friction_angle_deg"), || {
                format!("must be within [0, 90) degrees, got {}", m.friction_angle_deg)
            });
            p.non_negative(&at("normal_cohesion_pa"), m.normal_cohesion_pa);
            p.non_negative(&at("shear_cohesion_pa"), m.shear_cohesion_pa);
            p.non_negative(&at("alpha_kr"), m.alpha_kr);
            p.non_negative(&at("alpha_ktw"), m.alpha_ktw);
            p.require(m.eta_roll.is_finite(), &at("eta_roll"), || "must be finite".into());
            p.require(m.eta_twist.is_finite(), &at("eta_twist"), || "must be finite".into());
        }
        let known = |name: &str| f.materials.iter().any(|m| m.name == name);
        let names = || f.materials.iter().map(|m| m.name.as_str()).collect::<Vec<_>>().join(", ");
        for g in &f.gravity_m_s2 {
            p.require(g.is_finite(), "gravity_m_s2", || format!("must be finite, got {:?}", f.gravity_m_s2));
        }

        let d = &f.drum;
        p.positive("drum.length_m", d.length_m);
        p.positive("drum.trough_radius_m", d.trough_radius_m);
        p.positive("drum.cover_height_m", d.cover_height_m);
        p.require(known(&d.material), "drum.material", || format!("unknown material {:?}; known: {}", d.material, names()));
        if let Some(m) = f.materials.iter().find(|m| m.name == d.material) {
            p.require(!m.cohesive, "drum.material", || {
                format!("wall material {:?} must not be cohesive (it would glue particles to the walls, PHYSICS.md §4)", m.name)
            });
        }

        if let Some(a) = &f.agitator {
            p.positive("agitator.shaft_radius_m", a.shaft_radius_m);
            p.require(a.stations >= 1, "agitator.stations", || "must be at least 1".into());
            p.require(a.blades_per_station >= 1, "agitator.blades_per_station", || "must be at least 1".into());
            p.require(a.first_blade_angle_deg.is_finite(), "agitator.first_blade_angle_deg", || "must be finite".into());
            p.require(a.station_angle_step_deg.is_finite(), "agitator.station_angle_step_deg", || "must be finite".into());
            p.require(a.blade_inner_radius_m > a.shaft_radius_m, "agitator.blade_inner_radius_m", || {
                format!("must exceed the shaft radius {} m, got {}", a.shaft_radius_m, a.blade_inner_radius_m)
            });
            p.require(a.blade_outer_radius_m > a.blade_inner_radius_m, "agitator.blade_outer_radius_m", || {
                format!("must exceed blade_inner_radius_m {} m, got {}", a.blade_inner_radius_m, a.blade_outer_radius_m)
            });
            let reach = d.trough_radius_m.min(d.cover_height_m);
            p.require(a.blade_outer_radius_m < reach, "agitator.blade_outer_radius_m", || {
                format!(
                    "blades would cut the drum: tip radius {} m must be below min(trough radius, cover height) = {reach} m",
                    a.blade_outer_radius_m
                )
            });
            p.positive("agitator.blade_width_m", a.blade_width_m);
            p.positive("agitator.arm_width_m", a.arm_width_m);
            p.require(a.blade_tilt_deg.is_finite() && a.blade_tilt_deg.abs() < 89.0, "agitator.blade_tilt_deg", || {
                format!("must be within (-89, 89) degrees, got {}", a.blade_tilt_deg)
            });
            let half_axial = 0.5 * a.blade_width_m * a.blade_tilt_deg.to_radians().cos().abs();
            let spacing = d.length_m / a.stations.max(1) as f64;
            p.require(2.0 * half_axial <= spacing, "agitator.blade_width_m", || {
                format!(
                    "blades of neighbouring stations overlap: axial extent {:.4} m exceeds the station spacing {spacing:.4} m",
                    2.0 * half_axial
                )
            });
            p.require(known(&a.material), "agitator.material", || format!("unknown material {:?}; known: {}", a.material, names()));
            if let Some(m) = f.materials.iter().find(|m| m.name == a.material) {
                p.require(!m.cohesive, "agitator.material", || format!("agitator material {:?} must not be cohesive", m.name));
            }
        }

        let s = &f.particles;
        p.require(s.count >= 1, "particles.count", || "must be at least 1".into());
        p.require(s.count <= MAX_PARTICLES, "particles.count", || {
            format!("must be at most {MAX_PARTICLES} (grist's limit: about 1 KiB of memory per particle), got {}", s.count)
        });
        p.positive("particles.diameter_min_m", s.diameter_min_m);
        p.require(s.diameter_max_m.is_finite() && s.diameter_max_m >= s.diameter_min_m, "particles.diameter_max_m", || {
            format!("must be finite and >= diameter_min_m ({}), got {}", s.diameter_min_m, s.diameter_max_m)
        });
        p.require(s.diameter_max_m < d.trough_radius_m, "particles.diameter_max_m", || {
            format!("particles of {} m do not fit in a trough of radius {} m", s.diameter_max_m, d.trough_radius_m)
        });
        p.require(s.lattice_spacing_factor.is_finite() && s.lattice_spacing_factor >= 1.0, "particles.lattice_spacing_factor", || {
            format!("must be >= 1 (spheres must not overlap at generation), got {}", s.lattice_spacing_factor)
        });
        if s.diameter_max_m > 0.0 && s.lattice_spacing_factor >= 1.0 {
            use crate::particles::generate::{MAX_LATTICE_SITES, lattice_sites};
            let sites = lattice_sites(d.length_m, d.trough_radius_m, d.cover_height_m, s.diameter_max_m, s.lattice_spacing_factor);
            p.require(sites <= MAX_LATTICE_SITES, "particles.diameter_max_m", || {
                format!(
                    "{} m particles need a generation lattice of {sites:.3e} sites in this drum (more than {MAX_LATTICE_SITES:.0e}); \
                     use larger particles or a smaller drum",
                    s.diameter_max_m
                )
            });
        }
        p.require(known(&s.material), "particles.material", || format!("unknown material {:?}; known: {}", s.material, names()));
        if known(&s.material) && s.diameter_min_m > 0.0 {
            let solid = s.count as f64 * std::f64::consts::PI / 6.0 * s.diameter_max_m.powi(3);
            let vol = drum_volume_m3(d);
            p.require(solid < 0.5 * vol, "particles.count", || {
                format!(
                    "{} particles of up to {} m ({solid:.4e} m³ solid) cannot fit loosely in the drum ({vol:.4e} m³)",
                    s.count, s.diameter_max_m
                )
            });
        }

        match registry.get(&f.contact_law.name) {
            None => p.errors.push(SceneError::field(
                "contact_law.name",
                format!("unknown contact law {:?}; known: {}", f.contact_law.name, registry.names().join(", ")),
            )),
            Some(make) => {
                if let Err(e) = make(&f.contact_law.params, &self.materials()) {
                    p.errors.push(SceneError::field("contact_law.params", e));
                }
            }
        }

        match f.time_step {
            TimeStepSpec::Critical { safety } => {
                p.require(safety.is_finite() && safety > 0.0 && safety <= 1.0, "time_step.Critical.safety", || {
                    format!("must be within (0, 1], got {safety}")
                })
            }
            TimeStepSpec::Fixed { dt_s, force } => {
                p.positive("time_step.Fixed.dt_s", dt_s);
                if known(&s.material) && s.diameter_min_m > 0.0 {
                    let crit = self.critical_dt_s();
                    p.require(force || dt_s <= crit, "time_step.Fixed.dt_s", || {
                        format!("{dt_s:.4e} s is above the critical P-wave step {crit:.4e} s (set force: true to run anyway)")
                    });
                }
            }
        }
        p.positive("neighbor.skin_factor", f.neighbor.skin_factor);

        let dep = &f.deposition;
        p.require(dep.damping.is_finite() && (0.0..1.0).contains(&dep.damping), "deposition.damping", || {
            format!("must be within [0, 1), got {}", dep.damping)
        });
        p.positive("deposition.unbalanced_force_target", dep.unbalanced_force_target);
        p.positive("deposition.max_time_s", dep.max_time_s);
        p.require(dep.check_every_steps >= 1, "deposition.check_every_steps", || "must be at least 1".into());

        let mix = &f.mixing;
        p.require(!mix.speeds_rev_per_s.is_empty(), "mixing.speeds_rev_per_s", || "must list at least one speed".into());
        check_speeds(&mut p, "mixing.speeds_rev_per_s", &mix.speeds_rev_per_s);
        check_speeds(&mut p, "mixing.all_speeds_rev_per_s", &mix.all_speeds_rev_per_s);
        p.require(mix.damping.is_finite() && (0.0..1.0).contains(&mix.damping), "mixing.damping", || {
            format!("must be within [0, 1), got {}", mix.damping)
        });
        p.non_negative("mixing.spinup_revs", mix.spinup_revs);
        p.positive("mixing.measure_revs", mix.measure_revs);
        p.positive("mixing.window_s", mix.window_s);
        p.require(mix.paper_filter_max_w > mix.paper_filter_min_w, "mixing.paper_filter_max_w", || "must exceed paper_filter_min_w".into());
        p.positive("mixing.paper_protocol_time_s", mix.paper_protocol_time_s);

        p.positive("safety.max_overlap_ratio", f.safety.max_overlap_ratio);
        p.positive("safety.max_kinetic_energy_factor", f.safety.max_kinetic_energy_factor);

        if let Some(e) = &f.experiment {
            p.require(!e.points.is_empty(), "experiment.points", || "must list at least one point".into());
            if let Some(fr) = e.fill_fraction {
                p.require(fr.is_finite() && fr > 0.0 && fr <= 1.0, "experiment.fill_fraction", || {
                    format!("must be within (0, 1], got {fr}")
                });
            }
            if let Some(m) = e.bed_mass_kg {
                let min = crate::discovery::measured::MIN_MASS_KG;
                p.require(m.is_finite() && m >= min, "experiment.bed_mass_kg", || format!("must be a finite number ≥ {min} kg, got {m}"));
            }
            if let Some(s) = e.bed_mass_std_kg {
                p.positive("experiment.bed_mass_std_kg", s);
                p.require(e.bed_mass_kg.is_some(), "experiment.bed_mass_std_kg", || "is given without experiment.bed_mass_kg".into());
            }
            let speeds: Vec<f64> = e.points.iter().map(|x| x.rev_per_s).collect();
            check_speeds(&mut p, "experiment.points", &speeds);
            for (k, pt) in e.points.iter().enumerate() {
                p.require(pt.measured_power_w.is_finite(), &format!("experiment.points[{k}].measured_power_w"), || "must be finite".into());
                if let Some(s) = pt.measured_power_std_w {
                    p.positive(&format!("experiment.points[{k}].measured_power_std_w"), s);
                }
            }
            // other conditions: at measured speeds, each once
            for (list, field) in [(&e.dry_points, "experiment.dry_points"), (&e.shaft_points, "experiment.shaft_points")] {
                for (k, pt) in list.iter().enumerate() {
                    let at = |f: &str| format!("{field}[{k}].{f}");
                    p.require(speeds.contains(&pt.rev_per_s), &at("rev_per_s"), || {
                        format!("{} rev/s is not one of experiment.points' speeds", pt.rev_per_s)
                    });
                    p.require(!list[..k].iter().any(|q| q.rev_per_s == pt.rev_per_s), &at("rev_per_s"), || {
                        format!("{} rev/s is listed twice", pt.rev_per_s)
                    });
                    p.require(pt.measured_power_w.is_finite(), &at("measured_power_w"), || "must be finite".into());
                    if let Some(s) = pt.measured_power_std_w {
                        p.positive(&at("measured_power_std_w"), s);
                    }
                }
            }
        }
        let effects = EffectRegistry::default();
        for (k, spec) in f.effects.iter().enumerate() {
            let at = |field: &str| format!("effects[{k}].{field}");
            match effects.get(&spec.name) {
                None => p
                    .errors
                    .push(SceneError::field(at("name"), format!("unknown effect {:?}; known: {}", spec.name, effects.names().join(", ")))),
                Some(e) => {
                    let par = e.param();
                    p.require(par.contains(spec.value), &at("value"), || {
                        format!("{} {} must be within [{}, {}] {}, got {}", spec.name, par.name, par.min, par.max, par.unit, spec.value)
                    });
                    p.require(f.effects[..k].iter().all(|o| o.name != spec.name), &at("name"), || {
                        format!("effect {:?} listed twice", spec.name)
                    });
                    if par.contains(spec.value)
                        && let Err(msg) = e.plugin(spec.value, self)
                    {
                        p.errors.push(SceneError::field(at("value"), msg));
                    }
                }
            }
        }
        p.errors.into_iter().map(|e| e.in_file(&self.path)).collect()
    }
}

/// Speeds must be finite, > 0, and strictly increasing (a sweep, without repeats).
fn check_speeds(p: &mut Problems, field: &str, v: &[f64]) {
    for (k, s) in v.iter().enumerate() {
        p.require(s.is_finite() && *s > 0.0, &format!("{field}[{k}]"), || format!("speeds must be finite and > 0 rev/s, got {s}"));
    }
    for k in 1..v.len() {
        p.require(v[k] > v[k - 1], &format!("{field}[{k}]"), || format!("speeds must increase strictly, got {} after {}", v[k], v[k - 1]));
    }
}
