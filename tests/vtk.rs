//! VTK output: the files of a short mixing run parse back with the right counts and values.

use grist::contact_laws::LawRegistry;
use grist::particles::ParticleCache;
use grist::protocol::{RunOptions, deposit_and_bond, mix_at};
use grist::scene::load_scene;

/// The values of the `<DataArray … Name="name" …>` element of a VTK XML file.
fn data_array(xml: &str, name: &str) -> Vec<f64> {
    let tag = format!("Name=\"{name}\"");
    let start = xml.find(&tag).unwrap_or_else(|| panic!("no DataArray {name}"));
    let body = &xml[start..];
    let open = body.find('>').unwrap() + 1;
    let close = body.find("</DataArray>").unwrap();
    body[open..close].split_whitespace().map(|v| v.parse::<f64>().unwrap()).collect()
}

fn attribute(xml: &str, name: &str) -> usize {
    let tag = format!("{name}=\"");
    let s = xml.find(&tag).unwrap() + tag.len();
    xml[s..s + xml[s..].find('"').unwrap()].parse().unwrap()
}

#[test]
fn vtk_frames_hold_the_particles_and_the_rotating_surfaces() {
    let mut scene = load_scene(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/drum_slice.ron"))).unwrap();
    scene.file.deposition.max_time_s = 0.1;
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("vtk");
    let _ = std::fs::remove_dir_all(&dir);
    let mut opts = RunOptions::from_scene(&scene);
    opts.spinup_revs = 0.0;
    opts.measure_revs = 0.02;
    opts.vtk_dir = Some(dir.clone());
    opts.vtk_every_s = 0.005;
    let (mut sim, snap, _) = deposit_and_bond(&scene, &LawRegistry::default(), &opts).unwrap();
    let r = mix_at(&mut sim, &scene, &snap, 1.27, &opts).unwrap();
    // a frame every 0.005 s of mixing, plus the final state
    let every = (0.005 / scene.dt_s()).round() as u64;
    let frames = r.steps.div_ceil(every) as usize;
    assert!(frames >= 3, "{frames} frames");

    let pvd = std::fs::read_to_string(dir.join("mix_1.27.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet").count(), 2 * frames, "particles and surfaces per frame");
    let last = format!("mix_1.27_particles_{:05}.vtu", frames);
    assert!(pvd.contains(&last));

    // the last frame is the final state of the run
    let vtu = std::fs::read_to_string(dir.join(&last)).unwrap();
    let c = sim.world.resource::<ParticleCache>();
    let n = c.len();
    assert_eq!(attribute(&vtu, "NumberOfPoints"), n);
    let radius = data_array(&vtu, "radius");
    let points = data_array(&vtu, "points");
    let vel = data_array(&vtu, "velocity");
    let bonds = data_array(&vtu, "bonds");
    let contacts = data_array(&vtu, "contacts");
    assert_eq!((radius.len(), points.len(), vel.len(), bonds.len(), contacts.len()), (n, 3 * n, 3 * n, n, n));
    for p in 0..n {
        assert!((radius[p] - c.radius[p]).abs() <= 1e-9 * c.radius[p]);
        for k in 0..3 {
            assert!((points[3 * p + k] - c.pos[p][k]).abs() <= 1e-9 * c.pos[p][k].abs() + 1e-15);
            assert!((vel[3 * p + k] - c.vel[p][k]).abs() <= 1e-9 * c.vel[p][k].abs() + 1e-15);
        }
        assert!(bonds[p] <= contacts[p]);
    }
    // every bond is counted at both ends
    let law = *sim.world.resource::<grist::contact_laws::ActiveLaw>();
    assert_eq!(bonds.iter().sum::<f64>() as usize, 2 * (law.count_bonds)(&sim.world));
    assert!(contacts.iter().sum::<f64>() > 0.0, "the grains touch (bed, walls, blades)");

    // surfaces: the agitator turns between frames, the drum does not
    let s0 = std::fs::read_to_string(dir.join("mix_1.27_surfaces_00001.vtp")).unwrap();
    let s1 = std::fs::read_to_string(dir.join(format!("mix_1.27_surfaces_{:05}.vtp", frames))).unwrap();
    assert!(attribute(&s0, "NumberOfPolys") > 100);
    let (p0, p1) = (data_array(&s0, "points"), data_array(&s1, "points"));
    assert_eq!(p0.len(), p1.len());
    let moved = p0.chunks(3).zip(p1.chunks(3)).filter(|(a, b)| a != b).count();
    assert!(moved > 0 && moved < p0.len() / 3, "only agitator vertices move ({moved} of {})", p0.len() / 3);
    // a moved vertex keeps its distance from the axis (a rotation about x)
    for (a, b) in p0.chunks(3).zip(p1.chunks(3)).filter(|(a, b)| a != b) {
        assert!((a[0] - b[0]).abs() < 1e-12);
        assert!(((a[1] * a[1] + a[2] * a[2]).sqrt() - (b[1] * b[1] + b[2] * b[2]).sqrt()).abs() < 1e-9);
    }
}
