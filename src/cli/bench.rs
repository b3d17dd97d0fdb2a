//! `grist bench`: the whole-run benchmark (particle-steps per second of the mixing phase at each thread
//! count, alternating) and its scaling series (`--scaling`), appended to a CSV.

use super::{BenchArgs, bad_flag};
use crate::contact_laws::LawRegistry;
use crate::measurement::profile::{SETS, StepProfile};
use crate::protocol::{RunError, RunOptions, deposit_and_bond};
use crate::scene::{Scene, load_scene};

pub(super) fn bench(args: BenchArgs) -> Result<(), RunError> {
    let scene = load_scene(&args.scene)?;
    let registry = LawRegistry::default();
    if args.threads.contains(&0) {
        return Err(bad_flag("--threads", "thread counts must be >= 1".into()));
    }
    // the flags of `--scaling-alternate`, checked before the bed is deposited
    if args.scaling_alternate > 0 && args.scaling.as_ref().is_none_or(|sizes| sizes.len() < 2) {
        return Err(bad_flag(
            "--scaling-alternate",
            "applies to a scaling series of two sizes or more (it times the smallest against the largest): give --scaling A,B".into(),
        ));
    }
    if args.scaling_alternate > args.scaling_steps {
        return Err(bad_flag("--scaling-alternate", format!("must be at most --scaling-steps ({})", args.scaling_steps)));
    }
    let mut opts = RunOptions::from_scene(&scene);
    opts.cache_dir = Some(args.cache_dir.clone());
    opts.threads = Some(*args.threads.iter().max().unwrap_or(&1));
    let (mut sim, snap, _) = deposit_and_bond(&scene, &registry, &opts)?;
    if let Some(sizes) = &args.scaling {
        let bed = sim.world.resource::<crate::particles::ParticleCache>().clone();
        drop(sim);
        return bench_scaling(&scene, &registry, &bed, sizes, &args);
    }
    let n = snap.particles.len();
    let omega = 2.0 * std::f64::consts::PI * args.speed;
    let mut best = vec![f64::INFINITY; args.threads.len()];
    let side_by_side = *args.threads.iter().max().unwrap_or(&1);
    let mut at_once = if args.at_once && side_by_side >= 2 {
        (0..side_by_side).map(|_| crate::protocol::build_sim(&scene, &registry)).collect::<Result<Vec<_>, _>>()?
    } else {
        Vec::new()
    };
    let mut best_at_once = f64::INFINITY;
    let mut profiles = vec![StepProfile::default(); args.threads.len()];
    let mut step_minima: Vec<Vec<u64>> = vec![Vec::new(); args.threads.len()];
    let (mut rebuilds, mut timed) = (0u64, 0u64);
    for _ in 0..args.repeat.max(1) {
        for (k, &t) in args.threads.iter().enumerate() {
            snap.restore(&mut sim).map_err(RunError::Other)?;
            sim.set_threads(Some(t)).map_err(RunError::Other)?;
            sim.world.insert_resource(crate::protocol::scaling::bench_mixing(omega));
            sim.run_steps(200)?; // warm-up: contacts settle into the moving pattern, caches warm
            sim.world.resource_mut::<StepProfile>().start();
            let builds = sim.world.resource::<crate::collision::NeighborList>().builds;
            let t0 = std::time::Instant::now();
            sim.run_steps(args.steps)?;
            let took = t0.elapsed().as_secs_f64();
            rebuilds += sim.world.resource::<crate::collision::NeighborList>().builds - builds;
            timed += args.steps;
            let profile = sim.world.resource::<StepProfile>();
            fold_step_minima(&mut step_minima[k], &profile.step_ns);
            if took < best[k] {
                best[k] = took;
                profiles[k] = profile.clone();
            }
        }
        if !at_once.is_empty() {
            best_at_once = best_at_once.min(time_side_by_side(&mut at_once, &snap, omega, args.steps)?);
        }
    }
    let mut profile = sim.world.resource_mut::<StepProfile>();
    profile.enabled = false;
    let mut csv = String::new();
    let rss = crate::protocol::scaling::peak_rss_bytes().unwrap_or(0);
    println!(
        "{} particles, {} steps at {} rev/s, best of {}; a Verlet rebuild every {:.1} steps",
        n,
        args.steps,
        args.speed,
        args.repeat,
        timed as f64 / rebuilds.max(1) as f64
    );
    for (k, &t) in args.threads.iter().enumerate() {
        let rate = n as f64 * args.steps as f64 / best[k];
        println!(
            "threads {t}: {:.3} s, {:.3} M particle-steps/s, {:.1} µs/step, speed-up {:.2}",
            best[k],
            rate / 1e6,
            best[k] / args.steps as f64 * 1e6,
            best[0] / best[k]
        );
        csv += &format!("{},{},{},{},{},{},{}\n", scene.file.name, n, t, args.steps, best[k], rate, rss);
    }
    if !at_once.is_empty() {
        let k = args.threads.iter().position(|&t| t == side_by_side).expect("the largest count is in the list");
        let rate = (side_by_side * n) as f64 * args.steps as f64 / best_at_once;
        println!(
            "{side_by_side} simulations side by side, 1 thread each: {best_at_once:.3} s, {:.3} M particle-steps/s summed, {:.2} × one simulation on {side_by_side} threads",
            rate / 1e6,
            rate / (n as f64 * args.steps as f64 / best[k])
        );
    }
    if args.profile {
        print_profiles(&args.threads, &profiles);
        print_step_minima(&args.threads, &step_minima, n, args.repeat);
    }
    append_bench_csv(args.csv.as_deref(), &csv)
}

