//! `grist sweep` and `grist run DIR --case K`: the command-line side of [`crate::sweep`].

use std::path::PathBuf;

use clap::Parser;

use super::{Cli, RunArgs, SweepArgs, bad_flag};
use crate::protocol::RunError;
use crate::scene::{Scene, load_scene};

pub(super) fn sweep(args: SweepArgs) -> Result<(), String> {
    let base = load_scene(&args.scene).map_err(|e| e.to_string())?;
    let axes = args.set.iter().map(|s| crate::sweep::parse_axis(s)).collect::<Result<Vec<_>, _>>()?;
    if args.threads_per_case == 0 {
        return Err("--threads-per-case: must be at least 1".into());
    }
    for e in &args.emit {
        if !matches!(e.as_str(), "parallel" | "slurm") {
            return Err(format!("--emit: unknown job list {e:?}; expected parallel or slurm"));
        }
    }
    // Validate the run flags now rather than in every job.
    let mut probe = vec!["grist".to_string(), "run".into(), args.scene.display().to_string()];
    probe.extend(args.run_args.iter().cloned());
    if let Err(e) = Cli::try_parse_from(&probe) {
        return Err(format!("run flags after `--`: {}", e.to_string().lines().next().unwrap_or("invalid")));
    }
    for reserved in ["--case", "--out", "--threads", "--cache-dir"] {
        if args.run_args.iter().any(|a| a == reserved || a.starts_with(&format!("{reserved}="))) {
            return Err(format!("run flags after `--`: {reserved} is set by the sweep itself"));
        }
    }
    let m = crate::sweep::write_sweep(&base, &axes, &args.out)?;
    let dir = std::fs::canonicalize(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    println!("wrote {} cases to {} ({})", m.cases.len(), dir.display(), crate::sweep::MANIFEST);
    for c in &m.cases {
        println!("  {} {}", c.dir, crate::sweep::describe(&c.settings));
    }
    let grist = match &args.grist {
        Some(g) => g.clone(),
        None => std::env::current_exe().map_err(|e| format!("cannot find the grist executable: {e}; pass --grist"))?,
    };
    let o = crate::sweep::emit::EmitOptions {
        grist,
        threads_per_case: args.threads_per_case,
        run_args: args.run_args.clone(),
        cache_dir: match &args.cache_dir {
            Some(c) => std::path::absolute(c).map_err(|e| format!("{}: {e}", c.display()))?,
            None => dir.join("cache"),
        },
        slurm_time: args.slurm_time.clone(),
        slurm_partition: args.slurm_partition.clone(),
    };
    for e in &args.emit {
        let files = match e.as_str() {
            "parallel" => crate::sweep::emit::emit_parallel(&m, &dir, &o)?,
            _ => crate::sweep::emit::emit_slurm(&m, &dir, &o)?,
        };
        println!("wrote {}", files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", "));
    }
    if args.emit.is_empty() {
        println!("run a case with: grist run {} --case K; then grist collect {}", dir.display(), dir.display());
    }
    Ok(())
}

/// The scene and output folder of `grist run`: a scene file, or case K of a sweep folder.
pub(super) fn run_target(args: &RunArgs) -> Result<(Scene, PathBuf), RunError> {
    let is_sweep = args.scene.is_dir() || args.scene.file_name().is_some_and(|n| n == crate::sweep::MANIFEST);
    match (args.case, is_sweep) {
        (None, false) => Ok((load_scene(&args.scene)?, args.out.clone().unwrap_or_else(|| PathBuf::from("out")))),
        (None, true) => Err(RunError::Other(format!("{} is a sweep folder: give --case K", args.scene.display()))),
        (Some(_), false) => Err(bad_flag("--case", format!("{} is not a sweep folder written by `grist sweep`", args.scene.display()))),
        (Some(k), true) => {
            let (m, dir) = crate::sweep::Manifest::load(&args.scene).map_err(RunError::Other)?;
            let case = m.case(k, &dir).map_err(RunError::Other)?;
            let case_dir = dir.join(&case.dir);
            Ok((load_scene(&case_dir.join("scene.ron"))?, args.out.clone().unwrap_or(case_dir)))
        }
    }
}
