//! Checkpoint / restart: a run stopped at a checkpoint and resumed gives the same bits as one that ran
//! through; stale, corrupt and foreign checkpoints are refused with a clear error.

use std::path::{Path, PathBuf};
use std::process::Command;

fn grist(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_grist")).args(args).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

fn tmp(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("checkpoint").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The physics of a report: per speed, power, torque and the torque trace, as bit patterns.
fn physics(dir: &Path) -> Vec<Vec<u64>> {
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    r["speeds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            let mut v: Vec<u64> = ["power_w", "torque_nm", "measure_time_s"].iter().map(|k| s[k].as_f64().unwrap().to_bits()).collect();
            v.push(s["bonds_at_end"].as_u64().unwrap());
            v.extend(s["torque_trace"].as_array().unwrap().iter().map(|p| p[1].as_f64().unwrap().to_bits()));
            v
        })
        .collect()
}

/// Run `scene` through, and again stopped at its first checkpoint (every `every` s) and resumed.
/// Returns the two output folders, the checkpoint and what `resume` printed.
fn through_and_resumed(scene: &str, name: &str, common: &[&str], every: &str) -> (PathBuf, PathBuf, PathBuf, String) {
    let through = tmp(&format!("{name}_through"));
    let mut a = vec!["run", scene, "--out", through.to_str().unwrap()];
    a.extend(common);
    let (code, out, err) = grist(&a);
    assert_eq!(code, 0, "{out}{err}");

    let stopped = tmp(&format!("{name}_stopped"));
    let mut a = vec!["run", scene, "--out", stopped.to_str().unwrap(), "--checkpoint-every", every, "--stop-after-checkpoint"];
    a.extend(common);
    let (code, _, err) = grist(&a);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("stopped after a checkpoint"), "{err}");
    let ckpt = stopped.join("checkpoint.bin");
    assert!(ckpt.exists() && !stopped.join("report.json").exists());

    let (code, out, err) = grist(&["resume", ckpt.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{out}{err}");
    (through, stopped, ckpt, out)
}

#[test]
fn a_resumed_run_is_bitwise_identical_and_bad_checkpoints_are_refused() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/drum_slice.ron");
    let cache = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("checkpoint-cache");
    let cache = cache.to_str().unwrap();
    let common = ["--speeds", "1.27,1.58", "--spinup-revs", "0.1", "--measure-revs", "0.2", "--quiet", "--cache-dir", cache];
    // one thread: the speeds one after another, the longer (1.27 rev/s) first
    let one: Vec<&str> = common.iter().copied().chain(["--threads", "1"]).collect();
    let (through, stopped, _, out) = through_and_resumed(scene, "plain1", &one, "0.03");
    assert!(out.contains("0 of 2 speeds done, 1.27 rev/s at step 838"), "{out}");
    assert_eq!(physics(&through), physics(&stopped), "the resumed run differs from the uninterrupted one");
    // two threads: both speeds at once; the checkpoint holds each one that had reached a checkpoint
    // when the first stopped the run (which one is first depends on timing, so the message varies)
    let two: Vec<&str> = common.iter().copied().chain(["--threads", "2"]).collect();
    let (through2, stopped, ckpt, out) = through_and_resumed(scene, "plain", &two, "0.03");
    assert!(out.contains("0 of 2 speeds done, 1.") && out.contains(" rev/s at step 838"), "{out}");
    assert_eq!(physics(&through2), physics(&stopped), "the resumed run of speeds at once differs from the uninterrupted one");
    assert_eq!(physics(&through), physics(&through2), "speeds at once differ from one after another");

    // a changed scene: stale
    let changed = stopped.join("changed.ron");
    std::fs::write(&changed, std::fs::read_to_string(scene).unwrap().replace("seed: 20240615", "seed: 20240616")).unwrap();
    let (code, _, err) = grist(&["resume", ckpt.to_str().unwrap(), "--scene", changed.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("stale checkpoint") && !err.contains("panicked"), "{err}");
    // truncated: corrupt
    let bytes = std::fs::read(&ckpt).unwrap();
    let cut = stopped.join("cut.bin");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let (code, _, err) = grist(&["resume", cut.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("corrupt or truncated") && !err.contains("panicked"), "{err}");
    // not a checkpoint at all
    let (code, _, err) = grist(&["resume", scene]);
    assert_eq!(code, 1);
    assert!(err.contains("not a grist checkpoint"), "{err}");
    // another format version
    let mut other = bytes.clone();
    other[8] = other[8].wrapping_add(1);
    let f = stopped.join("other.bin");
    std::fs::write(&f, other).unwrap();
    let (code, _, err) = grist(&["resume", f.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("checkpoint format"), "{err}");
}

/// With `capillary_cohesion`, a bridge outlives its contact: the checkpoint carries the bridged pairs, and
/// the resumed run is still bitwise identical (a resume that dropped them would differ in power).
#[test]
fn a_resumed_run_with_liquid_bridges_is_bitwise_identical() {
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/drum_slice.ron")).unwrap();
    let text = base.trim_end().strip_suffix(')').unwrap().to_string() + "    effects: [(name: \"capillary_cohesion\", value: 60.0)],\n)\n";
    let dir = tmp("capillary");
    let scene = dir.join("slice_capillary.ron");
    std::fs::write(&scene, text).unwrap();
    let scene = scene.to_str().unwrap();
    let cache = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("checkpoint-cache");
    let cache = cache.to_str().unwrap();
    let common = ["--speeds", "1.27", "--spinup-revs", "0.1", "--measure-revs", "0.3", "--quiet", "--cache-dir", cache];
    let (through, stopped, _, _) = through_and_resumed(scene, "capillary", &common, "0.1");
    assert_eq!(physics(&through), physics(&stopped), "the resumed run with bridges differs from the uninterrupted one");
}
