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
/// per-rebuild contact arrays come from the heap and their freed space stays resident: 0.9 KiB per
/// particle of slack in the scaling bench. A fixed 128 KiB threshold (glibc's initial value) keeps every
/// large array in its own mapping, returned to the OS when freed. Measured in BENCHMARKS.md.
fn return_large_blocks_to_the_os() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets an allocator parameter; it is called before any thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 * 1024);
    }
}
