//! Fuzz the scene loader: any text must either load into a valid scene or give a `SceneError` — never a
//! panic, a hang or an unbounded allocation. Valid small scenes go on to the derived quantities of
//! `grist check` and to building the simulation (walls, agitator, seeded particle cloud).
#![no_main]

use std::path::Path;

use grist::contact_laws::LawRegistry;
use grist::scene::{Scene, load::parse_scene};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let path = Path::new("fuzz.ron");
    let Ok(file) = parse_scene(text, path) else { return };
    let scene = Scene { file, path: path.to_path_buf() };
    let registry = LawRegistry::default();
    if !scene.validate(&registry).is_empty() {
        return;
    }
    let _ = grist::cli::describe_scene(&scene);
    let _ = scene.dt_s();
    if scene.file.particles.count <= 2000 {
        let _ = grist::protocol::build::build_sim(&scene, &registry);
    }
});
