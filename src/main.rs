//! `grist` binary: parse the command line, run, print errors and exit non-zero on failure.

use clap::Parser;

fn main() {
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
