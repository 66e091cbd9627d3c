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
    let cli = cli::Cli::parse();
    match cli::run(cli) {
        Ok(outcome) => std::process::exit(outcome.code()),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(cli::Outcome::ERROR);
        }
    }
}