/// Keep, step by step, the shorter of `minima` and `steps` (\[ns\]; `minima` empty: the first run's).
/// Every repetition restores the same bed and runs the same steps bit for bit, so step k is the same work
/// in every repetition and its shortest time is the one the host disturbed least.
fn fold_step_minima(minima: &mut Vec<u64>, steps: &[u64]) {
    if minima.is_empty() {
        minima.extend_from_slice(steps);
    } else {
        for (m, &t) in minima.iter_mut().zip(steps) {
            *m = (*m).min(t);
        }
    }
}

/// `--profile`'s last lines: the steps' times summed with each step at its shortest over the repetitions.
/// On a shared host a vCPU stalled for tens of microseconds lands in a few per cent of the steps, on two
/// threads as a wait of the other: this sum leaves those out (and is therefore a bound from below, not a
/// throughput: the rates above are).
fn print_step_minima(threads: &[usize], minima: &[Vec<u64>], n: usize, repeat: usize) {
    if repeat < 2 || minima.iter().any(|m| m.is_empty()) {
        return;
    }
    println!("each step at its shortest of the {repeat} repetitions (the same steps, bit for bit), summed:");
    let sums: Vec<f64> = minima.iter().map(|m| m.iter().sum::<u64>() as f64 * 1e-9).collect();
    for ((&t, m), &sum) in threads.iter().zip(minima).zip(&sums) {
        println!(
            "threads {t}: {:.1} µs/step, {:.3} M particle-steps/s, speed-up {:.2}",
            sum / m.len() as f64 * 1e6,
            n as f64 * m.len() as f64 / sum / 1e6,
            sums[0] / sum
        );
    }
}

/// `grist bench --at-once`: every simulation restored from the bed and warmed up on its own thread, then
/// all step `steps` at once; the wall time from the common start to the last one's end \[s\].
fn time_side_by_side(sims: &mut [crate::Sim], snap: &crate::protocol::Snapshot, omega: f64, steps: u64) -> Result<f64, RunError> {
    let start = std::sync::Barrier::new(sims.len() + 1);
    std::thread::scope(|s| {
        let runs: Vec<_> = sims
            .iter_mut()
            .map(|sim| {
                let start = &start;
                s.spawn(move || -> Result<(), RunError> {
                    let ready = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        snap.restore(sim).map_err(RunError::Other)?;
                        sim.set_threads(Some(1)).map_err(RunError::Other)?;
                        sim.world.insert_resource(crate::protocol::scaling::bench_mixing(omega));
                        sim.run_steps(200).map_err(RunError::from) // the same warm-up as above
                    }));
                    start.wait(); // wait even after a failure or a panic, so the others are not stuck
                    ready.unwrap_or_else(|p| std::panic::resume_unwind(p))?;
                    sim.run_steps(steps)?;
                    Ok(())
                })
            })
            .collect();
        start.wait();
        let t0 = std::time::Instant::now();
        for r in runs {
            r.join().expect("a benchmark thread panicked")?;
        }
        Ok(t0.elapsed().as_secs_f64())
    })
}

/// The `--profile` table: µs per step of every schedule set (and its share), one column per thread count.
fn print_profiles(threads: &[usize], profiles: &[StepProfile]) {
    println!("time per step by schedule set, µs (share), best run of each thread count:");
    print!("{:>12}", "set");
    for &t in threads {
        print!(" | {:>17}", format!("{t} thread(s)"));
    }
    println!();
    for (s, (_, name)) in SETS.iter().enumerate() {
        print!("{name:>12}");
        for p in profiles {
            let us = p.per_set[s].as_secs_f64() / p.steps.max(1) as f64 * 1e6;
            print!(" | {us:9.1} ({:4.1} %)", 100.0 * p.per_set[s].as_secs_f64() / p.total().as_secs_f64().max(1e-12));
        }
        println!();
    }
}

