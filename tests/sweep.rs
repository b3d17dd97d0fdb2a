//! Sweeps end to end on the small scene: `grist sweep` writes addressable cases, the Slurm script runs a case
//! when given an array index, the GNU parallel job list runs them all for real, and `grist collect` merges
//! the reports into one CSV whose numbers are each case's own. Bad `--set` paths and values are clear errors.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;

const GRIST: &str = env!("CARGO_BIN_EXE_grist");

fn grist(args: &[&str]) -> Output {
    Command::new(GRIST).args(args).output().unwrap()
}

fn ok(o: &Output) -> String {
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "failed: {}\n{out}", String::from_utf8_lossy(&o.stderr));
    out
}

fn fresh(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grist_sweep_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn power_of(report: &Path) -> f64 {
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(report).unwrap()).unwrap();
    r["speeds"][0]["power_w"].as_f64().unwrap()
}

#[test]
fn sweep_runs_with_slurm_script_and_gnu_parallel_and_collects() {
    let dir = fresh("grid");
    let scene = common::short_slice(&dir, 1.5);
    let sw = dir.join("sw");
    // Both axes act only while mixing, so all four cases share one bed.
    let out = ok(&grist(&[
        "sweep",
        scene.to_str().unwrap(),
        "--set",
        "mixing.damping=0,0.05",
        "--set",
        "effects.rolling_resistance=0,0.15",
        "--out",
        sw.to_str().unwrap(),
        "--emit",
        "parallel,slurm",
        "--",
        "--speeds",
        "1.2",
        // One revolution measured: over 0.2 rev the mean shaft power of this slice can be negative (the
        // bed gives back elastic energy; one realization gave −4.1 W), which is physics, not a sweep bug.
        "--spinup-revs",
        "0.25",
        "--measure-revs",
        "1",
    ]));
    assert!(out.contains("wrote 4 cases"), "{out}");
    let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(sw.join("sweep.json")).unwrap()).unwrap();
    let cases = m["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 4);
    // Last axis fastest: case 1 is damping 0, rolling 0.15.
    assert_eq!(cases[1]["settings"][0][1].as_f64(), Some(0.0));
    assert_eq!(cases[1]["settings"][1][1].as_f64(), Some(0.15));
    let c1 = std::fs::read_to_string(sw.join("case_001/scene.ron")).unwrap();
    assert!(c1.contains("name: \"rolling_resistance\"") && c1.contains("value: 0.15"), "{c1}");
    let c2 = ok(&grist(&["check", sw.join("case_002/scene.ron").to_str().unwrap()]));
    assert!(c2.contains("is valid"));

    // Slurm: the script parses, has one array task per case, and runs case 0 when given its index.
    let slurm = std::fs::read_to_string(sw.join("slurm.sh")).unwrap();
    assert!(slurm.contains("#SBATCH --array=0-3\n"), "{slurm}");
    assert!(slurm.contains("#SBATCH --cpus-per-task=1\n"));
    let syntax = Command::new("bash").args(["-n", sw.join("slurm.sh").to_str().unwrap()]).output().unwrap();
    assert!(syntax.status.success(), "bash -n slurm.sh: {}", String::from_utf8_lossy(&syntax.stderr));
    let no_index = Command::new("bash").arg(sw.join("slurm.sh")).env_remove("SLURM_ARRAY_TASK_ID").output().unwrap();
    assert!(!no_index.status.success() && String::from_utf8_lossy(&no_index.stderr).contains("SLURM_ARRAY_TASK_ID"));
    ok(&Command::new("bash").arg(sw.join("slurm.sh")).env("SLURM_ARRAY_TASK_ID", "0").output().unwrap());
    let p0_slurm = power_of(&sw.join("case_000/report.json"));

    // GNU parallel runs the job list for real (one line per case); without it, each line runs in sh.
    let jobs = std::fs::read_to_string(sw.join("jobs.txt")).unwrap();
    assert_eq!(jobs.lines().count(), 4);
    let has_parallel = Command::new("parallel").arg("--version").output().is_ok_and(|o| o.status.success());
    if has_parallel {
        let o = Command::new(sw.join("run_parallel.sh")).env("JOBS", "2").output().unwrap();
        assert!(o.status.success(), "run_parallel.sh: {}", String::from_utf8_lossy(&o.stderr));
        let log = std::fs::read_to_string(sw.join("parallel.log")).unwrap();
        assert_eq!(log.lines().count(), 5, "job log: header + 4 jobs\n{log}");
        for l in log.lines().skip(1) {
            assert_eq!(l.split('\t').nth(6), Some("0"), "a job failed: {l}");
        }
    } else {
        eprintln!("GNU parallel is not installed: running jobs.txt line by line with sh instead");
        for l in jobs.lines() {
            let o = Command::new("sh").args(["-c", l]).output().unwrap();
            assert!(o.status.success(), "{l}");
        }
    }
    // The case rerun under parallel reproduces the Slurm-run numbers bit for bit (same bed from the cache).
    assert_eq!(power_of(&sw.join("case_000/report.json")).to_bits(), p0_slurm.to_bits());

    let out = ok(&grist(&["collect", sw.to_str().unwrap()]));
    assert!(out.contains("4 rows from 4 cases"), "{out}");
    let csv = std::fs::read_to_string(sw.join("results.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&header[..4], &["case", "mixing.damping", "effects.rolling_resistance", "rev_per_s"]);
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 4);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[0], k.to_string());
        let p: f64 = r[col("power_w")].parse().unwrap();
        assert_eq!(p.to_bits(), power_of(&sw.join(format!("case_{k:03}/report.json"))).to_bits(), "row {k}");
        assert!(p > 0.0, "row {k}: power {p} W");
    }
    // Rolling resistance at the same damping adds power (effect signature, not just bookkeeping).
    let p = |k: usize| rows[k][col("power_w")].parse::<f64>().unwrap();
    assert!(p(1) > p(0) && p(3) > p(2), "rolling resistance should raise power: {:?}", (p(0), p(1), p(2), p(3)));

    // A missing report is listed, a corrupt one is an error naming the file.
    std::fs::remove_file(sw.join("case_003/report.json")).unwrap();
    let o = grist(&["collect", sw.to_str().unwrap()]);
    assert!(o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("1 case(s) have no report.json yet")
            && String::from_utf8_lossy(&o.stderr).contains(": 3")
    );
    std::fs::write(sw.join("case_002/report.json"), "{ truncated").unwrap();
    let o = grist(&["collect", sw.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("case_002/report.json: not a grist run report"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_sweeps_are_clear_errors() {
    let dir = fresh("bad");
    let scene = common::short_slice(&dir, 1.5);
    let s = scene.to_str().unwrap();
    let out = dir.join("sw");
    let o = out.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["--set", "mixing.dampin=0.1"], "mixing has no field \"dampin\""),
        (&["--set", "materials[5].friction_angle_deg=10"], "materials has 2 entries, index 5 is out of range"),
        (&["--set", "particles.count=many"], "particles.count"),
        (
            &["--set", "materials[0].friction_angle_deg=10,95"],
            "case 1 (materials[0].friction_angle_deg = 95): materials[0].friction_angle_deg: must be within [0, 90)",
        ),
        (&["--set", "effects.warp_drive=1"], "unknown effect"),
        (&["--set", "mixing.damping"], "expected PATH=V1,V2"),
        (&["--set", "mixing.damping=0", "--set", "mixing.damping=1"], "the same path is set twice"),
        (&["--set", "mixing.damping=0", "--emit", "pbs"], "--emit: unknown job list"),
        (&["--set", "mixing.damping=0", "--", "--case", "1"], "--case is set by the sweep itself"),
        (&["--set", "mixing.damping=0", "--", "--measure-revz", "1"], "run flags after `--`"),
    ];
    for (args, want) in cases {
        let mut a = vec!["sweep", s, "--out", o];
        a.extend_from_slice(args);
        let r = grist(&a);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(1), "{args:?} should fail with exit 1: {err}");
        assert!(err.contains(want), "{args:?}: expected {want:?} in: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    assert!(!out.join("sweep.json").exists(), "a failed sweep writes no manifest");
    // `--case` on a scene file, a sweep folder without `--case`, and a case out of range.
    ok(&grist(&["sweep", s, "--out", o, "--set", "mixing.damping=0,0.1"]));
    let again = grist(&["sweep", s, "--out", o, "--set", "mixing.damping=0.2"]);
    assert!(!again.status.success() && String::from_utf8_lossy(&again.stderr).contains("already holds a sweep"));
    let r = grist(&["run", s, "--case", "0"]);
    assert!(String::from_utf8_lossy(&r.stderr).contains("is not a sweep folder"));
    let r = grist(&["run", o]);
    assert!(String::from_utf8_lossy(&r.stderr).contains("is a sweep folder: give --case K"));
    let r = grist(&["run", o, "--case", "2"]);
    assert!(String::from_utf8_lossy(&r.stderr).contains("has 2 cases, numbered 0 to 1"), "{}", String::from_utf8_lossy(&r.stderr));
    let r = grist(&["collect", o]);
    assert!(!r.status.success() && String::from_utf8_lossy(&r.stderr).contains("none of the 2 cases has a report.json yet"));
    let _ = std::fs::remove_dir_all(&dir);
}
