//! End to end through the CLI on the small scene: the report's schema, positive power growing with speed,
//! and a second run that takes the deposited bed from the cache and reproduces the numbers.

use std::process::Command;

mod common;

fn run(scene: &std::path::Path, out: &std::path::Path, cache: &std::path::Path) -> serde_json::Value {
    let o = Command::new(env!("CARGO_BIN_EXE_grist"))
        .args([
            "run",
            scene.to_str().unwrap(),
            "--speeds",
            "0.63,1.27",
            "--spinup-revs",
            "0.25",
            "--measure-revs",
            "1",
            "--quiet",
            "--threads",
            "2",
        ])
        .args(["--out", out.to_str().unwrap(), "--cache-dir", cache.to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "grist run failed: {}\n{stdout}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("rev/s") && stdout.contains("0.63") && stdout.contains("1.27"), "table: {stdout}");
    let text = std::fs::read_to_string(out.join("report.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

#[test]
fn run_reports_schema_and_power_growing_with_speed() {
    let dir = std::env::temp_dir().join(format!("grist_cli_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = common::short_slice(&dir, 0.5);
    let cache = dir.join("cache");
    let r = run(&scene, &dir.join("out1"), &cache);
    for key in ["particle_count", "bed_mass_kg", "fill_height_m", "fill_fraction"] {
        assert!(r["bed"][key].as_f64().is_some(), "bed.{key} missing: {r}");
    }
    assert_eq!(r["bed"]["particle_count"].as_u64(), Some(675));
    assert!(r["dt_s"].as_f64().unwrap() > 0.0);
    assert!(r["deposition"]["time_s"].as_f64().is_some() && r["deposition"]["final_unbalanced_force"].as_f64().is_some());
    let speeds = r["speeds"].as_array().unwrap();
    assert_eq!(speeds.len(), 2);
    for s in speeds {
        for key in ["rev_per_s", "power_w", "torque_nm"] {
            assert!(s[key].as_f64().is_some(), "speeds[].{key} missing");
        }
        // null with fewer than two 1-s windows (1 rev at 1.27 rev/s is 0.79 s)
        assert!(s["power_std_w"].is_f64() || (s["power_std_w"].is_null() && s["windows"].as_u64().unwrap() < 2), "power_std_w: {s}");
    }
    let p: Vec<f64> = speeds.iter().map(|s| s["power_w"].as_f64().unwrap()).collect();
    assert!(p[0] > 0.0 && p[1] > p[0], "power must be positive and grow with speed: {p:?}");
    // Bed mass of 675 spheres, d uniform in 9–11 mm, ρ = 2092: 675·ρ·π/6·E[d³] = 0.7468 kg (±3 % sampling).
    let m = r["bed"]["bed_mass_kg"].as_f64().unwrap();
    assert!((m / 0.7468 - 1.0).abs() < 0.03, "bed mass {m}");
    let csv = std::fs::read_to_string(dir.join("out1/power.csv")).unwrap();
    assert!(csv.starts_with("rev_per_s,power_w,power_std_w,torque_nm"), "{csv}");
    assert_eq!(csv.lines().count(), 3);

    // Second run: bed from the cache, same numbers.
    let r2 = run(&scene, &dir.join("out2"), &cache);
    assert_eq!(r2["deposition"]["from_cache"].as_bool(), Some(true));
    assert_eq!(r["speeds"][0]["power_w"], r2["speeds"][0]["power_w"]);
    assert_eq!(r["speeds"][1]["power_w"], r2["speeds"][1]["power_w"]);
    std::fs::remove_dir_all(&dir).ok();
}

/// `grist bench` on a short slice scene written to a fresh temporary folder named for `tag`, with `args`; the
/// folder (to remove at the end) and the standard output of a run that must succeed.
fn bench_short_slice(tag: &str, args: &[&str]) -> (std::path::PathBuf, String) {
    let dir = std::env::temp_dir().join(format!("grist_bench_{tag}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = common::short_slice(&dir, 0.2);
    let o = Command::new(env!("CARGO_BIN_EXE_grist"))
        .args(["bench", scene.to_str().unwrap()])
        .args(args)
        .args(["--cache-dir", dir.join("cache").to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "grist bench failed: {}\n{stdout}", String::from_utf8_lossy(&o.stderr));
    (dir, stdout)
}

/// `grist bench --profile` prints the time per step of every schedule set; the sets with work get time, and
/// together they are the step (the markers bracket the whole schedule; what lies outside is the step loop).
/// Best of three runs: a run in which the process lost the processor between two steps (outside every set) has
/// its sets short of its step (a fresh clone's CI failed so, 228.8 against 246.5 µs, while the machine was busy).
#[test]
fn bench_profile_lists_every_set() {
    let (dir, stdout) = bench_short_slice("profile", &["--steps", "300", "--repeat", "3", "--threads", "1", "--profile"]);
    // "threads 1: 0.123 s, … M particle-steps/s, 410.0 µs/step, speed-up 1.00"
    let line = stdout.lines().find(|l| l.starts_with("threads 1:")).expect("a result line");
    let step_us: f64 = line.split(", ").find(|f| f.ends_with("µs/step")).unwrap().trim_end_matches(" µs/step").parse().unwrap();
    let mut total = 0.0;
    for set in [
        "First",
        "Phase",
        "Gather",
        "Kinematics",
        "BroadPhase",
        "NarrowPhase",
        "Bonds",
        "Forces",
        "Effects",
        "Integrate",
        "Scatter",
        "Measure",
        "Last",
    ] {
        let row = stdout
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{set} |")))
            .unwrap_or_else(|| panic!("no row for {set}:\n{stdout}"));
        let us: f64 = row.split('|').nth(1).unwrap().split('(').next().unwrap().trim().parse().unwrap();
        if ["Gather", "NarrowPhase", "Forces", "Integrate", "Scatter"].contains(&set) {
            assert!(us > 0.0, "{set} took no time: {row}");
        }
        total += us;
    }
    assert!((total - step_us).abs() <= 0.05 * step_us, "sets sum to {total:.1} µs, the step took {step_us:.1} µs:\n{stdout}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `grist bench --profile --repeat R` also sums each step at its shortest over the R repetitions, per thread
/// count: never more than the best repetition's own time per step (each of its steps is one of the candidates),
/// and the rate it prints is the particles × steps over that sum.
#[test]
fn bench_profile_sums_each_step_at_its_shortest() {
    let (dir, stdout) = bench_short_slice("minima", &["--steps", "100", "--repeat", "2", "--threads", "1,2", "--profile"]);
    let header = stdout.lines().find(|l| l.contains(" particles, ")).unwrap_or_else(|| panic!("no header line:\n{stdout}"));
    let particles: f64 = header.split_whitespace().next().unwrap().parse().expect("the header starts with the particle count");
    let field = |line: &str, unit: &str| -> f64 {
        // the number just before the unit ("threads 1: 152.3 µs/step", "4.431 M particle-steps/s")
        let f = line.split(", ").find(|f| f.ends_with(unit)).unwrap_or_else(|| panic!("no {unit} in {line}"));
        f.trim_end_matches(unit).split_whitespace().last().unwrap().parse().unwrap()
    };
    let (head, tail) =
        stdout.split_once("each step at its shortest of the 2 repetitions").unwrap_or_else(|| panic!("no minima section:\n{stdout}"));
    for t in ["1", "2"] {
        let best = head.lines().find(|l| l.starts_with(&format!("threads {t}:"))).expect("a result line");
        let min =
            tail.lines().find(|l| l.starts_with(&format!("threads {t}:"))).unwrap_or_else(|| panic!("no minima line for {t}:\n{stdout}"));
        let (best_us, min_us) = (field(best, "µs/step"), field(min, "µs/step"));
        assert!(
            min_us > 0.0 && min_us <= best_us * 1.001,
            "threads {t}: steps at their shortest {min_us} µs, best run {best_us} µs:\n{stdout}"
        );
        let rate = field(min, "M particle-steps/s") * 1e6;
        let expect = particles / (min_us * 1e-6);
        assert!((rate - expect).abs() <= 2e-3 * expect, "threads {t}: rate {rate} against {expect} from the µs/step:\n{stdout}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// `grist bench --scaling A,B --scaling-alternate R` times the two sizes taking turns and prints each one's cost
/// per particle-step and their ratio (the ratio printed is the two costs' ratio); a count of rounds it cannot use
/// is refused with the flag named.
#[test]
fn bench_scaling_alternate_times_both_sizes_in_turns() {
    let dir = std::env::temp_dir().join(format!("grist_bench_alternate_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = common::short_slice(&dir, 0.2);
    let bench = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_grist"))
            .args(["bench", scene.to_str().unwrap(), "--scaling", "600,1300", "--repeat", "1", "--threads", "1"])
            .args(["--scaling-warmup", "10", "--scaling-steps", "20", "--cache-dir", dir.join("cache").to_str().unwrap()])
            .args(extra)
            .output()
            .unwrap()
    };
    let o = bench(&["--scaling-alternate", "4", "--csv", dir.join("s.csv").to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "grist bench failed: {}\n{stdout}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("4 rounds of 5 steps each"), "{stdout}");
    // "  1 thread(s): 675 particles 170.1 ns per particle-step, 1350 particles 180.2 ns (+5.9 %)"
    let line = stdout.lines().find(|l| l.trim_start().starts_with("1 thread(s):")).expect("an alternating result line");
    let nums: Vec<f64> =
        line.split(|ch: char| !(ch.is_ascii_digit() || ch == '.' || ch == '-' || ch == '+')).filter_map(|w| w.parse().ok()).collect();
    // [1, n_small, ns_small, n_large, ns_large, percent]
    assert_eq!(nums.len(), 6, "{line}");
    assert!(nums[1] < nums[3], "smallest first: {line}");
    assert!(nums[2] > 0.0 && nums[4] > 0.0, "{line}");
    assert!((100.0 * (nums[4] / nums[2] - 1.0) - nums[5]).abs() < 0.2, "the ratio printed is the costs' ratio: {line}");
    let csv = std::fs::read_to_string(dir.join("s.csv")).unwrap();
    assert_eq!(csv.lines().filter(|l| l.contains("-alternating,")).count(), 2, "{csv}");

    let o = bench(&["--scaling-alternate", "30"]);
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("--scaling-alternate") && stderr.contains("--scaling-steps"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
}