/// Append rows to the benchmark CSV (header on a new file).
fn append_bench_csv(path: Option<&std::path::Path>, rows: &str) -> Result<(), RunError> {
    let Some(path) = path else { return Ok(()) };
    use std::io::Write;
    let new = !path.exists();
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| RunError::Other(format!("{}: {e}", path.display())))?;
    if new {
        let _ = writeln!(f, "scene,particles,threads,steps,seconds,particle_steps_per_s,peak_rss_bytes");
    }
    f.write_all(rows.as_bytes()).map_err(|e| RunError::Other(format!("{}: {e}", path.display())))
}

/// `grist bench --scaling`: the bed tiled to each size, every thread count measured alternately.
fn bench_scaling(
    scene: &Scene,
    registry: &LawRegistry,
    bed: &crate::particles::ParticleCache,
    sizes: &[usize],
    args: &BenchArgs,
) -> Result<(), RunError> {
    if args.scaling_steps == 0 {
        return Err(bad_flag("--scaling-steps", "must be at least 1".into()));
    }
    let mut sizes = sizes.to_vec();
    sizes.sort_unstable();
    let omega = 2.0 * std::f64::consts::PI * args.speed;
    let mut csv = String::new();
    println!(
        "scaling series: the {}-particle bed of {} tiled along the axis, {} rev/s, best of {}",
        bed.len(),
        scene.file.name,
        args.speed,
        args.repeat
    );
    println!("particles | threads | steps | M particle-steps/s | ns per particle-step | peak RSS MiB | bytes per particle");
    // Steps a size's simulation has run when its measurements end (the alternating rounds start the smallest
    // size's simulation anew and bring it to the same stretch of mixing).
    let steps_done = args.scaling_warmup + args.repeat.max(1) as u64 * args.threads.len() as u64 * (100 + args.scaling_steps);
    let mut largest = None;
    for &target in &sizes {
        // the last size's simulation goes before this one is built: one size at a time in memory
        drop(largest.take());
        // this size's peak memory, not the process's: the earlier sizes' freed memory is handed back first
        let own_peak = crate::protocol::scaling::restart_peak_rss();
        let (mut sim, n, copies) = mixing_at_size(scene, registry, bed, target, omega, args, args.scaling_warmup)?;
        let steps = args.scaling_steps;

        let mut best = vec![f64::INFINITY; args.threads.len()];
        let mut profiles = vec![StepProfile::default(); args.threads.len()];
        let (mut timed_steps, mut rebuilds) = (0u64, 0u64);
        for _ in 0..args.repeat.max(1) {
            for (k, &t) in args.threads.iter().enumerate() {
                sim.set_threads(Some(t)).map_err(RunError::Other)?;
                sim.run_steps(100)?; // warm-up at this thread count
                if args.profile {
                    sim.world.resource_mut::<StepProfile>().start();
                }
                let builds = sim.world.resource::<crate::collision::NeighborList>().builds;
                let t0 = std::time::Instant::now();
                sim.run_steps(steps)?;
                let took = t0.elapsed().as_secs_f64();
                if took < best[k] {
                    best[k] = took;
                    profiles[k] = sim.world.resource::<StepProfile>().clone();
                }
                rebuilds += sim.world.resource::<crate::collision::NeighborList>().builds - builds;
                timed_steps += steps;
            }
        }
        println!("{n:9} particles: a Verlet rebuild every {:.1} steps", timed_steps as f64 / rebuilds.max(1) as f64);
        {
            let list = sim.world.resource::<crate::collision::NeighborList>();
            let pc = sim.world.resource::<crate::collision::PairContacts>();
            let wc = sim.world.resource::<crate::collision::WallContacts>();
            println!(
                "{n:9} particles: per particle {:.2} candidate pairs, {:.2} pair contacts, {:.3} wall contacts",
                list.pairs.len() as f64 / n as f64,
                pc.count_real() as f64 / n as f64,
                wc.count_real() as f64 / n as f64
            );
            let census = crate::protocol::scaling::memory_census(&sim.world);
            let rss = crate::protocol::scaling::rss_bytes().unwrap_or(0) as usize;
            let listed: usize = census.iter().map(|c| c.1).sum();
            let parts: Vec<String> = census
                .iter()
                .chain(std::iter::once(&("the rest of the process", rss.saturating_sub(listed))))
                .map(|(what, b)| format!("{what} {:.0}", *b as f64 / n as f64))
                .collect();
            println!("{n:9} particles: bytes per particle now: {}", parts.join(", "));
        }
        let rss = crate::protocol::scaling::peak_rss_bytes().unwrap_or(0);
        if !own_peak {
            println!("{n:9} particles: the peak below is the process's so far (its high-water mark could not be reset)");
        }
        for (k, &t) in args.threads.iter().enumerate() {
            let rate = n as f64 * steps as f64 / best[k];
            println!(
                "{n:9} | {t:7} | {steps:5} | {:18.3} | {:20.1} | {:12.1} | {:.0}",
                rate / 1e6,
                1e9 / rate,
                rss as f64 / (1024.0 * 1024.0),
                rss as f64 / n as f64
            );
            csv += &format!("{}x{copies},{n},{t},{steps},{},{rate},{rss}\n", scene.file.name, best[k]);
        }
        if args.profile {
            sim.world.resource_mut::<StepProfile>().enabled = false;
            print_profiles(&args.threads, &profiles);
        }
        largest = Some((sim, n));
    }
    if let (Some((large, n_large)), true) = (largest.as_mut(), args.scaling_alternate > 0) {
        let (mut small, n_small, _) = mixing_at_size(scene, registry, bed, sizes[0], omega, args, steps_done)?;
        csv +=
            &alternate(&mut small, n_small, large, *n_large, &args.threads, args.scaling_steps, args.scaling_alternate, &scene.file.name)?;
    }
    append_bench_csv(args.csv.as_deref(), &csv)
}

