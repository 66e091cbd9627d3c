use clap::Parser;

fn main() {
    // Behave like a Unix tool when piped into `head`: die quietly on SIGPIPE, not panic.
    // SAFETY: restoring the default disposition of a signal at start-up, before any threads.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = sunsky::cli::Cli::parse();
    if let Err(e) = sunsky::cli::run(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
