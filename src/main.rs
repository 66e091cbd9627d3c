//! `sunsky`: the command line. It parses flags (`cli`, one file per command) and calls the
//! library crates; nothing else lives here (docs/architecture.md).

mod cli;

use clap::Parser;

fn main() {
    // Behave like a Unix tool when piped into `head`: die quietly on SIGPIPE, not panic.
    // SAFETY: restoring the default disposition of a signal at start-up, before any threads.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    lavapipe_threads();
    let cli = cli::Cli::parse();
    match cli::run(cli) {
        Ok(outcome) => std::process::exit(outcome.code()),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(cli::Outcome::ERROR);
        }
    }
}

/// Lavapipe's worker threads (`LP_NUM_THREADS`, read when the driver loads): its default is the
/// core count; twice that ran photo mode 12-18 % faster on the 2-core reference machine (an
/// estimate 5.6 against 6.4 s, an insertion 12.6-13.1 against 14.8-15.3 s; 3 and 6 threads
/// in between: docs/photo-speed.md), its compute passes waiting on loads a lane at a time.
/// Set only where the user has not set it; other drivers ignore it. At start-up, before any
/// thread exists (the environment is not thread-safe to write).
fn lavapipe_threads() {
    if std::env::var_os("LP_NUM_THREADS").is_some() {
        return;
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    std::env::set_var("LP_NUM_THREADS", (2 * cores).min(16).to_string());
}
