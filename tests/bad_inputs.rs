//! Bad scenes: each file in tests/bad_inputs/ starts with `// expect: TEXT`; `grist check FILE` must exit
//! non-zero (not a panic) with an error naming the file and containing TEXT (a field path or a position).

use std::process::Command;

#[test]
fn every_bad_scene_gets_a_clear_error_and_a_nonzero_exit() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/bad_inputs");
    let mut files: Vec<_> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e == "ron")).collect();
    files.sort();
    assert!(files.len() >= 30, "the corpus holds {} files", files.len());
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let expect =
            text.lines().next().and_then(|l| l.strip_prefix("// expect: ")).unwrap_or_else(|| panic!("{}: no expect line", f.display()));
        let out = Command::new(env!("CARGO_BIN_EXE_grist")).arg("check").arg(f).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{}: exit {:?}, stderr {err}", f.display(), out.status.code());
        assert!(!err.contains("panicked"), "{}: panicked: {err}", f.display());
        let name = f.file_name().unwrap().to_string_lossy();
        assert!(err.contains(&*name), "{}: error does not name the file: {err}", f.display());
        assert!(err.contains(expect), "{}: error does not mention {expect:?}: {err}", f.display());
    }
}

/// Bad measurement files: `grist discover SCENE --measured FILE` must fail before any simulation, naming
/// the file (and line) and the problem given on the file's first line (`# expect: TEXT`).
#[test]
fn every_bad_measurement_file_gets_a_clear_error() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/bad_inputs");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/drum_twin.ron");
    let mut files: Vec<_> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e == "csv")).collect();
    files.sort();
    assert!(files.len() >= 8, "the corpus holds {} measurement files", files.len());
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let expect =
            text.lines().next().and_then(|l| l.strip_prefix("# expect: ")).unwrap_or_else(|| panic!("{}: no expect line", f.display()));
        let out = Command::new(env!("CARGO_BIN_EXE_grist")).args(["discover", scene, "--no-cache", "--measured"]).arg(f).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{}: exit {:?}, stderr {err}", f.display(), out.status.code());
        assert!(!err.contains("panicked"), "{}: panicked: {err}", f.display());
        let name = f.file_name().unwrap().to_string_lossy();
        assert!(err.contains(&*name) && err.contains(expect), "{}: error does not name the file and {expect:?}: {err}", f.display());
    }
}

#[test]
fn bad_cli_flags_are_errors_not_panics() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/drum_slice.ron");
    for (args, expect) in [
        (vec!["run", scene, "--speeds", "0,1"], "--speeds"),
        (vec!["run", scene, "--speeds", "-1"], "--speeds"),
        (vec!["run", scene, "--measure-revs", "0"], "--measure-revs"),
        (vec!["run", scene, "--threads", "0"], "--threads"),
        (vec!["run", "/nonexistent/scene.ron"], "cannot read"),
        (vec!["run", scene, "--vtk", "/tmp/grist-bad-vtk", "--vtk-every", "0"], "--vtk-every"),
        (vec!["run", scene, "--checkpoint-every", "-1"], "--checkpoint-every"),
        (vec!["resume", "/nonexistent/checkpoint.bin"], "cannot read checkpoint"),
        (vec!["plot", "/nonexistent/run"], "cannot read"),
        (vec!["discover", scene, "--effects", "rolling_resistance,shape_magic"], "--effects"),
        (vec!["discover", scene, "--parallel", "0"], "--parallel"),
        (vec!["discover", scene], "no `experiment` block"),
        (vec!["twin", scene, "--hide", "density_scale=9", "--out", "/tmp/grist-bad-twin"], "density_scale"),
        (vec!["twin", scene, "--hide", "density_scale", "--out", "/tmp/grist-bad-twin"], "EFFECT=VALUE"),
        (vec!["twin", scene, "--hide", "", "--noise", "-1", "--out", "/tmp/grist-bad-twin"], "--noise"),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_grist")).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(expect) && !err.contains("panicked"), "{args:?}: {err}");
    }
}
