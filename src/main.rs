//! `grist` binary: parse the command line, run, print errors and exit non-zero on failure.

use clap::Parser;

fn main() {
    stop_unless_the_cpu_runs_this_build();
    keep_the_heap_small();
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()))
        .with_writer(std::io::stderr)
        .init();
    let cli = grist::cli::Cli::parse();
    if let Err(e) = grist::cli::run_cli(cli) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

/// glibc raises its mmap threshold each time a large block is freed (up to 32 MiB), after which the
/// per-rebuild contact arrays of a large run come from the heap and their freed space stays resident:
/// 0.9 KiB per particle of slack at 2.5·10⁵ particles in the scaling bench. A fixed 1 MiB threshold keeps
/// every array above it in its own mapping, returned to the OS when freed (1206 instead of 2807 bytes per
/// particle, together with the compact contact lists), while the drum's arrays (< 1 MiB) stay on the heap:
/// with 128 KiB they were mapped afresh at every rebuild, 6× the page faults and a lower 2-thread speed-up.
/// One heap (arena) for all threads: with a second one for the worker thread, each held its own freed blocks
/// (20–27 bytes per particle more at the peak of the 2.5·10⁵-particle bench); a step allocates a handful of
/// blocks, so the shared heap's lock costs nothing measurable. Measured in BENCHMARKS.md.
fn keep_the_heap_small() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; it is called before any thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 1 << 20);
        libc::mallopt(libc::M_ARENA_MAX, 1);
    }
}

/// The build targets x86-64-v3 (`.cargo/config.toml`): on a CPU without its instructions the program would
/// die of an illegal instruction somewhere in a run. Checked first, out of line, with integer code and plain
/// system calls only (a formatted message could itself use the instructions it reports missing). Not with
/// `is_x86_feature_detected!`: it answers `true` at compile time for every feature the build enables, which
/// made the whole check vanish from the binary (tried; the disassembly of `main` had no `cpuid`).
#[inline(never)]
fn stop_unless_the_cpu_runs_this_build() {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    {
        use std::arch::x86_64::{__cpuid, __cpuid_count, _xgetbv};
        let bit = |word: u32, b: u32| word & (1 << b) != 0;
        // Leaves 7 and 0x8000_0001 are read only where the CPU reports them (max_leaf, max_ext).
        let (leaf1, max_leaf, max_ext) = (__cpuid(1), __cpuid(0).eax, __cpuid(0x8000_0000).eax);
        // FMA, MOVBE, OSXSAVE, AVX, F16C
        let mut ok = [12, 22, 27, 28, 29].iter().all(|&b| bit(leaf1.ecx, b));
        // SAFETY: xgetbv is enabled by the OS where OSXSAVE is set (checked just before).
        ok = ok && unsafe { _xgetbv(0) } & 0b110 == 0b110; // the OS saves the AVX registers
        ok = ok && max_leaf >= 7 && [3, 5, 8].iter().all(|&b| bit(__cpuid_count(7, 0).ebx, b)); // BMI1, AVX2, BMI2
        ok = ok && max_ext >= 0x8000_0001 && bit(__cpuid(0x8000_0001).ecx, 5); // LZCNT
        if !ok {
            const MSG: &[u8] = b"error: this grist was built for x86-64-v3 CPUs (AVX2, FMA, BMI2; .cargo/config.toml) and \
this CPU lacks some of their instructions; rebuild it for this CPU with `RUSTFLAGS=\"\" cargo build --release`\n";
            // SAFETY: writes a static buffer to stderr, then ends the process.
            unsafe {
                libc::write(2, MSG.as_ptr().cast(), MSG.len());
                libc::_exit(2);
            }
        }
    }
}
