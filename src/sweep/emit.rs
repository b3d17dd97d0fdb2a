//! Job lists for running a sweep's cases elsewhere: a GNU parallel job file and a Slurm job-array script.
//!
//! Every case is the same command, `grist run DIR --case K`, so a case can be rerun alone, on any
//! machine that has the sweep folder, and a failed case does not touch the others.

use std::path::{Path, PathBuf};

use super::Manifest;
use crate::protocol::report::write_atomic;

/// How the emitted jobs run.
#[derive(Clone, Debug)]
pub struct EmitOptions {
    /// The grist executable the jobs call (default: the one running now).
    pub grist: PathBuf,
    /// Threads per case (`grist run --threads`); the results do not depend on it.
    pub threads_per_case: usize,
    /// Extra `grist run` flags for every case (`--spinup-revs 0.5 --measure-revs 2`).
    pub run_args: Vec<String>,
    /// Bed cache shared by the cases (cases with the same bed deposit it once).
    pub cache_dir: PathBuf,
    /// Slurm wall-time limit per case, `HH:MM:SS`.
    pub slurm_time: String,
    /// Slurm partition, if the cluster needs one.
    pub slurm_partition: Option<String>,
}

/// Quote for a POSIX shell: bare when safe, single quotes otherwise.
pub fn sh_quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

fn case_command(dir: &Path, case: &str, o: &EmitOptions, threads: &str) -> String {
    let mut words = vec![
        sh_quote(&o.grist.display().to_string()),
        "run".into(),
        sh_quote(&dir.display().to_string()),
        "--case".into(),
        case.into(),
        "--threads".into(),
        threads.into(),
        "--cache-dir".into(),
        sh_quote(&o.cache_dir.display().to_string()),
        "--quiet".into(),
    ];
    words.extend(o.run_args.iter().map(|a| sh_quote(a)));
    words.join(" ")
}

/// Write `DIR/jobs.txt` (one command per case) and `DIR/run_parallel.sh`, which runs it with GNU parallel
/// (`JOBS` cases at once, a job log for `--resume-failed`). Returns the two paths.
pub fn emit_parallel(m: &Manifest, dir: &Path, o: &EmitOptions) -> Result<Vec<PathBuf>, String> {
    let mut jobs = String::new();
    for c in &m.cases {
        jobs += &format!(
            "{} > {} 2>&1\n",
            case_command(dir, &c.index.to_string(), o, &o.threads_per_case.to_string()),
            sh_quote(&dir.join(&c.dir).join("log.txt").display().to_string())
        );
    }
    let jobs_path = dir.join("jobs.txt");
    write_atomic(&jobs_path, jobs.as_bytes())?;
    let script = format!(
        "#!/bin/sh\n\
         # Run the {n} cases of this sweep with GNU parallel, JOBS at a time (default: cores / threads per case).\n\
         # Rerun with RESUME=1 to run only the cases that failed or did not run.\n\
         set -eu\n\
         JOBS=${{JOBS:-$(( $(nproc) / {t} > 0 ? $(nproc) / {t} : 1 ))}}\n\
         if [ \"${{RESUME:-0}}\" = 1 ]; then again=--resume-failed; else again=; fi\n\
         exec parallel --jobs \"$JOBS\" --joblog {log} $again --halt never :::: {jobs}\n",
        n = m.cases.len(),
        t = o.threads_per_case,
        log = sh_quote(&dir.join("parallel.log").display().to_string()),
        jobs = sh_quote(&jobs_path.display().to_string()),
    );
    let script_path = dir.join("run_parallel.sh");
    write_executable(&script_path, &script)?;
    Ok(vec![jobs_path, script_path])
}

/// Write `DIR/slurm.sh`: one job array, one task per case, `sbatch DIR/slurm.sh` to submit.
pub fn emit_slurm(m: &Manifest, dir: &Path, o: &EmitOptions) -> Result<Vec<PathBuf>, String> {
    if m.cases.is_empty() {
        return Err("the sweep has no cases".into());
    }
    let valid_time = o.slurm_time.split([':', '-']).all(|p| !p.is_empty() && p.chars().all(|c| c.is_ascii_digit()));
    if !valid_time {
        return Err(format!("--slurm-time: expected [D-]HH:MM:SS, got {:?}", o.slurm_time));
    }
    if dir.display().to_string().contains(char::is_whitespace) {
        return Err(format!(
            "--emit slurm: #SBATCH lines cannot quote paths; the sweep folder {:?} must not contain spaces",
            dir.display().to_string()
        ));
    }
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| format!("cannot create {}: {e}", logs.display()))?;
    let mut s = String::from("#!/bin/bash\n");
    s += &format!("#SBATCH --job-name=grist-sweep\n#SBATCH --array=0-{}\n", m.cases.len() - 1);
    s += &format!("#SBATCH --cpus-per-task={}\n#SBATCH --ntasks=1\n#SBATCH --time={}\n", o.threads_per_case, o.slurm_time);
    s += &format!("#SBATCH --output={}\n", logs.join("case_%a.out").display());
    if let Some(p) = &o.slurm_partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    s += &format!(
        "# {} cases of {} (see sweep.json). Submit: sbatch {}\n\
         # Rerun one case by hand: SLURM_ARRAY_TASK_ID=K bash {}\n\
         set -euo pipefail\n\
         : \"${{SLURM_ARRAY_TASK_ID:?run this script with sbatch, or set SLURM_ARRAY_TASK_ID}}\"\n\
         THREADS=\"${{SLURM_CPUS_PER_TASK:-{}}}\"\n",
        m.cases.len(),
        m.base_scene.display(),
        dir.join("slurm.sh").display(),
        dir.join("slurm.sh").display(),
        o.threads_per_case
    );
    s += &format!("exec {}\n", case_command(dir, "\"$SLURM_ARRAY_TASK_ID\"", o, "\"$THREADS\""));
    let path = dir.join("slurm.sh");
    write_executable(&path, &s)?;
    Ok(vec![path])
}

fn write_executable(path: &Path, text: &str) -> Result<(), String> {
    write_atomic(path, text.as_bytes())?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755)).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(())
}
