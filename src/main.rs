//! `grist` binary: parse the command line, run, print errors and exit non-zero on failure.

use clap::Parser;

fn main() {
    return_large_blocks_to_the_os();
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
/// Measured in BENCHMARKS.md.
fn return_large_blocks_to_the_os() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets an allocator parameter; it is called before any thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 1 << 20);
    }
}