/// The bed tiled to about `target` particles, mixing at `omega`, advanced `steps` steps on the largest thread count:
/// (simulation, particles, copies of the bed).
fn mixing_at_size(
    scene: &Scene,
    registry: &LawRegistry,
    bed: &crate::particles::ParticleCache,
    target: usize,
    omega: f64,
    args: &BenchArgs,
    steps: u64,
) -> Result<(crate::Sim, usize, usize), RunError> {
    let (mut sim, n, copies) = crate::protocol::scaling::tiled_mixing_sim(scene, bed, target, omega, registry)?;
    tracing::info!(copies, particles = n, left_out = copies * bed.len() - n, "tiled bed");
    sim.set_threads(Some(*args.threads.iter().max().unwrap_or(&1))).map_err(RunError::Other)?;
    sim.run_steps(steps)?;
    Ok((sim, n, copies))
}

/// `--scaling-alternate`: the smallest and the largest size's simulations take turns, `rounds` rounds of
/// `steps / rounds` steps each per thread count, both at the same stretch of mixing; prints each one's cost per
/// particle-step (its summed time over its summed particle-steps) and their ratio, and returns CSV rows.
#[allow(clippy::too_many_arguments)]
fn alternate(
    small: &mut crate::Sim,
    n_small: usize,
    large: &mut crate::Sim,
    n_large: usize,
    threads: &[usize],
    steps: u64,
    rounds: u64,
    scene: &str,
) -> Result<String, RunError> {
    let chunk = steps / rounds;
    println!("smallest and largest size taking turns, {rounds} rounds of {chunk} steps each:");
    let mut csv = String::new();
    for &t in threads {
        small.set_threads(Some(t)).map_err(RunError::Other)?;
        large.set_threads(Some(t)).map_err(RunError::Other)?;
        small.run_steps(100)?; // warm-up at this thread count, as in the series
        large.run_steps(100)?;
        let (mut t_small, mut t_large) = (0.0, 0.0);
        for _ in 0..rounds {
            for (sim, total) in [(&mut *small, &mut t_small), (&mut *large, &mut t_large)] {
                let t0 = std::time::Instant::now();
                sim.run_steps(chunk)?;
                *total += t0.elapsed().as_secs_f64();
            }
        }
        let ns = |secs: f64, n: usize| secs / (n as f64 * (chunk * rounds) as f64) * 1e9;
        let (a, b) = (ns(t_small, n_small), ns(t_large, n_large));
        println!(
            "  {t} thread(s): {n_small} particles {a:.1} ns per particle-step, {n_large} particles {b:.1} ns ({:+.1} %)",
            100.0 * (b / a - 1.0)
        );
        for (n, secs) in [(n_small, t_small), (n_large, t_large)] {
            let rate = n as f64 * (chunk * rounds) as f64 / secs;
            csv += &format!("{scene}-alternating,{n},{t},{},{secs},{rate},\n", chunk * rounds);
        }
    }
    Ok(csv)
}

#[cfg(test)]
mod tests {
    /// The fold keeps, step by step, the shortest time seen; the first run's times as they are.
    #[test]
    fn step_minima_are_elementwise() {
        let mut m = Vec::new();
        super::fold_step_minima(&mut m, &[5, 9, 4]);
        assert_eq!(m, [5, 9, 4]);
        super::fold_step_minima(&mut m, &[7, 2, 4]);
        super::fold_step_minima(&mut m, &[6, 3, 1]);
        assert_eq!(m, [5, 2, 1]);
    }
}
